//! `explorer report DIR`: Table 3 (ours, and ours beside the paper's) and Figures 7–8 from
//! the finished cells of an experiment folder.
//!
//! - `table3.md`: test WR %, TR % and CT h per algorithm, rows per reward and level, laid out
//!   like the paper's Table 3, mean ± standard deviation over seeds; then the same table with
//!   the paper's value beside each of ours (the transcription in `data/paper_table3.csv`).
//! - `summary.json`: the same numbers, machine-readable.
//! - `fig7.png|svg`: the smoothed MAR (Eq. 23, moving mean over ζ_e = 40 episodes) over the
//!   episodes, `fig8.png|svg`: the smoothed episode BHA; 3 × 4 panels (rows R, R′, R″,
//!   columns levels 0–3), one line per algorithm (mean over seeds), a dashed line at the
//!   train/test boundary.

use crate::cell::{CellSummary, EPISODES_FILE, cell_dir, read_episodes};
use crate::spec::{Cell, ExperimentSpec, Player};
use crate::{ProtocolError, Result, write_atomic, write_json_atomic};
use explorer_game::RewardKind;
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The paper's Table 3, transcribed (reward, level, algorithm, WR %, TR %, CT h).
const PAPER_TABLE3: &str = include_str!("../../../data/paper_table3.csv");
/// The smoothing window of Figures 7–8, episodes (ζ_e of §5.3).
pub const SMOOTHING: usize = 40;
/// The reward functions in the paper's row order.
const REWARDS: [RewardKind; 3] = RewardKind::ALL;

/// The paper's symbol for a reward function.
fn reward_symbol(reward: RewardKind) -> &'static str {
    match reward {
        RewardKind::Distance => "R",
        RewardKind::Facing => "R′",
        RewardKind::Pure => "R″",
    }
}

/// One number of the paper's Table 3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperCell {
    /// WR %.
    pub wr: f64,
    /// TR %.
    pub tr: f64,
    /// CT h.
    pub ct: f64,
}

/// The paper's Table 3 by (reward, level, algorithm).
pub fn paper_table3() -> BTreeMap<(String, u8, String), PaperCell> {
    let mut out = BTreeMap::new();
    for line in PAPER_TABLE3.lines() {
        let f: Vec<&str> = line.split(',').collect();
        if line.starts_with('#') || f.len() != 6 || f[0] == "reward" {
            continue;
        }
        let (Ok(level), Ok(wr), Ok(tr), Ok(ct)) = (
            f[1].parse::<u8>(),
            f[3].parse::<f64>(),
            f[4].parse::<f64>(),
            f[5].parse::<f64>(),
        ) else {
            continue;
        };
        out.insert(
            (f[0].to_string(), level, f[2].to_string()),
            PaperCell { wr, tr, ct },
        );
    }
    out
}

/// Mean and sample standard deviation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
}

impl MeanStd {
    fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        if values.is_empty() {
            return Self::default();
        }
        let mean = values.iter().sum::<f64>() / n;
        let std = if values.len() > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        Self { mean, std }
    }

    fn show(&self, seeds: usize, digits: usize) -> String {
        if seeds > 1 {
            format!("{:.digits$} ± {:.digits$}", self.mean, self.std)
        } else {
            format!("{:.digits$}", self.mean)
        }
    }
}

/// One (reward, level, algorithm) of the table.
#[derive(Clone, Debug, Serialize)]
pub struct TableEntry {
    /// Reward function.
    pub reward: RewardKind,
    /// Level.
    pub level: u8,
    /// Player.
    pub algo: Player,
    /// Finished seeds.
    pub seeds: Vec<u64>,
    /// Test WR %.
    pub wr: MeanStd,
    /// Test TR %.
    pub tr: MeanStd,
    /// CT hours.
    pub ct: MeanStd,
    /// Mean test episode length, steps.
    pub mean_steps: MeanStd,
    /// Training episodes played (fewer than the experiment's `train` when a
    /// `--train-minutes` budget ended training first).
    pub train_episodes: MeanStd,
    /// The paper's numbers, where it has this cell.
    pub paper: Option<PaperCell>,
}

/// What [`write_report`] wrote, and the cells it could not include yet.
#[derive(Clone, Debug)]
pub struct Report {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// The cells not finished (listed in the table's caption and `summary.json`).
    pub unfinished: Vec<Cell>,
    /// The cells taken from JSON-lines files.
    pub imported: Vec<Imported>,
    /// Rows of those files whose cells are not in this experiment (left out).
    pub outside: usize,
}

/// A finished cell taken into the table from a JSON-lines file of cell summaries
/// (`explorer report DIR --cells FILE`), not from the folder.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Imported {
    /// The cell's key.
    pub cell: String,
    /// The file it came from.
    pub file: PathBuf,
    /// Whether it carries its experiment's settings fingerprint (and so was checked).
    pub fingerprinted: bool,
}

/// The file of the folder's own finished cells, one `cell.json` per line: what a later
/// report takes with `--cells`.
pub const CELLS_JSONL: &str = "cells.jsonl";

/// Writes `table3.md`, `summary.json`, `cells.jsonl` and the figures into the experiment
/// folder `dir` from whatever cells are finished there, and from the rows of the JSON-lines
/// files `imports` whose cells belong to the experiment (the table names the missing ones
/// and the imported ones; the figures draw the folder's own cells, whose episodes are there).
pub fn write_report(dir: &Path, imports: &[PathBuf]) -> Result<Report> {
    let spec = ExperimentSpec::load(dir)?;
    let paper = paper_table3();
    let (own, mut unfinished) = load_cells(dir, &spec)?;
    let mut finished = own.clone();
    let (imported, outside) = import_cells(&spec, imports, &mut finished, &mut unfinished)?;
    let entries = table_entries(&spec, &finished, &paper);

    let mut written = Vec::new();
    let table = table3_markdown(&spec, &entries, &unfinished, &imported);
    let path = dir.join("table3.md");
    write_atomic(&path, table.as_bytes())?;
    written.push(path);
    let path = dir.join("summary.json");
    write_json_atomic(
        &path,
        &serde_json::json!({
            "experiment": spec,
            "entries": entries,
            "unfinished": unfinished.iter().map(Cell::id).collect::<Vec<_>>(),
            "imported": imported,
        }),
    )?;
    written.push(path);
    let path = dir.join(CELLS_JSONL);
    let mut lines = String::new();
    for cell in &own {
        lines.push_str(
            &serde_json::to_string(cell).map_err(|e| ProtocolError::malformed(&path, e))?,
        );
        lines.push('\n');
    }
    write_atomic(&path, lines.as_bytes())?;
    written.push(path);

    let curves = load_curves(dir, &spec, &own)?;
    written.extend(write_figures(dir, &spec, &curves)?);
    Ok(Report {
        files: written,
        unfinished,
        imported,
        outside,
    })
}

/// Takes into `finished` the rows of `files` (JSON lines of cell summaries) whose cells are
/// among `unfinished`, and returns them with the count of rows outside the experiment. A
/// row with another settings fingerprint is refused, and so is a cell already in the table
/// with other results; a row without a fingerprint (written before cells carried one) is
/// taken and marked so. A row equal to one in the table is a duplicate, left out.
fn import_cells(
    spec: &ExperimentSpec,
    files: &[PathBuf],
    finished: &mut Vec<CellSummary>,
    unfinished: &mut Vec<Cell>,
) -> Result<(Vec<Imported>, usize)> {
    let ours = spec.settings_fingerprint();
    let (mut imported, mut outside) = (Vec::new(), 0);
    for file in files {
        let text = std::fs::read_to_string(file).map_err(|e| ProtocolError::io(file, e))?;
        let rows = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        for (n, line) in rows {
            let at = format!("{} line {}", file.display(), n + 1);
            let row: CellSummary = serde_json::from_str(line).map_err(|e| {
                ProtocolError::usage(format!(
                    "{at}: not a cell summary ({e}); --cells takes JSON-lines files of \
                     `cell.json` objects, such as a report's {CELLS_JSONL}"
                ))
            })?;
            if let Some(theirs) = row.settings.as_ref().filter(|t| **t != ours) {
                return Err(ProtocolError::usage(format!(
                    "{at}: cell {} comes from an experiment with other settings (fingerprint \
                     {theirs}, this experiment's {ours}); it cannot join this table",
                    row.cell.id()
                )));
            }
            if let Some(done) = finished.iter().find(|s| s.cell == row.cell) {
                if (&done.train, &done.test) != (&row.train, &row.test) {
                    return Err(ProtocolError::usage(format!(
                        "{at}: cell {} is already in the table with other results (test WR \
                         {} against {}); leave one of them out",
                        row.cell.id(),
                        done.test.wr,
                        row.test.wr
                    )));
                }
                continue;
            }
            match unfinished.iter().position(|c| *c == row.cell) {
                Some(i) => {
                    unfinished.remove(i);
                    imported.push(Imported {
                        cell: row.cell.id(),
                        file: file.clone(),
                        fingerprinted: row.settings.is_some(),
                    });
                    finished.push(row);
                }
                None => outside += 1,
            }
        }
    }
    Ok((imported, outside))
}

/// The summaries of the experiment's finished cells, and the cells not finished, in the
/// experiment's cell order.
fn load_cells(dir: &Path, spec: &ExperimentSpec) -> Result<(Vec<CellSummary>, Vec<Cell>)> {
    let mut finished: Vec<CellSummary> = Vec::new();
    let mut unfinished: Vec<Cell> = Vec::new();
    for cell in spec.cells() {
        match CellSummary::load(dir, &cell, spec)? {
            Some(done) => finished.push(done),
            None => unfinished.push(cell),
        }
    }
    Ok((finished, unfinished))
}

/// One table entry per (reward, level, algorithm) with finished cells, in the experiment's
/// order: the mean and standard deviation over its seeds, and the paper's numbers.
fn table_entries(
    spec: &ExperimentSpec,
    finished: &[CellSummary],
    paper: &BTreeMap<(String, u8, String), PaperCell>,
) -> Vec<TableEntry> {
    let mut entries = Vec::new();
    for &reward in &spec.rewards {
        for &level in &spec.levels {
            for &algo in &spec.algos {
                let cells: Vec<&CellSummary> = finished
                    .iter()
                    .filter(|s| {
                        s.cell.reward == reward && s.cell.level == level && s.cell.algo == algo
                    })
                    .collect();
                if cells.is_empty() {
                    continue;
                }
                let pick = |f: fn(&CellSummary) -> f64| {
                    MeanStd::of(&cells.iter().map(|c| f(c)).collect::<Vec<_>>())
                };
                entries.push(TableEntry {
                    reward,
                    level,
                    algo,
                    seeds: cells.iter().map(|c| c.cell.seed).collect(),
                    wr: pick(|c| 100.0 * c.test.wr),
                    tr: pick(|c| 100.0 * c.test.tr),
                    ct: pick(|c| c.ct_hours),
                    mean_steps: pick(|c| c.test.mean_steps),
                    train_episodes: pick(|c| c.train.episodes as f64),
                    paper: paper
                        .get(&(reward.name().to_string(), level, algo.name().to_string()))
                        .copied(),
                });
            }
        }
    }
    entries
}

/// Draws Figures 7 (MAR) and 8 (BHA) from `curves` into `dir`, each as a PNG and an SVG.
/// Returns the files written, in that order.
fn write_figures(dir: &Path, spec: &ExperimentSpec, curves: &Curves) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (name, metric, title) in [
        (
            "fig7",
            Metric::Mar,
            "Figure 7: MAR (Eq. 23), moving mean over 40 episodes",
        ),
        (
            "fig8",
            Metric::Bha,
            "Figure 8: episode BHA, moving mean over 40 episodes",
        ),
    ] {
        let mut fig = Figure {
            separate_segments: true,
            spec,
            curves,
            metric,
            title,
        };
        let png = dir.join(format!("{name}.png"));
        fig.write_png(&png)?;
        written.push(png);
        fig.separate_segments = false;
        let svg = dir.join(format!("{name}.svg"));
        fig.write_svg(&svg)?;
        written.push(svg);
    }
    Ok(written)
}

/// The text of `table3.md`: the caption, Table 3 (ours), ours beside the paper's, the
/// training episodes played (with a training budget), the mean test episode length, and the
/// cells not finished.
fn table3_markdown(
    spec: &ExperimentSpec,
    entries: &[TableEntry],
    unfinished: &[Cell],
    imported: &[Imported],
) -> String {
    let mut s = table3_caption(spec);
    let table = Table3::new(spec, entries);
    table.rows(
        &mut s,
        &|reward, level, a| match table.entry(reward, level, a) {
            Some(e) => {
                let n = e.seeds.len();
                format!(
                    " {} | {} | {} |",
                    e.wr.show(n, 2),
                    e.tr.show(n, 2),
                    e.ct.show(n, 3)
                )
            }
            None => " — | — | — |".into(),
        },
    );
    s.push_str("\n## Ours beside the paper's (ours / paper)\n\n");
    s.push_str(
        "The paper's values are its Table 3 (`data/paper_table3.csv`); it has no Expert. The \
         paper's game used the released game's body sizes (`--bodies reference`).\n\n",
    );
    let paper = paper_table3();
    table.rows(&mut s, &|reward, level, a| {
        let e = table.entry(reward, level, a);
        let p = paper
            .get(&(reward.to_string(), level, a.to_string()))
            .copied();
        let pair = |ours: Option<f64>, theirs: Option<f64>, d: usize| {
            let show = |v: Option<f64>| v.map_or("—".to_string(), |v| format!("{v:.d$}"));
            format!("{} / {}", show(ours), show(theirs))
        };
        format!(
            " {} | {} | {} |",
            pair(e.map(|e| e.wr.mean), p.map(|p| p.wr), 2),
            pair(e.map(|e| e.tr.mean), p.map(|p| p.tr), 2),
            pair(e.map(|e| e.ct.mean), p.map(|p| p.ct), 3),
        )
    });
    let budget = match (spec.train_minutes, spec.train_steps) {
        (Some(m), None) => Some(format!("at most {m} minutes per learner cell")),
        (None, Some(n)) => Some(format!("at most {n} environment steps per learner cell")),
        (Some(m), Some(n)) => Some(format!(
            "at most {m} minutes and {n} environment steps per learner cell"
        )),
        (None, None) => None,
    };
    if let Some(budget) = budget {
        table.one_value(
            &mut s,
            &format!("Training episodes played (training budget: {budget})"),
            &|e| format!("{:.0}", e.train_episodes.mean),
        );
    }
    table.one_value(
        &mut s,
        "Mean test episode length (steps; a win ends an episode early)",
        &|e| format!("{:.1}", e.mean_steps.mean),
    );
    s.push_str(&imported_caption(imported));
    if !unfinished.is_empty() {
        s.push_str(&format!(
            "\nNot finished ({}): {}. Continue with `explorer experiment --resume --out DIR`.\n",
            unfinished.len(),
            unfinished
                .iter()
                .map(Cell::id)
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    s
}

/// The table's note on the cells taken from files (none without any).
fn imported_caption(imported: &[Imported]) -> String {
    if imported.is_empty() {
        return String::new();
    }
    let mut files: Vec<&Path> = imported.iter().map(|i| i.file.as_path()).collect();
    files.dedup();
    let names = |trusted_only: bool| {
        let picked = imported
            .iter()
            .filter(|i| !(trusted_only && i.fingerprinted));
        picked.map(|i| i.cell.as_str()).collect::<Vec<_>>()
    };
    let unchecked = names(true);
    let mut s = format!(
        "\nImported from {} ({} cells; Figures 7–8 leave them out, their episodes are not \
         here): {}.\n",
        files
            .iter()
            .map(|f| format!("`{}`", f.display()))
            .collect::<Vec<_>>()
            .join(", "),
        imported.len(),
        names(false).join(", ")
    );
    if !unchecked.is_empty() {
        s.push_str(&format!(
            "Of these, {} carry no settings fingerprint (written before cells carried one) \
             and were taken on trust: {}.\n",
            unchecked.len(),
            unchecked.join(", ")
        ));
    }
    s
}

/// The title of `table3.md` and its caption: the recipe, the game, the learners' settings
/// and training signal, the episodes and seeds, what CT measures, and the training budget.
fn table3_caption(spec: &ExperimentSpec) -> String {
    let mut s = String::new();
    let seeds = spec
        .seeds
        .iter()
        .map(u64::to_string)
        .collect::<Vec<_>>()
        .join(", ");
    s.push_str("# Table 3 — test WR %, TR %, CT h\n\n");
    s.push_str(&format!(
        "Recipe `{}`: bodies `{}`, collision `{}`, learner preset `{}`{}, learner observation \
         `{}`{}; {} \
         episodes per cell, the first {} train and the last {} test (frozen, deterministic policy); seeds {seeds} (mean ± std \
         over seeds where there are several). CT is the training wall time on this machine; \
         for Random and the Expert the time they took to play the training episodes. \
         {}Written by `explorer report` (version {}).\n\n",
        serde_name(spec.recipe),
        spec.bodies,
        spec.collision,
        serde_name(spec.preset),
        if spec.settings.is_empty() {
            String::new()
        } else {
            format!(" with `{}`", spec.settings.join(" "))
        },
        spec.obs,
        learner_side_caption(spec),
        spec.episodes,
        spec.train,
        spec.episodes - spec.train,
        budget_caption(spec),
        env!("CARGO_PKG_VERSION"),
    ));
    s
}

/// The caption's sentence on a training budget (none without one).
fn budget_caption(spec: &ExperimentSpec) -> String {
    let limit = match (spec.train_minutes, spec.train_steps) {
        (None, None) => return String::new(),
        (Some(m), None) => format!("{m} minutes"),
        (None, Some(n)) => format!("{n} environment steps"),
        (Some(m), Some(n)) => format!("{m} minutes or {n} environment steps"),
    };
    format!(
        "Each learner trained for {} episodes or {limit} (at most; a folder combined from \
         several experiments may hold cells of smaller budgets), whichever ended first: the \
         training episodes each one played are listed below. ",
        spec.train
    )
}

/// The name a value serialises to (a recipe's or a preset's), or nothing when it is not a
/// string.
fn serde_name(value: impl Serialize) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

/// The caption's words for the learner side: the search bonus and the win bonus (training
/// signal only), the decision interval, relative actions, and the validation games that
/// choose the tested checkpoint.
fn learner_side_caption(spec: &ExperimentSpec) -> String {
    let mut s = String::new();
    if spec.side.search_bonus > 0.0 {
        s.push_str(&format!(
            ", search bonus {} per newly swept cell (training signal only)",
            spec.side.search_bonus
        ));
    }
    s.push_str(&win_bonus_caption(spec));
    if let Some(interval) = spec.side.decision.interval_s {
        s.push_str(&format!(
            ", one decision every {interval} s (the action held between; rewards per {} in the \
             training signal)",
            spec.side.decision.reward_scale.name()
        ));
    }
    if spec.side.decision.actions == explorer_learn::adapters::decision::ActionFrame::Velocity {
        s.push_str(", actions relative to the flight direction");
    }
    if let Some(v) = spec.validation {
        s.push_str(&format!(
            ", the best checkpoint on {} validation games every {} episodes tested",
            v.games, v.every
        ));
    }
    s
}

/// The tables of `table3.md`: one row per reward (in the paper's order) and level of the
/// experiment, columns per algorithm.
struct Table3<'a> {
    spec: &'a ExperimentSpec,
    entries: &'a [TableEntry],
    /// The experiment's rewards in the paper's row order.
    rewards: Vec<RewardKind>,
}

impl<'a> Table3<'a> {
    /// The tables of `entries`, laid out by the experiment `spec`.
    fn new(spec: &'a ExperimentSpec, entries: &'a [TableEntry]) -> Self {
        let rewards: Vec<RewardKind> = REWARDS
            .iter()
            .copied()
            .filter(|r| spec.rewards.contains(r))
            .collect();
        Table3 {
            spec,
            entries,
            rewards,
        }
    }

    /// The entry of (reward, level, algorithm), if any of its cells is finished.
    fn entry(&self, reward: RewardKind, level: u8, algo: Player) -> Option<&'a TableEntry> {
        self.entries
            .iter()
            .find(|e| e.reward == reward && e.level == level && e.algo == algo)
    }

    /// Appends the header of a table with three columns (WR, TR, CT) per algorithm.
    fn header(&self, s: &mut String) {
        s.push_str("| Reward | Level |");
        for a in &self.spec.algos {
            s.push_str(&format!(" {} WR | TR | CT |", a.display_name()));
        }
        s.push_str("\n|---|---|");
        for _ in &self.spec.algos {
            s.push_str("---:|---:|---:|");
        }
        s.push('\n');
    }

    /// Appends a table with three columns per algorithm: its header, then one row per reward
    /// and level (the reward's symbol on its first row), whose columns `cell` writes.
    fn rows(&self, s: &mut String, cell: &dyn Fn(RewardKind, u8, Player) -> String) {
        self.header(s);
        for &reward in &self.rewards {
            for (i, &level) in self.spec.levels.iter().enumerate() {
                let label = if i == 0 { reward_symbol(reward) } else { "" };
                s.push_str(&format!("| {label} | {level} |"));
                for &a in &self.spec.algos {
                    s.push_str(&cell(reward, level, a));
                }
                s.push('\n');
            }
        }
    }

    /// Appends a section `title` with a table of one value per algorithm (`value` of its
    /// entry, `—` without one).
    fn one_value(&self, s: &mut String, title: &str, value: &dyn Fn(&TableEntry) -> String) {
        s.push_str(&format!("\n## {title}\n\n| Reward | Level |"));
        for a in &self.spec.algos {
            s.push_str(&format!(" {} |", a.display_name()));
        }
        s.push_str("\n|---|---|");
        for _ in &self.spec.algos {
            s.push_str("---:|");
        }
        s.push('\n');
        for &reward in &self.rewards {
            for &level in &self.spec.levels {
                s.push_str(&format!("| {} | {level} |", reward_symbol(reward)));
                for &a in &self.spec.algos {
                    let v = self.entry(reward, level, a).map_or("—".to_string(), value);
                    s.push_str(&format!(" {v} |"));
                }
                s.push('\n');
            }
        }
    }
}

/// Which per-episode value a figure shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Metric {
    Mar,
    Bha,
}

/// Per-episode MAR and BHA of one (reward, level, algorithm), averaged over seeds.
struct Curve {
    mar: Vec<f64>,
    bha: Vec<f64>,
}

/// (reward, level, algorithm).
type Key = (String, u8, String);
type Curves = BTreeMap<Key, Curve>;

fn load_curves(dir: &Path, spec: &ExperimentSpec, finished: &[CellSummary]) -> Result<Curves> {
    // Per key and episode: sums of MAR and BHA over the seeds that played it, and their
    // count (a cell whose training budget ended early has no rows for the rest of its
    // training episodes).
    type Sums = (Vec<f64>, Vec<f64>, Vec<u32>);
    let n = spec.episodes as usize;
    let mut sums: BTreeMap<Key, Sums> = BTreeMap::new();
    for s in finished {
        let lines = read_episodes(&cell_dir(dir, &s.cell).join(EPISODES_FILE))?;
        let key = (
            s.cell.reward.name().to_string(),
            s.cell.level,
            s.cell.algo.name().to_string(),
        );
        let entry = sums
            .entry(key)
            .or_insert_with(|| (vec![0.0; n], vec![0.0; n], vec![0; n]));
        for l in &lines {
            let e = l.episode as usize;
            if e < n {
                entry.0[e] += l.report.mean_accumulated_reward;
                entry.1[e] += l.report.bha;
                entry.2[e] += 1;
            }
        }
    }
    Ok(sums
        .into_iter()
        .map(|(k, (mar, bha, count))| {
            let mean = |v: Vec<f64>| {
                let m: Vec<f64> = v
                    .iter()
                    .zip(&count)
                    .map(|(x, &c)| if c > 0 { x / f64::from(c) } else { f64::NAN })
                    .collect();
                smooth(&m)
            };
            (
                k,
                Curve {
                    mar: mean(mar),
                    bha: mean(bha),
                },
            )
        })
        .collect())
}

/// Trailing moving mean over the episodes played among the last [`SMOOTHING`] (shorter at
/// the start). Episodes not played are NaN in `v` and stay NaN in the result.
pub fn smooth(v: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(v.len());
    let (mut sum, mut count) = (0.0, 0usize);
    for i in 0..v.len() {
        if v[i].is_finite() {
            sum += v[i];
            count += 1;
        }
        if i >= SMOOTHING && v[i - SMOOTHING].is_finite() {
            sum -= v[i - SMOOTHING];
            count -= 1;
        }
        out.push(if v[i].is_finite() && count > 0 {
            sum / count as f64
        } else {
            f64::NAN
        });
    }
    out
}

/// The runs of consecutive played episodes of a curve, thinned to at most [`MAX_POINTS`]
/// points per line: each run is drawn as its own line, so gaps stay gaps.
fn runs(v: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let step = (v.len() / MAX_POINTS).max(1);
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for (i, &y) in v.iter().enumerate() {
        if !y.is_finite() {
            if !current.is_empty() {
                out.push(std::mem::take(&mut current));
            }
            continue;
        }
        let last_of_run = i + 1 == v.len() || !v[i + 1].is_finite();
        if i % step == 0 || last_of_run || current.is_empty() {
            current.push((i as f64, y));
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// A figure that could not be drawn or encoded.
fn figure_error(path: &Path, e: impl std::fmt::Display) -> ProtocolError {
    ProtocolError::Figure {
        path: path.display().to_string(),
        what: e.to_string(),
    }
}

/// The colour of a player's line.
fn colour(algo: Player) -> RGBColor {
    match algo {
        Player::Random => RGBColor(140, 140, 140),
        Player::Expert => RGBColor(20, 20, 20),
        Player::Learner(a) => {
            let [r, g, b] = explorer_learn::registry::entry(a).colour;
            RGBColor(r, g, b)
        }
    }
}

struct Figure<'a> {
    /// Draw lines segment by segment (for the bitmap backend, see `draw_panel`).
    separate_segments: bool,
    spec: &'a ExperimentSpec,
    curves: &'a Curves,
    metric: Metric,
    title: &'a str,
}

const FIG_W: u32 = 1800;
const FIG_H: u32 = 1150;
/// At most this many points per line (SVG size).
const MAX_POINTS: usize = 800;

/// Encodes an RGB picture drawn by plotters as a PNG and writes it to `path` atomically.
pub(crate) fn write_png_file(path: &Path, width: u32, height: u32, rgb: Vec<u8>) -> Result<()> {
    let frame = explorer_render::Frame { width, height, rgb };
    let mut bytes = Vec::new();
    explorer_render::write_png(&mut bytes, &frame).map_err(|e| figure_error(path, e))?;
    write_atomic(path, &bytes)
}

pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            explorer_render::text::sans_font_bytes(),
        );
    });
}

impl<'a> Figure<'a> {
    fn write_png(&self, path: &Path) -> Result<()> {
        register_font();
        let mut rgb = vec![255u8; (FIG_W * FIG_H * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, (FIG_W, FIG_H)).into_drawing_area();
            self.draw(&root).map_err(|e| figure_error(path, e))?;
            root.present().map_err(|e| figure_error(path, e))?;
        }
        write_png_file(path, FIG_W, FIG_H, rgb)
    }

    fn write_svg(&self, path: &Path) -> Result<()> {
        register_font();
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, (FIG_W, FIG_H)).into_drawing_area();
            self.draw(&root).map_err(|e| figure_error(path, e))?;
            root.present().map_err(|e| figure_error(path, e))?;
        }
        write_atomic(path, text.as_bytes())
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let (head, body) = root.split_vertically(90);
        head.draw_text(
            &format!(
                "{} — bodies {}, {} episodes ({} train | test)",
                self.title, self.spec.bodies, self.spec.episodes, self.spec.train
            ),
            &("sans-serif", 26).into_font().color(&BLACK),
            (20, 12),
        )?;
        // The shared legend.
        let mut x = 20;
        for &algo in &self.spec.algos {
            let c = colour(algo);
            head.draw(&PathElement::new(
                vec![(x, 66), (x + 34, 66)],
                c.stroke_width(4),
            ))?;
            head.draw_text(
                algo.display_name(),
                &("sans-serif", 20).into_font().color(&BLACK),
                (x + 42, 55),
            )?;
            x += 60 + 12 * algo.display_name().len() as i32 + 20;
        }
        head.draw(&PathElement::new(
            vec![(x, 66), (x + 34, 66)],
            ShapeStyle::from(&RGBColor(90, 90, 90)).stroke_width(1),
        ))?;
        head.draw_text(
            "train | test boundary",
            &("sans-serif", 20).into_font().color(&BLACK),
            (x + 42, 55),
        )?;

        let panels = body.split_evenly((3, 4));
        for (i, panel) in panels.iter().enumerate() {
            let reward = REWARDS[i / 4];
            let level = (i % 4) as u8;
            self.draw_panel(panel, reward, level)?;
        }
        Ok(())
    }

    fn draw_panel<DB: DrawingBackend>(
        &self,
        panel: &DrawingArea<DB, Shift>,
        reward: RewardKind,
        level: u8,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        let caption = format!("{}, level {level}", reward_symbol(reward));
        let lines = self.panel_lines(reward, level);
        if lines.is_empty() {
            panel.draw_text(
                &format!("{caption}: not run"),
                &("sans-serif", 18)
                    .into_font()
                    .color(&RGBColor(150, 150, 150)),
                (20, 20),
            )?;
            return Ok(());
        }
        let (lo, hi) = y_range(&lines);
        let n = self.spec.episodes as f64;
        let mut chart = ChartBuilder::on(panel)
            .margin(10)
            .margin_right(30)
            .caption(caption, ("sans-serif", 20))
            .x_label_area_size(32)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..n, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("episode")
            .y_desc(match self.metric {
                Metric::Mar => "MAR",
                Metric::Bha => "BHA",
            })
            .x_labels(5)
            .y_labels(5)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.2}"))
            .label_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()?;
        for (algo, v) in &lines {
            let style = colour(**algo).stroke_width(2);
            for points in runs(v) {
                if self.separate_segments {
                    // The bitmap backend joins thick polylines with unbounded miters, which
                    // shoot far out of the panel at the sharp one-episode spikes (a spawn
                    // next to the station, won on step 1): draw the segments one by one.
                    chart.draw_series(
                        points
                            .windows(2)
                            .map(|w| PathElement::new(vec![w[0], w[1]], style)),
                    )?;
                } else {
                    chart.draw_series(LineSeries::new(points, style))?;
                }
            }
        }
        let t = self.spec.train as f64;
        chart.draw_series(DashedLineSeries::new(
            vec![(t, lo), (t, hi)],
            6,
            4,
            ShapeStyle::from(&RGBColor(90, 90, 90)).stroke_width(1),
        ))?;
        Ok(())
    }

    /// The lines of the panel of (reward, level): the figure's metric per algorithm that
    /// has a curve there, in the experiment's algorithm order.
    fn panel_lines(&self, reward: RewardKind, level: u8) -> Vec<(&'a Player, &'a Vec<f64>)> {
        self.spec
            .algos
            .iter()
            .filter_map(|a| {
                self.curves
                    .get(&(reward.name().to_string(), level, a.name().to_string()))
                    .map(|c| {
                        (
                            a,
                            match self.metric {
                                Metric::Mar => &c.mar,
                                Metric::Bha => &c.bha,
                            },
                        )
                    })
            })
            .collect()
    }
}

/// The y range of a panel's `lines`: their finite values (0 to 1 without any), padded by
/// 6 % of the span (at least 0.001) on each side.
fn y_range(lines: &[(&Player, &Vec<f64>)]) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, v) in lines {
        for &y in v.iter().filter(|y| y.is_finite()) {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if !(lo.is_finite() && hi.is_finite()) {
        (lo, hi) = (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.06).max(1e-3);
    (lo - pad, hi + pad)
}

/// The caption's words for the learners' win bonus (training signal only), per reward when
/// the recipe's differs by reward.
fn win_bonus_caption(spec: &ExperimentSpec) -> String {
    match spec.win_bonus_by_reward {
        Some(b) => format!(
            ", win bonus {} / {} / {} with R / R′ / R″ (training signal only)",
            b.distance, b.facing, b.pure
        ),
        None if spec.side.win_bonus > 0.0 => format!(
            ", win bonus {} on the ramming step (training signal only)",
            spec.side.win_bonus
        ),
        None => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothing_is_a_trailing_mean_that_skips_unplayed_episodes() {
        let v: Vec<f64> = (0..100).map(f64::from).collect();
        let s = smooth(&v);
        assert_eq!(s[0], 0.0);
        assert_eq!(s[1], 0.5);
        // Episodes 60..=99: mean 79.5.
        assert!((s[99] - 79.5).abs() < 1e-12);
        let mut gap = v.clone();
        for x in &mut gap[10..50] {
            *x = f64::NAN;
        }
        let s = smooth(&gap);
        assert!(s[10..50].iter().all(|x| x.is_nan()));
        // Episode 50's window (11..=50) holds only episode 50.
        assert_eq!(s[50], 50.0);
        let r = runs(&s);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].last().unwrap().0, 9.0);
        assert_eq!(r[1].first().unwrap().0, 50.0);
    }

    #[test]
    fn the_paper_table_is_complete() {
        let t = paper_table3();
        // 3 rewards × 4 levels × (Random + 5 learners).
        assert_eq!(t.len(), 72);
        let c = t[&("facing".to_string(), 0, "a3c".to_string())];
        assert_eq!((c.wr, c.tr, c.ct), (99.96, 62.24, 0.64));
    }
}
