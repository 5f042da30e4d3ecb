//! Named settings: which algorithm, and the `paper` (Table 2) or `fast` preset of it.

use crate::LearnError;
use crate::common::OffPolicyAgent;
use crate::ddpg::{Ddpg, DdpgConfig};
use crate::nn::Devices;
use crate::sac::{Sac, SacConfig};
use rand_chacha::ChaCha8Rng;

/// The learning algorithms of this crate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Algo {
    /// DDPG, §4.2.1.
    Ddpg,
    /// SAC, §4.2.4.
    Sac,
}

impl std::str::FromStr for Algo {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        match s {
            "ddpg" => Ok(Algo::Ddpg),
            "sac" => Ok(Algo::Sac),
            _ => Err(LearnError::config(
                "algo",
                format!("unknown algorithm `{s}` (ddpg, sac)"),
            )),
        }
    }
}

/// A preset name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Table 2 exactly.
    Paper,
    /// Our settings for learning quickly on 2 cores.
    Fast,
}

impl std::str::FromStr for Preset {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        match s {
            "paper" => Ok(Preset::Paper),
            "fast" => Ok(Preset::Fast),
            _ => Err(LearnError::config(
                "preset",
                format!("unknown preset `{s}` (paper, fast)"),
            )),
        }
    }
}

/// The settings of one algorithm.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "algo", rename_all = "snake_case")]
pub enum AlgoConfig {
    /// DDPG settings.
    Ddpg(DdpgConfig),
    /// SAC settings.
    Sac(SacConfig),
}

impl AlgoConfig {
    /// The preset `preset` of `algo`.
    pub fn preset(algo: Algo, preset: Preset) -> Self {
        match (algo, preset) {
            (Algo::Ddpg, Preset::Paper) => AlgoConfig::Ddpg(DdpgConfig::paper()),
            (Algo::Ddpg, Preset::Fast) => AlgoConfig::Ddpg(DdpgConfig::fast()),
            (Algo::Sac, Preset::Paper) => AlgoConfig::Sac(SacConfig::paper()),
            (Algo::Sac, Preset::Fast) => AlgoConfig::Sac(SacConfig::fast()),
        }
    }

    /// Which algorithm.
    pub fn algo(&self) -> Algo {
        match self {
            AlgoConfig::Ddpg(_) => Algo::Ddpg,
            AlgoConfig::Sac(_) => Algo::Sac,
        }
    }

    /// The shared replay settings of an off-policy algorithm (`None` for the on-policy ones).
    pub fn off_policy(&self) -> Option<&crate::common::OffPolicyConfig> {
        match self {
            AlgoConfig::Ddpg(c) => Some(&c.common),
            AlgoConfig::Sac(c) => Some(&c.common),
        }
    }

    /// Mutable access to the shared replay settings (`None` for the on-policy algorithms).
    pub fn off_policy_mut(&mut self) -> Option<&mut crate::common::OffPolicyConfig> {
        match self {
            AlgoConfig::Ddpg(c) => Some(&mut c.common),
            AlgoConfig::Sac(c) => Some(&mut c.common),
        }
    }

    /// The hidden layer widths of the actor and critic networks.
    pub fn hidden_mut(&mut self) -> &mut Vec<usize> {
        match self {
            AlgoConfig::Ddpg(c) => &mut c.common.hidden,
            AlgoConfig::Sac(c) => &mut c.common.hidden,
        }
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), LearnError> {
        match self {
            AlgoConfig::Ddpg(c) => c.validate(),
            AlgoConfig::Sac(c) => c.validate(),
        }
    }

    /// A fresh replay-based learner for these settings (DDPG, SAC); the on-policy
    /// algorithms are built by their own training loops ([`crate::session::train`]).
    pub fn build(
        &self,
        obs_dim: usize,
        act_dim: usize,
        rng: ChaCha8Rng,
        dev: Devices,
    ) -> Result<Box<dyn OffPolicyAgent>, LearnError> {
        Ok(match self {
            AlgoConfig::Ddpg(c) => Box::new(Ddpg::new(c.clone(), obs_dim, act_dim, rng, dev)?),
            AlgoConfig::Sac(c) => Box::new(Sac::new(c.clone(), obs_dim, act_dim, rng, dev)?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_presets_are_table_2() {
        let AlgoConfig::Sac(s) = AlgoConfig::preset(Algo::Sac, Preset::Paper) else {
            unreachable!()
        };
        let c = &s.common;
        assert_eq!(
            (c.hidden.as_slice(), c.actor_lr, c.critic_lr),
            (&[1024][..], 5e-3, 1e-3)
        );
        assert_eq!(
            (c.gamma, c.sigma, c.memory_capacity, c.batch_size),
            (0.99, 5e-3, 3_000_000, 128)
        );
        let AlgoConfig::Ddpg(d) = AlgoConfig::preset(Algo::Ddpg, Preset::Paper) else {
            unreachable!()
        };
        let c = &d.common;
        assert_eq!(
            (c.hidden.as_slice(), c.actor_lr, c.critic_lr),
            (&[1024][..], 2e-5, 1e-4)
        );
        assert_eq!(
            (c.gamma, c.sigma, c.memory_capacity, c.batch_size),
            (0.9, 5e-3, 300_000, 128)
        );
    }

    #[test]
    fn config_errors_name_the_field() {
        let check = |f: fn(&mut AlgoConfig), algo: Algo, field: &str| {
            let mut c = AlgoConfig::preset(algo, Preset::Fast);
            f(&mut c);
            match c.validate() {
                Err(LearnError::Config { field: got, .. }) => assert_eq!(got, field),
                other => panic!("expected an error on {field}, got {other:?}"),
            }
        };
        check(
            |c| c.off_policy_mut().unwrap().actor_lr = -1.0,
            Algo::Sac,
            "sac.actor_lr",
        );
        check(
            |c| c.off_policy_mut().unwrap().gamma = 1.5,
            Algo::Ddpg,
            "ddpg.gamma",
        );
        check(
            |c| c.off_policy_mut().unwrap().batch_size = 0,
            Algo::Sac,
            "sac.batch_size",
        );
        check(
            |c| c.off_policy_mut().unwrap().memory_capacity = 3,
            Algo::Sac,
            "sac.memory_capacity",
        );
        check(
            |c| c.off_policy_mut().unwrap().hidden.clear(),
            Algo::Ddpg,
            "ddpg.hidden",
        );
        check(
            |c| {
                if let AlgoConfig::Ddpg(d) = c {
                    d.policy_delay = 0
                }
            },
            Algo::Ddpg,
            "ddpg.policy_delay",
        );
        check(
            |c| {
                if let AlgoConfig::Sac(s) = c {
                    s.temperature = crate::sac::Temperature::Fixed { alpha: -1.0 }
                }
            },
            Algo::Sac,
            "sac.temperature.alpha",
        );
        assert!("td3".parse::<Algo>().is_err());
    }

    #[test]
    fn configs_round_trip_through_json() {
        for algo in [Algo::Ddpg, Algo::Sac] {
            let c = AlgoConfig::preset(algo, Preset::Fast);
            let back: AlgoConfig =
                serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
            assert_eq!(back, c);
        }
    }
}
