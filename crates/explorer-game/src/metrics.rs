//! Episode metrics (SPEC §12, the paper's §5.3): outcome, return, the mean accumulated
//! reward MAR of Eq. 23, the episode's mean behaviour angle (BHA) and facing angle, and
//! the rates WR / TR over many episodes.

use serde::{Deserialize, Serialize};
use std::fmt;

/// How an episode ended (§11).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The UCAV rammed the station.
    Win,
    /// No collision, but the station was in radar range at the final step.
    Track,
    /// Neither.
    Miss,
}

impl Outcome {
    /// The outcome's name (`win`, `track`, `miss`).
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Win => "win",
            Outcome::Track => "track",
            Outcome::Miss => "miss",
        }
    }

    /// The outcome named `name` (the inverse of [`Outcome::name`]).
    pub fn from_name(name: &str) -> Option<Outcome> {
        [Outcome::Win, Outcome::Track, Outcome::Miss]
            .into_iter()
            .find(|o| o.name() == name)
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The summary of a finished episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// How it ended.
    pub outcome: Outcome,
    /// Number of steps played.
    pub steps: u32,
    /// Sum of rewards (undiscounted).
    pub episode_return: f64,
    /// Mean accumulated reward, Eq. 23: the mean reward over the last `ζ = T/40` steps
    /// (all steps if fewer).
    pub mean_accumulated_reward: f64,
    /// Mean behaviour angle `ϑ/π` over the episode's steps (§3.3).
    pub bha: f64,
    /// Mean facing angle `angle(v, n_t)/π` over the episode's steps.
    pub facing_angle: f64,
    /// Steps with the station in radar range.
    #[serde(default)]
    pub steps_in_range: u32,
    /// Smallest distance to the station after a step, km.
    #[serde(default)]
    pub min_distance: f64,
}

/// Accumulates one episode's metrics step by step; allocation happens only at
/// construction (the MAR window is a ring buffer of `ζ` rewards).
#[derive(Clone, Debug)]
pub struct EpisodeTracker {
    window: Vec<f64>,
    filled: usize,
    next: usize,
    steps: u32,
    episode_return: f64,
    bha_sum: f64,
    facing_sum: f64,
    steps_in_range: u32,
    min_distance: f64,
}

impl EpisodeTracker {
    /// A tracker with MAR window `zeta` (≥ 1).
    pub fn new(zeta: usize) -> Self {
        Self {
            window: vec![0.0; zeta.max(1)],
            filled: 0,
            next: 0,
            steps: 0,
            episode_return: 0.0,
            bha_sum: 0.0,
            facing_sum: 0.0,
            steps_in_range: 0,
            min_distance: f64::INFINITY,
        }
    }

    /// Forget the current episode.
    pub fn clear(&mut self) {
        self.filled = 0;
        self.next = 0;
        self.steps = 0;
        self.episode_return = 0.0;
        self.bha_sum = 0.0;
        self.facing_sum = 0.0;
        self.steps_in_range = 0;
        self.min_distance = f64::INFINITY;
    }

    /// Record one step.
    #[inline]
    pub fn record(&mut self, reward: f64, bha: f64, facing: f64, in_range: bool, distance: f64) {
        self.window[self.next] = reward;
        self.next = (self.next + 1) % self.window.len();
        self.filled = (self.filled + 1).min(self.window.len());
        self.steps += 1;
        self.episode_return += reward;
        self.bha_sum += bha;
        self.facing_sum += facing;
        self.steps_in_range += u32::from(in_range);
        self.min_distance = self.min_distance.min(distance);
    }

    /// The mean accumulated reward so far (Eq. 23); 0 before the first step.
    pub fn mean_accumulated_reward(&self) -> f64 {
        if self.filled == 0 {
            return 0.0;
        }
        // Sum in chronological order so the value does not depend on the ring position.
        let len = self.window.len();
        let start = (self.next + len - self.filled) % len;
        let sum: f64 = (0..self.filled)
            .map(|i| self.window[(start + i) % len])
            .sum();
        sum / self.filled as f64
    }

    /// The summary of the episode, ended with `outcome`.
    pub fn summary(&self, outcome: Outcome) -> EpisodeSummary {
        let n = f64::from(self.steps.max(1));
        EpisodeSummary {
            outcome,
            steps: self.steps,
            episode_return: self.episode_return,
            mean_accumulated_reward: self.mean_accumulated_reward(),
            bha: self.bha_sum / n,
            facing_angle: self.facing_sum / n,
            steps_in_range: self.steps_in_range,
            min_distance: self.min_distance,
        }
    }
}

/// Aggregate statistics over many episodes: WR, TR, miss rate and means.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    /// Number of episodes.
    pub episodes: u64,
    /// Win rate WR, a fraction.
    pub wr: f64,
    /// Track rate TR, a fraction.
    pub tr: f64,
    /// Miss rate, a fraction.
    pub miss: f64,
    /// Mean episode length in steps.
    pub mean_steps: f64,
    /// Mean of the episodes' mean BHA.
    pub bha: f64,
    /// Mean of the episodes' MAR (Eq. 23).
    pub mar: f64,
    /// Mean of the episodes' mean facing angle.
    pub facing: f64,
    /// Mean episode return.
    pub mean_return: f64,
}

impl Rates {
    /// The statistics of these episodes (all zero for none).
    pub fn of<'a>(episodes: impl IntoIterator<Item = &'a EpisodeSummary>) -> Rates {
        let mut r = Rates::default();
        let (mut wins, mut tracks, mut misses) = (0u64, 0u64, 0u64);
        for e in episodes {
            r.episodes += 1;
            match e.outcome {
                Outcome::Win => wins += 1,
                Outcome::Track => tracks += 1,
                Outcome::Miss => misses += 1,
            }
            r.mean_steps += f64::from(e.steps);
            r.bha += e.bha;
            r.mar += e.mean_accumulated_reward;
            r.facing += e.facing_angle;
            r.mean_return += e.episode_return;
        }
        if r.episodes > 0 {
            let n = r.episodes as f64;
            r.wr = wins as f64 / n;
            r.tr = tracks as f64 / n;
            r.miss = misses as f64 / n;
            r.mean_steps /= n;
            r.bha /= n;
            r.mar /= n;
            r.facing /= n;
            r.mean_return /= n;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mar_is_the_mean_of_the_last_zeta_rewards() {
        let mut t = EpisodeTracker::new(3);
        assert_eq!(t.mean_accumulated_reward(), 0.0);
        t.record(1.0, 0.5, 0.5, false, 5.0);
        t.record(2.0, 0.5, 0.5, false, 4.0);
        // Fewer than ζ steps: all of them.
        assert_eq!(t.mean_accumulated_reward(), 1.5);
        t.record(3.0, 0.5, 0.5, true, 3.0);
        t.record(10.0, 0.1, 0.1, true, 2.0);
        assert_eq!(t.mean_accumulated_reward(), 5.0);
        let s = t.summary(Outcome::Track);
        assert_eq!(s.steps, 4);
        assert_eq!(s.episode_return, 16.0);
        assert!((s.bha - 0.4).abs() < 1e-15);
        assert_eq!(s.steps_in_range, 2);
        assert_eq!(s.min_distance, 2.0);
        t.clear();
        assert_eq!(t.summary(Outcome::Miss).steps, 0);
    }

    #[test]
    fn rates_count_outcomes() {
        let mk = |outcome| EpisodeSummary {
            outcome,
            steps: 10,
            episode_return: 1.0,
            mean_accumulated_reward: 2.0,
            bha: 0.5,
            facing_angle: 0.25,
            steps_in_range: 0,
            min_distance: 1.0,
        };
        let eps = [
            mk(Outcome::Win),
            mk(Outcome::Track),
            mk(Outcome::Miss),
            mk(Outcome::Miss),
        ];
        let r = Rates::of(&eps);
        assert_eq!((r.wr, r.tr, r.miss), (0.25, 0.25, 0.5));
        assert_eq!(r.mean_steps, 10.0);
        assert_eq!(Rates::of(&[]).episodes, 0);
    }
}
