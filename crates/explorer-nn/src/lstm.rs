//! A long short-term memory layer (Hochreiter & Schmidhuber 1997, PyTorch's form) on the
//! host, with backpropagation through time over a batch of sequences: the path integrator of
//! the grid-cell network (the paper's §3.2, after Banino et al. 2018).
//!
//! With input `x_t`, previous state `(h, c)` and the gates stacked input, forget, cell,
//! output (PyTorch's order), each `H` wide:
//!
//! ```text
//! a_t = x_t·W_ih + b + h_{t−1}·W_hh        i, f, o = σ(a_i, a_f, a_o),  g = tanh(a_g)
//! c_t = f ⊙ c_{t−1} + i ⊙ g                h_t = o ⊙ tanh(c_t)
//! ```
//!
//! Shapes are row-major and time-major: step `t` of the `B` sequences is rows `t·B .. (t+1)·B`
//! of `x [T·B, in]`; `W_ih [in, 4H]`, `W_hh [H, 4H]`, `b [4H]`. The backward pass runs from the
//! last step to the first, carrying `∂h` and `∂c`, and sums the weight gradients of all steps
//! in one product each. Every product is [`crate::matmul::gemm`]'s, so the result is the same
//! bits on any CPU and number of threads.

use crate::host::{gemm, tanh_in_place};

/// The gate nonlinearities in place on pre-activations `a` (rows of `[i, f, g, o]`, `H`
/// each): `σ` on the input, forget and output gates and `tanh` on the cell candidate, both
/// through [`crate::host::tanh`] (`σ(x) = (1 + tanh(x/2)) / 2`), vectorised, and the same in
/// training and inference.
pub fn gate_activations(a: &mut [f32], h: usize) {
    for row in a.chunks_exact_mut(4 * h) {
        let (ifg, o) = row.split_at_mut(3 * h);
        ifg[..2 * h]
            .iter_mut()
            .chain(o.iter_mut())
            .for_each(|v| *v *= 0.5);
    }
    tanh_in_place(a);
    for row in a.chunks_exact_mut(4 * h) {
        let (ifg, o) = row.split_at_mut(3 * h);
        ifg[..2 * h]
            .iter_mut()
            .chain(o.iter_mut())
            .for_each(|v| *v = 0.5 + 0.5 * *v);
    }
}

/// What the backward pass needs of a forward pass over `T × B` rows (its buffers are reused
/// by the next forward pass).
#[derive(Clone, Debug, Default)]
pub struct LstmTape {
    steps: usize,
    batch: usize,
    hidden: usize,
    /// The gates after their nonlinearities, `[T·B, 4H]`.
    gates: Vec<f32>,
    /// The cell states `c_t`, `[T·B, H]`.
    cell: Vec<f32>,
    /// `tanh(c_t)`, `[T·B, H]`.
    tanh_c: Vec<f32>,
    /// `h_0` then the outputs `h_1 … h_T`, `[(T + 1)·B, H]`.
    h: Vec<f32>,
    /// `c_0`, `[B, H]`.
    c0: Vec<f32>,
}

impl LstmTape {
    /// The outputs `h_1 … h_T`, `[T·B, H]` (time-major).
    pub fn outputs(&self) -> &[f32] {
        &self.h[self.batch * self.hidden..]
    }
}

/// The gradients of one backward pass: the weights' (written over), and what reached the
/// initial state.
#[derive(Clone, Debug, Default)]
pub struct LstmGrads {
    /// `∂L/∂W_ih`, `[in, 4H]`.
    pub w_ih: Vec<f32>,
    /// `∂L/∂b`, `[4H]`.
    pub b: Vec<f32>,
    /// `∂L/∂W_hh`, `[H, 4H]`.
    pub w_hh: Vec<f32>,
    /// `∂L/∂h_0`, `[B, H]`.
    pub h0: Vec<f32>,
    /// `∂L/∂c_0`, `[B, H]`.
    pub c0: Vec<f32>,
}

/// The layer's weights, borrowed: `W_ih [in, 4H]`, `W_hh [H, 4H]`, `b [4H]`.
#[derive(Clone, Copy, Debug)]
pub struct LstmWeights<'a> {
    /// Input weights.
    pub w_ih: &'a [f32],
    /// Recurrent weights.
    pub w_hh: &'a [f32],
    /// Bias (PyTorch's two biases summed).
    pub b: &'a [f32],
}

impl LstmWeights<'_> {
    /// Hidden units `H`.
    pub fn hidden(&self) -> usize {
        self.b.len() / 4
    }
}

/// The forward pass over `steps` steps of `batch` sequences `x [T·B, in]` from the states
/// `h0`, `c0` (`[B, H]` each), kept in `tape`; returns the outputs `[T·B, H]`.
pub fn forward<'t>(
    w: LstmWeights<'_>,
    x: &[f32],
    h0: &[f32],
    c0: &[f32],
    (steps, batch): (usize, usize),
    tape: &'t mut LstmTape,
) -> &'t [f32] {
    let h = w.hidden();
    let h4 = 4 * h;
    let rows = steps * batch;
    let input = w.w_ih.len() / h4;
    assert_eq!(x.len(), rows * input, "x is not [T·B, in]");
    assert_eq!(h0.len(), batch * h, "h0 is not [B, H]");
    assert_eq!(c0.len(), batch * h, "c0 is not [B, H]");
    tape.steps = steps;
    tape.batch = batch;
    tape.hidden = h;
    // The input products of every step at once, then the bias.
    tape.gates.resize(rows * h4, 0.0);
    gemm(
        rows,
        input,
        h4,
        x,
        false,
        w.w_ih,
        false,
        0.0,
        &mut tape.gates,
    );
    for row in tape.gates.chunks_exact_mut(h4) {
        for (v, b) in row.iter_mut().zip(w.b) {
            *v += b;
        }
    }
    tape.cell.resize(rows * h, 0.0);
    tape.tanh_c.resize(rows * h, 0.0);
    tape.h.resize((steps + 1) * batch * h, 0.0);
    tape.h[..batch * h].copy_from_slice(h0);
    tape.c0.clear();
    tape.c0.extend_from_slice(c0);
    for t in 0..steps {
        let (done, next) = tape.h.split_at_mut((t + 1) * batch * h);
        let prev_h = &done[t * batch * h..];
        let a = &mut tape.gates[t * batch * h4..(t + 1) * batch * h4];
        gemm(batch, h, h4, prev_h, false, w.w_hh, false, 1.0, a);
        gate_activations(a, h);
        let rows_t = t * batch * h..(t + 1) * batch * h;
        for r in 0..batch {
            let a = &a[r * h4..(r + 1) * h4];
            let row = (t * batch + r) * h;
            for k in 0..h {
                let prev_c = if t == 0 {
                    tape.c0[r * h + k]
                } else {
                    tape.cell[row - batch * h + k]
                };
                tape.cell[row + k] = a[h + k] * prev_c + a[k] * a[2 * h + k];
            }
        }
        tape.tanh_c[rows_t.clone()].copy_from_slice(&tape.cell[rows_t.clone()]);
        tanh_in_place(&mut tape.tanh_c[rows_t]);
        let out = &mut next[..batch * h];
        for r in 0..batch {
            let a = &a[r * h4..(r + 1) * h4];
            let row = (t * batch + r) * h;
            for k in 0..h {
                out[r * h + k] = a[3 * h + k] * tape.tanh_c[row + k];
            }
        }
    }
    tape.outputs()
}

/// Backpropagation through time of the last [`forward`] on `tape` (of the inputs `x`): with
/// `d_out = ∂L/∂h_t` (`[T·B, H]`) writes the weights' gradients and those of the initial
/// state into `grads`. `d_a` is scratch space (the gates' pre-activation gradients).
pub fn backward(
    w: LstmWeights<'_>,
    x: &[f32],
    tape: &LstmTape,
    d_out: &[f32],
    d_a: &mut Vec<f32>,
    grads: &mut LstmGrads,
) {
    let (steps, batch, h) = (tape.steps, tape.batch, tape.hidden);
    let h4 = 4 * h;
    let rows = steps * batch;
    let input = w.w_ih.len() / h4;
    assert_eq!(d_out.len(), rows * h, "d_out is not [T·B, H]");
    d_a.resize(rows * h4, 0.0);
    grads.h0.clear();
    grads.h0.resize(batch * h, 0.0);
    grads.c0.clear();
    grads.c0.resize(batch * h, 0.0);
    // `W_hhᵀ` (`[4H, H]`) once for every step's `∂h = ∂A W_hhᵀ`: a row-major operand
    // puts that product of a few rows on the kernel's wide tiles (the same chains).
    let mut w_hh_t = vec![0.0f32; h4 * h];
    for (j, row) in w.w_hh.chunks_exact(h4).enumerate() {
        for (p, &v) in row.iter().enumerate() {
            w_hh_t[p * h + j] = v;
        }
    }
    // From the last step to the first: the gate pre-activations' gradient of every step,
    // carrying ∂h (in `grads.h0`) and ∂c (in `grads.c0`) backwards.
    let (dh_next, dc_next) = (&mut grads.h0, &mut grads.c0);
    let bh = batch * h;
    for t in (0..steps).rev() {
        let prev_c = if t == 0 {
            &tape.c0[..bh]
        } else {
            &tape.cell[(t - 1) * bh..t * bh]
        };
        let da = &mut d_a[t * batch * h4..(t + 1) * batch * h4];
        gate_gradients(
            h,
            &tape.gates[t * batch * h4..(t + 1) * batch * h4],
            prev_c,
            &tape.tanh_c[t * bh..(t + 1) * bh],
            &d_out[t * bh..(t + 1) * bh],
            dh_next,
            dc_next,
            da,
        );
        gemm(batch, h4, h, da, false, &w_hh_t, false, 0.0, dh_next);
    }
    // The weights: ∂W_ih = Xᵀ·∂A, ∂b = Σ ∂A, ∂W_hh = H_prevᵀ·∂A (H_prev: h₀, then the
    // outputs of every step but the last, the first T·B rows of the tape's states).
    grads.w_ih.resize(input * h4, 0.0);
    gemm(input, rows, h4, x, true, d_a, false, 0.0, &mut grads.w_ih);
    grads.b.clear();
    grads.b.resize(h4, 0.0);
    for row in d_a.chunks_exact(h4) {
        for (o, d) in grads.b.iter_mut().zip(row) {
            *o += d;
        }
    }
    grads.w_hh.resize(h * h4, 0.0);
    gemm(
        h,
        rows,
        h4,
        &tape.h[..rows * h],
        true,
        d_a,
        false,
        0.0,
        &mut grads.w_hh,
    );
}

crate::host::with_simd! {
    /// One step of [`backward`]'s recursion for every row `r` of the batch: from the gates
    /// `a` (`[B, 4H]`, after their nonlinearities), the previous cell state, `tanh c_t`, the
    /// output's gradient and the `∂h`, `∂c` carried from step `t + 1` (`[B, H]` each), the
    /// gates' pre-activation gradients `da`, and `∂c` carried on (over `dc_next`; `dh_next`
    /// is the caller's to overwrite). Compiled for AVX-512 or AVX2 where the CPU has it (the
    /// same bits).
    #[allow(clippy::too_many_arguments)]
    fn gate_gradients = gate_gradients_each(
        h: usize,
        a: &[f32],
        prev_c: &[f32],
        tanh_c: &[f32],
        d_out: &[f32],
        dh_next: &[f32],
        dc_next: &mut [f32],
        da: &mut [f32],
    )
}

/// [`gate_gradients`]' loop.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gate_gradients_each(
    h: usize,
    a: &[f32],
    prev_c: &[f32],
    tanh_c: &[f32],
    d_out: &[f32],
    dh_next: &[f32],
    dc_next: &mut [f32],
    da: &mut [f32],
) {
    let rows = a
        .chunks_exact(4 * h)
        .zip(da.chunks_exact_mut(4 * h))
        .zip(prev_c.chunks_exact(h))
        .zip(tanh_c.chunks_exact(h))
        .zip(d_out.chunks_exact(h))
        .zip(dh_next.chunks_exact(h))
        .zip(dc_next.chunks_exact_mut(h));
    for ((((((a, da), prev_c), tanh_c), d_out), dh_next), dc_next) in rows {
        let (ai, rest) = a.split_at(h);
        let (af, rest) = rest.split_at(h);
        let (ag, ao) = rest.split_at(h);
        let (di, rest) = da.split_at_mut(h);
        let (df, rest) = rest.split_at_mut(h);
        let (dg, d_o) = rest.split_at_mut(h);
        for k in 0..h {
            let (i, f, g, o) = (ai[k], af[k], ag[k], ao[k]);
            let tc = tanh_c[k];
            let dh = d_out[k] + dh_next[k];
            let dc = dh * o * (1.0 - tc * tc) + dc_next[k];
            dc_next[k] = dc * f;
            di[k] = dc * g * i * (1.0 - i);
            df[k] = dc * prev_c[k] * f * (1.0 - f);
            dg[k] = dc * i * (1.0 - g * g);
            d_o[k] = dh * tc * o * (1.0 - o);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradcheck::{assert_gradients_close, central_differences, widen, widen1};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The LSTM of the module docs in `f64`, from the definitions: the outputs `h_1 … h_T`.
    fn lstm64(p: &[Vec<f64>], x: &[f64], steps: usize, batch: usize) -> Vec<f64> {
        let (w_ih, w_hh, b, h0, c0) = (&p[0], &p[1], &p[2], &p[3], &p[4]);
        let h = b.len() / 4;
        let input = w_ih.len() / (4 * h);
        let sigmoid = |v: f64| 1.0 / (1.0 + (-v).exp());
        let (mut hs, mut cs) = (h0.clone(), c0.clone());
        let mut out = Vec::new();
        for t in 0..steps {
            let mut next_h = vec![0.0; batch * h];
            for r in 0..batch {
                let xr = &x[(t * batch + r) * input..(t * batch + r + 1) * input];
                let z = |gate: usize, k: usize| {
                    let j = gate * h + k;
                    let mut s = b[j];
                    for (q, xq) in xr.iter().enumerate() {
                        s += xq * w_ih[q * 4 * h + j];
                    }
                    for q in 0..h {
                        s += hs[r * h + q] * w_hh[q * 4 * h + j];
                    }
                    s
                };
                for k in 0..h {
                    let (i, f, g, o) = (
                        sigmoid(z(0, k)),
                        sigmoid(z(1, k)),
                        z(2, k).tanh(),
                        sigmoid(z(3, k)),
                    );
                    cs[r * h + k] = f * cs[r * h + k] + i * g;
                    next_h[r * h + k] = o * cs[r * h + k].tanh();
                }
            }
            out.extend_from_slice(&next_h);
            hs = next_h;
        }
        out
    }

    /// `L = Σ c ⊙ h_t` over all steps; the weights' and the initial state's gradients
    /// against central differences of the `f64` LSTM.
    #[test]
    fn bptt_gradients_match_central_differences() {
        let (input, h, steps, batch) = (3, 4, 5, 2);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut draw =
            |n: usize, s: f32| -> Vec<f32> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let (w_ih, w_hh, b) = (
            draw(input * 4 * h, 0.6),
            draw(h * 4 * h, 0.6),
            draw(4 * h, 0.5),
        );
        let (h0, c0) = (draw(batch * h, 0.5), draw(batch * h, 0.5));
        let x = draw(steps * batch * input, 1.0);
        let c = draw(steps * batch * h, 1.0);
        let w = LstmWeights {
            w_ih: &w_ih,
            w_hh: &w_hh,
            b: &b,
        };
        let mut tape = LstmTape::default();
        let out = forward(w, &x, &h0, &c0, (steps, batch), &mut tape).to_vec();
        let params = widen(&[
            w_ih.clone(),
            w_hh.clone(),
            b.clone(),
            h0.clone(),
            c0.clone(),
        ]);
        let (x64, c64) = (widen1(&x), widen1(&c));
        let want_out = lstm64(&params, &x64, steps, batch);
        for (a, b) in out.iter().zip(&want_out) {
            assert!((f64::from(*a) - b).abs() < 1e-5, "forward: {a} vs {b}");
        }
        let (mut d_a, mut grads) = (Vec::new(), LstmGrads::default());
        backward(w, &x, &tape, &c, &mut d_a, &mut grads);
        let fd = central_differences(&params, 1e-6, |p| {
            lstm64(p, &x64, steps, batch)
                .iter()
                .zip(&c64)
                .map(|(a, b)| a * b)
                .sum()
        });
        let got = [grads.w_ih, grads.w_hh, grads.b, grads.h0, grads.c0];
        assert_gradients_close(&got, &fd, 1e-4, "lstm");
        // A second pass on the same tape buffers gives the same outputs.
        let again = forward(w, &x, &h0, &c0, (steps, batch), &mut tape).to_vec();
        assert_eq!(again, out);
    }
}
