//! The UR5 conveyor cell's controller (seed 001): an eye-in-hand RGB-D camera watching the belt
//! from a waiting pose, parts detected and located in the robot's base frame ([`detect`]), and
//! each one tracked and picked while it moves — by the paper's PID chase (§2.6, eqs. 8–14,
//! [`pid`]) or by industrial conveyor tracking (the belt encoder's "belt variable" and the
//! detection give the part's predicted pose; planned Cartesian lines in the belt's moving frame
//! intercept it, match its speed, descend, grasp and lift) — then placed into its type's bin.
//! A part that would leave the reachable window before it can be grasped is missed, not waited
//! for; a plan that would bring the arm or its tool too near the belt or a bin is refused.
//!
//! [`TrackingLoop::step`] is called once per world step and acts at the control rate
//! (`tracking.rate_hz`); it reaches the cell only through [`crate::port::ArmIo`] and the
//! [`RgbdSource`] it is handed, and knows only the scenario's nominal specs and its own hand-eye
//! calibration.

pub mod detect;
pub mod pid;

use std::f64::consts::PI;

use image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use super::ControlError;
use super::arm::collision::{CellObstacles, Clearance, Obstacle, ToolGeometry};
use super::arm::trajectory::{CartesianLimits, CartesianLine, JointLimits, JointMove, PlanError};
use super::arm::{ArmModel, tool_down};
use crate::port::{ArmIo, ArmObservation};
use crate::scenario::{FrameModel, ScenarioFile, Segmentation, TrackingStrategy};
use crate::vision::parts::{Segment, Template};
use crate::vision::stereo::{StereoMatcher, StereoParams, StereoRig, depth_from_disparity, register_depth};
use detect::{Detection, Detector, PartSpec};
use pid::Pid;

/// How long the cup may take to seal once the valve opens, s.
const SEAL_TIMEOUT_S: f64 = 0.4;
/// How long the valve stays off over a bin before the arm leaves, s.
const RELEASE_DWELL_S: f64 = 0.25;
/// Height above the bin's rim the part is let go from, m.
const DROP_ABOVE_RIM_M: f64 = 0.05;
/// Height of the tool's tip above the belt when it carries a part away, m.
const CARRY_HEIGHT_M: f64 = 0.16;
/// A region within this distance of a known part's predicted place is that part, m.
const SAME_PART_M: f64 = 0.025;
/// The PID lowers and raises its height target at this speed, m/s.
const PID_Z_SPEED_M_S: f64 = 0.12;
/// The PID is at the grasp height when its height error is below this, m.
const PID_Z_TOLERANCE_M: f64 = 0.0008;
/// Clearance the arm's links keep to the belt and the bins, m.
const ARM_MARGIN_M: f64 = 0.02;
/// Time the approach is expected to take at most when a target is chosen, s (its window check).
const APPROACH_ESTIMATE_S: f64 = 1.2;
/// The acceleration with which the tool takes up the belt's speed at the start of an intercept,
/// and gives it up after a lift, m/s².
const BELT_SPEED_ACCEL_M_S2: f64 = 0.5;

/// One exposure of the RGB-D module: the colour frame, and the infrared pair when it was asked
/// for (depth is measured from it).
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdShot {
    /// The colour frame.
    pub color: RgbImage,
    /// The left and right infrared frames.
    pub ir: Option<(GrayImage, GrayImage)>,
}

/// The eye-in-hand RGB-D camera as the controller sees it: exposures now.
pub trait RgbdSource {
    /// Expose now; with `with_ir`, the infrared pair too.
    fn capture_rgbd(&mut self, with_ir: bool) -> Result<RgbdShot, ControlError>;
}

/// Everything the UR5 cell's controller is connected to.
pub trait ArmHardware: ArmIo + RgbdSource {}

impl<T: ArmIo + RgbdSource> ArmHardware for T {}

/// The belt as the controller knows it (nominal, in the base frame).
#[derive(Debug, Clone, PartialEq)]
pub struct BeltModel {
    /// The belt surface's origin (the layout's `loading_station_mm`), base frame, m.
    pub origin: Point3<f64>,
    /// The direction of travel, a unit vector in the base frame's x/y plane.
    pub direction: Vector3<f64>,
    /// The nominal speed, m/s.
    pub speed_m_s: f64,
    /// The encoder's travel per count, m.
    pub m_per_count: f64,
    /// The reachable window, `[start, end]` m along the belt from its origin.
    pub window_m: [f64; 2],
}

impl BeltModel {
    /// How far along the belt a point lies from its origin, m.
    pub fn along(&self, p: &Point3<f64>) -> f64 {
        (p - self.origin).dot(&self.direction)
    }

    /// The belt's travel between two encoder readings, as a displacement, m.
    pub fn travel(&self, from_counts: i64, to_counts: i64) -> Vector3<f64> {
        self.direction * ((to_counts - from_counts) as f64 * self.m_per_count)
    }
}

/// The RGB-D module's depth as the controller measures it: its stereo pair's nominal geometry
/// (the data sheet's), the matcher's settings, and where its colour imager sits.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthSetup {
    /// The rectified infrared pair.
    pub rig: StereoRig,
    /// Block matching over the module's depth range.
    pub params: StereoParams,
    /// The colour imager's frame from the left infrared imager's (the depth frame).
    pub color_from_ir: Isometry3<f64>,
    /// The colour frames' size, px.
    pub color_size: (u32, u32),
}

impl DepthSetup {
    /// The module of the scenario's `cameras.rgbd`, as its data sheet gives it.
    pub fn from_spec(spec: &crate::scenario::RgbdSpec) -> Result<DepthSetup, ControlError> {
        let [w, h] = spec.ir_resolution_px;
        let f = spec.ir_focal_px();
        let rig = StereoRig { intrinsics: crate::calib::PinholeIntrinsics { fx_px: f, fy_px: f, cx_px: (w as f64 - 1.0) / 2.0, cy_px: (h as f64 - 1.0) / 2.0 }, baseline_m: spec.baseline_mm * 1e-3 };
        let [near, far] = spec.depth_range_mm.map(|v| v * 1e-3);
        let params = StereoParams::for_depth_range(&rig, near, far)?;
        let color_from_ir = Isometry3::translation(-spec.color_position_mm[0] * 1e-3, -spec.color_position_mm[1] * 1e-3, -spec.color_position_mm[2] * 1e-3);
        Ok(DepthSetup { rig, params, color_from_ir, color_size: (spec.color_resolution_px[0], spec.color_resolution_px[1]) })
    }

    /// The depth measured from an infrared pair, registered to the colour imager.
    pub fn measure(&self, matcher: &mut StereoMatcher, left: &GrayImage, right: &GrayImage, color: &crate::calib::PinholeIntrinsics) -> Result<detect::ColorDepth, ControlError> {
        let disparity = matcher.disparity(left, right, &self.params)?;
        let depth = depth_from_disparity(&disparity, &self.rig);
        Ok(register_depth(&depth, &self.rig.intrinsics, color, self.color_size, &self.color_from_ir))
    }
}

/// The controller's setup: the nominal arm and cell, its calibration, the parts it knows.
#[derive(Debug, Clone)]
pub struct TrackingSetup {
    /// The arm's nominal model.
    pub arm: ArmModel,
    /// The colour imager in the flange frame (the hand-eye calibration's result).
    pub camera_in_flange: Isometry3<f64>,
    /// The detector.
    pub detector: Detector,
    /// The belt.
    pub belt: BeltModel,
    /// Each part type's bin: the point its grasp point is let go over, base frame, m.
    pub drop_points: Vec<Point3<f64>>,
    /// The strategy.
    pub strategy: TrackingStrategy,
    /// The control period, s.
    pub period_s: f64,
    /// The camera polling period while waiting, s.
    pub detect_period_s: f64,
    /// PID gains per axis (eq. 14).
    pub gains: [[f64; 3]; 3],
    /// The PID descends after its horizontal error stays below this, m ...
    pub match_tolerance_m: f64,
    /// ... for this long, s.
    pub match_time_s: f64,
    /// The cup's height above the part's top face while matching, m.
    pub hover_m: f64,
    /// How far the cup presses into the part at the grasp, m.
    pub press_m: f64,
    /// tool0 to the cup's lip, m.
    pub tool_length_m: f64,
    /// The tool's and camera's collision geometry.
    pub tool: ToolGeometry,
    /// The belt and the bins.
    pub obstacles: CellObstacles,
    /// Joint limits of the planner.
    pub joint_limits: JointLimits,
    /// Cartesian limits of the planner.
    pub cartesian_limits: CartesianLimits,
    /// The waiting pose's joints.
    pub wait_joints: [f64; 6],
    /// The tool's yaw about the vertical (kept throughout), rad.
    pub tool_yaw_rad: f64,
    /// The module's depth measurement.
    pub depth: DepthSetup,
}

impl TrackingSetup {
    /// The setup of a UR5 cell from its scenario's nominal specs, its frame models (drawings)
    /// and the hand-eye calibration's colour-imager mount; `color` is the colour imager's nominal
    /// intrinsics.
    pub fn from_spec(spec: &ScenarioFile, models: &[FrameModel], camera_in_flange: Isometry3<f64>, color: crate::calib::PinholeIntrinsics, depth: detect::DepthSource) -> Result<TrackingSetup, ControlError> {
        let arm = ArmModel::ur5();
        let u = &spec.ur5;
        let base_in_cell = Isometry3::new(Vector3::new(u.base_mm[0], u.base_mm[1], u.base_mm[2]) * 1e-3, Vector3::z() * u.base_yaw_deg.to_radians());
        let to_base = base_in_cell.inverse();
        let l = &spec.layout;
        let c = &spec.conveyor;
        let dir_cell = Vector3::new(c.direction_deg.to_radians().cos(), c.direction_deg.to_radians().sin(), 0.0);
        let origin = to_base * Point3::new(l.loading_station_mm[0] * 1e-3, l.loading_station_mm[1] * 1e-3, l.belt_height_mm * 1e-3);
        let direction = to_base.rotation * dir_cell;
        let t = &spec.tracking;
        let belt = BeltModel { origin, direction, speed_m_s: c.speed_mm_s * 1e-3, m_per_count: c.encoder_mm_per_count * 1e-3, window_m: t.window_mm.map(|v| v * 1e-3) };
        let parts = models
            .iter()
            .zip(&spec.parts.types)
            .map(|(m, ty)| {
                let template = Template::new(m.outline.to_polygon(1e-4), m.holes.iter().map(|h| h.to_polygon(1e-4)).collect());
                let grasp_m = cup_point(&template, u.cup_radius_mm * 1e-3);
                let segment = match ty.segment {
                    Segmentation::Hsv => Segment::around(ty.rgb, 20.0),
                    Segmentation::Grey => Segment::Grey { max_s: 0.25 },
                };
                PartSpec { name: m.name.clone(), segment, template, thickness_m: m.thickness_m, grasp_m }
            })
            .collect();
        let detector = Detector { parts, color, params: Default::default(), belt_z_m: origin.z, min_score: 0.75, depth };
        let [bl, bw, bh] = spec.parts.bin_size_mm.map(|v| v * 1e-3);
        let mut obstacles = vec![Obstacle {
            name: "belt".into(),
            pose: Isometry3::from_parts(Translation3::from(origin.coords - Vector3::z() * 0.05), nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), direction.y.atan2(direction.x))),
            half_extents: Vector3::new(c.length_mm * 1e-3 / 2.0, c.width_mm * 1e-3 / 2.0, 0.05),
        }];
        let mut drop_points = Vec::new();
        for (k, ty) in spec.parts.types.iter().enumerate() {
            let floor = to_base * Point3::new(ty.bin_mm[0] * 1e-3, ty.bin_mm[1] * 1e-3, l.belt_height_mm * 1e-3);
            obstacles.push(Obstacle { name: format!("bin {k}"), pose: Isometry3::translation(floor.x, floor.y, floor.z + bh / 2.0), half_extents: Vector3::new(bl / 2.0 + 0.004, bw / 2.0 + 0.004, bh / 2.0) });
            drop_points.push(Point3::new(floor.x, floor.y, floor.z + bh + DROP_ABOVE_RIM_M));
        }
        let obstacles = CellObstacles { obstacles, arm_margin_m: ARM_MARGIN_M, tool_margin_m: 0.0 };
        let rgbd = &spec.cameras.rgbd;
        let module_at = Point3::from(Vector3::from(rgbd.mount_mm) * 1e-3);
        let tool = ToolGeometry::straight(u.tool_length_mm * 1e-3, 0.02, module_at, 0.015);
        let joint_limits = JointLimits { speed_rad_s: [u.joint_speed_deg_s.to_radians(); 6], accel_rad_s2: [u.joint_accel_deg_s2.to_radians(); 6] };
        let cartesian_limits = CartesianLimits { speed_m_s: u.tool_speed_mm_s * 1e-3, accel_m_s2: u.tool_accel_mm_s2 * 1e-3, angular_speed_rad_s: 2.0, angular_accel_rad_s2: 8.0 };
        let tool_yaw_rad = direction.y.atan2(direction.x);
        let mut setup = TrackingSetup {
            arm,
            camera_in_flange,
            detector,
            belt,
            drop_points,
            strategy: t.strategy,
            period_s: 1.0 / t.rate_hz,
            detect_period_s: 1.0 / t.detect_hz,
            gains: [t.kp, t.ki, t.kd],
            match_tolerance_m: t.match_tolerance_mm * 1e-3,
            match_time_s: t.match_time_s,
            hover_m: t.hover_mm * 1e-3,
            press_m: t.press_mm * 1e-3,
            tool_length_m: u.tool_length_mm * 1e-3,
            tool,
            obstacles,
            joint_limits,
            cartesian_limits,
            wait_joints: [0.0; 6],
            tool_yaw_rad,
            depth: DepthSetup::from_spec(rgbd)?,
        };
        setup.wait_joints = setup.wait_pose(t.wait_mm * 1e-3, t.camera_height_mm * 1e-3)?;
        Ok(setup)
    }

    /// The waiting pose: the colour imager `height_m` above the belt's middle, `along_m` along it,
    /// looking down (the configuration nearest an elbow-up, wrist-down reference).
    fn wait_pose(&self, along_m: f64, height_m: f64) -> Result<[f64; 6], ControlError> {
        let look = self.belt.origin + self.belt.direction * along_m + Vector3::z() * height_m;
        let rot = tool_down(self.tool_yaw_rad);
        // tool0 such that the camera (camera_in_flange) sits at `look`.
        let tool0 = Isometry3::from_parts(Translation3::from(look.coords - rot * self.camera_in_flange.translation.vector), rot);
        let reference = self.reference_joints(&look);
        self.arm.nearest(&tool0, &reference).map_err(|e| ControlError::Unreachable { what: "the waiting pose".into(), reason: e.to_string() })
    }

    /// An elbow-up, wrist-down joint vector turned toward `p` (base frame): the configuration
    /// the planner prefers.
    fn reference_joints(&self, p: &Point3<f64>) -> [f64; 6] {
        // The UR's arm reaches along −x of joint 1's frame at θ₁ = 0.
        let q1 = p.y.atan2(p.x) + PI;
        [super::arm::wrap_pi(q1), -1.9, 1.9, -1.57, -1.57, 0.0]
    }

    /// tool0 with the cup's lip at `tip` (base frame), tool down at the setup's yaw.
    pub fn tool0_for_tip(&self, tip: &Point3<f64>) -> Isometry3<f64> {
        let rot = tool_down(self.tool_yaw_rad);
        Isometry3::from_parts(Translation3::from(tip.coords - rot * Vector3::z() * self.tool_length_m), rot)
    }

    /// The cup's lip at joints `q`, base frame.
    pub fn tip(&self, q: &[f64; 6]) -> Point3<f64> {
        self.arm.forward(q) * Point3::new(0.0, 0.0, self.tool_length_m)
    }

    /// The colour imager's pose in the base frame at joints `q`.
    pub fn camera_in_base(&self, q: &[f64; 6]) -> Isometry3<f64> {
        self.arm.forward(q) * self.camera_in_flange
    }
}

/// Where a single suction cup of `radius_m` goes on a part: of the points on a 1 mm grid over the
/// top face whose cup lies wholly on material (checked at 16 points on its rim and its centre),
/// the one nearest the material's centroid (a cup far from it cannot carry the part's moment).
pub fn cup_point(template: &Template, radius_m: f64) -> crate::geom::P2 {
    use crate::geom::P2;
    let fits = |p: P2| template.on_material(p) && (0..16).all(|k| {
        let a = k as f64 * PI / 8.0;
        template.on_material(P2::new(p.x + radius_m * 1.05 * a.cos(), p.y + radius_m * 1.05 * a.sin()))
    });
    let c = template.centroid_m;
    if fits(c) {
        return c;
    }
    let (lo, hi) = template.outline.bounding_box();
    let step = 1e-3;
    let mut best: Option<(f64, P2)> = None;
    let mut y = lo.y;
    while y <= hi.y {
        let mut x = lo.x;
        while x <= hi.x {
            let p = P2::new(x, y);
            let d = (p - c).norm();
            if best.is_none_or(|(bd, _)| d < bd) && fits(p) {
                best = Some((d, p));
            }
            x += step;
        }
        y += step;
    }
    best.map_or(c, |(_, p)| p)
}

/// What became of a part the controller detected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "status")]
pub enum TargetStatus {
    /// Detected, not yet tracked.
    Queued,
    /// Being tracked and picked.
    Active,
    /// Let go over its bin.
    Placed,
    /// Not picked: it would have left the reachable window first, or no plan reached it.
    Missed {
        /// Why.
        reason: String,
    },
    /// Picked at, but not carried to the bin.
    Failed {
        /// Why.
        reason: String,
    },
}

/// One part as the controller saw and handled it (deterministic: simulated times only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetReport {
    /// The detected type's name.
    pub part_type: String,
    /// Its index.
    pub type_index: usize,
    /// The exposure it was detected in, s.
    pub detected_s: f64,
    /// The belt encoder at that exposure.
    pub detected_counts: i64,
    /// The outline centre in the image, px.
    pub centre_px: [f64; 2],
    /// The part's angle in the image, degrees.
    pub angle_deg: f64,
    /// The template match's score.
    pub score: f64,
    /// The outline centre's position in the base frame at the exposure, mm.
    pub centre_base_mm: [f64; 3],
    /// The grasp point's position in the base frame at the exposure, mm.
    pub grasp_base_mm: [f64; 3],
    /// The part's yaw in the base frame, degrees.
    pub yaw_deg: f64,
    /// The top face's measured depth, mm.
    pub depth_mm: f64,
    /// When tracking began, s.
    pub tracking_s: Option<f64>,
    /// When the valve opened at the grasp, s.
    pub grasp_s: Option<f64>,
    /// When the cup sealed, s.
    pub sealed_s: Option<f64>,
    /// When the part was let go over its bin, s.
    pub released_s: Option<f64>,
    /// What became of it.
    pub status: TargetStatus,
}

/// A detected part being handled: the detection and its report.
#[derive(Debug, Clone)]
struct Target {
    detection: Detection,
    report: TargetReport,
}

/// A Cartesian segment of conveyor tracking (in the belt's moving frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Approach,
    Descend,
    Hold,
    Lift,
}

/// The PID chase's stages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Chase {
    Match,
    Descend,
    Hold,
    Lift,
}

/// What the controller is doing.
#[derive(Debug, Clone)]
enum Phase {
    /// A joint move to the waiting pose.
    ToWait { mv: JointMove, start_s: f64 },
    /// At the waiting pose, polling the camera.
    Waiting,
    /// Conveyor tracking: a line in the belt's frame; the frame's motion taken up over `blend_s`
    /// from the start.
    Line { target: usize, stage: Stage, line: CartesianLine, start_s: f64, start_counts: i64, holding_since: Option<f64>, blend_s: f64 },
    /// After the lift: the tool gives up the belt's speed smoothly before it carries the part off.
    Leave { target: usize, from: Isometry3<f64>, velocity: Vector3<f64>, start_s: f64, duration_s: f64 },
    /// The PID chase.
    Pid { target: usize, chase: Chase, pid: Pid, command: Point3<f64>, z_target: f64, matched_s: f64 },
    /// A joint move carrying a part to its bin.
    ToBin { target: usize, mv: JointMove, start_s: f64 },
    /// The valve off over the bin.
    Release { target: usize, until_s: f64 },
}

/// Why an error a cycle recovers from ended the handling of a target.
fn plan_reason(what: &str, e: &PlanError) -> String {
    format!("{what}: {e}")
}

/// The tracking loop: one instance runs a whole belt run.
#[derive(Debug)]
pub struct TrackingLoop<'s> {
    setup: &'s TrackingSetup,
    phase: Phase,
    targets: Vec<Target>,
    /// The joints last commanded.
    command: [f64; 6],
    next_tick_s: f64,
    next_poll_s: f64,
    started: bool,
    /// Wall-clock spent in vision (detection), s (not part of any record).
    pub vision_wall_s: f64,
    /// The stereo matcher's scratch memory.
    matcher: StereoMatcher,
}

impl<'s> TrackingLoop<'s> {
    /// A loop with nothing detected yet; its first step sends the arm to the waiting pose.
    pub fn new(setup: &'s TrackingSetup) -> TrackingLoop<'s> {
        TrackingLoop { setup, phase: Phase::Waiting, targets: Vec::new(), command: setup.wait_joints, next_tick_s: 0.0, next_poll_s: 0.0, started: false, vision_wall_s: 0.0, matcher: StereoMatcher::default() }
    }

    /// Every detected part's report so far, in detection order.
    pub fn reports(&self) -> Vec<TargetReport> {
        self.targets.iter().map(|t| t.report.clone()).collect()
    }

    /// The target being tracked (its index in [`TrackingLoop::reports`]) while the arm chases,
    /// matches, descends or holds it.
    pub fn tracking(&self) -> Option<usize> {
        match &self.phase {
            Phase::Line { target, stage, .. } if *stage != Stage::Lift => Some(*target),
            Phase::Pid { target, chase, .. } if *chase != Chase::Lift => Some(*target),
            _ => None,
        }
    }

    /// Whether the arm is idle at the waiting pose with nothing queued.
    pub fn is_idle(&self) -> bool {
        matches!(self.phase, Phase::Waiting) && !self.targets.iter().any(|t| t.report.status == TargetStatus::Queued)
    }

    /// Advance the controller: called once per world step; acts at the control rate.
    pub fn step(&mut self, hw: &mut dyn ArmHardware) -> Result<(), ControlError> {
        let obs = hw.observe_arm()?;
        if obs.time_s + 1e-9 < self.next_tick_s {
            return Ok(());
        }
        // Ticks on the rate's grid: the world's steps make them come a little late, never drift.
        self.next_tick_s = if self.next_tick_s + self.setup.period_s > obs.time_s { self.next_tick_s + self.setup.period_s } else { obs.time_s + self.setup.period_s };
        if !self.started {
            self.started = true;
            self.command = obs.joints_rad;
            self.to_wait(obs.time_s)?;
        }
        let phase = std::mem::replace(&mut self.phase, Phase::Waiting);
        self.phase = self.advance(phase, &obs, hw)?;
        Ok(())
    }

    /// Plan a joint move from the last command to the waiting pose.
    fn to_wait(&mut self, now: f64) -> Result<(), ControlError> {
        let mv = JointMove::plan(self.command, self.setup.wait_joints, &self.setup.joint_limits).map_err(|e| ControlError::Unreachable { what: "the waiting pose".into(), reason: e.to_string() })?;
        self.phase = Phase::ToWait { mv, start_s: now };
        Ok(())
    }

    /// Servo the joints to `q` over one control period.
    fn servo(&mut self, hw: &mut dyn ArmHardware, q: [f64; 6]) -> Result<(), ControlError> {
        hw.move_arm(q, self.setup.period_s)?;
        self.command = q;
        Ok(())
    }

    /// One control tick of the current phase; returns the next phase.
    fn advance(&mut self, phase: Phase, obs: &ArmObservation, hw: &mut dyn ArmHardware) -> Result<Phase, ControlError> {
        let now = obs.time_s;
        let s = self.setup;
        Ok(match phase {
            Phase::ToWait { mv, start_s } => {
                let t = now - start_s + s.period_s;
                self.servo(hw, mv.at(t).0)?;
                if t >= mv.duration_s() {
                    self.next_poll_s = now;
                    Phase::Waiting
                } else {
                    Phase::ToWait { mv, start_s }
                }
            }
            Phase::Waiting => {
                if now + 1e-9 >= self.next_poll_s {
                    self.next_poll_s = now + s.detect_period_s;
                    self.poll(obs, hw)?;
                }
                self.start_next(obs)?
            }
            Phase::Line { target, stage, line, start_s, start_counts, holding_since, blend_s } => self.line_tick(target, stage, line, start_s, start_counts, holding_since, blend_s, obs, hw)?,
            Phase::Leave { target, from, velocity, start_s, duration_s } => {
                let t = (now - start_s).min(duration_s);
                let pose = Isometry3::from_parts(Translation3::from(from.translation.vector + velocity * (t - t * t / (2.0 * duration_s))), from.rotation);
                match s.arm.nearest(&pose, &self.command) {
                    Ok(q) => self.servo(hw, q)?,
                    Err(e) => return self.give_up(target, TargetStatus::Failed { reason: format!("leaving the belt left the arm's reach: {e}") }, hw, now),
                }
                if t >= duration_s { self.carry(target, now, hw)? } else { Phase::Leave { target, from, velocity, start_s, duration_s } }
            }
            Phase::Pid { target, chase, pid, command, z_target, matched_s } => self.pid_tick(target, chase, pid, command, z_target, matched_s, obs, hw)?,
            Phase::ToBin { target, mv, start_s } => {
                if !obs.cup_sealed {
                    return self.give_up(target, TargetStatus::Failed { reason: "the cup lost the part on the way to the bin".into() }, hw, now);
                }
                let t = now - start_s + s.period_s;
                self.servo(hw, mv.at(t).0)?;
                if t >= mv.duration_s() {
                    hw.set_suction(false);
                    self.targets[target].report.released_s = Some(now);
                    Phase::Release { target, until_s: now + RELEASE_DWELL_S }
                } else {
                    Phase::ToBin { target, mv, start_s }
                }
            }
            Phase::Release { target, until_s } => {
                if now >= until_s {
                    self.targets[target].report.status = TargetStatus::Placed;
                    self.after_part(now)?
                } else {
                    Phase::Release { target, until_s }
                }
            }
        })
    }

    /// Back to waiting (or straight on to the next queued part, from where the arm is).
    fn after_part(&mut self, now: f64) -> Result<Phase, ControlError> {
        self.to_wait(now)?;
        Ok(std::mem::replace(&mut self.phase, Phase::Waiting))
    }

    /// Take a picture; queue the parts fully in view that are not known yet and have reached the
    /// detection zone (within a polling period's travel of the image centre, or past it).
    fn poll(&mut self, obs: &ArmObservation, hw: &mut dyn ArmHardware) -> Result<(), ControlError> {
        let started = std::time::Instant::now();
        let s = self.setup;
        let shot = hw.capture_rgbd(false)?;
        let camera = s.camera_in_base(&obs.joints_rad);
        let blobs = s.detector.blobs(&shot.color);
        let c = &s.detector.color;
        // The belt's direction in the image, and the zone's start upstream of the centre.
        let d_cam = camera.rotation.inverse() * s.belt.direction;
        let d_img = nalgebra::Vector2::new(d_cam.x, d_cam.y).normalize();
        let depth_guess = (camera.translation.z - s.belt.origin.z).max(0.05);
        let zone_px = 1.2 * s.belt.speed_m_s * s.detect_period_s * c.fx_px / depth_guess + 15.0;
        let known: Vec<Point3<f64>> = self.targets.iter().filter(|t| t.report.status == TargetStatus::Queued || t.report.status == TargetStatus::Active).map(|t| self.predicted_centre(t, obs.belt_counts)).collect();
        let fresh: Vec<_> = blobs
            .into_iter()
            .filter(|b| {
                let along = (b.centroid_px[0] - c.cx_px) * d_img.x + (b.centroid_px[1] - c.cy_px) * d_img.y;
                let ray = camera.rotation * Vector3::new((b.centroid_px[0] - c.cx_px) / c.fx_px, (b.centroid_px[1] - c.cy_px) / c.fy_px, 1.0);
                let t = (s.belt.origin.z - camera.translation.z) / ray.z;
                let on_belt = Point3::from(camera.translation.vector + ray * t);
                along >= -zone_px && !known.iter().any(|k| (k.xy() - on_belt.xy()).norm() < SAME_PART_M)
            })
            .collect();
        if !fresh.is_empty() {
            // The module's full exposure (colour and the infrared pair) of the part in view.
            let shot = hw.capture_rgbd(true)?;
            let depth = match (&shot.ir, s.detector.depth) {
                (Some((left, right)), detect::DepthSource::Stereo) => Some(s.depth.measure(&mut self.matcher, left, right, &s.detector.color)?),
                _ => None,
            };
            let (found, _rejected) = s.detector.locate(&fresh, &camera, depth.as_ref());
            for d in found {
                let p = |v: &Point3<f64>| [v.x * 1e3, v.y * 1e3, v.z * 1e3];
                let report = TargetReport {
                    part_type: s.detector.parts[d.part_type].name.clone(),
                    type_index: d.part_type,
                    detected_s: obs.time_s,
                    detected_counts: obs.belt_counts,
                    centre_px: d.centre_px,
                    angle_deg: d.angle_deg,
                    score: d.score,
                    centre_base_mm: p(&d.centre_base),
                    grasp_base_mm: p(&d.grasp_base),
                    yaw_deg: d.yaw_rad.to_degrees(),
                    depth_mm: d.depth_m * 1e3,
                    tracking_s: None,
                    grasp_s: None,
                    sealed_s: None,
                    released_s: None,
                    status: TargetStatus::Queued,
                };
                self.targets.push(Target { detection: d, report });
            }
        }
        self.vision_wall_s += started.elapsed().as_secs_f64();
        Ok(())
    }

    /// Where a target's outline centre is now, by the belt encoder.
    fn predicted_centre(&self, t: &Target, counts: i64) -> Point3<f64> {
        t.detection.centre_base + self.setup.belt.travel(t.report.detected_counts, counts)
    }

    /// Where a target's grasp point is now: by the encoder for conveyor tracking, by the nominal
    /// speed and the time since the exposure for the PID chase (eq. 8).
    fn predicted_grasp(&self, t: &Target, obs: &ArmObservation) -> Point3<f64> {
        let b = &self.setup.belt;
        match self.setup.strategy {
            TrackingStrategy::Conveyor => t.detection.grasp_base + b.travel(t.report.detected_counts, obs.belt_counts),
            TrackingStrategy::Pid => t.detection.grasp_base + b.direction * b.speed_m_s * (obs.time_s - t.report.detected_s),
        }
    }

    /// With the arm waiting, start on the most downstream queued part that can still be reached;
    /// those that cannot are missed.
    fn start_next(&mut self, obs: &ArmObservation) -> Result<Phase, ControlError> {
        let s = self.setup;
        loop {
            let next = (0..self.targets.len())
                .filter(|&i| self.targets[i].report.status == TargetStatus::Queued)
                .max_by(|&a, &b| s.belt.along(&self.predicted_grasp(&self.targets[a], obs)).total_cmp(&s.belt.along(&self.predicted_grasp(&self.targets[b], obs))));
            let Some(i) = next else { return Ok(Phase::Waiting) };
            let grasp = self.predicted_grasp(&self.targets[i], obs);
            let reach_at = s.belt.along(&grasp) + s.belt.speed_m_s * APPROACH_ESTIMATE_S;
            if reach_at > s.belt.window_m[1] {
                self.targets[i].report.status = TargetStatus::Missed { reason: format!("it would be {:.0} mm along the belt when reached, past the window's end at {:.0} mm", reach_at * 1e3, s.belt.window_m[1] * 1e3) };
                continue;
            }
            self.targets[i].report.status = TargetStatus::Active;
            self.targets[i].report.tracking_s = Some(obs.time_s);
            match s.strategy {
                TrackingStrategy::Conveyor => {
                    // The frame's motion is taken up over `blend` from rest: the tool ends the
                    // approach half a blend's travel behind the frame, so aim that far ahead.
                    let blend = s.belt.speed_m_s / BELT_SPEED_ACCEL_M_S2;
                    // The line's frame is anchored a period ahead, where the last command was headed.
                    let hover = grasp + Vector3::z() * (s.hover_m + s.press_m) + s.belt.direction * s.belt.speed_m_s * (blend / 2.0 + s.period_s);
                    match self.plan_line(&s.tool0_for_tip(&hover), true) {
                        Ok(line) => {
                            let end_along = s.belt.along(&grasp) + s.belt.speed_m_s * line.duration_s();
                            if end_along > s.belt.window_m[1] {
                                self.targets[i].report.status = TargetStatus::Missed { reason: format!("the intercept would end {:.0} mm along the belt, past the window's end", end_along * 1e3) };
                                continue;
                            }
                            return Ok(Phase::Line { target: i, stage: Stage::Approach, line, start_s: obs.time_s, start_counts: obs.belt_counts, holding_since: None, blend_s: blend });
                        }
                        Err(reason) => {
                            self.targets[i].report.status = TargetStatus::Missed { reason: plan_reason("the intercept was refused", &reason) };
                            continue;
                        }
                    }
                }
                TrackingStrategy::Pid => {
                    let tip = s.tip(&self.command);
                    return Ok(Phase::Pid { target: i, chase: Chase::Match, pid: Pid::new(s.gains), command: tip, z_target: grasp.z + s.hover_m + s.press_m, matched_s: 0.0 });
                }
            }
        }
    }

    /// A Cartesian line from the last command's tool0 to `to`, in the belt's moving frame when
    /// `moving`, checked against the cell.
    fn plan_line(&self, to: &Isometry3<f64>, moving: bool) -> Result<CartesianLine, PlanError> {
        let s = self.setup;
        let drift = if moving { s.belt.direction * s.belt.speed_m_s } else { Vector3::zeros() };
        let line = CartesianLine::plan(&s.arm, s.arm.forward(&self.command), *to, self.command, drift, &s.cartesian_limits, &s.joint_limits, s.period_s)?;
        line.check_clearance(&s.arm, &s.tool, &s.obstacles)?;
        Ok(line)
    }

    /// A joint move from the last command to the pose that puts the grasp point over `target`'s
    /// bin, checked against the cell.
    fn plan_to_bin(&self, target: usize) -> Result<JointMove, String> {
        let s = self.setup;
        let t = &self.targets[target];
        let drop = s.drop_points[t.detection.part_type];
        let pose = s.tool0_for_tip(&drop);
        let q = s.arm.nearest(&pose, &s.reference_joints(&drop)).map_err(|e| format!("the bin is out of reach: {e}"))?;
        let mv = JointMove::plan(self.command, q, &s.joint_limits).map_err(|e| e.to_string())?;
        mv.check_clearance(&s.arm, &s.tool, &s.obstacles, s.period_s).map_err(|e| plan_reason("the move to the bin was refused", &e))?;
        Ok(mv)
    }

    /// End a target's handling with `status`, the valve off, and go back to waiting.
    fn give_up(&mut self, target: usize, status: TargetStatus, hw: &mut dyn ArmHardware, now: f64) -> Result<Phase, ControlError> {
        hw.set_suction(false);
        self.targets[target].report.status = status;
        // Rise clear of the belt first when near it.
        let s = self.setup;
        let tip = s.tip(&self.command);
        if tip.z < s.belt.origin.z + CARRY_HEIGHT_M / 2.0 {
            let up = Point3::new(tip.x, tip.y, s.belt.origin.z + CARRY_HEIGHT_M);
            if let Ok(line) = self.plan_line(&s.tool0_for_tip(&up), false) {
                let mv_end = *line.joints.last().expect("a line has samples");
                if let Ok(mv) = JointMove::plan(self.command, mv_end, &s.joint_limits) {
                    self.phase = Phase::ToWait { mv, start_s: now };
                    return Ok(std::mem::replace(&mut self.phase, Phase::Waiting));
                }
            }
        }
        self.after_part(now)
    }

    /// One tick of a conveyor-tracking line.
    #[allow(clippy::too_many_arguments)]
    fn line_tick(&mut self, target: usize, stage: Stage, line: CartesianLine, start_s: f64, start_counts: i64, holding_since: Option<f64>, blend_s: f64, obs: &ArmObservation, hw: &mut dyn ArmHardware) -> Result<Phase, ControlError> {
        let s = self.setup;
        let now = obs.time_s;
        // The command for the end of this period. A line starts where the last command was headed
        // (a period after its start) and its frame is anchored there: the line's pose `t` after
        // that, the frame moved as far as the encoder has counted since the start, less what the
        // blend has not yet taken up (v·t − v·t²/2T before T, v·T/2 after).
        let t = now - start_s;
        let v = s.belt.speed_m_s;
        let lag = if blend_s <= 0.0 { 0.0 } else if t < blend_s { v * t - v * t * t / (2.0 * blend_s) } else { v * blend_s / 2.0 };
        let drift = s.belt.travel(start_counts, obs.belt_counts) - s.belt.direction * lag;
        let pose = line.pose_at(t, drift);
        let q = match s.arm.nearest(&pose, &self.command) {
            Ok(q) => q,
            Err(e) => return self.give_up(target, TargetStatus::Missed { reason: format!("the tracked pose left the arm's reach: {e}") }, hw, now),
        };
        if let Clearance::Blocked { part, obstacle, clearance_m } = s.obstacles.clearance(&s.arm, &s.tool, &q) {
            return self.give_up(target, TargetStatus::Missed { reason: format!("tracking would bring the {part} within {:.1} mm of the {obstacle}", clearance_m * 1e3) }, hw, now);
        }
        self.servo(hw, q)?;
        let here = Phase::Line { target, stage, line: line.clone(), start_s, start_counts, holding_since, blend_s };
        if t < line.duration_s() && stage != Stage::Hold {
            return Ok(here);
        }
        let grasp_now = self.predicted_grasp(&self.targets[target], obs);
        Ok(match stage {
            Stage::Approach => {
                let down = grasp_now - Vector3::z() * s.press_m;
                match self.plan_line(&s.tool0_for_tip(&(down + s.belt.direction * s.belt.speed_m_s * s.period_s)), true) {
                    Ok(line) => Phase::Line { target, stage: Stage::Descend, line, start_s: now, start_counts: obs.belt_counts, holding_since: None, blend_s: 0.0 },
                    Err(e) => return self.give_up(target, TargetStatus::Missed { reason: plan_reason("the descent was refused", &e) }, hw, now),
                }
            }
            Stage::Descend => {
                hw.set_suction(true);
                self.targets[target].report.grasp_s = Some(now);
                // Hold: a line of no length in the belt's frame.
                let here_pose = s.arm.forward(&self.command);
                let hold = CartesianLine { from: here_pose, to: here_pose, drift_m_s: s.belt.direction * s.belt.speed_m_s, scaling: super::arm::trajectory::TimeScaling { duration_s: SEAL_TIMEOUT_S, ramp_s: SEAL_TIMEOUT_S / 2.0 }, dt_s: s.period_s, joints: vec![self.command] };
                Phase::Line { target, stage: Stage::Hold, line: hold, start_s: now, start_counts: obs.belt_counts, holding_since: Some(now), blend_s: 0.0 }
            }
            Stage::Hold => {
                if obs.cup_sealed {
                    self.targets[target].report.sealed_s = Some(now);
                    let tip = s.tip(&self.command);
                    let up = Point3::new(tip.x, tip.y, s.belt.origin.z + CARRY_HEIGHT_M);
                    match self.plan_line(&s.tool0_for_tip(&up), true) {
                        Ok(line) => Phase::Line { target, stage: Stage::Lift, line, start_s: now, start_counts: obs.belt_counts, holding_since: None, blend_s: 0.0 },
                        Err(e) => return self.give_up(target, TargetStatus::Failed { reason: plan_reason("the lift was refused", &e) }, hw, now),
                    }
                } else if now - holding_since.unwrap_or(now) > SEAL_TIMEOUT_S {
                    return self.give_up(target, TargetStatus::Failed { reason: "the cup did not seal".into() }, hw, now);
                } else {
                    here
                }
            }
            Stage::Lift => self.leave(target, now),
        })
    }

    /// Give up the belt's speed before carrying the part off.
    fn leave(&self, target: usize, now: f64) -> Phase {
        let s = self.setup;
        Phase::Leave { target, from: s.arm.forward(&self.command), velocity: s.belt.direction * s.belt.speed_m_s, start_s: now, duration_s: (s.belt.speed_m_s / BELT_SPEED_ACCEL_M_S2).max(s.period_s) }
    }

    /// After the lift: carry the part to its bin (the cup must still hold it).
    fn carry(&mut self, target: usize, now: f64, hw: &mut dyn ArmHardware) -> Result<Phase, ControlError> {
        if !hw.observe_arm()?.cup_sealed {
            return self.give_up(target, TargetStatus::Failed { reason: "the cup lost its seal during the lift".into() }, hw, now);
        }
        match self.plan_to_bin(target) {
            Ok(mv) => Ok(Phase::ToBin { target, mv, start_s: now }),
            Err(reason) => self.give_up(target, TargetStatus::Failed { reason }, hw, now),
        }
    }

    /// One tick of the PID chase (eqs. 8–14): the error between the part's predicted grasp point
    /// (at the height the stage asks for) and the cup's measured position drives the command.
    #[allow(clippy::too_many_arguments)]
    fn pid_tick(&mut self, target: usize, chase: Chase, mut pid: Pid, mut command: Point3<f64>, mut z_target: f64, mut matched_s: f64, obs: &ArmObservation, hw: &mut dyn ArmHardware) -> Result<Phase, ControlError> {
        let s = self.setup;
        let now = obs.time_s;
        let grasp = self.predicted_grasp(&self.targets[target], obs);
        if s.belt.along(&grasp) > s.belt.window_m[1] && chase == Chase::Match {
            return self.give_up(target, TargetStatus::Missed { reason: "the part left the reachable window before the arm matched it".into() }, hw, now);
        }
        let tip = s.tip(&obs.joints_rad);
        let bottom = grasp.z - s.press_m;
        let dz = PID_Z_SPEED_M_S * s.period_s;
        let mut next = chase;
        match chase {
            Chase::Match => {}
            Chase::Descend => z_target = (z_target - dz).max(bottom),
            Chase::Hold => z_target = bottom,
            Chase::Lift => z_target = (z_target + dz).min(s.belt.origin.z + CARRY_HEIGHT_M),
        }
        // The chase is in the belt's plane (§2.6: the height is not tracked): the PID drives x and
        // y on the measured error; the height is commanded straight, at most the tool's speed.
        let goal = Point3::new(grasp.x, grasp.y, z_target);
        let error = goal - tip;
        let max_step = s.cartesian_limits.speed_m_s * s.period_s;
        let m = pid.update(Vector3::new(error.x, error.y, 0.0), max_step, s.cartesian_limits.accel_m_s2 * s.period_s * s.period_s);
        command.x += m.x;
        command.y += m.y;
        command.z += (z_target - command.z).clamp(-max_step, max_step);
        let pose = s.tool0_for_tip(&command);
        let q = match s.arm.nearest(&pose, &self.command) {
            Ok(q) => q,
            Err(e) => return self.give_up(target, TargetStatus::Missed { reason: format!("the chase left the arm's reach: {e}") }, hw, now),
        };
        if let Clearance::Blocked { part, obstacle, clearance_m } = s.obstacles.clearance(&s.arm, &s.tool, &q) {
            return self.give_up(target, TargetStatus::Missed { reason: format!("the chase would bring the {part} within {:.1} mm of the {obstacle}", clearance_m * 1e3) }, hw, now);
        }
        self.servo(hw, q)?;
        let horizontal = error.xy().norm();
        match chase {
            Chase::Match => {
                matched_s = if horizontal < s.match_tolerance_m { matched_s + s.period_s } else { 0.0 };
                if matched_s >= s.match_time_s {
                    next = Chase::Descend;
                }
            }
            Chase::Descend => {
                if z_target <= bottom && error.z.abs() < PID_Z_TOLERANCE_M {
                    hw.set_suction(true);
                    self.targets[target].report.grasp_s = Some(now);
                    next = Chase::Hold;
                    matched_s = 0.0;
                }
            }
            Chase::Hold => {
                matched_s += s.period_s;
                if obs.cup_sealed {
                    self.targets[target].report.sealed_s = Some(now);
                    next = Chase::Lift;
                } else if matched_s > SEAL_TIMEOUT_S {
                    return self.give_up(target, TargetStatus::Failed { reason: "the cup did not seal".into() }, hw, now);
                }
            }
            Chase::Lift => {
                if z_target >= s.belt.origin.z + CARRY_HEIGHT_M && error.z.abs() < 0.005 {
                    return Ok(self.leave(target, now));
                }
            }
        }
        Ok(Phase::Pid { target, chase: next, pid, command, z_target, matched_s })
    }
}
