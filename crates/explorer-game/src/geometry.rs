//! World geometry (SPEC §1): the geocentric frame, map coordinates (Eq. 1), the mission
//! box, direction angles and the angle between two vectors.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Earth radius `R_e`, km.
pub const EARTH_RADIUS: f64 = 6371.0;
/// Half-width of the mission box in x and y, km (`x, y ∈ [−7.5, 7.5]`).
pub const BOX_HALF_WIDTH: f64 = 7.5;
/// Lowest allowed height, km.
pub const H_MIN: f64 = 0.5;
/// Highest allowed height, km.
pub const H_MAX: f64 = 8.0;
/// Half-width of the spawn region in x and y, km (§4).
pub const SPAWN_HALF_WIDTH: f64 = 7.2;
/// Lowest spawn height, km (§4: the middle half of the height band).
pub const SPAWN_H_MIN: f64 = 2.375;
/// Highest spawn height, km.
pub const SPAWN_H_MAX: f64 = 6.125;
/// Normalisation scale of x and y in `⊙` (Eq. 4), km.
pub const X_SCALE: f64 = 15.0;
/// Normalisation scale of h in `⊙` (Eq. 4), km.
pub const H_SCALE: f64 = 7.5;

/// A point in map coordinates `p̂ = (x, y, h)`, km.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MapPoint {
    /// East-west coordinate, km.
    pub x: f64,
    /// North-south coordinate, km.
    pub y: f64,
    /// Height above the Earth's surface, km.
    pub h: f64,
}

impl MapPoint {
    /// A map point.
    pub const fn new(x: f64, y: f64, h: f64) -> Self {
        Self { x, y, h }
    }

    /// The geocentric point of these map coordinates, Eq. 1:
    /// `z = sqrt((R_e + h)² − x² − y²)`.
    #[inline]
    pub fn to_geocentric(self) -> DVec3 {
        let r = EARTH_RADIUS + self.h;
        DVec3::new(
            self.x,
            self.y,
            (r * r - self.x * self.x - self.y * self.y).sqrt(),
        )
    }

    /// The map coordinates of a geocentric point, Eq. 1: `h = |p| − R_e`.
    #[inline]
    pub fn from_geocentric(p: DVec3) -> Self {
        Self {
            x: p.x,
            y: p.y,
            h: p.length() - EARTH_RADIUS,
        }
    }

    /// Whether the point lies inside the mission box (walls included).
    pub fn in_box(self) -> bool {
        self.x.abs() <= BOX_HALF_WIDTH
            && self.y.abs() <= BOX_HALF_WIDTH
            && (H_MIN..=H_MAX).contains(&self.h)
    }

    /// Whether all coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.h.is_finite()
    }

    /// The normalised displacement `⊙(other − self)` of Eq. 4:
    /// `((x₂ − x₁)/15, (y₂ − y₁)/15, (h₂ − h₁)/7.5)`.
    #[inline]
    pub fn normalised_offset_to(self, other: MapPoint) -> [f64; 3] {
        [
            (other.x - self.x) / X_SCALE,
            (other.y - self.y) / X_SCALE,
            (other.h - self.h) / H_SCALE,
        ]
    }

    /// The normalised position `⊙p̂ = ((x + 7.5)/15, (y + 7.5)/15, (h − 0.5)/7.5)` ∈ [0, 1]³
    /// (§3.2.3).
    #[inline]
    pub fn normalised(self) -> [f64; 3] {
        [
            (self.x + BOX_HALF_WIDTH) / X_SCALE,
            (self.y + BOX_HALF_WIDTH) / X_SCALE,
            (self.h - H_MIN) / H_SCALE,
        ]
    }
}

/// The unit direction of rotation `φ` and pitch `θ`:
/// `d(φ, θ) = (cos θ cos φ, cos θ sin φ, sin θ)`.
#[inline]
pub fn direction(phi: f64, theta: f64) -> DVec3 {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    DVec3::new(ct * cp, ct * sp, st)
}

/// The angle between two vectors in `[0, π]`. Zero vectors give 0.
///
/// Computed with `acos` of the normalised dot product where that is well conditioned
/// (`|cos| < 1/√2`) and with `asin` of the normalised cross product near 0 and π, which
/// keeps full precision everywhere and is cheaper than `atan2` (the simulator computes
/// two angles per step; see docs/PERFORMANCE.md).
#[inline]
pub fn angle_between(a: DVec3, b: DVec3) -> f64 {
    let norm = (a.length_squared() * b.length_squared()).sqrt();
    if norm == 0.0 {
        return 0.0;
    }
    let cos = a.dot(b) / norm;
    if cos.abs() < std::f64::consts::FRAC_1_SQRT_2 {
        cos.acos()
    } else {
        let sin = (a.cross(b).length() / norm).min(1.0).asin();
        if cos > 0.0 {
            sin
        } else {
            std::f64::consts::PI - sin
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq1_round_trips() {
        let m = MapPoint::new(3.2, -7.1, 4.4);
        let back = MapPoint::from_geocentric(m.to_geocentric());
        assert!((back.x - m.x).abs() < 1e-12);
        assert!((back.y - m.y).abs() < 1e-12);
        assert!((back.h - m.h).abs() < 1e-9);
        assert!((MapPoint::new(0.0, 0.0, 1.0).to_geocentric().z - 6372.0).abs() < 1e-12);
    }

    #[test]
    fn directions_and_angles() {
        assert!((direction(0.0, 0.0) - DVec3::X).length() < 1e-15);
        assert!((direction(std::f64::consts::FRAC_PI_2, 0.0) - DVec3::Y).length() < 1e-15);
        assert!((direction(1.0, std::f64::consts::FRAC_PI_2) - DVec3::Z).length() < 1e-15);
        assert!((angle_between(DVec3::X, DVec3::Y) - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((angle_between(DVec3::X, -DVec3::X) - std::f64::consts::PI).abs() < 1e-15);
        assert_eq!(angle_between(DVec3::X, DVec3::X), 0.0);
        assert_eq!(angle_between(DVec3::ZERO, DVec3::X), 0.0);
        // Agrees with atan2(|a × b|, a · b) to a few ulps over the whole range, and
        // resolves tiny angles.
        for i in 0..=1000 {
            let t = std::f64::consts::PI * f64::from(i) / 1000.0;
            let a = DVec3::new(2.0, 0.0, 0.0);
            let b = DVec3::new(t.cos(), t.sin(), 0.0) * 3.0;
            let reference = a.cross(b).length().atan2(a.dot(b));
            assert!((angle_between(a, b) - reference).abs() < 1e-14, "t = {t}");
        }
        let tiny = angle_between(DVec3::X, DVec3::new(1.0, 1e-12, 0.0));
        assert!((tiny - 1e-12).abs() < 1e-24);
    }

    #[test]
    fn normalisation_maps_the_box_to_the_unit_cube() {
        assert_eq!(MapPoint::new(-7.5, -7.5, 0.5).normalised(), [0.0, 0.0, 0.0]);
        assert_eq!(MapPoint::new(7.5, 7.5, 8.0).normalised(), [1.0, 1.0, 1.0]);
        assert!(MapPoint::new(7.5, 0.0, 8.0).in_box());
        assert!(!MapPoint::new(7.6, 0.0, 4.0).in_box());
        assert!(!MapPoint::new(0.0, 0.0, 0.4).in_box());
    }
}
