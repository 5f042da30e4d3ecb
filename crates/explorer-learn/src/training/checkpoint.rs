//! Checkpoint files: named `f32` tensors in a safetensors file plus a JSON state file, written
//! atomically (into a temporary folder that is then renamed over the old checkpoint).
//!
//! A checkpoint folder holds `tensors.safetensors` (network weights, Adam moments, the replay
//! memory's columns) and `state.json` (RNG states, counters, the episode index to resume at).

use crate::LearnError;
pub use explorer_nn::tensors::{CHECKSUM_KEY, TensorMap};
use std::path::{Path, PathBuf};

/// The metadata key of the checksum of the checkpoint's `state.json`, kept in its tensor file.
pub const STATE_CHECKSUM_KEY: &str = "state_crc32c";

/// File names inside a checkpoint folder.
pub const TENSORS_FILE: &str = "tensors.safetensors";
/// The JSON state file.
pub const STATE_FILE: &str = "state.json";

/// Writes a checkpoint folder `dir` atomically: everything goes to `dir.tmp` first, the old
/// checkpoint (if any) is moved to `dir.old`, the new one renamed into place, the old removed.
/// A kill at any point leaves either `dir` or `dir.old` complete; [`find_checkpoint`] picks it.
pub fn save_atomic(
    dir: &Path,
    tensors: &TensorMap,
    state: &serde_json::Value,
) -> Result<(), LearnError> {
    let tmp = with_suffix(dir, "tmp");
    let old = with_suffix(dir, "old");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| LearnError::io(&tmp, e))?;
    let json =
        serde_json::to_vec_pretty(state).map_err(|e| LearnError::Checkpoint(e.to_string()))?;
    let state_crc = std::collections::HashMap::from([(
        STATE_CHECKSUM_KEY.to_string(),
        format!("{:08x}", crc32c::crc32c(&json)),
    )]);
    tensors.save_with_metadata(&tmp.join(TENSORS_FILE), Some(state_crc))?;
    std::fs::write(tmp.join(STATE_FILE), json).map_err(|e| LearnError::io(&tmp, e))?;
    if dir.exists() {
        if old.exists() {
            std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
        }
        std::fs::rename(dir, &old).map_err(|e| LearnError::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| LearnError::io(dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| LearnError::io(&old, e))?;
    }
    Ok(())
}

/// The complete checkpoint folder for `dir`: `dir` itself, or `dir.old` when a kill hit the
/// moment between the two renames.
pub fn find_checkpoint(dir: &Path) -> Option<PathBuf> {
    let old = with_suffix(dir, "old");
    [dir.to_path_buf(), old]
        .into_iter()
        .find(|d| d.join(STATE_FILE).exists() && d.join(TENSORS_FILE).exists())
}

/// Loads a checkpoint folder.
pub fn load(dir: &Path) -> Result<(TensorMap, serde_json::Value), LearnError> {
    let (tensors, metadata) = TensorMap::load_with_metadata(&dir.join(TENSORS_FILE))?;
    let p = dir.join(STATE_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| LearnError::io(&p, e))?;
    if let Some(want) = metadata.get(STATE_CHECKSUM_KEY) {
        let got = format!("{:08x}", crc32c::crc32c(text.as_bytes()));
        if &got != want {
            return Err(LearnError::Checkpoint(format!(
                "{}: damaged (its checksum is {got}, {TENSORS_FILE} says {want}); restore the \
                 checkpoint from a copy, or start the run again",
                p.display()
            )));
        }
    }
    let state = serde_json::from_str(&text)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", p.display())))?;
    Ok((tensors, state))
}

fn with_suffix(dir: &Path, suffix: &str) -> PathBuf {
    let mut s = dir.as_os_str().to_owned();
    s.push(".");
    s.push(suffix);
    PathBuf::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_atomic_replace() {
        let root = std::env::temp_dir().join(format!("explorer-ckpt-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let dir = root.join("checkpoint");
        let mut t = TensorMap::default();
        t.insert("a", vec![2, 2], vec![1.0, 2.0, 3.0, f32::MIN_POSITIVE]);
        t.insert("b", vec![0], vec![]);
        save_atomic(&dir, &t, &serde_json::json!({"episode": 3})).unwrap();
        t.insert("a", vec![1], vec![7.0]);
        save_atomic(&dir, &t, &serde_json::json!({"episode": 4})).unwrap();
        let found = find_checkpoint(&dir).unwrap();
        let (back, state) = load(&found).unwrap();
        assert_eq!(back, t);
        assert_eq!(state["episode"], 4);
        assert!(!root.join("checkpoint.old").exists() && !root.join("checkpoint.tmp").exists());
        std::fs::remove_dir_all(&root).unwrap();
    }
}
