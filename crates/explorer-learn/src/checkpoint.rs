//! Checkpoint files: named `f32` tensors in a safetensors file plus a JSON state file, written
//! atomically (into a temporary folder that is then renamed over the old checkpoint).
//!
//! A checkpoint folder holds `tensors.safetensors` (network weights, Adam moments, the replay
//! memory's columns) and `state.json` (RNG states, counters, the episode index to resume at).

use crate::LearnError;
use safetensors::tensor::{Dtype, TensorView};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Named tensors: `name → (shape, row-major data)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TensorMap {
    /// The tensors, sorted by name.
    pub tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)>,
}

impl TensorMap {
    /// Adds (or replaces) a tensor.
    pub fn insert(&mut self, name: impl Into<String>, shape: Vec<usize>, data: Vec<f32>) {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.tensors.insert(name.into(), (shape, data));
    }

    /// Removes a tensor, with an error naming it when it is missing.
    pub fn take(&mut self, name: &str) -> Result<Vec<f32>, LearnError> {
        self.tensors
            .remove(name)
            .map(|(_, d)| d)
            .ok_or_else(|| LearnError::Checkpoint(format!("tensor `{name}` missing")))
    }

    /// Removes tensor `name`, with an error naming it when it is missing or its shape is not
    /// `shape` (a checkpoint of other network sizes or another observation).
    pub fn take_shaped(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, LearnError> {
        let (got, data) = self
            .tensors
            .remove(name)
            .ok_or_else(|| LearnError::Checkpoint(format!("tensor `{name}` missing")))?;
        if got != shape || data.len() != shape.iter().product::<usize>() {
            return Err(LearnError::Checkpoint(format!(
                "tensor `{name}` has shape {got:?}, the settings need {shape:?} (a checkpoint of \
                 other network sizes: check `hidden` and the observation in config.json)"
            )));
        }
        Ok(data)
    }

    /// Writes the map as a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        self.save_with_metadata(path, None)
    }

    /// The CRC-32C of the map's contents: every tensor's name, shape and data, in name order.
    pub fn checksum(&self) -> u32 {
        let mut crc = 0;
        for (name, (shape, data)) in &self.tensors {
            crc = crc32c::crc32c_append(crc, name.as_bytes());
            for d in shape {
                crc = crc32c::crc32c_append(crc, &(*d as u64).to_le_bytes());
            }
            for x in data {
                crc = crc32c::crc32c_append(crc, &x.to_le_bytes());
            }
        }
        crc
    }

    /// Writes the map as a safetensors file with string metadata in its header, to which
    /// the contents' checksum is added ([`CHECKSUM_KEY`], verified by [`TensorMap::load`]).
    pub fn save_with_metadata(
        &self,
        path: &Path,
        metadata: Option<std::collections::HashMap<String, String>>,
    ) -> Result<(), LearnError> {
        let mut metadata = metadata.unwrap_or_default();
        metadata.insert(CHECKSUM_KEY.to_string(), format!("{:08x}", self.checksum()));
        let metadata = Some(metadata);
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = self
            .tensors
            .iter()
            .map(|(k, (s, d))| {
                let b: Vec<u8> = d.iter().flat_map(|x| x.to_le_bytes()).collect();
                (k.clone(), s.clone(), b)
            })
            .collect();
        let views = bytes
            .iter()
            .map(|(k, s, b)| {
                TensorView::new(Dtype::F32, s.clone(), b)
                    .map(|v| (k.clone(), v))
                    .map_err(|e| LearnError::Checkpoint(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        safetensors::tensor::serialize_to_file(views, metadata, path)
            .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", path.display())))
    }

    /// Reads a safetensors file written by [`TensorMap::save`], refusing one whose contents
    /// do not match the checksum in its header (files written before checksums load
    /// unchecked).
    pub fn load(path: &Path) -> Result<Self, LearnError> {
        Ok(Self::load_with_metadata(path)?.0)
    }

    /// [`TensorMap::load`], also returning the header's metadata.
    pub fn load_with_metadata(
        path: &Path,
    ) -> Result<(Self, std::collections::HashMap<String, String>), LearnError> {
        let buf = std::fs::read(path).map_err(|e| LearnError::io(path, e))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&buf)
            .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", path.display())))?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let st = safetensors::SafeTensors::deserialize(&buf)
            .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", path.display())))?;
        let mut map = TensorMap::default();
        for (name, view) in st.tensors() {
            if view.dtype() != Dtype::F32 {
                return Err(LearnError::Checkpoint(format!(
                    "{}: tensor `{name}` is not f32",
                    path.display()
                )));
            }
            let data = view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            map.insert(name, view.shape().to_vec(), data);
        }
        if let Some(want) = metadata.get(CHECKSUM_KEY) {
            let got = format!("{:08x}", map.checksum());
            if &got != want {
                return Err(LearnError::Checkpoint(format!(
                    "{}: damaged (its contents' checksum is {got}, its header says {want}); \
                     restore the file from a copy, or start the run again",
                    path.display()
                )));
            }
        }
        Ok((map, metadata))
    }
}

/// The safetensors metadata key of a file's contents checksum ([`TensorMap::checksum`]).
pub const CHECKSUM_KEY: &str = "crc32c";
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
