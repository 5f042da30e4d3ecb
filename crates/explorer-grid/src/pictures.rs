//! The pictures of `explorer grid maps`: rate maps of the 16 units with the highest grid
//! score (one PNG per altitude slice, each map with its unit, score and value range, and a
//! colour bar), the histogram of all units' grid scores, and the decoded vs true path of a
//! held-out trajectory with its error over time.

use explorer_game::MapPoint;
use explorer_game::geometry::BOX_HALF_WIDTH;
use explorer_learn::common::derive_seed;
use explorer_render::Frame;
use explorer_render::canvas::{Align, Canvas, Line, Rgba};
use explorer_render::text::Face;
use std::fmt::Write as _;
use std::path::Path;
use tiny_skia::Pixmap;

use crate::GridError;
use crate::altitude::{self, Column, SliceStructure};
use crate::eval::{EVAL_SALT, dead_reckoning, decode_block, distance_km};
use crate::model::GridModel;
use crate::score::{BINS, RateMaps, SLICES, UnitScores, rate_maps, slice_range_km};
use crate::trajectory::Generator;

pub(crate) const BG: Rgba = Rgba::rgb(255, 255, 255);
pub(crate) const INK: Rgba = Rgba::rgb(20, 20, 28);
pub(crate) const DIM: Rgba = Rgba::rgb(110, 110, 120);
pub(crate) const TRUE_PATH: Rgba = Rgba::rgb(40, 90, 200);
pub(crate) const DECODED: Rgba = Rgba::rgb(230, 110, 20);
const RECKONED: Rgba = Rgba::rgb(60, 170, 90);
/// Units shown in the rate-map pictures.
pub const TOP_UNITS: usize = 16;

/// Viridis-like colour ramp at `t ∈ [0, 1]`.
pub fn colour_ramp(t: f64) -> Rgba {
    const STOPS: [[f64; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * f).round() as u8;
    Rgba::rgb(c(0), c(1), c(2))
}

pub(crate) fn canvas(w: u32, h: u32) -> Canvas {
    let mut c = Canvas::new(Pixmap::new(w, h).expect("positive picture size"));
    c.fill_rect(0.0, 0.0, w as f32, h as f32, BG);
    c
}

pub(crate) fn save(c: &Canvas, path: &Path) -> Result<(), GridError> {
    let frame = Frame {
        width: c.pixmap.width(),
        height: c.pixmap.height(),
        rgb: c.to_rgb(),
    };
    // Atomic: a temporary file renamed over the picture.
    let tmp = path.with_extension("png.tmp");
    let file = std::fs::File::create(&tmp).map_err(|e| GridError::io(&tmp, e))?;
    explorer_render::write_png(std::io::BufWriter::new(file), &frame)
        .map_err(|e| GridError::Picture(format!("{}: {e}", path.display())))?;
    std::fs::rename(&tmp, path).map_err(|e| GridError::io(path, e))
}

/// Writes `text` to `path` atomically (a temporary file renamed over it).
fn write_text(path: &Path, text: &str) -> Result<(), GridError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(|e| GridError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| GridError::io(path, e))
}

#[allow(clippy::too_many_arguments)]
/// A horizontal colour bar at `(x, y)` of size `w × h` labelled `low` and `high`.
pub(crate) fn colour_bar(
    c: &mut Canvas,
    x: f32,
    y: f32,
    w: f32,
    h: f32,
    low: &str,
    high: &str,
    caption: &str,
) {
    let steps = w as usize;
    for i in 0..steps {
        c.fill_rect(
            x + i as f32,
            y,
            1.0,
            h,
            colour_ramp(i as f64 / (steps - 1) as f64),
        );
    }
    c.stroke_rect(x, y, w, h, Line::solid(INK, 1.0));
    c.text(
        x - 6.0,
        y + h - 1.0,
        low,
        Face::Sans,
        12.0,
        INK,
        Align::Right,
    );
    c.text(
        x + w + 6.0,
        y + h - 1.0,
        high,
        Face::Sans,
        12.0,
        INK,
        Align::Left,
    );
    c.text(
        x + w / 2.0,
        y + h + 16.0,
        caption,
        Face::Sans,
        12.0,
        DIM,
        Align::Center,
    );
}

/// Draws one rate map with its own min–max scaling; empty bins are grey.
pub(crate) fn draw_map(c: &mut Canvas, map: &[f64], x: f32, y: f32, px: f32) -> (f64, f64) {
    draw_square(c, map, BINS, (x, y), px)
}

/// Draws a square `n × n` array (row = y, north up) with its own min–max scaling; `NaN`
/// entries are grey. Returns the range.
pub(crate) fn draw_square(
    c: &mut Canvas,
    map: &[f64],
    n: usize,
    (x, y): (f32, f32),
    px: f32,
) -> (f64, f64) {
    let (lo, hi) = map
        .iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = (hi - lo).max(1e-12);
    for by in 0..n {
        for bx in 0..n {
            let v = map[by * n + bx];
            let colour = if v.is_finite() {
                colour_ramp((v - lo) / span)
            } else {
                Rgba::rgb(200, 200, 200)
            };
            // North (high y) up.
            let row = (n - 1 - by) as f32;
            c.fill_rect(x + bx as f32 * px, y + row * px, px, px, colour);
        }
    }
    c.stroke_rect(x, y, n as f32 * px, n as f32 * px, Line::solid(DIM, 1.0));
    (lo, hi)
}

fn rate_map_picture(
    model: &GridModel,
    maps: &RateMaps,
    scores: &UnitScores,
    slice: usize,
    path: &Path,
) -> Result<(), GridError> {
    let px = 7.0;
    let cell = BINS as f32 * px;
    let (cols, rows) = (4usize, TOP_UNITS.div_ceil(4));
    let (pad, head) = (18.0, 34.0);
    let w = (cols as f32 * (cell + pad) + pad) as u32;
    let h = (70.0 + rows as f32 * (cell + head) + 60.0) as u32;
    let mut c = canvas(w, h);
    let (lo, hi) = slice_range_km(slice);
    c.text(
        w as f32 / 2.0,
        24.0,
        &format!(
            "Top-{TOP_UNITS} units by grid score ({} inputs), altitude {lo:.1}–{hi:.1} km",
            model.config.inputs
        ),
        Face::Bold,
        15.0,
        INK,
        Align::Center,
    );
    c.text(
        w as f32 / 2.0,
        44.0,
        &format!(
            "mean of g over {BINS}×{BINS} x–y bins of the 15 × 15 km box, north up; {} samples",
            maps.samples[slice]
        ),
        Face::Sans,
        12.0,
        DIM,
        Align::Center,
    );
    for (k, &unit) in scores.ranking().iter().take(TOP_UNITS).enumerate() {
        let (col, row) = (k % cols, k / cols);
        let x = pad + col as f32 * (cell + pad);
        let y = 70.0 + row as f32 * (cell + head);
        let (mlo, mhi) = draw_map(&mut c, &maps.maps[unit][slice], x, y + 28.0, px);
        c.text(
            x,
            y + 10.0,
            &format!("unit {unit}: score {:.2}", scores.per_slice[unit][slice]),
            Face::Bold,
            11.0,
            INK,
            Align::Left,
        );
        c.text(
            x,
            y + 24.0,
            &format!("range [{mlo:.2}, {mhi:.2}]"),
            Face::Sans,
            11.0,
            DIM,
            Align::Left,
        );
    }
    let bar_w = 260.0;
    colour_bar(
        &mut c,
        (w as f32 - bar_w) / 2.0,
        h as f32 - 44.0,
        bar_w,
        12.0,
        "map min",
        "map max",
        "each map scaled to its own range",
    );
    save(&c, path)
}

/// A rectangle of a picture, pixels: its top-left corner `(x, y)` and its size.
#[derive(Clone, Copy)]
pub(crate) struct Area {
    pub(crate) x: f32,
    pub(crate) y: f32,
    pub(crate) w: f32,
    pub(crate) h: f32,
}

/// The histogram of `scores` in `plot`: 26 bins over [−1, 1.6], bars and axes labelled
/// `label` (the 3-D network's and the 2-D arena's score pictures).
pub(crate) fn score_histogram(c: &mut Canvas, plot: Area, scores: &[f64], label: &str) {
    let (lo, hi, bins) = (-1.0f64, 1.6f64, 26usize);
    let counts = score_counts(scores, lo, hi, bins);
    let top = *counts.iter().max().unwrap_or(&1).max(&1) as f32;
    draw_score_bars(c, plot, &counts, top, (lo, hi));
    draw_score_axes(c, plot, top, (lo, hi), label);
}

fn histogram_picture(model: &GridModel, scores: &UnitScores, path: &Path) -> Result<(), GridError> {
    let (w, h) = (640u32, 400u32);
    let mut c = canvas(w, h);
    let plot = Area {
        x: 60.0,
        y: 60.0,
        w: 550.0,
        h: 270.0,
    };
    score_histogram(
        &mut c,
        plot,
        &scores.best,
        "grid score (60°, best of the altitude slices)",
    );
    c.text(
        w as f32 / 2.0,
        26.0,
        &format!(
            "Grid scores of the {} bottleneck units ({} inputs)",
            scores.best.len(),
            model.config.inputs
        ),
        Face::Bold,
        15.0,
        INK,
        Align::Center,
    );
    c.text(
        w as f32 / 2.0,
        46.0,
        &format!(
            "{:.1} % of units above 0.3 (dashed line); units per bin",
            100.0 * scores.share_above(0.3)
        ),
        Face::Sans,
        12.0,
        DIM,
        Align::Center,
    );
    save(&c, path)
}

/// The number of grid scores in each of `bins` equal bins over `[lo, hi)`; scores outside
/// it count in the first or the last bin.
pub(crate) fn score_counts(scores: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<usize> {
    let mut counts = vec![0usize; bins];
    for &s in scores {
        let b = (((s - lo) / (hi - lo)) * bins as f64).floor();
        counts[(b.max(0.0) as usize).min(bins - 1)] += 1;
    }
    counts
}

/// The histogram's bars in `plot`, one per bin of `range`, `top` units filling its height;
/// the bins whose centre lies above the 0.3 threshold are drawn in the decoded path's
/// colour.
pub(crate) fn draw_score_bars(
    c: &mut Canvas,
    plot: Area,
    counts: &[usize],
    top: f32,
    range: (f64, f64),
) {
    let (x0, y0, pw, ph) = (plot.x, plot.y, plot.w, plot.h);
    let (lo, hi) = range;
    let bins = counts.len();
    let bw = pw / bins as f32;
    for (i, &n) in counts.iter().enumerate() {
        let bar = ph * n as f32 / top;
        let centre = lo + (i as f64 + 0.5) * (hi - lo) / bins as f64;
        let colour = if centre > 0.3 { DECODED } else { TRUE_PATH };
        c.fill_rect(
            x0 + i as f32 * bw + 1.0,
            y0 + ph - bar,
            bw - 2.0,
            bar,
            colour,
        );
    }
}

/// The histogram's frame and axes in `plot`: the dashed 0.3 threshold, the score ticks of
/// `range` with the axis caption, and the count axis from 0 to `top`.
pub(crate) fn draw_score_axes(
    c: &mut Canvas,
    plot: Area,
    top: f32,
    range: (f64, f64),
    caption: &str,
) {
    let (x0, y0, pw, ph) = (plot.x, plot.y, plot.w, plot.h);
    let (lo, hi) = range;
    c.stroke_rect(x0, y0, pw, ph, Line::solid(INK, 1.0));
    let xs = |v: f64| x0 + ((v - lo) / (hi - lo)) as f32 * pw;
    c.line(
        (xs(0.3), y0),
        (xs(0.3), y0 + ph),
        Line::dashed(INK, 1.5, 5.0, 4.0),
    );
    for t in [-1.0, -0.5, 0.0, 0.5, 1.0, 1.5] {
        c.text(
            xs(t),
            y0 + ph + 16.0,
            &format!("{t:.1}"),
            Face::Sans,
            12.0,
            INK,
            Align::Center,
        );
    }
    c.text(
        x0 - 6.0,
        y0 + 10.0,
        &format!("{}", top as usize),
        Face::Sans,
        12.0,
        INK,
        Align::Right,
    );
    c.text(x0 - 6.0, y0 + ph, "0", Face::Sans, 12.0, INK, Align::Right);
    c.text(
        x0 + pw / 2.0,
        y0 + ph + 36.0,
        caption,
        Face::Sans,
        13.0,
        INK,
        Align::Center,
    );
}

fn trajectory_picture(model: &GridModel, seed: u64, path: &Path) -> Result<f64, GridError> {
    let generator = Generator::with_steps(&model.config, model.config.block_steps);
    let block = generator.block(derive_seed(seed ^ EVAL_SALT ^ 0x7A7A, 0));
    let engine = model.engine();
    let decoded = decode_block(model, &engine, &block);
    let reckoned = dead_reckoning(&block, model.config.tau(), 0.3);
    let (w, h) = (980u32, 520u32);
    let mut c = canvas(w, h);
    let (mx, ms) = (40.0f32, 400.0f32);
    draw_top_down_view(&mut c, (mx, 70.0), ms, &block.map, &decoded);
    // Error over time.
    let plot = Area {
        x: 520.0,
        y: 70.0,
        w: 420.0,
        h: 400.0,
    };
    let errors: Vec<f64> = (0..block.len())
        .map(|t| distance_km(decoded[t], block.map[t]))
        .collect();
    let dr: Vec<f64> = (0..block.len())
        .map(|t| distance_km(reckoned[t], block.map[t]))
        .collect();
    draw_errors_over_time(&mut c, plot, &errors, &dr);
    let mean = errors[1..].iter().sum::<f64>() / (errors.len() - 1) as f64;
    c.text(
        w as f32 / 2.0,
        26.0,
        &format!(
            "Decoded vs true path, one held-out trajectory ({} inputs, level {})",
            model.config.inputs,
            model.config.level.index()
        ),
        Face::Bold,
        15.0,
        INK,
        Align::Center,
    );
    draw_path_legend(&mut c, plot.x, h as f32);
    c.text(
        mx,
        h as f32 - 16.0,
        &format!("mean decoding error {mean:.2} km"),
        Face::Sans,
        12.0,
        INK,
        Align::Left,
    );
    save(&c, path)?;
    Ok(mean)
}

/// The top-down view of the box, north up, in the square of side `ms` at `(mx, my)`: the
/// true path, the decoded one over it, and the start.
fn draw_top_down_view(
    c: &mut Canvas,
    (mx, my): (f32, f32),
    ms: f32,
    truth: &[MapPoint],
    decoded: &[MapPoint],
) {
    let to_px = |p: MapPoint| {
        (
            mx + ((p.x + BOX_HALF_WIDTH) / (2.0 * BOX_HALF_WIDTH)) as f32 * ms,
            my + ((BOX_HALF_WIDTH - p.y) / (2.0 * BOX_HALF_WIDTH)) as f32 * ms,
        )
    };
    c.fill_rect(mx, my, ms, ms, Rgba::rgb(246, 246, 250));
    c.stroke_rect(mx, my, ms, ms, Line::solid(INK, 1.0));
    let path_of = |ps: &[MapPoint]| ps.iter().map(|&p| to_px(p)).collect::<Vec<_>>();
    c.polyline(&path_of(truth), Line::solid(TRUE_PATH, 2.5));
    c.polyline(&path_of(decoded), Line::solid(DECODED, 1.5));
    let (sx, sy) = to_px(truth[0]);
    c.fill_circle(sx, sy, 5.0, INK);
    c.text(
        mx + ms / 2.0,
        my + ms + 18.0,
        "x (km), −7.5 … 7.5",
        Face::Sans,
        12.0,
        DIM,
        Align::Center,
    );
    c.text(
        mx,
        my - 8.0,
        "top-down view, north up (● start)",
        Face::Sans,
        12.0,
        DIM,
        Align::Left,
    );
}

/// The position error over time in `plot`: the decoded path's `errors` and dead
/// reckoning's `dr`, km per step, on an axis from 0 to the largest error rounded up (at
/// least 1 km).
fn draw_errors_over_time(c: &mut Canvas, plot: Area, errors: &[f64], dr: &[f64]) {
    let (ex, ey, ew, eh) = (plot.x, plot.y, plot.w, plot.h);
    let steps = errors.len();
    let emax = errors.iter().chain(dr).copied().fold(1.0, f64::max).ceil();
    c.stroke_rect(ex, ey, ew, eh, Line::solid(INK, 1.0));
    let pt = |t: usize, e: f64| {
        (
            ex + ew * t as f32 / (steps - 1) as f32,
            ey + eh - eh * (e / emax) as f32,
        )
    };
    c.polyline(
        &errors
            .iter()
            .enumerate()
            .map(|(t, &e)| pt(t, e))
            .collect::<Vec<_>>(),
        Line::solid(DECODED, 1.5),
    );
    c.polyline(
        &dr.iter()
            .enumerate()
            .map(|(t, &e)| pt(t, e))
            .collect::<Vec<_>>(),
        Line::solid(RECKONED, 1.5),
    );
    c.text(
        ex - 6.0,
        ey + 10.0,
        &format!("{emax:.0} km"),
        Face::Sans,
        12.0,
        INK,
        Align::Right,
    );
    c.text(ex - 6.0, ey + eh, "0", Face::Sans, 12.0, INK, Align::Right);
    c.text(
        ex + ew / 2.0,
        ey + eh + 18.0,
        &format!("step (0 … {})", steps - 1),
        Face::Sans,
        12.0,
        DIM,
        Align::Center,
    );
    c.text(
        ex,
        ey - 8.0,
        "position error (km)",
        Face::Sans,
        12.0,
        DIM,
        Align::Left,
    );
}

/// The legend of the paths' colours, from `x` along the bottom of a picture of height
/// `h`.
fn draw_path_legend(c: &mut Canvas, x: f32, h: f32) {
    let mut legend = x;
    for (label, colour) in [
        ("true path", TRUE_PATH),
        ("decoded (top-3 place cells)", DECODED),
        ("dead reckoning", RECKONED),
    ] {
        c.fill_rect(legend, h - 22.0, 14.0, 4.0, colour);
        legend +=
            20.0 + c.text(
                legend + 20.0,
                h - 16.0,
                label,
                Face::Sans,
                12.0,
                INK,
                Align::Left,
            ) + 16.0;
    }
}

/// Writes `rates_slice{0,1,2}.png`, `grid_scores.png`, `trajectory.png`, the altitude table
/// `altitude.md` and the per-unit scores `units.csv` into `dir` and
/// returns a text summary (scores, shares, file names).
pub fn write_all(
    model: &GridModel,
    trajectories: usize,
    seed: u64,
    dir: &Path,
) -> Result<String, GridError> {
    let maps = rate_maps(model, trajectories, seed);
    let scores = UnitScores::of(&maps);
    let mut summary = String::new();
    for s in 0..SLICES {
        let path = dir.join(format!("rates_slice{s}.png"));
        rate_map_picture(model, &maps, &scores, s, &path)?;
        let _ = writeln!(summary, "wrote {}", path.display());
    }
    let hist = dir.join("grid_scores.png");
    histogram_picture(model, &scores, &hist)?;
    let _ = writeln!(summary, "wrote {}", hist.display());
    let traj = dir.join("trajectory.png");
    let mean = trajectory_picture(model, seed, &traj)?;
    let _ = writeln!(
        summary,
        "wrote {} (mean decoding error {mean:.2} km)",
        traj.display()
    );
    let top = scores.ranking();
    let shuffled_maps = maps.shuffled(seed);
    let shuffled = UnitScores::of(&shuffled_maps);
    // The untrained control: the same settings and seed, so the same initial weights.
    let untrained_maps = rate_maps(
        &GridModel::new(model.config.clone(), model.seed)?,
        trajectories,
        seed,
    );
    let untrained = UnitScores::of(&untrained_maps);
    let structure = SliceStructure::of(&maps);
    let table = altitude::table(
        &Column {
            scores: &scores,
            structure: &structure,
        },
        &Column {
            scores: &shuffled,
            structure: &SliceStructure::of(&shuffled_maps),
        },
        &Column {
            scores: &untrained,
            structure: &SliceStructure::of(&untrained_maps),
        },
    );
    for (name, text) in [
        ("altitude.md", &table),
        ("units.csv", &altitude::units_csv(&scores, &structure)),
    ] {
        let path = dir.join(name);
        write_text(&path, text)?;
        let _ = writeln!(summary, "wrote {}", path.display());
    }
    let _ = writeln!(
        summary,
        "grid scores over {} units: {:.1} % above 0.3 (best slice; spatially shuffled maps: {:.1} %; the untrained network: {:.1} %), {:.1} % above 0.8; {:.1} % above 0.3 in the middle slice; 90° score: {:.1} % above 0.3 (shuffled {:.1} %, untrained {:.1} %); top unit {} scores {:.2}",
        scores.best.len(),
        100.0 * scores.share_above(0.3),
        100.0 * shuffled.share_above(0.3),
        100.0 * untrained.share_above(0.3),
        100.0 * scores.share_above(0.8),
        100.0 * scores.per_slice.iter().filter(|s| s[1] > 0.3).count() as f64
            / scores.best.len() as f64,
        100.0 * scores.share_above_90(0.3),
        100.0 * shuffled.share_above_90(0.3),
        100.0 * untrained.share_above_90(0.3),
        top[0],
        scores.best[top[0]]
    );
    let _ = writeln!(summary, "\nwhat the altitude slices show:\n{table}");
    Ok(summary.trim_end().to_string())
}
