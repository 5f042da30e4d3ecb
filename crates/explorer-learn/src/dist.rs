//! Policy heads: the deterministic tanh head (DDPG), the diagonal Gaussian (the on-policy
//! learners) and the tanh-squashed Gaussian with its log-probability correction (SAC, Eq. 22).
//!
//! All noise is passed in as a tensor drawn from the learner's own seeded generator, so no
//! randomness hides inside the tensor backend and a checkpoint can restore it exactly.

#[cfg(feature = "reference")]
use burn::tensor::{Tensor, activation};

/// `ln(2π)/2`.
pub const HALF_LN_2PI: f64 = 0.918_938_533_204_672_7;

/// The entropy of a diagonal Gaussian with log standard deviations `log_std`, nats:
/// `Σ (log σ + 1/2 + ln(2π)/2)` (independent of the mean).
pub fn diagonal_gaussian_entropy(log_std: &[f64]) -> f64 {
    log_std.iter().map(|s| s + 0.5 + HALF_LN_2PI).sum()
}

/// Bounds of SAC's log standard deviation (CleanRL / Haarnoja et al. use −5 and 2).
pub const LOG_STD_MIN: f64 = -5.0;
/// Upper bound of the log standard deviation.
pub const LOG_STD_MAX: f64 = 2.0;

#[cfg(feature = "reference")]
/// Deterministic head: squashes a network output into the action box `[−1, 1]`.
pub fn tanh_head(raw: Tensor<2>) -> Tensor<2> {
    raw.tanh()
}

#[cfg(feature = "reference")]
/// Maps an unbounded network output smoothly into `[LOG_STD_MIN, LOG_STD_MAX]`
/// (`min + (max − min)(tanh(x) + 1)/2`).
pub fn bounded_log_std(raw: Tensor<2>) -> Tensor<2> {
    raw.tanh()
        .add_scalar(1.0)
        .mul_scalar(0.5 * (LOG_STD_MAX - LOG_STD_MIN))
        .add_scalar(LOG_STD_MIN)
}

#[cfg(feature = "reference")]
/// Log-density of a diagonal Gaussian, summed over the action dimension: `[batch, 1]`.
pub fn gaussian_log_prob(mean: Tensor<2>, log_std: Tensor<2>, action: Tensor<2>) -> Tensor<2> {
    let z = (action - mean).div(log_std.clone().exp());
    (z.square().mul_scalar(-0.5) - log_std)
        .sub_scalar(HALF_LN_2PI)
        .sum_dim(1)
}

#[cfg(feature = "reference")]
/// Entropy of a diagonal Gaussian, summed over the action dimension: `[batch, 1]`.
pub fn gaussian_entropy(log_std: Tensor<2>) -> Tensor<2> {
    log_std.add_scalar(0.5 + HALF_LN_2PI).sum_dim(1)
}

#[cfg(feature = "reference")]
/// A reparameterised sample of the tanh-squashed Gaussian and its log-probability.
pub struct TanhSample {
    /// `a = tanh(μ + σ ε) ∈ (−1, 1)`, `[batch, act]`.
    pub action: Tensor<2>,
    /// `log π(a|s)`, `[batch, 1]`.
    pub log_prob: Tensor<2>,
}

#[cfg(feature = "reference")]
/// Samples `a = tanh(u)`, `u = μ + σ ε` with standard-normal `eps`, and returns
/// `log π(a) = Σ [log N(u; μ, σ) − log(1 − tanh²u)]`, the change-of-variables correction of
/// Haarnoja et al. (2018, App. C), computed stably as
/// `log(1 − tanh²u) = 2 (ln 2 − u − softplus(−2u))`.
pub fn tanh_gaussian_sample(mean: Tensor<2>, log_std: Tensor<2>, eps: Tensor<2>) -> TanhSample {
    let u = mean + log_std.clone().exp() * eps.clone();
    let log_normal = (eps.square().mul_scalar(-0.5) - log_std).sub_scalar(HALF_LN_2PI);
    let log_det = (u.clone().neg() - activation::softplus(u.clone().mul_scalar(-2.0), 1.0))
        .add_scalar(std::f64::consts::LN_2)
        .mul_scalar(2.0);
    TanhSample {
        action: u.tanh(),
        log_prob: (log_normal - log_det).sum_dim(1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Devices, matrix, to_host};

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
        let d = Devices::flex();
        let (mean, log_std, eps) = ([0.3, -1.2], [-0.5, 0.4], [0.7, -1.1]);
        let (a, lp) = hand(&mean, &log_std, &eps);
        let f = |v: [f64; 2]| matrix(v.iter().map(|&x| x as f32).collect(), 1, 2, &d.plain);
        let s = tanh_gaussian_sample(f(mean), f(log_std), f(eps));
        let got_a = to_host(s.action);
        let got_lp = to_host(s.log_prob);
        assert!((got_a[0] as f64 - a[0]).abs() < 1e-5 && (got_a[1] as f64 - a[1]).abs() < 1e-5);
        assert!(
            (got_lp[0] as f64 - lp).abs() < 1e-4,
            "{} vs {lp}",
            got_lp[0]
        );
    }

    #[test]
    fn gaussian_log_prob_and_entropy() {
        let d = Devices::flex();
        let m = matrix(vec![0.0, 1.0], 1, 2, &d.plain);
        let ls = matrix(vec![0.0, (2.0f32).ln()], 1, 2, &d.plain);
        let a = matrix(vec![1.0, 1.0], 1, 2, &d.plain);
        // N(1; 0, 1) and N(1; 1, 2): −0.5 − c  and  −ln 2 − c, c = ln(2π)/2.
        let want = -0.5 - (2.0f64).ln() - 2.0 * HALF_LN_2PI;
        let got = to_host(gaussian_log_prob(m, ls.clone(), a))[0] as f64;
        assert!((got - want).abs() < 1e-5, "{got} vs {want}");
        let h = to_host(gaussian_entropy(ls))[0] as f64;
        assert!((h - (1.0 + 2.0 * HALF_LN_2PI + (2.0f64).ln())).abs() < 1e-5);
    }

    #[test]
    fn bounded_log_std_stays_in_range() {
        let d = Devices::flex();
        let y = to_host(bounded_log_std(matrix(
            vec![-50.0, 0.0, 50.0],
            1,
            3,
            &d.plain,
        )));
        assert!((y[0] as f64 - LOG_STD_MIN).abs() < 1e-5);
        assert!((y[1] as f64 - (LOG_STD_MIN + LOG_STD_MAX) / 2.0).abs() < 1e-5);
        assert!((y[2] as f64 - LOG_STD_MAX).abs() < 1e-5);
    }
}
