//! PPO with fixed-length rollouts, as Stable-Baselines3 and CleanRL structure it
//! (`rollout_steps`): `envs` environments play on across updates; every `rollout_steps` steps
//! of each, the [`RolloutBuffer`]'s segments — episodes cut at the rollout's end and
//! bootstrapped there — make one update.
//!
//! Episode numbering keeps the trainer's contract: an environment that finishes an episode
//! resets at once with the next unplayed training episode `e` (the game seeded
//! `derive_seed(seed, e)`, exploration from `e`'s own generator), the environments taking
//! them in slot order at each step. Rows are handed to the trainer in episode order; an
//! episode that ends before an earlier one is held until that one is written.
//!
//! A checkpoint falls between two steps, usually inside a rollout and inside every
//! environment's episode. It stores the buffer, the held rows and, for each environment, its
//! episode, its generator and the actions sent to the game since the episode's reset; a
//! resumed run replays those actions from the reset (the game is deterministic given its
//! seed and actions) and checks that they lead to the stored observation, so it continues
//! exactly where the uninterrupted run would be.

use super::{Objective, Ppo, PpoConfig};
use crate::LearnError;
use crate::adapters::env::{Environment, EpisodeSummary};
use crate::common::actors::{Actors, Playing};
use crate::common::onpolicy::ReturnNorm;
use crate::common::rollout::RolloutBuffer;
use crate::common::{Agent, UpdateStats, rng_from_json, rng_to_json};
use crate::training::trainer::{FamilyRun, Finished, Run};
use explorer_nn::tensors::TensorMap;
use std::collections::BTreeMap;
use std::ops::Range;

/// A finished episode whose row is not written yet.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
struct HeldRow {
    report: EpisodeSummary,
    steps: u64,
    updates: u64,
    stats: UpdateStats,
}

/// PPO with fixed-length rollouts as the [`trainer`](crate::training::trainer) drives it (module docs).
pub struct PpoRolloutRun<E> {
    actors: Actors<E>,
    ppo: Ppo,
    rollout_steps: usize,
    buffer: RolloutBuffer,
    /// Steps of every environment in the current rollout.
    steps_in_rollout: usize,
    /// The next training episode no environment has started.
    next_episode: u64,
    held: BTreeMap<u64, HeldRow>,
    /// Restored from a checkpoint: the environments replay their episodes before playing on.
    replay: Option<Vec<Vec<f32>>>,
    /// The reward scaling of `normalize_reward`.
    reward_norm: Option<ReturnNorm>,
}

impl<E: Environment> PpoRolloutRun<E> {
    /// A fresh learner (networks from stream 0 of `seed`) with `cfg.envs` environments.
    pub fn new(
        make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
        cfg: &PpoConfig,
        objective: Objective,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let rollout_steps = cfg.rollout_steps.ok_or_else(|| {
            LearnError::config("ppo.rollout_steps", "fixed-length rollouts need a length")
        })?;
        let envs = (0..cfg.envs).map(make_env).collect::<Result<Vec<E>, _>>()?;
        let ppo = super::train::learner_for(&envs, cfg, objective, seed)?;
        Ok(Self {
            buffer: RolloutBuffer::new(envs.len()),
            actors: Actors::new(envs),
            ppo,
            rollout_steps,
            steps_in_rollout: 0,
            next_episode: 0,
            held: BTreeMap::new(),
            replay: None,
            reward_norm: cfg
                .normalize_reward
                .then(|| ReturnNorm::new(cfg.envs, cfg.common.gamma)),
        })
    }

    /// The trained learner.
    pub fn into_learner(self) -> Ppo {
        self.ppo
    }

    /// Slot `s` starts the next unplayed episode.
    fn start_next(&mut self, s: usize, seed: u64) -> Result<(), LearnError> {
        let episode = self.next_episode;
        self.next_episode += 1;
        self.actors.start(s, seed, episode, &mut self.buffer)
    }

    /// One step of every environment with one batched policy evaluation; an update when the
    /// rollout is full.
    fn step(&mut self, run: &Run<'_, ()>) -> Result<(), LearnError> {
        let ppo = &self.ppo;
        let ended = self.actors.step(
            |x, k| ppo.policy(x.to_vec(), k, &mut []),
            &mut self.buffer,
            self.reward_norm.as_mut(),
        )?;
        for e in ended {
            let row = HeldRow {
                report: e.report,
                steps: e.steps,
                updates: self.ppo.updates,
                stats: self.ppo.last,
            };
            self.held.insert(e.episode, row);
            self.start_next(e.slot, run.seed())?;
        }
        self.steps_in_rollout += 1;
        if self.steps_in_rollout == self.rollout_steps {
            self.actors.cut(&mut self.buffer);
            let batch = self.buffer.take();
            self.ppo.update(&batch, run.progress());
            self.steps_in_rollout = 0;
        }
        Ok(())
    }

    /// Hands the held rows that are due, in episode order, up to (not including) `end`.
    fn hand_back(&mut self, run: &mut Run<'_, ()>, end: u64) -> Result<(), LearnError> {
        while run.next_row() < end && !run.steps_spent() {
            let Some(row) = self.held.remove(&run.next_row()) else {
                break;
            };
            run.finished(Finished {
                episode: run.next_row(),
                report: row.report,
                steps: row.steps,
                updates: row.updates,
                stats: row.stats,
                payload: (),
            })?;
        }
        Ok(())
    }
}

impl<E: Environment> FamilyRun for PpoRolloutRun<E> {
    type Episode = ();
    const REPLAYS_UNWRITTEN: bool = true;

    fn play(&mut self, episodes: Range<u64>, run: &mut Run<'_, ()>) -> Result<(), LearnError> {
        if !self.actors.any_playing() {
            for s in 0..self.actors.len() {
                self.start_next(s, run.seed())?;
            }
        }
        if let Some(observations) = self.replay.take() {
            self.actors.replay(run.seed(), &observations)?;
        }
        loop {
            self.hand_back(run, episodes.end)?;
            if run.next_row() >= episodes.end || run.time_up() {
                return Ok(());
            }
            self.step(run)?;
        }
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let (od, ad) = (self.ppo.obs_dim, self.ppo.act_dim);
        let agent = self.ppo.save(t);
        let buffer = self.buffer.save(t, "rollout", od, ad);
        let mut envs = Vec::new();
        for (s, p) in self.actors.slots.iter().flatten().enumerate() {
            t.insert(
                format!("env{s}.sent"),
                vec![p.sent.len() / ad, ad],
                p.sent.clone(),
            );
            t.insert(
                format!("env{s}.observation"),
                vec![1, od],
                self.actors.envs[s].observation().to_vec(),
            );
            envs.push(serde_json::json!({
                "episode": p.episode,
                "steps": p.sent.len() / ad,
                "rng": rng_to_json(&p.rng),
            }));
        }
        let held: Vec<(u64, HeldRow)> = self.held.iter().map(|(&e, &r)| (e, r)).collect();
        serde_json::json!({
            "agent": agent,
            "rollout": buffer,
            "steps_in_rollout": self.steps_in_rollout,
            "next_episode": self.next_episode,
            "envs": envs,
            "held": held,
            "return_norm": self.reward_norm.as_ref().map(ReturnNorm::to_json),
        })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let (od, ad, k) = (self.ppo.obs_dim, self.ppo.act_dim, self.actors.len());
        self.ppo.load(t, &state["agent"])?;
        self.buffer = RolloutBuffer::load(t, &state["rollout"], "rollout", k, od, ad)?;
        let bad = |what: &str| LearnError::Checkpoint(format!("state.json `{what}`"));
        self.steps_in_rollout = state["steps_in_rollout"]
            .as_u64()
            .ok_or_else(|| bad("steps_in_rollout"))? as usize;
        if self.steps_in_rollout >= self.rollout_steps {
            return Err(bad("steps_in_rollout"));
        }
        self.next_episode = state["next_episode"]
            .as_u64()
            .ok_or_else(|| bad("next_episode"))?;
        let envs = state["envs"].as_array().ok_or_else(|| bad("envs"))?;
        // A checkpoint of a session stopped before its first step has no episodes yet.
        if !envs.is_empty() && envs.len() != k {
            return Err(LearnError::Checkpoint(format!(
                "the checkpoint has {} environments, the settings {k}",
                envs.len()
            )));
        }
        let (mut playing, mut observations) = (Vec::new(), Vec::new());
        for (s, e) in envs.iter().enumerate() {
            let steps = e["steps"].as_u64().ok_or_else(|| bad("envs.steps"))? as usize;
            playing.push(Playing {
                episode: e["episode"].as_u64().ok_or_else(|| bad("envs.episode"))?,
                rng: rng_from_json(&e["rng"])?,
                sent: t.take_shaped(&format!("env{s}.sent"), &[steps, ad])?,
            });
            observations.push(t.take_shaped(&format!("env{s}.observation"), &[1, od])?);
        }
        let held: Vec<(u64, HeldRow)> = serde_json::from_value(state["held"].clone())
            .map_err(|e| LearnError::Checkpoint(format!("state.json `held`: {e}")))?;
        self.held = held.into_iter().collect();
        if let Some(norm) = &mut self.reward_norm {
            *norm = ReturnNorm::from_json(&state["return_norm"], k, norm.gamma())?;
        }
        self.replay = (!playing.is_empty()).then_some(observations);
        if !playing.is_empty() {
            self.actors.slots = playing.into_iter().map(Some).collect();
        }
        Ok(())
    }

    fn updates(&self) -> u64 {
        self.ppo.updates
    }
}
