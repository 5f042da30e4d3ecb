//! `explorer rollout`: replay given actions from a given state, printing JSON Lines.

use anyhow::{Context, Result};
use clap::Args;
use explorer_game::{Env, GameState, InitialState, MapPoint, ObsSpec, ResetOptions, Transition};
use serde_json::{Map, Value, json};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::game_args::GameArgs;
use crate::usage::usage;

/// Options of `explorer rollout`.
#[derive(Args, Debug)]
pub struct RolloutArgs {
    #[command(flatten)]
    game: GameArgs,
    /// The UCAV's initial position X,Y,H in map coordinates (km).
    #[arg(long, value_name = "X,Y,H", allow_hyphen_values = true, value_parser = parse_triple)]
    ucav: [f64; 3],
    /// The UCAV's initial direction angles PHI,THETA (radians, SPEC §4); it starts at v_max.
    #[arg(long, value_name = "PHI,THETA", allow_hyphen_values = true, value_parser = parse_pair)]
    heading: [f64; 2],
    /// The station's position X,Y,H in map coordinates (km).
    #[arg(long, value_name = "X,Y,H", allow_hyphen_values = true, value_parser = parse_triple)]
    station: [f64; 3],
    /// File with one `a0,a1` action per line (`#` lines and blank lines are ignored).
    #[arg(long, value_name = "FILE")]
    actions: PathBuf,
    /// Seed of the game's generator (PDPS noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Observation layout to print with `--print-obs` (a preset or a block list).
    #[arg(long, default_value = "paper")]
    obs: ObsSpec,
    /// Also print the observation after each step under the key `obs`.
    #[arg(long)]
    print_obs: bool,
}

fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {what}, got {s:?}"));
    }
    let mut out = [0.0; N];
    for (slot, part) in out.iter_mut().zip(&parts) {
        let v: f64 = part
            .parse()
            .map_err(|_| format!("{part:?} is not a number (expected {what})"))?;
        if !v.is_finite() {
            return Err(format!("{part:?} is not finite (expected {what})"));
        }
        *slot = v;
    }
    Ok(out)
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    parse_numbers::<3>(s, "three comma-separated numbers X,Y,H")
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    parse_numbers::<2>(s, "two comma-separated numbers PHI,THETA")
}

/// One action of an action file, with its line number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionLine {
    /// 1-based line number in the file.
    pub line: usize,
    /// The action `(a0, a1)`.
    pub action: [f64; 2],
}

/// Parse an action file: one `a0,a1` per line; `#` lines and blank lines are skipped.
pub fn parse_actions(text: &str, path: &Path) -> Result<Vec<ActionLine>> {
    let mut actions = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parts: Vec<&str> = line.split(',').map(str::trim).collect();
        let bad = || {
            usage(format!(
                "{}:{}: expected an action `a0,a1` (two comma-separated numbers), got {line:?}",
                path.display(),
                i + 1
            ))
        };
        if parts.len() != 2 {
            return Err(bad());
        }
        let a0: f64 = parts[0].parse().map_err(|_| bad())?;
        let a1: f64 = parts[1].parse().map_err(|_| bad())?;
        actions.push(ActionLine {
            line: i + 1,
            action: [a0, a1],
        });
    }
    Ok(actions)
}

/// Run `explorer rollout`.
pub fn run(args: RolloutArgs) -> Result<()> {
    let config = args.game.config(args.obs.clone());
    let mut env = Env::new(&config)?;
    let actions = read_actions(&args.actions)?;
    env.reset(ResetOptions {
        seed: Some(args.seed),
        initial: Some(initial_state(&args)),
    })
    .map_err(|e| usage(format!("bad initial state: {e}")))?;

    let stdout = std::io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    for ActionLine { line, action } in actions {
        let t = env
            .step(action)
            .map_err(|e| usage(format!("{}:{line}: {e}", args.actions.display())))?;
        let record = step_record(&t, env.state(), args.print_obs);
        serde_json::to_writer(&mut out, &Value::Object(record)).context("writing JSON")?;
        out.write_all(b"\n").context("writing output")?;
        if t.terminated || t.truncated {
            break;
        }
    }
    out.flush().context("writing output")?;
    Ok(())
}

/// The actions of the action file `path`; an unreadable file, a bad line or a file without
/// actions is an input error (exit 2).
fn read_actions(path: &Path) -> Result<Vec<ActionLine>> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        usage(format!(
            "cannot read the action file {}: {e}",
            path.display()
        ))
    })?;
    let actions = parse_actions(&text, path)?;
    if actions.is_empty() {
        return Err(usage(format!(
            "{}: no actions (one `a0,a1` per line; `#` lines and blank lines are skipped)",
            path.display()
        )));
    }
    Ok(actions)
}

/// The initial state of `--ucav`, `--heading` and `--station`.
fn initial_state(args: &RolloutArgs) -> InitialState {
    let [x, y, h] = args.ucav;
    let [sx, sy, sh] = args.station;
    InitialState::new(
        MapPoint::new(x, y, h),
        args.heading,
        MapPoint::new(sx, sy, sh),
    )
}

/// The JSON Lines record of the step `t` that led to the game state `s`: the UCAV's
/// kinematics, the reward and its terms, the radar and tracking flags, the end flags, the
/// episode's outcome when it ended, and with `print_obs` the observation.
fn step_record(t: &Transition, s: &GameState, print_obs: bool) -> Map<String, Value> {
    let (terminated, truncated, info, reward) = (t.terminated, t.truncated, t.info, t.reward);
    let obs: Option<Vec<f32>> = print_obs.then(|| t.obs.to_vec());
    let u = s.ucav;
    let mut record = Map::new();
    let mut put = |k: &str, v: Value| {
        record.insert(k.to_string(), v);
    };
    put("step", json!(info.step));
    put("x", json!(s.ucav_map.x));
    put("y", json!(s.ucav_map.y));
    put("h", json!(s.ucav_map.h));
    put("z", json!(u.position.z));
    put("vx", json!(u.velocity.x));
    put("vy", json!(u.velocity.y));
    put("vz", json!(u.velocity.z));
    put("ax", json!(u.acceleration.x));
    put("ay", json!(u.acceleration.y));
    put("az", json!(u.acceleration.z));
    put("reward", json!(reward));
    put("escape", json!(info.escape));
    put("tracking", json!(info.tracking));
    put("bonus", json!(info.bonus));
    put("bha", json!(info.bha));
    put("facing", json!(info.facing));
    put("dist", json!(info.dist));
    put("in_range", json!(info.in_range));
    put("visible", json!(info.visible));
    put("detected", json!(info.detected));
    put("track", json!(info.track));
    put("q", json!(info.q));
    put("hits", json!(info.hits));
    put("misses", json!(info.misses));
    put("est_x", json!(info.estimate.x));
    put("est_y", json!(info.estimate.y));
    put("est_h", json!(info.estimate.h));
    put("collision", json!(info.collision));
    put("terminated", json!(terminated));
    put("truncated", json!(truncated));
    if let Some(episode) = info.episode {
        put("outcome", json!(episode.outcome.name()));
        put("mar", json!(episode.mean_accumulated_reward));
        put("episode_bha", json!(episode.bha));
    }
    if let Some(obs) = obs {
        put("obs", json!(obs));
    }
    record
}
