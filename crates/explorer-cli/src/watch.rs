//! `explorer watch` (a policy's episodes, live) and `explorer play` (a person flies the
//! UCAV with the keyboard), both in a window drawn by the same renderer as the GIFs.
//!
//! The window comes from minifb with its X11 backend only, which loads libX11 at run
//! time: building needs no system packages, running needs an X display (a desktop, or
//! Xvfb on a server). Without the `window` cargo feature both subcommands explain how to
//! get it.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

use crate::game_args::GameArgs;
use crate::policy_choice::PolicyChoice;

/// Options of `explorer watch`.
#[derive(Args, Debug)]
pub struct WatchArgs {
    #[command(flatten)]
    pub game: GameArgs,
    /// Who flies: `random`, `expert` (scripted) or a run directory of `explorer train`.
    #[arg(long, default_value = "random")]
    pub policy: PolicyChoice,
    /// Seed of the first episode; each next episode adds one.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Game steps per second (change live with ↑/↓ or +/−).
    #[arg(long, default_value_t = 10.0)]
    pub fps: f64,
    /// Write a TacView ACMI 2.2 replay of the episode to this file when it ends (each later
    /// episode overwrites it).
    #[arg(long, value_name = "FILE")]
    pub acmi: Option<PathBuf>,
    /// Close the window after this many seconds (for scripted checks).
    #[arg(long, hide = true)]
    pub exit_after: Option<f64>,
}

/// Options of `explorer play`.
#[derive(Args, Debug)]
pub struct PlayArgs {
    #[command(flatten)]
    pub game: GameArgs,
    /// Seed of the first episode; each restart with N adds one.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Game steps per second (change live with +/−).
    #[arg(long, default_value_t = 5.0)]
    pub fps: f64,
    /// Close the window after this many seconds (for scripted checks).
    #[arg(long, hide = true)]
    pub exit_after: Option<f64>,
}

/// Run `explorer watch`.
pub fn watch(args: WatchArgs) -> Result<()> {
    #[cfg(feature = "window")]
    {
        live::watch(args)
    }
    #[cfg(not(feature = "window"))]
    {
        let _ = args;
        Err(no_window())
    }
}

/// Run `explorer play`.
pub fn play(args: PlayArgs) -> Result<()> {
    #[cfg(feature = "window")]
    {
        live::play(args)
    }
    #[cfg(not(feature = "window"))]
    {
        let _ = args;
        Err(no_window())
    }
}

#[cfg(not(feature = "window"))]
fn no_window() -> anyhow::Error {
    crate::usage::usage(
        "this explorer was built without the `window` feature; rebuild with \
         `cargo build --release -p explorer-cli --features window`, or use `explorer render`",
    )
}

#[cfg(feature = "window")]
mod live {
    use anyhow::{Context, Result, anyhow};
    use explorer_game::{Env, GameConfig, ObsSpec, Policy, ResetOptions};
    use explorer_render::{AcmiRecorder, FRAME_HEIGHT, FRAME_WIDTH, Frame, GeoReference, Renderer};
    use minifb::{Key, KeyRepeat, Window, WindowOptions};
    use std::f64::consts::PI;
    use std::time::{Duration, Instant};

    use super::{PlayArgs, WatchArgs};
    use crate::policy_choice::PolicyChoice;
    use crate::usage::usage;

    /// Who flies.
    enum Pilot {
        Policy(PolicyChoice, Box<dyn Policy>),
        /// A person: the commanded action `(a0, a1)` set with the arrow keys.
        Human([f64; 2]),
    }

    /// Settings of a live session.
    struct Live {
        game: GameConfig,
        seed: u64,
        fps: f64,
        acmi: Option<std::path::PathBuf>,
        exit_after: Option<f64>,
        title: String,
        /// Start the next episode by itself a few seconds after one ends.
        auto_next: bool,
    }

    pub fn watch(args: WatchArgs) -> Result<()> {
        let resolved = args
            .policy
            .resolve(args.game.config(ObsSpec::paper()), args.seed)?;
        run(
            Live {
                title: format!("Explorer — watch ({})", args.policy.name()),
                game: resolved.game,
                seed: args.seed,
                fps: args.fps,
                acmi: args.acmi,
                exit_after: args.exit_after,
                auto_next: true,
            },
            Pilot::Policy(args.policy, resolved.policy),
        )
    }

    pub fn play(args: PlayArgs) -> Result<()> {
        run(
            Live {
                title: "Explorer — play (arrow keys fly)".into(),
                game: args.game.config(ObsSpec::paper()),
                seed: args.seed,
                fps: args.fps,
                acmi: None,
                exit_after: args.exit_after,
                auto_next: false,
            },
            Pilot::Human([0.0, 0.0]),
        )
    }

    fn to_argb(frame: &Frame, buffer: &mut Vec<u32>) {
        buffer.clear();
        buffer.extend(
            frame
                .rgb
                .chunks_exact(3)
                .map(|p| (u32::from(p[0]) << 16) | (u32::from(p[1]) << 8) | u32::from(p[2])),
        );
    }

    /// The UCAV's current heading and pitch as an action (so a person starts level,
    /// straight ahead).
    fn current_action(env: &Env) -> [f64; 2] {
        let axis = env.state().ucav.axis;
        [axis.y.atan2(axis.x) / PI, 0.0]
    }

    fn run(live: Live, mut pilot: Pilot) -> Result<()> {
        if !(live.fps.is_finite() && live.fps > 0.0) {
            return Err(usage("--fps must be a positive number"));
        }
        let (w, h) = (FRAME_WIDTH as usize, FRAME_HEIGHT as usize);
        let mut window = Window::new(&live.title, w, h, WindowOptions::default())
            .map_err(|e| anyhow!("cannot open a window ({e}); `explorer watch` and `explorer play` need an X11 display (DISPLAY), e.g. a desktop or Xvfb"))?;
        window.set_target_fps(60);

        let mut env = Env::new(&live.game)?;
        let mut seed = live.seed;
        let mut renderer = Renderer::new();
        let mut acmi = live
            .acmi
            .as_ref()
            .map(|_| AcmiRecorder::new(GeoReference::default(), live.title.clone()));
        let mut speed = live.fps;
        let mut paused = false;
        let mut buffer = Vec::with_capacity(w * h);
        let started = Instant::now();

        let restart =
            |env: &mut Env, renderer: &mut Renderer, pilot: &mut Pilot, seed: u64| -> Result<()> {
                env.reset(ResetOptions::seeded(seed))?;
                renderer.reset();
                match pilot {
                    Pilot::Policy(choice, policy) => {
                        *policy = choice.resolve(live.game.clone(), seed)?.policy
                    }
                    Pilot::Human(action) => *action = current_action(env),
                }
                Ok(())
            };
        restart(&mut env, &mut renderer, &mut pilot, seed)?;
        if let Some(rec) = acmi.as_mut() {
            rec.record(&env);
        }
        let mut budget = 0.0f64;
        let mut last = Instant::now();
        let mut finished_at: Option<Instant> = None;
        let mut dirty = true;

        while window.is_open() {
            // Also records the first state of an episode after a restart (once per step).
            if let Some(rec) = acmi.as_mut() {
                rec.record(&env);
            }
            let dt = last.elapsed().as_secs_f64().min(0.25);
            last = Instant::now();
            let mut single_step = false;
            for key in window.get_keys_pressed(KeyRepeat::No) {
                match key {
                    Key::Escape | Key::Q => return Ok(()),
                    Key::Space | Key::P => paused = !paused,
                    Key::Period | Key::S => single_step = true,
                    Key::Equal | Key::NumPadPlus | Key::PageUp => speed = (speed * 1.5).min(500.0),
                    Key::Minus | Key::NumPadMinus | Key::PageDown => speed = (speed / 1.5).max(0.5),
                    Key::Up if matches!(pilot, Pilot::Policy(..)) => {
                        speed = (speed * 1.5).min(500.0)
                    }
                    Key::Down if matches!(pilot, Pilot::Policy(..)) => {
                        speed = (speed / 1.5).max(0.5)
                    }
                    Key::R => {
                        restart(&mut env, &mut renderer, &mut pilot, seed)?;
                        finished_at = None;
                    }
                    Key::N => {
                        seed = seed.wrapping_add(1);
                        restart(&mut env, &mut renderer, &mut pilot, seed)?;
                        finished_at = None;
                    }
                    Key::C => {
                        if let Pilot::Human(a) = &mut pilot {
                            a[1] = 0.0;
                        }
                    }
                    _ => {}
                }
                dirty = true;
            }
            // A person steers continuously while the arrow keys are held.
            if let Pilot::Human(a) = &mut pilot {
                let turn = 0.5 * dt; // half a turn (π) per second of holding
                if window.is_key_down(Key::Left) {
                    a[0] += turn;
                }
                if window.is_key_down(Key::Right) {
                    a[0] -= turn;
                }
                if window.is_key_down(Key::Up) {
                    a[1] = (a[1] + turn).min(1.0);
                }
                if window.is_key_down(Key::Down) {
                    a[1] = (a[1] - turn).max(-1.0);
                }
                a[0] = (a[0] + 1.0).rem_euclid(2.0) - 1.0;
                dirty |= turn > 0.0;
            }
            let mut steps = 0;
            if !env.state().finished {
                if !paused {
                    budget += dt * speed;
                }
                if single_step {
                    budget = budget.max(1.0);
                }
                while budget >= 1.0 && steps < 100 && !env.state().finished {
                    budget -= 1.0;
                    steps += 1;
                    let action = match &mut pilot {
                        Pilot::Policy(_, policy) => policy.act_in(&env),
                        Pilot::Human(a) => *a,
                    };
                    let action = if action[0].is_finite() && action[1].is_finite() {
                        action
                    } else {
                        [0.0, 0.0]
                    };
                    env.step(action)?;
                    renderer.observe(&env);
                    if let Some(rec) = acmi.as_mut() {
                        rec.record(&env);
                    }
                }
                budget = budget.min(1.0);
                if env.state().finished {
                    finished_at = Some(Instant::now());
                    if let (Some(rec), Some(path)) = (&acmi, &live.acmi) {
                        rec.write(
                            std::fs::File::create(path)
                                .with_context(|| format!("creating {}", path.display()))?,
                        )?;
                    }
                }
            } else if let Some(at) = finished_at
                && live.auto_next
                && !paused
                && at.elapsed() > Duration::from_secs(3)
            {
                seed = seed.wrapping_add(1);
                restart(&mut env, &mut renderer, &mut pilot, seed)?;
                finished_at = None;
                steps = 1;
            }
            if steps > 0 || dirty {
                let notes = notes(&pilot, paused, speed, seed, env.state().finished);
                let frame = renderer.render_with_notes(&env, &notes);
                to_argb(&frame, &mut buffer);
                dirty = false;
            }
            window
                .update_with_buffer(&buffer, w, h)
                .map_err(|e| anyhow!("window update failed: {e}"))?;
            if live
                .exit_after
                .is_some_and(|s| started.elapsed().as_secs_f64() > s)
            {
                return Ok(());
            }
        }
        Ok(())
    }

    fn notes(pilot: &Pilot, paused: bool, speed: f64, seed: u64, finished: bool) -> Vec<String> {
        let state = if finished {
            "episode over"
        } else if paused {
            "PAUSED"
        } else {
            "running"
        };
        let mut notes = vec![format!("{state} · {speed:.1} steps/s · seed {seed}")];
        match pilot {
            Pilot::Policy(..) => notes.push(
                "space pause · . step · ↑/↓ or +/− speed · R restart · N next · Q quit".into(),
            ),
            Pilot::Human(a) => {
                notes.push(format!(
                    "command: heading φ = {:+.0}°, pitch θ = {:+.0}°",
                    a[0] * 180.0,
                    a[1] * 90.0
                ));
                notes.push("←/→ heading · ↑/↓ pitch · C level flight".into());
                notes.push("space pause · . step · +/− speed · R restart · N new · Q quit".into());
            }
        }
        notes
    }
}
