//! Online location of the frame by edge template matching (seed 000 §4.3): a template of the
//! frame's outline edge near the mark point p4, a truncated-chamfer (partial directed Hausdorff)
//! score over (u, v, θ) searched coarse-to-fine on a pyramid of distance maps, then sub-pixel and
//! sub-angle refinement: a Gauss–Newton fit of the template's edge points onto the image edges,
//! followed, where both straight sides at p4 show enough, by a direct fit of those two sides
//! (intersected for p4), which does not depend on the template's own error. Image
//! coordinates: pixel (0, 0) is the centre of the top-left pixel, u right, v down.
//!
//! # Template file (JSON)
//!
//! ```json
//! { "mm_per_px": 0.04, "corner_radius_px": 150.0, "points": [[-3.0, 0.0], [-2.0, 0.0]] }
//! ```
//! `points` are outline edge points in template axes, px of the online camera: origin at the mark
//! point p4 (the fitted rectangle's lower-right corner), x along p1→p4 (the bottom side, towards
//! p4), y = x turned by +90° in image axes (so the frame lies at x < 0, y < 0). `mm_per_px` is
//! the online pixel size the template was scaled to, `corner_radius_px` the radius of the rounded
//! corner (the straight sides start beyond it).

use std::path::Path;

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::edges::{self, CannyParams};
use super::fit;
use super::offline::{self, Outline};
use super::{PointPx, VisionError};

/// An edge template of the frame's corner region.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Template {
    /// Online pixel size the template is scaled to, mm/px.
    pub mm_per_px: f64,
    /// Radius of the rounded corner at p4, px.
    pub corner_radius_px: f64,
    /// Edge points in template axes (origin p4, x along p1→p4, y = x turned +90°), px.
    pub points: Vec<PointPx>,
}

impl Template {
    /// Builds a template from an offline outline: its sub-pixel border transformed into template
    /// axes, scaled from `offline_mm_per_px` to `online_mm_per_px`, kept within `extent_px` (online
    /// px) of p4 and thinned to about one point per online pixel.
    pub fn from_outline(outline: &Outline, offline_mm_per_px: f64, online_mm_per_px: f64, extent_px: f64) -> Result<Self, VisionError> {
        for (name, value) in [("offline_mm_per_px", offline_mm_per_px), ("online_mm_per_px", online_mm_per_px), ("extent_px", extent_px)] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(VisionError::BadParameter { name, value: value.to_string(), expected: "a positive finite number" });
            }
        }
        let [p1, _, _, p4] = outline.corners_px;
        let len = (p4[0] - p1[0]).hypot(p4[1] - p1[1]);
        let x_axis = [(p4[0] - p1[0]) / len, (p4[1] - p1[1]) / len];
        let scale = offline_mm_per_px / online_mm_per_px;
        let mut points: Vec<PointPx> = Vec::new();
        for p in &outline.contour_px {
            let (dx, dy) = (p[0] - p4[0], p[1] - p4[1]);
            let q = [scale * (dx * x_axis[0] + dy * x_axis[1]), scale * (-dx * x_axis[1] + dy * x_axis[0])];
            let far_enough = points.last().is_none_or(|l: &PointPx| (l[0] - q[0]).hypot(l[1] - q[1]) >= 1.0);
            if q[0].hypot(q[1]) <= extent_px && far_enough {
                points.push(q);
            }
        }
        // The straight bottom side is y = 0: the corner arc leaves it at x ≈ −r.
        let corner_radius_px = points
            .iter()
            .filter(|q| q[1].abs() < 0.5 && q[0] < 0.0)
            .map(|q| -q[0])
            .fold(f64::INFINITY, f64::min);
        if points.len() < 20 || !corner_radius_px.is_finite() {
            return Err(VisionError::BadParameter {
                name: "extent_px",
                value: extent_px.to_string(),
                expected: "an extent that includes the corner and part of both sides",
            });
        }
        Ok(Self { mm_per_px: online_mm_per_px, corner_radius_px, points })
    }

    /// Reads a template from a JSON file (format in the module documentation).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let bad = |reason: String| VisionError::BadTemplate { path: path.to_path_buf(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        let t: Template = serde_json::from_str(&text).map_err(|e| bad(format!("not a template: {e}")))?;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if t.points.len() < 20 || !positive(t.mm_per_px) || !(positive(t.corner_radius_px) || t.corner_radius_px == 0.0) || t.points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(bad("needs at least 20 finite points, mm_per_px > 0 and corner_radius_px >= 0".into()));
        }
        Ok(t)
    }

    /// Writes the template as JSON.
    pub fn save(&self, path: &Path) -> Result<(), VisionError> {
        let text = serde_json::to_string(self).expect("a template serialises");
        std::fs::write(path, text).map_err(|e| VisionError::BadTemplate { path: path.to_path_buf(), reason: format!("cannot write: {e}") })
    }
}

/// Tuning of [`locate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocateParams {
    /// The rotation θ is searched in [−range, +range], degrees.
    pub angle_range_deg: f64,
    /// Fraction of in-view template points that must lie within 2 px of an image edge.
    pub min_score: f64,
    /// Fewest template points that must be in view.
    pub min_points_in_view: usize,
    /// Edge detection.
    pub canny: CannyParams,
}

impl Default for LocateParams {
    fn default() -> Self {
        Self { angle_range_deg: 20.0, min_score: 0.8, min_points_in_view: 60, canny: CannyParams::default() }
    }
}

/// Where the frame is in the online image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Location {
    /// The mark point p4 [u, v], px (intersection of the two fitted sides).
    pub mark_px: PointPx,
    /// The frame angle θ of eq. 7 (direction of p1→p4 against +u), degrees, positive clockwise
    /// on screen.
    pub theta_deg: f64,
    /// Fraction of in-view template points within 2 px of an image edge at the found pose.
    pub score: f64,
    /// Directed Hausdorff distance from the in-view template points to the image edges, px.
    pub hausdorff_px: f64,
    /// Template points in view at the found pose.
    pub points_in_view: usize,
}

/// Distances to the nearest edge pixel (chamfer 3-4, in thirds of a pixel, capped), stored with a
/// one-pixel border so the two raster passes need no bounds checks.
struct DistanceMap {
    width: usize,
    height: usize,
    /// Row stride of `thirds` (width + 2).
    stride: usize,
    thirds: Vec<u16>,
}

impl DistanceMap {
    const CAP: u16 = 3 * 16;

    fn new(mask: &[bool], width: usize, height: usize) -> Self {
        let stride = width + 2;
        let mut d = vec![Self::CAP; stride * (height + 2)];
        for (y, row) in mask.chunks_exact(width).enumerate() {
            for (x, &m) in row.iter().enumerate() {
                if m {
                    d[(y + 1) * stride + x + 1] = 0;
                }
            }
        }
        // Each raster pass takes the neighbours in the finished row first (a data-parallel
        // loop over three shifted slices), then runs along the row for the neighbour in it.
        let from_row = |row: &mut [u16], other: &[u16]| {
            let (left, centre, right) = (&other[..width], &other[1..=width], &other[2..width + 2]);
            for (((r, &l), &c), &rt) in row[1..=width].iter_mut().zip(left).zip(centre).zip(right) {
                *r = (*r).min(c + 3).min(l + 4).min(rt + 4);
            }
        };
        for y in 1..=height {
            let (done, rest) = d.split_at_mut(y * stride);
            let row = &mut rest[..stride];
            from_row(row, &done[(y - 1) * stride..y * stride]);
            // Values never exceed CAP: every term of the minimum starts from one that is ≤ CAP.
            let mut previous = row[0];
            for r in &mut row[1..=width] {
                previous = (*r).min(previous + 3);
                *r = previous;
            }
        }
        for y in (1..=height).rev() {
            let (head, done) = d.split_at_mut((y + 1) * stride);
            let row = &mut head[y * stride..];
            from_row(row, &done[..stride]);
            let mut previous = row[width + 1];
            for r in row[1..=width].iter_mut().rev() {
                previous = (*r).min(previous + 3);
                *r = previous;
            }
        }
        Self { width, height, stride, thirds: d }
    }

    /// Distance at pixel (x, y) in thirds of a pixel, `None` outside the map.
    #[inline]
    fn at_pixel(&self, x: i32, y: i32) -> Option<u16> {
        ((x as u32) < self.width as u32 && (y as u32) < self.height as u32).then(|| self.thirds[(y as usize + 1) * self.stride + x as usize + 1])
    }

    /// Half-resolution map: the smallest distance in each 2×2 block, halved (distances to the
    /// edges of the next pyramid level, within rounding).
    fn halved(&self) -> Self {
        let (width, height) = (self.width.div_ceil(2), self.height.div_ceil(2));
        let stride = width + 2;
        let mut d = vec![Self::CAP; stride * (height + 2)];
        for y in 0..height {
            for x in 0..width {
                let mut m = Self::CAP;
                for (yy, xx) in [(2 * y, 2 * x), (2 * y, 2 * x + 1), (2 * y + 1, 2 * x), (2 * y + 1, 2 * x + 1)] {
                    if yy < self.height && xx < self.width {
                        m = m.min(self.thirds[(yy + 1) * self.stride + xx + 1]);
                    }
                }
                d[(y + 1) * stride + x + 1] = m / 2;
            }
        }
        Self { width, height, stride, thirds: d }
    }

    /// Distance in thirds of a pixel at the rounded position, `None` outside the map.
    fn at(&self, u: f64, v: f64) -> Option<u16> {
        self.at_pixel((u + 0.5).floor() as i32, (v + 0.5).floor() as i32)
    }
}

/// A candidate pose: mark position (level px), angle, mean truncated distance.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    u: f64,
    v: f64,
    theta: f64,
    cost: f64,
}

/// Mean of the distances (thirds of a px, each capped at `cap`) of the template points, given as
/// rounded offsets, placed at pixel (x, y), over the points in view; `None` when fewer than
/// `min_in_view` points are in view or the mean exceeds `bound_mean` (checked early against the
/// running sum, so hopeless poses stop after a few points).
fn chamfer_cost(map: &DistanceMap, offsets: &[[i32; 2]], x: i32, y: i32, min_in_view: usize, cap: u16, bound_mean: f64) -> Option<f64> {
    let (mut sum, mut n) = (0u32, 0usize);
    let limit = (bound_mean * offsets.len() as f64) as u32;
    for q in offsets {
        if let Some(d) = map.at_pixel(x + q[0], y + q[1]) {
            sum += d.min(cap) as u32;
            n += 1;
            if sum > limit {
                return None;
            }
        }
    }
    let mean = sum as f64 / n.max(1) as f64;
    (n >= min_in_view && mean <= bound_mean).then_some(mean)
}

/// The template points turned by `theta`, scaled, and rounded to whole pixels.
fn rotated_offsets(points: &[PointPx], theta: f64, scale: f64) -> Vec<[i32; 2]> {
    let (c, s) = (theta.cos() * scale, theta.sin() * scale);
    points.iter().map(|p| [(c * p[0] - s * p[1]).round() as i32, (s * p[0] + c * p[1]).round() as i32]).collect()
}

/// About `count` points spread evenly over the template.
fn thinned(points: &[PointPx], count: usize) -> Vec<PointPx> {
    points.iter().step_by(points.len().div_ceil(count.max(1)).max(1)).copied().collect()
}

/// Reach of the fine search around the doubled position of the previous level, px. The doubled
/// position of a level's best pose is within a pixel of the best pose at the next level only
/// where that level pinned the pose down; coarse levels merge close parallel edges into one thick
/// band (frame-d's antenna break and slot run 3 and 9 mm inside its bottom side), in which the
/// pose can slide and tilt at no cost, and a reach of one pixel then left the search on a pose
/// 1–2° off, so that another corner (the upper one, its second side out of view) scored better.
const FINE_REACH_PX: i32 = 2;

/// Finds the template in an online image. Returns [`VisionError::NotFound`] when no pose scores
/// well enough, when the mark point would lie outside the image, or when either straight side at
/// p4 is not visible enough to refine the pose.
pub fn locate(img: &GrayImage, template: &Template, params: &LocateParams) -> Result<Location, VisionError> {
    super::require_size(img, 32, 32)?;
    if !(params.angle_range_deg >= 0.0 && params.angle_range_deg <= 180.0) {
        return Err(VisionError::BadParameter { name: "angle_range_deg", value: params.angle_range_deg.to_string(), expected: "0..=180" });
    }
    if template.points.len() < 20 {
        return Err(VisionError::BadParameter { name: "template.points", value: template.points.len().to_string(), expected: "at least 20 points" });
    }
    let not_found = |score: f64, reason: String| VisionError::NotFound { score, min_score: params.min_score, reason };
    let edge_mask = edges::canny_mask(img, &params.canny)?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let edges: Vec<bool> = edge_mask.as_raw().iter().map(|&m| m != 0).collect();
    const LEVELS: usize = 5;
    let mut maps = vec![DistanceMap::new(&edges, w, h)];
    for _ in 1..LEVELS {
        let next = maps.last().expect("level 0").halved();
        maps.push(next);
    }

    // Coarse: exhaustive over the top level, mark anywhere in view.
    let top = LEVELS - 1;
    let factor = (1 << top) as f64;
    let top_points = thinned(&template.points, 48);
    let extent = template.points.iter().map(|p| p[0].hypot(p[1])).fold(1.0, f64::max);
    let range = params.angle_range_deg.to_radians();
    let angle_step = (2.0 * factor / extent).clamp(0.2f64.to_radians(), 3f64.to_radians());
    let n_angles = (2.0 * range / angle_step).ceil() as usize + 1;
    let min_top = (params.min_points_in_view * top_points.len() / template.points.len()).max(6);
    let mut candidates: Vec<Candidate> = Vec::new();
    // Distances in thirds of a level pixel: each point counts at most 4 px, and a pose whose
    // mean reaches 2 px cannot be the frame.
    let (cap, bound) = (12u16, 6.0);
    for k in 0..n_angles {
        let theta = -range + k as f64 * (2.0 * range / (n_angles - 1).max(1) as f64);
        let offsets = rotated_offsets(&top_points, theta, 1.0 / factor);
        for y in 0..maps[top].height as i32 {
            for x in 0..maps[top].width as i32 {
                if let Some(cost) = chamfer_cost(&maps[top], &offsets, x, y, min_top, cap, bound) {
                    candidates.push(Candidate { u: x as f64, v: y as f64, theta, cost });
                }
            }
        }
        if candidates.len() > 4096 {
            candidates.select_nth_unstable_by(512, |a, b| a.cost.total_cmp(&b.cost));
            candidates.truncate(512);
        }
    }
    candidates.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    let mut seeds: Vec<Candidate> = Vec::new();
    for c in candidates {
        if seeds.len() == 3 {
            break;
        }
        if seeds.iter().all(|s| (s.u - c.u).hypot(s.v - c.v) > 3.0 || (s.theta - c.theta).abs() > 3.0 * angle_step) {
            seeds.push(c);
        }
    }
    if seeds.is_empty() {
        return Err(not_found(0.0, "no pose puts enough template edge in view near image edges".into()));
    }

    // Fine: local search on each finer level around each seed, ±FINE_REACH_PX and ±2 halved
    // angle steps.
    let fine_points = thinned(&template.points, 160);
    let mut best: Option<Candidate> = None;
    for seed in seeds {
        let mut c = seed;
        let mut step = angle_step;
        for level in (0..top).rev() {
            let f = (1 << level) as f64;
            let points = &fine_points;
            let min_in_view = (params.min_points_in_view * points.len() / template.points.len()).max(6);
            step /= 2.0;
            let (u0, v0, t0) = (c.u * 2.0, c.v * 2.0, c.theta);
            c.cost = f64::INFINITY;
            for da in -2..=2 {
                let theta = t0 + da as f64 * step;
                let offsets = rotated_offsets(points, theta, 1.0 / f);
                for dy in -FINE_REACH_PX..=FINE_REACH_PX {
                    for dx in -FINE_REACH_PX..=FINE_REACH_PX {
                        let (u, v) = (u0 + dx as f64, v0 + dy as f64);
                        if let Some(cost) = chamfer_cost(&maps[level], &offsets, u as i32, v as i32, min_in_view, cap, bound)
                            && cost < c.cost
                        {
                            c = Candidate { u, v, theta, cost };
                        }
                    }
                }
            }
            if !c.cost.is_finite() {
                break;
            }
        }
        if c.cost.is_finite() && best.is_none_or(|b| c.cost < b.cost) {
            best = Some(c);
        }
    }
    let pose = best.ok_or_else(|| not_found(0.0, "no candidate survived the fine search".into()))?;

    // Score and directed Hausdorff distance at the integer pose.
    let (c, s) = (pose.theta.cos(), pose.theta.sin());
    let distances: Vec<f64> = template
        .points
        .iter()
        .filter_map(|p| maps[0].at(pose.u + c * p[0] - s * p[1], pose.v + s * p[0] + c * p[1]))
        .map(|d| d as f64 / 3.0)
        .collect();
    let in_view = distances.len();
    let score = distances.iter().filter(|&&d| d <= 2.0).count() as f64 / in_view.max(1) as f64;
    if in_view < params.min_points_in_view {
        return Err(not_found(score, format!("only {in_view} template points in view (need {})", params.min_points_in_view)));
    }
    if score < params.min_score {
        return Err(not_found(score, "template edges do not match image edges".into()));
    }
    let hausdorff_px = distances.iter().copied().fold(0.0, f64::max);
    let inside = |p: PointPx| p[0] >= 0.0 && p[1] >= 0.0 && p[0] <= (w - 1) as f64 && p[1] <= (h - 1) as f64;
    if !inside([pose.u, pose.v]) {
        return Err(not_found(score, "the mark point lies outside the image".into()));
    }
    // Sub-pixel pose: the whole template fitted onto the image edges, then, where both straight
    // sides at p4 show enough, their direct fit (independent of the template's own error).
    let fitted = fit_template(img, template, [pose.u, pose.v], pose.theta);
    let start = fitted.map_or(([pose.u, pose.v], pose.theta), |f| (f.mark, f.theta));
    let (mark_px, theta) = match refine_corner(img, template, start.0, start.1) {
        Some(refined) => refined,
        None => match fitted {
            Some(f) if f.rms_px <= MAX_TEMPLATE_RMS_PX && f.points >= MIN_TEMPLATE_FIT_POINTS => (f.mark, f.theta),
            _ => return Err(not_found(score, "too little of the corner's edge is visible to refine the pose".into())),
        },
    };
    if !inside(mark_px) {
        return Err(not_found(score, "the mark point lies outside the image".into()));
    }
    Ok(Location { mark_px, theta_deg: theta.to_degrees(), score, hausdorff_px, points_in_view: in_view })
}

/// Sub-pixel refinement: fits the bottom side (template y = 0, x < −r) and the right side (x = 0,
/// y < −r) with area-summed edge points and intersects them; a second pass re-centres the scan
/// windows on the first fit, so a coarse pose that is a few pixels off at the far end of a side
/// cannot bias the area sums. Returns the mark and θ (radians).
fn refine_corner(img: &GrayImage, template: &Template, mark: PointPx, theta: f64) -> Option<(PointPx, f64)> {
    let (mut mark, mut theta) = (mark, theta);
    for _ in 0..2 {
        (mark, theta) = fit_corner_sides(img, template, mark, theta)?;
    }
    Some((mark, theta))
}

/// Fewest template points that must take part in the template fit for its pose to be used.
const MIN_TEMPLATE_FIT_POINTS: usize = 150;

/// Largest RMS residual of the template fit for its pose to be used, px (noise alone gives
/// about 0.15 px per point with σ = 3 grey levels).
const MAX_TEMPLATE_RMS_PX: f64 = 0.3;

/// A pose from [`fit_template`].
#[derive(Debug, Clone, Copy)]
struct TemplateFit {
    mark: PointPx,
    theta: f64,
    rms_px: f64,
    points: usize,
}

/// Least-squares fit of the template's edge points onto the image edges (Gauss–Newton on the pose
/// (u, v, θ)): each in-view template point is compared with the image edge found along its normal
/// by area summation of the covered fraction over a ±4 px bilinear profile.
fn fit_template(img: &GrayImage, template: &Template, mark: PointPx, theta: f64) -> Option<TemplateFit> {
    const REACH: f64 = 4.0;
    const STEP: f64 = 0.5;
    let n = template.points.len();
    // Unit normals from the neighbouring points (consecutive points are about 1 px apart).
    let normals: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let (a, b) = (template.points[i.saturating_sub(1)], template.points[(i + 1).min(n - 1)]);
            let (tx, ty) = (b[0] - a[0], b[1] - a[1]);
            let len = tx.hypot(ty).max(1e-9);
            [-ty / len, tx / len]
        })
        .collect();
    let (mut mark, mut theta) = (mark, theta);
    let margin = REACH + 2.0;
    let (w, h) = (img.width() as f64 - 1.0 - margin, img.height() as f64 - 1.0 - margin);
    let mut levels: Option<(f64, f64)> = None;
    let mut result = None;
    for _ in 0..6 {
        let (c, s) = (theta.cos(), theta.sin());
        let (mut jtj, mut jtr) = (nalgebra::Matrix3::<f64>::zeros(), nalgebra::Vector3::<f64>::zeros());
        let (mut sum_sq, mut used) = (0.0, 0usize);
        let mut profiles = Vec::new();
        for (p, nl) in template.points.iter().zip(&normals) {
            let q = [mark[0] + c * p[0] - s * p[1], mark[1] + s * p[0] + c * p[1]];
            if q[0] < margin || q[1] < margin || q[0] > w || q[1] > h {
                continue;
            }
            let nv = [c * nl[0] - s * nl[1], s * nl[0] + c * nl[1]];
            let steps = (2.0 * REACH / STEP) as usize;
            let profile: Vec<f64> = (0..=steps).map(|k| super::contours::sample_bilinear(img, [q[0] + (k as f64 * STEP - REACH) * nv[0], q[1] + (k as f64 * STEP - REACH) * nv[1]])).collect();
            profiles.push((q, nv, profile));
        }
        // Levels from the profile ends: bright side and dark side.
        let (bright, dark) = *levels.get_or_insert_with(|| {
            let (mut hi, mut lo) = (Vec::new(), Vec::new());
            for (_, _, pr) in &profiles {
                let (a, b) = (pr[0], pr[pr.len() - 1]);
                hi.push(a.max(b));
                lo.push(a.min(b));
            }
            (super::contours::median(&mut hi), super::contours::median(&mut lo))
        });
        if bright.is_nan() || dark.is_nan() || bright - dark <= 10.0 {
            return None;
        }
        for (q, nv, pr) in &profiles {
            let coverage: Vec<f64> = pr.iter().map(|v| (v - dark) / (bright - dark)).collect();
            let integral = STEP * (coverage.iter().sum::<f64>() - (coverage[0] + coverage[coverage.len() - 1]) / 2.0);
            // Bright (frame) at −t: the edge sits `integral` past −REACH; bright at +t: before +REACH.
            let offset = if coverage[0] > coverage[coverage.len() - 1] { integral - REACH } else { REACH - integral };
            if offset.abs() > REACH - 1.0 {
                continue;
            }
            let lever = [q[0] - mark[0], q[1] - mark[1]];
            let j = nalgebra::Vector3::new(nv[0], nv[1], nv[0] * -lever[1] + nv[1] * lever[0]);
            jtj += j * j.transpose();
            jtr += j * offset;
            sum_sq += offset * offset;
            used += 1;
        }
        if used < 20 {
            return None;
        }
        let step = jtj.lu().solve(&jtr)?;
        mark = [mark[0] + step[0], mark[1] + step[1]];
        theta += step[2];
        result = Some(TemplateFit { mark, theta, rms_px: (sum_sq / used as f64).sqrt(), points: used });
        if step[0].hypot(step[1]) < 1e-3 && step[2].abs() < 1e-6 {
            break;
        }
    }
    result
}

/// Fewest straight-edge points (one per pixel column or row) each side at p4 needs for the
/// refinement (the shared direction comes mostly from the longer side).
const MIN_SIDE_POINTS: usize = 12;

/// Fewest straight-edge points of the longer side, which sets the shared direction: 80 points at
/// σ ≈ 0.06 px each hold θ to about 0.02°.
const MIN_LONGER_SIDE_POINTS: usize = 80;

/// Largest RMS distance of a side's edge points from the fitted corner lines, px.
const MAX_SIDE_RMS_PX: f64 = 0.15;

/// One pass of [`refine_corner`] around the pose (mark, theta).
fn fit_corner_sides(img: &GrayImage, template: &Template, mark: PointPx, theta: f64) -> Option<(PointPx, f64)> {
    let (c, s) = (theta.cos(), theta.sin());
    let to_image = |p: PointPx| [mark[0] + c * p[0] - s * p[1], mark[1] + s * p[0] + c * p[1]];
    let far = (img.width() + img.height()) as f64;
    let start = template.corner_radius_px + 4.0;
    let bottom = clip_to_image(img, to_image([-far, 0.0]), to_image([-start, 0.0]))?;
    let right = clip_to_image(img, to_image([0.0, -start]), to_image([0.0, -far]))?;
    let inner = to_image([-start, -start]);
    let (inside_level, outside_level) = offline::levels_across_sides(img, &[bottom, right], inner);
    let inliers = |(a, b): (PointPx, PointPx)| {
        let points = offline::side_edge_points(img, a, b, inner, inside_level, outside_level);
        offline::straight_part_inliers(&points).filter(|kept| kept.len() >= MIN_SIDE_POINTS)
    };
    // The frame is rectangular: fitting both sides with one shared direction keeps a short visible
    // side from tilting the corner.
    let (bottom_points, right_points) = (inliers(bottom)?, inliers(right)?);
    if bottom_points.len().max(right_points.len()) < MIN_LONGER_SIDE_POINTS {
        return None;
    }
    let (bottom_line, right_line) = fit::fit_perpendicular_lines(&bottom_points, &right_points)?;
    // Refuse a fit that does not explain both sides to noise level (e.g. arc points taken for a
    // barely visible side).
    let rms = |line: &fit::Line, pts: &[PointPx]| (pts.iter().map(|p| line.signed_distance(*p).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
    if rms(&bottom_line, &bottom_points) > MAX_SIDE_RMS_PX || rms(&right_line, &right_points) > MAX_SIDE_RMS_PX {
        return None;
    }
    let corner = bottom_line.intersect(&right_line)?;
    // Orient the bottom line along +x of the template (towards p4).
    let mut d = bottom_line.direction;
    if d[0] * c + d[1] * s < 0.0 {
        d = [-d[0], -d[1]];
    }
    Some((corner, d[1].atan2(d[0])))
}

/// The part of the segment a→b inside the image, 6 px in from its borders (Liang–Barsky);
/// `None` when nothing is left.
fn clip_to_image(img: &GrayImage, a: PointPx, b: PointPx) -> Option<(PointPx, PointPx)> {
    const MARGIN: f64 = 6.0;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = [b[0] - a[0], b[1] - a[1]];
    let limits = [(img.width() - 1) as f64 - MARGIN, (img.height() - 1) as f64 - MARGIN];
    for axis in 0..2 {
        for (p, q) in [(-d[axis], a[axis] - MARGIN), (d[axis], limits[axis] - a[axis])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else if p < 0.0 {
                t0 = t0.max(q / p);
            } else {
                t1 = t1.min(q / p);
            }
        }
    }
    let at = |t: f64| [a[0] + t * d[0], a[1] + t * d[1]];
    (t1 > t0).then(|| (at(t0), at(t1)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn distance_map_matches_brute_force_chamfer_distances() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
        for _ in 0..20 {
            let (w, h) = (rng.random_range(1..50usize), rng.random_range(1..40usize));
            let edges: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.02)).collect();
            let map = DistanceMap::new(&edges, w, h);
            for y in 0..h {
                for x in 0..w {
                    // The 3-4 chamfer metric: 4 per diagonal step, 3 per straight step.
                    let mut expected = DistanceMap::CAP;
                    for (i, _) in edges.iter().enumerate().filter(|(_, e)| **e) {
                        let (dx, dy) = ((i % w).abs_diff(x), (i / w).abs_diff(y));
                        let d = 4 * dx.min(dy) + 3 * (dx.max(dy) - dx.min(dy));
                        expected = expected.min(d.min(DistanceMap::CAP as usize) as u16);
                    }
                    assert_eq!(map.at_pixel(x as i32, y as i32), Some(expected), "({x}, {y}) in {w}x{h}");
                }
            }
            assert_eq!(map.at_pixel(-1, 0), None);
            assert_eq!(map.at_pixel(w as i32, 0), None);
        }
    }
}
