//! Eq. 7 and its gradient on the host: the grid network's forward pass over a whole
//! minibatch block, then backpropagation through time, written out over
//! [`explorer_nn::host::gemm`] (plain `f32` buffers, no tensor library).
//!
//! Shapes, time-major as in [`TrainBatch`]: `B` trajectories of `L` states, `R = L·B` rows.
//! The LSTM (gates stacked input, forget, cell, output, as [`crate::network::Engine`]
//! computes them):
//!
//! ```text
//! a_t = x_t·W_ih + b + h_{t−1}·W_hh        i, f, o = σ(a_i, a_f, a_o),  g = tanh(a_g)
//! c_t = f ⊙ c_{t−1} + i ⊙ g                h_t = o ⊙ tanh(c_t)
//! g_t = (h_t·W_G + b_G) ⊙ mask             (the bottleneck, inverted dropout)
//! ŷ = log_softmax(g_t·W_PC + b_PC),  ẑ = log_softmax(g_t·W_HD + b_HD)      (Eqs. 5–6)
//! loss = −(Σ y·ŷ + Σ z·ẑ) / R                                               (Eq. 7)
//! ```
//!
//! The LSTM and its backpropagation through time are [`explorer_nn::lstm`]'s; this module
//! keeps the network's own parts: the learned initial state, the bottleneck with its dropout,
//! the two heads and Eq. 7. The backward pass runs the same products transposed. Every
//! product is [`explorer_nn::host::gemm`]'s, so the result is the same bits on any CPU and
//! number of threads.

use explorer_nn::host::{exp_in_place, gemm};
use explorer_nn::lstm::{self, LstmGrads, LstmTape, LstmWeights};

use crate::network::{Dims, TrainBatch, idx};

/// `C [m, n] = A [m, k] · B [k, n]` (row-major; `a_t`/`b_t`: the operand is stored
/// transposed), accumulated into `C` when `add`.
#[allow(clippy::too_many_arguments)]
fn product(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    a_t: bool,
    b: &[f32],
    b_t: bool,
    add: bool,
    c: &mut [f32],
) {
    gemm(m, k, n, a, a_t, b, b_t, if add { 1.0 } else { 0.0 }, c);
}

/// Adds the row vector `bias [n]` to every row of `y [rows, n]`.
fn add_bias(y: &mut [f32], bias: &[f32]) {
    for row in y.chunks_exact_mut(bias.len()) {
        for (v, b) in row.iter_mut().zip(bias) {
            *v += b;
        }
    }
}

/// `out [n] = Σ_rows dy [rows, n]` (a bias's gradient).
fn column_sums(dy: &[f32], n: usize, out: &mut [f32]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for row in dy.chunks_exact(n) {
        for (o, d) in out.iter_mut().zip(row) {
            *o += d;
        }
    }
}

/// Log-softmax of each row of `z [rows, n]` in place (the exponentials by
/// [`explorer_nn::host::exp_in_place`], summed in order).
pub(crate) fn log_softmax_rows(z: &mut [f32], n: usize) {
    let mut e = vec![0.0f32; n];
    for row in z.chunks_exact_mut(n) {
        let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        e.iter_mut().zip(&*row).for_each(|(e, v)| *e = v - max);
        exp_in_place(&mut e);
        let sum: f32 = e.iter().sum();
        let log_sum = max + sum.ln();
        row.iter_mut().for_each(|v| *v -= log_sum);
    }
}

/// One softmax head's part of Eq. 7: `−Σ y·log p` over all rows (in f64), and the
/// gradient of `loss = that / scale` with respect to the head's logits, written into `grad`
/// (`(p·Σy − y) / scale` per row; `log_p` is left as it is).
pub(crate) fn head_loss_and_logit_grad(
    log_p: &[f32],
    target: &[f32],
    n: usize,
    scale: f64,
    grad: &mut Vec<f32>,
) -> f64 {
    let mut ce = 0.0f64;
    let inv = (1.0 / scale) as f32;
    grad.clear();
    grad.extend_from_slice(log_p);
    exp_in_place(grad);
    for ((lp, y), g) in log_p
        .chunks_exact(n)
        .zip(target.chunks_exact(n))
        .zip(grad.chunks_exact_mut(n))
    {
        let mass: f32 = y.iter().sum();
        for ((&l, &t), g) in lp.iter().zip(y).zip(g) {
            ce -= f64::from(t) * f64::from(l);
            *g = (*g * mass - t) * inv;
        }
    }
    ce
}

/// Eq. 7 averaged over batch and time on the parameters `params` ([`Dims::layout`] order),
/// with the bottleneck's dropout `mask` (`[R, G]`, entries 0 or `1/(1 − p)`) or none. Returns
/// the loss, the place cells' log-probabilities `[R, N]` and the gradient of the loss with
/// respect to every parameter, in layout order. (A training loop keeps a [`Workspace`]
/// instead, whose buffers outlive the step.)
pub fn loss_and_gradient(
    dims: Dims,
    params: &[Vec<f32>],
    batch: &TrainBatch,
    mask: Option<&[f32]>,
) -> (f64, Vec<f32>, Vec<Vec<f32>>) {
    let mut ws = Workspace::default();
    let loss = ws.run(dims, params, batch, mask);
    (loss, ws.log_pc, ws.grads)
}

/// The buffers of one training step, kept from one step to the next: allocated afresh, the
/// megabytes of a step's activations cost their page faults and zeroing every time.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    h0: Vec<f32>,
    c0: Vec<f32>,
    tape: LstmTape,
    bottleneck: Vec<f32>,
    log_pc: Vec<f32>,
    log_hd: Vec<f32>,
    d_pc: Vec<f32>,
    d_hd: Vec<f32>,
    d_g: Vec<f32>,
    d_out: Vec<f32>,
    d_a: Vec<f32>,
    lstm: LstmGrads,
    grads: Vec<Vec<f32>>,
}

impl Workspace {
    /// The place cells' log-probabilities `[R, N]` of the last [`Workspace::run`].
    pub fn place_log_probs(&self) -> &[f32] {
        &self.log_pc
    }

    /// The gradient of the last [`Workspace::run`], in layout order.
    pub fn grads_mut(&mut self) -> &mut [Vec<f32>] {
        &mut self.grads
    }

    /// The bottleneck features `g_t` `[R, G]` of the last forward pass (with its dropout).
    pub fn bottleneck(&self) -> &[f32] {
        &self.bottleneck
    }

    /// The forward pass alone, without dropout (inference on a batch: rate maps and
    /// decoding in the 2-D arena): the bottleneck features and the place cells'
    /// log-probabilities of every row stay here; the batch's targets are not read.
    pub fn forward(&mut self, dims: Dims, params: &[Vec<f32>], batch: &TrainBatch) {
        self.forward_pass(dims, params, batch, None);
    }

    /// The initial state, the LSTM over the block (its tape kept for the backward pass),
    /// the bottleneck `g_t` with the dropout `mask`, and the two heads' log-probabilities.
    fn forward_pass(
        &mut self,
        dims: Dims,
        params: &[Vec<f32>],
        batch: &TrainBatch,
        mask: Option<&[f32]>,
    ) {
        let (b, len) = (batch.batch, batch.len);
        let rows = b * len;
        let p = |i: usize| params[i].as_slice();
        // The initial state (h₀, c₀): learned from the start's cells, or zero.
        initial_state(dims, params, batch, &mut self.h0, &mut self.c0);
        // The LSTM over the block (explorer_nn::lstm); its outputs h_t are the rows of M.
        let lstm = LstmWeights {
            w_ih: p(idx::W_IH),
            w_hh: p(idx::W_HH),
            b: p(idx::B),
        };
        let out = lstm::forward(
            lstm,
            &batch.inputs,
            &self.h0,
            &self.c0,
            (len, b),
            &mut self.tape,
        );
        let g = &mut self.bottleneck;
        affine(rows, dims.hidden, out, p(idx::W_G), p(idx::B_G), g);
        apply_dropout(g, mask);
        let gw = dims.bottleneck;
        head_log_probs(rows, gw, g, p(idx::W_PC), p(idx::B_PC), &mut self.log_pc);
        head_log_probs(rows, gw, g, p(idx::W_HD), p(idx::B_HD), &mut self.log_hd);
    }

    /// [`loss_and_gradient`] in this workspace: returns the loss; the log-probabilities and
    /// the gradient stay here.
    pub fn run(
        &mut self,
        dims: Dims,
        params: &[Vec<f32>],
        batch: &TrainBatch,
        mask: Option<&[f32]>,
    ) -> f64 {
        self.forward_pass(dims, params, batch, mask);
        let Workspace {
            h0: _,
            c0: _,
            tape,
            bottleneck,
            log_pc,
            log_hd,
            d_pc,
            d_hd,
            d_g,
            d_out,
            d_a,
            lstm: lg,
            grads,
        } = self;
        let (b, len, h) = (batch.batch, batch.len, dims.hidden);
        let (gw, np, nh) = (dims.bottleneck, dims.place, dims.hd);
        let rows = b * len;
        let p = |i: usize| params[i].as_slice();
        let lstm = LstmWeights {
            w_ih: p(idx::W_IH),
            w_hh: p(idx::W_HH),
            b: p(idx::B),
        };
        let out = tape.outputs();

        // Eq. 7, and the gradients of the heads' logits.
        let scale = rows as f64;
        let ce = head_loss_and_logit_grad(log_pc, &batch.place, np, scale, d_pc)
            + head_loss_and_logit_grad(log_hd, &batch.hd, nh, scale, d_hd);
        let (d_pc, d_hd) = (&*d_pc, &*d_hd);

        shape_like(grads, params);
        // Heads: dW = gᵀ·dZ, db = Σ dZ; dg = dZ·Wᵀ over both heads.
        affine_grads(rows, gw, bottleneck, d_pc, grads, idx::W_PC);
        affine_grads(rows, gw, bottleneck, d_hd, grads, idx::W_HD);
        d_g.resize(rows * gw, 0.0);
        product(rows, np, gw, d_pc, false, p(idx::W_PC), true, false, d_g);
        product(rows, nh, gw, d_hd, false, p(idx::W_HD), true, true, d_g);
        apply_dropout(d_g, mask);
        // Bottleneck: dW_G = Mᵀ·dg, db_G = Σ dg, dM = dg·W_Gᵀ.
        affine_grads(rows, h, out, d_g, grads, idx::W_G);
        d_out.resize(rows * h, 0.0);
        product(rows, gw, h, d_g, false, p(idx::W_G), true, false, d_out);

        // Through time (explorer_nn::lstm), then the gates' weights.
        lstm::backward(lstm, &batch.inputs, tape, d_out, d_a, lg);
        grads[idx::W_IH].copy_from_slice(&lg.w_ih);
        grads[idx::B].copy_from_slice(&lg.b);
        grads[idx::W_HH].copy_from_slice(&lg.w_hh);
        let (dh_next, dc_next) = (&lg.h0, &lg.c0);
        // The learned initial state: dh₀ and dc₀ are what reached the first step.
        if dims.learned_init {
            let cells = dims.place + dims.hd;
            affine_grads(b, cells, &batch.init, dh_next, grads, idx::W_H0);
            affine_grads(b, cells, &batch.init, dc_next, grads, idx::W_C0);
        }
        ce / scale
    }
}

/// Multiplies `v` element by element by the bottleneck's dropout `mask` (entries 0 or
/// `1/(1 − p)`), if there is one.
fn apply_dropout(v: &mut [f32], mask: Option<&[f32]>) {
    if let Some(mask) = mask {
        v.iter_mut().zip(mask).for_each(|(v, m)| *v *= m);
    }
}

/// Gives `grads` one vector per parameter, each as long as its parameter (the values left
/// as they are: every one is overwritten).
fn shape_like(grads: &mut Vec<Vec<f32>>, params: &[Vec<f32>]) {
    grads.resize_with(params.len(), Vec::new);
    for (g, v) in grads.iter_mut().zip(params) {
        g.resize(v.len(), 0.0);
    }
}

/// The initial state `(h₀, c₀)` of the block's trajectories, `[B, H]` each: with a learned
/// initial state, `h₀ = init·W_H0 + b_H0` and `c₀ = init·W_C0 + b_C0` from the start's cells
/// `init`; otherwise zero.
fn initial_state(
    dims: Dims,
    params: &[Vec<f32>],
    batch: &TrainBatch,
    h0: &mut Vec<f32>,
    c0: &mut Vec<f32>,
) {
    let (b, h) = (batch.batch, dims.hidden);
    let cells = dims.place + dims.hd;
    for v in [&mut *h0, &mut *c0] {
        v.clear();
        v.resize(b * h, 0.0);
    }
    if dims.learned_init {
        let init = &batch.init;
        affine(b, cells, init, &params[idx::W_H0], &params[idx::B_H0], h0);
        affine(b, cells, init, &params[idx::W_C0], &params[idx::B_C0], c0);
    }
}

/// `y [rows, n] = x [rows, k]·W [k, n] + bias`, `n` being the bias's length; `y` is resized
/// to `rows × n` and overwritten.
fn affine(rows: usize, k: usize, x: &[f32], w: &[f32], bias: &[f32], y: &mut Vec<f32>) {
    let n = bias.len();
    y.resize(rows * n, 0.0);
    product(rows, k, n, x, false, w, false, false, y);
    add_bias(y, bias);
}

/// One head's log-probabilities (Eqs. 5–6): `log_softmax(g·W + b)` of each of the `rows`
/// rows of the bottleneck `g [rows, G]`, into `log_p`.
fn head_log_probs(
    rows: usize,
    gw: usize,
    g: &[f32],
    w: &[f32],
    bias: &[f32],
    log_p: &mut Vec<f32>,
) {
    affine(rows, gw, g, w, bias, log_p);
    log_softmax_rows(log_p, bias.len());
}

/// The gradients of the affine layer whose weight is parameter `w` (`[k, n]`) and whose
/// bias is parameter `w + 1` (`[1, n]`, as in [`Dims::layout`]), from its input
/// `x [rows, k]` and `dy = ∂L/∂y [rows, n]`: `dW = xᵀ·dy` and `db = Σ dy`, written into
/// `grads[w]` and `grads[w + 1]`.
fn affine_grads(rows: usize, k: usize, x: &[f32], dy: &[f32], grads: &mut [Vec<f32>], w: usize) {
    let (dw, db) = grads[w..].split_at_mut(1);
    let (dw, db) = (&mut dw[0], &mut db[0]);
    let n = db.len();
    product(k, rows, n, x, true, dy, false, false, dw);
    column_sums(dy, n, db);
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;
    use crate::config::{GridConfig, InputMode};
    use crate::network::Params;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Eq. 7 averaged over batch and time, written out a second time in `f64` from the
    /// definitions (Figure 2's network, PyTorch's LSTM gates `[i, f, g, o]`), with the
    /// bottleneck's dropout `mask`: the reference of the host backward pass's tests. Returns
    /// the loss and the place-cell log-probabilities `[len·B, N]`.
    pub fn loss64(
        dims: Dims,
        p: &[Vec<f64>],
        batch: &TrainBatch,
        mask: Option<&[f32]>,
    ) -> (f64, Vec<f64>) {
        use crate::network::idx;
        use explorer_nn::gradcheck::affine;
        let (b, len, h) = (batch.batch, batch.len, dims.hidden);
        let rows = b * len;
        let sigmoid = |x: f64| 1.0 / (1.0 + (-x).exp());
        let (mut hid, mut cell) = if dims.learned_init {
            let init: Vec<f64> = batch.init.iter().map(|&v| f64::from(v)).collect();
            (
                affine(&init, b, &p[idx::W_H0], &p[idx::B_H0]),
                affine(&init, b, &p[idx::W_C0], &p[idx::B_C0]),
            )
        } else {
            (vec![0.0; b * h], vec![0.0; b * h])
        };
        let mut outputs = Vec::with_capacity(rows * h);
        for t in 0..len {
            let x: Vec<f64> = batch.inputs[t * b * dims.input..(t + 1) * b * dims.input]
                .iter()
                .map(|&v| f64::from(v))
                .collect();
            let mut gates = affine(&x, b, &p[idx::W_IH], &p[idx::B]);
            let zero = vec![0.0; 4 * h];
            let rec = affine(&hid, b, &p[idx::W_HH], &zero);
            for r in 0..b {
                for k in 0..h {
                    let z = |gate: usize| {
                        gates[r * 4 * h + gate * h + k] + rec[r * 4 * h + gate * h + k]
                    };
                    let (i, f, g, o) = (sigmoid(z(0)), sigmoid(z(1)), z(2).tanh(), sigmoid(z(3)));
                    cell[r * h + k] = f * cell[r * h + k] + i * g;
                    hid[r * h + k] = o * cell[r * h + k].tanh();
                }
            }
            gates.clear();
            outputs.extend_from_slice(&hid);
        }
        let mut g = affine(&outputs, rows, &p[idx::W_G], &p[idx::B_G]);
        if let Some(mask) = mask {
            g.iter_mut()
                .zip(mask)
                .for_each(|(v, &m)| *v *= f64::from(m));
        }
        let log_softmax = |z: Vec<f64>, n: usize| -> Vec<f64> {
            z.chunks_exact(n)
                .flat_map(|row| {
                    let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    let lse = max + row.iter().map(|v| (v - max).exp()).sum::<f64>().ln();
                    row.iter().map(move |v| v - lse).collect::<Vec<_>>()
                })
                .collect()
        };
        let log_pc = log_softmax(affine(&g, rows, &p[idx::W_PC], &p[idx::B_PC]), dims.place);
        let log_hd = log_softmax(affine(&g, rows, &p[idx::W_HD], &p[idx::B_HD]), dims.hd);
        let ce: f64 = log_pc
            .iter()
            .zip(&batch.place)
            .chain(log_hd.iter().zip(&batch.hd))
            .map(|(l, &t)| l * f64::from(t))
            .sum();
        (-ce / rows as f64, log_pc)
    }

    /// A small random network and minibatch (targets: random distributions).
    pub fn small(learned_init: bool, seed: u64) -> (Dims, Params, TrainBatch, Vec<f32>) {
        let config = GridConfig {
            inputs: if learned_init {
                InputMode::Velocity
            } else {
                InputMode::Paper
            },
            place_cells: 6,
            hd_cells: 4,
            lstm_units: 5,
            bottleneck: 7,
            ..GridConfig::default()
        };
        let dims = Dims::of(&config);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = Params::init(dims, &mut rng);
        let (b, len) = (3, 4);
        let rows = b * len;
        let mut dist = |n: usize| -> Vec<f32> {
            let mut v: Vec<f32> = (0..rows * n).map(|_| rng.random_range(0.0..1.0)).collect();
            for row in v.chunks_exact_mut(n) {
                let s: f32 = row.iter().sum();
                row.iter_mut().for_each(|x| *x /= s);
            }
            v
        };
        let place = dist(dims.place);
        let hd = dist(dims.hd);
        let init = if learned_init {
            (0..b * (dims.place + dims.hd))
                .map(|_| rng.random_range(0.0..1.0))
                .collect()
        } else {
            Vec::new()
        };
        let batch = TrainBatch {
            batch: b,
            len,
            inputs: (0..rows * dims.input)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect(),
            place,
            hd,
            init,
            positions: vec![[0.0; 3]; rows],
        };
        let mask: Vec<f32> = (0..rows * dims.bottleneck)
            .map(|_| {
                if rng.random::<f64>() < 0.3 {
                    0.0
                } else {
                    1.0 / 0.7
                }
            })
            .collect();
        (dims, params, batch, mask)
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::{loss64, small};
    use super::*;

    /// Every parameter of both input modes, with dropout: the host loss equals the `f64`
    /// reference and the host gradient equals its central differences.
    #[test]
    fn the_gradient_matches_central_differences() {
        use explorer_nn::gradcheck::{central_differences, widen};
        for learned_init in [false, true] {
            let (dims, params, batch, mask) = small(learned_init, 3);
            let (loss, _, grads) = loss_and_gradient(dims, &params.values, &batch, Some(&mask));
            let p64 = widen(&params.values);
            let want = loss64(dims, &p64, &batch, Some(&mask)).0;
            assert!(
                (loss - want).abs() < 1e-5 * (1.0 + want.abs()),
                "{loss} vs {want}"
            );
            let fd = central_differences(&p64, 1e-6, |p| loss64(dims, p, &batch, Some(&mask)).0);
            for (i, (name, _)) in dims.layout().iter().enumerate() {
                for (j, (a, b)) in grads[i].iter().zip(&fd[i]).enumerate() {
                    let a = f64::from(*a);
                    assert!(
                        (a - b).abs() < 1e-5 + 1e-3 * b.abs(),
                        "{name}[{j}] (learned init {learned_init}): written-out {a}, finite differences {b}"
                    );
                }
            }
        }
    }

    #[test]
    fn the_forward_pass_is_the_host_engines() {
        // The training pass (no dropout) predicts the place cells the inference engine does.
        let (dims, params, batch, _) = small(false, 5);
        let (_, log_pc, _) = loss_and_gradient(dims, &params.values, &batch, None);
        let engine = crate::network::Engine::new(params.clone());
        let (b, n) = (batch.batch, dims.place);
        for r in 0..b {
            let mut s = crate::network::State {
                h: vec![0.0; dims.hidden],
                c: vec![0.0; dims.hidden],
            };
            let (mut g, mut gates) = (vec![0.0; dims.bottleneck], vec![0.0; 4 * dims.hidden]);
            let mut probs = vec![0.0; n];
            for t in 0..batch.len {
                let row = t * b + r;
                let x = &batch.inputs[row * dims.input..(row + 1) * dims.input];
                engine.step(&mut s, x, &mut g, &mut gates);
                engine.place_probs(&g, &mut probs);
                for k in 0..n {
                    let want = log_pc[row * n + k].exp();
                    assert!((probs[k] - want).abs() < 1e-5, "row {row} cell {k}");
                }
            }
        }
    }
}
