//! # Explorer — the game
//!
//! A 3D target-search simulator after You, Diao and Gao (2019), "Completing Explorer Games
//! with a Deep Reinforcement Learning Framework Based on Behavior Angle Navigation". A
//! UCAV flies under overload limits in a 15 × 15 × 7.5 km box, searches a static
//! observation station with a 3 km radar, tracks it through a noisy PDPS estimator and
//! wins by ramming it. The binding definition is the project's `SPEC.md`; section numbers
//! (§) below refer to it, equation numbers to the paper.
//!
//! This crate knows nothing of neural networks; learners reach it through [`Env`] and
//! [`VecEnv`].
//!
//! ## Description
//! Each step is one operating cycle τ of the chosen [`Level`] (1, 0.5, 0.2 or 0.1 s); an
//! episode lasts at most `T = 400 s / τ` steps.
//!
//! ## Action space
//! | index | meaning | range |
//! |---|---|---|
//! | 0 | rotation: desired heading `φ = π·a0` | [−1, 1] |
//! | 1 | pitch: desired elevation `θ = (π/2)·a1` | [−1, 1] |
//!
//! Finite values outside the range are clipped; NaN or ±∞ is an error
//! ([`StepError::NonFiniteAction`]) that leaves the state unchanged. The UCAV accelerates
//! as hard as its overloads allow towards the desired direction (§5).
//!
//! ## Observation space
//! Composable blocks ([`ObsBlock`]); the default `paper` preset (Eq. 8, `S_t(pre)`):
//! | index | block | meaning | range |
//! |---|---|---|---|
//! | 0–2 | `pos` | `((x+7.5)/15, (y+7.5)/15, (h−0.5)/7.5)` | [0, 1] |
//! | 3–5 | `vel` | `v / v_max` | [−1, 1] |
//! | 6–8 | `target` | `⊙(p̂_est − p̂_ucav)`, the PDPS estimate relative to the UCAV | x, y [−3, 3]; h [−5, 5] |
//!
//! Optional blocks: `track` (flag, Q) and `time` (fraction left). The paper's `grid`
//! block (512 grid-cell features) is added by the grid-cell crate on top of `pos,vel`.
//!
//! ## Rewards
//! `reward = escape + tracking + bonus` (§10): the escape penalty (Eq. 3) in [−3, 0];
//! the tracking reward R (Eq. 4, in [−1.8, 1]), R′ (Eq. 9, in [−1, 1]) or R″ (Eq. 10,
//! in {0, 1}); +100 on the ramming step.
//!
//! ## Starting state
//! Both bodies uniform in `x, y ∈ [−7.2, 7.2]`, `h ∈ [2.375, 6.125]`; the UCAV at `v_max`
//! in direction `d(φ, θ)`, `φ ~ U[−π, π]`, `θ ~ U[−π/2, π/2]` (§4). Alternatives: an
//! explicit [`InitialState`] or the [`SpawnRule::Distance`] curriculum hook.
//!
//! ## Episode end
//! `terminated` on ramming (a win) or, if enabled, after `track_end_cycles` cycles in
//! range; `truncated` at step `T`. Outcome: win, else track (station in range at the final
//! step), else miss (§11).
//!
//! ## Arguments
//! See [`GameConfig`]: level, reward, collision mode, body sizes, spawn rule,
//! `track_end_cycles`, observation layout and Table 1's parameters.
//!
//! ## Version history
//! - v0 (`Explorer-v0`): SPEC v1.
//!
//! ## Example
//! ```
//! use explorer_game::{Env, GameConfig, Level, ResetOptions, RewardKind};
//!
//! let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).unwrap();
//! env.reset(ResetOptions::seeded(42)).unwrap();
//! let mut total = 0.0;
//! loop {
//!     let t = env.step([0.1, 0.0]).unwrap();
//!     total += t.reward;
//!     if t.terminated || t.truncated {
//!         println!("outcome: {:?}", t.info.episode.unwrap().outcome);
//!         break;
//!     }
//! }
//! assert!(total.is_finite());
//! ```

#![deny(missing_docs)]

pub mod bench;
pub mod collision;
pub mod config;
pub mod env;
pub mod error;
pub mod expert;
pub mod geometry;
pub mod metrics;
pub mod motion;
pub mod observation;
pub mod pdps;
pub mod play;
pub mod radar;
pub mod reward;
pub mod search;
pub mod vec_env;

pub use config::{
    Bodies, CollisionMode, ConfigError, Cylinder, GameConfig, Level, RewardKind, Settings,
    SpawnRule, Table1,
};
pub use env::{
    Env, GameRng, GameState, InitialState, ResetError, ResetOptions, StepError, StepInfo,
    StepOutcome, Transition, UcavState,
};
pub use expert::Expert;
pub use geometry::MapPoint;
pub use metrics::{EpisodeSummary, EpisodeTracker, Outcome, Rates};
pub use observation::{MAX_OBS_DIM, Obs, ObsBlock, ObsSpec};
pub use pdps::Track;
pub use play::{Baseline, Policy, RandomAgent, play_episode, play_episodes};
pub use search::{CoverRule, SearchMemory};
pub use vec_env::{BatchError, VecEnv};
