//! The ramming test (SPEC §9): both bodies are cylinders; they touch when the distance
//! between their centres is at most the sum of their reaches along the line joining
//! them. The swept test uses the point of the step's segment closest to the station.

use glam::DVec3;

use crate::config::Cylinder;

/// How far a cylinder with unit axis `axis` reaches along the unit direction `d`:
/// `ρ(d) = min(r / |d − (d·e)e|, k / |d·e|)`, a zero denominator giving an infinite term.
#[inline]
pub fn reach(body: Cylinder, axis: DVec3, d: DVec3) -> f64 {
    let along = d.dot(axis);
    let across = (d - axis * along).length();
    (body.radius / across).min(body.half_height / along.abs())
}

/// The farthest a cylinder reaches in any direction: the distance from its centre to its
/// rim, `sqrt(r² + k²)`. Bodies farther apart than the sum of their bounds cannot touch.
#[inline]
pub fn reach_bound(body: Cylinder) -> f64 {
    body.radius.hypot(body.half_height)
}

/// Whether a UCAV centred at `ucav` (axis `ucav_axis`) touches the station centred at
/// `station` (axis `station_axis`): `D ≤ ρ_ucav(dir) + ρ_station(−dir)`.
#[inline]
pub fn bodies_touch(
    ucav: DVec3,
    ucav_axis: DVec3,
    ucav_body: Cylinder,
    station: DVec3,
    station_axis: DVec3,
    station_body: Cylinder,
) -> bool {
    let delta = station - ucav;
    let bound = reach_bound(ucav_body) + reach_bound(station_body);
    if delta.length_squared() > bound * bound {
        return false;
    }
    let distance = delta.length();
    if distance == 0.0 {
        return true;
    }
    let dir = delta / distance;
    distance <= reach(ucav_body, ucav_axis, dir) + reach(station_body, station_axis, -dir)
}

/// The point of the segment from `a` to `b` closest to `target`.
#[inline]
pub fn closest_point_on_segment(a: DVec3, b: DVec3, target: DVec3) -> DVec3 {
    let d = b - a;
    let len2 = d.length_squared();
    if len2 == 0.0 {
        return a;
    }
    a + d * ((target - a).dot(d) / len2).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Bodies;
    use crate::geometry::MapPoint;

    const BODY: Cylinder = Bodies::TABLE1.ucav;

    #[test]
    fn reach_of_a_cylinder() {
        // Along the axis: the half-height; across: the radius; at 45°: the smaller of
        // r·√2 and k·√2.
        assert_eq!(reach(BODY, DVec3::Z, DVec3::Z), 0.06);
        assert_eq!(reach(BODY, DVec3::Z, DVec3::X), 0.06);
        let d = DVec3::new(1.0, 0.0, 1.0).normalize();
        assert!((reach(BODY, DVec3::Z, d) - 0.06 * 2f64.sqrt()).abs() < 1e-15);
        let flat = Cylinder {
            radius: 0.1,
            half_height: 0.02,
        };
        assert!((reach(flat, DVec3::Z, d) - 0.02 * 2f64.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn the_reach_never_exceeds_its_bound() {
        let body = Cylinder {
            radius: 0.1,
            half_height: 0.04,
        };
        for i in 0..200 {
            let t = f64::from(i) * 0.05;
            let d = DVec3::new(t.cos() * t.sin(), (2.0 * t).sin(), t.cos()).normalize();
            assert!(reach(body, DVec3::Z, d) <= reach_bound(body) + 1e-15);
        }
    }

    #[test]
    fn side_by_side_bodies_touch_within_two_radii() {
        let s = MapPoint::new(0.0, 0.0, 4.0).to_geocentric();
        let up = s.normalize();
        let touch = |gap: f64| {
            let u = MapPoint::new(-gap, 0.0, 4.0).to_geocentric();
            bodies_touch(u, DVec3::Y, BODY, s, up, BODY)
        };
        assert!(touch(0.119));
        assert!(!touch(0.121));
    }

    #[test]
    fn segment_closest_point() {
        let a = DVec3::new(0.0, 0.0, 0.0);
        let b = DVec3::new(2.0, 0.0, 0.0);
        assert_eq!(
            closest_point_on_segment(a, b, DVec3::new(1.0, 1.0, 0.0)),
            DVec3::X
        );
        assert_eq!(
            closest_point_on_segment(a, b, DVec3::new(-1.0, 1.0, 0.0)),
            a
        );
        assert_eq!(closest_point_on_segment(a, b, DVec3::new(5.0, 1.0, 0.0)), b);
        assert_eq!(closest_point_on_segment(a, a, DVec3::ONE), a);
    }
}
