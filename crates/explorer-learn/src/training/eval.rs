//! The evaluation of a frozen policy (§5.3): test episodes seeded apart from the training
//! ones, and their aggregate metrics (WR, TR, MAR, BHA).

use crate::LearnError;
use crate::adapters::env::{Environment, EpisodeSummary, Outcome};
use crate::common::{Agent, derive_seed, stream_rng, streams};
use crate::training::trainer::episode_report;
use rand::Rng;

/// Salt of the evaluation episode seeds (so evaluation never replays training episodes).
const EVAL_SALT: u64 = 0x5EED_E7A1_0000_0001;

/// Aggregate test metrics (§5.3). Keys match the game's `Rates` / `explorer baseline --json`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalSummary {
    /// Episodes evaluated.
    pub episodes: u64,
    /// Win rate WR (share of wins).
    pub wr: f64,
    /// Tracking rate TR.
    pub tr: f64,
    /// Share of misses.
    pub miss: f64,
    /// Mean episode length.
    pub mean_steps: f64,
    /// Mean behaviour angle.
    pub bha: f64,
    /// Mean MAR (Eq. 23).
    pub mar: f64,
    /// Mean facing angle.
    pub facing: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
}

impl EvalSummary {
    /// Aggregates episode reports.
    pub fn of(reports: &[EpisodeSummary]) -> Self {
        let n = reports.len().max(1) as f64;
        let share = |o: Outcome| reports.iter().filter(|r| r.outcome == o).count() as f64 / n;
        let mean = |f: fn(&EpisodeSummary) -> f64| reports.iter().map(f).sum::<f64>() / n;
        Self {
            episodes: reports.len() as u64,
            wr: share(Outcome::Win),
            tr: share(Outcome::Track),
            miss: share(Outcome::Miss),
            mean_steps: mean(|r| r.steps as f64),
            bha: mean(|r| r.bha),
            mar: mean(|r| r.mean_accumulated_reward),
            facing: mean(|r| r.facing_angle),
            mean_return: mean(|r| r.episode_return),
        }
    }
}

/// The game seed of test episode `j` of an evaluation seeded `seed` (`explorer render --seed`
/// replays it).
pub fn eval_game_seed(seed: u64, j: u64) -> u64 {
    derive_seed(seed ^ EVAL_SALT, j)
}

/// Runs `episodes` test episodes with `policy` (observation → action). Episode `j` resets with
/// a seed derived from `(seed, j)` only, so two policies evaluated with one seed meet the
/// same episodes.
pub fn evaluate<E: Environment>(
    env: &mut E,
    mut policy: impl FnMut(&[f32]) -> Vec<f32>,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_episodes(env, |_, o| policy(o), episodes, seed)
}

/// [`evaluate`] with a policy that is told when an episode starts (`first`).
fn evaluate_episodes<E: Environment>(
    env: &mut E,
    mut policy: impl FnMut(bool, &[f32]) -> Vec<f32>,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    let mut out = Vec::with_capacity(episodes as usize);
    for j in 0..episodes {
        env.reset(eval_game_seed(seed, j))?;
        let mut first = true;
        loop {
            let a = policy(first, env.observation());
            first = false;
            let s = env.step(&a)?;
            if s.done() {
                out.push(episode_report(&s)?);
                break;
            }
        }
    }
    Ok(out)
}

/// Evaluates the trained agent's deterministic action ([`Agent::start_episode`] at every
/// episode start, so a recurrent policy starts each episode afresh).
pub fn evaluate_agent<E: Environment>(
    env: &mut E,
    agent: &mut dyn Agent,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_agent_with(env, agent, false, episodes, seed)
}

/// [`evaluate_agent`], sampling the agent's actions as in training when `explore`.
pub fn evaluate_agent_with<E: Environment>(
    env: &mut E,
    agent: &mut dyn Agent,
    explore: bool,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_episodes(
        env,
        |first, o| {
            if first {
                agent.start_episode();
            }
            agent.act(o, explore)
        },
        episodes,
        seed,
    )
}

/// Evaluates the Random agent (uniform actions in `[−1, 1]^act`, seeded by `seed`).
pub fn evaluate_random<E: Environment>(
    env: &mut E,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    let act = env.action_dim();
    let mut rng = stream_rng(seed, streams::RANDOM_AGENT);
    evaluate(
        env,
        |_| (0..act).map(|_| rng.random_range(-1.0..1.0)).collect(),
        episodes,
        seed,
    )
}
