//! The learners of the framework, one row each: what every front end, the protocol and the
//! reports call a learner, where it is defined, which family trains it, its presets, and its
//! line's colour in the figures. `--algo`, `Algo`'s names, the experiment's players, Table 3's
//! row names and the figures' legends are read from here, so a new learner is named once.

use crate::a3c::A3cConfig;
use crate::ddpg::DdpgConfig;
use crate::ppo::{PpoClipConfig, PpoKlConfig};
use crate::preset::{Algo, AlgoConfig, Preset};
use crate::sac::SacConfig;
use crate::td3::Td3Config;

/// How a learner trains (the family of [`crate::session::train`] that drives it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// From a replay memory, updating as it acts (DDPG, SAC, TD3).
    OffPolicy,
    /// From batches of its own recent episodes or rollouts (PPO).
    OnPolicy,
    /// Asynchronous workers on shared networks (A3C).
    Asynchronous,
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
    /// Its settings for a preset (`paper`: Table 2; `fast`: ours; `standard`: SB3's
    /// structure where built, else `fast`).
    pub preset: fn(Preset) -> AlgoConfig,
    /// Its line's colour in the figures (the Tableau 10 palette), RGB.
    pub colour: [u8; 3],
}

/// Every learner, in the paper's order (TD3, beyond the paper, last).
pub const LEARNERS: [LearnerEntry; 6] = [
    LearnerEntry {
        algo: Algo::Ddpg,
        name: "ddpg",
        title: "DDPG",
        source: "§4.2.1, Eqs. 16-17 (Lillicrap et al. 2016)",
        family: Family::OffPolicy,
        preset: |p| {
            AlgoConfig::Ddpg(match p {
                Preset::Paper => DdpgConfig::paper(),
                Preset::Fast | Preset::Standard => DdpgConfig::fast(),
            })
        },
        colour: [31, 119, 180],
    },
    LearnerEntry {
        algo: Algo::PpoKl,
        name: "ppo-kl",
        title: "PPO(KL)",
        source: "§4.2.2, Eq. 18 (Schulman et al. 2017)",
        family: Family::OnPolicy,
        preset: |p| {
            AlgoConfig::PpoKl(match p {
                Preset::Paper => PpoKlConfig::paper(),
                Preset::Fast => PpoKlConfig::fast(),
                Preset::Standard => PpoKlConfig::standard(),
            })
        },
        colour: [214, 39, 40],
    },
    LearnerEntry {
        algo: Algo::PpoClip,
        name: "ppo-clip",
        title: "PPO(CLIP)",
        source: "§4.2.2, Eq. 19 (Schulman et al. 2017)",
        family: Family::OnPolicy,
        preset: |p| {
            AlgoConfig::PpoClip(match p {
                Preset::Paper => PpoClipConfig::paper(),
                Preset::Fast => PpoClipConfig::fast(),
                Preset::Standard => PpoClipConfig::standard(),
            })
        },
        colour: [148, 103, 189],
    },
    LearnerEntry {
        algo: Algo::A3c,
        name: "a3c",
        title: "A3C",
        source: "§4.2.3, Eqs. 20-21 (Mnih et al. 2016)",
        family: Family::Asynchronous,
        preset: |p| {
            AlgoConfig::A3c(match p {
                Preset::Paper => A3cConfig::paper(),
                Preset::Fast => A3cConfig::fast(),
                Preset::Standard => A3cConfig::standard(),
            })
        },
        colour: [44, 160, 44],
    },
    LearnerEntry {
        algo: Algo::Sac,
        name: "sac",
        title: "SAC",
        source: "§4.2.4, Eq. 22 (Haarnoja et al. 2018)",
        family: Family::OffPolicy,
        preset: |p| {
            AlgoConfig::Sac(match p {
                Preset::Paper => SacConfig::paper(),
                Preset::Fast | Preset::Standard => SacConfig::fast(),
            })
        },
        colour: [255, 127, 14],
    },
    LearnerEntry {
        algo: Algo::Td3,
        name: "td3",
        title: "TD3",
        source: "beyond the paper: Fujimoto et al. 2018, Algorithm 1",
        family: Family::OffPolicy,
        preset: |p| {
            AlgoConfig::Td3(match p {
                Preset::Paper => Td3Config::paper(),
                Preset::Fast | Preset::Standard => Td3Config::fast(),
            })
        },
        colour: [140, 86, 75],
    },
];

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
