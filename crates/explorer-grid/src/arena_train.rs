//! Training and scoring in the 2-D arena (issue 27 items 1 and 3): Sorscher et al. 2019's
//! ReLU network ([`crate::sorscher`]) on paths of the arena ([`crate::arena`]) against the
//! difference-of-softmaxes place code ([`crate::place_code`]), Adam
//! ([`explorer_nn::host::HostAdam`]); every `score_every` steps the units' rate maps on
//! held-out paths and the share of units whose 60° grid score (Banino et al. 2018,
//! [`crate::score`]) exceeds 0.3 and 0.8, beside the same share of spatially shuffled maps.
//!
//! The model file (one safetensors file: weights, place-cell centres, Adam's moments, and
//! in its header the settings, the training counters and the curve) is written atomically
//! at every scoring and at the end, so `--resume` continues a run bit for bit: minibatch `k`
//! uses the paths of seeds `derive_seed(seed ^ TRAIN_SALT, k·B + b)`.

use explorer_learn::common::derive_seed;
use explorer_nn::host::HostAdam;
use explorer_nn::optim::AdamConfig;
use explorer_nn::tensors::TensorMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use crate::GridError;
use crate::arena::Arena;
use crate::place_code::{PlaceCode, PlaceCodeKind};
use crate::score::{BINS, RateMap, grid_scores, shuffled_maps};
use crate::sorscher::{ArenaBatch, INPUT, SorscherDims, SorscherTape, hidden_states};

/// Salt of the training path seeds.
pub const TRAIN_SALT: u64 = 0x2D_A7E4_A000_0001;
/// Salt of the held-out scoring path seeds.
pub const SCORE_SALT: u64 = 0x2D_A7E4_A000_0002;
/// Salt of the shuffled-map control.
pub const SHUFFLE_SALT: u64 = 0x2D_A7E4_A000_0003;
/// Held-out paths run through the network at once for the rate maps.
const RATE_MAP_CHUNK: usize = 500;
/// The header key of the model file.
pub const METADATA_KEY: &str = "explorer_grid_arena";
/// Version of the file layout.
pub const FORMAT_VERSION: u32 = 1;

/// Every setting of a 2-D arena run. `Default` holds Sorscher et al. 2019's values
/// (`main.py`): 4096 units, 512 place cells of σ = 0.12 m with surround 2, batch 200 of 20
/// steps, Adam 1e-4, weight decay 1e-4.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaConfig {
    /// The box and its paths.
    pub arena: Arena,
    /// `Np`, place cells (512).
    pub place_cells: usize,
    /// `σ` of the place cells, m (0.12).
    pub place_sigma: f64,
    /// The place code (difference of softmaxes with surround 2).
    pub place_code: PlaceCodeKind,
    /// `Ng`, recurrent units (4096).
    pub units: usize,
    /// Paths per minibatch (200).
    pub batch: usize,
    /// Steps per path (20).
    pub seq_len: usize,
    /// Adam's learning rate (1e-4).
    pub lr: f64,
    /// `λ` of `λ‖W_rec‖²` (1e-4).
    pub weight_decay: f64,
    /// Score the units every this many steps (0: only at the end).
    pub score_every: u64,
    /// Held-out paths of `seq_len` steps whose states make the rate maps (20,000: Sorscher
    /// et al.'s `compute_ratemaps`, 100 batches of 200; ~1000 samples per bin).
    pub score_paths: usize,
}

impl Default for ArenaConfig {
    fn default() -> Self {
        Self {
            arena: Arena::default(),
            place_cells: 512,
            place_sigma: 0.12,
            place_code: PlaceCodeKind::DifferenceOfSoftmaxes { surround: 2.0 },
            units: 4096,
            batch: 200,
            seq_len: 20,
            lr: 1e-4,
            weight_decay: 1e-4,
            score_every: 1000,
            score_paths: 20_000,
        }
    }
}

impl ArenaConfig {
    /// Checks every setting, naming the field at fault.
    pub fn validate(&self) -> Result<(), GridError> {
        self.arena.validate()?;
        let counts = [
            ("place_cells", self.place_cells, 4, 8192),
            ("units", self.units, 2, 16384),
            ("batch", self.batch, 1, 10_000),
            ("seq_len", self.seq_len, 1, 10_000),
            ("score_paths", self.score_paths, 1, 1_000_000),
        ];
        for (field, v, lo, hi) in counts {
            if !(lo..=hi).contains(&v) {
                return Err(GridError::config(
                    field,
                    format!("{v}: must lie in {lo}–{hi}"),
                ));
            }
        }
        if !(self.lr.is_finite() && self.lr > 0.0 && self.lr < 1.0) {
            return Err(GridError::config(
                "lr",
                format!("{}: must lie in (0, 1)", self.lr),
            ));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(GridError::config(
                "weight_decay",
                format!("{}: must be non-negative", self.weight_decay),
            ));
        }
        Ok(())
    }

    /// The network's sizes.
    pub fn dims(&self) -> SorscherDims {
        SorscherDims {
            place: self.place_cells,
            units: self.units,
        }
    }
}

/// One point of the training curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Optimiser steps done.
    pub step: u64,
    /// Seconds of training so far (all sessions).
    pub wall_s: f64,
    /// Mean training loss since the previous point.
    pub loss: f64,
    /// Share of units with a 60° score above 0.3.
    pub share_03: f64,
    /// Share above 0.8.
    pub share_08: f64,
    /// Share of the spatially shuffled maps above 0.3.
    pub shuffled_03: f64,
}

/// The JSON header of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Header {
    format_version: u32,
    version: String,
    config: ArenaConfig,
    seed: u64,
    steps: u64,
    wall_s: f64,
    /// Sum and count of the training losses since the last curve point.
    loss_window: (f64, u64),
    curve: Vec<CurvePoint>,
    adam_t: Option<u64>,
}

/// A 2-D arena model: settings, seed, place cells, weights, optimiser state and curve.
#[derive(Clone, Debug)]
pub struct ArenaModel {
    /// Every setting.
    pub config: ArenaConfig,
    /// The model seed (centres: stream 1, weights: stream 2; paths by salt).
    pub seed: u64,
    /// The place cells.
    pub place: PlaceCode,
    /// The weights, in [`SorscherDims::layout`] order.
    pub params: Vec<Vec<f32>>,
    /// Optimiser steps done.
    pub steps: u64,
    /// Seconds of training (all sessions).
    pub wall_s: f64,
    /// Sum and count of the training losses since the last curve point.
    pub loss_window: (f64, u64),
    /// The curve so far.
    pub curve: Vec<CurvePoint>,
    /// Adam's `(t, m, v)` (absent before the first step).
    pub adam: Option<crate::model::AdamMoments>,
}

impl ArenaModel {
    /// A fresh, untrained model of `config` and `seed`.
    pub fn new(config: ArenaConfig, seed: u64) -> Result<Self, GridError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(1);
        let place = PlaceCode::random(
            config.place_cells,
            config.arena.box_width,
            config.place_sigma,
            config.place_code,
            &mut rng,
        )?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(2);
        let params = config.dims().init(&mut rng);
        Ok(Self {
            config,
            seed,
            place,
            params,
            steps: 0,
            wall_s: 0.0,
            loss_window: (0.0, 0),
            curve: Vec::new(),
            adam: None,
        })
    }

    /// The untrained network of the same settings and seed (the first control).
    pub fn untrained(&self) -> Result<Self, GridError> {
        Self::new(self.config.clone(), self.seed)
    }

    /// Writes the model to `path` atomically (`path.tmp`, then a rename).
    pub fn save(&self, path: &Path) -> Result<(), GridError> {
        let mut tensors = TensorMap::default();
        let layout = self.config.dims().layout();
        for ((name, [r, c]), v) in layout.iter().zip(&self.params) {
            tensors.insert(*name, vec![*r, *c], v.clone());
        }
        let centres = self.place.centres.iter().flat_map(|c| c.map(|x| x as f32));
        tensors.insert("cells.place", vec![self.place.len(), 2], centres.collect());
        if let Some((_, m, v)) = &self.adam {
            for (((name, [r, c]), m), v) in layout.iter().zip(m).zip(v) {
                tensors.insert(format!("adam.m.{name}"), vec![*r, *c], m.clone());
                tensors.insert(format!("adam.v.{name}"), vec![*r, *c], v.clone());
            }
        }
        let header = Header {
            format_version: FORMAT_VERSION,
            version: env!("CARGO_PKG_VERSION").to_string(),
            config: self.config.clone(),
            seed: self.seed,
            steps: self.steps,
            wall_s: self.wall_s,
            loss_window: self.loss_window,
            curve: self.curve.clone(),
            adam_t: self.adam.as_ref().map(|a| a.0),
        };
        let json = serde_json::to_string(&header).map_err(|e| GridError::Model(e.to_string()))?;
        let tmp = path.with_extension("safetensors.tmp");
        tensors
            .save_with_metadata(
                &tmp,
                Some(HashMap::from([(METADATA_KEY.to_string(), json)])),
            )
            .map_err(|e| GridError::Model(e.to_string()))?;
        std::fs::rename(&tmp, path).map_err(|e| GridError::io(path, e))
    }

    /// Reads a model written by [`ArenaModel::save`], every shape checked.
    pub fn load(path: &Path) -> Result<Self, GridError> {
        let bad = |m: String| GridError::Model(format!("{}: {m}", path.display()));
        let (mut tensors, meta) =
            TensorMap::load_with_metadata(path).map_err(|e| bad(e.to_string()))?;
        let json = meta
            .get(METADATA_KEY)
            .ok_or_else(|| bad("not a 2-D arena model (no explorer_grid_arena header)".into()))?;
        let header: Header =
            serde_json::from_str(json).map_err(|e| bad(format!("malformed header: {e}")))?;
        if header.format_version != FORMAT_VERSION {
            return Err(bad(format!("format version {}", header.format_version)));
        }
        header.config.validate()?;
        let layout = header.config.dims().layout();
        let mut take = |name: &str, shape: [usize; 2]| {
            tensors
                .take_shaped(name, &shape)
                .map_err(|e| bad(e.to_string()))
        };
        let params = layout
            .iter()
            .map(|(n, s)| take(n, *s))
            .collect::<Result<Vec<_>, _>>()?;
        let centres = take("cells.place", [header.config.place_cells, 2])?;
        let adam = match header.adam_t {
            None => None,
            Some(t) => {
                let (mut m, mut v) = (Vec::new(), Vec::new());
                for (n, s) in &layout {
                    m.push(take(&format!("adam.m.{n}"), *s)?);
                    v.push(take(&format!("adam.v.{n}"), *s)?);
                }
                Some((t, m, v))
            }
        };
        // The centres are drawn again from the seed (the file holds them in `f32`, which
        // would change the targets' bits) and checked against the file's.
        let place = Self::new(header.config.clone(), header.seed)?.place;
        let same = place
            .centres
            .iter()
            .flatten()
            .zip(&centres)
            .all(|(a, &b)| *a as f32 == b);
        if !same {
            return Err(bad("the place-cell centres do not match the seed".into()));
        }
        Ok(Self {
            config: header.config,
            seed: header.seed,
            place,
            params,
            steps: header.steps,
            wall_s: header.wall_s,
            loss_window: header.loss_window,
            curve: header.curve,
            adam,
        })
    }
}

/// The block of paths of `seeds` (one path per seed) as the network's inputs and, with
/// `targets`, its targets, into `batch` (whose buffers are reused).
pub fn fill_batch(
    model: &ArenaModel,
    seeds: impl Iterator<Item = u64>,
    targets: bool,
    batch: &mut ArenaBatch,
) {
    let c = &model.config;
    let np = c.place_cells;
    let paths: Vec<_> = seeds.map(|s| c.arena.path(c.seq_len, s)).collect();
    let (b, len) = (paths.len(), c.seq_len);
    (batch.batch, batch.len) = (b, len);
    batch.velocity.resize(len * b * INPUT, 0.0);
    batch.init.resize(b * np, 0.0);
    batch
        .targets
        .resize(if targets { len * b * np } else { 0 }, 0.0);
    batch.positions.clear();
    for (i, path) in paths.iter().enumerate() {
        model
            .place
            .activations(path.pos[0], &mut batch.init[i * np..(i + 1) * np]);
    }
    for t in 1..=len {
        for (i, path) in paths.iter().enumerate() {
            let row = (t - 1) * b + i;
            let v = path.velocity(t);
            batch.velocity[row * INPUT] = v[0] as f32;
            batch.velocity[row * INPUT + 1] = v[1] as f32;
            if targets {
                let y = &mut batch.targets[row * np..(row + 1) * np];
                model.place.activations(path.pos[t], y);
            }
            batch.positions.push(path.pos[t]);
        }
    }
}

/// The minibatch of step `k`.
pub fn training_batch(model: &ArenaModel, k: u64, batch: &mut ArenaBatch) {
    let b = model.config.batch as u64;
    let seeds = (0..b).map(|i| derive_seed(model.seed ^ TRAIN_SALT, k * b + i));
    fill_batch(model, seeds, true, batch);
}

/// The held-out scoring paths `paths` (the same at every scoring) into `batch`, and the
/// network's hidden states over them into `h`.
fn held_out_states(
    model: &ArenaModel,
    paths: std::ops::Range<usize>,
    batch: &mut ArenaBatch,
    h: &mut Vec<f32>,
) {
    let seeds = paths.map(|i| derive_seed(model.seed ^ SCORE_SALT, i as u64));
    fill_batch(model, seeds, false, batch);
    let dims = model.config.dims();
    let (b, len) = (batch.batch, batch.len);
    hidden_states(
        dims,
        &model.params,
        &batch.velocity,
        &batch.init,
        (b, len),
        h,
    );
}

/// The rate maps of every unit (`BINS × BINS` over the box, row = y) from the states
/// `h_1 … h_T` of the `score_paths` held-out paths (the same paths at every scoring).
pub fn rate_maps(model: &ArenaModel) -> Vec<RateMap> {
    let c = &model.config;
    let dims = c.dims();
    let (ng, half) = (dims.units, c.arena.box_width / 2.0);
    let mut maps = MapSums::new(ng);
    let (mut batch, mut h) = (ArenaBatch::default(), Vec::new());
    for start in (0..c.score_paths).step_by(RATE_MAP_CHUNK) {
        let end = (start + RATE_MAP_CHUNK).min(c.score_paths);
        held_out_states(model, start..end, &mut batch, &mut h);
        let b = batch.batch;
        for (row, p) in batch.positions.iter().enumerate() {
            let unit = p.map(|x| (x + half) / c.arena.box_width);
            maps.add(unit, &h[(b + row) * ng..(b + row + 1) * ng]);
        }
    }
    maps.rate_maps()
}

/// The sums of every unit's activity per bin of the square and the samples per bin, from
/// which the rate maps come.
pub struct MapSums {
    units: usize,
    sum: Vec<f64>,
    count: Vec<usize>,
}

impl MapSums {
    /// No samples yet, for `units` units.
    pub fn new(units: usize) -> Self {
        Self {
            units,
            sum: vec![0.0; units * BINS * BINS],
            count: vec![0; BINS * BINS],
        }
    }

    /// One sample: the units' `activity` at the position `unit` of the unit square.
    pub fn add(&mut self, unit: [f64; 2], activity: &[f32]) {
        let bin = |x: f64| ((x * BINS as f64) as usize).min(BINS - 1);
        let cell = bin(unit[1]) * BINS + bin(unit[0]);
        self.count[cell] += 1;
        for (u, &v) in activity.iter().enumerate() {
            self.sum[u * BINS * BINS + cell] += f64::from(v);
        }
    }

    /// Every unit's rate map (`BINS × BINS`, row = y): the mean activity per bin, `NaN`
    /// where no sample fell.
    pub fn rate_maps(&self) -> Vec<RateMap> {
        (0..self.units)
            .map(|u| {
                (0..BINS * BINS)
                    .map(|cell| match self.count[cell] {
                        0 => f64::NAN,
                        n => self.sum[u * BINS * BINS + cell] / n as f64,
                    })
                    .collect()
            })
            .collect()
    }
}

/// The 60° scores of a set of maps and of the same maps spatially shuffled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scored {
    /// Each unit's 60° score (a unit that never fires scores 0 rather than `NaN`).
    pub s60: Vec<f64>,
    /// Each unit's 90° score.
    pub s90: Vec<f64>,
}

impl Scored {
    /// The scores of `maps`.
    pub fn of(maps: &[RateMap]) -> Self {
        let scores: Vec<_> = maps.iter().map(|m| grid_scores(m)).collect();
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        Self {
            s60: scores.iter().map(|s| finite(s.s60)).collect(),
            s90: scores.iter().map(|s| finite(s.s90)).collect(),
        }
    }

    /// The share of units whose 60° score exceeds `threshold`.
    pub fn share_above(&self, threshold: f64) -> f64 {
        self.s60.iter().filter(|&&s| s > threshold).count() as f64 / self.s60.len().max(1) as f64
    }

    /// Units ranked by their 60° score, highest first.
    pub fn ranking(&self) -> Vec<usize> {
        let mut idx: Vec<usize> = (0..self.s60.len()).collect();
        idx.sort_by(|&a, &b| self.s60[b].total_cmp(&self.s60[a]));
        idx
    }
}

/// Held-out paths of the decoding error.
pub const DECODING_PATHS: usize = 1000;

/// The mean decoding error (m) over the states `x_1 … x_T` of [`DECODING_PATHS`] held-out
/// paths (the scoring paths): the position decoded from the readout's softmax (the mean
/// centre of the three most likely cells, Sorscher et al.'s `get_nearest_cell_pos`), and
/// the box centre's error as the baseline a network without path integration beats.
pub fn decoding_error(model: &ArenaModel) -> (f64, f64) {
    let c = &model.config;
    let dims = c.dims();
    let (np, ng) = (dims.place, dims.units);
    let (mut batch, mut h, mut probs) = (ArenaBatch::default(), Vec::new(), Vec::new());
    let (mut err, mut centre, mut n) = (0.0, 0.0, 0usize);
    let paths = DECODING_PATHS.min(c.score_paths);
    for start in (0..paths).step_by(RATE_MAP_CHUNK) {
        let end = (start + RATE_MAP_CHUNK).min(paths);
        held_out_states(model, start..end, &mut batch, &mut h);
        let b = batch.batch;
        let rows = batch.positions.len();
        probs.resize(rows * np, 0.0);
        explorer_nn::host::gemm(
            rows,
            ng,
            np,
            &h[b * ng..],
            false,
            &model.params[3],
            false,
            0.0,
            &mut probs,
        );
        for (row, p) in batch.positions.iter().enumerate() {
            let z = &mut probs[row * np..(row + 1) * np];
            crate::network::softmax(z);
            let d = model.place.decode(z);
            err += ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2)).sqrt();
            centre += (p[0] * p[0] + p[1] * p[1]).sqrt();
            n += 1;
        }
    }
    (err / n as f64, centre / n as f64)
}

/// The scores of a model's maps and of its shuffled maps.
pub fn score(model: &ArenaModel) -> (Vec<RateMap>, Scored, Scored) {
    let maps = rate_maps(model);
    let real = Scored::of(&maps);
    let shuffled = Scored::of(&shuffled_maps(&maps, model.seed ^ SHUFFLE_SALT));
    (maps, real, shuffled)
}

/// How a training session proceeds.
#[derive(Clone, Debug)]
pub struct ArenaTrainOptions {
    /// Optimiser steps in total (a resumed model continues up to this count).
    pub steps: u64,
    /// The model file.
    pub out: std::path::PathBuf,
    /// Stop (with a checkpoint) after this many seconds of this session.
    pub time_limit_s: Option<f64>,
}

/// The summary of a session.
#[derive(Clone, Debug)]
pub struct ArenaSummary {
    /// Steps done in total.
    pub steps: u64,
    /// Optimiser steps per second in this session.
    pub steps_per_s: f64,
    /// Whether the time limit stopped the session before `steps`.
    pub stopped_early: bool,
}

/// Trains `model` in place up to `opts.steps`, scoring every `score_every` steps (a curve
/// point) and writing the model file then and at the end of the session.
pub fn train(
    model: &mut ArenaModel,
    opts: &ArenaTrainOptions,
    mut on_progress: impl FnMut(&ArenaModel, f64),
) -> Result<ArenaSummary, GridError> {
    let config = AdamConfig::with_lr(model.config.lr);
    let mut adam = match model.adam.take() {
        Some((t, m, v)) => HostAdam::from_moments(config, &model.params, t, m, v)
            .map_err(|e| GridError::Model(format!("{}: {e}", opts.out.display())))?,
        None => HostAdam::new(config, &model.params),
    };
    let (start, first, wall0) = (Instant::now(), model.steps, model.wall_s);
    let (mut batch, mut tape, mut grads) =
        (ArenaBatch::default(), SorscherTape::default(), Vec::new());
    let dims = model.config.dims();
    let mut stopped_early = false;
    while model.steps < opts.steps {
        if opts
            .time_limit_s
            .is_some_and(|l| start.elapsed().as_secs_f64() >= l)
        {
            stopped_early = true;
            break;
        }
        training_batch(model, model.steps, &mut batch);
        let wd = model.config.weight_decay;
        let loss = crate::sorscher::loss_and_gradient(
            dims,
            &model.params,
            &batch,
            wd,
            &mut tape,
            &mut grads,
        );
        if !loss.is_finite() || grads.iter().flatten().any(|g| !g.is_finite()) {
            return Err(GridError::Model(format!(
                "step {}: the loss or its gradient is not finite; the model file holds the \
                 last scored step; try a smaller --lr",
                model.steps
            )));
        }
        let mut views: Vec<&mut [f32]> = model.params.iter_mut().map(Vec::as_mut_slice).collect();
        adam.step(&mut views, &grads);
        model.steps += 1;
        model.loss_window.0 += loss;
        model.loss_window.1 += 1;
        model.wall_s = wall0 + start.elapsed().as_secs_f64();
        let every = model.config.score_every;
        if every > 0 && model.steps.is_multiple_of(every) {
            add_curve_point(model);
            store(model, &adam, &opts.out)?;
        }
        on_progress(model, loss);
    }
    model.wall_s = wall0 + start.elapsed().as_secs_f64();
    store(model, &adam, &opts.out)?;
    let session = start.elapsed().as_secs_f64().max(1e-9);
    Ok(ArenaSummary {
        steps: model.steps,
        steps_per_s: (model.steps - first) as f64 / session,
        stopped_early,
    })
}

/// Scores the model and appends the curve point of its current step.
fn add_curve_point(model: &mut ArenaModel) {
    let (_, real, shuffled) = score(model);
    let (sum, n) = model.loss_window;
    model.curve.push(CurvePoint {
        step: model.steps,
        wall_s: model.wall_s,
        loss: if n == 0 { f64::NAN } else { sum / n as f64 },
        share_03: real.share_above(0.3),
        share_08: real.share_above(0.8),
        shuffled_03: shuffled.share_above(0.3),
    });
    model.loss_window = (0.0, 0);
}

/// Writes `model` with Adam's state to `path`.
fn store(model: &mut ArenaModel, adam: &HostAdam, path: &Path) -> Result<(), GridError> {
    let (t, m, v) = adam.moments();
    model.adam = Some((t, m.to_vec(), v.to_vec()));
    let result = model.save(path);
    model.adam = None;
    result
}

/// One row of the results table: a network's share of units above the two thresholds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultRow {
    /// What was scored.
    pub what: String,
    /// Share of units with a 60° score above 0.3.
    pub share_03: f64,
    /// Share above 0.8.
    pub share_08: f64,
    /// Share with a 90° score above 0.3.
    pub share_90_03: f64,
    /// The highest 60° score.
    pub best: f64,
}

impl ResultRow {
    fn of(what: &str, s: &Scored) -> Self {
        Self {
            what: what.into(),
            share_03: s.share_above(0.3),
            share_08: s.share_above(0.8),
            share_90_03: s.s90.iter().filter(|&&v| v > 0.3).count() as f64
                / s.s90.len().max(1) as f64,
            best: s.s60.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// The results of a run: the trained network beside its two controls (the untrained network
/// of the same seed, and the trained network's maps spatially shuffled), with the settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaResults {
    /// The network and its settings, in words (the table's caption).
    pub network: String,
    /// Every setting, as the model file stores them.
    pub config: serde_json::Value,
    /// The model seed.
    pub seed: u64,
    /// Optimiser steps done.
    pub steps: u64,
    /// Seconds of training.
    pub wall_s: f64,
    /// Held-out paths of the rate maps.
    pub score_paths: usize,
    /// Held-out paths of the decoding error.
    pub decoding_paths: usize,
    /// Trained, untrained, trained with shuffled maps, untrained with shuffled maps.
    pub rows: Vec<ResultRow>,
    /// Mean decoding error (m) of the trained network, the untrained one and the box
    /// centre, on held-out paths ([`decoding_error`]).
    pub decoding_error_m: [f64; 3],
}

/// What the end of a run scores: the results, the trained network's maps and scores (for
/// the pictures) and the untrained network's and shuffled maps' scores.
pub struct FinalScores {
    /// The table.
    pub results: ArenaResults,
    /// The trained network's rate maps.
    pub maps: Vec<RateMap>,
    /// Their scores.
    pub trained: Scored,
    /// The untrained network's scores.
    pub untrained: Scored,
    /// The trained network's shuffled maps' scores.
    pub shuffled: Scored,
}

/// The scores of a trained network and of its controls, and its decoding errors, put
/// together; shared by both networks of the arena.
pub struct Scoring {
    /// The trained network's maps, their scores and their shuffled maps' scores.
    pub trained: (Vec<RateMap>, Scored, Scored),
    /// The untrained network's scores and its shuffled maps' scores.
    pub untrained: (Scored, Scored),
    /// Trained, untrained and box-centre decoding errors, m.
    pub decoding_error_m: [f64; 3],
}

impl FinalScores {
    /// The table of `scoring` with the run's description (`results` holds everything but
    /// the rows and the errors, which this fills in).
    pub fn assemble(mut results: ArenaResults, scoring: Scoring) -> Self {
        let (maps, trained, shuffled) = scoring.trained;
        let (untrained, untrained_shuffled) = scoring.untrained;
        results.rows = vec![
            ResultRow::of(&format!("trained ({} steps)", results.steps), &trained),
            ResultRow::of("untrained (same seed)", &untrained),
            ResultRow::of("trained, spatially shuffled maps", &shuffled),
            ResultRow::of("untrained, spatially shuffled maps", &untrained_shuffled),
        ];
        results.decoding_error_m = scoring.decoding_error_m;
        Self {
            results,
            maps,
            trained,
            untrained,
            shuffled,
        }
    }
}

/// Sorscher et al.'s network and its settings, in words.
pub fn describe(c: &ArenaConfig) -> String {
    format!(
        "Sorscher et al. 2019's ReLU RNN in the {} m box: {} units, {} place cells \
         (σ = {} m, {}), batch {} × {} steps, Adam {}, weight decay {}",
        c.arena.box_width,
        c.units,
        c.place_cells,
        c.place_sigma,
        match c.place_code {
            PlaceCodeKind::Gaussian => "Gaussian softmax".to_string(),
            PlaceCodeKind::DifferenceOfSoftmaxes { surround } => {
                format!("difference of softmaxes, surround {surround}")
            }
        },
        c.batch,
        c.seq_len,
        c.lr,
        c.weight_decay,
    )
}

/// Scores the trained network and both controls on the held-out paths.
pub fn final_scores(model: &ArenaModel) -> Result<FinalScores, GridError> {
    let untrained_model = model.untrained()?;
    let (_, untrained, untrained_shuffled) = score(&untrained_model);
    let (trained_err, centre_err) = decoding_error(model);
    let (untrained_err, _) = decoding_error(&untrained_model);
    let results = ArenaResults {
        network: describe(&model.config),
        config: serde_json::to_value(&model.config).map_err(|e| GridError::Model(e.to_string()))?,
        seed: model.seed,
        steps: model.steps,
        wall_s: model.wall_s,
        score_paths: model.config.score_paths,
        decoding_paths: DECODING_PATHS.min(model.config.score_paths),
        rows: Vec::new(),
        decoding_error_m: [f64::NAN; 3],
    };
    let scoring = Scoring {
        trained: score(model),
        untrained: (untrained, untrained_shuffled),
        decoding_error_m: [trained_err, untrained_err, centre_err],
    };
    Ok(FinalScores::assemble(results, scoring))
}

impl ArenaResults {
    /// The table in Markdown.
    pub fn markdown(&self) -> String {
        let mut out = format!(
            "{}; seed {}, {} steps, {:.0} s; scores on {} held-out paths.\n\n\
             | network | 60° > 0.3 | 60° > 0.8 | 90° > 0.3 | best 60° |\n\
             |---|---|---|---|---|\n",
            self.network, self.seed, self.steps, self.wall_s, self.score_paths
        );
        for r in &self.rows {
            out.push_str(&format!(
                "| {} | {:.1} % | {:.1} % | {:.1} % | {:.2} |\n",
                r.what,
                100.0 * r.share_03,
                100.0 * r.share_08,
                100.0 * r.share_90_03,
                r.best
            ));
        }
        let [t, u, c] = self.decoding_error_m;
        out.push_str(&format!(
            "\nMean decoding error on {} held-out paths (top-3 place-cell centres): trained \
             {t:.3} m, untrained {u:.3} m, box centre {c:.3} m.\n",
            self.decoding_paths
        ));
        out
    }
}

/// The curve as CSV: `step,wall_s,loss,share_03,share_08,shuffled_03`.
pub fn curve_csv(model: &ArenaModel) -> String {
    curve_points_csv(&model.curve)
}

/// Curve points as CSV: `step,wall_s,loss,share_03,share_08,shuffled_03`.
pub fn curve_points_csv(curve: &[CurvePoint]) -> String {
    let mut out = String::from("step,wall_s,loss,share_03,share_08,shuffled_03\n");
    for p in curve {
        out.push_str(&format!(
            "{},{:.1},{:.6},{:.4},{:.4},{:.4}\n",
            p.step, p.wall_s, p.loss, p.share_03, p.share_08, p.shuffled_03
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> ArenaConfig {
        ArenaConfig {
            place_cells: 32,
            units: 24,
            batch: 8,
            seq_len: 10,
            lr: 1e-2,
            score_every: 3,
            score_paths: 40,
            ..ArenaConfig::default()
        }
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("explorer-arena-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A short run lowers the loss, and a run stopped and resumed ends with the same bits
    /// as an uninterrupted one (weights, Adam's moments, curve).
    #[test]
    fn training_lowers_the_loss_and_resumes_bit_for_bit() {
        let d = dir("resume");
        let (a, b) = (d.join("a.safetensors"), d.join("b.safetensors"));
        let mut whole = ArenaModel::new(tiny(), 9).unwrap();
        let mut losses = Vec::new();
        let opts = |out: &Path, steps| ArenaTrainOptions {
            steps,
            out: out.into(),
            time_limit_s: None,
        };
        train(&mut whole, &opts(&a, 30), |_, l| losses.push(l)).unwrap();
        let (early, late) = (
            losses[..5].iter().sum::<f64>(),
            losses[25..].iter().sum::<f64>(),
        );
        assert!(late < early, "loss {early} → {late}");

        let mut part = ArenaModel::new(tiny(), 9).unwrap();
        train(&mut part, &opts(&b, 13), |_, _| {}).unwrap();
        let mut resumed = ArenaModel::load(&b).unwrap();
        train(&mut resumed, &opts(&b, 30), |_, _| {}).unwrap();
        let (x, y) = (ArenaModel::load(&a).unwrap(), ArenaModel::load(&b).unwrap());
        assert_eq!(x.params, y.params);
        assert_eq!(x.adam, y.adam);
        assert_eq!(x.steps, 30);
        let strip = |m: &ArenaModel| {
            m.curve
                .iter()
                .map(|p| (p.step, p.loss.to_bits(), p.share_03.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(strip(&x), strip(&y));
        assert_eq!(x.curve.len(), 10);
        assert!(!a.with_extension("safetensors.tmp").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// The bits do not depend on the thread count: products big enough to be split over
    /// threads (128 units, 320 rows) give the same weights on one thread and on two.
    #[test]
    fn the_same_seed_gives_the_same_bits_on_one_and_two_threads() {
        use explorer_learn::training::trainer::with_threads;
        let d = dir("threads");
        let config = ArenaConfig {
            units: 128,
            place_cells: 64,
            batch: 40,
            seq_len: 8,
            score_every: 0,
            ..tiny()
        };
        let run = |threads: usize, name: &str| {
            let out = d.join(name);
            let mut model = ArenaModel::new(config.clone(), 5).unwrap();
            let opts = ArenaTrainOptions {
                steps: 3,
                out,
                time_limit_s: None,
            };
            with_threads(threads, || train(&mut model, &opts, |_, _| {}).unwrap()).unwrap();
            model.params
        };
        assert_eq!(run(1, "one.safetensors"), run(2, "two.safetensors"));
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn rate_maps_cover_the_box_and_controls_are_reproducible() {
        let model = ArenaModel::new(tiny(), 4).unwrap();
        let maps = rate_maps(&model);
        assert_eq!(maps.len(), 24);
        assert!(maps.iter().flatten().all(|v| v.is_nan() || *v >= 0.0));
        let (_, a, s) = score(&model);
        let (_, b, t) = score(&model.untrained().unwrap());
        assert_eq!((a, s), (b, t));
        // The box centre's error is the mean distance to the centre of a 2.2 m square,
        // 2.2 · (√2 + ln(1 + √2)) / 6 = 0.842 m, for paths that cover the box evenly.
        let (net, centre) = decoding_error(&model);
        assert!(
            net.is_finite() && (centre - 0.842).abs() < 0.05,
            "{net} {centre}"
        );
        let bad = ArenaConfig { units: 0, ..tiny() };
        let e = ArenaModel::new(bad, 1).unwrap_err();
        assert!(e.to_string().contains("units"), "{e}");
    }
}
