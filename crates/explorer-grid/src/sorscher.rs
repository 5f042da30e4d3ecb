//! Sorscher et al. 2019's path-integrating network (their `model.py`, `RNN`): a ReLU
//! recurrent network of `Ng` units without biases, whose initial state is a linear map of
//! the start's place code, `h₀ = c(x₀) W_enc`; each step `h_t = ReLU(v_t W_in + h_{t−1} W_rec)`
//! from the velocity `v_t` (m per step, 2-D); a linear readout `z_t = h_t W_dec` to the
//! place cells, trained with the softmax cross-entropy against the place code `c(x_t)`
//! plus `λ ‖W_rec‖²` (their weight decay, 1e-4, on the recurrent weights only). The units
//! `h_t` (t ≥ 1) are non-negative, the condition of their pattern-formation theory.
//!
//! The forward pass runs over a block of `B` paths of `T` steps, time-major (row `t·B + b`),
//! its products through [`explorer_nn::host::gemm`]; the backward pass (backpropagation
//! through time) is written out here and tested against central differences of the same
//! loss written again in `f64` ([`explorer_nn::gradcheck`]).

use explorer_nn::host::gemm;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::backprop::{head_loss_and_logit_grad, log_softmax_rows};

/// Inputs per step: the 2-D velocity.
pub const INPUT: usize = 2;

/// The sizes of the network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SorscherDims {
    /// `Np`, place cells.
    pub place: usize,
    /// `Ng`, recurrent units.
    pub units: usize,
}

impl SorscherDims {
    /// Names and shapes `[rows, cols]` of the parameters, in their order.
    pub fn layout(&self) -> [(&'static str, [usize; 2]); 4] {
        let (np, ng) = (self.place, self.units);
        [
            ("sorscher.encoder", [np, ng]),
            ("sorscher.input", [INPUT, ng]),
            ("sorscher.recurrent", [ng, ng]),
            ("sorscher.decoder", [ng, np]),
        ]
    }

    /// Parameter index of `W_rec`.
    pub const RECURRENT: usize = 2;

    /// PyTorch's default initialisation (`nn.RNN`, `nn.Linear`): uniform in `±1/√fan_in`
    /// (`fan_in = Ng` for the RNN's input and recurrent weights, as in PyTorch).
    pub fn init(&self, rng: &mut ChaCha8Rng) -> Vec<Vec<f32>> {
        let fans = [self.place, self.units, self.units, self.units];
        self.layout()
            .iter()
            .zip(fans)
            .map(|((_, [r, c]), fan)| {
                let a = 1.0 / (fan as f32).sqrt();
                (0..r * c).map(|_| rng.random_range(-a..a)).collect()
            })
            .collect()
    }

    /// Multiply-adds of one optimiser step on `rows = T·B` rows: the forward pass and the
    /// backward pass, each `~3·rows·Ng·(Ng + Np)`.
    pub fn macs_per_step(&self, rows: usize) -> usize {
        3 * rows * self.units * (self.units + self.place)
    }
}

/// A block of `B` paths of `T` steps: the network's inputs and targets, time-major.
#[derive(Clone, Debug, Default)]
pub struct ArenaBatch {
    /// `B`.
    pub batch: usize,
    /// `T`.
    pub len: usize,
    /// `[T·B, 2]`: `v_t` of row `t·B + b` (steps 1 … T).
    pub velocity: Vec<f32>,
    /// `[B, Np]`: the place code of each start `x₀`.
    pub init: Vec<f32>,
    /// `[T·B, Np]`: the place code of `x_t`.
    pub targets: Vec<f32>,
    /// `x_t` of each row, m.
    pub positions: Vec<[f64; 2]>,
}

/// The buffers of a forward and backward pass, reused from step to step.
#[derive(Clone, Debug, Default)]
pub struct SorscherTape {
    /// `[(T + 1)·B, Ng]`: `h₀ … h_T`.
    pub h: Vec<f32>,
    /// `[T·B, Np]`: the readout's log-softmax.
    pub log_p: Vec<f32>,
    dlogits: Vec<f32>,
    dh: Vec<f32>,
    carry: Vec<f32>,
}

/// The hidden states `h₀ … h_T` of a block into `h` (`[(T + 1)·B, Ng]`): the forward pass
/// without the readout.
pub fn hidden_states(
    dims: SorscherDims,
    params: &[Vec<f32>],
    velocity: &[f32],
    init: &[f32],
    (b, t_len): (usize, usize),
    h: &mut Vec<f32>,
) {
    let (np, ng) = (dims.place, dims.units);
    h.resize((t_len + 1) * b * ng, 0.0);
    gemm(
        b,
        np,
        ng,
        init,
        false,
        &params[0],
        false,
        0.0,
        &mut h[..b * ng],
    );
    for t in 1..=t_len {
        let (past, now) = h.split_at_mut(t * b * ng);
        let prev = &past[(t - 1) * b * ng..];
        let now = &mut now[..b * ng];
        gemm(b, ng, ng, prev, false, &params[2], false, 0.0, now);
        let v = &velocity[(t - 1) * b * INPUT..t * b * INPUT];
        gemm(b, INPUT, ng, v, false, &params[1], false, 1.0, now);
        now.iter_mut().for_each(|x| *x = x.max(0.0));
    }
}

/// The loss of a block (mean cross-entropy over its `T·B` rows plus `λ‖W_rec‖²`) and its
/// gradient with respect to every parameter, in layout order, into `grads`.
pub fn loss_and_gradient(
    dims: SorscherDims,
    params: &[Vec<f32>],
    batch: &ArenaBatch,
    weight_decay: f64,
    tape: &mut SorscherTape,
    grads: &mut Vec<Vec<f32>>,
) -> f64 {
    let (b, t_len) = (batch.batch, batch.len);
    let (velocity, init) = (&batch.velocity, &batch.init);
    hidden_states(dims, params, velocity, init, (b, t_len), &mut tape.h);
    grads.resize_with(4, Vec::new);
    for (g, (_, [r, c])) in grads.iter_mut().zip(dims.layout()) {
        g.resize(r * c, 0.0);
    }
    let ce = readout(dims, params, batch, tape, &mut grads[3]);
    backward_through_time(dims, params, batch, tape);
    weight_gradients(dims, batch, tape, grads);
    let mut l2 = 0.0f64;
    let decay = (2.0 * weight_decay) as f32;
    for (g, &w) in grads[SorscherDims::RECURRENT]
        .iter_mut()
        .zip(&params[SorscherDims::RECURRENT])
    {
        l2 += f64::from(w) * f64::from(w);
        *g += decay * w;
    }
    ce + weight_decay * l2
}

/// The readout of the states in `tape.h`: the logits `z = H W_dec`, their log-softmax into
/// `tape.log_p`, the mean cross-entropy (returned), `∂W_dec = Hᵀ ∂z` into `dec_grad` and
/// `∂H = ∂z W_decᵀ` into `tape.dh`.
fn readout(
    dims: SorscherDims,
    params: &[Vec<f32>],
    batch: &ArenaBatch,
    tape: &mut SorscherTape,
    dec_grad: &mut [f32],
) -> f64 {
    let (np, ng) = (dims.place, dims.units);
    let rows = batch.batch * batch.len;
    let states = &tape.h[batch.batch * ng..];
    let decoder = &params[3];
    tape.log_p.resize(rows * np, 0.0);
    gemm(
        rows,
        ng,
        np,
        states,
        false,
        decoder,
        false,
        0.0,
        &mut tape.log_p,
    );
    log_softmax_rows(&mut tape.log_p, np);
    let (log_p, targets) = (&tape.log_p, &batch.targets);
    let ce = head_loss_and_logit_grad(log_p, targets, np, rows as f64, &mut tape.dlogits);
    let dz = &tape.dlogits;
    gemm(ng, rows, np, states, true, dz, false, 0.0, dec_grad);
    tape.dh.resize(rows * ng, 0.0);
    gemm(rows, np, ng, dz, false, decoder, true, 0.0, &mut tape.dh);
    ce / rows as f64
}

/// The weights' gradients from `∂pre_t` (in `tape.dh`) and `∂h₀` (in `tape.carry`):
/// `∂W_rec = Σ_t h_{t−1}ᵀ ∂pre_t`, `∂W_in = Σ_t v_tᵀ ∂pre_t`, `∂W_enc = c(x₀)ᵀ ∂h₀`.
fn weight_gradients(
    dims: SorscherDims,
    batch: &ArenaBatch,
    tape: &SorscherTape,
    grads: &mut [Vec<f32>],
) {
    let (np, ng, b) = (dims.place, dims.units, batch.batch);
    let rows = b * batch.len;
    let (pre, past) = (&tape.dh, &tape.h[..rows * ng]);
    gemm(ng, rows, ng, past, true, pre, false, 0.0, &mut grads[2]);
    let v = &batch.velocity;
    gemm(INPUT, rows, ng, v, true, pre, false, 0.0, &mut grads[1]);
    let (init, dh0) = (&batch.init, &tape.carry);
    gemm(np, b, ng, init, true, dh0, false, 0.0, &mut grads[0]);
}

/// Backpropagation through time: turns `tape.dh` (`∂L/∂h_t` from the readout) into
/// `∂L/∂pre_t` in place, from `t = T` down to 1, and leaves `∂L/∂h₀` in `tape.carry`.
fn backward_through_time(
    dims: SorscherDims,
    params: &[Vec<f32>],
    batch: &ArenaBatch,
    tape: &mut SorscherTape,
) {
    let (ng, b) = (dims.units, batch.batch);
    tape.carry.clear();
    tape.carry.resize(b * ng, 0.0);
    for t in (1..=batch.len).rev() {
        let d = &mut tape.dh[(t - 1) * b * ng..t * b * ng];
        let h = &tape.h[t * b * ng..(t + 1) * b * ng];
        for ((d, &c), &h) in d.iter_mut().zip(&tape.carry).zip(h) {
            *d = if h > 0.0 { *d + c } else { 0.0 };
        }
        gemm(b, ng, ng, d, false, &params[2], true, 0.0, &mut tape.carry);
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use explorer_nn::gradcheck::{assert_gradients_close, central_differences, widen};
    use rand::SeedableRng;

    /// A small block with random inputs and distributions as targets.
    pub(crate) fn small(seed: u64) -> (SorscherDims, Vec<Vec<f32>>, ArenaBatch) {
        let dims = SorscherDims { place: 5, units: 6 };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = dims.init(&mut rng);
        params[2].iter_mut().for_each(|w| *w *= 2.0);
        let (b, t) = (3, 4);
        let dist = |rng: &mut ChaCha8Rng, n: usize| {
            let v: Vec<f32> = (0..n).map(|_| rng.random_range(0.1..1.0)).collect();
            let s: f32 = v.iter().sum();
            v.into_iter().map(|x| x / s).collect::<Vec<f32>>()
        };
        let batch = ArenaBatch {
            batch: b,
            len: t,
            velocity: (0..t * b * INPUT)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            init: (0..b).flat_map(|_| dist(&mut rng, dims.place)).collect(),
            targets: (0..t * b)
                .flat_map(|_| dist(&mut rng, dims.place))
                .collect(),
            positions: vec![[0.0; 2]; t * b],
        };
        (dims, params, batch)
    }

    /// The loss again, in `f64` with plain loops, sharing nothing with the code under test.
    fn loss64(dims: SorscherDims, p: &[Vec<f64>], batch: &ArenaBatch, decay: f64) -> f64 {
        let (np, ng, b) = (dims.place, dims.units, batch.batch);
        let mut loss = 0.0;
        for i in 0..b {
            let mut h: Vec<f64> = (0..ng)
                .map(|j| {
                    (0..np)
                        .map(|k| f64::from(batch.init[i * np + k]) * p[0][k * ng + j])
                        .sum()
                })
                .collect();
            for t in 0..batch.len {
                let row = t * b + i;
                let v = &batch.velocity[row * INPUT..(row + 1) * INPUT];
                h = (0..ng)
                    .map(|j| {
                        let rec: f64 = (0..ng).map(|k| h[k] * p[2][k * ng + j]).sum();
                        let inp: f64 = (0..INPUT).map(|k| f64::from(v[k]) * p[1][k * ng + j]).sum();
                        (rec + inp).max(0.0)
                    })
                    .collect();
                let z: Vec<f64> = (0..np)
                    .map(|j| (0..ng).map(|k| h[k] * p[3][k * np + j]).sum())
                    .collect();
                let max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let lse = max + z.iter().map(|x| (x - max).exp()).sum::<f64>().ln();
                let y = &batch.targets[row * np..(row + 1) * np];
                for (&y, &z) in y.iter().zip(&z) {
                    loss -= f64::from(y) * (z - lse);
                }
            }
        }
        loss / (b * batch.len) as f64 + decay * p[2].iter().map(|w| w * w).sum::<f64>()
    }

    /// The backward pass against central differences (issue 27 item 1, Sorscher's network):
    /// every parameter, with the weight decay on.
    #[test]
    fn the_gradient_matches_central_differences() {
        let (dims, params, batch) = small(11);
        let decay = 1e-2;
        let mut tape = SorscherTape::default();
        let mut grads = Vec::new();
        let loss = loss_and_gradient(dims, &params, &batch, decay, &mut tape, &mut grads);
        let p64 = widen(&params);
        let want_loss = loss64(dims, &p64, &batch, decay);
        assert!(
            (loss - want_loss).abs() < 1e-5 * (1.0 + want_loss),
            "{loss} vs {want_loss}"
        );
        let want = central_differences(&p64, 1e-6, |p| loss64(dims, p, &batch, decay));
        // Some units must be off somewhere, or the ReLU's gradient would go untested.
        let off = tape.h[batch.batch * dims.units..]
            .iter()
            .filter(|&&h| h == 0.0)
            .count();
        assert!(off > 0, "no unit is off");
        assert_gradients_close(&grads, &want, 2e-4, "Sorscher RNN");
    }

    #[test]
    fn hidden_states_are_non_negative_after_the_start() {
        let (dims, params, batch) = small(2);
        let mut h = Vec::new();
        hidden_states(dims, &params, &batch.velocity, &batch.init, (3, 4), &mut h);
        assert!(h[3 * dims.units..].iter().all(|&x| x >= 0.0));
        assert_eq!(h.len(), 5 * 3 * dims.units);
    }
}
