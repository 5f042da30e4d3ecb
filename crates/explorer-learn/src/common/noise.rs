//! Exploration noise for deterministic policies (DDPG, §4.1: `A_t = μ(S_t) + 𝒩_t`): Gaussian
//! or Ornstein–Uhlenbeck, drawn from the learner's seeded generator.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Which exploration noise to add to a deterministic action.
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NoiseConfig {
    /// Independent `N(0, σ²)` per step and dimension.
    Gaussian {
        /// Standard deviation σ (in action units; actions lie in `[−1, 1]`).
        sigma: f64,
    },
    /// Ornstein–Uhlenbeck process `x ← x + θ(−x)dt + σ√dt ε` (Lillicrap et al. 2016: θ = 0.15,
    /// σ = 0.2, dt = 1), reset at the start of every episode.
    OrnsteinUhlenbeck {
        /// Mean reversion rate θ.
        theta: f64,
        /// Diffusion σ.
        sigma: f64,
        /// Time step dt.
        dt: f64,
    },
}

/// A running noise process for `dim` action dimensions.
#[derive(Clone, Debug)]
pub struct Noise {
    config: NoiseConfig,
    state: Vec<f64>,
}

impl Noise {
    /// A process at rest.
    pub fn new(config: NoiseConfig, dim: usize) -> Self {
        Self {
            config,
            state: vec![0.0; dim],
        }
    }

    /// Resets the process (episode start).
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Adds one noise sample to `action` in place and clips it to `[−1, 1]` (action clipping).
    pub fn perturb(&mut self, action: &mut [f32], rng: &mut ChaCha8Rng) {
        for (j, a) in action.iter_mut().enumerate() {
            let eps: f64 = StandardNormal.sample(rng);
            let n = match self.config {
                NoiseConfig::Gaussian { sigma } => sigma * eps,
                NoiseConfig::OrnsteinUhlenbeck { theta, sigma, dt } => {
                    let x = &mut self.state[j];
                    *x += -theta * *x * dt + sigma * dt.sqrt() * eps;
                    *x
                }
            };
            *a = (*a as f64 + n).clamp(-1.0, 1.0) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn noise_is_clipped_and_ou_is_correlated() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut g = Noise::new(NoiseConfig::Gaussian { sigma: 10.0 }, 2);
        let mut a = [0.9f32, -0.9];
        g.perturb(&mut a, &mut rng);
        assert!(a.iter().all(|x| x.abs() <= 1.0));
        let mut ou = Noise::new(
            NoiseConfig::OrnsteinUhlenbeck {
                theta: 0.15,
                sigma: 0.2,
                dt: 1.0,
            },
            1,
        );
        let xs: Vec<f64> = (0..2000)
            .map(|_| {
                let mut a = [0.0f32];
                ou.perturb(&mut a, &mut rng);
                a[0] as f64
            })
            .collect();
        let lag1: f64 = xs.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
        let var: f64 = xs.iter().map(|x| x * x).sum::<f64>();
        // The OU lag-1 autocorrelation is 1 − θ = 0.85.
        assert!((lag1 / var - 0.85).abs() < 0.06, "{}", lag1 / var);
    }
}
