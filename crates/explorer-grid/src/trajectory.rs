//! Training and test trajectories (§3.2.1, SPEC §14), generated on the fly from a seed with
//! the game's own motion model (§5–6: planned acceleration, Eq. 2 with the speed cap,
//! wall clipping) at the level's cycle τ. No data files.
//!
//! A block starts at a uniform position in the box and a uniform direction (speed
//! `v_max`) and is steered by a smooth random process: the commanded heading is the
//! current heading plus an Ornstein–Uhlenbeck offset, the commanded pitch an
//! Ornstein–Uhlenbeck process around level flight, and near a wall (floor, ceiling) the
//! command turns away from it, so that paths cover the whole box instead of sliding along
//! its walls. The walls still clip as in §6.

use explorer_game::geometry::{BOX_HALF_WIDTH, H_MAX, H_MIN, direction};
use explorer_game::motion::{
    TrajectoryFrame, apply_walls, desired_direction, integrate, planned_acceleration,
};
use explorer_game::{GameConfig, MapPoint, RewardKind, Settings};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::config::{GridConfig, SteeringConfig};

/// One trajectory: `steps + 1` states (the start and one per cycle).
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Map coordinates of each state, km.
    pub map: Vec<MapPoint>,
    /// Velocity of each state divided by `v_max` (the game's `vel` block).
    pub vel: Vec<[f64; 3]>,
    /// Heading ψ of each state's flight direction (its body axis), rad.
    pub heading: Vec<f64>,
}

impl Block {
    /// Number of states (`steps + 1`).
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether the block has no states.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// The normalised position `⊙p̂` of state `t` (the game's `pos` block).
    pub fn pos(&self, t: usize) -> [f64; 3] {
        self.map[t].normalised()
    }

    /// The game's `pos,vel` observation of state `t`, as the game computes it.
    pub fn kinematics(&self, t: usize) -> [f32; 6] {
        let p = self.pos(t);
        let v = self.vel[t];
        [p[0], p[1], p[2], v[0], v[1], v[2]].map(|x| x as f32)
    }
}

/// Generates blocks for one level and steering setting.
#[derive(Clone, Debug)]
pub struct Generator {
    settings: Settings,
    steering: SteeringConfig,
    steps: usize,
}

impl Generator {
    /// A generator of `config.block_steps`-step blocks at `config.level`'s τ.
    pub fn new(config: &GridConfig) -> Self {
        Self::with_steps(config, config.block_steps)
    }

    /// A generator of `steps`-step blocks (longer test paths).
    pub fn with_steps(config: &GridConfig, steps: usize) -> Self {
        let settings = GameConfig::new(config.level, RewardKind::Facing)
            .resolve()
            .expect("the default game settings are valid");
        Self {
            settings,
            steering: config.steering,
            steps,
        }
    }

    /// Steps per block.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The block of `seed` (the same seed gives the same block, bit for bit).
    pub fn block(&self, seed: u64) -> Block {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = &self.settings.config.params;
        let tau = self.settings.tau;
        let v_max = params.v_max;
        let s = &self.steering;

        let start = MapPoint::new(
            rng.random_range(-BOX_HALF_WIDTH..=BOX_HALF_WIDTH),
            rng.random_range(-BOX_HALF_WIDTH..=BOX_HALF_WIDTH),
            rng.random_range(H_MIN..=H_MAX),
        );
        let phi = rng.random_range(-PI..PI);
        let theta = rng.random_range(-FRAC_PI_2..FRAC_PI_2);
        let mut p = start.to_geocentric();
        let mut axis = direction(phi, theta);
        let mut v = axis * v_max;

        let decay = (-tau / s.correlation_s).exp();
        let kick = (1.0 - decay * decay).sqrt();
        let mut turn = s.turn_std * rng.sample::<f64, _>(StandardNormal);
        let mut pitch = s.pitch_std * rng.sample::<f64, _>(StandardNormal);

        let mut block = Block {
            map: Vec::with_capacity(self.steps + 1),
            vel: Vec::with_capacity(self.steps + 1),
            heading: Vec::with_capacity(self.steps + 1),
        };
        let mut map = start;
        let mut push = |map: MapPoint, v: DVec3, axis: DVec3| {
            let n = v / v_max;
            block.map.push(map);
            block.vel.push([n.x, n.y, n.z]);
            block.heading.push(axis.y.atan2(axis.x));
        };
        push(map, v, axis);
        for _ in 0..self.steps {
            turn = decay * turn + kick * s.turn_std * rng.sample::<f64, _>(StandardNormal);
            pitch = decay * pitch + kick * s.pitch_std * rng.sample::<f64, _>(StandardNormal);
            let (phi_cmd, theta_cmd) = steer(map, axis, turn, pitch, s);
            let action = [phi_cmd / PI, theta_cmd / FRAC_PI_2];
            let frame = TrajectoryFrame::of(axis);
            let limits = frame.limits(params, self.settings.lateral_limit);
            let planned = planned_acceleration(desired_direction(action), &frame, limits);
            let k = integrate(p, v, planned, tau, v_max);
            p = k.position;
            v = k.velocity;
            let (_, m) = apply_walls(&mut p, &mut v);
            map = m;
            let speed = v.length();
            if speed > 0.0 {
                axis = v / speed;
            }
            push(map, v, axis);
        }
        block
    }
}

/// The commanded (heading, pitch) at `map` for flight direction `axis`, heading offset
/// `turn` and pitch `pitch`, turned away from walls closer than the margins.
fn steer(map: MapPoint, axis: DVec3, turn: f64, pitch: f64, s: &SteeringConfig) -> (f64, f64) {
    let heading = axis.y.atan2(axis.x) + turn;
    let (mut dx, mut dy) = (heading.cos(), heading.sin());
    // Side walls push the commanded horizontal direction inwards, harder the closer.
    let m = s.wall_margin_km;
    let push = |dist: f64| 2.0 * (1.0 - dist / m).max(0.0);
    dx += push(BOX_HALF_WIDTH + map.x) - push(BOX_HALF_WIDTH - map.x);
    dy += push(BOX_HALF_WIDTH + map.y) - push(BOX_HALF_WIDTH - map.y);
    let phi = dy.atan2(dx);
    let mut theta = pitch.clamp(-1.2, 1.2);
    let f = s.floor_margin_km;
    let low = (1.0 - (map.h - H_MIN) / f).max(0.0);
    let high = (1.0 - (H_MAX - map.h) / f).max(0.0);
    if low > 0.0 {
        theta = theta.max(0.8 * low);
    }
    if high > 0.0 {
        theta = theta.min(-0.8 * high);
    }
    // Wrap into [−π, π] so that the action's rotation stays within [−1, 1].
    let phi = (phi + PI).rem_euclid(2.0 * PI) - PI;
    (phi, theta)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_stay_in_the_box_and_are_seed_deterministic() {
        let g = Generator::new(&GridConfig::default());
        let a = g.block(11);
        assert_eq!(a.len(), 201);
        assert_eq!(a, g.block(11));
        assert_ne!(a, g.block(12));
        for seed in 0..50 {
            let b = g.block(seed);
            for (t, m) in b.map.iter().enumerate() {
                assert!(m.in_box(), "seed {seed} step {t}: {m:?}");
                let p = b.pos(t);
                assert!(p.iter().all(|x| (0.0..=1.0).contains(x)));
                let v = b.vel[t];
                assert!((v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() <= 1.0 + 1e-9);
            }
        }
    }

    #[test]
    fn blocks_cover_the_box() {
        // 4 × 4 × 2 coarse cells; 200 blocks visit every one.
        let g = Generator::new(&GridConfig::default());
        let mut seen = [0u32; 32];
        for seed in 0..200 {
            let b = g.block(seed);
            for t in 0..b.len() {
                let p = b.pos(t);
                let i = ((p[0] * 4.0) as usize).min(3)
                    + 4 * ((p[1] * 4.0) as usize).min(3)
                    + 16 * ((p[2] * 2.0) as usize).min(1);
                seen[i] += 1;
            }
        }
        let total: u32 = seen.iter().sum();
        let least = *seen.iter().min().unwrap() as f64 / total as f64;
        // A uniform cover would give 1/32 ≈ 3 % each.
        assert!(least > 0.01, "{seen:?}");
    }
}
