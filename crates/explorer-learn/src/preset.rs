//! Named settings: which algorithm (its name, parsed and shown), the presets (`paper`:
//! Table 2, `fast`, `standard`), and settings replaced by name (`--set`). The algorithms and
//! their settings enum are made by [`crate::registry`]'s table.

use crate::LearnError;
pub use crate::registry::{Algo, AlgoConfig};

impl Algo {
    /// The command-line name (`ddpg`, `ppo-kl`, `ppo-clip`, `a3c`, `sac`, `td3`; its
    /// [`crate::registry`] row's).
    pub fn name(self) -> &'static str {
        crate::registry::entry(self).name
    }

    /// Whether the algorithm learns from a replay memory (DDPG, SAC, TD3).
    pub fn is_off_policy(self) -> bool {
        crate::registry::entry(self).family == crate::registry::Family::OffPolicy
    }
}

impl std::fmt::Display for Algo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Algo {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        crate::registry::by_name(s).map(|e| e.algo).ok_or_else(|| {
            LearnError::config(
                "algo",
                format!("unknown algorithm `{s}` ({})", crate::registry::names()),
            )
        })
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
    /// The structure and settings of the implementation RL users know, Stable-Baselines3's
    /// defaults, where we have built it: PPO (CLIP) and PPO (KL) ([`PpoConfig::standard`]:
    /// fixed-length rollouts over 8 environments, one Adam and one gradient clip over both
    /// networks; hidden layers of 128, measured better than SB3's 64) and A3C
    /// ([`A3cConfig::standard`]: 20-step updates, whose frozen policy wins as often as its
    /// training). DDPG and SAC take their `fast` preset.
    ///
    /// [`PpoConfig::standard`]: crate::algos::ppo::PpoConfig::standard
    /// [`A3cConfig::standard`]: crate::algos::a3c::A3cConfig::standard
    Standard,
}

impl Preset {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Fast => "fast",
            Preset::Standard => "standard",
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = LearnError;
    fn from_str(s: &str) -> Result<Self, LearnError> {
        match s {
            "paper" => Ok(Preset::Paper),
            "fast" => Ok(Preset::Fast),
            "standard" => Ok(Preset::Standard),
            _ => Err(LearnError::config(
                "preset",
                format!("unknown preset `{s}` (paper, fast, standard)"),
            )),
        }
    }
}

impl AlgoConfig {
    /// The preset `preset` of `algo`.
    pub fn preset(algo: Algo, preset: Preset) -> Self {
        (crate::registry::entry(algo).preset)(preset)
    }

    /// These settings with some fields replaced, each `name=value` (the field names of
    /// `config.json`'s `learn` object; the value is JSON, e.g. `gamma=0.99`,
    /// `hidden=[128,128]`, or a bare word for a string). The result is validated.
    pub fn with_settings(&self, settings: &[String]) -> Result<Self, LearnError> {
        if settings.is_empty() {
            return Ok(self.clone());
        }
        let mut json =
            serde_json::to_value(self).map_err(|e| LearnError::config("--set", e.to_string()))?;
        let map = json
            .as_object_mut()
            .expect("a config serialises to an object");
        for item in settings {
            let (name, value) = item.split_once('=').ok_or_else(|| {
                LearnError::config(
                    "--set",
                    format!("`{item}` is not NAME=VALUE (e.g. gamma=0.99)"),
                )
            })?;
            let name = name.trim();
            if name == "algo" || !map.contains_key(name) {
                let mut known: Vec<String> = map
                    .iter()
                    .filter(|(k, _)| *k != "algo")
                    .map(|(k, v)| format!("{k} = {v}"))
                    .collect();
                known.sort_unstable();
                return Err(LearnError::config(
                    "set",
                    format!(
                        "{} has no setting `{name}`; its settings are (with their values \
                         here) {} (`explorer settings --algo {}` gives each one's type, range \
                         and what it does)",
                        self.algo().name(),
                        known.join(", "),
                        self.algo().name()
                    ),
                ));
            }
            let value = value.trim();
            let parsed = serde_json::from_str(value)
                .unwrap_or_else(|_| serde_json::Value::String(value.to_string()));
            map.insert(name.to_string(), parsed);
        }
        let out: AlgoConfig = serde_json::from_value(json).map_err(|e| {
            LearnError::config("--set", format!("{} (in --set {})", e, settings.join(" ")))
        })?;
        out.validate()?;
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_replace_fields_and_name_the_known_ones_on_a_typo() {
        let base = AlgoConfig::preset(Algo::PpoClip, Preset::Fast);
        let set = |items: &[&str]| {
            base.with_settings(&items.iter().map(|s| s.to_string()).collect::<Vec<_>>())
        };
        let c = set(&["gamma=0.99", "hidden=[32, 16]", " clip_epsilon = 0.1"]).unwrap();
        let AlgoConfig::PpoClip(p) = &c else {
            unreachable!()
        };
        assert_eq!(p.ppo.common.gamma, 0.99);
        assert_eq!(p.ppo.common.hidden, vec![32, 16]);
        assert_eq!(p.clip_epsilon, 0.1);
        assert_eq!(set(&[]).unwrap(), base);
        let e = set(&["gama=0.99"]).unwrap_err().to_string();
        assert!(
            e.contains("no setting `gama`") && e.contains("gamma"),
            "{e}"
        );
        assert!(set(&["algo=sac"]).is_err());
        assert!(
            set(&["gamma"])
                .unwrap_err()
                .to_string()
                .contains("NAME=VALUE")
        );
        assert!(set(&["gamma=high"]).is_err());
        // Validation still applies: a discount above 1 is refused.
        assert!(set(&["gamma=1.5"]).is_err());
    }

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
    fn on_policy_paper_presets_are_table_2() {
        let AlgoConfig::PpoKl(k) = AlgoConfig::preset(Algo::PpoKl, Preset::Paper) else {
            unreachable!()
        };
        let AlgoConfig::PpoClip(c) = AlgoConfig::preset(Algo::PpoClip, Preset::Paper) else {
            unreachable!()
        };
        let AlgoConfig::A3c(a) = AlgoConfig::preset(Algo::A3c, Preset::Paper) else {
            unreachable!()
        };
        for p in [&k.ppo, &c.ppo] {
            let o = &p.common;
            assert_eq!(
                (o.hidden.as_slice(), o.actor_lr, o.critic_lr, o.gamma),
                (&[1024][..], 2e-5, 1e-4, 0.9)
            );
            assert_eq!((p.actor_epochs, p.critic_epochs), (10, 10));
        }
        assert_eq!(k.penalty.initial_beta(), 0.5);
        assert_eq!(c.clip_epsilon, 0.2);
        let o = &a.common;
        assert_eq!(
            (
                o.hidden.as_slice(),
                o.actor_lr,
                o.critic_lr,
                o.gamma,
                a.n_steps
            ),
            (&[1024][..], 2e-5, 1e-4, 0.9, 10)
        );
    }

    /// One case per line: a table of bad settings and the field each error must name.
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
                    s.temperature = crate::algos::sac::Temperature::Fixed { alpha: -1.0 }
                }
            },
            Algo::Sac,
            "sac.temperature.alpha",
        );
        let err = "dqn".parse::<Algo>().unwrap_err().to_string();
        assert!(
            err.contains("ddpg, ppo-kl, ppo-clip, a3c, sac, td3"),
            "the message lists all six: {err}"
        );
        check(
            |c| {
                if let AlgoConfig::Td3(t) = c {
                    t.target_noise = -0.1
                }
            },
            Algo::Td3,
            "td3.target_noise",
        );
        check(
            |c| c.ppo_mut().unwrap().actor_epochs = 0,
            Algo::PpoClip,
            "ppo-clip.actor_epochs",
        );
        check(
            |c| c.on_policy_mut().unwrap().gae_lambda = 1.5,
            Algo::PpoKl,
            "ppo-kl.gae_lambda",
        );
        check(
            |c| {
                if let AlgoConfig::PpoClip(p) = c {
                    p.clip_epsilon = 0.0
                }
            },
            Algo::PpoClip,
            "ppo-clip.clip_epsilon",
        );
        check(
            |c| {
                if let AlgoConfig::A3c(a) = c {
                    a.n_steps = 0
                }
            },
            Algo::A3c,
            "a3c.n_steps",
        );
    }

    #[test]
    fn configs_round_trip_through_json() {
        for (algo, preset) in Algo::ALL
            .into_iter()
            .flat_map(|a| [(a, Preset::Paper), (a, Preset::Fast)])
        {
            let c = AlgoConfig::preset(algo, preset);
            c.validate().unwrap();
            assert_eq!(c.algo(), algo);
            assert_eq!(algo.name().parse::<Algo>().unwrap(), algo);
            let back: AlgoConfig =
                serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
            assert_eq!(back, c);
        }
    }
}
