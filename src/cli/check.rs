//! `celltwin check FILE [--scenario S]`: validate a frame model (TOML or a DXF drawing) or a
//! scenario, and refuse a frame model that the cell could not tell from itself turned by 180°
//! (its outline and holes alike turned); with a scenario, a frame model is also checked against
//! that cell before any trial (fit before physics).

use std::path::PathBuf;

use celltwin::control::changeover::check_turn_distinct;
use celltwin::fit::{self, FitCheck, FitReport, Severity};
use celltwin::scenario::Scenario;
use celltwin::scenario::dxf::DEFAULT_DXF_THICKNESS_MM;

use super::run::LocateArg;

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// A frame-model or scenario TOML file, or a DXF drawing.
    pub file: PathBuf,
    /// A layer of the DXF drawing that is the part (repeatable; default: every layer).
    #[arg(long = "layer", value_name = "NAME")]
    pub layers: Vec<String>,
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

/// Validate the file: a scenario if it is TOML with a `cell` key, else a frame model.
pub fn run(args: &CheckArgs) -> anyhow::Result<i32> {
    let drawing = args.file.extension().is_some_and(|e| e.eq_ignore_ascii_case("dxf"));
    let text = if drawing { String::new() } else { std::fs::read_to_string(&args.file).unwrap_or_default() };
    let is_scenario = text.lines().any(|l| l.trim_start().starts_with("cell"));
    if is_scenario {
        anyhow::ensure!(args.layers.is_empty(), "{}: --layer applies to a DXF drawing, not a scenario", args.file.display());
        anyhow::ensure!(args.scenario.is_none(), "{}: --scenario checks a frame model against a cell; this file is a scenario", args.file.display());
        let s = Scenario::load(&args.file)?;
        for m in &s.frames {
            check_turn_distinct(m, s.spec.cameras.online.mm_per_px())?;
        }
        println!("{}: scenario `{}` is valid ({} frame models, {} trials)", args.file.display(), s.spec.name, s.frames.len(), s.spec.trials);
        return Ok(0);
    }
    let m = super::analyze::load_frame(&args.file, DEFAULT_DXF_THICKNESS_MM, &args.layers)?;
    let scenario = match &args.scenario {
        Some(path) => Some(Scenario::load(path)?),
        None => None,
    };
    let online_mm_per_px = match &scenario {
        Some(s) => s.spec.cameras.online.mm_per_px(),
        None => Scenario::default_embedded()?.spec.cameras.online.mm_per_px(),
    };
    check_turn_distinct(&m, online_mm_per_px)?;
    println!(
        "{}: frame model `{}` is valid ({} holes, {:.1} g, perimeter {:.2} mm)",
        args.file.display(),
        m.name,
        m.holes.len(),
        m.mass_kg() * 1e3,
        m.perimeter_m() * 1e3
    );
    let (Some(scenario), Some(path)) = (scenario, &args.scenario) else { return Ok(0) };
    let plan = fit::nominal_plan(&scenario.spec, &m)?;
    let report = fit::check(&scenario.spec, &m, &plan, args.locate.method());
    print_fit(&report, &path.display().to_string(), &[]);
    Ok(if report.fits() { 0 } else { 1 })
}

/// Print a fit report, one check a line (but those in `shown`, already printed for another plan),
/// and its verdict.
pub fn print_fit(report: &FitReport, cell: &str, shown: &[FitCheck]) {
    for c in report.checks.iter().filter(|c| !shown.contains(c)) {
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
