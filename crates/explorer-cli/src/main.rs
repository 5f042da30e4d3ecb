//! `explorer`: the command line of the Explorer project. Thin glue over the library
//! crates: every subcommand validates its options into resolved settings, then runs.
//!
//! Exit codes: 0 success, 1 a failure while running, 2 a bad command line or bad input
//! (an option, an action file, an initial state).

mod baseline;
mod bench;
mod bench_learn;
mod eval;
mod experiment;
mod files;
mod game_args;
mod grid;
mod grid_arena;
mod plot;
mod policy_choice;
mod rates_report;
mod recipe;
mod render;
mod report;
mod rollout;
mod settings;
mod train;
mod usage;
mod watch;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Explorer: a 3D target-search game for deep reinforcement learning.
#[derive(Parser, Debug)]
#[command(name = "explorer", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Replay actions from an explicit initial state and print one JSON object per step.
    Rollout(rollout::RolloutArgs),
    /// Play the paper's Random agent (or the scripted Expert) and report WR, TR, MAR, BHA.
    Baseline(baseline::BaselineArgs),
    /// Measure throughput.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Measure the learners' throughput (updates/s, GFLOP/s, training steps/s).
    BenchLearn(bench_learn::BenchLearnArgs),
    /// Train a learner: DDPG, PPO (KL), PPO (CLIP), A3C, SAC or TD3 (metrics, checkpoints, --resume).
    Train(train::TrainArgs),
    /// Evaluate a training run's frozen policy on fresh episodes.
    Eval(eval::EvalArgs),
    /// List a learner's settings for `--set`: type and range, value in a preset, what each does.
    Settings(settings::SettingsArgs),
    /// Run the paper's protocol (§5.3) over levels × rewards × algorithms × seeds.
    Experiment(experiment::ExperimentArgs),
    /// Write Table 3 and Figures 7–8 of an experiment folder.
    Report(report::ReportArgs),
    /// Draw the training curves of several runs in one picture (seeds as a mean and a band).
    Plot(plot::PlotArgs),
    /// Draw an episode as an animated GIF (or one frame as a PNG), like the paper's Figure 1a.
    Render(render::RenderArgs),
    /// Watch a policy's episodes live in a window (space pause, . step, ↑/↓ speed, R restart).
    Watch(watch::WatchArgs),
    /// Fly the UCAV yourself: ←/→ set the heading, ↑/↓ the pitch.
    Play(watch::PlayArgs),
    /// The grid-cell network (§3.2): train, evaluate, draw rate maps.
    #[command(subcommand)]
    Grid(grid::GridCommand),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Rollout(args) => rollout::run(args),
        Command::Baseline(args) => baseline::run(args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::BenchLearn(args) => bench_learn::run(args),
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Settings(args) => settings::run(args),
        Command::Experiment(args) => experiment::run(args),
        Command::Report(args) => report::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Render(args) => render::run(args),
        Command::Watch(args) => watch::watch(args),
        Command::Play(args) => watch::play(args),
        Command::Grid(cmd) => grid::run(cmd),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => usage::report(err),
    }
}
