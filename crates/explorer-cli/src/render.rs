//! `explorer render`: play one episode and write it as an animated GIF (or one frame as a
//! PNG), optionally with a TacView ACMI replay beside it.

use anyhow::{Context, Result};
use clap::Args;
use explorer_game::{Env, ObsSpec, Policy, ResetOptions};
use explorer_render::{AcmiRecorder, GeoReference, GifWriter, Renderer, write_png};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::game_args::GameArgs;
use crate::policy_choice::PolicyChoice;
use crate::usage::usage;

/// Options of `explorer render`.
#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub game: GameArgs,
    /// Who flies: `random` (the paper's Random agent), `expert` (the scripted Expert) or
    /// a run directory of `explorer train`.
    #[arg(long, default_value = "random")]
    pub policy: PolicyChoice,
    /// Seed of the episode (the game's and the policy's generators).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file: `.gif` for the episode, `.png` for the frame at `--step`.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// GIF: draw every K-th step (the last step is always drawn).
    #[arg(long, default_value_t = 1, value_name = "K")]
    pub every: u32,
    /// GIF: frames per second.
    #[arg(long, default_value_t = 10.0, value_name = "F")]
    pub fps: f64,
    /// PNG: the step to draw (0 = the reset state; past the end, the last step).
    #[arg(long, value_name = "N")]
    pub step: Option<u32>,
    /// Also write a TacView ACMI 2.2 replay of the episode.
    #[arg(long, value_name = "FILE")]
    pub acmi: Option<PathBuf>,
}

/// Output kinds.
enum Output {
    Gif,
    Png,
}

/// Run `explorer render`.
pub fn run(args: RenderArgs) -> Result<()> {
    let kind = check_args(&args)?;
    let resolved = args
        .policy
        .resolve(args.game.config(ObsSpec::paper()), args.seed)?;
    let mut policy = resolved.policy;
    let mut env = Env::new(&resolved.game)?;
    env.reset(ResetOptions::seeded(args.seed))?;
    let mut acmi = args.acmi.as_ref().map(|_| {
        AcmiRecorder::new(
            GeoReference::default(),
            format!(
                "Explorer level {} · {} · seed {} · policy {}",
                resolved.game.level,
                resolved.game.reward,
                args.seed,
                args.policy.name()
            ),
        )
    });
    let mut renderer = Renderer::new();
    let start = Instant::now();
    let (frames, render_s) = match kind {
        Output::Gif => gif(
            &args,
            &mut env,
            policy.as_mut(),
            &mut renderer,
            acmi.as_mut(),
        )?,
        Output::Png => png(
            &args,
            &mut env,
            policy.as_mut(),
            &mut renderer,
            acmi.as_mut(),
        )?,
    };
    let total_s = start.elapsed().as_secs_f64();
    if let (Some(rec), Some(path)) = (&acmi, &args.acmi) {
        write_acmi(rec, path)?;
    }
    let size = std::fs::metadata(&args.out).map(|m| m.len()).unwrap_or(0);
    let s = env.state();
    eprintln!(
        "{}: {frames} frame(s), {:.0} KB, step {} / {}{} — {:.2} s ({:.1} ms per frame drawn)",
        args.out.display(),
        size as f64 / 1024.0,
        s.step,
        env.settings().max_steps,
        s.outcome
            .map(|o| format!(", outcome {o}"))
            .unwrap_or_default(),
        total_s,
        render_s * 1000.0 / frames.max(1) as f64,
    );
    Ok(())
}

/// Checks the options before the episode is played: the output kind from `--out`'s
/// extension, `--every`, `--fps`, and `--step` only with a PNG (errors exit 2). Returns the
/// output kind.
fn check_args(args: &RenderArgs) -> Result<Output> {
    let kind = match args.out.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("gif") => Output::Gif,
        Some(e) if e.eq_ignore_ascii_case("png") => Output::Png,
        _ => {
            return Err(usage(format!(
                "--out {}: the file name must end in .gif (an episode) or .png (one frame)",
                args.out.display()
            )));
        }
    };
    if args.every == 0 {
        return Err(usage("--every must be at least 1"));
    }
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 50.0) {
        return Err(usage("--fps must be a number in (0, 50]"));
    }
    if args.step.is_some() && matches!(kind, Output::Gif) {
        return Err(usage(
            "--step chooses the frame of a .png; for a .gif use --every",
        ));
    }
    Ok(kind)
}

/// Writes the recorded TacView replay `rec` to the file `path`.
fn write_acmi(rec: &AcmiRecorder, path: &Path) -> Result<()> {
    let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
    let mut out = BufWriter::new(file);
    rec.write(&mut out)
        .with_context(|| format!("writing {}", path.display()))?;
    std::io::Write::flush(&mut out).with_context(|| format!("writing {}", path.display()))
}

/// One step of `policy`; returns whether the episode ended.
pub fn step(env: &mut Env, policy: &mut dyn Policy) -> Result<bool> {
    let action = policy.act_in(env);
    let action = if action[0].is_finite() && action[1].is_finite() {
        action
    } else {
        [0.0, 0.0]
    };
    let t = env.step(action)?;
    Ok(t.terminated || t.truncated)
}

fn finish_episode(env: &mut Env, policy: &mut dyn Policy, each: &mut dyn FnMut(&Env)) {
    while !env.state().finished {
        if step(env, policy).is_err() {
            break;
        }
        each(env);
    }
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    Ok(BufWriter::new(
        File::create(path).with_context(|| format!("creating {}", path.display()))?,
    ))
}

/// Frames written and seconds spent drawing them.
fn gif(
    args: &RenderArgs,
    env: &mut Env,
    policy: &mut dyn Policy,
    renderer: &mut Renderer,
    mut acmi: Option<&mut AcmiRecorder>,
) -> Result<(usize, f64)> {
    let mut writer = GifWriter::new(
        create(&args.out)?,
        explorer_render::FRAME_WIDTH,
        explorer_render::FRAME_HEIGHT,
        args.fps,
    );
    let mut drawing = 0.0;
    let mut draw = |renderer: &mut Renderer, env: &Env, writer: &mut GifWriter<_>, hold: bool| {
        let t = Instant::now();
        let frame = renderer.render(env);
        drawing += t.elapsed().as_secs_f64();
        if hold {
            // Hold the final frame for two seconds.
            writer.push_with_delay(&frame, 200)
        } else {
            writer.push(&frame)
        }
    };
    if let Some(rec) = acmi.as_deref_mut() {
        rec.record(env);
    }
    draw(renderer, env, &mut writer, false)?;
    loop {
        let done = step(env, policy)?;
        renderer.observe(env);
        if let Some(rec) = acmi.as_deref_mut() {
            rec.record(env);
        }
        if done {
            draw(renderer, env, &mut writer, true)?;
            break;
        }
        if env.state().step.is_multiple_of(args.every) {
            draw(renderer, env, &mut writer, false)?;
        }
    }
    let frames = writer.frames();
    let mut out = writer
        .finish()
        .with_context(|| format!("writing {}", args.out.display()))?;
    std::io::Write::flush(&mut out).with_context(|| format!("writing {}", args.out.display()))?;
    Ok((frames, drawing))
}

fn png(
    args: &RenderArgs,
    env: &mut Env,
    policy: &mut dyn Policy,
    renderer: &mut Renderer,
    mut acmi: Option<&mut AcmiRecorder>,
) -> Result<(usize, f64)> {
    let target = args.step.unwrap_or(0);
    if let Some(rec) = acmi.as_deref_mut() {
        rec.record(env);
    }
    renderer.observe(env);
    while env.state().step < target && !env.state().finished {
        step(env, policy)?;
        renderer.observe(env);
        if let Some(rec) = acmi.as_deref_mut() {
            rec.record(env);
        }
    }
    if env.state().step < target {
        eprintln!(
            "note: the episode ended at step {}, before --step {target}; drawing its last step",
            env.state().step
        );
    }
    let t = Instant::now();
    let frame = renderer.render(env);
    let drawing = t.elapsed().as_secs_f64();
    let mut out = create(&args.out)?;
    write_png(&mut out, &frame).with_context(|| format!("writing {}", args.out.display()))?;
    std::io::Write::flush(&mut out).with_context(|| format!("writing {}", args.out.display()))?;
    if let Some(rec) = acmi {
        // The replay covers the whole episode, not only up to the drawn step.
        finish_episode(env, policy, &mut |e| rec.record(e));
    }
    Ok((1, drawing))
}
