//! A batch of environments stepped together, optionally on several threads.
//!
//! # Seeds
//!
//! [`VecEnv::reset`] with seed `s` resets environment `i` with seed `s + i` (wrapping),
//! Gymnasium's vector convention; after that every environment continues its own stream.
//! A batch of `n` therefore reproduces `n` single [`Env`]s reset with seeds `s, s+1, …`
//! and stepped with the same actions, bit for bit, whatever the number of threads.
//!
//! # Automatic reset ("same-step", Gymnasium's `AutoresetMode.SAME_STEP`)
//!
//! When environment `i` terminates or truncates during [`VecEnv::step`], it is reset in
//! the same call (continuing its random stream). After the call:
//! - `rewards()[i]`, `terminated()[i]`, `truncated()[i]` describe the finished step;
//! - `obs()` row `i` holds the **first observation of the new episode**;
//! - `final_obs(i)` holds the finished episode's **last observation** and `final_info(i)`
//!   its last info (with the episode summary) — what a learner bootstraps a truncated
//!   episode from;
//! - `infos()[i]` is the new episode's reset info.
//!
//! `final_obs(i)`/`final_info(i)` are `None` for environments that did not finish in the
//! last step.

use rayon::prelude::*;
use std::sync::Arc;

use crate::config::{ConfigError, GameConfig, Settings};
use crate::env::{Env, ResetOptions, StepError, StepInfo};

/// Why a batch step was refused. No environment was stepped.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum BatchError {
    /// The number of actions differs from the number of environments.
    #[error("got {got} actions for {expected} environments; pass one action per environment")]
    WrongLength {
        /// Number of environments.
        expected: usize,
        /// Number of actions passed.
        got: usize,
    },
    /// One action is not finite.
    #[error("environment {index}: {source}")]
    Action {
        /// The environment whose action was bad.
        index: usize,
        /// What was wrong.
        source: StepError,
    },
}

/// A batch of `n` environments with contiguous observation buffers.
pub struct VecEnv {
    envs: Vec<Env>,
    obs_dim: usize,
    obs: Vec<f32>,
    final_obs: Vec<f32>,
    rewards: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    infos: Vec<StepInfo>,
    final_infos: Vec<Option<StepInfo>>,
    pool: Option<rayon::ThreadPool>,
    threads: usize,
}

impl std::fmt::Debug for VecEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VecEnv")
            .field("num_envs", &self.envs.len())
            .field("obs_dim", &self.obs_dim)
            .field("threads", &self.threads)
            .finish()
    }
}

impl VecEnv {
    /// `num_envs` environments of `config`, reset with seeds `seed + i`, stepped on
    /// `threads` threads (1 = the caller's thread).
    pub fn new(
        config: &GameConfig,
        num_envs: usize,
        seed: u64,
        threads: usize,
    ) -> Result<VecEnv, ConfigError> {
        if num_envs == 0 {
            return Err(ConfigError::new(
                "num_envs",
                "a batch needs at least one environment",
            ));
        }
        if threads == 0 {
            return Err(ConfigError::new("threads", "use at least one thread"));
        }
        let settings = Arc::new(config.resolve()?);
        Self::from_settings(settings, num_envs, seed, threads)
    }

    /// Like [`VecEnv::new`] with already-resolved settings.
    pub fn from_settings(
        settings: Arc<Settings>,
        num_envs: usize,
        seed: u64,
        threads: usize,
    ) -> Result<VecEnv, ConfigError> {
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| {
                        ConfigError::new("threads", format!("cannot start threads: {e}"))
                    })?,
            )
        } else {
            None
        };
        let obs_dim = settings.obs_dim;
        let envs: Vec<Env> = (0..num_envs)
            .map(|_| Env::from_settings(settings.clone()))
            .collect();
        let info = *envs[0].info();
        let mut batch = VecEnv {
            envs,
            obs_dim,
            obs: vec![0.0; num_envs * obs_dim],
            final_obs: vec![0.0; num_envs * obs_dim],
            rewards: vec![0.0; num_envs],
            terminated: vec![false; num_envs],
            truncated: vec![false; num_envs],
            infos: vec![info; num_envs],
            final_infos: vec![None; num_envs],
            pool,
            threads,
        };
        batch.reset(Some(seed));
        Ok(batch)
    }

    /// Reset every environment; with `Some(seed)`, environment `i` is reseeded with
    /// `seed + i`, with `None` each continues its stream.
    pub fn reset(&mut self, seed: Option<u64>) {
        let dim = self.obs_dim;
        for (i, env) in self.envs.iter_mut().enumerate() {
            let options = ResetOptions {
                seed: seed.map(|s| s.wrapping_add(i as u64)),
                initial: None,
            };
            self.infos[i] = env
                .reset_state(options)
                .expect("a spawn drawn from the spawn rule is always valid");
            env.write_observation(&mut self.obs[i * dim..(i + 1) * dim]);
        }
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.final_infos.fill(None);
    }

    /// Step every environment with its action (one `[a0, a1]` per environment). Bad
    /// input is refused before any environment moves.
    pub fn step(&mut self, actions: &[[f64; 2]]) -> Result<(), BatchError> {
        check_actions(actions, self.envs.len())?;
        let dim = self.obs_dim;
        let n = self.envs.len();
        let chunk = n.div_ceil(self.threads);
        match &self.pool {
            None => step_rows(
                &mut self.envs,
                actions,
                dim,
                Rows {
                    obs: &mut self.obs,
                    final_obs: &mut self.final_obs,
                    rewards: &mut self.rewards,
                    terminated: &mut self.terminated,
                    truncated: &mut self.truncated,
                    infos: &mut self.infos,
                    final_infos: &mut self.final_infos,
                },
            ),
            Some(pool) => {
                let envs = self.envs.par_chunks_mut(chunk);
                let acts = actions.par_chunks(chunk);
                let obs = self.obs.par_chunks_mut(chunk * dim);
                let fobs = self.final_obs.par_chunks_mut(chunk * dim);
                let rewards = self.rewards.par_chunks_mut(chunk);
                let terms = self.terminated.par_chunks_mut(chunk);
                let truncs = self.truncated.par_chunks_mut(chunk);
                let infos = self.infos.par_chunks_mut(chunk);
                let finals = self.final_infos.par_chunks_mut(chunk);
                pool.install(|| {
                    (envs, acts, obs, fobs, rewards, terms, truncs, infos, finals)
                        .into_par_iter()
                        .for_each(|(e, a, o, f, r, t, u, i, fi)| {
                            let rows = Rows {
                                obs: o,
                                final_obs: f,
                                rewards: r,
                                terminated: t,
                                truncated: u,
                                infos: i,
                                final_infos: fi,
                            };
                            step_rows(e, a, dim, rows)
                        });
                });
            }
        }
        Ok(())
    }

    /// Number of environments.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Number of values per observation.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Number of threads stepping the batch.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Current observations, `num_envs × obs_dim`, row-major.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Rewards of the last step.
    pub fn rewards(&self) -> &[f64] {
        &self.rewards
    }

    /// Termination flags of the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// Truncation flags of the last step.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// Infos of the current state of each environment (the reset info of a freshly
    /// auto-reset one).
    pub fn infos(&self) -> &[StepInfo] {
        &self.infos
    }

    /// The last observation of the episode environment `i` finished in the last step.
    pub fn final_obs(&self, i: usize) -> Option<&[f32]> {
        self.final_infos[i].map(|_| &self.final_obs[i * self.obs_dim..(i + 1) * self.obs_dim])
    }

    /// The last info of the episode environment `i` finished in the last step.
    pub fn final_info(&self, i: usize) -> Option<&StepInfo> {
        self.final_infos[i].as_ref()
    }

    /// The environments (read-only: their states, settings and generators).
    pub fn envs(&self) -> &[Env] {
        &self.envs
    }
}

/// Refuses a batch of actions that does not have one action per environment (`n`) or
/// holds a non-finite one (the first such is named).
fn check_actions(actions: &[[f64; 2]], n: usize) -> Result<(), BatchError> {
    if actions.len() != n {
        return Err(BatchError::WrongLength {
            expected: n,
            got: actions.len(),
        });
    }
    if let Some(index) = actions
        .iter()
        .position(|a| !(a[0].is_finite() && a[1].is_finite()))
    {
        return Err(BatchError::Action {
            index,
            source: StepError::NonFiniteAction(actions[index][0], actions[index][1]),
        });
    }
    Ok(())
}

/// The rows of a batch's buffers that belong to a run of environments: one row of each per
/// environment (`obs_dim` values in the observation buffers).
struct Rows<'a> {
    obs: &'a mut [f32],
    final_obs: &'a mut [f32],
    rewards: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    infos: &'a mut [StepInfo],
    final_infos: &'a mut [Option<StepInfo>],
}

/// Steps each of `envs` with its action and writes the results into its rows of `rows`
/// (`dim` values per observation). An environment that finishes stores its last
/// observation and info as the final ones and is reset in the same call ("same-step"
/// automatic reset, module docs). Allocates nothing.
#[inline]
fn step_rows(envs: &mut [Env], actions: &[[f64; 2]], dim: usize, rows: Rows<'_>) {
    let Rows {
        obs,
        final_obs: fobs,
        rewards,
        terminated: terms,
        truncated: truncs,
        infos,
        final_infos: finals,
    } = rows;
    for (j, env) in envs.iter_mut().enumerate() {
        let row = j * dim..(j + 1) * dim;
        let out = env
            .advance(actions[j])
            .expect("actions were checked and finished environments are reset");
        rewards[j] = out.reward;
        terms[j] = out.terminated;
        truncs[j] = out.truncated;
        if out.terminated || out.truncated {
            env.write_observation(&mut fobs[row.clone()]);
            finals[j] = Some(*env.info());
            infos[j] = env
                .reset_state(ResetOptions::default())
                .expect("a spawn drawn from the spawn rule is always valid");
        } else {
            if finals[j].is_some() {
                finals[j] = None;
            }
            infos[j] = *env.info();
        }
        env.write_observation(&mut obs[row]);
    }
}
