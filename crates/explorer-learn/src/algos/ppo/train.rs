//! PPO as the trainer drives it: batches of whole episodes played side by side, one batched
//! policy evaluation per step, the update when a batch is complete, and checkpoints that
//! store the finished episodes of an unfinished batch.

use super::{Objective, Ppo, PpoConfig};
use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::Agent;
use crate::common::actors::Actors;
use crate::common::onpolicy::Trajectory;
use crate::common::rollout::{RolloutBuffer, load_segments, save_segments};
use crate::training::trainer::{FamilyRun, Finished, Run};
use explorer_nn::tensors::TensorMap;
use std::ops::Range;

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
    actors: Actors<E>,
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
            actors: Actors::new(envs),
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
        let k = self.actors.len();
        let batch_start = from / k as u64 * k as u64;
        let mut buffer = RolloutBuffer::new(k);
        for e in from..to {
            let s = (e - batch_start) as usize;
            self.actors.start(s, run.seed(), e, &mut buffer)?;
        }
        // Every episode of the part starts here, with a fresh recurrent state.
        let mut h = vec![0.0f32; k * self.ppo.state_dim()];
        while self.actors.any_playing() {
            if run.time_up() {
                // The episodes still running are dropped (replayed by `--resume`).
                self.actors.slots.iter_mut().for_each(|s| *s = None);
                return Ok(());
            }
            let ppo = &self.ppo;
            let ended =
                self.actors
                    .step(|x, k| ppo.policy(x.to_vec(), k, &mut h), &mut buffer, None)?;
            for (e, t) in ended.iter().zip(buffer.take()) {
                let written = run.finished(Finished {
                    episode: e.episode,
                    report: e.report,
                    steps: e.steps,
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
        let k = self.actors.len() as u64;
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

/// Throughput of PPO on `envs` (one per slot): samples per second of collecting one batch of
/// whole episodes, and of the update on it, over `batches` batches (after one warm-up).
pub fn bench<E: Environment>(
    envs: Vec<E>,
    cfg: &PpoConfig,
    objective: Objective,
    batches: usize,
) -> Result<(f64, f64, u64), LearnError> {
    let mut ppo = learner_for(&envs, cfg, objective, 0)?;
    let mut actors = Actors::new(envs);
    let k = actors.len();
    let (mut collect_s, mut update_s, mut samples) = (0.0, 0.0, 0u64);
    for b in 0..=batches {
        let t = std::time::Instant::now();
        let mut buffer = RolloutBuffer::new(k);
        for s in 0..k {
            actors.start(s, 0, (b * k + s) as u64, &mut buffer)?;
        }
        let mut h = vec![0.0f32; k * ppo.state_dim()];
        while actors.any_playing() {
            actors.step(|x, k| ppo.policy(x.to_vec(), k, &mut h), &mut buffer, None)?;
        }
        let batch = buffer.take();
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
