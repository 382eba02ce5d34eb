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
//! - [`calibrate_zhang`]: intrinsics and lens distortion from views of a planar target (Zhang's
//!   method, Levenberg–Marquardt refinement); [`calibrate_stereo`]: a stereo pair's relative pose.
//! - [`park_martin`] and [`calibrate_hand_eye`]: eye-in-hand hand-eye calibration (`AX = XB`).
//!
//! Units are named in the fields: millimetres and pixels for the planar calibrations (as in the
//! paper and the CSV), metres for poses.
//!
//! ```
//! use celltwin::calib::{fit_nine_point, OutlierRule, PointPair};
//! // Four pairs of a camera with 0.25 mm/px whose v axis runs against robot Y.
//! let pairs: Vec<PointPair> = [(0.0, 0.0), (400.0, 0.0), (0.0, 300.0), (400.0, 300.0)]
//!     .iter()
//!     .map(|&(u, v)| PointPair { u_px: u, v_px: v, x_mm: 100.0 + 0.25 * u, y_mm: 200.0 - 0.25 * v })
//!     .collect();
//! let fit = fit_nine_point(&pairs, &OutlierRule::default()).unwrap();
//! let [x, y] = fit.map.apply(200.0, 100.0);
//! assert!((x - 150.0).abs() < 1e-9 && (y - 175.0).abs() < 1e-9 && fit.max_mm < 1e-9);
//! ```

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
mod zhang;

pub use active::{active_vision_calibration, ActiveCalibration, ActiveStation};
pub use csv::{parse_pairs_csv, read_pairs_csv, PAIRS_CSV_HEADER};
pub use error::CalibError;
pub use hand_eye::{calibrate_hand_eye, motion_residuals, park_martin, HandEye, HandEyeNoise, HandEyeStation, MotionResiduals};
pub use nine_point::{fit_nine_point, DroppedPair, NinePointFit, OutlierRule, PixelToRobot, PointPair};
pub use pixel::{pixel_scale, rounded_rect_perimeter, PixelScale};
pub use target_pose::{estimate_target_pose, PinholeIntrinsics, TargetPose};
pub use zhang::{calibrate_stereo, calibrate_zhang, CameraModel, LensTerms, StereoCalibration, ZhangCalibration};
