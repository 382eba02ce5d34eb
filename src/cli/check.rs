//! `celltwin check FILE [--scenario S]`: validate a frame model or a scenario; with a scenario, a
//! frame model is also checked against that cell before any trial (fit before physics).

use std::path::PathBuf;

use celltwin::fit::{self, FitReport, Severity};
use celltwin::scenario::{FrameModel, Scenario};

use super::run::LocateArg;

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// A frame-model (TOML or DXF) or scenario TOML file.
    pub file: PathBuf,
    /// Check the frame model against this scenario's cell: the pocket over the placement play, the
    /// fixture, the cameras' views, the cups' holding force, the plan's cup angle and clearance
    /// (exit 1 when it does not fit).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// The online locate the view must serve: `outline` (the whole outline in view) or
    /// `template` (the corner region).
    #[arg(long, value_enum, default_value = "outline")]
    pub locate: LocateArg,
}

/// Validate the file: a scenario if it has a `cell` key, else a frame model.
pub fn run(args: &CheckArgs) -> anyhow::Result<i32> {
    let text = std::fs::read_to_string(&args.file).unwrap_or_default();
    let is_scenario = text.lines().any(|l| l.trim_start().starts_with("cell"));
    if is_scenario {
        anyhow::ensure!(args.scenario.is_none(), "{}: --scenario checks a frame model against a cell; this file is a scenario", args.file.display());
        let s = Scenario::load(&args.file)?;
        println!("{}: scenario `{}` is valid ({} frame models, {} trials)", args.file.display(), s.spec.name, s.frames.len(), s.spec.trials);
        return Ok(0);
    }
    let m = FrameModel::load(&args.file)?;
    println!(
        "{}: frame model `{}` is valid ({} holes, {:.1} g, perimeter {:.2} mm)",
        args.file.display(),
        m.name,
        m.holes.len(),
        m.mass_kg() * 1e3,
        m.perimeter_m() * 1e3
    );
    let Some(path) = &args.scenario else { return Ok(0) };
    let scenario = Scenario::load(path)?;
    let plan = fit::nominal_plan(&scenario.spec, &m)?;
    let report = fit::check(&scenario.spec, &m, &plan, args.locate.method());
    print_fit(&report, &path.display().to_string());
    Ok(if report.fits() { 0 } else { 1 })
}

/// Print a fit report, one check a line, and its verdict.
pub fn print_fit(report: &FitReport, cell: &str) {
    for c in &report.checks {
        let mark = match c.severity {
            Severity::Fits => "fits  ",
            Severity::Note => "note  ",
            Severity::Misfit => "MISFIT",
        };
        println!("  {mark} {:<13} {}", c.aspect.name(), c.message);
    }
    let misfits = report.misfits().count();
    if misfits == 0 {
        println!("`{}` fits the cell of {cell}", report.model);
    } else {
        println!("`{}` does NOT fit the cell of {cell}: {misfits} misfit(s)", report.model);
    }
}
