//! The on-policy learners' one act/step loop (PPO's whole-episode batches, PPO's fixed-length
//! rollouts, each A3C worker): `K` environment slots act together, one policy evaluation on
//! the `[K, obs]` matrix of their observations per step, each slot sampling its action from
//! its episode's own generator, and every step written into the [`RolloutBuffer`].
//!
//! A slot plays training episode `e` of the run seeded `seed` on the game seeded
//! `derive_seed(seed, e)` with exploration from `episode_rng(seed, e)`, so an episode's steps
//! depend only on the policy and on `e`, never on which slot played it or beside whom.

use crate::LearnError;
use crate::adapters::env::{Environment, EpisodeSummary};
use crate::common::derive_seed;
use crate::common::onpolicy::{ReturnNorm, clip_action, episode_rng, sample_action};
use crate::common::rollout::RolloutBuffer;
use crate::training::trainer::episode_report;
use rand_chacha::ChaCha8Rng;

/// The episode a slot is playing.
pub struct Playing {
    /// The training episode.
    pub episode: u64,
    /// Its exploration generator.
    pub rng: ChaCha8Rng,
    /// The (clipped) actions sent to the game since the episode's reset, `[steps, act]`: a
    /// checkpoint stores them, and a restored run replays them from the reset.
    pub sent: Vec<f32>,
}

impl Playing {
    /// Steps played in the episode so far.
    pub fn steps(&self, act_dim: usize) -> u64 {
        (self.sent.len() / act_dim) as u64
    }
}

/// An episode that ended at a step of [`Actors::step`]; its segment is closed in the buffer.
#[derive(Clone, Copy, Debug)]
pub struct Ended {
    /// The slot that played it (free again).
    pub slot: usize,
    /// The training episode.
    pub episode: u64,
    /// Its steps (environment decisions).
    pub steps: u64,
    /// The environment's report.
    pub report: EpisodeSummary,
}

/// `K` environment slots and the episodes they play (module docs).
pub struct Actors<E> {
    /// One environment per slot.
    pub envs: Vec<E>,
    /// Each slot's episode, `None` while idle.
    pub slots: Vec<Option<Playing>>,
    obs_dim: usize,
    act_dim: usize,
    /// The `[K, obs]` matrix the policy sees (idle slots zero rows).
    x: Vec<f32>,
}

impl<E: Environment> Actors<E> {
    /// Slots for `envs`, all idle.
    pub fn new(envs: Vec<E>) -> Self {
        let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
        Self {
            slots: (0..envs.len()).map(|_| None).collect(),
            x: vec![0.0; envs.len() * obs_dim],
            envs,
            obs_dim,
            act_dim,
        }
    }

    /// Slots.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether there are no slots (never true: [`Actors::new`] takes at least one).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Whether any slot is playing.
    pub fn any_playing(&self) -> bool {
        self.slots.iter().any(Option::is_some)
    }

    /// Slot `s` resets for training episode `episode` of the run seeded `seed`; its segment
    /// opens in `buffer`.
    pub fn start(
        &mut self,
        s: usize,
        seed: u64,
        episode: u64,
        buffer: &mut RolloutBuffer,
    ) -> Result<(), LearnError> {
        self.envs[s].reset(derive_seed(seed, episode))?;
        buffer.start(s, episode);
        self.slots[s] = Some(Playing {
            episode,
            rng: episode_rng(seed, episode),
            sent: Vec::new(),
        });
        Ok(())
    }

    /// One step of every playing slot. `policy(x, K)` maps the `[K, obs]` observations to
    /// the Gaussian's means `[K, act]` and its log σ; each playing slot samples its raw
    /// action, sends it clipped to `[−1, 1]` (Table 2's action clipping), and its step goes
    /// into `buffer` (the observation acted on, the raw action, the reward — scaled by
    /// `scale` first where given). An episode that ends closes its segment as terminated or
    /// truncated and frees its slot. Returns the episodes that ended, in slot order.
    pub fn step(
        &mut self,
        policy: impl FnOnce(&[f32], usize) -> (Vec<f32>, Vec<f32>),
        buffer: &mut RolloutBuffer,
        scale: Option<&mut ReturnNorm>,
    ) -> Result<Vec<Ended>, LearnError> {
        let (k, od, ad) = (self.len(), self.obs_dim, self.act_dim);
        for (s, slot) in self.slots.iter().enumerate() {
            let row = &mut self.x[s * od..(s + 1) * od];
            match slot {
                Some(_) => row.copy_from_slice(self.envs[s].observation()),
                None => row.fill(0.0),
            }
        }
        let (means, log_std) = policy(&self.x, k);
        let mut steps = Vec::with_capacity(k);
        for (s, slot) in self.slots.iter_mut().enumerate() {
            let Some(p) = slot else { continue };
            let raw = sample_action(&means[s * ad..(s + 1) * ad], &log_std, &mut p.rng);
            let sent = clip_action(&raw);
            steps.push((s, raw, self.envs[s].step(&sent)?));
            p.sent.extend_from_slice(&sent);
        }
        let rewards: Vec<f64> = steps.iter().map(|(_, _, step)| step.reward).collect();
        let rewards = match scale {
            Some(norm) => {
                let done: Vec<bool> = steps.iter().map(|(_, _, step)| step.done()).collect();
                norm.step(&rewards, &done)
            }
            None => rewards,
        };
        let mut ended = Vec::new();
        for ((s, raw, step), reward) in steps.into_iter().zip(rewards) {
            buffer.push(s, &self.x[s * od..(s + 1) * od], &raw, reward);
            if step.done() {
                let report = episode_report(&step)?;
                buffer.end_episode(s, step.terminated, self.envs[s].observation(), report);
                let p = self.slots[s]
                    .take()
                    .expect("a slot that stepped is playing");
                ended.push(Ended {
                    slot: s,
                    episode: p.episode,
                    steps: p.steps(ad),
                    report,
                });
            }
        }
        Ok(ended)
    }

    /// Every playing slot's open segment closes where its episode goes on (the end of a
    /// rollout, A3C's `n_steps`), bootstrapped from its current observation.
    pub fn cut(&self, buffer: &mut RolloutBuffer) {
        for (s, slot) in self.slots.iter().enumerate() {
            if slot.is_some() {
                buffer.cut(s, self.envs[s].observation());
            }
        }
    }

    /// Replays each playing slot's episode from its reset after a restore (the game is
    /// deterministic given its seed and actions), checking that it arrives at the
    /// observation the checkpoint stored (`observations[s]`).
    pub fn replay(&mut self, seed: u64, observations: &[Vec<f32>]) -> Result<(), LearnError> {
        let ad = self.act_dim;
        for (s, slot) in self.slots.iter().enumerate() {
            let Some(p) = slot else { continue };
            let env = &mut self.envs[s];
            env.reset(derive_seed(seed, p.episode))?;
            for a in p.sent.chunks(ad) {
                if env.step(a)?.done() {
                    return Err(replay_error(s, p.episode, "ended before its stored steps"));
                }
            }
            if env.observation() != observations[s].as_slice() {
                return Err(replay_error(s, p.episode, "arrives elsewhere"));
            }
        }
        Ok(())
    }
}

fn replay_error(slot: usize, episode: u64, what: &str) -> LearnError {
    LearnError::Checkpoint(format!(
        "environment {slot}'s episode {episode} replayed from its reset {what} than the \
         checkpoint stored: the checkpoint belongs to another game or another version of it"
    ))
}
