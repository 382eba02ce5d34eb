//! Seed 002's stereo head as built: the truth behind [`StereoHeadSpec`]. Each camera's focal
//! lengths, principal point and κ, and its place and orientation on the tilt bar, deviate from the
//! spec by a seeded draw within the spec's tolerances; the pan–tilt unit reports its angles
//! exactly (its encoders). Only the renderer (through [`StereoHead::cameras`]) and the scoring
//! read this; the pipeline gets the images, the encoder angles and the spec.
//!
//! Frames as in [`StereoHeadSpec::camera_in_head`] and [`StereoHeadSpec::head_in_cell`]: the
//! built head's cameras sit where the spec puts them, moved and turned by their deviations.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::render::Intrinsics;
use crate::scenario::stereo::StereoHeadSpec;

/// The built head.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoHead {
    /// The spec it was built to.
    pub spec: StereoHeadSpec,
    /// The cameras' true intrinsics and lenses (left, right).
    pub intrinsics: [Intrinsics; 2],
    /// Each camera's true pose in the head frame H (maps camera coordinates to H).
    pub camera_in_head: [Isometry3<f64>; 2],
    /// Pan angle, rad (about the cell's z).
    pub pan_rad: f64,
    /// Tilt angle, rad (positive looks down).
    pub tilt_rad: f64,
}

impl StereoHead {
    /// The head exactly as specified (no deviation), at pan = tilt = 0.
    pub fn nominal(spec: &StereoHeadSpec) -> StereoHead {
        let c = &spec.camera;
        let [w, h] = c.resolution_px;
        let f = c.focal_px();
        let k = Intrinsics { width: w, height: h, fx: f, fy: f, cx: (f64::from(w) - 1.0) / 2.0, cy: (f64::from(h) - 1.0) / 2.0, k1: c.kappa, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
        StereoHead { spec: *spec, intrinsics: [k, k], camera_in_head: spec.camera_in_head(), pan_rad: 0.0, tilt_rad: 0.0 }
    }

    /// The head built to `spec`, each camera's parameters drawn from `rng` within the
    /// tolerances (Gaussian, σ = the tolerance).
    pub fn built(spec: &StereoHeadSpec, rng: &mut impl Rng) -> StereoHead {
        let mut head = StereoHead::nominal(spec);
        let t = &spec.tolerances;
        let mut draw = |sigma: f64| Normal::new(0.0, sigma.max(0.0)).map_or(0.0, |n| n.sample(&mut *rng));
        for side in 0..2 {
            let k = &mut head.intrinsics[side];
            let f = k.fx * (1.0 + draw(t.focal_rel));
            // Square pixels to the sensor's pitch tolerance, not exactly.
            (k.fx, k.fy) = (f, f * (1.0 + draw(1e-4)));
            k.cx += draw(t.principal_point_px);
            k.cy += draw(t.principal_point_px);
            k.k1 *= 1.0 + draw(t.kappa_rel);
            let a = t.angle_deg.to_radians();
            let (dp, dr) = (Vector3::new(draw(t.position_mm), draw(t.position_mm), draw(t.position_mm)) * 1e-3, Vector3::new(draw(a), draw(a), draw(a)));
            let pose = &mut head.camera_in_head[side];
            *pose = Isometry3::from_parts(Translation3::from(pose.translation.vector + dp), pose.rotation * UnitQuaternion::from_scaled_axis(dr));
        }
        head
    }

    /// The head frame H in the cell at the current pan and tilt.
    pub fn head_in_cell(&self) -> Isometry3<f64> {
        self.spec.head_in_cell(self.pan_rad, self.tilt_rad)
    }

    /// The two cameras' poses in the cell (left, right; map camera coordinates to the cell's).
    pub fn camera_poses(&self) -> [Isometry3<f64>; 2] {
        let h = self.head_in_cell();
        [h * self.camera_in_head[0], h * self.camera_in_head[1]]
    }

    /// The true left-camera-in-right-camera pose (maps left camera coordinates to right ones): what
    /// a stereo calibration estimates. Independent of pan and tilt.
    pub fn left_in_right(&self) -> Isometry3<f64> {
        self.camera_in_head[1].inverse() * self.camera_in_head[0]
    }

    /// The true baseline (distance between the optical centres), m.
    pub fn baseline_m(&self) -> f64 {
        (self.camera_in_head[0].translation.vector - self.camera_in_head[1].translation.vector).norm()
    }

    /// Turn the head to `pan_rad`, `tilt_rad`.
    pub fn point(&mut self, pan_rad: f64, tilt_rad: f64) {
        (self.pan_rad, self.tilt_rad) = (pan_rad, tilt_rad);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn nominal_head_verges_both_axes_onto_one_point_ahead() {
        let spec = StereoHeadSpec::MINERVA;
        let head = StereoHead::nominal(&spec);
        assert!((head.baseline_m() - 0.2).abs() < 1e-12);
        // The optical axes (z of each camera) cross on H's x axis at B / 2 / tan β.
        let crossing = spec.baseline_m() / 2.0 / spec.vergence_rad().tan();
        for pose in head.camera_in_head {
            let along = pose * Point3::new(0.0, 0.0, crossing / spec.vergence_rad().cos());
            assert!(along.y.abs() < 1e-12 && (along.x - crossing).abs() < 1e-12, "{along:?}");
        }
        // The left camera's x axis points to the right camera (−y in H), its y down.
        let r = head.camera_in_head[0].rotation;
        assert!((r * Vector3::x()).y < -0.99 && (r * Vector3::y()).z < -0.99);
    }

    #[test]
    fn built_head_deviates_within_its_tolerances_and_follows_the_seed() {
        let spec = StereoHeadSpec::MINERVA;
        let a = StereoHead::built(&spec, &mut ChaCha8Rng::seed_from_u64(3));
        let b = StereoHead::built(&spec, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(a, b);
        let nominal = StereoHead::nominal(&spec);
        assert_ne!(a.intrinsics, nominal.intrinsics);
        let db = (a.baseline_m() - nominal.baseline_m()).abs();
        assert!(db > 0.0 && db < 5e-3 * 1.0, "baseline off by {db} m");
        for k in a.intrinsics {
            assert!((k.fx / nominal.intrinsics[0].fx - 1.0).abs() < 0.05 && (k.k1 / spec.camera.kappa - 1.0).abs() < 0.5);
        }
    }

    #[test]
    fn pan_and_tilt_turn_the_cameras_about_the_unit() {
        let mut head = StereoHead::nominal(&StereoHeadSpec::MINERVA);
        let target = Point3::new(0.3, 0.55, -0.4);
        let [pan, tilt] = head.spec.aim_at(&target);
        head.point(pan, tilt);
        // The cyclopean ray (between the cameras, along H's x) passes through the target.
        let [l, r] = head.camera_poses();
        let centre = Point3::from((l.translation.vector + r.translation.vector) / 2.0);
        let forward = head.head_in_cell().rotation * Vector3::x();
        let to_target = (target - centre).normalize();
        assert!(forward.angle(&to_target) < 1e-9, "off by {} rad", forward.angle(&to_target));
        assert!((head.left_in_right().translation.vector.norm() - 0.2).abs() < 1e-12);
    }
}
