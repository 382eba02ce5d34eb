//! `celltwin run SCENARIO [--trials N] [--seed S] [--out DIR] [--json]`: run a scenario's trials
//! in the closed loop, write `summary.json`, `trials.jsonl` (appended and flushed per trial) and
//! PNGs of the failed trials' online frames (and a few successes) under DIR/renders/, and print
//! the summary. Exit 1 if the acceptance thresholds are not met.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use celltwin::metrics::{Stats, Summary, summarise};
use celltwin::scenario::{CellKind, Scenario, TrackingStrategy};
use celltwin::control::{Compensation, LocateMethod};
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin, overlay};

use super::progress::TrialProgress;

/// Successful trials drawn for comparison with the failures.
const SUCCESS_RENDERS: usize = 3;

/// Arguments of `run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The scenario file (default: the embedded default scenario).
    pub scenario: Option<PathBuf>,
    /// Number of trials (default: the scenario's).
    #[arg(long)]
    pub trials: Option<u32>,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// How the online frame is located: `outline` (the whole outline, as the offline stage
    /// measures it; the default) or `template` (seed 000's edge template at p4).
    #[arg(long, value_enum, default_value = "outline")]
    pub locate: LocateArg,
    /// TCP compensation: `vector` (rigid body) or `paper` (eqs. 16-17 with the sign rule).
    #[arg(long, value_enum, default_value = "vector")]
    pub compensation: CompensationArg,
    /// Also run the stability experiment (seed 000 Table 7) with this many offline photos per
    /// frame model, written to DIR/stability.json.
    #[arg(long, default_value_t = 0)]
    pub stability: usize,
    /// No progress (and no failed-trial notes) on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
    /// A UR5 conveyor scenario's tracking strategy instead of its `tracking.strategy`: `pid`
    /// (seed 001's PID chase) or `conveyor` (conveyor tracking on the belt encoder).
    #[arg(long, value_enum)]
    pub strategy: Option<StrategyArg>,
}

/// `--strategy` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum StrategyArg {
    /// Seed 001's PID chase.
    Pid,
    /// Conveyor tracking.
    Conveyor,
}

/// `--locate` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum LocateArg {
    /// Edge template matching at p4.
    Template,
    /// The whole outline.
    Outline,
}

impl LocateArg {
    /// The locate method this value names.
    pub fn method(self) -> LocateMethod {
        match self {
            LocateArg::Template => LocateMethod::Template,
            LocateArg::Outline => LocateMethod::Outline,
        }
    }
}

/// `--compensation` values.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum CompensationArg {
    /// Rigid-body vector form.
    Vector,
    /// Eqs. 16-17 with the paper's sign rule.
    Paper,
}

impl RunArgs {
    /// The pipeline options the flags select.
    pub fn options(&self) -> PipelineOptions {
        PipelineOptions {
            locate: self.locate.method(),
            compensation: match self.compensation {
                CompensationArg::Vector => Compensation::Vector,
                CompensationArg::Paper => Compensation::Paper,
            },
        }
    }
}

/// Run the trials and report; the exit code says whether the acceptance was met.
pub fn run(args: &RunArgs) -> anyhow::Result<i32> {
    let mut scenario = match &args.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::default_embedded()?,
    };
    if let Some(n) = args.trials {
        anyhow::ensure!(n > 0, "--trials must be at least 1");
        scenario.spec.trials = n;
    }
    if let Some(seed) = args.seed {
        scenario.spec.seed = seed;
    }
    if scenario.spec.cell == CellKind::Ur5 {
        let strategy = args.strategy.map(|s| match s {
            StrategyArg::Pid => TrackingStrategy::Pid,
            StrategyArg::Conveyor => TrackingStrategy::Conveyor,
        });
        let summary = super::run_ur5::run_ur5(&scenario, strategy, &args.out, args.quiet)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            super::run_ur5::print_table(&summary, &args.out);
        }
        return Ok(if summary.acceptance.met { 0 } else { 1 });
    }
    anyhow::ensure!(args.strategy.is_none(), "--strategy is for a UR5 scenario (cell = \"ur5\"); `{}` is a {:?} cell", scenario.spec.name, scenario.spec.cell);
    let summary = run_scenario(&scenario, args.options(), &args.out, args.quiet, args.stability)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print_table(&summary, &args.out);
    }
    Ok(if summary.acceptance.met { 0 } else { 1 })
}

/// Run every trial of `scenario`, writing the outputs under `out`, with progress on stderr unless
/// `quiet`. With `stability > 0`, the stability experiment (Table 7) runs too.
pub fn run_scenario(scenario: &Scenario, options: PipelineOptions, out: &Path, quiet: bool, stability: usize) -> anyhow::Result<Summary> {
    let started = Instant::now();
    let mut progress = TrialProgress::new("run", u64::from(scenario.spec.trials), quiet);
    let renders = out.join("renders");
    let twin = Twin::new(scenario, options)?;
    let setup_wall_s = started.elapsed().as_secs_f64();
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    fs::write(out.join("setup.json"), serde_json::to_string_pretty(&twin.setup_report())?).with_context(|| format!("cannot write {}", out.join("setup.json").display()))?;
    if stability > 0 {
        let rows = twin.offline_stability(stability)?;
        for r in &rows {
            progress.note(&format!("stability {}: mark point ({:.1}, {:.1}) px, edge point ({:.1}, {:.1}) px, d_offline {:.2} px", r.model, r.grip_px[0], r.grip_px[1], r.p4_px[0], r.p4_px[1], r.d_offline_px));
        }
        fs::write(out.join("stability.json"), serde_json::to_string_pretty(&rows)?).with_context(|| format!("cannot write {}", out.join("stability.json").display()))?;
    }
    let jsonl_path = out.join("trials.jsonl");
    let mut jsonl = BufWriter::new(File::create(&jsonl_path).with_context(|| format!("cannot create {}", jsonl_path.display()))?);
    let (mut records, mut walls) = (Vec::new(), Vec::new());
    let mut successes_drawn = 0;
    let mut successes = 0;
    for first in (0..u64::from(scenario.spec.trials)).step_by(scenario.spec.consecutive_loads.max(1) as usize) {
        for run in twin.run_group(first)? {
            let index = run.record.trial;
            serde_json::to_writer(&mut jsonl, &run.record)?;
            jsonl.write_all(b"\n")?;
            jsonl.flush()?;
            let success = run.record.outcome.class == OutcomeClass::Success;
            if let Some(capture) = &run.capture
                && (!success || successes_drawn < SUCCESS_RENDERS)
            {
                successes_drawn += usize::from(success);
                let name = format!("trial-{index:05}-{}.png", run.record.outcome.class.name());
                save_png(&overlay::annotate(capture, &run.record, &twin.setup, scenario, twin.model_of(index)), &renders.join(&name))?;
            }
            if !success {
                progress.note(&format!("trial {index} ({}): {} — {}", run.record.model, run.record.outcome.class.name(), run.record.outcome.cause));
            }
            successes += u64::from(success);
            records.push(run.record);
            walls.push(run.wall);
            progress.update(records.len() as u64, successes);
        }
    }
    progress.finish();
    let summary = summarise(&scenario.spec.name, &records, &walls, started.elapsed().as_secs_f64(), setup_wall_s, &scenario.spec.acceptance);
    fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?).with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    Ok(summary)
}

/// Write a PNG, creating its folder first (output folders exist only where something is written).
pub fn save_png(img: &image::RgbImage, path: &Path) -> anyhow::Result<()> {
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    img.save(path).with_context(|| format!("cannot write {}", path.display()))
}

fn row(name: &str, unit: &str, s: Option<Stats>) {
    match s {
        Some(s) => println!("  {name:<22} {:>9.4} {:>9.4} {:>9.4} {:>9.4} {:>9.4}  {unit}", s.max, s.mean, s.std, s.p95, s.p99),
        None => println!("  {name:<22} {:>9}", "—"),
    }
}

/// The summary as a table.
pub fn print_table(s: &Summary, out: &Path) {
    println!("scenario `{}`: {} trials, {} successes ({:.1} %)", s.scenario, s.trials, s.successes, 100.0 * s.success_rate);
    println!("  {:<22} {:>9} {:>9} {:>9} {:>9} {:>9}", "", "max|e|", "mean", "std", "p95|e|", "p99|e|");
    row("place error x", "mm", s.place_error_mm.x);
    row("place error y", "mm", s.place_error_mm.y);
    row("place error angle", "deg", s.place_error_deg);
    row("vision error x", "mm", s.vision_error_mm.x);
    row("vision error y", "mm", s.vision_error_mm.y);
    row("vision error angle", "deg", s.vision_error_deg);
    row("cycle time", "s (simulated)", s.cycle_time_s);
    for (model, g) in &s.groups {
        println!("  {model}: {}/{} placed in tolerance; max error x {:+.3} mm, y {:+.3} mm, angle {:+.3}°", g.successes, g.trials, g.max_error_x_mm, g.max_error_y_mm, g.max_error_deg);
    }
    for (class, n) in &s.failures {
        println!("  failures: {class}: {n}");
    }
    let w = &s.wall_per_trial.mean_per_trial;
    println!(
        "  wall per trial: {:.1} ms (physics {:.1}, render {:.1}, vision {:.1}, planning {:.2}); {:.1} trials/s; setup {:.2} s; total {:.2} s",
        w.total_s * 1e3,
        w.physics_s * 1e3,
        w.render_s * 1e3,
        w.vision_s * 1e3,
        w.planning_s * 1e3,
        s.wall_per_trial.trials_per_s,
        s.setup_wall_s,
        s.wall_s
    );
    println!("  acceptance: {}", if s.acceptance.met { "met".to_string() } else { format!("NOT met: {}", s.acceptance.missed.join("; ")) });
    println!("  outputs: {}/summary.json, trials.jsonl, setup.json, renders/", out.display());
}
