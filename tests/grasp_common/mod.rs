//! Shared by the grasp tests and the grasp bench: the shipped frame models, and what an ideal
//! offline vision would measure of one placed at a pose in the image.
#![allow(dead_code)]

use std::path::Path;

use celltwin::geom::{P2, Polygon, Shape};
use celltwin::grasp::{GraspInput, HoleShape, NozzleSquare, OutlineMeasure};
use celltwin::scenario::{ASSETS_DIR, FrameModel};
use nalgebra::Rotation2;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Seed 000 Table 8: 0.08436 mm per pixel.
pub const PX_PER_M: f64 = 1e3 / 0.08436;
/// The default nozzle square's pitch, m.
pub const PITCH_M: f64 = 0.036;
/// Its cup radius, m.
pub const RADIUS_M: f64 = 0.004;
/// Chord error of the holes' polygons, m (the vision's sub-pixel contours are far coarser).
pub const SAGITTA_M: f64 = 1e-6;

/// Where a frame lies in the image: centre (px) and axis angle.
#[derive(Clone, Copy)]
pub struct Pose {
    pub center: P2,
    pub theta: f64,
}

impl Pose {
    /// A random pose: centre in the middle of a 2592×1944 image, θ within ±20°.
    pub fn random(rng: &mut ChaCha8Rng) -> Pose {
        Pose {
            center: P2::new(rng.random_range(900.0..1700.0), rng.random_range(700.0..1250.0)),
            theta: rng.random_range(-20f64..20.0).to_radians(),
        }
    }

    /// Frame-local metres to image pixels.
    pub fn image_of(&self, p: P2) -> P2 {
        self.center + Rotation2::new(self.theta) * (p.coords * PX_PER_M)
    }

    /// Image pixels to frame-local metres.
    pub fn frame_of(&self, q: P2) -> P2 {
        P2::from(Rotation2::new(-self.theta) * (q - self.center) / PX_PER_M)
    }
}

/// The default nozzle square (pitch 36 mm, cup radius 4 mm) in pixels.
pub fn square() -> NozzleSquare {
    NozzleSquare { pitch: PITCH_M * PX_PER_M, radius: RADIUS_M * PX_PER_M }
}

/// What an ideal offline vision would measure of `model` at `pose`: circles as fitted circles
/// when `circles_as_circles`, every other hole (and then circles too) as a contour polygon.
pub fn measure(model: &FrameModel, pose: Pose, circles_as_circles: bool) -> GraspInput {
    let (lo, hi) = model.outline.bounding_box();
    let corners = [P2::new(lo.x, lo.y), P2::new(hi.x, lo.y), P2::new(hi.x, hi.y), P2::new(lo.x, hi.y)].map(|c| pose.image_of(c));
    let to_image_poly = |s: &Shape| Polygon::new(s.to_polygon(SAGITTA_M).points.into_iter().map(|p| pose.image_of(p)).collect());
    let holes = model
        .holes
        .iter()
        .map(|h| match h {
            Shape::Circle { center, radius } if circles_as_circles => {
                HoleShape::Circle { center: pose.image_of(*center), radius: radius * PX_PER_M }
            }
            _ => HoleShape::Polygon(to_image_poly(h)),
        })
        .collect();
    GraspInput {
        outline: OutlineMeasure { center: pose.image_of(P2::origin()), angle_rad: pose.theta, corners, contour: Some(to_image_poly(&model.outline)) },
        holes,
    }
}

/// The four shipped frame models.
pub fn shipped() -> Vec<FrameModel> {
    ["frame-a", "frame-b", "frame-c", "frame-d"]
        .iter()
        .map(|n| FrameModel::load(&Path::new(ASSETS_DIR).join("frames").join(format!("{n}.toml"))).unwrap())
        .collect()
}

