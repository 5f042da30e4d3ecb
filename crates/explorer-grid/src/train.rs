//! Supervised training of the grid-cell network (§3.2.4): minibatches of fresh 200-step
//! trajectories, Eq. 7 averaged over batch and time, backpropagation through the whole
//! block on the host ([`crate::backprop`]), Adam with global gradient-norm clipping, periodic evaluation on held-out paths,
//! and atomic model files that `--resume` continues exactly.
//!
//! Minibatch `k` of a model with seed `s` uses the trajectories of seeds
//! `derive_seed(s ^ TRAIN_SALT, k·B + b)` and a dropout mask from its own stream, so a
//! resumed run sees the same data as an uninterrupted one.

use explorer_learn::common::{derive_seed, stream_rng, streams};
use explorer_nn::host::HostAdam;
use explorer_nn::optim::{
    AdamConfig, RmsProp, RmsPropConfig, clip_elementwise, clip_host_grad_norm,
};
use std::path::PathBuf;
use std::time::Instant;

use crate::GridError;
use crate::backprop::Workspace;
use crate::config::{GridOptimizer, InputMode};
use crate::eval::{self, EvalReport, denormalise, distance_km, input_of};
use crate::model::GridModel;
use crate::network::{Dims, TrainBatch, dropout_mask_into, idx};
use crate::trajectory::Generator;

/// Salt of the training trajectory seeds.
pub const TRAIN_SALT: u64 = 0x7EA1_6121_D000_0002;
/// Held-out trajectories of the periodic evaluation.
pub const PERIODIC_EVAL_TRAJECTORIES: usize = 100;

/// How a training session proceeds.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Optimiser steps in total (a resumed model continues up to this count).
    pub steps: u64,
    /// Evaluate on held-out paths every this many steps (0: only at the end).
    pub eval_every: u64,
    /// Write the model file every this many steps (and at the end); 0: only at the end.
    pub checkpoint_every: u64,
    /// The model file.
    pub out: PathBuf,
    /// Stop (with a checkpoint) after this many seconds of this session.
    pub time_limit_s: Option<f64>,
}

/// What the progress callback sees after each step.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Steps done.
    pub step: u64,
    /// Loss (Eq. 7) of this step's minibatch.
    pub loss: f64,
    /// Mean decoding error of this minibatch (dropout on), km (`NaN` for a 2-D arena model).
    pub train_error_km: f64,
    /// The evaluation made at this step, if any.
    pub eval: Option<EvalReport>,
    /// Seconds of this session.
    pub session_s: f64,
}

/// The summary of a session.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// Steps done in total.
    pub steps: u64,
    /// Seconds of this session.
    pub session_s: f64,
    /// Optimiser steps per second in this session.
    pub steps_per_s: f64,
    /// Mean loss over the first and the last 10 % of this session's steps.
    pub loss_first_last: (f64, f64),
}

/// The minibatch of step `k`, into `batch`, whose buffers are reused from step to step (2 MB
/// of place-cell targets at the network's size, which a fresh allocation would page in every
/// step).
pub fn fill_batch(model: &GridModel, generator: &Generator, k: u64, batch: &mut TrainBatch) {
    let c = &model.config;
    if c.arena.is_some() {
        return crate::arena_lstm::training_batch(model, k, batch);
    }
    let (b, len) = (c.batch, c.block_steps + 1);
    let dims = Dims::of(c);
    let blocks: Vec<_> = (0..b)
        .map(|i| {
            generator.block(derive_seed(
                model.seed ^ TRAIN_SALT,
                k * b as u64 + i as u64,
            ))
        })
        .collect();
    // Every element is written below: the buffers are only sized, not cleared.
    let reset = |v: &mut Vec<f32>, n: usize| v.resize(n, 0.0);
    (batch.batch, batch.len) = (b, len);
    reset(&mut batch.inputs, len * b * dims.input);
    reset(&mut batch.place, len * b * dims.place);
    reset(&mut batch.hd, len * b * dims.hd);
    batch.init.clear();
    batch.positions.clear();
    for t in 0..len {
        for (i, block) in blocks.iter().enumerate() {
            let row = t * b + i;
            batch.positions.push(block.pos(t));
            input_of(
                block,
                t,
                c.inputs,
                &mut batch.inputs[row * dims.input..(row + 1) * dims.input],
            );
            model.place.activations(
                block.pos(t),
                &mut batch.place[row * dims.place..(row + 1) * dims.place],
            );
            model.hd.activations(
                block.heading[t],
                &mut batch.hd[row * dims.hd..(row + 1) * dims.hd],
            );
        }
    }
    if c.inputs == InputMode::Velocity {
        let cells = dims.place + dims.hd;
        reset(&mut batch.init, b * cells);
        for (i, block) in blocks.iter().enumerate() {
            let row = &mut batch.init[i * cells..(i + 1) * cells];
            let (pc, hc) = row.split_at_mut(dims.place);
            model.place.activations(block.pos(0), pc);
            model.hd.activations(block.heading[0], hc);
        }
    }
}

/// The optimiser of a training session, restored from the model's state when it has one.
enum Optimizer {
    Adam(HostAdam),
    RmsProp(RmsProp),
}

impl Optimizer {
    fn of(model: &mut GridModel) -> Result<Self, explorer_nn::NnError> {
        let c = &model.config;
        let params = &model.params.values;
        Ok(match c.optimizer {
            GridOptimizer::Adam => {
                let config = AdamConfig::with_lr(c.lr);
                Optimizer::Adam(match model.adam.take() {
                    Some((t, m, v)) => HostAdam::from_moments(config, params, t, m, v)?,
                    None => HostAdam::new(config, params),
                })
            }
            GridOptimizer::Rmsprop {
                alpha,
                momentum,
                eps,
            } => {
                let config = RmsPropConfig {
                    lr: c.lr,
                    alpha,
                    eps,
                    momentum,
                };
                let mut opt = RmsProp::new(config, params.iter().map(Vec::len));
                if let Some((t, v, b)) = model.rmsprop.take() {
                    let fits = |s: &[Vec<f32>]| {
                        s.len() == params.len()
                            && s.iter().zip(params).all(|(a, p)| a.len() == p.len())
                    };
                    if !fits(&v) || (momentum != 0.0 && !fits(&b)) {
                        return Err(explorer_nn::NnError::Tensors(
                            "the RMSProp state does not fit the network".into(),
                        ));
                    }
                    (opt.steps, opt.square_avg) = (t, v);
                    if momentum != 0.0 {
                        opt.momentum = b;
                    }
                }
                Optimizer::RmsProp(opt)
            }
        })
    }

    fn step(&mut self, params: &mut [Vec<f32>], grads: &[Vec<f32>]) {
        match self {
            Optimizer::Adam(adam) => {
                let mut views: Vec<&mut [f32]> = params.iter_mut().map(Vec::as_mut_slice).collect();
                adam.step(&mut views, grads);
            }
            Optimizer::RmsProp(rms) => rms.step(params, grads),
        }
    }

    /// Puts the optimiser's state into `model` for its file.
    fn store(&self, model: &mut GridModel) {
        match self {
            Optimizer::Adam(adam) => {
                let (t, m, v) = adam.moments();
                model.adam = Some((t, m.to_vec(), v.to_vec()));
            }
            Optimizer::RmsProp(rms) => {
                model.rmsprop = Some((rms.steps, rms.square_avg.clone(), rms.momentum.clone()));
            }
        }
    }
}

/// Trains `model` in place up to `opts.steps` steps, writing `opts.out` periodically.
pub fn train(
    model: &mut GridModel,
    opts: &TrainOptions,
    mut on_progress: impl FnMut(&Progress),
) -> Result<TrainSummary, GridError> {
    let dims = Dims::of(&model.config);
    let generator = Generator::new(&model.config);
    let mut optimizer = Optimizer::of(model)
        .map_err(|e| GridError::Model(format!("{}: {e}", opts.out.display())))?;
    let start = Instant::now();
    let wall_offset = model.training.wall_s;
    let first_step = model.training.steps;
    let mut losses = Vec::new();
    let mut workspace = Workspace::default();
    let (mut bits, mut mask) = (Vec::new(), Vec::new());
    let mut batch = TrainBatch::default();
    while model.training.steps < opts.steps {
        if opts
            .time_limit_s
            .is_some_and(|limit| start.elapsed().as_secs_f64() >= limit)
        {
            break;
        }
        let k = model.training.steps;
        fill_batch(model, &generator, k, &mut batch);
        let dropout = model.config.dropout > 0.0;
        if dropout {
            dropout_mask_of_step(
                model,
                dims,
                k,
                batch.batch * batch.len,
                &mut bits,
                &mut mask,
            );
        }
        let mask = dropout.then_some(&mask[..]);
        let loss_value = workspace.run(dims, &model.params.values, &batch, mask);
        optimiser_step(model, &mut optimizer, workspace.grads_mut(), k, loss_value)?;
        losses.push(loss_value);

        let train_error_km = batch_error_km(model, &batch, workspace.place_log_probs());
        let step = model.training.steps;
        let in_box = model.config.arena.is_none();
        let periodic = opts.eval_every > 0 && step.is_multiple_of(opts.eval_every);
        let eval = (in_box && periodic).then(|| {
            eval::evaluate(
                model,
                PERIODIC_EVAL_TRAJECTORIES,
                &[1, 50, 100, 200],
                model.seed,
            )
        });
        let session_s = start.elapsed().as_secs_f64();
        if opts.checkpoint_every > 0
            && step.is_multiple_of(opts.checkpoint_every)
            && step < opts.steps
        {
            store(model, &optimizer, opts, wall_offset + session_s)?;
        }
        on_progress(&Progress {
            step,
            loss: loss_value,
            train_error_km,
            eval,
            session_s,
        });
    }
    let session_s = start.elapsed().as_secs_f64();
    store(model, &optimizer, opts, wall_offset + session_s)?;
    Ok(TrainSummary {
        steps: model.training.steps,
        session_s,
        steps_per_s: (model.training.steps - first_step) as f64 / session_s.max(1e-9),
        loss_first_last: first_and_last_tenth(&losses),
    })
}

/// Writes `model` with the optimiser's state and `wall` seconds of training into
/// `opts.out`; the optimiser's state is not kept in the model afterwards (the optimiser
/// holds it).
fn store(
    model: &mut GridModel,
    optimizer: &Optimizer,
    opts: &TrainOptions,
    wall: f64,
) -> Result<(), GridError> {
    optimizer.store(model);
    model.training.wall_s = wall;
    let result = model.save(&opts.out);
    (model.adam, model.rmsprop) = (None, None);
    result
}

/// The bottleneck's dropout mask of step `k` (`rows × G`, into `mask`), drawn from the
/// step's own stream so that a resumed run draws the same masks.
fn dropout_mask_of_step(
    model: &GridModel,
    dims: Dims,
    k: u64,
    rows: usize,
    bits: &mut Vec<u32>,
    mask: &mut Vec<f32>,
) {
    let mut rng = stream_rng(
        derive_seed(model.seed ^ TRAIN_SALT, k),
        streams::GRID_DROPOUT,
    );
    let p = model.config.dropout;
    dropout_mask_into(rows, dims.bottleneck, p, &mut rng, bits, mask);
}

/// One optimiser step on the gradient `grads` of step `k`'s loss `loss_value`: refuses a
/// non-finite loss or gradient (the model is left at the last good step), clips the
/// gradient elementwise if configured and by its global norm, updates the weights and
/// counts the step.
fn optimiser_step(
    model: &mut GridModel,
    optimizer: &mut Optimizer,
    grads: &mut [Vec<f32>],
    k: u64,
    loss_value: f64,
) -> Result<(), GridError> {
    if !loss_value.is_finite() || grads.iter().flatten().any(|g| !g.is_finite()) {
        return Err(GridError::Model(format!(
            "step {k}: the loss or its gradient is not finite (loss {loss_value}); the \
             model file holds the last good step; try a smaller --lr"
        )));
    }
    add_weight_decay(model, grads);
    if let Some(limit) = model.config.clip_element {
        clip_elementwise(grads, limit as f32);
    }
    clip_host_grad_norm(grads, model.config.max_grad_norm);
    optimizer.step(&mut model.params.values, grads);
    model.training.steps += 1;
    model.training.last_loss = Some(loss_value);
    if model.config.arena.is_some() {
        model.training.loss_window.0 += loss_value;
        model.training.loss_window.1 += 1;
    }
    Ok(())
}

/// Adds `λ w` (the gradient of TensorFlow's `λ ‖w‖² / 2`, Banino et al.'s regulariser) to
/// the gradient of the bottleneck's and both heads' weights, when `weight_decay` is set.
fn add_weight_decay(model: &GridModel, grads: &mut [Vec<f32>]) {
    let lambda = model.config.weight_decay as f32;
    if lambda == 0.0 {
        return;
    }
    for i in [idx::W_G, idx::W_PC, idx::W_HD] {
        let w = &model.params.values[i];
        grads[i]
            .iter_mut()
            .zip(w)
            .for_each(|(g, w)| *g += lambda * w);
    }
}

/// The mean loss over the first and over the last tenth (at least one step) of `losses`;
/// NaN for none.
fn first_and_last_tenth(losses: &[f64]) -> (f64, f64) {
    let n = losses.len();
    let tenth = (n / 10).max(1).min(n.max(1));
    let mean = |s: &[f64]| {
        if s.is_empty() {
            f64::NAN
        } else {
            s.iter().sum::<f64>() / s.len() as f64
        }
    };
    (
        mean(&losses[..tenth.min(n)]),
        mean(&losses[n - tenth.min(n)..]),
    )
}

/// Mean decoding error (km) of a minibatch's predicted place cells; `NaN` for a 2-D arena model.
fn batch_error_km(model: &GridModel, batch: &TrainBatch, log_pc: &[f32]) -> f64 {
    if model.config.arena.is_some() {
        return f64::NAN; // a 2-D arena model has no km: its own scoring decodes
    }
    let n = model.config.place_cells;
    let mut probs = vec![0.0; n];
    let mut sum = 0.0;
    for (r, truth) in batch.positions.iter().enumerate() {
        probs.copy_from_slice(&log_pc[r * n..(r + 1) * n]);
        explorer_nn::host::exp_in_place(&mut probs);
        let decoded = model.place.decode(&probs);
        sum += distance_km(denormalise(decoded), denormalise(*truth));
    }
    sum / batch.positions.len() as f64
}
