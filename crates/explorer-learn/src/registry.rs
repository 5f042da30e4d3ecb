//! The learners of the framework, one row each: what every front end, the protocol and the
//! reports call a learner, where it is defined, which family trains it, its presets, and its
//! line's colour in the figures. The table below (`learners!`) makes [`Algo`], the settings
//! enum [`AlgoConfig`] (with its serialised `algo` tag) and [`LEARNERS`]; `--algo`, the
//! experiment's players, Table 3's row names and the figures' legends are read from them.
//!
//! A new learner is one file and one row: the file defines its settings and implements
//! [`LearnerConfig`] for them (its presets, its checks, how to build and train it); the row
//! names it. Nothing else in the workspace names the learner.

use crate::LearnError;
use crate::adapters::env::Environment;
use crate::algos::ppo::{Objective, PpoConfig};
use crate::common::onpolicy::OnPolicyConfig;
use crate::common::{Agent, OffPolicyAgent, OffPolicyConfig};
use crate::preset::Preset;
use crate::training::run_folder::EpisodeRow;
use crate::training::trainer::{TrainOptions, TrainSummary};
use rand_chacha::ChaCha8Rng;

/// How a learner trains (the family of [`crate::training::session::train`] that drives it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// From a replay memory, updating as it acts (DDPG, SAC, TD3).
    OffPolicy,
    /// From batches of its own recent episodes or rollouts (PPO).
    OnPolicy,
    /// Asynchronous workers on shared networks (A3C).
    Asynchronous,
}

/// The environments a learner trains on: `make_env(slot)` builds the environment of a slot
/// (an environment of a batch, or an A3C worker).
pub type MakeEnv<'a, E> = &'a (dyn Fn(usize) -> Result<E, LearnError> + Sync);

/// What a learner's settings give the framework; each learner's file implements it for its
/// settings. The off-policy learners implement [`LearnerConfig::off_policy`] and
/// [`LearnerConfig::off_policy_agent`] and take the rest as given: the replay loop of
/// [`crate::training::offpolicy`] trains them. The others build their own agents and training loops.
pub trait LearnerConfig: Sized + schemars::JsonSchema {
    /// The settings of `preset` (`paper`: Table 2; `fast`: ours; `standard`: SB3's
    /// structure where built, else `fast`).
    fn preset(preset: Preset) -> Self;
    /// Checks every field; the error names the field (`sac.actor_lr`).
    fn check(&self) -> Result<(), LearnError>;
    /// The hidden layer widths of the actor and critic networks.
    fn hidden_mut(&mut self) -> &mut Vec<usize>;
    /// The shared replay settings of an off-policy learner.
    fn off_policy(&self) -> Option<&OffPolicyConfig> {
        None
    }
    /// Mutable access to [`LearnerConfig::off_policy`].
    fn off_policy_mut(&mut self) -> Option<&mut OffPolicyConfig> {
        None
    }
    /// The shared on-policy settings of an on-policy learner.
    fn on_policy_mut(&mut self) -> Option<&mut OnPolicyConfig> {
        None
    }
    /// The PPO settings and objective of a PPO variant.
    fn ppo(&self) -> Option<(&PpoConfig, Objective)> {
        None
    }
    /// Mutable access to the PPO settings of a PPO variant.
    fn ppo_mut(&mut self) -> Option<&mut PpoConfig> {
        None
    }
    /// A fresh off-policy agent for observations of `obs_dim` and actions of `act_dim`.
    fn off_policy_agent(
        &self,
        obs_dim: usize,
        act_dim: usize,
        rng: ChaCha8Rng,
    ) -> Result<Box<dyn OffPolicyAgent>, LearnError> {
        let _ = (obs_dim, act_dim, rng);
        Err(LearnError::config(
            "algo",
            "an on-policy learner: it trains through session::train",
        ))
    }
    /// A fresh, untrained agent (to load a checkpoint into); an off-policy learner's
    /// [`LearnerConfig::off_policy_agent`] by default.
    fn agent(
        &self,
        obs_dim: usize,
        act_dim: usize,
        rng: ChaCha8Rng,
    ) -> Result<Box<dyn Agent>, LearnError> {
        Ok(self.off_policy_agent(obs_dim, act_dim, rng)?)
    }
    /// Trains on the environments of `make_env` ([`crate::training::session::train`]'s contract); an
    /// off-policy learner through the replay loop by default.
    fn train<E: Environment + Send>(
        &self,
        make_env: MakeEnv<'_, E>,
        opts: &TrainOptions,
        on_episode: &mut dyn FnMut(&EpisodeRow),
    ) -> Result<TrainSummary, LearnError> {
        crate::training::offpolicy::train(self, make_env, opts, on_episode)
    }
    /// Matrix-multiply FLOPs of one gradient update of an off-policy learner (the bench's
    /// rate; 0 for the others).
    fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
        let _ = (obs_dim, act_dim);
        0.0
    }
}

/// One learner (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct LearnerEntry {
    /// Which learner.
    pub algo: Algo,
    /// The name in options, folders and `config.json` (`ppo-clip`).
    pub name: &'static str,
    /// The name in tables and legends, as the paper writes it (`PPO(CLIP)`).
    pub title: &'static str,
    /// Where its algorithm is defined.
    pub source: &'static str,
    /// How it trains.
    pub family: Family,
    /// Its settings for a preset ([`LearnerConfig::preset`]).
    pub preset: fn(Preset) -> AlgoConfig,
    /// Its settings' JSON Schema: names, types, declared ranges and the doc comments of
    /// its settings struct ([`crate::settings`]).
    pub schema: fn() -> schemars::Schema,
    /// Its line's colour in the figures (the Tableau 10 palette), RGB.
    pub colour: [u8; 3],
}

/// Makes [`Algo`], [`AlgoConfig`] (each variant holding its learner's settings, which
/// implement [`LearnerConfig`]), [`AlgoConfig`]'s methods that ask the settings, and
/// [`LEARNERS`] from one row per learner:
/// `Variant(Settings) "name" "title" "source" Family [r, g, b]`, with the variant's docs.
macro_rules! learners {
    ($($(#[$doc:meta])* $variant:ident($config:ty) $name:literal $title:literal $source:literal
        $family:ident $colour:expr;)*) => {
        /// The learning algorithms of this crate (the five of the paper's framework, and
        /// TD3), one per row of [`LEARNERS`].
        #[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
        pub enum Algo {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)*
        }

        impl Algo {
            /// Every algorithm, in the paper's order (TD3, beyond the paper, last).
            pub const ALL: [Algo; LEARNER_COUNT] = [$(Algo::$variant),*];
        }

        /// The settings of one algorithm (`config.json`'s `learn` object, tagged by `algo`).
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(tag = "algo")]
        pub enum AlgoConfig {
            $($(#[$doc])* #[serde(rename = $name)] $variant($config),)*
        }

        impl AlgoConfig {
            /// Which algorithm.
            pub fn algo(&self) -> Algo {
                match self { $(AlgoConfig::$variant(_) => Algo::$variant,)* }
            }

            /// Checks every field.
            pub fn validate(&self) -> Result<(), LearnError> {
                match self { $(AlgoConfig::$variant(c) => c.check(),)* }
            }

            /// The hidden layer widths of the actor and critic networks.
            pub fn hidden_mut(&mut self) -> &mut Vec<usize> {
                match self { $(AlgoConfig::$variant(c) => c.hidden_mut(),)* }
            }

            /// The shared replay settings of an off-policy algorithm (`None` for the
            /// on-policy ones).
            pub fn off_policy(&self) -> Option<&OffPolicyConfig> {
                match self { $(AlgoConfig::$variant(c) => c.off_policy(),)* }
            }

            /// Mutable access to the shared replay settings (`None` for the on-policy ones).
            pub fn off_policy_mut(&mut self) -> Option<&mut OffPolicyConfig> {
                match self { $(AlgoConfig::$variant(c) => c.off_policy_mut(),)* }
            }

            /// The shared on-policy settings (`None` for the off-policy ones).
            pub fn on_policy_mut(&mut self) -> Option<&mut OnPolicyConfig> {
                match self { $(AlgoConfig::$variant(c) => c.on_policy_mut(),)* }
            }

            /// The PPO settings of either variant and its objective (`None` for the others).
            pub fn ppo(&self) -> Option<(&PpoConfig, Objective)> {
                match self { $(AlgoConfig::$variant(c) => c.ppo(),)* }
            }

            /// The PPO settings of either variant (`None` for the others).
            pub fn ppo_mut(&mut self) -> Option<&mut PpoConfig> {
                match self { $(AlgoConfig::$variant(c) => c.ppo_mut(),)* }
            }

            /// A fresh replay-based learner for these settings (DDPG, SAC, TD3); the
            /// on-policy algorithms are built by their own training loops.
            pub fn build(
                &self,
                obs_dim: usize,
                act_dim: usize,
                rng: ChaCha8Rng,
            ) -> Result<Box<dyn OffPolicyAgent>, LearnError> {
                match self {
                    $(AlgoConfig::$variant(c) => c.off_policy_agent(obs_dim, act_dim, rng),)*
                }
            }

            /// A fresh, untrained agent of these settings (to load a checkpoint into).
            pub fn agent(
                &self,
                obs_dim: usize,
                act_dim: usize,
                rng: ChaCha8Rng,
            ) -> Result<Box<dyn Agent>, LearnError> {
                match self { $(AlgoConfig::$variant(c) => c.agent(obs_dim, act_dim, rng),)* }
            }

            /// Trains these settings' learner ([`crate::training::session::train`]).
            pub fn train<E: Environment + Send>(
                &self,
                make_env: MakeEnv<'_, E>,
                opts: &TrainOptions,
                on_episode: &mut dyn FnMut(&EpisodeRow),
            ) -> Result<TrainSummary, LearnError> {
                match self { $(AlgoConfig::$variant(c) => c.train(make_env, opts, on_episode),)* }
            }

            /// Matrix-multiply FLOPs of one gradient update (0 for the on-policy learners).
            pub fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
                match self { $(AlgoConfig::$variant(c) => c.update_flops(obs_dim, act_dim),)* }
            }
        }

        /// Every learner, in the paper's order (TD3, beyond the paper, last).
        pub const LEARNERS: [LearnerEntry; LEARNER_COUNT] = [$(LearnerEntry {
            algo: Algo::$variant,
            name: $name,
            title: $title,
            source: $source,
            family: Family::$family,
            preset: |p| AlgoConfig::$variant(<$config as LearnerConfig>::preset(p)),
            schema: || schemars::schema_for!($config),
            colour: $colour,
        },)*];

        /// How many learners there are.
        const LEARNER_COUNT: usize = [$($name),*].len();
    };
}

learners! {
    /// DDPG, §4.2.1.
    Ddpg(crate::algos::ddpg::DdpgConfig) "ddpg" "DDPG"
        "§4.2.1, Eqs. 16-17 (Lillicrap et al. 2016)" OffPolicy [31, 119, 180];
    /// PPO with the KL penalty, §4.2.2, Eq. 18.
    PpoKl(crate::algos::ppo::PpoKlConfig) "ppo-kl" "PPO(KL)"
        "§4.2.2, Eq. 18 (Schulman et al. 2017)" OnPolicy [214, 39, 40];
    /// PPO with the clipped objective, §4.2.2, Eq. 19.
    PpoClip(crate::algos::ppo::PpoClipConfig) "ppo-clip" "PPO(CLIP)"
        "§4.2.2, Eq. 19 (Schulman et al. 2017)" OnPolicy [148, 103, 189];
    /// A3C, §4.2.3.
    A3c(crate::algos::a3c::A3cConfig) "a3c" "A3C"
        "§4.2.3, Eqs. 20-21 (Mnih et al. 2016)" Asynchronous [44, 160, 44];
    /// SAC, §4.2.4.
    Sac(crate::algos::sac::SacConfig) "sac" "SAC"
        "§4.2.4, Eq. 22 (Haarnoja et al. 2018)" OffPolicy [255, 127, 14];
    /// TD3 (Fujimoto et al. 2018; not in the paper): DDPG with twin critics, delayed policy
    /// updates and target policy smoothing.
    Td3(crate::algos::td3::Td3Config) "td3" "TD3"
        "beyond the paper: Fujimoto et al. 2018, Algorithm 1" OffPolicy [140, 86, 75];
}

/// The entry of `algo`.
pub fn entry(algo: Algo) -> &'static LearnerEntry {
    LEARNERS
        .iter()
        .find(|e| e.algo == algo)
        .expect("every learner has a registry row")
}

/// The learner called `name`, if any.
pub fn by_name(name: &str) -> Option<&'static LearnerEntry> {
    LEARNERS.iter().find(|e| e.name == name)
}

/// Every learner's name, comma-separated (`ddpg, ppo-kl, …`), for help texts and errors.
pub fn names() -> String {
    LEARNERS.map(|e| e.name).join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One row per learner, in `Algo::ALL`'s order, each name unique and each preset of the
    /// row's own learner.
    #[test]
    fn every_learner_has_one_row_and_its_own_presets() {
        assert_eq!(LEARNERS.len(), Algo::ALL.len());
        for (e, algo) in LEARNERS.iter().zip(Algo::ALL) {
            assert_eq!(e.algo, algo);
            assert_eq!(by_name(e.name).map(|f| f.algo), Some(algo));
            assert_eq!(e.name.parse::<Algo>().unwrap(), algo);
            for p in [Preset::Paper, Preset::Fast, Preset::Standard] {
                let config = (e.preset)(p);
                assert_eq!(config.algo(), algo, "{} {p:?}", e.name);
                config.validate().unwrap();
            }
            assert_eq!(algo.is_off_policy(), e.family == Family::OffPolicy);
        }
        assert_eq!(names(), "ddpg, ppo-kl, ppo-clip, a3c, sac, td3");
    }
}
