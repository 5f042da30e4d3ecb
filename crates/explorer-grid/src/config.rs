//! The grid-cell network's settings (SPEC §14): the cell ensembles (Eq. 5, Eq. 6), the
//! network sizes of §3.2.3, the training settings, and the trajectory generator's steering.
//!
//! [`GridConfig`] is the raw, serialisable form (stored in every model file);
//! [`GridConfig::validate`] checks every field with an error that names it. `Default` holds
//! our chosen values; each field's doc gives its unit, its default and where the default
//! comes from (Banino et al. 2018 or our measurement, docs/DECISIONS.md).

use explorer_game::Level;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

use crate::GridError;
use crate::arena::Arena;

/// What the LSTM sees at each step (§14).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputMode {
    /// The paper's §3.2.3 input `CON(⊙p̂, ⊙v)`: normalised position and velocity (6
    /// values); the LSTM starts from a zero state.
    Paper,
    /// Velocity only, `v / v_max` (3 values); the LSTM's initial state is computed from the
    /// initial place and head-direction activations through two learned linear maps
    /// (Banino et al. 2018): true path integration. In the 2-D arena it is Banino's
    /// egocentric input `[d_t, sin ω_t, cos ω_t]` (speed and turn of the step).
    Velocity,
}

impl InputMode {
    /// Number of input values per step.
    pub fn input_dim(self) -> usize {
        match self {
            InputMode::Paper => 6,
            InputMode::Velocity => 3,
        }
    }

    /// The mode's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            InputMode::Paper => "paper",
            InputMode::Velocity => "velocity",
        }
    }
}

impl fmt::Display for InputMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for InputMode {
    type Err = GridError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "paper" => Ok(InputMode::Paper),
            "velocity" => Ok(InputMode::Velocity),
            other => Err(GridError::config(
                "inputs",
                format!("unknown input mode {other:?}; use paper (pos+vel) or velocity"),
            )),
        }
    }
}

/// The smooth random steering process of the trajectory generator (§14). Times are in
/// seconds, so a level's τ changes the number of steps, not the shape of the paths.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SteeringConfig {
    /// Standard deviation of the commanded heading offset (an Ornstein–Uhlenbeck process
    /// around the current heading), rad. Default 0.6.
    pub turn_std: f64,
    /// Standard deviation of the commanded pitch (an Ornstein–Uhlenbeck process around
    /// level flight), rad. Default 0.35.
    pub pitch_std: f64,
    /// Correlation time of both processes, s. Default 10.
    pub correlation_s: f64,
    /// Distance from a side wall below which the steering turns away from it, km.
    /// Default 1.5.
    pub wall_margin_km: f64,
    /// Distance from the floor or the ceiling below which the steering levels off and
    /// turns back, km. Default 0.8.
    pub floor_margin_km: f64,
}

impl Default for SteeringConfig {
    fn default() -> Self {
        Self {
            turn_std: 0.6,
            pitch_std: 0.35,
            correlation_s: 10.0,
            wall_margin_km: 1.5,
            floor_margin_km: 0.8,
        }
    }
}

/// The optimiser of the grid network's training.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GridOptimizer {
    /// Adam (β₁ 0.9, β₂ 0.999, ε 10⁻⁸), ours: it trains the 3-D network far faster than
    /// Banino's setting at the step counts we can afford.
    #[default]
    Adam,
    /// RMSProp (PyTorch's form, `explorer_nn::optim::RmsProp`) with decay `alpha`, `momentum`
    /// and `eps`: Banino et al. 2018 train with decay 0.9 and momentum 0.9 (learning rate
    /// 10⁻⁵, per-element clipping 10⁻⁵).
    Rmsprop {
        /// Decay of the running mean of squared gradients.
        alpha: f64,
        /// Momentum.
        momentum: f64,
        /// Denominator fuzz.
        eps: f64,
    },
}

impl GridOptimizer {
    /// Banino et al.'s RMSProp: decay 0.9, momentum 0.9, ε 10⁻¹⁰.
    pub const BANINO: GridOptimizer = GridOptimizer::Rmsprop {
        alpha: 0.9,
        momentum: 0.9,
        eps: 1e-10,
    };
}

/// Every setting of a grid-cell model and its training. Stored in the model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridConfig {
    /// The level whose cycle τ the trajectories use. Default 0 (τ = 1 s).
    pub level: Level,
    /// The LSTM's inputs. Default `paper`.
    pub inputs: InputMode,
    /// Number of place cells `N` (Eq. 5). Default 256 (Banino et al. 2018).
    pub place_cells: usize,
    /// Place-cell scale `σ_c` in normalised box units (the box is `[0, 1]³`). Default 0.08,
    /// half the mean centre spacing `N^(−1/3) ≈ 0.157` (Banino's 7 % of the spacing makes
    /// one-hot targets; see docs/DECISIONS.md).
    pub place_scale: f64,
    /// Number of head-direction cells `M` (Eq. 6). Default 12 (Banino).
    pub hd_cells: usize,
    /// Head-direction concentration `κ` (Eq. 6). Default 20 (Banino).
    pub hd_concentration: f64,
    /// LSTM hidden units (§3.2.3). Default 128.
    pub lstm_units: usize,
    /// Linear bottleneck units, the features `g_t` (§3.2.3). Default 512.
    pub bottleneck: usize,
    /// Dropout probability on `g_t` during training (§3.2.3). Default 0.5.
    pub dropout: f64,
    /// Steps of motion per training block; the network is unrolled over the block's
    /// `steps + 1` states (BPTT, §3.2.4). Default 200.
    pub block_steps: usize,
    /// Trajectories per minibatch. Default 10 (Banino).
    pub batch: usize,
    /// Learning rate. Default 1e−3 (Adam; measured, docs/DECISIONS.md).
    pub lr: f64,
    /// Clip the gradient to this global L2 norm. Default 1.
    pub max_grad_norm: f64,
    /// The optimiser. Default Adam.
    pub optimizer: GridOptimizer,
    /// Also clip every gradient element into `[−c, c]` (Banino et al. 2018: 10⁻⁵). Default
    /// none.
    pub clip_element: Option<f64>,
    /// The trajectory generator's steering.
    pub steering: SteeringConfig,
    /// L2 weight decay `λ` on the bottleneck's and both heads' weights: `λ w` joins their
    /// gradient before clipping (Banino et al. 2018: 10⁻⁵; TensorFlow's `l2_regularizer`
    /// is `λ ‖w‖² / 2`). Default 0.
    #[serde(skip_serializing_if = "is_zero")]
    pub weight_decay: f64,
    /// Train and score in the 2-D arena instead of the game's box (issue 27 item 1,
    /// [`crate::arena_lstm`]): Banino et al.'s setting. Default none (the game's box).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arena: Option<ArenaSetting>,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The 2-D arena of an LSTM model: the box and its paths, and how its units are scored
/// during training (one curve point every `score_every` steps on `score_paths` held-out
/// paths).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArenaSetting {
    /// The box and its motion model.
    pub arena: Arena,
    /// Score the units every this many steps (0: only at the end).
    pub score_every: u64,
    /// Held-out paths (of `block_steps` steps) whose states make the rate maps.
    pub score_paths: usize,
}

impl Default for GridConfig {
    fn default() -> Self {
        Self {
            level: Level::L0,
            inputs: InputMode::Paper,
            place_cells: 256,
            place_scale: 0.08,
            hd_cells: 12,
            hd_concentration: 20.0,
            lstm_units: 128,
            bottleneck: 512,
            dropout: 0.5,
            block_steps: 200,
            batch: 10,
            lr: 1e-3,
            max_grad_norm: 1.0,
            optimizer: GridOptimizer::Adam,
            clip_element: None,
            steering: SteeringConfig::default(),
            weight_decay: 0.0,
            arena: None,
        }
    }
}

fn check(ok: bool, field: &str, message: impl FnOnce() -> String) -> Result<(), GridError> {
    if ok {
        Ok(())
    } else {
        Err(GridError::config(field, message()))
    }
}

fn positive(value: f64, field: &str) -> Result<(), GridError> {
    check(value.is_finite() && value > 0.0, field, || {
        format!("{value} must be a finite number > 0")
    })
}

impl GridConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), GridError> {
        check(self.place_cells >= 3, "place_cells", || {
            format!(
                "{} place cells are too few; decoding uses the top 3 (default 256)",
                self.place_cells
            )
        })?;
        positive(self.place_scale, "place_scale")?;
        check(self.hd_cells >= 2, "hd_cells", || {
            format!("{} must be at least 2 (default 12)", self.hd_cells)
        })?;
        positive(self.hd_concentration, "hd_concentration")?;
        check(self.lstm_units >= 1, "lstm_units", || {
            "must be at least 1".into()
        })?;
        check(self.bottleneck >= 1, "bottleneck", || {
            "must be at least 1".into()
        })?;
        check(
            self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout),
            "dropout",
            || format!("{} must be in [0, 1) (default 0.5)", self.dropout),
        )?;
        check(self.block_steps >= 1, "block_steps", || {
            "must be at least 1 (default 200)".into()
        })?;
        check(self.batch >= 1, "batch", || "must be at least 1".into())?;
        positive(self.lr, "lr")?;
        positive(self.max_grad_norm, "max_grad_norm")?;
        if let GridOptimizer::Rmsprop {
            alpha,
            momentum,
            eps,
        } = self.optimizer
        {
            check(
                alpha.is_finite() && (0.0..1.0).contains(&alpha),
                "optimizer.alpha",
                || format!("{alpha} must be in [0, 1) (Banino: 0.9)"),
            )?;
            check(
                momentum.is_finite() && (0.0..1.0).contains(&momentum),
                "optimizer.momentum",
                || format!("{momentum} must be in [0, 1) (Banino: 0.9)"),
            )?;
            check(eps.is_finite() && eps >= 0.0, "optimizer.eps", || {
                format!("{eps} must be a finite number >= 0")
            })?;
        }
        if let Some(c) = self.clip_element {
            positive(c, "clip_element")?;
        }
        check(
            self.weight_decay.is_finite() && self.weight_decay >= 0.0,
            "weight_decay",
            || format!("{} must be a finite number >= 0", self.weight_decay),
        )?;
        if let Some(a) = &self.arena {
            a.arena.validate()?;
            check(self.inputs == InputMode::Velocity, "inputs", || {
                "the 2-D arena's LSTM reads Banino's egocentric velocity: use velocity".into()
            })?;
            check(
                (1..=1_000_000).contains(&a.score_paths),
                "arena.score_paths",
                || format!("{} must lie in 1–1000000", a.score_paths),
            )?;
        }
        let s = &self.steering;
        positive(s.turn_std, "steering.turn_std")?;
        positive(s.pitch_std, "steering.pitch_std")?;
        positive(s.correlation_s, "steering.correlation_s")?;
        positive(s.wall_margin_km, "steering.wall_margin_km")?;
        positive(s.floor_margin_km, "steering.floor_margin_km")?;
        Ok(())
    }

    /// The operating cycle τ of the trajectories, s.
    pub fn tau(&self) -> f64 {
        self.level.tau()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_errors_name_the_field() {
        GridConfig::default().validate().unwrap();
        let bad = GridConfig {
            dropout: 1.0,
            ..GridConfig::default()
        };
        let e = bad.validate().unwrap_err().to_string();
        assert!(e.contains("dropout"), "{e}");
        assert!("speed".parse::<InputMode>().is_err());
        assert_eq!("velocity".parse::<InputMode>().unwrap().input_dim(), 3);
    }
}
