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
    let is_usage = err
        .chain()
        .any(|cause| cause.is::<UsageError>() || cause.is::<explorer_game::ConfigError>());
    if is_usage {
        ExitCode::from(2)
    } else {
        ExitCode::FAILURE
    }
}
