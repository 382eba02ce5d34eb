//! Camera calibration from views of a planar target (Zhang, "A flexible new technique for camera
//! calibration", 2000): per view a homography from the target plane to the image, the closed-form
//! intrinsics from the constraints the homographies put on `B = K⁻ᵀK⁻¹`, each view's pose from
//! its homography, then Levenberg–Marquardt on the reprojection error of every point over the
//! focal lengths, the principal point, the lens distortion ([`BrownConrady`]) and every pose.
//! [`calibrate_stereo`] adds the relative pose of two cameras that saw the same target poses.
//!
//! Inputs are what a real cell has: the detected target points (pixels) and the target's nominal
//! geometry. No skew (square-grid sensors); distortion starts at zero.

use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector2};
use serde::{Deserialize, Serialize};

use super::error::{check_values, CalibError};
use super::linalg::{nearest_rotation, sorted_eigen};
use super::lm::{levenberg_marquardt, perturb};
use super::target_pose::{homography, pose_from_homography, PinholeIntrinsics};
use crate::lens::BrownConrady;

/// Accepted Levenberg–Marquardt steps at most.
const LM_ITERATIONS: usize = 200;
/// Central-difference step of the numerical Jacobian (relative focal length and principal
/// point, distortion coefficients, radians, metres).
const LM_STEP: f64 = 1e-7;
/// Residual given to a point that falls behind the camera, px.
const BEHIND_PX: f64 = 1e6;

/// A calibrated camera: pinhole intrinsics and lens distortion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Focal lengths and principal point, px.
    pub intrinsics: PinholeIntrinsics,
    /// Distortion, normalised coordinates.
    pub lens: BrownConrady,
}

impl CameraModel {
    /// Pixel of a point in the camera frame, distortion applied; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 0.0 {
            return None;
        }
        let [x, y] = self.lens.distort(p.x / p.z, p.y / p.z);
        let k = &self.intrinsics;
        Some(Point2::new(k.fx_px * x + k.cx_px, k.fy_px * y + k.cy_px))
    }

    /// The pixel an ideal pinhole with the same intrinsics would have seen instead of `p`
    /// (distortion removed); `None` beyond the fold of the lens model.
    pub fn undistort(&self, p: &Point2<f64>) -> Option<Point2<f64>> {
        let k = &self.intrinsics;
        let [x, y] = self.lens.undistort((p.x - k.cx_px) / k.fx_px, (p.y - k.cy_px) / k.fy_px)?;
        Some(Point2::new(k.fx_px * x + k.cx_px, k.fy_px * y + k.cy_px))
    }
}

/// Which distortion coefficients the refinement fits; the others stay zero.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LensTerms {
    /// How many radial coefficients, 0–3 (`k1`; `k1, k2`; `k1, k2, k3`).
    pub radial: usize,
    /// Whether `p1, p2` are fitted.
    pub tangential: bool,
}

impl LensTerms {
    /// `k1, k2, p1, p2`: OpenCV's default minus `k3`, right for most machine-vision lenses.
    pub const STANDARD: LensTerms = LensTerms { radial: 2, tangential: true };

    /// Indices into `[k1, k2, k3, p1, p2]` of the fitted coefficients.
    fn free(&self) -> Vec<usize> {
        (0..self.radial.min(3)).chain(if self.tangential { vec![3, 4] } else { vec![] }).collect()
    }
}

/// One camera's calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct ZhangCalibration {
    /// The refined camera.
    pub camera: CameraModel,
    /// Zhang's closed-form intrinsics before refinement (no distortion).
    pub closed_form: PinholeIntrinsics,
    /// The target's pose in each view (maps target points to camera coordinates), m.
    pub target_in_camera: Vec<Isometry3<f64>>,
    /// RMS reprojection error over every point of every view, px.
    pub rms_px: f64,
    /// Largest reprojection error, px.
    pub max_px: f64,
}

/// A stereo pair's calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCalibration {
    /// The left camera alone.
    pub left: ZhangCalibration,
    /// The right camera alone.
    pub right: ZhangCalibration,
    /// The left camera frame in the right camera frame (maps left-camera coordinates to
    /// right-camera ones), m; its translation's length is the baseline.
    pub left_in_right: Isometry3<f64>,
    /// RMS reprojection error of both cameras with the joint poses, px.
    pub rms_px: f64,
}

/// Calibrate one camera from `views_px`, each the detections of every target point (`target_m`:
/// x, y in the target plane, z = 0, metres, same order) in one image. Needs at least three views
/// in different orientations and four points.
pub fn calibrate_zhang(target_m: &[Point2<f64>], views_px: &[Vec<Point2<f64>>], terms: LensTerms) -> Result<ZhangCalibration, CalibError> {
    check_input(target_m, views_px)?;
    let closed_form = closed_form_intrinsics(target_m, views_px)?;
    let initial: Vec<Isometry3<f64>> = views_px.iter().map(|view| initial_pose(&closed_form, target_m, view)).collect();
    let free = terms.free();
    let points: Vec<Point3<f64>> = target_m.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let n_cam = 4 + free.len();
    let unpack = |x: &DVector<f64>| camera_from(&closed_form, &free, x.as_slice());
    let residual = |x: &DVector<f64>| {
        let camera = unpack(x);
        let mut r = DVector::zeros(2 * points.len() * views_px.len());
        for (v, view) in views_px.iter().enumerate() {
            let pose = perturb(&initial[v], &x.as_slice()[n_cam + 6 * v..n_cam + 6 * v + 6]);
            write_residuals(&camera, &pose, &points, view, &mut r.as_mut_slice()[2 * points.len() * v..]);
        }
        r
    };
    let x = levenberg_marquardt(DVector::zeros(n_cam + 6 * views_px.len()), residual, LM_STEP, LM_ITERATIONS);
    let camera = unpack(&x);
    let poses: Vec<Isometry3<f64>> = (0..views_px.len()).map(|v| perturb(&initial[v], &x.as_slice()[n_cam + 6 * v..n_cam + 6 * v + 6])).collect();
    let (rms_px, max_px) = error_stats(&[(&camera, &poses, views_px)], &points);
    Ok(ZhangCalibration { camera, closed_form, target_in_camera: poses, rms_px, max_px })
}

/// Calibrate a stereo pair: each camera alone ([`calibrate_zhang`]), then the left-in-right pose
/// (the mean of the views' `T_right · T_left⁻¹`) and the left camera's target poses refined by
/// Levenberg–Marquardt on both cameras' reprojection errors, the intrinsics held. View `k` of
/// each list must show the same target pose.
pub fn calibrate_stereo(target_m: &[Point2<f64>], left_px: &[Vec<Point2<f64>>], right_px: &[Vec<Point2<f64>>], terms: LensTerms) -> Result<StereoCalibration, CalibError> {
    if left_px.len() != right_px.len() {
        return Err(CalibError::LengthMismatch { what: "stereo calibration: left views against right views", left: left_px.len(), right: right_px.len() });
    }
    let left = calibrate_zhang(target_m, left_px, terms)?;
    let right = calibrate_zhang(target_m, right_px, terms)?;
    let relative: Vec<Isometry3<f64>> = left.target_in_camera.iter().zip(&right.target_in_camera).map(|(l, r)| r * l.inverse()).collect();
    let rotation_sum: Matrix3<f64> = relative.iter().map(|t| *t.rotation.to_rotation_matrix().matrix()).sum();
    let translation = relative.iter().map(|t| t.translation.vector).sum::<nalgebra::Vector3<f64>>() / relative.len() as f64;
    let initial = Isometry3::from_parts(Translation3::from(translation), UnitQuaternion::from_rotation_matrix(&nearest_rotation(&rotation_sum)));
    let points: Vec<Point3<f64>> = target_m.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
    let n = 2 * points.len();
    let residual = |x: &DVector<f64>| {
        let rel = perturb(&initial, &x.as_slice()[..6]);
        let mut r = DVector::zeros(2 * n * left_px.len());
        for v in 0..left_px.len() {
            let pose = perturb(&left.target_in_camera[v], &x.as_slice()[6 + 6 * v..12 + 6 * v]);
            write_residuals(&left.camera, &pose, &points, &left_px[v], &mut r.as_mut_slice()[2 * n * v..]);
            write_residuals(&right.camera, &(rel * pose), &points, &right_px[v], &mut r.as_mut_slice()[2 * n * v + n..]);
        }
        r
    };
    let x = levenberg_marquardt(DVector::zeros(6 + 6 * left_px.len()), residual, LM_STEP, LM_ITERATIONS);
    let left_in_right = perturb(&initial, &x.as_slice()[..6]);
    let left_poses: Vec<Isometry3<f64>> = (0..left_px.len()).map(|v| perturb(&left.target_in_camera[v], &x.as_slice()[6 + 6 * v..12 + 6 * v])).collect();
    let right_poses: Vec<Isometry3<f64>> = left_poses.iter().map(|p| left_in_right * p).collect();
    let (rms_px, _) = error_stats(&[(&left.camera, &left_poses, left_px), (&right.camera, &right_poses, right_px)], &points);
    Ok(StereoCalibration { left, right, left_in_right, rms_px })
}

/// Every view must pair up with the target's points, be finite, and there must be enough.
fn check_input(target_m: &[Point2<f64>], views_px: &[Vec<Point2<f64>>]) -> Result<(), CalibError> {
    if views_px.len() < 3 {
        return Err(CalibError::TooFew { what: "views of the target for Zhang's method", needed: 3, got: views_px.len() });
    }
    if target_m.len() < 4 {
        return Err(CalibError::TooFew { what: "target points for Zhang's method", needed: 4, got: target_m.len() });
    }
    for view in views_px {
        if view.len() != target_m.len() {
            return Err(CalibError::LengthMismatch { what: "Zhang calibration: target points against one view's detections", left: target_m.len(), right: view.len() });
        }
    }
    let flat: Vec<f64> = target_m.iter().chain(views_px.iter().flatten()).flat_map(|p| [p.x, p.y]).collect();
    check_values("target point or detection coordinate", &flat, false)
}

/// Zhang's closed form: each homography `H = [h1 h2 h3]` gives `h1ᵀBh2 = 0` and
/// `h1ᵀBh1 = h2ᵀBh2`; `B`'s six entries are the null vector of the stacked constraints (zero
/// skew added as a seventh row), and K follows from `B`. The pixels are first centred and scaled
/// to unit spread so that the constraints are well conditioned.
fn closed_form_intrinsics(target_m: &[Point2<f64>], views_px: &[Vec<Point2<f64>>]) -> Result<PinholeIntrinsics, CalibError> {
    let all: Vec<&Point2<f64>> = views_px.iter().flatten().collect();
    let n = all.len() as f64;
    let c = all.iter().map(|p| p.coords).sum::<Vector2<f64>>() / n;
    let s = (all.iter().map(|p| (p.coords - c).norm_squared()).sum::<f64>() / n).sqrt().max(1e-9);
    let mut rows: Vec<[f64; 6]> = Vec::with_capacity(2 * views_px.len() + 1);
    for view in views_px {
        let normalised: Vec<Vector2<f64>> = view.iter().map(|p| (p.coords - c) / s).collect();
        let h = homography(target_m, &normalised);
        let v = |i: usize, j: usize| {
            let (a, b) = (h.column(i), h.column(j));
            [a[0] * b[0], a[0] * b[1] + a[1] * b[0], a[1] * b[1], a[2] * b[0] + a[0] * b[2], a[2] * b[1] + a[1] * b[2], a[2] * b[2]]
        };
        let (v12, v11, v22) = (v(0, 1), v(0, 0), v(1, 1));
        rows.push(v12);
        rows.push(std::array::from_fn(|k| v11[k] - v22[k]));
    }
    // Zero skew: B12 = 0.
    rows.push([0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let a = DMatrix::from_fn(rows.len(), 6, |i, j| rows[i][j]);
    let (values, vectors) = sorted_eigen(&a.tr_mul(&a));
    if values[4] <= 1e-9 * values[0] {
        return Err(CalibError::NotDetermined { problem: format!("the {} views do not determine the intrinsics (tilt the target differently between views)", views_px.len()) });
    }
    let mut b: Vec<f64> = vectors.column(5).iter().copied().collect();
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let d = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / d;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / d).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    let k = PinholeIntrinsics { fx_px: alpha * s, fy_px: beta * s, cx_px: u0 * s + c.x, cy_px: v0 * s + c.y };
    if ![k.fx_px, k.fy_px, k.cx_px, k.cy_px].iter().all(|v| v.is_finite()) || k.fx_px <= 0.0 || k.fy_px <= 0.0 {
        return Err(CalibError::NotDetermined { problem: format!("the closed form gave no real camera (fx {:.4}, fy {:.4} px): the views may be nearly parallel or the detections wrong", k.fx_px, k.fy_px) });
    }
    Ok(k)
}

/// A view's pose from its homography with the closed-form intrinsics: `K⁻¹H ∝ [r1 r2 t]`.
fn initial_pose(k: &PinholeIntrinsics, target_m: &[Point2<f64>], view: &[Point2<f64>]) -> Isometry3<f64> {
    let normalised: Vec<Vector2<f64>> = view.iter().map(|p| Vector2::new((p.x - k.cx_px) / k.fx_px, (p.y - k.cy_px) / k.fy_px)).collect();
    pose_from_homography(&homography(target_m, &normalised))
}

/// The camera of parameter vector `x`: relative focal-length changes, principal-point shifts in
/// focal lengths, then the free distortion coefficients.
fn camera_from(base: &PinholeIntrinsics, free: &[usize], x: &[f64]) -> CameraModel {
    let intrinsics = PinholeIntrinsics {
        fx_px: base.fx_px * (1.0 + x[0]),
        fy_px: base.fy_px * (1.0 + x[1]),
        cx_px: base.cx_px + base.fx_px * x[2],
        cy_px: base.cy_px + base.fy_px * x[3],
    };
    let mut c = [0.0; 5];
    for (k, &i) in free.iter().enumerate() {
        c[i] = x[4 + k];
    }
    CameraModel { intrinsics, lens: BrownConrady { k1: c[0], k2: c[1], k3: c[2], p1: c[3], p2: c[4] } }
}

/// `projected − observed`, u and v interleaved, into `out`'s first `2·points.len()` entries.
fn write_residuals(camera: &CameraModel, target_in_camera: &Isometry3<f64>, points: &[Point3<f64>], observed: &[Point2<f64>], out: &mut [f64]) {
    for (j, (p, o)) in points.iter().zip(observed).enumerate() {
        let d = camera.project(&(target_in_camera * p)).map_or(Vector2::repeat(BEHIND_PX), |q| q - o);
        out[2 * j] = d.x;
        out[2 * j + 1] = d.y;
    }
}

/// RMS and largest reprojection error over cameras, each with its poses and views.
fn error_stats(sets: &[(&CameraModel, &[Isometry3<f64>], &[Vec<Point2<f64>>])], points: &[Point3<f64>]) -> (f64, f64) {
    let (mut sum, mut max, mut count) = (0.0f64, 0.0f64, 0usize);
    for (camera, poses, views) in sets {
        for (pose, view) in poses.iter().zip(views.iter()) {
            let mut r = vec![0.0; 2 * points.len()];
            write_residuals(camera, pose, points, view, &mut r);
            for e in r.chunks(2).map(|d| d[0].hypot(d[1])) {
                sum += e * e;
                max = max.max(e);
                count += 1;
            }
        }
    }
    ((sum / count.max(1) as f64).sqrt(), max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn grid() -> Vec<Point2<f64>> {
        (0..6).flat_map(|j| (0..9).map(move |i| Point2::new((i as f64 - 4.0) * 0.02, (j as f64 - 2.5) * 0.02))).collect()
    }

    /// Views of the grid through `camera` from tilted poses about 0.5 m away, with Gaussian-ish
    /// detection noise of `noise_px` (uniform, same variance).
    fn views(camera: &CameraModel, count: usize, noise_px: f64, rng: &mut ChaCha8Rng) -> (Vec<Isometry3<f64>>, Vec<Vec<Point2<f64>>>) {
        let target = grid();
        (0..count)
            .map(|_| {
                let rot = Vector3::new(rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6), rng.random_range(-0.5..0.5));
                let pose = Isometry3::new(Vector3::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03), rng.random_range(0.45..0.6)), rot);
                let a = noise_px * 3f64.sqrt();
                let px = target.iter().map(|p| camera.project(&(pose * Point3::new(p.x, p.y, 0.0))).unwrap() + Vector2::new(rng.random_range(-a..=a), rng.random_range(-a..=a))).collect();
                (pose, px)
            })
            .unzip()
    }

    fn known_camera() -> CameraModel {
        CameraModel {
            intrinsics: PinholeIntrinsics { fx_px: 2400.0, fy_px: 2410.0, cx_px: 655.0, cy_px: 470.0 },
            lens: BrownConrady { k1: -0.2, k2: 0.15, k3: 0.0, p1: 1e-3, p2: -5e-4 },
        }
    }

    #[test]
    fn recovers_intrinsics_and_distortion_exactly_from_exact_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (_, views) = views(&known_camera(), 8, 0.0, &mut rng);
        let cal = calibrate_zhang(&grid(), &views, LensTerms::STANDARD).unwrap();
        let (k, t) = (cal.camera.intrinsics, known_camera().intrinsics);
        assert!(cal.rms_px < 1e-6, "rms {}", cal.rms_px);
        assert!((k.fx_px - t.fx_px).abs() < 1e-4 && (k.fy_px - t.fy_px).abs() < 1e-4 && (k.cx_px - t.cx_px).abs() < 1e-4 && (k.cy_px - t.cy_px).abs() < 1e-4, "{k:?}");
        assert!((cal.camera.lens.k1 + 0.2).abs() < 1e-6 && (cal.camera.lens.p1 - 1e-3).abs() < 1e-8, "{:?}", cal.camera.lens);
        // The closed form ignores distortion: close, not exact.
        assert!((cal.closed_form.fx_px - t.fx_px).abs() < 0.1 * t.fx_px);
    }

    #[test]
    fn stereo_recovers_the_relative_pose_exactly_from_exact_points() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let left_cam = known_camera();
        let right_cam = CameraModel { intrinsics: PinholeIntrinsics { fx_px: 2390.0, fy_px: 2395.0, cx_px: 640.0, cy_px: 480.0 }, lens: BrownConrady { k1: -0.1, ..BrownConrady::NONE } };
        let left_in_right = Isometry3::new(Vector3::new(-0.12, 0.002, 0.003), Vector3::new(0.01, 0.08, -0.005));
        let (poses, left) = views(&left_cam, 10, 0.0, &mut rng);
        let right: Vec<Vec<Point2<f64>>> = poses.iter().map(|pose| grid().iter().map(|p| right_cam.project(&(left_in_right * pose * Point3::new(p.x, p.y, 0.0))).unwrap()).collect()).collect();
        let cal = calibrate_stereo(&grid(), &left, &right, LensTerms::STANDARD).unwrap();
        let dt = (cal.left_in_right.translation.vector - left_in_right.translation.vector).norm();
        let dr = cal.left_in_right.rotation.angle_to(&left_in_right.rotation);
        assert!(dt < 1e-7 && dr < 1e-7, "baseline off by {dt} m, rotation by {dr} rad");
        assert!(cal.rms_px < 1e-6, "{}", cal.rms_px);
    }

    #[test]
    fn parallel_views_are_refused() {
        // Three views of the target face-on at different distances: the closed form is singular.
        let camera = CameraModel { lens: BrownConrady::NONE, ..known_camera() };
        let views: Vec<Vec<Point2<f64>>> = [0.4, 0.5, 0.6].iter().map(|&z| grid().iter().map(|p| camera.project(&Point3::new(p.x, p.y, z)).unwrap()).collect()).collect();
        assert!(matches!(calibrate_zhang(&grid(), &views, LensTerms { radial: 0, tangential: false }), Err(CalibError::NotDetermined { .. })));
    }
}
