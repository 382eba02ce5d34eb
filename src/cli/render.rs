//! `celltwin render SCENARIO --out DIR`: write a scenario's camera views as PNG.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use celltwin::render::{Antialiasing, CellMeshes, Renderer, cell_views};
use celltwin::scenario::Scenario;

/// Arguments of `render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// A scenario TOML file.
    pub scenario: PathBuf,
    /// Directory the PNGs go to (created if missing).
    #[arg(long, default_value = "renders")]
    pub out: PathBuf,
}

/// Load the scenario and write its views.
pub fn run(args: &RenderArgs) -> anyhow::Result<i32> {
    let scenario = Scenario::load(&args.scenario)?;
    write_views(&scenario, &args.out)?;
    Ok(0)
}

/// Render the scenario's camera views with its seed into `out` as `NAME.png`, printing each file.
pub fn write_views(scenario: &Scenario, out: &Path) -> anyhow::Result<()> {
    let start = Instant::now();
    let renderer = Renderer::new(Antialiasing::from_settings(&scenario.spec.render))?;
    let meshes = CellMeshes::upload(&renderer, scenario)?;
    let views = cell_views(scenario, &renderer, &meshes, scenario.spec.seed)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let aa = renderer.antialiasing();
    println!(
        "rendered `{}` on {} ({}) in {:.0} ms:",
        scenario.spec.name,
        renderer.adapter_description(),
        aa,
        start.elapsed().as_secs_f64() * 1e3
    );
    for (name, frame) in &views {
        let path = out.join(format!("{name}.png"));
        frame.image.save(&path).with_context(|| format!("cannot write {}", path.display()))?;
        println!("  {} ({}×{})", path.display(), frame.image.width(), frame.image.height());
    }
    Ok(())
}
