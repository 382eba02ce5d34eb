//! The UR5 conveyor cell's trials (seed 001 §3): a belt run of parts in one seeded world, the
//! tracking loop (`control::tracking`) driving the arm through a [`BeltCell`] (the world's port
//! and the rendered RGB-D module, nothing else), and every part scored against the truth:
//! whether it lies in its type's bin, the detection's error at its exposure, the tracking error
//! at the grasp (the cup's true place against the part's true grasp point when the valve opened)
//! and against time while the arm chased it.
//!
//! A trial is a part: trial `i` is part `i − first` of the belt run its group (`consecutive_loads`
//! parts) makes. Parts are put on the belt's upstream end one after another, `parts.gap_mm`
//! apart, with seeded type, offset across the belt and yaw; a part in a bin, or past the belt's
//! end, is taken out of the world once it has settled.

use std::collections::HashMap;
use std::time::Instant;

use image::{Rgb, RgbImage};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::imaging::{Imaging, project_outline};
use super::overlay::polyline;
use super::{TrialError, calibrate, stream};
use crate::calib::PinholeIntrinsics;
use crate::control::ControlError;
use crate::control::tracking::detect::DepthSource;
use crate::control::tracking::{RgbdShot, RgbdSource, TargetReport, TargetStatus, TrackingLoop, TrackingSetup};
use crate::port::{ArmIo, ArmObservation, CommandError};
use crate::render::{Camera, ColorInstance, ColorScene, RendererPool, RgbdCamera, RingLight};
use crate::scenario::{CameraSpec, Mount, Scenario, TrackingStrategy};
use crate::world::{FrameId, World};

/// Stream offsets of the UR5 twin's random streams (apart from the worlds' and the gantry
/// twin's).
const PARTS_STREAM: u64 = 1 << 44;
const CAMERA_STREAM: u64 = 1 << 45;
const HAND_EYE_STREAM: u64 = 1 << 46;
/// A part at rest in a bin for this long is taken out, s.
const SETTLE_S: f64 = 1.0;
/// The run ends this long after its last part was put on the belt plus its travel off the
/// belt's end, s, if the controller has not finished before.
const RUN_MARGIN_S: f64 = 30.0;
/// The tracking error is sampled every this many control periods.
const TRACE_EVERY: u32 = 4;

/// The pipeline's choices a UR5 run can make beyond the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ur5Options {
    /// Where depth comes from.
    pub depth: DepthSource,
    /// Override of `tracking.strategy`.
    pub strategy: Option<TrackingStrategy>,
}

impl Default for Ur5Options {
    fn default() -> Self {
        Ur5Options { depth: DepthSource::Stereo, strategy: None }
    }
}

/// Everything the belt runs of a UR5 scenario share: the imaging, the RGB-D module, the hand-eye
/// calibration done in the twin, the controller's setup.
#[derive(Debug)]
pub struct Ur5Twin {
    /// The scenario.
    pub scenario: Scenario,
    /// Renderer and meshes.
    pub imaging: Imaging,
    /// The RGB-D module as built.
    pub rgbd: RgbdCamera,
    /// The hand-eye calibration of the colour imager.
    pub hand_eye: calibrate::HandEyeRun,
    /// Truth: the RGB-D module's frame in tool0.
    pub true_module_in_flange: Isometry3<f64>,
    /// The controller's setup.
    pub setup: TrackingSetup,
}

/// The colour imager as a camera spec (for the hand-eye calibration's renders): its resolution,
/// its focal length in pixels (as 3 µm pixels behind the equivalent lens), its noise and gain.
fn color_camera_spec(scenario: &Scenario, rgbd: &RgbdCamera) -> CameraSpec {
    let r = &scenario.spec.cameras.rgbd;
    CameraSpec {
        resolution_px: r.color_resolution_px,
        pixel_pitch_um: 3.0,
        focal_length_mm: rgbd.color.fx * 3.0e-3,
        working_distance_mm: r.working_distance_mm,
        mount: Mount::Tool,
        position_mm: [0.0; 3],
        yaw_deg: 0.0,
        noise_sigma: r.color_noise_sigma,
        k1: 0.0,
        k2: 0.0,
        k3: 0.0,
        p1: 0.0,
        p2: 0.0,
        gain: r.color_gain,
        defocus_px: 0.0,
    }
}

/// The RGB-D module's nominal frame in tool0 (`cameras.rgbd.mount_mm`, `mount_rpy_deg`).
fn nominal_module_in_flange(scenario: &Scenario) -> Isometry3<f64> {
    let r = &scenario.spec.cameras.rgbd;
    let [rx, ry, rz] = r.mount_rpy_deg.map(f64::to_radians);
    Isometry3::from_parts(Translation3::from(Vector3::from(r.mount_mm) * 1e-3), UnitQuaternion::from_euler_angles(rx, ry, rz))
}

impl Ur5Twin {
    /// Start a renderer, calibrate the eye-in-hand camera, and set the controller up.
    pub fn new(scenario: &Scenario, options: Ur5Options) -> Result<Ur5Twin, TrialError> {
        Ur5Twin::with_imaging(Imaging::new(scenario)?, scenario, options)
    }

    /// As [`Ur5Twin::new`], rendering with `pool`'s renderer.
    pub fn shared(pool: &RendererPool, scenario: &Scenario, options: Ur5Options) -> Result<Ur5Twin, TrialError> {
        Ur5Twin::with_imaging(Imaging::shared(pool, scenario)?, scenario, options)
    }

    fn with_imaging(imaging: Imaging, scenario: &Scenario, options: Ur5Options) -> Result<Ur5Twin, TrialError> {
        let rgbd = RgbdCamera::from_spec(&scenario.spec.cameras.rgbd);
        let spec = color_camera_spec(scenario, &rgbd);
        let module = nominal_module_in_flange(scenario);
        let mut rng = stream(scenario.spec.seed, HAND_EYE_STREAM);
        let hand_eye = calibrate::hand_eye_calibration_of(scenario, &imaging, &spec, module * rgbd.module_from_color, &mut rng)?;
        let true_module_in_flange = hand_eye.true_camera_in_flange * rgbd.module_from_color.inverse();
        let c = &rgbd.color;
        let color = PinholeIntrinsics { fx_px: c.fx, fy_px: c.fy, cx_px: c.cx, cy_px: c.cy };
        let mut spec_file = scenario.spec.clone();
        if let Some(s) = options.strategy {
            spec_file.tracking.strategy = s;
        }
        let setup = TrackingSetup::from_spec(&spec_file, &scenario.frames, hand_eye.estimate.camera_in_flange, color, options.depth)?;
        Ok(Ur5Twin { scenario: scenario.clone(), imaging, rgbd, hand_eye, true_module_in_flange, setup })
    }

    /// The trials that run on one belt with trial `index`.
    pub fn group_of(&self, index: u64) -> std::ops::Range<u64> {
        let size = u64::from(self.scenario.spec.consecutive_loads.max(1));
        let first = index - index % size;
        first..(first + size).min(u64::from(self.scenario.spec.trials)).max(index + 1)
    }

    /// Run the belt of the group that starts at trial `first`: every part scored.
    pub fn run_group(&self, first: u64) -> Result<BeltRun, TrialError> {
        let group = self.group_of(first);
        self.run_belt(group.start, group.end - 1)
    }

    /// Parts `first..=last` on one belt in one world whose random stream is `first`'s.
    pub fn run_belt(&self, first: u64, last: u64) -> Result<BeltRun, TrialError> {
        let started = Instant::now();
        let spec = &self.scenario.spec;
        let mut world = World::for_trial(&self.scenario, first)?;
        let mut rng = stream(spec.seed ^ PARTS_STREAM, first);
        let plan: Vec<PartPlan> = (first..=last).map(|_| PartPlan::draw(spec, self.scenario.frames.len(), &mut rng)).collect();
        let belt_speed = spec.conveyor.speed_mm_s * 1e-3;
        let travel_total: f64 = plan.iter().skip(1).map(|p| p.gap_m).sum::<f64>() + spec.conveyor.length_mm * 1e-3;
        let limit_s = travel_total / belt_speed.max(1e-3) + RUN_MARGIN_S;
        let mut parts: Vec<PartState> = Vec::with_capacity(plan.len());
        let mut control = TrackingLoop::new(&self.setup);
        let mut cell = BeltCell { world: &mut world, twin: self, rng: stream(spec.seed ^ CAMERA_STREAM, first), exposures: Vec::new(), render_s: 0.0, suction_on_at: None };
        let mut physics_s = 0.0;
        let mut since_spawn_m = f64::INFINITY;
        let mut traces: HashMap<usize, Vec<[f64; 3]>> = HashMap::new();
        let mut tick = 0u32;
        let mut grasp_errors: HashMap<usize, f64> = HashMap::new();
        loop {
            let now = cell.world.time_s();
            // Put the next part on the belt when the last one has travelled its gap.
            if parts.len() < plan.len() && since_spawn_m >= plan[parts.len()].gap_m {
                let p = &plan[parts.len()];
                let id = cell.world.add_frame_at(p.model, self.spawn_pose(p))?;
                parts.push(PartState { id, model: p.model, spawned_s: now, resolved: None, in_bin_since: None });
                since_spawn_m = 0.0;
            }
            cell.suction_on_at = None;
            control.step(&mut cell)?;
            // Scoring: where the cup truly was when the valve opened, and the chase's error.
            if let Some(target) = control.tracking() {
                let reports = control.reports();
                if let Some(j) = match_part(&reports[target], &cell.exposures, &parts) {
                    let truth = cell.world.truth();
                    if let Some(f) = truth.frames.iter().find(|f| f.id == parts[j].id) {
                        let grasp = self.true_grasp(parts[j].model, &f.pose);
                        let cup = truth.suction_head.translation.vector;
                        let e = [(cup.x - grasp.x) * 1e3, (cup.y - grasp.y) * 1e3];
                        if cell.suction_on_at.is_some() {
                            grasp_errors.entry(j).or_insert(e[0].hypot(e[1]));
                        }
                        tick += 1;
                        if tick % TRACE_EVERY == 0 {
                            traces.entry(j).or_default().push([now - reports[target].tracking_s.unwrap_or(now), e[0], e[1]]);
                        }
                    }
                }
            }
            let t = Instant::now();
            cell.world.step();
            physics_s += t.elapsed().as_secs_f64();
            since_spawn_m += belt_speed * crate::world::DT_S;
            self.settle_parts(cell.world, &mut parts)?;
            let all_out = parts.len() == plan.len() && parts.iter().all(|p| p.resolved.is_some());
            if (all_out && control.is_idle()) || cell.world.time_s() > limit_s {
                break;
            }
        }
        let reports = control.reports();
        let exposures = std::mem::take(&mut cell.exposures);
        let (render_s, end_s) = (cell.render_s, cell.world.time_s());
        let truth = world.truth();
        // Each report's part: the true part nearest its detection at the exposure.
        let mut report_of: HashMap<usize, usize> = HashMap::new();
        for (k, r) in reports.iter().enumerate() {
            if let Some(j) = match_part(r, &exposures, &parts) {
                report_of.entry(j).or_insert(k);
            }
        }
        let wall_s = started.elapsed().as_secs_f64();
        let first_spawn = parts.first().map_or(0.0, |p| p.spawned_s);
        let mut runs = Vec::with_capacity(parts.len());
        for (j, p) in parts.iter().enumerate() {
            let report = report_of.get(&j).map(|&k| reports[k].clone());
            let detection_error_mm = report.as_ref().and_then(|r| {
                let e = exposures.iter().find(|e| e.time_s == r.detected_s)?;
                let true_pose = e.parts.iter().find(|(id, _)| *id == p.id)?.1;
                let top = true_pose * Point3::new(0.0, 0.0, self.scenario.frames[p.model].thickness_m);
                Some([r.centre_base_mm[0] - top.x * 1e3, r.centre_base_mm[1] - top.y * 1e3, r.centre_base_mm[2] - top.z * 1e3])
            });
            let in_bin = p.resolved.as_ref().and_then(|r| if let Resolved::InBin(b) = r { Some(*b) } else { None }).or_else(|| truth.frames.iter().find(|f| f.id == p.id).and_then(|f| f.in_bin));
            let outcome = classify(p, report.as_ref(), in_bin);
            let record = PartRecord {
                trial: first + j as u64,
                model: self.scenario.frames[p.model].name.clone(),
                outcome,
                strategy: self.setup.strategy,
                detection_error_mm: detection_error_mm.map(|e| e[0].hypot(e[1])),
                detection_error_xyz_mm: detection_error_mm,
                tracking_error_at_grasp_mm: grasp_errors.get(&j).copied(),
                cycle_s: report.as_ref().and_then(|r| Some(r.released_s? - r.tracking_s?)),
                truth: PartTruth { spawned_s: p.spawned_s, resolved_s: p.resolved_at(end_s), in_bin },
                pipeline: report,
                tracking_trace: traces.remove(&j).unwrap_or_default(),
                belt_clear_s: end_s - first_spawn,
                belt_run: first,
            };
            let frame = if record.outcome.class == PartClass::Success {
                None
            } else {
                record.pipeline.as_ref().and_then(|r| exposures.iter().find(|e| e.time_s == r.detected_s)).map(|e| self.annotate(e, p, record.pipeline.as_ref()))
            };
            runs.push(PartRun { record, frame });
        }
        Ok(BeltRun {
            parts: runs,
            wall: BeltWall { physics_s, render_s, vision_s: control.vision_wall_s, total_s: wall_s },
            simulated_s: end_s,
        })
    }

    /// A detection's colour frame with the part's true outline (green) and, where the pipeline
    /// detected it, the outline at the detected pose and type (red).
    fn annotate(&self, e: &Exposure, p: &PartState, report: Option<&TargetReport>) -> RgbImage {
        let mut img = e.color.clone();
        let base = self.base_in_cell();
        if let Some((_, pose)) = e.parts.iter().find(|(id, _)| *id == p.id) {
            polyline(&mut img, &project_outline(&e.camera, &self.scenario.frames[p.model], &(base * pose)), true, Rgb([40, 220, 40]));
        }
        if let Some(r) = report {
            let c = r.centre_base_mm.map(|v| v * 1e-3);
            let model = &self.scenario.frames[r.type_index];
            let detected = base * Isometry3::new(Vector3::new(c[0], c[1], c[2] - model.thickness_m), Vector3::z() * r.yaw_deg.to_radians());
            polyline(&mut img, &project_outline(&e.camera, model, &detected), true, Rgb([255, 40, 40]));
        }
        img
    }

    /// The nominal base pose in the cell (the scenario's).
    fn base_in_cell(&self) -> Isometry3<f64> {
        let u = &self.scenario.spec.ur5;
        Isometry3::new(Vector3::new(u.base_mm[0], u.base_mm[1], u.base_mm[2]) * 1e-3, Vector3::z() * u.base_yaw_deg.to_radians())
    }

    /// Where a planned part is put on the belt (its frame-local origin), cell frame.
    fn spawn_pose(&self, p: &PartPlan) -> Isometry3<f64> {
        let spec = &self.scenario.spec;
        let l = &spec.layout;
        let dir = spec.conveyor.direction_deg.to_radians();
        let (s, c) = dir.sin_cos();
        let along = spec.parts.spawn_mm * 1e-3;
        let x = l.loading_station_mm[0] * 1e-3 + c * along - s * p.across_m;
        let y = l.loading_station_mm[1] * 1e-3 + s * along + c * p.across_m;
        Isometry3::new(Vector3::new(x, y, l.belt_height_mm * 1e-3 + 1e-4), Vector3::z() * (dir + p.yaw_rad))
    }

    /// The true place of a part's grasp point (the pipeline's cup point of its true type, on its
    /// top face), cell frame.
    fn true_grasp(&self, model: usize, pose: &Isometry3<f64>) -> Point3<f64> {
        let g = self.setup.detector.parts[model].grasp_m;
        pose * Point3::new(g.x, g.y, self.scenario.frames[model].thickness_m)
    }

    /// Resolve the parts that have settled in a bin or left the belt's end, and take them out.
    fn settle_parts(&self, world: &mut World, parts: &mut [PartState]) -> Result<(), TrialError> {
        let spec = &self.scenario.spec;
        let now = world.time_s();
        let truth = world.truth();
        let half_length = spec.conveyor.length_mm * 1e-3 / 2.0;
        let dir = spec.conveyor.direction_deg.to_radians();
        let origin = Vector3::new(spec.layout.loading_station_mm[0] * 1e-3, spec.layout.loading_station_mm[1] * 1e-3, spec.layout.belt_height_mm * 1e-3);
        for p in parts.iter_mut().filter(|p| p.resolved.is_none()) {
            let Some(f) = truth.frames.iter().find(|f| f.id == p.id) else { continue };
            let d = f.pose.translation.vector - origin;
            let along = d.x * dir.cos() + d.y * dir.sin();
            if let Some(b) = f.in_bin {
                let since = *p.in_bin_since.get_or_insert(now);
                if now - since >= SETTLE_S {
                    p.resolved = Some(Resolved::InBin(b));
                    world.take_away_part(p.id)?;
                }
            } else {
                p.in_bin_since = None;
                if !f.held && (along > half_length || d.z < -0.05) {
                    p.resolved = Some(Resolved::Lost(now));
                    world.take_away_part(p.id)?;
                }
            }
        }
        Ok(())
    }
}

/// A part as drawn for the run.
#[derive(Debug, Clone, Copy)]
struct PartPlan {
    model: usize,
    gap_m: f64,
    across_m: f64,
    yaw_rad: f64,
}

impl PartPlan {
    fn draw(spec: &crate::scenario::ScenarioFile, types: usize, rng: &mut ChaCha8Rng) -> PartPlan {
        let p = &spec.parts;
        let [g0, g1] = p.gap_mm.map(|v| v * 1e-3);
        PartPlan {
            model: rng.random_range(0..types),
            gap_m: rng.random_range(g0..=g1),
            across_m: rng.random_range(-p.across_mm..=p.across_mm) * 1e-3,
            yaw_rad: rng.random_range(-p.yaw_deg..=p.yaw_deg).to_radians(),
        }
    }
}

/// How a part left the run.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Resolved {
    /// It settled in bin `k`.
    InBin(usize),
    /// It fell off the belt's end (or elsewhere) at this time.
    Lost(f64),
}

/// A part's state during the run (truth).
#[derive(Debug, Clone)]
struct PartState {
    id: FrameId,
    model: usize,
    spawned_s: f64,
    resolved: Option<Resolved>,
    in_bin_since: Option<f64>,
}

impl PartState {
    fn resolved_at(&self, end_s: f64) -> f64 {
        match self.resolved {
            Some(Resolved::Lost(t)) => t,
            _ => self.in_bin_since.unwrap_or(end_s),
        }
    }
}

/// One detection exposure: its time, the colour frame, the colour imager's true pose, the truth
/// of every part then (their frame-local origins in the robot's base frame).
#[derive(Debug, Clone)]
struct Exposure {
    time_s: f64,
    color: RgbImage,
    camera: Camera,
    parts: Vec<(FrameId, Isometry3<f64>)>,
}

/// The true part a report's detection was of: the nearest (in the plane) at its exposure, within
/// 40 mm.
fn match_part(report: &TargetReport, exposures: &[Exposure], parts: &[PartState]) -> Option<usize> {
    let c = report.centre_base_mm;
    let e = exposures.iter().find(|e| e.time_s == report.detected_s)?;
    e.parts
        .iter()
        .map(|(id, pose)| (id, ((pose.translation.x * 1e3 - c[0]).hypot(pose.translation.y * 1e3 - c[1]))))
        .filter(|(_, d)| *d < 40.0)
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .and_then(|(id, _)| parts.iter().position(|p| p.id == *id))
}

/// The UR5 cell's hardware as the controller drives it: the world's port and the rendered RGB-D
/// module on the true flange.
struct BeltCell<'a> {
    world: &'a mut World,
    twin: &'a Ur5Twin,
    rng: ChaCha8Rng,
    /// The exposures with the infrared pair (detections), with the truth then.
    exposures: Vec<Exposure>,
    render_s: f64,
    /// Set when the valve was opened this step.
    suction_on_at: Option<f64>,
}

impl ArmIo for BeltCell<'_> {
    fn move_arm(&mut self, joints_rad: [f64; 6], duration_s: f64) -> Result<(), CommandError> {
        self.world.port().move_arm(joints_rad, duration_s)
    }
    fn set_suction(&mut self, on: bool) {
        if on {
            self.suction_on_at = Some(self.world.time_s());
        }
        self.world.port().set_suction(on);
    }
    fn observe_arm(&self) -> Result<ArmObservation, CommandError> {
        self.world.observe_arm()
    }
}

impl RgbdSource for BeltCell<'_> {
    fn capture_rgbd(&mut self, with_ir: bool) -> Result<RgbdShot, ControlError> {
        let started = Instant::now();
        let twin = self.twin;
        let truth = self.world.truth();
        let tool0 = truth.arm_tool0.ok_or(ControlError::Command(CommandError::NoArm))?;
        let module = tool0 * twin.true_module_in_flange;
        let scene = twin.color_scene(&self.world.visual_poses());
        let fail = |e: crate::render::RenderError| ControlError::Capture { camera: crate::port::CameraId::Online, reason: e.to_string() };
        let shot = if with_ir {
            let f = twin.rgbd.render(&twin.imaging.renderer, &scene, &module, false, &mut self.rng).map_err(fail)?;
            // The truth at this exposure, in the base frame, for scoring the detections.
            let to_base = twin.base_in_cell().inverse();
            let parts = truth.frames.iter().map(|f| (f.id, to_base * f.pose)).collect();
            self.exposures.push(Exposure { time_s: truth.time_s, color: f.color.clone(), camera: twin.rgbd.color_camera(&module), parts });
            RgbdShot { color: f.color, ir: Some((f.ir_left, f.ir_right)) }
        } else {
            let camera = twin.rgbd.color_camera(&module);
            let color = twin.imaging.renderer.render_color(&scene, &camera, &twin.rgbd.color_sensor, &mut self.rng).map_err(fail)?;
            RgbdShot { color, ir: None }
        };
        self.render_s += started.elapsed().as_secs_f64();
        Ok(shot)
    }
}

impl Ur5Twin {
    /// The colour scene of the world's visual bodies: the belt and the parts in their types'
    /// colours (infrared albedo: their mean), lit by a ring light around the module.
    pub fn color_scene(&self, poses: &[crate::world::VisualPose]) -> ColorScene {
        use crate::world::VisualTag;
        let spec = &self.scenario.spec;
        let l = &spec.light;
        let belt_rgb = l.belt_color();
        let mean = |c: [f64; 3]| (c[0] + c[1] + c[2]) / 3.0;
        let instances = poses
            .iter()
            .filter_map(|v| match v.tag {
                VisualTag::Belt => Some(ColorInstance { mesh: self.imaging.meshes.belt, pose_world_from_model: v.pose * Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: belt_rgb, albedo_ir: mean(belt_rgb) }),
                VisualTag::Frame { model, .. } => {
                    let rgb = spec.parts.types.get(model).map_or(l.frame_color(), |t| t.rgb);
                    self.imaging.meshes.frames.get(model).map(|&mesh| ColorInstance { mesh, pose_world_from_model: v.pose, albedo_rgb: rgb, albedo_ir: mean(rgb) })
                }
                _ => None,
            })
            .collect();
        let light = RingLight { intensity: l.ring_intensity, radius_m: l.ring_radius_mm * 1e-3, ambient: l.ambient, working_distance_m: spec.cameras.rgbd.working_distance_mm * 1e-3 };
        ColorScene { instances, light }
    }
}

/// How a part ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PartClass {
    /// In its type's bin.
    Success,
    /// In another type's bin.
    WrongBin,
    /// The camera never detected it.
    NotDetected,
    /// Detected, but not picked before it left the reachable window (or no plan reached it).
    Missed,
    /// Picked at, but the cup did not seal or lost it.
    GraspFailed,
    /// Carried, but it did not end in a bin.
    Dropped,
}

impl PartClass {
    /// The class's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            PartClass::Success => "success",
            PartClass::WrongBin => "wrong_bin",
            PartClass::NotDetected => "not_detected",
            PartClass::Missed => "missed",
            PartClass::GraspFailed => "grasp_failed",
            PartClass::Dropped => "dropped",
        }
    }
}

/// A part's outcome and its cause.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartOutcome {
    /// The class.
    pub class: PartClass,
    /// Why, in words (empty on success).
    pub cause: String,
}

/// Classify a part from the bin it lies in and what the pipeline did with it.
fn classify(p: &PartState, report: Option<&TargetReport>, in_bin: Option<usize>) -> PartOutcome {
    let fail = |class, cause: String| PartOutcome { class, cause };
    match (in_bin, report) {
        (Some(b), _) if b == p.model => PartOutcome { class: PartClass::Success, cause: String::new() },
        (Some(b), r) => fail(PartClass::WrongBin, format!("in bin {b}, not {}{}", p.model, r.map_or(String::new(), |r| format!(" (detected as {})", r.part_type)))),
        (None, None) => fail(PartClass::NotDetected, "the camera never detected it".into()),
        (None, Some(r)) => match &r.status {
            TargetStatus::Missed { reason } => fail(PartClass::Missed, reason.clone()),
            TargetStatus::Failed { reason } => fail(PartClass::GraspFailed, reason.clone()),
            TargetStatus::Queued | TargetStatus::Active => fail(PartClass::Missed, "still waiting for the arm when the run ended".into()),
            TargetStatus::Placed => fail(PartClass::Dropped, "let go over its bin, but not in it".into()),
        },
    }
}

/// The truth about a part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartTruth {
    /// When it was put on the belt, s.
    pub spawned_s: f64,
    /// When it settled in a bin or left the belt, s.
    pub resolved_s: f64,
    /// The bin it lies in.
    pub in_bin: Option<usize>,
}

/// One line of a UR5 run's `trials.jsonl` (deterministic: no wall-clock times).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartRecord {
    /// Trial index (the part).
    pub trial: u64,
    /// Its true type (the frame model's name).
    pub model: String,
    /// Outcome.
    pub outcome: PartOutcome,
    /// The tracking strategy.
    pub strategy: TrackingStrategy,
    /// Detection error in the plane, mm: the detected outline centre minus the true one, at the
    /// exposure.
    pub detection_error_mm: Option<f64>,
    /// The same along x, y, z of the base frame, mm.
    pub detection_error_xyz_mm: Option<[f64; 3]>,
    /// Tracking error at the grasp: the cup's true centre against the part's true grasp point in
    /// the plane when the valve opened, mm.
    pub tracking_error_at_grasp_mm: Option<f64>,
    /// Simulated time from the start of tracking to the release over the bin, s.
    pub cycle_s: Option<f64>,
    /// The truth.
    pub truth: PartTruth,
    /// What the pipeline detected and did.
    pub pipeline: Option<TargetReport>,
    /// The tracking error against time while the arm chased it: `[t since tracking began s,
    /// error x mm, error y mm]` (cell frame), every few control periods.
    pub tracking_trace: Vec<[f64; 3]>,
    /// The belt run's time to clear the belt (first part on it to the last one resolved), s.
    pub belt_clear_s: f64,
    /// The first trial of its belt run.
    pub belt_run: u64,
}


/// A finished part: its record and, for a failure, the colour frame it was detected in, with
/// the part's true outline (green) and the detected one (red) drawn over it.
#[derive(Debug, Clone)]
pub struct PartRun {
    /// The record.
    pub record: PartRecord,
    /// The detection's annotated colour frame (failures only).
    pub frame: Option<RgbImage>,
}

/// Wall-clock of a belt run by stage, s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BeltWall {
    /// Stepping the physics.
    pub physics_s: f64,
    /// Rendering.
    pub render_s: f64,
    /// Detection.
    pub vision_s: f64,
    /// The whole run.
    pub total_s: f64,
}

/// A finished belt run.
#[derive(Debug, Clone)]
pub struct BeltRun {
    /// Its parts, in trial order.
    pub parts: Vec<PartRun>,
    /// Wall-clock by stage.
    pub wall: BeltWall,
    /// Simulated time of the run, s.
    pub simulated_s: f64,
}
