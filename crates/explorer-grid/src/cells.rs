//! The target ensembles of §3.2.2: place cells (Eq. 5, a softmax over isotropic Gaussians
//! in the normalised box `[0, 1]³`) and head-direction cells (Eq. 6, a softmax over von
//! Mises bumps on the heading ψ), and the decoding of a position from a predicted
//! place-cell distribution.
//!
//! Centres are drawn once per model from its seed and stored in the model file.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// How many of the most active place cells the position decoder averages.
pub const DECODE_TOP_K: usize = 3;

/// Place cells: `N` centres `μ_i` in `[0, 1]³` and the scale `σ_c` (Eq. 5).
#[derive(Clone, Debug, PartialEq)]
pub struct PlaceCells {
    /// Centres in normalised box coordinates `⊙p̂`.
    pub centres: Vec<[f64; 3]>,
    /// Scale `σ_c`, normalised units.
    pub scale: f64,
}

impl PlaceCells {
    /// `n` centres drawn uniformly in `[0, 1]³` from `rng` (as `f32` values, so that a
    /// model file stores them exactly).
    pub fn random(n: usize, scale: f64, rng: &mut ChaCha8Rng) -> Self {
        let mut u = || f64::from(rng.random::<f32>());
        let centres = (0..n).map(|_| [u(), u(), u()]).collect();
        Self { centres, scale }
    }

    /// `n` centres drawn uniformly in the unit square `[0, 1]² × {0}` (the 2-D arena, whose
    /// positions all have a zero third coordinate, so Eq. 5's distances are planar).
    pub fn random_planar(n: usize, scale: f64, rng: &mut ChaCha8Rng) -> Self {
        let mut u = || f64::from(rng.random::<f32>());
        let centres = (0..n).map(|_| [u(), u(), 0.0]).collect();
        Self { centres, scale }
    }

    /// Number of cells `N`.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Eq. 5: `c_i = exp(−‖p − μ_i‖²/2σ²) / Σ_j exp(−‖p − μ_j‖²/2σ²)` for the normalised
    /// position `p`, written into `out` (length `N`). Computed with the maximum
    /// subtracted, so it never overflows.
    pub fn activations(&self, p: [f64; 3], out: &mut [f32]) {
        let inv = 1.0 / (2.0 * self.scale * self.scale);
        let logits = self.centres.iter().map(|c| {
            let d2 = (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2);
            -d2 * inv
        });
        softmax_into(logits, out);
    }

    /// The position decoded from a place-cell distribution `probs` (length `N`): the
    /// probability-weighted mean of the [`DECODE_TOP_K`] most probable centres.
    pub fn decode(&self, probs: &[f32]) -> [f64; 3] {
        let mut top = [(f32::NEG_INFINITY, 0usize); DECODE_TOP_K];
        for (i, &p) in probs.iter().enumerate() {
            if p > top[DECODE_TOP_K - 1].0 {
                top[DECODE_TOP_K - 1] = (p, i);
                top.sort_by(|a, b| b.0.total_cmp(&a.0));
            }
        }
        let mut sum = [0.0; 3];
        let mut weight = 0.0;
        for &(p, i) in top.iter().filter(|(p, _)| p.is_finite()) {
            let w = (p as f64).max(1e-12);
            for (s, c) in sum.iter_mut().zip(self.centres[i]) {
                *s += w * c;
            }
            weight += w;
        }
        sum.map(|s| s / weight)
    }
}

/// Head-direction cells: `M` preferred headings `μ_i ∈ [−π, π]` and the concentration `κ`
/// (Eq. 6).
#[derive(Clone, Debug, PartialEq)]
pub struct HeadDirectionCells {
    /// Preferred headings, rad.
    pub centres: Vec<f64>,
    /// Concentration `κ`.
    pub concentration: f64,
}

impl HeadDirectionCells {
    /// `m` preferred headings drawn uniformly in `[−π, π]` from `rng` (as `f32` values).
    pub fn random(m: usize, concentration: f64, rng: &mut ChaCha8Rng) -> Self {
        let centres = (0..m)
            .map(|_| f64::from(rng.random_range(-PI..PI) as f32))
            .collect();
        Self {
            centres,
            concentration,
        }
    }

    /// Number of cells `M`.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Eq. 6: `h_i = exp(κ cos(ψ − μ_i)) / Σ_j exp(κ cos(ψ − μ_j))`, written into `out`.
    pub fn activations(&self, heading: f64, out: &mut [f32]) {
        let k = self.concentration;
        softmax_into(self.centres.iter().map(|m| k * (heading - m).cos()), out);
    }
}

/// The softmax of `logits` into `out`, with the maximum subtracted (in `f64`), the
/// exponentials by [`explorer_nn::host::exp`] in `f32` (as the network's heads), summed in
/// `f64`.
fn softmax_into(logits: impl Iterator<Item = f64> + Clone, out: &mut [f32]) {
    let max = logits.clone().fold(f64::NEG_INFINITY, f64::max);
    for (o, l) in out.iter_mut().zip(logits) {
        *o = (l - max) as f32;
    }
    explorer_nn::host::exp_in_place(out);
    let mut sum = 0.0f64;
    for &o in out.iter() {
        sum += f64::from(o);
    }
    let inv = (1.0 / sum) as f32;
    for o in out.iter_mut() {
        *o *= inv;
    }
}

/// The heading `ψ = atan2(v_y, v_x)` of a velocity (0 for a vertical or zero velocity).
pub fn heading_of(v: [f64; 3]) -> f64 {
    v[1].atan2(v[0])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn argmax(v: &[f32]) -> usize {
        (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap()
    }

    #[test]
    fn place_targets_sum_to_one_and_peak_at_the_nearest_centre() {
        let cells = PlaceCells::random(256, 0.08, &mut ChaCha8Rng::seed_from_u64(3));
        let mut out = vec![0.0; 256];
        for i in [0, 17, 255] {
            // At a centre, that centre is the most active cell.
            cells.activations(cells.centres[i], &mut out);
            let sum: f64 = out.iter().map(|&x| x as f64).sum();
            assert!((sum - 1.0).abs() < 1e-5, "{sum}");
            assert_eq!(argmax(&out), i);
            assert!(out.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }

    #[test]
    fn place_targets_by_hand() {
        // Two centres 0.1 apart, σ = 0.1, at the first: c = (1, e^{-0.5}) / (1 + e^{-0.5}).
        let cells = PlaceCells {
            centres: vec![[0.5, 0.5, 0.5], [0.6, 0.5, 0.5]],
            scale: 0.1,
        };
        let mut out = [0.0; 2];
        cells.activations([0.5, 0.5, 0.5], &mut out);
        let e = (-0.5f64).exp();
        assert!((out[0] as f64 - 1.0 / (1.0 + e)).abs() < 1e-7);
        assert!((out[1] as f64 - e / (1.0 + e)).abs() < 1e-7);
    }

    #[test]
    fn head_direction_targets_sum_to_one_and_peak_at_the_right_centre() {
        let cells = HeadDirectionCells::random(12, 20.0, &mut ChaCha8Rng::seed_from_u64(5));
        let mut out = vec![0.0; 12];
        for i in 0..12 {
            cells.activations(cells.centres[i], &mut out);
            let sum: f64 = out.iter().map(|&x| x as f64).sum();
            assert!((sum - 1.0).abs() < 1e-5);
            assert_eq!(argmax(&out), i);
        }
        // The heading wraps: ψ and ψ + 2π give the same activations.
        let mut a = vec![0.0; 12];
        cells.activations(1.0, &mut out);
        cells.activations(1.0 + 2.0 * PI, &mut a);
        for (x, y) in out.iter().zip(&a) {
            assert!((x - y).abs() < 1e-6);
        }
    }

    #[test]
    fn decoding_a_target_distribution_lands_near_the_position() {
        let cells = PlaceCells::random(256, 0.08, &mut ChaCha8Rng::seed_from_u64(9));
        let mut out = vec![0.0; 256];
        let p = [0.4, 0.55, 0.3];
        cells.activations(p, &mut out);
        let d = cells.decode(&out);
        let err = ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2) + (d[2] - p[2]).powi(2)).sqrt();
        assert!(err < 0.1, "{d:?}");
    }
}
