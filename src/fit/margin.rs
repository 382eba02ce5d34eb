//! How much room a plan's cups have on the frame: the robustness margin (the largest pick offset
//! and the largest pick rotation error at which all four cups still lie wholly on material, from
//! the drawing's geometry) and the clearance map (the distance to the nearest hole or edge over
//! the whole frame).

use nalgebra::{Rotation2, Vector2};
use serde::{Deserialize, Serialize};

use super::CupPlan;
use crate::geom::P2;
use crate::scenario::FrameModel;

/// The rotation margin is searched up to this, degrees.
const MAX_ROTATION_DEG: f64 = 20.0;
/// Step of the rotation scan before bisection, degrees.
const ROTATION_STEP_DEG: f64 = 0.05;

/// The robustness margin of a plan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margin {
    /// The largest offset of the pick, in any direction, at which all four cups stay wholly on
    /// material (the smallest cup clearance on the drawing), mm.
    pub offset_mm: f64,
    /// The largest rotation error of the pick about the cups' centre, either sense, at which
    /// they do, degrees (up to 20°).
    pub rotation_deg: f64,
}

/// Distance from a point (frame-local, m) to the nearest hole or the outline's edge: positive on
/// material, negative over a hole or outside.
pub fn room_at(model: &FrameModel, p: P2) -> f64 {
    model.holes.iter().map(|h| h.signed_distance(p)).fold(-model.outline.signed_distance(p), f64::min)
}

/// The smallest clearance of cups of radius `r` at `cups` (frame-local, m).
fn cups_clearance(model: &FrameModel, cups: &[P2], r: f64) -> f64 {
    cups.iter().map(|&c| room_at(model, c) - r).fold(f64::INFINITY, f64::min)
}

/// The plan's margin on the model's drawing.
pub fn margin(model: &FrameModel, plan: &CupPlan) -> Margin {
    let cups: Vec<P2> = plan.cups_mm.iter().map(|c| P2::new(c[0] * 1e-3, c[1] * 1e-3)).collect();
    let r = plan.radius_mm * 1e-3;
    let centre = P2::from(cups.iter().fold(Vector2::zeros(), |s, c| s + c.coords) / cups.len() as f64);
    let turned = |deg: f64| {
        let rot = Rotation2::new(deg.to_radians());
        let cs: Vec<P2> = cups.iter().map(|c| centre + rot * (c - centre)).collect();
        cups_clearance(model, &cs, r)
    };
    let offset_mm = cups_clearance(model, &cups, r).max(0.0) * 1e3;
    let rotation_deg = if offset_mm <= 0.0 {
        0.0
    } else {
        [1.0, -1.0]
            .iter()
            .map(|&sign| {
                let mut ok = 0.0;
                while ok < MAX_ROTATION_DEG && turned(sign * (ok + ROTATION_STEP_DEG)) >= 0.0 {
                    ok += ROTATION_STEP_DEG;
                }
                let (mut lo, mut hi) = (ok, ok + ROTATION_STEP_DEG);
                for _ in 0..30 {
                    let mid = (lo + hi) / 2.0;
                    if turned(sign * mid) >= 0.0 { lo = mid } else { hi = mid }
                }
                lo.min(MAX_ROTATION_DEG)
            })
            .fold(f64::INFINITY, f64::min)
    };
    Margin { offset_mm, rotation_deg }
}

/// The distance to the nearest hole or edge over a frame, on a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceMap {
    /// Frame-local position of the first cell's centre, mm.
    pub origin_mm: [f64; 2],
    /// Cell size, mm.
    pub step_mm: f64,
    /// Cells along x and y.
    pub size: [usize; 2],
    /// Row by row from the lowest y: the distance at the cell's centre, mm (negative off
    /// material).
    pub room_mm: Vec<f64>,
}

impl ClearanceMap {
    /// The map of `model` at `step_mm` over its bounding box.
    pub fn of(model: &FrameModel, step_mm: f64) -> ClearanceMap {
        let (lo, hi) = model.outline.bounding_box();
        let step = step_mm * 1e-3;
        let size = [((hi.x - lo.x) / step).ceil().max(1.0) as usize, ((hi.y - lo.y) / step).ceil().max(1.0) as usize];
        let origin = [lo.x + step / 2.0, lo.y + step / 2.0];
        let room_mm = (0..size[1])
            .flat_map(|j| (0..size[0]).map(move |i| (i, j)))
            .map(|(i, j)| room_at(model, P2::new(origin[0] + i as f64 * step, origin[1] + j as f64 * step)) * 1e3)
            .collect();
        ClearanceMap { origin_mm: [origin[0] * 1e3, origin[1] * 1e3], step_mm, size, room_mm }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::FrameModel;
    use std::path::Path;

    fn plate() -> FrameModel {
        // A hole on the circle the cups of a centred 36 mm square turn on (radius 25.456 mm), 20°
        // clockwise of the cup at (18, 18).
        let text = "name = \"p\"\nthickness_mm = 1.5\n[outline]\nkind = \"rounded_rect\"\nlength_mm = 140.0\nwidth_mm = 70.0\n[[holes]]\nkind = \"circle\"\ncenter_mm = [23.0709, 10.7581]\nradius_mm = 2.0\n";
        FrameModel::parse(Path::new("p.toml"), text).unwrap()
    }

    #[test]
    fn the_offset_margin_is_the_smallest_cup_clearance_and_turning_by_the_rotation_margin_touches() {
        let model = plate();
        let plan = CupPlan {
            source: "test".into(),
            cups_mm: [[18.0, 18.0], [-18.0, 18.0], [-18.0, -18.0], [18.0, -18.0]],
            radius_mm: 4.0,
            gamma_deg: 0.0,
            clearance_mm: 0.0,
            feasible: true,
            gamma_bound_deg: 11.0,
            within_bound: true,
            traded: None,
        };
        let m = margin(&model, &plan);
        let hole = (23.0709f64, 10.7581f64);
        let expect = (18.0 - hole.0).hypot(18.0 - hole.1) - 2.0 - 4.0;
        assert!((m.offset_mm - expect).abs() < 1e-6, "{m:?} vs {expect}");
        // Clockwise the cup at (18, 18) meets the hole when it is 6 mm from its centre: a chord
        // of 6 mm on the 25.456 mm circle, 13.53° short of the hole's 20°.
        let chord = 2.0 * (6.0f64 / (2.0 * 18.0f64.hypot(18.0))).asin().to_degrees();
        assert!((m.rotation_deg - (20.0 - chord)).abs() < 0.01, "{m:?}, expected {}", 20.0 - chord);
        let map = ClearanceMap::of(&model, 1.0);
        assert_eq!(map.size, [140, 70]);
        let at = |x: f64, y: f64| map.room_mm[((y - map.origin_mm[1]) / map.step_mm).round() as usize * map.size[0] + ((x - map.origin_mm[0]) / map.step_mm).round() as usize];
        assert!((at(-40.5, 0.5) - 29.5).abs() < 1e-9, "{}", at(-40.5, 0.5));
        assert!(at(23.5, 10.5) < 0.0);
    }
}
