//! Error reporting and exit codes: input errors (exit 2) versus failures (exit 1).

use std::fmt;
use std::process::ExitCode;

/// A problem with what the user gave us (an option, a file's content, a state). Reported
/// with exit code 2, like clap's own command-line errors.
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// A usage error as an `anyhow::Error`.
pub fn usage(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(message.into()))
}

/// Threads (or A3C workers) per core that a command may ask for: more only slows a run down
/// and, far more, takes the machine down.
pub const THREADS_PER_CORE: usize = 4;

/// Checks a thread or worker count `n` given as `flag`: at least 1 and at most
/// [`THREADS_PER_CORE`] per core of this machine, with an error that names the limit.
pub fn check_threads(flag: &str, n: usize) -> anyhow::Result<usize> {
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let max = THREADS_PER_CORE * cores;
    if n == 0 {
        return Err(usage(format!("{flag} must be at least 1")));
    }
    if n > max {
        return Err(usage(format!(
            "{flag} {n}: at most {max} on this machine ({THREADS_PER_CORE} per core, {cores} \
             cores); more threads than cores make a run slower, not faster"
        )));
    }
    Ok(n)
}

/// Whether `flag` (e.g. `--levels`) was given on this process's command line, as `--flag
/// VALUE` or `--flag=VALUE`: for options with defaults, whose parsed value cannot tell
/// (`--resume` refuses given options that contradict a stored run).
pub fn given_on_command_line(flag: &str) -> bool {
    std::env::args().any(|a| a == flag || a.strip_prefix(flag).is_some_and(|r| r.starts_with('=')))
}

/// The longest time budget a command takes: a century, in minutes.
pub const MAX_MINUTES: f64 = 100.0 * 365.25 * 24.0 * 60.0;

/// Checks a time budget in minutes given as `flag`: finite, positive (`nan` or `inf`
/// would silently mean no limit) and at most [`MAX_MINUTES`].
pub fn check_minutes(flag: &str, minutes: Option<f64>) -> anyhow::Result<Option<f64>> {
    match minutes {
        Some(m) if !(m.is_finite() && m > 0.0 && m <= MAX_MINUTES) => Err(usage(format!(
            "{flag} {m}: give a positive number of minutes, at most {MAX_MINUTES} (a century; \
             leave it out for no limit)"
        ))),
        m => Ok(m),
    }
}

/// The most episodes a command holds in memory at once: evaluation, the baselines, an
/// experiment cell, validation games (about 60 bytes each: 0.6 GB).
pub const MAX_HELD_EPISODES: u64 = 10_000_000;
/// The most training episodes of one run (they are streamed to `metrics.csv`).
pub const MAX_TRAIN_EPISODES: u64 = 1_000_000_000;
/// The largest step budget of one run.
pub const MAX_STEPS: u64 = 1_000_000_000_000;

/// Parses an episode count held in memory: 1 to [`MAX_HELD_EPISODES`].
pub fn held_episodes(s: &str) -> Result<u64, String> {
    count(s, MAX_HELD_EPISODES, "they are held in memory")
}

/// Parses a training-episode count: 1 to [`MAX_TRAIN_EPISODES`].
pub fn train_episodes(s: &str) -> Result<u64, String> {
    count(s, MAX_TRAIN_EPISODES, "a billion")
}

/// Parses a step budget: 1 to [`MAX_STEPS`].
pub fn step_budget(s: &str) -> Result<u64, String> {
    count(s, MAX_STEPS, "a trillion")
}

/// Parses an unsigned count `s` from 1 to `max`, saying why `max` when it is exceeded.
pub fn count(s: &str, max: u64, why: &str) -> Result<u64, String> {
    let n: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a whole number"))?;
    match n {
        0 => Err("must be at least 1".to_string()),
        n if n > max => Err(format!(
            "{n} is more than the largest accepted, {max} ({why})"
        )),
        n => Ok(n),
    }
}

/// The most environments one batch may hold (about 1 KB each: 1 GB).
pub const MAX_ENVS: usize = 1_000_000;

/// Print `err` and choose the exit code.
pub fn report(err: anyhow::Error) -> ExitCode {
    let broken_pipe = err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    });
    if broken_pipe {
        return ExitCode::SUCCESS;
    }
    eprintln!("error: {err:#}");
    let is_usage = err.chain().any(|cause| {
        cause.is::<UsageError>()
            || cause.is::<explorer_game::ConfigError>()
            || cause
                .downcast_ref::<explorer_protocol::ProtocolError>()
                .is_some_and(explorer_protocol::ProtocolError::is_usage)
    });
    if is_usage {
        ExitCode::from(2)
    } else {
        ExitCode::FAILURE
    }
}

/// The files a run folder, an experiment cell or an experiment keeps: never an output
/// target of another command.
const KEPT_FILES: [&str; 9] = [
    explorer_learn::training::run_folder::CONFIG_FILE,
    explorer_learn::training::run_folder::METRICS_FILE,
    explorer_learn::training::run_folder::LOCK_FILE,
    explorer_learn::training::session::VALIDATION_FILE,
    crate::grid::RUN_GRID_MODEL,
    explorer_protocol::cell::CELL_FILE,
    explorer_protocol::cell::EPISODES_FILE,
    explorer_protocol::spec::EXPERIMENT_FILE,
    "state.json",
];

/// Refuses an output file `path` (given as `flag`) that is one of the files a run folder,
/// cell or experiment keeps, or lies inside a run's checkpoint or policy folder.
pub fn check_output_file(flag: &str, path: &std::path::Path) -> anyhow::Result<()> {
    let parent = match path.parent() {
        Some(p) if p.as_os_str().is_empty() => std::path::Path::new("."),
        Some(p) => p,
        None => return Ok(()),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let kept_folder = KEPT_FILES.iter().any(|f| parent.join(f).exists());
    let in_checkpoint = parent
        .file_name()
        .map(|n| n.to_string_lossy())
        .is_some_and(|n| n.starts_with("checkpoint") || n == "policy")
        && parent.parent().is_some_and(|run| {
            run.join(explorer_learn::training::run_folder::CONFIG_FILE)
                .exists()
        });
    let kept_name = name.as_deref().is_some_and(|n| KEPT_FILES.contains(&n));
    if in_checkpoint || (kept_folder && kept_name) {
        return Err(usage(format!(
            "{flag} {}: that is a file {} keeps; write the output elsewhere (another name or \
             folder)",
            path.display(),
            if in_checkpoint {
                "a run's checkpoint"
            } else {
                "this run folder (or experiment)"
            }
        )));
    }
    Ok(())
}
