//! The place-cell targets of the 2-D arena (issue 27 item 1): `N` centres drawn uniformly
//! in the box and two codes of a position `x`, each a distribution over the cells:
//!
//! - Banino et al. 2018's Gaussian softmax (Methods, "Place cells"; `ensembles.py`):
//!   `cᵢ = softmax_i(−‖x − μᵢ‖² / 2σ²)`, `σ` the cells' standard deviation (their
//!   `task_pc_scale` 0.01 m, stored as the variance `σ²` per axis), `N = 256`;
//! - Sorscher et al. 2019's difference of softmaxed Gaussians (`place_cells.py` with `DoG`):
//!   `softmax(−‖x − μ‖²/2σ²) − softmax(−‖x − μ‖²/2sσ²)`, shifted by its minimum so that
//!   every entry is non-negative and divided by its sum; `σ = 0.12 m`, surround `s = 2`,
//!   `N = 512`.
//!
//! The head-direction cells of Banino's setting are the 3-D network's
//! ([`crate::cells::HeadDirectionCells`], Eq. 6: a von Mises softmax, `M = 12`, `κ = 20`).

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::GridError;

/// Which code the place cells emit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlaceCodeKind {
    /// Banino et al. 2018's Gaussian softmax.
    Gaussian,
    /// Sorscher et al. 2019's difference of softmaxed Gaussians with this surround ratio
    /// of variances (2).
    DifferenceOfSoftmaxes {
        /// `s`: the surround Gaussian's variance over the centre's.
        surround: f64,
    },
}

/// The place cells of the arena: centres, width and code.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaceCode {
    /// Centres `μᵢ`, m, in the box `[-w/2, w/2]²`.
    pub centres: Vec<[f64; 2]>,
    /// `σ`, m.
    pub sigma: f64,
    /// The code.
    pub kind: PlaceCodeKind,
}

impl PlaceCode {
    /// `n` centres uniform in a box of side `width` from `rng`.
    pub fn random(
        n: usize,
        width: f64,
        sigma: f64,
        kind: PlaceCodeKind,
        rng: &mut ChaCha8Rng,
    ) -> Result<Self, GridError> {
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(GridError::config(
                "place_sigma",
                format!("{sigma}: must be positive"),
            ));
        }
        if let PlaceCodeKind::DifferenceOfSoftmaxes { surround } = kind
            && !(surround.is_finite() && surround > 1.0)
        {
            return Err(GridError::config(
                "surround",
                format!("{surround}: the surround must be wider than the centre (> 1)"),
            ));
        }
        let half = width / 2.0;
        let centres = (0..n)
            .map(|_| [rng.random_range(-half..half), rng.random_range(-half..half)])
            .collect();
        Ok(Self {
            centres,
            sigma,
            kind,
        })
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Whether there is no cell.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// The code of position `x` into `out` (`len()` values, non-negative, summing to 1).
    pub fn activations(&self, x: [f64; 2], out: &mut [f32]) {
        let d2: Vec<f64> = self
            .centres
            .iter()
            .map(|c| (x[0] - c[0]).powi(2) + (x[1] - c[1]).powi(2))
            .collect();
        let centre = softmax_of(&d2, 2.0 * self.sigma * self.sigma);
        match self.kind {
            PlaceCodeKind::Gaussian => {
                for (o, c) in out.iter_mut().zip(&centre) {
                    *o = *c as f32;
                }
            }
            PlaceCodeKind::DifferenceOfSoftmaxes { surround } => {
                let outer = softmax_of(&d2, 2.0 * surround * self.sigma * self.sigma);
                let diff: Vec<f64> = centre.iter().zip(&outer).map(|(a, b)| a - b).collect();
                let min = diff.iter().copied().fold(f64::INFINITY, f64::min);
                let sum: f64 = diff.iter().map(|v| v - min).sum();
                for (o, v) in out.iter_mut().zip(&diff) {
                    *o = ((v - min) / sum) as f32;
                }
            }
        }
    }

    /// Position decoded from a distribution over the cells: the mean centre of the three
    /// most active cells (Sorscher et al.'s `get_nearest_cell_pos`, `k = 3`).
    pub fn decode(&self, probs: &[f32]) -> [f64; 2] {
        let mut idx: Vec<usize> = (0..probs.len()).collect();
        idx.sort_by(|&a, &b| probs[b].total_cmp(&probs[a]));
        let k = idx.len().min(3);
        let mut p = [0.0; 2];
        for &i in &idx[..k] {
            p[0] += self.centres[i][0] / k as f64;
            p[1] += self.centres[i][1] / k as f64;
        }
        p
    }
}

/// `softmax(−d2 / scale)` in `f64`, shifted by the smallest distance for stability.
fn softmax_of(d2: &[f64], scale: f64) -> Vec<f64> {
    let min = d2.iter().copied().fold(f64::INFINITY, f64::min);
    let e: Vec<f64> = d2.iter().map(|d| (-(d - min) / scale).exp()).collect();
    let sum: f64 = e.iter().sum();
    e.into_iter().map(|v| v / sum).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn code(kind: PlaceCodeKind, sigma: f64) -> PlaceCode {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        PlaceCode::random(512, 2.2, sigma, kind, &mut rng).unwrap()
    }

    #[test]
    fn both_codes_are_distributions_peaked_at_the_nearest_centres() {
        let dos = PlaceCodeKind::DifferenceOfSoftmaxes { surround: 2.0 };
        for (kind, sigma) in [(PlaceCodeKind::Gaussian, 0.01), (dos, 0.12)] {
            let cells = code(kind, sigma);
            let mut out = vec![0.0f32; cells.len()];
            for x in [[0.0, 0.0], [0.7, -0.3], [-1.1, 1.1]] {
                cells.activations(x, &mut out);
                assert!(out.iter().all(|&v| v >= 0.0), "{kind:?}");
                let sum: f64 = out.iter().map(|&v| f64::from(v)).sum();
                assert!((sum - 1.0).abs() < 1e-5, "{kind:?} sums to {sum}");
                let decoded = cells.decode(&out);
                let err = ((decoded[0] - x[0]).powi(2) + (decoded[1] - x[1]).powi(2)).sqrt();
                assert!(err < 0.2, "{kind:?} at {x:?} decodes {decoded:?}");
            }
        }
    }

    /// The difference of softmaxes has a centre–surround profile: the cell at the position
    /// is above the mean, a cell one surround-width away is at the floor (0 after the shift)
    /// or near it, and far cells keep a positive baseline.
    #[test]
    fn the_difference_of_softmaxes_has_a_surround() {
        let cells = PlaceCode {
            centres: (0..41).map(|i| [-1.0 + 0.05 * i as f64, 0.0]).collect(),
            sigma: 0.12,
            kind: PlaceCodeKind::DifferenceOfSoftmaxes { surround: 2.0 },
        };
        let mut out = vec![0.0f32; 41];
        cells.activations([0.0, 0.0], &mut out);
        let centre = out[20];
        let ring = out[20 + 5]; // 0.25 m away: in the surround
        let far = out[0]; // 1 m away
        assert!(centre > ring && ring < far, "{centre} {ring} {far}");
        assert_eq!(out.iter().copied().fold(f32::INFINITY, f32::min), 0.0);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let bad = PlaceCodeKind::DifferenceOfSoftmaxes { surround: 0.5 };
        assert!(PlaceCode::random(4, 2.2, 0.12, bad, &mut rng).is_err());
    }
}
