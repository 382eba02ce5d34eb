//! The cell controllers: seed 000's gantry cell (§3.4 Figure 3, §4.5: the loading cycle as a
//! state machine driven by IO signals, the guidance math of eqs. 12–18 and the offline
//! changeover) and the nominal model of seed 001's UR5 ([`arm`]: kinematics, trajectories,
//! collision geometry).
//!
//! `control` is pipeline. It reaches the cell only through [`crate::port::CellIo`] (commands,
//! IO signals, encoder readings, time) and a [`Camera`] that returns plain images; it knows the
//! scenario's nominal specs and its own calibration and plans. Nothing here can name a body's true
//! pose: the hardware it is handed is a trait object with no such method.
//!
//! ```compile_fail
//! // The pipeline's hardware offers IO and frames, never the truth.
//! fn pipeline(hw: &mut dyn celltwin::control::CellHardware) {
//!     let _ = hw.truth();
//! }
//! ```

pub mod arm;
pub mod changeover;
pub mod cycle;
pub mod guidance;
pub mod stereo_grasp;
pub mod tracking;

use image::GrayImage;

pub use changeover::{FramePlan, FramePlanSummary, GammaBound, bounded_grasp, pixel_calibration, plan_frame};
pub use cycle::{CellConfig, CellSetup, CycleFault, CycleReport, Guidance, LoadCycle, LocateMethod, PoseMm, StageWall};
pub use guidance::{Compensation, MarkOffset};

use crate::port::{CameraId, CellIo};

/// Errors of the controller: a stage it depends on failed in a way no cycle can recover from.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The offline or online vision failed on an image where it must not.
    #[error(transparent)]
    Vision(#[from] crate::vision::VisionError),
    /// A calibration could not be computed.
    #[error(transparent)]
    Calibration(#[from] crate::calib::CalibError),
    /// The grasp planner refused its input.
    #[error(transparent)]
    Grasp(#[from] crate::grasp::GraspError),
    /// No hole-free placement of the nozzle square exists on a frame model.
    #[error("frame model {model}: no grasp keeps the nozzles off the holes (least overlap {overlap_mm2:.3} mm²)")]
    NoFeasibleGrasp {
        /// The frame model.
        model: String,
        /// The least cup area over holes found, mm².
        overlap_mm2: f64,
    },
    /// A frame model that looks the same turned by 180°: the cell could not tell its ends apart.
    #[error("frame model {model} looks the same turned by 180°: the cell cannot tell its ends apart (outline {:.2} % off its turned copy, holes {:.1} %); give it an outline feature or a hole that is not mirrored about its centre", 100.0 * outline_asymmetry, 100.0 * hole_asymmetry)]
    SymmetricFrame {
        /// The frame model.
        model: String,
        /// Fraction of the outline (online pixels) further than a pixel from its turned copy.
        outline_asymmetry: f64,
        /// Fraction of the hole probes that the turn moves onto the other kind of ground.
        hole_asymmetry: f64,
    },
    /// A camera did not deliver a frame.
    #[error("camera {camera:?}: {reason}")]
    Capture {
        /// Which camera.
        camera: CameraId,
        /// Why.
        reason: String,
    },
    /// The cell refused a command.
    #[error(transparent)]
    Command(#[from] crate::port::CommandError),
    /// A pose the setup needs cannot be reached.
    #[error("{what} cannot be reached: {reason}")]
    Unreachable {
        /// Which pose.
        what: String,
        /// Why.
        reason: String,
    },
    /// A frame model index the setup has no plan for.
    #[error("no changeover plan for frame model {index} (the setup has {count})")]
    NoPlan {
        /// The requested index.
        index: usize,
        /// How many plans the setup has.
        count: usize,
    },
}

/// A camera the controller can trigger: the exposure happens now, and the frame comes back as a
/// plain image.
pub trait Camera {
    /// Trigger `camera` and return its frame.
    fn capture(&mut self, camera: CameraId) -> Result<GrayImage, ControlError>;
}

/// Everything the controller is connected to: the cell's IO and its cameras.
pub trait CellHardware: CellIo + Camera {}

impl<T: CellIo + Camera> CellHardware for T {}
