//! The cell's physics world: a headless Rapier world built from a scenario that steps the gantry
//! cell of seed 000 (conveyor, stations with stopper, photo-eye and clamp, pallets, phone frames
//! with real holes, the 4-axis gantry with its 4-nozzle suction head, the place fixture) and, when
//! the scenario asks for it, the UR5 of seed 001.
//!
//! Two doors lead in, and only one of them to the truth:
//! - [`World::port`] gives a [`CellPort`], the pipeline's narrow interface (the [`CellIo`] and
//!   [`ArmIo`] traits of [`crate::port`]): commands in, IO signals / encoder readings / time out. It holds the world privately and has
//!   no method that returns a body pose, so code that is handed a `&mut dyn CellIo` cannot read one.
//! - [`World::truth`] and [`World::visual_poses`] give the ground truth for `trial`, `metrics` and
//!   the renderer.
//!
//! Cell frame: metres, right-handed, z up, x along the conveyor; gravity −z. The world steps at the
//! fixed [`DT_S`] and is deterministic: the same scenario, seed and commands give bit-identical
//! trajectories.

mod bins;
mod contacts;
mod conveyor;
mod gantry;
mod part;
mod port;
pub mod stereo_head;
mod suction;
pub mod table;
mod truth;
mod ur5;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::*;

use crate::scenario::{CellKind, Scenario};

pub use crate::port::{ArmIo, ArmObservation, Axis, CameraId, CellIo, CommandError, GantryReading, GantryTarget, IoSignals, NOZZLES, Observation, Station, StationSignals};
pub use contacts::{RimSide, Toucher};
pub use part::POCKET_CLEARANCE_M;
pub use suction::{CUP_SAMPLES, CupProbe, SampleProbe, SealState, disk_samples, nozzle_centres, peak_pressure};
pub use port::{CameraTrigger, CellPort};
pub use truth::{FrameTruth, PalletTruth, Truth, VisualPose, VisualTag};

/// The fixed simulation step, s (240 Hz).
pub const DT_S: f64 = 1.0 / 240.0;
/// Standard gravity, m/s².
pub const GRAVITY_M_S2: f64 = 9.81;

/// Errors of the world: bad commands and bad models, never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// The cell refused a command.
    #[error(transparent)]
    Command(#[from] CommandError),
    /// A value given to the world (a pallet position, a belt speed) that is not finite.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// A frame-model index past the scenario's list.
    #[error("frame model {index} does not exist: the scenario has {count} frame model(s)")]
    NoSuchFrameModel {
        /// The requested index.
        index: usize,
        /// How many the scenario has.
        count: usize,
    },
    /// A frame model whose outline and holes cannot be made into a collider.
    #[error("frame model {model}: {reason}")]
    FrameMesh {
        /// The model's name.
        model: String,
        /// What went wrong.
        reason: String,
    },
    /// The UR5 URDF could not be loaded.
    #[error("assets/ur5.urdf: {reason}")]
    Urdf {
        /// What went wrong.
        reason: String,
    },
    /// A frame or pallet id this world never gave out.
    #[error("there is no {what} {index} in the world")]
    NoSuchBody {
        /// "frame" or "pallet".
        what: &'static str,
        /// The id.
        index: usize,
    },
    /// A frame the suction head holds cannot be taken away.
    #[error("frame {frame} is held by the suction head")]
    Held {
        /// The frame's id.
        frame: usize,
    },
    /// A clamped pallet cannot be taken away.
    #[error("pallet {pallet} is clamped at a station")]
    Clamped {
        /// The pallet's id.
        pallet: usize,
    },
}

/// A pallet in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PalletId(pub usize);

/// A phone frame in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId(pub usize);

/// The simulated cell. Build it with [`World::new`] (or [`World::for_trial`]), add pallets with
/// [`World::add_pallet`], drive it through [`World::port`] and advance it with [`World::step`].
pub struct World {
    pub(crate) phys: PhysicsWorld,
    pub(crate) rng: ChaCha8Rng,
    pub(crate) time_s: f64,
    pub(crate) scenario: Scenario,
    pub(crate) belt: conveyor::Belt,
    pub(crate) stations: [conveyor::StationDevice; 2],
    /// The place fixture's plate (none in the UR5 cell).
    pub(crate) fixture: Option<ColliderHandle>,
    pub(crate) pallets: Vec<part::PalletBody>,
    pub(crate) frames: Vec<part::FrameBody>,
    pub(crate) gantry: gantry::Gantry,
    pub(crate) suction: suction::SuctionHead,
    pub(crate) arm: Option<ur5::Ur5Arm>,
    /// A UR5 cell's bins, one per part type.
    pub(crate) bins: Vec<bins::Bin>,
    /// The suction head is on the UR5's tool0 (a UR5 cell) rather than on the gantry.
    pub(crate) head_on_arm: bool,
    pub(crate) light_on: bool,
    pub(crate) camera_triggers: Vec<CameraTrigger>,
}

impl World {
    /// The world of trial `trial`: its random stream is derived from the scenario's seed and the
    /// trial index, so one trial replays alone.
    pub fn for_trial(scenario: &Scenario, trial: u64) -> Result<World, WorldError> {
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.spec.seed);
        rng.set_stream(trial);
        World::new(scenario, rng)
    }

    /// Build the cell of `scenario` (belt, stations, fixture, gantry, and the UR5 when
    /// `ur5.enabled`), with no pallets yet. Every random draw comes from `rng`.
    pub fn new(scenario: &Scenario, rng: ChaCha8Rng) -> Result<World, WorldError> {
        let spec = &scenario.spec;
        let mut phys = PhysicsWorld::new();
        phys.gravity = Vector::new(0.0, 0.0, -GRAVITY_M_S2 as Real);
        let ip = &mut phys.integration_parameters;
        ip.dt = DT_S as Real;
        // The cell's parts are centimetre-sized: a 0.1 length unit scales Rapier's tolerances
        // (slop, prediction distance, sleep thresholds) to them.
        ip.length_unit = 0.1;
        // Stiff contacts: the default 30 Hz lets a resting part sink ~0.3 mm under gravity.
        ip.contact_softness = SpringCoefficients::new(240.0, 10.0);
        ip.static_contact_softness = SpringCoefficients::new(240.0, 10.0);
        // Eight iterations and warm-started joints keep a held part's fixed joint within ~25 µm
        // under seed 000's accelerations (four let it sag ~0.13 mm).
        ip.num_solver_iterations = 8;
        ip.warmstart_joints = true;

        let belt = conveyor::Belt::build(&mut phys, spec);
        let mut stations = conveyor::StationDevice::build_both(&mut phys, spec, belt.body);
        let ur5_cell = spec.cell == CellKind::Ur5;
        let (bins, fixture) = if ur5_cell {
            // Parts ride the belt freely: the stations' stoppers stay down and there is no fixture.
            for s in &mut stations {
                s.set_stopper(&mut phys, false);
            }
            (bins::build(&mut phys, spec, belt.body), None)
        } else {
            (Vec::new(), Some(part::build_fixture(&mut phys, spec, belt.body)))
        };
        let gantry = gantry::Gantry::new(&spec.gantry, &mut phys);
        let arm = if spec.ur5.enabled { Some(ur5::Ur5Arm::mount(&mut phys, &spec.ur5, &mut arm_geometry_rng(spec.seed))?) } else { None };
        let head_on_arm = arm.is_some() && ur5_cell;
        let suction = if head_on_arm { suction::SuctionHead::single_cup(&spec.suction, spec.ur5.cup_radius_mm) } else { suction::SuctionHead::new(&spec.suction) };
        Ok(World {
            phys,
            rng,
            time_s: 0.0,
            scenario: scenario.clone(),
            belt,
            stations,
            fixture,
            pallets: Vec::new(),
            frames: Vec::new(),
            gantry,
            suction,
            arm,
            bins,
            head_on_arm,
            light_on: false,
            camera_triggers: Vec::new(),
        })
    }

    /// Put a pallet on the belt, its centre `along_belt_m` downstream of the loading station
    /// (negative: upstream), carrying a frame of the scenario's model `frame_model` (or empty).
    /// The frame lies in the pocket with an offset and rotation drawn from the scenario's
    /// `placement` (clamped so that it stays inside the pocket). Returns the pallet's id and its
    /// frame's.
    pub fn add_pallet(&mut self, along_belt_m: f64, frame_model: Option<usize>) -> Result<(PalletId, Option<FrameId>), WorldError> {
        if !along_belt_m.is_finite() {
            return Err(WorldError::NonFinite { what: "pallet position" });
        }
        let models = &self.scenario.frames;
        if let Some(k) = frame_model
            && k >= models.len()
        {
            return Err(WorldError::NoSuchFrameModel { index: k, count: models.len() });
        }
        let spec = &self.scenario.spec;
        let pose = self.belt.pose_along(along_belt_m);
        let pallet = part::PalletBody::spawn(&mut self.phys, &spec.pallet, pose);
        let id = PalletId(self.pallets.len());
        let mut frame_id = None;
        if let Some(k) = frame_model {
            let placement = part::draw_placement(&mut self.rng, &spec.placement, &spec.pallet, &models[k]);
            let pose = pallet.pocket_floor(&self.phys) * placement;
            match part::FrameBody::spawn(&mut self.phys, &models[k], k, pose) {
                Ok(frame) => {
                    frame_id = Some(FrameId(self.frames.len()));
                    self.frames.push(frame);
                }
                Err(e) => {
                    self.phys.remove_body_with_colliders(pallet.body, true);
                    return Err(e);
                }
            }
        }
        self.pallets.push(pallet);
        // The photo-eyes see a pallet put across their beams at once, not after the next step.
        for s in &mut self.stations {
            s.sense(&self.phys, &self.pallets);
        }
        Ok((id, frame_id))
    }

    /// Put a frame of model `frame_model` at a pose in the cell (frame-local origin: outline
    /// centre, bottom face). For tests and studies that need an exact pose.
    pub fn add_frame_at(&mut self, frame_model: usize, pose: Isometry3<f64>) -> Result<FrameId, WorldError> {
        let models = &self.scenario.frames;
        let model = models.get(frame_model).ok_or(WorldError::NoSuchFrameModel { index: frame_model, count: models.len() })?;
        let frame = part::FrameBody::spawn(&mut self.phys, model, frame_model, pose)?;
        self.frames.push(frame);
        Ok(FrameId(self.frames.len() - 1))
    }

    /// Take a frame out of the cell, as the next process does with a placed one: its body is
    /// disabled and it leaves the truth and the scene. A frame the suction head holds stays.
    pub fn take_away_frame(&mut self, id: FrameId) -> Result<(), WorldError> {
        if self.suction.state().holding == Some(id) {
            return Err(WorldError::Held { frame: id.0 });
        }
        let f = self.frames.get_mut(id.0).ok_or(WorldError::NoSuchBody { what: "frame", index: id.0 })?;
        self.phys.bodies[f.body].set_enabled(false);
        f.gone = true;
        Ok(())
    }

    /// Take a pallet off the belt, as the line does downstream: its body is disabled and it
    /// leaves the truth, the scene and the photo-eyes. A clamped pallet stays.
    pub fn take_away_pallet(&mut self, id: PalletId) -> Result<(), WorldError> {
        if self.stations.iter().any(|s| s.clamped_pallet() == Some(id.0)) {
            return Err(WorldError::Clamped { pallet: id.0 });
        }
        let p = self.pallets.get_mut(id.0).ok_or(WorldError::NoSuchBody { what: "pallet", index: id.0 })?;
        self.phys.bodies[p.body].set_enabled(false);
        p.gone = true;
        Ok(())
    }

    /// Take a part (any frame body, held or not) out of a UR5 cell: it leaves the truth and the
    /// scene, as a part leaves a bin or falls off the belt's end. The cup lets go of it.
    pub fn take_away_part(&mut self, id: FrameId) -> Result<(), WorldError> {
        if self.suction.state().holding == Some(id) {
            self.suction.set_vacuum(&mut self.phys, &self.frames, false);
        }
        self.take_away_frame(id)
    }

    /// The pipeline's port to this world: commands and observations only.
    pub fn port(&mut self) -> CellPort<'_> {
        CellPort::new(self)
    }

    /// Ground truth: every body's pose and state, for `trial` and `metrics` only.
    pub fn truth(&self) -> Truth {
        truth::collect(self)
    }

    /// The suction head's seal and grip now (truth: the pipeline reads only the vacuum switches).
    pub fn seal(&self) -> SealState {
        self.suction.state()
    }

    /// The suction head's cups over frame `id` as they are now, sample point by sample point,
    /// with the frame's surface below each down to `reach_m` under the tip plane (truth, for the
    /// trial's forensics of a seal); `None` for a frame taken away or never given out.
    pub fn seal_probe(&self, id: FrameId, reach_m: f64) -> Option<[CupProbe; NOZZLES]> {
        let f = self.frames.get(id.0).filter(|f| !f.gone)?;
        let head = self.carrier(self.time_s).motion.pose;
        Some(self.suction.probe(&self.phys.colliders[f.collider], &head, reach_m))
    }

    /// Every visual body's current pose with a tag saying what it is, for building a render scene.
    pub fn visual_poses(&self) -> Vec<VisualPose> {
        truth::visual_poses(self)
    }

    /// The camera triggers the pipeline issued since the last call (the trial renders them).
    pub fn take_camera_triggers(&mut self) -> Vec<CameraTrigger> {
        std::mem::take(&mut self.camera_triggers)
    }

    /// Set the belt's surface speed, mm/s (line equipment, not the cell controller's: the trial
    /// or a test sets it). Wakes the pallets.
    pub fn set_belt_speed_mm_s(&mut self, speed_mm_s: f64) -> Result<(), WorldError> {
        if !speed_mm_s.is_finite() {
            return Err(WorldError::NonFinite { what: "belt speed" });
        }
        self.belt.speed_m_s = speed_mm_s * 1e-3;
        self.phys.wake_up_all(true);
        Ok(())
    }

    /// Put the UR5 at joint angles `q` (rad) at rest, its motors holding them (scenario setup).
    pub fn set_arm_joints(&mut self, q: [f64; 6]) -> Result<(), WorldError> {
        self.arm.as_mut().ok_or(CommandError::NoArm)?.teleport(&mut self.phys, q)
    }

    /// The UR5 base's pose in the cell frame (its DH base frame), if mounted.
    pub fn arm_base_pose(&self) -> Option<Isometry3<f64>> {
        self.arm.as_ref().map(|a| a.base_pose(&self.phys))
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The scenario the world was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// What carries the suction head at time `t`: the gantry (its motion known ahead from its
    /// profiles), or in a UR5 cell the arm's tool0 (its last step's motion).
    fn carrier(&self, t: f64) -> suction::Carrier {
        match &self.arm {
            Some(arm) if self.head_on_arm => arm.carrier(&self.phys),
            _ => suction::Carrier { body: self.gantry.body, motion: self.gantry.motion(t) },
        }
    }

    /// Advance the world by one fixed step of [`DT_S`].
    pub fn step(&mut self) {
        let t_next = self.time_s + DT_S;
        self.gantry.drive(&mut self.phys, t_next);
        let carrier = self.carrier(t_next);
        self.suction.update_hold(&mut self.phys, &carrier, &self.frames);
        if let Some(arm) = &mut self.arm {
            arm.drive(&mut self.phys, t_next);
        }
        self.belt.advance(DT_S);
        let hooks = conveyor::BeltHooks { belt: self.belt.collider, velocity: self.belt.surface_velocity() };
        self.phys.step_with_events(&hooks, &());
        self.time_s = t_next;
        if let Some(arm) = &mut self.arm {
            arm.track(&self.phys);
        }
        let carrier = self.carrier(self.time_s);
        self.suction.update_seal(&mut self.phys, &carrier, &self.frames);
        for s in &mut self.stations {
            s.sense(&self.phys, &self.pallets);
        }
    }

    /// Advance the world by whole steps until `seconds` more have passed (rounded to steps).
    pub fn run_for(&mut self, seconds: f64) {
        let n = (seconds / DT_S).round().max(0.0) as u64;
        for _ in 0..n {
            self.step();
        }
    }
}

/// The random stream that draws the true arm's geometry (`ur5.link_error_mm`): the scenario's
/// seed alone, so that every trial of a scenario has the same arm.
fn arm_geometry_rng(seed: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(ARM_GEOMETRY_STREAM);
    rng
}

/// The stream of [`arm_geometry_rng`], apart from the trials' (their index) and the trial
/// module's.
const ARM_GEOMETRY_STREAM: u64 = 1 << 43;

/// A Rapier pose as an `f64` isometry.
pub(crate) fn to_iso(p: &Pose) -> Isometry3<f64> {
    let t = p.translation;
    let q = p.rotation;
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(nalgebra::Quaternion::new(q.w as f64, q.x as f64, q.y as f64, q.z as f64)),
    )
}

/// An `f64` isometry as a Rapier pose.
pub(crate) fn to_pose(i: &Isometry3<f64>) -> Pose {
    let t = i.translation.vector;
    let q = i.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as Real, t.y as Real, t.z as Real),
        Rotation::from_xyzw(q.i as Real, q.j as Real, q.k as Real, q.w as Real).normalize(),
    )
}
