//! PPO as the trainer drives it: batches of whole episodes played side by side, one batched
//! policy evaluation per step, the update when a batch is complete, and checkpoints that
//! store the finished episodes of an unfinished batch.

use super::{Objective, Ppo, PpoConfig};
use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::onpolicy::{Trajectory, clip_action, episode_rng, sample_action};
use crate::common::rollout::{load_segments, save_segments};
use crate::common::{Agent, derive_seed};
use crate::training::trainer::{FamilyRun, Finished, Run, episode_report};
use explorer_nn::tensors::TensorMap;
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// An episode being played in one environment slot.
struct Playing {
    rng: ChaCha8Rng,
    traj: Trajectory,
}

/// PPO's family as the [`trainer`](crate::training::trainer) drives it: batches of whole episodes
/// played side by side, one batched policy evaluation per step, and the update once a
/// batch's episodes are all written.
///
/// Batch `b` holds training episodes `[bK, bK + K)`, `K = episodes_per_batch`; episode `e`
/// plays in slot `e − bK` with its own exploration generator, and every step evaluates the
/// policy on one `[K, obs]` matrix (idle slots are zero rows), so an episode's trajectory
/// depends only on the policy and on `e` — which is why a batch may be played in parts (a
/// checkpoint inside it, a resumed session). The finished episodes of an unfinished batch
/// (`pending`) are part of the checkpoint; episodes still running when a session stops are
/// dropped and replayed identically by `--resume`.
pub struct PpoRun<E> {
    envs: Vec<E>,
    ppo: Ppo,
    pending: Vec<Trajectory>,
}

impl<E: Environment> PpoRun<E> {
    /// A fresh learner (networks from stream 0 of `seed`) with one environment per slot.
    pub fn new(
        make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
        cfg: &PpoConfig,
        objective: Objective,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let envs = (0..cfg.episodes_per_batch)
            .map(make_env)
            .collect::<Result<Vec<E>, _>>()?;
        let ppo = learner_for(&envs, cfg, objective, seed)?;
        Ok(Self {
            envs,
            ppo,
            pending: Vec::new(),
        })
    }

    /// The trained learner.
    pub fn into_learner(self) -> Ppo {
        self.ppo
    }

    /// Plays episodes `from..to` of one batch side by side until they end or time is up,
    /// updating when the batch is complete.
    fn play_batch(
        &mut self,
        from: u64,
        to: u64,
        run: &mut Run<'_, Trajectory>,
    ) -> Result<(), LearnError> {
        let k = self.envs.len();
        let batch_start = from / k as u64 * k as u64;
        let mut slots: Vec<Option<Playing>> = (0..k).map(|_| None).collect();
        for e in from..to {
            let s = (e - batch_start) as usize;
            slots[s] = Some(start_episode(&mut self.envs[s], run.seed(), e)?);
        }
        let mut x = vec![0.0f32; k * self.ppo.obs_dim];
        // Every episode of the part starts here, with a fresh recurrent state.
        let mut h = vec![0.0f32; k * self.ppo.state_dim()];
        while slots.iter().any(Option::is_some) {
            if run.time_up() {
                return Ok(());
            }
            for t in step_slots(&mut self.envs, &mut slots, &self.ppo, &mut x, &mut h)? {
                let written = run.finished(Finished {
                    episode: t.episode,
                    report: t.report,
                    steps: t.len() as u64,
                    updates: self.ppo.updates,
                    stats: self.ppo.last,
                    payload: t,
                })?;
                for t in written {
                    self.pending.push(t);
                    if self.pending.len() == k {
                        // The batch's first episode: how far the run had come when it began.
                        let first = self.pending[0].episode as f64;
                        self.ppo
                            .update(&self.pending, first / run.episodes().max(1) as f64);
                        self.pending.clear();
                    }
                }
            }
        }
        Ok(())
    }
}

impl<E: Environment> FamilyRun for PpoRun<E> {
    type Episode = Trajectory;
    const REPLAYS_UNWRITTEN: bool = true;

    fn play(
        &mut self,
        episodes: Range<u64>,
        run: &mut Run<'_, Trajectory>,
    ) -> Result<(), LearnError> {
        let k = self.envs.len() as u64;
        while run.next_row() < episodes.end && !run.time_up() {
            let from = run.next_row();
            let to = ((from / k + 1) * k).min(episodes.end);
            self.play_batch(from, to, run)?;
        }
        Ok(())
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let agent = self.ppo.save(t);
        let (od, ad) = (self.ppo.obs_dim, self.ppo.act_dim);
        let pending = save_segments(t, "pending", &self.pending, od, ad);
        serde_json::json!({ "agent": agent, "pending": pending })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        self.ppo.load(t, &state["agent"])?;
        let (od, ad) = (self.ppo.obs_dim, self.ppo.act_dim);
        self.pending = load_segments(t, &state["pending"], "pending", od, ad)?;
        Ok(())
    }

    fn updates(&self) -> u64 {
        self.ppo.updates
    }
}

/// A fresh learner for environments like `envs` (networks drawn from stream 0 of `seed`).
pub(super) fn learner_for<E: Environment>(
    envs: &[E],
    cfg: &PpoConfig,
    objective: Objective,
    seed: u64,
) -> Result<Ppo, LearnError> {
    let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
    Ppo::new(
        cfg.clone(),
        objective,
        obs_dim,
        act_dim,
        crate::common::stream_rng(seed, crate::common::streams::LEARNER),
    )
}

/// One step of every playing slot with one batched policy evaluation (`x` is the `[K, obs]`
/// scratch matrix, idle slots zero rows); returns the episodes that ended.
fn step_slots<E: Environment>(
    envs: &mut [E],
    slots: &mut [Option<Playing>],
    ppo: &Ppo,
    x: &mut [f32],
    h: &mut [f32],
) -> Result<Vec<Trajectory>, LearnError> {
    let (k, od, ad) = (slots.len(), ppo.obs_dim, ppo.act_dim);
    for (s, slot) in slots.iter().enumerate() {
        let row = &mut x[s * od..(s + 1) * od];
        match slot {
            Some(_) => row.copy_from_slice(envs[s].observation()),
            None => row.fill(0.0),
        }
    }
    let (means, log_std) = ppo.policy(x.to_vec(), k, h);
    let mut finished = Vec::new();
    for (s, slot) in slots.iter_mut().enumerate() {
        let Some(p) = slot else { continue };
        let raw = sample_action(&means[s * ad..(s + 1) * ad], &log_std, &mut p.rng);
        p.traj.obs.extend_from_slice(envs[s].observation());
        let step = envs[s].step(&clip_action(&raw))?;
        p.traj.actions.extend_from_slice(&raw);
        p.traj.rewards.push(step.reward as f32);
        if step.done() {
            let mut p = slot.take().expect("playing");
            p.traj.terminated = step.terminated;
            p.traj.final_obs = envs[s].observation().to_vec();
            p.traj.report = episode_report(&step)?;
            finished.push(p.traj);
        }
    }
    Ok(finished)
}

/// A new episode `episode` of the run seeded `seed` in `env`: reset, with its own
/// exploration generator.
fn start_episode<E: Environment>(
    env: &mut E,
    seed: u64,
    episode: u64,
) -> Result<Playing, LearnError> {
    env.reset(derive_seed(seed, episode))?;
    Ok(Playing {
        rng: episode_rng(seed, episode),
        traj: Trajectory::empty(episode),
    })
}

/// Throughput of PPO on `envs` (one per slot): samples per second of collecting one batch of
/// whole episodes, and of the update on it, over `batches` batches (after one warm-up).
pub fn bench<E: Environment>(
    envs: &mut [E],
    cfg: &PpoConfig,
    objective: Objective,
    batches: usize,
) -> Result<(f64, f64, u64), LearnError> {
    let mut ppo = learner_for(envs, cfg, objective, 0)?;
    let (k, obs_dim) = (envs.len(), ppo.obs_dim);
    let mut x = vec![0.0f32; k * obs_dim];
    let (mut collect_s, mut update_s, mut samples) = (0.0, 0.0, 0u64);
    for b in 0..=batches {
        let t = std::time::Instant::now();
        let mut slots = Vec::with_capacity(k);
        for (s, env) in envs.iter_mut().enumerate() {
            slots.push(Some(start_episode(env, 0, (b * k + s) as u64)?));
        }
        let mut batch = Vec::new();
        let mut h = vec![0.0f32; k * ppo.state_dim()];
        while slots.iter().any(Option::is_some) {
            batch.extend(step_slots(envs, &mut slots, &ppo, &mut x, &mut h)?);
        }
        let collected = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        ppo.update(&batch, 0.0);
        if b > 0 {
            collect_s += collected;
            update_s += t.elapsed().as_secs_f64();
            samples += batch.iter().map(|t| t.len() as u64).sum::<u64>();
        }
    }
    Ok((
        samples as f64 / collect_s,
        samples as f64 / update_s,
        samples,
    ))
}
