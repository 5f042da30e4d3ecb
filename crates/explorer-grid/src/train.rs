//! Supervised training of the grid-cell network (§3.2.4): minibatches of fresh 200-step
//! trajectories, Eq. 7 averaged over batch and time, backpropagation through the whole
//! block, Adam with global gradient-norm clipping, periodic evaluation on held-out paths,
//! and atomic model files that `--resume` continues exactly.
//!
//! Minibatch `k` of a model with seed `s` uses the trajectories of seeds
//! `derive_seed(s ^ TRAIN_SALT, k·B + b)` and a dropout mask from its own stream, so a
//! resumed run sees the same data as an uninterrupted one.

use burn::tensor::Tensor;
use explorer_learn::common::{derive_seed, stream_rng, streams};
use explorer_learn::nn::{Devices, matrix, to_host};
use explorer_learn::optim::{Adam, AdamConfig, grads_of};
use std::path::PathBuf;
use std::time::Instant;

use crate::GridError;
use crate::config::InputMode;
use crate::eval::{self, EvalReport, denormalise, distance_km, input_of};
use crate::model::GridModel;
use crate::network::{Dims, TrainBatch, dropout_mask, loss};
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
    /// Mean decoding error of this minibatch (dropout on), km.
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

/// The network's parameters as trainable tensors, in [`Dims::layout`] order (what the
/// learners' Adam updates).
struct Trainable {
    tensors: Vec<Tensor<2>>,
    dims: Dims,
}

impl explorer_learn::nn::Params for Trainable {
    fn params(&self) -> &[Tensor<2>] {
        &self.tensors
    }
    fn set_params(&mut self, params: Vec<Tensor<2>>) {
        self.tensors = params;
    }
    fn param_names(&self) -> Vec<String> {
        self.dims
            .layout()
            .iter()
            .map(|(n, _)| n.to_string())
            .collect()
    }
}

/// The minibatch of step `k`.
pub fn batch_of(model: &GridModel, generator: &Generator, k: u64) -> TrainBatch {
    let c = &model.config;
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
    let mut batch = TrainBatch {
        batch: b,
        len,
        inputs: vec![0.0; len * b * dims.input],
        place: vec![0.0; len * b * dims.place],
        hd: vec![0.0; len * b * dims.hd],
        init: Vec::new(),
        positions: Vec::with_capacity(len * b),
    };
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
        batch.init = vec![0.0; b * cells];
        for (i, block) in blocks.iter().enumerate() {
            let row = &mut batch.init[i * cells..(i + 1) * cells];
            let (pc, hc) = row.split_at_mut(dims.place);
            model.place.activations(block.pos(0), pc);
            model.hd.activations(block.heading[0], hc);
        }
    }
    batch
}

/// Trains `model` in place up to `opts.steps` steps, writing `opts.out` periodically.
pub fn train(
    model: &mut GridModel,
    opts: &TrainOptions,
    mut on_progress: impl FnMut(&Progress),
) -> Result<TrainSummary, GridError> {
    let devices = Devices::flex();
    let dims = Dims::of(&model.config);
    let generator = Generator::new(&model.config);
    let adam_config = AdamConfig::with_lr(model.config.lr);
    let mut params = Trainable {
        tensors: model.params.to_tensors(&devices.grad),
        dims,
    };
    let mut adam = match model.adam.take() {
        Some((t, m, v)) => Adam::from_host(adam_config, &params, t, m, v, &devices.plain),
        None => Adam::new(adam_config, &params, &devices.plain),
    };
    let start = Instant::now();
    let wall_offset = model.training.wall_s;
    let first_step = model.training.steps;
    let mut losses = Vec::new();
    let store = |model: &mut GridModel, params: &Trainable, adam: &Adam, wall: f64| {
        model.params = crate::network::Params::from_tensors(dims, &params.tensors);
        let (t, m, v) = adam.to_host();
        model.adam = Some((t, m, v));
        model.training.wall_s = wall;
        let result = model.save(&opts.out);
        model.adam = None;
        result
    };
    while model.training.steps < opts.steps {
        if opts
            .time_limit_s
            .is_some_and(|limit| start.elapsed().as_secs_f64() >= limit)
        {
            break;
        }
        let k = model.training.steps;
        let batch = batch_of(model, &generator, k);
        let rows = batch.batch * batch.len;
        let mask = (model.config.dropout > 0.0).then(|| {
            let mut rng = stream_rng(
                derive_seed(model.seed ^ TRAIN_SALT, k),
                streams::GRID_DROPOUT,
            );
            let m = dropout_mask(rows, dims.bottleneck, model.config.dropout, &mut rng);
            matrix(m, rows, dims.bottleneck, &devices.grad)
        });
        let (l, log_pc) = loss(dims, &params.tensors, &batch, mask, &devices.grad);
        let loss_value = l.clone().into_scalar::<f32>() as f64;
        let grads = l.backward();
        let g = grads_of(&params, &grads);
        adam.step(
            &mut params,
            g,
            Some(model.config.max_grad_norm),
            &devices.grad,
        );
        model.training.steps += 1;
        model.training.last_loss = Some(loss_value);
        losses.push(loss_value);

        let train_error_km = batch_error_km(model, &batch, to_host(log_pc));
        let step = model.training.steps;
        let eval = (opts.eval_every > 0 && step.is_multiple_of(opts.eval_every)).then(|| {
            model.params = crate::network::Params::from_tensors(dims, &params.tensors);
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
            store(model, &params, &adam, wall_offset + session_s)?;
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
    store(model, &params, &adam, wall_offset + session_s)?;
    let n = losses.len();
    let tenth = (n / 10).max(1).min(n.max(1));
    let mean = |s: &[f64]| {
        if s.is_empty() {
            f64::NAN
        } else {
            s.iter().sum::<f64>() / s.len() as f64
        }
    };
    Ok(TrainSummary {
        steps: model.training.steps,
        session_s,
        steps_per_s: (model.training.steps - first_step) as f64 / session_s.max(1e-9),
        loss_first_last: (
            mean(&losses[..tenth.min(n)]),
            mean(&losses[n - tenth.min(n)..]),
        ),
    })
}

/// Mean decoding error (km) of a minibatch's predicted place cells.
fn batch_error_km(model: &GridModel, batch: &TrainBatch, log_pc: Vec<f32>) -> f64 {
    let n = model.config.place_cells;
    let mut probs = vec![0.0; n];
    let mut sum = 0.0;
    for (r, truth) in batch.positions.iter().enumerate() {
        for (p, l) in probs.iter_mut().zip(&log_pc[r * n..(r + 1) * n]) {
            *p = l.exp();
        }
        let decoded = model.place.decode(&probs);
        sum += distance_km(denormalise(decoded), denormalise(*truth));
    }
    sum / batch.positions.len() as f64
}
