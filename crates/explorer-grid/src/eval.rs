//! Evaluation on held-out trajectories (SPEC §14): the error, in km, of the position
//! decoded from the predicted place cells (the probability-weighted mean of the top-3
//! centres), at chosen steps, next to two baselines: always the box centre, and dead
//! reckoning with the true velocity from the known start (what path integration should
//! approach); and the decoding of the true targets, the resolution floor of the cells and
//! the decoder.
//!
//! Held-out trajectories come from seeds salted apart from the training seeds, so no test
//! path is ever trained on.

use explorer_game::MapPoint;
use explorer_game::geometry::{BOX_HALF_WIDTH, H_MAX, H_MIN, H_SCALE, X_SCALE};
use explorer_learn::common::derive_seed;
use serde::{Deserialize, Serialize};

use crate::config::InputMode;
use crate::model::GridModel;
use crate::network::{Engine, State};
use crate::trajectory::{Block, Generator};

/// Salt of the held-out trajectory seeds.
pub const EVAL_SALT: u64 = 0xE7A1_6121_D000_0001;
/// Steps at which `explorer grid eval` reports errors. Training blocks have 200 steps;
/// step 400 (a whole level-0 episode) shows how the network extrapolates.
pub const REPORT_STEPS: [usize; 5] = [1, 50, 100, 200, 400];

/// Mean and 95th percentile of a set of errors, km.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorStat {
    /// Mean, km.
    pub mean_km: f64,
    /// 95th percentile, km.
    pub p95_km: f64,
}

impl ErrorStat {
    /// The statistics of `errors` (not empty).
    pub fn of(errors: &mut [f64]) -> Self {
        errors.sort_by(f64::total_cmp);
        let n = errors.len();
        let mean_km = errors.iter().sum::<f64>() / n as f64;
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n) - 1;
        Self {
            mean_km,
            p95_km: errors[rank],
        }
    }
}

/// The errors at one step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepErrors {
    /// Steps since the start of the trajectory.
    pub step: usize,
    /// The grid network's decoded position.
    pub model: ErrorStat,
    /// Always the box centre `(0, 0, 4.25)`.
    pub box_centre: ErrorStat,
    /// Dead reckoning with the true velocity from the known start.
    pub dead_reckoning: ErrorStat,
    /// Decoding the true place-cell targets (Eq. 5): the resolution floor of the cells and
    /// the decoder, what a perfect network would reach.
    pub target_decoding: ErrorStat,
}

/// An evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// Held-out trajectories.
    pub trajectories: usize,
    /// Input mode of the model.
    pub inputs: InputMode,
    /// Level (τ) of the trajectories.
    pub level: u8,
    /// Optimiser steps the model was trained for.
    pub trained_steps: u64,
    /// One entry per report step.
    pub steps: Vec<StepErrors>,
    /// Mean decoding error over all steps `1..=200`, km.
    pub mean_km_over_block: f64,
}

/// Map coordinates (km) of a normalised position.
pub fn denormalise(p: [f64; 3]) -> MapPoint {
    MapPoint::new(
        p[0] * X_SCALE - BOX_HALF_WIDTH,
        p[1] * X_SCALE - BOX_HALF_WIDTH,
        p[2] * H_SCALE + H_MIN,
    )
}

/// Distance between two map points, km.
pub fn distance_km(a: MapPoint, b: MapPoint) -> f64 {
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.h - b.h).powi(2)).sqrt()
}

/// The network's input at state `t` of `block`.
pub fn input_of(block: &Block, t: usize, mode: InputMode, out: &mut [f32]) {
    let k = block.kinematics(t);
    match mode {
        InputMode::Paper => out.copy_from_slice(&k),
        InputMode::Velocity => out.copy_from_slice(&k[3..]),
    }
}

/// Runs the engine along `block`; returns the decoded map position of every state.
pub fn decode_block(model: &GridModel, engine: &Engine, block: &Block) -> Vec<MapPoint> {
    let d = engine.dims();
    let mut state: State =
        engine.initial_state(&model.place, &model.hd, block.pos(0), block.heading[0]);
    let mut input = vec![0.0; d.input];
    let (mut g, mut gates, mut probs) = (
        vec![0.0; d.bottleneck],
        vec![0.0; 4 * d.hidden],
        vec![0.0; d.place],
    );
    (0..block.len())
        .map(|t| {
            input_of(block, t, model.config.inputs, &mut input);
            engine.step(&mut state, &input, &mut g, &mut gates);
            engine.place_probs(&g, &mut probs);
            denormalise(model.place.decode(&probs))
        })
        .collect()
}

/// Dead reckoning: the known start, then `p̂_t = clip(p̂_{t−1} + τ (v_{t−1} + v_t)/2)`
/// (Eq. 2's uniform-acceleration step, exact away from the walls), clipped to the box.
pub fn dead_reckoning(block: &Block, tau: f64, v_max: f64) -> Vec<MapPoint> {
    let mut p = block.map[0];
    let mut out = vec![p];
    for t in 1..block.len() {
        let (a, b) = (block.vel[t - 1], block.vel[t]);
        let s = 0.5 * tau * v_max;
        p = MapPoint::new(
            (p.x + s * (a[0] + b[0])).clamp(-BOX_HALF_WIDTH, BOX_HALF_WIDTH),
            (p.y + s * (a[1] + b[1])).clamp(-BOX_HALF_WIDTH, BOX_HALF_WIDTH),
            (p.h + s * (a[2] + b[2])).clamp(H_MIN, H_MAX),
        );
        out.push(p);
    }
    out
}

/// Evaluates `model` on `trajectories` held-out paths of the longest report step,
/// reporting the steps of `report_steps`.
pub fn evaluate(
    model: &GridModel,
    trajectories: usize,
    report_steps: &[usize],
    seed: u64,
) -> EvalReport {
    let longest = report_steps
        .iter()
        .copied()
        .max()
        .unwrap_or(0)
        .max(model.config.block_steps);
    let generator = Generator::with_steps(&model.config, longest);
    let engine = model.engine();
    let tau = model.config.tau();
    let v_max = explorer_game::Table1::default().v_max;
    let centre = MapPoint::new(0.0, 0.0, 0.5 * (H_MIN + H_MAX));
    let mut per_step: Vec<[Vec<f64>; 4]> = vec![Default::default(); report_steps.len()];
    let mut targets = vec![0.0; model.place.len()];
    let mut block_sum = 0.0;
    let mut block_n = 0usize;
    for i in 0..trajectories {
        let block = generator.block(derive_seed(seed ^ EVAL_SALT, i as u64));
        let decoded = decode_block(model, &engine, &block);
        let reckoned = dead_reckoning(&block, tau, v_max);
        let last = model.config.block_steps.min(block.len() - 1);
        for (d, truth) in decoded[1..=last].iter().zip(&block.map[1..=last]) {
            block_sum += distance_km(*d, *truth);
            block_n += 1;
        }
        for (k, &s) in report_steps.iter().enumerate() {
            let truth = block.map[s];
            per_step[k][0].push(distance_km(decoded[s], truth));
            per_step[k][1].push(distance_km(centre, truth));
            per_step[k][2].push(distance_km(reckoned[s], truth));
            model.place.activations(block.pos(s), &mut targets);
            let floor = denormalise(model.place.decode(&targets));
            per_step[k][3].push(distance_km(floor, truth));
        }
    }
    let steps = report_steps
        .iter()
        .zip(&mut per_step)
        .map(|(&step, [m, c, d, f])| StepErrors {
            step,
            model: ErrorStat::of(m),
            box_centre: ErrorStat::of(c),
            dead_reckoning: ErrorStat::of(d),
            target_decoding: ErrorStat::of(f),
        })
        .collect();
    EvalReport {
        trajectories,
        inputs: model.config.inputs,
        level: model.config.level.index(),
        trained_steps: model.training.steps,
        steps,
        mean_km_over_block: block_sum / block_n.max(1) as f64,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::GridConfig;

    #[test]
    fn dead_reckoning_is_near_exact_and_percentiles_are_ranks() {
        let config = GridConfig::default();
        let block = Generator::new(&config).block(3);
        let r = dead_reckoning(&block, 1.0, 0.3);
        // Exact up to the walls and the local-vertical approximation (< 0.1°).
        let err = distance_km(r[200], block.map[200]);
        assert!(err < 0.5, "{err}");
        let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = ErrorStat::of(&mut v);
        assert_eq!(s.p95_km, 95.0);
        assert!((s.mean_km - 50.5).abs() < 1e-12);
    }
}
