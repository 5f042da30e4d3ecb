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
        if let Some(seed) = options.seed {
            self.rng = GameRng::seed_from_u64(seed);
            self.seeded = true;
        } else if !self.seeded {
            self.rng = GameRng::seed_from_u64(DEFAULT_SEED);
            self.seeded = true;
        }
        let initial = match options.initial {
            Some(initial) => initial,
            None => draw_spawn(self.settings.config.spawn, &mut self.rng),
        };
        let speed = initial.speed.unwrap_or(v_max);
        let axis = direction(initial.heading[0], initial.heading[1]);
        let position = initial.ucav.to_geocentric();
        let station = initial.station.to_geocentric();
        let prior = pdps::PRIOR_GEOCENTRIC;
        self.state = GameState {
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
        };
        if self.settings.search_memory {
            self.state
                .searched
                .update(initial.ucav, self.settings.config.params.rho_max);
        }
        if self.settings.coverage_memory {
            self.state.coverage.update(
                initial.ucav,
                self.settings.config.params.rho_max,
                self.settings.config.cover_rule,
            );
        }
        self.tracker.clear();
        let los = station - position;
        let dist = los.length();
        let (visible, detected, ucav_rcs) =
            radar_contacts(&self.settings, position, axis, station, los, dist);
        self.info = StepInfo {
            step: 0,
            dist,
            in_range: dist < self.settings.config.params.rho_max,
            visible,
            detected,
            ucav_rcs,
            track: false,
            q: 0.0,
            hits: 0,
            misses: 0,
            bha: 0.0,
            facing: facing_angle(self.state.ucav.velocity, axis, los) / PI,
            escape: 0.0,
            tracking: 0.0,
            bonus: 0.0,
            collision: false,
            estimate: pdps::PRIOR,
            episode: None,
        };
        Ok(self.info)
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
        let start = s.ucav.position;
        let k = integrate(start, s.ucav.velocity, planned, settings.tau, params.v_max);
        let (mut position, mut velocity) = (k.position, k.velocity);
        let (_, ucav_map) = apply_walls(&mut position, &mut velocity);
        let speed = velocity.length();
        if speed > 0.0 {
            s.ucav.axis = velocity / speed;
        }
        s.ucav.position = position;
        s.ucav.velocity = velocity;
        s.ucav.acceleration = k.acceleration;
        s.planned = planned;
        s.ucav_map = ucav_map;
        s.distance_travelled += position.distance(start);
        s.step += 1;
        if settings.search_memory {
            s.searched.update(ucav_map, params.rho_max);
        }
        if settings.coverage_memory {
            s.coverage
                .update(ucav_map, params.rho_max, config.cover_rule);
        }

        // §9: the ramming test.
        let probe = match config.collision {
            CollisionMode::Swept => closest_point_on_segment(start, position, s.station),
            CollisionMode::Discrete => position,
        };
        let collision = bodies_touch(
            probe,
            s.ucav.axis,
            config.bodies.ucav,
            s.station,
            s.station_axis,
            config.bodies.station,
        );

        // §7: radar, both sides.
        let los = s.station - position;
        let dist = los.length();
        let (visible, detected, ucav_rcs) =
            radar_contacts(settings, position, s.ucav.axis, s.station, los, dist);

        // §8: the PDPS track and the estimate.
        s.track = pdps::update_track(s.track, visible, params, &mut self.rng);
        match s.track {
            Some(t) => {
                s.estimate = pdps::estimate(s.station, t.q, dist, &mut self.rng);
                s.estimate_map = MapPoint::from_geocentric(s.estimate);
                if settings.fix_memory {
                    s.fix.add(s.ucav_map, s.estimate_map, t.q);
                }
            }
            None => {
                s.estimate_map = pdps::PRIOR;
                s.estimate = pdps::PRIOR_GEOCENTRIC;
            }
        }

        // §10: rewards, from true states after the move.
        let in_range = dist < params.rho_max;
        let facing = facing_angle(velocity, s.ucav.axis, los);
        let bha = if dist > 0.0 {
            angle_between(u, los)
        } else {
            0.0
        };
        let escape = escape_penalty(s.ucav_map, settings.wall_ramp);
        let tracking = tracking_reward(config.reward, in_range, s.ucav_map, s.station_map, facing);
        let bonus = if collision { WIN_BONUS } else { 0.0 };
        let reward = escape + tracking + bonus;

        // §11: episode end and outcome.
        s.cycles_in_range += u32::from(in_range);
        let track_end = config
            .track_end_cycles
            .is_some_and(|cycles| s.cycles_in_range >= cycles);
        let terminated = collision || track_end;
        let truncated = !terminated && s.step >= settings.max_steps;
        self.tracker
            .record(reward, bha / PI, facing / PI, in_range, dist);
        let episode = if terminated || truncated {
            let outcome = if collision {
                Outcome::Win
            } else if in_range {
                Outcome::Track
            } else {
                Outcome::Miss
            };
            s.finished = true;
            s.outcome = Some(outcome);
            Some(self.tracker.summary(outcome))
        } else {
            None
        };

        // §12: per-step information, written field by field (no temporary copy).
        let (q, hits, misses) = s.track.map_or((0.0, 0, 0), |t| (t.q, t.hits, t.misses));
        let info = &mut self.info;
        info.step = s.step;
        info.dist = dist;
        info.in_range = in_range;
        info.visible = visible;
        info.detected = detected;
        info.ucav_rcs = ucav_rcs;
        info.track = s.track.is_some();
        info.q = q;
        info.hits = hits;
        info.misses = misses;
        info.bha = bha / PI;
        info.facing = facing / PI;
        info.escape = escape;
        info.tracking = tracking;
        info.bonus = bonus;
        info.collision = collision;
        info.estimate = s.estimate_map;
        info.episode = episode;
        Ok(StepOutcome {
            reward,
            terminated,
            truncated,
        })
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
