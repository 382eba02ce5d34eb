//! The gantry cell's port (seed 000): the conveyor's two stations, the gantry's axes and
//! encoders, the four-nozzle suction head's vacuum switches, the ring light, and [`CellIo`].

use super::{CameraId, CommandError};

/// The number of nozzles on the gantry's suction head.
pub const NOZZLES: usize = 4;

/// One of the conveyor's two stations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Station {
    /// Where a full pallet is stopped for the robot to pick from (seed 000: the loading station).
    Loading,
    /// Downstream, where the emptied pallet waits for discharge.
    Unloading,
}

/// The IO signals of one station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StationSignals {
    /// The photo-eye's beam is interrupted: a pallet is at the station.
    pub pallet_present: bool,
    /// The clamp is closed on a pallet (it is held still relative to the belt).
    pub clamped: bool,
    /// The stopper blade is up.
    pub stopper_up: bool,
}

/// A gantry axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Along the conveyor.
    X,
    /// Across the conveyor.
    Y,
    /// Vertical stroke, 0 at the top, positive downward.
    Z,
    /// Rotation of the head about the vertical.
    R,
}

impl Axis {
    /// The unit the axis' limits are written in (scenario units).
    pub fn unit(self) -> &'static str {
        if self == Axis::R { "deg" } else { "mm" }
    }
}

impl std::fmt::Display for Axis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Axis::X => "X",
            Axis::Y => "Y",
            Axis::Z => "Z",
            Axis::R => "R",
        })
    }
}

/// A commanded gantry pose in axis coordinates (SI): x and y of the TCP in the cell frame, the Z
/// stroke (0 at the top, positive down) and the head's rotation R about the vertical.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GantryTarget {
    /// X, m.
    pub x_m: f64,
    /// Y, m.
    pub y_m: f64,
    /// Z stroke, m (0 at the top, positive down).
    pub z_m: f64,
    /// R, rad.
    pub r_rad: f64,
}

/// What the gantry's encoders and its in-position signal report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GantryReading {
    /// Axis positions as the encoders count them (quantised), in [`GantryTarget`]'s coordinates.
    pub position: GantryTarget,
    /// All axes have finished their last move.
    pub in_position: bool,
}

/// The gantry cell's digital IO.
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

/// Everything the gantry cell's pipeline may observe at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Simulated time, s.
    pub time_s: f64,
    /// The IO signals.
    pub io: IoSignals,
    /// The gantry's encoders.
    pub gantry: GantryReading,
}

/// The commands and observations of the gantry cell, as the pipeline sees it.
pub trait CellIo {
    /// Start a gantry move to `target` (refused outside the travel).
    fn move_gantry(&mut self, target: GantryTarget) -> Result<(), CommandError>;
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
