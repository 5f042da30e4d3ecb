//! The 2-D validation arena of the grid-cell network (issue 27 item 1): a square box (Banino
//! et al. 2018: 2.2 m) and the rat-like paths of Sorscher et al. 2019's
//! `trajectory_generator.py`, the generator behind Banino et al.'s data set: at every step a
//! speed drawn from a Rayleigh distribution, a turn drawn from a normal distribution of
//! angular velocity, and wall avoidance (within a border of the nearest wall and heading
//! towards it, the path turns until parallel to the wall and slows to a quarter). Each path
//! comes from its own seeded ChaCha8 generator, so a path depends only on its seed.
//!
//! Coordinates are metres with the origin at the box centre (`[-w/2, w/2]²`). A path of
//! `len` steps has positions `p₀ … p_len`; step `t` turns the heading to `θ_t` and moves by
//! `d_t` metres along it, so its velocity input is `d_t (cos θ_t, sin θ_t)` (Sorscher) or
//! `[d_t, sin ω_t, cos ω_t]` with `ω_t = θ_t − θ_{t−1}` (Banino).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::GridError;

/// The arena and its motion model (Sorscher et al. 2019, `trajectory_generator.py`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Arena {
    /// Side of the square box, m (Banino et al. 2018's 2.2 m).
    pub box_width: f64,
    /// Time step, s (0.02).
    pub dt: f64,
    /// Standard deviation of the angular velocity, rad/s (5.76 · 2).
    pub rotation_sigma: f64,
    /// Scale `b` of the Rayleigh speed distribution, m/s (0.13 · 2π; mean `b √(π/2)`).
    pub speed_scale: f64,
    /// Width of the border region in which the walls are avoided, m (0.03).
    pub border: f64,
    /// Factor on the speed inside the border region when heading to the wall (0.25).
    pub wall_slowdown: f64,
}

impl Default for Arena {
    fn default() -> Self {
        Self {
            box_width: 2.2,
            dt: 0.02,
            rotation_sigma: 5.76 * 2.0,
            speed_scale: 0.13 * 2.0 * std::f64::consts::PI,
            border: 0.03,
            wall_slowdown: 0.25,
        }
    }
}

/// One path through the arena.
#[derive(Clone, Debug, PartialEq)]
pub struct ArenaPath {
    /// `p₀ … p_len`, m.
    pub pos: Vec<[f64; 2]>,
    /// `θ₀ … θ_len`, rad: the heading at the start and of each step.
    pub heading: Vec<f64>,
    /// `d₁ … d_len` (index 0 is 0): distance moved by each step, m.
    pub step: Vec<f64>,
}

impl ArenaPath {
    /// Steps in the path.
    pub fn len(&self) -> usize {
        self.pos.len() - 1
    }

    /// Whether the path has no step.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Sorscher's velocity input of step `t ≥ 1`: the displacement `d_t (cos θ_t, sin θ_t)`.
    pub fn velocity(&self, t: usize) -> [f64; 2] {
        let (s, c) = self.heading[t].sin_cos();
        [self.step[t] * c, self.step[t] * s]
    }

    /// Banino's input of step `t ≥ 1`: `[d_t, sin ω_t, cos ω_t]`, `ω_t` the turn of the step.
    pub fn egocentric(&self, t: usize) -> [f64; 3] {
        let (s, c) = (self.heading[t] - self.heading[t - 1]).sin_cos();
        [self.step[t], s, c]
    }
}

impl Arena {
    /// Checks the settings, naming the field at fault.
    pub fn validate(&self) -> Result<(), GridError> {
        let positive = [
            ("box_width", self.box_width),
            ("dt", self.dt),
            ("rotation_sigma", self.rotation_sigma),
            ("speed_scale", self.speed_scale),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(GridError::config(field, format!("{v}: must be positive")));
            }
        }
        if !(self.border >= 0.0 && self.border < self.box_width / 2.0) {
            return Err(GridError::config(
                "border",
                format!("{}: must lie in [0, box_width/2)", self.border),
            ));
        }
        if !(self.wall_slowdown > 0.0 && self.wall_slowdown <= 1.0) {
            return Err(GridError::config(
                "wall_slowdown",
                format!("{}: must lie in (0, 1]", self.wall_slowdown),
            ));
        }
        Ok(())
    }

    /// The wall avoidance of `trajectory_generator.py`'s `avoid_wall`: whether `p` lies in
    /// the border region heading towards the nearest wall, and the turn that makes the
    /// heading parallel to it.
    fn avoid_wall(&self, p: [f64; 2], heading: f64) -> (bool, f64) {
        let half = self.box_width / 2.0;
        let dists = [half - p[0], half - p[1], half + p[0], half + p[1]];
        let (wall, d_wall) =
            dists
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |(i, d), (j, e)| if e < d { (j, e) } else { (i, d) },
                );
        let theta = wall as f64 * std::f64::consts::FRAC_PI_2;
        let a_wall = wrap_angle(heading - theta);
        if d_wall < self.border && a_wall.abs() < std::f64::consts::FRAC_PI_2 {
            let turn = a_wall.signum() * (std::f64::consts::FRAC_PI_2 - a_wall.abs());
            (true, turn)
        } else {
            (false, 0.0)
        }
    }

    /// The path of `len` steps of `seed`: a uniform start and heading, then at each step
    /// the wall-avoiding turn plus `dt · N(0, rotation_sigma)`, and a Rayleigh speed (times
    /// `wall_slowdown` near a wall). A position is kept inside the box (a step that would
    /// leave it stops at the wall), which the border region makes rare.
    pub fn path(&self, len: usize, seed: u64) -> ArenaPath {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let half = self.box_width / 2.0;
        let mut p = [rng.random_range(-half..half), rng.random_range(-half..half)];
        let mut heading = rng.random_range(0.0..std::f64::consts::TAU);
        let mut path = ArenaPath {
            pos: vec![p],
            heading: vec![heading],
            step: vec![0.0],
        };
        for _ in 0..len {
            let (near_wall, mut turn) = self.avoid_wall(p, heading);
            let mut speed = rayleigh(self.speed_scale, &mut rng);
            if near_wall {
                speed *= self.wall_slowdown;
            }
            let noise: f64 = rng.sample(StandardNormal);
            turn += self.dt * self.rotation_sigma * noise;
            heading += turn;
            let d = speed * self.dt;
            let (s, c) = heading.sin_cos();
            p = [
                (p[0] + d * c).clamp(-half, half),
                (p[1] + d * s).clamp(-half, half),
            ];
            path.pos.push(p);
            path.heading.push(heading);
            path.step.push(d);
        }
        path
    }
}

/// A Rayleigh sample of scale `b` by inversion: `b √(−2 ln U)`, `U` uniform in `(0, 1]`.
fn rayleigh(b: f64, rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = 1.0 - rng.random_range(0.0..1.0);
    b * (-2.0 * u.ln()).sqrt()
}

/// `a` wrapped into `[−π, π)`.
pub fn wrap_angle(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_stay_in_the_arena_and_are_deterministic() {
        let arena = Arena::default();
        let half = arena.box_width / 2.0;
        for seed in 0..200 {
            let path = arena.path(200, seed);
            assert_eq!(path.len(), 200);
            assert!(
                path.pos.iter().all(|p| p.iter().all(|x| x.abs() <= half)),
                "seed {seed}"
            );
            for t in 1..=path.len() {
                let v = path.velocity(t);
                let moved = [
                    path.pos[t][0] - path.pos[t - 1][0],
                    path.pos[t][1] - path.pos[t - 1][1],
                ];
                // The velocity input is the displacement, except where a wall stopped it.
                let hit = path.pos[t].iter().any(|x| x.abs() == half);
                if !hit {
                    assert!((v[0] - moved[0]).abs() < 1e-12 && (v[1] - moved[1]).abs() < 1e-12);
                }
            }
        }
        assert_eq!(arena.path(50, 7), arena.path(50, 7));
        assert_ne!(arena.path(50, 7), arena.path(50, 8));
    }

    /// Far from the walls the mean speed is the Rayleigh mean `b √(π/2)`; in the 2.2 m box
    /// the walls slow it a little, and the whole box is visited.
    #[test]
    fn the_mean_speed_is_the_rayleigh_mean_and_the_box_is_covered() {
        let open = Arena {
            box_width: 1000.0,
            ..Arena::default()
        };
        let steps: Vec<f64> = (0..100)
            .flat_map(|s| open.path(200, s).step[1..].to_vec())
            .collect();
        let mean = steps.iter().sum::<f64>() / steps.len() as f64 / open.dt;
        let want = open.speed_scale * (std::f64::consts::PI / 2.0).sqrt();
        assert!(
            (mean - want).abs() < 0.02 * want,
            "mean {mean}, Rayleigh {want}"
        );

        let arena = Arena::default();
        let half = arena.box_width / 2.0;
        let mut visited = [[false; 10]; 10];
        let mut speed = 0.0;
        let mut n = 0.0;
        for s in 0..200 {
            let path = arena.path(200, s);
            for (t, p) in path.pos.iter().enumerate().skip(1) {
                let bin = |x: f64| (((x + half) / arena.box_width * 10.0) as usize).min(9);
                visited[bin(p[1])][bin(p[0])] = true;
                speed += path.step[t] / arena.dt;
                n += 1.0;
            }
        }
        assert!(visited.iter().flatten().all(|&v| v));
        let mean = speed / n;
        assert!(mean < want && mean > 0.8 * want, "box mean speed {mean}");
    }

    #[test]
    fn a_path_near_a_wall_turns_away_from_it() {
        let arena = Arena::default();
        // At the east wall heading east-north-east: turn left until parallel (north).
        let (near, turn) = arena.avoid_wall([1.09, 0.0], 0.2);
        assert!(near);
        assert!((turn - (std::f64::consts::FRAC_PI_2 - 0.2)).abs() < 1e-12);
        // Heading away from the wall: no turn.
        assert_eq!(arena.avoid_wall([1.09, 0.0], 3.0), (false, 0.0));
        assert!(
            Arena {
                border: 5.0,
                ..Arena::default()
            }
            .validate()
            .is_err()
        );
    }
}
