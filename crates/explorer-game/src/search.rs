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

/// Cells per side of the coverage memory ([`Coverage`]).
pub const COVER_GRID: usize = 20;
/// Half the side of the square the coverage memory spans: the station's spawn square
/// `|x|, |y| ≤ 7.2` km (SPEC §4).
pub const COVER_HALF_KM: f64 = 7.2;
/// Side of a coverage cell, km.
pub const COVER_CELL_KM: f64 = 2.0 * COVER_HALF_KM / COVER_GRID as f64;
/// The station's spawn band (SPEC §4), km: a cell is covered only for every height in it.
const SPAWN_BAND: (f64, f64) = (2.375, 6.125);
const COVER_CELLS: usize = COVER_GRID * COVER_GRID;
const COVER_WORDS: usize = COVER_CELLS.div_ceil(64);

/// Exact radar coverage of the station's spawn square (ours, behind the `cover` and `aim`
/// observation blocks): a 20 × 20 grid of 0.72 km cells, a cell counting as **covered** once
/// the UCAV's radar has seen every point of it at every spawn height of the station — the
/// cell's farthest corner within `√(ρ_max² − Δh²)` horizontally, `Δh` the larger height
/// difference to the spawn band's ends. Unlike the coarse [`SearchMemory`], a station inside
/// a covered cell cannot have been missed, so flying to the uncovered cells finds it.
///
/// The **target** is the uncovered cell to fly to next: kept until it is covered (so the
/// policy is not torn between equidistant cells), then the uncovered cell of least cost
/// under the game's [`CoverRule`] (the lowest index on a tie). When every cell is covered
/// the memory starts afresh. Computed from the UCAV's own trajectory only.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    covered: [u64; COVER_WORDS],
    target: u16,
    /// The UCAV's horizontal position at the previous update (its last move gives the
    /// heading the rule's turning cost reads); `None` before the first.
    #[serde(default)]
    last: Option<[f64; 2]>,
    /// The lawnmower of [`CoverRule::sweep`]: the signs of the corner it starts from and the
    /// next of its [`SWEEP_WAYPOINTS`] waypoints; `None` without the rule or before the
    /// first update.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    sweep: Option<([i8; 2], u8)>,
}

/// Waypoints of the lawnmower of [`CoverRule::sweep`]: both ends of 4 lanes.
pub const SWEEP_WAYPOINTS: u8 = 8;
/// The lanes' spacing, km: the spawn square's 14.4 km over 4 lanes, within the radar's swath
/// at the spawn band's heights (2·√(ρ² − 1.875²) ≈ 4.7 km).
const SWEEP_LANE_KM: f64 = 3.6;
/// How close (horizontally, km) the UCAV comes to a waypoint before the next one is the
/// target.
const SWEEP_REACHED_KM: f64 = 1.0;

impl Default for Coverage {
    fn default() -> Self {
        Self {
            covered: [0; COVER_WORDS],
            target: u16::MAX,
            last: None,
            sweep: None,
        }
    }
}

/// How the coverage memory picks its next target among the uncovered cells (ours): the cell
/// `c` of least cost
///
/// `|c − p| + turn · (1 − cos β) + edge · e(c)`,
///
/// horizontal distances in km, `β` the angle between the UCAV's last move and the direction
/// to `c`, `e(c)` the distance from `c`'s centre to the nearest edge of the spawn square. The
/// turning term prefers cells ahead (a cell behind costs a turn of the UCAV's 1.3 km radius,
/// and the greedy nearest cell behind was the loops of session 8's long searches); the edge
/// term sweeps the border before the middle, so no strip along a wall is left for a long
/// flight back. `turn = edge = 0` is the plain nearest cell ([`CoverRule::NEAREST`], the
/// rule of sessions 3–8 and of every run folder written before the rule existed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoverRule {
    /// Weight of the turning term, km.
    pub turn: f64,
    /// Weight of the edge term (km of flight per km from the edge).
    pub edge: f64,
    /// First fly a lawnmower over the spawn square (ours, session 12): 4 lanes along `y`,
    /// 3.6 km apart, from the corner nearest the UCAV's first position, their ends 1.8 km
    /// inside the square; then the cheapest uncovered cells, as without it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub sweep: bool,
}

impl CoverRule {
    /// The nearest uncovered cell (sessions 3–8).
    pub const NEAREST: CoverRule = CoverRule {
        turn: 0.0,
        edge: 0.0,
        sweep: false,
    };

    /// [`CoverRule::NEAREST`], as serde's default for a configuration written before the
    /// rule existed.
    pub fn nearest() -> Self {
        Self::NEAREST
    }
}

impl Default for CoverRule {
    /// The sweep first, then `turn = 5` km, `edge = 1`. The weights: the recipe's mean steps
    /// to the end of a level-0 game fell from 113 to 102 (the Expert's 103) on validation
    /// games, two training seeds (docs/RESULTS.md, session 9); the sweep: from 106–115 to
    /// 96–101 with every reward (session 12), below the Expert's at every level.
    fn default() -> Self {
        CoverRule {
            turn: 5.0,
            edge: 1.0,
            sweep: true,
        }
    }
}

impl Coverage {
    /// The centre of coverage cell `k` (row-major from the south-west corner) at the middle
    /// of the spawn band.
    pub fn centre(k: usize) -> MapPoint {
        let c = |i: usize| -COVER_HALF_KM + COVER_CELL_KM * (i as f64 + 0.5);
        MapPoint::new(c(k % COVER_GRID), c(k / COVER_GRID), SEARCH_HEIGHT_KM)
    }

    /// Whether cell `k` is covered.
    pub fn is_covered(&self, k: usize) -> bool {
        self.covered[k / 64] & (1 << (k % 64)) != 0
    }

    /// Number of covered cells.
    pub fn count(&self) -> u32 {
        self.covered.iter().map(|w| w.count_ones()).sum()
    }

    /// The point to fly to next: the lawnmower's next waypoint while [`CoverRule::sweep`]
    /// flies it, else the target cell's centre (see the type's docs).
    pub fn target(&self) -> MapPoint {
        if let Some((corner, next)) = self.sweep
            && next < SWEEP_WAYPOINTS
        {
            let [x, y] = sweep_waypoint(corner, next);
            return MapPoint::new(x, y, SEARCH_HEIGHT_KM);
        }
        Self::centre(usize::from(self.target).min(COVER_CELLS - 1))
    }

    /// Marks the cells the radar of a UCAV at `p` covers (range `rho_max` for RCS 1), starts
    /// afresh once all are covered, and moves the target on by `rule` if it got covered.
    #[inline]
    pub fn update(&mut self, p: MapPoint, rho_max: f64, rule: CoverRule) {
        let dh = (p.h - SPAWN_BAND.0).abs().max((p.h - SPAWN_BAND.1).abs());
        let reach2 = rho_max * rho_max - dh * dh;
        if reach2 > 0.0 {
            let reach = reach2.sqrt();
            let half = 0.5 * COVER_CELL_KM;
            // Row j is covered where its farthest corner lies within reach: |Δy| + s/2 for
            // the row, then an interval of columns.
            let index = |v: f64| (v + COVER_HALF_KM) / COVER_CELL_KM - 0.5;
            for j in 0..COVER_GRID {
                let cy = -COVER_HALF_KM + COVER_CELL_KM * (j as f64 + 0.5);
                let dy = (cy - p.y).abs() + half;
                if dy > reach {
                    continue;
                }
                let w2 = reach2 - dy * dy;
                if w2 < half * half {
                    continue;
                }
                let w = w2.sqrt() - half;
                let lo = index(p.x - w).ceil().max(0.0);
                let hi = index(p.x + w).floor().min(COVER_GRID as f64 - 1.0);
                if hi < lo {
                    continue;
                }
                for i in lo as usize..=hi as usize {
                    let k = j * COVER_GRID + i;
                    self.covered[k / 64] |= 1 << (k % 64);
                }
            }
        }
        if self.count() as usize == COVER_CELLS {
            self.covered = [0; COVER_WORDS];
            self.target = u16::MAX;
        }
        if self.target == u16::MAX || self.is_covered(usize::from(self.target)) {
            self.target = self.cheapest_uncovered(p, rule) as u16;
        }
        if rule.sweep && self.last.is_none() {
            let side = |v: f64| if v < 0.0 { -1 } else { 1 };
            self.sweep = Some(([side(p.x), side(p.y)], 0));
        }
        if let Some((corner, next)) = &mut self.sweep {
            while *next < SWEEP_WAYPOINTS {
                let [x, y] = sweep_waypoint(*corner, *next);
                if (x - p.x).hypot(y - p.y) > SWEEP_REACHED_KM {
                    break;
                }
                *next += 1;
            }
        }
        self.last = Some([p.x, p.y]);
    }

    /// Whether the lawnmower of [`CoverRule::sweep`] is still being flown.
    pub fn sweeping(&self) -> bool {
        self.sweep.is_some_and(|(_, next)| next < SWEEP_WAYPOINTS)
    }

    /// The uncovered cell of least cost under `rule` for a UCAV at `p` (the lowest index on
    /// a tie). [`CoverRule::NEAREST`] compares squared distances, as the rule always did, so
    /// its ties break as they did.
    fn cheapest_uncovered(&self, p: MapPoint, rule: CoverRule) -> usize {
        let nearest = rule == CoverRule::NEAREST;
        let heading = self.last.and_then(|[x, y]| {
            let (hx, hy) = (p.x - x, p.y - y);
            let n = hx.hypot(hy);
            (n > 1e-9).then(|| (hx / n, hy / n))
        });
        let mut best = (f64::INFINITY, 0);
        for k in 0..COVER_CELLS {
            if self.is_covered(k) {
                continue;
            }
            let c = Self::centre(k);
            let (dx, dy) = (c.x - p.x, c.y - p.y);
            let cost = if nearest {
                dx * dx + dy * dy
            } else {
                let d = dx.hypot(dy);
                let turn = match heading {
                    Some((hx, hy)) if d > 1e-9 => 1.0 - (dx * hx + dy * hy) / d,
                    _ => 0.0,
                };
                let edge = (COVER_HALF_KM - c.x.abs()).min(COVER_HALF_KM - c.y.abs());
                d + rule.turn * turn + rule.edge * edge
            };
            if cost < best.0 {
                best = (cost, k);
            }
        }
        best.1
    }
}

/// Waypoint `k` of the lawnmower from `corner` (the signs of its `x` and `y`): lane `k / 2`
/// from the corner's side, flown from the corner's `y` to the other side and back on
/// alternate lanes.
fn sweep_waypoint(corner: [i8; 2], k: u8) -> [f64; 2] {
    let (sx, sy) = (f64::from(corner[0]), f64::from(corner[1]));
    let lane = f64::from(k / 2);
    let end = COVER_HALF_KM - SWEEP_LANE_KM / 2.0;
    let x = sx * (end - lane * SWEEP_LANE_KM);
    // Lane 0 runs from the corner's side to the other; each lane turns back.
    let far = (k / 2 + k % 2) % 2 == 1;
    let y = if far { -sy * end } else { sy * end };
    [x, y]
}

/// The inverse-variance fix on the station (ours, behind the `fix` and `aim` blocks): the
/// weighted mean of every PDPS estimate of the episode (§8), weights `1/(Q·r̂)²` with `r̂` the
/// distance to the estimate. The station is static and each estimate is its position plus an
/// error of size `Q·dist` in a random direction, so the mean is far more accurate than one
/// estimate; it is kept when the track is dropped. The scripted Expert homes on the same fix.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Fix {
    sum: [f64; 3],
    weight: f64,
}

/// The smallest distance (km) used to weight an estimate (keeps weights finite).
const MIN_FIX_DISTANCE: f64 = 0.05;

impl Fix {
    /// Adds the estimate `estimate` of quality `q`, seen from `p`.
    #[inline]
    pub fn add(&mut self, p: MapPoint, estimate: MapPoint, q: f64) {
        let (dx, dy, dh) = (estimate.x - p.x, estimate.y - p.y, estimate.h - p.h);
        let r = (dx * dx + dy * dy + dh * dh).sqrt().max(MIN_FIX_DISTANCE);
        let w = 1.0 / (q.max(1e-6) * r).powi(2);
        self.sum[0] += w * estimate.x;
        self.sum[1] += w * estimate.y;
        self.sum[2] += w * estimate.h;
        self.weight += w;
    }

    /// The fix, once there has been an estimate.
    pub fn point(&self) -> Option<MapPoint> {
        (self.weight > 0.0).then(|| {
            let w = self.weight;
            MapPoint::new(self.sum[0] / w, self.sum[1] / w, self.sum[2] / w)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sweep's target runs through both ends of 4 lanes from the corner nearest the
    /// first position, lane by lane and turning back on each, each waypoint kept until the
    /// UCAV comes within 1 km of it; then the cells' rule takes over.
    #[test]
    fn the_sweep_flies_four_lanes_from_the_nearest_corner_then_the_cells() {
        let rule = CoverRule {
            sweep: true,
            ..CoverRule::default()
        };
        let mut c = Coverage::default();
        let start = MapPoint::new(-6.5, 3.5, 4.25);
        c.update(start, 3.0, rule);
        assert!(c.sweeping());
        let want = [
            (-5.4, 5.4),
            (-5.4, -5.4),
            (-1.8, -5.4),
            (-1.8, 5.4),
            (1.8, 5.4),
            (1.8, -5.4),
            (5.4, -5.4),
            (5.4, 5.4),
        ];
        for (x, y) in want {
            let t = c.target();
            assert!(
                (t.x - x).abs() < 1e-9 && (t.y - y).abs() < 1e-9,
                "{t:?} vs {x}, {y}"
            );
            // Not yet within 1 km: the waypoint stays.
            c.update(MapPoint::new(x + 1.2, y, 4.25), 3.0, rule);
            assert!((c.target().x - x).abs() < 1e-9);
            c.update(MapPoint::new(x + 0.5, y, 4.25), 3.0, rule);
        }
        assert!(!c.sweeping());
        let t = c.target();
        assert!(t.x.abs() <= COVER_HALF_KM && t.y.abs() <= COVER_HALF_KM);
        // Without the rule nothing changes: the cells' target from the first update on.
        let mut plain = Coverage::default();
        let unswept = CoverRule {
            sweep: false,
            ..CoverRule::default()
        };
        plain.update(start, 3.0, unswept);
        assert!(!plain.sweeping());
    }

    /// The coverage rule, checked point by point: after a flight, every point of a covered
    /// cell lies within radar range of some position of the flight for both ends of the
    /// spawn band; an interval scan marks exactly the cells a full scan marks.
    #[test]
    fn covered_cells_are_fully_seen_and_the_row_scan_equals_a_full_scan() {
        let mut rng = 0x9e37_79b9_7f4a_7c15_u64;
        let mut uniform = |lo: f64, hi: f64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..5_000 {
            let p = MapPoint::new(uniform(-7.5, 7.5), uniform(-7.5, 7.5), uniform(0.5, 8.0));
            let mut c = Coverage::default();
            c.update(p, 3.0, CoverRule::NEAREST);
            for k in 0..COVER_CELLS {
                let centre = Coverage::centre(k);
                let half = COVER_CELL_KM / 2.0;
                let far = ((centre.x - p.x).abs() + half).hypot((centre.y - p.y).abs() + half);
                let dh = (p.h - 2.375).abs().max((p.h - 6.125).abs());
                let full = 9.0 - dh * dh > 0.0 && far * far <= 9.0 - dh * dh;
                if c.count() as usize != COVER_CELLS {
                    assert_eq!(c.is_covered(k), full, "{p:?} cell {k}");
                }
                if c.is_covered(k) {
                    for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
                        for h in [2.375, 6.125] {
                            let q = (centre.x + sx * half - p.x).powi(2)
                                + (centre.y + sy * half - p.y).powi(2)
                                + (h - p.h).powi(2);
                            assert!(q <= 9.0 + 1e-9, "{p:?} cell {k}: corner out of range");
                        }
                    }
                }
            }
        }
    }

    /// The target stays put until its cell is covered, then moves to the nearest uncovered
    /// cell; a full sweep starts the memory afresh.
    #[test]
    fn the_target_is_kept_until_covered_then_the_nearest_uncovered() {
        let mut c = Coverage::default();
        let start = MapPoint::new(-7.0, -7.0, 4.25);
        c.update(start, 3.0, CoverRule::NEAREST);
        let first = c.target();
        assert!(c.count() > 0);
        // Fly far away without covering the target: it is kept.
        let away = MapPoint::new(7.0, 7.0, 7.9);
        c.update(away, 3.0, CoverRule::NEAREST);
        assert_eq!(c.target(), first);
        // Sweep the whole square at the best height: everything covered, then afresh.
        let mut sweeps = Coverage::default();
        for j in 0..COVER_GRID {
            for i in 0..COVER_GRID {
                sweeps.update(
                    Coverage::centre(j * COVER_GRID + i),
                    3.0,
                    CoverRule::NEAREST,
                );
            }
        }
        assert!(sweeps.count() < COVER_CELLS as u32);
    }

    /// The default rule's two terms: from the middle of the square, flying east, the next
    /// target lies ahead (east) where the nearest rule may pick a cell behind; with only the
    /// edge term, among cells at equal distance the one nearer the edge wins.
    #[test]
    fn the_rule_prefers_cells_ahead_and_near_the_edge() {
        let fly = |rule: CoverRule, from: MapPoint, to: MapPoint| {
            let mut c = Coverage::default();
            c.update(from, 3.0, rule);
            c.target = u16::MAX; // as if the first target had just been covered
            c.update(to, 3.0, rule);
            c.target()
        };
        let (west, mid) = (
            MapPoint::new(-1.0, 0.0, 4.25),
            MapPoint::new(0.0, 0.0, 4.25),
        );
        let weights = CoverRule {
            sweep: false,
            ..CoverRule::default()
        };
        let ahead = fly(weights, west, mid);
        assert!(
            ahead.x > mid.x,
            "flying east, the target is ahead: {ahead:?}"
        );
        let nearest = fly(CoverRule::NEAREST, west, mid);
        assert!(
            (nearest.x - mid.x).hypot(nearest.y - mid.y)
                <= (ahead.x - mid.x).hypot(ahead.y - mid.y),
            "the nearest rule takes the nearest cell: {nearest:?} vs {ahead:?}"
        );
        let edge_only = CoverRule {
            turn: 0.0,
            edge: 1.0,
            sweep: false,
        };
        let t = fly(edge_only, west, MapPoint::new(0.0, 5.0, 4.25));
        let to_edge = (COVER_HALF_KM - t.x.abs()).min(COVER_HALF_KM - t.y.abs());
        let n = fly(CoverRule::NEAREST, west, MapPoint::new(0.0, 5.0, 4.25));
        let n_edge = (COVER_HALF_KM - n.x.abs()).min(COVER_HALF_KM - n.y.abs());
        assert!(to_edge <= n_edge, "{t:?} vs {n:?}");
    }

    #[test]
    fn the_fix_is_the_inverse_variance_mean() {
        let mut f = Fix::default();
        assert!(f.point().is_none());
        let p = MapPoint::new(0.0, 0.0, 4.0);
        f.add(p, MapPoint::new(1.0, 0.0, 4.0), 0.1); // r = 1, w = 100
        f.add(p, MapPoint::new(2.0, 0.0, 4.0), 0.1); // r = 2, w = 25
        let x = f.point().unwrap().x;
        assert!((x - (100.0 + 50.0) / 125.0).abs() < 1e-12, "{x}");
    }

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
