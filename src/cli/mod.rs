//! The command line: argument parsing and the glue that calls the library. Each subcommand lives
//! in its own file; this module only dispatches.
//!
//! Exit codes: 0 ok, 1 acceptance thresholds not met, 2 bad input or internal error.

mod analyze;
mod calibrate;
mod check;
mod kin;
mod locate;
mod merge;
mod progress;
mod render;
mod report;
mod run;
mod run_ur5;
mod sweep;
mod validate;

use clap::{Parser, Subcommand};

/// Exit code for bad input or an internal error.
pub const EXIT_ERROR: i32 = 2;

/// celltwin: validate a phone-frame model in a simulated vision-guided pick cell.
#[derive(Debug, Parser)]
#[command(name = "celltwin", version, about, long_about = None)]
pub struct Cli {
    /// What to do; with none, the default embedded scenario runs.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate a frame model or a scenario file; exit 0 if it is good, 2 with the problem if not.
    Check(check::CheckArgs),
    /// Offline measurement of a frame photo: outer rectangle, holes, timing (JSON with --json).
    Analyze(analyze::AnalyzeArgs),
    /// Online location of a frame by edge template matching: mark point p4 and angle θ.
    Locate(locate::LocateArgs),
    /// Calibrate from measured data (e.g. `calibrate nine-point --points PAIRS.csv`).
    Calibrate(calibrate::CalibrateArgs),
    /// The UR5's nominal kinematics: `kin fk Q1..Q6` (degrees) or `kin ik X Y Z RX RY RZ` (mm,
    /// degrees; R = Rz·Ry·Rx); exit 1 if the pose is out of reach.
    Kin(kin::KinArgs),
    /// Render a scenario's camera views as PNG files.
    Render(render::RenderArgs),
    /// Run a scenario's trials in the closed loop and report (exit 1 if acceptance is not met).
    Run(run::RunArgs),
    /// Sweep scenarios over a grid of `--set` values and seeds; exit 1 if an acceptance fails.
    Sweep(sweep::SweepArgs),
    /// Merge sweep shard directories into one result set.
    Merge(merge::MergeArgs),
    /// Write a sweep directory's self-contained HTML report.
    Report(report::ReportArgs),
    /// The changeover verdict for a new frame model: fit, changeover, N closed-loop trials and
    /// an HTML verdict (exit 0 go, 1 no-go, 2 bad input).
    Validate(validate::ValidateArgs),
}

/// Run the command line; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        None => default_run(),
        Some(Command::Check(args)) => check::run(&args),
        Some(Command::Analyze(args)) => analyze::run(&args),
        Some(Command::Locate(args)) => locate::run(&args),
        Some(Command::Calibrate(args)) => calibrate::run(&args),
        Some(Command::Kin(args)) => kin::run(&args),
        Some(Command::Render(args)) => render::run(&args),
        Some(Command::Run(args)) => run::run(&args),
        Some(Command::Sweep(args)) => sweep::run(&args),
        Some(Command::Merge(args)) => merge::run(&args),
        Some(Command::Report(args)) => report::run(&args),
        Some(Command::Validate(args)) => validate::run(&args),
    }
}

/// Where the default run writes its outputs.
const DEFAULT_OUT: &str = "out/default";

/// What `celltwin` does with no arguments: run the embedded default scenario's trials in the
/// closed loop and print the summary.
fn default_run() -> anyhow::Result<i32> {
    let scenario = celltwin::scenario::Scenario::default_embedded()?;
    let s = &scenario.spec;
    println!("default scenario `{}`: {:?} cell, {} trials of {}", s.name, s.cell, s.trials, s.frames.join(", "));
    let out = std::path::Path::new(DEFAULT_OUT);
    let summary = run::run_scenario(&scenario, Default::default(), out, false, 0)?;
    run::print_table(&summary, out);
    println!("renders of the failed trials (and a few successes) are in {DEFAULT_OUT}/renders/");
    Ok(if summary.acceptance.met { 0 } else { 1 })
}
