//! Game settings: Table 1's parameters, the level, the reward function, the collision
//! mode, the body sizes, the spawn rule and the observation layout (SPEC §2–4, §9–13).
//!
//! [`GameConfig`] is the raw, serialisable form a user writes; [`GameConfig::resolve`]
//! checks every field and derives the constants the simulator needs into [`Settings`].
//! Nothing runs on an unchecked configuration.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

pub use crate::error::ConfigError;
use crate::observation::ObsSpec;
use crate::search::CoverRule;

/// Table 1 of the paper: the physical and radar parameters. Units are km, s, km/s, km/s².
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Table1 {
    /// Maximum normal overload `n_f` (lateral and vertical-normal limits), in g. Default 8.
    pub n_f: f64,
    /// Maximum tangential ("radial" in Table 1) overload `n_q`, in g. Default 8.
    pub n_q: f64,
    /// Gravitational acceleration `g`, km/s². Default 0.0098.
    pub g: f64,
    /// Maximum flight speed `v_max`, km/s. Default 0.3.
    pub v_max: f64,
    /// Minimum radar cross-section `ξ_min` of the UCAV (head-on stealth), m²-equivalent
    /// relative to the station's RCS of 1. Default 0.004.
    pub xi_min: f64,
    /// Radar range `ρ_max` in search mode for a target of RCS 1, km. Default 3.
    pub rho_max: f64,
    /// Maximum quality factor `ζ_max` of the PDPS. Default 0.2.
    pub zeta_max: f64,
    /// Minimum quality factor `ζ_min` of the PDPS. Default 0.05.
    pub zeta_min: f64,
    /// Prediction scale `F` of the PDPS. Default 0.8.
    pub prediction_scale: f64,
    /// Electronic scanning cycle `τ_r` of the radar, s (display only). Default 1e-6.
    pub tau_r: f64,
}

impl Default for Table1 {
    fn default() -> Self {
        Self {
            n_f: 8.0,
            n_q: 8.0,
            g: 0.0098,
            v_max: 0.3,
            xi_min: 0.004,
            rho_max: 3.0,
            zeta_max: 0.2,
            zeta_min: 0.05,
            prediction_scale: 0.8,
            tau_r: 1e-6,
        }
    }
}

/// Difficulty level (§3.2): the operating cycle τ and the episode length `T = 400 s / τ`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub enum Level {
    /// τ = 1 s, T = 400 steps.
    L0,
    /// τ = 0.5 s, T = 800 steps.
    L1,
    /// τ = 0.2 s, T = 2000 steps.
    L2,
    /// τ = 0.1 s, T = 4000 steps.
    L3,
}

impl Level {
    /// All four levels, easiest first.
    pub const ALL: [Level; 4] = [Level::L0, Level::L1, Level::L2, Level::L3];

    /// The level with this number (0–3).
    pub fn from_index(index: u8) -> Result<Level, ConfigError> {
        match index {
            0 => Ok(Level::L0),
            1 => Ok(Level::L1),
            2 => Ok(Level::L2),
            3 => Ok(Level::L3),
            _ => Err(ConfigError::new(
                "level",
                format!("{index} is not a level; use 0, 1, 2 or 3"),
            )),
        }
    }

    /// The level's number, 0–3.
    pub fn index(self) -> u8 {
        self as u8
    }

    /// Operating cycle τ in seconds.
    pub fn tau(self) -> f64 {
        match self {
            Level::L0 => 1.0,
            Level::L1 => 0.5,
            Level::L2 => 0.2,
            Level::L3 => 0.1,
        }
    }

    /// Maximum number of steps `T = 400/τ`.
    pub fn max_steps(self) -> u32 {
        match self {
            Level::L0 => 400,
            Level::L1 => 800,
            Level::L2 => 2000,
            Level::L3 => 4000,
        }
    }
}

impl TryFrom<u8> for Level {
    type Error = ConfigError;
    fn try_from(value: u8) -> Result<Self, Self::Error> {
        Level::from_index(value)
    }
}

impl From<Level> for u8 {
    fn from(level: Level) -> u8 {
        level.index()
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.index())
    }
}

impl FromStr for Level {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let index: u8 = s.trim().parse().map_err(|_| {
            ConfigError::new("level", format!("{s:?} is not a level; use 0, 1, 2 or 3"))
        })?;
        Level::from_index(index)
    }
}

/// The tracking part of the reward (§3.1.3, §3.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardKind {
    /// R, Eq. 4: normalised distance to the station.
    Distance,
    /// R′, Eq. 9: the facing angle between velocity and line of sight (the paper's
    /// behaviour-angle reward).
    Facing,
    /// R″, Eq. 10: 1 inside radar range, 0 outside.
    Pure,
}

impl RewardKind {
    /// All three reward functions in the paper's order (R, R′, R″).
    pub const ALL: [RewardKind; 3] = [RewardKind::Distance, RewardKind::Facing, RewardKind::Pure];

    /// The command-line / file name of the reward function.
    pub fn name(self) -> &'static str {
        match self {
            RewardKind::Distance => "distance",
            RewardKind::Facing => "facing",
            RewardKind::Pure => "pure",
        }
    }
}

impl fmt::Display for RewardKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for RewardKind {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "distance" | "R" => Ok(RewardKind::Distance),
            "facing" | "R'" => Ok(RewardKind::Facing),
            "pure" | "R''" => Ok(RewardKind::Pure),
            _ => Err(ConfigError::new(
                "reward",
                format!("{s:?} is not a reward function; use distance, facing or pure"),
            )),
        }
    }
}

/// How the ramming test is done (§9).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollisionMode {
    /// Test at the point of the step's segment closest to the station (default): a fast
    /// step cannot tunnel through the station.
    #[default]
    Swept,
    /// Test at the end of the step only (the reference game's behaviour).
    Discrete,
}

impl fmt::Display for CollisionMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            CollisionMode::Swept => "swept",
            CollisionMode::Discrete => "discrete",
        })
    }
}

impl FromStr for CollisionMode {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim() {
            "swept" => Ok(CollisionMode::Swept),
            "discrete" => Ok(CollisionMode::Discrete),
            _ => Err(ConfigError::new(
                "collision",
                format!("{s:?} is not a collision mode; use swept or discrete"),
            )),
        }
    }
}

/// A body modelled as a cylinder (§9).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    /// Radius `r`, km.
    pub radius: f64,
    /// Half-height `k`, km.
    pub half_height: f64,
}

/// The sizes of the two bodies used by the ramming test (§9).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bodies {
    /// The UCAV's cylinder; its axis is the velocity direction.
    pub ucav: Cylinder,
    /// The station's cylinder; its axis is the local vertical.
    pub station: Cylinder,
}

impl Bodies {
    /// Table 1: both bodies have radius 60 m and height 120 m (half-height 60 m).
    pub const TABLE1: Bodies = Bodies {
        ucav: Cylinder {
            radius: 0.06,
            half_height: 0.06,
        },
        station: Cylinder {
            radius: 0.06,
            half_height: 0.06,
        },
    };

    /// The sizes the released reference game effectively used (its sprites' half-sizes):
    /// UCAV 150 m, station 225 m. The paper's own Random numbers match these.
    pub const REFERENCE: Bodies = Bodies {
        ucav: Cylinder {
            radius: 0.15,
            half_height: 0.15,
        },
        station: Cylinder {
            radius: 0.225,
            half_height: 0.225,
        },
    };

    /// The preset with this name (`table1` or `reference`).
    pub fn preset(name: &str) -> Result<Bodies, ConfigError> {
        match name.trim() {
            "table1" => Ok(Bodies::TABLE1),
            "reference" => Ok(Bodies::REFERENCE),
            _ => Err(ConfigError::new(
                "bodies",
                format!("{name:?} is not a body preset; use table1 or reference"),
            )),
        }
    }

    /// The preset name of these sizes, if they are one.
    pub fn preset_name(&self) -> Option<&'static str> {
        if *self == Bodies::TABLE1 {
            Some("table1")
        } else if *self == Bodies::REFERENCE {
            Some("reference")
        } else {
            None
        }
    }
}

impl Default for Bodies {
    fn default() -> Self {
        Bodies::TABLE1
    }
}

/// How a reset places the two bodies when no explicit initial state is given (§4).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "rule")]
pub enum SpawnRule {
    /// The paper's spawn: both bodies uniform in the spawn region, independent (§4).
    #[default]
    Uniform,
    /// Curriculum hook: the station as in `Uniform`, the UCAV at a distance drawn
    /// uniformly from `[min_km, max_km]` in a uniformly random direction, inside the
    /// spawn region; its heading is drawn as in `Uniform`.
    Distance {
        /// Smallest spawn distance, km.
        min_km: f64,
        /// Largest spawn distance, km.
        max_km: f64,
    },
}

/// Everything that defines one Explorer game. `Default` is the paper's level-0 game with
/// the behaviour-angle reward R′, Table 1 bodies, swept collisions and the `paper`
/// observation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GameConfig {
    /// Difficulty level (τ and T). Default 0.
    pub level: Level,
    /// Tracking reward function. Default `facing` (R′).
    pub reward: RewardKind,
    /// Ramming test. Default `swept`.
    pub collision: CollisionMode,
    /// Body sizes. Default Table 1.
    pub bodies: Bodies,
    /// Spawn rule for resets without an explicit state. Default `uniform`.
    pub spawn: SpawnRule,
    /// If set, also terminate after this many cycles in radar range, counted over the
    /// episode (the paper's "tracks the target for 50 cycles" rule, §11). Default off.
    pub track_end_cycles: Option<u32>,
    /// Observation layout. Default `paper` (pos, vel, target: 9 values).
    pub observation: ObsSpec,
    /// Table 1 parameters.
    pub params: Table1,
    /// How the coverage memory behind the `cover`, `aim` and `ahead` blocks picks its next
    /// target (ours). Default [`CoverRule::default`]; a configuration written before the
    /// rule existed (no such field) keeps [`CoverRule::NEAREST`], so old run folders replay
    /// as they trained.
    #[serde(default = "CoverRule::nearest")]
    pub cover_rule: CoverRule,
}

impl Default for GameConfig {
    fn default() -> Self {
        Self {
            level: Level::L0,
            reward: RewardKind::Facing,
            collision: CollisionMode::Swept,
            bodies: Bodies::TABLE1,
            spawn: SpawnRule::Uniform,
            track_end_cycles: None,
            observation: ObsSpec::paper(),
            params: Table1::default(),
            cover_rule: CoverRule::default(),
        }
    }
}

/// Constants derived from a validated [`GameConfig`]; the simulator reads only these.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// The configuration these settings came from.
    pub config: GameConfig,
    /// Operating cycle τ, s.
    pub tau: f64,
    /// Episode length `T` in steps.
    pub max_steps: u32,
    /// Escape-penalty ramp `l = v_max · τ`, km (Eq. 3).
    pub wall_ramp: f64,
    /// MAR window `ζ = T/40` steps (Eq. 23).
    pub mar_window: usize,
    /// Lateral acceleration limit `A_l = g·sqrt(n_f² − 1)`, km/s² (§5).
    pub lateral_limit: f64,
    /// Radar range against the station (RCS 1), km (§7).
    pub ucav_radar_range: f64,
    /// Number of observation values.
    pub obs_dim: usize,
    /// Whether the game keeps the search memory ([`crate::search`]): only when the
    /// observation has the `search` or `goal` block (it costs about 20 % of a step).
    pub search_memory: bool,
    /// Whether the game keeps the coverage memory ([`crate::search::Coverage`]): only when
    /// the observation has the `cover` or `aim` block.
    pub coverage_memory: bool,
    /// Whether the game keeps the fix on the station ([`crate::search::Fix`]): only when the
    /// observation has the `fix` or `aim` block.
    pub fix_memory: bool,
}

fn check(ok: bool, field: &str, message: impl FnOnce() -> String) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::new(field, message()))
    }
}

fn positive(value: f64, field: &str, default: f64) -> Result<(), ConfigError> {
    check(value.is_finite() && value > 0.0, field, || {
        format!("{value} must be a finite number > 0 (default {default})")
    })
}

impl GameConfig {
    /// The default game at `level` with reward function `reward`.
    pub fn new(level: Level, reward: RewardKind) -> Self {
        Self {
            level,
            reward,
            ..Self::default()
        }
    }

    /// Validate every field and derive the simulator's constants.
    pub fn resolve(&self) -> Result<Settings, ConfigError> {
        check_table1(&self.params)?;
        check_cover_rule(self.cover_rule)?;
        check_bodies(&self.bodies)?;
        check_spawn(self.spawn)?;
        if let Some(cycles) = self.track_end_cycles {
            check(cycles >= 1, "track_end_cycles", || {
                "0 cycles would end every episode at once; use at least 1, or leave it unset"
                    .to_string()
            })?;
        }
        self.observation.validate()?;
        Ok(self.derive_settings())
    }

    /// The simulator's constants of this (validated) configuration: τ and `T` of the level,
    /// the escape-penalty ramp, the MAR window, the lateral limit, the UCAV's radar range,
    /// and which memories the observation needs.
    fn derive_settings(&self) -> Settings {
        let p = &self.params;
        let tau = self.level.tau();
        let max_steps = self.level.max_steps();
        let has = |wanted: &[crate::ObsBlock]| {
            self.observation.blocks().iter().any(|b| wanted.contains(b))
        };
        Settings {
            config: self.clone(),
            tau,
            max_steps,
            wall_ramp: p.v_max * tau,
            mar_window: (max_steps / 40).max(1) as usize,
            lateral_limit: p.g * (p.n_f * p.n_f - 1.0).sqrt(),
            // σ_s = 1 (§7): ρ_max · σ_s^(1/4).
            ucav_radar_range: p.rho_max,
            obs_dim: self.observation.dim(),
            search_memory: has(&[crate::ObsBlock::Search, crate::ObsBlock::Goal]),
            coverage_memory: has(&[
                crate::ObsBlock::Cover,
                crate::ObsBlock::Aim,
                crate::ObsBlock::Ahead,
            ]),
            fix_memory: has(&[
                crate::ObsBlock::Fix,
                crate::ObsBlock::Aim,
                crate::ObsBlock::Ahead,
            ]),
        }
    }
}

/// Checks Table 1's parameters in their order: both overloads above 1 g, positive `g`,
/// `v_max`, `ρ_max`, `ζ_max`, `ζ_min` and `τ_r`, `ξ_min` and the prediction scale in
/// (0, 1], and `ζ_min + ζ_max ≤ 1`. The first bad field is named with its default.
fn check_table1(p: &Table1) -> Result<(), ConfigError> {
    let d = Table1::default();
    check(p.n_f.is_finite() && p.n_f > 1.0, "params.n_f", || {
        format!(
            "{} must be > 1 so that a lateral turn is possible (default {})",
            p.n_f, d.n_f
        )
    })?;
    check(p.n_q.is_finite() && p.n_q > 1.0, "params.n_q", || {
        format!(
            "{} must be > 1 so that the UCAV can accelerate while climbing (default {})",
            p.n_q, d.n_q
        )
    })?;
    positive(p.g, "params.g", d.g)?;
    positive(p.v_max, "params.v_max", d.v_max)?;
    check(
        p.xi_min.is_finite() && p.xi_min > 0.0 && p.xi_min <= 1.0,
        "params.xi_min",
        || format!("{} must be in (0, 1] (default {})", p.xi_min, d.xi_min),
    )?;
    positive(p.rho_max, "params.rho_max", d.rho_max)?;
    positive(p.zeta_max, "params.zeta_max", d.zeta_max)?;
    positive(p.zeta_min, "params.zeta_min", d.zeta_min)?;
    check(p.zeta_min + p.zeta_max <= 1.0, "params.zeta_max", || {
        format!(
            "zeta_min + zeta_max = {} must be <= 1 so that Q stays a quality factor",
            p.zeta_min + p.zeta_max
        )
    })?;
    check(
        p.prediction_scale.is_finite() && p.prediction_scale > 0.0 && p.prediction_scale <= 1.0,
        "params.prediction_scale",
        || {
            format!(
                "{} must be in (0, 1] (default {})",
                p.prediction_scale, d.prediction_scale
            )
        },
    )?;
    positive(p.tau_r, "params.tau_r", d.tau_r)
}

/// Checks that the coverage rule's weights are finite and not negative.
fn check_cover_rule(rule: CoverRule) -> Result<(), ConfigError> {
    for (value, field) in [
        (rule.turn, "cover_rule.turn"),
        (rule.edge, "cover_rule.edge"),
    ] {
        check(value.is_finite() && value >= 0.0, field, || {
            format!(
                "{value} must be a finite number >= 0 (default {:?}; 0 and 0 is the \
                 nearest cell)",
                CoverRule::default()
            )
        })?;
    }
    Ok(())
}

/// Checks that both bodies of the ramming test (§9) have a radius and a half-height in
/// (0, 1) km.
fn check_bodies(bodies: &Bodies) -> Result<(), ConfigError> {
    for (name, body) in [
        ("bodies.ucav", bodies.ucav),
        ("bodies.station", bodies.station),
    ] {
        check(
            body.radius.is_finite() && body.radius > 0.0 && body.radius < 1.0,
            &format!("{name}.radius"),
            || format!("{} km must be in (0, 1) km (Table 1: 0.06)", body.radius),
        )?;
        check(
            body.half_height.is_finite() && body.half_height > 0.0 && body.half_height < 1.0,
            &format!("{name}.half_height"),
            || {
                format!(
                    "{} km must be in (0, 1) km (Table 1: 0.06)",
                    body.half_height
                )
            },
        )?;
    }
    Ok(())
}

/// Checks a distance spawn's range: `0 ≤ min_km ≤ max_km ≤ 10` km, so that both bodies fit
/// in the spawn region (§4). The uniform spawn has nothing to check.
fn check_spawn(spawn: SpawnRule) -> Result<(), ConfigError> {
    if let SpawnRule::Distance { min_km, max_km } = spawn {
        check(
            min_km.is_finite() && max_km.is_finite() && 0.0 <= min_km && min_km <= max_km,
            "spawn",
            || format!("distance range [{min_km}, {max_km}] km must satisfy 0 <= min_km <= max_km"),
        )?;
        check(max_km <= 10.0, "spawn.max_km", || {
            format!(
                "{max_km} km is too far to fit both bodies in the spawn region; use at most 10 km"
            )
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(config: GameConfig) -> String {
        config.resolve().unwrap_err().field
    }

    #[test]
    fn default_config_resolves_to_the_papers_level_0() {
        let s = GameConfig::default().resolve().unwrap();
        assert_eq!(s.tau, 1.0);
        assert_eq!(s.max_steps, 400);
        assert_eq!(s.mar_window, 10);
        assert!((s.wall_ramp - 0.3).abs() < 1e-15);
        assert_eq!(s.obs_dim, 9);
    }

    /// A configuration written before the coverage rule existed reads back with the rule it
    /// was played with (the nearest cell); a new one has the default rule, and a bad weight
    /// is named.
    #[test]
    fn an_old_configuration_keeps_the_nearest_cover_rule() {
        let mut json = serde_json::to_value(GameConfig::default()).unwrap();
        assert_eq!(
            serde_json::from_value::<GameConfig>(json.clone())
                .unwrap()
                .cover_rule,
            CoverRule::default()
        );
        json.as_object_mut().unwrap().remove("cover_rule");
        let old: GameConfig = serde_json::from_value(json).unwrap();
        assert_eq!(old.cover_rule, CoverRule::NEAREST);
        // A rule written before `sweep` (session 12) reads back without it, and one without
        // it is written as before (the field is left out); the default sweeps.
        let before: CoverRule = serde_json::from_str(r#"{"turn":5.0,"edge":1.0}"#).unwrap();
        let unswept = CoverRule {
            sweep: false,
            ..CoverRule::default()
        };
        assert_eq!(before, unswept);
        assert_eq!(
            serde_json::to_string(&unswept).unwrap(),
            r#"{"turn":5.0,"edge":1.0}"#
        );
        assert!(CoverRule::default().sweep);
        let bad = GameConfig {
            cover_rule: CoverRule {
                turn: -1.0,
                edge: 1.0,
                sweep: false,
            },
            ..GameConfig::default()
        };
        assert_eq!(field_of(bad), "cover_rule.turn");
    }

    #[test]
    fn levels_have_the_papers_cycles() {
        let steps: Vec<u32> = Level::ALL.iter().map(|l| l.max_steps()).collect();
        assert_eq!(steps, [400, 800, 2000, 4000]);
        for level in Level::ALL {
            assert!((level.tau() * level.max_steps() as f64 - 400.0).abs() < 1e-9);
        }
        assert_eq!("3".parse::<Level>().unwrap(), Level::L3);
        assert_eq!("4".parse::<Level>().unwrap_err().field, "level");
    }

    #[test]
    fn validation_names_the_bad_field() {
        let mut c = GameConfig::default();
        c.params.v_max = -1.0;
        assert_eq!(field_of(c), "params.v_max");

        let mut c = GameConfig::default();
        c.params.n_f = 1.0;
        assert_eq!(field_of(c), "params.n_f");

        let mut c = GameConfig::default();
        c.params.g = f64::NAN;
        assert_eq!(field_of(c), "params.g");

        let mut c = GameConfig::default();
        c.bodies.station.radius = 0.0;
        assert_eq!(field_of(c), "bodies.station.radius");

        let c = GameConfig {
            spawn: SpawnRule::Distance {
                min_km: 2.0,
                max_km: 1.0,
            },
            ..GameConfig::default()
        };
        assert_eq!(field_of(c), "spawn");

        let c = GameConfig {
            track_end_cycles: Some(0),
            ..GameConfig::default()
        };
        assert_eq!(field_of(c), "track_end_cycles");

        let mut c = GameConfig::default();
        c.params.prediction_scale = 1.5;
        assert_eq!(field_of(c), "params.prediction_scale");
    }

    #[test]
    fn names_parse_and_print() {
        for r in RewardKind::ALL {
            assert_eq!(r.name().parse::<RewardKind>().unwrap(), r);
        }
        assert_eq!(
            "swept".parse::<CollisionMode>().unwrap(),
            CollisionMode::Swept
        );
        assert_eq!(Bodies::preset("reference").unwrap(), Bodies::REFERENCE);
        assert_eq!(Bodies::preset("huge").unwrap_err().field, "bodies");
        assert!(
            "fast"
                .parse::<RewardKind>()
                .unwrap_err()
                .message
                .contains("facing")
        );
    }
}
