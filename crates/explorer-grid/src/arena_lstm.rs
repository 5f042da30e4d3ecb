//! Banino et al. 2018's network in the 2-D arena (issue 27 item 1): the LSTM of §3.2 (the
//! very network behind the game's `grid` block: [`crate::network`], [`crate::backprop`])
//! trained on the arena's rat-like paths ([`crate::arena`]) with Banino's inputs
//! `[d_t, sin ω_t, cos ω_t]`, place cells (Eq. 5 in the unit square), head-direction cells
//! (Eq. 6), the linear bottleneck with dropout 0.5, weight decay 10⁻⁵ and RMSProp 10⁻⁵ with
//! momentum 0.9 and per-element clipping 10⁻⁵ ([`banino`]), and scored like Sorscher et
//! al.'s network ([`crate::arena_train`]): rate maps of the bottleneck units on held-out
//! paths, the 60° and 90° scores, and the two controls.
//!
//! The model is a [`GridModel`] whose settings carry an [`ArenaSetting`]. Training is
//! [`crate::train::train`] run in stretches of `score_every` steps with a curve point after
//! each, kept in the model's training state with the window of losses since the last point,
//! so that `--resume` continues a run bit for bit. One departure from Banino's code: the
//! bottleneck has a bias (the game's network has one; it starts at zero).

use explorer_learn::common::derive_seed;
use std::path::Path;
use std::time::Instant;

use crate::GridError;
use crate::arena::Arena;
use crate::arena_train::{
    ArenaResults, ArenaSummary, ArenaTrainOptions, CurvePoint, DECODING_PATHS, FinalScores,
    MapSums, Scored, Scoring,
};
use crate::backprop::Workspace;
use crate::config::{ArenaSetting, GridConfig, GridOptimizer, InputMode};
use crate::model::GridModel;
use crate::network::{Dims, TrainBatch};
use crate::score::{RateMap, shuffled_maps};
use crate::train::{self, TRAIN_SALT, TrainOptions};

/// Salt of the held-out scoring path seeds.
pub const SCORE_SALT: u64 = 0x2D_BA61_0000_0002;
/// Salt of the shuffled-map control.
pub const SHUFFLE_SALT: u64 = 0x2D_BA61_0000_0003;
/// Held-out paths run through the network at once (100 paths of 100 steps: a 20 MB tape).
const CHUNK: usize = 100;

/// Banino et al. 2018's settings (deepmind/grid-cells' `train.py`) in `arena`: 256 place
/// cells of σ = 0.01 m, 12 head-direction cells of concentration 20, an LSTM of 128 units,
/// a 256-unit bottleneck with dropout 0.5, weight decay 10⁻⁵, minibatches of 10 paths of
/// 100 steps, RMSProp 10⁻⁵ (decay 0.9, momentum 0.9) with every gradient element clipped
/// to ±10⁻⁵ (the global-norm clip of 1 never acts then: the norm stays below
/// 10⁻⁵ · √parameters ≈ 0.004); scored every 1,000 steps on 4,000 held-out paths (Banino's
/// rate maps).
pub fn banino(arena: Arena) -> GridConfig {
    GridConfig {
        inputs: InputMode::Velocity,
        place_cells: 256,
        place_scale: 0.01 / arena.box_width,
        hd_cells: 12,
        hd_concentration: 20.0,
        lstm_units: 128,
        bottleneck: 256,
        dropout: 0.5,
        block_steps: 100,
        batch: 10,
        lr: 1e-5,
        optimizer: GridOptimizer::BANINO,
        clip_element: Some(1e-5),
        weight_decay: 1e-5,
        arena: Some(ArenaSetting {
            arena,
            score_every: 1000,
            score_paths: 4000,
        }),
        ..GridConfig::default()
    }
}

/// The arena of a 2-D model; an error for a model of the game's box.
pub fn setting(model: &GridModel) -> Result<&ArenaSetting, GridError> {
    model.config.arena.as_ref().ok_or_else(|| {
        GridError::Model(
            "a model of the game's box, not of the 2-D arena (train one with `explorer grid \
             arena --model banino`)"
                .into(),
        )
    })
}

/// The paths of `seeds` (`block_steps` steps each) as a batch, into `batch` (whose buffers
/// are reused): row `t·B + b` is step `t + 1` of path `b`, with Banino's input of the step
/// and, as targets, the cells of the position and heading it reaches; the initial state
/// comes from the cells of the start. Positions are normalised to the unit square with a
/// zero third coordinate (the place cells' plane).
pub fn fill_batch(model: &GridModel, seeds: impl Iterator<Item = u64>, batch: &mut TrainBatch) {
    let c = &model.config;
    let arena = &c.arena.as_ref().expect("a 2-D arena model").arena;
    let dims = Dims::of(c);
    let paths: Vec<_> = seeds.map(|s| arena.path(c.block_steps, s)).collect();
    let (b, len) = (paths.len(), c.block_steps);
    let unit = |p: [f64; 2]| {
        let w = arena.box_width;
        [p[0] / w + 0.5, p[1] / w + 0.5, 0.0]
    };
    // Every element is written below: the buffers are only sized, not cleared.
    (batch.batch, batch.len) = (b, len);
    batch.inputs.resize(len * b * dims.input, 0.0);
    batch.place.resize(len * b * dims.place, 0.0);
    batch.hd.resize(len * b * dims.hd, 0.0);
    batch.init.resize(b * (dims.place + dims.hd), 0.0);
    batch.positions.clear();
    for (i, path) in paths.iter().enumerate() {
        let row = &mut batch.init[i * (dims.place + dims.hd)..(i + 1) * (dims.place + dims.hd)];
        let (pc, hc) = row.split_at_mut(dims.place);
        model.place.activations(unit(path.pos[0]), pc);
        model.hd.activations(path.heading[0], hc);
    }
    for t in 1..=len {
        for (i, path) in paths.iter().enumerate() {
            let row = (t - 1) * b + i;
            let x = path.egocentric(t).map(|v| v as f32);
            batch.inputs[row * dims.input..(row + 1) * dims.input].copy_from_slice(&x);
            let p = unit(path.pos[t]);
            let place = &mut batch.place[row * dims.place..(row + 1) * dims.place];
            model.place.activations(p, place);
            let hd = &mut batch.hd[row * dims.hd..(row + 1) * dims.hd];
            model.hd.activations(path.heading[t], hd);
            batch.positions.push(p);
        }
    }
}

/// The minibatch of step `k`: paths of seeds `derive_seed(seed ^ TRAIN_SALT, k·B + b)`.
pub fn training_batch(model: &GridModel, k: u64, batch: &mut TrainBatch) {
    let b = model.config.batch as u64;
    let seeds = (0..b).map(|i| derive_seed(model.seed ^ TRAIN_SALT, k * b + i));
    fill_batch(model, seeds, batch);
}

/// Runs the network without dropout over the held-out paths `paths` (the same at every
/// scoring), chunk by chunk, handing each chunk's batch and workspace to `visit`.
fn over_held_out(model: &GridModel, paths: usize, mut visit: impl FnMut(&TrainBatch, &Workspace)) {
    let dims = Dims::of(&model.config);
    let (mut batch, mut ws) = (TrainBatch::default(), Workspace::default());
    for start in (0..paths).step_by(CHUNK) {
        let end = (start + CHUNK).min(paths);
        let seeds = (start..end).map(|i| derive_seed(model.seed ^ SCORE_SALT, i as u64));
        fill_batch(model, seeds, &mut batch);
        ws.forward(dims, &model.params.values, &batch);
        visit(&batch, &ws);
    }
}

/// The rate maps of every bottleneck unit (`BINS × BINS` over the box, row = y) from the
/// features `g_1 … g_T` along the `score_paths` held-out paths.
pub fn rate_maps(model: &GridModel) -> Result<Vec<RateMap>, GridError> {
    let paths = setting(model)?.score_paths;
    let g = model.config.bottleneck;
    let mut maps = MapSums::new(g);
    over_held_out(model, paths, |batch, ws| {
        let features = ws.bottleneck();
        for (row, p) in batch.positions.iter().enumerate() {
            maps.add([p[0], p[1]], &features[row * g..(row + 1) * g]);
        }
    });
    Ok(maps.rate_maps())
}

/// The mean decoding error (m) over the states of [`DECODING_PATHS`] held-out paths: the
/// position decoded from the place head (the mean of the three most likely centres), and
/// the box centre's error, the baseline a network without path integration beats.
pub fn decoding_error(model: &GridModel) -> Result<(f64, f64), GridError> {
    let s = setting(model)?;
    let (w, np) = (s.arena.box_width, model.config.place_cells);
    let (mut err, mut centre, mut n) = (0.0, 0.0, 0usize);
    let mut probs = vec![0.0f32; np];
    over_held_out(model, DECODING_PATHS.min(s.score_paths), |batch, ws| {
        let log_pc = ws.place_log_probs();
        for (row, p) in batch.positions.iter().enumerate() {
            for (q, l) in probs.iter_mut().zip(&log_pc[row * np..(row + 1) * np]) {
                *q = l.exp();
            }
            let d = model.place.decode(&probs);
            err += w * ((d[0] - p[0]).powi(2) + (d[1] - p[1]).powi(2)).sqrt();
            centre += w * ((p[0] - 0.5).powi(2) + (p[1] - 0.5).powi(2)).sqrt();
            n += 1;
        }
    });
    Ok((err / n.max(1) as f64, centre / n.max(1) as f64))
}

/// The scores of a model's maps and of its shuffled maps.
pub fn score(model: &GridModel) -> Result<(Vec<RateMap>, Scored, Scored), GridError> {
    let maps = rate_maps(model)?;
    let real = Scored::of(&maps);
    let shuffled = Scored::of(&shuffled_maps(&maps, model.seed ^ SHUFFLE_SALT));
    Ok((maps, real, shuffled))
}

/// The network and its settings, in words.
pub fn describe(c: &GridConfig) -> String {
    let width = c.arena.as_ref().map_or(f64::NAN, |a| a.arena.box_width);
    let optimizer = match c.optimizer {
        GridOptimizer::Adam => "Adam".to_string(),
        GridOptimizer::Rmsprop { momentum, .. } => format!("RMSProp (momentum {momentum})"),
    };
    format!(
        "Banino et al. 2018's LSTM in the {width} m box: {} LSTM units, {} bottleneck units \
         (dropout {}), {} place cells (σ = {:.3} m), {} head-direction cells (κ {}), batch \
         {} × {} steps, {optimizer} {}, element clip {}, weight decay {}",
        c.lstm_units,
        c.bottleneck,
        c.dropout,
        c.place_cells,
        c.place_scale * width,
        c.hd_cells,
        c.hd_concentration,
        c.batch,
        c.block_steps,
        c.lr,
        c.clip_element.map_or("none".into(), |v| v.to_string()),
        c.weight_decay,
    )
}

/// Scores the trained network and both controls (the untrained network of the same
/// settings and seed; spatially shuffled maps) on the held-out paths.
pub fn final_scores(model: &GridModel) -> Result<FinalScores, GridError> {
    let s = setting(model)?;
    let untrained_model = GridModel::new(model.config.clone(), model.seed)?;
    let (_, untrained, untrained_shuffled) = score(&untrained_model)?;
    let (trained_err, centre_err) = decoding_error(model)?;
    let (untrained_err, _) = decoding_error(&untrained_model)?;
    let results = ArenaResults {
        network: describe(&model.config),
        config: serde_json::to_value(&model.config).map_err(|e| GridError::Model(e.to_string()))?,
        seed: model.seed,
        steps: model.training.steps,
        wall_s: model.training.wall_s,
        score_paths: s.score_paths,
        decoding_paths: DECODING_PATHS.min(s.score_paths),
        rows: Vec::new(),
        decoding_error_m: [f64::NAN; 3],
    };
    let scoring = Scoring {
        trained: score(model)?,
        untrained: (untrained, untrained_shuffled),
        decoding_error_m: [trained_err, untrained_err, centre_err],
    };
    Ok(FinalScores::assemble(results, scoring))
}

/// Trains `model` up to `opts.steps` in stretches of `score_every` steps, scoring after
/// each (a curve point, then the model file), and writes the model file at the end. A model
/// saved at a scoring step before its point was added (a run killed in between) is scored
/// first. `on_point` sees every new point.
pub fn train(
    model: &mut GridModel,
    opts: &ArenaTrainOptions,
    mut on_point: impl FnMut(&GridModel),
) -> Result<ArenaSummary, GridError> {
    let every = setting(model)?.score_every;
    let (start, first) = (Instant::now(), model.training.steps);
    let mut stopped_early = false;
    loop {
        let steps = model.training.steps;
        let scored = model.training.curve.last().map(|p| p.step) == Some(steps);
        if every > 0 && steps > 0 && steps.is_multiple_of(every) && !scored {
            add_curve_point(model)?;
            model.save(&opts.out)?;
            on_point(model);
        }
        if steps >= opts.steps {
            break;
        }
        let left = opts.time_limit_s.map(|l| l - start.elapsed().as_secs_f64());
        if left.is_some_and(|l| l <= 0.0) {
            stopped_early = true;
            break;
        }
        let next = steps
            .checked_div(every)
            .map_or(opts.steps, |k| ((k + 1) * every).min(opts.steps));
        let stretch = TrainOptions {
            steps: next,
            eval_every: 0,
            checkpoint_every: 0,
            out: opts.out.clone(),
            time_limit_s: left,
        };
        train::train(model, &stretch, |_| {})?;
        if model.training.steps < next {
            stopped_early = true;
            break;
        }
    }
    let session = start.elapsed().as_secs_f64().max(1e-9);
    Ok(ArenaSummary {
        steps: model.training.steps,
        steps_per_s: (model.training.steps - first) as f64 / session,
        stopped_early,
    })
}

/// Scores the model and appends the curve point of its current step.
fn add_curve_point(model: &mut GridModel) -> Result<(), GridError> {
    let (_, real, shuffled) = score(model)?;
    let (sum, n) = model.training.loss_window;
    let point = CurvePoint {
        step: model.training.steps,
        wall_s: model.training.wall_s,
        loss: if n == 0 { f64::NAN } else { sum / n as f64 },
        share_03: real.share_above(0.3),
        share_08: real.share_above(0.8),
        shuffled_03: shuffled.share_above(0.3),
    };
    model.training.curve.push(point);
    model.training.loss_window = (0.0, 0);
    Ok(())
}

/// Loads a 2-D arena LSTM from `path`, refusing a model of the game's box.
pub fn load(path: &Path) -> Result<GridModel, GridError> {
    let model = GridModel::load(path)?;
    setting(&model)?;
    Ok(model)
}

/// Which network of the arena the model file at `path` holds, by its header: `sorscher`
/// ([`crate::arena_train`]) or `banino` (this module).
pub fn network_of_file(path: &Path) -> Result<&'static str, GridError> {
    let (_, meta) = explorer_nn::tensors::TensorMap::load_with_metadata(path)
        .map_err(|e| GridError::Model(format!("{}: {e}", path.display())))?;
    if meta.contains_key(crate::arena_train::METADATA_KEY) {
        Ok("sorscher")
    } else if meta.contains_key(crate::model::METADATA_KEY) {
        Ok("banino")
    } else {
        Err(GridError::Model(format!(
            "{} is not a grid model",
            path.display()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::idx;
    use crate::score::BINS;

    /// Banino's settings at a size that trains in a test.
    fn tiny() -> GridConfig {
        let mut c = banino(Arena::default());
        c.place_cells = 32;
        c.place_scale = 0.1;
        c.hd_cells = 6;
        c.lstm_units = 16;
        c.bottleneck = 12;
        c.block_steps = 20;
        c.batch = 8;
        (c.lr, c.optimizer, c.clip_element) = (1e-2, GridOptimizer::Adam, None);
        let a = c.arena.as_mut().unwrap();
        (a.score_every, a.score_paths) = (100, 300);
        c
    }

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("arena-lstm-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn training_lowers_the_decoding_error_and_resumes_bit_for_bit() {
        let d = dir("resume");
        let opts = |steps, out: &Path| ArenaTrainOptions {
            steps,
            out: out.to_path_buf(),
            time_limit_s: None,
        };
        let mut whole = GridModel::new(tiny(), 3).unwrap();
        let before = decoding_error(&whole).unwrap();
        train(&mut whole, &opts(600, &d.join("whole.safetensors")), |_| {}).unwrap();
        let after = decoding_error(&whole).unwrap();
        assert!(after.0 < 0.6 * before.1, "{before:?} → {after:?}");
        assert_eq!(whole.training.curve.len(), 6);

        let part = d.join("part.safetensors");
        let mut m = GridModel::new(tiny(), 3).unwrap();
        train(&mut m, &opts(250, &part), |_| {}).unwrap();
        let mut m = load(&part).unwrap();
        assert_eq!((m.training.steps, m.training.curve.len()), (250, 2));
        train(&mut m, &opts(600, &part), |_| {}).unwrap();
        assert_eq!(m.params.values, whole.params.values);
        // Everything but the wall time.
        let bits = |c: &[CurvePoint]| {
            let f = |p: &CurvePoint| (p.step, p.loss, p.share_03, p.share_08, p.shuffled_03);
            c.iter().map(f).collect::<Vec<_>>()
        };
        assert_eq!(bits(&m.training.curve), bits(&whole.training.curve));
    }

    #[test]
    fn weight_decay_reaches_the_bottleneck_and_the_heads_only() {
        let d = dir("decay");
        let step = |weight_decay: f64| {
            let mut c = tiny();
            // No global-norm clip, which would carry the decay's share of the norm to
            // every parameter.
            (c.weight_decay, c.max_grad_norm) = (weight_decay, 1e9);
            let mut m = GridModel::new(c, 5).unwrap();
            let opts = ArenaTrainOptions {
                steps: 1,
                out: d.join(format!("wd-{weight_decay}.safetensors")),
                time_limit_s: None,
            };
            train(&mut m, &opts, |_| {}).unwrap();
            m.params.values
        };
        let (plain, decayed) = (step(0.0), step(0.5));
        for (i, (a, b)) in plain.iter().zip(&decayed).enumerate() {
            let decays = [idx::W_G, idx::W_PC, idx::W_HD].contains(&i);
            assert_eq!(a != b, decays, "parameter {i}");
        }
    }

    #[test]
    fn a_box_model_is_refused_and_positions_fill_the_square() {
        let d = dir("refuse");
        let file = d.join("box.safetensors");
        GridModel::new(GridConfig::default(), 1)
            .unwrap()
            .save(&file)
            .unwrap();
        let e = load(&file).unwrap_err().to_string();
        assert!(e.contains("explorer grid arena"), "{e}");

        let model = GridModel::new(tiny(), 1).unwrap();
        assert!(model.place.centres.iter().all(|c| c[2] == 0.0));
        let maps = rate_maps(&model).unwrap();
        assert_eq!(maps.len(), 12);
        let seen = maps[0].iter().filter(|v| v.is_finite()).count();
        assert!(
            seen > BINS * BINS * 9 / 10,
            "{seen} of {} bins",
            BINS * BINS
        );
    }
}
