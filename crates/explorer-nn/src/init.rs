//! What every network shares: the hidden layers' nonlinearity and the seeded weight
//! initialisation of a multilayer perceptron's parameter list.
//!
//! A network is a list of `(weight, bias)` pairs of plain `f32` buffers ([`crate::host`]).
//! Keeping the parameters explicit makes the optimiser state (see [`crate::optim`]), the soft
//! target update (Eq. 14) and the files (see [`crate::tensors`]) simple, ordered and
//! bit-reproducible: every parameter has a stable name (`l0.w`, `l0.b`, …), and the
//! initialisation draws from our own seeded generator.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The nonlinearity between hidden layers.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `max(0, x)` (the paper's networks; our default).
    #[default]
    Relu,
    /// `tanh(x)` (CleanRL's and Stable-Baselines3's PPO networks).
    Tanh,
}

/// How a new network's weights are drawn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Init {
    /// PyTorch's `nn.Linear` default: weights and biases `U(−1/√fan_in, 1/√fan_in)`.
    Uniform,
    /// Orthogonal weights (Saxe et al. 2014) with gain √2 on the hidden layers and
    /// `output_gain` on the last, zero biases: the initialisation of CleanRL's and
    /// Stable-Baselines3's PPO (0.01 for the policy mean, 1 for the value).
    Orthogonal {
        /// Gain of the output layer.
        output_gain: f64,
    },
}

/// Fresh parameters of an MLP of `sizes` in `Mlp::to_host` order, drawn from `rng`.
pub fn init_host(sizes: &[usize], init: Init, rng: &mut ChaCha8Rng) -> Vec<Vec<f32>> {
    assert!(sizes.len() >= 2, "an MLP needs an input and an output size");
    let layers = sizes.len() - 1;
    let mut host = Vec::with_capacity(2 * layers);
    for (l, pair) in sizes.windows(2).enumerate() {
        let (fan_in, fan_out) = (pair[0], pair[1]);
        match init {
            Init::Uniform => {
                let bound = 1.0 / (fan_in as f32).sqrt();
                let w: Vec<f32> = (0..fan_in * fan_out)
                    .map(|_| rng.random_range(-bound..bound))
                    .collect();
                let b: Vec<f32> = (0..fan_out)
                    .map(|_| rng.random_range(-bound..bound))
                    .collect();
                host.push(w);
                host.push(b);
            }
            Init::Orthogonal { output_gain } => {
                let gain = if l + 1 == layers {
                    output_gain
                } else {
                    std::f64::consts::SQRT_2
                };
                host.push(orthogonal_weights(fan_in, fan_out, gain, rng));
                host.push(vec![0.0; fan_out]);
            }
        }
    }
    host
}

/// Host weights `[fan_in, fan_out]` (row-major) of an orthogonal matrix times `gain`: the
/// Q factor of a standard-normal matrix (modified Gram–Schmidt on its longer side, signs
/// fixed by R's diagonal, as `torch.nn.init.orthogonal_`), drawn from `rng`.
pub fn orthogonal_weights(
    fan_in: usize,
    fan_out: usize,
    gain: f64,
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    use rand_distr::{Distribution, StandardNormal};
    // Orthonormal columns of length `long`, `short` of them.
    let (long, short) = (fan_in.max(fan_out), fan_in.min(fan_out));
    let mut cols: Vec<Vec<f64>> = (0..short)
        .map(|_| (0..long).map(|_| StandardNormal.sample(rng)).collect())
        .collect();
    for j in 0..short {
        let (done, rest) = cols.split_at_mut(j);
        let col = &mut rest[0];
        for prev in done.iter() {
            let dot: f64 = prev.iter().zip(col.iter()).map(|(a, b)| a * b).sum();
            col.iter_mut().zip(prev).for_each(|(c, p)| *c -= dot * p);
        }
        let norm = col.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-12);
        col.iter_mut().for_each(|x| *x /= norm);
    }
    let mut w = vec![0.0f32; fan_in * fan_out];
    for r in 0..fan_in {
        for c in 0..fan_out {
            // Tall (fan_in ≥ fan_out): column c of W is cols[c]; wide: row r is cols[r].
            let v = if fan_in >= fan_out {
                cols[c][r]
            } else {
                cols[r][c]
            };
            w[r * fan_out + c] = (gain * v) as f32;
        }
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn forward_matches_a_hand_computation() {
        // One hidden layer of 2 ReLU units, one output.
        let host = vec![
            vec![1.0, -1.0, 0.5, 2.0], // w0 [2,2]
            vec![0.0, 0.1],            // b0
            vec![1.0, 3.0],            // w1 [2,1]
            vec![-0.5],                // b1
        ];
        let net = crate::host::HostMlp::from_host(&[2, 2, 1], Activation::Relu, host);
        let y = net.predict(&[1.0, 2.0], 1);
        // h = relu([1*1 + 2*0.5 + 0, 1*-1 + 2*2 + 0.1]) = [2, 3.1]; y = 2 + 9.3 - 0.5.
        assert!((y[0] - 10.8).abs() < 1e-5, "{y:?}");
    }

    #[test]
    fn same_seed_same_weights() {
        for init in [Init::Uniform, Init::Orthogonal { output_gain: 0.01 }] {
            let a = init_host(&[3, 4, 2], init, &mut ChaCha8Rng::seed_from_u64(7));
            let b = init_host(&[3, 4, 2], init, &mut ChaCha8Rng::seed_from_u64(7));
            let c = init_host(&[3, 4, 2], init, &mut ChaCha8Rng::seed_from_u64(8));
            assert_eq!(a, b);
            assert_ne!(a, c);
            let sizes: Vec<usize> = a.iter().map(Vec::len).collect();
            assert_eq!(sizes, [3 * 4, 4, 4 * 2, 2]);
        }
    }

    /// `WᵀW = gain² I` for a tall matrix and `WWᵀ = gain² I` for a wide one.
    #[test]
    fn orthogonal_weights_are_orthogonal() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for (n, m) in [(9, 64), (64, 64), (64, 2)] {
            let w = orthogonal_weights(n, m, 2.0, &mut rng);
            let (long, short) = (n.max(m), n.min(m));
            for i in 0..short {
                for j in 0..short {
                    let dot: f32 = (0..long)
                        .map(|k| {
                            let at = |a: usize, b: usize| {
                                if n >= m { w[b * m + a] } else { w[a * m + b] }
                            };
                            at(i, k) * at(j, k)
                        })
                        .sum();
                    let want = if i == j { 4.0 } else { 0.0 };
                    assert!((dot - want).abs() < 1e-4, "{n}×{m} ({i},{j}): {dot}");
                }
            }
        }
    }
}
