//! Short runs of the six learners, compared line by line with the runs recorded before the
//! training loops became one (issue 14): `metrics.csv` and `validation.csv` but their wall
//! times, and every tensor of the last checkpoint and of the kept policy. See
//! `common/golden.rs` for how a record is made and when it is skipped.

#[path = "common/golden.rs"]
mod golden;

use std::process::Command;

fn train(name: &str, args: &[&str]) {
    train_with(name, args, None);
}

/// [`train`] with the matrix kernel forced by `EXPLORER_KERNEL` (`None`: the CPU's choice).
fn train_with(name: &str, args: &[&str], kernel: Option<&str>) {
    let dir = std::env::temp_dir().join(format!(
        "explorer-golden-{}-{name}-{}",
        std::process::id(),
        kernel.unwrap_or("auto")
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_explorer"));
    if let Some(k) = kernel {
        cmd.env("EXPLORER_KERNEL", k);
    }
    let o = cmd
        .arg("train")
        .args(args)
        .args(["--seed", "3", "--checkpoint-every", "7", "--out"])
        .arg(&dir)
        .output()
        .expect("the explorer binary runs");
    assert!(
        o.status.success(),
        "{name}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    golden::check(&format!("train-{name}"), &golden::run_fingerprint(&dir));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Our recipe (decision interval, relative actions, bonus, validation) with each learner.
const RECIPE: [&str; 6] = [
    "--episodes",
    "24",
    "--validate-every",
    "12",
    "--validation-games",
    "10",
];

#[test]
fn ppo_clip_matches_its_record() {
    train(
        "ppo-clip",
        &[
            &RECIPE[..],
            &["--algo", "ppo-clip", "--set", "episodes_per_batch=8"],
        ]
        .concat(),
    );
}

#[test]
fn ppo_kl_matches_its_record() {
    train(
        "ppo-kl",
        &[
            &RECIPE[..],
            &["--algo", "ppo-kl", "--set", "episodes_per_batch=8"],
        ]
        .concat(),
    );
}

/// The GRU run's settings: PPO (fast) under the paper's protocol with a recurrent policy,
/// whose products come in every shape (a GRU's gates, the heads, both layouts).
const PAPER_GRU: [&str; 10] = [
    "--recipe",
    "paper",
    "--preset",
    "fast",
    "--episodes",
    "6",
    "--set",
    "recurrent=8",
    "--set",
    "episodes_per_batch=4",
];

#[test]
fn ppo_with_a_gru_under_the_papers_protocol_matches_its_record() {
    train("ppo-paper-gru", &PAPER_GRU);
}

/// The same bits on every machine (issue 23): each matrix kernel this CPU runs, forced with
/// `EXPLORER_KERNEL`, trains exactly the recorded runs.
#[test]
fn every_matrix_kernel_trains_the_recorded_bits() {
    for kernel in explorer_nn::matmul::Kernel::available() {
        let k = Some(kernel.name());
        train_with("ppo-paper-gru", &PAPER_GRU, k);
        train_with(
            "ppo-clip",
            &[
                &RECIPE[..],
                &["--algo", "ppo-clip", "--set", "episodes_per_batch=8"],
            ]
            .concat(),
            k,
        );
    }
}

/// PPO (CLIP) `standard` under the paper's protocol: fixed-length rollouts over several
/// environments that cut episodes (a checkpoint inside a rollout, the episodes replayed on
/// resume), with the reward scaling of `normalize_reward`. Recorded in session 14, before the
/// on-policy learners' act/step loops became one.
#[test]
fn ppo_with_fixed_length_rollouts_matches_its_record() {
    train(
        "ppo-rollout",
        &[
            "--recipe",
            "paper",
            "--episodes",
            "10",
            "--set",
            "rollout_steps=96",
            "--set",
            "envs=3",
            "--set",
            "minibatch_size=72",
            "--set",
            "normalize_reward=true",
        ],
    );
}

#[test]
fn a3c_matches_its_record() {
    train(
        "a3c",
        &[&RECIPE[..], &["--algo", "a3c", "--workers", "1"]].concat(),
    );
}

#[test]
fn sac_matches_its_record() {
    train("sac", &[&RECIPE[..], &["--algo", "sac"]].concat());
}

#[test]
fn ddpg_matches_its_record() {
    train("ddpg", &[&RECIPE[..], &["--algo", "ddpg"]].concat());
}

/// TD3 (session 9): recorded when it was added, so later changes to the shared off-policy
/// machinery that should leave it alone are caught.
#[test]
fn td3_matches_its_record() {
    train("td3", &[&RECIPE[..], &["--algo", "td3"]].concat());
}
