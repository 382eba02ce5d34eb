//! The UR5 cell's port (seed 001): the arm's joint position targets and encoders, and
//! [`ArmIo`].

use super::CommandError;

/// Everything the UR5 cell's pipeline may observe at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmObservation {
    /// Simulated time, s.
    pub time_s: f64,
    /// The UR5's joint encoders, rad.
    pub joints_rad: [f64; 6],
}

/// The commands and observations of the UR5 cell, as the pipeline sees it.
pub trait ArmIo {
    /// Set the UR5's joint position targets, rad (refused outside the joint limits).
    fn move_arm(&mut self, joints_rad: [f64; 6]) -> Result<(), CommandError>;
    /// Read the arm's encoders and the time (refused when the cell has no arm).
    fn observe_arm(&self) -> Result<ArmObservation, CommandError>;
}
