//! Rate maps of the bottleneck units and Banino et al.'s grid scores (deepmind/grid-cells'
//! `scores.py`, re-derived here): the mean activation over 20 × 20 x–y bins within a few
//! altitude slices; the spatial autocorrelogram (SAC) of each map; the Pearson correlation of
//! the SAC with itself rotated by 30°, 45°, 60°, 90°, 120°, 135° and 150° inside a ring; the
//! 60° score `(r₆₀ + r₁₂₀)/2 − (r₃₀ + r₉₀ + r₁₅₀)/3` and the 90° score
//! `r₉₀ − (r₄₅ + r₁₃₅)/2`, each maximised over ten rings (inner radius 0.2, outer 0.4 … 1.0
//! of the map size). Hexagonal maps score high on 60°, square lattices on 90°; a 60° score
//! above 0.3 is the usual mark of a grid-like unit. The rotation is bilinear (`scores.py`
//! uses scipy's cubic spline).
//!
//! In our 3D box a unit gets one score per altitude slice; its score is the highest of them.

use explorer_learn::common::derive_seed;

use crate::eval::{EVAL_SALT, input_of};
use crate::model::GridModel;
use crate::trajectory::Generator;

/// Bins per axis of a rate map (Banino's 20).
pub const BINS: usize = 20;
/// Altitude slices of the rate maps (normalised height `⊙h` ranges).
pub const SLICES: usize = 3;
/// Rotation angles of the grid scores, degrees (`scores.py`'s `_corr_angles`).
const ANGLES: [f64; 7] = [30.0, 45.0, 60.0, 90.0, 120.0, 135.0, 150.0];

/// A `BINS × BINS` rate map, row-major with row = y bin, column = x bin; `NaN` where no
/// sample fell.
pub type RateMap = Vec<f64>;

/// The rate maps of every bottleneck unit in every altitude slice.
#[derive(Clone, Debug)]
pub struct RateMaps {
    /// `maps[unit][slice]`.
    pub maps: Vec<Vec<RateMap>>,
    /// Samples per slice.
    pub samples: [usize; SLICES],
}

impl RateMaps {
    /// The same maps with every map's bins permuted at random (a generator per unit from
    /// `seed`): the spatially shuffled control.
    pub fn shuffled(&self, seed: u64) -> Self {
        RateMaps {
            maps: self
                .maps
                .iter()
                .enumerate()
                .map(|(u, unit)| shuffled_maps(unit, derive_seed(seed, u as u64)))
                .collect(),
            samples: self.samples,
        }
    }
}

/// The altitude range (km) of slice `s`.
pub fn slice_range_km(s: usize) -> (f64, f64) {
    let lo = explorer_game::geometry::H_MIN;
    let span = explorer_game::geometry::H_SCALE / SLICES as f64;
    (lo + span * s as f64, lo + span * (s + 1) as f64)
}

/// Rate maps from `trajectories` held-out blocks (every state of each block).
pub fn rate_maps(model: &GridModel, trajectories: usize, seed: u64) -> RateMaps {
    let engine = model.engine();
    let d = engine.dims();
    let generator = Generator::new(&model.config);
    let cells = SLICES * BINS * BINS;
    let mut sum = vec![0.0f64; d.bottleneck * cells];
    let mut count = vec![0usize; cells];
    let mut samples = [0; SLICES];
    let (mut g, mut gates, mut input) = (
        vec![0.0; d.bottleneck],
        vec![0.0; 4 * d.hidden],
        vec![0.0; d.input],
    );
    for i in 0..trajectories {
        let block = generator.block(derive_seed(seed ^ EVAL_SALT ^ 0x3A95, i as u64));
        let mut state =
            engine.initial_state(&model.place, &model.hd, block.pos(0), block.heading[0]);
        for t in 0..block.len() {
            input_of(&block, t, model.config.inputs, &mut input);
            engine.step(&mut state, &input, &mut g, &mut gates);
            let p = block.pos(t);
            let bin = |x: f64, n: usize| ((x * n as f64) as usize).min(n - 1);
            let s = bin(p[2], SLICES);
            let cell = s * BINS * BINS + bin(p[1], BINS) * BINS + bin(p[0], BINS);
            count[cell] += 1;
            samples[s] += 1;
            for (u, &v) in g.iter().enumerate() {
                sum[u * cells + cell] += v as f64;
            }
        }
    }
    let maps = (0..d.bottleneck)
        .map(|u| {
            (0..SLICES)
                .map(|s| {
                    (0..BINS * BINS)
                        .map(|b| {
                            let c = s * BINS * BINS + b;
                            if count[c] == 0 {
                                f64::NAN
                            } else {
                                sum[u * cells + c] / count[c] as f64
                            }
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    RateMaps { maps, samples }
}

/// Size of the autocorrelogram, `2·BINS − 1`.
pub const SAC_SIZE: usize = 2 * BINS - 1;

/// The spatial autocorrelogram of a rate map (`SAC_SIZE²`, centre at lag 0): at each lag
/// the Pearson correlation of the map with its shifted copy over the bins both cover
/// (`NaN` bins excluded), 0 where fewer than 2 bins overlap or a variance vanishes.
pub fn autocorrelogram(map: &[f64]) -> Vec<f64> {
    let n = BINS as i64;
    let mut sac = vec![0.0; SAC_SIZE * SAC_SIZE];
    for dy in -(n - 1)..n {
        for dx in -(n - 1)..n {
            let (mut s1, mut s2, mut s11, mut s22, mut s12, mut k) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for y in 0.max(-dy)..n.min(n - dy) {
                for x in 0.max(-dx)..n.min(n - dx) {
                    let a = map[(y * n + x) as usize];
                    let b = map[((y + dy) * n + x + dx) as usize];
                    if a.is_nan() || b.is_nan() {
                        continue;
                    }
                    s1 += a;
                    s2 += b;
                    s11 += a * a;
                    s22 += b * b;
                    s12 += a * b;
                    k += 1.0;
                }
            }
            let i = ((dy + n - 1) * (2 * n - 1) + dx + n - 1) as usize;
            if k < 2.0 {
                continue;
            }
            let cov = s12 / k - s1 * s2 / (k * k);
            let v1 = s11 / k - s1 * s1 / (k * k);
            let v2 = s22 / k - s2 * s2 / (k * k);
            if v1 > 1e-12 && v2 > 1e-12 {
                sac[i] = cov / (v1 * v2).sqrt();
            }
        }
    }
    sac
}

/// `sac` rotated by `degrees` about its centre, bilinear, 0 outside.
fn rotate(sac: &[f64], degrees: f64) -> Vec<f64> {
    let n = SAC_SIZE as i64;
    let c = (SAC_SIZE / 2) as f64;
    let (s, co) = degrees.to_radians().sin_cos();
    let at = |x: i64, y: i64| {
        if x < 0 || y < 0 || x >= n || y >= n {
            0.0
        } else {
            sac[(y * n + x) as usize]
        }
    };
    let mut out = vec![0.0; sac.len()];
    for y in 0..n {
        for x in 0..n {
            let (u, v) = (x as f64 - c, y as f64 - c);
            let sx = co * u + s * v + c;
            let sy = -s * u + co * v + c;
            let (x0, y0) = (sx.floor(), sy.floor());
            let (fx, fy) = (sx - x0, sy - y0);
            let (x0, y0) = (x0 as i64, y0 as i64);
            out[(y * n + x) as usize] = at(x0, y0) * (1.0 - fx) * (1.0 - fy)
                + at(x0 + 1, y0) * fx * (1.0 - fy)
                + at(x0, y0 + 1) * (1.0 - fx) * fy
                + at(x0 + 1, y0 + 1) * fx * fy;
        }
    }
    out
}

/// A rate map's two grid scores, each the best over the ten rings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridScores {
    /// `(r₆₀ + r₁₂₀)/2 − (r₃₀ + r₉₀ + r₁₅₀)/3`: hexagonal symmetry.
    pub s60: f64,
    /// `r₉₀ − (r₄₅ + r₁₃₅)/2`: square symmetry.
    pub s90: f64,
}

/// Banino's 60° grid score of a rate map (`NaN` bins allowed): the best over ten rings.
pub fn grid_score(map: &[f64]) -> f64 {
    grid_scores(map).s60
}

/// The 60° and 90° grid scores of a rate map (`NaN` bins allowed), as `scores.py`'s
/// `GridScorer.get_scores`: in each ring the SAC's values are centred on their ring mean and
/// each rotated SAC is correlated with them; each score is maximised over the rings on its own.
pub fn grid_scores(map: &[f64]) -> GridScores {
    let sac = autocorrelogram(map);
    let rotated: Vec<Vec<f64>> = ANGLES.iter().map(|&a| rotate(&sac, a)).collect();
    let c = (SAC_SIZE / 2) as f64;
    let radius: Vec<f64> = (0..SAC_SIZE * SAC_SIZE)
        .map(|i| {
            let (x, y) = ((i % SAC_SIZE) as f64 - c, (i / SAC_SIZE) as f64 - c);
            (x * x + y * y).sqrt()
        })
        .collect();
    let mut best = GridScores {
        s60: f64::NEG_INFINITY,
        s90: f64::NEG_INFINITY,
    };
    for k in 0..10 {
        let outer = (0.4 + 0.6 * k as f64 / 9.0) * BINS as f64;
        let inner = 0.2 * BINS as f64;
        let mask: Vec<bool> = radius.iter().map(|&r| r <= outer && r > inner).collect();
        let area = mask.iter().filter(|&&m| m).count() as f64;
        let mean = sac
            .iter()
            .zip(&mask)
            .filter(|(_, m)| **m)
            .map(|(v, _)| v)
            .sum::<f64>()
            / area;
        let centred: Vec<f64> = sac
            .iter()
            .zip(&mask)
            .map(|(v, &m)| if m { v - mean } else { 0.0 })
            .collect();
        let variance = centred.iter().map(|v| v * v).sum::<f64>() / area + 1e-5;
        let corr: Vec<f64> = rotated
            .iter()
            .map(|rot| {
                let cross: f64 = rot
                    .iter()
                    .zip(&centred)
                    .zip(&mask)
                    .filter(|(_, m)| **m)
                    .map(|((r, c), _)| (r - mean) * c)
                    .sum();
                cross / area / variance
            })
            .collect();
        // corr: 30, 45, 60, 90, 120, 135, 150 degrees.
        let s60 = (corr[2] + corr[4]) / 2.0 - (corr[0] + corr[3] + corr[6]) / 3.0;
        let s90 = corr[3] - (corr[1] + corr[5]) / 2.0;
        best.s60 = best.s60.max(s60);
        best.s90 = best.s90.max(s90);
    }
    best
}

/// `maps` with every map's bins permuted at random by one generator seeded with `seed`
/// (the spatially shuffled control: each map keeps its distribution of rates and loses its
/// spatial structure).
pub fn shuffled_maps(maps: &[RateMap], seed: u64) -> Vec<RateMap> {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    maps.iter()
        .map(|m| {
            let mut m = m.clone();
            m.shuffle(&mut rng);
            m
        })
        .collect()
}

/// Every unit's 60° score per slice and overall (the best slice), and its best 90° score.
#[derive(Clone, Debug)]
pub struct UnitScores {
    /// `per_slice[unit][slice]`, the 60° score.
    pub per_slice: Vec<[f64; SLICES]>,
    /// The best slice's 60° score of each unit.
    pub best: Vec<f64>,
    /// The best slice's 90° score of each unit.
    pub best_90: Vec<f64>,
}

impl UnitScores {
    /// Scores of all rate maps.
    pub fn of(maps: &RateMaps) -> Self {
        let scores: Vec<Vec<GridScores>> = maps
            .maps
            .iter()
            .map(|unit| unit.iter().map(|m| grid_scores(m)).collect())
            .collect();
        let per_slice: Vec<[f64; SLICES]> = scores
            .iter()
            .map(|unit| {
                let mut s = [0.0; SLICES];
                for (k, g) in unit.iter().enumerate() {
                    s[k] = g.s60;
                }
                s
            })
            .collect();
        let best = per_slice
            .iter()
            .map(|s| s.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let best_90 = scores
            .iter()
            .map(|unit| unit.iter().map(|g| g.s90).fold(f64::NEG_INFINITY, f64::max))
            .collect();
        Self {
            per_slice,
            best,
            best_90,
        }
    }

    /// The control of spatially shuffled maps: every map's bins permuted at random (a
    /// generator per unit from `seed`), which keeps each unit's distribution of rates and
    /// destroys its spatial structure; the share of shuffled units above a threshold is the
    /// share that the score gives by chance.
    pub fn shuffled(maps: &RateMaps, seed: u64) -> Self {
        Self::of(&maps.shuffled(seed))
    }

    /// Share of units whose best 90° score exceeds `threshold`.
    pub fn share_above_90(&self, threshold: f64) -> f64 {
        self.best_90.iter().filter(|&&s| s > threshold).count() as f64 / self.best_90.len() as f64
    }

    /// Units ranked by their best score, highest first.
    pub fn ranking(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.best.len()).collect();
        idx.sort_by(|&a, &b| self.best[b].total_cmp(&self.best[a]));
        idx
    }

    /// Share of units whose best score exceeds `threshold`.
    pub fn share_above(&self, threshold: f64) -> f64 {
        self.best.iter().filter(|&&s| s > threshold).count() as f64 / self.best.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map_of(f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        (0..BINS * BINS)
            .map(|i| f((i % BINS) as f64, (i / BINS) as f64))
            .collect()
    }

    /// The wave number of the synthetic patterns: a period of 6 bins.
    const WAVE: f64 = 2.0 * std::f64::consts::PI / 6.0;

    /// Three plane waves 60° apart: a hexagonal grid of period 6 bins.
    fn hexagonal() -> Vec<f64> {
        map_of(|x, y| {
            (0..3)
                .map(|i| {
                    let a = i as f64 * std::f64::consts::PI / 3.0;
                    (WAVE * (x * a.cos() + y * a.sin())).cos()
                })
                .sum()
        })
    }

    /// The scores on synthetic maps (issue 27): a hexagonal pattern scores high on 60° and
    /// not on 90°, a square lattice the other way round, noise and a ramp near zero on both.
    #[test]
    fn the_two_scores_tell_hexagons_from_squares_and_structure_from_noise() {
        use rand::{Rng, SeedableRng};
        let (k, hex) = (WAVE, hexagonal());
        let square = map_of(|x, y| (k * x).cos() + (k * y).cos());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let noise: Vec<f64> = (0..BINS * BINS)
            .map(|_| rng.random_range(0.0..1.0))
            .collect();
        let ramp = map_of(|x, y| x + 0.5 * y);
        let (h, q, n, r) = (
            grid_scores(&hex),
            grid_scores(&square),
            grid_scores(&noise),
            grid_scores(&ramp),
        );
        eprintln!("hexagonal {h:?}, square {q:?}, noise {n:?}, ramp {r:?}");
        assert!(h.s60 > 0.8 && h.s90 < 0.3, "hexagonal {h:?}");
        assert!(q.s90 > 0.8 && q.s60 < 0.3, "square {q:?}");
        for (what, s) in [("noise", n), ("ramp", r)] {
            assert!(s.s60.abs() < 0.3 && s.s90.abs() < 0.3, "{what} {s:?}");
        }
        // The shuffled-map control destroys the units' structure. Its scores are not zero:
        // the best of three slices and ten rings of a structureless map reaches 0.2–0.35,
        // which is what the control is for.
        let maps = RateMaps {
            maps: vec![vec![hex.clone(); SLICES], vec![square.clone(); SLICES]],
            samples: [1; SLICES],
        };
        let (real, control) = (UnitScores::of(&maps), UnitScores::shuffled(&maps, 3));
        assert_eq!(real.share_above(0.8), 0.5, "{:?}", real.best);
        assert_eq!(real.share_above_90(0.8), 0.5, "{:?}", real.best_90);
        assert_eq!(control.share_above(0.5), 0.0, "{:?}", control.best);
        assert_eq!(control.share_above_90(0.5), 0.0, "{:?}", control.best_90);
    }

    #[test]
    fn a_hexagonal_map_scores_high_and_stripes_score_low() {
        let (k, hex) = (WAVE, hexagonal());
        let stripes = map_of(|x, _| (k * x).cos());
        let hex_score = grid_score(&hex);
        let stripe_score = grid_score(&stripes);
        assert!(hex_score > 0.8, "{hex_score}");
        assert!(stripe_score < 0.3, "{stripe_score}");
        // A flat map has no structure: its SAC is zero.
        assert!(
            autocorrelogram(&map_of(|_, _| 1.0))
                .iter()
                .all(|&v| v == 0.0)
        );
    }
}
