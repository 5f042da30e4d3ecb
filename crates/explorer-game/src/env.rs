//! One Explorer environment with a Gymnasium-shaped API: [`Env::reset`] and
//! [`Env::step`]. The step follows SPEC §5–12 in order: action → planned acceleration →
//! motion and walls → ramming test → radar → PDPS track and estimate → rewards → episode
//! end → observation and info.
//!
//! All randomness (spawns, PDPS noise) comes from the environment's own ChaCha8 generator,
//! seeded once at reset ([`ResetOptions::seed`]); the same seed and actions give
//! bit-identical trajectories on every run and whatever the number of threads (§15).

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use crate::collision::{bodies_touch, closest_point_on_segment};
use crate::config::{CollisionMode, ConfigError, GameConfig, Settings, SpawnRule};
use crate::geometry::{
    MapPoint, SPAWN_H_MAX, SPAWN_H_MIN, SPAWN_HALF_WIDTH, angle_between, direction,
};
use crate::metrics::{EpisodeSummary, EpisodeTracker, Outcome};
use crate::motion::{
    TrajectoryFrame, apply_walls, desired_direction, integrate, planned_acceleration,
};
use crate::observation::{Obs, ObsBlock};
use crate::pdps::{self, Track};
use crate::radar;
use crate::reward::{WIN_BONUS, escape_penalty, tracking_reward};
use crate::search::{Coverage, Fix, SearchMemory};

/// The random generator of an environment: ChaCha with 8 rounds (portable, documented).
pub type GameRng = ChaCha8Rng;

/// The seed used when an environment is first reset without one.
pub const DEFAULT_SEED: u64 = 0;

/// An explicit initial state for a reset (tests, replays, `explorer rollout`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitialState {
    /// The UCAV's position, map coordinates.
    pub ucav: MapPoint,
    /// The UCAV's initial direction angles `(φ, θ)`, radians: velocity `speed · d(φ, θ)`.
    pub heading: [f64; 2],
    /// Initial speed, km/s (`None`: `v_max`).
    pub speed: Option<f64>,
    /// The station's position, map coordinates.
    pub station: MapPoint,
}

impl InitialState {
    /// A UCAV at `ucav` flying at `v_max` in direction `d(φ, θ)`, and the station.
    pub fn new(ucav: MapPoint, heading: [f64; 2], station: MapPoint) -> Self {
        Self {
            ucav,
            heading,
            speed: None,
            station,
        }
    }
}

/// Options of a reset.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResetOptions {
    /// Reseed the environment's generator (Gymnasium's contract: seed once, then reset
    /// with `None` to continue the stream). A never-seeded environment uses
    /// [`DEFAULT_SEED`].
    pub seed: Option<u64>,
    /// Start from this state instead of drawing a spawn.
    pub initial: Option<InitialState>,
}

impl ResetOptions {
    /// Reset with this seed.
    pub fn seeded(seed: u64) -> Self {
        Self {
            seed: Some(seed),
            initial: None,
        }
    }
}

/// Why a reset was refused. The environment is left as it was.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ResetError {
    /// An explicit position lies outside the mission box.
    #[error(
        "the {body} position ({x}, {y}, {h}) km is outside the mission box x, y ∈ [−7.5, 7.5], h ∈ [0.5, 8]"
    )]
    OutsideBox {
        /// `UCAV` or `station`.
        body: &'static str,
        /// x, km.
        x: f64,
        /// y, km.
        y: f64,
        /// h, km.
        h: f64,
    },
    /// The heading angles or speed are not finite or the speed is out of range.
    #[error("invalid initial motion: {0}")]
    Motion(String),
}

/// Why a step was refused. The environment's state is left unchanged.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The action holds NaN or an infinity.
    #[error(
        "action ({0}, {1}) is not finite; actions must be finite numbers (values outside [−1, 1] are clipped)"
    )]
    NonFiniteAction(f64, f64),
    /// The episode has ended; reset first.
    #[error("the episode has ended (terminated or truncated); call reset before stepping again")]
    EpisodeOver,
}

/// The UCAV's motion state `U_t = (p, v, a)` (§3.1.1) and its body axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct UcavState {
    /// Geocentric position, km.
    pub position: DVec3,
    /// Velocity, km/s.
    pub velocity: DVec3,
    /// Executed acceleration `â` of the last step, km/s².
    pub acceleration: DVec3,
    /// Unit body axis: the velocity direction, or the last non-zero one at zero speed.
    pub axis: DVec3,
}

/// The full state of a game (everything a renderer or a replay needs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GameState {
    /// The UCAV.
    pub ucav: UcavState,
    /// The UCAV's map coordinates.
    pub ucav_map: MapPoint,
    /// The station's geocentric position, km.
    pub station: DVec3,
    /// The station's map coordinates.
    pub station_map: MapPoint,
    /// The station's unit axis (local vertical).
    pub station_axis: DVec3,
    /// The PDPS track, if any.
    pub track: Option<Track>,
    /// The PDPS estimate of the station (the prior without a track), geocentric.
    pub estimate: DVec3,
    /// The estimate's map coordinates.
    pub estimate_map: MapPoint,
    /// The planned acceleration `a*` of the last step, km/s².
    pub planned: DVec3,
    /// Steps played in this episode.
    pub step: u32,
    /// Cycles spent in radar range in this episode.
    pub cycles_in_range: u32,
    /// Distance flown in this episode, km.
    pub distance_travelled: f64,
    /// Whether the episode has ended.
    pub finished: bool,
    /// The outcome, once finished.
    pub outcome: Option<Outcome>,
    /// The search cells the UCAV's radar has swept (kept only for an observation with the
    /// `search` block; empty otherwise).
    #[serde(default)]
    pub searched: SearchMemory,
    /// The exact radar coverage of the spawn square (kept only for an observation with the
    /// `cover` or `aim` block).
    #[serde(default)]
    pub coverage: Coverage,
    /// The inverse-variance fix on the station from this episode's estimates (kept only
    /// for an observation with the `fix` or `aim` block).
    #[serde(default)]
    pub fix: Fix,
}

/// Per-step information (§12).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// Steps played so far (1 after the first step; 0 at reset).
    pub step: u32,
    /// True distance from UCAV to station, km.
    pub dist: f64,
    /// Station within radar range `dist < ρ_max`.
    pub in_range: bool,
    /// The UCAV's radar sees the station (range and Earth occlusion, §7).
    pub visible: bool,
    /// The station's radar sees the UCAV (with the UCAV's aspect-dependent RCS, §7).
    pub detected: bool,
    /// The UCAV's RCS as seen from the station.
    pub ucav_rcs: f64,
    /// A PDPS track exists.
    pub track: bool,
    /// The track's quality factor `Q` (0 without a track).
    pub q: f64,
    /// Track hits `N` (0 without a track).
    pub hits: u32,
    /// Track misses in a row `m` (0 without a track).
    pub misses: u32,
    /// Behaviour angle `ϑ/π` ∈ [0, 1]: the angle between the planned manoeuvre direction
    /// and the line of sight (§3.3; 0 at reset, before any manoeuvre).
    pub bha: f64,
    /// Facing angle `angle(v, n_t)/π` ∈ [0, 1].
    pub facing: f64,
    /// Escape penalty of this step, Eq. 3 (0 at reset).
    pub escape: f64,
    /// Tracking reward of this step, Eq. 4, 9 or 10 (0 at reset).
    pub tracking: f64,
    /// Win bonus of this step (100 on the ramming step, else 0).
    pub bonus: f64,
    /// The UCAV rammed the station this step.
    pub collision: bool,
    /// The PDPS estimate of the station, map coordinates.
    pub estimate: MapPoint,
    /// The episode's summary, on its final step only.
    pub episode: Option<EpisodeSummary>,
}

/// The result of [`Env::step`], Gymnasium's `(obs, reward, terminated, truncated, info)`.
#[derive(Clone, Copy, Debug)]
pub struct Transition {
    /// The observation after the step.
    pub obs: Obs,
    /// The reward `escape + tracking + bonus` (§10).
    pub reward: f64,
    /// The episode ended inside the task (a win, or the optional track rule).
    pub terminated: bool,
    /// The episode hit the time limit `T` without terminating.
    pub truncated: bool,
    /// Per-step information.
    pub info: StepInfo,
}

/// Reward and flags of one step (the info is [`Env::info`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// See [`Transition::reward`].
    pub reward: f64,
    /// See [`Transition::terminated`].
    pub terminated: bool,
    /// See [`Transition::truncated`].
    pub truncated: bool,
}

/// One Explorer game.
#[derive(Clone, Debug)]
pub struct Env {
    settings: Arc<Settings>,
    state: GameState,
    rng: GameRng,
    seeded: bool,
    tracker: EpisodeTracker,
    obs: Vec<f32>,
    info: StepInfo,
}

impl Env {
    /// A new environment for `config`, reset with [`DEFAULT_SEED`].
    pub fn new(config: &GameConfig) -> Result<Env, ConfigError> {
        Ok(Env::from_settings(Arc::new(config.resolve()?)))
    }

    /// A new environment sharing already-resolved settings, reset with [`DEFAULT_SEED`].
    pub fn from_settings(settings: Arc<Settings>) -> Env {
        let mut env = Env {
            tracker: EpisodeTracker::new(settings.mar_window),
            obs: vec![0.0; settings.obs_dim],
            settings,
            state: placeholder_state(),
            rng: GameRng::seed_from_u64(DEFAULT_SEED),
            seeded: false,
            info: reset_info_placeholder(),
        };
        env.reset(ResetOptions::default())
            .expect("a spawn drawn from the spawn rule is always valid");
        env
    }

    /// The resolved settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The shared resolved settings.
    pub fn settings_arc(&self) -> &Arc<Settings> {
        &self.settings
    }

    /// The configuration.
    pub fn config(&self) -> &GameConfig {
        &self.settings.config
    }

    /// The current state.
    pub fn state(&self) -> &GameState {
        &self.state
    }

    /// The current observation.
    pub fn observation(&self) -> &[f32] {
        &self.obs
    }

    /// The info of the last step (or of the reset).
    pub fn info(&self) -> &StepInfo {
        &self.info
    }

    /// Number of observation values.
    pub fn obs_dim(&self) -> usize {
        self.settings.obs_dim
    }

    /// The environment's random generator (for saving and restoring a run).
    pub fn rng(&self) -> &GameRng {
        &self.rng
    }

    /// Start a new episode; returns the first observation and the reset info.
    pub fn reset(&mut self, options: ResetOptions) -> Result<(Obs, StepInfo), ResetError> {
        let info = self.reset_state(options)?;
        self.write_observation_into_self();
        Ok((Obs::from_slice(&self.obs), info))
    }

    /// Play one cycle with `action = (a0, a1)` (rotation, pitch, each in [−1, 1]).
    pub fn step(&mut self, action: [f64; 2]) -> Result<Transition, StepError> {
        let out = self.advance(action)?;
        self.write_observation_into_self();
        Ok(Transition {
            obs: Obs::from_slice(&self.obs),
            reward: out.reward,
            terminated: out.terminated,
            truncated: out.truncated,
            info: self.info,
        })
    }

    /// Reset the state only (no observation written); used by batches that write the
    /// observation into their own buffers.
    pub(crate) fn reset_state(&mut self, options: ResetOptions) -> Result<StepInfo, ResetError> {
        let v_max = self.settings.config.params.v_max;
        if let Some(initial) = &options.initial {
            validate_initial(initial, v_max)?;
        }
        self.reseed(options.seed);
        let initial = match options.initial {
            Some(initial) => initial,
            None => draw_spawn(self.settings.config.spawn, &mut self.rng),
        };
        self.state = initial_game_state(&initial, v_max);
        self.state.sweep_memories(&self.settings, initial.ucav);
        self.tracker.clear();
        self.info = reset_info(&self.settings, &self.state);
        Ok(self.info)
    }

    /// Reseed the generator with `seed` if one is given, or with [`DEFAULT_SEED`] if the
    /// environment has never been seeded; otherwise the generator continues its stream.
    fn reseed(&mut self, seed: Option<u64>) {
        if let Some(seed) = seed {
            self.rng = GameRng::seed_from_u64(seed);
            self.seeded = true;
        } else if !self.seeded {
            self.rng = GameRng::seed_from_u64(DEFAULT_SEED);
            self.seeded = true;
        }
    }

    /// Play one cycle and update state, info and metrics, without writing the
    /// observation. The inner loop of the simulator: it neither allocates nor fails once
    /// the action is known to be finite.
    pub(crate) fn advance(&mut self, action: [f64; 2]) -> Result<StepOutcome, StepError> {
        if !(action[0].is_finite() && action[1].is_finite()) {
            return Err(StepError::NonFiniteAction(action[0], action[1]));
        }
        if self.state.finished {
            return Err(StepError::EpisodeOver);
        }
        let settings = &*self.settings;
        let config = &settings.config;
        let params = &config.params;
        let s = &mut self.state;

        // §5: action → desired direction → planned acceleration a*.
        let u = desired_direction(action);
        let frame = TrajectoryFrame::of(s.ucav.axis);
        let planned = planned_acceleration(u, &frame, frame.limits(params, settings.lateral_limit));

        // §6: Eq. 2 with the speed cap, then the walls.
        let start = s.fly(settings, planned);
        let position = s.ucav.position;

        // §9: the ramming test.
        let collision = s.rams_station(config, start);

        // §7: radar, both sides.
        let los = s.station - position;
        let dist = los.length();
        let (visible, detected, ucav_rcs) =
            radar_contacts(settings, position, s.ucav.axis, s.station, los, dist);

        // §8: the PDPS track and the estimate.
        s.update_track_and_estimate(settings, visible, dist, &mut self.rng);

        // §10: rewards, from true states after the move.
        let rewards = StepRewards::of(settings, s, u, los, dist, collision);

        // §11: episode end and outcome.
        let (step_outcome, episode) =
            s.end_of_episode(settings, &mut self.tracker, &rewards, collision, dist);

        // §12: per-step information, written field by field (no temporary copy).
        let contacts = (visible, detected, ucav_rcs);
        self.info
            .record_step(s, contacts, dist, &rewards, collision, episode);
        Ok(step_outcome)
    }

    fn write_observation_into_self(&mut self) {
        let mut obs = std::mem::take(&mut self.obs);
        self.write_observation(&mut obs);
        self.obs = obs;
    }

    /// Write the observation of the current state into `out` (`obs_dim` values, §13).
    #[inline]
    pub fn write_observation(&self, out: &mut [f32]) {
        let s = &self.state;
        let settings = &*self.settings;
        let v_max = settings.config.params.v_max;
        let mut i = 0;
        let mut put = |values: &[f64]| {
            for &v in values {
                out[i] = v as f32;
                i += 1;
            }
        };
        for block in settings.config.observation.blocks() {
            match block {
                ObsBlock::Pos => put(&s.ucav_map.normalised()),
                ObsBlock::Vel => {
                    let v = s.ucav.velocity / v_max;
                    put(&[v.x, v.y, v.z]);
                }
                ObsBlock::Target => put(&s.ucav_map.normalised_offset_to(s.estimate_map)),
                ObsBlock::Track => match s.track {
                    Some(t) => put(&[1.0, t.q]),
                    None => put(&[0.0, 0.0]),
                },
                ObsBlock::Time => {
                    let t = f64::from(settings.max_steps);
                    put(&[(t - f64::from(s.step)).max(0.0) / t]);
                }
                ObsBlock::Search => put(&s
                    .ucav_map
                    .normalised_offset_to(s.searched.nearest_unsearched(s.ucav_map))),
                ObsBlock::Goal => {
                    let goal = match s.track {
                        Some(_) => s.estimate_map,
                        None => s.searched.nearest_unsearched(s.ucav_map),
                    };
                    put(&s.ucav_map.normalised_offset_to(goal))
                }
                ObsBlock::Cover => put(&s.ucav_map.normalised_offset_to(s.coverage.target())),
                ObsBlock::Fix => put(&s
                    .ucav_map
                    .normalised_offset_to(s.fix.point().unwrap_or(pdps::PRIOR))),
                ObsBlock::Aim => {
                    let aim = s.fix.point().unwrap_or_else(|| s.coverage.target());
                    put(&s.ucav_map.normalised_offset_to(aim))
                }
                ObsBlock::Ahead => {
                    let aim = s.fix.point().unwrap_or_else(|| s.coverage.target());
                    let d = DVec3::new(
                        aim.x - s.ucav_map.x,
                        aim.y - s.ucav_map.y,
                        aim.h - s.ucav_map.h,
                    );
                    let dist = d.length();
                    let u = if dist > 0.0 { d / dist } else { s.ucav.axis };
                    let f = TrajectoryFrame::of(s.ucav.axis);
                    put(&[
                        u.dot(f.tangential),
                        u.dot(f.lateral),
                        u.dot(f.normal),
                        (dist / 15.0).min(1.5),
                    ])
                }
            }
        }
    }
}

impl GameState {
    /// Moves the UCAV one cycle by Eq. 2 with the speed cap toward the planned acceleration
    /// `planned`, then applies the walls (§6); turns the body axis along the new velocity
    /// (it keeps the last one at zero speed), counts the step and the distance flown, and
    /// lets the search and coverage memories sweep the new position. Returns the position
    /// the UCAV started the cycle from.
    #[inline]
    fn fly(&mut self, settings: &Settings, planned: DVec3) -> DVec3 {
        let start = self.ucav.position;
        let k = integrate(
            start,
            self.ucav.velocity,
            planned,
            settings.tau,
            settings.config.params.v_max,
        );
        let (mut position, mut velocity) = (k.position, k.velocity);
        let (_, ucav_map) = apply_walls(&mut position, &mut velocity);
        let speed = velocity.length();
        if speed > 0.0 {
            self.ucav.axis = velocity / speed;
        }
        self.ucav.position = position;
        self.ucav.velocity = velocity;
        self.ucav.acceleration = k.acceleration;
        self.planned = planned;
        self.ucav_map = ucav_map;
        self.distance_travelled += position.distance(start);
        self.step += 1;
        self.sweep_memories(settings, ucav_map);
        start
    }

    /// Marks the cells the UCAV's radar covers from `at` in the search memory and in the
    /// coverage memory, each only where the settings keep it.
    #[inline]
    fn sweep_memories(&mut self, settings: &Settings, at: MapPoint) {
        let config = &settings.config;
        if settings.search_memory {
            self.searched.update(at, config.params.rho_max);
        }
        if settings.coverage_memory {
            self.coverage
                .update(at, config.params.rho_max, config.cover_rule);
        }
    }

    /// The ramming test (§9): whether the UCAV's body touches the station's, probed at the
    /// point of this cycle's path from `start` closest to the station (the swept test) or
    /// at the UCAV's new position (the discrete test).
    #[inline]
    fn rams_station(&self, config: &GameConfig, start: DVec3) -> bool {
        let probe = match config.collision {
            CollisionMode::Swept => {
                closest_point_on_segment(start, self.ucav.position, self.station)
            }
            CollisionMode::Discrete => self.ucav.position,
        };
        bodies_touch(
            probe,
            self.ucav.axis,
            config.bodies.ucav,
            self.station,
            self.station_axis,
            config.bodies.station,
        )
    }

    /// Advances the PDPS track by this cycle's radar contact `visible` and draws the
    /// estimate of the station from it, the station lying at true distance `dist` (§8);
    /// without a track the estimate is the prior. The fix memory, where the settings keep
    /// it, adds each drawn estimate.
    #[inline]
    fn update_track_and_estimate(
        &mut self,
        settings: &Settings,
        visible: bool,
        dist: f64,
        rng: &mut GameRng,
    ) {
        self.track = pdps::update_track(self.track, visible, &settings.config.params, rng);
        match self.track {
            Some(t) => {
                self.estimate = pdps::estimate(self.station, t.q, dist, rng);
                self.estimate_map = MapPoint::from_geocentric(self.estimate);
                if settings.fix_memory {
                    self.fix.add(self.ucav_map, self.estimate_map, t.q);
                }
            }
            None => {
                self.estimate_map = pdps::PRIOR;
                self.estimate = pdps::PRIOR_GEOCENTRIC;
            }
        }
    }

    /// Counts the cycle if the station was in range, records the step in the episode
    /// `tracker`, and decides whether the episode ends (§11): it terminates on a ramming
    /// (`collision`, a win) or by the optional track rule, and is truncated at the time
    /// limit `T`. A finished episode is given its outcome, and the tracker's summary is
    /// returned with the step's reward and flags.
    #[inline]
    fn end_of_episode(
        &mut self,
        settings: &Settings,
        tracker: &mut EpisodeTracker,
        rewards: &StepRewards,
        collision: bool,
        dist: f64,
    ) -> (StepOutcome, Option<EpisodeSummary>) {
        let r = rewards;
        self.cycles_in_range += u32::from(r.in_range);
        let track_end = settings
            .config
            .track_end_cycles
            .is_some_and(|cycles| self.cycles_in_range >= cycles);
        let terminated = collision || track_end;
        let truncated = !terminated && self.step >= settings.max_steps;
        tracker.record(r.reward, r.bha / PI, r.facing / PI, r.in_range, dist);
        let episode = if terminated || truncated {
            let outcome = if collision {
                Outcome::Win
            } else if r.in_range {
                Outcome::Track
            } else {
                Outcome::Miss
            };
            self.finished = true;
            self.outcome = Some(outcome);
            Some(tracker.summary(outcome))
        } else {
            None
        };
        let outcome = StepOutcome {
            reward: r.reward,
            terminated,
            truncated,
        };
        (outcome, episode)
    }
}

/// The rewards of one step (§10), computed from the true states after the move, with the
/// range test and the angles they came from.
struct StepRewards {
    /// Station within radar range `dist < ρ_max`.
    in_range: bool,
    /// The facing angle `angle(v, n_t)` ∈ [0, π].
    facing: f64,
    /// The behaviour angle `ϑ` ∈ [0, π] between the desired direction and the line of sight
    /// (0 when the UCAV is at the station).
    bha: f64,
    /// Escape penalty, Eq. 3.
    escape: f64,
    /// Tracking reward, Eq. 4, 9 or 10.
    tracking: f64,
    /// Win bonus (on the ramming step only).
    bonus: f64,
    /// `escape + tracking + bonus`.
    reward: f64,
}

impl StepRewards {
    /// The rewards of the step that left the game in state `s` after flying toward the
    /// desired direction `u`; `los` is the line of sight from UCAV to station, `dist` its
    /// length, and `collision` whether the UCAV rammed the station.
    #[inline]
    fn of(
        settings: &Settings,
        s: &GameState,
        u: DVec3,
        los: DVec3,
        dist: f64,
        collision: bool,
    ) -> Self {
        let config = &settings.config;
        let in_range = dist < config.params.rho_max;
        let facing = facing_angle(s.ucav.velocity, s.ucav.axis, los);
        let bha = if dist > 0.0 {
            angle_between(u, los)
        } else {
            0.0
        };
        let escape = escape_penalty(s.ucav_map, settings.wall_ramp);
        let tracking = tracking_reward(config.reward, in_range, s.ucav_map, s.station_map, facing);
        let bonus = if collision { WIN_BONUS } else { 0.0 };
        let reward = escape + tracking + bonus;
        Self {
            in_range,
            facing,
            bha,
            escape,
            tracking,
            bonus,
            reward,
        }
    }
}

impl StepInfo {
    /// Writes the information of the step that left the game in state `s` (§12), field by
    /// field (no temporary copy). `contacts` are [`radar_contacts`]' three values, `dist`
    /// the true distance to the station, and `episode` the summary on the final step.
    #[inline]
    fn record_step(
        &mut self,
        s: &GameState,
        contacts: (bool, bool, f64),
        dist: f64,
        rewards: &StepRewards,
        collision: bool,
        episode: Option<EpisodeSummary>,
    ) {
        let (visible, detected, ucav_rcs) = contacts;
        let (q, hits, misses) = s.track.map_or((0.0, 0, 0), |t| (t.q, t.hits, t.misses));
        self.step = s.step;
        self.dist = dist;
        self.in_range = rewards.in_range;
        self.visible = visible;
        self.detected = detected;
        self.ucav_rcs = ucav_rcs;
        self.track = s.track.is_some();
        self.q = q;
        self.hits = hits;
        self.misses = misses;
        self.bha = rewards.bha / PI;
        self.facing = rewards.facing / PI;
        self.escape = rewards.escape;
        self.tracking = rewards.tracking;
        self.bonus = rewards.bonus;
        self.collision = collision;
        self.estimate = s.estimate_map;
        self.episode = episode;
    }
}

/// The state at the start of an episode from `initial`: the UCAV at its position, flying
/// along its heading at its speed (`v_max` if it has none), no track and the PDPS prior as
/// the estimate, every counter at zero and empty memories.
fn initial_game_state(initial: &InitialState, v_max: f64) -> GameState {
    let speed = initial.speed.unwrap_or(v_max);
    let axis = direction(initial.heading[0], initial.heading[1]);
    let position = initial.ucav.to_geocentric();
    let station = initial.station.to_geocentric();
    let prior = pdps::PRIOR_GEOCENTRIC;
    GameState {
        ucav: UcavState {
            position,
            velocity: axis * speed,
            acceleration: DVec3::ZERO,
            axis,
        },
        ucav_map: initial.ucav,
        station,
        station_map: initial.station,
        station_axis: station.normalize(),
        track: None,
        estimate: prior,
        estimate_map: pdps::PRIOR,
        planned: DVec3::ZERO,
        step: 0,
        cycles_in_range: 0,
        distance_travelled: 0.0,
        finished: false,
        outcome: None,
        searched: SearchMemory::default(),
        coverage: Coverage::default(),
        fix: Fix::default(),
    }
}

/// The information of a reset into state `s` (§12): the true distance, both radars'
/// contacts and the facing angle; no track, no manoeuvre and no rewards yet.
fn reset_info(settings: &Settings, s: &GameState) -> StepInfo {
    let (position, axis, station) = (s.ucav.position, s.ucav.axis, s.station);
    let los = station - position;
    let dist = los.length();
    let (visible, detected, ucav_rcs) =
        radar_contacts(settings, position, axis, station, los, dist);
    StepInfo {
        step: 0,
        dist,
        in_range: dist < settings.config.params.rho_max,
        visible,
        detected,
        ucav_rcs,
        track: false,
        q: 0.0,
        hits: 0,
        misses: 0,
        bha: 0.0,
        facing: facing_angle(s.ucav.velocity, axis, los) / PI,
        escape: 0.0,
        tracking: 0.0,
        bonus: 0.0,
        collision: false,
        estimate: pdps::PRIOR,
        episode: None,
    }
}

/// Both radars (§7): (the UCAV sees the station, the station sees the UCAV, the UCAV's
/// RCS). `los` is the line of sight from UCAV to station and `dist` its length.
#[inline]
fn radar_contacts(
    settings: &Settings,
    ucav: DVec3,
    axis: DVec3,
    station: DVec3,
    los: DVec3,
    dist: f64,
) -> (bool, bool, f64) {
    let params = &settings.config.params;
    let clear = || radar::line_of_sight_clear(ucav, station);
    let visible = dist <= settings.ucav_radar_range && clear();
    // α: between the UCAV's velocity and the direction from the station to the UCAV.
    let cos_alpha = if dist > 0.0 {
        -axis.dot(los) / dist
    } else {
        1.0
    };
    let rcs = radar::ucav_rcs_from_cos(cos_alpha, params.xi_min);
    let detected = dist <= radar::detection_range(params.rho_max, rcs) && clear();
    (visible, detected, rcs)
}

/// The facing angle `angle(v, n_t)` ∈ [0, π]; at zero speed the body axis stands in for
/// the velocity direction.
#[inline]
fn facing_angle(velocity: DVec3, axis: DVec3, los: DVec3) -> f64 {
    if los == DVec3::ZERO {
        return 0.0;
    }
    if velocity == DVec3::ZERO {
        angle_between(axis, los)
    } else {
        angle_between(velocity, los)
    }
}

fn validate_initial(initial: &InitialState, v_max: f64) -> Result<(), ResetError> {
    for (body, p) in [("UCAV", initial.ucav), ("station", initial.station)] {
        if !p.is_finite() || !p.in_box() {
            return Err(ResetError::OutsideBox {
                body,
                x: p.x,
                y: p.y,
                h: p.h,
            });
        }
    }
    if !(initial.heading[0].is_finite() && initial.heading[1].is_finite()) {
        return Err(ResetError::Motion(format!(
            "heading ({}, {}) must be finite angles in radians",
            initial.heading[0], initial.heading[1]
        )));
    }
    if let Some(speed) = initial.speed
        && !(speed.is_finite() && (0.0..=v_max).contains(&speed))
    {
        return Err(ResetError::Motion(format!(
            "speed {speed} km/s must be within [0, v_max = {v_max}]"
        )));
    }
    Ok(())
}

fn uniform_spawn_point<R: Rng + ?Sized>(rng: &mut R) -> MapPoint {
    MapPoint::new(
        rng.random_range(-SPAWN_HALF_WIDTH..SPAWN_HALF_WIDTH),
        rng.random_range(-SPAWN_HALF_WIDTH..SPAWN_HALF_WIDTH),
        rng.random_range(SPAWN_H_MIN..SPAWN_H_MAX),
    )
}

fn in_spawn_region(p: MapPoint) -> bool {
    p.x.abs() <= SPAWN_HALF_WIDTH
        && p.y.abs() <= SPAWN_HALF_WIDTH
        && (SPAWN_H_MIN..=SPAWN_H_MAX).contains(&p.h)
}

/// Draw a spawn by the rule (§4). Draw order: UCAV (x, y, h), station (x, y, h), φ, θ
/// for `Uniform`; station, then distance and direction until the UCAV is inside the
/// spawn region, then φ, θ for `Distance`.
pub fn draw_spawn<R: Rng + ?Sized>(rule: SpawnRule, rng: &mut R) -> InitialState {
    let (ucav, station) = match rule {
        SpawnRule::Uniform => {
            let ucav = uniform_spawn_point(rng);
            (ucav, uniform_spawn_point(rng))
        }
        SpawnRule::Distance { min_km, max_km } => 'spawn: loop {
            let station = uniform_spawn_point(rng);
            for _ in 0..256 {
                let d = if max_km > min_km {
                    rng.random_range(min_km..max_km)
                } else {
                    min_km
                };
                let w = pdps::random_unit_vector(rng) * d;
                let ucav = MapPoint::new(station.x + w.x, station.y + w.y, station.h + w.z);
                if in_spawn_region(ucav) {
                    break 'spawn (ucav, station);
                }
            }
        },
    };
    let phi = rng.random_range(-PI..PI);
    let theta = rng.random_range(-FRAC_PI_2..FRAC_PI_2);
    InitialState::new(ucav, [phi, theta], station)
}

fn placeholder_state() -> GameState {
    let p = MapPoint::new(0.0, 0.0, 4.0);
    GameState {
        ucav: UcavState {
            position: p.to_geocentric(),
            velocity: DVec3::ZERO,
            acceleration: DVec3::ZERO,
            axis: DVec3::X,
        },
        ucav_map: p,
        station: p.to_geocentric(),
        station_map: p,
        station_axis: DVec3::Z,
        track: None,
        estimate: p.to_geocentric(),
        estimate_map: p,
        planned: DVec3::ZERO,
        step: 0,
        cycles_in_range: 0,
        distance_travelled: 0.0,
        finished: false,
        outcome: None,
        searched: SearchMemory::default(),
        coverage: Coverage::default(),
        fix: Fix::default(),
    }
}

fn reset_info_placeholder() -> StepInfo {
    StepInfo {
        step: 0,
        dist: 0.0,
        in_range: false,
        visible: false,
        detected: false,
        ucav_rcs: 1.0,
        track: false,
        q: 0.0,
        hits: 0,
        misses: 0,
        bha: 0.0,
        facing: 0.0,
        escape: 0.0,
        tracking: 0.0,
        bonus: 0.0,
        collision: false,
        estimate: pdps::PRIOR,
        episode: None,
    }
}
