//! The on-policy learners (issue 4) on the toy task: one seed and one thread give the same
//! CSV; a run killed after some episodes (or by its time limit, mid-batch) and resumed gives
//! the same CSV as an uninterrupted one; any observation width works.

use explorer_learn::LearnError;
use explorer_learn::adapters::env::ToyHoming;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::bench::DummyEnv;
use explorer_learn::training::checkpoint;
use explorer_learn::training::eval::{self, EvalSummary};
use explorer_learn::training::run_folder;
use explorer_learn::training::session;
use explorer_learn::training::trainer::{self, TrainOptions};
use std::path::{Path, PathBuf};

const ON_POLICY: [Algo; 3] = [Algo::PpoKl, Algo::PpoClip, Algo::A3c];

/// The on-policy learners and a recurrent PPO (CLIP), with names for messages.
fn learners() -> Vec<(String, AlgoConfig)> {
    let mut out: Vec<(String, AlgoConfig)> = ON_POLICY
        .iter()
        .map(|&a| (a.to_string(), config(a, 1)))
        .collect();
    let mut gru = config(Algo::PpoClip, 1);
    let p = gru.ppo_mut().unwrap();
    p.recurrent = Some(8);
    p.sequence_length = 4;
    out.push(("ppo-clip-gru".into(), gru));
    out.push(("ppo-clip-standard".into(), standard()));
    let mut scaled = standard();
    scaled.ppo_mut().unwrap().normalize_reward = true;
    out.push(("ppo-clip-standard-reward-norm".into(), scaled));
    out
}

/// SB3's structure at toy sizes: 4 environments × rollouts of 24 steps (episodes of 50 steps
/// are cut and bootstrapped), minibatches of 16, one Adam and one clip over both networks.
fn standard() -> AlgoConfig {
    let mut c = AlgoConfig::preset(Algo::PpoClip, Preset::Standard);
    let p = c.ppo_mut().unwrap();
    p.rollout_steps = Some(24);
    p.envs = 4;
    p.minibatch_size = Some(16);
    p.actor_epochs = 4;
    p.critic_epochs = 4;
    c
}

fn config(algo: Algo, workers: usize) -> AlgoConfig {
    let mut c = AlgoConfig::preset(algo, Preset::Fast);
    if let AlgoConfig::A3c(a) = &mut c {
        a.workers = workers;
    }
    c
}

fn dir(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("explorer-onpolicy-{}-{name}", std::process::id()))
}

fn toy(_slot: usize) -> Result<ToyHoming, LearnError> {
    Ok(ToyHoming::default())
}

fn options(out: &Path, episodes: u64) -> TrainOptions {
    TrainOptions {
        episodes,
        seed: 1,
        checkpoint_every: 10,
        out: out.to_path_buf(),
        resume: false,
        stop_after: None,
        time_limit_s: None,
        max_steps: None,
    }
}

fn train(cfg: &AlgoConfig, opts: &TrainOptions) -> u64 {
    trainer::with_threads(1, || session::train(&toy, cfg, opts, &mut |_| {}).unwrap())
        .unwrap()
        .episodes
}

fn csv_without_wall(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join(run_folder::METRICS_FILE)).unwrap();
    text.lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect()
}

fn evaluate(cfg: &AlgoConfig, dir: &Path) -> EvalSummary {
    let mut agent = session::load_agent(cfg, 4, 1, dir).unwrap();
    let mut env = ToyHoming::default();
    EvalSummary::of(&eval::evaluate_agent(&mut env, agent.as_mut(), 50, 9).unwrap())
}

/// Same seed, same CSV; stopped after 13 episodes (last checkpoint at 10, in the middle of
/// PPO's second batch of 8) and resumed to 30, the same CSV and the same policy.
#[test]
fn same_seed_same_csv_and_resume_matches() {
    for (algo, cfg) in learners() {
        let (a, b, c) = (
            dir(&format!("{algo}-a")),
            dir(&format!("{algo}-b")),
            dir(&format!("{algo}-c")),
        );
        for d in [&a, &b, &c] {
            let _ = std::fs::remove_dir_all(d);
        }
        train(&cfg, &options(&a, 30));
        train(&cfg, &options(&b, 30));
        assert_eq!(
            csv_without_wall(&a),
            csv_without_wall(&b),
            "{algo}: same seed"
        );
        let stopped = TrainOptions {
            stop_after: Some(13),
            ..options(&c, 30)
        };
        assert_eq!(train(&cfg, &stopped), 13);
        let resumed = TrainOptions {
            resume: true,
            ..options(&c, 30)
        };
        assert_eq!(train(&cfg, &resumed), 30);
        assert_eq!(
            csv_without_wall(&a),
            csv_without_wall(&c),
            "{algo}: resumed"
        );
        assert_eq!(
            evaluate(&cfg, &a),
            evaluate(&cfg, &c),
            "{algo}: same policy"
        );
        for d in [a, b, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// A run cut by its time limit over and over (episodes in flight are dropped and replayed)
/// ends with the CSV of an uninterrupted run.
#[test]
fn time_limited_sessions_resume_exactly() {
    const EPISODES: u64 = 400;
    let cases = [
        ("ppo-clip", config(Algo::PpoClip, 1)),
        ("a3c", config(Algo::A3c, 1)),
        ("ppo-clip-standard", standard()),
    ];
    for (algo, cfg) in cases {
        let (a, c) = (dir(&format!("{algo}-tl-a")), dir(&format!("{algo}-tl-c")));
        for d in [&a, &c] {
            let _ = std::fs::remove_dir_all(d);
        }
        // Enough episodes that a fast machine still hits the 0.05 s limit.
        train(&cfg, &options(&a, EPISODES));
        let mut sessions = 0;
        let mut done = 0;
        while done < EPISODES {
            let opts = TrainOptions {
                resume: sessions > 0,
                time_limit_s: Some(0.05),
                ..options(&c, EPISODES)
            };
            done = train(&cfg, &opts);
            sessions += 1;
            assert!(sessions < 400, "{algo}: no progress");
        }
        assert!(sessions > 1, "{algo}: the time limit never hit");
        assert_eq!(csv_without_wall(&a), csv_without_wall(&c), "{algo}");
        for d in [a, c] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// A step budget stops the run at the first episode boundary at or after it, for every
/// family; a resumed run with a larger budget equals one trained with it from the start.
#[test]
fn a_step_budget_stops_at_the_first_episode_boundary_after_it() {
    let mut cases = vec![("ppo-clip-standard".to_string(), standard())];
    cases.extend(
        [Algo::PpoClip, Algo::A3c]
            .iter()
            .map(|&a| (a.to_string(), config(a, 1))),
    );
    for (name, cfg) in cases {
        let (a, b) = (
            dir(&format!("{name}-budget-a")),
            dir(&format!("{name}-budget-b")),
        );
        for d in [&a, &b] {
            let _ = std::fs::remove_dir_all(d);
        }
        let budget = |out: &Path, max: u64, resume: bool| TrainOptions {
            max_steps: Some(max),
            resume,
            ..options(out, 1000)
        };
        let done = train(&cfg, &budget(&a, 1000, false));
        let csv = csv_without_wall(&a);
        let totals: Vec<u64> = csv
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(7).unwrap().parse().unwrap())
            .collect();
        assert_eq!(totals.len() as u64, done, "{name}");
        // PPO replays what it did not write: the budget is exact. One A3C worker starts no
        // episode once the budget is spent (several may have others in flight, written).
        let crossed = totals
            .iter()
            .position(|&t| t >= 1000)
            .expect("the budget is reached");
        let after = totals.len() - 1 - crossed;
        assert!(
            crossed > 0 && after == 0,
            "{name}: {after} rows after the budget ({totals:?})"
        );
        // Extended on resume, the same as a run with the larger budget throughout.
        train(&cfg, &budget(&b, 400, false));
        train(&cfg, &budget(&b, 1000, true));
        assert_eq!(
            csv_without_wall(&b),
            csv,
            "{name}: resumed with a larger budget"
        );
        for d in [a, b] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// Two A3C workers: not reproducible, but every episode is written once, in order.
#[test]
fn a3c_with_two_workers_writes_every_episode_in_order() {
    let cfg = config(Algo::A3c, 2);
    let d = dir("a3c-2");
    let _ = std::fs::remove_dir_all(&d);
    assert_eq!(train(&cfg, &options(&d, 25)), 25);
    let csv = csv_without_wall(&d);
    let episodes: Vec<u64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(episodes, (0..25).collect::<Vec<_>>());
    let _ = std::fs::remove_dir_all(d);
}

/// Nothing assumes the game's observation width (518 = the grid-cell observation).
#[test]
fn any_observation_width_trains_and_loads() {
    for (algo, cfg) in learners() {
        let d = dir(&format!("{algo}-wide"));
        let _ = std::fs::remove_dir_all(&d);
        let opts = TrainOptions {
            checkpoint_every: 0,
            ..options(&d, 2)
        };
        let make = |_slot: usize| Ok(DummyEnv::new(518));
        trainer::with_threads(1, || {
            session::train(&make, &cfg, &opts, &mut |_| {}).unwrap()
        })
        .unwrap();
        let mut agent = session::load_agent(&cfg, 518, 2, &d).unwrap();
        assert_eq!(agent.act(&vec![0.5; 518], false).len(), 2);
        let _ = std::fs::remove_dir_all(d);
    }
}

/// PPO's policy and value passes run side by side on two threads from their own
/// generators: one thread and two give the same run.
#[test]
fn ppo_is_the_same_on_one_thread_and_on_two() {
    for (name, cfg) in learners() {
        if !matches!(cfg, AlgoConfig::PpoClip(_) | AlgoConfig::PpoKl(_)) {
            continue;
        }
        let (a, b) = (dir(&format!("{name}-t1")), dir(&format!("{name}-t2")));
        for (d, threads) in [(&a, 1), (&b, 2)] {
            let _ = std::fs::remove_dir_all(d);
            trainer::with_threads(threads, || {
                session::train(&toy, &cfg, &options(d, 20), &mut |_| {}).unwrap()
            })
            .unwrap();
        }
        assert_eq!(csv_without_wall(&a), csv_without_wall(&b), "{name}");
        for d in [a, b] {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

/// Checkpoint selection on validation games (issue 13): a run stopped mid-way and resumed
/// writes the same `validation.csv` (but its timing column) and keeps the same policy as an
/// uninterrupted one; the kept policy is the best validated checkpoint.
#[test]
fn validated_runs_resume_exactly_and_keep_the_best_checkpoint() {
    use explorer_learn::training::session::{self, Validation};
    let cfg = config(Algo::PpoClip, 1);
    let v = Validation {
        every: 8,
        games: 20,
        seed: 3,
    };
    let (a, c) = (dir("val-a"), dir("val-c"));
    for d in [&a, &c] {
        let _ = std::fs::remove_dir_all(d);
    }
    let run = |opts: &TrainOptions| {
        trainer::with_threads(1, || {
            session::train_validated(&toy, &cfg, opts, &v, &mut |_| {}).unwrap()
        })
        .unwrap()
        .episodes
    };
    assert_eq!(run(&options(&a, 30)), 30);
    let stopped = TrainOptions {
        stop_after: Some(13),
        ..options(&c, 30)
    };
    assert_eq!(run(&stopped), 13);
    let resumed = TrainOptions {
        resume: true,
        ..options(&c, 30)
    };
    assert_eq!(run(&resumed), 30);
    let log = |d: &Path| -> Vec<String> {
        std::fs::read_to_string(d.join(session::VALIDATION_FILE))
            .unwrap()
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string())
            .collect()
    };
    assert_eq!(log(&a), log(&c));
    assert_eq!(log(&a).len(), 1 + 4, "header + episodes 8, 16, 24, 30");
    assert_eq!(csv_without_wall(&a), csv_without_wall(&c));
    // The kept policy is the row marked best last, and it is what load_agent plays.
    let best = log(&a)
        .iter()
        .skip(1)
        .rfind(|r| r.split(',').nth(6) == Some("1"))
        .map(|r| r.split(',').next().unwrap().parse::<u64>().unwrap())
        .unwrap();
    assert_eq!(session::selected_episode(&a), Some(best));
    assert_eq!(evaluate(&cfg, &a), evaluate(&cfg, &c));
    for d in [a, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A checkpoint that cannot be written fails the run with the file's error, for every
/// on-policy learner — A3C's workers included, which once waited forever for a scheduler
/// that the failed write never closed.
#[test]
fn a_failed_checkpoint_write_fails_the_run_instead_of_hanging() {
    let mut cases = learners();
    cases.push(("a3c-2".into(), config(Algo::A3c, 2)));
    for (name, cfg) in cases {
        let d = dir(&format!("{name}-unwritable"));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        // A plain file where the checkpoint's temporary folder must go.
        std::fs::write(d.join("checkpoint.tmp"), b"in the way").unwrap();
        let opts = options(&d, 25);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let r = trainer::with_threads(1, || session::train(&toy, &cfg, &opts, &mut |_| {}));
            let _ = tx.send(r.map(|r| r.map(|s| s.episodes)));
        });
        let r = rx
            .recv_timeout(std::time::Duration::from_secs(120))
            .unwrap_or_else(|_| panic!("{name}: the run hung on a failed checkpoint write"))
            .unwrap();
        let err = r
            .expect_err(&format!("{name}: the run must fail"))
            .to_string();
        assert!(err.contains("checkpoint.tmp"), "{name}: {err}");
        let _ = std::fs::remove_dir_all(d);
    }
}

/// `metrics.csv` is checked against the checkpoint on resume: missing, repeated or garbled
/// rows, rows of another run (its checksum), a wrong header, an empty file and a checkpoint
/// ahead of the file are refused with
/// what is wrong; rows after the checkpoint, a cut last row among them, are dropped and the
/// run resumes as if uninterrupted.
#[test]
fn a_damaged_metrics_file_is_refused_on_resume_and_a_cut_last_row_repaired() {
    let cfg = config(Algo::PpoClip, 1);
    let full = dir("csv-full");
    let _ = std::fs::remove_dir_all(&full);
    train(&cfg, &options(&full, 30));
    let want = csv_without_wall(&full);

    let d = dir("csv-damaged");
    let resume = |episodes| {
        let opts = TrainOptions {
            resume: true,
            ..options(&d, episodes)
        };
        trainer::with_threads(1, || session::train(&toy, &cfg, &opts, &mut |_| {})).unwrap()
    };
    let csv = d.join(run_folder::METRICS_FILE);
    let fresh = || {
        let _ = std::fs::remove_dir_all(&d);
        train(&cfg, &options(&d, 20));
        std::fs::read_to_string(&csv).unwrap()
    };
    let lines = |t: &str| t.lines().map(|l| format!("{l}\n")).collect::<Vec<_>>();
    type Damage = Box<dyn Fn(&str) -> String>;
    let damages: Vec<(&str, Damage, &str)> = vec![
        (
            "rows 8-12 deleted",
            Box::new(move |t| {
                let l = lines(t);
                [&l[..9], &l[14..]].concat().concat()
            }),
            "row 9 is `13,",
        ),
        (
            "a repeated row",
            Box::new(move |t| {
                let mut l = lines(t);
                l.insert(5, l[4].clone());
                l.concat()
            }),
            "row 5 is `3,",
        ),
        (
            "a garbled header",
            Box::new(|t| t.replacen("episode", "epsiode", 1)),
            "not the metrics header",
        ),
        (
            "an empty file",
            Box::new(|_| String::new()),
            "not the metrics header",
        ),
        (
            "another run's rows (one value differs)",
            Box::new(move |t| {
                let mut l = lines(t);
                let mut fields: Vec<String> =
                    l[10].trim_end().split(',').map(String::from).collect();
                fields[1].push('9');
                l[10] = fields.join(",") + "\n";
                l.concat()
            }),
            "not the ones the checkpoint was saved with",
        ),
        (
            "a cut row inside the checkpoint's episodes",
            Box::new(move |t| {
                let l = lines(t);
                l[..20].concat() + &l[20][..5]
            }),
            "it holds 19 whole rows",
        ),
    ];
    for (what, damage, says) in &damages {
        let text = fresh();
        std::fs::write(&csv, damage(&text)).unwrap();
        let err = resume(25).expect_err(what).to_string();
        assert!(
            err.contains(says) && err.contains("--overwrite"),
            "{what}: {err}"
        );
    }
    // A checkpoint ahead of the file (written whole, with its checksums: what is tested is
    // the content).
    fresh();
    let ckpt = d.join(run_folder::CHECKPOINT_DIR);
    let state = ckpt.join("state.json");
    let (tensors, mut json) = checkpoint::load(&ckpt).unwrap();
    json["episode"] = serde_json::json!(999);
    checkpoint::save_atomic(&ckpt, &tensors, &json).unwrap();
    let err = resume(1000).expect_err("episode 999").to_string();
    assert!(err.contains("it holds 20 whole rows"), "{err}");
    // A state.json that is not JSON (damaged), or lacks a counter: the error names the file.
    checkpoint::save_atomic(&ckpt, &tensors, &serde_json::json!({})).unwrap();
    let err = resume(25).expect_err("no counters").to_string();
    assert!(err.contains("missing field `episode`"), "{err}");
    for (text, says) in [("{ cut", "state.json: "), ("{}", "state.json: ")] {
        std::fs::write(&state, text).unwrap();
        let err = resume(25).expect_err(text).to_string();
        assert!(err.contains("checkpoint") && err.contains(says), "{err}");
        assert!(
            err.contains(&d.display().to_string()),
            "names the folder: {err}"
        );
    }

    // A row cut after the checkpoint (a kill mid-write) is dropped: the run resumes exactly.
    let text = fresh();
    std::fs::write(&csv, text + "20,113,4.5,wi").unwrap();
    assert_eq!(resume(30).unwrap().episodes, 30);
    assert_eq!(csv_without_wall(&d), want);
    for x in [full, d] {
        let _ = std::fs::remove_dir_all(x);
    }
}
