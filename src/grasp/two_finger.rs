//! Seed 002 §2.1 and §2.3: a two-finger grasp on an unknown object's silhouette, from its
//! skeleton. The skeleton's straight segments are tried longest first; along a segment, the
//! silhouette is cut by the line perpendicular to it, and the two ends of the cut are the
//! candidate grasp points. Each candidate is scored by the paper's criteria,
//!
//! 1. symmetry: the skeleton point midway between the two points, and the silhouette's sides
//!    parallel there (the cut's width the same a few pixels along the segment either way);
//! 2. the distance between the points: inside the gripper's opening;
//! 3. the angle between the grasp line and the horizontal (here the image's rows: the head does
//!    not roll);
//! 4. the grasp line's distance to the area centroid,
//!
//! and its stability is their weighted sum with weights per object class ([`ObjectClass`]: the
//! centroid means nothing for a standing object, the horizontal nothing for a lying one, whose
//! every cut lies in the table's plane). The search stops at the first candidate whose stability
//! reaches the threshold (a probably successful grasp, not the optimum), else keeps the best. A
//! standing object is cut above its centroid only (the paper's "to avoid toppling").

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::vision::skeleton::Segment;
use crate::vision::PointPx;


/// The three classes of §2.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum ObjectClass {
    /// Lying on the table: grasped from above, near the centroid.
    Lying,
    /// Standing: grasped from the front, above the centroid, the grasp line horizontal.
    Standing,
    /// Quasi-spherical: grasped from the front.
    Spherical,
}

/// Weights of the four criteria (symmetry, width, horizontal, centroid).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StabilityWeights {
    /// Symmetry about the skeleton.
    pub symmetry: f64,
    /// Width inside the gripper's opening.
    pub width: f64,
    /// Grasp line horizontal.
    pub horizontal: f64,
    /// Grasp line through the area centroid.
    pub centroid: f64,
}

impl ObjectClass {
    /// The class's weights.
    pub fn weights(self) -> StabilityWeights {
        match self {
            ObjectClass::Lying => StabilityWeights { symmetry: 0.4, width: 0.3, horizontal: 0.0, centroid: 0.3 },
            ObjectClass::Standing => StabilityWeights { symmetry: 0.4, width: 0.3, horizontal: 0.3, centroid: 0.0 },
            ObjectClass::Spherical => StabilityWeights { symmetry: 0.3, width: 0.3, horizontal: 0.2, centroid: 0.2 },
        }
    }
}

/// Tuning of the search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspSearch {
    /// The gripper's smallest and largest useful opening at the object's rough distance, px.
    pub opening_px: [f64; 2],
    /// Stop at the first candidate this stable.
    pub threshold: f64,
    /// Step along a skeleton segment, px.
    pub step_px: f64,
    /// Distance along the segment over which the sides must stay parallel, px.
    pub parallel_reach_px: f64,
}

/// A 2D grasp.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grasp2d {
    /// The two grasp points on the silhouette, px.
    pub points: [PointPx; 2],
    /// The weighted stability, 0–1.
    pub stability: f64,
    /// The four criteria, each 0–1 (symmetry, width, horizontal, centroid).
    pub criteria: [f64; 4],
}

/// The silhouette as a membership test on a binary mask (non-zero inside), `origin` its
/// top-left pixel in the image.
struct Silhouette<'a> {
    mask: &'a GrayImage,
    origin: [f64; 2],
}

impl Silhouette<'_> {
    fn inside(&self, p: PointPx) -> bool {
        let (x, y) = ((p[0] - self.origin[0]).round(), (p[1] - self.origin[1]).round());
        x >= 0.0 && y >= 0.0 && x < f64::from(self.mask.width()) && y < f64::from(self.mask.height()) && self.mask.get_pixel(x as u32, y as u32)[0] != 0
    }

    /// From `p` (inside) along `dir` (unit), the last point inside, to 1/16 px: march at 1 px,
    /// then bisect the step that left the silhouette.
    fn exit(&self, p: PointPx, dir: [f64; 2], limit_px: f64) -> Option<PointPx> {
        let at = |t: f64| [p[0] + dir[0] * t, p[1] + dir[1] * t];
        let mut t = 0.0;
        while self.inside(at(t + 1.0)) {
            t += 1.0;
            if t > limit_px {
                return None;
            }
        }
        let (mut lo, mut hi) = (t, t + 1.0);
        for _ in 0..4 {
            let mid = (lo + hi) / 2.0;
            if self.inside(at(mid)) { lo = mid } else { hi = mid }
        }
        // The silhouette's border lies half a pixel beyond the last pixel centre inside.
        Some(at((lo + hi) / 2.0))
    }

    /// The cut through `p` across `normal`: both ends and the width.
    fn cut(&self, p: PointPx, normal: [f64; 2], limit_px: f64) -> Option<([PointPx; 2], f64)> {
        if !self.inside(p) {
            return None;
        }
        let a = self.exit(p, normal, limit_px)?;
        let b = self.exit(p, [-normal[0], -normal[1]], limit_px)?;
        Some(([a, b], (a[0] - b[0]).hypot(a[1] - b[1])))
    }
}

/// The grasp on the silhouette `mask` (non-zero inside, its top-left pixel at `origin` in the
/// image) of an object of `class`, from its skeleton `segments` (any order) and its area
/// `centroid` (image px). `None` when no cut of any segment fits the gripper.
pub fn find_grasp(mask: &GrayImage, origin: [f64; 2], segments: &[Segment], centroid: PointPx, class: ObjectClass, search: &GraspSearch) -> Option<Grasp2d> {
    let silhouette = Silhouette { mask, origin };
    let w = class.weights();
    let total = w.symmetry + w.width + w.horizontal + w.centroid;
    let size = f64::from(mask.width()).hypot(f64::from(mask.height()));
    let mut order: Vec<&Segment> = segments.iter().collect();
    order.sort_by(|a, b| b.length().total_cmp(&a.length()));
    let [min_open, max_open] = search.opening_px;
    let mut best: Option<Grasp2d> = None;
    for seg in order {
        let len = seg.length();
        if len < 1.0 {
            continue;
        }
        let t = [(seg.end[0] - seg.start[0]) / len, (seg.end[1] - seg.start[1]) / len];
        let normal = [-t[1], t[0]];
        // Start where the segment passes the centroid and step outwards both ways.
        let along = ((centroid[0] - seg.start[0]) * t[0] + (centroid[1] - seg.start[1]) * t[1]).clamp(0.0, len);
        let steps = (len / search.step_px.max(0.25)).ceil() as i64;
        let mut offsets: Vec<f64> = (0..=steps).flat_map(|k| [k as f64, -(k as f64)]).map(|k| along + k * search.step_px).filter(|s| (0.0..=len).contains(s)).collect();
        offsets.dedup();
        for s in offsets {
            let p = [seg.start[0] + t[0] * s, seg.start[1] + t[1] * s];
            if class == ObjectClass::Standing && p[1] > centroid[1] {
                continue;
            }
            let Some((points, width)) = silhouette.cut(p, normal, size) else { continue };
            let mid = [(points[0][0] + points[1][0]) / 2.0, (points[0][1] + points[1][1]) / 2.0];
            let offset = (mid[0] - p[0]).hypot(mid[1] - p[1]);
            let reach = search.parallel_reach_px;
            let side = |d: f64| silhouette.cut([p[0] + t[0] * d, p[1] + t[1] * d], normal, size).map_or(0.0, |(_, w)| w);
            let parallel = (1.0 - ((side(reach) - width).abs() + (side(-reach) - width).abs()) / width.max(1e-9)).max(0.0);
            let symmetry = (1.0 - 2.0 * offset / width.max(1e-9)).max(0.0) * parallel;
            let fits = if width < min_open || width > max_open { 0.0 } else { (1.0 - (width - min_open) / (max_open - min_open).max(1e-9) * 0.5).clamp(0.0, 1.0) };
            let line = [points[0][0] - points[1][0], points[0][1] - points[1][1]];
            let horizontal = (line[0] / width.max(1e-9)).abs();
            let to_centroid = ((centroid[0] - points[1][0]) * line[1] - (centroid[1] - points[1][1]) * line[0]).abs() / width.max(1e-9);
            let centred = (-to_centroid / (0.25 * size)).exp();
            let criteria = [symmetry, fits, horizontal, centred];
            if fits == 0.0 {
                continue;
            }
            let stability = (w.symmetry * symmetry + w.width * fits + w.horizontal * horizontal + w.centroid * centred) / total;
            let candidate = Grasp2d { points, stability, criteria };
            if best.is_none_or(|b| stability > b.stability) {
                best = Some(candidate);
            }
            if stability >= search.threshold {
                return best;
            }
        }
    }
    best
}


#[cfg(test)]
mod tests {
    use super::*;

    fn search() -> GraspSearch {
        GraspSearch { opening_px: [10.0, 120.0], threshold: 0.9, step_px: 2.0, parallel_reach_px: 4.0 }
    }

    /// A bar (pen lying at 30°) as a mask, with its skeleton and centroid.
    fn bar(angle_deg: f64) -> (GrayImage, Segment, PointPx) {
        let (c, a) = ([100.0, 80.0], angle_deg.to_radians());
        let mask = GrayImage::from_fn(200, 160, |x, y| {
            let (dx, dy) = (f64::from(x) - c[0], f64::from(y) - c[1]);
            let (u, v) = (dx * a.cos() + dy * a.sin(), -dx * a.sin() + dy * a.cos());
            image::Luma([if u.abs() <= 70.0 && v.abs() <= 12.0 { 255 } else { 0 }])
        });
        let seg = Segment { start: [c[0] - 58.0 * a.cos(), c[1] - 58.0 * a.sin()], end: [c[0] + 58.0 * a.cos(), c[1] + 58.0 * a.sin()] };
        (mask, seg, c)
    }

    #[test]
    fn a_lying_bar_is_grasped_across_at_its_centroid() {
        let (mask, seg, c) = bar(30.0);
        let g = find_grasp(&mask, [0.0, 0.0], &[seg], c, ObjectClass::Lying, &search()).unwrap();
        let mid = [(g.points[0][0] + g.points[1][0]) / 2.0, (g.points[0][1] + g.points[1][1]) / 2.0];
        let width = (g.points[0][0] - g.points[1][0]).hypot(g.points[0][1] - g.points[1][1]);
        assert!((mid[0] - c[0]).hypot(mid[1] - c[1]) < 2.0, "{g:?}");
        // The bar is 25 pixel rows thick (|v| ≤ 12): 25 px across, to the pixel.
        assert!((width - 25.0).abs() < 1.5, "width {width}");
        assert!(g.stability >= 0.9, "{g:?}");
    }

    #[test]
    fn a_standing_object_is_grasped_above_its_centroid_and_a_too_wide_one_not_at_all() {
        let (mask, seg, c) = bar(90.0);
        let g = find_grasp(&mask, [0.0, 0.0], &[seg], c, ObjectClass::Standing, &search()).unwrap();
        assert!(g.points.iter().all(|p| p[1] <= c[1] + 0.5), "{g:?}");
        assert!(g.criteria[2] > 0.99, "the cut of a vertical bar is horizontal: {g:?}");
        let narrow = GraspSearch { opening_px: [30.0, 60.0], ..search() };
        assert_eq!(find_grasp(&mask, [0.0, 0.0], &[seg], c, ObjectClass::Standing, &narrow), None);
    }
}
