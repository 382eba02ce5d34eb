//! The `calib` stage (see ARCHITECTURE.md): the calibrations a real cell performs, from what it
//! measures — pixel positions found by `vision`, robot encoder readings and commanded moves,
//! nominal specs — never from the twin's true camera pose or scale. Plain numbers and nalgebra
//! types in, results out.
//!
//! - [`pixel_scale`]: offline pixel calibration, seed 000 eq. 8 (Table 8).
//! - [`active_vision_calibration`]: online active-vision self-calibration, eqs. 9–10, by least
//!   squares over any number of stations, with the camera's axis angles.
//! - [`fit_nine_point`]: nine-point calibration, eq. 11 (Table 9, eq. 19), with residuals and
//!   outlier rejection; [`read_pairs_csv`] reads its input.
//! - [`estimate_target_pose`]: a planar target's pose from one image (DLT + refinement).
//! - [`park_martin`] and [`calibrate_hand_eye`]: eye-in-hand hand-eye calibration (`AX = XB`).
//!
//! Units are named in the fields: millimetres and pixels for the planar calibrations (as in the
//! paper and the CSV), metres for poses.

mod active;
mod affine;
mod csv;
mod error;
mod hand_eye;
mod linalg;
mod lm;
mod nine_point;
mod pixel;
mod target_pose;

pub use active::{active_vision_calibration, ActiveCalibration, ActiveStation};
pub use csv::{parse_pairs_csv, read_pairs_csv, PAIRS_CSV_HEADER};
pub use error::CalibError;
pub use hand_eye::{calibrate_hand_eye, motion_residuals, park_martin, HandEye, HandEyeNoise, HandEyeStation, MotionResiduals};
pub use nine_point::{fit_nine_point, DroppedPair, NinePointFit, OutlierRule, PixelToRobot, PointPair};
pub use pixel::{pixel_scale, rounded_rect_perimeter, PixelScale};
pub use target_pose::{estimate_target_pose, PinholeIntrinsics, TargetPose};
