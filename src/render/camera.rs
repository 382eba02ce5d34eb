//! The pinhole camera: intrinsics built from a data sheet, a pose, and the projection that the
//! GPU uses too.
//!
//! Camera frame: OpenCV convention (x right, y down, z forward along the optical axis). Pixel
//! (0, 0) is the centre of the top-left pixel, so an ideal camera's principal point is
//! `((W − 1) / 2, (H − 1) / 2)`.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::lens::BrownConrady;
use crate::scenario::CameraSpec;

/// Intrinsic parameters of a pinhole camera with Brown–Conrady distortion ([`BrownConrady`]:
/// radial k1, k2, k3 and tangential p1, p2, OpenCV's convention, normalised coordinates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels (pixel-centre convention).
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// First radial distortion coefficient (normalised image coordinates).
    pub k1: f64,
    /// Second radial distortion coefficient.
    pub k2: f64,
    /// Third radial distortion coefficient.
    pub k3: f64,
    /// First tangential distortion coefficient.
    pub p1: f64,
    /// Second tangential distortion coefficient.
    pub p2: f64,
}

impl Intrinsics {
    /// The nominal intrinsics of a camera as specified: square pixels, the principal point at the
    /// image centre, the spec's distortion.
    pub fn from_spec(spec: &CameraSpec) -> Intrinsics {
        let [width, height] = spec.resolution_px;
        let f = spec.focal_px();
        Intrinsics {
            width,
            height,
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            k1: spec.k1,
            k2: spec.k2,
            k3: spec.k3,
            p1: spec.p1,
            p2: spec.p2,
        }
    }

    /// The same camera without distortion: the one the GPU renders before the sensor model.
    pub fn ideal(&self) -> Intrinsics {
        Intrinsics { k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0, ..*self }
    }

    /// The lens's distortion coefficients.
    pub fn lens(&self) -> BrownConrady {
        BrownConrady { k1: self.k1, k2: self.k2, k3: self.k3, p1: self.p1, p2: self.p2 }
    }

    /// Whether the lens distorts (any coefficient non-zero).
    pub fn is_distorted(&self) -> bool {
        !self.lens().is_none()
    }

    /// The intrinsic matrix K (pixel-centre convention).
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Pixel of a point in the camera frame (distortion applied); `None` behind the camera.
    /// The pixel may lie outside the image.
    pub fn project_camera_point(&self, p: &Point3<f64>) -> Option<[f64; 2]> {
        if p.z <= 0.0 {
            return None;
        }
        let [x, y] = self.lens().distort(p.x / p.z, p.y / p.z);
        Some([self.fx * x + self.cx, self.fy * y + self.cy])
    }

    /// The undistorted pixel whose distorted image is pixel `(u, v)`: where the ideal render must
    /// be sampled to produce the distorted one. Newton's method ([`BrownConrady::undistort`]), to
    /// about 1e-11 px; a pixel with no undistorted source (beyond the fold of an extreme barrel
    /// lens) maps to itself.
    pub fn undistort_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        self.undistort_pixel_from(u, v, [u, v])
    }

    /// [`Intrinsics::undistort_pixel`] started from the undistorted pixel `start_px` (a
    /// neighbouring pixel's solution, so that a whole image needs two or three Newton steps a
    /// pixel).
    pub fn undistort_pixel_from(&self, u: f64, v: f64, start_px: [f64; 2]) -> [f64; 2] {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        let start = [(start_px[0] - self.cx) / self.fx, (start_px[1] - self.cy) / self.fy];
        match self.lens().undistort_from(xd, yd, start) {
            Some([x, y]) => [self.fx * x + self.cx, self.fy * y + self.cy],
            None => [u, v],
        }
    }
}

/// A camera: intrinsics and where it is in the cell.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Intrinsics.
    pub intrinsics: Intrinsics,
    /// Pose of the camera frame (OpenCV convention) in the cell frame.
    pub pose_world_from_camera: Isometry3<f64>,
}

impl Camera {
    /// A camera whose centre is at `center_world` (m) looking straight down (−z of the cell), its
    /// image u axis rotated by `yaw_rad` from the cell's +x about the optical axis. With yaw 0,
    /// u runs along cell +x and v along cell −y.
    pub fn looking_down(intrinsics: Intrinsics, center_world: Vector3<f64>, yaw_rad: f64) -> Camera {
        let (s, c) = yaw_rad.sin_cos();
        let axes = Matrix3::from_columns(&[Vector3::new(c, s, 0.0), Vector3::new(s, -c, 0.0), Vector3::new(0.0, 0.0, -1.0)]);
        let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
        Camera { intrinsics, pose_world_from_camera: Isometry3::from_parts(Translation3::from(center_world), rotation) }
    }

    /// A point of the cell frame (m) in the camera frame.
    pub fn to_camera(&self, p_world: &Point3<f64>) -> Point3<f64> {
        self.pose_world_from_camera.inverse_transform_point(p_world)
    }

    /// Pixel of a cell-frame point (m), distortion included; `None` behind the camera.
    pub fn project(&self, p_world: &Point3<f64>) -> Option<[f64; 2]> {
        self.intrinsics.project_camera_point(&self.to_camera(p_world))
    }

    /// The same camera without lens distortion.
    pub fn ideal(&self) -> Camera {
        Camera { intrinsics: self.intrinsics.ideal(), ..*self }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::Cameras;

    #[test]
    fn principal_point_is_the_image_centre_and_yaw_zero_maps_x_to_u() {
        let spec = Cameras::default().offline;
        let cam = Camera::looking_down(Intrinsics::from_spec(&spec), Vector3::new(0.1, 0.2, 0.5), 0.0);
        let [u, v] = cam.project(&Point3::new(0.1, 0.2, 0.0)).unwrap();
        assert!((u - 1295.5).abs() < 1e-9 && (v - 971.5).abs() < 1e-9);
        let [u1, v1] = cam.project(&Point3::new(0.101, 0.201, 0.0)).unwrap();
        assert!(u1 > u && v1 < v, "u along +x, v along −y");
        assert!((u1 - u - 1e-3 / 0.5 * spec.focal_px()).abs() < 1e-9);
    }

    #[test]
    fn undistort_inverts_the_distortion() {
        let mut k = Intrinsics::from_spec(&Cameras::default().online);
        (k.k1, k.k2) = (-0.2, 0.05);
        for &(x, y) in &[(0.0, 0.0), (0.03, -0.02), (-0.05, 0.04)] {
            let [u, v] = k.project_camera_point(&Point3::new(x, y, 1.0)).unwrap();
            let [ui, vi] = k.undistort_pixel(u, v);
            let [ue, ve] = k.ideal().project_camera_point(&Point3::new(x, y, 1.0)).unwrap();
            assert!((ui - ue).abs() < 1e-9 && (vi - ve).abs() < 1e-9);
        }
    }

    #[test]
    fn the_remaps_inverse_is_exact_to_1e_9_px_over_a_2592_by_1944_image_with_tangential_terms() {
        // The sensor's remap solves each output pixel from its left neighbour's solution: check
        // that path, row by row, against the forward projection at every 7th pixel.
        let mut k = Intrinsics::from_spec(&Cameras::default().offline);
        (k.k1, k.k2, k.k3, k.p1, k.p2) = (-0.3, 0.1, -0.02, 2e-3, -1.5e-3);
        k.cx += 9.0;
        let mut worst = 0.0f64;
        for v in (0..k.height).step_by(7) {
            let mut start = [0.0, v as f64];
            for u in 0..k.width {
                let [x, y] = k.undistort_pixel_from(u as f64, v as f64, start);
                start = [x, y];
                if u % 7 == 0 {
                    let ray = Point3::new((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0);
                    let [ud, vd] = k.project_camera_point(&ray).unwrap();
                    worst = worst.max((ud - u as f64).abs().max((vd - v as f64).abs()));
                }
            }
        }
        assert!(worst < 1e-9, "worst round trip {worst:e} px");
    }
}
