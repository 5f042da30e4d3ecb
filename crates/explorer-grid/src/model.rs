//! A trained grid-cell model and its file: one safetensors file holding the weights, the
//! cell centres, the optimiser's moments (for `--resume`) and, in the header's metadata
//! under `explorer_grid`, every setting and the training counters as JSON. Writes are
//! atomic (a temporary file renamed over the old one).

use explorer_nn::tensors::TensorMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::Dtype;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::GridError;
use crate::cells::{HeadDirectionCells, PlaceCells};
use crate::config::GridConfig;
use crate::network::{Dims, Engine, Params};

/// The metadata key of the JSON header.
pub const METADATA_KEY: &str = "explorer_grid";
/// Version of the file layout.
pub const FORMAT_VERSION: u32 = 1;

/// Training progress stored with a model.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrainingState {
    /// Optimiser steps taken (minibatches).
    pub steps: u64,
    /// Seconds spent training (all sessions).
    pub wall_s: f64,
    /// Mean loss (Eq. 7) over the last logging window.
    pub last_loss: Option<f64>,
}

/// The JSON header of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Header {
    format_version: u32,
    /// The `explorer` version that wrote the file.
    version: String,
    config: GridConfig,
    /// The model seed (centres, initial weights, trajectories, dropout).
    seed: u64,
    training: TrainingState,
}

/// Adam's moments in parameter order: `(t, m, v)`.
pub type AdamMoments = (u64, Vec<Vec<f32>>, Vec<Vec<f32>>);

/// A grid-cell model: settings, seed, cell ensembles, weights, and its training state.
#[derive(Clone, Debug)]
pub struct GridModel {
    /// Every setting.
    pub config: GridConfig,
    /// The model seed.
    pub seed: u64,
    /// Place cells (Eq. 5).
    pub place: PlaceCells,
    /// Head-direction cells (Eq. 6).
    pub hd: HeadDirectionCells,
    /// Weights.
    pub params: Params,
    /// Training counters.
    pub training: TrainingState,
    /// Adam's moments (absent before the first step).
    pub adam: Option<AdamMoments>,
    /// RMSProp's state when the model trains with it: steps, running means of squared
    /// gradients and momentum buffers, in layout order (absent before the first step).
    pub rmsprop: Option<AdamMoments>,
}

impl GridModel {
    /// A fresh, untrained model: centres from stream 1 of `seed`, weights from stream 2.
    pub fn new(config: GridConfig, seed: u64) -> Result<Self, GridError> {
        config.validate()?;
        let mut cells_rng = ChaCha8Rng::seed_from_u64(seed);
        cells_rng.set_stream(1);
        let place = PlaceCells::random(config.place_cells, config.place_scale, &mut cells_rng);
        let hd =
            HeadDirectionCells::random(config.hd_cells, config.hd_concentration, &mut cells_rng);
        let mut init_rng = ChaCha8Rng::seed_from_u64(seed);
        init_rng.set_stream(2);
        let params = Params::init(Dims::of(&config), &mut init_rng);
        Ok(Self {
            config,
            seed,
            place,
            hd,
            params,
            training: TrainingState::default(),
            adam: None,
            rmsprop: None,
        })
    }

    /// The inference engine of the current weights.
    pub fn engine(&self) -> Engine {
        Engine::new(self.params.clone())
    }

    /// Writes the model to `path` atomically (`path.tmp`, then a rename).
    pub fn save(&self, path: &Path) -> Result<(), GridError> {
        let mut tensors: BTreeMap<String, (Vec<usize>, Vec<f32>)> = BTreeMap::new();
        let layout = self.params.dims.layout();
        for ((name, [r, c]), v) in layout.iter().zip(&self.params.values) {
            tensors.insert(name.to_string(), (vec![*r, *c], v.clone()));
        }
        let centres: Vec<f32> = self
            .place
            .centres
            .iter()
            .flat_map(|c| c.map(|x| x as f32))
            .collect();
        tensors.insert("cells.place".into(), (vec![self.place.len(), 3], centres));
        let hd: Vec<f32> = self.hd.centres.iter().map(|&x| x as f32).collect();
        tensors.insert("cells.hd".into(), (vec![self.hd.len()], hd));
        let mut adam_t = None;
        if let Some((t, m, v)) = &self.adam {
            adam_t = Some(*t);
            for (((name, [r, c]), m), v) in layout.iter().zip(m).zip(v) {
                tensors.insert(format!("adam.m.{name}"), (vec![*r, *c], m.clone()));
                tensors.insert(format!("adam.v.{name}"), (vec![*r, *c], v.clone()));
            }
        }
        let mut rmsprop_t = None;
        if let Some((t, v, b)) = &self.rmsprop {
            rmsprop_t = Some(*t);
            for ((name, [r, c]), v) in layout.iter().zip(v) {
                tensors.insert(format!("rmsprop.v.{name}"), (vec![*r, *c], v.clone()));
            }
            // Momentum buffers only with momentum (none: an empty list).
            for ((name, [r, c]), b) in layout.iter().zip(b) {
                tensors.insert(format!("rmsprop.b.{name}"), (vec![*r, *c], b.clone()));
            }
        }
        let header = Header {
            format_version: FORMAT_VERSION,
            version: env!("CARGO_PKG_VERSION").to_string(),
            config: self.config.clone(),
            seed: self.seed,
            training: self.training.clone(),
        };
        let mut json =
            serde_json::to_value(&header).map_err(|e| GridError::Model(e.to_string()))?;
        json["adam_t"] = serde_json::json!(adam_t);
        if let Some((_, _, b)) = &self.rmsprop {
            json["rmsprop_t"] = serde_json::json!(rmsprop_t);
            json["rmsprop_momentum"] = serde_json::json!(!b.is_empty());
        }
        let metadata = HashMap::from([(METADATA_KEY.to_string(), json.to_string())]);
        let tmp = path.with_extension("safetensors.tmp");
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| GridError::io(dir, e))?;
        }
        TensorMap { tensors }
            .save_with_metadata(&tmp, Some(metadata))
            .map_err(|e| GridError::Model(e.to_string()))?;
        std::fs::rename(&tmp, path).map_err(|e| GridError::io(path, e))
    }

    /// Reads a model written by [`GridModel::save`].
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let buf = std::fs::read(path).map_err(|e| GridError::io(path, e))?;
        let bad = |m: String| GridError::Model(format!("{}: {m}", path.display()));
        let st = safetensors::SafeTensors::deserialize(&buf)
            .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(&buf)
            .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
        // A file with a checksum in its header is checked against it (files written before
        // checksums are not), naming it when it is damaged.
        let checksummed = meta
            .metadata()
            .as_ref()
            .is_some_and(|m| m.contains_key(explorer_learn::checkpoint::CHECKSUM_KEY));
        if checksummed {
            TensorMap::load(path).map_err(|e| GridError::Model(e.to_string()))?;
        }
        let json = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(METADATA_KEY))
            .ok_or_else(|| bad("not a grid-cell model (no explorer_grid header)".into()))?;
        let value: serde_json::Value =
            serde_json::from_str(json).map_err(|e| bad(format!("malformed header: {e}")))?;
        let header: Header = serde_json::from_value(value.clone())
            .map_err(|e| bad(format!("malformed header: {e}")))?;
        if header.format_version != FORMAT_VERSION {
            return Err(bad(format!(
                "format version {} (this build reads {FORMAT_VERSION})",
                header.format_version
            )));
        }
        header.config.validate()?;
        let read = |name: &str, len: usize| -> Result<Vec<f32>, GridError> {
            let view = st
                .tensor(name)
                .map_err(|_| bad(format!("tensor `{name}` missing")))?;
            if view.dtype() != Dtype::F32 || view.data().len() != 4 * len {
                return Err(bad(format!("tensor `{name}` has the wrong type or size")));
            }
            Ok(view
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect())
        };
        let config = header.config;
        let dims = Dims::of(&config);
        let layout = dims.layout();
        let values = layout
            .iter()
            .map(|(n, [r, c])| read(n, r * c))
            .collect::<Result<Vec<_>, _>>()?;
        let centres = read("cells.place", 3 * config.place_cells)?;
        let place = PlaceCells {
            centres: centres
                .chunks_exact(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
                .collect(),
            scale: config.place_scale,
        };
        let hd = HeadDirectionCells {
            centres: read("cells.hd", config.hd_cells)?
                .into_iter()
                .map(f64::from)
                .collect(),
            concentration: config.hd_concentration,
        };
        let adam = match value["adam_t"].as_u64() {
            Some(t) => {
                let mut m = Vec::new();
                let mut v = Vec::new();
                for (n, [r, c]) in &layout {
                    m.push(read(&format!("adam.m.{n}"), r * c)?);
                    v.push(read(&format!("adam.v.{n}"), r * c)?);
                }
                Some((t, m, v))
            }
            None => None,
        };
        let rmsprop = match value["rmsprop_t"].as_u64() {
            Some(t) => {
                let (mut v, mut b) = (Vec::new(), Vec::new());
                let momentum = value["rmsprop_momentum"].as_bool().unwrap_or(false);
                for (n, [r, c]) in &layout {
                    v.push(read(&format!("rmsprop.v.{n}"), r * c)?);
                    if momentum {
                        b.push(read(&format!("rmsprop.b.{n}"), r * c)?);
                    }
                }
                Some((t, v, b))
            }
            None => None,
        };
        Ok(Self {
            config,
            seed: header.seed,
            place,
            hd,
            params: Params { dims, values },
            training: header.training,
            adam,
            rmsprop,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_file_round_trips() {
        let dir = std::env::temp_dir().join(format!("explorer-grid-model-{}", std::process::id()));
        let path = dir.join("m.safetensors");
        let config = GridConfig {
            inputs: crate::InputMode::Velocity,
            place_cells: 16,
            lstm_units: 8,
            bottleneck: 10,
            ..GridConfig::default()
        };
        let mut model = GridModel::new(config, 42).unwrap();
        model.training.steps = 7;
        model.adam = Some((
            7,
            model
                .params
                .values
                .iter()
                .map(|v| vec![0.5; v.len()])
                .collect(),
            model
                .params
                .values
                .iter()
                .map(|v| vec![0.25; v.len()])
                .collect(),
        ));
        model.save(&path).unwrap();
        let back = GridModel::load(&path).unwrap();
        assert_eq!(back.config, model.config);
        assert_eq!(back.seed, 42);
        assert_eq!(back.place, model.place);
        assert_eq!(back.hd, model.hd);
        assert_eq!(back.params, model.params);
        assert_eq!(back.training, model.training);
        assert_eq!(back.adam, model.adam);
        assert!(!path.with_extension("safetensors.tmp").exists());
        let e = GridModel::load(&dir.join("missing.safetensors")).unwrap_err();
        assert!(e.to_string().contains("missing.safetensors"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
