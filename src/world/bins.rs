//! The UR5 cell's bins (seed 001 §3: parts placed per type): one open box per part type, its
//! floor at the belt's height, at the position `parts.types[k].bin_mm` gives it.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

use super::to_pose;
use crate::scenario::ScenarioFile;

/// Thickness of a bin's floor and walls, m.
const WALL_M: f64 = 0.004;

/// One bin.
pub(crate) struct Bin {
    /// The centre of its inner floor, cell frame.
    pub(crate) floor: Isometry3<f64>,
    /// Half its inner length, width and height, m.
    pub(crate) half_m: Vector3<f64>,
}

impl Bin {
    /// Whether a point lies inside the bin, between its floor and its rim.
    pub(crate) fn contains(&self, p: &Point3<f64>) -> bool {
        let l = self.floor.inverse_transform_point(p);
        l.x.abs() <= self.half_m.x && l.y.abs() <= self.half_m.y && l.z >= -1e-3 && l.z <= 2.0 * self.half_m.z
    }
}

/// The bins of a UR5 cell's part types, as fixed colliders on `body`.
pub(crate) fn build(phys: &mut PhysicsWorld, spec: &ScenarioFile, body: RigidBodyHandle) -> Vec<Bin> {
    let [l, w, h] = spec.parts.bin_size_mm.map(|v| v * 1e-3 / 2.0);
    let z0 = spec.layout.belt_height_mm * 1e-3;
    spec.parts
        .types
        .iter()
        .map(|t| {
            let floor = Isometry3::translation(t.bin_mm[0] * 1e-3, t.bin_mm[1] * 1e-3, z0);
            let t2 = WALL_M / 2.0;
            let boxes = [
                (Vector3::new(0.0, 0.0, -t2), Vector3::new(l + WALL_M, w + WALL_M, t2)),
                (Vector3::new(l + t2, 0.0, h), Vector3::new(t2, w + WALL_M, h)),
                (Vector3::new(-l - t2, 0.0, h), Vector3::new(t2, w + WALL_M, h)),
                (Vector3::new(0.0, w + t2, h), Vector3::new(l, t2, h)),
                (Vector3::new(0.0, -w - t2, h), Vector3::new(l, t2, h)),
            ];
            for (centre, half) in boxes {
                let co = ColliderBuilder::cuboid(half.x as Real, half.y as Real, half.z as Real).position(to_pose(&(floor * Isometry3::translation(centre.x, centre.y, centre.z)))).friction(0.6);
                phys.insert_collider(co, Some(body));
            }
            Bin { floor, half_m: Vector3::new(l, w, h) }
        })
        .collect()
}
