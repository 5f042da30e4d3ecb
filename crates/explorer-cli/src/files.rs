//! Atomic file writes for the commands' results: a temporary file in the same folder, then a
//! rename, so a kill never leaves a half-written file (`explorer_protocol::write_atomic`).

use anyhow::Result;
use std::path::Path;

/// Writes `bytes` to `path` atomically (temporary file + rename), creating its folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    Ok(explorer_protocol::write_atomic(path, bytes)?)
}
