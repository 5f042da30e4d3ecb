//! End-to-end tests of `explorer train` / `explorer eval` (issues 3 and 4): all five
//! algorithms train, checkpoint, resume and evaluate through the binary; `eval --json` has the keys of
//! `explorer baseline --json`.

use explorer_nn::tensors::TensorMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn explorer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args(args)
        .output()
        .expect("the explorer binary runs")
}

fn run_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("explorer-train-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn train(algo: &str, out: &Path, episodes: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "train",
        "--algo",
        algo,
        "--level",
        "0",
        "--reward",
        "facing",
        "--preset",
        "fast",
        "--episodes",
        episodes,
        "--seed",
        "4",
        "--checkpoint-every",
        "2",
        "--spawn-min-km",
        "1",
        "--spawn-max-km",
        "2.5",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    explorer(&args)
}

fn without_wall(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("metrics.csv"))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

#[test]
fn train_resume_and_eval_for_every_algorithm() {
    for algo in ["ddpg", "sac", "ppo-kl", "ppo-clip", "a3c", "td3"] {
        // One A3C worker: the only reproducible setting.
        let extra: &[&str] = if algo == "a3c" {
            &["--workers", "1"]
        } else {
            &[]
        };
        let full = run_dir(&format!("{algo}-full"));
        let o = train(algo, &full, "6", extra);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(full.join("config.json").exists());
        assert!(full.join("checkpoint/tensors.safetensors").exists());
        assert!(full.join("checkpoint/state.json").exists());
        let rows = without_wall(&full);
        assert_eq!(rows.len(), 7, "header + 6 episodes");
        assert!(rows[0].starts_with("episode,steps,return,outcome,mar,bha,facing"));

        // A run that stops after 4 episodes, resumed to 6, equals the uninterrupted one.
        let part = run_dir(&format!("{algo}-part"));
        assert!(train(algo, &part, "4", extra).status.success());
        let o = explorer(&[
            "train",
            "--algo",
            algo,
            "--episodes",
            "6",
            "--resume",
            "--out",
            part.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(without_wall(&part), rows);
        // Options that would change the stored run are refused on --resume, naming them.
        let other = if algo == "sac" { "ddpg" } else { "sac" };
        let o = explorer(&[
            "train",
            "--algo",
            other,
            "--search-bonus",
            "3",
            "--level",
            "2",
            "--seed",
            "7",
            "--episodes",
            "7",
            "--resume",
            "--out",
            part.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("--algo, --search-bonus, --level, --seed cannot change a run on --resume"),
            "{err}"
        );
        assert_eq!(without_wall(&part), rows, "a refused resume leaves the run");

        let o = explorer(&[
            "eval",
            "--run",
            full.to_str().unwrap(),
            "--episodes",
            "5",
            "--seed",
            "2",
            "--json",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for key in [
            "wr",
            "tr",
            "miss",
            "mean_steps",
            "bha",
            "mar",
            "facing",
            "mean_return",
            "episodes",
            "seed",
            "level",
            "reward",
            "bodies",
            "collision",
        ] {
            assert!(v.get(key).is_some(), "eval --json lacks `{key}`: {v}");
        }
        assert_eq!(v["episodes"], 5);
        assert_eq!(v["algo"], algo);
        for d in [full, part] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

#[test]
fn bad_settings_are_usage_errors() {
    let out = run_dir("bad");
    let o = train("dqn", &out, "2", &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("algo"), "{err}");
    assert!(
        err.contains("ddpg, ppo-kl, ppo-clip, a3c, sac, td3"),
        "the message lists all six algorithms: {err}"
    );
    let o = train("sac", &out, "2", &["--workers", "2"]);
    assert_eq!(o.status.code(), Some(2), "--workers is for a3c only");
    for (extra, needle) in [
        (
            &["--set", "gama=0.9"][..],
            "no setting `gama`; its settings are",
        ),
        (&["--set", "gamma"][..], "NAME=VALUE"),
        (&["--set", "gamma=2"][..], "gamma"),
        (&["--search-bonus=-1"][..], "--search-bonus -1"),
        (&["--obs", "pos,radar"][..], "search, goal"),
        (
            &["--max-minutes", "nan"][..],
            "--max-minutes NaN: give a positive number",
        ),
        (
            &["--max-minutes", "0"][..],
            "--max-minutes 0: give a positive number",
        ),
        (&["--cover-rule", "5"][..], "give two weights TURN,EDGE"),
        (
            &["--cover-rule", "5,-1"][..],
            "\"-1\" is not a finite weight",
        ),
    ] {
        let o = train("sac", &out, "2", extra);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(needle), "{extra:?}: {err}");
    }
    let o = explorer(&["eval", "--run", out.to_str().unwrap(), "--episodes", "1"]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "no run folder: a failure, not a crash"
    );
}

/// Issue 13: `--decision-interval` holds the action for whole cycles; the game's metrics
/// stay per cycle, the learner's transitions per decision; eval and render replay the run
/// the way it was trained; intervals that are not whole cycles are refused.
#[test]
fn the_decision_interval_is_trained_recorded_and_replayed() {
    let out = run_dir("held");
    let o = explorer(&[
        "train",
        "--algo",
        "ppo-clip",
        "--level",
        "2",
        "--decision-interval",
        "1",
        "--reward-scale",
        "second",
        "--episodes",
        "3",
        "--seed",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["decision"]["interval_s"], 1.0);
    assert_eq!(cfg["decision"]["reward_scale"], "second");
    // `steps` are game cycles (τ = 0.2 s), `total_steps` the learner's decisions (1 s).
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let cycles: u64 = rows.iter().map(|r| r[1].parse::<u64>().unwrap()).sum();
    let decisions: u64 = rows.last().unwrap()[7].parse().unwrap();
    let ceil5: u64 = rows
        .iter()
        .map(|r| r[1].parse::<u64>().unwrap().div_ceil(5))
        .sum();
    assert_eq!(
        decisions, ceil5,
        "one decision per 5 cycles: {cycles} cycles"
    );
    let o = explorer(&[
        "eval",
        "--run",
        out.to_str().unwrap(),
        "--episodes",
        "2",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let gif = out.join("held.gif");
    let o = explorer(&[
        "render",
        "--policy",
        out.to_str().unwrap(),
        "--seed",
        "3",
        "--every",
        "50",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(gif.exists());
    for (level, interval, needle) in [
        ("3", "0.15", "whole multiple"),
        ("0", "0.5", "whole multiple"),
        ("1", "-1", "decision_interval"),
        ("1", "soon", "--decision-interval soon"),
    ] {
        let bad = run_dir("held-bad");
        let flag = format!("--decision-interval={interval}");
        let o = explorer(&[
            "train",
            "--level",
            level,
            &flag,
            "--episodes",
            "1",
            "--out",
            bad.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{interval}: {err}");
        assert!(err.contains(needle), "{interval}: {err}");
        assert!(
            !bad.join("config.json").exists(),
            "nothing written for a bad interval"
        );
    }
    let _ = std::fs::remove_dir_all(out);
}

/// Issue 13: the recipe (`explorer train` with nothing but level, bodies, seed and folder)
/// learns to win: after 800 training episodes (about ten seconds on one core) its frozen
/// policy wins far more of 300 fresh games than the Random agent (2.4 % at level 0 with the
/// reference bodies, docs/RESULTS.md).
#[test]
fn the_recipe_learns_to_win_in_seconds() {
    let out = run_dir("recipe");
    let o = explorer(&[
        "train",
        "--level",
        "0",
        "--bodies",
        "reference",
        "--seed",
        "5",
        "--episodes",
        "800",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cfg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("config.json")).unwrap()).unwrap();
    assert_eq!(cfg["recipe"], "ours");
    assert_eq!(cfg["learn"]["algo"], "ppo-clip");
    let o = explorer(&[
        "eval",
        "--run",
        out.to_str().unwrap(),
        "--episodes",
        "300",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let wr = v["wr"].as_f64().unwrap();
    assert!(
        wr >= 0.5,
        "the recipe won only {wr} of 300 games after 800 episodes"
    );

    // The run shows how it learned: curves.png, and a TensorBoard file of valid TFRecord
    // frames (length, its masked CRC, data, its CRC), one scalar series point each.
    let png = std::fs::read(out.join("curves.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let svg = std::fs::read_to_string(out.join("curves.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    let events = std::fs::read(out.join("tb/events.out.tfevents.0.explorer")).unwrap();
    let (mut at, mut frames) = (0, 0);
    while at < events.len() {
        let len = u64::from_le_bytes(events[at..at + 8].try_into().unwrap()) as usize;
        at += 16 + len;
        frames += 1;
    }
    assert_eq!(at, events.len(), "whole frames");
    assert!(frames > 10, "{frames} frames");
    let text = String::from_utf8_lossy(&events);
    for tag in [
        "rollout/ep_rew_mean",
        "rollout/win_rate",
        "eval/win_rate",
        "time/fps",
    ] {
        assert!(text.contains(tag), "{tag}");
    }

    // The kept policy is the run's answer: without it eval and render fail and name it;
    // the last checkpoint is evaluated only when asked for, and the output says so.
    std::fs::remove_file(out.join("policy/tensors.safetensors")).unwrap();
    let dir = out.to_str().unwrap();
    every_load_fails(dir, None, &["kept policy", "policy", "--last-checkpoint"]);
    let o = explorer(&[
        "eval",
        "--run",
        dir,
        "--episodes",
        "5",
        "--last-checkpoint",
        "--json",
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(err.contains("not the run's kept policy"), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["last_checkpoint"], true);
    assert_eq!(v["policy_episode"], 800);

    // No output over the run's own files.
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    for file in ["metrics.csv", "config.json", "checkpoint/episodes.csv"] {
        let target = out.join(file);
        let o = explorer(
            &["eval", "--run", dir, "--episodes", "1", "--last-checkpoint"]
                .into_iter()
                .chain(["--episodes-csv", target.to_str().unwrap()])
                .collect::<Vec<_>>(),
        );
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert!(
            err.contains("--episodes-csv") && err.contains("elsewhere"),
            "{err}"
        );
    }
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.csv")).unwrap(),
        metrics
    );
    let _ = std::fs::remove_dir_all(out);
}

/// `eval`, `render` (and `extra`, if given) on the run `dir` fail (exit 1) with an error
/// that holds every one of `needles`.
fn every_load_fails(dir: &str, extra: Option<&[&str]>, needles: &[&str]) {
    let eval = ["eval", "--run", dir, "--episodes", "1"];
    let render = [
        "render",
        "--policy",
        dir,
        "--step",
        "1",
        "--out",
        "/tmp/never.png",
    ];
    for args in [&eval[..], &render[..]].into_iter().chain(extra) {
        let o = explorer(args);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        for needle in needles {
            assert!(
                err.contains(needle),
                "{args:?}: `{needle}` missing from {err}"
            );
        }
    }
}

/// Issue 17, items 1 and 2: a folder that holds a run is not overwritten by a new `train`
/// without `--overwrite` (which says what it deletes); a `config.json` whose network sizes do
/// not match the checkpoint is refused by eval, resume and render with a message that names
/// the tensor, both shapes and the checkpoint folder — never a panic; NaN weights are refused
/// by eval and render, naming the file.
#[test]
fn a_run_folder_has_one_writer() {
    // While another process holds the folder, train (fresh, --overwrite or --resume) is
    // refused at once with exit 1, naming the holder, and writes nothing.
    let out = run_dir("one-writer");
    let held = explorer_learn::training::run_folder::FolderLock::acquire(&out).unwrap();
    for extra in [&[][..], &["--overwrite"], &["--resume"]] {
        let o = train("ppo-clip", &out, "3", extra);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(1), "{extra:?}: {err}");
        assert!(
            err.contains("being written by another process")
                && err.contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        assert!(!out.join("config.json").exists() && !out.join("metrics.csv").exists());
    }
    drop(held);
    // Two trains started together on one new folder, twenty times: exactly one run is
    // written, whole, and the other is refused (busy, or the folder already holds a run).
    for round in 0..20 {
        let out = run_dir(&format!("two-writers-{round}"));
        let start = || {
            Command::new(env!("CARGO_BIN_EXE_explorer"))
                .args([
                    "train",
                    "--algo",
                    "ppo-clip",
                    "--preset",
                    "fast",
                    "--episodes",
                    "3",
                ])
                .args([
                    "--seed",
                    "4",
                    "--threads",
                    "1",
                    "--out",
                    out.to_str().unwrap(),
                ])
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (start(), start());
        let codes: Vec<Option<i32>> = [a, b]
            .into_iter()
            .map(|c| c.wait_with_output().unwrap().status.code())
            .collect();
        let won = codes.iter().filter(|c| **c == Some(0)).count();
        assert_eq!(won, 1, "round {round}: exit codes {codes:?}");
        assert!(codes.iter().all(|c| matches!(c, Some(0..=2))), "{codes:?}");
        let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
        assert_eq!(
            csv.lines().count(),
            4,
            "round {round}: one header and 3 episodes"
        );
    }
}

#[test]
fn a_checkpoint_of_another_run_is_refused() {
    // Two runs (of two network shapes); the first one's checkpoint and kept policy copied into the
    // second: resume, eval and render refuse them by the run ids in config.json and
    // state.json, and say how the runs differ.
    let (a, b) = (run_dir("identity-a"), run_dir("identity-b"));
    assert!(
        train("ppo-clip", &a, "3", &["--set", "hidden=[32,32]"])
            .status
            .success()
    );
    assert!(train("ppo-clip", &b, "3", &[]).status.success());
    let id = |d: &Path| -> String {
        let cfg: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("config.json")).unwrap()).unwrap();
        cfg["run_id"].as_str().unwrap().to_string()
    };
    assert_ne!(id(&a), id(&b));
    for sub in ["checkpoint", "policy"] {
        std::fs::remove_dir_all(b.join(sub)).unwrap();
        let copy = Command::new("cp")
            .args(["-r", a.join(sub).to_str().unwrap(), b.to_str().unwrap()])
            .status()
            .unwrap();
        assert!(copy.success());
    }
    let dir = b.to_str().unwrap();
    let resume = ["train", "--resume", "--episodes", "5", "--out", dir];
    every_load_fails(
        dir,
        Some(&resume),
        &[
            "copied from another run folder",
            &id(&a),
            "hidden [32,32] (this run: [64,64])",
        ],
    );
    // Two runs in one picture; a bad metric or a folder that is not a run is refused.
    let png = a.join("both.png");
    let plot = |extra: &[&str]| {
        explorer(
            &[
                &["plot", a.to_str().unwrap(), b.to_str().unwrap()][..],
                extra,
                &["--out", png.to_str().unwrap()],
            ]
            .concat(),
        )
    };
    let o = plot(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(&std::fs::read(&png).unwrap()[1..4], b"PNG");
    let o = plot(&["--metric", "speed"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("win_rate"));
    let empty = run_dir("plot-empty");
    std::fs::create_dir_all(&empty).unwrap();
    let o = explorer(&[
        "plot",
        empty.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a run folder"));
    // A folder of event files only (as SB3's `tensorboard_log` writes) is drawn beside ours.
    let events = run_dir("plot-sb3-s1_1");
    std::fs::create_dir_all(&events).unwrap();
    std::fs::copy(
        a.join("tb/events.out.tfevents.0.explorer"),
        events.join("events.out.tfevents.1.host"),
    )
    .unwrap();
    let o = explorer(&[
        "plot",
        a.to_str().unwrap(),
        events.to_str().unwrap(),
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for d in [empty, events] {
        let _ = std::fs::remove_dir_all(d);
    }
    for d in [a, b] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn runs_are_not_overwritten_and_mismatched_checkpoints_are_refused() {
    for algo in ["ppo-clip", "ddpg"] {
        let out = run_dir(&format!("guard-{algo}"));
        assert!(train(algo, &out, "3", &[]).status.success());
        let before = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
        let o = train(algo, &out, "3", &["--threads", "1"]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("already holds a training run") && err.contains("--overwrite"),
            "{err}"
        );
        assert_eq!(
            std::fs::read_to_string(out.join("metrics.csv")).unwrap(),
            before
        );

        // Edit the network size in config.json: every load refuses it clearly.
        let path = out.join("config.json");
        let mut cfg: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        cfg["learn"]["hidden"] = serde_json::json!([32, 32]);
        std::fs::write(&path, serde_json::to_string(&cfg).unwrap()).unwrap();
        let dir = out.to_str().unwrap();
        let resume = ["train", "--resume", "--episodes", "4", "--out", dir];
        every_load_fails(dir, Some(&resume), &["has shape", "32]", "checkpoint"]);

        let o = train(algo, &out, "3", &["--overwrite"]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("--overwrite: deleted") && err.contains("checkpoint"),
            "{err}"
        );

        // NaN weights (a diverged run, written whole with their checksums): eval and render
        // refuse the policy by file and tensor.
        for sub in ["checkpoint", "policy"] {
            let file = out.join(sub).join("tensors.safetensors");
            if file.exists() {
                let (mut t, metadata) = TensorMap::load_with_metadata(&file).unwrap();
                let first = t.tensors.values_mut().next().unwrap();
                first.1[0] = f32::NAN;
                t.save_with_metadata(&file, Some(metadata)).unwrap();
            }
        }
        every_load_fails(dir, None, &["non-finite values", "tensors.safetensors"]);
        let _ = std::fs::remove_dir_all(out);
    }
}

/// Issue 17, item 5: thread, worker and environment counts are bounded, with errors that
/// name the limit (no abort, no machine-wide thread storm).
#[test]
fn thread_worker_and_environment_counts_are_bounded() {
    let out = run_dir("limits");
    let d = out.to_str().unwrap();
    for args in [
        vec!["train", "--threads", "100000", "--out", d],
        vec!["train", "--algo", "a3c", "--workers", "100000", "--out", d],
        vec!["eval", "--run", d, "--threads", "100000"],
        vec!["bench", "env", "--envs", "100000000"],
        vec!["bench", "env", "--threads", "100000"],
        vec!["baseline", "--threads", "100000"],
        vec!["experiment", "--jobs", "100000", "--out", d],
    ] {
        let o = explorer(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains("at most") || err.contains("1 to 1000000"),
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?} wrote into {d}");
    }
}

/// Issue 17: a run folder that lost its metrics.csv is refused on resume with the file's
/// error, said once.
#[test]
fn a_missing_metrics_file_is_named_once() {
    let out = run_dir("no-metrics");
    assert!(train("ppo-clip", &out, "2", &[]).status.success());
    std::fs::remove_file(out.join("metrics.csv")).unwrap();
    let o = explorer(&[
        "train",
        "--resume",
        "--episodes",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("metrics.csv"), "{err}");
    assert_eq!(err.matches("No such file").count(), 1, "{err}");
    let _ = std::fs::remove_dir_all(out);
}

/// A run killed before its first checkpoint (config.json written, a row or none in
/// metrics.csv) is trained from episode 0 by `--resume`, to the rows of an uninterrupted
/// run; a folder without a checkpoint but with more rows than one interval is refused and
/// keeps them.
#[test]
fn a_run_killed_before_its_first_checkpoint_resumes_from_the_start() {
    let reference = run_dir("first-ckpt-ref");
    assert!(train("ppo-clip", &reference, "6", &[]).status.success());
    let drop_checkpoints = |dir: &Path| {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if name.starts_with("checkpoint") {
                std::fs::remove_dir_all(&path).unwrap();
            }
        }
    };
    let resume = |dir: &Path| {
        explorer(&[
            "train",
            "--resume",
            "--episodes",
            "6",
            "--out",
            dir.to_str().unwrap(),
        ])
    };
    let killed = run_dir("first-ckpt-killed");
    assert!(train("ppo-clip", &killed, "6", &[]).status.success());
    drop_checkpoints(&killed);
    let csv = killed.join("metrics.csv");
    let first_row: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .take(2)
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&csv, first_row.concat()).unwrap();
    let o = resume(&killed);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{err}");
    assert!(err.contains("no checkpoint yet"), "{err}");
    assert_eq!(without_wall(&killed), without_wall(&reference));

    let stripped = run_dir("first-ckpt-stripped");
    assert!(train("ppo-clip", &stripped, "6", &[]).status.success());
    drop_checkpoints(&stripped);
    let before = std::fs::read_to_string(stripped.join("metrics.csv")).unwrap();
    let o = resume(&stripped);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("no checkpoint"), "{err}");
    let after = std::fs::read_to_string(stripped.join("metrics.csv")).unwrap();
    assert_eq!(before, after);
    for dir in [reference, killed, stripped] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// `eval --expert` plays the scripted Expert on exactly the games the run's policy meets
/// (the same game seeds, episode by episode) and wins nearly all of them; it refuses the
/// options that only make sense for the trained policy.
#[test]
fn eval_expert_meets_the_policys_test_games() {
    let out = run_dir("expert");
    let o = train("ppo-clip", &out, "2", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let run = out.to_str().unwrap();
    let csv = |who: &str| out.join(format!("episodes-{who}.csv"));
    let eval = |extra: &[&str], csv: &Path| {
        let mut args = vec![
            "eval",
            "--run",
            run,
            "--episodes",
            "20",
            "--seed",
            "3",
            "--json",
        ];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--episodes-csv", csv.to_str().unwrap()]);
        explorer(&args)
    };
    let o = eval(&["--expert"], &csv("expert"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["algo"], "expert");
    assert!(
        v["wr"].as_f64().unwrap() >= 0.9,
        "the Expert wins near spawns: {v}"
    );
    let o = eval(&[], &csv("policy"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let seeds = |path: PathBuf| -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .collect()
    };
    let (expert, policy) = (seeds(csv("expert")), seeds(csv("policy")));
    assert_eq!(expert.len(), 20);
    assert_eq!(expert, policy, "the same test games");
    for other in ["--random", "--explore", "--last-checkpoint"] {
        let o = eval(&["--expert", other], &csv("x"));
        assert_eq!(o.status.code(), Some(2), "--expert with {other}");
    }
    let _ = std::fs::remove_dir_all(&out);
}
