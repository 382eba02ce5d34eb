//! `celltwin validate FRAME [--scenario S] [--trials N] [--out DIR]`: the whole changeover check
//! in one command. It validates the frame model (TOML or DXF), checks it against the cell from
//! nominal specs (fit before physics: a misfit is a no-go before any trial), photographs and
//! measures it in the twin and plans the nozzles (the changeover), checks that plan too, runs N
//! closed-loop trials with the scenario's placement play as a sweep into DIR (`trials.jsonl`,
//! renders, summaries: `celltwin report DIR` reads it), and writes DIR/verdict.html. Exit 0 go,
//! 1 no-go, 2 bad input.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use celltwin::fit::{self, CupPlan, FitReport};
use celltwin::report::verdict::{Decision, Trials, VerdictInput, decide, verdict_html};
use celltwin::scenario::{Scenario, dxf::DEFAULT_DXF_THICKNESS_MM};
use celltwin::sweep::{self, ClosedLoop, Plan, RunnerError, ScenarioSource, Setup, Shard, SweepOptions, TrialOutcome, TrialRunner};
use celltwin::trial::PipelineOptions;

use super::run::LocateArg;
use super::progress::TrialProgress;

/// The verdict page's file name in the output directory.
const VERDICT: &str = "verdict.html";

/// Arguments of `validate`.
#[derive(Debug, clap::Args)]
pub struct ValidateArgs {
    /// The new frame model: TOML, or a DXF drawing in mm.
    pub frame: PathBuf,
    /// The cell to validate it in (default: the embedded default scenario); its frames are
    /// replaced by FRAME, its placement play and acceptance kept.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Closed-loop trials to run.
    #[arg(long, default_value_t = 200)]
    pub trials: u32,
    /// Output directory (default: out/validate/MODEL).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: the number of CPUs).
    #[arg(long, short = 'j')]
    pub jobs: Option<usize>,
    /// How the online frame is located: `outline` or `template`.
    #[arg(long, value_enum, default_value = "outline")]
    pub locate: LocateArg,
    /// Thickness of a DXF frame model, mm (a drawing has none).
    #[arg(long, default_value_t = DEFAULT_DXF_THICKNESS_MM)]
    pub thickness_mm: f64,
    /// A layer of the DXF drawing that is the part (repeatable; default: every layer).
    #[arg(long = "layer", value_name = "NAME")]
    pub layers: Vec<String>,
    /// No progress on stderr.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// A closed loop whose one scenario instance was prepared before the sweep (the verdict needs its
/// changeover plan before any trial runs).
struct Prepared<'a> {
    closed_loop: &'a ClosedLoop,
    setup: Arc<Setup>,
}

impl TrialRunner for Prepared<'_> {
    type Prepared = Arc<Setup>;

    fn prepare(&self, _scenario: &Scenario) -> Result<Arc<Setup>, RunnerError> {
        Ok(Arc::clone(&self.setup))
    }

    fn run(&self, setup: &Arc<Setup>, trial: u64) -> Result<TrialOutcome, RunnerError> {
        self.closed_loop.run(setup, trial)
    }
}

/// Validate the frame in the cell and write the verdict; 0 go, 1 no-go.
pub fn run(args: &ValidateArgs) -> anyhow::Result<i32> {
    let started = Instant::now();
    anyhow::ensure!(args.trials >= 1, "--trials must be at least 1");
    anyhow::ensure!(args.thickness_mm.is_finite() && args.thickness_mm > 0.0, "--thickness-mm must be a positive number, got {}", args.thickness_mm);
    let model = super::analyze::load_frame(&args.frame, args.thickness_mm, &args.layers)?;
    let (mut scenario, text) = match &args.scenario {
        Some(path) => (Scenario::load(path)?, std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?),
        None => (Scenario::default_embedded()?, celltwin::scenario::DEFAULT_SCENARIO.to_string()),
    };
    let frame_path = std::fs::canonicalize(&args.frame).with_context(|| format!("cannot resolve {}", args.frame.display()))?;
    scenario.frames = vec![model.clone()];
    scenario.spec.frames = vec![frame_path.display().to_string()];
    scenario.spec.trials = args.trials;
    let out = args.out.clone().unwrap_or_else(|| Path::new("out/validate").join(&model.name));
    clear_previous(&out)?;
    let locate = args.locate.method();
    // The trial count is said when the trials start: a misfit stops the validation before them.
    eprintln!("validate: {} in the cell of {} → {}", model.name, scenario.source.display(), out.display());

    // Fit before physics, on the drawing.
    let nominal = fit::nominal_plan(&scenario.spec, &model)?;
    let mut fits: Vec<FitReport> = vec![fit::check(&scenario.spec, &model, &nominal, locate)];
    let (mut photo_plan, mut setup_failure, mut trials) = (None::<CupPlan>, None::<String>, None);
    let closed_loop = ClosedLoop { options: PipelineOptions { locate, ..Default::default() }, ..Default::default() };
    if fits[0].fits() {
        eprintln!("validate: photographing, measuring and planning it in the twin (calibrations, changeover)");
        let setup = closed_loop.prepare(&scenario).map_err(|e| anyhow::anyhow!("{e}"))?;
        match &setup {
            Setup::Failed(cause) => setup_failure = Some(cause.clone()),
            Setup::Ur5 { .. } => anyhow::bail!("{}: a UR5 conveyor scenario (cell = \"ur5\"); validate checks a frame model in a gantry cell", scenario.source.display()),
            Setup::Ready { twin, .. } => {
                let d = twin.setup.d_p_mm_per_px;
                let p = &twin.setup.plans[0];
                let plan = CupPlan::from_photo(&p.grasp, &p.gamma_bound, p.cups_local_mm, d, scenario.spec.suction.nozzle_radius_mm);
                fits.push(fit::check(&scenario.spec, &model, &plan, locate));
                photo_plan = Some(plan);
            }
        }
        if setup_failure.is_none() && fits.iter().all(FitReport::fits) {
            eprintln!("validate: {} closed-loop trials with the scenario's placement play", args.trials);
            trials = Some(run_trials(&scenario, &text, args, &out, Prepared { closed_loop: &closed_loop, setup: Arc::new(setup) })?);
        }
    }
    let margin = photo_plan.as_ref().map(|p| fit::margin::margin(&model, p));
    let (records, summary, trials_wall_s) = match &trials {
        Some((records, summary, wall)) => (records.as_slice(), Some(summary), *wall),
        None => (&[][..], None, 0.0),
    };
    let input = VerdictInput {
        model: &model,
        frame_path: &args.frame,
        scenario: &scenario,
        fits: &fits,
        plan: photo_plan.as_ref(),
        margin,
        trials: summary.map(|s| Trials { dir: &out, summary: s, records, wall_s: trials_wall_s }),
        setup_failure: setup_failure.as_deref(),
        wall_s: started.elapsed().as_secs_f64(),
    };
    let decision = decide(&input);
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let page = out.join(VERDICT);
    std::fs::write(&page, verdict_html(&input, &decision)?).with_context(|| format!("cannot write {}", page.display()))?;
    print_verdict(&input, &decision, &page);
    Ok(if decision.go { 0 } else { 1 })
}

/// Remove a previous validation's results from `out` (a directory holding a verdict); refuse a
/// directory that holds other results.
fn clear_previous(out: &Path) -> anyhow::Result<()> {
    let trials = out.join(sweep::files::TRIALS);
    if !trials.exists() {
        return Ok(());
    }
    anyhow::ensure!(out.join(VERDICT).exists(), "{}: holds the results of a sweep that is not a validation; choose another --out", out.display());
    for f in [sweep::files::TRIALS, sweep::files::MANIFEST, sweep::files::SUMMARY_JSON, sweep::files::SUMMARY_CSV, VERDICT] {
        let p = out.join(f);
        if p.exists() {
            std::fs::remove_file(&p).with_context(|| format!("cannot remove {}", p.display()))?;
        }
    }
    let renders = out.join(sweep::files::RENDERS);
    if renders.exists() {
        std::fs::remove_dir_all(&renders).with_context(|| format!("cannot remove {}", renders.display()))?;
    }
    Ok(())
}

/// The trials as a one-point sweep into `out`, with progress on stderr: their records, summary and
/// wall time.
fn run_trials(scenario: &Scenario, text: &str, args: &ValidateArgs, out: &Path, runner: Prepared) -> anyhow::Result<(Vec<sweep::TrialRecord>, sweep::PointSummary, f64)> {
    // The scenario as the sweep records it: its text with the frame and the trial count replaced.
    let mut table: toml::Table = text.parse().context("the scenario's text does not parse again")?;
    table.insert("frames".into(), toml::Value::Array(scenario.spec.frames.iter().map(|f| toml::Value::String(f.clone())).collect()));
    table.insert("trials".into(), toml::Value::Integer(i64::from(scenario.spec.trials)));
    let source = ScenarioSource { path: scenario.source.clone(), text: toml::to_string(&table)? };
    let plan = Plan::new(vec![source], Vec::new(), 1)?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let mut progress: Option<TrialProgress> = None;
    let stats = sweep::run(&plan, &runner, out, &SweepOptions { jobs, shard: Shard::ALL, resume: false }, &mut |p| {
        progress.get_or_insert_with(|| TrialProgress::new("validate", p.total, args.quiet)).update(p.done, p.done - p.failed)
    })?;
    if let Some(p) = &mut progress {
        p.finish();
    }
    let records = sweep::read_records(out)?;
    let summary = sweep::write_summary(out)?;
    let point = summary.points.into_iter().next().context("the validation's sweep has no grid point")?;
    Ok((records, point, stats.wall.as_secs_f64()))
}

/// The verdict on stdout: the fit checks (a later plan's only where they differ from the first's:
/// most checks do not depend on the plan), the margin, the trials, go or no-go and why.
fn print_verdict(input: &VerdictInput, d: &Decision, page: &Path) {
    for (k, f) in input.fits.iter().enumerate() {
        let shown = input.fits.first().filter(|_| k > 0).map(|first| &first.checks[..]).unwrap_or_default();
        super::check::print_fit(f, &format!("{} ({} plan)", input.scenario.source.display(), f.plan.source), shown);
    }
    if let Some(m) = input.margin {
        println!("robustness margin: all four cups on material up to {:.2} mm of pick offset or {:.2}° of pick rotation", m.offset_mm, m.rotation_deg);
    }
    if let (Some(t), Some((lo, hi))) = (input.trials, d.interval) {
        let p = t.summary;
        println!(
            "trials: {}/{} placed in tolerance ({:.2} %, 95 % Wilson interval {:.2}–{:.2} %) in {:.1} s ({:.1} trials/s)",
            p.successes,
            p.trials,
            100.0 * p.success_rate,
            100.0 * lo,
            100.0 * hi,
            t.wall_s,
            p.trials as f64 / t.wall_s.max(1e-9)
        );
        for (class, n) in &p.failures {
            println!("  failures: {class}: {n}");
        }
    } else {
        println!("trials: none ran: the verdict was reached before physics");
    }
    println!("verdict: {}", if d.go { "GO" } else { "NO-GO" });
    for r in &d.reasons {
        println!("  {r}");
    }
    println!("{} ({:.1} s)", page.display(), input.wall_s);
}
