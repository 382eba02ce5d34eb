//! The command line: argument parsing and the glue that calls the library. Each subcommand lives
//! in its own file; this module only dispatches.
//!
//! Exit codes: 0 ok, 1 acceptance thresholds not met, 2 bad input or internal error.

mod calibrate;
mod check;
mod merge;
mod report;
mod sweep;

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
    /// Calibrate from measured data (e.g. `calibrate nine-point --points PAIRS.csv`).
    Calibrate(calibrate::CalibrateArgs),
    /// Sweep scenarios over a grid of `--set` values and seeds; exit 1 if an acceptance fails.
    Sweep(sweep::SweepArgs),
    /// Merge sweep shard directories into one result set.
    Merge(merge::MergeArgs),
    /// Write a sweep directory's self-contained HTML report.
    Report(report::ReportArgs),
}

/// Run the command line; returns the process exit code.
pub fn run(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        None => default_run(),
        Some(Command::Check(args)) => check::run(&args),
        Some(Command::Calibrate(args)) => calibrate::run(&args),
        Some(Command::Sweep(args)) => sweep::run(&args),
        Some(Command::Merge(args)) => merge::run(&args),
        Some(Command::Report(args)) => report::run(&args),
    }
}

/// What `celltwin` does with no arguments.
fn default_run() -> anyhow::Result<i32> {
    let scenario = celltwin::scenario::Scenario::default_embedded()?;
    println!("default scenario `{}`: {} cell, {} trials of {}", scenario.spec.name, format!("{:?}", scenario.spec.cell).to_lowercase(), scenario.spec.trials, scenario.spec.frames.join(", "));
    Ok(0)
}
