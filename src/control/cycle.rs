//! One loading cycle of seed 000 Figure 3 as a state machine driven by the cell's IO: pallet in
//! → photo-eye → clamp → photo position → light on, capture, light off → locate → Mark1 → Mark2
//! (eqs. 14–15) → TCP compensation (eqs. 16–17) → robot coordinates (eq. 20) → P1 at (θ + γ) →
//! descend, vacuum, switches → lift → P2, turned to the place angle → P3 (eq. 18) → vacuum off →
//! lift → release the pallet (clamp open, stopper down).
//!
//! Loads follow one another: a cycle after the first begins by letting the last pallet leave and
//! raising the stopper behind it, and takes its photo with the head where the last place left it,
//! except every `adjust_every_loads` loads, when the head's angle is first brought back to its
//! reference (seed 000 §4.5). The pick uses the quarter turn of the grasp angle nearest the head.
//!
//! [`LoadCycle::step`] is called once per world step; it reads the IO, issues commands and moves
//! on when the signals it waits for arrive. Faults end the cycle with the vacuum off and the pallet
//! released, and are reported with their cause.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::guidance::{Compensation, frame_point, head_angles, mark2, quarter_turn_residue, robot_angle_deg, tcp_paper, tcp_vector, wrap_deg};
use super::{CellHardware, ControlError, FramePlan};
use crate::calib::PixelToRobot;
use crate::scenario::ScenarioFile;
use crate::vision::{self, LocateParams, PointPx};
use crate::port::{CameraId, GantryTarget, NOZZLES, Observation, Station};

/// How far the cups are pressed onto the frame's top face at the pick, mm (within the bellows'
/// stroke).
const PICK_PRESS_MM: f64 = 0.5;
/// Gap left under the frame when it is let go over the fixture, mm.
const PLACE_GAP_MM: f64 = 0.2;
/// Longest wait for the clamp's signal, s.
const CLAMP_TIMEOUT_S: f64 = 1.0;
/// Longest wait for the vacuum switches after the valve opens, s.
const SEAL_TIMEOUT_S: f64 = 0.3;
/// Extra wait for a pallet to stop against the stopper after it has travelled the nominal
/// distance, s.
const SETTLE_MARGIN_S: f64 = 0.5;
/// Dwell after the vacuum is switched off before lifting, s.
const RELEASE_DWELL_S: f64 = 0.05;
/// How far a leaving pallet's tail must be past the stopper blade's line before the blade is
/// raised behind it, mm (the blade is 5 mm thick).
const BLADE_CLEARANCE_MM: f64 = 25.0;

/// A gantry pose in the scenario's units (what the reports carry).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseMm {
    /// X, mm.
    pub x_mm: f64,
    /// Y, mm.
    pub y_mm: f64,
    /// Z stroke, mm (0 at the top, positive down).
    pub z_mm: f64,
    /// R, degrees.
    pub r_deg: f64,
}

impl PoseMm {
    fn target(&self) -> GantryTarget {
        GantryTarget { x_m: self.x_mm * 1e-3, y_m: self.y_mm * 1e-3, z_m: self.z_mm * 1e-3, r_rad: self.r_deg.to_radians() }
    }

    fn at_z(&self, z_mm: f64) -> PoseMm {
        PoseMm { z_mm, ..*self }
    }
}

/// How the online frame is located. Both end in the frame model's outline registered onto the
/// image, its turn by 180° told by the outline or the measured holes, and the same accept rule
/// (`vision::locate`'s documentation); a frame either fails is not located.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocateMethod {
    /// Seed 000 §4.3: the edge template of the outline searched by the Hausdorff distance
    /// ([`vision::locate`]), then registered.
    Template,
    /// The default: the outline segmented as the offline stage segments it, then registered
    /// ([`vision::locate_outline`]). Needs the whole frame in view, as the online camera has it
    /// (176 × 132 mm for a 147 × 72 mm frame).
    #[default]
    Outline,
}

/// The nominal cell the controller is taught: stations, heights and limits from the scenario's
/// specs (never from the world).
#[derive(Debug, Clone, PartialEq)]
pub struct CellConfig {
    /// The photo position (TCP x/y), mm; photos are taken with R = 0 and Z at the top.
    pub photo_mm: [f64; 2],
    /// The taught place point P3: the fixture centre x/y, mm.
    pub place_mm: [f64; 2],
    /// The frame's taught angle on the fixture, degrees.
    pub place_yaw_deg: f64,
    /// Height of the pallet pocket's floor, mm.
    pub pocket_floor_mm: f64,
    /// Height of the fixture's surface, mm.
    pub fixture_mm: f64,
    /// Nozzle-tip height with Z at 0, mm.
    pub z_zero_height_mm: f64,
    /// Travel of X, Y, Z (mm) and R (degrees).
    pub travel: [[f64; 2]; 4],
    /// Offset L of the nozzle square's centre from the TCP, mm.
    pub tcp_offset_mm: f64,
    /// Nozzle pitch, mm.
    pub pitch_mm: f64,
    /// The cups' rotation range about the taught pick angle, ± degrees.
    pub adjust_range_deg: f64,
    /// Which TCP compensation to use.
    pub compensation: Compensation,
    /// How the online frame is located.
    pub locate_method: LocateMethod,
    /// Online template locate settings.
    pub locate: LocateParams,
    /// How long after the photo-eye first sees an arriving pallet it has come to rest at the
    /// stopper, s: the eye looks across the station's centre, half a pallet before the stop.
    pub pallet_settle_s: f64,
    /// How long after the photo-eye stops seeing a leaving pallet its tail has passed the
    /// stopper's blade, s (half a pallet and a margin at the belt's speed).
    pub pallet_clear_s: f64,
    /// The head's angle is brought back to its reference every this many loads (1: every load).
    pub adjust_every_loads: u32,
}

impl CellConfig {
    /// The taught cell of a scenario.
    pub fn from_spec(spec: &ScenarioFile) -> CellConfig {
        let g = &spec.gantry;
        CellConfig {
            photo_mm: g.photo_position_mm,
            place_mm: spec.layout.place_station_mm,
            place_yaw_deg: spec.layout.place_yaw_deg,
            pocket_floor_mm: spec.layout.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm,
            fixture_mm: spec.layout.fixture_height_mm,
            z_zero_height_mm: g.z_zero_height_mm,
            travel: [g.travel_x_mm, g.travel_y_mm, g.travel_z_mm, g.travel_r_deg],
            tcp_offset_mm: spec.suction.tcp_offset_mm,
            pitch_mm: spec.suction.pitch_mm,
            adjust_range_deg: spec.suction.adjust_range_deg,
            compensation: Compensation::default(),
            locate_method: LocateMethod::default(),
            locate: LocateParams::default(),
            pallet_settle_s: spec.pallet.size_mm[0] / 2.0 / spec.conveyor.speed_mm_s.max(1.0) + SETTLE_MARGIN_S,
            pallet_clear_s: (spec.pallet.size_mm[0] / 2.0 + BLADE_CLEARANCE_MM) / spec.conveyor.speed_mm_s.max(1.0),
            adjust_every_loads: spec.suction.adjust_every_loads,
        }
    }

    /// The head angle the first pick of an adjustment period aims near, degrees: the period's
    /// expected swing (a place turn of `place_yaw_deg` per load) centred in R's travel.
    fn period_start_deg(&self) -> f64 {
        let [lo, hi] = self.travel[3];
        (lo + hi) / 2.0 - f64::from(self.adjust_every_loads) * wrap_deg(self.place_yaw_deg) / 2.0
    }

    /// The first axis limit `pose` violates, as a message.
    fn out_of_travel(&self, pose: &PoseMm) -> Option<String> {
        let values = [pose.x_mm, pose.y_mm, pose.z_mm, pose.r_deg];
        ["X", "Y", "Z", "R"].iter().zip(values).zip(self.travel).find_map(|((axis, v), [lo, hi])| {
            (!(lo..=hi).contains(&v)).then(|| format!("{axis} = {v:.2} outside [{lo}, {hi}]"))
        })
    }
}

/// What the controller knows: its taught cell, its calibrations and the changeover plans.
#[derive(Debug, Clone)]
pub struct CellSetup {
    /// The taught cell.
    pub config: CellConfig,
    /// The online camera's nine-point map (eq. 11 / 20), pixel → robot mm.
    pub map: PixelToRobot,
    /// The offline pixel size d_p (eq. 8), mm/px.
    pub d_p_mm_per_px: f64,
    /// One plan per frame model, in the scenario's order.
    pub plans: Vec<FramePlan>,
}

/// Why a cycle did not place its frame, as the controller saw it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CycleFault {
    /// The clamp did not report closed.
    ClampTimeout,
    /// The locate found no frame.
    NotLocated {
        /// The vision's reason.
        reason: String,
    },
    /// The cups would have to turn further than their adjustment range.
    RotationBeyondRange {
        /// The cup angle the grasp needs, degrees.
        required_deg: f64,
        /// The range, ± degrees.
        range_deg: f64,
    },
    /// A target lies outside the gantry's travel.
    OutOfTravel {
        /// Which target and axis.
        reason: String,
    },
    /// The vacuum switches did not all close at the pick.
    NoSeal {
        /// The switches when the wait ended.
        switches: [bool; NOZZLES],
    },
    /// A vacuum switch opened while the frame was carried.
    LostVacuum {
        /// The phase it was noticed in.
        phase: String,
    },
}

/// The guidance the controller computed from one online frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Guidance {
    /// Mark1: p4 located online, px.
    pub mark1_px: PointPx,
    /// θ: the frame's online angle (its model's +x axis), degrees (image sense).
    pub theta_deg: f64,
    /// The locate's score: the fraction of the outline in view whose edge lies on the registered
    /// outline.
    pub score: Option<f64>,
    /// Mark2 (eqs. 14–15), px.
    pub mark2_px: PointPx,
    /// The TCP in the image (eqs. 16–17), px, when the paper's compensation is used.
    pub tcp_px: Option<PointPx>,
    /// The grasp point in robot coordinates (eq. 20), mm.
    pub grip_mm: [f64; 2],
    /// The frame's origin (its model's) as measured, robot mm.
    pub frame_centre_mm: [f64; 2],
    /// The frame's angle (its model's +x axis) as measured, robot degrees.
    pub frame_yaw_deg: f64,
    /// The nozzle square's angle at the pick, θ + γ in robot degrees (reduced by quarter turns).
    pub cup_angle_deg: f64,
    /// P1 (at the pick height).
    pub p1: PoseMm,
    /// P2: over P3, turned to the place angle, at the top of Z.
    pub p2: PoseMm,
    /// P3 (at the place height).
    pub p3: PoseMm,
}

/// Wall-clock time the controller spent, s (not part of any record: it varies run to run).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageWall {
    /// Waiting for camera frames.
    pub capture_s: f64,
    /// In the online locate.
    pub vision_s: f64,
    /// In the guidance math and the state machine (capture and locate excluded).
    pub planning_s: f64,
}

/// The cycle's measurements, decisions and timing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleReport {
    /// The frame model the cycle was set up for.
    pub model: String,
    /// What the online frame gave, when it was located.
    pub guidance: Option<Guidance>,
    /// The vacuum switches when the pick's seal was checked.
    pub switches_at_pick: Option<[bool; NOZZLES]>,
    /// Why the frame was not placed, if it was not.
    pub fault: Option<CycleFault>,
    /// Simulated time the photo-eye saw the pallet, s.
    pub pallet_in_s: Option<f64>,
    /// Simulated time the clamp closed on the pallet, s.
    pub clamped_s: Option<f64>,
    /// Simulated time the pallet was released, s.
    pub released_s: Option<f64>,
    /// The head's angle was brought back to its reference before this load's photo.
    pub head_adjusted: bool,
    /// Wall-clock by stage.
    #[serde(skip)]
    pub wall: StageWall,
}

impl CycleReport {
    /// Simulated seconds per pick: from the clamp closing on the pallet to its release.
    pub fn cycle_s(&self) -> Option<f64> {
        Some(self.released_s? - self.clamped_s?)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Let the last load's pallet leave: wait for the photo-eye to clear.
    Discharge,
    /// The leaving pallet's tail is passing the stopper's line; raise the blade after this long.
    ClearStopper(f64),
    AwaitPallet,
    Settle(f64),
    Clamp,
    ToPhoto,
    ToP1(Guidance),
    Descend(Guidance),
    Seal(Guidance),
    Lift(Guidance),
    ToP2(Guidance),
    DescendPlace(Guidance),
    Release(Guidance),
    LiftAway,
    Done,
}

/// One loading cycle for a frame of one model; drive it with [`LoadCycle::step`].
#[derive(Debug)]
pub struct LoadCycle<'s> {
    setup: &'s CellSetup,
    plan: &'s FramePlan,
    pick_z_mm: f64,
    place_z_mm: f64,
    phase: Phase,
    since_s: f64,
    /// No signal has been read yet.
    first_look: bool,
    /// The head's angle at the photo, degrees.
    photo_r_deg: f64,
    report: CycleReport,
}

impl<'s> LoadCycle<'s> {
    /// The cycle of the cell's load number `load` (0 for the first since the cell started) for a
    /// frame of model `model` (the changeover's choice). The first waits for a pallet; the others
    /// first let the last one leave.
    pub fn new(setup: &'s CellSetup, model: usize, load: u64) -> Result<LoadCycle<'s>, ControlError> {
        let plan = setup.plans.get(model).ok_or(ControlError::NoPlan { index: model, count: setup.plans.len() })?;
        let c = &setup.config;
        let top = |floor: f64| c.z_zero_height_mm - (floor + plan.thickness_mm);
        Ok(LoadCycle {
            setup,
            plan,
            pick_z_mm: top(c.pocket_floor_mm) + PICK_PRESS_MM,
            place_z_mm: top(c.fixture_mm + PLACE_GAP_MM),
            phase: if load == 0 { Phase::AwaitPallet } else { Phase::Discharge },
            since_s: 0.0,
            first_look: load == 0,
            photo_r_deg: 0.0,
            report: CycleReport {
                model: plan.model.clone(),
                guidance: None,
                switches_at_pick: None,
                fault: None,
                pallet_in_s: None,
                clamped_s: None,
                released_s: None,
                head_adjusted: load % u64::from(c.adjust_every_loads.max(1)) == 0,
                wall: StageWall::default(),
            },
        })
    }

    /// Whether the cycle has ended (placed, or faulted and cleaned up).
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// The report so far (complete once [`LoadCycle::is_done`]).
    pub fn report(&self) -> &CycleReport {
        &self.report
    }

    /// Consume the cycle, returning its report.
    pub fn into_report(self) -> CycleReport {
        self.report
    }

    /// React to the cell's current signals: issue the commands the phase calls for and advance.
    /// Errors are hardware failures (a camera that delivers nothing); cycle faults are recorded
    /// in the report and end the cycle.
    pub fn step(&mut self, hw: &mut dyn CellHardware) -> Result<(), ControlError> {
        let started = Instant::now();
        let before = self.report.wall;
        let obs = hw.observe();
        let result = self.advance(hw, &obs);
        let w = &mut self.report.wall;
        w.planning_s += started.elapsed().as_secs_f64() - (w.vision_s - before.vision_s) - (w.capture_s - before.capture_s);
        match result {
            Ok(()) => Ok(()),
            Err(Step::Fault(fault)) => {
                self.finish(hw, &obs, Some(fault));
                Ok(())
            }
            Err(Step::Error(e)) => Err(e),
        }
    }

    fn enter(&mut self, phase: Phase, obs: &Observation) {
        self.phase = phase;
        self.since_s = obs.time_s;
    }

    fn go(&self, hw: &mut dyn CellHardware, pose: &PoseMm, what: &str) -> Result<(), Step> {
        if let Some(reason) = self.setup.config.out_of_travel(pose) {
            return Err(Step::Fault(CycleFault::OutOfTravel { reason: format!("{what}: {reason}") }));
        }
        hw.move_gantry(pose.target()).map_err(|e| Step::Fault(CycleFault::OutOfTravel { reason: format!("{what}: {e}") }))
    }

    fn carrying(&self, obs: &Observation) -> Result<(), Step> {
        if obs.io.vacuum_ok.iter().all(|&ok| ok) {
            Ok(())
        } else {
            let phase = match self.phase {
                Phase::Lift(_) => "lift",
                Phase::ToP2(_) => "move to P2",
                _ => "descent to P3",
            };
            Err(Step::Fault(CycleFault::LostVacuum { phase: phase.to_string() }))
        }
    }

    fn advance(&mut self, hw: &mut dyn CellHardware, obs: &Observation) -> Result<(), Step> {
        let setup = self.setup;
        let c = &setup.config;
        let in_position = obs.gantry.in_position;
        match self.phase {
            Phase::Discharge if !obs.io.loading.pallet_present => self.enter(Phase::ClearStopper(c.pallet_clear_s), obs),
            Phase::ClearStopper(wait) if obs.time_s - self.since_s >= wait => {
                hw.set_stopper(Station::Loading, true);
                self.enter(Phase::AwaitPallet, obs);
            }
            Phase::AwaitPallet => {
                if obs.io.loading.pallet_present {
                    self.report.pallet_in_s = Some(obs.time_s);
                    // A pallet already there when the cycle starts rests against the stopper;
                    // one that just arrived still has half a pallet to travel.
                    let wait = if self.first_look { SETTLE_MARGIN_S } else { c.pallet_settle_s };
                    self.enter(Phase::Settle(wait), obs);
                }
                self.first_look = false;
            }
            Phase::Settle(wait) if obs.time_s - self.since_s >= wait => {
                hw.set_clamp(Station::Loading, true);
                self.enter(Phase::Clamp, obs);
            }
            Phase::Clamp => {
                if obs.io.loading.clamped {
                    self.report.clamped_s = Some(obs.time_s);
                    // The encoder's R, unless the head is due its adjustment.
                    self.photo_r_deg = if self.report.head_adjusted { 0.0 } else { obs.gantry.position.r_rad.to_degrees() };
                    let photo = PoseMm { x_mm: c.photo_mm[0], y_mm: c.photo_mm[1], z_mm: 0.0, r_deg: self.photo_r_deg };
                    self.go(hw, &photo, "photo position")?;
                    self.enter(Phase::ToPhoto, obs);
                } else if obs.time_s - self.since_s > CLAMP_TIMEOUT_S {
                    return Err(Step::Fault(CycleFault::ClampTimeout));
                }
            }
            Phase::ToPhoto if in_position => {
                hw.set_light(true);
                let exposure = Instant::now();
                let image = hw.capture(CameraId::Online).map_err(Step::Error);
                self.report.wall.capture_s += exposure.elapsed().as_secs_f64();
                hw.set_light(false);
                let guidance = self.locate_and_plan(&image?)?;
                self.go(hw, &guidance.p1.at_z(0.0), "P1")?;
                self.enter(Phase::ToP1(guidance), obs);
            }
            Phase::ToP1(g) if in_position => {
                self.go(hw, &g.p1, "P1 (pick height)")?;
                self.enter(Phase::Descend(g), obs);
            }
            Phase::Descend(g) if in_position => {
                hw.set_vacuum(true);
                self.enter(Phase::Seal(g), obs);
            }
            Phase::Seal(g) => {
                let switches = obs.io.vacuum_ok;
                if switches.iter().all(|&ok| ok) {
                    self.report.switches_at_pick = Some(switches);
                    self.go(hw, &g.p1.at_z(0.0), "lift at P1")?;
                    self.enter(Phase::Lift(g), obs);
                } else if obs.time_s - self.since_s > SEAL_TIMEOUT_S {
                    self.report.switches_at_pick = Some(switches);
                    return Err(Step::Fault(CycleFault::NoSeal { switches }));
                }
            }
            Phase::Lift(g) => {
                self.carrying(obs)?;
                if in_position {
                    self.go(hw, &g.p2, "P2")?;
                    self.enter(Phase::ToP2(g), obs);
                }
            }
            Phase::ToP2(g) => {
                self.carrying(obs)?;
                if in_position {
                    self.go(hw, &g.p3, "P3")?;
                    self.enter(Phase::DescendPlace(g), obs);
                }
            }
            Phase::DescendPlace(g) => {
                self.carrying(obs)?;
                if in_position {
                    hw.set_vacuum(false);
                    self.enter(Phase::Release(g), obs);
                }
            }
            Phase::Release(g) if obs.time_s - self.since_s >= RELEASE_DWELL_S => {
                self.go(hw, &g.p3.at_z(0.0), "lift at P3")?;
                self.enter(Phase::LiftAway, obs);
            }
            Phase::LiftAway if in_position => self.finish(hw, obs, None),
            _ => {}
        }
        Ok(())
    }

    /// End the cycle: vacuum off, pallet released (clamp open, stopper down), fault recorded.
    fn finish(&mut self, hw: &mut dyn CellHardware, obs: &Observation, fault: Option<CycleFault>) {
        if fault.is_some() {
            hw.set_vacuum(false);
        }
        hw.set_clamp(Station::Loading, false);
        hw.set_stopper(Station::Loading, false);
        self.report.fault = fault;
        self.report.released_s = Some(obs.time_s);
        self.phase = Phase::Done;
    }

    /// Locate the frame in the online image and compute the path P1 → P2 → P3.
    fn locate_and_plan(&mut self, image: &image::GrayImage) -> Result<Guidance, Step> {
        let started = Instant::now();
        let (template, params) = (&self.plan.template, &self.setup.config.locate);
        let located = match self.setup.config.locate_method {
            LocateMethod::Template => vision::locate(image, template, params),
            LocateMethod::Outline => vision::locate_outline(image, template, params),
        };
        self.report.wall.vision_s += started.elapsed().as_secs_f64();
        let l = located.map_err(|e| Step::Fault(CycleFault::NotLocated { reason: e.to_string() }))?;
        let c = &self.setup.config;
        let head_from_deg = if self.report.head_adjusted { c.period_start_deg() } else { self.photo_r_deg };
        let guidance = guide(self.setup, self.plan, Located { mark1_px: l.mark_px, theta_deg: l.theta_deg, score: Some(l.score) }, head_from_deg, self.pick_z_mm, self.place_z_mm);
        self.report.guidance = Some(guidance);
        let range = self.setup.config.adjust_range_deg;
        if guidance.cup_angle_deg.abs() > range {
            return Err(Step::Fault(CycleFault::RotationBeyondRange { required_deg: guidance.cup_angle_deg, range_deg: range }));
        }
        Ok(guidance)
    }
}

/// Where the online locate found the frame: Mark1 (p4, px), θ (the frame model's +x axis,
/// degrees, image sense) and the locate's score.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Located {
    mark1_px: PointPx,
    theta_deg: f64,
    score: Option<f64>,
}

/// The guidance for a frame located at `located` (eqs. 14–18), with the head's R moving from
/// near `head_from_deg` (see [`head_angles`]).
fn guide(setup: &CellSetup, plan: &FramePlan, located: Located, head_from_deg: f64, pick_z_mm: f64, place_z_mm: f64) -> Guidance {
    let Located { mark1_px, theta_deg, score } = located;
    let c = &setup.config;
    let map = &setup.map;
    let [d_x, d_y] = map.mm_per_px().map(f64::abs);
    let m2 = mark2(mark1_px, theta_deg, &plan.grip, d_x, d_y);
    let grip_mm = map.apply(m2[0], m2[1]);
    let centre_px = mark2(mark1_px, theta_deg, &plan.centre, d_x, d_y);
    let frame_centre_mm = map.apply(centre_px[0], centre_px[1]);
    let frame_yaw_deg = robot_angle_deg(map, theta_deg);
    // The nozzle square at θ + γ; any quarter turn of it grips the same.
    let cup_angle_deg = quarter_turn_residue(robot_angle_deg(map, theta_deg + plan.gamma_deg));
    // Turn the held frame from its measured angle to the taught one.
    let turn_deg = c.place_yaw_deg - frame_yaw_deg;
    let (r1, r3) = match c.compensation {
        Compensation::Vector => head_angles(cup_angle_deg, turn_deg, head_from_deg, c.travel[3]),
        // Eqs. 16–17 hold for the head at θ + γ itself.
        Compensation::Paper => None,
    }
    .unwrap_or((cup_angle_deg, wrap_deg(cup_angle_deg + turn_deg)));
    let (tcp1, tcp_px) = match c.compensation {
        Compensation::Vector => (tcp_vector(grip_mm, r1, c.tcp_offset_mm), None),
        Compensation::Paper => {
            let t = tcp_paper(m2, theta_deg, plan.gamma_deg, c.tcp_offset_mm, d_x, d_y);
            (map.apply(t[0], t[1]), Some(t))
        }
    };
    let grip_at_place = frame_point(c.place_mm, c.place_yaw_deg, plan.grip_local_mm);
    let tcp3 = tcp_vector(grip_at_place, r3, c.tcp_offset_mm);
    let p1 = PoseMm { x_mm: tcp1[0], y_mm: tcp1[1], z_mm: pick_z_mm, r_deg: r1 };
    let p3 = PoseMm { x_mm: tcp3[0], y_mm: tcp3[1], z_mm: place_z_mm, r_deg: r3 };
    Guidance { mark1_px, theta_deg, score, mark2_px: m2, tcp_px, grip_mm, frame_centre_mm, frame_yaw_deg, cup_angle_deg, p1, p2: p3.at_z(0.0), p3 }
}

/// How a phase ended early.
enum Step {
    Fault(CycleFault),
    Error(ControlError),
}
