//! Hand-eye calibration of an eye-in-hand camera (`AX = XB`): the camera's pose on the robot
//! flange from robot poses (encoders and forward kinematics) and views of a fixed target.
//!
//! With `E_i` the flange in the base at station `i` and `C_i` the target in the camera, the target
//! is fixed in the base: `E_j X C_j = E_k X C_k`, so `A X = X B` with `A = E_j⁻¹ E_k` (robot motion)
//! and `B = C_j C_k⁻¹` (camera motion). [`park_martin`] solves this in closed form (rotation by
//! orthogonal Procrustes on the motions' rotation vectors, translation by linear least squares);
//! [`calibrate_hand_eye`] adds a per-image target pose, the closed form, and a Levenberg–Marquardt
//! refinement (a small bundle adjustment): `X`, the target's pose in the base and a correction of
//! every encoder pose are fitted to all detections, each residual weighted by its expected noise
//! ([`HandEyeNoise`]). Refining on the reprojection error alone, with the encoder poses taken as
//! exact, was tried first and came out worse than the closed form (0.02–0.12° against 0.01–0.05°
//! over 16 simulated runs with tilts up to 25°): 0.01° of encoder noise moves the image more than
//! 0.1 px of corner noise, and the solver bent `X` to absorb it.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

use super::error::{check_values, CalibError};
use super::lm::{levenberg_marquardt, perturb};
use super::linalg::{least_squares, nearest_rotation, singular_values};
use super::target_pose::{estimate_target_pose, reprojection_residuals, reprojection_stats, PinholeIntrinsics};

/// Smallest allowed ratio of the second to the first singular value of the rotation-axis
/// correlation: below it every motion turns about (nearly) the same axis.
const MIN_AXIS_SPREAD: f64 = 1e-2;

/// One calibration station: where the robot's flange was and where the target's points were seen.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeStation {
    /// The flange (tool0) frame in the robot base frame, from the encoders, metres.
    pub flange_in_base: Isometry3<f64>,
    /// Detected target points, pixels, one for every point of the target's list and in its order
    /// (a station that saw only part of the target is left out).
    pub target_px: Vec<Point2<f64>>,
}

/// Expected measurement noise (one standard deviation), used to weight the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HandEyeNoise {
    /// Corner detection noise per image coordinate, pixels.
    pub corner_px: f64,
    /// Encoder pose noise per axis, translation, mm.
    pub robot_mm: f64,
    /// Encoder pose noise per axis, rotation, degrees.
    pub robot_deg: f64,
}

impl Default for HandEyeNoise {
    /// 0.1 px, 0.02 mm, 0.01°: a good corner detector and a UR5's repeatability.
    fn default() -> Self {
        Self { corner_px: 0.1, robot_mm: 0.02, robot_deg: 0.01 }
    }
}

/// The result of [`calibrate_hand_eye`].
#[derive(Debug, Clone, PartialEq)]
pub struct HandEye {
    /// `X`: the camera frame in the flange frame, after refinement, metres.
    pub camera_in_flange: Isometry3<f64>,
    /// The target frame in the robot base frame, after refinement, metres.
    pub target_in_base: Isometry3<f64>,
    /// `X` from the closed form alone (before refinement).
    pub closed_form_camera_in_flange: Isometry3<f64>,
    /// RMS reprojection error over all detections after refinement (through the corrected
    /// encoder poses), pixels.
    pub rms_px: f64,
    /// Largest reprojection error after refinement, pixels.
    pub max_px: f64,
    /// Consistency of the motions with the result (see [`MotionResiduals`]).
    pub motion_residuals: MotionResiduals,
}

/// How well `A_i X = X B_i` holds over the motion pairs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MotionResiduals {
    /// RMS rotation angle of `(A X)⁻¹ (X B)`, degrees.
    pub rotation_rms_deg: f64,
    /// RMS translation of `(A X)⁻¹ (X B)`, mm.
    pub translation_rms_mm: f64,
}

/// Park–Martin closed form of `AX = XB` from station poses: `flange_in_base[i]` (`E_i`) and
/// `target_in_camera[i]` (`C_i`); every pair of stations gives one motion. Returns `X`, the camera
/// in the flange. Needs three stations or more whose relative rotations turn about at least two
/// different axes.
pub fn park_martin(flange_in_base: &[Isometry3<f64>], target_in_camera: &[Isometry3<f64>]) -> Result<Isometry3<f64>, CalibError> {
    let motions = relative_motions(flange_in_base, target_in_camera)?;
    // α_i = R_X β_i for the rotation vectors: R_X = argmax tr(R_Xᵀ Σ α_i β_iᵀ).
    let corr: Matrix3<f64> = motions.iter().map(|(a, b)| a.rotation.scaled_axis() * b.rotation.scaled_axis().transpose()).sum();
    let spread = singular_values(&DMatrix::from_iterator(3, 3, corr.iter().copied()));
    let ratio = if spread[0] > 0.0 { spread[1] / spread[0] } else { 0.0 };
    if ratio < MIN_AXIS_SPREAD {
        return Err(CalibError::DegenerateMotions { ratio, min_ratio: MIN_AXIS_SPREAD });
    }
    let rx = nearest_rotation(&corr);
    // (R_A − I) t_X = R_X t_B − t_A, stacked over the motions.
    let m = motions.len();
    let mut lhs = DMatrix::zeros(3 * m, 3);
    let mut rhs = DMatrix::zeros(3 * m, 1);
    for (i, (a, b)) in motions.iter().enumerate() {
        lhs.view_mut((3 * i, 0), (3, 3)).copy_from(&(a.rotation.to_rotation_matrix().matrix() - Matrix3::identity()));
        rhs.view_mut((3 * i, 0), (3, 1)).copy_from(&(rx * b.translation.vector - a.translation.vector));
    }
    let (t, _) = least_squares(&lhs, &rhs).ok_or(CalibError::DegenerateMotions { ratio: 0.0, min_ratio: MIN_AXIS_SPREAD })?;
    Ok(Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_rotation_matrix(&rx)))
}

/// How well `camera_in_flange` satisfies `A X = X B` for the motions between the given stations.
pub fn motion_residuals(flange_in_base: &[Isometry3<f64>], target_in_camera: &[Isometry3<f64>], camera_in_flange: &Isometry3<f64>) -> Result<MotionResiduals, CalibError> {
    let motions = relative_motions(flange_in_base, target_in_camera)?;
    let (mut rot, mut tr) = (0.0, 0.0);
    for (a, b) in &motions {
        let e = (a * camera_in_flange).inverse() * (camera_in_flange * b);
        rot += e.rotation.angle().powi(2);
        tr += e.translation.vector.norm_squared();
    }
    let m = motions.len() as f64;
    Ok(MotionResiduals { rotation_rms_deg: (rot / m).sqrt().to_degrees(), translation_rms_mm: (tr / m).sqrt() * 1e3 })
}

/// Full eye-in-hand calibration: the target's pose in each station's image
/// ([`estimate_target_pose`]), [`park_martin`], then Levenberg–Marquardt on the camera-in-flange
/// pose, the target-in-base pose and a small correction of each encoder pose, minimising the
/// reprojection errors over `noise.corner_px` plus the corrections over the encoder noise.
///
/// `target_m` are the target's points in its own plane (z = 0), metres.
pub fn calibrate_hand_eye(intrinsics: &PinholeIntrinsics, target_m: &[Point2<f64>], stations: &[HandEyeStation], noise: &HandEyeNoise) -> Result<HandEye, CalibError> {
    if stations.len() < 3 {
        return Err(CalibError::TooFew { what: "hand-eye stations", needed: 3, got: stations.len() });
    }
    check_values("hand-eye noise (corner px, robot mm, robot deg)", &[noise.corner_px, noise.robot_mm, noise.robot_deg], true)?;
    let flange: Vec<Isometry3<f64>> = stations.iter().map(|s| s.flange_in_base).collect();
    let views = stations
        .iter()
        .enumerate()
        .map(|(station, s)| estimate_target_pose(intrinsics, target_m, &s.target_px).map(|p| p.target_in_camera).map_err(|e| CalibError::AtStation { station, problem: Box::new(e) }))
        .collect::<Result<Vec<_>, _>>()?;
    let x0 = park_martin(&flange, &views)?;
    let y0 = mean_pose(flange.iter().zip(&views).map(|(e, c)| e * x0 * c));

    let points: Vec<Point3<f64>> = target_m.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let n = stations.len();
    let prior = [noise.robot_deg.to_radians(), noise.robot_deg.to_radians(), noise.robot_deg.to_radians(), noise.robot_mm * 1e-3, noise.robot_mm * 1e-3, noise.robot_mm * 1e-3];
    // Parameters: δX (6), δY (6), then δE_i (6 per station); E_i' = E_i·exp(δE_i).
    let unpack = |d: &DVector<f64>| {
        let d = d.as_slice();
        let x = perturb(&x0, &d[..6]);
        let y = perturb(&y0, &d[6..12]);
        let flange: Vec<Isometry3<f64>> = flange.iter().enumerate().map(|(i, e)| perturb(e, &d[12 + 6 * i..18 + 6 * i])).collect();
        (x, y, flange)
    };
    let residual = |d: &DVector<f64>| {
        let (x, y, flange) = unpack(d);
        let x_inv = x.inverse();
        let mut r = Vec::with_capacity(n * (2 * points.len() + 6));
        for (s, e) in stations.iter().zip(&flange) {
            r.extend(reprojection_residuals(intrinsics, &(x_inv * e.inverse() * y), &points, &s.target_px).iter().map(|v| v / noise.corner_px));
        }
        r.extend(d.as_slice()[12..].iter().enumerate().map(|(k, v)| v / prior[k % 6]));
        DVector::from_vec(r)
    };
    let delta = levenberg_marquardt(DVector::zeros(12 + 6 * n), residual, 1e-8, 30);
    let (x, y, corrected) = unpack(&delta);

    let (mut sum, mut max_px) = (0.0, 0.0f64);
    for (i, (s, e)) in stations.iter().zip(&corrected).enumerate() {
        let (rms, max) = reprojection_stats(intrinsics, &(x.inverse() * e.inverse() * y), &points, &s.target_px, i)?;
        sum += rms * rms * points.len() as f64;
        max_px = max_px.max(max);
    }
    Ok(HandEye {
        camera_in_flange: x,
        target_in_base: y,
        closed_form_camera_in_flange: x0,
        rms_px: (sum / (points.len() * stations.len()) as f64).sqrt(),
        max_px,
        motion_residuals: motion_residuals(&flange, &views, &x)?,
    })
}

/// A relative robot motion `A` and the matching camera motion `B`.
type Motion = (Isometry3<f64>, Isometry3<f64>);

/// Relative motions `(A, B)` for every pair of stations `j < k`.
fn relative_motions(flange_in_base: &[Isometry3<f64>], target_in_camera: &[Isometry3<f64>]) -> Result<Vec<Motion>, CalibError> {
    if flange_in_base.len() != target_in_camera.len() {
        return Err(CalibError::LengthMismatch { what: "hand-eye: robot poses against target poses", left: flange_in_base.len(), right: target_in_camera.len() });
    }
    let n = flange_in_base.len();
    if n < 3 {
        return Err(CalibError::TooFew { what: "hand-eye stations", needed: 3, got: n });
    }
    let mut motions = Vec::with_capacity(n * (n - 1) / 2);
    for j in 0..n {
        for k in j + 1..n {
            let a = flange_in_base[j].inverse() * flange_in_base[k];
            let b = target_in_camera[j] * target_in_camera[k].inverse();
            motions.push((a, b));
        }
    }
    Ok(motions)
}

/// Mean of poses: chordal mean of the rotations (the rotation nearest to the summed matrices),
/// arithmetic mean of the translations.
fn mean_pose(poses: impl Iterator<Item = Isometry3<f64>>) -> Isometry3<f64> {
    let (mut t, mut r, mut n) = (Vector3::zeros(), Matrix3::zeros(), 0.0);
    for p in poses {
        t += p.translation.vector;
        r += p.rotation.to_rotation_matrix().matrix();
        n += 1.0;
    }
    Isometry3::from_parts(Translation3::from(t / n), UnitQuaternion::from_rotation_matrix(&nearest_rotation(&r)))
}
