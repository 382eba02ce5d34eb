//! `celltwin check FILE`: validate a frame model or a scenario, and refuse a frame model that
//! the cell could not tell from itself turned by 180° (its outline and holes alike turned).

use std::path::PathBuf;

use celltwin::control::changeover::check_turn_distinct;
use celltwin::scenario::{FrameModel, Scenario};

/// Arguments of `check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// A frame-model or scenario TOML file.
    pub file: PathBuf,
}

/// Validate the file: a scenario if it has a `cell` key, else a frame model.
pub fn run(args: &CheckArgs) -> anyhow::Result<i32> {
    let text = std::fs::read_to_string(&args.file).unwrap_or_default();
    let is_scenario = text.lines().any(|l| l.trim_start().starts_with("cell"));
    if is_scenario {
        let s = Scenario::load(&args.file)?;
        for m in &s.frames {
            check_turn_distinct(m, s.spec.cameras.online.mm_per_px())?;
        }
        println!("{}: scenario `{}` is valid ({} frame models, {} trials)", args.file.display(), s.spec.name, s.frames.len(), s.spec.trials);
    } else {
        let m = FrameModel::load(&args.file)?;
        check_turn_distinct(&m, Scenario::default_embedded()?.spec.cameras.online.mm_per_px())?;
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
