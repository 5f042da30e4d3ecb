//! End-to-end tests of `explorer grid` and `--obs grid` (issue 5): a tiny model trains,
//! evaluates, draws its maps and feeds a short SAC run; bad input exits with code 2 and a
//! message that names the problem.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn explorer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args(args)
        .output()
        .expect("the explorer binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explorer-grid-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn assert_usage(o: &Output, needle: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", stderr(o));
    assert!(stderr(o).contains(needle), "{}", stderr(o));
}

#[test]
fn grid_errors_exit_2_with_a_message() {
    let model = tmp("none.safetensors");
    let m = model.to_str().unwrap();
    assert_usage(
        &explorer(&[
            "grid", "train", "--inputs", "speed", "--steps", "1", "--out", m,
        ]),
        "unknown input mode",
    );
    assert_usage(
        &explorer(&["grid", "train", "--steps", "0", "--out", m]),
        "--steps",
    );
    assert_usage(
        &explorer(&["grid", "train", "--level", "7", "--steps", "1", "--out", m]),
        "level",
    );
    assert_usage(
        &explorer(&[
            "grid",
            "train",
            "--momentum",
            "0.9",
            "--steps",
            "1",
            "--out",
            m,
        ]),
        "--optimizer rmsprop",
    );
    assert_usage(
        &explorer(&[
            "grid",
            "train",
            "--optimizer",
            "rmsprop",
            "--momentum",
            "1.5",
            "--steps",
            "1",
            "--out",
            m,
        ]),
        "optimizer.momentum",
    );
    assert_usage(
        &explorer(&[
            "grid",
            "train",
            "--clip-element=-1",
            "--steps",
            "1",
            "--out",
            m,
        ]),
        "clip_element",
    );
    assert_usage(&explorer(&["grid", "eval", "--model", m]), "does not exist");
    assert_usage(
        &explorer(&["grid", "maps", "--model", m, "--out", "x"]),
        "does not exist",
    );
    let junk = tmp("junk.safetensors");
    std::fs::write(&junk, b"not a model").unwrap();
    assert_usage(
        &explorer(&["grid", "eval", "--model", junk.to_str().unwrap()]),
        "safetensors",
    );
    let run = tmp("run-no-model");
    let r = run.to_str().unwrap();
    assert_usage(
        &explorer(&[
            "train",
            "--algo",
            "sac",
            "--obs",
            "grid",
            "--episodes",
            "1",
            "--out",
            r,
        ]),
        "--grid-model",
    );
    assert_usage(
        &explorer(&[
            "train",
            "--algo",
            "sac",
            "--obs",
            "paper",
            "--grid-model",
            m,
            "--episodes",
            "1",
            "--out",
            r,
        ]),
        "only used with --obs grid",
    );
}

#[test]
fn grid_train_eval_maps_and_a_grid_observation_run() {
    let model = tmp("tiny.safetensors");
    let m = model.to_str().unwrap();
    let o = explorer(&[
        "grid",
        "train",
        "--inputs",
        "velocity",
        "--steps",
        "2",
        "--batch",
        "2",
        "--place-cells",
        "32",
        "--eval-every",
        "1",
        "--seed",
        "3",
        "--out",
        m,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("held-out error"), "{}", stderr(&o));
    // The training log has a row per step (the held-out error at every evaluation) and its
    // curves are drawn beside the model.
    let log = model.with_extension("training.csv");
    let steps_logged = || -> Vec<String> {
        let text = std::fs::read_to_string(&log).unwrap();
        let mut lines = text.lines();
        assert_eq!(
            lines.next(),
            Some("step,loss,train_error_km,heldout_error_km,session_s")
        );
        lines
            .map(|l| l.split(',').next().unwrap().to_string())
            .collect()
    };
    assert_eq!(steps_logged(), ["1", "2"]);
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.lines().skip(1).all(|l| {
        let f: Vec<&str> = l.split(',').collect();
        f.len() == 5
            && f[1..4]
                .iter()
                .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite))
    }));
    let png = std::fs::read(model.with_extension("curves.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
    let svg = std::fs::read_to_string(model.with_extension("curves.svg")).unwrap();
    assert!(svg.starts_with("<svg"));
    // A row written after the model's last save (a killed session) is dropped on resume.
    std::fs::write(&log, format!("{text}7,1.0,1.0,,1.0\n")).unwrap();
    let before = std::fs::read(&model).unwrap();
    let o = explorer(&["grid", "train", "--steps", "1", "--out", m]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("already exists") && stderr(&o).contains("--overwrite"));
    assert_eq!(std::fs::read(&model).unwrap(), before);
    // --resume continues to a larger step count.
    let o = explorer(&["grid", "train", "--steps", "3", "--resume", "--out", m]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("trained to step 3"), "{}", stderr(&o));
    assert_eq!(steps_logged(), ["1", "2", "3"]);
    let o = explorer(&[
        "grid",
        "eval",
        "--model",
        m,
        "--trajectories",
        "5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["trained_steps"], 3);
    assert_eq!(v["steps"].as_array().unwrap().len(), 5);
    assert!(v["steps"][0]["box_centre"]["mean_km"].as_f64().unwrap() > 1.0);
    let maps = tmp("maps");
    let o = explorer(&[
        "grid",
        "maps",
        "--model",
        m,
        "--out",
        maps.to_str().unwrap(),
        "--trajectories",
        "3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "rates_slice0.png",
        "rates_slice2.png",
        "grid_scores.png",
        "trajectory.png",
        "altitude.md",
        "units.csv",
    ] {
        assert!(maps.join(f).is_file(), "{f}");
    }
    // The altitude table (issue 27 item 4) has the trained network beside both controls,
    // and units.csv a row per bottleneck unit.
    let table = std::fs::read_to_string(maps.join("altitude.md")).unwrap();
    assert!(
        table.contains("untrained network") && table.contains("columns"),
        "{table}"
    );
    let units = std::fs::read_to_string(maps.join("units.csv")).unwrap();
    assert_eq!(units.lines().count(), 1 + 512, "{units}");
    // The scores come with both controls: shuffled maps and the untrained network.
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        out.contains("spatially shuffled maps") && out.contains("the untrained network"),
        "{out}"
    );
    // SAC on the 518-value grid observation, then its evaluation.
    let run = tmp("grid-run");
    let r = run.to_str().unwrap();
    let o = explorer(&[
        "train",
        "--algo",
        "sac",
        "--obs",
        "grid",
        "--grid-model",
        m,
        "--episodes",
        "1",
        "--out",
        r,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(run.join("grid-model.safetensors").is_file());
    let o = explorer(&["eval", "--run", r, "--episodes", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The grid block beside other blocks (issue 27 item 5): pos,vel,target,track + 512 features,
    // recorded in config.json, resumed and evaluated; misplaced, it is refused by name.
    let run = tmp("grid-beside-run");
    let r = run.to_str().unwrap();
    let beside = |extra: &[&str]| {
        let mut a = vec![
            "train",
            "--algo",
            "ppo-clip",
            "--obs",
            "pos,vel,target,track,grid",
        ];
        a.extend_from_slice(&["--grid-model", m, "--out", r]);
        a.extend_from_slice(extra);
        explorer(&a)
    };
    let o = beside(&["--episodes", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let config = std::fs::read_to_string(run.join("config.json")).unwrap();
    assert!(config.contains("\"pos,vel,target,track\""), "{config}");
    assert!(config.contains("\"grid\": true"), "{config}");
    let o = explorer(&[
        "train",
        "--resume",
        "--obs",
        "pos,vel,target,track,grid",
        "--episodes",
        "3",
        "--out",
        r,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = explorer(&[
        "train",
        "--resume",
        "--obs",
        "grid",
        "--episodes",
        "4",
        "--out",
        r,
    ]);
    assert_usage(&o, "--obs");
    let o = explorer(&["eval", "--run", r, "--episodes", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // config.json names the grid network (its settings, seed and steps).
    let v: serde_json::Value = serde_json::from_str(&config).unwrap();
    assert_eq!(v["grid_model"]["steps"], 3, "{config}");
    assert_eq!(v["grid_model"]["seed"], 3, "{config}");
    assert_eq!(v["grid_model"]["config"]["inputs"], "velocity", "{config}");
    assert_eq!(v["grid_model"]["config"]["place_cells"], 32, "{config}");
    // `render --policy` replays a grid run (its network stepped every cycle): the game
    // of eval's first test episode, to the same step.
    let csv = tmp("grid-eval-episodes.csv");
    let o = explorer(&[
        "eval",
        "--run",
        r,
        "--episodes",
        "1",
        "--episodes-csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = std::fs::read_to_string(&csv).unwrap();
    let row: Vec<&str> = csv.lines().nth(1).unwrap().split(',').collect();
    let gif = run.join("replay.gif");
    let o = explorer(&[
        "render",
        "--policy",
        r,
        "--seed",
        row[1],
        "--every",
        "100",
        "--out",
        gif.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(gif.is_file());
    assert!(
        stderr(&o).contains(&format!("step {} / ", row[3])),
        "eval's episode: {csv}\nrender: {}",
        stderr(&o)
    );
    // The recipe's search bonus comes with the grid block (it needs only the game's memory).
    let recipe = tmp("grid-recipe-run");
    let o = explorer(&[
        "train",
        "--obs",
        "pos,vel,ahead,track,time,grid",
        "--grid-model",
        m,
        "--episodes",
        "2",
        "--out",
        recipe.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let config = std::fs::read_to_string(recipe.join("config.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&config).unwrap();
    assert_eq!(v["search_bonus"], 10.0, "{config}");
    let bad = tmp("grid-misplaced");
    let b = bad.to_str().unwrap();
    for (obs, why) in [
        ("pos,grid,vel", "comes last"),
        ("target,pos,vel,grid", "pos,vel as the first blocks"),
    ] {
        let o = explorer(&[
            "train",
            "--obs",
            obs,
            "--grid-model",
            m,
            "--episodes",
            "1",
            "--out",
            b,
        ]);
        assert_usage(&o, why);
    }
}

/// `explorer grid arena --steps STEPS --out OUT`, continuing the run (`--resume`) or
/// starting it with the options `fresh`.
fn arena(out: &Path, steps: &str, resume: bool, fresh: &[&str]) -> Output {
    let mut args = vec![
        "grid",
        "arena",
        "--steps",
        steps,
        "--out",
        out.to_str().unwrap(),
    ];
    if resume {
        args.push("--resume");
    } else {
        args.extend(fresh);
    }
    explorer(&args)
}

/// Trains `whole` to 6 steps in one go and `part` to 3 then, resumed, to 6 (both from
/// `fresh`); checks that `whole` holds every file of a run and a results table naming
/// `network` beside the untrained control.
fn arena_whole_and_resumed(whole: &Path, part: &Path, fresh: &[&str], network: &str) {
    let o = arena(whole, "6", false, fresh);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "model.safetensors",
        "curve.csv",
        "results.json",
        "results.md",
        "top_units.png",
        "grid_scores.png",
    ] {
        assert!(whole.join(f).is_file(), "{f} missing");
    }
    let md = std::fs::read_to_string(whole.join("results.md")).unwrap();
    assert!(
        md.contains(network)
            && md.contains("untrained (same seed)")
            && md.contains("spatially shuffled"),
        "{md}"
    );
    assert!(arena(part, "3", false, fresh).status.success());
    let o = arena(part, "6", true, fresh);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// `explorer grid arena` (issue 27): a tiny run writes its model, curve, results with both
/// controls and pictures; resuming it to more steps gives the bits of an uninterrupted run;
/// bad options exit 2 naming the fix.
#[test]
fn grid_arena_trains_scores_resumes_and_refuses_bad_options() {
    let dir = tmp("arena");
    let (whole, part) = (dir.join("whole"), dir.join("part"));
    let _ = std::fs::remove_dir_all(&dir);
    let size = [
        "--units",
        "16",
        "--place-cells",
        "24",
        "--batch",
        "4",
        "--seq-len",
        "8",
        "--score-every",
        "2",
        "--score-paths",
        "12",
    ];
    arena_whole_and_resumed(&whole, &part, &size, "Sorscher");
    let curve = std::fs::read_to_string(whole.join("curve.csv")).unwrap();
    assert_eq!(curve.lines().count(), 4, "{curve}");
    let run = |out: &PathBuf, steps: &str, resume: bool| arena(out, steps, resume, &size);
    let model = |d: &PathBuf| {
        explorer_grid::arena_train::ArenaModel::load(&d.join("model.safetensors")).unwrap()
    };
    let (a, b) = (model(&whole), model(&part));
    assert_eq!(
        (a.steps, &a.params, &a.adam),
        (b.steps, &b.params, &b.adam),
        "resumed run differs"
    );
    let shares = |m: &explorer_grid::arena_train::ArenaModel| {
        m.curve
            .iter()
            .map(|p| (p.step, p.loss.to_bits(), p.share_03.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(shares(&a), shares(&b));

    let w = whole.to_str().unwrap();
    assert_usage(&run(&whole, "6", false), "--resume");
    assert_usage(
        &explorer(&[
            "grid", "arena", "--steps", "6", "--out", w, "--resume", "--units", "8",
        ]),
        "stored settings",
    );
    let fresh = dir.join("fresh");
    let f = fresh.to_str().unwrap();
    assert_usage(
        &explorer(&[
            "grid",
            "arena",
            "--steps",
            "1",
            "--out",
            f,
            "--lstm-units",
            "8",
        ]),
        "--model banino",
    );
    assert_usage(
        &explorer(&[
            "grid", "arena", "--model", "hopfield", "--steps", "1", "--out", f,
        ]),
        "--model banino",
    );
    assert_usage(
        &explorer(&["grid", "arena", "--steps", "0", "--out", f]),
        "--steps",
    );
    assert_usage(
        &explorer(&["grid", "arena", "--steps", "1", "--out", f, "--units", "0"]),
        "units",
    );
    assert_usage(
        &explorer(&[
            "grid",
            "arena",
            "--steps",
            "1",
            "--out",
            f,
            "--surround",
            "0.5",
        ]),
        "surround",
    );
    assert_usage(
        &explorer(&["grid", "arena", "--steps", "1", "--out", f, "--resume"]),
        "holds no run",
    );
    // One writer per folder: a second process is refused while the first trains.
    let busy = dir.join("busy");
    let b = busy.to_str().unwrap().to_string();
    let mut first = Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args([
            "grid",
            "arena",
            "--steps",
            "100000",
            "--max-minutes",
            "0.5",
            "--out",
            &b,
        ])
        .args(["--units", "64", "--score-every", "0", "--score-paths", "10"])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let lock = busy.join("writer.lock");
    for _ in 0..100 {
        if std::fs::read_to_string(&lock).is_ok_and(|t| t.starts_with("pid")) {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    assert_usage(
        &explorer(&["grid", "arena", "--steps", "3", "--out", &b]),
        "another process",
    );
    first.kill().unwrap();
    first.wait().unwrap();
    let _ = std::fs::remove_dir_all(&dir);
}

/// `explorer grid arena --model banino` (issue 27 item 1): Banino et al.'s LSTM in the
/// arena writes the same files as Sorscher's network, resumes to the bits of an
/// uninterrupted run, keeps its network on `--resume`, and its model is refused where a
/// model of the game's box is needed.
#[test]
fn grid_arena_trains_banino_lstm_and_keeps_it_apart_from_the_box() {
    let dir = tmp("arena-banino");
    let (whole, part) = (dir.join("whole"), dir.join("part"));
    let _ = std::fs::remove_dir_all(&dir);
    let size = [
        "--units",
        "12",
        "--lstm-units",
        "8",
        "--place-cells",
        "16",
        "--place-sigma",
        "0.2",
        "--batch",
        "4",
        "--seq-len",
        "10",
        "--optimizer",
        "adam",
        "--lr",
        "1e-3",
        "--score-every",
        "2",
        "--score-paths",
        "20",
    ];
    let mut fresh = vec!["--model", "banino"];
    fresh.extend(size);
    arena_whole_and_resumed(&whole, &part, &fresh, "Banino");
    let model =
        |d: &PathBuf| explorer_grid::arena_lstm::load(&d.join("model.safetensors")).unwrap();
    let (a, b) = (model(&whole), model(&part));
    assert_eq!(
        (a.training.steps, &a.params.values),
        (b.training.steps, &b.params.values)
    );
    let curve = |d: &PathBuf| std::fs::read_to_string(d.join("curve.csv")).unwrap();
    let no_wall = |c: String| {
        c.lines()
            .map(|l| {
                l.split(',')
                    .enumerate()
                    .filter(|(i, _)| *i != 1)
                    .map(|(_, v)| v.to_string())
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(no_wall(curve(&whole)), no_wall(curve(&part)));

    let w = whole.to_str().unwrap();
    let m = whole.join("model.safetensors");
    let m = m.to_str().unwrap();
    assert_usage(
        &explorer(&[
            "grid", "arena", "--model", "sorscher", "--steps", "8", "--out", w, "--resume",
        ]),
        "holds a banino run",
    );
    assert_usage(
        &explorer(&["grid", "eval", "--model", m]),
        "2-D arena model",
    );
    let f = dir.join("fresh");
    let f = f.to_str().unwrap();
    for (extra, why) in [
        (["--surround", "2"], "Gaussian softmax"),
        (["--optimizer", "sgd"], "--optimizer sgd"),
        (["--clip-element", "x"], "--clip-element x"),
        (["--place-sigma", "0"], "place_scale"),
    ] {
        let mut args = vec![
            "grid", "arena", "--model", "banino", "--steps", "1", "--out", f,
        ];
        args.extend(extra);
        assert_usage(&explorer(&args), why);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
