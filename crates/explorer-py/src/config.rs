//! Turning the keyword arguments of `gymnasium.make("Explorer-v0", ...)` into a validated
//! [`GameConfig`]. Every error names the argument and what to pass instead, and becomes a
//! Python `ValueError`.

use explorer_game::{
    Bodies, CollisionMode, ConfigError, GameConfig, Level, ObsSpec, RewardKind, SpawnRule,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The game-defining keyword arguments shared by the single and the vector environment.
pub struct GameArgs<'a> {
    /// Difficulty level 0–3.
    pub level: i64,
    /// `distance`, `facing` or `pure`.
    pub reward: &'a str,
    /// An observation preset or block list.
    pub obs: &'a str,
    /// `table1` or `reference`.
    pub bodies: &'a str,
    /// `swept` or `discrete`.
    pub collision: &'a str,
    /// Optional track-end rule (cycles in range).
    pub track_end_cycles: Option<i64>,
    /// Optional distance curriculum `(min_km, max_km)`.
    pub spawn_distance: Option<(f64, f64)>,
}

/// A Python `ValueError` carrying the game crate's message.
pub fn value_error(err: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(err.to_string())
}

fn config_error(err: ConfigError) -> PyErr {
    // The Python argument names match the config fields, except `obs`.
    let field = if err.field == "observation" {
        "obs".to_string()
    } else {
        err.field
    };
    PyValueError::new_err(format!("invalid argument `{field}`: {}", err.message))
}

impl GameArgs<'_> {
    /// Parse and validate into a game configuration (resolved once to check it).
    pub fn config(&self) -> PyResult<GameConfig> {
        let level = u8::try_from(self.level)
            .map_err(|_| {
                ConfigError::new(
                    "level",
                    format!("{} is not a level; use 0, 1, 2 or 3", self.level),
                )
            })
            .and_then(Level::from_index)
            .map_err(config_error)?;
        let reward: RewardKind = self.reward.parse().map_err(config_error)?;
        let observation = ObsSpec::parse(self.obs).map_err(config_error)?;
        let bodies = Bodies::preset(self.bodies).map_err(config_error)?;
        let collision: CollisionMode = self.collision.parse().map_err(config_error)?;
        let track_end_cycles = match self.track_end_cycles {
            None => None,
            Some(c) => Some(u32::try_from(c).map_err(|_| {
                config_error(ConfigError::new(
                    "track_end_cycles",
                    format!("{c} must be a whole number of cycles >= 1, or None"),
                ))
            })?),
        };
        let spawn = match self.spawn_distance {
            None => SpawnRule::Uniform,
            Some((min_km, max_km)) => SpawnRule::Distance { min_km, max_km },
        };
        let config = GameConfig {
            level,
            reward,
            collision,
            bodies,
            spawn,
            track_end_cycles,
            observation,
            ..GameConfig::default()
        };
        config.resolve().map_err(|e| {
            if e.field.starts_with("spawn") {
                config_error(ConfigError::new("spawn_distance", e.message))
            } else {
                config_error(e)
            }
        })?;
        Ok(config)
    }
}
