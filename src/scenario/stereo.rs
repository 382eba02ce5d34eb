//! Seed 002's stereo head as specified (the MINERVA head, its Figure 4): two greyscale cameras on
//! the tilt bar of a pan–tilt unit, `baseline_mm` apart, each turned inwards by `vergence_deg`,
//! wide-angle lenses with radial distortion κ. These are the nominal values of a data sheet: the
//! pipeline may read them; the head the twin builds (`world::stereo_head`) deviates from them by
//! the tolerances below, and the pipeline must calibrate it.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One camera of the head, as specified.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HeadCameraSpec {
    /// `[width, height]`, px.
    pub resolution_px: [u32; 2],
    /// Pixel pitch, µm (square pixels).
    pub pixel_pitch_um: f64,
    /// Lens focal length, mm.
    pub focal_length_mm: f64,
    /// Radial distortion κ: the first Brown–Conrady coefficient `k1` on normalised coordinates
    /// (`crate::lens`); negative is barrel.
    pub kappa: f64,
    /// Gaussian sensor noise, σ in grey levels.
    pub noise_sigma: f64,
}

impl HeadCameraSpec {
    /// The nominal focal length, px.
    pub fn focal_px(&self) -> f64 {
        self.focal_length_mm * 1e3 / self.pixel_pitch_um
    }
}

/// How far the built head may deviate from its spec (one standard deviation of the seeded draw).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HeadTolerances {
    /// Focal length, relative.
    pub focal_rel: f64,
    /// Principal point from the image centre, px.
    pub principal_point_px: f64,
    /// κ, relative.
    pub kappa_rel: f64,
    /// Each camera's optical centre on the bar, mm.
    pub position_mm: f64,
    /// Each camera's orientation on the bar (vergence, pitch, roll), degrees.
    pub angle_deg: f64,
}

/// The stereo head as specified.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StereoHeadSpec {
    /// Both cameras' nominal spec.
    pub camera: HeadCameraSpec,
    /// Distance between the optical centres, mm.
    pub baseline_mm: f64,
    /// Each camera turned inwards from the bar's normal, degrees (β_L = β_R of Figure 4).
    pub vergence_deg: f64,
    /// The optical centres above the tilt axis, mm.
    pub above_tilt_axis_mm: f64,
    /// The pan–tilt unit's base (the pan axis at the tilt axis' height) in the cell, mm.
    pub position_mm: [f64; 3],
    /// Manufacturing tolerances of the built head.
    pub tolerances: HeadTolerances,
}

impl StereoHeadSpec {
    /// A MINERVA-like head: two 1600 × 1200 greyscale cameras (4.4 µm, 8 mm lenses: 47° across,
    /// κ = −0.12) 200 mm apart, each turned 7° inwards so that the axes cross about 81 cm ahead,
    /// in the middle of the paper's 50–90 cm working range.
    pub const MINERVA: StereoHeadSpec = StereoHeadSpec {
        camera: HeadCameraSpec { resolution_px: [1600, 1200], pixel_pitch_um: 4.4, focal_length_mm: 8.0, kappa: -0.12, noise_sigma: 1.5 },
        baseline_mm: 200.0,
        vergence_deg: 7.0,
        above_tilt_axis_mm: 60.0,
        position_mm: [0.0, 0.0, 0.0],
        tolerances: HeadTolerances { focal_rel: 0.01, principal_point_px: 8.0, kappa_rel: 0.1, position_mm: 0.3, angle_deg: 0.15 },
    };

    /// The baseline, m.
    pub fn baseline_m(&self) -> f64 {
        self.baseline_mm * 1e-3
    }

    /// The vergence of each camera, rad.
    pub fn vergence_rad(&self) -> f64 {
        self.vergence_deg.to_radians()
    }

    /// The cameras' nominal poses in the head frame H (left, right; map camera coordinates to
    /// H's). H at pan = tilt = 0: origin on the pan axis at the tilt axis' height, x forward, y
    /// left, z up; a camera (OpenCV frame) sits `above_tilt_axis` over the tilt axis, the left
    /// one at y = +B/2, its optical axis turned inwards by the vergence.
    pub fn camera_in_head(&self) -> [Isometry3<f64>; 2] {
        // A camera looking along H's +x with no vergence: its x is H's −y, its y is H's −z.
        let forward = Rotation3::from_matrix_unchecked(Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0));
        let (b, beta, up) = (self.baseline_m(), self.vergence_rad(), self.above_tilt_axis_mm * 1e-3);
        [1.0, -1.0].map(|side: f64| {
            // Left (side +1) turns towards its +x (the right camera), right towards its −x.
            let rotation = forward * Rotation3::from_axis_angle(&Vector3::y_axis(), side * beta);
            Isometry3::from_parts(Translation3::new(0.0, side * b / 2.0, up), UnitQuaternion::from_rotation_matrix(&rotation))
        })
    }

    /// The head frame H in the cell at encoder angles `pan_rad` (about the cell's z) and
    /// `tilt_rad` (about the turned y; positive looks down).
    pub fn head_in_cell(&self, pan_rad: f64, tilt_rad: f64) -> Isometry3<f64> {
        let [x, y, z] = self.position_mm;
        Isometry3::from_parts(Translation3::new(x * 1e-3, y * 1e-3, z * 1e-3), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), pan_rad) * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), tilt_rad))
    }

    /// The pan and tilt, rad, that put `target_m` (cell, m) on the head's forward ray from
    /// between its cameras (where the optical axes converge, at the vergence's distance).
    pub fn aim_at(&self, target_m: &nalgebra::Point3<f64>) -> [f64; 2] {
        let [x, y, z] = self.position_mm;
        let d = target_m.coords - Vector3::new(x, y, z) * 1e-3;
        let horizontal = d.x.hypot(d.y);
        // The cameras sit `up` over the tilt axis: the ray from them is `up` off the tilt axis.
        let up = self.above_tilt_axis_mm * 1e-3;
        let range = horizontal.hypot(d.z);
        [d.y.atan2(d.x), (-d.z).atan2(horizontal) + (up / range.max(1e-9)).clamp(-1.0, 1.0).asin()]
    }
}
