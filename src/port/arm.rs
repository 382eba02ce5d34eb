//! The UR5 cell's port (seed 001): the arm's joint position targets and encoders, the belt's
//! encoder (the "belt variable" of conveyor tracking), the suction cup's valve and vacuum switch,
//! and [`ArmIo`].

use super::CommandError;

/// Everything the UR5 cell's pipeline may observe at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmObservation {
    /// Simulated time, s.
    pub time_s: f64,
    /// The UR5's joint encoders, rad.
    pub joints_rad: [f64; 6],
    /// The belt encoder's count since the cell started (`conveyor.encoder_mm_per_count` each,
    /// nominally).
    pub belt_counts: i64,
    /// The suction cup's valve is open.
    pub vacuum_on: bool,
    /// The suction cup's vacuum switch: it has sealed on a part.
    pub cup_sealed: bool,
}

/// The commands and observations of the UR5 cell, as the pipeline sees it.
pub trait ArmIo {
    /// Servo the UR5's joints to `joints_rad` (rad), the setpoints interpolated linearly over
    /// `duration_s` (0: at once), as a robot controller's servo command (refused outside the
    /// joint limits).
    fn move_arm(&mut self, joints_rad: [f64; 6], duration_s: f64) -> Result<(), CommandError>;
    /// Open or close the suction cup's valve.
    fn set_suction(&mut self, on: bool);
    /// Read the arm's and the belt's encoders, the cup's switch and the time (refused when the
    /// cell has no arm).
    fn observe_arm(&self) -> Result<ArmObservation, CommandError>;
}
