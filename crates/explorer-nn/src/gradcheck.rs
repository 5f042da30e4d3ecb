//! Gradients checked, not trusted: the tools every written-out backward pass of the project
//! is tested with (issue 23 item 2).
//!
//! A test writes the loss a second time, in `f64` and in the plainest form (loops over rows,
//! [`mlp_forward`] for the networks, nothing shared with the code under test but the
//! parameters), and compares the host's `f32` gradient with [`central_differences`] of that
//! loss: `∂L/∂θᵢ ≈ (L(θ + h eᵢ) − L(θ − h eᵢ)) / 2h`, whose error at `h = 10⁻⁶` in `f64` is
//! about `10⁻¹⁰` — far below the `f32` rounding of the gradient being checked, and far below
//! any mistake in a chain rule. A new learner checks its losses the same way.

use crate::host::HostMlp;
use crate::init::Activation;

/// `f32` parameters widened to `f64`, in the same order and shapes.
pub fn widen(params: &[Vec<f32>]) -> Vec<Vec<f64>> {
    params
        .iter()
        .map(|p| p.iter().map(|&v| f64::from(v)).collect())
        .collect()
}

/// A flat `f32` vector widened to `f64`.
pub fn widen1(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| f64::from(x)).collect()
}

/// The central-difference gradient of `loss` at `params`, one entry per parameter, step `h`
/// (`10⁻⁶` suits losses of order one).
pub fn central_differences(
    params: &[Vec<f64>],
    h: f64,
    mut loss: impl FnMut(&[Vec<f64>]) -> f64,
) -> Vec<Vec<f64>> {
    let mut at = params.to_vec();
    let mut grads = Vec::with_capacity(params.len());
    for p in 0..params.len() {
        let mut g = Vec::with_capacity(params[p].len());
        for i in 0..params[p].len() {
            let x = params[p][i];
            at[p][i] = x + h;
            let plus = loss(&at);
            at[p][i] = x - h;
            let minus = loss(&at);
            at[p][i] = x;
            g.push((plus - minus) / (2.0 * h));
        }
        grads.push(g);
    }
    grads
}

/// Asserts every `got[p][i]` is within `tol · (1 + |want[p][i]|)` of `want[p][i]`, naming
/// the first that is not (`what`, the parameter and the index).
pub fn assert_gradients_close(got: &[Vec<f32>], want: &[Vec<f64>], tol: f64, what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: parameter count");
    for (p, (g, w)) in got.iter().zip(want).enumerate() {
        assert_eq!(g.len(), w.len(), "{what}: size of parameter {p}");
        for (i, (&a, &b)) in g.iter().zip(w).enumerate() {
            assert!(
                (f64::from(a) - b).abs() <= tol * (1.0 + b.abs()),
                "{what}: parameter {p}[{i}]: written-out {a} vs finite differences {b}"
            );
        }
    }
}

/// `[rows, out]` = `x [rows, in] · w [in, out] + b [out]`, row-major.
pub fn affine(x: &[f64], rows: usize, w: &[f64], b: &[f64]) -> Vec<f64> {
    let out = b.len();
    let inp = w.len() / out;
    assert_eq!(x.len(), rows * inp, "input is not [rows, in]");
    let mut y = Vec::with_capacity(rows * out);
    for r in 0..rows {
        for j in 0..out {
            let mut s = b[j];
            for k in 0..inp {
                s += x[r * inp + k] * w[k * out + j];
            }
            y.push(s);
        }
    }
    y
}

/// The forward pass of the [`HostMlp`] `net`'s shape and activation in `f64`, on the
/// parameters `params` (in its order: weight `[in, out]`, bias `[out]`, per layer; the loss's
/// variable, so not `net`'s own), the activation on the hidden layers, a linear output.
pub fn mlp_forward(net: &HostMlp, params: &[Vec<f64>], x: &[f64], rows: usize) -> Vec<f64> {
    let (sizes, activation) = (net.sizes(), net.activation());
    let layers = sizes.len() - 1;
    assert_eq!(params.len(), 2 * layers, "parameter count");
    let mut a = x.to_vec();
    for l in 0..layers {
        a = affine(&a, rows, &params[2 * l], &params[2 * l + 1]);
        if l + 1 < layers {
            for v in &mut a {
                *v = match activation {
                    Activation::Relu => v.max(0.0),
                    Activation::Tanh => v.tanh(),
                };
            }
        }
    }
    a
}

/// Rows of `a [rows, wa]` and `b [rows, wb]` side by side: `[rows, wa + wb]`.
pub fn concat(a: &[f64], wa: usize, b: &[f64], wb: usize) -> Vec<f64> {
    let rows = a.len() / wa;
    assert_eq!(b.len(), rows * wb, "row counts differ");
    let mut out = Vec::with_capacity(rows * (wa + wb));
    for r in 0..rows {
        out.extend_from_slice(&a[r * wa..(r + 1) * wa]);
        out.extend_from_slice(&b[r * wb..(r + 1) * wb]);
    }
    out
}

/// `log N(a; μ, σ)` of a diagonal Gaussian, summed over one row's dimensions.
pub fn gaussian_log_density(mean: &[f64], log_std: &[f64], action: &[f64]) -> f64 {
    mean.iter()
        .zip(log_std)
        .zip(action)
        .map(|((m, s), a)| {
            let z = (a - m) / s.exp();
            -0.5 * z * z - s - 0.5 * (2.0 * std::f64::consts::PI).ln()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn central_differences_of_a_known_function() {
        // L = x² y + sin z: ∂L = (2xy, x², cos z).
        let p = vec![vec![1.5, -0.5], vec![0.3]];
        let g = central_differences(&p, 1e-6, |q| q[0][0] * q[0][0] * q[0][1] + q[1][0].sin());
        let want = [2.0 * 1.5 * -0.5, 1.5 * 1.5, 0.3f64.cos()];
        for (a, b) in g.concat().iter().zip(want) {
            assert!((a - b).abs() < 1e-8, "{a} vs {b}");
        }
    }

    #[test]
    #[should_panic(expected = "parameter 0[1]")]
    fn a_wrong_gradient_is_named() {
        assert_gradients_close(&[vec![1.0, 2.5]], &[vec![1.0, 2.0]], 1e-4, "probe");
    }
}
