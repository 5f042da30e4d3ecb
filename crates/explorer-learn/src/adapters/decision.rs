//! The decision interval (ours, not the paper's): the agent decides once every `k` game
//! cycles and its action is held for the cycles in between.
//!
//! The game keeps its cycle τ (SPEC §3), its episode end and every metric; only the learner's
//! view changes. One learner transition spans `k` cycles: its reward is the sum of the
//! cycles' rewards, it ends the episode if any of its cycles does, and discounting is per
//! decision. At level 3 (τ = 0.1 s) a decision every second turns a 4,000-step episode into
//! 400 decisions, the horizon of level 0, which is what makes the long levels learnable
//! with the discount factors that work at level 0.
//!
//! Summed over held cycles the per-cycle rewards (escape, Eq. 3; tracking, Eq. 4/9/10) grow
//! as `1/τ` while the win bonus (+100) does not, so hovering in range can pay more than
//! ramming. [`RewardScale::Second`] weighs each cycle's rate-like rewards by `τ / 1 s` (a
//! reward per second of game time: at level 0 the game's own scale), which keeps the balance
//! of level 0 at every level; events (the win bonus, the search bonus) are paid in full. It
//! changes only the training signal, like the search bonus ([`crate::adapters::game`]).

use crate::LearnError;
use crate::adapters::env::{EnvError, Environment, StepResult};

/// How the game's per-cycle rewards enter the learner's signal.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RewardScale {
    /// As the game pays them, per cycle (the default; the paper's signal).
    #[default]
    Cycle,
    /// Per second of game time: escape and tracking rewards weighted by `τ / 1 s`, events
    /// (win bonus, search bonus) in full. The same as `cycle` at level 0.
    Second,
}

impl RewardScale {
    /// The name used on the command line and in `config.json`.
    pub fn name(self) -> &'static str {
        match self {
            RewardScale::Cycle => "cycle",
            RewardScale::Second => "second",
        }
    }

    /// The weight of one cycle's rate-like rewards at cycle `tau` seconds.
    pub fn weight(self, tau: f64) -> f64 {
        match self {
            RewardScale::Cycle => 1.0,
            RewardScale::Second => tau,
        }
    }
}

impl std::str::FromStr for RewardScale {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        match s.trim() {
            "cycle" => Ok(RewardScale::Cycle),
            "second" => Ok(RewardScale::Second),
            other => Err(LearnError::config(
                "reward_scale",
                format!(
                    "unknown scale {other:?}; use cycle (the game's) or second (per second of game time)"
                ),
            )),
        }
    }
}

/// The frame the learner's actions are given in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionFrame {
    /// The game's own: an absolute desired direction (SPEC §5; the default).
    #[default]
    World,
    /// Relative to the flight direction: heading `ψ + π·a0`, elevation `γ + (π/2)·a1`
    /// ([`explorer_game::motion::relative_action`]), converted every cycle; `(0, 0)` flies
    /// straight on.
    Velocity,
}

impl std::str::FromStr for ActionFrame {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        match s.trim() {
            "world" => Ok(ActionFrame::World),
            "velocity" => Ok(ActionFrame::Velocity),
            other => Err(LearnError::config(
                "actions",
                format!(
                    "unknown action frame {other:?}; use world (the game's absolute direction) or velocity (relative to the flight direction)"
                ),
            )),
        }
    }
}

/// When the agent decides and how its rewards are scaled: the learner-side part of a run's
/// environment (`config.json`'s `decision`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DecisionConfig {
    /// Seconds of game time between two decisions, a whole multiple of the level's cycle τ
    /// (`None`: every cycle, the paper's setting).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval_s: Option<f64>,
    /// How per-cycle rewards enter the learner's signal (default `cycle`).
    #[serde(default, skip_serializing_if = "is_cycle")]
    pub reward_scale: RewardScale,
    /// The frame of the learner's actions (default `world`, the game's).
    #[serde(default, skip_serializing_if = "is_world")]
    pub actions: ActionFrame,
}

fn is_world(a: &ActionFrame) -> bool {
    *a == ActionFrame::World
}

fn is_cycle(s: &RewardScale) -> bool {
    *s == RewardScale::Cycle
}

/// The most cycles one decision may hold (an interval longer than an episode of level 0).
pub const MAX_HOLD_CYCLES: u32 = 4000;

impl DecisionConfig {
    /// Whether this is the paper's setting (every cycle, the game's rewards).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Cycles per decision at cycle `tau` seconds; errors say what to change when the
    /// interval is not a positive whole multiple of τ.
    pub fn cycles(&self, tau: f64) -> Result<u32, LearnError> {
        let Some(s) = self.interval_s else {
            return Ok(1);
        };
        let k = s / tau;
        let whole = k.round();
        if !(s.is_finite() && s > 0.0) || (k - whole).abs() > 1e-6 * whole.max(1.0) || whole < 1.0 {
            return Err(LearnError::config(
                "decision_interval",
                format!(
                    "{s} s is not a whole multiple of this level's cycle τ = {tau} s; use k·{tau} \
                     for a whole k ≥ 1 (e.g. {} s for {} cycles)",
                    tau * (k.round().max(1.0)),
                    k.round().max(1.0)
                ),
            ));
        }
        if whole > f64::from(MAX_HOLD_CYCLES) {
            return Err(LearnError::config(
                "decision_interval",
                format!(
                    "{s} s holds {whole} cycles, more than {MAX_HOLD_CYCLES}; use a shorter interval"
                ),
            ));
        }
        Ok(whole as u32)
    }
}

/// An environment whose actions are held for `cycles` steps of the inner one (see the module
/// docs). With `cycles = 1` it is the inner environment, step for step.
#[derive(Clone, Debug)]
pub struct Held<E> {
    inner: E,
    cycles: u32,
}

impl<E: Environment> Held<E> {
    /// `inner` deciding once every `cycles` of its steps (at least 1).
    pub fn new(inner: E, cycles: u32) -> Self {
        Self {
            inner,
            cycles: cycles.max(1),
        }
    }

    /// Cycles per decision.
    pub fn cycles(&self) -> u32 {
        self.cycles
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.inner
    }
}

impl<E: Environment> Environment for Held<E> {
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.inner.reset(seed)
    }

    fn observation(&self) -> &[f32] {
        self.inner.observation()
    }

    /// Up to `cycles` inner steps with `action`, stopping at the episode's end; the rewards
    /// are summed, the flags and the episode report are the last step's.
    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        let mut out = self.inner.step(action)?;
        for _ in 1..self.cycles {
            if out.done() {
                break;
            }
            let next = self.inner.step(action)?;
            out = StepResult {
                reward: out.reward + next.reward,
                ..next
            };
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::adapters::env::ToyHoming;

    #[test]
    fn intervals_must_be_whole_multiples_of_the_cycle() {
        let every = |s: f64| DecisionConfig {
            interval_s: Some(s),
            ..DecisionConfig::default()
        };
        assert_eq!(DecisionConfig::default().cycles(0.1).unwrap(), 1);
        assert_eq!(every(1.0).cycles(0.1).unwrap(), 10);
        assert_eq!(every(1.0).cycles(1.0).unwrap(), 1);
        assert_eq!(every(0.6).cycles(0.2).unwrap(), 3);
        for bad in [0.15, 0.05, 0.0, -1.0, f64::NAN, f64::INFINITY, 1e6] {
            let e = every(bad).cycles(0.1).unwrap_err().to_string();
            assert!(e.contains("decision_interval"), "{bad}: {e}");
        }
        assert!(
            every(0.25)
                .cycles(0.1)
                .unwrap_err()
                .to_string()
                .contains("whole multiple")
        );
    }

    /// A held decision is the sum of its cycles, ends with the episode and reports the
    /// inner episode unchanged.
    #[test]
    fn a_held_action_sums_its_cycles_and_stops_at_the_episode_end() {
        let mut plain = ToyHoming::new(50);
        let mut held = Held::new(ToyHoming::new(50), 4);
        plain.reset(7).unwrap();
        held.reset(7).unwrap();
        let mut decisions = 0;
        loop {
            let h = held.step(&[0.3]).unwrap();
            let mut sum = 0.0;
            let mut last = None;
            for _ in 0..4 {
                let p = plain.step(&[0.3]).unwrap();
                sum += p.reward;
                last = Some(p);
                if p.done() {
                    break;
                }
            }
            let last = last.unwrap();
            decisions += 1;
            assert!((h.reward - sum).abs() < 1e-12);
            assert_eq!(
                (h.terminated, h.truncated),
                (last.terminated, last.truncated)
            );
            assert_eq!(held.observation(), plain.observation());
            if h.done() {
                assert_eq!(h.episode, last.episode);
                assert_eq!(h.episode.unwrap().steps, 50, "the game's steps");
                break;
            }
        }
        assert_eq!(decisions, 13, "⌈50 / 4⌉ decisions");
    }
}
