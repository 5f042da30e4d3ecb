//! Command-line options that choose a game, shared by every subcommand that plays one.

use clap::Args;
use explorer_game::search::CoverRule;
use explorer_game::{Bodies, CollisionMode, GameConfig, Level, ObsSpec, RewardKind};

/// Options that define the game.
#[derive(Args, Clone, Debug)]
pub struct GameArgs {
    /// Difficulty level: 0 (τ = 1 s), 1 (0.5 s), 2 (0.2 s) or 3 (0.1 s).
    #[arg(long, default_value = "0")]
    pub level: Level,
    /// Tracking reward: distance (R, Eq. 4), facing (R′, Eq. 9) or pure (R″, Eq. 10).
    #[arg(long, default_value = "facing")]
    pub reward: RewardKind,
    /// Ramming test: swept (default) or discrete (the reference game's).
    #[arg(long, default_value = "swept")]
    pub collision: CollisionMode,
    /// Body sizes: table1 (60 m cylinders) or reference (the released game's sprites).
    #[arg(long, default_value = "table1", value_parser = parse_bodies)]
    pub bodies: Bodies,
    /// Also end an episode after this many cycles in radar range (the paper's 50-cycle
    /// rule; off by default, see SPEC §11).
    #[arg(long, value_name = "CYCLES")]
    pub track_end_cycles: Option<u32>,
    /// How the coverage memory (the `cover`, `aim` and `ahead` blocks) picks its next
    /// target: the weights TURN,EDGE of its turning and edge terms in km, with `,sweep` a
    /// lawnmower of 4 lanes first (ours; default 5,1,sweep; `sweep` alone is the default;
    /// 0,0 is the nearest uncovered cell, without a lawnmower).
    #[arg(long, value_name = "TURN,EDGE[,sweep]", value_parser = parse_cover_rule)]
    pub cover_rule: Option<CoverRule>,
}

fn parse_cover_rule(s: &str) -> Result<CoverRule, String> {
    let mut parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let sweep = parts.last() == Some(&"sweep");
    if sweep {
        parts.pop();
        if parts.is_empty() {
            return Ok(CoverRule {
                sweep,
                ..CoverRule::default()
            });
        }
    }
    let [turn, edge] = parts[..] else {
        return Err(format!(
            "{s:?}: give two weights TURN,EDGE (e.g. 5,1), optionally followed by `sweep` \
             (5,1,sweep), or `sweep` alone"
        ));
    };
    let weight = |part: &str| {
        part.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v >= 0.0)
            .ok_or_else(|| format!("{part:?} is not a finite weight >= 0 (in {s:?})"))
    };
    Ok(CoverRule {
        turn: weight(turn)?,
        edge: weight(edge)?,
        sweep,
    })
}

impl GameArgs {
    /// The game configuration these options describe, with observation `obs`.
    pub fn config(&self, obs: ObsSpec) -> GameConfig {
        GameConfig {
            level: self.level,
            reward: self.reward,
            collision: self.collision,
            bodies: self.bodies,
            track_end_cycles: self.track_end_cycles,
            observation: obs,
            cover_rule: self.cover_rule.unwrap_or_default(),
            ..GameConfig::default()
        }
    }

    /// The body preset's name (or `custom`).
    pub fn bodies_name(&self) -> &'static str {
        self.bodies.preset_name().unwrap_or("custom")
    }
}

fn parse_bodies(s: &str) -> Result<Bodies, String> {
    Bodies::preset(s).map_err(|e| e.message)
}
