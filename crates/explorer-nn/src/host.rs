//! Networks on the host: the multilayer perceptron of [`crate::init`] as plain `f32` buffers
//! with an explicit forward and backward pass, and Adam over such buffers.
//!
//! The on-policy learners update 64-wide networks on minibatches of 64 rows thousands of
//! times per batch; there a tensor library's per-operation dispatch, allocation and autodiff
//! bookkeeping cost more than the arithmetic (docs/PERFORMANCE.md). Here every product is one
//! call of our matrix kernel ([`fn@gemm`], [`crate::matmul`]: one summation order on every
//! CPU, AVX2 + FMA where the CPU has it) on buffers that are allocated once, and the
//! backward pass is written out: for a layer
//! `Z = A W + b`, `H = act(Z)`,
//! `∂W = Aᵀ ∂Z`, `∂b = Σ_rows ∂Z`, `∂A = ∂Z Wᵀ`, with `∂Z = ∂H ⊙ act′` (`1 − H²` for tanh,
//! `[H > 0]` for ReLU). A test checks every gradient against central differences of the same
//! network written out in `f64` ([`crate::gradcheck`]).
//!
//! The layout: weights `[in, out]` row-major, biases `[1, out]`, names `l0.w`, `l0.b`, ….

use crate::NnError;
use crate::init::{Activation, Init, init_host};
use crate::optim::AdamConfig;
use crate::tensors::TensorMap;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::ops::Range;

/// `tanh(x)` in `f32` as a 13/6-degree rational function of `x` (Eigen's
/// `generic_fast_tanh_float`; within a few ulp of the exact value on `[−9, 9]`, ±1 outside),
/// made of multiplications, additions and one division only. `f32::tanh` (libm's `tanhf`,
/// through `expm1f`) was three quarters of PPO's training time at 64 units
/// (docs/PERFORMANCE.md), and being plain arithmetic this is also the same on every machine.
/// NaN stays NaN.
#[inline(always)]
#[allow(clippy::excessive_precision)] // Eigen's coefficients as published.
pub fn tanh(x: f32) -> f32 {
    if x.abs() < 4e-4 {
        return x;
    }
    let x = x.clamp(-9.0, 9.0);
    let x2 = x * x;
    let mut p = x2 * -2.76076847742355e-16 + 2.00018790482477e-13;
    p = x2 * p + -8.60467152213735e-11;
    p = x2 * p + 5.12229709037114e-08;
    p = x2 * p + 1.48572235717979e-05;
    p = x2 * p + 6.37261928875436e-04;
    p = x2 * p + 4.89352455891786e-03;
    let mut q = x2 * 1.19825839466702e-06 + 1.18534705686654e-04;
    q = x2 * q + 2.26843463243900e-03;
    q = x2 * q + 4.89352518554385e-03;
    (x * p / q).clamp(-1.0, 1.0)
}

/// Defines `fn NAME(args)` that calls `BODY(args)` (an `#[inline(always)]` function of plain
/// arithmetic loops) from a copy of it compiled for AVX-512F when the CPU has it, else for
/// AVX2 (8 lanes of `f32`), else as the baseline x86-64 build compiles it (SSE2, 4 lanes).
/// The build targets baseline x86-64 so that its binaries and wheels run on any such CPU;
/// every copy gives the same bits, each lane doing the scalar code's operations (no fused
/// multiply-adds are formed — FMA is not enabled for these copies, and Rust never contracts
/// `a * b + c` on its own — and division and square root are correctly rounded at any width).
macro_rules! with_simd {
    ($(#[$meta:meta])* $vis:vis fn $name:ident = $body:ident($($arg:ident: $ty:ty),* $(,)?)) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx512f") {
                    #[target_feature(enable = "avx512f")]
                    unsafe fn wide($($arg: $ty),*) {
                        $body($($arg),*)
                    }
                    // SAFETY: the CPU has AVX-512F, checked just above.
                    unsafe { wide($($arg),*) };
                    return;
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    #[target_feature(enable = "avx2")]
                    unsafe fn avx2($($arg: $ty),*) {
                        $body($($arg),*)
                    }
                    // SAFETY: the CPU has AVX2, checked just above.
                    unsafe { avx2($($arg),*) };
                    return;
                }
            }
            $body($($arg),*)
        }
    };
}
pub(crate) use with_simd;

/// `eˣ` in `f32` from plain arithmetic (Cephes' `expf`: `x = n ln 2 + r` with `n` rounded
/// to nearest by adding and subtracting 1.5·2²³, `ln 2` in two parts, a degree-6
/// polynomial for `eʳ` on `|r| ≤ ln 2 / 2`, and `2ⁿ` as two powers of two built from their
/// exponent bits, so that results below `f32::MIN_POSITIVE` come out subnormal): within 2
/// ulp of the exact value, 0 below −103.9, at most `f32::MAX`'s neighbourhood above 88.7,
/// NaN kept. Unlike libm's `expf` (whose build, with FMA or without, the C library picks per
/// machine) it is the same on every CPU, and loops over it vectorise ([`exp_in_place`]).
#[inline(always)]
#[allow(clippy::excessive_precision)] // Cephes' coefficients as published.
pub fn exp(x: f32) -> f32 {
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2²³
    const LOW: f32 = -103.972_08;
    let below = x < LOW;
    let x = x.clamp(LOW, 88.722_83);
    let t = x * std::f32::consts::LOG2_E + ROUND;
    let n = t - ROUND;
    let r = x - n * 0.693_359_375 - n * -2.121_944_4e-4;
    let mut p = 1.987_569_15e-4f32;
    p = p * r + 1.398_199_950_7e-3;
    p = p * r + 8.333_451_907_3e-3;
    p = p * r + 4.166_579_589_4e-2;
    p = p * r + 1.666_666_545_9e-1;
    p = p * r + 5.000_000_120_1e-1;
    let e = p * (r * r) + r + 1.0;
    // 2ⁿ = 2^k₁ · 2^k₂ with k₁ = ⌊n/2⌋, both within the normal exponents for n ∈ [−150, 128].
    let k = (t.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let (k1, k2) = (k >> 1, k - (k >> 1));
    let pow2 = |k: i32| f32::from_bits(((k + 127) as u32) << 23);
    let y = e * pow2(k1) * pow2(k2);
    if below { 0.0 } else { y }
}

with_simd! {
    /// [`exp`] of every element of `v`, in place (AVX-512 or AVX2 copies where the CPU has
    /// them; the same bits).
    pub fn exp_in_place = exp_each(v: &mut [f32])
}

/// [`exp_in_place`]'s loop.
#[inline(always)]
fn exp_each(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = exp(*x));
}

with_simd! {
    /// [`tanh`] of every element of `h`, in place, 16 lanes wide on CPUs with AVX-512 and 8
    /// with AVX2 (`with_simd`; the same bits as the scalar function).
    pub fn tanh_in_place = tanh_each(h: &mut [f32])
}

/// [`tanh_in_place`]'s loop.
#[inline(always)]
fn tanh_each(h: &mut [f32]) {
    h.iter_mut().for_each(|v| *v = tanh(*v));
}

pub use crate::matmul::{PARALLEL_MACS, gemm};

/// The buffer length from which element-wise updates (Adam, the targets' soft update) use
/// every thread of the pool, in chunks of 16,384: the Table-2 layers (half a
/// million weights), not the 64-unit ones.
pub const PARALLEL_ELEMENTS: usize = 1 << 16;

/// See [`PARALLEL_ELEMENTS`].
const ELEMENT_CHUNK: usize = 1 << 14;

/// Whether an element-wise update of `len` weights is split over the pool's threads.
fn split_elementwise(len: usize) -> bool {
    len >= PARALLEL_ELEMENTS && rayon::current_num_threads() > 1
}

/// `target ← σ·online + (1 − σ)·target`, element by element (Eq. 14's soft update), on every
/// thread of the pool for big buffers ([`PARALLEL_ELEMENTS`]); the same bits either way.
pub fn soft_update(target: &mut [f32], online: &[f32], sigma: f64) {
    let (s, k) = (sigma as f32, (1.0 - sigma) as f32);
    let blend = |t: &mut [f32], o: &[f32]| {
        for (t, &o) in t.iter_mut().zip(o) {
            *t = o * s + *t * k;
        }
    };
    if split_elementwise(target.len()) {
        target
            .par_chunks_mut(ELEMENT_CHUNK)
            .zip(online.par_chunks(ELEMENT_CHUNK))
            .for_each(|(t, o)| blend(t, o));
    } else {
        blend(target, online);
    }
}

/// A multilayer perceptron on the host (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct HostMlp {
    sizes: Vec<usize>,
    activation: Activation,
    /// Parameters in layer order: weight `[in, out]` then bias `[out]`, alternating.
    params: Vec<Vec<f32>>,
}

/// The activations of one forward pass, kept for the backward pass (reused across calls).
#[derive(Clone, Debug, Default)]
pub struct Tape {
    rows: usize,
    /// `acts[0]` the input, `acts[l + 1]` the output of layer `l` (after its activation for
    /// hidden layers).
    acts: Vec<Vec<f32>>,
    /// Scratch for `∂Z` and `∂A`.
    dz: Vec<f32>,
    da: Vec<f32>,
}

impl Tape {
    /// The network's output of the last forward pass, `[rows, out]`.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map_or(&[], Vec::as_slice)
    }
}

impl HostMlp {
    /// A new network drawn from `rng` ([`init_host`]).
    pub fn new(sizes: &[usize], activation: Activation, init: Init, rng: &mut ChaCha8Rng) -> Self {
        Self::from_host(sizes, activation, init_host(sizes, init, rng))
    }

    /// A network from parameters in [`HostMlp::params`] order.
    pub fn from_host(sizes: &[usize], activation: Activation, params: Vec<Vec<f32>>) -> Self {
        assert!(sizes.len() >= 2, "an MLP needs an input and an output size");
        let shapes = Self::shapes_of(sizes);
        assert_eq!(params.len(), shapes.len(), "parameter count mismatch");
        for (p, [r, c]) in params.iter().zip(&shapes) {
            assert_eq!(p.len(), r * c, "parameter size mismatch");
        }
        Self {
            sizes: sizes.to_vec(),
            activation,
            params,
        }
    }

    /// The `[rows, cols]` shape of every parameter, in order (biases `[1, out]`).
    pub fn shapes_of(sizes: &[usize]) -> Vec<[usize; 2]> {
        sizes
            .windows(2)
            .flat_map(|p| [[p[0], p[1]], [1, p[1]]])
            .collect()
    }

    /// Layer sizes `[in, …, out]`.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The hidden layers' nonlinearity.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output width.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// The parameters in order.
    pub fn params(&self) -> &[Vec<f32>] {
        &self.params
    }

    /// The parameters, mutably (for optimisers).
    pub fn params_mut(&mut self) -> &mut [Vec<f32>] {
        &mut self.params
    }

    /// Replaces the parameters (in [`HostMlp::params`] order and shapes).
    pub fn set_params(&mut self, params: Vec<Vec<f32>>) {
        assert_eq!(params.len(), self.params.len(), "parameter count mismatch");
        for (p, new) in self.params.iter_mut().zip(params) {
            assert_eq!(p.len(), new.len(), "parameter size mismatch");
            *p = new;
        }
    }

    /// Parameter names in order: `l0.w`, `l0.b`, `l1.w`, …
    pub fn param_names(&self) -> Vec<String> {
        Self::names_of(&self.sizes)
    }

    /// The parameter names of a network of layer sizes `sizes` ([`HostMlp::param_names`]).
    pub fn names_of(sizes: &[usize]) -> Vec<String> {
        (0..sizes.len() - 1)
            .flat_map(|i| [format!("l{i}.w"), format!("l{i}.b")])
            .collect()
    }

    /// Zero gradients shaped like the parameters.
    pub fn zero_grads(&self) -> Vec<Vec<f32>> {
        self.params.iter().map(|p| vec![0.0; p.len()]).collect()
    }

    /// The forward pass on `rows` input rows `x` (`[rows, in]`), keeping what the backward
    /// pass needs in `tape`; returns the output `[rows, out]`.
    pub fn forward<'t>(&self, x: &[f32], rows: usize, tape: &'t mut Tape) -> &'t [f32] {
        let layers = self.sizes.len() - 1;
        assert_eq!(x.len(), rows * self.sizes[0], "input is not [rows, in]");
        tape.rows = rows;
        tape.acts.resize_with(layers + 1, Vec::new);
        tape.acts[0].clear();
        tape.acts[0].extend_from_slice(x);
        for l in 0..layers {
            let (fi, fo) = (self.sizes[l], self.sizes[l + 1]);
            let (done, rest) = tape.acts.split_at_mut(l + 1);
            let (a, h) = (&done[l], &mut rest[0]);
            h.resize(rows * fo, 0.0);
            let b = &self.params[2 * l + 1];
            for row in h.chunks_exact_mut(fo) {
                row.copy_from_slice(b);
            }
            gemm(rows, fi, fo, a, false, &self.params[2 * l], false, 1.0, h);
            if l + 1 < layers {
                match self.activation {
                    Activation::Relu => h.iter_mut().for_each(|v| *v = v.max(0.0)),
                    Activation::Tanh => tanh_in_place(h),
                }
            }
        }
        tape.output()
    }

    /// The output for `rows` rows of `x`, without keeping a tape.
    pub fn predict(&self, x: &[f32], rows: usize) -> Vec<f32> {
        let mut tape = Tape::default();
        self.forward(x, rows, &mut tape);
        tape.acts.pop().unwrap_or_default()
    }

    /// The backward pass of the last [`HostMlp::forward`] on `tape`: with `dout = ∂L/∂output`
    /// (`[rows, out]`) writes `∂L/∂θ` into `grads` (parameter order, overwritten).
    pub fn backward(&self, tape: &mut Tape, dout: &[f32], grads: &mut [Vec<f32>]) {
        self.backward_impl(tape, dout, Some(grads), None);
    }

    /// [`HostMlp::backward`] that also returns `∂L/∂input` (`[rows, in]`), for a network
    /// whose input comes from another one (a GRU's state).
    pub fn backward_to_input(
        &self,
        tape: &mut Tape,
        dout: &[f32],
        grads: &mut [Vec<f32>],
    ) -> Vec<f32> {
        self.backward_impl(tape, dout, Some(grads), Some(0..self.input_dim()));
        std::mem::take(&mut tape.dz)
    }

    /// `∂L/∂input` of the last [`HostMlp::forward`] on `tape` for the input columns `cols`
    /// only (`[rows, cols.len()]`), with `dout = ∂L/∂output`, and no parameter gradient: a
    /// frozen critic's `∂Q/∂A` in the actor losses of DDPG (Eq. 17) and SAC, where the
    /// action is the last columns of the critic's input. Its first layer's product is then
    /// `∂Z W[cols]ᵀ` instead of `∂Z Wᵀ`, and no `∂W` is formed: at Table-2 size a fifth of a
    /// SAC update's arithmetic.
    pub fn input_gradient(&self, tape: &mut Tape, dout: &[f32], cols: Range<usize>) -> Vec<f32> {
        assert!(cols.end <= self.input_dim(), "columns outside the input");
        self.backward_impl(tape, dout, None, Some(cols));
        std::mem::take(&mut tape.dz)
    }

    /// The backward pass: parameter gradients into `grads` when given, and `∂L/∂input` for
    /// the input columns `input` (left in `tape.dz`) when given. (An AVX-512 copy of it, as
    /// for [`tanh_in_place`], measured no faster.)
    fn backward_impl(
        &self,
        tape: &mut Tape,
        dout: &[f32],
        mut grads: Option<&mut [Vec<f32>]>,
        input: Option<Range<usize>>,
    ) {
        let layers = self.sizes.len() - 1;
        let rows = tape.rows;
        assert_eq!(
            dout.len(),
            rows * self.output_dim(),
            "dout is not [rows, out]"
        );
        if let Some(g) = &grads {
            assert_eq!(g.len(), self.params.len());
        }
        let Tape { acts, dz, da, .. } = tape;
        dz.clear();
        dz.extend_from_slice(dout);
        for l in (0..layers).rev() {
            let (fi, fo) = (self.sizes[l], self.sizes[l + 1]);
            if l + 1 < layers {
                // ∂Z = ∂H ⊙ act′(Z), from the stored H.
                let h = &acts[l + 1];
                match self.activation {
                    Activation::Relu => dz
                        .iter_mut()
                        .zip(h)
                        .for_each(|(d, &h)| *d = if h > 0.0 { *d } else { 0.0 }),
                    Activation::Tanh => dz.iter_mut().zip(h).for_each(|(d, &h)| *d *= 1.0 - h * h),
                }
            }
            if let Some(grads) = grads.as_deref_mut() {
                // ∂W = Aᵀ ∂Z  ([fi, rows] × [rows, fo]).
                gemm(
                    fi,
                    rows,
                    fo,
                    &acts[l],
                    true,
                    dz,
                    false,
                    0.0,
                    &mut grads[2 * l],
                );
                // ∂b = column sums of ∂Z.
                let db = &mut grads[2 * l + 1];
                db.iter_mut().for_each(|x| *x = 0.0);
                for row in dz.chunks_exact(fo) {
                    db.iter_mut().zip(row).for_each(|(s, &d)| *s += d);
                }
            }
            // ∂A = ∂Z Wᵀ  ([rows, fo] × [fo, fi]); of the first layer only the wanted
            // columns, ∂Z W[cols]ᵀ.
            let cols = match (l, &input) {
                (0, None) => break,
                (0, Some(cols)) => cols.clone(),
                _ => 0..fi,
            };
            let w = &self.params[2 * l][cols.start * fo..cols.end * fo];
            da.resize(rows * cols.len(), 0.0);
            gemm(rows, fo, cols.len(), dz, false, w, true, 0.0, da);
            std::mem::swap(dz, da);
        }
    }

    /// Stores the parameters as `{name}.{param}` (`{name}.l0.w`, `{name}.l0.b`, …).
    pub fn save(&self, t: &mut TensorMap, name: &str) {
        for ((p, [r, c]), data) in self
            .param_names()
            .iter()
            .zip(Self::shapes_of(&self.sizes))
            .zip(&self.params)
        {
            t.insert(format!("{name}.{p}"), vec![r, c], data.clone());
        }
    }

    /// Loads the parameters saved by [`HostMlp::save`] under `name`, checking every shape.
    pub fn load(&mut self, t: &mut TensorMap, name: &str) -> Result<(), NnError> {
        let shapes = Self::shapes_of(&self.sizes);
        for (i, p) in self.param_names().iter().enumerate() {
            self.params[i] = take_shaped(t, &format!("{name}.{p}"), &shapes[i])?;
        }
        Ok(())
    }
}

/// Stores `net` and its Adam `opt` under `name` ([`HostMlp::save`], [`HostAdam::save`]): the
/// checkpoint of one trained network of an off-policy learner.
pub fn save_with_adam(t: &mut TensorMap, name: &str, net: &HostMlp, opt: &HostAdam) {
    net.save(t, name);
    opt.save(
        t,
        name,
        &net.param_names(),
        &HostMlp::shapes_of(net.sizes()),
    );
}

/// Loads into `net` what [`save_with_adam`] stored under `name`, and returns its Adam
/// (learning rate `lr`, `steps` steps taken), checking every shape.
pub fn load_with_adam(
    t: &mut TensorMap,
    name: &str,
    net: &mut HostMlp,
    lr: f64,
    steps: u64,
) -> Result<HostAdam, NnError> {
    net.load(t, name)?;
    let shapes = HostMlp::shapes_of(net.sizes());
    HostAdam::load(
        AdamConfig::with_lr(lr),
        steps,
        t,
        name,
        &net.param_names(),
        &shapes,
    )
}

/// Removes tensor `name` from `t`, with an error naming it and both shapes when its shape is
/// not `[rows, cols]` ([`TensorMap::take_shaped`]).
pub fn take_shaped(t: &mut TensorMap, name: &str, shape: &[usize; 2]) -> Result<Vec<f32>, NnError> {
    t.take_shaped(name, shape)
}

/// Adam over host parameter buffers, in `f32` (Kingma & Ba 2015 in PyTorch's form; see
/// [`crate::optim`]).
#[derive(Clone, Debug, PartialEq)]
pub struct HostAdam {
    /// Hyper-parameters.
    pub config: AdamConfig,
    /// Steps taken.
    pub t: u64,
    m: Vec<Vec<f32>>,
    v: Vec<Vec<f32>>,
}

impl HostAdam {
    /// Zero moments for parameters shaped like `params`.
    pub fn new(config: AdamConfig, params: &[Vec<f32>]) -> Self {
        let zeros = || params.iter().map(|p| vec![0.0; p.len()]).collect();
        Self {
            config,
            t: 0,
            m: zeros(),
            v: zeros(),
        }
    }

    /// One step of `params` along `grads` with learning rate `lr` (the configured one unless
    /// a schedule overrides it).
    pub fn step_with_lr(&mut self, params: &mut [&mut [f32]], grads: &[Vec<f32>], lr: f64) {
        self.t += 1;
        let AdamConfig {
            beta1, beta2, eps, ..
        } = self.config;
        let bc1 = 1.0 - beta1.powf(self.t as f64);
        let bc2 = 1.0 - beta2.powf(self.t as f64);
        let (b1, b2) = (beta1 as f32, beta2 as f32);
        let (c1, c2) = ((1.0 - beta1) as f32, (1.0 - beta2) as f32);
        let (inv_bc2, eps, step) = ((1.0 / bc2) as f32, eps as f32, (lr / bc1) as f32);
        assert_eq!(params.len(), grads.len(), "one gradient per parameter");
        let k = AdamCoefficients {
            b1,
            b2,
            c1,
            c2,
            inv_bc2,
            eps,
            step,
        };
        for (((p, g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            if split_elementwise(p.len()) {
                // Element by element, so the same bits in any split.
                p.par_chunks_mut(ELEMENT_CHUNK)
                    .zip(g.par_chunks(ELEMENT_CHUNK))
                    .zip(m.par_chunks_mut(ELEMENT_CHUNK))
                    .zip(v.par_chunks_mut(ELEMENT_CHUNK))
                    .for_each(|(((p, g), m), v)| adam_update(p, g, m, v, &k));
            } else {
                adam_update(p, g, m, v, &k);
            }
        }
    }

    /// One step with the configured learning rate.
    pub fn step(&mut self, params: &mut [&mut [f32]], grads: &[Vec<f32>]) {
        self.step_with_lr(params, grads, self.config.lr);
    }

    /// The state `(t, m, v)`: steps taken and the moments in parameter order (for a file
    /// format that stores them itself, as the grid model does).
    pub fn moments(&self) -> (u64, &[Vec<f32>], &[Vec<f32>]) {
        (self.t, &self.m, &self.v)
    }

    /// Adam resumed from [`HostAdam::moments`], checked against the parameters' lengths.
    pub fn from_moments(
        config: AdamConfig,
        params: &[Vec<f32>],
        t: u64,
        m: Vec<Vec<f32>>,
        v: Vec<Vec<f32>>,
    ) -> Result<Self, NnError> {
        let fits = |x: &[Vec<f32>]| {
            x.len() == params.len() && x.iter().zip(params).all(|(a, p)| a.len() == p.len())
        };
        if !fits(&m) || !fits(&v) {
            return Err(NnError::Tensors(
                "Adam moments do not match the parameters' shapes".into(),
            ));
        }
        Ok(Self { config, t, m, v })
    }

    /// Stores the moments as `{name}.{param}.adam_m` / `.adam_v` for parameters `names` of
    /// shapes `shapes`.
    pub fn save(&self, t: &mut TensorMap, name: &str, names: &[String], shapes: &[[usize; 2]]) {
        for (((p, s), m), v) in names.iter().zip(shapes).zip(&self.m).zip(&self.v) {
            t.insert(format!("{name}.{p}.adam_m"), s.to_vec(), m.clone());
            t.insert(format!("{name}.{p}.adam_v"), s.to_vec(), v.clone());
        }
    }

    /// Restores moments saved by [`HostAdam::save`] after `steps` steps, checking shapes.
    pub fn load(
        config: AdamConfig,
        steps: u64,
        t: &mut TensorMap,
        name: &str,
        names: &[String],
        shapes: &[[usize; 2]],
    ) -> Result<Self, NnError> {
        let mut m = Vec::with_capacity(names.len());
        let mut v = Vec::with_capacity(names.len());
        for (p, s) in names.iter().zip(shapes) {
            m.push(take_shaped(t, &format!("{name}.{p}.adam_m"), s)?);
            v.push(take_shaped(t, &format!("{name}.{p}.adam_v"), s)?);
        }
        Ok(Self {
            config,
            t: steps,
            m,
            v,
        })
    }
}

/// The per-step constants of [`HostAdam::step_with_lr`].
struct AdamCoefficients {
    b1: f32,
    b2: f32,
    c1: f32,
    c2: f32,
    inv_bc2: f32,
    eps: f32,
    step: f32,
}

/// Adam on one parameter buffer: equal lengths and indexed, so the loop vectorises
/// (square roots and divisions included). An AVX2 copy (session 6) and an AVX-512 one
/// chosen at run time as for [`tanh_in_place`] (session 7) measured no faster.
fn adam_update(p: &mut [f32], g: &[f32], m: &mut [f32], v: &mut [f32], k: &AdamCoefficients) {
    let n = p.len();
    let (g, m, v) = (&g[..n], &mut m[..n], &mut v[..n]);
    for i in 0..n {
        let gi = g[i];
        let mi = m[i] * k.b1 + gi * k.c1;
        let vi = v[i] * k.b2 + gi * gi * k.c2;
        // Moments below f32's smallest normal are flushed to zero: subnormal arithmetic
        // costs ~100 cycles an operation, and dead ReLU units' moments decay into it.
        m[i] = if mi.abs() < f32::MIN_POSITIVE {
            0.0
        } else {
            mi
        };
        v[i] = if vi < f32::MIN_POSITIVE { 0.0 } else { vi };
        p[i] -= m[i] / ((v[i] * k.inv_bc2).sqrt() + k.eps) * k.step;
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn tanh_is_within_a_few_ulp_of_the_exact_value() {
        let mut worst = 0.0f64;
        for i in -200_000..=200_000 {
            let x = i as f32 * 1e-4;
            let exact = f64::from(x).tanh();
            let err = (f64::from(super::tanh(x)) - exact).abs();
            worst = worst.max(err / exact.abs().max(1e-30) * f64::from(1u32 << 23));
        }
        assert!(worst < 8.0, "worst relative error {worst} ulp");
        assert_eq!(super::tanh(30.0), 1.0);
        assert_eq!(super::tanh(-30.0), -1.0);
        assert_eq!(super::tanh(0.0), 0.0);
        assert!(super::tanh(f32::NAN).is_nan());
    }

    /// The vector loop (AVX-512 where the CPU has it) gives the scalar function's bits, on
    /// every kind of value and a length that is no multiple of the vector width.
    #[test]
    fn tanh_in_place_is_the_scalar_tanh_bit_for_bit() {
        let mut xs: Vec<f32> = (-40_000..=40_003).map(|i| i as f32 * 2.5e-4).collect();
        xs.extend([
            f32::NAN,
            f32::INFINITY,
            -f32::INFINITY,
            3e-4,
            -3e-4,
            0.0,
            -0.0,
            1e30,
        ]);
        let mut ys = xs.clone();
        super::tanh_in_place(&mut ys);
        for (x, y) in xs.iter().zip(&ys) {
            assert_eq!(super::tanh(*x).to_bits(), y.to_bits(), "tanh({x})");
        }
    }

    use super::*;
    use crate::gradcheck::{assert_gradients_close, central_differences, mlp_forward, widen};
    use rand::{Rng, SeedableRng};

    fn close(a: &[f32], b: &[f32], tol: f32, what: &str) {
        assert_eq!(a.len(), b.len(), "{what}");
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                (x - y).abs() <= tol * (1.0 + y.abs()),
                "{what}[{i}]: {x} vs {y}"
            );
        }
    }

    /// The host forward pass equals the `f64` one and every gradient equals central
    /// differences of the same loss `Σ c ⊙ y` in `f64` (to 10⁻⁴), for both activations and a
    /// deep and a wide shape.
    #[test]
    fn host_gradients_match_central_differences() {
        for act in [Activation::Tanh, Activation::Relu] {
            for sizes in [vec![5, 16, 16, 3], vec![7, 33, 1]] {
                let mut rng = ChaCha8Rng::seed_from_u64(4);
                let init = Init::Orthogonal { output_gain: 0.5 };
                let host = HostMlp::new(&sizes, act, init, &mut rng);
                let rows = 9;
                let (fi, fo) = (sizes[0], *sizes.last().unwrap());
                let x: Vec<f32> = (0..rows * fi)
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect();
                let c: Vec<f32> = (0..rows * fo)
                    .map(|_| rng.random_range(-1.0..1.0))
                    .collect();
                let (x64, c64) = (crate::gradcheck::widen1(&x), crate::gradcheck::widen1(&c));
                let mut tape = Tape::default();
                let y = host.forward(&x, rows, &mut tape).to_vec();
                let y64 = mlp_forward(&host, &widen(host.params()), &x64, rows);
                let y64: Vec<f32> = y64.iter().map(|&v| v as f32).collect();
                close(&y, &y64, 1e-5, "forward");
                let want = central_differences(&widen(host.params()), 1e-6, |p| {
                    let y = mlp_forward(&host, p, &x64, rows);
                    y.iter().zip(&c64).map(|(a, b)| a * b).sum()
                });
                let mut got = host.zero_grads();
                host.backward(&mut tape, &c, &mut got);
                assert_gradients_close(&got, &want, 1e-4, &format!("{act:?} {sizes:?}"));
            }
        }
    }

    /// The action gradient alone equals those columns of the full input gradient, and
    /// leaves no parameter gradient behind.
    #[test]
    fn input_gradient_is_the_wanted_columns_of_the_full_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for sizes in [vec![6, 12, 10, 1], vec![6, 20, 1]] {
            let net = HostMlp::new(&sizes, Activation::Relu, Init::Uniform, &mut rng);
            let rows = 5;
            let x: Vec<f32> = (0..rows * 6).map(|_| rng.random_range(-2.0..2.0)).collect();
            let dout: Vec<f32> = (0..rows).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut tape = Tape::default();
            net.forward(&x, rows, &mut tape);
            let mut grads = net.zero_grads();
            let full = net.backward_to_input(&mut tape, &dout, &mut grads);
            net.forward(&x, rows, &mut tape);
            let part = net.input_gradient(&mut tape, &dout, 4..6);
            let want: Vec<f32> = full.chunks_exact(6).flat_map(|r| r[4..].to_vec()).collect();
            close(&part, &want, 1e-6, "action columns");
        }
    }

    /// The products the learners run, above and below [`PARALLEL_MACS`], give the same bits
    /// in a pool of one thread and of two.
    #[test]
    fn host_gemm_is_the_same_on_one_and_two_threads() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let shapes = [
            (128, 520, 1024, false, false),
            (520, 128, 1024, true, false),
            (128, 1024, 520, false, true),
            (128, 1024, 1, false, false),
            (256, 518, 64, false, false),
            (128, 64, 64, false, false),
        ];
        for (m, k, n, a_t, b_t) in shapes {
            let a: Vec<f32> = (0..m * k).map(|_| rng.random_range(-1.0..1.0)).collect();
            let b: Vec<f32> = (0..k * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let product = |threads: usize| {
                crate::with_threads(threads, || {
                    let mut c = vec![0.5f32; m * n];
                    gemm(m, k, n, &a, a_t, &b, b_t, 1.0, &mut c);
                    c
                })
            };
            let (one, two) = (product(1), product(2));
            assert!(
                one.iter()
                    .zip(&two)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{m}×{k}×{n} differs between one and two threads"
            );
        }
    }

    /// Host Adam takes the steps of Kingma & Ba's algorithm in PyTorch's form, written out
    /// in `f64` (`θ ← θ − lr · m̂ / (√v̂ + ε)`), on five random gradients.
    #[test]
    fn host_adam_takes_the_textbook_steps() {
        let sizes = [3, 4, 2];
        let mut host = HostMlp::new(
            &sizes,
            Activation::Relu,
            Init::Uniform,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let cfg = AdamConfig::with_lr(1e-2);
        let mut host_adam = HostAdam::new(cfg, host.params());
        let mut theta = widen(host.params());
        let mut m: Vec<Vec<f64>> = theta.iter().map(|p| vec![0.0; p.len()]).collect();
        let mut v = m.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        for t in 1..=5 {
            let g: Vec<Vec<f32>> = host
                .params()
                .iter()
                .map(|p| p.iter().map(|_| rng.random_range(-1.0..1.0)).collect())
                .collect();
            let mut params: Vec<&mut [f32]> = host
                .params_mut()
                .iter_mut()
                .map(Vec::as_mut_slice)
                .collect();
            host_adam.step(&mut params, &g);
            let (c1, c2) = (1.0 - cfg.beta1.powi(t), 1.0 - cfg.beta2.powi(t));
            for p in 0..theta.len() {
                for i in 0..theta[p].len() {
                    let gi = f64::from(g[p][i]);
                    m[p][i] = cfg.beta1 * m[p][i] + (1.0 - cfg.beta1) * gi;
                    v[p][i] = cfg.beta2 * v[p][i] + (1.0 - cfg.beta2) * gi * gi;
                    theta[p][i] -= cfg.lr * (m[p][i] / c1) / ((v[p][i] / c2).sqrt() + cfg.eps);
                }
            }
        }
        for (h, b) in host.params().iter().zip(&theta) {
            let b: Vec<f32> = b.iter().map(|&x| x as f32).collect();
            close(h, &b, 1e-6, "adam");
        }
    }

    #[test]
    fn a_checkpoint_of_other_sizes_is_refused_by_name() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let small = HostMlp::new(&[3, 8, 2], Activation::Tanh, Init::Uniform, &mut rng);
        let mut big = HostMlp::new(&[3, 16, 2], Activation::Tanh, Init::Uniform, &mut rng);
        let mut t = TensorMap::default();
        small.save(&mut t, "actor");
        let e = big.load(&mut t, "actor").unwrap_err().to_string();
        assert!(
            e.contains("actor.l0.w") && e.contains("[3, 8]") && e.contains("[3, 16]"),
            "{e}"
        );
        let mut t = TensorMap::default();
        let e = big.load(&mut t, "actor").unwrap_err().to_string();
        assert!(e.contains("missing"), "{e}");
    }
}

#[cfg(test)]
mod exp_tests {
    use super::{exp, exp_in_place};

    /// Within 2 ulp of `f64`'s `exp` over the range that does not underflow, exact at 0,
    /// 0 far below, no overflow to infinity, NaN kept; the vectorised copy gives the same bits.
    #[test]
    fn exp_is_within_two_ulp_and_the_same_in_every_copy() {
        let mut worst = 0.0f64;
        let mut xs = Vec::new();
        let mut x = -87.0f32;
        while x < 88.0 {
            xs.push(x);
            x += 0.000_731;
        }
        for &x in &xs {
            let want = f64::from(x).exp();
            let got = f64::from(exp(x));
            let ulp = f64::from(f32::EPSILON) * want.abs().max(f64::from(f32::MIN_POSITIVE));
            worst = worst.max((got - want).abs() / ulp);
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-200.0), 0.0);
        assert_eq!(exp(f32::NEG_INFINITY), 0.0);
        assert!(exp(200.0).is_finite() && exp(200.0) > 1e38);
        assert!(exp(f32::NAN).is_nan());
        let mut v = xs.clone();
        exp_in_place(&mut v);
        assert!(
            v.iter()
                .zip(&xs)
                .all(|(a, &x)| a.to_bits() == exp(x).to_bits())
        );
    }
}
