//! The pipeline's narrow interface to the cell: commands in, observations out — what a real cell's
//! controller exchanges with its PLC, drives and cameras. Nothing here returns a body pose: the
//! port holds the world in a private field and every method either issues a command or returns
//! IO signals, encoder counts or the time. Code handed a `&mut dyn CellIo` cannot reach the truth.

use super::conveyor::{Station, StationSignals};
use super::gantry::{GantryReading, GantryTarget};
use super::suction::NOZZLES;
use super::{World, WorldError};

/// Which camera a trigger fires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CameraId {
    /// The online camera on the gantry's tool.
    Online,
    /// The offline camera over the changeover station.
    Offline,
}

/// A camera trigger the pipeline issued; the trial renders it from the poses at `time_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraTrigger {
    /// Which camera.
    pub camera: CameraId,
    /// Simulated time of the exposure, s.
    pub time_s: f64,
    /// Whether the ring light was on.
    pub light_on: bool,
}

/// The cell's digital IO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct IoSignals {
    /// The loading station's photo-eye, clamp and stopper.
    pub loading: StationSignals,
    /// The unloading station's.
    pub unloading: StationSignals,
    /// The vacuum valve is open.
    pub vacuum_on: bool,
    /// Each nozzle's vacuum switch: its cup has sealed.
    pub vacuum_ok: [bool; NOZZLES],
    /// The ring light is on.
    pub light_on: bool,
}

/// Everything the pipeline may observe at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Simulated time, s.
    pub time_s: f64,
    /// The IO signals.
    pub io: IoSignals,
    /// The gantry's encoders.
    pub gantry: GantryReading,
    /// The UR5's joint encoders, rad (if the cell has the arm).
    pub arm_joints_rad: Option<[f64; 6]>,
}

/// The commands and observations of a cell, as the pipeline sees it.
pub trait CellIo {
    /// Start a gantry move to `target` (refused outside the travel).
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), WorldError>;
    /// Set the UR5's joint position targets, rad (refused outside the joint limits).
    fn move_arm(&mut self, joints_rad: [f64; 6]) -> Result<(), WorldError>;
    /// Open or close the vacuum valve.
    fn set_vacuum(&mut self, on: bool);
    /// Close or open a station's pallet clamp.
    fn set_clamp(&mut self, station: Station, closed: bool);
    /// Raise or lower a station's stopper.
    fn set_stopper(&mut self, station: Station, up: bool);
    /// Switch the ring light.
    fn set_light(&mut self, on: bool);
    /// Fire a camera now.
    fn trigger_camera(&mut self, camera: CameraId);
    /// Read the IO, the encoders and the time.
    fn observe(&self) -> Observation;
}

/// The port to a [`World`]: the only [`CellIo`] implementation. It borrows the world privately,
/// so pipeline code given a port (or a `&mut dyn CellIo`) has no path to a body pose:
///
/// ```compile_fail
/// fn pipeline(port: &mut celltwin::world::CellPort<'_>) {
///     let _truth = port.world.truth(); // error: field `world` is private
/// }
/// ```
pub struct CellPort<'w> {
    world: &'w mut World,
}

impl<'w> CellPort<'w> {
    pub(super) fn new(world: &'w mut World) -> Self {
        CellPort { world }
    }
}

fn station_index(s: Station) -> usize {
    match s {
        Station::Loading => 0,
        Station::Unloading => 1,
    }
}

impl CellIo for CellPort<'_> {
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), WorldError> {
        let w = &mut *self.world;
        w.gantry.command(target, w.time_s, &mut w.rng)
    }

    fn move_arm(&mut self, joints_rad: [f64; 6]) -> Result<(), WorldError> {
        self.world.arm.as_mut().ok_or(WorldError::NoArm)?.set_targets(joints_rad)
    }

    fn set_vacuum(&mut self, on: bool) {
        let w = &mut *self.world;
        w.suction.set_vacuum(&mut w.phys, &w.frames, on);
    }

    fn set_clamp(&mut self, station: Station, closed: bool) {
        let w = &mut *self.world;
        w.stations[station_index(station)].set_clamp(&mut w.phys, &w.pallets, closed);
    }

    fn set_stopper(&mut self, station: Station, up: bool) {
        let w = &mut *self.world;
        w.stations[station_index(station)].set_stopper(&mut w.phys, up);
    }

    fn set_light(&mut self, on: bool) {
        self.world.light_on = on;
    }

    fn trigger_camera(&mut self, camera: CameraId) {
        let w = &mut *self.world;
        w.camera_triggers.push(CameraTrigger { camera, time_s: w.time_s, light_on: w.light_on });
    }

    fn observe(&self) -> Observation {
        self.world.observe()
    }
}

impl World {
    /// What the port's [`CellIo::observe`] reads: IO signals, encoder readings and the time —
    /// no pose. Offered on `&World` so adapters around the port need not cache it.
    pub fn observe(&self) -> Observation {
        let w = self;
        Observation {
            time_s: w.time_s,
            io: IoSignals {
                loading: w.stations[0].signals,
                unloading: w.stations[1].signals,
                vacuum_on: w.suction.vacuum_on,
                vacuum_ok: w.suction.switches(),
                light_on: w.light_on,
            },
            gantry: w.gantry.reading(w.time_s),
            arm_joints_rad: w.arm.as_ref().map(|a| a.joint_positions(&w.phys)),
        }
    }
}
