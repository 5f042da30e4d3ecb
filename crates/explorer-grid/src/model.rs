//! A trained grid-cell model and its file: one safetensors file holding the weights, the
//! cell centres, the optimiser's moments (for `--resume`) and, in the header's metadata
//! under `explorer_grid`, every setting and the training counters as JSON. Writes are
//! atomic (a temporary file renamed over the old one).

use explorer_nn::tensors::TensorMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, Metadata};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::GridError;
use crate::arena_train::CurvePoint;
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
    /// A 2-D arena model's sum and count of the training losses since its last curve
    /// point (kept in the file, so that a resumed run's curve equals an uninterrupted one's).
    #[serde(default, skip_serializing_if = "no_window")]
    pub loss_window: (f64, u64),
    /// A 2-D arena model's curve of grid scores against steps ([`crate::arena_lstm`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub curve: Vec<CurvePoint>,
}

fn no_window(w: &(f64, u64)) -> bool {
    w.1 == 0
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
        let place = if config.arena.is_some() {
            PlaceCells::random_planar(config.place_cells, config.place_scale, &mut cells_rng)
        } else {
            PlaceCells::random(config.place_cells, config.place_scale, &mut cells_rng)
        };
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
        let file = ModelFile::open(path, &buf)?;
        let (header, value) = file.header()?;
        let config = header.config;
        let dims = Dims::of(&config);
        let layout = dims.layout();
        let values = layout
            .iter()
            .map(|(n, [r, c])| file.read(n, r * c))
            .collect::<Result<Vec<_>, _>>()?;
        let (place, hd) = file.cells(&config)?;
        let adam = match value["adam_t"].as_u64() {
            Some(t) => Some(file.adam_moments(t, &layout)?),
            None => None,
        };
        let rmsprop = match value["rmsprop_t"].as_u64() {
            Some(t) => {
                let momentum = value["rmsprop_momentum"].as_bool().unwrap_or(false);
                Some(file.rmsprop_state(t, momentum, &layout)?)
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

/// A model file being read: its path (for the messages), its tensors and its header's
/// metadata.
struct ModelFile<'a> {
    path: &'a Path,
    tensors: safetensors::SafeTensors<'a>,
    meta: Metadata,
}

impl<'a> ModelFile<'a> {
    /// The tensors and metadata of the file at `path`, whose bytes are `buf`; a file with a
    /// checksum in its header is checked against it.
    fn open(path: &'a Path, buf: &'a [u8]) -> Result<Self, GridError> {
        let bad = |m: String| bad_file(path, m);
        let tensors = safetensors::SafeTensors::deserialize(buf)
            .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(buf)
            .map_err(|e| bad(format!("not a safetensors file ({e})")))?;
        // A file with a checksum in its header is checked against it (files written before
        // checksums are not), naming it when it is damaged.
        let checksummed = meta
            .metadata()
            .as_ref()
            .is_some_and(|m| m.contains_key(explorer_learn::training::checkpoint::CHECKSUM_KEY));
        if checksummed {
            TensorMap::load(path).map_err(|e| GridError::Model(e.to_string()))?;
        }
        Ok(Self {
            path,
            tensors,
            meta,
        })
    }

    /// The error naming this file with `message`.
    fn bad(&self, message: String) -> GridError {
        bad_file(self.path, message)
    }

    /// The JSON header under [`METADATA_KEY`], parsed and as a JSON value (for the
    /// optimisers' fields), checked for the format version and a valid configuration.
    fn header(&self) -> Result<(Header, serde_json::Value), GridError> {
        let json = self
            .meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get(METADATA_KEY))
            .ok_or_else(|| self.bad("not a grid-cell model (no explorer_grid header)".into()))?;
        let value: serde_json::Value =
            serde_json::from_str(json).map_err(|e| self.bad(format!("malformed header: {e}")))?;
        let header: Header = serde_json::from_value(value.clone())
            .map_err(|e| self.bad(format!("malformed header: {e}")))?;
        if header.format_version != FORMAT_VERSION {
            return Err(self.bad(format!(
                "format version {} (this build reads {FORMAT_VERSION})",
                header.format_version
            )));
        }
        header.config.validate()?;
        Ok((header, value))
    }

    /// The `f32` tensor `name` of `len` values.
    fn read(&self, name: &str, len: usize) -> Result<Vec<f32>, GridError> {
        let view = self
            .tensors
            .tensor(name)
            .map_err(|_| self.bad(format!("tensor `{name}` missing")))?;
        if view.dtype() != Dtype::F32 || view.data().len() != 4 * len {
            return Err(self.bad(format!("tensor `{name}` has the wrong type or size")));
        }
        Ok(view
            .data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    /// The place cells' centres (Eq. 5) and the head-direction cells' (Eq. 6), with the
    /// scale and concentration of `config`.
    fn cells(&self, config: &GridConfig) -> Result<(PlaceCells, HeadDirectionCells), GridError> {
        let centres = self.read("cells.place", 3 * config.place_cells)?;
        let place = PlaceCells {
            centres: centres
                .chunks_exact(3)
                .map(|c| [c[0] as f64, c[1] as f64, c[2] as f64])
                .collect(),
            scale: config.place_scale,
        };
        let hd = HeadDirectionCells {
            centres: self
                .read("cells.hd", config.hd_cells)?
                .into_iter()
                .map(f64::from)
                .collect(),
            concentration: config.hd_concentration,
        };
        Ok((place, hd))
    }

    /// Adam's moments after `t` steps, `m` and `v` of every parameter of `layout`.
    fn adam_moments(
        &self,
        t: u64,
        layout: &[(&str, [usize; 2])],
    ) -> Result<AdamMoments, GridError> {
        let mut m = Vec::new();
        let mut v = Vec::new();
        for (n, [r, c]) in layout {
            m.push(self.read(&format!("adam.m.{n}"), r * c)?);
            v.push(self.read(&format!("adam.v.{n}"), r * c)?);
        }
        Ok((t, m, v))
    }

    /// RMSProp's state after `t` steps: the running means of squared gradients of every
    /// parameter of `layout` and, with `momentum`, the momentum buffers (none without).
    fn rmsprop_state(
        &self,
        t: u64,
        momentum: bool,
        layout: &[(&str, [usize; 2])],
    ) -> Result<AdamMoments, GridError> {
        let (mut v, mut b) = (Vec::new(), Vec::new());
        for (n, [r, c]) in layout {
            v.push(self.read(&format!("rmsprop.v.{n}"), r * c)?);
            if momentum {
                b.push(self.read(&format!("rmsprop.b.{n}"), r * c)?);
            }
        }
        Ok((t, v, b))
    }
}

/// The error of a bad model file: `message`, after the file's path.
fn bad_file(path: &Path, message: String) -> GridError {
    GridError::Model(format!("{}: {message}", path.display()))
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
