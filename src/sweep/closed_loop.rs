//! The closed loop as a sweep's trial runner: a [`Twin`] (meshes, calibrations, changeover plans)
//! prepared per scenario instance on the runner's shared render device, one [`Twin::run_trial`]
//! per trial; for a UR5 conveyor scenario (`cell = "ur5"`) a [`Ur5Twin`] (hand-eye calibration,
//! tracking setup), each of its trials a part of a belt run ([`Ur5Twin::run_group`]), recorded
//! as `celltwin run` records it (`trial::ur5::PartRecord`) under the sweep's ids.
//!
//! A scenario instance whose setup fails in the pipeline (a calibration or changeover that the
//! cell's own vision cannot do under the swept conditions) is a result, not a crash: each of its
//! trials is recorded as failed with class `setup_failed` and the pipeline's message as cause.
//! Other errors (world, renderer, models) stop the sweep.
//!
//! A scenario whose trials run in groups of consecutive loads in one world (`consecutive_loads`,
//! and every UR5 belt run) has each group run once: the first of its trials to come runs the
//! whole group, the others wait for it and take their outcomes.

use std::collections::HashMap;
use std::io::Cursor;
use std::sync::{Arc, Mutex, OnceLock};

use super::{RunnerError, TrialOutcome, TrialRunner};
use crate::render::RendererPool;
use crate::scenario::{CellKind, Scenario};
use crate::trial::ur5::{PartClass, PartRun, Ur5Options, Ur5Twin};
use crate::trial::{OutcomeClass, PipelineOptions, TrialError, TrialRun, Twin, overlay};

/// Record fields that the sweep's own fields replace.
const REPLACED: [&str; 3] = ["trial", "outcome", "cycle_s"];

/// Runs trials in the closed loop of `trial`; renders every failed trial's online frame (and trial
/// 0 of each scenario instance, for comparison) with the detected outline, the planned nozzles and
/// the true outline drawn over it. Every scenario instance renders on the same device (one per
/// anti-aliasing setting), opened by the first that needs it.
#[derive(Debug, Default)]
pub struct ClosedLoop {
    /// How the pipeline locates frames and compensates the TCP.
    pub options: PipelineOptions,
    /// The render devices the scenario instances share.
    pub renderers: RendererPool,
}

/// A scenario instance's setup: the twin, or why the pipeline could not set the cell up.
#[derive(Debug)]
pub enum Setup {
    /// Calibrated and planned.
    Ready {
        /// The twin.
        twin: Box<Twin>,
        /// The outcomes of groups of consecutive loads run so far and not all taken.
        groups: Groups,
    },
    /// A UR5 conveyor cell, calibrated and set up.
    Ur5 {
        /// The twin.
        twin: Box<Ur5Twin>,
        /// The outcomes of belt runs run so far and not all taken.
        groups: Groups,
    },
    /// The pipeline failed during calibration or changeover.
    Failed(String),
}

/// Outcomes of groups of consecutive loads, by the group's first trial: each group is run once,
/// by the first of its trials to come, and dropped when all its outcomes have been taken.
#[derive(Debug, Default)]
pub struct Groups {
    groups: Mutex<HashMap<u64, Arc<Group>>>,
}

/// One group's outcomes, each taken once; or the error that stopped it.
#[derive(Debug, Default)]
struct Group {
    outcomes: OnceLock<Result<Vec<Mutex<Option<TrialOutcome>>>, String>>,
}

impl TrialRunner for ClosedLoop {
    type Prepared = Setup;

    fn prepare(&self, scenario: &Scenario) -> Result<Setup, RunnerError> {
        let setup = if scenario.spec.cell == CellKind::Ur5 {
            Ur5Twin::shared(&self.renderers, scenario, Ur5Options::default()).map(|twin| Setup::Ur5 { twin: Box::new(twin), groups: Groups::default() })
        } else {
            Twin::shared(&self.renderers, scenario, self.options).map(|twin| Setup::Ready { twin: Box::new(twin), groups: Groups::default() })
        };
        match setup {
            Ok(setup) => Ok(setup),
            Err(TrialError::Control(e)) => Ok(Setup::Failed(e.to_string())),
            Err(e) => Err(e.into()),
        }
    }

    fn run(&self, setup: &Setup, trial: u64) -> Result<TrialOutcome, RunnerError> {
        match setup {
            Setup::Ready { twin, groups } => {
                let group = twin.group_of(trial);
                if group.end - group.start == 1 {
                    return outcome(twin, &twin.run_trial(trial)?);
                }
                groups.take(group.start, trial, || twin.run_group(group.start).map_err(|e| e.to_string())?.iter().map(|run| outcome(twin, run).map_err(|e| e.to_string())).collect())
            }
            Setup::Ur5 { twin, groups } => {
                let first = twin.group_of(trial).start;
                groups.take(first, trial, || twin.run_group(first).map_err(|e| e.to_string())?.parts.iter().map(|part| part_outcome(part).map_err(|e| e.to_string())).collect())
            }
            Setup::Failed(cause) => Ok(setup_failed(cause)),
        }
    }
}

impl Groups {
    /// Trial `trial`'s outcome from the group that starts at trial `first`, running the group
    /// (`run`: every trial's outcome, in order) if no trial of it has yet.
    fn take(&self, first: u64, trial: u64, run: impl FnOnce() -> Result<Vec<TrialOutcome>, String>) -> Result<TrialOutcome, RunnerError> {
        let entry = Arc::clone(self.groups.lock().unwrap_or_else(|e| e.into_inner()).entry(first).or_default());
        let outcomes = entry.outcomes.get_or_init(|| run().map(|v| v.into_iter().map(|o| Mutex::new(Some(o))).collect()));
        let outcomes = outcomes.as_ref().map_err(|e| RunnerError::from(e.clone()))?;
        let taken = outcomes.get((trial - first) as usize).and_then(|o| o.lock().unwrap_or_else(|e| e.into_inner()).take());
        if outcomes.iter().all(|o| o.lock().unwrap_or_else(|e| e.into_inner()).is_none()) {
            self.groups.lock().unwrap_or_else(|e| e.into_inner()).remove(&first);
        }
        taken.ok_or_else(|| format!("trial {trial} was taken twice from its group, or is not in it").into())
    }
}

/// A PNG file's bytes.
fn png(img: &image::RgbImage) -> Result<Vec<u8>, RunnerError> {
    let mut png = Vec::new();
    img.write_to(&mut Cursor::new(&mut png), image::ImageFormat::Png)?;
    Ok(png)
}

/// A record's fields as the outcome's extra fields, less those the sweep's own fields replace.
fn extra_of(record: &impl serde::Serialize) -> Result<serde_json::Map<String, serde_json::Value>, RunnerError> {
    let mut extra = match serde_json::to_value(record)? {
        serde_json::Value::Object(map) => map,
        _ => serde_json::Map::new(),
    };
    for k in REPLACED {
        extra.remove(k);
    }
    Ok(extra)
}

/// A UR5 belt run's part as the sweep records it: its `PartRecord` (the detection and tracking
/// errors, the truth, the pipeline's report, the trace) and, for a failure, its annotated frame.
fn part_outcome(part: &PartRun) -> Result<TrialOutcome, RunnerError> {
    let r = &part.record;
    let success = r.outcome.class == PartClass::Success;
    Ok(TrialOutcome {
        success,
        failure: (!success).then(|| r.outcome.class.name().to_string()),
        cause: (!r.outcome.cause.is_empty()).then(|| r.outcome.cause.clone()),
        place_error_mm_x: None,
        place_error_mm_y: None,
        place_error_deg: None,
        cycle_s: r.cycle_s,
        placement_dx_mm: None,
        placement_dy_mm: None,
        placement_angle_deg: None,
        extra: extra_of(r)?,
        render_png: part.frame.as_ref().map(png).transpose()?,
    })
}

/// A trial's outcome as the sweep records it.
fn outcome(twin: &Twin, run: &TrialRun) -> Result<TrialOutcome, RunnerError> {
    let trial = run.record.trial;
    let r = &run.record;
    let success = r.outcome.class == OutcomeClass::Success;
    let render_png = match &run.capture {
        Some(capture) if !success || trial == 0 => Some(png(&overlay::annotate(capture, r, &twin.setup, &twin.scenario, twin.model_of(trial)))?),
        _ => None,
    };
    let station = twin.scenario.spec.layout.loading_station_mm;
    let at = r.truth.frame_at_capture;
    let placed = r.truth.placed;
    let extra = extra_of(r)?;
    Ok(TrialOutcome {
        success,
        failure: (!success).then(|| r.outcome.class.name().to_string()),
        cause: (!r.outcome.cause.is_empty()).then(|| r.outcome.cause.clone()),
        place_error_mm_x: placed.map(|p| p.x_mm),
        place_error_mm_y: placed.map(|p| p.y_mm),
        place_error_deg: placed.map(|p| p.yaw_deg),
        cycle_s: r.cycle_s,
        placement_dx_mm: at.map(|p| p.x_mm - station[0]),
        placement_dy_mm: at.map(|p| p.y_mm - station[1]),
        placement_angle_deg: at.map(|p| p.yaw_deg),
        extra,
        render_png,
    })
}

/// The outcome of a trial whose scenario instance could not be set up.
fn setup_failed(cause: &str) -> TrialOutcome {
    TrialOutcome {
        success: false,
        failure: Some("setup_failed".to_string()),
        cause: Some(format!("setup: {cause}")),
        place_error_mm_x: None,
        place_error_mm_y: None,
        place_error_deg: None,
        cycle_s: None,
        placement_dx_mm: None,
        placement_dy_mm: None,
        placement_angle_deg: None,
        extra: serde_json::Map::new(),
        render_png: None,
    }
}
