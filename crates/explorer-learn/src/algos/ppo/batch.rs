//! How a PPO batch of whole episodes is laid out for its minibatches: the training
//! sequences (one step each for a feed-forward learner, runs of `sequence_length` steps for a
//! recurrent one), minibatches of them laid out time-major, and the networks' pass over whole
//! episodes that gives `V_old`, `π_old` and the recurrent states the minibatches start from.

use super::PpoConfig;
use crate::common::onpolicy::Trajectory;
use explorer_nn::gru::{RecurrentMlp, RecurrentTape};
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

/// A training sequence: `len` consecutive steps of one episode from flat row `start`.
/// Feed-forward learners train on sequences of one step.
#[derive(Clone, Copy, Debug)]
pub(super) struct Chunk {
    pub(super) start: usize,
    pub(super) len: usize,
}

/// A minibatch of chunks laid out time-major (step `t` of chunk `c` at position
/// `t · chunks + c`), padded to the longest chunk.
pub(super) struct ChunkBatch {
    pub(super) steps: usize,
    pub(super) chunks: usize,
    /// `(position, flat row)` of every real step, in position order.
    pub(super) rows: Vec<(usize, usize)>,
}

impl ChunkBatch {
    pub(super) fn of(chunks: &[Chunk]) -> Self {
        let steps = chunks.iter().map(|c| c.len).max().unwrap_or(0);
        let mut rows = Vec::new();
        for t in 0..steps {
            for (c, ch) in chunks.iter().enumerate() {
                if t < ch.len {
                    rows.push((t * chunks.len() + c, ch.start + t));
                }
            }
        }
        Self {
            steps,
            chunks: chunks.len(),
            rows,
        }
    }

    /// The rows of `src` (width `w`) at the batch's positions, zeros for padding.
    pub(super) fn gather(&self, src: &[f32], w: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; self.steps * self.chunks * w];
        for &(p, r) in &self.rows {
            out[p * w..(p + 1) * w].copy_from_slice(&src[r * w..(r + 1) * w]);
        }
        out
    }

    /// The outputs at the real steps, in `rows` order.
    pub(super) fn compact(&self, out: &[f32], w: usize) -> Vec<f32> {
        let mut v = Vec::with_capacity(self.rows.len() * w);
        for &(p, _) in &self.rows {
            v.extend_from_slice(&out[p * w..(p + 1) * w]);
        }
        v
    }

    /// `rows`-ordered values placed at their positions, zeros for padding.
    pub(super) fn scatter(&self, compact: &[f32], w: usize) -> Vec<f32> {
        let mut out = vec![0.0f32; self.steps * self.chunks * w];
        for (i, &(p, _)) in self.rows.iter().enumerate() {
            out[p * w..(p + 1) * w].copy_from_slice(&compact[i * w..(i + 1) * w]);
        }
        out
    }
}

/// What a network computes over whole episodes: the output at every flat row, the recurrent
/// state before every row (`[rows, H]`, empty when feed-forward) and, where asked, the output
/// one step past an episode's end (the value of a truncated episode's final observation).
pub(super) struct EpisodePass {
    pub(super) outputs: Vec<f32>,
    pub(super) states: Vec<f32>,
    pub(super) after_end: Vec<Vec<f32>>,
}

/// Steps per training sequence: `sequence_length` for a recurrent learner, else 1.
fn sequence_length(cfg: &PpoConfig) -> usize {
    if cfg.recurrent.is_some() {
        cfg.sequence_length
    } else {
        1
    }
}

/// The training sequences of a batch: every step alone for a feed-forward learner;
/// consecutive runs of `sequence_length` steps of each episode for a recurrent one
/// (truncated backpropagation through time from the stored states).
pub(super) fn chunks(cfg: &PpoConfig, episodes: &[(usize, usize)]) -> Vec<Chunk> {
    let len = sequence_length(cfg);
    let mut out = Vec::new();
    for &(start, steps) in episodes {
        let mut offset = 0;
        while offset < steps {
            let l = len.min(steps - offset);
            out.push(Chunk {
                start: start + offset,
                len: l,
            });
            offset += l;
        }
    }
    out
}

/// The chunks of one pass: shuffled minibatches of about `minibatch_size` steps (drawn from
/// `rng`), or the whole batch in order.
pub(super) fn minibatches(
    cfg: &PpoConfig,
    chunks: &[Chunk],
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<Chunk>> {
    let n = chunks.len();
    let len = sequence_length(cfg);
    let mut order: Vec<usize> = (0..n).collect();
    match cfg.minibatch_size {
        Some(size) if size.div_ceil(len) < n => {
            order.shuffle(rng);
            order
                .chunks(size.div_ceil(len))
                .map(|c| c.iter().map(|&i| chunks[i]).collect())
                .collect()
        }
        _ => vec![chunks.to_vec()],
    }
}

/// The recurrent states (`h` wide) that the chunks of a minibatch start from.
pub(super) fn chunk_states(states: &[f32], h: usize, mb: &[Chunk]) -> Vec<f32> {
    mb.iter()
        .flat_map(|c| states[c.start * h..(c.start + 1) * h].iter().copied())
        .collect()
}

/// Each trajectory's first flat row and its length.
pub(super) fn episode_rows(batch: &[Trajectory]) -> Vec<(usize, usize)> {
    let mut at = 0;
    batch
        .iter()
        .map(|t| {
            let r = (at, t.len());
            at += t.len();
            r
        })
        .collect()
}

/// `net` over whole episodes from zero states: every flat row's output and the state before
/// it, and for every `Some` in `finals` the output one step past the episode's end on that
/// observation (see [`EpisodePass`]). Feed-forward networks take all rows at once.
pub(super) fn episode_pass(
    net: &RecurrentMlp,
    obs: &[f32],
    od: usize,
    episodes: &[(usize, usize)],
    finals: &[Option<Vec<f32>>],
) -> EpisodePass {
    let (hd, w) = (net.state_dim(), net.output_dim());
    let n = obs.len() / od;
    let mut tape = RecurrentTape::default();
    if hd == 0 {
        let outputs = net.forward(obs, &[], n, 1, &mut tape).to_vec();
        let extra: Vec<f32> = finals.iter().flatten().flatten().copied().collect();
        let k = extra.len() / od;
        let mut ends = net
            .forward(&extra, &[], k, 1, &mut tape)
            .chunks(w.max(1))
            .map(<[f32]>::to_vec);
        let after_end = finals
            .iter()
            .map(|f| f.as_ref().and_then(|_| ends.next()).unwrap_or_default())
            .collect();
        return EpisodePass {
            outputs,
            states: Vec::new(),
            after_end,
        };
    }
    // Time-major over the episodes, one step longer where a final observation follows.
    let e_count = episodes.len();
    let len_of = |e: usize| episodes[e].1 + usize::from(finals.get(e).is_some_and(Option::is_some));
    let steps = (0..e_count).map(len_of).max().unwrap_or(0);
    let mut x = vec![0.0f32; steps * e_count * od];
    for (e, &(start, len)) in episodes.iter().enumerate() {
        for t in 0..len {
            let p = t * e_count + e;
            x[p * od..(p + 1) * od].copy_from_slice(&obs[(start + t) * od..(start + t + 1) * od]);
        }
        if let Some(Some(f)) = finals.get(e) {
            let p = len * e_count + e;
            x[p * od..(p + 1) * od].copy_from_slice(f);
        }
    }
    let h0 = vec![0.0f32; e_count * hd];
    let out = net.forward(&x, &h0, steps, e_count, &mut tape).to_vec();
    let all_states = tape.states();
    let mut outputs = vec![0.0f32; n * w];
    let mut states = vec![0.0f32; n * hd];
    let mut after_end = vec![Vec::new(); e_count];
    for (e, &(start, len)) in episodes.iter().enumerate() {
        for t in 0..len {
            let p = t * e_count + e;
            outputs[(start + t) * w..(start + t + 1) * w].copy_from_slice(&out[p * w..(p + 1) * w]);
            states[(start + t) * hd..(start + t + 1) * hd]
                .copy_from_slice(&all_states[p * hd..(p + 1) * hd]);
        }
        if let Some(Some(_)) = finals.get(e) {
            let p = len * e_count + e;
            after_end[e] = out[p * w..(p + 1) * w].to_vec();
        }
    }
    EpisodePass {
        outputs,
        states,
        after_end,
    }
}
