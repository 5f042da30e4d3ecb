//! The on-policy learners' rollout buffer: what N environments played since the last update,
//! as **segments** — runs of consecutive steps of one episode ([`Trajectory`]).
//!
//! A segment ends in one of three ways, and the advantage estimate (GAE, [`gae`]) treats
//! each as Stable-Baselines3's `RolloutBuffer` does:
//! - **termination** (a win): the last step is not bootstrapped;
//! - **truncation** (the time limit): bootstrapped from the value of the episode's final
//!   observation;
//! - **cut** (the rollout is full while the episode goes on): bootstrapped from the value of
//!   the next observation, from which the episode's next segment continues.
//!
//! Whole-episode batches (PPO's `episodes_per_batch`) are the case where every segment is a
//! whole episode; fixed-length rollouts (PPO's `rollout_steps`, Stable-Baselines3's and
//! CleanRL's structure) cut every environment's episode after the same number of steps.
//!
//! [`gae`]: crate::common::onpolicy::gae

use crate::LearnError;
use crate::adapters::env::EpisodeSummary;
use crate::common::onpolicy::Trajectory;
use explorer_nn::tensors::TensorMap;

/// The segments of N environments since the last update: each environment's open segment
/// (the steps of its current episode so far) and the closed ones, in the order they closed.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RolloutBuffer {
    open: Vec<Trajectory>,
    closed: Vec<Trajectory>,
}

impl RolloutBuffer {
    /// An empty buffer for `envs` environments, each at the start of episode 0.
    pub fn new(envs: usize) -> Self {
        Self {
            open: (0..envs).map(|_| segment(0)).collect(),
            closed: Vec::new(),
        }
    }

    /// Environment `env` starts episode `episode` (its open segment must be empty).
    pub fn start(&mut self, env: usize, episode: u64) {
        debug_assert!(self.open[env].is_empty(), "a segment left open");
        self.open[env] = segment(episode);
    }

    /// One step of environment `env`: the observation it acted on, the raw action and the
    /// reward.
    pub fn push(&mut self, env: usize, obs: &[f32], action: &[f32], reward: f64) {
        let s = &mut self.open[env];
        s.obs.extend_from_slice(obs);
        s.actions.extend_from_slice(action);
        s.rewards.push(reward as f32);
    }

    /// Steps in environment `env`'s open segment.
    pub fn open_len(&self, env: usize) -> usize {
        self.open[env].len()
    }

    /// Environment `env`'s episode ended: its segment closes as terminated (a win) or
    /// truncated, with the episode's final observation and report.
    pub fn end_episode(
        &mut self,
        env: usize,
        terminated: bool,
        final_obs: &[f32],
        report: EpisodeSummary,
    ) {
        let episode = self.open[env].episode;
        let mut s = std::mem::replace(&mut self.open[env], segment(episode));
        s.terminated = terminated;
        s.final_obs = final_obs.to_vec();
        s.report = report;
        self.closed.push(s);
    }

    /// The rollout is full while environment `env`'s episode goes on: its open segment (if
    /// it has steps) closes, bootstrapped from `next_obs`, and the episode continues in a
    /// new one.
    pub fn cut(&mut self, env: usize, next_obs: &[f32]) {
        if self.open[env].is_empty() {
            return;
        }
        let episode = self.open[env].episode;
        let mut s = std::mem::replace(&mut self.open[env], segment(episode));
        s.terminated = false;
        s.final_obs = next_obs.to_vec();
        self.closed.push(s);
    }

    /// The closed segments, handed over for an update (the open ones stay).
    pub fn take(&mut self) -> Vec<Trajectory> {
        std::mem::take(&mut self.closed)
    }

    /// Steps in the closed segments.
    pub fn closed_steps(&self) -> usize {
        self.closed.iter().map(Trajectory::len).sum()
    }

    /// Stores the buffer as `{prefix}.closed.*` and `{prefix}.open.*` tensors plus JSON.
    pub fn save(
        &self,
        t: &mut TensorMap,
        prefix: &str,
        obs_dim: usize,
        act_dim: usize,
    ) -> serde_json::Value {
        serde_json::json!({
            "closed": save_segments(t, &format!("{prefix}.closed"), &self.closed, obs_dim, act_dim),
            "open": save_segments(t, &format!("{prefix}.open"), &self.open, obs_dim, act_dim),
        })
    }

    /// Inverse of [`RolloutBuffer::save`]; the buffer must be for `envs` environments.
    pub fn load(
        t: &mut TensorMap,
        json: &serde_json::Value,
        prefix: &str,
        envs: usize,
        obs_dim: usize,
        act_dim: usize,
    ) -> Result<Self, LearnError> {
        let closed = load_segments(
            t,
            &json["closed"],
            &format!("{prefix}.closed"),
            obs_dim,
            act_dim,
        )?;
        let open = load_segments(
            t,
            &json["open"],
            &format!("{prefix}.open"),
            obs_dim,
            act_dim,
        )?;
        if open.len() != envs {
            return Err(LearnError::Checkpoint(format!(
                "the rollout buffer holds {} environments' segments, the settings have {envs}",
                open.len()
            )));
        }
        Ok(Self { open, closed })
    }
}

/// An empty segment of episode `episode`.
fn segment(episode: u64) -> Trajectory {
    Trajectory::empty(episode)
}

/// One segment in `state.json`; its steps are rows of the `{prefix}.*` tensors.
#[derive(serde::Serialize, serde::Deserialize)]
struct SegmentEntry {
    episode: u64,
    steps: usize,
    terminated: bool,
    /// Whether it has a final observation (an open segment has none yet).
    #[serde(default = "yes")]
    closed: bool,
    report: EpisodeSummary,
}

fn yes() -> bool {
    true
}

/// Stores segments as `{prefix}.obs`, `.actions`, `.rewards` and `.final_obs` tensors (the
/// steps of all segments, one after another) plus a JSON list of them.
pub(crate) fn save_segments(
    t: &mut TensorMap,
    prefix: &str,
    segments: &[Trajectory],
    obs_dim: usize,
    act_dim: usize,
) -> serde_json::Value {
    let steps: usize = segments.iter().map(Trajectory::len).sum();
    let cat = |f: fn(&Trajectory) -> &[f32]| -> Vec<f32> {
        segments.iter().flat_map(|p| f(p).iter().copied()).collect()
    };
    let finals: Vec<f32> = segments
        .iter()
        .filter(|s| !s.final_obs.is_empty())
        .flat_map(|s| s.final_obs.iter().copied())
        .collect();
    let closed = segments.iter().filter(|s| !s.final_obs.is_empty()).count();
    t.insert(
        format!("{prefix}.obs"),
        vec![steps, obs_dim],
        cat(|p| &p.obs),
    );
    t.insert(
        format!("{prefix}.actions"),
        vec![steps, act_dim],
        cat(|p| &p.actions),
    );
    t.insert(
        format!("{prefix}.rewards"),
        vec![steps],
        cat(|p| &p.rewards),
    );
    t.insert(format!("{prefix}.final_obs"), vec![closed, obs_dim], finals);
    let list: Vec<SegmentEntry> = segments
        .iter()
        .map(|p| SegmentEntry {
            episode: p.episode,
            steps: p.len(),
            terminated: p.terminated,
            closed: !p.final_obs.is_empty(),
            report: p.report,
        })
        .collect();
    serde_json::to_value(list).expect("segments serialise")
}

/// Inverse of [`save_segments`], checking every tensor's shape against the segments' steps.
pub(crate) fn load_segments(
    t: &mut TensorMap,
    json: &serde_json::Value,
    prefix: &str,
    obs_dim: usize,
    act_dim: usize,
) -> Result<Vec<Trajectory>, LearnError> {
    let list: Vec<SegmentEntry> = serde_json::from_value(json.clone())
        .map_err(|e| LearnError::Checkpoint(format!("state.json `{prefix}`: {e}")))?;
    let steps: usize = list.iter().map(|p| p.steps).sum();
    let closed = list.iter().filter(|p| p.closed).count();
    let obs = t.take_shaped(&format!("{prefix}.obs"), &[steps, obs_dim])?;
    let actions = t.take_shaped(&format!("{prefix}.actions"), &[steps, act_dim])?;
    let rewards = t.take_shaped(&format!("{prefix}.rewards"), &[steps])?;
    let finals = t.take_shaped(&format!("{prefix}.final_obs"), &[closed, obs_dim])?;
    let mut out = Vec::with_capacity(list.len());
    let (mut at, mut f) = (0, 0);
    for p in list {
        let len = p.steps;
        let final_obs = if p.closed {
            f += 1;
            finals[(f - 1) * obs_dim..f * obs_dim].to_vec()
        } else {
            Vec::new()
        };
        out.push(Trajectory {
            episode: p.episode,
            obs: obs[at * obs_dim..(at + len) * obs_dim].to_vec(),
            actions: actions[at * act_dim..(at + len) * act_dim].to_vec(),
            rewards: rewards[at..at + len].to_vec(),
            terminated: p.terminated,
            final_obs,
            report: p.report,
        });
        at += len;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapters::env::Outcome;

    fn report() -> EpisodeSummary {
        EpisodeSummary {
            outcome: Outcome::Win,
            steps: 3,
            episode_return: 1.5,
            ..crate::adapters::env::unfinished()
        }
    }

    /// Two environments, three steps each: env 0's episode 0 is won at its second step and
    /// episode 2 starts; env 1's episode 1 is cut by the rollout's end.
    fn filled() -> RolloutBuffer {
        let mut b = RolloutBuffer::new(2);
        b.start(0, 0);
        b.start(1, 1);
        for t in 0..3 {
            for env in 0..2 {
                let v = (10 * env + t) as f32;
                b.push(env, &[v, v], &[v], f64::from(v));
            }
            if t == 1 {
                b.end_episode(0, true, &[9.0, 9.0], report());
                b.start(0, 2);
            }
        }
        b
    }

    #[test]
    fn segments_close_by_termination_and_by_the_cut() {
        let mut b = filled();
        assert_eq!(b.closed_steps(), 2);
        assert_eq!((b.open_len(0), b.open_len(1)), (1, 3));
        b.cut(0, &[5.0, 5.0]);
        b.cut(1, &[6.0, 6.0]);
        let segs = b.take();
        let summary: Vec<(u64, usize, bool, Vec<f32>)> = segs
            .iter()
            .map(|s| (s.episode, s.len(), s.terminated, s.final_obs.clone()))
            .collect();
        assert_eq!(
            summary,
            vec![
                (0, 2, true, vec![9.0, 9.0]),
                (2, 1, false, vec![5.0, 5.0]),
                (1, 3, false, vec![6.0, 6.0]),
            ]
        );
        assert_eq!(segs[2].rewards, vec![10.0, 11.0, 12.0]);
        // After the cut the episodes go on in empty segments.
        assert_eq!((b.open_len(0), b.open_len(1)), (0, 0));
        b.push(1, &[1.0, 1.0], &[1.0], 1.0);
        b.cut(0, &[0.0, 0.0]); // an empty segment is not closed
        b.cut(1, &[2.0, 2.0]);
        let next = b.take();
        assert_eq!(next.len(), 1);
        assert_eq!(next[0].episode, 1);
    }

    #[test]
    fn a_buffer_round_trips_through_a_checkpoint() {
        let b = filled();
        let mut t = TensorMap::default();
        let json = b.save(&mut t, "rollout", 2, 1);
        let json: serde_json::Value =
            serde_json::from_str(&serde_json::to_string(&json).unwrap()).unwrap();
        let back = RolloutBuffer::load(&mut t, &json, "rollout", 2, 2, 1).unwrap();
        assert_eq!(back, b);
        let mut t = TensorMap::default();
        let json = b.save(&mut t, "rollout", 2, 1);
        let err = RolloutBuffer::load(&mut t, &json, "rollout", 3, 2, 1).unwrap_err();
        assert!(err.to_string().contains("settings have 3"), "{err}");
    }
}
