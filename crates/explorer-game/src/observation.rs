//! Observation feature blocks (SPEC §13). An observation is the concatenation of blocks in
//! a chosen order; each block documents its size and scaling.
//!
//! The `grid` block of the paper (512 grid-cell activations, Eq. 8) needs a trained
//! network, which this crate knows nothing of: the grid-cell crate asks the game for the
//! kinematic blocks (`pos,vel`) and appends its own 512 values. [`ObsSpec::parse`] names
//! that crate when asked for `grid`.

use serde::{Deserialize, Serialize};
use std::fmt;

use crate::error::ConfigError;

/// One block of observation values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObsBlock {
    /// Normalised position `((x+7.5)/15, (y+7.5)/15, (h−0.5)/7.5)` ∈ [0, 1]³ (3 values).
    Pos,
    /// Velocity `v / v_max` ∈ [−1, 1]³ (3 values).
    Vel,
    /// The PDPS estimate relative to the UCAV, `⊙(p̂_est − p̂_ucav)` (3 values; x and y
    /// within [−3, 3], h within [−5, 5]).
    Target,
    /// Track flag (1 while a PDPS track exists, else 0) and its quality factor `Q` (0
    /// without a track) (2 values in [0, 1]).
    Track,
    /// Fraction of the episode left, `(T − t)/T` ∈ [0, 1] (1 value).
    Time,
    /// The search memory (ours, [`crate::search`]): `⊙(c − p̂_ucav)` to the nearest centre
    /// of a 3 km search cell the radar has not yet swept (3 values, the `target` block's
    /// scaling and bounds).
    Search,
    /// Where to fly (ours): the `target` block while a PDPS track exists, else the `search`
    /// block — the station's estimate once there is one, the nearest unswept search cell
    /// before (3 values, the `target` block's scaling and bounds). A policy that has learned
    /// to home on its goal searches with the same skill.
    Goal,
    /// The coverage memory (ours, [`crate::search::Coverage`]): `⊙(c − p̂_ucav)` to the
    /// next cell of the station's spawn square that the radar has not yet covered for every
    /// spawn height (3 values, the `target` block's scaling and bounds).
    Cover,
    /// The fix on the station (ours, [`crate::search::Fix`]): `⊙(f − p̂_ucav)` to the
    /// inverse-variance mean of the episode's PDPS estimates, kept when the track is dropped
    /// (the prior before the first estimate; 3 values, the `target` block's scaling).
    Fix,
    /// Where to fly (ours, the successor of `goal`): the `fix` once the station has been
    /// seen in this episode, else the `cover` cell (3 values, the `target` block's scaling).
    Aim,
    /// The `aim` point as the pilot sees it (ours): the unit direction to it in the UCAV's
    /// trajectory frame `(e_t, e_l, e_n)` — ahead, to the right, up — and its distance / 15 km
    /// (4 values: three in [−1, 1], the distance in [0, 1.5]). With actions relative to the
    /// flight direction, homing on it is a nearly linear map.
    Ahead,
}

impl ObsBlock {
    /// Every block this crate computes, in the order of SPEC §13.
    pub const ALL: [ObsBlock; 11] = [
        ObsBlock::Pos,
        ObsBlock::Vel,
        ObsBlock::Target,
        ObsBlock::Track,
        ObsBlock::Time,
        ObsBlock::Search,
        ObsBlock::Goal,
        ObsBlock::Cover,
        ObsBlock::Fix,
        ObsBlock::Aim,
        ObsBlock::Ahead,
    ];

    /// Number of values.
    pub fn dim(self) -> usize {
        match self {
            ObsBlock::Pos
            | ObsBlock::Vel
            | ObsBlock::Target
            | ObsBlock::Search
            | ObsBlock::Goal
            | ObsBlock::Cover
            | ObsBlock::Fix
            | ObsBlock::Aim => 3,
            ObsBlock::Track => 2,
            ObsBlock::Time => 1,
            ObsBlock::Ahead => 4,
        }
    }

    /// Lower and upper bounds of each value (used for Gymnasium's `Box` spaces).
    pub fn bounds(self) -> (&'static [f32], &'static [f32]) {
        match self {
            ObsBlock::Pos => (&[0.0; 3], &[1.0; 3]),
            ObsBlock::Vel => (&[-1.0; 3], &[1.0; 3]),
            ObsBlock::Target
            | ObsBlock::Search
            | ObsBlock::Goal
            | ObsBlock::Cover
            | ObsBlock::Fix
            | ObsBlock::Aim => (&[-3.0, -3.0, -5.0], &[3.0, 3.0, 5.0]),
            ObsBlock::Track => (&[0.0; 2], &[1.0; 2]),
            ObsBlock::Ahead => (&[-1.0, -1.0, -1.0, 0.0], &[1.0, 1.0, 1.0, 1.5]),
            ObsBlock::Time => (&[0.0], &[1.0]),
        }
    }

    /// The block's name in a spec string.
    pub fn name(self) -> &'static str {
        match self {
            ObsBlock::Pos => "pos",
            ObsBlock::Vel => "vel",
            ObsBlock::Target => "target",
            ObsBlock::Track => "track",
            ObsBlock::Time => "time",
            ObsBlock::Search => "search",
            ObsBlock::Goal => "goal",
            ObsBlock::Cover => "cover",
            ObsBlock::Fix => "fix",
            ObsBlock::Aim => "aim",
            ObsBlock::Ahead => "ahead",
        }
    }
}

/// The most values the game's own blocks can produce (all eleven blocks).
pub const MAX_OBS_DIM: usize = 31;

/// An observation by value: up to [`MAX_OBS_DIM`] values without allocation. Derefs to
/// `[f32]`.
#[derive(Clone, Copy, PartialEq)]
pub struct Obs {
    len: usize,
    values: [f32; MAX_OBS_DIM],
}

impl Obs {
    /// A copy of `values` (at most [`MAX_OBS_DIM`] of them).
    pub fn from_slice(values: &[f32]) -> Self {
        let mut obs = Obs {
            len: values.len().min(MAX_OBS_DIM),
            values: [0.0; MAX_OBS_DIM],
        };
        obs.values[..obs.len].copy_from_slice(&values[..obs.len]);
        obs
    }
}

impl std::ops::Deref for Obs {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.values[..self.len]
    }
}

impl fmt::Debug for Obs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.iter()).finish()
    }
}

/// An ordered list of observation blocks.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct ObsSpec {
    blocks: Vec<ObsBlock>,
}

impl ObsSpec {
    /// The paper's `S_t(pre)` of Eq. 8: pos + vel + target (9 values).
    pub fn paper() -> Self {
        Self {
            blocks: vec![ObsBlock::Pos, ObsBlock::Vel, ObsBlock::Target],
        }
    }

    /// Pos + vel (6 values): the kinematic part the `grid` preset builds on.
    pub fn kinematics() -> Self {
        Self {
            blocks: vec![ObsBlock::Pos, ObsBlock::Vel],
        }
    }

    /// A spec from explicit blocks.
    pub fn from_blocks(blocks: Vec<ObsBlock>) -> Result<Self, ConfigError> {
        let spec = Self { blocks };
        spec.validate()?;
        Ok(spec)
    }

    /// Parse `paper`, `kinematics` or a comma-separated list of block names
    /// (`pos,vel,target,track,time,search,goal,cover,fix,aim,ahead`).
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        match text.trim() {
            "paper" => return Ok(Self::paper()),
            "kinematics" => return Ok(Self::kinematics()),
            "grid" => {
                return Err(ConfigError::new(
                    "observation",
                    "the grid block needs a trained grid-cell model; it is added by the \
                     grid-cell crate (`--obs grid` or `--obs pos,vel,…,grid` with \
                     `--grid-model FILE`), not by the game",
                ));
            }
            _ => {}
        }
        let mut blocks = Vec::new();
        for name in text.split(',').map(str::trim) {
            let block = ObsBlock::ALL
                .into_iter()
                .find(|b| b.name() == name)
                .ok_or_else(|| {
                    ConfigError::new(
                        "observation",
                        format!(
                            "unknown block {name:?}; use a preset (paper, kinematics) or a \
                             comma-separated list of pos, vel, target, track, time, search, goal, \
                             cover, fix, aim, ahead"
                        ),
                    )
                })?;
            blocks.push(block);
        }
        Self::from_blocks(blocks)
    }

    /// Check the spec: at least one block, no block twice.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.blocks.is_empty() {
            return Err(ConfigError::new(
                "observation",
                "at least one block is needed",
            ));
        }
        for (i, b) in self.blocks.iter().enumerate() {
            if self.blocks[..i].contains(b) {
                return Err(ConfigError::new(
                    "observation",
                    format!("block {} appears twice", b.name()),
                ));
            }
        }
        Ok(())
    }

    /// The blocks in order.
    pub fn blocks(&self) -> &[ObsBlock] {
        &self.blocks
    }

    /// Total number of values.
    pub fn dim(&self) -> usize {
        self.blocks.iter().map(|b| b.dim()).sum()
    }

    /// Lower and upper bounds of every value, in order.
    pub fn bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let mut low = Vec::with_capacity(self.dim());
        let mut high = Vec::with_capacity(self.dim());
        for b in &self.blocks {
            let (l, h) = b.bounds();
            low.extend_from_slice(l);
            high.extend_from_slice(h);
        }
        (low, high)
    }
}

impl Default for ObsSpec {
    fn default() -> Self {
        Self::paper()
    }
}

impl fmt::Display for ObsSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if *self == Self::paper() {
            return f.write_str("paper");
        }
        let names: Vec<&str> = self.blocks.iter().map(|b| b.name()).collect();
        f.write_str(&names.join(","))
    }
}

impl TryFrom<String> for ObsSpec {
    type Error = ConfigError;
    fn try_from(value: String) -> Result<Self, Self::Error> {
        Self::parse(&value)
    }
}

impl From<ObsSpec> for String {
    fn from(spec: ObsSpec) -> String {
        spec.to_string()
    }
}

impl std::str::FromStr for ObsSpec {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_lists_parse() {
        assert_eq!(ObsSpec::parse("paper").unwrap().dim(), 9);
        assert_eq!(ObsSpec::parse("kinematics").unwrap().dim(), 6);
        let spec = ObsSpec::parse("pos, vel,target,track,time").unwrap();
        assert_eq!(spec.dim(), 12);
        assert_eq!(spec.to_string(), "pos,vel,target,track,time");
        assert_eq!(ObsSpec::parse(&spec.to_string()).unwrap(), spec);
        let (low, high) = spec.bounds();
        assert_eq!(low.len(), 12);
        assert!(low.iter().zip(&high).all(|(l, h)| l < h));
    }

    #[test]
    fn bad_specs_say_what_to_do() {
        assert!(
            ObsSpec::parse("pos,pos")
                .unwrap_err()
                .message
                .contains("twice")
        );
        assert!(
            ObsSpec::parse("pos,speed")
                .unwrap_err()
                .message
                .contains("unknown block")
        );
        assert!(
            ObsSpec::parse("grid")
                .unwrap_err()
                .message
                .contains("grid-model")
        );
    }
}
