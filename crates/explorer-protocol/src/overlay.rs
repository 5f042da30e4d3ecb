//! `explorer plot`: several run folders in one picture. Runs whose `config.json` differ only
//! in their seed (and id) are one setting, drawn as the mean over its runs with a band from
//! the lowest to the highest; settings are told apart by colour, and the legend names what
//! differs between them in their `config.json`.

use crate::{ProtocolError, Result};
use explorer_learn::training::run_folder::CONFIG_FILE;
use explorer_learn::training::tensorboard::{read_event_dir, run_scalars};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A run's settings, flattened ([`settings`]).
type Settings = BTreeMap<String, String>;
/// `(environment step, value)` points of one run.
type Series = Vec<(f64, f64)>;

/// What `explorer plot` can draw: a series of the runs' TensorBoard file.
pub const METRICS: [(&str, &str, &str); 4] = [
    (
        "win_rate",
        "rollout/win_rate",
        "training win rate (last 100 episodes)",
    ),
    (
        "return",
        "rollout/ep_rew_mean",
        "mean return (last 100 episodes)",
    ),
    (
        "length",
        "rollout/ep_len_mean",
        "episode length (last 100 episodes)",
    ),
    ("validation", "eval/win_rate", "validation win rate"),
];

const W: u32 = 1400;
const H: u32 = 850;
/// Points of the common step grid the runs of a setting are averaged on.
const GRID: usize = 200;
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// A run's `config.json` flattened to `dotted.key → value`, without what differs between
/// seeds of one setting (`seed`, `run_id`, `version`).
fn settings(run: &Path) -> Result<BTreeMap<String, String>> {
    let path = run.join(CONFIG_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| ProtocolError::io(&path, e))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| ProtocolError::malformed(&path, format!("not JSON: {e}")))?;
    let mut out = BTreeMap::new();
    fn walk(prefix: &str, v: &serde_json::Value, out: &mut BTreeMap<String, String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, v) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, v, out);
                }
            }
            other => {
                out.insert(prefix.to_string(), other.to_string());
            }
        }
    }
    walk("", &json, &mut out);
    for k in ["seed", "run_id", "version", "episodes", "max_steps"] {
        out.remove(k);
    }
    Ok(out)
}

/// `(step, value)` at `x` by linear interpolation (`None` outside the run's steps).
fn at(points: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = points.partition_point(|p| p.0 < x);
    match (i.checked_sub(1).map(|j| points[j]), points.get(i)) {
        (_, Some(&(px, py))) if px == x => Some(py),
        (Some((x0, y0)), Some(&(x1, y1))) => Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0)),
        _ => None,
    }
}

/// What the runs of one line share: the settings of our run folders, or the name of a
/// folder of TensorBoard event files (another tool's run, e.g. Stable-Baselines3's) with
/// its seed suffix (`-s1`, SB3's `_1`) taken off, so that the seeds of one setting are one
/// line in both cases.
#[derive(Clone, Debug, PartialEq)]
enum Setting {
    /// A folder written by `explorer train` (its flattened `config.json`).
    Ours(Settings),
    /// A folder of event files only.
    Events(String),
}

/// The name of an event folder without its seed: `sb3-ppo-s2_1` → `sb3-ppo`.
fn events_name(run: &Path) -> String {
    let mut name = run.file_name().map_or_else(
        || run.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    for sep in ["_", "-s"] {
        if let Some((head, tail)) = name.rsplit_once(sep)
            && !head.is_empty()
            && !tail.is_empty()
            && tail.chars().all(|c| c.is_ascii_digit())
        {
            name = head.to_string();
        }
    }
    name
}

/// The runs grouped by setting, in the order first given, each with its runs' `tag` series.
/// A folder with a `config.json` is ours (its curves rebuilt from its own files); any other
/// folder must hold TensorBoard event files, read as they are.
fn load_groups(runs: &[PathBuf], tag: &str) -> Result<Vec<(Setting, Vec<Series>)>> {
    let mut groups: Vec<(Setting, Vec<Series>)> = Vec::new();
    for run in runs {
        let (setting, scalars) = if run.join(CONFIG_FILE).is_file() {
            (Setting::Ours(settings(run)?), run_scalars(run, 0.0)?)
        } else {
            let scalars = read_event_dir(run)?.ok_or_else(|| {
                ProtocolError::usage(format!(
                    "{}: not a run folder (no config.json) and no TensorBoard event files \
                     (events.out.tfevents.*) in it or one folder below; give folders written \
                     by `explorer train` or by a TensorBoard writer (SB3's tensorboard_log)",
                    run.display()
                ))
            })?;
            (Setting::Events(events_name(run)), scalars)
        };
        let mut points: Series = scalars
            .into_iter()
            .filter(|p| p.tag == tag)
            .map(|p| (p.step as f64, f64::from(p.value)))
            .collect();
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        match groups.iter_mut().find(|g| g.0 == setting) {
            Some(g) => g.1.push(points),
            None => groups.push((setting, vec![points])),
        }
    }
    Ok(groups)
}

/// Each group's legend entry: for our runs the `config.json` keys whose values differ
/// between our settings (or the learner's name, when all of ours share one setting), for
/// an event folder its name; with the number of runs.
fn legend_labels(groups: &[(Setting, Vec<Series>)]) -> Vec<String> {
    let ours: Vec<&Settings> = groups
        .iter()
        .filter_map(|g| match &g.0 {
            Setting::Ours(s) => Some(s),
            Setting::Events(_) => None,
        })
        .collect();
    let differing: Vec<&String> = ours
        .first()
        .map(|s| s.keys().collect::<Vec<_>>())
        .unwrap_or_default()
        .into_iter()
        .filter(|k| ours.iter().any(|s| s.get(*k) != ours[0].get(*k)))
        .collect();
    groups
        .iter()
        .map(|(setting, series)| {
            let what = match setting {
                Setting::Events(name) => name.clone(),
                Setting::Ours(s) if differing.is_empty() => {
                    let algo = s.get("learn.algo").map_or("", String::as_str);
                    format!("explorer {}", algo.trim_matches('"'))
                }
                Setting::Ours(s) => differing
                    .iter()
                    .map(|k| format!("{k}={}", s.get(*k).map_or("-", String::as_str)))
                    .collect::<Vec<_>>()
                    .join(", "),
            };
            let what = if what.chars().count() > 110 {
                what.chars().take(108).collect::<String>() + "…"
            } else {
                what
            };
            let runs = series.len();
            format!("{what} ({runs} run{})", if runs == 1 { "" } else { "s" })
        })
        .collect()
}

/// The mean, lowest and highest of a setting's runs at `GRID + 1` steps from 0 to `max_x`,
/// up to where every run has data (so the mean is over all of them).
fn mean_band(series: &[Series], max_x: f64) -> Vec<(f64, f64, f64, f64)> {
    let end = series
        .iter()
        .map(|p| p.last().map_or(0.0, |q| q.0))
        .fold(f64::INFINITY, f64::min);
    (0..=GRID)
        .filter_map(|j| {
            let x = max_x * j as f64 / GRID as f64;
            if x > end {
                return None;
            }
            let vals: Vec<f64> = series.iter().filter_map(|p| at(p, x)).collect();
            (!vals.is_empty()).then(|| {
                let mean = vals.iter().sum::<f64>() / vals.len() as f64;
                let min = vals.iter().copied().fold(f64::INFINITY, f64::min);
                let max = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                (x, mean, min, max)
            })
        })
        .collect()
}

/// Draws `metric` (a name of [`METRICS`]) of `runs` into `out` (a `.png`): our run folders
/// and folders of TensorBoard event files (another tool's runs with the same tags).
pub fn write_overlay(runs: &[PathBuf], metric: &str, out: &Path) -> Result<()> {
    let (tag, caption) = metric_tag(metric)?;
    let groups = load_groups(runs, tag)?;
    let overlay = Overlay::new(caption, &groups);
    let fail = |e: String| ProtocolError::Malformed {
        path: out.display().to_string(),
        what: format!("drawing: {e}"),
    };
    crate::report::register_font();
    let mut rgb = vec![255u8; (W * H * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (W, H)).into_drawing_area();
        overlay.draw(&root).map_err(|e| fail(e.to_string()))?;
        root.present().map_err(|e| fail(e.to_string()))?;
    }
    crate::report::write_png_file(out, W, H, rgb)
}

/// The TensorBoard tag and the caption of `metric` (a name of [`METRICS`]); another name is
/// an input error that lists them.
fn metric_tag(metric: &str) -> Result<(&'static str, &'static str)> {
    let (_, tag, caption) = METRICS
        .iter()
        .find(|m| m.0 == metric)
        .copied()
        .ok_or_else(|| {
            let names: Vec<&str> = METRICS.iter().map(|m| m.0).collect();
            ProtocolError::usage(format!(
                "--metric {metric}: not one of {}",
                names.join(", ")
            ))
        })?;
    Ok((tag, caption))
}

/// One picture of `explorer plot`: a line per setting (the mean of its runs, with a band
/// from the lowest to the highest where it has several), in one colour each, and a legend.
struct Overlay<'a> {
    caption: &'a str,
    /// The settings with their runs' series.
    groups: &'a [(Setting, Vec<Series>)],
    /// The legend entry of each setting ([`legend_labels`]).
    labels: Vec<String>,
    /// The last step of any run (at least 1): the x axis runs from 0 to it.
    max_x: f64,
    /// The y axis: the values of every run, padded by 5 % on each side (0 to 1 without a
    /// span).
    y_range: (f64, f64),
}

impl<'a> Overlay<'a> {
    /// The picture of `groups`, with its legend and the axes' ranges.
    fn new(caption: &'a str, groups: &'a [(Setting, Vec<Series>)]) -> Self {
        let labels = legend_labels(groups);
        let max_x = groups
            .iter()
            .flat_map(|g| g.1.iter().flatten().map(|p| p.0))
            .fold(1.0, f64::max);
        let ys = groups
            .iter()
            .flat_map(|g| g.1.iter().flatten().map(|p| p.1));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), y| {
            (l.min(y), h.max(y))
        });
        let y_range = if lo.is_finite() && hi > lo {
            (lo - (hi - lo) * 0.05, hi + (hi - lo) * 0.05)
        } else {
            (0.0, 1.0)
        };
        Overlay {
            caption,
            groups,
            labels,
            max_x,
            y_range,
        }
    }

    /// Draws the chart, its lines and bands and the legend onto `root`.
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let (lo, hi) = self.y_range;
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .margin(20)
            .caption(self.caption, ("sans-serif", 24))
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..self.max_x, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("environment steps")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (i, ((_, series), label)) in self.groups.iter().zip(&self.labels).enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let grid = mean_band(series, self.max_x);
            if series.len() > 1 && !grid.is_empty() {
                let mut band: Vec<(f64, f64)> = grid.iter().map(|g| (g.0, g.3)).collect();
                band.extend(grid.iter().rev().map(|g| (g.0, g.2)));
                chart.draw_series(std::iter::once(Polygon::new(band, c.mix(0.18).filled())))?;
            }
            chart
                .draw_series(LineSeries::new(
                    grid.iter().map(|g| (g.0, g.1)),
                    c.stroke_width(3),
                ))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font(("sans-serif", 16))
            .draw()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_folders_lose_their_seed_suffix() {
        let name = |s: &str| events_name(Path::new(s));
        assert_eq!(name("runs/sb3-ppo-paper-s2_1"), "sb3-ppo-paper");
        assert_eq!(name("PPO_3"), "PPO");
        assert_eq!(name("sb3-ppo-s12"), "sb3-ppo");
        assert_eq!(name("steps2700000"), "steps2700000");
        assert_eq!(name("_1"), "_1");
    }
}
