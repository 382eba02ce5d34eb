//! Trials: the closed loop run N times with seeded placement randomness, each scored against the
//! ground truth.
//!
//! [`Twin::new`] (or [`Twin::shared`], on a renderer shared with other twins) builds what every
//! trial shares — the renderer and meshes, the cell's
//! calibrations (performed in the twin by the paper's procedures) and the changeover plans made
//! from offline photos — and [`Twin::run_trial`] runs one cycle: a fresh world whose random
//! stream is derived from the scenario's seed and the trial index, a pallet flowing in, the
//! controller driving the cell through [`TrialCell`] (IO and rendered frames only), and the truth
//! read afterwards to classify the outcome. Only this module and `metrics` read the truth.

pub mod calibrate;
pub mod forensics;
pub mod imaging;
pub mod overlay;
pub mod stereo;
pub mod ur5;
pub mod zhang;

use std::time::Instant;

use image::GrayImage;
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::calib::{NinePointFit, PixelScale};
use crate::control::{self, Camera, CellSetup, Compensation, ControlError, CycleFault, CycleReport, FramePlan, FramePlanSummary, LoadCycle, LocateMethod};
use crate::grasp::SearchMode;
use crate::render::{Camera as RenderCamera, RendererPool, RingLight};
use crate::scenario::Scenario;
use crate::port::{CameraId, CellIo, CommandError, GantryTarget, Observation, Station};
use crate::world::{FrameId, PalletId, World, WorldError};
use calibrate::{NinePointRun, offline_pose};
use imaging::{Imaging, tool_camera};

/// A cycle that has not ended after this much simulated time is stuck, s (plus, after the first
/// load of a group, the time the belt takes to carry four pallet lengths: one pallet out, the next in).
const CYCLE_LIMIT_S: f64 = 30.0;
/// Gap between the last pallet (still at the loading station) and the next one put on the belt
/// behind it, m: enough for the stopper to rise between them.
const NEXT_PALLET_GAP_M: f64 = 0.05;
/// Stream offsets that keep the twin's other random streams apart from the worlds' (a world's
/// stream is its trial index).
const SENSOR_STREAM: u64 = 1 << 40;
const SETUP_STREAM: u64 = 1 << 41;

/// What can stop a trial run.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The world refused a command or a model.
    #[error(transparent)]
    World(#[from] WorldError),
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    /// The pipeline failed where it must not (calibration, changeover).
    #[error(transparent)]
    Control(#[from] ControlError),
    /// A built-in model did not parse.
    #[error(transparent)]
    Input(#[from] crate::scenario::InputError),
    /// A calibration photo could not be measured.
    #[error("nine-point calibration, target {station}: {reason}")]
    Calibration {
        /// Which target (0–8).
        station: usize,
        /// What the vision said.
        reason: String,
    },
    /// A hand-eye calibration photo could not be measured.
    #[error("hand-eye calibration, station {station}: {reason}")]
    HandEye {
        /// Which station.
        station: usize,
        /// What the vision said.
        reason: String,
    },
    /// A camera calibration from views of a target (Zhang's method) failed: a view whose board
    /// was not found, or views that do not determine the camera.
    #[error("camera calibration{}: {reason}", view.map(|v| format!(", view {v}")).unwrap_or_default())]
    CameraCalibration {
        /// Which view, when one view failed.
        view: Option<usize>,
        /// What the vision or the calibration said.
        reason: String,
    },
    /// The simulation did not reach a state it waited for.
    #[error("stuck: {what}")]
    Stuck {
        /// What it waited for.
        what: String,
    },
}

impl From<CommandError> for TrialError {
    fn from(e: CommandError) -> Self {
        TrialError::World(e.into())
    }
}

/// The cell's calibrations as the twin performed them.
#[derive(Debug, Clone)]
pub struct Calibrations {
    /// Offline pixel calibration (eq. 8).
    pub pixel: PixelScale,
    /// Online nine-point calibration (eq. 11).
    pub nine_point: NinePointRun,
}

/// Everything trials share: the scenario, the imaging, and the pipeline's setup.
#[derive(Debug)]
pub struct Twin {
    /// The scenario.
    pub scenario: Scenario,
    /// Renderer and meshes.
    pub imaging: Imaging,
    /// The calibrations the setup was made with.
    pub calibrations: Calibrations,
    /// The pipeline's knowledge: taught cell, calibrations, changeover plans.
    pub setup: CellSetup,
}

/// The pipeline's choices a run can make beyond the scenario (for comparisons).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PipelineOptions {
    /// How the online frame is located.
    pub locate: LocateMethod,
    /// Which TCP compensation.
    pub compensation: Compensation,
}

impl Twin {
    /// Start a renderer, calibrate the cell, and make the changeover plan of every frame model
    /// from an offline photo of it.
    pub fn new(scenario: &Scenario, options: PipelineOptions) -> Result<Twin, TrialError> {
        Twin::with_imaging(Imaging::new(scenario)?, scenario, options)
    }

    /// As [`Twin::new`], rendering with `pool`'s renderer (shared with other twins) instead of
    /// one of its own.
    pub fn shared(pool: &RendererPool, scenario: &Scenario, options: PipelineOptions) -> Result<Twin, TrialError> {
        Twin::with_imaging(Imaging::shared(pool, scenario)?, scenario, options)
    }

    fn with_imaging(imaging: Imaging, scenario: &Scenario, options: PipelineOptions) -> Result<Twin, TrialError> {
        let mut rng = stream(scenario.spec.seed, SETUP_STREAM);
        let pixel = calibrate::pixel_calibration(scenario, &imaging, 0, &mut rng)?;
        let nine_point = calibrate::nine_point_calibration(scenario, &imaging, &mut rng)?;
        let d_p = pixel.mean_mm_per_px;
        let [d_x, d_y] = nine_point.fit.map.mm_per_px().map(f64::abs);
        let plans = scenario
            .frames
            .iter()
            .enumerate()
            .map(|(k, model)| {
                let photo = imaging.offline_photo(scenario, k, offline_pose(&mut rng), &mut rng)?;
                Ok(control::plan_frame(model, &photo, d_p, (d_x + d_y) / 2.0, &scenario.spec.suction, scenario.spec.placement.angle_deg, SearchMode::MaxClearance)?)
            })
            .collect::<Result<Vec<FramePlan>, TrialError>>()?;
        let config = control::CellConfig { locate_method: options.locate, compensation: options.compensation, ..control::CellConfig::from_spec(&scenario.spec) };
        let setup = CellSetup { config, map: nine_point.fit.map, d_p_mm_per_px: d_p, plans };
        Ok(Twin { scenario: scenario.clone(), imaging, calibrations: Calibrations { pixel, nine_point }, setup })
    }

    /// Table 7: `photos` offline photos of every frame model at random poses, each planned.
    pub fn offline_stability(&self, photos: usize) -> Result<Vec<calibrate::StabilityRow>, TrialError> {
        let mut rng = stream(self.scenario.spec.seed, SETUP_STREAM + 1);
        let [d_x, d_y] = self.setup.map.mm_per_px().map(f64::abs);
        calibrate::offline_stability(&self.scenario, &self.imaging, self.setup.d_p_mm_per_px, (d_x + d_y) / 2.0, photos, &mut rng)
    }

    /// The plans' summaries (Table 7's quantities).
    pub fn plan_summaries(&self) -> Vec<FramePlanSummary> {
        self.setup.plans.iter().map(|p| p.summary(self.setup.d_p_mm_per_px)).collect()
    }

    /// The frame model trial `index` uses (the scenario's list, cycled).
    pub fn model_of(&self, index: u64) -> usize {
        (index % self.scenario.frames.len() as u64) as usize
    }

    /// The trials that run in one world with trial `index` (`consecutive_loads` of them, the
    /// last group cut at the scenario's `trials`).
    pub fn group_of(&self, index: u64) -> std::ops::Range<u64> {
        let size = u64::from(self.scenario.spec.consecutive_loads.max(1));
        let first = index - index % size;
        first..(first + size).min(u64::from(self.scenario.spec.trials)).max(index + 1)
    }

    /// Run the trials of the group that starts at trial `first` (see [`Twin::group_of`]), one
    /// load after another in one world, each scored against the truth.
    pub fn run_group(&self, first: u64) -> Result<Vec<TrialRun>, TrialError> {
        let group = self.group_of(first);
        self.run_loads(group.start, group.end - 1)
    }

    /// Run trial `index`: one load, scored against the truth. With `consecutive_loads` > 1 the
    /// loads of its group before it run first in the same world, so that a trial stays a pure
    /// function of its index ([`Twin::run_group`] runs a whole group at the cost of one).
    pub fn run_trial(&self, index: u64) -> Result<TrialRun, TrialError> {
        let mut runs = self.run_loads(self.group_of(index).start, index)?;
        Ok(runs.pop().expect("run_loads runs at least one load"))
    }

    /// Trials `first..=last` as consecutive loads in one world whose random stream is `first`'s:
    /// the first pallet at the loading station when the cell resets, each next one put on the
    /// belt behind the last (still at the station) when the last load's cycle has ended, and
    /// each placed frame taken off the fixture by the next process before the next place.
    fn run_loads(&self, first: u64, last: u64) -> Result<Vec<TrialRun>, TrialError> {
        let started = Instant::now();
        let mut world = World::for_trial(&self.scenario, first)?;
        let pallet_length_m = self.scenario.spec.pallet.size_mm[0] * 1e-3;
        let mut runs: Vec<TrialRun> = Vec::new();
        let mut previous: Option<(PalletId, FrameId)> = None;
        for load in first..=last {
            let model = self.model_of(load);
            let (pallet, frame) = match previous {
                None => world.add_pallet(0.0, Some(model))?,
                Some((pallet, frame)) => {
                    world.take_away_frame(frame)?;
                    // The pallet before the last has left the cell.
                    if let Some(older) = pallet.0.checked_sub(1) {
                        world.take_away_pallet(PalletId(older))?;
                    }
                    world.add_pallet(-(pallet_length_m + NEXT_PALLET_GAP_M), Some(model))?
                }
            };
            let frame = frame.ok_or_else(|| TrialError::Stuck { what: "a pallet came without its frame".into() })?;
            let mut run = self.run_cycle(&mut world, load, model, frame, load - first)?;
            if runs.is_empty() {
                run.wall.total_s = started.elapsed().as_secs_f64();
            }
            runs.push(run);
            previous = Some((pallet, frame));
        }
        Ok(runs)
    }

    /// Run one loading cycle for the frame `frame` of model `model` in `world` (whose pallets
    /// the caller placed), as the cell's load number `load` since it started, and score it.
    /// `index` seeds the sensor noise.
    pub fn run_cycle(&self, world: &mut World, index: u64, model: usize, frame: FrameId, load: u64) -> Result<TrialRun, TrialError> {
        let started = Instant::now();
        let started_s = world.time_s();
        let mut cell = TrialCell {
            frame,
            frame_at_pick: None,
            world,
            twin: self,
            thickness_m: self.scenario.frames[model].thickness_m,
            rng: stream(self.scenario.spec.seed ^ SENSOR_STREAM, index),
            capture: None,
            render_s: 0.0,
            recorder: forensics::Recorder::new(frame),
        };
        if load == 0 {
            // Reset and pending state: the head waits over the photo position.
            let photo = self.setup.config.photo_mm;
            cell.move_gantry(GantryTarget { x_m: photo[0] * 1e-3, y_m: photo[1] * 1e-3, z_m: 0.0, r_rad: 0.0 })?;
        }
        let spec = &self.scenario.spec;
        let limit_s = CYCLE_LIMIT_S + if load == 0 { 0.0 } else { 4.0 * spec.pallet.size_mm[0] / spec.conveyor.speed_mm_s.max(1.0) };
        let mut cycle = LoadCycle::new(&self.setup, model, load)?;
        let mut physics_s = 0.0;
        while !cycle.is_done() {
            cycle.step(&mut cell)?;
            if cell.world.time_s() - started_s > limit_s {
                return Err(TrialError::Stuck { what: format!("trial {index}: the cycle did not end within {limit_s:.1} s") });
            }
            let t = Instant::now();
            cell.step_world();
            physics_s += t.elapsed().as_secs_f64();
        }
        let (capture, render_s, frame_at_pick) = (cell.capture.take(), cell.render_s, cell.frame_at_pick);
        let report = cycle.into_report();
        let truth = cell.world.truth();
        let frame = truth.frames.iter().find(|f| f.id == frame).ok_or_else(|| TrialError::Stuck { what: "the trial's frame is missing".into() })?;
        let placed = frame.placed.map(|p| pose_mm(&p));
        let mut outcome = classify(&report, placed.as_ref(), truth.seal.drops, &self.scenario);
        let context = forensics::Context {
            model: &self.scenario.frames[model],
            spec: &self.scenario.spec,
            report: &report,
            gamma_deg: self.setup.plans[model].gamma_deg,
            class: outcome.class,
        };
        let forensics = cell.recorder.finish(cell.world, &context);
        if let Some(f) = &forensics.finding {
            outcome.cause = format!("{} — {} ({}): {}", outcome.cause, f.cause.name(), f.stage.name(), f.summary);
        }
        let record = TrialRecord {
            trial: index,
            model: self.scenario.frames[model].name.clone(),
            outcome,
            cycle_s: report.cycle_s(),
            vision_error: capture.as_ref().zip(report.guidance.as_ref()).map(|(c, g)| {
                let t = pose_mm(&c.frame_pose);
                VisionError { x_mm: g.frame_centre_mm[0] - t.x_mm, y_mm: g.frame_centre_mm[1] - t.y_mm, angle_deg: control::guidance::wrap_deg(g.frame_yaw_deg - t.yaw_deg) }
            }),
            truth: TrialTruth { frame_at_capture: capture.as_ref().map(|c| pose_mm(&c.frame_pose)), frame_at_pick, placed, drops: truth.seal.drops },
            pipeline: report,
            forensics: Some(forensics),
        };
        let wall = StageTimes {
            physics_s,
            render_s,
            vision_s: record.pipeline.wall.vision_s,
            planning_s: record.pipeline.wall.planning_s,
            total_s: started.elapsed().as_secs_f64(),
        };
        Ok(TrialRun { record, capture, wall })
    }
}

/// One ChaCha8 stream of a seed.
fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// The online frame a trial captured, with the truth at its exposure (for drawing).
#[derive(Debug, Clone)]
pub struct Capture {
    /// The image the pipeline got.
    pub image: GrayImage,
    /// The camera as it truly was.
    pub camera: RenderCamera,
    /// The frame's true pose at the exposure.
    pub frame_pose: Isometry3<f64>,
}

/// The hardware a trial's controller drives: the world's port and its rendered cameras.
pub struct TrialCell<'a> {
    world: &'a mut World,
    /// The frame this load is for.
    frame: FrameId,
    twin: &'a Twin,
    thickness_m: f64,
    rng: ChaCha8Rng,
    capture: Option<Capture>,
    render_s: f64,
    /// The frame's true pose when the vacuum was first switched on.
    frame_at_pick: Option<PlanarPose>,
    /// The truth taken along for the forensics.
    recorder: forensics::Recorder,
}

impl TrialCell<'_> {
    /// Advance the world one step.
    fn step_world(&mut self) {
        self.world.step();
        self.recorder.after_step(self.world);
    }

    /// The truth about this load's frame.
    fn frame_truth(&self) -> Option<crate::world::FrameTruth> {
        self.world.truth().frames.into_iter().find(|f| f.id == self.frame)
    }
}

impl CellIo for TrialCell<'_> {
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), CommandError> {
        self.recorder.on_move(self.world);
        self.world.port().move_gantry(target)
    }
    fn set_vacuum(&mut self, on: bool) {
        if on && self.frame_at_pick.is_none() {
            self.frame_at_pick = self.frame_truth().map(|f| pose_mm(&f.pose));
        }
        self.recorder.on_vacuum(self.world, on);
        self.world.port().set_vacuum(on);
    }
    fn set_clamp(&mut self, station: Station, closed: bool) {
        self.world.port().set_clamp(station, closed);
    }
    fn set_stopper(&mut self, station: Station, up: bool) {
        self.world.port().set_stopper(station, up);
    }
    fn set_light(&mut self, on: bool) {
        self.world.port().set_light(on);
    }
    fn trigger_camera(&mut self, camera: CameraId) {
        self.world.port().trigger_camera(camera);
    }
    fn observe(&self) -> Observation {
        self.world.observe()
    }
}

impl Camera for TrialCell<'_> {
    fn capture(&mut self, camera: CameraId) -> Result<GrayImage, ControlError> {
        if camera != CameraId::Online {
            return Err(ControlError::Capture { camera, reason: "the offline camera stands at the changeover station, not in the cell".into() });
        }
        let started = Instant::now();
        self.world.port().trigger_camera(camera);
        let light_on = self.world.take_camera_triggers().last().is_some_and(|t| t.light_on);
        let scenario = &self.twin.scenario;
        let spec = &scenario.spec;
        let mut light = RingLight::from_spec(&spec.light, &spec.cameras.online);
        if !light_on {
            light.intensity = 0.0;
        }
        let truth = self.world.truth();
        let view = tool_camera(scenario, self.thickness_m, &truth.tcp);
        let scene = self.twin.imaging.world_scene(scenario, &self.world.visual_poses(), light);
        let image = self.twin.imaging.shoot(&scene, &view, &spec.cameras.online, &mut self.rng).map_err(|e| ControlError::Capture { camera, reason: e.to_string() })?;
        let frame_pose = truth.frames.iter().find(|f| f.id == self.frame).map(|f| f.pose).unwrap_or_else(Isometry3::identity);
        self.recorder.on_capture(self.world);
        self.capture = Some(Capture { image: image.clone(), camera: view, frame_pose });
        self.render_s += started.elapsed().as_secs_f64();
        Ok(image)
    }
}

/// A pose in the plane, mm and degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanarPose {
    /// x, mm.
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// Rotation about z, degrees.
    pub yaw_deg: f64,
}

fn pose_mm(p: &Isometry3<f64>) -> PlanarPose {
    PlanarPose { x_mm: p.translation.x * 1e3, y_mm: p.translation.y * 1e3, yaw_deg: p.rotation.euler_angles().2.to_degrees() }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutcomeClass {
    /// Placed at P3 within tolerance, never dropped.
    Success,
    /// The online vision did not find the frame.
    NotLocated,
    /// A target was out of the gantry's reach or travel.
    OutOfReach,
    /// The frame was not gripped, slipped or fell.
    SlippedOrDropped,
    /// Placed, but outside the tolerance.
    PlacedOutOfTolerance,
    /// The frame lay rotated beyond the suction cups' adjustment range.
    RotationBeyondAdjustRange,
    /// The cell's clamp did not close.
    ClampFault,
}

impl OutcomeClass {
    /// The class's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            OutcomeClass::Success => "success",
            OutcomeClass::NotLocated => "not_located",
            OutcomeClass::OutOfReach => "out_of_reach",
            OutcomeClass::SlippedOrDropped => "slipped_or_dropped",
            OutcomeClass::PlacedOutOfTolerance => "placed_out_of_tolerance",
            OutcomeClass::RotationBeyondAdjustRange => "rotation_beyond_adjust_range",
            OutcomeClass::ClampFault => "clamp_fault",
        }
    }
}

/// A trial's outcome and its cause.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// The class.
    pub class: OutcomeClass,
    /// Why, in words (empty on success).
    pub cause: String,
}

/// Vision error: the frame pose the pipeline measured minus the true one at the exposure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VisionError {
    /// x, mm.
    pub x_mm: f64,
    /// y, mm.
    pub y_mm: f64,
    /// Angle, degrees.
    pub angle_deg: f64,
}

/// The truth a trial is scored against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialTruth {
    /// The frame's true pose when the online frame was exposed.
    pub frame_at_capture: Option<PlanarPose>,
    /// The frame's true pose when the vacuum was switched on at the pick.
    pub frame_at_pick: Option<PlanarPose>,
    /// The frame's true pose relative to the fixture, if it lies on it.
    pub placed: Option<PlanarPose>,
    /// Grips lost in flight.
    pub drops: u32,
}

/// One line of `trials.jsonl`: deterministic (no wall-clock times).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index.
    pub trial: u64,
    /// Frame model.
    pub model: String,
    /// Outcome.
    pub outcome: Outcome,
    /// Simulated cycle time, clamp to pallet release, s.
    pub cycle_s: Option<f64>,
    /// Measured minus true frame pose.
    pub vision_error: Option<VisionError>,
    /// The truth.
    pub truth: TrialTruth,
    /// The pipeline's measurements and decisions.
    pub pipeline: CycleReport,
    /// What the truth says happened, stage by stage (absent in records written before it was
    /// kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forensics: Option<forensics::Forensics>,
}

/// Wall-clock seconds of one trial by stage.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimes {
    /// Stepping the physics.
    pub physics_s: f64,
    /// Rendering camera frames.
    pub render_s: f64,
    /// The online locate.
    pub vision_s: f64,
    /// The controller's own work (state machine, guidance math).
    pub planning_s: f64,
    /// The whole trial, world construction included.
    pub total_s: f64,
}

/// A finished trial: its record, its online frame, and its wall-clock split.
#[derive(Debug, Clone)]
pub struct TrialRun {
    /// The deterministic record.
    pub record: TrialRecord,
    /// The online frame with the truth at its exposure.
    pub capture: Option<Capture>,
    /// Wall-clock by stage.
    pub wall: StageTimes,
}

/// Classify a trial from the pipeline's report and the truth.
fn classify(report: &CycleReport, placed: Option<&PlanarPose>, drops: u32, scenario: &Scenario) -> Outcome {
    let fail = |class, cause: String| Outcome { class, cause };
    if let Some(fault) = &report.fault {
        return match fault {
            CycleFault::ClampTimeout => fail(OutcomeClass::ClampFault, "the clamp did not close".into()),
            CycleFault::NotLocated { reason } => fail(OutcomeClass::NotLocated, reason.clone()),
            CycleFault::RotationBeyondRange { required_deg, range_deg } => {
                fail(OutcomeClass::RotationBeyondAdjustRange, format!("the cups must turn {required_deg:.2}°, beyond their ±{range_deg}°"))
            }
            CycleFault::OutOfTravel { reason } => fail(OutcomeClass::OutOfReach, reason.clone()),
            CycleFault::NoSeal { switches } => fail(OutcomeClass::SlippedOrDropped, format!("no seal at the pick: vacuum switches {switches:?}")),
            CycleFault::LostVacuum { phase } => fail(OutcomeClass::SlippedOrDropped, format!("vacuum lost during the {phase}")),
        };
    }
    if drops > 0 {
        return fail(OutcomeClass::SlippedOrDropped, format!("the grip broke {drops} time(s)"));
    }
    let Some(p) = placed else {
        return fail(OutcomeClass::SlippedOrDropped, "the frame does not lie on the fixture".into());
    };
    let a = &scenario.spec.acceptance;
    if p.x_mm.abs() > a.place_tolerance_mm || p.y_mm.abs() > a.place_tolerance_mm || p.yaw_deg.abs() > a.place_tolerance_deg {
        return fail(
            OutcomeClass::PlacedOutOfTolerance,
            format!("placed at ({:+.3}, {:+.3}) mm, {:+.3}° (tolerance ±{} mm, ±{}°)", p.x_mm, p.y_mm, p.yaw_deg, a.place_tolerance_mm, a.place_tolerance_deg),
        );
    }
    Outcome { class: OutcomeClass::Success, cause: String::new() }
}

/// The calibration results and plans a run reports.
#[derive(Debug, Clone, Serialize)]
pub struct SetupReport {
    /// Offline d_p, mm/px (Table 8), with its per-photo values.
    pub pixel_mm_per_px: f64,
    /// Per-photo d_p values.
    pub pixel_per_photo_mm_per_px: Vec<f64>,
    /// The nine-point matrix M (eq. 19).
    pub nine_point_m: [[f64; 3]; 2],
    /// Its residuals' RMS, mm.
    pub nine_point_rms_mm: f64,
    /// The online pixel sizes d_x, d_y, mm/px.
    pub online_mm_per_px: [f64; 2],
    /// The nine stations.
    pub nine_point_stations: Vec<calibrate::NinePointStation>,
    /// The frame plans.
    pub plans: Vec<FramePlanSummary>,
}

impl Twin {
    /// What the setup found, for reports.
    pub fn setup_report(&self) -> SetupReport {
        let c = &self.calibrations;
        let fit: &NinePointFit = &c.nine_point.fit;
        SetupReport {
            pixel_mm_per_px: c.pixel.mean_mm_per_px,
            pixel_per_photo_mm_per_px: c.pixel.per_image_mm_per_px.clone(),
            nine_point_m: fit.map.m,
            nine_point_rms_mm: fit.rms_mm,
            online_mm_per_px: fit.map.mm_per_px(),
            nine_point_stations: c.nine_point.stations.clone(),
            plans: self.plan_summaries(),
        }
    }
}
