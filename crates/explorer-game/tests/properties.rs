//! Property tests over random states and actions (SPEC §5–6, §10).

use explorer_game::geometry::direction;
use explorer_game::motion::{TrajectoryFrame, desired_direction, integrate, planned_acceleration};
use explorer_game::{Env, GameConfig, InitialState, Level, MapPoint, ResetOptions, RewardKind};
use proptest::prelude::*;

const V_MAX: f64 = 0.3;

fn map_point() -> impl Strategy<Value = MapPoint> {
    (-7.5..=7.5f64, -7.5..=7.5f64, 0.5..=8.0f64).prop_map(|(x, y, h)| MapPoint::new(x, y, h))
}

fn level() -> impl Strategy<Value = Level> {
    prop_oneof![
        Just(Level::L0),
        Just(Level::L1),
        Just(Level::L2),
        Just(Level::L3)
    ]
}

fn reward() -> impl Strategy<Value = RewardKind> {
    prop_oneof![
        Just(RewardKind::Distance),
        Just(RewardKind::Facing),
        Just(RewardKind::Pure)
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Each trajectory-frame component of a* is within its limit and at least one is at
    /// its limit; the executed acceleration is never larger than the planned one and the
    /// speed never exceeds v_max.
    #[test]
    fn planned_acceleration_respects_the_overload_box(
        phi in -4.0..4.0f64, theta in -1.6..1.6f64,
        a0 in -1.5..1.5f64, a1 in -1.5..1.5f64,
        speed in 0.0..=V_MAX, tau in prop_oneof![Just(1.0), Just(0.5), Just(0.2), Just(0.1)],
    ) {
        let settings = GameConfig::default().resolve().unwrap();
        let params = settings.config.params;
        let e_v = direction(phi, theta);
        let frame = TrajectoryFrame::of(e_v);
        let limits = frame.limits(&params, settings.lateral_limit);
        let u = desired_direction([a0, a1]);
        let a = planned_acceleration(u, &frame, limits);
        let c = frame.components(a);
        let mut at_limit = false;
        for i in 0..3 {
            prop_assert!(c[i].abs() <= limits[i] * (1.0 + 1e-12), "component {i}: {} > {}", c[i], limits[i]);
            at_limit |= (c[i].abs() - limits[i]).abs() <= 1e-12 * limits[i];
        }
        prop_assert!(at_limit, "no component at its limit: {c:?} vs {limits:?}");
        prop_assert!((a.normalize() - u).length() < 1e-9, "a* points along u");

        let p = MapPoint::new(0.0, 0.0, 4.0).to_geocentric();
        let k = integrate(p, e_v * speed, a, tau, V_MAX);
        prop_assert!(k.velocity.length() <= V_MAX * (1.0 + 1e-12));
        prop_assert!(k.acceleration.length() <= a.length() * (1.0 + 1e-12));
    }

    /// Whatever the state and the action, a step keeps the UCAV in the box below v_max,
    /// and every reward, angle and observation is finite.
    #[test]
    fn steps_stay_in_the_box_with_finite_rewards(
        ucav in map_point(), station in map_point(),
        phi in -4.0..4.0f64, theta in -1.6..1.6f64, speed in 0.0..=V_MAX,
        level in level(), reward in reward(),
        actions in proptest::collection::vec((-1.5..1.5f64, -1.5..1.5f64), 1..40),
        seed in any::<u64>(),
    ) {
        let mut env = Env::new(&GameConfig::new(level, reward)).unwrap();
        let initial = InitialState { speed: Some(speed), ..InitialState::new(ucav, [phi, theta], station) };
        env.reset(ResetOptions { seed: Some(seed), initial: Some(initial) }).unwrap();
        for (a0, a1) in actions {
            let t = env.step([a0, a1]).unwrap();
            let s = env.state();
            prop_assert!(s.ucav_map.x.abs() <= 7.5 + 1e-9 && s.ucav_map.y.abs() <= 7.5 + 1e-9);
            prop_assert!(s.ucav_map.h >= 0.5 - 1e-9 && s.ucav_map.h <= 8.0 + 1e-9, "h = {}", s.ucav_map.h);
            prop_assert!(s.ucav.velocity.length() <= V_MAX * (1.0 + 1e-12));
            prop_assert!(t.reward.is_finite() && t.info.escape.is_finite() && t.info.tracking.is_finite());
            prop_assert!((-3.0..=0.0).contains(&t.info.escape));
            prop_assert!((0.0..=1.0).contains(&t.info.bha) && (0.0..=1.0).contains(&t.info.facing));
            prop_assert!(t.obs.iter().all(|v| v.is_finite()));
            prop_assert!(t.info.q >= 0.0 && t.info.q <= 1.0);
            if t.terminated || t.truncated {
                break;
            }
        }
    }
}
