//! Seed 002's table scene: the table in front of the head, the unknown objects put on it (seeded
//! family, size and pose), and the hand that puts them down. This is the truth: the objects'
//! shapes and poses are read by the renderer and by the scoring (the distance of a point to an
//! object's surface), never by the pipeline.
//!
//! An object's frame: origin on the table top under its centre, z up, x along its long axis.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::geom::{P2, Polygon, Shape};

/// The object families of the issue.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// A bottle or can standing on its base.
    StandingCylinder,
    /// A cylinder (a zucchini, a roll) lying on its side.
    LyingCylinder,
    /// A box lying on a face.
    Box,
    /// A capsule lying on its side.
    Capsule,
    /// A pen or marker: a long thin cylinder lying.
    Pen,
    /// A ball (an onion, a walnut).
    Sphere,
    /// A phone frame lying flat: a rounded rectangle with a large window (non-convex).
    PhoneFrame,
    /// An L-bracket lying flat (non-convex).
    LBracket,
}

impl Family {
    /// Every family, in the order trials cycle through them.
    pub const ALL: [Family; 8] = [Family::StandingCylinder, Family::LyingCylinder, Family::Box, Family::Capsule, Family::Pen, Family::Sphere, Family::PhoneFrame, Family::LBracket];

    /// The name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Family::StandingCylinder => "standing_cylinder",
            Family::LyingCylinder => "lying_cylinder",
            Family::Box => "box",
            Family::Capsule => "capsule",
            Family::Pen => "pen",
            Family::Sphere => "sphere",
            Family::PhoneFrame => "phone_frame",
            Family::LBracket => "l_bracket",
        }
    }
}

/// An object's shape in its own frame, m.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectShape {
    /// A cylinder of `radius` and `length`; `standing`: axis along z, else along x (lying).
    Cylinder {
        /// Radius.
        radius: f64,
        /// Length along the axis.
        length: f64,
        /// Axis vertical.
        standing: bool,
    },
    /// A box of `size` (x, y, z).
    Cuboid {
        /// Edge lengths.
        size: [f64; 3],
    },
    /// A capsule along x: a cylinder of `radius` and `length` between two hemispheres.
    Capsule {
        /// Radius.
        radius: f64,
        /// Length of the cylindrical part.
        length: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius.
        radius: f64,
    },
    /// A flat prism of `thickness`: `outline` minus `holes` in the table's plane.
    Prism {
        /// Outer outline.
        outline: Polygon,
        /// Through-holes.
        holes: Vec<Polygon>,
        /// Height.
        thickness: f64,
    },
}

impl ObjectShape {
    /// Height of the object's top above the table, m.
    pub fn height(&self) -> f64 {
        match self {
            ObjectShape::Cylinder { radius, length, standing } => if *standing { *length } else { 2.0 * radius },
            ObjectShape::Cuboid { size } => size[2],
            ObjectShape::Capsule { radius, .. } => 2.0 * radius,
            ObjectShape::Sphere { radius } => 2.0 * radius,
            ObjectShape::Prism { thickness, .. } => *thickness,
        }
    }

    /// Signed distance of `p` (object frame) to the surface: negative inside, m.
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        match self {
            ObjectShape::Cylinder { radius, length, standing } => {
                // Along the axis from the centre, and away from it.
                let (axial, radial) = if *standing { (p.z - length / 2.0, p.x.hypot(p.y)) } else { (p.x, p.y.hypot(p.z - radius)) };
                let (d_axial, d_radial) = (axial.abs() - length / 2.0, radial - radius);
                box_distance(&[d_radial, d_axial])
            }
            ObjectShape::Cuboid { size } => box_distance(&[p.x.abs() - size[0] / 2.0, p.y.abs() - size[1] / 2.0, (p.z - size[2] / 2.0).abs() - size[2] / 2.0]),
            ObjectShape::Capsule { radius, length } => {
                let x = p.x.clamp(-length / 2.0, length / 2.0);
                (Vector3::new(p.x - x, p.y, p.z - radius)).norm() - radius
            }
            ObjectShape::Sphere { radius } => Vector3::new(p.x, p.y, p.z - radius).norm() - radius,
            ObjectShape::Prism { outline, holes, thickness } => {
                let q = P2::new(p.x, p.y);
                let signed = |poly: &Polygon| if poly.contains(q) { -poly.boundary_distance(q) } else { poly.boundary_distance(q) };
                let planar = holes.iter().fold(signed(outline), |d, h| d.max(-signed(h)));
                box_distance(&[planar, (p.z - thickness / 2.0).abs() - thickness / 2.0])
            }
        }
    }
}

/// The signed distance of a point to a box-like intersection given its per-axis excesses.
fn box_distance(excess: &[f64]) -> f64 {
    let outside = excess.iter().map(|e| e.max(0.0).powi(2)).sum::<f64>().sqrt();
    let inside = excess.iter().copied().fold(f64::NEG_INFINITY, f64::max).min(0.0);
    outside + inside
}

/// An object on the table.
#[derive(Debug, Clone, PartialEq)]
pub struct TableObject {
    /// Its family.
    pub family: Family,
    /// Its shape, object frame.
    pub shape: ObjectShape,
    /// The object frame in the cell.
    pub pose: Isometry3<f64>,
    /// Diffuse albedo (grey), 0–1.
    pub albedo: f64,
    /// Mass, kg.
    pub mass_kg: f64,
}

impl TableObject {
    /// Signed distance of the cell point `p` to the object's surface, m.
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.shape.signed_distance(&(self.pose.inverse() * p))
    }
}

/// The table: its top at `top_z_m`, a rectangle in the cell's x–y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Centre of the top, cell x, y, m.
    pub centre_m: [f64; 2],
    /// Length (x) and width (y), m.
    pub size_m: [f64; 2],
    /// Height of the top, m.
    pub top_z_m: f64,
    /// Albedo of the top.
    pub albedo: f64,
}

/// Uniform draw in `[lo, hi]`.
fn uniform(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    rng.random_range(lo..=hi)
}

/// A seeded object of `family` on the table at the horizontal cell point `at_m`, turned by a
/// random yaw, its size drawn within the family's range.
pub fn random_object(family: Family, table: &Table, at_m: [f64; 2], rng: &mut impl Rng) -> TableObject {
    let yaw = uniform(rng, -std::f64::consts::PI, std::f64::consts::PI);
    let (shape, density) = match family {
        Family::StandingCylinder => (ObjectShape::Cylinder { radius: uniform(rng, 0.025, 0.04), length: uniform(rng, 0.09, 0.18), standing: true }, 400.0),
        Family::LyingCylinder => (ObjectShape::Cylinder { radius: uniform(rng, 0.02, 0.032), length: uniform(rng, 0.08, 0.16), standing: false }, 600.0),
        Family::Box => (ObjectShape::Cuboid { size: [uniform(rng, 0.05, 0.09), uniform(rng, 0.035, 0.06), uniform(rng, 0.025, 0.06)] }, 300.0),
        Family::Capsule => (ObjectShape::Capsule { radius: uniform(rng, 0.015, 0.025), length: uniform(rng, 0.04, 0.09) }, 600.0),
        Family::Pen => (ObjectShape::Cylinder { radius: uniform(rng, 0.0055, 0.0075), length: uniform(rng, 0.12, 0.15), standing: false }, 900.0),
        Family::Sphere => (ObjectShape::Sphere { radius: uniform(rng, 0.025, 0.04) }, 500.0),
        Family::PhoneFrame => {
            let (l, w, rim) = (uniform(rng, 0.14, 0.16), uniform(rng, 0.07, 0.078), uniform(rng, 0.005, 0.007));
            let outer = Shape::Rect { center: P2::origin(), size: [l, w], angle: 0.0, corner_radius: 0.008 }.to_polygon(2e-5);
            let inner = Shape::Rect { center: P2::origin(), size: [l - 2.0 * rim, w - 2.0 * rim], angle: 0.0, corner_radius: 0.004 }.to_polygon(2e-5);
            (ObjectShape::Prism { outline: outer, holes: vec![inner], thickness: uniform(rng, 0.007, 0.009) }, 2700.0)
        }
        Family::LBracket => {
            let (a, b, t) = (uniform(rng, 0.06, 0.09), uniform(rng, 0.05, 0.08), uniform(rng, 0.018, 0.028));
            // The L's corner at the origin's −x, −y, centred on its bounding box.
            let (cx, cy) = (a / 2.0, b / 2.0);
            let points = [(0.0, 0.0), (a, 0.0), (a, t), (t, t), (t, b), (0.0, b)].map(|(x, y)| P2::new(x - cx, y - cy));
            (ObjectShape::Prism { outline: Polygon::new(points.to_vec()), holes: vec![], thickness: uniform(rng, 0.01, 0.015) }, 2700.0)
        }
    };
    let albedo = uniform(rng, 0.12, 0.3);
    let pose = Isometry3::from_parts(Translation3::new(at_m[0], at_m[1], table.top_z_m), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw));
    let mass_kg = volume(&shape) * density;
    TableObject { family, shape, pose, albedo, mass_kg }
}

/// The shape's volume, m³.
fn volume(shape: &ObjectShape) -> f64 {
    use std::f64::consts::PI;
    match shape {
        ObjectShape::Cylinder { radius, length, .. } => PI * radius * radius * length,
        ObjectShape::Cuboid { size } => size.iter().product(),
        ObjectShape::Capsule { radius, length } => PI * radius * radius * (length + 4.0 / 3.0 * radius),
        ObjectShape::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
        ObjectShape::Prism { outline, holes, thickness } => (outline.area() - holes.iter().map(Polygon::area).sum::<f64>()) * thickness,
    }
}

/// The hand that puts an object down: a forearm (capsule) and a palm (box) coming in from far
/// across the table, holding the object from above until it rests, then going back.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// Where it lets go: the top of the object, cell, m.
    pub release_m: [f64; 3],
    /// Its direction of approach in the table's plane (unit, cell x–y), from far to near.
    pub approach: [f64; 2],
}

impl Hand {
    /// Albedo of skin.
    pub const ALBEDO: f64 = 0.55;
    /// Palm size (along the arm, across, thick), m.
    pub const PALM_M: [f64; 3] = [0.09, 0.085, 0.03];
    /// Forearm radius and length, m.
    pub const FOREARM_M: [f64; 2] = [0.035, 0.26];

    /// The palm's pose when the hand is `out_m` back along its approach from the release point
    /// and `up_m` above it (0, 0: holding the object at rest): palm box frame (origin at its
    /// bottom centre, x along the arm).
    pub fn palm_pose(&self, out_m: f64, up_m: f64) -> Isometry3<f64> {
        let [x, y, z] = self.release_m;
        let [ax, ay] = self.approach;
        let yaw = ay.atan2(ax);
        Isometry3::from_parts(Translation3::new(x - ax * out_m, y - ay * out_m, z + up_m), UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw))
    }

    /// The forearm's pose for a palm at `palm` (capsule frame: resting on its own z = 0, axis
    /// along x), reaching back away from the approach and slightly up.
    pub fn forearm_pose(&self, palm: &Isometry3<f64>) -> Isometry3<f64> {
        let [l, _, h] = Hand::PALM_M;
        let r = Hand::FOREARM_M[0];
        // The capsule's model axis is z from its bottom: lay it along −x of the palm, raised 20°.
        let raise = 20f64.to_radians();
        let lay = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f64::consts::FRAC_PI_2 - raise);
        let start = Vector3::new(-l / 2.0, 0.0, h / 2.0 - r);
        palm * Isometry3::from_parts(Translation3::from(start), lay)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    const TABLE: Table = Table { centre_m: [0.6, 0.0], size_m: [1.0, 1.2], top_z_m: 0.0, albedo: 0.8 };

    #[test]
    fn every_family_rests_on_the_table_with_its_surface_at_zero_distance() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for family in Family::ALL {
            let o = random_object(family, &TABLE, [0.6, 0.1], &mut rng);
            // Points straight above the object's centre: the top's height.
            let top = o.shape.height();
            let centre_top = o.pose * Point3::new(0.0, 0.0, top);
            let d = o.signed_distance(&centre_top);
            if matches!(family, Family::PhoneFrame | Family::LBracket) {
                // Over the window, or the L's open corner: no material under the centre.
                assert!(d > 0.0, "{family:?}");
            } else {
                assert!(d.abs() < 1e-9, "{family:?}: top at distance {d}");
                assert!(o.signed_distance(&(o.pose * Point3::new(0.0, 0.0, top + 0.01))) > 0.0099);
            }
            // Nothing below the table top.
            assert!(o.signed_distance(&(o.pose * Point3::new(0.0, 0.0, -0.001))) > 0.0, "{family:?}");
            assert!(o.mass_kg > 0.0 && o.mass_kg < 2.0, "{family:?} {} kg", o.mass_kg);
        }
    }

    #[test]
    fn the_l_brackets_inner_corner_is_outside_it() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let o = random_object(Family::LBracket, &TABLE, [0.6, 0.0], &mut rng);
        let ObjectShape::Prism { outline, thickness, .. } = &o.shape else { panic!() };
        // The bounding box's far corner (+x, +y) is outside the L.
        let (mx, my) = outline.points.iter().fold((f64::MIN, f64::MIN), |(a, b), p| (a.max(p.x), b.max(p.y)));
        assert!(o.shape.signed_distance(&Point3::new(mx - 0.002, my - 0.002, thickness / 2.0)) > 0.0);
    }
}
