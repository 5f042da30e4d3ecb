//! Optimisation pieces shared by all learners: Adam's settings (its parameter-list form is
//! [`crate::host::HostAdam`]), a scalar Adam (for SAC's temperature), RMSProp with statistics
//! shared by A3C's workers, and gradient-norm clipping (the soft target update of Eq. 14 is
//! [`crate::host::soft_update`]).
//!
//! Adam follows Kingma & Ba (2015) in PyTorch's form: `m ← β₁m + (1−β₁)g`,
//! `v ← β₂v + (1−β₂)g²`, `θ ← θ − lr · m̂ / (√v̂ + ε)` with the bias corrections
//! `m̂ = m/(1−β₁ᵗ)`, `v̂ = v/(1−β₂ᵗ)`. Its moments are plain buffers kept in parameter order,
//! so a checkpoint stores and restores them exactly.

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

/// RMSProp hyper-parameters (PyTorch's form, not centred).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RmsPropConfig {
    /// Learning rate η.
    pub lr: f64,
    /// Decay α of the running mean of squared gradients (default 0.99).
    pub alpha: f64,
    /// Denominator fuzz ε (default 1e−5).
    pub eps: f64,
    /// Momentum μ (0: none, A3C's; Banino et al. 2018 train the grid network with 0.9).
    #[serde(default)]
    pub momentum: f64,
}

/// RMSProp on host parameter vectors, `v ← α v + (1 − α) g²`, `θ ← θ − η g / (√v + ε)`;
/// with momentum μ > 0 (PyTorch's form) `b ← μ b + g / (√v + ε)`, `θ ← θ − η b`. A3C keeps one
/// per global network and every worker's gradients go through it, so the statistics `v` are
/// shared across workers ("shared RMSProp", Mnih et al. 2016, §4).
#[derive(Clone, Debug, PartialEq)]
pub struct RmsProp {
    /// Hyper-parameters.
    pub config: RmsPropConfig,
    /// Running mean of squared gradients, in parameter order.
    pub square_avg: Vec<Vec<f32>>,
    /// The momentum buffers `b`, in parameter order (empty without momentum).
    pub momentum: Vec<Vec<f32>>,
    /// Steps taken.
    pub steps: u64,
}

impl RmsProp {
    /// Zero statistics for parameters of the given lengths.
    pub fn new(config: RmsPropConfig, lens: impl IntoIterator<Item = usize>) -> Self {
        let square_avg: Vec<Vec<f32>> = lens.into_iter().map(|n| vec![0.0; n]).collect();
        let momentum = if config.momentum == 0.0 {
            Vec::new()
        } else {
            square_avg.clone()
        };
        Self {
            config,
            square_avg,
            momentum,
            steps: 0,
        }
    }

    /// One step of `params` along `grads` (same layout).
    pub fn step(&mut self, params: &mut [Vec<f32>], grads: &[Vec<f32>]) {
        if self.config.momentum == 0.0 {
            for ((p, g), v) in params.iter_mut().zip(grads).zip(&mut self.square_avg) {
                rmsprop(p, g, v, &self.config);
            }
        } else {
            for (((p, g), v), b) in params
                .iter_mut()
                .zip(grads)
                .zip(&mut self.square_avg)
                .zip(&mut self.momentum)
            {
                rmsprop_momentum(p, g, v, b, &self.config);
            }
        }
        self.steps += 1;
    }
}

crate::host::with_simd! {
    /// [`rmsprop_momentum_update`] from its AVX-512 or AVX2 copy (the same bits).
    fn rmsprop_momentum = rmsprop_momentum_update(
        p: &mut [f32],
        g: &[f32],
        v: &mut [f32],
        b: &mut [f32],
        c: &RmsPropConfig,
    )
}

/// RMSProp with momentum on one parameter buffer, in `f32` as PyTorch's `RMSprop` computes
/// it (averages below `f32`'s smallest normal stored as zero, as [`rmsprop_update`] does).
#[inline(always)]
fn rmsprop_momentum_update(
    p: &mut [f32],
    g: &[f32],
    v: &mut [f32],
    b: &mut [f32],
    c: &RmsPropConfig,
) {
    let (lr, alpha, eps, mu) = (c.lr as f32, c.alpha as f32, c.eps as f32, c.momentum as f32);
    let decay = 1.0 - alpha;
    let n = p.len().min(g.len()).min(v.len()).min(b.len());
    let (p, g, v, b) = (&mut p[..n], &g[..n], &mut v[..n], &mut b[..n]);
    for i in 0..n {
        let gi = g[i];
        let nv = alpha * v[i] + decay * gi * gi;
        let nv = if nv < f32::MIN_POSITIVE { 0.0 } else { nv };
        v[i] = nv;
        let nb = mu * b[i] + gi / (nv.sqrt() + eps);
        b[i] = nb;
        p[i] -= lr * nb;
    }
}

/// Clips every gradient element into `[−limit, limit]` (per-element clipping, Banino et al.
/// 2018's for the grid network); returns how many elements it changed.
pub fn clip_elementwise(grads: &mut [Vec<f32>], limit: f32) -> usize {
    let mut clipped = 0;
    for v in grads.iter_mut().flatten() {
        let c = v.clamp(-limit, limit);
        clipped += usize::from(c != *v);
        *v = c;
    }
    clipped
}

crate::host::with_simd! {
    /// [`rmsprop_update`] from its AVX-512 or AVX2 copy where the CPU has one (16 or 8 lanes
    /// of `f32` instead of 4; the same bits). The shared RMSProp was a third of an A3C worker's time,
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
    use crate::host::{HostAdam, HostMlp};
    use crate::init::Activation;

    fn net(values: [f32; 2]) -> HostMlp {
        // A single 1→1 layer: y = w x + b.
        HostMlp::from_host(
            &[1, 1],
            Activation::Relu,
            vec![vec![values[0]], vec![values[1]]],
        )
    }

    #[test]
    fn soft_update_arithmetic() {
        let online = net([1.0, -2.0]);
        let mut target = net([3.0, 4.0]);
        for (t, o) in target.params_mut().iter_mut().zip(online.params()) {
            crate::host::soft_update(t, o, 0.25);
        }
        // 0.25·1 + 0.75·3 = 2.5; 0.25·(−2) + 0.75·4 = 2.5.
        assert_eq!(target.params(), [vec![2.5], vec![2.5]]);
        for (t, o) in target.params_mut().iter_mut().zip(online.params()) {
            crate::host::soft_update(t, o, 1.0);
        }
        assert_eq!(target.params(), online.params());
    }

    #[test]
    fn adam_first_step_moves_by_lr_against_the_gradient_sign() {
        let mut n = net([1.0, 0.0]);
        let mut opt = HostAdam::new(AdamConfig::with_lr(0.1), n.params());
        // loss = (w·2 + b)² at w=1, b=0: dL/dw = 2·2·2 = 8, dL/db = 4.
        let mut tape = crate::host::Tape::default();
        let y = n.forward(&[2.0], 1, &mut tape)[0];
        let mut g = n.zero_grads();
        n.backward(&mut tape, &[2.0 * y], &mut g);
        assert_eq!(g, [vec![8.0], vec![4.0]]);
        let mut params: Vec<&mut [f32]> =
            n.params_mut().iter_mut().map(Vec::as_mut_slice).collect();
        opt.step(&mut params, &g);
        let h = n.params();
        // Adam's first step is lr · sign(g) (up to ε).
        assert!(
            (h[0][0] - 0.9).abs() < 1e-6 && (h[1][0] + 0.1).abs() < 1e-6,
            "{h:?}"
        );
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
            momentum: 0.0,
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

    /// With momentum μ: `b₁ = g₁/(√v₁ + ε)`, `θ₁ = θ₀ − η b₁`; `b₂ = μ b₁ + g₂/(√v₂ + ε)`.
    /// Per-element clipping clamps each value and counts the ones it changed.
    #[test]
    fn rmsprop_with_momentum_and_elementwise_clipping() {
        let cfg = RmsPropConfig {
            lr: 0.1,
            alpha: 0.9,
            eps: 0.0,
            momentum: 0.5,
        };
        let mut opt = RmsProp::new(cfg, [1]);
        let mut theta = vec![vec![1.0f32]];
        opt.step(&mut theta, &[vec![2.0]]);
        let (v1, b1) = (0.4f64, 2.0 / 0.4f64.sqrt());
        assert!(
            (f64::from(theta[0][0]) - (1.0 - 0.1 * b1)).abs() < 1e-6,
            "{theta:?}"
        );
        opt.step(&mut theta, &[vec![-1.0]]);
        let v2 = 0.9 * v1 + 0.1;
        let b2 = 0.5 * b1 - 1.0 / v2.sqrt();
        let want = 1.0 - 0.1 * b1 - 0.1 * b2;
        assert!(
            (f64::from(theta[0][0]) - want).abs() < 1e-6,
            "{theta:?} vs {want}"
        );
        assert!((f64::from(opt.momentum[0][0]) - b2).abs() < 1e-6);
        let mut g = vec![vec![1e-6f32, -3e-5, 2e-5], vec![0.0]];
        assert_eq!(clip_elementwise(&mut g, 1e-5), 2);
        assert_eq!(g, [vec![1e-6, -1e-5, 1e-5], vec![0.0]]);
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
