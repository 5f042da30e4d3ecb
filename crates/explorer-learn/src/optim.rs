//! Optimisation pieces shared by all learners: Adam over a network's parameter list, a scalar
//! Adam (for SAC's temperature), RMSProp with statistics shared by A3C's workers,
//! gradient-norm clipping, and the soft target update (Eq. 14).
//!
//! Adam follows Kingma & Ba (2015) in PyTorch's form: `m ← β₁m + (1−β₁)g`,
//! `v ← β₂v + (1−β₂)g²`, `θ ← θ − lr · m̂ / (√v̂ + ε)` with the bias corrections
//! `m̂ = m/(1−β₁ᵗ)`, `v̂ = v/(1−β₂ᵗ)`. Its moments are plain tensors kept in parameter order,
//! so a checkpoint stores and restores them exactly.

#[cfg(feature = "reference")]
use crate::nn::{Mlp, Params, new_leaf, to_host};
#[cfg(feature = "reference")]
use burn::tensor::{Device, Tensor};

#[cfg(feature = "reference")]
use burn::tensor::Gradients;

/// Adam hyper-parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamConfig {
    /// Learning rate α.
    pub lr: f64,
    /// First-moment decay β₁ (default 0.9).
    pub beta1: f64,
    /// Second-moment decay β₂ (default 0.999).
    pub beta2: f64,
    /// Denominator fuzz ε (default 1e−8).
    pub eps: f64,
}

impl AdamConfig {
    /// Adam with the usual defaults and learning rate `lr`.
    pub fn with_lr(lr: f64) -> Self {
        Self {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

#[cfg(feature = "reference")]
/// Adam state for one network.
#[derive(Clone, Debug)]
pub struct Adam {
    config: AdamConfig,
    /// Number of steps taken.
    t: u64,
    m: Vec<Tensor<2>>,
    v: Vec<Tensor<2>>,
}

#[cfg(feature = "reference")]
impl Adam {
    /// Fresh state (zero moments) for `net`, whose moments live on `plain`.
    pub fn new(config: AdamConfig, net: &impl Params, plain: &Device) -> Self {
        let zeros = |p: &Tensor<2>| Tensor::zeros(p.dims(), plain);
        Self {
            config,
            t: 0,
            m: net.params().iter().map(zeros).collect(),
            v: net.params().iter().map(zeros).collect(),
        }
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// One update of `net` with its gradients `grads` (parameter order), which are first
    /// scaled to a global L2 norm of at most `max_grad_norm` when that is given.
    /// Returns the gradient norm before clipping when clipping was asked for.
    pub fn step(
        &mut self,
        net: &mut impl Params,
        mut grads: Vec<Tensor<2>>,
        max_grad_norm: Option<f64>,
        grad_device: &Device,
    ) -> Option<f64> {
        let norm = max_grad_norm.map(|max| clip_grad_norm(&mut grads, max));
        self.t += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        let bc1 = 1.0 - beta1.powf(self.t as f64);
        let bc2 = 1.0 - beta2.powf(self.t as f64);
        let step_size = lr / bc1;
        let mut updated = Vec::with_capacity(grads.len());
        for (i, (p, g)) in net.params().iter().zip(grads).enumerate() {
            let g = g.inner();
            let m = self.m[i].clone().mul_scalar(beta1) + g.clone().mul_scalar(1.0 - beta1);
            let v = self.v[i].clone().mul_scalar(beta2) + g.square().mul_scalar(1.0 - beta2);
            let denom = v.clone().div_scalar(bc2).sqrt().add_scalar(eps);
            let value = p.clone().inner() - m.clone().div(denom).mul_scalar(step_size);
            self.m[i] = m;
            self.v[i] = v;
            updated.push(new_leaf(value, grad_device));
        }
        net.set_params(updated);
        norm
    }

    /// The moments as host vectors: `(t, m, v)` in parameter order.
    pub fn to_host(&self) -> (u64, Vec<Vec<f32>>, Vec<Vec<f32>>) {
        (
            self.t,
            self.m.iter().map(|t| to_host(t.clone())).collect(),
            self.v.iter().map(|t| to_host(t.clone())).collect(),
        )
    }

    /// Restores moments saved by [`Adam::to_host`] for a network of shapes `net`.
    pub fn from_host(
        config: AdamConfig,
        net: &impl Params,
        t: u64,
        m: Vec<Vec<f32>>,
        v: Vec<Vec<f32>>,
        plain: &Device,
    ) -> Self {
        let build = |host: Vec<Vec<f32>>| -> Vec<Tensor<2>> {
            host.into_iter()
                .zip(net.params())
                .map(|(h, p)| {
                    let [r, c] = p.dims();
                    crate::nn::matrix(h, r, c, plain)
                })
                .collect()
        };
        Self {
            config,
            t,
            m: build(m),
            v: build(v),
        }
    }
}

#[cfg(feature = "reference")]
/// The gradients of `net`'s parameters from a backward pass, in parameter order.
/// A parameter that did not take part in the loss gets a zero gradient.
pub fn grads_of(net: &impl Params, grads: &Gradients) -> Vec<Tensor<2>> {
    net.params()
        .iter()
        .map(|p| {
            p.grad(grads)
                .unwrap_or_else(|| Tensor::zeros(p.dims(), &p.device()))
        })
        .collect()
}

#[cfg(feature = "reference")]
/// Scales `grads` in place so that their global L2 norm is at most `max_norm`; returns the
/// norm before scaling.
pub fn clip_grad_norm(grads: &mut [Tensor<2>], max_norm: f64) -> f64 {
    let total: f64 = grads
        .iter()
        .map(|g| g.clone().square().sum().into_scalar::<f32>() as f64)
        .sum::<f64>()
        .sqrt();
    if total > max_norm {
        let scale = max_norm / (total + 1e-6);
        for g in grads.iter_mut() {
            *g = g.clone().mul_scalar(scale);
        }
    }
    total
}

#[cfg(feature = "reference")]
/// Soft target update, Eq. 14: `θ' ← σ θ + (1 − σ) θ'` for every parameter pair.
/// `target` is a frozen (non-autodiff) network of the same shape as `online`.
pub fn soft_update(online: &Mlp, target: &mut Mlp, sigma: f64) {
    let params = online
        .params()
        .iter()
        .zip(target.params())
        .map(|(o, t)| o.clone().inner().mul_scalar(sigma) + t.clone().mul_scalar(1.0 - sigma))
        .collect();
    target.set_params(params);
}

/// RMSProp hyper-parameters (PyTorch's form, no momentum, not centred).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RmsPropConfig {
    /// Learning rate η.
    pub lr: f64,
    /// Decay α of the running mean of squared gradients (default 0.99).
    pub alpha: f64,
    /// Denominator fuzz ε (default 1e−5).
    pub eps: f64,
}

/// RMSProp on host parameter vectors, `v ← α v + (1 − α) g²`, `θ ← θ − η g / (√v + ε)`.
/// A3C keeps one per global network and every worker's gradients go through it, so the
/// statistics `v` are shared across workers ("shared RMSProp", Mnih et al. 2016, §4).
#[derive(Clone, Debug, PartialEq)]
pub struct RmsProp {
    /// Hyper-parameters.
    pub config: RmsPropConfig,
    /// Running mean of squared gradients, in parameter order.
    pub square_avg: Vec<Vec<f32>>,
    /// Steps taken.
    pub steps: u64,
}

impl RmsProp {
    /// Zero statistics for parameters of the given lengths.
    pub fn new(config: RmsPropConfig, lens: impl IntoIterator<Item = usize>) -> Self {
        Self {
            config,
            square_avg: lens.into_iter().map(|n| vec![0.0; n]).collect(),
            steps: 0,
        }
    }

    /// One step of `params` along `grads` (same layout).
    pub fn step(&mut self, params: &mut [Vec<f32>], grads: &[Vec<f32>]) {
        for ((p, g), v) in params.iter_mut().zip(grads).zip(&mut self.square_avg) {
            rmsprop(p, g, v, &self.config);
        }
        self.steps += 1;
    }
}

crate::host::with_avx512! {
    /// [`rmsprop_update`] from its AVX-512 copy where the CPU has one (16 lanes of `f32`
    /// instead of 4; the same bits). The shared RMSProp was a third of an A3C worker's time,
    /// inside the global lock.
    fn rmsprop = rmsprop_update(p: &mut [f32], g: &[f32], v: &mut [f32], c: &RmsPropConfig)
}

/// RMSProp on one parameter buffer, in `f32` as PyTorch's `RMSprop` computes it: equal
/// lengths and indexed, so the loop vectorises (square roots and divisions included).
#[inline(always)]
fn rmsprop_update(p: &mut [f32], g: &[f32], v: &mut [f32], c: &RmsPropConfig) {
    let (lr, alpha, eps) = (c.lr as f32, c.alpha as f32, c.eps as f32);
    let decay = 1.0 - alpha;
    let n = p.len().min(g.len()).min(v.len());
    let (p, g, v) = (&mut p[..n], &g[..n], &mut v[..n]);
    for i in 0..n {
        let gi = g[i];
        let nv = alpha * v[i] + decay * gi * gi;
        // Below f32's smallest normal the average is stored as zero (as in `HostAdam`):
        // dead ReLU units' averages decay into subnormals, whose arithmetic is slow.
        let nv = if nv < f32::MIN_POSITIVE { 0.0 } else { nv };
        v[i] = nv;
        p[i] -= lr * gi / (nv.sqrt() + eps);
    }
}

/// Scales host gradients in place to a global L2 norm of at most `max_norm`; returns the
/// norm before scaling.
pub fn clip_host_grad_norm(grads: &mut [Vec<f32>], max_norm: f64) -> f64 {
    clip_joint_grad_norm(&mut [grads], max_norm)
}

/// Scales the gradients of several networks together to one global L2 norm of at most
/// `max_norm` (PyTorch's `clip_grad_norm_` over all their parameters: the scale is
/// `max_norm / (norm + 10⁻⁶)`); returns the norm before scaling.
pub fn clip_joint_grad_norm(nets: &mut [&mut [Vec<f32>]], max_norm: f64) -> f64 {
    let total = nets
        .iter()
        .flat_map(|n| n.iter())
        .flatten()
        .map(|&g| (g as f64) * (g as f64))
        .sum::<f64>()
        .sqrt();
    if total > max_norm {
        let scale = (max_norm / (total + 1e-6)) as f32;
        nets.iter_mut()
            .flat_map(|n| n.iter_mut())
            .flatten()
            .for_each(|g| *g *= scale);
    }
    total
}

/// Adam on one scalar parameter (SAC's log-temperature), in `f64` on the host.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ScalarAdam {
    /// Hyper-parameters.
    pub config: AdamConfig,
    /// Steps taken.
    pub t: u64,
    /// First moment.
    pub m: f64,
    /// Second moment.
    pub v: f64,
}

impl ScalarAdam {
    /// Fresh state.
    pub fn new(config: AdamConfig) -> Self {
        Self {
            config,
            t: 0,
            m: 0.0,
            v: 0.0,
        }
    }

    /// Returns `x` after one Adam step along gradient `g`.
    pub fn step(&mut self, x: f64, g: f64) -> f64 {
        let c = self.config;
        self.t += 1;
        self.m = c.beta1 * self.m + (1.0 - c.beta1) * g;
        self.v = c.beta2 * self.v + (1.0 - c.beta2) * g * g;
        let m_hat = self.m / (1.0 - c.beta1.powf(self.t as f64));
        let v_hat = self.v / (1.0 - c.beta2.powf(self.t as f64));
        x - c.lr * m_hat / (v_hat.sqrt() + c.eps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{Devices, matrix};

    fn net(values: [f32; 2], d: &Device) -> Mlp {
        // A single 1→1 layer: y = w x + b.
        Mlp::from_host(&[1, 1], vec![vec![values[0]], vec![values[1]]], d)
    }

    #[test]
    fn soft_update_arithmetic() {
        let d = Devices::flex();
        let online = net([1.0, -2.0], &d.grad);
        let mut target = net([3.0, 4.0], &d.plain);
        soft_update(&online, &mut target, 0.25);
        // 0.25·1 + 0.75·3 = 2.5; 0.25·(−2) + 0.75·4 = 2.5.
        assert_eq!(target.to_host(), vec![vec![2.5], vec![2.5]]);
        soft_update(&online, &mut target, 1.0);
        assert_eq!(target.to_host(), online.to_host());
    }

    #[test]
    fn adam_first_step_moves_by_lr_against_the_gradient_sign() {
        let d = Devices::flex();
        let mut n = net([1.0, 0.0], &d.grad);
        let mut opt = Adam::new(AdamConfig::with_lr(0.1), &n, &d.plain);
        // loss = (w·2 + b)² at w=1, b=0: dL/dw = 2·2·2 = 8, dL/db = 4.
        let y = n.forward(matrix(vec![2.0], 1, 1, &d.grad));
        let loss = y.square().sum();
        let g = grads_of(&n, &loss.backward());
        assert_eq!(to_host(g[0].clone()), vec![8.0]);
        opt.step(&mut n, g, None, &d.grad);
        let h = n.to_host();
        // Adam's first step is lr · sign(g) (up to ε).
        assert!(
            (h[0][0] - 0.9).abs() < 1e-6 && (h[1][0] + 0.1).abs() < 1e-6,
            "{h:?}"
        );
        assert_eq!(opt.steps(), 1);
    }

    #[test]
    fn clip_grad_norm_scales_to_the_limit() {
        let d = Devices::flex();
        let mut g = vec![
            matrix(vec![3.0], 1, 1, &d.plain),
            matrix(vec![4.0], 1, 1, &d.plain),
        ];
        let n = clip_grad_norm(&mut g, 1.0);
        assert!((n - 5.0).abs() < 1e-6);
        let a = to_host(g[0].clone())[0];
        let b = to_host(g[1].clone())[0];
        assert!((a - 0.6).abs() < 1e-5 && (b - 0.8).abs() < 1e-5, "{a} {b}");
    }

    #[test]
    fn shared_rmsprop_accumulates_every_workers_gradients() {
        // Two workers push gradients 2 and then −1 through one optimiser (η = 0.1,
        // α = 0.9, ε = 0): v₁ = 0.1·4 = 0.4, θ₁ = 1 − 0.1·2/√0.4;
        // v₂ = 0.9·0.4 + 0.1·1 = 0.46, θ₂ = θ₁ + 0.1/√0.46.
        let cfg = RmsPropConfig {
            lr: 0.1,
            alpha: 0.9,
            eps: 0.0,
        };
        let mut opt = RmsProp::new(cfg, [1]);
        let mut theta = vec![vec![1.0f32]];
        opt.step(&mut theta, &[vec![2.0]]);
        let t1 = 1.0 - 0.2 / 0.4f64.sqrt();
        assert!((theta[0][0] as f64 - t1).abs() < 1e-6, "{theta:?}");
        opt.step(&mut theta, &[vec![-1.0]]);
        let t2 = t1 + 0.1 / 0.46f64.sqrt();
        assert!((theta[0][0] as f64 - t2).abs() < 1e-6, "{theta:?}");
        assert!((opt.square_avg[0][0] as f64 - 0.46).abs() < 1e-7);
        assert_eq!(opt.steps, 2);
        // A worker with its own statistics would have stepped by 0.1/√0.1 instead.
        let mut alone = RmsProp::new(cfg, [1]);
        let mut t = vec![vec![t1 as f32]];
        alone.step(&mut t, &[vec![-1.0]]);
        assert!((t[0][0] as f64 - (t1 + 0.1 / 0.1f64.sqrt())).abs() < 1e-6);
    }

    #[test]
    fn clip_host_grad_norm_scales_to_the_limit() {
        let mut g = vec![vec![3.0f32], vec![4.0]];
        assert!((clip_host_grad_norm(&mut g, 1.0) - 5.0).abs() < 1e-9);
        assert!((g[0][0] - 0.6).abs() < 1e-5 && (g[1][0] - 0.8).abs() < 1e-5);
    }

    /// One norm over both networks (SB3's one `clip_grad_norm_` over all parameters): 3, 4
    /// in one and 12 in the other have norm 13, and both are scaled by the same 1/13.
    #[test]
    fn clip_joint_grad_norm_scales_both_networks_by_one_factor() {
        let (mut a, mut b) = (vec![vec![3.0f32, 4.0]], vec![vec![12.0f32]]);
        let norm = clip_joint_grad_norm(&mut [&mut a, &mut b], 1.0);
        assert!((norm - 13.0).abs() < 1e-9);
        let k = 1.0 / (13.0 + 1e-6);
        for (g, want) in [(a[0][0], 3.0), (a[0][1], 4.0), (b[0][0], 12.0)] {
            assert!((f64::from(g) - want * k).abs() < 1e-6, "{g}");
        }
        // Under the limit nothing changes.
        let (mut a, mut b) = (vec![vec![0.3f32]], vec![vec![0.4f32]]);
        clip_joint_grad_norm(&mut [&mut a, &mut b], 1.0);
        assert_eq!((a[0][0], b[0][0]), (0.3, 0.4));
    }

    #[test]
    fn scalar_adam_matches_tensor_adam_first_step() {
        let mut s = ScalarAdam::new(AdamConfig::with_lr(0.1));
        let x = s.step(1.0, 8.0);
        assert!((x - 0.9).abs() < 1e-6);
    }
}
