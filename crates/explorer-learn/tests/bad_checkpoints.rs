//! A damaged checkpoint is refused with an error that names the file and what is wrong —
//! never a panic or a hang — for each of the five learners (issue 14): a truncated tensors
//! file, a missing tensor, the networks of other sizes, and a `state.json` whose learner
//! state is cut short. Both ways in are checked: `--resume` (the trainer) and loading the
//! policy for evaluation.

use explorer_learn::LearnError;
use explorer_learn::adapters::env::ToyHoming;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::checkpoint::{self, TensorMap};
use explorer_learn::training::run_folder::CHECKPOINT_DIR;
use explorer_learn::training::session;
use explorer_learn::training::trainer::{self, TrainOptions};
use std::path::{Path, PathBuf};

const ALGOS: [Algo; 5] = [Algo::Ddpg, Algo::Sac, Algo::A3c, Algo::PpoKl, Algo::PpoClip];

fn config(algo: Algo, hidden: &str) -> AlgoConfig {
    let c = AlgoConfig::preset(algo, Preset::Fast)
        .with_settings(&[format!("hidden={hidden}")])
        .unwrap();
    match c {
        AlgoConfig::A3c(mut a) => {
            a.workers = 1;
            AlgoConfig::A3c(a)
        }
        other => other,
    }
}

fn toy(_slot: usize) -> Result<ToyHoming, LearnError> {
    Ok(ToyHoming::default())
}

fn options(out: &Path, episodes: u64, resume: bool) -> TrainOptions {
    TrainOptions {
        episodes,
        seed: 2,
        checkpoint_every: 0,
        out: out.to_path_buf(),
        resume,
        stop_after: None,
        time_limit_s: None,
        max_steps: None,
    }
}

/// Resuming and loading `dir` with `cfg` both fail, each error holding every one of `says`.
fn both_refuse(cfg: &AlgoConfig, dir: &Path, says: &[&str], what: &str) {
    let resumed = trainer::with_threads(1, || {
        session::train(&toy, cfg, &options(dir, 4, true), &mut |_| {})
    })
    .unwrap()
    .map(|_| ())
    .expect_err(&format!("{what}: resume must fail"))
    .to_string();
    let loaded = session::load_agent(cfg, 4, 1, dir)
        .map(|_| ())
        .expect_err(&format!("{what}: load must fail"))
        .to_string();
    for err in [resumed, loaded] {
        for s in says {
            assert!(err.contains(s), "{what}: `{s}` missing from: {err}");
        }
    }
}

fn tensors_file(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_DIR).join(checkpoint::TENSORS_FILE)
}

#[test]
fn damaged_checkpoints_are_refused_by_name_for_every_learner() {
    for algo in ALGOS {
        let cfg = config(algo, "[8]");
        let dir =
            std::env::temp_dir().join(format!("explorer-badckpt-{}-{algo}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let fresh = || {
            trainer::with_threads(1, || {
                session::train(&toy, &cfg, &options(&dir, 2, false), &mut |_| {})
            })
            .unwrap()
            .unwrap();
        };
        let file = tensors_file(&dir);
        let name = &format!("{algo}");

        // A truncated tensors file (a copy cut short).
        fresh();
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() / 2]).unwrap();
        both_refuse(
            &cfg,
            &dir,
            &["tensors.safetensors"],
            &format!("{name} truncated"),
        );

        // A tensor missing: every learner stores an `actor.*` network.
        fresh();
        let mut t = TensorMap::load(&file).unwrap();
        let gone = t
            .tensors
            .keys()
            .find(|k| k.starts_with("actor."))
            .unwrap()
            .clone();
        t.tensors.remove(&gone);
        t.save(&file).unwrap();
        both_refuse(
            &cfg,
            &dir,
            &[&gone, "missing", "checkpoint"],
            &format!("{name} missing"),
        );

        // The networks of other sizes.
        fresh();
        let wider = config(algo, "[12]");
        both_refuse(
            &wider,
            &dir,
            &["has shape", "12", "checkpoint"],
            &format!("{name} sizes"),
        );

        // The learner's state cut short (the counters stay, so the run folder opens).
        // (Written as a checkpoint, with its checksums: what is tested is the content.)
        fresh();
        let ckpt = dir.join(CHECKPOINT_DIR);
        let (tensors, mut json) = checkpoint::load(&ckpt).unwrap();
        json["agent"] = serde_json::json!({ "updates": 1 });
        checkpoint::save_atomic(&ckpt, &tensors, &json).unwrap();
        both_refuse(
            &cfg,
            &dir,
            &["state", "missing field"],
            &format!("{name} state"),
        );

        // One flipped bit in a weight, or in the state file: the checksums name the file.
        fresh();
        let mut bytes = std::fs::read(&file).unwrap();
        let last = bytes.len() - 3;
        bytes[last] ^= 0x10;
        std::fs::write(&file, &bytes).unwrap();
        both_refuse(
            &cfg,
            &dir,
            &["tensors.safetensors", "damaged"],
            &format!("{name} flipped weight"),
        );
        fresh();
        let state = ckpt.join(checkpoint::STATE_FILE);
        let mut text = std::fs::read(&state).unwrap();
        let digit = text.iter().position(u8::is_ascii_digit).unwrap();
        text[digit] = if text[digit] == b'1' { b'2' } else { b'1' };
        std::fs::write(&state, &text).unwrap();
        both_refuse(
            &cfg,
            &dir,
            &["state.json", "damaged"],
            &format!("{name} flipped state"),
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
