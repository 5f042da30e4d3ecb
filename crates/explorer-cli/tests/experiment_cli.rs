//! End-to-end tests of `explorer experiment` and `explorer report` (issue 6): the `--quick`
//! pipeline writes every file with the right contents, a resumed experiment never reruns a
//! finished cell and replays an interrupted one identically, and bad input exits with 2.

#[path = "common/golden.rs"]
mod golden;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn explorer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args(args)
        .output()
        .expect("the explorer binary runs")
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explorer-exp-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The CSV without its last column (wall time, the only one that differs between runs).
fn without_wall(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_string())
        .collect()
}

#[test]
fn quick_experiment_writes_every_file_and_resumes_without_rerunning() {
    let dir = out_dir("quick");
    let d = dir.to_str().unwrap();
    ok(&explorer(&[
        "experiment",
        "--quick",
        "--jobs",
        "2",
        "--out",
        d,
    ]));
    // Every cell as recorded before the training loops became one (issue 14).
    golden::check("experiment-quick", &golden::experiment_fingerprint(&dir));

    let spec: serde_json::Value =
        serde_json::from_str(&read(&dir.join("experiment.json"))).unwrap();
    assert_eq!(spec["levels"], serde_json::json!([0, 1]));
    assert_eq!(spec["episodes"], 40);
    assert_eq!(spec["train"], 30);
    let algos: Vec<String> = spec["algos"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap().to_string())
        .collect();
    for must in ["random", "expert", "ddpg", "sac"] {
        assert!(
            algos.iter().any(|a| a == must),
            "{must} missing from {algos:?}"
        );
    }

    // Every cell: config, episodes (40 rows, phases split 30/10, valid values), summary.
    for level in [0, 1] {
        for algo in &algos {
            let cell = dir.join("cells").join(format!("facing-l{level}-{algo}-s1"));
            let csv = read(&cell.join("episodes.csv"));
            let mut lines = csv.lines();
            assert_eq!(
                lines.next().unwrap(),
                "episode,phase,outcome,steps,return,mar,bha,facing,wall_s"
            );
            let rows: Vec<Vec<String>> = lines
                .map(|l| l.split(',').map(String::from).collect())
                .collect();
            assert_eq!(rows.len(), 40, "{}", cell.display());
            let max_steps = if level == 0 { 400 } else { 800 };
            for (e, r) in rows.iter().enumerate() {
                assert_eq!(r[0], e.to_string());
                assert_eq!(r[1], if e < 30 { "train" } else { "test" });
                assert!(["win", "track", "miss"].contains(&r[2].as_str()));
                let steps: u32 = r[3].parse().unwrap();
                assert!((1..=max_steps).contains(&steps));
                for k in 4..9 {
                    assert!(r[k].parse::<f64>().unwrap().is_finite(), "{r:?}");
                }
                let bha: f64 = r[6].parse().unwrap();
                assert!((0.0..=1.0).contains(&bha));
            }
            let summary: serde_json::Value =
                serde_json::from_str(&read(&cell.join("cell.json"))).unwrap();
            assert_eq!(summary["test"]["episodes"], 10);
            assert_eq!(summary["train"]["episodes"], 30);
            let wins = rows[30..].iter().filter(|r| r[2] == "win").count() as f64;
            let wr = summary["test"]["wr"].as_f64().unwrap();
            assert!((wr - wins / 10.0).abs() < 1e-12);
            let config: serde_json::Value =
                serde_json::from_str(&read(&cell.join("config.json"))).unwrap();
            assert_eq!(config["game"]["level"], level);
            if algo != "random" && algo != "expert" {
                assert!(cell.join("run").join("metrics.csv").exists());
                // Every cell's run folder shows how it learned, as `explorer train`'s does.
                assert!(cell.join("run").join("curves.png").exists(), "{cell:?}");
                let tb = std::fs::read_dir(cell.join("run").join("tb"))
                    .unwrap()
                    .count();
                assert_eq!(tb, 1, "{cell:?}: one TensorBoard file");
                assert!(config["learn"].is_object());
            }
        }
        // The Expert must beat the Random agent on the same test games.
        let wr = |algo: &str| {
            let p = dir
                .join("cells")
                .join(format!("facing-l{level}-{algo}-s1/cell.json"));
            let v: serde_json::Value = serde_json::from_str(&read(&p)).unwrap();
            v["test"]["wr"].as_f64().unwrap()
        };
        assert!(wr("expert") >= 0.8 && wr("expert") > wr("random"));
    }

    // A learner cell's run folder opens like one of `explorer train`.
    let run = dir.join("cells/facing-l0-ddpg-s1/run");
    let o = explorer(&[
        "eval",
        "--run",
        run.to_str().unwrap(),
        "--episodes",
        "3",
        "--json",
    ]);
    ok(&o);
    let eval: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(eval["algo"], "ddpg");
    assert_eq!(eval["trained_episodes"], 30);
    assert_eq!(eval["episodes"], 3);

    // table3.md: both tables, every algorithm, our values and the paper's.
    let table = read(&dir.join("table3.md"));
    for must in [
        "# Table 3",
        "Random WR",
        "Expert WR",
        "DDPG WR",
        "SAC WR",
        "R′",
        "/ 99.96",
        "/ 2.24",
    ] {
        assert!(table.contains(must), "table3.md lacks {must:?}:\n{table}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&dir.join("summary.json"))).unwrap();
    assert_eq!(
        summary["entries"].as_array().unwrap().len(),
        2 * algos.len()
    );
    assert_eq!(summary["unfinished"].as_array().unwrap().len(), 0);
    for fig in ["fig7", "fig8"] {
        let png = std::fs::read(dir.join(format!("{fig}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(png.len() > 20_000, "{fig}.png is only {} bytes", png.len());
        let svg = read(&dir.join(format!("{fig}.svg")));
        assert!(svg.starts_with("<svg") && svg.contains("<polyline") && svg.contains("level 1"));
    }

    // Resume: nothing left to run, finished cells untouched.
    let cell = dir.join("cells/facing-l0-ddpg-s1");
    let before = read(&cell.join("cell.json"));
    let episodes_before = read(&cell.join("episodes.csv"));
    ok(&explorer(&["experiment", "--resume", "--out", d]));
    assert_eq!(read(&cell.join("cell.json")), before);
    assert_eq!(read(&cell.join("episodes.csv")), episodes_before);
    // Options that contradict experiment.json are refused by name; repeating its values is
    // fine.
    let o = explorer(&[
        "experiment",
        "--resume",
        "--levels",
        "1,2",
        "--seeds",
        "7",
        "--out",
        d,
    ]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--levels, --seeds cannot change an experiment on --resume"),
        "{err}"
    );
    ok(&explorer(&[
        "experiment",
        "--resume",
        "--levels",
        "0,1",
        "--out",
        d,
    ]));
    assert_eq!(read(&cell.join("cell.json")), before);

    // An interrupted cell (its summary lost) is finished from its checkpoint and replays
    // the same episodes.
    std::fs::remove_file(cell.join("cell.json")).unwrap();
    std::fs::remove_file(cell.join("episodes.csv")).unwrap();
    ok(&explorer(&["experiment", "--resume", "--out", d]));
    assert_eq!(
        without_wall(&read(&cell.join("episodes.csv"))),
        without_wall(&episodes_before)
    );

    // `explorer report` alone rewrites the same table.
    let o = explorer(&["report", d]);
    ok(&o);
    assert!(String::from_utf8_lossy(&o.stdout).contains("table3.md"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Our additions (observation blocks, search bonus, changed settings) reach every learner
/// cell and are stated in the table's caption.
#[test]
fn observation_bonus_and_settings_reach_the_cells_and_the_caption() {
    let dir = out_dir("ours");
    let d = dir.to_str().unwrap();
    ok(&explorer(&[
        "experiment",
        "--levels",
        "0",
        "--rewards",
        "facing",
        "--algos",
        "expert,ppo-clip",
        "--episodes",
        "12",
        "--train",
        "8",
        "--obs",
        "pos,vel,goal,track,time",
        "--search-bonus",
        "2",
        "--set",
        "gamma=0.98",
        "--out",
        d,
    ]));
    let spec: serde_json::Value =
        serde_json::from_str(&read(&dir.join("experiment.json"))).unwrap();
    assert_eq!(spec["obs"], "pos,vel,goal,track,time");
    assert_eq!(spec["search_bonus"], 2.0);
    assert_eq!(spec["settings"], serde_json::json!(["gamma=0.98"]));
    let run: serde_json::Value = serde_json::from_str(&read(
        &dir.join("cells/facing-l0-ppo-clip-s1/run/config.json"),
    ))
    .unwrap();
    assert_eq!(run["search_bonus"], 2.0);
    assert_eq!(run["learn"]["gamma"], 0.98);
    assert_eq!(run["game"]["observation"], "pos,vel,goal,track,time");
    let table = read(&dir.join("table3.md"));
    for must in [
        "learner observation `pos,vel,goal,track,time`",
        "with `gamma=0.98`",
        "learner observation `pos,vel,goal,track,time`, search bonus 2 per newly swept cell",
    ] {
        assert!(table.contains(must), "table3.md lacks {must:?}:\n{table}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--train-steps` is a step budget per learner cell (the stated budget of a level whose
/// 7,500 episodes do not fit): training ends at the first episode boundary at or after it,
/// the test episodes are the same, the caption names it, and a resume cannot change it.
#[test]
fn a_step_budget_ends_each_learners_training_and_is_named_in_the_caption() {
    let dir = out_dir("steps");
    let d = dir.to_str().unwrap();
    let args = [
        "experiment",
        "--levels",
        "0",
        "--rewards",
        "facing",
        "--algos",
        "random,ppo-clip",
        "--recipe",
        "paper",
        "--episodes",
        "12",
        "--train",
        "8",
        "--out",
        d,
    ];
    ok(&explorer(&[&args[..], &["--train-steps", "500"]].concat()));
    let cell: serde_json::Value =
        serde_json::from_str(&read(&dir.join("cells/facing-l0-ppo-clip-s1/cell.json"))).unwrap();
    // Level 0 games last at most 400 steps: 500 steps end training within three episodes.
    let trained = cell["train"]["episodes"].as_u64().unwrap();
    assert!((2..=3).contains(&trained), "{cell}");
    assert_eq!(cell["test"]["episodes"], 4, "{cell}");
    let spec: serde_json::Value =
        serde_json::from_str(&read(&dir.join("experiment.json"))).unwrap();
    assert_eq!(spec["train_steps"], 500);
    let table = read(&dir.join("table3.md"));
    assert!(
        table.contains("8 episodes or 500 environment steps"),
        "{table}"
    );
    let o = explorer(&[&args[..], &["--resume", "--train-steps", "600"]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--train-steps"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--recipe ours` gives each reward's cells the recipe's win bonus (R′ none, R″ 100), said
/// in the caption; `--win-bonus` would give every cell the same.
#[test]
fn the_recipes_win_bonus_follows_each_cells_reward() {
    let dir = out_dir("ours-bonus");
    let d = dir.to_str().unwrap();
    ok(&explorer(&[
        "experiment",
        "--recipe",
        "ours",
        "--levels",
        "0",
        "--rewards",
        "facing,pure",
        "--algos",
        "ppo-clip",
        "--episodes",
        "6",
        "--train",
        "4",
        "--out",
        d,
    ]));
    for (reward, bonus) in [("facing", 0.0), ("pure", 100.0)] {
        let run: serde_json::Value = serde_json::from_str(&read(
            &dir.join(format!("cells/{reward}-l0-ppo-clip-s1/run/config.json")),
        ))
        .unwrap();
        let got = run["win_bonus"].as_f64().unwrap_or(0.0); // 0 is left out of the file
        assert_eq!(got, bonus, "{reward}");
    }
    let table = read(&dir.join("table3.md"));
    assert!(
        table.contains("win bonus 100 / 0 / 100 with R / R′ / R″"),
        "table3.md lacks the win bonus:\n{table}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_experiment_options_exit_2_with_a_clear_message() {
    let dir = out_dir("bad");
    let d = dir.to_str().unwrap();
    for (args, needle) in [
        (
            vec!["--train", "10", "--episodes", "10"],
            "no test episodes",
        ),
        (vec!["--algos", "random,dqn"], "unknown algorithm `dqn`"),
        (vec!["--levels", "0,7"], "level"),
        (vec!["--rewards", "speed"], "distance, facing, pure"),
        (vec!["--jobs", "0"], "--jobs"),
        (vec!["--bodies", "huge"], "--bodies"),
        (vec!["--obs", "pos,radar"], "--obs pos,radar"),
        (vec!["--obs", "grid"], "explorer train --obs grid"),
        (
            vec!["--algos", "random,ppo-clip", "--set", "gama=0.99"],
            "no setting `gama`",
        ),
        (
            vec!["--algos", "ddpg,ppo-clip", "--set", "clip_epsilon=0.1"],
            "ddpg has no setting `clip_epsilon`",
        ),
        // Issue 17, item 3: a value given twice would run two cells in one folder.
        (vec!["--levels", "0,0"], "--levels 0,0: 0 is given twice"),
        (vec!["--seeds", "1,2,1"], "given twice"),
        (vec!["--algos", "random,random"], "given twice"),
        (vec!["--rewards", "facing,pure,facing"], "given twice"),
        (
            vec!["--decision-interval", "0.15", "--levels", "3"],
            "--decision-interval at level 3",
        ),
    ] {
        let mut all = vec!["experiment", "--out", d];
        if !args.contains(&"--algos") {
            all.extend(["--algos", "random"]);
        }
        all.extend(args.iter());
        let o = explorer(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    // An existing experiment is not overwritten without --resume.
    ok(&explorer(&[
        "experiment",
        "--out",
        d,
        "--algos",
        "random",
        "--levels",
        "0",
        "--rewards",
        "facing",
        "--episodes",
        "3",
        "--train",
        "2",
    ]));
    let o = explorer(&["experiment", "--out", d, "--algos", "random"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    let o = explorer(&["report", "/nonexistent/explorer-experiment"]);
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 16: any scheduler can run the cells. `--plan` writes the spec and the cell list and
/// runs nothing; `--cell KEY` runs exactly that cell (and leaves a finished one alone);
/// `report` on a half-finished folder merges the finished cells and names the missing ones.
#[test]
fn plan_then_single_cells_then_a_report_that_names_the_missing_cells() {
    let dir = out_dir("plan");
    let d = dir.to_str().unwrap();
    let spec = [
        "--levels",
        "0",
        "--rewards",
        "facing",
        "--algos",
        "random,expert",
        "--episodes",
        "6",
        "--train",
        "3",
        "--seeds",
        "1,2",
    ];
    let mut plan = vec!["experiment", "--out", d, "--plan"];
    plan.extend(spec);
    ok(&explorer(&plan));
    let keys: Vec<String> = read(&dir.join("plan.txt"))
        .lines()
        .map(String::from)
        .collect();
    assert_eq!(
        keys,
        [
            "facing-l0-random-s1",
            "facing-l0-random-s2",
            "facing-l0-expert-s1",
            "facing-l0-expert-s2"
        ]
    );
    assert!(dir.join("experiment.json").exists() && !dir.join("cells").exists());
    // Planning again is refused: the folder holds an experiment.
    let o = explorer(&plan);
    assert_eq!(o.status.code(), Some(2));

    // One cell, then the same cell again: the second run leaves it alone.
    ok(&explorer(&[
        "experiment",
        "--out",
        d,
        "--cell",
        "facing-l0-expert-s2",
    ]));
    let cell = dir.join("cells/facing-l0-expert-s2/cell.json");
    let first = read(&cell);
    let again = explorer(&["experiment", "--out", d, "--cell", "facing-l0-expert-s2"]);
    ok(&again);
    assert_eq!(read(&cell), first);
    // The header counts the finished cells of the folder, not the ones left out of this run.
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(err.contains("4 cells (1 finished)"), "{err}");
    assert!(
        !dir.join("cells/facing-l0-random-s1").exists(),
        "only the one cell ran"
    );
    // A cell that another process is writing is refused at once (exit 1), naming the
    // holder, and left as it was.
    let busy = dir.join("cells/facing-l0-random-s2");
    let held = explorer_learn::training::run_folder::FolderLock::acquire(&busy).unwrap();
    let o = explorer(&["experiment", "--out", d, "--cell", "facing-l0-random-s2"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("being written by another process")
            && err.contains(&format!("pid {}", std::process::id())),
        "{err}"
    );
    assert!(!busy.join("cell.json").exists() && !busy.join("config.json").exists());
    drop(held);
    std::fs::remove_dir_all(&busy).unwrap();
    // A key that is not in the plan is refused, naming some that are.
    let o = explorer(&["experiment", "--out", d, "--cell", "facing-l3-dqn-s9"]);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no such cell") && err.contains("facing-l0-random-s1"),
        "{err}"
    );

    // The report merges the finished cell and names the three missing ones.
    let o = explorer(&["report", d]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(err.contains("3 of 4 cells are not finished"), "{err}");
    for key in &keys[..3] {
        assert!(err.contains(key.as_str()), "{key} not named: {err}");
    }
    let table = read(&dir.join("table3.md"));
    assert!(table.contains("Not finished (3)"), "{table}");
    assert!(table.contains("| R′ | 0 |"), "{table}");

    // A finished cell copied from another experiment of the same plan is refused by the
    // report (exit 2) and by the runner (the cell fails: exit 1), naming the file; it is
    // not merged.
    let other = out_dir("plan-other");
    let o_dir = other.to_str().unwrap();
    let mut plan_other = vec!["experiment", "--out", o_dir, "--plan"];
    plan_other.extend(spec);
    ok(&explorer(&plan_other));
    ok(&explorer(&[
        "experiment",
        "--out",
        o_dir,
        "--cell",
        "facing-l0-random-s1",
    ]));
    let copied = dir.join("cells/facing-l0-random-s1");
    std::fs::create_dir_all(&copied).unwrap();
    for f in ["cell.json", "config.json", "episodes.csv"] {
        std::fs::copy(
            other.join("cells/facing-l0-random-s1").join(f),
            copied.join(f),
        )
        .unwrap();
    }
    for (args, code) in [
        (vec!["report", d], 2),
        (
            vec!["experiment", "--out", d, "--cell", "facing-l0-random-s1"],
            1,
        ),
    ] {
        let o = explorer(&args);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(
            err.contains("facing-l0-random-s1/cell.json") && err.contains("another experiment"),
            "{args:?}: {err}"
        );
    }

    // The same cell joins the table from the other report's cells.jsonl instead: the same
    // settings (the fingerprint matches), named as imported, left out of the figures.
    std::fs::remove_dir_all(&copied).unwrap();
    ok(&explorer(&["report", o_dir]));
    let rows = other.join("cells.jsonl");
    let r = rows.to_str().unwrap();
    let o = explorer(&["report", d, "--cells", r]);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(
        err.contains("1 cells taken") && err.contains("2 of 4 cells"),
        "{err}"
    );
    let table = read(&dir.join("table3.md"));
    assert!(
        table.contains("Imported from") && table.contains("facing-l0-random-s1"),
        "{table}"
    );
    assert!(!table.contains("taken on trust"), "{table}");
    // Refused: a row of an experiment with other settings, a row that contradicts a cell in
    // the table, and a file that is not cell summaries.
    let third = out_dir("plan-third");
    let t_dir = third.to_str().unwrap();
    let mut plan_third = vec!["experiment", "--out", t_dir, "--plan"];
    plan_third.extend(spec);
    plan_third.extend(["--bodies", "reference"]);
    ok(&explorer(&plan_third));
    ok(&explorer(&[
        "experiment",
        "--out",
        t_dir,
        "--cell",
        "facing-l0-random-s2",
    ]));
    ok(&explorer(&["report", t_dir]));
    let foreign = third.join("cells.jsonl");
    let line = read(&rows);
    let bad = third.join("bad.jsonl");
    std::fs::write(&bad, "{\"cell\": 1}\n").unwrap();
    let conflict = third.join("conflict.jsonl");
    let wr = serde_json::from_str::<serde_json::Value>(&line).unwrap()["test"]["wr"].clone();
    let mut v: serde_json::Value = serde_json::from_str(&line).unwrap();
    v["test"]["wr"] = serde_json::json!(wr.as_f64().unwrap() + 0.25);
    std::fs::write(&conflict, format!("{line}{v}\n")).unwrap();
    for (file, why) in [
        (&foreign, "other settings"),
        (&bad, "not a cell summary"),
        (&conflict, "already in the table with other results"),
    ] {
        let o = explorer(&["report", d, "--cells", file.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(why), "{why}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
    let _ = std::fs::remove_dir_all(&third);
}
