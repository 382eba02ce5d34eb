//! `celltwin sweep SCENARIO...`: many trials over a grid of `--set` values × seeds × scenarios on
//! several threads, with progress, resumable output, summaries and JUnit for CI. Gantry and UR5
//! conveyor scenarios alike (a UR5 trial is a part of a belt run).

use std::path::{Path, PathBuf};

use anyhow::Context;
use celltwin::sweep::{self, Axis, ClosedLoop, Plan, ScenarioSource, Shard, SweepError, SweepOptions};

use super::progress::TrialProgress;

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
    /// No progress on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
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
    if !args.quiet {
        eprintln!("sweep: {} grid points × {} seed(s): {} trials; shard {shard}; {jobs} thread(s) → {}", plan.points.len(), plan.seeds, plan.trial_count(), args.out.display());
    }
    let mut progress: Option<TrialProgress> = None;
    let stats = sweep::run(&plan, &ClosedLoop::default(), &args.out, &SweepOptions { jobs, shard, resume: args.resume }, &mut |p| {
        progress.get_or_insert_with(|| TrialProgress::new("sweep", p.total, args.quiet)).update(p.done, p.done - p.failed)
    })
    .map_err(|e| match e {
        SweepError::Runner { .. } => anyhow::Error::new(e).context(format!("the sweep stopped; the finished trials are in {}, `--resume` continues", args.out.display())),
        other => other.into(),
    })?;
    if let Some(p) = &mut progress {
        p.finish();
    }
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
