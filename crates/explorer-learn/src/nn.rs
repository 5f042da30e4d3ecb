//! Networks as plain parameter lists: the multilayer perceptron builder shared by every
//! algorithm, the conversion between host vectors and tensors, and the seeded weight
//! initialisation.
//!
//! A network here is a list of `(weight, bias)` pairs of burn tensors, not a burn `Module`.
//! Keeping the parameters explicit makes the optimiser state (see [`crate::optim`]), the soft
//! target update (Eq. 14) and the checkpoints (see [`crate::checkpoint`]) simple, ordered and
//! bit-reproducible: every parameter has a stable name (`l0.w`, `l0.b`, …) instead of burn's
//! random `ParamId`, and the initialisation draws from our own seeded generator.

#[cfg(feature = "reference")]
use burn::tensor::{Device, Tensor, TensorData, activation};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

#[cfg(feature = "reference")]
/// The tensor devices one learner uses: `grad` records the autodiff tape, `plain` does not
/// (acting, target networks, optimiser moments).
#[derive(Clone, Debug)]
pub struct Devices {
    /// Device whose tensors record operations for backpropagation.
    pub grad: Device,
    /// The same device without autodiff.
    pub plain: Device,
}

#[cfg(feature = "reference")]
impl Devices {
    /// The Flex CPU backend (pure Rust; multi-threaded through the current rayon pool).
    pub fn flex() -> Self {
        let plain = Device::flex();
        Self {
            grad: plain.clone().autodiff(),
            plain,
        }
    }
}

#[cfg(feature = "reference")]
impl Default for Devices {
    fn default() -> Self {
        Self::flex()
    }
}

#[cfg(feature = "reference")]
/// Builds a `[rows, cols]` tensor from row-major host data.
pub fn matrix(data: Vec<f32>, rows: usize, cols: usize, device: &Device) -> Tensor<2> {
    debug_assert_eq!(data.len(), rows * cols);
    Tensor::from_data(TensorData::new(data, [rows, cols]), device)
}

#[cfg(feature = "reference")]
/// Reads a tensor back into a row-major host vector.
pub fn to_host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .try_into_vec::<f32>()
        .expect("learner tensors are f32")
}

/// The nonlinearity between hidden layers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    /// `max(0, x)` (the paper's networks; our default).
    #[default]
    Relu,
    /// `tanh(x)` (CleanRL's and Stable-Baselines3's PPO networks).
    Tanh,
}

#[cfg(feature = "reference")]
impl Activation {
    fn apply(self, h: Tensor<2>) -> Tensor<2> {
        match self {
            Activation::Relu => activation::relu(h),
            Activation::Tanh => h.tanh(),
        }
    }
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

#[cfg(feature = "reference")]
/// A multilayer perceptron with an [`Activation`] between layers and a linear output:
/// `sizes = [in, h1, …, out]` gives `sizes.len() − 1` fully connected layers (Table 2's
/// "2FC-(518, 1024, 2)" is `[518, 1024, 2]`).
#[derive(Clone, Debug)]
pub struct Mlp {
    sizes: Vec<usize>,
    activation: Activation,
    /// Parameters in layer order: weight `[in, out]` then bias `[1, out]`, alternating.
    params: Vec<Tensor<2>>,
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

#[cfg(feature = "reference")]
impl Mlp {
    /// A new network on `device`, initialised like PyTorch's `nn.Linear` (weights and biases
    /// `U(−1/√fan_in, 1/√fan_in)`) from `rng`, so the same seed gives the same network.
    /// If `device` records autodiff the parameters require gradients.
    pub fn new(sizes: &[usize], rng: &mut ChaCha8Rng, device: &Device) -> Self {
        Self::with_init(sizes, Activation::Relu, Init::Uniform, rng, device)
    }

    /// A new network with the given activation and initialisation, drawn from `rng`.
    pub fn with_init(
        sizes: &[usize],
        activation: Activation,
        init: Init,
        rng: &mut ChaCha8Rng,
        device: &Device,
    ) -> Self {
        let host = init_host(sizes, init, rng);
        let mut net = Self::from_host(sizes, host, device);
        net.activation = activation;
        net
    }

    /// Rebuilds a network from host parameters in `Mlp::to_host` order.
    pub fn from_host(sizes: &[usize], host: Vec<Vec<f32>>, device: &Device) -> Self {
        let shapes = Self::shapes_of(sizes);
        assert_eq!(host.len(), shapes.len(), "parameter count mismatch");
        let params = host
            .into_iter()
            .zip(&shapes)
            .map(|(data, &[r, c])| leaf(matrix(data, r, c, device)))
            .collect();
        Self {
            sizes: sizes.to_vec(),
            activation: Activation::Relu,
            params,
        }
    }

    /// The same network with activation `a` (for networks rebuilt with [`Mlp::from_host`]).
    pub fn with_activation(mut self, a: Activation) -> Self {
        self.activation = a;
        self
    }

    /// The activation between layers.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// The `[rows, cols]` shape of every parameter, in order.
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

    /// Parameter names in order: `l0.w`, `l0.b`, `l1.w`, …
    pub fn param_names(&self) -> Vec<String> {
        (0..self.sizes.len() - 1)
            .flat_map(|i| [format!("l{i}.w"), format!("l{i}.b")])
            .collect()
    }

    /// The parameters in order.
    pub fn params(&self) -> &[Tensor<2>] {
        &self.params
    }

    /// Replaces the parameters (same order and shapes).
    pub fn set_params(&mut self, params: Vec<Tensor<2>>) {
        assert_eq!(params.len(), self.params.len());
        self.params = params;
    }

    /// Number of scalar parameters.
    pub fn num_params(&self) -> usize {
        Self::shapes_of(&self.sizes)
            .iter()
            .map(|[r, c]| r * c)
            .sum()
    }

    /// `x [batch, in] → [batch, out]`.
    pub fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        forward_layers(&self.params, x, self.activation)
    }

    /// A copy whose parameters do not record autodiff: for acting, for target networks and
    /// for using a network as a constant inside another network's loss (the critic inside the
    /// actor loss), where gradients still flow to the inputs but not to these weights.
    pub fn frozen(&self) -> Mlp {
        Mlp {
            sizes: self.sizes.clone(),
            activation: self.activation,
            params: self.params.iter().map(|p| p.clone().inner()).collect(),
        }
    }

    /// A trainable copy of a (frozen) network on the autodiff device `device`.
    pub fn trainable(&self, device: &Device) -> Mlp {
        Mlp {
            sizes: self.sizes.clone(),
            activation: self.activation,
            params: self
                .params
                .iter()
                .map(|p| new_leaf(p.clone().inner(), device))
                .collect(),
        }
    }

    /// The parameters as host vectors, in order.
    pub fn to_host(&self) -> Vec<Vec<f32>> {
        self.params.iter().map(|p| to_host(p.clone())).collect()
    }
}

#[cfg(feature = "reference")]
/// The MLP forward pass over `(weight, bias)` pairs: `act` between layers, linear output.
pub fn forward_layers(params: &[Tensor<2>], x: Tensor<2>, act: Activation) -> Tensor<2> {
    let layers = params.len() / 2;
    let mut h = x;
    for l in 0..layers {
        h = h.matmul(params[2 * l].clone()) + params[2 * l + 1].clone();
        if l + 1 < layers {
            h = act.apply(h);
        }
    }
    h
}

#[cfg(feature = "reference")]
/// Anything made of an ordered list of named 2-D parameters (an [`Mlp`], a Gaussian policy
/// with its log-std row): what optimisers and checkpoints work on.
pub trait Params {
    /// The parameters in order.
    fn params(&self) -> &[Tensor<2>];
    /// Replaces the parameters (same order and shapes).
    fn set_params(&mut self, params: Vec<Tensor<2>>);
    /// Stable parameter names, in order.
    fn param_names(&self) -> Vec<String>;
}

#[cfg(feature = "reference")]
impl Params for Mlp {
    fn params(&self) -> &[Tensor<2>] {
        Mlp::params(self)
    }
    fn set_params(&mut self, params: Vec<Tensor<2>>) {
        Mlp::set_params(self, params)
    }
    fn param_names(&self) -> Vec<String> {
        Mlp::param_names(self)
    }
}

#[cfg(feature = "reference")]
/// The parameters of `net` as host vectors, in order.
pub fn params_to_host(net: &impl Params) -> Vec<Vec<f32>> {
    net.params().iter().map(|p| to_host(p.clone())).collect()
}

#[cfg(feature = "reference")]
/// Replaces the parameters of `net` by host vectors of the same shapes, on `device`
/// (trainable leaves when it records autodiff).
pub fn set_params_from_host(net: &mut impl Params, host: Vec<Vec<f32>>, device: &Device) {
    let params = net
        .params()
        .iter()
        .zip(host)
        .map(|(p, h)| {
            let [r, c] = p.dims();
            leaf(matrix(h, r, c, device))
        })
        .collect();
    net.set_params(params);
}

#[cfg(feature = "reference")]
/// Makes `t` a fresh leaf that requires gradients when its device records autodiff.
pub fn leaf(t: Tensor<2>) -> Tensor<2> {
    if t.is_autodiff() {
        t.detach().require_grad()
    } else {
        t
    }
}

#[cfg(feature = "reference")]
/// Re-creates a trainable leaf after an update: `value` is a plain (non-autodiff) tensor; on an
/// autodiff `device` the result requires gradients.
pub fn new_leaf(value: Tensor<2>, device: &Device) -> Tensor<2> {
    let t = value.to_device(device);
    if device.is_autodiff() {
        t.autodiff().require_grad()
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn forward_matches_a_hand_computation() {
        let d = Devices::flex();
        // One hidden layer of 2 ReLU units, one output.
        let host = vec![
            vec![1.0, -1.0, 0.5, 2.0], // w0 [2,2]
            vec![0.0, 0.1],            // b0
            vec![1.0, 3.0],            // w1 [2,1]
            vec![-0.5],                // b1
        ];
        let net = Mlp::from_host(&[2, 2, 1], host, &d.plain);
        let y = to_host(net.forward(matrix(vec![1.0, 2.0], 1, 2, &d.plain)));
        // h = relu([1*1 + 2*0.5 + 0, 1*-1 + 2*2 + 0.1]) = [2, 3.1]; y = 2 + 9.3 - 0.5.
        assert!((y[0] - 10.8).abs() < 1e-5, "{y:?}");
    }

    #[test]
    fn same_seed_same_weights() {
        let d = Devices::flex();
        let a = Mlp::new(&[3, 4, 2], &mut ChaCha8Rng::seed_from_u64(7), &d.grad);
        let b = Mlp::new(&[3, 4, 2], &mut ChaCha8Rng::seed_from_u64(7), &d.grad);
        assert_eq!(a.to_host(), b.to_host());
        assert_eq!(a.num_params(), 3 * 4 + 4 + 4 * 2 + 2);
        assert_eq!(a.param_names(), ["l0.w", "l0.b", "l1.w", "l1.b"]);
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
