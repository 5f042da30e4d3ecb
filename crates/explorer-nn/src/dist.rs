//! Policy heads on the host, one copy each: the diagonal Gaussian's log-density and entropy
//! (the on-policy learners) and the tanh-squashed Gaussian with its log-probability
//! correction (SAC, Eq. 22; DDPG's deterministic head is its `tanh` alone).
//!
//! All noise is passed in, drawn from the learner's own seeded generator, so no randomness
//! hides inside a head and a checkpoint can restore it exactly.

use crate::host::tanh;

/// `ln(2π)/2`.
pub const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// The entropy of a diagonal Gaussian with log standard deviations `log_std`, nats:
/// `Σ (log σ + 1/2 + ln(2π)/2)` (independent of the mean).
pub fn diagonal_gaussian_entropy(log_std: &[f64]) -> f64 {
    log_std.iter().map(|s| s + 0.5 + HALF_LN_2PI).sum()
}

/// `log N(a; μ, diag σ²)` of one row, summed over the action dimension, in `f64`.
pub fn gaussian_log_density(mean: &[f32], log_std: &[f32], action: &[f32]) -> f64 {
    mean.iter()
        .zip(log_std)
        .zip(action)
        .map(|((&m, &s), &a)| {
            let s = f64::from(s);
            let z = (f64::from(a) - f64::from(m)) * (-s).exp();
            -0.5 * z * z - s - HALF_LN_2PI
        })
        .sum()
}

/// `g` times the gradient of [`gaussian_log_density`] for one action dimension: with
/// `inv_var = σ⁻²`, `∂ log N/∂μ = (a − μ) σ⁻²` and `∂ log N/∂ log σ = ((a − μ)/σ)² − 1`.
/// Returns `(g ∂/∂μ, g ∂/∂ log σ)`; `g` is the loss's derivative by `log π` of the row
/// (PPO's surrogate, A3C's Eq. 20).
pub fn gaussian_log_density_grad(g: f64, mean: f64, action: f64, inv_var: f64) -> (f64, f64) {
    let diff = action - mean;
    let z2 = diff * diff * inv_var;
    (g * diff * inv_var, g * (z2 - 1.0))
}

/// Bounds of SAC's log standard deviation (CleanRL / Haarnoja et al. use −5 and 2).
pub const LOG_STD_MIN: f64 = -5.0;
/// Upper bound of the log standard deviation.
pub const LOG_STD_MAX: f64 = 2.0;

/// `ln(1 + eˣ)`, without overflow.
fn softplus(x: f32) -> f32 {
    x.max(0.0) + (-x.abs()).exp().ln_1p()
}

/// A reparameterised tanh-Gaussian sample of a batch, with what its gradient needs.
pub struct TanhSample {
    /// `a = tanh(μ + σ ε)`, `[n, act]`.
    pub action: Vec<f32>,
    /// `log π(a|s)` per row.
    pub log_prob: Vec<f32>,
    /// The bounded log-std's `tanh(raw)`, `[n, act]`.
    pub tanh_raw: Vec<f32>,
    /// σ, `[n, act]`.
    pub std: Vec<f32>,
    /// The noise ε, `[n, act]`.
    pub eps: Vec<f32>,
}

/// The sample of a policy output `out` (`[n, 2 act]`: the means, then raw log σ mapped
/// smoothly into `[LOG_STD_MIN, LOG_STD_MAX]` as `min + (max − min)(tanh(raw) + 1)/2`) with
/// standard-normal noise `eps`: `a = tanh(u)`, `u = μ + σ ε`, and
/// `log π(a) = Σ [log N(u; μ, σ) − log(1 − tanh²u)]`, the change-of-variables correction of
/// Haarnoja et al. (2018, App. C), computed stably as
/// `log(1 − tanh²u) = 2 (ln 2 − u − softplus(−2u))`.
pub fn tanh_gaussian_sample(out: &[f32], act: usize, eps: Vec<f32>) -> TanhSample {
    let n = out.len() / (2 * act);
    let half = 0.5 * (LOG_STD_MAX - LOG_STD_MIN) as f32;
    let (mut action, mut tanh_raw, mut std) =
        (vec![0.0; n * act], vec![0.0; n * act], vec![0.0; n * act]);
    let mut log_prob = vec![0.0; n];
    for i in 0..n {
        let row = &out[i * 2 * act..(i + 1) * 2 * act];
        for j in 0..act {
            let k = i * act + j;
            let t = tanh(row[act + j]);
            let log_std = (t + 1.0) * half + LOG_STD_MIN as f32;
            let s = log_std.exp();
            let u = row[j] + s * eps[k];
            let log_normal = -0.5 * eps[k] * eps[k] - log_std - HALF_LN_2PI as f32;
            let log_det = 2.0 * (std::f32::consts::LN_2 - u - softplus(-2.0 * u));
            log_prob[i] += log_normal - log_det;
            (action[k], tanh_raw[k], std[k]) = (tanh(u), t, s);
        }
    }
    TanhSample {
        action,
        log_prob,
        tanh_raw,
        std,
        eps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand computation in f64 of the same quantity, straight from the definition.
    fn hand(mean: &[f64], log_std: &[f64], eps: &[f64]) -> (Vec<f64>, f64) {
        let mut lp = 0.0;
        let mut a = Vec::new();
        for j in 0..mean.len() {
            let s = log_std[j].exp();
            let u = mean[j] + s * eps[j];
            let normal =
                -0.5 * eps[j] * eps[j] - log_std[j] - 0.5 * (2.0 * std::f64::consts::PI).ln();
            let t = u.tanh();
            lp += normal - (1.0 - t * t).ln();
            a.push(t);
        }
        (a, lp)
    }

    #[test]
    fn tanh_gaussian_log_prob_matches_hand_computation() {
        // Raw outputs whose bounded log σ is −0.5 and 0.4.
        let raw = |ls: f64| {
            let t = (ls - LOG_STD_MIN) / (0.5 * (LOG_STD_MAX - LOG_STD_MIN)) - 1.0;
            t.atanh()
        };
        let (mean, log_std, eps) = ([0.3, -1.2], [-0.5, 0.4], [0.7, -1.1]);
        let (a, lp) = hand(&mean, &log_std, &eps);
        let out: Vec<f32> = [mean[0], mean[1], raw(log_std[0]), raw(log_std[1])]
            .iter()
            .map(|&x| x as f32)
            .collect();
        let s = tanh_gaussian_sample(&out, 2, eps.iter().map(|&x| x as f32).collect());
        for j in 0..2 {
            assert!(
                (f64::from(s.action[j]) - a[j]).abs() < 1e-5,
                "{:?}",
                s.action
            );
            assert!((f64::from(s.std[j]) - log_std[j].exp()).abs() < 1e-5);
        }
        assert!(
            (f64::from(s.log_prob[0]) - lp).abs() < 1e-4,
            "{} vs {lp}",
            s.log_prob[0]
        );
    }

    #[test]
    fn bounded_log_std_stays_in_range() {
        let s = tanh_gaussian_sample(&[0.0, 0.0, 0.0, -50.0, 0.0, 50.0], 3, vec![0.0; 3]);
        let log_std: Vec<f64> = s.std.iter().map(|&x| f64::from(x).ln()).collect();
        assert!((log_std[0] - LOG_STD_MIN).abs() < 1e-5, "{log_std:?}");
        assert!((log_std[1] - (LOG_STD_MIN + LOG_STD_MAX) / 2.0).abs() < 1e-5);
        assert!((log_std[2] - LOG_STD_MAX).abs() < 1e-5);
    }

    #[test]
    fn gaussian_log_density_and_entropy() {
        // N(1; 0, 1) and N(1; 1, 2): −0.5 − c  and  −ln 2 − c, c = ln(2π)/2.
        let want = -0.5 - (2.0f64).ln() - 2.0 * HALF_LN_2PI;
        let got = gaussian_log_density(&[0.0, 1.0], &[0.0, 2f32.ln()], &[1.0, 1.0]);
        assert!((got - want).abs() < 1e-6, "{got} vs {want}");
        let h = diagonal_gaussian_entropy(&[0.0, 2f64.ln()]);
        assert!((h - (1.0 + 2.0 * HALF_LN_2PI + (2.0f64).ln())).abs() < 1e-12);
    }
}
