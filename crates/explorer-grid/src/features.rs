//! The `grid` observation block (SPEC §13, Eq. 8): the 512 bottleneck activations `g_t` of a
//! trained grid-cell network, stepped once per cycle on the inputs it was trained on, its
//! state reset at episode start.
//!
//! The game knows nothing of networks: it provides the `pos,vel` blocks (the `kinematics`
//! observation) and this module appends `g_t`, giving the paper's 518-value `S_t` =
//! `CON(⊙p̂, ⊙v, g_t)`. [`GridFeatures`] is the batched engine (one LSTM state per
//! environment, features computed for all of them in one call); [`GridEnv`] wraps any
//! [`Environment`] whose observation starts with `pos,vel` into one with the grid block.
//!
//! In `velocity` mode the reset uses the true start position and heading for the LSTM's
//! initial state (as in training, Banino et al.'s setting); the agent sees the position in
//! its own observation anyway.

use explorer_game::{GameConfig, ObsSpec};
use explorer_learn::adapters::env::{EnvError, Environment, StepResult};
use explorer_learn::adapters::game::GameEnv;

use crate::cells::heading_of;
use crate::config::InputMode;
use crate::model::GridModel;
use crate::network::{Engine, State};

/// Values of the `pos,vel` blocks the grid block is computed from.
pub const KINEMATICS_DIM: usize = 6;

/// Grid features for a batch of environments: one LSTM state each.
#[derive(Clone, Debug)]
pub struct GridFeatures {
    model: GridModel,
    engine: Engine,
    states: Vec<State>,
    gates: Vec<f32>,
    input: Vec<f32>,
}

impl GridFeatures {
    /// Features for `n` environments from `model` (states start as at a reset at the box
    /// centre; call [`GridFeatures::reset`] before the first step).
    pub fn new(model: &GridModel, n: usize) -> Self {
        let engine = model.engine();
        let d = engine.dims();
        let zero = State {
            h: vec![0.0; d.hidden],
            c: vec![0.0; d.hidden],
        };
        Self {
            model: model.clone(),
            engine,
            states: vec![zero; n],
            gates: vec![0.0; 4 * d.hidden],
            input: vec![0.0; d.input],
        }
    }

    /// Number of features per environment (the bottleneck size, 512).
    pub fn dim(&self) -> usize {
        self.engine.dims().bottleneck
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    /// The model.
    pub fn model(&self) -> &GridModel {
        &self.model
    }

    /// Starts environment `i`'s episode at the `pos,vel` observation `kinematics` and
    /// writes its first features `g_0` into `out`.
    pub fn reset(&mut self, i: usize, kinematics: &[f32], out: &mut [f32]) {
        let pos = [0, 1, 2].map(|k| f64::from(kinematics[k]));
        let vel = [3, 4, 5].map(|k| f64::from(kinematics[k]));
        self.states[i] =
            self.engine
                .initial_state(&self.model.place, &self.model.hd, pos, heading_of(vel));
        self.step(i, kinematics, out);
    }

    /// One cycle of environment `i`: the LSTM reads `kinematics` (`pos,vel`) and the
    /// features `g_t` go into `out`.
    pub fn step(&mut self, i: usize, kinematics: &[f32], out: &mut [f32]) {
        match self.model.config.inputs {
            InputMode::Paper => self.input.copy_from_slice(&kinematics[..KINEMATICS_DIM]),
            InputMode::Velocity => self.input.copy_from_slice(&kinematics[3..KINEMATICS_DIM]),
        }
        self.engine
            .step(&mut self.states[i], &self.input, out, &mut self.gates);
    }

    /// Environment `i`'s observation with the grid block, into `out` (`obs.len()` +
    /// [`GridFeatures::dim`] values): `obs`, whose first six values are `pos,vel`, then this
    /// cycle's features `g_t`. `start` begins a new episode at `obs`.
    pub fn observe(&mut self, i: usize, obs: &[f32], start: bool, out: &mut [f32]) {
        let (head, tail) = out.split_at_mut(obs.len());
        head.copy_from_slice(obs);
        if start {
            self.reset(i, head, tail);
        } else {
            self.step(i, head, tail);
        }
    }

    /// One cycle of every environment: `kinematics` holds `n` rows of `stride` values whose
    /// first six are `pos,vel`; `out` receives `n` rows of [`GridFeatures::dim`] values.
    /// Environments flagged in `reset` start a new episode with this observation.
    pub fn step_batch(
        &mut self,
        kinematics: &[f32],
        stride: usize,
        reset: &[bool],
        out: &mut [f32],
    ) {
        let g = self.dim();
        for i in 0..self.states.len() {
            let row = &kinematics[i * stride..i * stride + KINEMATICS_DIM];
            let o = &mut out[i * g..(i + 1) * g];
            if reset[i] {
                self.reset(i, row, o);
            } else {
                self.step(i, row, o);
            }
        }
    }
}

/// An environment with the `grid` block appended to its observation: `inner`'s values
/// (whose first six must be `pos,vel`) followed by `g_t`.
#[derive(Clone, Debug)]
pub struct GridEnv<E> {
    inner: E,
    features: GridFeatures,
    obs: Vec<f32>,
}

impl GridEnv<GameEnv> {
    /// The game of `config` with the observation `pos,vel,grid` (518 values; the
    /// configuration's own observation is replaced by `kinematics`).
    pub fn game(
        config: &GameConfig,
        model: &GridModel,
    ) -> Result<Self, explorer_game::ConfigError> {
        let config = GameConfig {
            observation: ObsSpec::kinematics(),
            ..config.clone()
        };
        Ok(Self::wrap(GameEnv::new(&config)?, model))
    }
}

impl<E: Environment> GridEnv<E> {
    /// Wraps `inner`, whose observation must start with `pos,vel` (6 values).
    pub fn wrap(inner: E, model: &GridModel) -> Self {
        assert!(
            inner.obs_dim() >= KINEMATICS_DIM,
            "the grid block needs the pos,vel observation blocks first"
        );
        let features = GridFeatures::new(model, 1);
        let obs = vec![0.0; inner.obs_dim() + features.dim()];
        Self {
            inner,
            features,
            obs,
        }
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }

    fn refresh(&mut self, reset: bool) {
        self.features
            .observe(0, self.inner.observation(), reset, &mut self.obs);
    }
}

impl<E: Environment> Environment for GridEnv<E> {
    fn obs_dim(&self) -> usize {
        self.obs.len()
    }

    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.inner.reset(seed)?;
        self.refresh(true);
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        let r = self.inner.step(action)?;
        self.refresh(false);
        Ok(r)
    }
}
