//! A point's 3D position from its pixels in the two images of a calibrated stereo head (seed
//! 002 §3.2–3.3), two ways:
//!
//! - [`PlanarHead`]: the paper's simplified model (its Figure 4, eqs. 1–7). The cameras' x and z
//!   axes are taken as coplanar (a pan–tilt head), so a point's y is shared; each camera is
//!   turned inwards by its vergence β; radial distortion is removed by the first-order division
//!   of eq. 3, `x* = x / (1 + κ r)`, `r = x² + y²` (here on normalised coordinates, so κ is the
//!   calibration's `k1`); the depth follows from the triangle of the baseline and the two rays.
//! - [`triangulate_general`]: the calibrated projection matrices, distortion removed exactly
//!   (Newton, `crate::lens`), the point midway between the two rays where they pass closest.
//!
//! Both return the point in the left camera's frame (OpenCV: x right, y down, z forward), m.

use nalgebra::{Point2, Point3, Vector3};

use crate::calib::{CameraModel, StereoCalibration};

/// The planar model's parameters, from a stereo calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarHead {
    /// Left and right camera: fx, fy, cx, cy, px.
    pub cameras: [[f64; 4]; 2],
    /// Left and right κ (normalised coordinates).
    pub kappa: [f64; 2],
    /// Baseline B, m.
    pub baseline_m: f64,
    /// Vergence β_L, β_R: each optical axis turned from the baseline's normal towards the other
    /// camera, rad.
    pub beta_rad: [f64; 2],
}

impl PlanarHead {
    /// The model's parameters from `calibration`: the intrinsics and κ of each camera, B the
    /// distance between the optical centres, β from the baseline's direction in each camera
    /// (`sin β = b̂ · ẑ`).
    pub fn from_calibration(calibration: &StereoCalibration) -> PlanarHead {
        let t = &calibration.left_in_right;
        // The right camera's centre in the left frame, the left camera's in the right frame.
        let right_in_left = -(t.rotation.inverse() * t.translation.vector);
        let left_in_right = t.translation.vector;
        let b = right_in_left.norm();
        let k = |c: &CameraModel| [c.intrinsics.fx_px, c.intrinsics.fy_px, c.intrinsics.cx_px, c.intrinsics.cy_px];
        PlanarHead {
            cameras: [k(&calibration.left.camera), k(&calibration.right.camera)],
            kappa: [calibration.left.camera.lens.k1, calibration.right.camera.lens.k1],
            baseline_m: b,
            beta_rad: [(right_in_left.z / b).asin(), (left_in_right.z / b).asin()],
        }
    }

    /// Eqs. 2–3: the pixel's normalised coordinates in camera `side`, distortion divided out.
    fn corrected(&self, side: usize, p: &Point2<f64>) -> [f64; 2] {
        let [fx, fy, cx, cy] = self.cameras[side];
        let (x, y) = ((p.x - cx) / fx, (p.y - cy) / fy);
        let d = 1.0 + self.kappa[side] * (x * x + y * y);
        [x / d, y / d]
    }

    /// Eqs. 1–7: the point seen at `left` and `right` (pixels), in the left camera's frame;
    /// `None` when the rays do not meet in front of the head.
    pub fn triangulate(&self, left: &Point2<f64>, right: &Point2<f64>) -> Option<Point3<f64>> {
        let ([xl, yl], [xr, _]) = (self.corrected(0, left), self.corrected(1, right));
        // Eq. 5 (on normalised coordinates, f = 1).
        let (alpha_l, alpha_r) = (xl.atan(), (-xr).atan());
        let (al, ar) = (alpha_l + self.beta_rad[0], alpha_r + self.beta_rad[1]);
        let b = self.baseline_m;
        // Eq. 7, and the angle at the point (γ = al + ar) must open in front.
        let sum = al + ar;
        if sum <= 0.0 || sum >= std::f64::consts::PI {
            return None;
        }
        let d_l = b * al.cos() / sum.tan() + b * al.sin();
        // Eq. 4 then eq. 1.
        let z = d_l * alpha_l.cos();
        (z > 0.0 && z.is_finite()).then(|| Point3::new(xl * z, yl * z, z))
    }
}

/// The point seen at `left` and `right` (pixels) from the calibrated cameras, distortion removed
/// exactly: midway between the two rays where they pass closest, in the left camera's frame, m.
/// `None` beyond a lens's fold, for parallel rays, or behind either camera.
pub fn triangulate_general(calibration: &StereoCalibration, left: &Point2<f64>, right: &Point2<f64>) -> Option<Point3<f64>> {
    let ray = |c: &CameraModel, p: &Point2<f64>| {
        let k = &c.intrinsics;
        let [x, y] = c.lens.undistort((p.x - k.cx_px) / k.fx_px, (p.y - k.cy_px) / k.fy_px)?;
        Some(Vector3::new(x, y, 1.0))
    };
    let t = &calibration.left_in_right;
    let (dl, dr) = (ray(&calibration.left.camera, left)?, t.rotation.inverse() * ray(&calibration.right.camera, right)?);
    let origin_r = -(t.rotation.inverse() * t.translation.vector);
    // Closest points: s·dl and origin_r + u·dr, the joining segment normal to both rays.
    let w = -origin_r;
    let (a, b, c, d, e) = (dl.dot(&dl), dl.dot(&dr), dr.dot(&dr), dl.dot(&w), dr.dot(&w));
    let denom = a * c - b * b;
    if denom <= 1e-12 * a * c {
        return None;
    }
    let (s, u) = ((b * e - c * d) / denom, (a * e - b * d) / denom);
    if s <= 0.0 || u <= 0.0 {
        return None;
    }
    Some(Point3::from((dl * s + origin_r + dr * u) / 2.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calib::{PinholeIntrinsics, ZhangCalibration};
    use crate::lens::BrownConrady;
    use nalgebra::{Isometry3, Vector3};

    fn camera(fx: f64, cx: f64, cy: f64, k1: f64) -> ZhangCalibration {
        let camera = CameraModel { intrinsics: PinholeIntrinsics { fx_px: fx, fy_px: fx * 1.0002, cx_px: cx, cy_px: cy }, lens: BrownConrady { k1, ..BrownConrady::NONE } };
        ZhangCalibration { camera, closed_form: camera.intrinsics, target_in_camera: vec![], rms_px: 0.0, max_px: 0.0 }
    }

    /// A verged pair 200 mm apart, each turned 7° in, the right camera's centre at +x of the left.
    fn verged_pair(k1: f64) -> StereoCalibration {
        let beta = 7f64.to_radians();
        // Right camera in the left frame: at (B cos β, 0, B sin β) seen from the left camera,
        // turned by −2β about y.
        let right_in_left = Isometry3::new(Vector3::new(0.2 * beta.cos(), 0.0, 0.2 * beta.sin()), Vector3::new(0.0, -2.0 * beta, 0.0));
        StereoCalibration { left: camera(1818.0, 803.0, 596.0, k1), right: camera(1825.0, 795.0, 601.0, k1 * 1.05), left_in_right: right_in_left.inverse(), rms_px: 0.0 }
    }

    fn pixels(cal: &StereoCalibration, p: &Point3<f64>) -> (Point2<f64>, Point2<f64>) {
        (cal.left.camera.project(p).unwrap(), cal.right.camera.project(&(cal.left_in_right * p)).unwrap())
    }

    #[test]
    fn planar_model_finds_the_vergence_and_the_baseline() {
        let head = PlanarHead::from_calibration(&verged_pair(-0.12));
        assert!((head.baseline_m - 0.2).abs() < 1e-12);
        for beta in head.beta_rad {
            assert!((beta - 7f64.to_radians()).abs() < 1e-12, "{beta}");
        }
    }

    #[test]
    fn both_triangulations_are_exact_on_an_undistorted_planar_head() {
        let cal = verged_pair(0.0);
        let head = PlanarHead::from_calibration(&cal);
        for p in [Point3::new(0.1, 0.0, 0.8), Point3::new(-0.05, 0.08, 0.55), Point3::new(0.2, -0.1, 0.9)] {
            let (l, r) = pixels(&cal, &p);
            let general = triangulate_general(&cal, &l, &r).unwrap();
            assert!((general - p).norm() < 1e-9, "general {general:?} for {p:?}");
            // The planar model is exact where its assumption (shared y) holds: y = 0 here only.
            if p.y == 0.0 {
                let planar = head.triangulate(&l, &r).unwrap();
                assert!((planar - p).norm() < 1e-9, "planar {planar:?} for {p:?}");
            }
        }
    }

    #[test]
    fn general_triangulation_removes_distortion_exactly_and_the_planar_models_error_stays_small() {
        let cal = verged_pair(-0.12);
        let head = PlanarHead::from_calibration(&cal);
        let mut worst_planar = 0.0f64;
        for p in [Point3::new(0.1, 0.02, 0.8), Point3::new(-0.05, 0.08, 0.55), Point3::new(0.2, -0.1, 0.9), Point3::new(0.0, 0.15, 0.6)] {
            let (l, r) = pixels(&cal, &p);
            assert!((triangulate_general(&cal, &l, &r).unwrap() - p).norm() < 1e-9);
            worst_planar = worst_planar.max((head.triangulate(&l, &r).unwrap() - p).norm());
        }
        // The planar model's approximations (shared y, first-order κ) cost millimetres, not
        // centimetres (the paper: below 5 mm over 50–90 cm).
        assert!(worst_planar > 1e-6 && worst_planar < 5e-3, "planar model off by {worst_planar} m");
    }

    #[test]
    fn rays_that_diverge_give_no_point() {
        let cal = verged_pair(0.0);
        // The left pixel far left, the right pixel far right: the rays cross behind the head.
        assert_eq!(triangulate_general(&cal, &Point2::new(10.0, 600.0), &Point2::new(1590.0, 600.0)), None);
        assert_eq!(PlanarHead::from_calibration(&cal).triangulate(&Point2::new(10.0, 600.0), &Point2::new(1590.0, 600.0)), None);
    }
}
