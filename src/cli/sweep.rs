//! `celltwin sweep SCENARIO...`: many trials over a grid of `--set` values × seeds × scenarios on
//! several threads, with progress, resumable output, summaries and JUnit for CI.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::Context;
use celltwin::sweep::{self, Axis, ClosedLoop, Plan, Progress, ScenarioSource, Shard, SweepOptions};

/// Arguments of `sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    /// Scenario files; the grid is expanded for each.
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Seed replicas per grid point: the point's `seed`, `seed + 1`, ...
    #[arg(long, default_value_t = 1)]
    pub seeds: u32,
    /// A swept scenario key by dotted path and its values (repeatable), e.g.
    /// `--set placement.angle_deg=2,5,10`.
    #[arg(long = "set", value_name = "KEY=V1,V2,...")]
    pub set: Vec<String>,
    /// Worker threads (default: the number of CPUs).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// The output directory.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Keep the trials already in DIR/trials.jsonl and run the others.
    #[arg(long)]
    pub resume: bool,
    /// Run only the K-th (1-based) of N disjoint slices of the trials.
    #[arg(long, value_name = "K/N", conflicts_with = "shard_from_env")]
    pub shard: Option<String>,
    /// Take the shard from a Kubernetes Indexed Job (`JOB_COMPLETION_INDEX`, count in
    /// `CELLTWIN_SHARD_COUNT`) or a Slurm job array (`SLURM_ARRAY_TASK_ID`/`_COUNT`).
    #[arg(long)]
    pub shard_from_env: bool,
    /// Write JUnit XML (one test case per scenario × grid point) to FILE.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
}

/// Plan the grid, run this shard's trials, summarise; exit 1 when an acceptance is not met.
pub fn run(args: &SweepArgs) -> anyhow::Result<i32> {
    let sources = args.scenarios.iter().map(|p| ScenarioSource::read(p)).collect::<Result<Vec<_>, _>>()?;
    let axes = args.set.iter().map(|s| s.parse::<Axis>()).collect::<Result<Vec<_>, _>>()?;
    let plan = Plan::new(sources, axes, args.seeds)?;
    let shard = match (&args.shard, args.shard_from_env) {
        (Some(s), _) => s.parse()?,
        (None, true) => Shard::from_env(|k| std::env::var(k).ok())?,
        (None, false) => Shard::ALL,
    };
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    anyhow::ensure!(jobs >= 1, "--jobs must be at least 1");
    eprintln!("sweep: {} grid points × {} seed(s): {} trials; shard {shard}; {jobs} thread(s) → {}", plan.points.len(), plan.seeds, plan.trial_count(), args.out.display());
    let mut display = ProgressDisplay::new();
    let stats = sweep::run(&plan, &ClosedLoop::default(), &args.out, &SweepOptions { jobs, shard, resume: args.resume }, &mut |p| display.show(p))
        .with_context(|| format!("the sweep stopped; the finished trials are in {}, `--resume` continues", args.out.display()))?;
    display.finish();
    let secs = stats.wall.as_secs_f64();
    println!("{} trials in {secs:.2} s ({:.1} trials/s){}", stats.ran, stats.ran as f64 / secs.max(1e-9), if stats.resumed > 0 { format!(", {} resumed", stats.resumed) } else { String::new() });
    finish(&args.out, args.junit.as_deref())
}

/// Write the summaries (and JUnit), print the per point table; 1 when an acceptance is not met.
pub fn finish(dir: &Path, junit: Option<&Path>) -> anyhow::Result<i32> {
    let summary = sweep::write_summary(dir)?;
    if let Some(path) = junit {
        std::fs::write(path, sweep::junit_xml(&summary)).with_context(|| format!("{}: cannot write the JUnit XML", path.display()))?;
    }
    println!("{:>5}  {:<12} {:>7} {:>8}  set / acceptance", "point", "scenario", "trials", "success");
    for p in &summary.points {
        let verdict = if p.accepted { "ok".to_string() } else { format!("NOT MET: {}", p.problems.join("; ")) };
        println!("{:>5}  {:<12} {:>7} {:>7.1}%  {}  {verdict}", p.point, p.scenario, p.trials, 100.0 * p.success_rate, p.label());
    }
    if !summary.complete() {
        println!("note: {} of {} planned trials are here (a shard, or an interrupted sweep)", summary.trials, summary.planned);
    }
    println!("results in {}", dir.display());
    Ok(if summary.accepted { 0 } else { 1 })
}

/// Progress on stderr: a redrawn bar with ETA on a terminal, else a plain line every few seconds.
pub(super) struct ProgressDisplay {
    terminal: bool,
    last: Option<Instant>,
}

impl ProgressDisplay {
    /// A display that has shown nothing yet.
    pub(super) fn new() -> ProgressDisplay {
        ProgressDisplay { terminal: std::io::stderr().is_terminal(), last: None }
    }

    /// Show where the run stands (at most every 100 ms on a terminal, 5 s otherwise).
    pub(super) fn show(&mut self, p: &Progress) {
        let every = if self.terminal { Duration::from_millis(100) } else { Duration::from_secs(5) };
        if p.done < p.total && self.last.is_some_and(|t| t.elapsed() < every) {
            return;
        }
        self.last = Some(Instant::now());
        let rate = p.done as f64 / p.elapsed.as_secs_f64().max(1e-9);
        let eta = p.eta().map_or("?".to_string(), |d| format!("{:.0} s", d.as_secs_f64()));
        let line = format!("{}/{} trials, {:.1} trials/s, ETA {eta}, {} failed", p.done, p.total, rate, p.failed);
        let mut err = std::io::stderr().lock();
        if self.terminal {
            let filled = (30 * p.done).checked_div(p.total).unwrap_or(30) as usize;
            let _ = write!(err, "\r[{}{}] {line}\x1b[K", "#".repeat(filled), "-".repeat(30 - filled));
        } else {
            let _ = writeln!(err, "sweep: {line}");
        }
    }

    /// End the bar's line.
    pub(super) fn finish(&self) {
        if self.terminal && self.last.is_some() {
            eprintln!();
        }
    }
}
