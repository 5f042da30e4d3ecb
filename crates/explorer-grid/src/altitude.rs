//! What the bottleneck codes in the game's 3-D box (issue 27 item 4), read from the altitude
//! slices of its rate maps ([`crate::score`]):
//!
//! - a **column** is a unit whose x–y map is the same at every altitude: the mean Pearson
//!   correlation of its maps between slices (over the bins both cover) is near 1;
//! - a **layer** codes altitude: the share of its rate variance over every bin that the
//!   slice means explain (η², between-slice over total variance) is near 1;
//! - a **3-D lattice** would score as a grid (60° score > 0.3) in every slice while its maps
//!   move between slices (a low column correlation).
//!
//! Every share is reported beside the grid score's two controls: the same maps spatially
//! shuffled (each map's bins permuted within its slice, which keeps each slice's rates and
//! so a layer's η², and destroys columns and grids) and the untrained network.

use std::fmt::Write;

use crate::score::{RateMap, RateMaps, SLICES, UnitScores, slice_range_km};

/// A column: mean correlation between a unit's slice maps above this.
pub const COLUMN: f64 = 0.5;
/// A layer: share of a unit's variance explained by altitude above this.
pub const LAYER: f64 = 0.5;
/// A grid-like map: 60° score above this (Banino et al.'s mark).
pub const GRID: f64 = 0.3;

/// Per unit: how alike its slice maps are, and how much of its variance altitude explains.
#[derive(Clone, Debug)]
pub struct SliceStructure {
    /// Mean Pearson correlation between the unit's maps of every pair of slices.
    pub column: Vec<f64>,
    /// η²: the variance of the slice means (weighted by covered bins) over the variance of
    /// every covered bin.
    pub layer: Vec<f64>,
}

impl SliceStructure {
    /// The structure of every unit of `maps`.
    pub fn of(maps: &RateMaps) -> Self {
        let column = maps.maps.iter().map(|m| column_correlation(m)).collect();
        let layer = maps.maps.iter().map(|m| altitude_share(m)).collect();
        Self { column, layer }
    }
}

/// Pearson correlation of two maps over the bins both cover (0 if fewer than 3 or a
/// variance vanishes).
pub fn correlation(a: &RateMap, b: &RateMap) -> f64 {
    let pairs: Vec<(f64, f64)> = a
        .iter()
        .zip(b)
        .filter(|(x, y)| !x.is_nan() && !y.is_nan())
        .map(|(&x, &y)| (x, y))
        .collect();
    let n = pairs.len() as f64;
    if pairs.len() < 3 {
        return 0.0;
    }
    let (ma, mb) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in pairs {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        0.0
    } else {
        sab / (saa * sbb).sqrt()
    }
}

/// Mean correlation of a unit's slice maps over every pair of slices.
fn column_correlation(slices: &[RateMap]) -> f64 {
    let mut sum = 0.0;
    let mut pairs = 0;
    for i in 0..slices.len() {
        for j in i + 1..slices.len() {
            sum += correlation(&slices[i], &slices[j]);
            pairs += 1;
        }
    }
    if pairs == 0 { 0.0 } else { sum / pairs as f64 }
}

/// η² of a unit's covered bins grouped by slice (0 when its rate does not vary).
fn altitude_share(slices: &[RateMap]) -> f64 {
    let covered: Vec<Vec<f64>> = slices
        .iter()
        .map(|m| m.iter().copied().filter(|v| !v.is_nan()).collect())
        .collect();
    let n: usize = covered.iter().map(Vec::len).sum();
    if n == 0 {
        return 0.0;
    }
    let mean = covered.iter().flatten().sum::<f64>() / n as f64;
    let total: f64 = covered.iter().flatten().map(|v| (v - mean).powi(2)).sum();
    let between: f64 = covered
        .iter()
        .filter(|s| !s.is_empty())
        .map(|s| {
            let m = s.iter().sum::<f64>() / s.len() as f64;
            s.len() as f64 * (m - mean).powi(2)
        })
        .sum();
    if total <= 0.0 { 0.0 } else { between / total }
}

/// The maps of one network (or control) as the table reads them.
pub struct Column<'a> {
    /// Its 60° and 90° scores.
    pub scores: &'a UnitScores,
    /// Its columns and layers.
    pub structure: &'a SliceStructure,
}

impl Column<'_> {
    fn share(&self, keep: impl Fn(usize) -> bool) -> f64 {
        let n = self.scores.best.len();
        100.0 * (0..n).filter(|&u| keep(u)).count() as f64 / n as f64
    }

    /// The table's values, in the order of [`ROWS`].
    fn values(&self) -> Vec<f64> {
        let s = &self.scores.per_slice;
        let st = self.structure;
        let mut v = Vec::new();
        for threshold in [GRID, 0.8] {
            v.extend((0..SLICES).map(|k| self.share(|u| s[u][k] > threshold)));
        }
        v.push(self.share(|u| s[u].iter().all(|&x| x > GRID)));
        v.push(self.share(|u| st.column[u] > COLUMN));
        v.push(self.share(|u| st.layer[u] > LAYER));
        v.push(self.share(|u| s[u].iter().all(|&x| x > GRID) && st.column[u] <= COLUMN));
        v.push(self.share(|u| s[u].iter().all(|&x| x > GRID) && st.column[u] > COLUMN));
        v
    }
}

/// The table's row labels (after the per-slice rows, which name their altitudes).
const ROWS: [&str; 5] = [
    "60° score > 0.3 in every slice",
    "columns (slice maps correlate > 0.5)",
    "layers (altitude explains > 50 % of the variance)",
    "3-D lattice (> 0.3 in every slice, maps move: correlation ≤ 0.5)",
    "grid columns (> 0.3 in every slice, correlation > 0.5)",
];

/// A Markdown table of the shares (% of units) of grid-like maps per altitude slice,
/// columns, layers and lattices, for the trained network beside its two controls.
pub fn table(trained: &Column, shuffled: &Column, untrained: &Column) -> String {
    let mut labels: Vec<String> = Vec::new();
    for threshold in [GRID, 0.8] {
        for k in 0..SLICES {
            let (lo, hi) = slice_range_km(k);
            labels.push(format!(
                "60° score > {threshold}, slice {k} ({lo:.1}–{hi:.1} km)"
            ));
        }
    }
    labels.extend(ROWS.iter().map(|r| r.to_string()));
    let cols = [trained.values(), shuffled.values(), untrained.values()];
    let mut t = String::from(
        "| % of units | trained | spatially shuffled maps | untrained network |\n|---|---:|---:|---:|\n",
    );
    for (i, label) in labels.iter().enumerate() {
        let _ = writeln!(
            t,
            "| {label} | {:.1} | {:.1} | {:.1} |",
            cols[0][i], cols[1][i], cols[2][i]
        );
    }
    t
}

/// One CSV row per unit: its 60° score in each slice, best 90° score, column correlation
/// and altitude share.
pub fn units_csv(scores: &UnitScores, structure: &SliceStructure) -> String {
    let mut csv = String::from("unit");
    for k in 0..SLICES {
        let _ = write!(csv, ",score60_slice{k}");
    }
    csv.push_str(",score90_best,column_correlation,altitude_share\n");
    for u in 0..scores.best.len() {
        let _ = write!(csv, "{u}");
        for k in 0..SLICES {
            let _ = write!(csv, ",{:.4}", scores.per_slice[u][k]);
        }
        let _ = writeln!(
            csv,
            ",{:.4},{:.4},{:.4}",
            scores.best_90[u], structure.column[u], structure.layer[u]
        );
    }
    csv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::score::BINS;

    fn map(f: impl Fn(f64, f64) -> f64) -> RateMap {
        (0..BINS * BINS)
            .map(|b| {
                f(
                    (b % BINS) as f64 / BINS as f64,
                    (b / BINS) as f64 / BINS as f64,
                )
            })
            .collect()
    }

    fn maps(units: Vec<Vec<RateMap>>) -> RateMaps {
        RateMaps {
            maps: units,
            samples: [1; SLICES],
        }
    }

    /// A unit with one x–y pattern at every altitude is a column and no layer; a unit that
    /// only codes altitude is a layer and no column; shuffling keeps the layer and destroys
    /// the column.
    #[test]
    fn columns_and_layers_are_told_apart_and_shuffling_keeps_only_layers() {
        let pattern = map(|x, y| (7.0 * x).sin() * (5.0 * y).cos());
        let column = vec![pattern.clone(); SLICES];
        let layer: Vec<RateMap> = (0..SLICES)
            .map(|k| map(|x, y| k as f64 + 0.01 * (x + y)))
            .collect();
        let m = maps(vec![column, layer]);
        let s = SliceStructure::of(&m);
        assert!(s.column[0] > 0.99 && s.layer[0] < 0.01, "{s:?}");
        assert!(s.layer[1] > 0.99, "{s:?}");
        let shuffled = SliceStructure::of(&m.shuffled(7));
        assert!(shuffled.column[0].abs() < 0.3, "{shuffled:?}");
        assert!(
            (shuffled.layer[1] - s.layer[1]).abs() < 1e-9,
            "{shuffled:?}"
        );
    }

    /// Uncovered bins are left out and never make NaN.
    #[test]
    fn uncovered_bins_are_left_out() {
        let mut a = map(|x, y| x + 2.0 * y);
        a[0] = f64::NAN;
        let b = map(|x, y| x + 2.0 * y);
        assert!((correlation(&a, &b) - 1.0).abs() < 1e-12);
        let empty = vec![f64::NAN; BINS * BINS];
        assert_eq!(correlation(&empty, &b), 0.0);
        assert_eq!(altitude_share(&[empty.clone(), empty]), 0.0);
    }
}
