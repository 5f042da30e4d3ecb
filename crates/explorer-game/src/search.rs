//! The UCAV's search memory: which parts of the box its radar has already swept (our
//! addition, not the paper's; SPEC §13 allows further observation blocks).
//!
//! The horizontal 15 × 15 km box is cut into a 5 × 5 grid of 3 km cells. A cell counts as
//! searched once the UCAV has flown within radar range `ρ_max` of the cell's centre at the
//! middle of the station's spawn band (`h = 4.25` km, SPEC §4). The `search` observation
//! block gives the offset to the nearest unsearched centre, in the scaling of the `target`
//! block; when every cell is searched the memory starts afresh (a station may have been
//! passed without a detection). A memoryless policy cannot remember where it has been; this
//! block is that memory, computed from the UCAV's own trajectory only (never from the
//! station).

use serde::{Deserialize, Serialize};

use crate::geometry::MapPoint;

/// Cells per side of the search grid.
pub const SEARCH_GRID: usize = 5;
/// Side of a search cell, km (the box's 15 km over [`SEARCH_GRID`]).
pub const SEARCH_CELL_KM: f64 = 15.0 / SEARCH_GRID as f64;
/// Height of the cells' centres: the middle of the station's spawn band, km.
pub const SEARCH_HEIGHT_KM: f64 = 4.25;

const ALL_CELLS: u32 = (1 << (SEARCH_GRID * SEARCH_GRID)) - 1;

/// Which search cells the radar has swept (one bit per cell, row-major from the box's
/// south-west corner).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SearchMemory {
    searched: u32,
}

impl SearchMemory {
    /// The centre of cell `k` (row-major from the south-west corner).
    pub fn centre(k: usize) -> MapPoint {
        let (x, y) = CENTRES[k];
        MapPoint::new(x, y, SEARCH_HEIGHT_KM)
    }

    /// Whether cell `k` has been searched.
    pub fn is_searched(self, k: usize) -> bool {
        self.searched & (1 << k) != 0
    }

    /// Number of searched cells.
    pub fn count(self) -> u32 {
        self.searched.count_ones()
    }

    /// Marks the cells within `rho_max` of the UCAV at `p`; starts afresh once all are
    /// searched.
    #[inline]
    pub fn update(&mut self, p: MapPoint, rho_max: f64) {
        let r2 = rho_max * rho_max;
        // Only the cells whose centres lie within ρ_max along each axis can be reached.
        // (Truncating casts instead of `ceil`/`floor`, which are library calls on baseline
        // x86-64: this runs every step.)
        let span = |v: f64| {
            let a = (v - rho_max + 7.5) / SEARCH_CELL_KM - 0.5;
            let b = (v + rho_max + 7.5) / SEARCH_CELL_KM - 0.5;
            let lo = if a > 0.0 {
                let t = a as isize;
                t + isize::from((t as f64) < a)
            } else {
                0
            };
            let hi = if b >= 0.0 { b as isize } else { -1 };
            lo..=hi.min(SEARCH_GRID as isize - 1)
        };
        for j in span(p.y) {
            for i in span(p.x) {
                let k = j as usize * SEARCH_GRID + i as usize;
                let (cx, cy) = CENTRES[k];
                let (dx, dy, dh) = (cx - p.x, cy - p.y, SEARCH_HEIGHT_KM - p.h);
                if dx * dx + dy * dy + dh * dh < r2 {
                    self.searched |= 1 << k;
                }
            }
        }
        if self.searched == ALL_CELLS {
            self.searched = 0;
        }
    }

    /// The nearest unsearched cell centre (horizontal distance; the lowest index on a tie).
    #[inline]
    pub fn nearest_unsearched(self, p: MapPoint) -> MapPoint {
        let mut best = (f64::INFINITY, 0);
        let mut open = !self.searched & ALL_CELLS;
        while open != 0 {
            let k = open.trailing_zeros() as usize;
            open &= open - 1;
            let (cx, cy) = CENTRES[k];
            let d2 = (cx - p.x) * (cx - p.x) + (cy - p.y) * (cy - p.y);
            if d2 < best.0 {
                best = (d2, k);
            }
        }
        Self::centre(best.1)
    }
}

/// The cells' horizontal centres, km.
const CENTRES: [(f64, f64); SEARCH_GRID * SEARCH_GRID] = {
    let mut c = [(0.0, 0.0); SEARCH_GRID * SEARCH_GRID];
    let mut k = 0;
    while k < SEARCH_GRID * SEARCH_GRID {
        c[k] = (
            -7.5 + SEARCH_CELL_KM * ((k % SEARCH_GRID) as f64 + 0.5),
            -7.5 + SEARCH_CELL_KM * ((k / SEARCH_GRID) as f64 + 0.5),
        );
        k += 1;
    }
    c
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pass_over_a_centre_marks_its_cell_and_the_nearest_moves_on() {
        let mut m = SearchMemory::default();
        let c0 = SearchMemory::centre(0);
        assert_eq!((c0.x, c0.y, c0.h), (-6.0, -6.0, 4.25));
        assert_eq!(SearchMemory::centre(24).x, 6.0);
        let p = MapPoint::new(-6.5, -6.0, 4.0);
        assert_eq!(m.nearest_unsearched(p), c0);
        m.update(p, 3.0);
        // Cell 0 (0.56 km away) and cell 5 (3 km north: 3.05 km, out of range) — only 0.
        assert!(m.is_searched(0));
        assert!(!m.is_searched(1) && !m.is_searched(5));
        assert_eq!(m.count(), 1);
        let next = m.nearest_unsearched(p);
        assert_eq!((next.x, next.y), (-6.0, -3.0)); // cell 5 (3.04 km) before cell 1 (3.5 km)
    }

    #[test]
    fn the_neighbourhood_scan_marks_exactly_what_a_full_scan_marks() {
        let mut rng = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = |lo: f64, hi: f64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20_000 {
            let p = MapPoint::new(uniform(-7.5, 7.5), uniform(-7.5, 7.5), uniform(0.5, 8.0));
            let rho = uniform(0.1, 6.0);
            let mut fast = SearchMemory::default();
            fast.update(p, rho);
            let full = (0..SEARCH_GRID * SEARCH_GRID)
                .filter(|&k| {
                    let c = SearchMemory::centre(k);
                    (c.x - p.x).powi(2) + (c.y - p.y).powi(2) + (c.h - p.h).powi(2) < rho * rho
                })
                .fold(0u32, |m, k| m | 1 << k);
            let full = if full == ALL_CELLS { 0 } else { full };
            assert_eq!(fast.searched, full, "{p:?} rho {rho}");
        }
    }

    #[test]
    fn the_memory_starts_afresh_when_every_cell_is_searched() {
        let mut m = SearchMemory::default();
        for k in 0..24 {
            m.update(SearchMemory::centre(k), 0.1);
        }
        assert_eq!(m.count(), 24);
        assert_eq!(
            m.nearest_unsearched(MapPoint::new(-7.0, -7.0, 4.0)),
            SearchMemory::centre(24)
        );
        m.update(SearchMemory::centre(24), 0.1);
        assert_eq!(m.count(), 0);
    }
}
