//! End-to-end tests of the `explorer` binary: the interfaces of issue #2.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Output};

fn explorer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_explorer"))
        .args(args)
        .output()
        .expect("the explorer binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn action_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("explorer-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::File::create(&path)
        .unwrap()
        .write_all(text.as_bytes())
        .unwrap();
    path
}

fn rollout(level: &str, actions: &std::path::Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "rollout",
        "--level",
        level,
        "--reward",
        "facing",
        "--ucav=-2,0,4",
        "--heading=0,0",
        "--station=1,0.5,4.2",
        "--actions",
        actions.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    explorer(&args)
}

const KEYS: [&str; 19] = [
    "step",
    "x",
    "y",
    "h",
    "vx",
    "vy",
    "vz",
    "reward",
    "escape",
    "tracking",
    "bha",
    "facing",
    "dist",
    "in_range",
    "visible",
    "track",
    "q",
    "terminated",
    "truncated",
];

#[test]
fn rollout_prints_one_json_object_per_step_with_the_required_keys() {
    let actions = action_file("turns.txt", "# a comment\n0.1,0\n\n-0.2, 0.3\n0.0,-1\n");
    let o = rollout("1", &actions, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stdout(&o)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 3);
    for (i, line) in lines.iter().enumerate() {
        for key in KEYS {
            assert!(line.get(key).is_some(), "missing key {key} in {line}");
        }
        assert_eq!(line["step"], i + 1);
    }
    // Level 1: τ = 0.5 s, so the first step moves about 150 m.
    let x = lines[0]["x"].as_f64().unwrap();
    assert!((x - (-2.0 + 0.15)).abs() < 0.01, "x = {x}");
}

#[test]
fn rollout_is_deterministic_and_stops_after_the_final_step() {
    // Straight at the station from 3 km: rammed after about 10 steps; later actions are
    // ignored.
    let actions = action_file("straight.txt", &"0,0\n".repeat(50));
    let a = explorer(&[
        "rollout",
        "--level",
        "0",
        "--reward",
        "distance",
        "--ucav=-3,0,4",
        "--heading=0,0",
        "--station=0,0,4",
        "--actions",
        actions.to_str().unwrap(),
        "--seed",
        "3",
    ]);
    let b = explorer(&[
        "rollout",
        "--level",
        "0",
        "--reward",
        "distance",
        "--ucav=-3,0,4",
        "--heading=0,0",
        "--station=0,0,4",
        "--actions",
        actions.to_str().unwrap(),
        "--seed",
        "3",
    ]);
    assert!(a.status.success(), "{}", stderr(&a));
    assert_eq!(a.stdout, b.stdout, "same seed, same output, byte for byte");
    let lines: Vec<serde_json::Value> = stdout(&a)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let last = lines.last().unwrap();
    assert_eq!(last["terminated"], true);
    assert_eq!(last["outcome"], "win");
    assert!(
        lines.len() == 10 || lines.len() == 11,
        "{} steps",
        lines.len()
    );
    assert!(
        lines[..lines.len() - 1]
            .iter()
            .all(|l| l["terminated"] == false)
    );
}

#[test]
fn rollout_names_the_bad_line_of_an_action_file() {
    let actions = action_file("bad.txt", "0,0\n# fine\n0.5\n");
    let o = rollout("0", &actions, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("bad.txt:3"), "{}", stderr(&o));

    let actions = action_file("nan.txt", "0,0\nNaN,0\n");
    let o = rollout("0", &actions, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("nan.txt:2") && stderr(&o).contains("not finite"),
        "{}",
        stderr(&o)
    );
    // The step before the bad line was printed.
    assert_eq!(stdout(&o).lines().count(), 1);

    // A file without actions is an error, not an empty output.
    let actions = action_file("empty.txt", "# nothing\n\n");
    let o = rollout("0", &actions, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("empty.txt: no actions"),
        "{}",
        stderr(&o)
    );
    assert!(stdout(&o).is_empty());
}

#[test]
fn bad_command_lines_exit_with_code_2_and_say_why() {
    let actions = action_file("ok.txt", "0,0\n");
    let a = actions.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "rollout",
                "--level",
                "4",
                "--reward",
                "facing",
                "--ucav=0,0,4",
                "--heading=0,0",
                "--station=1,1,4",
                "--actions",
                a,
            ],
            "level",
        ),
        (
            vec![
                "rollout",
                "--level",
                "0",
                "--reward",
                "fast",
                "--ucav=0,0,4",
                "--heading=0,0",
                "--station=1,1,4",
                "--actions",
                a,
            ],
            "reward",
        ),
        (
            vec![
                "rollout",
                "--level",
                "0",
                "--reward",
                "pure",
                "--ucav=9,0,4",
                "--heading=0,0",
                "--station=1,1,4",
                "--actions",
                a,
            ],
            "outside the mission box",
        ),
        (
            vec![
                "rollout",
                "--level",
                "0",
                "--reward",
                "pure",
                "--ucav=0,0",
                "--heading=0,0",
                "--station=1,1,4",
                "--actions",
                a,
            ],
            "X,Y,H",
        ),
        (
            vec![
                "rollout",
                "--level",
                "0",
                "--reward",
                "pure",
                "--ucav=0,0,4",
                "--heading=0,0",
                "--station=1,1,4",
                "--actions",
                "/nonexistent/actions.txt",
            ],
            "cannot read",
        ),
        (vec!["baseline", "--episodes", "0"], "episodes"),
        (vec!["baseline", "--bodies", "huge"], "body preset"),
        (vec!["bench", "env", "--envs", "0"], "envs"),
        (vec!["frobnicate"], "unrecognized"),
    ];
    for (args, needle) in cases {
        let o = explorer(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(needle),
            "{args:?}: expected {needle:?} in {}",
            stderr(&o)
        );
    }
}

#[test]
fn baseline_json_has_the_documented_keys_and_is_thread_independent() {
    let run = |threads: &str| {
        let o = explorer(&[
            "baseline",
            "--level",
            "0",
            "--reward",
            "pure",
            "--episodes",
            "60",
            "--seed",
            "4",
            "--bodies",
            "reference",
            "--json",
            "--threads",
            threads,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str::<serde_json::Value>(&stdout(&o)).unwrap()
    };
    let one = run("1");
    for key in ["wr", "tr", "miss", "mean_steps", "bha", "mar"] {
        assert!(one[key].is_number(), "missing {key}");
    }
    let total =
        one["wr"].as_f64().unwrap() + one["tr"].as_f64().unwrap() + one["miss"].as_f64().unwrap();
    assert!((total - 1.0).abs() < 1e-12);
    assert_eq!(one, run("2"));
}

#[test]
fn bench_env_reports_steps_per_second() {
    let o = explorer(&["bench", "env", "--envs", "16", "--seconds", "0.2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["steps_per_second"].as_f64().unwrap() > 0.0);
}

#[test]
fn every_count_size_and_duration_is_bounded() {
    // Each case once panicked, aborted or hung (issue 24): now exit 2 with a message that
    // names what is too large and the largest value accepted.
    let dir = std::env::temp_dir().join(format!("explorer-cli-bounds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let huge = "18446744073709551615";
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "train".into(),
                "--validation-games".into(),
                huge.into(),
                "--out".into(),
                out("v"),
            ],
            "10000000",
        ),
        (
            vec![
                "train".into(),
                "--episodes".into(),
                huge.into(),
                "--out".into(),
                out("e"),
            ],
            "1000000000",
        ),
        (
            vec![
                "train".into(),
                "--max-steps".into(),
                huge.into(),
                "--out".into(),
                out("m"),
            ],
            "1000000000000",
        ),
        (
            vec![
                "train".into(),
                "--set".into(),
                "hidden=[100000000]".into(),
                "--out".into(),
                out("h"),
            ],
            "100000000",
        ),
        (
            vec![
                "train".into(),
                "--algo".into(),
                "sac".into(),
                "--set".into(),
                "memory_capacity=100000000000".into(),
                "--out".into(),
                out("s"),
            ],
            "100000000",
        ),
        (
            vec![
                "eval".into(),
                "--run".into(),
                out("none"),
                "--episodes".into(),
                "1000000000000".into(),
            ],
            "10000000",
        ),
        (
            vec![
                "eval".into(),
                "--run".into(),
                out("none"),
                "--episodes".into(),
                huge.into(),
            ],
            "10000000",
        ),
        (
            vec![
                "baseline".into(),
                "--episodes".into(),
                "1000000000000".into(),
            ],
            "10000000",
        ),
        (
            vec![
                "experiment".into(),
                "--quick".into(),
                "--max-minutes".into(),
                "1e30".into(),
                "--out".into(),
                out("x"),
            ],
            "52596000",
        ),
        (
            vec![
                "experiment".into(),
                "--episodes".into(),
                huge.into(),
                "--out".into(),
                out("y"),
            ],
            "10000000",
        ),
        (
            vec![
                "bench".into(),
                "env".into(),
                "--seconds".into(),
                "1e30".into(),
            ],
            "86400",
        ),
        (
            vec![
                "bench-learn".into(),
                "--algo".into(),
                "ppo-clip".into(),
                "--obs-dim".into(),
                "1000000000".into(),
            ],
            "100000",
        ),
        (
            vec![
                "grid".into(),
                "train".into(),
                "--steps".into(),
                "1".into(),
                "--batch".into(),
                "100000000".into(),
                "--out".into(),
                out("g"),
            ],
            "10000",
        ),
    ];
    for (args, largest) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = explorer(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(largest),
            "{args:?} should name {largest}: {err}"
        );
    }
    assert!(!dir.exists(), "nothing was written");
}

#[test]
fn quick_refuses_the_options_it_replaces() {
    for (flag, value) in [
        ("--levels", "2"),
        ("--rewards", "pure"),
        ("--algos", "sac"),
        ("--episodes", "100"),
        ("--train", "50"),
        ("--seeds", "3"),
    ] {
        let o = explorer(&[
            "experiment",
            "--quick",
            flag,
            value,
            "--out",
            "/tmp/never-quick",
        ]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{flag}: {err}");
        assert!(
            err.contains("--quick") && err.contains(flag),
            "{flag}: {err}"
        );
    }
    assert!(!std::path::Path::new("/tmp/never-quick").exists());
}

/// `explorer settings` lists every setting of a learner with its type, range, preset value
/// and doc; a `--set` of one outside its range is refused by `train` (exit 2).
#[test]
fn settings_lists_types_ranges_values_and_docs() {
    let o = explorer(&["settings", "--algo", "td3", "--preset", "paper", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    let delay = rows
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["name"] == "policy_delay")
        .expect("TD3 has a policy_delay");
    assert_eq!(delay["type"], "integer ≥ 1");
    assert_eq!(delay["value"], 2);
    assert!(delay["doc"].as_str().unwrap().len() > 10, "{delay}");
    let table = explorer(&["settings", "--algo", "sac"]);
    assert!(
        stdout(&table).contains("gamma            number in (0, 1]"),
        "{}",
        stdout(&table)
    );
    for bad in [
        ["settings", "--algo", "nope"],
        ["settings", "--preset", "nope"],
    ] {
        let o = explorer(&bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
    }
    let out = std::env::temp_dir().join(format!("explorer-settings-{}", std::process::id()));
    let o = explorer(&[
        "train",
        "--algo",
        "td3",
        "--set",
        "policy_delay=0",
        "--episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("policy_delay"), "{}", stderr(&o));
}
