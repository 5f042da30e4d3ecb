//! `curves.png` (and `curves.svg`) of a run folder: how it learned, from the same series as its TensorBoard
//! file ([`explorer_learn::training::tensorboard::run_scalars`]): the training win rate (a trailing
//! mean of 100 episodes) with every validation's win rate, the mean return, the episode
//! length, and the learner's own diagnostics (critic and policy loss, the policy's entropy,
//! PPO's approximate KL and clip fraction, SAC's temperature or PPO (KL)'s β), against
//! environment steps; and the grid network's training curves ([`write_grid_curves`]: the
//! loss of Eq. 7 and the decoding error against optimiser steps).

use crate::{ProtocolError, Result};
use explorer_learn::training::tensorboard::{Scalar, run_scalars};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// The picture's file name in a run folder.
pub const CURVES_FILE: &str = "curves.png";
/// The same picture as SVG, beside it.
pub const CURVES_SVG_FILE: &str = "curves.svg";
const W: u32 = 1400;
const H: u32 = 1800;

/// One panel: title, y-axis label, its lines (tag, legend, factor on the value), and a tag
/// drawn as points.
struct Panel {
    caption: &'static str,
    y_label: &'static str,
    lines: &'static [(&'static str, &'static str, f64)],
    dots: Option<&'static str>,
}

/// The panels, row by row: how the games went, then what the learner reports of itself.
const PANELS: [Panel; 10] = [
    Panel {
        caption: "win rate (training: last 100 episodes; dots: validation)",
        y_label: "win rate",
        lines: &[("rollout/win_rate", "training", 1.0)],
        dots: Some("eval/win_rate"),
    },
    Panel {
        caption: "mean return (last 100 episodes)",
        y_label: "return",
        lines: &[("rollout/ep_rew_mean", "return", 1.0)],
        dots: None,
    },
    Panel {
        caption: "episode length (last 100 episodes)",
        y_label: "steps",
        lines: &[("rollout/ep_len_mean", "steps", 1.0)],
        dots: None,
    },
    Panel {
        caption: "critic loss",
        y_label: "loss",
        lines: &[("train/critic_loss", "critic", 1.0)],
        dots: None,
    },
    Panel {
        caption: "policy loss",
        y_label: "loss",
        lines: &[("train/actor_loss", "policy", 1.0)],
        dots: None,
    },
    Panel {
        caption: "policy entropy (per decision)",
        y_label: "nats",
        lines: &[("train/entropy_loss", "entropy", -1.0)],
        dots: None,
    },
    Panel {
        caption: "PPO: approximate KL and clip fraction",
        y_label: "value",
        lines: &[
            ("train/approx_kl", "approx KL", 1.0),
            ("train/clip_fraction", "clip fraction", 1.0),
        ],
        dots: None,
    },
    Panel {
        caption: "SAC: temperature alpha; PPO (KL): penalty beta",
        y_label: "coefficient",
        lines: &[("train/alpha", "alpha / beta", 1.0)],
        dots: None,
    },
    Panel {
        caption: "DDPG, TD3, SAC: mean Q(S, A) of the minibatch",
        y_label: "return",
        lines: &[("train/q_mean", "Q", 1.0)],
        dots: None,
    },
    Panel {
        caption: "validation: mean steps of the games",
        y_label: "steps",
        lines: &[],
        dots: Some("eval/mean_steps"),
    },
];

/// The grid network's panels: its loss and how far its decoded position is off.
const GRID_PANELS: [Panel; 2] = [
    Panel {
        caption: "loss (Eq. 7: place- and head-direction-cell cross-entropy)",
        y_label: "loss",
        lines: &[("grid/loss", "minibatch", 1.0)],
        dots: None,
    },
    Panel {
        caption: "decoding error (line: training minibatch; dots: held-out paths)",
        y_label: "km",
        lines: &[("grid/train_error_km", "training", 1.0)],
        dots: Some("grid/heldout_error_km"),
    },
];

/// Line colours (matplotlib's first four).
const COLOURS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

/// The `(step, value)` points of `tag`.
fn series(scalars: &[Scalar], tag: &str) -> Vec<(f64, f64)> {
    scalars
        .iter()
        .filter(|s| s.tag == tag)
        .map(|s| (s.step as f64, f64::from(s.value)))
        .collect()
}

/// A y-range holding every value (a unit range around a constant, `[0, 1]` when empty).
fn y_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| {
        (l.min(y), h.max(y))
    });
    if lo.is_finite() && hi > lo {
        let pad = (hi - lo) * 0.06;
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 0.5, lo + 0.5)
    } else {
        (0.0, 1.0)
    }
}

/// The panels in a grid of `layout` (rows, columns) under `title`, against `x_desc`.
fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    scalars: &[Scalar],
    panels: &[Panel],
    layout: (usize, usize),
    x_desc: &str,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(50);
    head.draw_text(
        title,
        &("sans-serif", 24).into_font().color(&BLACK),
        (20, 12),
    )?;
    let max_step = scalars.iter().map(|s| s.step).max().unwrap_or(1).max(1) as f64;
    for (area, panel) in body.split_evenly(layout).iter().zip(panels) {
        let lines: Vec<(&str, Vec<(f64, f64)>)> = panel
            .lines
            .iter()
            .map(|&(tag, legend, factor)| {
                let points = series(scalars, tag).into_iter();
                (legend, points.map(|(x, y)| (x, factor * y)).collect())
            })
            .filter(|(_, points): &(&str, Vec<_>)| !points.is_empty())
            .collect();
        let dots = panel.dots.map(|d| series(scalars, d)).unwrap_or_default();
        let ys = lines.iter().flat_map(|(_, l)| l.iter()).chain(&dots);
        let (lo, hi) = y_range(ys.map(|p| p.1));
        let caption = if lines.is_empty() && dots.is_empty() {
            format!("{} — none in this run", panel.caption)
        } else {
            panel.caption.to_string()
        };
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .margin_right(30)
            .caption(caption, ("sans-serif", 18))
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..max_step, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(panel.y_label)
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        let legend = lines.len() > 1;
        for ((name, line), colour) in lines.into_iter().zip(COLOURS) {
            let drawn = chart.draw_series(LineSeries::new(line, colour.stroke_width(2)))?;
            if legend {
                drawn.label(name).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            }
        }
        chart.draw_series(
            dots.into_iter()
                .map(|p| Circle::new(p, 5, RGBColor(214, 39, 40).filled())),
        )?;
        if legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(RGBColor(200, 200, 200))
                .label_font(("sans-serif", 14))
                .draw()?;
        }
    }
    Ok(())
}

/// Draws `curves.png` and `curves.svg` of the run folder `run_dir` (atomically) from its
/// `metrics.csv` and `validation.csv`.
pub fn write_curves(run_dir: &Path) -> Result<()> {
    let scalars = run_scalars(run_dir, 0.0)?;
    let title = format!("{}: how it learned", run_dir.display());
    let panels = (&PANELS[..], (5, 2), "environment steps");
    write_png(&run_dir.join(CURVES_FILE), (W, H), &title, &scalars, panels)
}

/// Points of a curve of the grid network's training at most: longer logs are drawn as means
/// of consecutive blocks of steps.
const GRID_POINTS: usize = 2000;

/// Draws the grid network's training curves into `png` and the SVG beside it (atomically)
/// from its training log
/// (`step,loss,train_error_km,heldout_error_km,…` with a header; the held-out error empty
/// between evaluations), written by `explorer grid train`.
pub fn write_grid_curves(log: &Path, png: &Path) -> Result<()> {
    let bad = |what: String| ProtocolError::Malformed {
        path: log.display().to_string(),
        what,
    };
    let text = std::fs::read_to_string(log).map_err(|e| bad(e.to_string()))?;
    let mut rows: Vec<(u64, f64, f64, Option<f64>)> = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |j: usize| f.get(j).and_then(|v| v.parse::<f64>().ok());
        match (
            f.first().and_then(|v| v.parse::<u64>().ok()),
            num(1),
            num(2),
        ) {
            (Some(step), Some(loss), Some(err)) => rows.push((step, loss, err, num(3))),
            _ => {
                return Err(bad(format!(
                    "line {}: not `step,loss,train_error_km,…`",
                    i + 1
                )));
            }
        }
    }
    let block = rows.len().div_ceil(GRID_POINTS).max(1);
    let mut scalars = Vec::new();
    let point = |tag: &str, step: u64, value: f64| Scalar {
        tag: tag.to_string(),
        step,
        wall_time: 0.0,
        value: value as f32,
    };
    for chunk in rows.chunks(block) {
        let n = chunk.len() as f64;
        let step = chunk[chunk.len() - 1].0;
        scalars.push(point(
            "grid/loss",
            step,
            chunk.iter().map(|r| r.1).sum::<f64>() / n,
        ));
        let err = chunk.iter().map(|r| r.2).sum::<f64>() / n;
        scalars.push(point("grid/train_error_km", step, err));
    }
    for &(step, _, _, heldout) in &rows {
        if let Some(e) = heldout {
            scalars.push(point("grid/heldout_error_km", step, e));
        }
    }
    let title = format!("{}: how the grid network learned", log.display());
    let panels = (&GRID_PANELS[..], (1, 2), "optimiser steps");
    write_png(png, (W, 560), &title, &scalars, panels)
}

/// Draws `panels` (in their layout, against their x-axis) into the PNG file `path` and the
/// same picture into an SVG file beside it (`curves.png` → `curves.svg`), both atomically.
fn write_png(
    path: &Path,
    (w, h): (u32, u32),
    title: &str,
    scalars: &[Scalar],
    (panels, layout, x_desc): (&[Panel], (usize, usize), &str),
) -> Result<()> {
    let fail = |e: String| ProtocolError::Malformed {
        path: path.display().to_string(),
        what: format!("drawing the curves: {e}"),
    };
    crate::report::register_font();
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        draw(&root, title, scalars, panels, layout, x_desc).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::report::write_png_file(path, w, h, rgb)?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
        draw(&root, title, scalars, panels, layout, x_desc).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::write_atomic(&path.with_extension("svg"), text.as_bytes())
}
