//! The arm's and the tool's collision geometry as the planner knows it: capsules between the DH
//! frames' origins (the links' nominal radii) and capsules fixed to `tool0` (the tool and the
//! camera), checked against the cell's fixed obstacles (the belt, the bins, the floor) as boxes
//! from the nominal layout. A capsule is sampled along its axis at a spacing well below its
//! radius; each sample's distance to a box is exact, so the clearance found is within a few
//! tenths of a millimetre of the true one.

use nalgebra::{Isometry3, Point3, Vector3};

use super::ArmModel;

/// Sample spacing along a capsule's axis, m.
const SAMPLE_SPACING_M: f64 = 0.005;

/// A capsule: a segment and a radius.
#[derive(Debug, Clone, PartialEq)]
pub struct Capsule {
    /// What it is, for messages.
    pub name: String,
    /// One end of the axis, m.
    pub a: Point3<f64>,
    /// The other end, m.
    pub b: Point3<f64>,
    /// Radius, m.
    pub radius_m: f64,
}

/// The UR5's links as capsules: `(from DH frame, to DH frame, radius m, name)`, frame 0 being
/// the base (the wrist's links are slimmer than the upper arm's).
const UR5_LINKS: [(usize, usize, f64, &str); 6] = [
    (0, 1, 0.065, "shoulder"),
    (1, 2, 0.055, "upper arm"),
    (2, 3, 0.045, "forearm"),
    (3, 4, 0.045, "wrist 1"),
    (4, 5, 0.045, "wrist 2"),
    (5, 6, 0.040, "wrist 3"),
];

/// What hangs from `tool0`: capsules in `tool0`'s frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ToolGeometry {
    /// The capsules.
    pub capsules: Vec<Capsule>,
}

impl ToolGeometry {
    /// A straight tool along `tool0`'s z: a body of `radius_m` from the flange to `length_m`
    /// (its tip; the capsule's round end just reaches it), and the camera as a capsule of
    /// `camera_radius_m` at `camera_at` (tool0 frame) — the eye-in-hand camera's housing.
    pub fn straight(length_m: f64, radius_m: f64, camera_at: Point3<f64>, camera_radius_m: f64) -> ToolGeometry {
        let r = radius_m.min(length_m / 2.0);
        ToolGeometry {
            capsules: vec![
                Capsule { name: "tool".into(), a: Point3::new(0.0, 0.0, r), b: Point3::new(0.0, 0.0, length_m - r), radius_m: r },
                Capsule { name: "camera".into(), a: camera_at - Vector3::x() * 0.03, b: camera_at + Vector3::x() * 0.03, radius_m: camera_radius_m },
            ],
        }
    }
}

/// A fixed obstacle: a box.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// What it is, for messages.
    pub name: String,
    /// The box centre's pose in the arm's base frame.
    pub pose: Isometry3<f64>,
    /// Half the box's sides, m.
    pub half_extents: Vector3<f64>,
}

impl Obstacle {
    /// The distance from `p` (base frame) to the box, m; negative inside (depth to the nearest face).
    pub fn distance(&self, p: &Point3<f64>) -> f64 {
        let l = self.pose.inverse_transform_point(p).coords;
        let q = l.abs() - self.half_extents;
        let outside = q.map(|v| v.max(0.0)).norm();
        outside + q.max().min(0.0)
    }
}

/// The cell's fixed obstacles and the clearance each kind of part must keep.
#[derive(Debug, Clone, PartialEq)]
pub struct CellObstacles {
    /// The boxes.
    pub obstacles: Vec<Obstacle>,
    /// Clearance the arm's links must keep, m.
    pub arm_margin_m: f64,
    /// Clearance the tool must keep (it touches the parts on the belt, not the belt), m.
    pub tool_margin_m: f64,
}

/// The result of a clearance check.
#[derive(Debug, Clone, PartialEq)]
pub enum Clearance {
    /// Every part keeps its margin.
    Clear,
    /// The first part found too near an obstacle.
    Blocked {
        /// Which part of the arm.
        part: String,
        /// Which obstacle.
        obstacle: String,
        /// Its clearance, m (negative: penetration).
        clearance_m: f64,
    },
}

impl CellObstacles {
    /// The arm's links at joints `q` and the tool on its `tool0` as capsules in the base frame,
    /// each with the margin it must keep.
    pub fn capsules(model: &ArmModel, tool: &ToolGeometry, q: &[f64; 6]) -> Vec<(Capsule, bool)> {
        let frames = model.frames(q);
        let origin = |k: usize| if k == 0 { Point3::origin() } else { Point3::from(frames[k - 1].translation.vector) };
        let mut out: Vec<(Capsule, bool)> = UR5_LINKS.iter().map(|&(i, j, r, name)| (Capsule { name: name.into(), a: origin(i), b: origin(j), radius_m: r }, false)).collect();
        let tool0 = frames[5];
        out.extend(tool.capsules.iter().map(|c| (Capsule { name: c.name.clone(), a: tool0 * c.a, b: tool0 * c.b, radius_m: c.radius_m }, true)));
        out
    }

    /// Whether the arm at `q` with `tool` keeps its margins to every obstacle.
    pub fn clearance(&self, model: &ArmModel, tool: &ToolGeometry, q: &[f64; 6]) -> Clearance {
        for (c, is_tool) in CellObstacles::capsules(model, tool, q) {
            let margin = if is_tool { self.tool_margin_m } else { self.arm_margin_m };
            let n = ((c.b - c.a).norm() / SAMPLE_SPACING_M).ceil().max(1.0) as usize;
            for o in &self.obstacles {
                let d = (0..=n).map(|k| o.distance(&(c.a + (c.b - c.a) * (k as f64 / n as f64)))).fold(f64::INFINITY, f64::min) - c.radius_m;
                if d < margin {
                    return Clearance::Blocked { part: c.name.clone(), obstacle: o.name.clone(), clearance_m: d };
                }
            }
        }
        Clearance::Clear
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::arm::{ArmModel, tool_down};

    fn belt() -> CellObstacles {
        CellObstacles {
            obstacles: vec![Obstacle { name: "belt".into(), pose: Isometry3::translation(-0.45, 0.0, -0.05), half_extents: Vector3::new(0.3, 0.1, 0.05) }],
            arm_margin_m: 0.02,
            tool_margin_m: 0.0,
        }
    }

    #[test]
    fn a_box_distance_is_exact_outside_and_negative_inside() {
        let o = &belt().obstacles[0];
        assert!((o.distance(&Point3::new(-0.5, 0.0, 0.1)) - 0.1).abs() < 1e-12);
        assert!((o.distance(&Point3::new(-0.5, 0.0, -0.02)) + 0.02).abs() < 1e-12);
        assert!((o.distance(&Point3::new(-0.75 - 0.03, 0.1 + 0.04, 0.0)) - 0.05).abs() < 1e-12);
    }

    #[test]
    fn the_tool_may_touch_down_above_the_belt_but_not_go_through_it() {
        let m = ArmModel::ur5();
        let tool = ToolGeometry::straight(0.1, 0.015, Point3::new(0.0, -0.07, 0.035), 0.02);
        let cell = belt();
        let at = |z: f64| {
            let pose = Isometry3::from_parts(nalgebra::Translation3::new(-0.45, 0.0, z + 0.1), tool_down(0.0));
            m.nearest(&pose, &[0.0, -1.5, 1.5, -1.57, -1.57, 0.0]).unwrap()
        };
        assert_eq!(cell.clearance(&m, &tool, &at(0.002)), Clearance::Clear);
        assert!(matches!(cell.clearance(&m, &tool, &at(-0.005)), Clearance::Blocked { ref part, .. } if part == "tool"));
    }
}
