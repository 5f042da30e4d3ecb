//! The UCAV's motion model (SPEC §5–6, the paper's §3.1.2 and Eq. 2): action → desired
//! direction → largest acceleration inside the overload limits → uniform-acceleration
//! step with the speed cap → wall clipping.
//!
//! Everything here is a pure function of its arguments; none allocates or fails.

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::config::Table1;
use crate::geometry::{BOX_HALF_WIDTH, EARTH_RADIUS, H_MAX, H_MIN, MapPoint, direction};

/// The desired direction of an action, `u = d(π·a0, (π/2)·a1)` (rotation, pitch). The
/// action must be finite; values outside `[−1, 1]` are clipped.
#[inline]
pub fn desired_direction(action: [f64; 2]) -> DVec3 {
    direction(
        PI * action[0].clamp(-1.0, 1.0),
        FRAC_PI_2 * action[1].clamp(-1.0, 1.0),
    )
}

/// The game's action (§5) for an action given relative to the flight direction `e_v`:
/// `a = (a0, a1)` asks for the heading `ψ + π·a0` and the elevation `γ + (π/2)·a1` (clipped
/// to ±π/2), `ψ` and `γ` the heading and flight-path angle of `e_v` (ours: the learners'
/// optional action frame; `a = (0, 0)` flies straight on).
pub fn relative_action(action: [f64; 2], e_v: DVec3) -> [f64; 2] {
    let psi = e_v.y.atan2(e_v.x);
    let gamma = e_v.z.clamp(-1.0, 1.0).asin();
    let mut heading = psi + PI * action[0].clamp(-1.0, 1.0);
    if heading > PI {
        heading -= 2.0 * PI;
    } else if heading < -PI {
        heading += 2.0 * PI;
    }
    let elevation = (gamma + FRAC_PI_2 * action[1].clamp(-1.0, 1.0)).clamp(-FRAC_PI_2, FRAC_PI_2);
    [heading / PI, elevation / FRAC_PI_2]
}

/// The trajectory frame of a flight direction (§5): tangential `e_t`, lateral `e_l` and
/// normal `e_n`, with the flight-path angle's sine and cosine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrajectoryFrame {
    /// Tangential unit vector `e_t = e_v`.
    pub tangential: DVec3,
    /// Lateral unit vector `e_l = (sin ψ, −cos ψ, 0)`.
    pub lateral: DVec3,
    /// Normal unit vector `e_n = (−cos ψ sin γ, −sin ψ sin γ, cos γ)`.
    pub normal: DVec3,
    /// `sin γ`, γ the flight-path angle.
    pub sin_gamma: f64,
    /// `cos γ ≥ 0`.
    pub cos_gamma: f64,
}

impl TrajectoryFrame {
    /// The frame of the unit flight direction `e_v`, with heading `ψ = atan2(e_v.y, e_v.x)`
    /// and flight-path angle `γ = asin(e_v.z)`. A vertical direction has `ψ = 0`.
    #[inline]
    pub fn of(e_v: DVec3) -> Self {
        let cos_gamma = (e_v.x * e_v.x + e_v.y * e_v.y).sqrt();
        let sin_gamma = e_v.z;
        let (cos_psi, sin_psi) = if cos_gamma > 0.0 {
            (e_v.x / cos_gamma, e_v.y / cos_gamma)
        } else {
            (1.0, 0.0)
        };
        Self {
            tangential: e_v,
            lateral: DVec3::new(sin_psi, -cos_psi, 0.0),
            normal: DVec3::new(-cos_psi * sin_gamma, -sin_psi * sin_gamma, cos_gamma),
            sin_gamma,
            cos_gamma,
        }
    }

    /// The acceleration limits `(A_t, A_l, A_n)` of this frame, km/s²:
    /// `A_t = g (n_q − sin γ)`, `A_l = g sqrt(n_f² − 1)`, `A_n = g (n_f − cos γ)`.
    #[inline]
    pub fn limits(&self, params: &Table1, lateral_limit: f64) -> [f64; 3] {
        [
            params.g * (params.n_q - self.sin_gamma),
            lateral_limit,
            params.g * (params.n_f - self.cos_gamma),
        ]
    }

    /// The components of `a` along `(e_t, e_l, e_n)`.
    #[inline]
    pub fn components(&self, a: DVec3) -> [f64; 3] {
        [
            a.dot(self.tangential),
            a.dot(self.lateral),
            a.dot(self.normal),
        ]
    }
}

/// The planned acceleration `a*` (§5): the largest acceleration along the unit direction
/// `u` inside the box `|a · e_i| ≤ A_i`, i.e. `a* = s·u` with
/// `s = min over i with u·e_i ≠ 0 of A_i / |u·e_i|`.
#[inline]
pub fn planned_acceleration(u: DVec3, frame: &TrajectoryFrame, limits: [f64; 3]) -> DVec3 {
    let c = frame.components(u);
    let mut s = f64::INFINITY;
    for i in 0..3 {
        let along = c[i].abs();
        if along > 0.0 {
            s = s.min(limits[i] / along);
        }
    }
    u * s
}

/// The result of one uniform-acceleration step before the walls.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinematics {
    /// Geocentric position, km.
    pub position: DVec3,
    /// Velocity, km/s.
    pub velocity: DVec3,
    /// Executed acceleration `â`, km/s².
    pub acceleration: DVec3,
}

/// One step of Eq. 2 with the speed cap (§6): `v* = v + τ a*`; if `|v*| > v_max` it is
/// rescaled to `v_max` and `â = (v* − v)/τ`, else `â = a*`; then
/// `p' = p + τ v + ½ τ² â`, `v' = v + τ â`.
#[inline]
pub fn integrate(p: DVec3, v: DVec3, planned: DVec3, tau: f64, v_max: f64) -> Kinematics {
    let mut v_star = v + planned * tau;
    let mut acceleration = planned;
    let speed2 = v_star.length_squared();
    if speed2 > v_max * v_max {
        v_star *= v_max / speed2.sqrt();
        acceleration = (v_star - v) / tau;
    }
    Kinematics {
        position: p + v * tau + acceleration * (0.5 * tau * tau),
        velocity: v + acceleration * tau,
        acceleration,
    }
}

/// Which walls a step was clipped at.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WallContact {
    /// Clipped at `x = ±7.5` (−1, 0 or +1).
    pub x: i8,
    /// Clipped at `y = ±7.5` (−1, 0 or +1).
    pub y: i8,
    /// Clipped at the floor (−1) or the ceiling (+1).
    pub h: i8,
}

impl WallContact {
    /// Whether any wall was touched.
    pub fn any(self) -> bool {
        self.x != 0 || self.y != 0 || self.h != 0
    }
}

/// The walls (§6): clip `x, y` to `[−7.5, 7.5]` and `h` to `[0.5, 8]`, recompute `z` from
/// Eq. 1, and for each clipped wall remove the velocity component that points out of the
/// box (the x or y component; the radial component at the floor and ceiling). Returns the
/// walls touched and the (clipped) position's map coordinates.
#[inline]
pub fn apply_walls(position: &mut DVec3, velocity: &mut DVec3) -> (WallContact, MapPoint) {
    let mut contact = WallContact::default();
    let radius = position.length();
    let h = radius - EARTH_RADIUS;
    let (mut x, mut y, mut hc) = (position.x, position.y, h);
    if x > BOX_HALF_WIDTH {
        x = BOX_HALF_WIDTH;
        contact.x = 1;
    } else if x < -BOX_HALF_WIDTH {
        x = -BOX_HALF_WIDTH;
        contact.x = -1;
    }
    if y > BOX_HALF_WIDTH {
        y = BOX_HALF_WIDTH;
        contact.y = 1;
    } else if y < -BOX_HALF_WIDTH {
        y = -BOX_HALF_WIDTH;
        contact.y = -1;
    }
    if hc > H_MAX {
        hc = H_MAX;
        contact.h = 1;
    } else if hc < H_MIN {
        hc = H_MIN;
        contact.h = -1;
    }
    let map = MapPoint::new(x, y, hc);
    if !contact.any() {
        return (contact, map);
    }
    *position = map.to_geocentric();
    if (contact.x > 0 && velocity.x > 0.0) || (contact.x < 0 && velocity.x < 0.0) {
        velocity.x = 0.0;
    }
    if (contact.y > 0 && velocity.y > 0.0) || (contact.y < 0 && velocity.y < 0.0) {
        velocity.y = 0.0;
    }
    if contact.h != 0 {
        let up = *position / position.length();
        let radial = velocity.dot(up);
        if (contact.h > 0 && radial > 0.0) || (contact.h < 0 && radial < 0.0) {
            *velocity -= up * radial;
        }
    }
    (contact, map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_actions_turn_from_the_flight_direction_and_wrap() {
        let east = DVec3::X;
        assert_eq!(relative_action([0.0, 0.0], east), [0.0, 0.0]);
        assert_eq!(relative_action([0.5, 0.0], east), [0.5, 0.0]);
        assert_eq!(relative_action([0.0, 1.0], east), [0.0, 1.0]);
        // Heading 0.9π turned by 0.2π wraps to −0.9π; pitch saturates at the vertical.
        let d = direction(0.9 * PI, 0.25 * PI);
        let a = relative_action([0.2, 0.8], d);
        assert!((a[0] + 0.9).abs() < 1e-12 && a[1] == 1.0, "{a:?}");
        // The desired direction of the result is the flight direction turned as asked.
        let u = desired_direction(relative_action([-0.25, -0.5], east));
        let want = direction(-0.25 * PI, -0.25 * PI);
        assert!((u - want).length() < 1e-12, "{u:?} vs {want:?}");
    }
    use crate::config::GameConfig;

    const G: f64 = 0.0098;

    fn limits_of(frame: &TrajectoryFrame) -> [f64; 3] {
        let s = GameConfig::default().resolve().unwrap();
        frame.limits(&s.config.params, s.lateral_limit)
    }

    #[test]
    fn level_flight_frame_is_orthonormal_and_has_the_papers_limits() {
        let f = TrajectoryFrame::of(DVec3::X);
        assert_eq!(f.lateral, DVec3::new(0.0, -1.0, 0.0));
        assert_eq!(f.normal, DVec3::Z);
        let [at, al, an] = limits_of(&f);
        assert!((at - 8.0 * G).abs() < 1e-15);
        assert!((al - G * 63f64.sqrt()).abs() < 1e-15);
        assert!((an - 7.0 * G).abs() < 1e-15);
    }

    #[test]
    fn climbing_frame_reduces_the_tangential_limit() {
        // 30° climb heading north: sin γ = 0.5, so A_t = g (8 − 0.5), A_n = g (8 − cos 30°).
        let e = direction(FRAC_PI_2, std::f64::consts::FRAC_PI_6);
        let f = TrajectoryFrame::of(e);
        let [at, _, an] = limits_of(&f);
        assert!((at - 7.5 * G).abs() < 1e-14);
        assert!((an - G * (8.0 - 3f64.sqrt() / 2.0)).abs() < 1e-14);
        assert!(f.tangential.dot(f.normal).abs() < 1e-15);
        assert!(f.tangential.dot(f.lateral).abs() < 1e-15);
        assert!((f.normal.length() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn turn_at_the_lateral_limit() {
        // Flying +x; the action a0 = −0.5 asks for rotation −90°, i.e. the lateral
        // direction (0, −1, 0): a* = g·sqrt(63) along it.
        let f = TrajectoryFrame::of(DVec3::X);
        let u = desired_direction([-0.5, 0.0]);
        let a = planned_acceleration(u, &f, limits_of(&f));
        assert!((a - DVec3::new(0.0, -G * 63f64.sqrt(), 0.0)).length() < 1e-15);
    }

    #[test]
    fn climb_at_the_normal_limit() {
        // Straight up from level flight: a* = g (n_f − 1) = 7 g upward.
        let f = TrajectoryFrame::of(DVec3::X);
        let u = desired_direction([0.3, 1.0]);
        let a = planned_acceleration(u, &f, limits_of(&f));
        assert!((a - DVec3::new(0.0, 0.0, 7.0 * G)).length() < 1e-15);
    }

    #[test]
    fn oblique_direction_is_limited_by_the_tightest_axis() {
        // u at 45° between forward and up: components 1/√2 each; tangential allows
        // 8g·√2, normal 7g·√2, so s = 7g·√2 and the normal component sits at its limit.
        let f = TrajectoryFrame::of(DVec3::X);
        let u = desired_direction([0.0, 0.5]);
        let a = planned_acceleration(u, &f, limits_of(&f));
        assert!((a.length() - 7.0 * G * 2f64.sqrt()).abs() < 1e-14);
        assert!((a.z - 7.0 * G).abs() < 1e-14);
    }

    #[test]
    fn speed_cap_rescales_and_reduces_the_executed_acceleration() {
        // At v_max along +x, a forward push of 8 g would exceed v_max: v* is rescaled to
        // v_max, so â = 0 and the UCAV moves exactly τ·v_max.
        let p = MapPoint::new(0.0, 0.0, 4.0).to_geocentric();
        let v = DVec3::new(0.3, 0.0, 0.0);
        let k = integrate(p, v, DVec3::new(8.0 * G, 0.0, 0.0), 1.0, 0.3);
        assert_eq!(k.acceleration, DVec3::ZERO);
        assert!((k.velocity - v).length() < 1e-15);
        assert!((k.position - (p + v)).length() < 1e-12);

        // A sideways push at full speed: the speed stays v_max and |â| < |a*|.
        let a_star = DVec3::new(0.0, G * 63f64.sqrt(), 0.0);
        let k = integrate(p, v, a_star, 1.0, 0.3);
        assert!((k.velocity.length() - 0.3).abs() < 1e-15);
        assert!(k.acceleration.length() < a_star.length());
        // p' = p + τ v + ½ τ² â.
        assert!((k.position - (p + v + 0.5 * k.acceleration)).length() < 1e-12);
    }

    #[test]
    fn below_the_cap_the_planned_acceleration_is_executed() {
        let p = MapPoint::new(1.0, 2.0, 3.0).to_geocentric();
        let v = DVec3::new(0.1, 0.0, 0.0);
        let a = DVec3::new(0.0, 0.02, 0.0);
        let k = integrate(p, v, a, 0.5, 0.3);
        assert_eq!(k.acceleration, a);
        assert!((k.velocity - DVec3::new(0.1, 0.01, 0.0)).length() < 1e-15);
        assert!((k.position - (p + DVec3::new(0.05, 0.0025, 0.0))).length() < 1e-12);
    }

    fn hit_wall(map: MapPoint, v: DVec3) -> (MapPoint, DVec3, WallContact) {
        let mut p = map.to_geocentric();
        let mut vel = v;
        let (contact, m) = apply_walls(&mut p, &mut vel);
        let exact = MapPoint::from_geocentric(p);
        assert!((exact.h - m.h).abs() < 1e-9 && exact.x == m.x && exact.y == m.y);
        (m, vel, contact)
    }

    #[test]
    fn each_side_wall_clips_and_removes_the_outward_component() {
        let cases = [
            (
                MapPoint::new(7.7, 1.0, 4.0),
                DVec3::new(0.2, 0.1, 0.0),
                7.5,
                'x',
            ),
            (
                MapPoint::new(-7.7, 1.0, 4.0),
                DVec3::new(-0.2, 0.1, 0.0),
                -7.5,
                'x',
            ),
            (
                MapPoint::new(1.0, 7.9, 4.0),
                DVec3::new(0.1, 0.2, 0.0),
                7.5,
                'y',
            ),
            (
                MapPoint::new(1.0, -7.9, 4.0),
                DVec3::new(0.1, -0.2, 0.0),
                -7.5,
                'y',
            ),
        ];
        for (map, v, wall, axis) in cases {
            let (m, vel, contact) = hit_wall(map, v);
            assert!(contact.any());
            if axis == 'x' {
                assert!((m.x - wall).abs() < 1e-12);
                assert_eq!(vel.x, 0.0);
                assert_eq!(vel.y, v.y, "the tangential component is kept");
            } else {
                assert!((m.y - wall).abs() < 1e-12);
                assert_eq!(vel.y, 0.0);
                assert_eq!(vel.x, v.x);
            }
            assert!(
                (m.h - 4.0).abs() < 1e-9,
                "height is kept when only a side is clipped"
            );
        }
    }

    #[test]
    fn a_velocity_pointing_back_inside_is_kept() {
        let (m, vel, contact) = hit_wall(MapPoint::new(7.6, 0.0, 4.0), DVec3::new(-0.1, 0.0, 0.0));
        assert_eq!(contact.x, 1);
        assert!((m.x - 7.5).abs() < 1e-12);
        assert_eq!(vel.x, -0.1);
    }

    #[test]
    fn floor_and_ceiling_remove_the_radial_component() {
        for (h, vz, wall) in [(0.3, -0.2, H_MIN), (8.4, 0.2, H_MAX)] {
            let map = MapPoint::new(2.0, -3.0, h);
            let v = DVec3::new(0.1, 0.05, vz);
            let (m, vel, contact) = hit_wall(map, v);
            assert_ne!(contact.h, 0);
            assert!((m.h - wall).abs() < 1e-9);
            let up = m.to_geocentric().normalize();
            assert!(vel.dot(up).abs() < 1e-15, "no radial velocity left");
            assert!((m.x - 2.0).abs() < 1e-12 && (m.y + 3.0).abs() < 1e-12);
        }
    }

    #[test]
    fn inside_the_box_nothing_changes() {
        let p0 = MapPoint::new(1.0, 2.0, 3.0).to_geocentric();
        let (mut p, mut v) = (p0, DVec3::new(0.1, 0.2, 0.0));
        assert!(!apply_walls(&mut p, &mut v).0.any());
        assert_eq!(p, p0);
    }
}
