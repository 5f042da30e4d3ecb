//! Named `f32` tensors and their safetensors files: the one format of every network, optimiser
//! state and replay memory the project writes, with a CRC-32C checksum of the contents in the
//! file's metadata so a damaged file is refused by name, never loaded.

use crate::NnError;
use safetensors::tensor::{Dtype, TensorView};
use std::collections::BTreeMap;
use std::path::Path;

/// The safetensors metadata key of a file's contents checksum ([`TensorMap::checksum`]).
pub const CHECKSUM_KEY: &str = "crc32c";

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
    pub fn take(&mut self, name: &str) -> Result<Vec<f32>, NnError> {
        self.tensors
            .remove(name)
            .map(|(_, d)| d)
            .ok_or_else(|| NnError::Tensors(format!("tensor `{name}` missing")))
    }

    /// Removes tensor `name`, with an error naming it when it is missing or its shape is not
    /// `shape` (a checkpoint of other network sizes or another observation).
    pub fn take_shaped(&mut self, name: &str, shape: &[usize]) -> Result<Vec<f32>, NnError> {
        let (got, data) = self
            .tensors
            .remove(name)
            .ok_or_else(|| NnError::Tensors(format!("tensor `{name}` missing")))?;
        if got != shape || data.len() != shape.iter().product::<usize>() {
            return Err(NnError::Tensors(format!(
                "tensor `{name}` has shape {got:?}, the settings need {shape:?} (a checkpoint of \
                 other network sizes: check `hidden` and the observation in config.json)"
            )));
        }
        Ok(data)
    }

    /// Writes the map as a safetensors file.
    pub fn save(&self, path: &Path) -> Result<(), NnError> {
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
    ) -> Result<(), NnError> {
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
                    .map_err(|e| NnError::Tensors(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        safetensors::tensor::serialize_to_file(views, metadata, path)
            .map_err(|e| NnError::Tensors(format!("{}: {e}", path.display())))
    }

    /// Reads a safetensors file written by [`TensorMap::save`], refusing one whose contents
    /// do not match the checksum in its header (files written before checksums load
    /// unchecked).
    pub fn load(path: &Path) -> Result<Self, NnError> {
        Ok(Self::load_with_metadata(path)?.0)
    }

    /// [`TensorMap::load`], also returning the header's metadata.
    pub fn load_with_metadata(
        path: &Path,
    ) -> Result<(Self, std::collections::HashMap<String, String>), NnError> {
        let buf = std::fs::read(path).map_err(|e| NnError::io(path, e))?;
        let (_, header) = safetensors::SafeTensors::read_metadata(&buf)
            .map_err(|e| NnError::Tensors(format!("{}: {e}", path.display())))?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let st = safetensors::SafeTensors::deserialize(&buf)
            .map_err(|e| NnError::Tensors(format!("{}: {e}", path.display())))?;
        let mut map = TensorMap::default();
        for (name, view) in st.tensors() {
            if view.dtype() != Dtype::F32 {
                return Err(NnError::Tensors(format!(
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
                return Err(NnError::Tensors(format!(
                    "{}: damaged (its contents' checksum is {got}, its header says {want}); \
                     restore the file from a copy, or start the run again",
                    path.display()
                )));
            }
        }
        Ok((map, metadata))
    }
}
