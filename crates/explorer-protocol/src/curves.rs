//! `curves.png` of a run folder: how it learned, from the same series as its TensorBoard
//! file ([`explorer_learn::tensorboard::run_scalars`]): the training win rate (a trailing
//! mean of 100 episodes) with every validation's win rate, the mean return, the episode
//! length and the critic's loss, against environment steps.

use crate::{ProtocolError, Result};
use explorer_learn::tensorboard::{Scalar, run_scalars};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The picture's file name in a run folder.
pub const CURVES_FILE: &str = "curves.png";
const W: u32 = 1400;
const H: u32 = 900;

/// The panels: title, y-axis label, the line's tag, and a tag drawn as points.
const PANELS: [(&str, &str, &str, Option<&str>); 4] = [
    (
        "win rate (training: last 100 episodes; dots: validation)",
        "win rate",
        "rollout/win_rate",
        Some("eval/win_rate"),
    ),
    (
        "mean return (last 100 episodes)",
        "return",
        "rollout/ep_rew_mean",
        None,
    ),
    (
        "episode length (last 100 episodes)",
        "steps",
        "rollout/ep_len_mean",
        None,
    ),
    (
        "critic loss (per episode)",
        "loss",
        "train/critic_loss",
        None,
    ),
];

/// The `(step, value)` points of `tag`.
fn series(scalars: &[Scalar], tag: &str) -> Vec<(f64, f64)> {
    scalars
        .iter()
        .filter(|s| s.tag == tag)
        .map(|s| (s.step as f64, f64::from(s.value)))
        .collect()
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    scalars: &[Scalar],
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(50);
    head.draw_text(
        title,
        &("sans-serif", 24).into_font().color(&BLACK),
        (20, 12),
    )?;
    let max_step = scalars.iter().map(|s| s.step).max().unwrap_or(1).max(1) as f64;
    for (panel, (caption, y_label, tag, dots)) in body.split_evenly((2, 2)).iter().zip(PANELS) {
        let line = series(scalars, tag);
        let points = dots.map(|d| series(scalars, d)).unwrap_or_default();
        let ys = line.iter().chain(&points).map(|p| p.1);
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| {
            (l.min(y), h.max(y))
        });
        let (lo, hi) = if lo.is_finite() && hi > lo {
            let pad = (hi - lo) * 0.06;
            (lo - pad, hi + pad)
        } else if lo.is_finite() {
            (lo - 0.5, lo + 0.5)
        } else {
            (0.0, 1.0)
        };
        let mut chart = ChartBuilder::on(panel)
            .margin(12)
            .margin_right(30)
            .caption(caption, ("sans-serif", 18))
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..max_step, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("environment steps")
            .y_desc(y_label)
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let blue = RGBColor(31, 119, 180);
        chart.draw_series(LineSeries::new(line, blue.stroke_width(2)))?;
        chart.draw_series(
            points
                .into_iter()
                .map(|p| Circle::new(p, 5, RGBColor(214, 39, 40).filled())),
        )?;
    }
    Ok(())
}

/// Draws `curves.png` of the run folder `run_dir` (atomically) from its `metrics.csv` and
/// `validation.csv`.
pub fn write_curves(run_dir: &Path) -> Result<()> {
    let scalars = run_scalars(run_dir, 0.0)?;
    let path = run_dir.join(CURVES_FILE);
    let fail = |e: String| ProtocolError::Malformed {
        path: path.display().to_string(),
        what: format!("drawing the curves: {e}"),
    };
    crate::report::register_font();
    let title = format!("{}: how it learned", run_dir.display());
    let mut rgb = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (W, H)).into_drawing_area();
        draw(&root, &title, &scalars).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::report::write_png_file(&path, W, H, rgb)
}
