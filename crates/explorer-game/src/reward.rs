//! Rewards (SPEC §10, the paper's §3.1.3 and §3.3): the escape penalty (Eq. 3), the three
//! tracking rewards R (Eq. 4), R′ (Eq. 9) and R″ (Eq. 10), and the win bonus.
//! All are computed from true states after the move.

use crate::config::RewardKind;
use crate::geometry::{BOX_HALF_WIDTH, H_MAX, H_MIN, MapPoint};
use std::f64::consts::PI;

/// The bonus for ramming the station.
pub const WIN_BONUS: f64 = 100.0;

#[inline]
fn c(v: f64) -> f64 {
    v.clamp(0.0, 1.0)
}

/// The escape penalty, Eq. 3 with its typos fixed so that both walls of each axis are
/// symmetric: each term ramps from 0 at distance `l = v_max·τ` from its wall to 1 on the
/// wall, and the penalty is minus their sum (so it lies in `[−3, 0]` inside the box).
#[inline]
pub fn escape_penalty(ucav: MapPoint, l: f64) -> f64 {
    let w = BOX_HALF_WIDTH;
    -(c((ucav.x - w) / l + 1.0)
        + c((ucav.y - w) / l + 1.0)
        + c((ucav.h - H_MAX) / l + 1.0)
        + c(1.0 - (ucav.x + w) / l)
        + c(1.0 - (ucav.y + w) / l)
        + c(1.0 - (ucav.h - H_MIN) / l))
}

/// The tracking reward of the chosen function.
///
/// - `distance` (R, Eq. 4): `in_range ? 1 − |⊙Δ| : −|⊙Δ|`, `⊙Δ` the normalised
///   displacement from UCAV to station;
/// - `facing` (R′, Eq. 9): `in_range ? 1 − f/π : −f/π`, `f ∈ [0, π]` the angle between
///   velocity and line of sight;
/// - `pure` (R″, Eq. 10): `in_range ? 1 : 0`.
#[inline]
pub fn tracking_reward(
    kind: RewardKind,
    in_range: bool,
    ucav: MapPoint,
    station: MapPoint,
    facing_angle: f64,
) -> f64 {
    let bonus = if in_range { 1.0 } else { 0.0 };
    match kind {
        RewardKind::Distance => {
            let [dx, dy, dh] = ucav.normalised_offset_to(station);
            bonus - (dx * dx + dy * dy + dh * dh).sqrt()
        }
        RewardKind::Facing => bonus - facing_angle / PI,
        RewardKind::Pure => bonus,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: f64 = 0.3;

    #[test]
    fn escape_is_zero_in_the_middle_and_ramps_at_each_wall() {
        assert_eq!(escape_penalty(MapPoint::new(0.0, 0.0, 4.0), L), 0.0);
        let walls = [
            (
                MapPoint::new(7.5, 0.0, 4.0),
                MapPoint::new(7.5 - L, 0.0, 4.0),
                MapPoint::new(7.5 - L / 2.0, 0.0, 4.0),
            ),
            (
                MapPoint::new(-7.5, 0.0, 4.0),
                MapPoint::new(-7.5 + L, 0.0, 4.0),
                MapPoint::new(-7.5 + L / 2.0, 0.0, 4.0),
            ),
            (
                MapPoint::new(0.0, 7.5, 4.0),
                MapPoint::new(0.0, 7.5 - L, 4.0),
                MapPoint::new(0.0, 7.5 - L / 2.0, 4.0),
            ),
            (
                MapPoint::new(0.0, -7.5, 4.0),
                MapPoint::new(0.0, -7.5 + L, 4.0),
                MapPoint::new(0.0, -7.5 + L / 2.0, 4.0),
            ),
            (
                MapPoint::new(0.0, 0.0, 8.0),
                MapPoint::new(0.0, 0.0, 8.0 - L),
                MapPoint::new(0.0, 0.0, 8.0 - L / 2.0),
            ),
            (
                MapPoint::new(0.0, 0.0, 0.5),
                MapPoint::new(0.0, 0.0, 0.5 + L),
                MapPoint::new(0.0, 0.0, 0.5 + L / 2.0),
            ),
        ];
        for (on, at_l, half) in walls {
            assert!(
                (escape_penalty(on, L) + 1.0).abs() < 1e-12,
                "on the wall: −1 ({on:?})"
            );
            assert!(
                escape_penalty(at_l, L).abs() < 1e-12,
                "at l from the wall: 0 ({at_l:?})"
            );
            assert!(
                (escape_penalty(half, L) + 0.5).abs() < 1e-12,
                "halfway: −0.5 ({half:?})"
            );
        }
        // A corner touches three walls.
        assert!((escape_penalty(MapPoint::new(7.5, -7.5, 8.0), L) + 3.0).abs() < 1e-12);
    }

    #[test]
    fn distance_reward_in_and_out_of_range() {
        let u = MapPoint::new(0.0, 0.0, 4.0);
        // 1.5 km east and 0.75 km up: |⊙Δ| = sqrt(0.1² + 0.1²).
        let near = MapPoint::new(1.5, 0.0, 4.75);
        let n = (0.02f64).sqrt();
        assert!(
            (tracking_reward(RewardKind::Distance, true, u, near, 0.0) - (1.0 - n)).abs() < 1e-12
        );
        // 6 km north, 3 km down: |⊙Δ| = sqrt(0.4² + 0.4²).
        let far = MapPoint::new(0.0, 6.0, 1.0);
        let n = (0.32f64).sqrt();
        assert!((tracking_reward(RewardKind::Distance, false, u, far, 0.0) + n).abs() < 1e-12);
    }

    #[test]
    fn facing_and_pure_rewards_in_and_out_of_range() {
        let u = MapPoint::new(0.0, 0.0, 4.0);
        let s = MapPoint::new(1.0, 0.0, 4.0);
        assert_eq!(tracking_reward(RewardKind::Facing, true, u, s, 0.0), 1.0);
        assert!((tracking_reward(RewardKind::Facing, true, u, s, PI / 4.0) - 0.75).abs() < 1e-15);
        assert!((tracking_reward(RewardKind::Facing, false, u, s, PI / 2.0) + 0.5).abs() < 1e-15);
        assert_eq!(tracking_reward(RewardKind::Facing, false, u, s, PI), -1.0);
        assert_eq!(tracking_reward(RewardKind::Pure, true, u, s, 2.0), 1.0);
        assert_eq!(tracking_reward(RewardKind::Pure, false, u, s, 2.0), 0.0);
    }
}
