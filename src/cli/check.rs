//! `celltwin check FILE`: validate a frame model (TOML or a DXF drawing) or a scenario.

use std::path::PathBuf;

use celltwin::scenario::Scenario;
use celltwin::scenario::dxf::DEFAULT_DXF_THICKNESS_MM;

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// A frame-model or scenario TOML file, or a DXF drawing.
    pub file: PathBuf,
    /// A layer of the DXF drawing that is the part (repeatable; default: every layer).
    #[arg(long = "layer", value_name = "NAME")]
    pub layers: Vec<String>,
}

/// Validate the file: a scenario if it is TOML with a `cell` key, else a frame model.
pub fn run(args: &CheckArgs) -> anyhow::Result<i32> {
    let drawing = args.file.extension().is_some_and(|e| e.eq_ignore_ascii_case("dxf"));
    let text = if drawing { String::new() } else { std::fs::read_to_string(&args.file).unwrap_or_default() };
    let is_scenario = text.lines().any(|l| l.trim_start().starts_with("cell"));
    if is_scenario {
        anyhow::ensure!(args.layers.is_empty(), "{}: --layer applies to a DXF drawing, not a scenario", args.file.display());
        let s = Scenario::load(&args.file)?;
        println!("{}: scenario `{}` is valid ({} frame models, {} trials)", args.file.display(), s.spec.name, s.frames.len(), s.spec.trials);
    } else {
        let m = super::analyze::load_frame(&args.file, DEFAULT_DXF_THICKNESS_MM, &args.layers)?;
        println!(
            "{}: frame model `{}` is valid ({} holes, {:.1} g, perimeter {:.2} mm)",
            args.file.display(),
            m.name,
            m.holes.len(),
            m.mass_kg() * 1e3,
            m.perimeter_m() * 1e3
        );
    }
    Ok(0)
}
