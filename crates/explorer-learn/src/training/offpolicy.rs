//! The replay learners' family (DDPG, SAC) as the [`trainer`](crate::training::trainer) drives it: one
//! environment, one episode at a time; every step's transition goes into the replay memory,
//! and once `learning_starts` steps are in, every `train_every` steps the agent takes
//! `gradient_steps` updates on minibatches drawn from it (§4.2, "Memory replay").

use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::replay::{MemoryState, ReplayMemory};
use crate::common::{
    OffPolicyAgent, OffPolicyConfig, UpdateStats, derive_seed, stream_rng, streams,
};
use crate::registry::{LearnerConfig, MakeEnv};
use crate::training::run_folder::EpisodeRow;
use crate::training::trainer::{FamilyRun, Finished, Run, episode_report};
use crate::training::trainer::{TrainOptions, TrainSummary};
use explorer_nn::tensors::TensorMap;
use std::ops::Range;

/// A replay learner with its environment and memory.
pub struct OffPolicy<'a, E> {
    env: E,
    agent: &'a mut dyn OffPolicyAgent,
    memory: ReplayMemory,
    cfg: &'a OffPolicyConfig,
}

/// [`LearnerConfig`] for an off-policy learner's settings `$config` (with `paper()`, `fast()`,
/// `validate()`, `update_flops()` and the replay settings in `common`), whose agent `$agent`
/// is built by `$agent::new(settings, obs_dim, act_dim, rng)`; the replay loop trains it.
macro_rules! off_policy_learner {
    ($config:ty, $agent:ident) => {
        impl $crate::registry::LearnerConfig for $config {
            fn preset(preset: $crate::preset::Preset) -> Self {
                match preset {
                    $crate::preset::Preset::Paper => Self::paper(),
                    $crate::preset::Preset::Fast | $crate::preset::Preset::Standard => Self::fast(),
                }
            }

            fn check(&self) -> Result<(), $crate::LearnError> {
                self.validate()
            }

            fn hidden_mut(&mut self) -> &mut Vec<usize> {
                &mut self.common.hidden
            }

            fn off_policy(&self) -> Option<&$crate::common::OffPolicyConfig> {
                Some(&self.common)
            }

            fn off_policy_mut(&mut self) -> Option<&mut $crate::common::OffPolicyConfig> {
                Some(&mut self.common)
            }

            fn off_policy_agent(
                &self,
                obs_dim: usize,
                act_dim: usize,
                rng: rand_chacha::ChaCha8Rng,
            ) -> Result<Box<dyn $crate::common::OffPolicyAgent>, $crate::LearnError> {
                Ok(Box::new($agent::new(self.clone(), obs_dim, act_dim, rng)?))
            }

            fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
                <$config>::update_flops(self, obs_dim, act_dim)
            }
        }
    };
}
pub(crate) use off_policy_learner;

/// Trains an off-policy learner (DDPG, SAC, TD3) on one environment (slot 0) through the
/// replay loop ([`LearnerConfig`]'s default `train`).
pub fn train<L: LearnerConfig, E: Environment>(
    learn: &L,
    make_env: MakeEnv<'_, E>,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    let common = learn
        .off_policy()
        .ok_or_else(|| LearnError::config("algo", "an on-policy learner has no replay loop"))?;
    let env = make_env(0)?;
    let (obs_dim, act_dim) = (env.obs_dim(), env.action_dim());
    let rng = stream_rng(opts.seed, streams::LEARNER);
    let mut agent = learn.off_policy_agent(obs_dim, act_dim, rng)?;
    let mut family = OffPolicy::new(env, agent.as_mut(), common);
    crate::training::trainer::train(&mut family, opts, on_episode)
}

impl<'a, E: Environment> OffPolicy<'a, E> {
    /// `agent` learning on `env` with an empty memory of `cfg`'s size.
    pub fn new(env: E, agent: &'a mut dyn OffPolicyAgent, cfg: &'a OffPolicyConfig) -> Self {
        let memory = cfg.memory(env.obs_dim(), env.action_dim());
        Self {
            env,
            agent,
            memory,
            cfg,
        }
    }

    /// Plays training episode `e` (its transitions stored, the updates taken as they fall
    /// due); `total_steps` is the run's step count before it.
    fn episode(&mut self, e: u64, seed: u64, total_steps: u64) -> Result<Finished<()>, LearnError> {
        let (c, env, agent, memory) = (self.cfg, &mut self.env, &mut *self.agent, &mut self.memory);
        env.reset(derive_seed(seed, e))?;
        agent.start_episode();
        agent.observe(env.observation());
        let (mut sum, mut rounds, mut steps) = (UpdateStats::default(), 0u64, 0u64);
        let report = loop {
            let obs = env.observation().to_vec();
            let action = if ((total_steps + steps) as usize) < c.learning_starts {
                agent.random_action()
            } else {
                agent.act(&obs, true)
            };
            let step = env.step(&action)?;
            memory.push(
                &obs,
                &action,
                step.reward as f32,
                env.observation(),
                step.terminated,
            );
            steps += 1;
            let t = total_steps + steps;
            if t as usize >= c.learning_starts
                && memory.len() >= c.batch_size
                && t.is_multiple_of(c.train_every as u64)
            {
                for _ in 0..c.gradient_steps {
                    sum.add(&agent.update(memory));
                    rounds += 1;
                }
            }
            if step.done() {
                break episode_report(&step)?;
            }
        };
        Ok(Finished {
            episode: e,
            report,
            steps,
            updates: agent.updates(),
            stats: sum.mean_of(rounds),
            payload: (),
        })
    }
}

impl<E: Environment> FamilyRun for OffPolicy<'_, E> {
    type Episode = ();

    fn play(&mut self, episodes: Range<u64>, run: &mut Run<'_, ()>) -> Result<(), LearnError> {
        for e in episodes {
            if run.time_up() {
                break;
            }
            let f = self.episode(e, run.seed(), run.total_steps())?;
            run.finished(f)?;
        }
        Ok(())
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let agent = self.agent.save(t);
        let memory = self.memory.save(t);
        serde_json::json!({ "agent": agent, "memory": memory })
    }

    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        self.agent.load(t, &state["agent"])?;
        let memory: MemoryState = serde_json::from_value(state["memory"].clone())
            .map_err(|e| LearnError::Checkpoint(format!("state.json `memory`: {e}")))?;
        self.memory.load(t, &memory)
    }

    fn updates(&self) -> u64 {
        self.agent.updates()
    }
}
