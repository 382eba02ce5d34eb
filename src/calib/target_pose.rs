//! Pose of a planar calibration target from one image: homography by normalised DLT, decomposed
//! into a rotation and a translation, then refined by Levenberg–Marquardt on the reprojection
//! error. The camera is a distortion-free pinhole (undistort detections first).

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use super::affine::check_spread;
use super::error::{check_values, CalibError};
use super::linalg::{nearest_rotation, sorted_eigen};
use super::lm::{levenberg_marquardt, perturb};

/// Pinhole intrinsics (seed 001, eq. 7): `u = fx·X/Z + cx`, `v = fy·Y/Z + cy`, pixel (0, 0) at the
/// centre of the top-left pixel, camera X right, Y down, Z forward.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PinholeIntrinsics {
    /// Focal length along u, pixels.
    pub fx_px: f64,
    /// Focal length along v, pixels.
    pub fy_px: f64,
    /// Principal point u, pixels.
    pub cx_px: f64,
    /// Principal point v, pixels.
    pub cy_px: f64,
}

impl PinholeIntrinsics {
    /// Project a point given in the camera frame; `None` if it is not in front of the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        (p.z > 0.0).then(|| Point2::new(self.fx_px * p.x / p.z + self.cx_px, self.fy_px * p.y / p.z + self.cy_px))
    }

    fn normalise(&self, p: &Point2<f64>) -> Vector2<f64> {
        Vector2::new((p.x - self.cx_px) / self.fx_px, (p.y - self.cy_px) / self.fy_px)
    }

    fn check(&self) -> Result<(), CalibError> {
        check_values("focal length (px)", &[self.fx_px, self.fy_px], true)?;
        check_values("principal point (px)", &[self.cx_px, self.cy_px], false)
    }
}

/// A target pose found from one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetPose {
    /// The target frame in the camera frame (maps target points to camera coordinates), metres.
    pub target_in_camera: Isometry3<f64>,
    /// RMS reprojection error, pixels.
    pub rms_px: f64,
    /// Largest reprojection error, pixels.
    pub max_px: f64,
}

/// Estimate the pose of a planar target whose points lie at `target_m` (x, y in the target plane,
/// z = 0, metres) and were detected at `image_px`. Needs at least four points, not collinear, in
/// the same order in both lists.
pub fn estimate_target_pose(intrinsics: &PinholeIntrinsics, target_m: &[Point2<f64>], image_px: &[Point2<f64>]) -> Result<TargetPose, CalibError> {
    intrinsics.check()?;
    if target_m.len() != image_px.len() {
        return Err(CalibError::LengthMismatch { what: "target pose: target points against detections", left: target_m.len(), right: image_px.len() });
    }
    if target_m.len() < 4 {
        return Err(CalibError::TooFew { what: "target points for a pose", needed: 4, got: target_m.len() });
    }
    let flat: Vec<f64> = target_m.iter().chain(image_px).flat_map(|p| [p.x, p.y]).collect();
    check_values("target point or detection coordinate", &flat, false)?;
    check_spread(&target_m.iter().map(|p| p.coords).collect::<Vec<_>>(), "target points")?;
    let normalised: Vec<Vector2<f64>> = image_px.iter().map(|p| intrinsics.normalise(p)).collect();
    check_spread(&normalised, "target detections")?;

    let initial = pose_from_homography(&homography(target_m, &normalised));
    let points: Vec<Point3<f64>> = target_m.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let residual = |d: &DVector<f64>| reprojection_residuals(intrinsics, &perturb(&initial, d.as_slice()), &points, image_px);
    let delta = levenberg_marquardt(DVector::zeros(6), residual, 1e-7, 50);
    let pose = perturb(&initial, delta.as_slice());
    let (rms_px, max_px) = reprojection_stats(intrinsics, &pose, &points, image_px, 0)?;
    Ok(TargetPose { target_in_camera: pose, rms_px, max_px })
}

/// Residuals `projected − observed` (u and v interleaved) of `points` seen through `target_in_camera`.
/// A point behind the camera gets a large residual so that the solver moves away from it.
pub(crate) fn reprojection_residuals(intrinsics: &PinholeIntrinsics, target_in_camera: &Isometry3<f64>, points: &[Point3<f64>], observed: &[Point2<f64>]) -> DVector<f64> {
    let mut r = DVector::zeros(2 * points.len());
    for (j, (p, o)) in points.iter().zip(observed).enumerate() {
        let d = intrinsics.project(&(target_in_camera * p)).map_or(Vector2::repeat(1e6), |q| q - o);
        r[2 * j] = d.x;
        r[2 * j + 1] = d.y;
    }
    r
}

/// RMS and max reprojection error; an error if a point is behind the camera (`station` names the image).
pub(crate) fn reprojection_stats(intrinsics: &PinholeIntrinsics, target_in_camera: &Isometry3<f64>, points: &[Point3<f64>], observed: &[Point2<f64>], station: usize) -> Result<(f64, f64), CalibError> {
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for (point, (p, o)) in points.iter().zip(observed).enumerate() {
        let c = target_in_camera * p;
        let q = intrinsics.project(&c).ok_or(CalibError::BehindCamera { station, point, depth_m: c.z })?;
        let e = (q - o).norm();
        sum += e * e;
        max = max.max(e);
    }
    Ok(((sum / points.len() as f64).sqrt(), max))
}

/// Homography from target-plane points to normalised image points (Hartley-normalised DLT).
pub(crate) fn homography(target: &[Point2<f64>], image: &[Vector2<f64>]) -> Matrix3<f64> {
    let tt = similarity_normaliser(&target.iter().map(|p| p.coords).collect::<Vec<_>>());
    let ti = similarity_normaliser(image);
    let mut a = DMatrix::zeros(2 * target.len(), 9);
    for (k, (p, q)) in target.iter().zip(image).enumerate() {
        let x = tt * Vector3::new(p.x, p.y, 1.0);
        let y = ti * Vector3::new(q.x, q.y, 1.0);
        let (u, v) = (y.x / y.z, y.y / y.z);
        let xr = [x.x, x.y, x.z];
        for c in 0..3 {
            a[(2 * k, c)] = xr[c];
            a[(2 * k, 6 + c)] = -u * xr[c];
            a[(2 * k + 1, 3 + c)] = xr[c];
            a[(2 * k + 1, 6 + c)] = -v * xr[c];
        }
    }
    // The null vector of A is the eigenvector of AᵀA with the smallest eigenvalue.
    let (_, vectors) = sorted_eigen(&a.tr_mul(&a));
    let h = vectors.column(8);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    ti.try_inverse().unwrap_or_else(Matrix3::identity) * hn * tt
}

/// Translate to the centroid and scale to a mean distance of √2.
fn similarity_normaliser(points: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = points.len() as f64;
    let c = points.iter().sum::<Vector2<f64>>() / n;
    let d = points.iter().map(|p| (p - c).norm()).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// `H ∝ [r1 r2 t]`: scale so that the rotation columns have unit length, put the target in front
/// of the camera, and project the rotation onto SO(3).
pub(crate) fn pose_from_homography(h: &Matrix3<f64>) -> Isometry3<f64> {
    let (h1, h2, h3) = (h.column(0).into_owned(), h.column(1).into_owned(), h.column(2).into_owned());
    let mut s = 2.0 / (h1.norm() + h2.norm());
    if h3.z * s < 0.0 {
        s = -s;
    }
    let (r1, r2, t) = (h1 * s, h2 * s, h3 * s);
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]));
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_rotation_matrix(&r))
}
