//! The scripted Expert: the policy a guidance engineer would write for the Explorer game, the
//! yardstick a learned agent must beat (issue 6).
//!
//! It uses only what the UCAV itself knows: its own position and velocity, and the PDPS
//! track (§8: whether a track exists, its quality `Q` and the noisy estimate `p_est`). It
//! never reads the station's true position.
//!
//! 1. **Search.** Until the first track, it flies a lawnmower ("boustrophedon") pattern at
//!    the middle of the station's spawn band (`h = 4.25` km, §4). Lanes run north–south; their
//!    spacing is the swath the radar covers for the worst spawn height: a station up to
//!    `Δh = 1.875` km above or below is seen out to `√(ρ_max² − Δh²)` km sideways (2.34 km for
//!    `ρ_max = 3`), so lanes `2·2.34` km apart leave no gap. The pattern starts at the corner
//!    nearest the spawn and is flown back and forth until a track appears.
//! 2. **Fix.** The station is static, so every estimate the track delivers is a measurement of
//!    the same point with error `Q·dist` in a uniform random direction (§8, step 5). The Expert
//!    keeps the inverse-variance weighted mean of all estimates of the episode (weights
//!    `1/(Q·r̂)²`, `r̂` the distance to the estimate), which shrinks the error far below a
//!    single estimate's, and keeps it when the track is dropped.
//! 3. **Homing.** Pure pursuit of that fix (for a static target, proportional navigation and
//!    pure pursuit coincide), with the game's own one-step motion model inverted: the action
//!    is the desired direction whose step leaves the velocity on the line of sight (see
//!    `OneStep::steer_onto`; commanding the line of sight itself turns only a fifth of the
//!    angle per step). A point inside the UCAV's turning circle cannot be reached by turning
//!    harder, so when the fix lies inside it the Expert flies straight on until it can turn
//!    onto it.

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::config::{Settings, Table1};
use crate::env::{Env, StepInfo};
use crate::geometry::MapPoint;
use crate::motion::{TrajectoryFrame, planned_acceleration};
use crate::play::Policy;

/// Search height: the middle of the station's spawn band `U[2.375, 6.125]` km (§4).
const SEARCH_HEIGHT: f64 = 4.25;
/// Half the height of the station's spawn band, km.
const SPAWN_HALF_BAND: f64 = 1.875;
/// Lanes end this far (km) inside the spawn square `|x|, |y| ≤ 7.2`, leaving room to turn.
const LANE_INSET: f64 = 2.0;
/// A waypoint counts as reached within this horizontal distance, km.
const WAYPOINT_RADIUS: f64 = 0.5;
/// Margin on the turning radius (discrete steps turn a little wider than the continuous
/// circle; the vertical limit `n_f − cos γ` is below the lateral `√(n_f² − 1)`).
const TURN_MARGIN: f64 = 1.15;
/// The smallest distance (km) used to weight an estimate (keeps weights finite).
const MIN_WEIGHT_DISTANCE: f64 = 0.05;

/// The scripted search-and-home policy (see the module documentation).
#[derive(Clone, Debug)]
pub struct Expert {
    /// Lane positions `x` of the lawnmower, km.
    lanes: Vec<f64>,
    /// Lanes span `y ∈ [−lane_half_length, lane_half_length]`, km.
    lane_half_length: f64,
    /// Turning radius with margin, km.
    turn_radius: f64,
    /// Waypoints of the current pattern, map coordinates (x, y).
    waypoints: Vec<[f64; 2]>,
    /// Index of the waypoint being flown to.
    next: usize,
    /// Sum of `w·p_est` and of `w` over the episode's estimates.
    fix_sum: DVec3,
    fix_weight: f64,
    /// The game's overload limits, cycle and lateral limit (for the one-step model).
    params: Table1,
    tau: f64,
    lateral_limit: f64,
}

impl Expert {
    /// An Expert for the game `settings` (radar range, speed and overload limits).
    pub fn new(settings: &Settings) -> Self {
        let p = &settings.config.params;
        let swath = (p.rho_max * p.rho_max - SPAWN_HALF_BAND * SPAWN_HALF_BAND)
            .max(0.25 * p.rho_max * p.rho_max)
            .sqrt();
        // Lanes cover x ∈ [−7.2, 7.2]: n lanes with spacing ≤ 2·swath.
        let span = 2.0 * 7.2;
        let n = ((span / (2.0 * swath)).ceil() as usize).max(1);
        let spacing = span / n as f64;
        let lanes = (0..n).map(|i| -7.2 + spacing * (i as f64 + 0.5)).collect();
        let turn_radius =
            TURN_MARGIN * p.v_max * p.v_max / (p.g * (p.n_f - 1.0).max(f64::MIN_POSITIVE));
        Self {
            lanes,
            lane_half_length: 7.2 - LANE_INSET,
            turn_radius,
            waypoints: Vec::new(),
            next: 0,
            fix_sum: DVec3::ZERO,
            fix_weight: 0.0,
            params: *p,
            tau: settings.tau,
            lateral_limit: settings.lateral_limit,
        }
    }

    /// The current fix on the station (map coordinates), once a track has been seen.
    pub fn fix(&self) -> Option<MapPoint> {
        (self.fix_weight > 0.0).then(|| {
            let f = self.fix_sum / self.fix_weight;
            MapPoint::new(f.x, f.y, f.z)
        })
    }

    /// Forget the episode (called automatically at step 0).
    pub fn reset(&mut self) {
        self.waypoints.clear();
        self.next = 0;
        self.fix_sum = DVec3::ZERO;
        self.fix_weight = 0.0;
    }

    /// The action for a UCAV at `pos` with velocity `vel` (map axes, km/s) given the
    /// track information of `info`.
    pub fn steer(&mut self, pos: MapPoint, vel: DVec3, info: &StepInfo) -> [f64; 2] {
        if info.step == 0 {
            self.reset();
        }
        if info.track {
            let e = info.estimate;
            let r = (DVec3::new(e.x - pos.x, e.y - pos.y, e.h - pos.h))
                .length()
                .max(MIN_WEIGHT_DISTANCE);
            let q = info.q.max(1e-6);
            let w = 1.0 / (q * r).powi(2);
            self.fix_sum += w * DVec3::new(e.x, e.y, e.h);
            self.fix_weight += w;
        }
        let target = match self.fix() {
            Some(fix) => fix,
            None => self.search_point(pos),
        };
        self.pursue(pos, vel, target)
    }

    /// The point to fly to while searching: the next lawnmower waypoint at search height.
    fn search_point(&mut self, pos: MapPoint) -> MapPoint {
        if self.waypoints.is_empty() {
            self.plan(pos);
        }
        let [x, y] = self.waypoints[self.next];
        if (x - pos.x).hypot(y - pos.y) < WAYPOINT_RADIUS {
            self.next += 1;
            if self.next == self.waypoints.len() {
                // Fly the pattern back the other way.
                self.waypoints.reverse();
                self.next = 1;
            }
        }
        let [x, y] = self.waypoints[self.next];
        MapPoint::new(x, y, SEARCH_HEIGHT)
    }

    /// Lays out the lawnmower from the corner nearest `pos`.
    fn plan(&mut self, pos: MapPoint) {
        let mut lanes = self.lanes.clone();
        if pos.x > 0.0 {
            lanes.reverse();
        }
        let mut north = pos.y > 0.0;
        let l = self.lane_half_length;
        self.waypoints.clear();
        for x in lanes {
            let (a, b) = if north { (l, -l) } else { (-l, l) };
            self.waypoints.push([x, a]);
            self.waypoints.push([x, b]);
            north = !north;
        }
        self.next = 0;
    }

    /// Pure pursuit of `target`: the action whose step leaves the velocity on the line of
    /// sight from the next position (or, while the target lies inside the turning circle,
    /// unchanged).
    fn pursue(&self, pos: MapPoint, vel: DVec3, target: MapPoint) -> [f64; 2] {
        let p = pos.to_geocentric();
        let goal = target.to_geocentric();
        let los = goal - p;
        let d = los.length();
        let speed = vel.length();
        if speed == 0.0 || d == 0.0 {
            return action_of(if d > 0.0 { los } else { DVec3::X });
        }
        let e_v = vel / speed;
        // In the plane of v and the line of sight, the target is inside the circle of
        // radius R tangent to v iff d < 2 R sin α.
        let cos_a = (e_v.dot(los) / d).clamp(-1.0, 1.0);
        let sin_a = (1.0 - cos_a * cos_a).sqrt();
        if d < 2.0 * self.turn_radius * sin_a && cos_a < 0.5 {
            return action_of(e_v);
        }
        // Aim from where the step ends: two rounds of "steer onto the line of sight from
        // the next position".
        let step = OneStep::new(self, vel);
        let mut want = los / d;
        let mut u = want;
        for _ in 0..2 {
            u = step.steer_onto(want);
            let next = p + self.tau * vel + 0.5 * self.tau * self.tau * step.executed(u);
            let to_goal = goal - next;
            if to_goal.length_squared() == 0.0 {
                break;
            }
            want = to_goal.normalize();
        }
        action_of(u)
    }
}

/// The game's one-step motion model (§5–6) for one velocity `v`: planned acceleration along
/// a desired direction, then the speed cap (walls aside).
struct OneStep {
    v: DVec3,
    e_v: DVec3,
    frame: TrajectoryFrame,
    limits: [f64; 3],
    tau: f64,
    v_max: f64,
}

impl OneStep {
    fn new(expert: &Expert, v: DVec3) -> Self {
        let e_v = v.normalize();
        let frame = TrajectoryFrame::of(e_v);
        let limits = frame.limits(&expert.params, expert.lateral_limit);
        Self {
            v,
            e_v,
            frame,
            limits,
            tau: expert.tau,
            v_max: expert.params.v_max,
        }
    }

    /// The velocity after the step with desired direction `u`.
    fn velocity(&self, u: DVec3) -> DVec3 {
        let v = self.v + self.tau * planned_acceleration(u, &self.frame, self.limits);
        let speed2 = v.length_squared();
        if speed2 > self.v_max * self.v_max {
            v * (self.v_max / speed2.sqrt())
        } else {
            v
        }
    }

    /// The executed acceleration `â` of the step with desired direction `u`.
    fn executed(&self, u: DVec3) -> DVec3 {
        (self.velocity(u) - self.v) / self.tau
    }

    /// The desired direction `u` whose step turns the velocity as close to the unit
    /// direction `want` as the overload limits allow.
    ///
    /// The planned acceleration is always the largest one along `u` (§5), so commanding `u =
    /// want` wastes most of it on the tangential axis (the speed cap then removes it) and
    /// turns only a fraction of the angle per step. Instead `u` is searched in the plane of
    /// `v` and `want` at angle `β` from `v`: the turn it produces rises with `β` to a maximum
    /// beyond 90° and falls again. If `β = 90°` already turns far enough, a bisection on
    /// `[0, 90°]` finds the exact `β`; otherwise a golden-section search finds the largest
    /// turn (and a bisection below it the exact one, if reachable).
    fn steer_onto(&self, want: DVec3) -> DVec3 {
        let e_v = self.e_v;
        let off = want - want.dot(e_v) * e_v;
        if off.length_squared() < 1e-24 {
            return if want.dot(e_v) >= 0.0 {
                e_v
            } else {
                e_v.any_orthonormal_vector()
            };
        }
        let perp = off.normalize();
        let alpha = want.dot(perp).atan2(want.dot(e_v));
        let u_of = |beta: f64| beta.cos() * e_v + beta.sin() * perp;
        let turn = |beta: f64| {
            let w = self.velocity(u_of(beta));
            w.dot(perp).atan2(w.dot(e_v))
        };
        let bisect = |mut lo: f64, mut hi: f64| {
            for _ in 0..BISECTIONS {
                let mid = 0.5 * (lo + hi);
                if turn(mid) < alpha {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            u_of(0.5 * (lo + hi))
        };
        if turn(FRAC_PI_2) >= alpha {
            return bisect(0.0, FRAC_PI_2);
        }
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = (FRAC_PI_2, PI);
        for _ in 0..BISECTIONS {
            let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if turn(a) < turn(b) {
                lo = a;
            } else {
                hi = b;
            }
        }
        let peak = 0.5 * (lo + hi);
        if turn(peak) <= alpha {
            u_of(peak)
        } else {
            bisect(FRAC_PI_2, peak)
        }
    }
}

/// Iterations of the bisection and golden-section searches (≈ 1e-6 rad).
const BISECTIONS: usize = 22;

/// The action `(φ/π, θ/(π/2))` of the desired direction `u` (§5).
fn action_of(u: DVec3) -> [f64; 2] {
    let phi = u.y.atan2(u.x);
    let theta = u.z.atan2(u.x.hypot(u.y));
    [phi / PI, theta / FRAC_PI_2]
}

impl Policy for Expert {
    /// From the observation alone: it must start with the `pos` and `vel` blocks (§13), as
    /// the `paper`, `kinematics` and `grid` presets do. Callers holding the game use
    /// [`Policy::act_in`], which reads the UCAV's own state directly.
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2] {
        if obs.len() < 6 {
            return [0.0, 0.0];
        }
        let o = |i: usize| f64::from(obs[i]);
        let pos = MapPoint::new(o(0) * 15.0 - 7.5, o(1) * 15.0 - 7.5, o(2) * 7.5 + 0.5);
        // `vel` is v / v_max.
        let vel = DVec3::new(o(3), o(4), o(5)) * self.params.v_max;
        self.steer(pos, vel, info)
    }

    fn act_in(&mut self, env: &Env) -> [f64; 2] {
        let s = env.state();
        self.steer(s.ucav_map, s.ucav.velocity, env.info())
    }
}
