//! Asynchronous Advantage Actor-Critic (§4.2.3, Eqs. 20–21; Mnih et al. 2016): W worker
//! threads, each with its own environment and a local copy `θ_i` of the global actor and
//! critic, push gradients asynchronously into the shared global networks `θ`, which one
//! RMSProp per network with statistics shared by all workers updates.
//!
//! A worker's loop, in the paper's order:
//! 1. **sync** — copy the global parameters into the local networks;
//! 2. **rollout** — play up to `n_steps` steps (Table 2's "global update steps": 10) or to
//!    the end of the episode with the local policy;
//! 3. **returns** — `R_φ = Σ_k γᵏ R_{t+k} + γⁿ V(S_{t+n}|θ_i^Q)` by GAE with λ (λ = 1: exactly
//!    these n-step returns), no bootstrap after a win, the final observation's value after a
//!    truncation; `Â = R_φ − V(S_t|θ_i^Q)`;
//! 4. **actor gradient**, Eq. 20 — `∇_{θ_i^μ} log π(A_t|S_t) Â` plus the entropy bonus;
//! 5. **critic gradient**, Eq. 21 — `∂(R_φ − V_i(S_t|θ_i^Q))² / ∂θ_i^Q`;
//! 6. **global update** — under one lock, shared RMSProp steps the global networks with the
//!    local gradients, and the worker copies the result back (step 1).
//!
//! Reproducibility: with one worker a run is deterministic and a resumed run equals an
//! uninterrupted one. With W > 1, which episode a worker plays and the order in which
//! updates reach the global networks depend on thread timing, so runs differ; each update
//! is still applied atomically (no Hogwild races), every training episode `e` is still the
//! game seeded `derive_seed(seed, e)`, rows are still written in episode order, and
//! checkpoints are consistent (they are taken when no episode is in flight).

use crate::LearnError;
use crate::checkpoint::TensorMap;
use crate::common::{Agent, UpdateStats, derive_seed};
use crate::dist::{gaussian_entropy, gaussian_log_prob};
use crate::env::Environment;
use crate::nn::{
    Activation, Devices, Mlp, Params, matrix, params_to_host, set_params_from_host, to_host,
};
use crate::onpolicy::{
    GaussianActor, OnPolicyConfig, clip_action, deterministic_action, episode_rng, gae,
    sample_action,
};
use crate::optim::{RmsProp, RmsPropConfig, clip_host_grad_norm, grads_of};
use crate::trainer::{Finished, Learner, Run, episode_report, with_threads};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::ops::Range;
use std::sync::mpsc;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

/// A3C settings. Field docs give the `paper` preset's value (Table 2) where it states one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct A3cConfig {
    /// The shared on-policy settings.
    #[serde(flatten)]
    pub common: OnPolicyConfig,
    /// Worker threads W; 0 means the number of cores available.
    pub workers: usize,
    /// Steps between global updates, n (Table 2's "global update steps": 10).
    pub n_steps: usize,
    /// RMSProp decay α (Table 2 says RMSProp; α = 0.99 as Mnih et al. and PyTorch).
    pub rmsprop_alpha: f64,
    /// RMSProp ε (10⁻⁵, as Stable-Baselines3's A2C).
    pub rmsprop_eps: f64,
}

impl A3cConfig {
    /// Table 2: actor 2FC-(obs, 1024, 2), critic 2FC-(obs, 1024, 1), actor lr 2×10⁻⁵, critic
    /// lr 10⁻⁴, γ = 0.9, 10 global update steps, RMSProp. Unstated (our choices): one
    /// worker per core, λ = 1 (n-step returns), entropy bonus 0.01, σ starting at 1,
    /// RMSProp α = 0.99, ε = 10⁻⁵, no clipping.
    pub fn paper() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![1024],
                actor_lr: 2e-5,
                critic_lr: 1e-4,
                gamma: 0.9,
                gae_lambda: 1.0,
                log_std_init: 0.0,
                entropy_coef: 0.01,
                value_coef: 1.0,
                max_grad_norm: None,
                normalize_obs: false,
                activation: Activation::Relu,
                orthogonal_init: false,
            },
            workers: 0,
            n_steps: 10,
            rmsprop_alpha: 0.99,
            rmsprop_eps: 1e-5,
        }
    }

    /// Our `fast` preset (docs/DECISIONS.md).
    pub fn fast() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![64, 64],
                actor_lr: 3e-4,
                critic_lr: 1e-3,
                gamma: 0.97,
                gae_lambda: 1.0,
                log_std_init: -0.5,
                entropy_coef: 0.0,
                value_coef: 1.0,
                max_grad_norm: Some(5.0),
                normalize_obs: false,
                activation: Activation::Relu,
                orthogonal_init: false,
            },
            ..Self::paper()
        }
    }

    /// Checks every field (errors name it, e.g. `a3c.n_steps`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.common.validate("a3c")?;
        if self.n_steps == 0 {
            return Err(LearnError::config("a3c.n_steps", "must be at least 1"));
        }
        if !(self.rmsprop_alpha > 0.0 && self.rmsprop_alpha < 1.0) {
            return Err(LearnError::config(
                "a3c.rmsprop_alpha",
                format!("must lie in (0, 1), got {}", self.rmsprop_alpha),
            ));
        }
        if self.rmsprop_eps.is_nan() || self.rmsprop_eps <= 0.0 {
            return Err(LearnError::config(
                "a3c.rmsprop_eps",
                format!("must be > 0, got {}", self.rmsprop_eps),
            ));
        }
        if self.common.normalize_obs {
            return Err(LearnError::config(
                "a3c.normalize_obs",
                "is not supported by A3C (its workers would need shared running statistics)",
            ));
        }
        Ok(())
    }

    /// The number of workers this machine runs (`workers`, or the cores when 0).
    pub fn resolved_workers(&self) -> usize {
        if self.workers > 0 {
            self.workers
        } else {
            std::thread::available_parallelism().map_or(1, usize::from)
        }
    }

    fn rmsprop(&self, lr: f64) -> RmsPropConfig {
        RmsPropConfig {
            lr,
            alpha: self.rmsprop_alpha,
            eps: self.rmsprop_eps,
        }
    }
}

/// The global networks θ^μ, θ^Q and their shared optimisers.
#[derive(Clone, Debug)]
struct Global {
    actor: Vec<Vec<f32>>,
    critic: Vec<Vec<f32>>,
    actor_opt: RmsProp,
    critic_opt: RmsProp,
    updates: u64,
}

/// An A3C learner: the global networks, and a copy of the global policy for acting.
pub struct A3c {
    cfg: A3cConfig,
    obs_dim: usize,
    act_dim: usize,
    global: Mutex<Global>,
    /// Template networks (shapes and names); `policy` also acts.
    policy: GaussianActor,
    critic: Mlp,
    rng: ChaCha8Rng,
    dev: Devices,
}

impl A3c {
    /// A fresh learner; the global actor, then critic, are initialised from `rng`.
    pub fn new(
        cfg: A3cConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
        dev: Devices,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let c = &cfg.common;
        let policy = c.actor(obs_dim, act_dim, &mut rng, &dev.plain);
        let critic = c.critic(obs_dim, &mut rng, &dev.plain);
        let actor_host = params_to_host(&policy);
        let critic_host = params_to_host(&critic);
        let global = Global {
            actor_opt: RmsProp::new(cfg.rmsprop(c.actor_lr), actor_host.iter().map(Vec::len)),
            critic_opt: RmsProp::new(cfg.rmsprop(c.critic_lr), critic_host.iter().map(Vec::len)),
            actor: actor_host,
            critic: critic_host,
            updates: 0,
        };
        Ok(Self {
            cfg,
            obs_dim,
            act_dim,
            global: Mutex::new(global),
            policy,
            critic,
            rng,
            dev,
        })
    }

    /// The settings.
    pub fn config(&self) -> &A3cConfig {
        &self.cfg
    }

    fn global(&self) -> std::sync::MutexGuard<'_, Global> {
        self.global.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Copies the global policy into the acting copy.
    fn refresh_policy(&mut self) {
        let host = self.global().actor.clone();
        set_params_from_host(&mut self.policy, host, &self.dev.plain);
    }
}

impl Agent for A3c {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        if explore {
            let x = matrix(obs.to_vec(), 1, self.obs_dim, &self.dev.plain);
            let mean = to_host(self.policy.mean(x));
            let log_std = to_host(self.policy.log_std());
            clip_action(&sample_action(&mean, &log_std, &mut self.rng))
        } else {
            deterministic_action(&self.policy, obs.to_vec(), self.obs_dim)
        }
    }

    fn updates(&self) -> u64 {
        self.global().updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let g = self.global();
        for (name, net, host, opt) in [
            ("actor", self.policy.params(), &g.actor, &g.actor_opt),
            ("critic", self.critic.params(), &g.critic, &g.critic_opt),
        ] {
            let names = if name == "actor" {
                self.policy.param_names()
            } else {
                self.critic.param_names()
            };
            for (((p, tensor), h), v) in names.iter().zip(net).zip(host).zip(&opt.square_avg) {
                let shape = tensor.dims().to_vec();
                t.insert(format!("{name}.{p}"), shape.clone(), h.clone());
                t.insert(format!("{name}.{p}.rmsprop_v"), shape, v.clone());
            }
        }
        serde_json::to_value(A3cState {
            updates: g.updates,
            rmsprop_steps: [g.actor_opt.steps, g.critic_opt.steps],
            rng: crate::common::rng_to_json(&self.rng),
        })
        .expect("the A3C state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: A3cState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("a3c state: {e}")))?;
        // Every tensor with the shape of the settings' networks.
        let mut take = |name: &str, net: &dyn Params, suffix: &str| {
            net.param_names()
                .iter()
                .zip(net.params())
                .map(|(p, tensor)| t.take_shaped(&format!("{name}.{p}{suffix}"), &tensor.dims()))
                .collect::<Result<Vec<_>, _>>()
        };
        let actor = take("actor", &self.policy, "")?;
        let actor_v = take("actor", &self.policy, ".rmsprop_v")?;
        let critic = take("critic", &self.critic, "")?;
        let critic_v = take("critic", &self.critic, ".rmsprop_v")?;
        {
            let mut g = self.global();
            g.actor = actor;
            g.critic = critic;
            g.actor_opt.square_avg = actor_v;
            g.actor_opt.steps = s.rmsprop_steps[0];
            g.critic_opt.square_avg = critic_v;
            g.critic_opt.steps = s.rmsprop_steps[1];
            g.updates = s.updates;
        }
        self.rng = crate::common::rng_from_json(&s.rng)?;
        self.refresh_policy();
        Ok(())
    }
}

/// What an A3C checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct A3cState {
    updates: u64,
    /// The actor's, then the critic's RMSProp steps.
    rmsprop_steps: [u64; 2],
    rng: serde_json::Value,
}

/// Hands out training episodes to the workers, up to a limit the coordinator moves.
struct Scheduler {
    state: Mutex<Sched>,
    wake: Condvar,
}

#[derive(Debug)]
struct Sched {
    next: u64,
    limit: u64,
    closed: bool,
}

impl Scheduler {
    fn lock(&self) -> std::sync::MutexGuard<'_, Sched> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The next episode to play, waiting while none may start; `None` once closed.
    fn take(&self) -> Option<u64> {
        let mut s = self.lock();
        loop {
            if s.closed {
                return None;
            }
            if s.next < s.limit {
                s.next += 1;
                return Some(s.next - 1);
            }
            s = self.wake.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn close(&self) {
        self.lock().closed = true;
        self.wake.notify_all();
    }
}

/// A worker's message to the coordinator.
enum Msg {
    Finished(Finished<()>),
    Failed(LearnError),
}

/// What every worker shares.
struct Shared<'a> {
    global: &'a Mutex<Global>,
    sched: &'a Scheduler,
    cfg: &'a A3cConfig,
    seed: u64,
    obs_dim: usize,
    act_dim: usize,
}

/// One worker thread: steps 1–6 of the module docs on the episodes the scheduler hands out.
fn worker<E: Environment>(
    env: &mut E,
    sh: &Shared<'_>,
    tx: &mpsc::Sender<Msg>,
) -> Result<(), LearnError> {
    let c = &sh.cfg.common;
    let dev = Devices::flex();
    let mut scratch = ChaCha8Rng::seed_from_u64(0);
    let mut actor = c.actor(sh.obs_dim, sh.act_dim, &mut scratch, &dev.grad);
    let mut critic = c.critic(sh.obs_dim, &mut scratch, &dev.grad);
    let lock = || sh.global.lock().unwrap_or_else(|e| e.into_inner());
    let (od, ad) = (sh.obs_dim, sh.act_dim);
    while let Some(e) = sh.sched.take() {
        // 1. sync
        {
            let g = lock();
            set_params_from_host(&mut actor, g.actor.clone(), &dev.grad);
            set_params_from_host(&mut critic, g.critic.clone(), &dev.grad);
        }
        env.reset(derive_seed(sh.seed, e))?;
        let mut rng = episode_rng(sh.seed, e);
        let (mut obs, mut acts, mut rewards) = (Vec::new(), Vec::new(), Vec::new());
        let mut sum = UpdateStats::default();
        let mut rounds = 0u64;
        loop {
            // 2. rollout
            let o = env.observation().to_vec();
            let pol = actor.frozen();
            let mean = to_host(pol.mean(matrix(o.clone(), 1, od, &dev.plain)));
            let raw = sample_action(&mean, &to_host(pol.log_std()), &mut rng);
            let step = env.step(&clip_action(&raw))?;
            obs.extend_from_slice(&o);
            acts.extend_from_slice(&raw);
            rewards.push(step.reward);
            if rewards.len() < sh.cfg.n_steps && !step.done() {
                continue;
            }
            // 3. returns: bootstrap from V(S_{t+n}) unless the episode was won.
            let n = rewards.len();
            let boot = if step.terminated {
                0.0
            } else {
                let x = matrix(env.observation().to_vec(), 1, od, &dev.plain);
                to_host(critic.frozen().forward(x))[0] as f64
            };
            let x = matrix(std::mem::take(&mut obs), n, od, &dev.grad);
            let v = critic.forward(x.clone());
            let values: Vec<f64> = to_host(v.clone().inner())
                .into_iter()
                .map(f64::from)
                .collect();
            let mut next_values: Vec<f64> = values[1..].to_vec();
            next_values.push(boot);
            let mut terminated = vec![false; n];
            terminated[n - 1] = step.terminated;
            let mut end = vec![false; n];
            end[n - 1] = true;
            let (adv, ret) = gae(
                &rewards,
                &values,
                &next_values,
                &terminated,
                &end,
                c.gamma,
                c.gae_lambda,
            );
            rewards.clear();
            let f32s = |v: &[f64]| v.iter().map(|&a| a as f32).collect::<Vec<_>>();
            // 4. actor gradient, Eq. 20 (ascent on log π · Â, plus the entropy bonus).
            let a = matrix(std::mem::take(&mut acts), n, ad, &dev.grad);
            let logp = gaussian_log_prob(actor.mean(x), actor.log_std(), a);
            let adv_t = matrix(f32s(&adv), n, 1, &dev.grad);
            let entropy = gaussian_entropy(actor.log_std()).mean();
            let actor_loss = (logp * adv_t).mean().neg() - entropy.mul_scalar(c.entropy_coef);
            // 5. critic gradient, Eq. 21.
            let r = matrix(f32s(&ret), n, 1, &dev.grad);
            let critic_loss = (v - r).square().mean().mul_scalar(c.value_coef);
            sum.actor_loss += actor_loss.clone().into_scalar::<f32>() as f64;
            sum.critic_loss += critic_loss.clone().into_scalar::<f32>() as f64;
            rounds += 1;
            let host_grads = |net: &dyn Params, g: &burn::tensor::Gradients| -> Vec<Vec<f32>> {
                grads_of_dyn(net, g).into_iter().map(to_host).collect()
            };
            let mut ga = host_grads(&actor, &actor_loss.backward());
            let mut gc = host_grads(&critic, &critic_loss.backward());
            if let Some(max) = c.max_grad_norm {
                clip_host_grad_norm(&mut ga, max);
                clip_host_grad_norm(&mut gc, max);
            }
            // 6. global update with shared RMSProp, then sync.
            {
                let mut g = lock();
                let Global {
                    actor: ref mut pa,
                    critic: ref mut pc,
                    ref mut actor_opt,
                    ref mut critic_opt,
                    ref mut updates,
                } = *g;
                actor_opt.step(pa, &ga);
                critic_opt.step(pc, &gc);
                *updates += 1;
                set_params_from_host(&mut actor, pa.clone(), &dev.grad);
                set_params_from_host(&mut critic, pc.clone(), &dev.grad);
            }
            if step.done() {
                let k = rounds as f64;
                let report = episode_report(&step)?;
                let msg = Msg::Finished(Finished {
                    episode: e,
                    report,
                    steps: u64::from(report.steps),
                    updates: lock().updates,
                    stats: UpdateStats {
                        critic_loss: sum.critic_loss / k,
                        actor_loss: sum.actor_loss / k,
                        alpha: 0.0,
                    },
                    payload: (),
                });
                if tx.send(msg).is_err() {
                    return Ok(());
                }
                break;
            }
        }
    }
    Ok(())
}

/// [`grads_of`] through a `dyn Params`.
fn grads_of_dyn(net: &dyn Params, grads: &burn::tensor::Gradients) -> Vec<burn::tensor::Tensor<2>> {
    struct View<'a>(&'a dyn Params);
    impl Params for View<'_> {
        fn params(&self) -> &[burn::tensor::Tensor<2>] {
            self.0.params()
        }
        fn set_params(&mut self, _: Vec<burn::tensor::Tensor<2>>) {
            unreachable!("read-only view")
        }
        fn param_names(&self) -> Vec<String> {
            self.0.param_names()
        }
    }
    grads_of(&View(net), grads)
}

/// A3C as the [`trainer`](crate::trainer) drives it: the calling thread coordinates — it
/// hands out the episodes of a range and passes each finished one to the trainer — while
/// `W` workers, each in a one-thread tensor pool with the environment of its slot, learn.
///
/// Checkpoints fall between episodes: a range ends at a checkpoint, so the workers stop
/// taking episodes there, and the range is over once those in flight are written. When
/// time is up the coordinator stops handing out episodes and waits for those in flight.
pub struct A3cRun<E> {
    envs: Vec<E>,
    a3c: A3c,
}

impl<E: Environment + Send> A3cRun<E> {
    /// A fresh learner (networks from stream 0 of `seed`) with one environment per worker.
    pub fn new(
        make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
        cfg: &A3cConfig,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let envs = (0..cfg.resolved_workers())
            .map(make_env)
            .collect::<Result<Vec<E>, _>>()?;
        let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
        let a3c = A3c::new(
            cfg.clone(),
            obs_dim,
            act_dim,
            crate::common::stream_rng(seed, crate::common::streams::LEARNER),
            Devices::flex(),
        )?;
        Ok(Self { envs, a3c })
    }
}

impl<E: Environment + Send> Learner for A3cRun<E> {
    type Episode = ();

    fn play(&mut self, episodes: Range<u64>, run: &mut Run<'_, ()>) -> Result<(), LearnError> {
        let sched = Scheduler {
            state: Mutex::new(Sched {
                next: episodes.start,
                limit: episodes.end,
                closed: false,
            }),
            wake: Condvar::new(),
        };
        let a3c = &self.a3c;
        let shared = Shared {
            global: &a3c.global,
            sched: &sched,
            cfg: &a3c.cfg,
            seed: run.seed(),
            obs_dim: a3c.obs_dim,
            act_dim: a3c.act_dim,
        };
        let (tx, rx) = mpsc::channel::<Msg>();
        std::thread::scope(|scope| {
            for env in self.envs.iter_mut() {
                let (tx, sh) = (tx.clone(), &shared);
                scope.spawn(move || {
                    let r = with_threads(1, || worker(env, sh, &tx)).and_then(|r| r);
                    if let Err(e) = r {
                        let _ = tx.send(Msg::Failed(e));
                    }
                });
            }
            drop(tx);
            // The scheduler is closed on every path out of `coordinate`: the workers wait in
            // `Scheduler::take` until it is, so an error returned early (a failed CSV
            // write) fails the run instead of hanging it.
            let result = coordinate(&sched, &rx, run);
            sched.close();
            result
        })
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        serde_json::json!({ "agent": self.a3c.save(t) })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        self.a3c.load(t, &state["agent"])
    }

    fn updates(&self) -> u64 {
        self.a3c.updates()
    }

    fn end_session(&mut self) {
        self.a3c.refresh_policy();
    }
}

/// The coordinator's loop over one range: receives the workers' episodes and passes them to
/// the trainer until every episode handed out is written; once time is up it hands out no
/// more.
fn coordinate(
    sched: &Scheduler,
    rx: &mpsc::Receiver<Msg>,
    run: &mut Run<'_, ()>,
) -> Result<(), LearnError> {
    let mut stopping = false;
    while run.next_row() < sched.lock().limit {
        if !stopping && run.time_up() {
            stopping = true;
            let mut s = sched.lock();
            s.limit = s.next;
            continue;
        }
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Msg::Finished(f)) => {
                run.finished(f)?;
            }
            Ok(Msg::Failed(e)) => return Err(e),
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(LearnError::Worker(
                    "a3c: every worker stopped before the run ended".into(),
                ));
            }
        }
    }
    Ok(())
}
