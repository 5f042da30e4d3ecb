//! The grid-cell network of §3.2.3 (Figure 2): an LSTM with 128 hidden units, a linear
//! bottleneck of 512 units `g_t` (dropout 0.5 in training), and two softmax heads that
//! predict the place cells (Eq. 5) and the head-direction cells (Eq. 6); the loss is Eq. 7
//! averaged over batch and time. In the `velocity` input mode the LSTM's initial state
//! `(h₀, c₀)` comes from the initial place and head-direction activations through two
//! learned linear maps (Banino et al. 2018).
//!
//! The parameters are one ordered, named list ([`Params`]), as in `explorer_nn::init`.
//! Training runs on the host ([`crate::backprop`]); everything else (evaluation, rate maps,
//! the `grid` observation) runs the host [`Engine`], plain `f32` loops that give the same
//! features whatever the batch (bit for bit, independent of threads).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::cells::{HeadDirectionCells, PlaceCells};
use crate::config::{GridConfig, InputMode};

/// The network's sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Inputs per step.
    pub input: usize,
    /// LSTM hidden units `H`.
    pub hidden: usize,
    /// Bottleneck units `G` (the features `g_t`).
    pub bottleneck: usize,
    /// Place cells `N`.
    pub place: usize,
    /// Head-direction cells `M`.
    pub hd: usize,
    /// Whether the initial state comes from the cells (`velocity` mode).
    pub learned_init: bool,
}

impl Dims {
    /// The sizes of `config`.
    pub fn of(config: &GridConfig) -> Self {
        Self {
            input: config.inputs.input_dim(),
            hidden: config.lstm_units,
            bottleneck: config.bottleneck,
            place: config.place_cells,
            hd: config.hd_cells,
            learned_init: config.inputs == InputMode::Velocity,
        }
    }

    /// Parameter names and `[rows, cols]` shapes, in order. LSTM gates are stacked in the
    /// order input, forget, cell, output (PyTorch's).
    pub fn layout(&self) -> Vec<(&'static str, [usize; 2])> {
        let (h, g) = (self.hidden, self.bottleneck);
        let mut v = vec![
            ("lstm.w_ih", [self.input, 4 * h]),
            ("lstm.w_hh", [h, 4 * h]),
            ("lstm.b", [1, 4 * h]),
            ("bottleneck.w", [h, g]),
            ("bottleneck.b", [1, g]),
            ("place.w", [g, self.place]),
            ("place.b", [1, self.place]),
            ("hd.w", [g, self.hd]),
            ("hd.b", [1, self.hd]),
        ];
        if self.learned_init {
            let cells = self.place + self.hd;
            v.extend([
                ("init_h.w", [cells, h]),
                ("init_h.b", [1, h]),
                ("init_c.w", [cells, h]),
                ("init_c.b", [1, h]),
            ]);
        }
        v
    }
}

/// Index of each parameter in [`Dims::layout`] order.
pub(crate) mod idx {
    pub const W_IH: usize = 0;
    pub const W_HH: usize = 1;
    pub const B: usize = 2;
    pub const W_G: usize = 3;
    pub const B_G: usize = 4;
    pub const W_PC: usize = 5;
    pub const B_PC: usize = 6;
    pub const W_HD: usize = 7;
    pub const B_HD: usize = 8;
    pub const W_H0: usize = 9;
    pub const B_H0: usize = 10;
    pub const W_C0: usize = 11;
    pub const B_C0: usize = 12;
}

/// The parameters as host vectors (row-major), in [`Dims::layout`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// The sizes.
    pub dims: Dims,
    /// One row-major vector per parameter.
    pub values: Vec<Vec<f32>>,
}

impl Params {
    /// Fresh parameters, initialised like PyTorch (`U(±1/√fan_in)`; the LSTM's
    /// `U(±1/√H)`), with the forget-gate bias raised by 1 (Sonnet's LSTM, which Banino
    /// et al. used), from `rng`.
    pub fn init(dims: Dims, rng: &mut ChaCha8Rng) -> Self {
        let h = dims.hidden;
        let values = dims
            .layout()
            .iter()
            .enumerate()
            .map(|(i, (_, [r, c]))| {
                let fan_in = match i {
                    idx::W_IH | idx::W_HH | idx::B => h,
                    idx::B_G => h,
                    idx::B_PC | idx::B_HD => dims.bottleneck,
                    idx::B_H0 | idx::B_C0 => dims.place + dims.hd,
                    _ => *r,
                };
                let bound = 1.0 / (fan_in as f32).sqrt();
                let mut v: Vec<f32> = (0..r * c)
                    .map(|_| rng.random_range(-bound..bound))
                    .collect();
                if i == idx::B {
                    for x in &mut v[h..2 * h] {
                        *x += 1.0;
                    }
                }
                v
            })
            .collect();
        Self { dims, values }
    }

    /// Number of scalar parameters.
    pub fn count(&self) -> usize {
        self.values.iter().map(Vec::len).sum()
    }
}

/// One training minibatch, time-major: row `t·B + b` is step `t` of trajectory `b`.
#[derive(Clone, Debug, Default)]
pub struct TrainBatch {
    /// Trajectories `B`.
    pub batch: usize,
    /// States per trajectory `T + 1`.
    pub len: usize,
    /// Inputs `[len·B, input]`.
    pub inputs: Vec<f32>,
    /// Place-cell targets `[len·B, N]` (Eq. 5).
    pub place: Vec<f32>,
    /// Head-direction targets `[len·B, M]` (Eq. 6).
    pub hd: Vec<f32>,
    /// Initial cell activations `[B, N + M]` (velocity mode only; empty otherwise).
    pub init: Vec<f32>,
    /// The true normalised position of every row (for the decoding error).
    pub positions: Vec<[f64; 3]>,
}

/// The LSTM state of one trajectory (or one environment).
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// Hidden state `m_t` (the LSTM's output).
    pub h: Vec<f32>,
    /// Cell state.
    pub c: Vec<f32>,
}

/// The network on the host, for inference: evaluation, rate maps and the `grid`
/// observation. No dropout (it is a training-only regulariser).
#[derive(Clone, Debug)]
pub struct Engine {
    params: Params,
}

/// `y = b + x·W` for row-major `W [x.len(), y.len()]`.
#[inline]
fn affine(x: &[f32], w: &[f32], b: &[f32], y: &mut [f32]) {
    let n = y.len();
    y.copy_from_slice(b);
    for (i, &xi) in x.iter().enumerate() {
        let row = &w[i * n..(i + 1) * n];
        for (yj, wj) in y.iter_mut().zip(row) {
            *yj += xi * wj;
        }
    }
}

/// `y += x·W` for row-major `W [x.len(), y.len()]`.
#[inline]
fn accumulate(x: &[f32], w: &[f32], y: &mut [f32]) {
    let n = y.len();
    for (i, &xi) in x.iter().enumerate() {
        let row = &w[i * n..(i + 1) * n];
        for (yj, wj) in y.iter_mut().zip(row) {
            *yj += xi * wj;
        }
    }
}

/// In-place softmax (the exponentials by [`explorer_nn::host::exp`], as in training).
pub fn softmax(v: &mut [f32]) {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    v.iter_mut().for_each(|x| *x -= max);
    explorer_nn::host::exp_in_place(v);
    let mut sum = 0.0;
    for x in v.iter() {
        sum += *x;
    }
    for x in v.iter_mut() {
        *x /= sum;
    }
}

impl Engine {
    /// An engine for `params`.
    pub fn new(params: Params) -> Self {
        Self { params }
    }

    /// The sizes.
    pub fn dims(&self) -> Dims {
        self.params.dims
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    fn w(&self, i: usize) -> &[f32] {
        &self.params.values[i]
    }

    /// The state at the start of a trajectory: zero in `paper` mode; in `velocity` mode
    /// `h₀ = W_h·[c(p₀), h(ψ₀)] + b_h`, `c₀ = W_c·[…] + b_c` from the true start.
    pub fn initial_state(
        &self,
        place: &PlaceCells,
        hd: &HeadDirectionCells,
        pos: [f64; 3],
        heading: f64,
    ) -> State {
        let d = self.dims();
        let mut s = State {
            h: vec![0.0; d.hidden],
            c: vec![0.0; d.hidden],
        };
        if d.learned_init {
            let mut cells = vec![0.0; d.place + d.hd];
            let (pc, hc) = cells.split_at_mut(d.place);
            place.activations(pos, pc);
            hd.activations(heading, hc);
            affine(&cells, self.w(idx::W_H0), self.w(idx::B_H0), &mut s.h);
            affine(&cells, self.w(idx::W_C0), self.w(idx::B_C0), &mut s.c);
        }
        s
    }

    /// One LSTM step on `input`; writes the bottleneck features `g_t` into `g`
    /// (length `G`). `gates` is scratch space of length `4H`.
    pub fn step(&self, state: &mut State, input: &[f32], g: &mut [f32], gates: &mut [f32]) {
        let h = self.dims().hidden;
        affine(input, self.w(idx::W_IH), self.w(idx::B), gates);
        accumulate(&state.h, self.w(idx::W_HH), gates);
        explorer_nn::lstm::gate_activations(gates, h);
        for k in 0..h {
            state.c[k] = gates[h + k] * state.c[k] + gates[k] * gates[2 * h + k];
        }
        state.h.copy_from_slice(&state.c);
        explorer_nn::host::tanh_in_place(&mut state.h);
        for k in 0..h {
            state.h[k] *= gates[3 * h + k];
        }
        affine(&state.h, self.w(idx::W_G), self.w(idx::B_G), g);
    }

    /// The predicted place-cell distribution for features `g` into `out` (length `N`).
    pub fn place_probs(&self, g: &[f32], out: &mut [f32]) {
        affine(g, self.w(idx::W_PC), self.w(idx::B_PC), out);
        softmax(out);
    }

    /// The predicted head-direction distribution for features `g` into `out` (length `M`).
    pub fn hd_probs(&self, g: &[f32], out: &mut [f32]) {
        affine(g, self.w(idx::W_HD), self.w(idx::B_HD), out);
        softmax(out);
    }

    /// Multiply-accumulates of one [`Engine::step`].
    pub fn macs_per_step(&self) -> usize {
        let d = self.dims();
        (d.input + d.hidden) * 4 * d.hidden + d.hidden * d.bottleneck
    }
}

/// Draws an inverted-dropout mask `[rows, cols]` (entries 0 or `1/(1 − p)`) from `rng` into
/// `mask`, with `bits` as the draws' buffer (both kept between steps: 2 MB each at the
/// network's size, which fresh allocations would page in every step).
pub fn dropout_mask_into(
    rows: usize,
    cols: usize,
    p: f64,
    rng: &mut ChaCha8Rng,
    bits: &mut Vec<u32>,
    mask: &mut Vec<f32>,
) {
    let keep = (1.0 / (1.0 - p)) as f32;
    // One 32-bit draw per entry, dropped when below p·2³².
    let threshold = (p * 4_294_967_296.0) as u64;
    bits.resize(rows * cols, 0);
    rng.fill(&mut bits[..]);
    mask.clear();
    mask.extend(
        bits.iter()
            .map(|&x| if u64::from(x) < threshold { 0.0 } else { keep }),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn engine_matches_the_training_forward_pass() {
        // The host engine and the f64 reference of the training loss compute the same
        // network, with the learned initial state.
        let config = GridConfig {
            inputs: InputMode::Velocity,
            place_cells: 8,
            hd_cells: 4,
            lstm_units: 5,
            bottleneck: 7,
            ..GridConfig::default()
        };
        let dims = Dims::of(&config);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let params = Params::init(dims, &mut rng);
        let place = PlaceCells::random(8, 0.2, &mut rng);
        let hd = HeadDirectionCells::random(4, 20.0, &mut rng);
        let engine = Engine::new(params.clone());
        let len = 6;
        let inputs: Vec<f32> = (0..len * 3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut init = vec![0.0; 12];
        place.activations([0.3, 0.6, 0.2], &mut init[..8]);
        hd.activations(0.7, &mut init[8..]);
        let batch = TrainBatch {
            batch: 1,
            len,
            inputs: inputs.clone(),
            place: vec![1.0 / 8.0; len * 8],
            hd: vec![0.25; len * 4],
            init,
            positions: vec![[0.0; 3]; len],
        };
        let p64 = explorer_nn::gradcheck::widen(&params.values);
        let (_, log_pc) = crate::backprop::tests_support::loss64(dims, &p64, &batch, None);
        let mut s = engine.initial_state(&place, &hd, [0.3, 0.6, 0.2], 0.7);
        let (mut g, mut gates, mut probs) = (vec![0.0; 7], vec![0.0; 20], vec![0.0; 8]);
        for t in 0..len {
            engine.step(&mut s, &inputs[t * 3..t * 3 + 3], &mut g, &mut gates);
            engine.place_probs(&g, &mut probs);
            for k in 0..8 {
                let want = log_pc[t * 8 + k].exp();
                assert!((f64::from(probs[k]) - want).abs() < 1e-5, "t {t} k {k}");
            }
        }
    }
}
