//! The PDPS track (SPEC §8, the paper's §3.2): the UCAV's noisy estimate of the station.
//!
//! A track is created when the station first becomes visible. Each cycle a hit (visible)
//! refreshes the quality factor `Q` from a random measurement angle and the hit count;
//! a miss lets `Q` grow towards 1 by the prediction scale `F`, and the fourth miss in a
//! row drops the track. While a track exists the estimate is the true station position
//! displaced by `Q · dist` in a uniformly random direction; without one it is the prior.

use glam::DVec3;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, TAU};

use crate::config::Table1;
use crate::geometry::{EARTH_RADIUS, MapPoint};

/// The estimate without a track: the centre of the station's spawn region.
pub const PRIOR: MapPoint = MapPoint::new(0.0, 0.0, 4.25);

/// [`PRIOR`] in geocentric coordinates (Eq. 1: on the z axis at `R_e + 4.25`).
pub const PRIOR_GEOCENTRIC: DVec3 = DVec3::new(0.0, 0.0, crate::geometry::EARTH_RADIUS + 4.25);

/// Misses in a row after which a track is dropped (dropped when `m > 3`).
pub const MAX_MISSES: u32 = 3;

/// Standard deviation of the measurement noise `η ~ Normal(0, 1/3)` (3σ = 1 before the
/// clip to `[−1, 1]`).
pub const ETA_STD: f64 = 1.0 / 3.0;

/// A live PDPS track.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Track {
    /// Quality factor `Q` (relative error of the estimate).
    pub q: f64,
    /// Hits `N` since the track was created (a miss does not reset it).
    pub hits: u32,
    /// Misses `m` in a row.
    pub misses: u32,
}

/// One cycle of the track update (§8, steps 1–4). Returns the new track state.
#[inline]
pub fn update_track<R: Rng + ?Sized>(
    track: Option<Track>,
    visible: bool,
    params: &Table1,
    rng: &mut R,
) -> Option<Track> {
    let mut t = match (track, visible) {
        (None, false) => return None,
        (None, true) => Track {
            q: params.zeta_max,
            hits: 0,
            misses: 0,
        },
        (Some(t), _) => t,
    };
    let p = 1.0 - params.prediction_scale * (1.0 - t.q);
    if visible {
        t.hits += 1;
        let eta = ETA_STD * rng.sample::<f64, _>(StandardNormal);
        let theta = FRAC_PI_2 * eta.clamp(-1.0, 1.0);
        let (sin_t, cos_t) = theta.sin_cos();
        let phi = (sin_t / (params.zeta_max / p + cos_t)).atan();
        let q = 0.5 * (1.0 + phi.cos());
        t.q = params.zeta_min + params.zeta_max * q * 0.99f64.powi(t.hits as i32);
        t.misses = 0;
        Some(t)
    } else {
        t.q = p;
        t.misses += 1;
        (t.misses <= MAX_MISSES).then_some(t)
    }
}

/// A uniformly random unit vector.
#[inline]
pub fn random_unit_vector<R: Rng + ?Sized>(rng: &mut R) -> DVec3 {
    let z: f64 = rng.random_range(-1.0..=1.0);
    let (s, c) = (TAU * rng.random::<f64>()).sin_cos();
    let r = (1.0 - z * z).max(0.0).sqrt();
    DVec3::new(r * c, r * s, z)
}

/// The estimate of the station while a track exists (§8, step 5):
/// `p_est = p_station + (Q · dist) · w`, `w` a fresh uniform unit vector, resampled until
/// the estimate's height is ≥ 0 (after 64 tries `w` is turned upwards, which always
/// qualifies; that happens with negligible probability).
#[inline]
pub fn estimate<R: Rng + ?Sized>(station: DVec3, q: f64, distance: f64, rng: &mut R) -> DVec3 {
    let radius = q * distance;
    for _ in 0..64 {
        let e = station + random_unit_vector(rng) * radius;
        if e.length() >= EARTH_RADIUS {
            return e;
        }
    }
    let mut w = random_unit_vector(rng);
    w.z = w.z.abs();
    station + w * radius
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_track_is_created_on_first_sight_and_q_stays_in_bounds() {
        let params = Table1::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        assert_eq!(update_track(None, false, &params, &mut rng), None);
        let mut track = None;
        for step in 0..2000 {
            // Visible most of the time, with runs of up to three misses.
            let visible = step % 7 < 4;
            track = update_track(track, visible, &params, &mut rng);
            let t = track.expect("never four misses in a row");
            assert!(t.q >= params.zeta_min && t.q <= 1.0, "Q = {}", t.q);
            if visible {
                assert!(t.q <= params.zeta_min + params.zeta_max);
                assert_eq!(t.misses, 0);
            }
        }
        assert_eq!(
            track.unwrap().hits,
            (0..2000).filter(|s| s % 7 < 4).count() as u32
        );
    }

    #[test]
    fn first_hit_quality_is_within_its_hand_computed_range() {
        // N = 1 after the first hit: Q = ζ_min + ζ_max · q · 0.99, q = (1 + cos φ)/2 with
        // P = 1 − 0.8 (1 − 0.2) = 0.36 and |θ| ≤ π/2, so φ ≤ atan(1/(0.2/0.36)) and
        // q ∈ [(1 + cos φ_max)/2, 1].
        let params = Table1::default();
        let phi_max = (1.0f64 / (0.2 / 0.36)).atan();
        let q_min = 0.05 + 0.2 * 0.99 * 0.5 * (1.0 + phi_max.cos());
        let q_max = 0.05 + 0.2 * 0.99;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..500 {
            let t = update_track(None, true, &params, &mut rng).unwrap();
            assert_eq!(t.hits, 1);
            assert!(t.q >= q_min - 1e-15 && t.q <= q_max + 1e-15, "Q = {}", t.q);
        }
    }

    #[test]
    fn misses_grow_q_by_the_prediction_scale_and_the_fourth_drops_the_track() {
        let params = Table1::default();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let t0 = Track {
            q: 0.25,
            hits: 5,
            misses: 0,
        };
        let mut track = Some(t0);
        let mut q = 0.25;
        for miss in 1..=3 {
            track = update_track(track, false, &params, &mut rng);
            q = 1.0 - 0.8 * (1.0 - q);
            let t = track.unwrap();
            assert!((t.q - q).abs() < 1e-15);
            assert_eq!(t.misses, miss);
            assert_eq!(t.hits, 5, "a miss does not reset N");
        }
        assert_eq!(update_track(track, false, &params, &mut rng), None);
    }

    #[test]
    fn the_geocentric_prior_is_the_prior() {
        assert_eq!(PRIOR.to_geocentric(), PRIOR_GEOCENTRIC);
    }

    #[test]
    fn estimates_lie_at_q_times_distance_and_above_ground() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let station = MapPoint::new(1.0, 1.0, 0.6).to_geocentric();
        for _ in 0..1000 {
            let e = estimate(station, 0.5, 4.0, &mut rng);
            assert!((e.distance(station) - 2.0).abs() < 1e-9);
            assert!(e.length() >= EARTH_RADIUS);
        }
        for _ in 0..1000 {
            assert!((random_unit_vector(&mut rng).length() - 1.0).abs() < 1e-12);
        }
    }
}
