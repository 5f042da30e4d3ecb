//! The run folder, in one place: what every training run writes and what resuming, evaluating
//! and the experiment protocol read back.
//!
//! A run folder holds `metrics.csv` (one row per training episode, in episode order, written
//! by `RunLog`), `checkpoint/` (the last checkpoint, [`crate::training::checkpoint`]; `state.json`'s
//! counters are a [`RunState`]), optionally `validation.csv` and `policy/` (checkpoint
//! selection, [`crate::training::session::train_validated`]), and the caller's `config.json`
//! ([`write_config`]). Every file but the append-only `metrics.csv` is written atomically
//! (a temporary file, then a rename); `metrics.csv` is repaired on resume (`resume_csv`).
//! One process at a time writes a folder: it holds the folder's [`FolderLock`].

use crate::LearnError;
use crate::adapters::env::{EpisodeSummary, Outcome};
use crate::common::{Agent, UpdateStats};
use crate::training::checkpoint::{self, TensorMap};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The metrics file of a run.
pub const METRICS_FILE: &str = "metrics.csv";
/// The checkpoint folder of a run.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// The resolved settings of a run, written by the caller with [`write_config`].
pub const CONFIG_FILE: &str = "config.json";
/// Header of `metrics.csv`. `wall_s` (seconds since the run started, summed over resumed
/// sessions) is last, the only column that differs between identical runs.
/// The learner's diagnostics (`critic_loss` … `q_mean`) are an [`UpdateStats`].
pub const CSV_HEADER: &str = "episode,steps,return,outcome,mar,bha,facing,total_steps,updates,critic_loss,actor_loss,alpha,entropy,approx_kl,clip_fraction,q_mean,wall_s";

/// The header before `q_mean` (session 12): a run written with it is resumed with the
/// column added (0, as the learners before it reported none) by [`resume_csv`].
const CSV_HEADER_BEFORE_Q: &str = "episode,steps,return,outcome,mar,bha,facing,total_steps,updates,critic_loss,actor_loss,alpha,entropy,approx_kl,clip_fraction,wall_s";

/// One row of `metrics.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EpisodeRow {
    /// Episode index (0-based).
    pub episode: u64,
    /// The environment's report.
    pub report: EpisodeSummary,
    /// Environment steps so far in the run.
    pub total_steps: u64,
    /// Gradient updates so far.
    pub updates: u64,
    /// Mean update statistics over the episode.
    pub stats: UpdateStats,
    /// Seconds since the run started.
    pub wall_s: f64,
}

impl EpisodeRow {
    /// The CSV line (without newline).
    pub fn csv(&self) -> String {
        let r = &self.report;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
            self.episode,
            r.steps,
            r.episode_return,
            r.outcome.name(),
            r.mean_accumulated_reward,
            r.bha,
            r.facing_angle,
            self.total_steps,
            self.updates,
            self.stats.critic_loss,
            self.stats.actor_loss,
            self.stats.alpha,
            self.stats.entropy,
            self.stats.approx_kl,
            self.stats.clip_fraction,
            self.stats.q_mean,
            self.wall_s
        )
    }
}

/// A row of `metrics.csv` read back: the columns the file holds (the report's
/// `steps_in_range` and `min_distance` are not written).
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsLine {
    /// Episode index.
    pub episode: u64,
    /// How it ended.
    pub outcome: Outcome,
    /// Its steps.
    pub steps: u32,
    /// Its return.
    pub episode_return: f64,
    /// MAR (Eq. 23).
    pub mar: f64,
    /// Behaviour angle.
    pub bha: f64,
    /// Facing angle.
    pub facing: f64,
    /// Seconds since the run started, at its end.
    pub wall_s: f64,
}

/// Reads the first `rows` rows of a `metrics.csv` by column name, with an error naming the
/// file and what is wrong.
pub fn read_metrics(path: &Path, rows: u64) -> Result<Vec<MetricsLine>, LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let bad = |what: String| LearnError::Checkpoint(format!("{}: {what}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|c| *c == name)
            .ok_or_else(|| bad(format!("no column `{name}`")))
    };
    let cols = [
        "episode", "outcome", "steps", "return", "mar", "bha", "facing", "wall_s",
    ]
    .map(col);
    let [ep, outcome, steps, ret, mar, bha, facing, wall] = {
        let mut out = [0usize; 8];
        for (o, c) in out.iter_mut().zip(cols) {
            *o = c?;
        }
        out
    };
    let mut out = Vec::with_capacity(rows as usize);
    for (i, line) in lines.take(rows as usize).enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let row_err = || bad(format!("row {} is malformed: `{line}`", i + 1));
        let get = |k: usize| f.get(k).copied().ok_or_else(row_err);
        let num = |k: usize| get(k)?.parse::<f64>().map_err(|_| row_err());
        out.push(MetricsLine {
            episode: get(ep)?.parse().map_err(|_| row_err())?,
            outcome: Outcome::from_name(get(outcome)?).ok_or_else(row_err)?,
            steps: get(steps)?.parse().map_err(|_| row_err())?,
            episode_return: num(ret)?,
            mar: num(mar)?,
            bha: num(bha)?,
            facing: num(facing)?,
            wall_s: num(wall)?,
        });
    }
    if (out.len() as u64) < rows {
        return Err(bad(format!("{} rows, {rows} expected", out.len())));
    }
    Ok(out)
}

/// The `wall_s` of a `metrics.csv`'s last row (0 when it has none or cannot be read).
pub fn last_wall_s(path: &Path) -> f64 {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| {
            t.lines()
                .skip(1)
                .last()
                .and_then(|l| l.rsplit(',').next().and_then(|w| w.parse().ok()))
        })
        .unwrap_or(0.0)
}

/// Counters of a run, stored in the checkpoint's `state.json` beside the learner's state.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunState {
    /// Next episode to run (= rows in `metrics.csv`).
    pub episode: u64,
    /// Environment steps of the run.
    pub total_steps: u64,
    /// Wall-clock seconds of the run at the last checkpoint.
    pub wall_s: f64,
}

impl RunState {
    fn from_json(v: &serde_json::Value) -> Result<Self, LearnError> {
        serde_json::from_value(v.clone())
            .map_err(|e| LearnError::Checkpoint(format!("state.json: {e}")))
    }
}

/// `metrics.csv` as a run writes it (rows in episode order) and the atomic `checkpoint/`,
/// with the run's counters and its wall clock across sessions.
pub(crate) struct RunLog {
    csv_path: PathBuf,
    csv: std::fs::File,
    ckpt_dir: PathBuf,
    /// The run's counters.
    pub state: RunState,
    start: Instant,
    wall_offset: f64,
    /// The run's id from its `config.json`, written into every checkpoint.
    run_id: Option<String>,
    /// What the run is ([`run_summary`]), written into every checkpoint.
    summary: Option<serde_json::Value>,
    /// CRC-32C of `metrics.csv` as written so far, kept in every checkpoint
    /// ([`METRICS_CHECKSUM_KEY`]) so that a resumed run refuses a file that is not the one
    /// its checkpoint was saved with.
    csv_crc: u32,
}

/// The key of `metrics.csv`'s checksum (up to the checkpoint's episode) in a checkpoint's
/// `state.json`.
pub const METRICS_CHECKSUM_KEY: &str = "metrics_crc32c";

/// What a run is, in the words of its `config.json`: level, reward, body sizes, observation,
/// algorithm and hidden layers. Every checkpoint keeps it (`state.json`'s `run`), so that a
/// checkpoint refused as another run's can say how that run differs.
fn run_summary(run: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(run.join(CONFIG_FILE)).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    let (game, learn) = (json.get("game")?, json.get("learn")?);
    Some(serde_json::json!({
        "level": game.get("level"),
        "reward": game.get("reward"),
        "bodies": game.get("bodies"),
        "observation": game.get("observation"),
        "algo": learn.get("algo"),
        "hidden": learn.get("hidden"),
    }))
}

/// How the run `theirs` (a checkpoint's `run`) differs from `ours`: `", level 2 (this run:
/// 0), reward pure (this run: facing)"`, or nothing when either is unknown or they agree.
fn differences(theirs: Option<&serde_json::Value>, ours: Option<&serde_json::Value>) -> String {
    let (Some(theirs), Some(ours)) = (theirs, ours) else {
        return String::new();
    };
    let show = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    let mut out = String::new();
    for key in ["level", "reward", "bodies", "observation", "algo", "hidden"] {
        let (a, b) = (&theirs[key], &ours[key]);
        if a != b && !a.is_null() {
            out.push_str(&format!(", {key} {} (this run: {})", show(a), show(b)));
        }
    }
    out
}

/// The id of the run in the folder `run` (its `config.json`'s `run_id`), if it has one.
pub fn run_id(run: &Path) -> Option<String> {
    let text = std::fs::read_to_string(run.join(CONFIG_FILE)).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json.get("run_id")?.as_str().map(str::to_string)
}

/// Refuses the checkpoint `found` (its `state.json` is `state`) when the run folder `run`
/// has an id and the checkpoint another or none: it was copied from another run (of another
/// level, reward, body preset or network, perhaps), and resuming or evaluating it as this
/// run's would mix two runs.
pub fn check_run_id(run: &Path, state: &serde_json::Value, found: &Path) -> Result<(), LearnError> {
    let Some(ours) = run_id(run) else {
        return Ok(());
    };
    match state.get("run_id").and_then(|v| v.as_str()) {
        Some(theirs) if theirs == ours => Ok(()),
        theirs => Err(LearnError::Checkpoint(format!(
            "{}: this checkpoint is of {}{}, not of the run in {} (run {ours}, its config.json): \
             it was copied from another run folder; copy the whole run folder instead, or \
             train this run afresh (--overwrite)",
            found.display(),
            theirs.map_or(
                "no run id (another run, or an older version)".to_string(),
                |t| { format!("run {t}") }
            ),
            differences(state.get("run"), run_summary(run).as_ref()),
            run.display()
        ))),
    }
}

impl RunLog {
    /// Creates the run folder `out` (a fresh `metrics.csv`), or with `resume` loads its
    /// checkpoint, repairs the CSV to match it and returns its tensors and state.
    #[allow(clippy::type_complexity)]
    pub fn open(
        out: &Path,
        resume: bool,
    ) -> Result<(Self, Option<(TensorMap, serde_json::Value)>), LearnError> {
        std::fs::create_dir_all(out).map_err(|e| LearnError::io(out, e))?;
        let csv_path = out.join(METRICS_FILE);
        let ckpt_dir = out.join(CHECKPOINT_DIR);
        let mut state = RunState::default();
        let mut restored = None;
        let csv_crc;
        if resume {
            let found = checkpoint::find_checkpoint(&ckpt_dir).ok_or_else(|| {
                LearnError::Checkpoint(format!("no checkpoint in {}", out.display()))
            })?;
            let (tensors, json) = checkpoint::load(&found)?;
            check_run_id(out, &json, &found)?;
            state = RunState::from_json(&json).map_err(|e| in_checkpoint(&found, e))?;
            let want = json.get(METRICS_CHECKSUM_KEY).and_then(|v| v.as_str());
            csv_crc = resume_csv(&csv_path, state.episode, want)?;
            restored = Some((tensors, json));
        } else {
            let header = format!("{CSV_HEADER}\n");
            std::fs::write(&csv_path, &header).map_err(|e| LearnError::io(&csv_path, e))?;
            csv_crc = crc32c::crc32c(header.as_bytes());
        }
        let csv = std::fs::OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(|e| LearnError::io(&csv_path, e))?;
        Ok((
            Self {
                csv_path,
                csv,
                ckpt_dir,
                wall_offset: state.wall_s,
                state,
                start: Instant::now(),
                run_id: run_id(out),
                summary: run_summary(out),
                csv_crc,
            },
            restored,
        ))
    }

    /// The checkpoint folder.
    pub fn checkpoint_dir(&self) -> &Path {
        &self.ckpt_dir
    }

    /// Seconds since the run started (all sessions).
    pub fn wall_s(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }

    /// Seconds of this session.
    pub fn session_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Appends the next episode's row to `metrics.csv` and counts the episode and its
    /// `steps`; returns the row.
    pub fn write(
        &mut self,
        report: EpisodeSummary,
        steps: u64,
        updates: u64,
        stats: UpdateStats,
    ) -> Result<EpisodeRow, LearnError> {
        self.state.total_steps += steps;
        let row = EpisodeRow {
            episode: self.state.episode,
            report,
            total_steps: self.state.total_steps,
            updates,
            stats,
            wall_s: self.wall_s(),
        };
        let line = format!("{}\n", row.csv());
        self.csv
            .write_all(line.as_bytes())
            .map_err(|e| LearnError::io(&self.csv_path, e))?;
        self.csv_crc = crc32c::crc32c_append(self.csv_crc, line.as_bytes());
        self.state.episode += 1;
        Ok(row)
    }

    /// Flushes the CSV and writes the checkpoint atomically: `tensors`, and `state.json` with
    /// the run's counters plus the fields of `extra` (an object).
    pub fn save(
        &mut self,
        tensors: &TensorMap,
        extra: serde_json::Value,
    ) -> Result<(), LearnError> {
        self.flush()?;
        self.state.wall_s = self.wall_s();
        let mut json = serde_json::json!({
            "episode": self.state.episode,
            "total_steps": self.state.total_steps,
            "wall_s": self.state.wall_s,
            "version": env!("CARGO_PKG_VERSION"),
        });
        if let Some(id) = &self.run_id {
            json["run_id"] = serde_json::json!(id);
        }
        if let Some(summary) = &self.summary {
            json["run"] = summary.clone();
        }
        json[METRICS_CHECKSUM_KEY] = serde_json::json!(format!("{:08x}", self.csv_crc));
        if let (Some(map), serde_json::Value::Object(more)) = (json.as_object_mut(), extra) {
            map.extend(more);
        }
        checkpoint::save_atomic(&self.ckpt_dir, tensors, &json)
    }

    /// Flushes the CSV.
    pub fn flush(&mut self) -> Result<(), LearnError> {
        self.csv
            .flush()
            .map_err(|e| LearnError::io(&self.csv_path, e))
    }
}

/// Checks `metrics.csv` against a checkpoint of `episodes` episodes and keeps the header and
/// the rows of episodes `< episodes`: the rows after them (those of a session killed after its
/// last checkpoint, a cut last row among them) are dropped, so the file is repaired. A file
/// whose header is not [`CSV_HEADER`], or whose first `episodes` rows are not episodes
/// `0 … episodes − 1`, whole and in order, or whose checksum differs from the checkpoint's
/// (`want_crc`, [`METRICS_CHECKSUM_KEY`]: the rows of another run, or edited ones), is
/// refused with what is wrong: resuming would append to a history that is not the
/// checkpoint's. The file is rewritten atomically; returns the kept bytes' checksum.
pub(crate) fn resume_csv(
    path: &Path,
    episodes: u64,
    want_crc: Option<&str>,
) -> Result<u32, LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let damaged = |what: String| {
        LearnError::Checkpoint(format!(
            "{}: {what}, but the checkpoint is at episode {episodes}; the file is damaged: \
             restore it from a copy, or start the run again with --overwrite",
            path.display()
        ))
    };
    let mut lines = text.split_inclusive('\n');
    // A file of a binary before `q_mean` is checked as it was written, then given the column.
    let header = match lines.next().map(str::trim_end) {
        Some(h) if h == CSV_HEADER || h == CSV_HEADER_BEFORE_Q => h,
        _ => return Err(damaged("the first line is not the metrics header".into())),
    };
    let fields = header.split(',').count();
    let mut out = format!("{header}\n");
    for want in 0..episodes {
        let line = match lines.next() {
            Some(l) if l.ends_with('\n') => l,
            _ => return Err(damaged(format!("it holds {want} whole rows"))),
        };
        let row = line.trim_end();
        match row.split(',').next().map(str::parse::<u64>) {
            Some(Ok(e)) if e == want => {}
            _ => {
                return Err(damaged(format!(
                    "row {} is `{}`, not episode {want}",
                    want + 1,
                    row.chars().take(40).collect::<String>()
                )));
            }
        }
        if row.split(',').count() != fields {
            return Err(damaged(format!(
                "the row of episode {want} has {} fields, not {fields}",
                row.split(',').count()
            )));
        }
        out.push_str(row);
        out.push('\n');
    }
    let crc = crc32c::crc32c(out.as_bytes());
    if let Some(want) = want_crc
        && format!("{crc:08x}") != want
    {
        return Err(LearnError::Checkpoint(format!(
            "{}: its first {episodes} episodes are not the ones the checkpoint was saved with \
             (their checksum is {crc:08x}, the checkpoint's state.json says {want}): the file \
             is another run's or was edited; restore this run's metrics.csv from a copy, or \
             start the run again with --overwrite",
            path.display()
        )));
    }
    if header == CSV_HEADER_BEFORE_Q {
        out = add_q_column(&out);
    }
    write_atomic(path, out.as_bytes())?;
    Ok(crc32c::crc32c(out.as_bytes()))
}

/// The rows of a `metrics.csv` in [`CSV_HEADER_BEFORE_Q`]'s columns with `q_mean` (0) added
/// before the last column, under [`CSV_HEADER`].
fn add_q_column(text: &str) -> String {
    let mut out = format!("{CSV_HEADER}\n");
    for row in text.lines().skip(1) {
        let (head, wall) = row.rsplit_once(',').unwrap_or((row, ""));
        out.push_str(&format!("{head},0,{wall}\n"));
    }
    out
}

/// The lock file of a folder that a process is writing (see [`FolderLock`]).
pub const LOCK_FILE: &str = "writer.lock";

/// The one writer of a run folder or an experiment cell: an exclusive OS advisory lock
/// (`flock` on Unix, `LockFileEx` on Windows, through [`std::fs::File::try_lock`]) on the
/// folder's [`LOCK_FILE`], held until the value is dropped. The OS releases it when the
/// process ends, however it ends, so there is never a stale lock to delete; the file itself
/// stays and only says who held it last (`pid N`). Readers (`eval`, `report`, `render`) take
/// no lock: every file but the append-only `metrics.csv` is replaced atomically, and a cut
/// last CSV row is dropped by its readers.
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
}

impl FolderLock {
    /// Creates `dir` if need be and takes its lock, or refuses at once with
    /// [`LearnError::Busy`] naming the folder and the holder's pid.
    pub fn acquire(dir: &Path) -> Result<FolderLock, LearnError> {
        std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
        let path = dir.join(LOCK_FILE);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| LearnError::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let said = std::fs::read_to_string(&path).unwrap_or_default();
                let said = said.trim();
                return Err(LearnError::Busy {
                    dir: dir.display().to_string(),
                    holder: if said.is_empty() {
                        "its pid is not written yet".to_string()
                    } else {
                        said.to_string()
                    },
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(LearnError::io(&path, e)),
        }
        let written = file
            .set_len(0)
            .and_then(|()| writeln!(file, "pid {}", std::process::id()))
            .and_then(|()| file.flush());
        written.map_err(|e| LearnError::io(&path, e))?;
        Ok(FolderLock { _file: file })
    }
}

/// Writes `bytes` to `path` atomically (a temporary file beside it, then a rename), so a kill
/// leaves the old file or the new one, never a part. The temporary file's name holds the
/// process id, so processes that share a folder never write the same one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| LearnError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
}

/// Writes a run's resolved settings as `config.json` in `run` (pretty JSON, atomically).
pub fn write_config(run: &Path, config: &impl serde::Serialize) -> Result<(), LearnError> {
    let path = run.join(CONFIG_FILE);
    let text = serde_json::to_string_pretty(config)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", path.display())))?;
    write_atomic(&path, format!("{text}\n").as_bytes())
}

/// Loads the checkpoint folder `dir` (a run's `checkpoint/` or `policy/`) into `agent`;
/// returns its episode count. Weights that are not finite are refused by tensor name.
pub fn load_agent_from(dir: &Path, agent: &mut dyn Agent) -> Result<u64, LearnError> {
    let found = checkpoint::find_checkpoint(dir)
        .ok_or_else(|| LearnError::Checkpoint(format!("no checkpoint in {}", dir.display())))?;
    let (mut tensors, json) = checkpoint::load(&found)?;
    if let Some(run) = dir.parent() {
        check_run_id(run, &json, &found)?;
    }
    // A diverged run's weights would fly NaN actions: refuse them here, by name.
    if let Some((name, _)) = tensors
        .tensors
        .iter()
        .find(|(_, (_, data))| data.iter().any(|v| !v.is_finite()))
    {
        return Err(LearnError::Checkpoint(format!(
            "{}: tensor `{name}` holds non-finite values (NaN or infinity): the policy cannot \
             act; the run diverged or the file is damaged (an earlier checkpoint or a new run \
             is needed)",
            found.join(checkpoint::TENSORS_FILE).display()
        )));
    }
    agent
        .load(&mut tensors, &json["agent"])
        .map_err(|e| in_checkpoint(&found, e))?;
    Ok(RunState::from_json(&json)
        .map_err(|e| in_checkpoint(&found, e))?
        .episode)
}

/// A checkpoint error with the checkpoint folder it came from.
pub(crate) fn in_checkpoint(dir: &Path, e: LearnError) -> LearnError {
    match e {
        LearnError::Checkpoint(m) => LearnError::Checkpoint(format!("{}: {m}", dir.display())),
        other => other,
    }
}

/// Training episodes behind a run folder's checkpoint.
pub fn trained_episodes(run: &Path) -> Result<u64, LearnError> {
    let dir = checkpoint::find_checkpoint(&run.join(CHECKPOINT_DIR))
        .ok_or_else(|| LearnError::Checkpoint(format!("no checkpoint in {}", run.display())))?;
    let p = dir.join(checkpoint::STATE_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| LearnError::io(&p, e))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", p.display())))?;
    Ok(RunState::from_json(&json)
        .map_err(|e| in_checkpoint(&dir, e))?
        .episode)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_has_one_writer_until_its_lock_is_dropped() {
        let dir = std::env::temp_dir().join(format!("explorer-lock-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let first = FolderLock::acquire(&dir).unwrap();
        let refused = FolderLock::acquire(&dir).unwrap_err();
        let message = refused.to_string();
        assert!(matches!(refused, LearnError::Busy { .. }), "{message}");
        assert!(
            message.contains(&format!("pid {}", std::process::id())),
            "{message}"
        );
        assert!(message.contains(&dir.display().to_string()), "{message}");
        drop(first);
        let again = FolderLock::acquire(&dir).unwrap();
        drop(again);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A `metrics.csv` written before `q_mean` resumes: its rows are checked against the
    /// checkpoint's checksum as written, then get the column (0) before `wall_s`; a row past
    /// the checkpoint is dropped, and the returned checksum is the new file's.
    #[test]
    fn a_metrics_file_without_q_mean_resumes_with_the_column_added() {
        let dir = std::env::temp_dir().join(format!("explorer-q-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(METRICS_FILE);
        let rows = [
            "0,400,-3.5,miss,0.1,0.5,0.5,400,0,0,0,0,0,0,0,1.000",
            "1,200,50,win,2,0.4,0.3,600,12,1.5,2.5,0.1,0.2,0,0,2.000",
        ];
        let kept = format!("{CSV_HEADER_BEFORE_Q}\n{}\n{}\n", rows[0], rows[1]);
        let want = format!("{:08x}", crc32c::crc32c(kept.as_bytes()));
        std::fs::write(
            &path,
            format!("{kept}2,100,1,miss,0,0,0,700,13,0,0,0,0,0,0,3.0\n"),
        )
        .unwrap();
        let crc = resume_csv(&path, 2, Some(&want)).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(
            text,
            format!(
                "{CSV_HEADER}\n0,400,-3.5,miss,0.1,0.5,0.5,400,0,0,0,0,0,0,0,0,1.000\n\
                 1,200,50,win,2,0.4,0.3,600,12,1.5,2.5,0.1,0.2,0,0,0,2.000\n"
            )
        );
        assert_eq!(crc, crc32c::crc32c(text.as_bytes()));
        // Resumed again, the file is in the current format and keeps its rows.
        assert_eq!(
            resume_csv(&path, 2, Some(&format!("{crc:08x}"))).unwrap(),
            crc
        );
        // Another run's rows are still refused by their checksum.
        std::fs::write(&path, &kept).unwrap();
        assert!(resume_csv(&path, 2, Some("00000000")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
