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

    /// Opens the window and plays `live`'s episodes in it until the window is closed, Q is
    /// pressed or `--exit-after` has passed.
    fn run(live: Live, pilot: Pilot) -> Result<()> {
        if !(live.fps.is_finite() && live.fps > 0.0) {
            return Err(usage("--fps must be a positive number"));
        }
        let (w, h) = (FRAME_WIDTH as usize, FRAME_HEIGHT as usize);
        let mut window = Window::new(&live.title, w, h, WindowOptions::default())
            .map_err(|e| anyhow!("cannot open a window ({e}); `explorer watch` and `explorer play` need an X11 display (DISPLAY), e.g. a desktop or Xvfb"))?;
        window.set_target_fps(60);

        let mut session = Session::new(&live, pilot)?;
        let mut buffer = Vec::with_capacity(w * h);
        let started = Instant::now();
        session.restart()?;
        session.record();
        let mut last = Instant::now();

        while window.is_open() {
            // Also records the first state of an episode after a restart (once per step).
            session.record();
            let dt = last.elapsed().as_secs_f64().min(0.25);
            last = Instant::now();
            let single_step = match session.press_keys(&window)? {
                Keys::Quit => return Ok(()),
                Keys::Go { single_step } => single_step,
            };
            session.steer(&window, dt);
            let steps = session.advance(dt, single_step)?;
            if steps > 0 || session.dirty {
                session.draw(&mut buffer);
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

    /// What the keys pressed since the last frame ask of the window's loop.
    enum Keys {
        /// Close the window (Escape or Q).
        Quit,
        /// Go on; with `single_step`, play one game step even when paused.
        Go { single_step: bool },
    }

    /// The game of a live session and the state of its window: speed, pause, the step budget
    /// and whether the frame must be drawn again.
    struct Session<'a> {
        live: &'a Live,
        pilot: Pilot,
        env: Env,
        renderer: Renderer,
        /// The TacView replay being recorded (with `--acmi`).
        acmi: Option<AcmiRecorder>,
        /// The seed of the episode being played.
        seed: u64,
        /// Game steps per second.
        speed: f64,
        paused: bool,
        /// Game steps owed to the clock (at most one is carried over between frames).
        budget: f64,
        /// When the episode ended, if it has.
        finished_at: Option<Instant>,
        /// The frame shows an older state or older notes.
        dirty: bool,
    }

    impl<'a> Session<'a> {
        /// A session of `live`'s game flown by `pilot`, before its first episode starts.
        fn new(live: &'a Live, pilot: Pilot) -> Result<Self> {
            Ok(Session {
                env: Env::new(&live.game)?,
                seed: live.seed,
                renderer: Renderer::new(),
                acmi: live
                    .acmi
                    .as_ref()
                    .map(|_| AcmiRecorder::new(GeoReference::default(), live.title.clone())),
                speed: live.fps,
                paused: false,
                budget: 0.0,
                finished_at: None,
                dirty: true,
                live,
                pilot,
            })
        }

        /// Starts the episode of the current seed again: the game, the renderer's trail and
        /// the pilot (a policy is built afresh for the seed; a person starts level, straight
        /// ahead).
        fn restart(&mut self) -> Result<()> {
            self.env.reset(ResetOptions::seeded(self.seed))?;
            self.renderer.reset();
            match &mut self.pilot {
                Pilot::Policy(choice, policy) => {
                    *policy = choice.resolve(self.live.game.clone(), self.seed)?.policy
                }
                Pilot::Human(action) => *action = current_action(&self.env),
            }
            self.finished_at = None;
            Ok(())
        }

        /// Records the game's state in the TacView replay (with `--acmi`).
        fn record(&mut self) {
            if let Some(rec) = self.acmi.as_mut() {
                rec.record(&self.env);
            }
        }

        /// Acts on the keys pressed since the last frame, in order: pause, single step,
        /// speed, restart, next episode, level flight; Escape or Q quits at once.
        fn press_keys(&mut self, window: &Window) -> Result<Keys> {
            let mut single_step = false;
            for key in window.get_keys_pressed(KeyRepeat::No) {
                let by_policy = matches!(self.pilot, Pilot::Policy(..));
                match key {
                    Key::Escape | Key::Q => return Ok(Keys::Quit),
                    Key::Space | Key::P => self.paused = !self.paused,
                    Key::Period | Key::S => single_step = true,
                    Key::Equal | Key::NumPadPlus | Key::PageUp => {
                        self.speed = (self.speed * 1.5).min(500.0)
                    }
                    Key::Minus | Key::NumPadMinus | Key::PageDown => {
                        self.speed = (self.speed / 1.5).max(0.5)
                    }
                    Key::Up if by_policy => self.speed = (self.speed * 1.5).min(500.0),
                    Key::Down if by_policy => self.speed = (self.speed / 1.5).max(0.5),
                    Key::R => self.restart()?,
                    Key::N => {
                        self.seed = self.seed.wrapping_add(1);
                        self.restart()?;
                    }
                    Key::C => {
                        if let Pilot::Human(a) = &mut self.pilot {
                            a[1] = 0.0;
                        }
                    }
                    _ => {}
                }
                self.dirty = true;
            }
            Ok(Keys::Go { single_step })
        }

        /// A person steers continuously while the arrow keys are held (`dt` seconds since
        /// the last frame).
        fn steer(&mut self, window: &Window, dt: f64) {
            if let Pilot::Human(a) = &mut self.pilot {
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
                self.dirty |= turn > 0.0;
            }
        }

        /// Plays the game steps that `dt` seconds at the session's speed owe (at most 100 a
        /// frame; one with `single_step`), writing the replay when the episode ends; an ended
        /// episode is followed by the next seed's after 3 s when the session says so.
        /// Returns how many steps changed the game (a new episode counts as one).
        fn advance(&mut self, dt: f64, single_step: bool) -> Result<u32> {
            let mut steps = 0;
            if !self.env.state().finished {
                if !self.paused {
                    self.budget += dt * self.speed;
                }
                if single_step {
                    self.budget = self.budget.max(1.0);
                }
                while self.budget >= 1.0 && steps < 100 && !self.env.state().finished {
                    self.budget -= 1.0;
                    steps += 1;
                    self.step()?;
                }
                self.budget = self.budget.min(1.0);
                if self.env.state().finished {
                    self.finished_at = Some(Instant::now());
                    if let (Some(rec), Some(path)) = (&self.acmi, &self.live.acmi) {
                        rec.write(
                            std::fs::File::create(path)
                                .with_context(|| format!("creating {}", path.display()))?,
                        )?;
                    }
                }
            } else if let Some(at) = self.finished_at
                && self.live.auto_next
                && !self.paused
                && at.elapsed() > Duration::from_secs(3)
            {
                self.seed = self.seed.wrapping_add(1);
                self.restart()?;
                steps = 1;
            }
            Ok(steps)
        }

        /// Plays one game step with the pilot's action (a non-finite one flies straight:
        /// `[0, 0]`), then shows and records it.
        fn step(&mut self) -> Result<()> {
            let action = match &mut self.pilot {
                Pilot::Policy(_, policy) => policy.act_in(&self.env),
                Pilot::Human(a) => *a,
            };
            let action = if action[0].is_finite() && action[1].is_finite() {
                action
            } else {
                [0.0, 0.0]
            };
            self.env.step(action)?;
            self.renderer.observe(&self.env);
            self.record();
            Ok(())
        }

        /// Draws the game and its notes into the window's `buffer`.
        fn draw(&mut self, buffer: &mut Vec<u32>) {
            let notes = notes(
                &self.pilot,
                self.paused,
                self.speed,
                self.seed,
                self.env.state().finished,
            );
            let frame = self.renderer.render_with_notes(&self.env, &notes);
            to_argb(&frame, buffer);
            self.dirty = false;
        }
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
