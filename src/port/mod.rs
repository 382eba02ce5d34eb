//! The port: the commands and observations the pipeline and the world exchange — what a real
//! cell's controller exchanges with its PLC, drives, encoders and cameras. Both `world` (which
//! implements the traits) and `control` (which drives them) import this module, so the pipeline
//! never names `world`.
//!
//! Shared by every cell: [`CameraId`] and [`CommandError`]. Per cell: [`gantry`] (seed 000's
//! gantry cell: stations, gantry axes, the four-nozzle head's switches, [`CellIo`]) and [`arm`]
//! (seed 001's UR5 conveyor cell: joint targets and encoders, the belt's encoder, the tool,
//! [`ArmIo`]). Nothing here carries a body pose: a port hands out IO signals, encoder readings
//! and the time.

pub mod arm;
pub mod gantry;

pub use arm::{ArmIo, ArmObservation};
pub use gantry::{Axis, CellIo, GantryReading, GantryTarget, IoSignals, NOZZLES, Observation, Station, StationSignals};

/// Which camera a trigger fires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CameraId {
    /// The online camera on the gantry's tool.
    Online,
    /// The offline camera over the changeover station.
    Offline,
}

/// A command the cell refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CommandError {
    /// A gantry target outside the axis' travel. Linear axes in mm, R in degrees.
    #[error("gantry {axis} target {target:.3} {unit} is outside the travel [{min}, {max}] {unit}", unit = axis.unit())]
    OutOfTravel {
        /// The axis.
        axis: Axis,
        /// The refused target (mm, or degrees for R).
        target: f64,
        /// The travel's lower limit (mm, or degrees for R).
        min: f64,
        /// The travel's upper limit (mm, or degrees for R).
        max: f64,
    },
    /// A command value that is not a finite number.
    #[error("{what} is not finite")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// An arm command while the cell has no UR5.
    #[error("the cell has no UR5 (ur5.enabled = false)")]
    NoArm,
    /// A UR5 joint target outside its limits.
    #[error("UR5 joint {joint} target {target_deg:.2}° is outside its limits [{min_deg:.1}, {max_deg:.1}]°")]
    JointOutOfRange {
        /// Joint number, 1–6.
        joint: usize,
        /// The refused target, degrees.
        target_deg: f64,
        /// Lower limit, degrees.
        min_deg: f64,
        /// Upper limit, degrees.
        max_deg: f64,
    },
}
