//! Radar visibility for both sides (SPEC §7): the radar equation's range against a
//! target's cross-section, Earth occlusion of the line of sight, and the UCAV's
//! aspect-dependent RCS.

use glam::DVec3;

use crate::geometry::EARTH_RADIUS;

/// Whether the Earth leaves the segment between `a` and `b` (geocentric) clear: the
/// segment passes no closer than `R_e` to the origin.
#[inline]
pub fn line_of_sight_clear(a: DVec3, b: DVec3) -> bool {
    let d = b - a;
    let len2 = d.length_squared();
    let t = if len2 > 0.0 {
        (-a.dot(d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t).length_squared() >= EARTH_RADIUS * EARTH_RADIUS
}

/// Detection range of a radar with range `rho_max` (for RCS 1) against a target of radar
/// cross-section `rcs`: `ρ_max · σ^(1/4)` (the radar equation).
#[inline]
pub fn detection_range(rho_max: f64, rcs: f64) -> f64 {
    rho_max * rcs.sqrt().sqrt()
}

/// The UCAV's radar cross-section seen from the station (§7). `alpha_deg` is the angle
/// between the UCAV's velocity and the direction from the station to the UCAV, degrees:
/// `σ_u = 1` for `α ≤ 90°`, else `max(ξ_min, 1.804 − 0.01 α)` (head-on it is stealthy).
#[inline]
pub fn ucav_rcs(alpha_deg: f64, xi_min: f64) -> f64 {
    if alpha_deg <= 90.0 {
        1.0
    } else {
        (1.804 - 0.01 * alpha_deg).max(xi_min)
    }
}

/// [`ucav_rcs`] from `cos α` instead of `α`: the common case `α ≤ 90°` (`cos α ≥ 0`)
/// needs no inverse trigonometry.
#[inline]
pub fn ucav_rcs_from_cos(cos_alpha: f64, xi_min: f64) -> f64 {
    if cos_alpha >= 0.0 {
        1.0
    } else {
        ucav_rcs(cos_alpha.max(-1.0).acos().to_degrees(), xi_min)
    }
}

/// Whether a radar at `from` sees a target at `to` of cross-section `rcs`: within
/// `ρ_max · σ^(1/4)` and not hidden by the Earth.
#[inline]
pub fn sees(from: DVec3, to: DVec3, rho_max: f64, rcs: f64) -> bool {
    from.distance(to) <= detection_range(rho_max, rcs) && line_of_sight_clear(from, to)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::MapPoint;

    #[test]
    fn earth_occludes_low_points_far_apart() {
        // At 0.5 km the horizon is sqrt(2·6371·0.5) ≈ 80 km away: two such points 200 km
        // apart cannot see each other, 100 km apart they can.
        let a = MapPoint::new(-100.0, 0.0, 0.5).to_geocentric();
        let b = MapPoint::new(100.0, 0.0, 0.5).to_geocentric();
        assert!(!line_of_sight_clear(a, b));
        let c = MapPoint::new(-50.0, 0.0, 0.5).to_geocentric();
        let d = MapPoint::new(50.0, 0.0, 0.5).to_geocentric();
        assert!(line_of_sight_clear(c, d));
        // Inside the mission box the Earth never hides anything.
        let e = MapPoint::new(-7.5, -7.5, 0.5).to_geocentric();
        let f = MapPoint::new(7.5, 7.5, 0.5).to_geocentric();
        assert!(line_of_sight_clear(e, f));
    }

    #[test]
    fn range_follows_the_radar_equation() {
        assert_eq!(detection_range(3.0, 1.0), 3.0);
        assert!((detection_range(3.0, 0.0016) - 0.6).abs() < 1e-12);
        let a = MapPoint::new(0.0, 0.0, 4.0).to_geocentric();
        let b = MapPoint::new(2.9, 0.0, 4.0).to_geocentric();
        let c = MapPoint::new(3.1, 0.0, 4.0).to_geocentric();
        assert!(sees(a, b, 3.0, 1.0));
        assert!(!sees(a, c, 3.0, 1.0));
    }

    #[test]
    fn rcs_rule() {
        assert_eq!(ucav_rcs(0.0, 0.004), 1.0);
        assert_eq!(ucav_rcs(90.0, 0.004), 1.0);
        assert!((ucav_rcs(100.0, 0.004) - 0.804).abs() < 1e-12);
        assert!((ucav_rcs(150.0, 0.004) - 0.304).abs() < 1e-12);
        // Head-on: 1.804 − 1.8 = 0.004, and never below ξ_min.
        assert!((ucav_rcs(180.0, 0.004) - 0.004).abs() < 1e-12);
        assert_eq!(ucav_rcs(180.0, 0.01), 0.01);
        for alpha in [0.0f64, 45.0, 90.0, 91.0, 120.0, 179.0, 180.0] {
            let from_cos = ucav_rcs_from_cos(alpha.to_radians().cos(), 0.004);
            assert!(
                (from_cos - ucav_rcs(alpha, 0.004)).abs() < 1e-9,
                "α = {alpha}"
            );
        }
    }
}
