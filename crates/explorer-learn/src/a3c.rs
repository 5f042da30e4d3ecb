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
use crate::env::{Environment, EpisodeSummary};
use crate::nn::{
    Activation, Devices, Mlp, Params, matrix, params_to_host, set_params_from_host, to_host,
};
use crate::onpolicy::{
    GaussianActor, OnPolicyConfig, clip_action, deterministic_action, episode_rng, gae,
    sample_action,
};
use crate::optim::{RmsProp, RmsPropConfig, clip_host_grad_norm, grads_of};
use crate::runner::{EpisodeRow, RunLog, TrainOptions, TrainSummary, episode_report, with_threads};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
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
        serde_json::json!({
            "updates": g.updates,
            "rmsprop_steps": [g.actor_opt.steps, g.critic_opt.steps],
            "rng": crate::common::rng_to_json(&self.rng),
        })
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let bad = |what: &str| LearnError::Checkpoint(format!("a3c state: bad `{what}`"));
        let steps: [u64; 2] = serde_json::from_value(state["rmsprop_steps"].clone())
            .map_err(|_| bad("rmsprop_steps"))?;
        let mut take = |name: &str, names: Vec<String>, suffix: &str| {
            names
                .iter()
                .map(|p| t.take(&format!("{name}.{p}{suffix}")))
                .collect::<Result<Vec<_>, _>>()
        };
        let (an, cn) = (self.policy.param_names(), self.critic.param_names());
        let actor = take("actor", an.clone(), "")?;
        let actor_v = take("actor", an, ".rmsprop_v")?;
        let critic = take("critic", cn.clone(), "")?;
        let critic_v = take("critic", cn, ".rmsprop_v")?;
        let check = |host: &[Vec<f32>], net: &[burn::tensor::Tensor<2>]| {
            host.len() == net.len()
                && host
                    .iter()
                    .zip(net)
                    .all(|(h, p)| h.len() == p.dims().iter().product::<usize>())
        };
        if !check(&actor, self.policy.params()) || !check(&critic, self.critic.params()) {
            return Err(bad("network shapes"));
        }
        {
            let mut g = self.global();
            g.actor = actor;
            g.critic = critic;
            g.actor_opt.square_avg = actor_v;
            g.actor_opt.steps = steps[0];
            g.critic_opt.square_avg = critic_v;
            g.critic_opt.steps = steps[1];
            g.updates = state["updates"].as_u64().ok_or_else(|| bad("updates"))?;
        }
        self.rng = crate::common::rng_from_json(&state["rng"])?;
        self.refresh_policy();
        Ok(())
    }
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

    fn set_limit(&self, limit: u64) {
        self.lock().limit = limit;
        self.wake.notify_all();
    }

    fn close(&self) {
        self.lock().closed = true;
        self.wake.notify_all();
    }
}

/// A worker's message to the coordinator.
enum Msg {
    Finished {
        episode: u64,
        report: EpisodeSummary,
        updates: u64,
        stats: UpdateStats,
    },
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
                let msg = Msg::Finished {
                    episode: e,
                    report: episode_report(&step)?,
                    updates: lock().updates,
                    stats: UpdateStats {
                        critic_loss: sum.critic_loss / k,
                        actor_loss: sum.actor_loss / k,
                        alpha: 0.0,
                    },
                };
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

/// The A3C training loop (see [`crate::session::train`] for the contract): the calling
/// thread coordinates — it hands out episodes, writes the rows in episode order and takes
/// the checkpoints — while `W` workers, each in a one-thread tensor pool with the
/// environment of its slot, learn.
///
/// Checkpoints fall between episodes: when one is due the coordinator stops handing out
/// episodes, waits for those in flight, saves, and continues.
pub fn train<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    cfg: &A3cConfig,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    let w = cfg.resolved_workers();
    let mut envs = (0..w).map(make_env).collect::<Result<Vec<E>, _>>()?;
    let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
    let mut a3c = A3c::new(
        cfg.clone(),
        obs_dim,
        act_dim,
        crate::common::stream_rng(opts.seed, 0),
        Devices::flex(),
    )?;
    let (mut log, restored) = RunLog::open(opts)?;
    if let Some((mut t, json)) = restored {
        a3c.load(&mut t, &json["agent"]).map_err(|e| {
            crate::runner::in_checkpoint(&opts.out.join(crate::runner::CHECKPOINT_DIR), e)
        })?;
    }
    let session_end = opts.stop_after.map_or(opts.episodes, |n| {
        (log.state.episode + n).min(opts.episodes)
    });
    let next_stop = |from: u64| -> u64 {
        let every = opts.checkpoint_every;
        let ckpt = from
            .checked_div(every)
            .map_or(u64::MAX, |q| (q + 1) * every);
        ckpt.min(session_end)
    };
    let sched = Scheduler {
        state: Mutex::new(Sched {
            next: log.state.episode,
            limit: next_stop(log.state.episode),
            closed: log.state.episode >= session_end,
        }),
        wake: Condvar::new(),
    };
    let shared = Shared {
        global: &a3c.global,
        sched: &sched,
        cfg,
        seed: opts.seed,
        obs_dim,
        act_dim,
    };
    let (tx, rx) = mpsc::channel::<Msg>();
    let mut failure: Option<LearnError> = None;
    std::thread::scope(|scope| -> Result<(), LearnError> {
        for env in envs.iter_mut() {
            let (tx, sh) = (tx.clone(), &shared);
            scope.spawn(move || {
                let r = with_threads(1, || worker(env, sh, &tx)).and_then(|r| r);
                if let Err(e) = r {
                    let _ = tx.send(Msg::Failed(e));
                }
            });
        }
        drop(tx);
        // The loop runs in a closure so that the scheduler is closed on every path out of
        // it: the workers wait in `Scheduler::take` until it is, and an error returned
        // early (a failed CSV or checkpoint write) must fail the run, not hang it.
        let result = (|| -> Result<(), LearnError> {
            let mut buffered: BTreeMap<u64, (EpisodeSummary, u64, UpdateStats)> = BTreeMap::new();
            let mut stopping = false;
            while !sched.lock().closed {
                let limit = sched.lock().limit;
                if log.state.episode >= limit {
                    // Every episode handed out is written: a checkpoint or the end is due.
                    if stopping || log.checkpoint_due(opts) {
                        save_checkpoint(&mut log, &a3c)?;
                    }
                    if stopping || log.state.episode >= session_end {
                        break;
                    }
                    sched.set_limit(next_stop(log.state.episode));
                    continue;
                }
                if !stopping && log.time_up(opts) {
                    stopping = true;
                    let mut s = sched.lock();
                    s.limit = s.next;
                    continue;
                }
                match rx.recv_timeout(Duration::from_millis(100)) {
                    Ok(Msg::Finished {
                        episode,
                        report,
                        updates,
                        stats,
                    }) => {
                        buffered.insert(episode, (report, updates, stats));
                        while let Some((report, updates, stats)) =
                            buffered.remove(&log.state.episode)
                        {
                            log.state.total_steps += report.steps as u64;
                            let row = log.row(report, updates, stats);
                            log.write(&row)?;
                            on_episode(&row);
                        }
                    }
                    Ok(Msg::Failed(e)) => {
                        failure = Some(e);
                        break;
                    }
                    Err(mpsc::RecvTimeoutError::Timeout) => {}
                    Err(mpsc::RecvTimeoutError::Disconnected) => {
                        failure = Some(LearnError::Checkpoint(
                            "a3c: every worker stopped before the run ended".into(),
                        ));
                        break;
                    }
                }
            }
            Ok(())
        })();
        sched.close();
        result
    })?;
    if let Some(e) = failure {
        return Err(e);
    }
    let updates = a3c.updates();
    a3c.refresh_policy();
    log.finish(updates)
}

fn save_checkpoint(log: &mut RunLog, a3c: &A3c) -> Result<(), LearnError> {
    let mut t = TensorMap::default();
    let agent = a3c.save(&mut t);
    log.save(&t, serde_json::json!({ "agent": agent }))
}
