//! PPO as the trainer drives it: batches of whole episodes played side by side, one batched
//! policy evaluation per step, the update when a batch is complete, and checkpoints that
//! store the finished episodes of an unfinished batch.

use super::{Objective, Ppo, PpoConfig};
use crate::LearnError;
use crate::checkpoint::TensorMap;
use crate::common::{Agent, derive_seed};
use crate::env::Environment;
use crate::onpolicy::{Trajectory, clip_action, episode_rng, sample_action};
use crate::trainer::{Finished, Learner, Run, episode_report};
use rand_chacha::ChaCha8Rng;
use std::ops::Range;

/// An episode being played in one environment slot.
struct Playing {
    rng: ChaCha8Rng,
    traj: Trajectory,
}

/// PPO's family as the [`trainer`](crate::trainer) drives it: batches of whole episodes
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

impl<E: Environment> Learner for PpoRun<E> {
    type Episode = Trajectory;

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
        let pending = save_pending(t, &self.pending, self.ppo.obs_dim, self.ppo.act_dim);
        serde_json::json!({ "agent": agent, "pending": pending })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        self.ppo.load(t, &state["agent"])?;
        let (od, ad) = (self.ppo.obs_dim, self.ppo.act_dim);
        self.pending = load_pending(t, &state["pending"], od, ad)?;
        Ok(())
    }

    fn updates(&self) -> u64 {
        self.ppo.updates
    }
}

/// A fresh learner for environments like `envs` (networks drawn from stream 0 of `seed`).
fn learner_for<E: Environment>(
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
        traj: Trajectory {
            episode,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: false,
            final_obs: Vec::new(),
            report: crate::env::unfinished(),
        },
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

/// One finished episode of an unfinished batch in `state.json` (`pending`); its steps are
/// rows of the `pending.*` tensors.
#[derive(serde::Serialize, serde::Deserialize)]
struct PendingEpisode {
    episode: u64,
    steps: usize,
    terminated: bool,
    report: crate::env::EpisodeSummary,
}

/// Stores the finished episodes of an unfinished batch as `pending.*` tensors plus JSON.
pub(crate) fn save_pending(
    t: &mut TensorMap,
    pending: &[Trajectory],
    obs_dim: usize,
    act_dim: usize,
) -> serde_json::Value {
    let steps: usize = pending.iter().map(Trajectory::len).sum();
    let cat = |f: fn(&Trajectory) -> &[f32]| -> Vec<f32> {
        pending.iter().flat_map(|p| f(p).iter().copied()).collect()
    };
    t.insert("pending.obs", vec![steps, obs_dim], cat(|p| &p.obs));
    t.insert("pending.actions", vec![steps, act_dim], cat(|p| &p.actions));
    t.insert("pending.rewards", vec![steps], cat(|p| &p.rewards));
    t.insert(
        "pending.final_obs",
        vec![pending.len(), obs_dim],
        cat(|p| &p.final_obs),
    );
    let list: Vec<PendingEpisode> = pending
        .iter()
        .map(|p| PendingEpisode {
            episode: p.episode,
            steps: p.len(),
            terminated: p.terminated,
            report: p.report,
        })
        .collect();
    serde_json::to_value(list).expect("pending episodes serialise")
}

/// Inverse of [`save_pending`], checking every tensor's shape against the episodes' steps.
pub(crate) fn load_pending(
    t: &mut TensorMap,
    json: &serde_json::Value,
    obs_dim: usize,
    act_dim: usize,
) -> Result<Vec<Trajectory>, LearnError> {
    let list: Vec<PendingEpisode> = serde_json::from_value(json.clone())
        .map_err(|e| LearnError::Checkpoint(format!("state.json `pending`: {e}")))?;
    let steps: usize = list.iter().map(|p| p.steps).sum();
    let obs = t.take_shaped("pending.obs", &[steps, obs_dim])?;
    let actions = t.take_shaped("pending.actions", &[steps, act_dim])?;
    let rewards = t.take_shaped("pending.rewards", &[steps])?;
    let finals = t.take_shaped("pending.final_obs", &[list.len(), obs_dim])?;
    let mut out = Vec::with_capacity(list.len());
    let mut at = 0;
    for (i, p) in list.into_iter().enumerate() {
        let len = p.steps;
        out.push(Trajectory {
            episode: p.episode,
            obs: obs[at * obs_dim..(at + len) * obs_dim].to_vec(),
            actions: actions[at * act_dim..(at + len) * act_dim].to_vec(),
            rewards: rewards[at..at + len].to_vec(),
            terminated: p.terminated,
            final_obs: finals[i * obs_dim..(i + 1) * obs_dim].to_vec(),
            report: p.report,
        });
        at += len;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::EpisodeSummary;

    #[test]
    fn pending_episodes_round_trip() {
        let rep = EpisodeSummary {
            outcome: crate::env::Outcome::Win,
            steps: 2,
            episode_return: 1.25,
            mean_accumulated_reward: 0.1,
            bha: 0.3,
            facing_angle: 0.4,
            steps_in_range: 0,
            min_distance: 0.0,
        };
        let a = Trajectory {
            episode: 8,
            obs: vec![1.0, 2.0, 3.0, 4.0],
            actions: vec![0.5, -0.5],
            rewards: vec![0.1, 0.2],
            terminated: true,
            final_obs: vec![5.0, 6.0],
            report: rep,
        };
        let b = Trajectory {
            episode: 9,
            terminated: false,
            ..a.clone()
        };
        let mut t = TensorMap::default();
        let json = save_pending(&mut t, &[a.clone(), b.clone()], 2, 1);
        let json: serde_json::Value =
            serde_json::from_str(&serde_json::to_string(&json).unwrap()).unwrap();
        assert_eq!(load_pending(&mut t, &json, 2, 1).unwrap(), vec![a, b]);
    }
}
