//! Replay memory (§4.2 "Memory replay"): a ring buffer of transitions with uniform sampling,
//! and optionally proportional prioritized replay (Schaul et al. 2016, the paper's ref. \[20\]).
//!
//! A transition stores `terminated` but not `truncated`: a transition cut by the time limit
//! keeps its true final observation as `next_obs` and bootstraps from it, a terminated one does
//! not bootstrap (see [`td_target`]).

use crate::LearnError;
use explorer_nn::tensors::TensorMap;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One sampled minibatch, row-major, ready to become tensors.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    /// Rows in the batch.
    pub size: usize,
    /// `S_t`, `[size, obs_dim]`.
    pub obs: Vec<f32>,
    /// `A_t`, `[size, act_dim]`.
    pub actions: Vec<f32>,
    /// `R_t`, `[size]`.
    pub rewards: Vec<f32>,
    /// `S_{t+1}` (the final observation for the last step of an episode), `[size, obs_dim]`.
    pub next_obs: Vec<f32>,
    /// 1 where the episode terminated at this step (no bootstrap), else 0, `[size]`.
    pub terminated: Vec<f32>,
    /// Buffer slots of the rows (for priority updates).
    pub indices: Vec<usize>,
    /// Importance-sampling weights (1 under uniform replay), `[size]`.
    pub weights: Vec<f32>,
}

/// The one-step TD target `y = r + γ (1 − terminated) · next_value`, row by row.
/// `next_value` is the target networks' value of `next_obs`; a truncated transition therefore
/// bootstraps from its final observation and a terminated one does not.
pub fn td_target(rewards: &[f32], terminated: &[f32], next_value: &[f32], gamma: f64) -> Vec<f32> {
    rewards
        .iter()
        .zip(terminated)
        .zip(next_value)
        .map(|((&r, &d), &v)| (r as f64 + gamma * (1.0 - d as f64) * v as f64) as f32)
        .collect()
}

/// Prioritized-replay settings.
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
pub struct PriorityConfig {
    /// Priority exponent α (Schaul et al.: 0.6).
    pub alpha: f64,
    /// Importance-sampling exponent β (Schaul et al.: 0.4, annealed; fixed here).
    pub beta: f64,
    /// Added to |δ| so no transition gets priority 0.
    pub eps: f64,
}

impl Default for PriorityConfig {
    fn default() -> Self {
        Self {
            alpha: 0.6,
            beta: 0.4,
            eps: 1e-6,
        }
    }
}

/// A sum tree over the slots' priorities `p_i^α`.
#[derive(Clone, Debug)]
struct SumTree {
    leaves: usize,
    nodes: Vec<f64>,
    max_priority: f64,
}

impl SumTree {
    fn new(capacity: usize) -> Self {
        let leaves = capacity.next_power_of_two();
        Self {
            leaves,
            nodes: vec![0.0; 2 * leaves],
            max_priority: 1.0,
        }
    }

    fn set(&mut self, slot: usize, value: f64) {
        let mut i = slot + self.leaves;
        self.nodes[i] = value;
        while i > 1 {
            i /= 2;
            self.nodes[i] = self.nodes[2 * i] + self.nodes[2 * i + 1];
        }
    }

    fn total(&self) -> f64 {
        self.nodes[1]
    }

    fn get(&self, slot: usize) -> f64 {
        self.nodes[slot + self.leaves]
    }

    /// The slot whose cumulative-priority interval holds `mass ∈ [0, total)`.
    fn find(&self, mut mass: f64) -> usize {
        let mut i = 1;
        while i < self.leaves {
            if mass < self.nodes[2 * i] || self.nodes[2 * i + 1] <= 0.0 {
                i *= 2;
            } else {
                mass -= self.nodes[2 * i];
                i = 2 * i + 1;
            }
        }
        i - self.leaves
    }
}

/// Ring buffer of transitions.
#[derive(Clone, Debug)]
pub struct ReplayMemory {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    len: usize,
    pos: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    terminated: Vec<f32>,
    priority: Option<(PriorityConfig, SumTree)>,
}

impl ReplayMemory {
    /// An empty memory of `capacity` transitions; prioritized when `priority` is given.
    /// Storage grows as transitions arrive, so a large capacity costs nothing up front.
    pub fn new(
        capacity: usize,
        obs_dim: usize,
        act_dim: usize,
        priority: Option<PriorityConfig>,
    ) -> Self {
        assert!(capacity > 0);
        Self {
            capacity,
            obs_dim,
            act_dim,
            len: 0,
            pos: 0,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            next_obs: Vec::new(),
            terminated: Vec::new(),
            priority: priority.map(|c| (c, SumTree::new(capacity))),
        }
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether nothing is stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    /// Stores one transition, overwriting the oldest when full.
    pub fn push(
        &mut self,
        obs: &[f32],
        action: &[f32],
        reward: f32,
        next_obs: &[f32],
        terminated: bool,
    ) {
        assert_eq!(obs.len(), self.obs_dim);
        assert_eq!(next_obs.len(), self.obs_dim);
        assert_eq!(action.len(), self.act_dim);
        let t = if terminated { 1.0 } else { 0.0 };
        let (o, a) = (self.obs_dim, self.act_dim);
        if self.len < self.capacity {
            self.obs.extend_from_slice(obs);
            self.actions.extend_from_slice(action);
            self.rewards.push(reward);
            self.next_obs.extend_from_slice(next_obs);
            self.terminated.push(t);
            self.len += 1;
        } else {
            let i = self.pos;
            self.obs[i * o..(i + 1) * o].copy_from_slice(obs);
            self.actions[i * a..(i + 1) * a].copy_from_slice(action);
            self.rewards[i] = reward;
            self.next_obs[i * o..(i + 1) * o].copy_from_slice(next_obs);
            self.terminated[i] = t;
        }
        if let Some((c, tree)) = &mut self.priority {
            let p = tree.max_priority.powf(c.alpha);
            tree.set(self.pos, p);
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// Samples `size` transitions (with replacement): uniformly, or in proportion to their
    /// priorities with importance weights `(N·P(i))^−β / max`.
    pub fn sample(&self, size: usize, rng: &mut ChaCha8Rng) -> Batch {
        assert!(!self.is_empty(), "cannot sample an empty replay memory");
        let indices: Vec<usize> = match &self.priority {
            None => (0..size).map(|_| rng.random_range(0..self.len)).collect(),
            Some((_, tree)) => {
                let total = tree.total();
                let seg = total / size as f64;
                (0..size)
                    .map(|k| {
                        let mass = seg * (k as f64 + rng.random::<f64>());
                        tree.find(mass.min(total * (1.0 - 1e-12))).min(self.len - 1)
                    })
                    .collect()
            }
        };
        self.gather(indices)
    }

    /// The batch made of the given slots.
    pub fn gather(&self, indices: Vec<usize>) -> Batch {
        let (o, a) = (self.obs_dim, self.act_dim);
        let n = indices.len();
        let mut b = Batch {
            size: n,
            obs: Vec::with_capacity(n * o),
            actions: Vec::with_capacity(n * a),
            rewards: Vec::with_capacity(n),
            next_obs: Vec::with_capacity(n * o),
            terminated: Vec::with_capacity(n),
            indices: Vec::new(),
            weights: vec![1.0; n],
        };
        for &i in &indices {
            b.obs.extend_from_slice(&self.obs[i * o..(i + 1) * o]);
            b.actions
                .extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            b.rewards.push(self.rewards[i]);
            b.next_obs
                .extend_from_slice(&self.next_obs[i * o..(i + 1) * o]);
            b.terminated.push(self.terminated[i]);
        }
        if let Some((c, tree)) = &self.priority {
            let total = tree.total();
            let probs: Vec<f64> = indices.iter().map(|&i| tree.get(i) / total).collect();
            let w: Vec<f64> = probs
                .iter()
                .map(|p| (self.len as f64 * p).powf(-c.beta))
                .collect();
            let max = w.iter().cloned().fold(f64::MIN, f64::max);
            b.weights = w.iter().map(|x| (x / max) as f32).collect();
        }
        b.indices = indices;
        b
    }

    /// Sets the priorities of sampled slots from their TD errors (prioritized replay only).
    pub fn update_priorities(&mut self, indices: &[usize], td_errors: &[f32]) {
        if let Some((c, tree)) = &mut self.priority {
            for (&i, &d) in indices.iter().zip(td_errors) {
                let p = d.abs() as f64 + c.eps;
                tree.max_priority = tree.max_priority.max(p);
                tree.set(i, p.powf(c.alpha));
            }
        }
    }

    /// Whether sampling is prioritized.
    pub fn is_prioritized(&self) -> bool {
        self.priority.is_some()
    }

    /// Stores the memory in a checkpoint: its columns as the tensors `replay.obs`
    /// `[n, obs]`, `replay.actions` `[n, act]`, `replay.rewards` `[n]`, `replay.next_obs`
    /// `[n, obs]`, `replay.terminated` `[n]` and `replay.priorities` (`p_i^α`, `[n]`, or `[0]`
    /// without prioritized replay); the ring position and the largest priority are returned
    /// for `state.json`.
    pub fn save(&self, t: &mut TensorMap) -> MemoryState {
        let (n, o, a) = (self.len, self.obs_dim, self.act_dim);
        t.insert("replay.obs", vec![n, o], self.obs.clone());
        t.insert("replay.actions", vec![n, a], self.actions.clone());
        t.insert("replay.rewards", vec![n], self.rewards.clone());
        t.insert("replay.next_obs", vec![n, o], self.next_obs.clone());
        t.insert("replay.terminated", vec![n], self.terminated.clone());
        let priorities: Vec<f32> = self
            .priority
            .as_ref()
            .map(|(_, tree)| (0..n).map(|i| tree.get(i) as f32).collect())
            .unwrap_or_default();
        t.insert("replay.priorities", vec![priorities.len()], priorities);
        MemoryState {
            pos: self.pos,
            max_priority: self
                .priority
                .as_ref()
                .map_or(1.0, |(_, tree)| tree.max_priority),
        }
    }

    /// Inverse of [`ReplayMemory::save`], checking every shape against this memory's
    /// settings (a checkpoint of another observation, action width, capacity or priority
    /// setting is refused by name).
    pub fn load(&mut self, t: &mut TensorMap, state: &MemoryState) -> Result<(), LearnError> {
        let n = t
            .tensors
            .get("replay.rewards")
            .map(|(shape, _)| shape.first().copied().unwrap_or(0))
            .ok_or_else(|| LearnError::Checkpoint("tensor `replay.rewards` missing".into()))?;
        if n > self.capacity
            || state.pos >= self.capacity.max(1)
            || (n < self.capacity && state.pos != n)
        {
            return Err(LearnError::Checkpoint(format!(
                "the replay memory holds {n} transitions at position {}, which a memory of \
                 capacity {} cannot (check `buffer_size` in config.json)",
                state.pos, self.capacity
            )));
        }
        let (o, a) = (self.obs_dim, self.act_dim);
        let rows = if self.priority.is_some() { n } else { 0 };
        self.obs = t.take_shaped("replay.obs", &[n, o])?;
        self.actions = t.take_shaped("replay.actions", &[n, a])?;
        self.rewards = t.take_shaped("replay.rewards", &[n])?;
        self.next_obs = t.take_shaped("replay.next_obs", &[n, o])?;
        self.terminated = t.take_shaped("replay.terminated", &[n])?;
        let priorities = t.take_shaped("replay.priorities", &[rows])?;
        self.len = n;
        self.pos = state.pos;
        if let Some((_, tree)) = &mut self.priority {
            *tree = SumTree::new(self.capacity);
            tree.max_priority = state.max_priority;
            for (i, &p) in priorities.iter().enumerate() {
                tree.set(i, p as f64);
            }
        }
        Ok(())
    }
}

/// What a checkpoint's `state.json` holds for the replay memory (`memory`), beside its
/// tensors.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MemoryState {
    /// The next slot to write.
    pub pos: usize,
    /// The largest priority seen (1 without prioritized replay).
    #[serde(default = "one")]
    pub max_priority: f64,
}

fn one() -> f64 {
    1.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn filled(n: usize, cap: usize, prio: Option<PriorityConfig>) -> ReplayMemory {
        let mut m = ReplayMemory::new(cap, 2, 1, prio);
        for i in 0..n {
            let x = i as f32;
            m.push(&[x, -x], &[x / 10.0], x, &[x + 1.0, -x - 1.0], i % 3 == 0);
        }
        m
    }

    #[test]
    fn ring_buffer_overwrites_the_oldest() {
        let m = filled(7, 5, None);
        assert_eq!(m.len(), 5);
        // Slots 0 and 1 now hold transitions 5 and 6.
        let b = m.gather(vec![0, 1, 2]);
        assert_eq!(b.rewards, vec![5.0, 6.0, 2.0]);
        assert_eq!(b.obs, vec![5.0, -5.0, 6.0, -6.0, 2.0, -2.0]);
        assert_eq!(b.next_obs[0..2], [6.0, -6.0]);
        assert_eq!(b.terminated, vec![0.0, 1.0, 0.0]);
    }

    #[test]
    fn uniform_sampling_covers_the_memory_and_is_seeded() {
        let m = filled(10, 10, None);
        let b1 = m.sample(2000, &mut ChaCha8Rng::seed_from_u64(3));
        let b2 = m.sample(2000, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(b1, b2);
        let mut counts = [0usize; 10];
        for &i in &b1.indices {
            counts[i] += 1;
        }
        // Each slot expected 200 times; all well inside ±40 %.
        assert!(
            counts.iter().all(|&c| (120..280).contains(&c)),
            "{counts:?}"
        );
        // Rows are consistent with their slot.
        for (k, &i) in b1.indices.iter().enumerate() {
            assert_eq!(b1.rewards[k], i as f32);
        }
    }

    #[test]
    fn prioritized_sampling_follows_priorities() {
        let cfg = PriorityConfig {
            alpha: 1.0,
            beta: 1.0,
            eps: 0.0,
        };
        let mut m = filled(4, 4, Some(cfg));
        m.update_priorities(&[0, 1, 2, 3], &[1.0, 1.0, 1.0, 5.0]);
        let b = m.sample(8000, &mut ChaCha8Rng::seed_from_u64(1));
        let share = b.indices.iter().filter(|&&i| i == 3).count() as f64 / 8000.0;
        assert!((share - 5.0 / 8.0).abs() < 0.03, "{share}");
        // Weights (N P)^−β normalised by the max: slot 3 is the most likely, so the lightest.
        let k = b.indices.iter().position(|&i| i == 3).unwrap();
        let j = b.indices.iter().position(|&i| i == 0).unwrap();
        assert!((b.weights[j] - 1.0).abs() < 1e-6);
        assert!((b.weights[k] - 0.2).abs() < 1e-6, "{}", b.weights[k]);
    }

    #[test]
    fn bootstrapping_rule_on_a_hand_made_buffer() {
        // Three transitions: an ordinary step, a truncated last step (time limit) and a
        // terminated last step (a win). Truncation is not stored, so the truncated step keeps
        // its final observation as next_obs and bootstraps from it; termination does not.
        let mut m = ReplayMemory::new(8, 1, 1, None);
        m.push(&[0.0], &[0.0], 1.0, &[1.0], false); // ordinary
        m.push(&[1.0], &[0.0], 2.0, &[9.0], false); // truncated: final observation 9
        m.push(&[2.0], &[0.0], 100.0, &[5.0], true); // terminated
        let b = m.gather(vec![0, 1, 2]);
        assert_eq!(b.next_obs, vec![1.0, 9.0, 5.0]);
        // A made-up target value V'(s') = 10·s'.
        let v: Vec<f32> = b.next_obs.iter().map(|s| 10.0 * s).collect();
        let y = td_target(&b.rewards, &b.terminated, &v, 0.5);
        assert_eq!(y, vec![1.0 + 0.5 * 10.0, 2.0 + 0.5 * 90.0, 100.0]);
    }
}
