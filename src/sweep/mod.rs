//! Sweeps: many trials over a grid of scenario variations, seeds and scenarios, run on several
//! threads, sharded across machines, resumable, merged and summarised against each scenario's
//! acceptance thresholds.
//!
//! The sweep knows nothing of what a trial does. A [`TrialRunner`] turns a validated scenario and a
//! trial index into a [`TrialOutcome`]; the sweep gives every trial of the grid a global id, runs the
//! trials of its shard on `jobs` threads sharing one runner, appends each [`TrialRecord`] to
//! `trials.jsonl` (flushed per trial, so an interrupted sweep keeps what finished), and at the end
//! sorts the file by trial id and writes `summary.json` and `summary.csv`.
//!
//! Determinism: a trial's randomness comes only from its scenario (whose `seed` is the grid point's
//! seed plus the seed replica) and its trial index, never from the thread that ran it, so a sweep
//! gives the same bytes whatever the number of threads and however it is sharded.
//!
//! Layout of a sweep directory: `sweep.json` (the [`Manifest`]), `trials.jsonl`, `summary.json`,
//! `summary.csv`, `renders/trial-ID.png` (the renders runners return, usually for failed trials).

mod closed_loop;
mod grid;
mod junit;
mod run;
mod shard;
mod store;
mod summary;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

pub use closed_loop::{ClosedLoop, Setup};
pub use grid::{Axis, GridPoint, Plan, ScenarioSource, scenario_paths};
pub use junit::junit_xml;
pub use run::{Progress, RunStats, SweepOptions, run};
pub use shard::Shard;
pub use store::{Manifest, merge, read_manifest, read_records, render_path};
pub use summary::{PointSummary, Summary, summarise, write_summary};

use crate::scenario::{InputError, Scenario};

/// The file names inside a sweep directory.
pub mod files {
    /// The sweep's plan and shard.
    pub const MANIFEST: &str = "sweep.json";
    /// One JSON record per trial.
    pub const TRIALS: &str = "trials.jsonl";
    /// Per grid point summaries, JSON.
    pub const SUMMARY_JSON: &str = "summary.json";
    /// Per grid point summaries, CSV.
    pub const SUMMARY_CSV: &str = "summary.csv";
    /// The folder of PNG renders.
    pub const RENDERS: &str = "renders";
}

/// An error a runner reports (an internal failure, not a failed trial).
pub type RunnerError = Box<dyn std::error::Error + Send + Sync>;

/// Runs trials: the seam between the sweep and the closed loop.
///
/// For every scenario instance (a grid point with one seed replica) the sweep calls `prepare` once,
/// on the first trial that needs it, shares the result among the threads running that instance's
/// trials, and drops it when they are done (so memory does not grow over a sweep). `run` must be a
/// pure function of the scenario and the trial index (its randomness seeded from
/// `scenario.spec.seed` and `trial`), and the outcome must hold no wall-clock figures, so that
/// sweeps are reproducible byte for byte. One runner (holding what is built once, such as a render
/// device) is shared by all threads.
pub trait TrialRunner: Sync {
    /// What the trials of one scenario instance share (calibrations, plans, templates).
    type Prepared: Send + Sync;

    /// Build what the trials of `scenario` share.
    fn prepare(&self, scenario: &Scenario) -> Result<Self::Prepared, RunnerError>;

    /// Run trial `trial` (0-based, below the scenario's `trials`) of the prepared scenario.
    fn run(&self, prepared: &Self::Prepared, trial: u64) -> Result<TrialOutcome, RunnerError>;
}

/// What one trial produced, as its runner reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Placed within tolerance and never dropped.
    pub success: bool,
    /// The failure class (snake_case, e.g. `not_located`), `None` on success.
    pub failure: Option<String>,
    /// The failure's cause in words.
    #[serde(default)]
    pub cause: Option<String>,
    /// Place error along x, mm (placed pose − target), when the part was placed.
    pub place_error_mm_x: Option<f64>,
    /// Place error along y, mm.
    pub place_error_mm_y: Option<f64>,
    /// Place error in angle, degrees.
    pub place_error_deg: Option<f64>,
    /// Simulated cycle time of the pick, s.
    pub cycle_s: Option<f64>,
    /// The part's true offset from its nominal position along x when the cell imaged it, mm (truth,
    /// for plots); `None` when it was never imaged.
    pub placement_dx_mm: Option<f64>,
    /// The true offset along y, mm.
    pub placement_dy_mm: Option<f64>,
    /// The true angle from nominal, degrees.
    pub placement_angle_deg: Option<f64>,
    /// Anything else the trial records (measurements, decisions, truth), kept as written; its keys
    /// must differ from the typed fields' and [`TrialRecord`]'s.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
    /// A PNG render to keep under `renders/` (not part of the record itself).
    #[serde(skip)]
    pub render_png: Option<Vec<u8>>,
}

/// One line of `trials.jsonl`: the sweep's ids around the runner's outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// The trial's global id in the sweep's plan.
    pub trial_id: u64,
    /// The grid point's id.
    pub point: u32,
    /// The scenario seed the trial ran with (grid point seed + replica).
    pub seed: u64,
    /// The trial index within that scenario run.
    pub trial: u64,
    /// What the runner reported.
    #[serde(flatten)]
    pub outcome: TrialOutcome,
    /// The render's path relative to the sweep directory, when there is one.
    #[serde(default)]
    pub render: Option<String>,
}

/// Everything that can go wrong in a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A `--set` argument is not `KEY=V1,V2,...`.
    #[error("--set `{arg}`: {problem}; expected KEY=V1,V2,... (e.g. placement.angle_deg=2,5,10)")]
    BadSet {
        /// The argument as given.
        arg: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A `--set` key is not a scenario key.
    #[error("--set: `{key}` is not a scenario key{}", suggest(.suggestions))]
    UnknownKey {
        /// The key as given.
        key: String,
        /// Valid keys close to it, closest first.
        suggestions: Vec<String>,
    },
    /// The plan is impossible (no seeds, too many points).
    #[error("{problem}")]
    BadPlan {
        /// What is wrong.
        problem: String,
    },
    /// A scenario file is bad.
    #[error(transparent)]
    Scenario(#[from] InputError),
    /// A grid point's scenario does not validate.
    #[error("{scenario} with {assignment}: {problem}")]
    InvalidPoint {
        /// The scenario file.
        scenario: PathBuf,
        /// The assignments, `k=v, ...`.
        assignment: String,
        /// What validation said.
        problem: String,
    },
    /// A shard spec is bad.
    #[error("shard `{spec}`: {problem}")]
    BadShard {
        /// The spec (or environment) as given.
        spec: String,
        /// What is wrong.
        problem: String,
    },
    /// The output directory holds another sweep or results that would be overwritten.
    #[error("{}: {problem}", dir.display())]
    OutputInUse {
        /// The directory.
        dir: PathBuf,
        /// Why it cannot be used.
        problem: String,
    },
    /// A file of a sweep directory is malformed.
    #[error("{}{}: {problem}", path.display(), line.map_or(String::new(), |l| format!(":{l}")))]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// 1-based line, when one line is concerned.
        line: Option<usize>,
        /// What is wrong.
        problem: String,
    },
    /// Sweep directories to merge disagree.
    #[error("cannot merge {}: {problem}", dir.display())]
    Mismatch {
        /// The directory that disagrees.
        dir: PathBuf,
        /// How.
        problem: String,
    },
    /// The runner failed (an internal error, not a failed trial).
    #[error("trial {trial_id}: the runner failed: {error}")]
    Runner {
        /// The trial.
        trial_id: u64,
        /// The runner's error.
        error: RunnerError,
    },
    /// The output directory cannot be written (read-only, no permission, no space).
    #[error("{}: cannot write to the output directory: {error}", dir.display())]
    Unwritable {
        /// The directory.
        dir: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
    /// A finished trial's record (or its render) could not be written; the records before it are
    /// kept.
    #[error("{}: trial {trial_id} could not be recorded: {error}; the {records} trials recorded before it are intact (`--resume` runs the rest once the disk has room)", path.display())]
    NotRecorded {
        /// The file that could not be written.
        path: PathBuf,
        /// The trial.
        trial_id: u64,
        /// Records intact in `trials.jsonl`.
        records: u64,
        /// The OS error.
        error: std::io::Error,
    },
    /// Reading or writing a file failed.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
}

fn suggest(s: &[String]) -> String {
    if s.is_empty() { String::new() } else { format!("; did you mean {}?", s.iter().map(|k| format!("`{k}`")).collect::<Vec<_>>().join(", ")) }
}

/// Wrap an I/O error with its path.
fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |error| SweepError::Io { path: path.to_path_buf(), error }
}
