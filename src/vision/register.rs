//! Where a frame lies: its model's outline registered onto the image's sub-pixel edges, for any
//! simple polygon, convex or not (issue 11).
//!
//! A frame's pose is the image of its model's origin and the image direction of its model's +x
//! axis ([`FramePose`]; docs/frame-model.md). It is found by fitting the model's outline (frame-
//! local mm, y up, mapped into the image by a similarity with the v axis flipped) to the edges:
//!
//! - the outline is sampled about once per image pixel; each sample gets a scan strip, the pixel
//!   column (or row) that crosses its edge most steeply, and a sub-pixel edge point by area
//!   summation of the covered fraction over a window across the predicted edge (exact at that
//!   column's centre for a straight anti-aliased edge, whatever its phase; as
//!   `offline::side_edge_points` does for a rectangle's sides), with the face and background
//!   levels averaged over neighbouring samples;
//! - a sample is masked when any part of the outline other than its own smooth stretch (the
//!   edges it turns into by less than [`SMOOTH_TURN_DEG`]) enters its strip: concave corners,
//!   both walls of a narrow notch or slit, the sides at a sharp corner, tiny arcs, where a
//!   profile would cross another edge;
//! - the pose (origin, axis angle, and the scale where it is not known) minimises the
//!   point-to-tangent distances of the edge points by iteratively re-weighted Gauss–Newton with
//!   Tukey's biweight (scale from the median absolute residual), so that edges seen wrongly — an
//!   occluded or damaged stretch, the dim inner wall a notch shows beside its top rim off the
//!   optical axis, a hole's edge near the outline — drop out; the windows are scanned again at
//!   the new pose, three times in all.
//!
//! A frame turned by 180° can look almost the same: [`resolve_turn`] registers both turns and
//! keeps one only where the outline or the holes ([`HoleProbes`]) tell them apart.
//!
//! Image coordinates: pixel (0, 0) is the centre of the top-left pixel, u right, v down; image
//! angles turn from +u towards +v (clockwise on screen).

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::{PointPx, VisionError};
use crate::geom::{P2, Polygon};

/// Where a frame model lies in an image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FramePose {
    /// The image of the model's origin [u, v], px.
    pub origin_px: PointPx,
    /// The image direction of the model's +x axis, degrees from +u towards +v (clockwise on
    /// screen), in (−180, 180].
    pub axis_deg: f64,
    /// Image pixels per model millimetre.
    pub px_per_mm: f64,
}

impl FramePose {
    fn map(&self) -> Map {
        let (s, c) = self.axis_deg.to_radians().sin_cos();
        Map { o: self.origin_px, c, s, k: self.px_per_mm }
    }

    /// The image of a frame-local point (mm, y up), px.
    pub fn to_image(&self, p_mm: [f64; 2]) -> PointPx {
        self.map().apply(p_mm)
    }

    /// The frame-local point (mm, y up) an image point lies on.
    pub fn to_model(&self, q_px: PointPx) -> [f64; 2] {
        self.map().inverse(q_px)
    }

    /// The pose turned by 180° about the frame-local point `about_mm` (which keeps its image).
    pub fn turned(&self, about_mm: [f64; 2]) -> FramePose {
        let q = self.to_image(about_mm);
        FramePose { origin_px: [2.0 * q[0] - self.origin_px[0], 2.0 * q[1] - self.origin_px[1]], axis_deg: wrap_deg(self.axis_deg + 180.0), px_per_mm: self.px_per_mm }
    }
}

/// `angle` wrapped into (−180°, 180°].
fn wrap_deg(angle: f64) -> f64 {
    let r = angle - 360.0 * (angle / 360.0).round();
    if r <= -180.0 { r + 360.0 } else { r }
}

/// The pose's similarity: image = o + k·(c·x + s·y, s·x − c·y).
#[derive(Debug, Clone, Copy)]
struct Map {
    o: PointPx,
    c: f64,
    s: f64,
    k: f64,
}

impl Map {
    #[inline]
    fn apply(&self, p: [f64; 2]) -> PointPx {
        [self.o[0] + self.k * (self.c * p[0] + self.s * p[1]), self.o[1] + self.k * (self.s * p[0] - self.c * p[1])]
    }

    /// The frame-local point an image point lies on.
    #[inline]
    fn inverse(&self, q: PointPx) -> [f64; 2] {
        let d = [(q[0] - self.o[0]) / self.k, (q[1] - self.o[1]) / self.k];
        // The linear part (a rotation with v flipped) is its own inverse.
        [self.c * d[0] + self.s * d[1], self.s * d[0] - self.c * d[1]]
    }

    /// The image direction of a frame-local vector (unit for a unit vector).
    #[inline]
    fn direction(&self, n: [f64; 2]) -> [f64; 2] {
        [self.c * n[0] + self.s * n[1], self.s * n[0] - self.c * n[1]]
    }
}

/// Two edges of the outline that meet turning by less than this (in all) belong to one smooth
/// stretch: a sample's strip may hold them.
pub const SMOOTH_TURN_DEG: f64 = 30.0;

/// A frame model's outline prepared for registration (frame-local mm, y up, counter-clockwise).
#[derive(Debug, Clone, PartialEq)]
pub struct OutlineModel {
    points: Vec<[f64; 2]>,
    /// For each edge (points[i] → points[i + 1]): how many edges before and after it continue
    /// it smoothly.
    smooth: Vec<(usize, usize)>,
    lo: [f64; 2],
    hi: [f64; 2],
    area_mm2: f64,
    centroid_mm: [f64; 2],
    /// Central second moments (xx, xy, yy), mm⁴.
    moments: [f64; 3],
    perimeter_mm: f64,
}

impl OutlineModel {
    /// The model of a simple polygon outline in frame-local mm (either orientation).
    ///
    /// Errors: [`VisionError::BadParameter`] for fewer than three vertices, a non-finite
    /// coordinate, or no area.
    pub fn new(outline_mm: &Polygon) -> Result<Self, VisionError> {
        let bad = |expected: &'static str| VisionError::BadParameter { name: "outline_mm", value: format!("{} vertices", outline_mm.points.len()), expected };
        if outline_mm.points.len() < 3 || outline_mm.points.iter().any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(bad("at least three finite vertices"));
        }
        let ccw = outline_mm.counter_clockwise();
        let mut points: Vec<[f64; 2]> = ccw.points.iter().map(|p| [p.x, p.y]).collect();
        points.dedup_by(|a, b| (a[0] - b[0]).hypot(a[1] - b[1]) < 1e-12);
        while points.len() > 1 && (points[0][0] - points[points.len() - 1][0]).hypot(points[0][1] - points[points.len() - 1][1]) < 1e-12 {
            points.pop();
        }
        let (area, centroid, moments) = central_moments(&points);
        if points.len() < 3 || !(area > 0.0) {
            return Err(bad("a polygon enclosing an area"));
        }
        let n = points.len();
        let direction = |i: usize| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            (b[1] - a[1]).atan2(b[0] - a[0])
        };
        let turn = |i: usize| wrap_deg((direction(i) - direction((i + n - 1) % n)).to_degrees());
        let smooth = (0..n)
            .map(|e| {
                let (mut back, mut total) = (0, 0.0);
                while back + 1 < n {
                    total += turn((e + n - back) % n);
                    if total.abs() >= SMOOTH_TURN_DEG {
                        break;
                    }
                    back += 1;
                }
                let (mut fwd, mut total) = (0, 0.0);
                while fwd + back + 1 < n {
                    total += turn((e + fwd + 1) % n);
                    if total.abs() >= SMOOTH_TURN_DEG {
                        break;
                    }
                    fwd += 1;
                }
                (back, fwd)
            })
            .collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let perimeter_mm = (0..n).map(|i| (points[(i + 1) % n][0] - points[i][0]).hypot(points[(i + 1) % n][1] - points[i][1])).sum();
        Ok(Self { points, smooth, lo, hi, area_mm2: area, centroid_mm: centroid, moments, perimeter_mm })
    }

    /// The outline's vertices, counter-clockwise, frame-local mm.
    pub fn points_mm(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The outline's bounding rectangle in the model's own axes, (min, max) corners, mm.
    pub fn bounding_box_mm(&self) -> ([f64; 2], [f64; 2]) {
        (self.lo, self.hi)
    }

    /// The corners p1..p4 of the bounding rectangle in the model's axes: p1 (min x, min y), p2
    /// (min x, max y), p3 (max x, max y), p4 (max x, min y), the mark point. In an image of a
    /// frame whose +x axis points to +u they are lower-left, upper-left, upper-right and
    /// lower-right, clockwise on screen (seed 000 Fig. 10b).
    pub fn corners_mm(&self) -> [[f64; 2]; 4] {
        let (lo, hi) = (self.lo, self.hi);
        [[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], hi[1]], [hi[0], lo[1]]]
    }

    /// The area centroid, frame-local mm.
    pub fn centroid_mm(&self) -> [f64; 2] {
        self.centroid_mm
    }

    /// The enclosed area, mm².
    pub fn area_mm2(&self) -> f64 {
        self.area_mm2
    }

    /// The outline's length, mm.
    pub fn perimeter_mm(&self) -> f64 {
        self.perimeter_mm
    }

    /// Samples about `spacing_mm` apart along the outline, each with its edge and outward normal.
    fn samples(&self, spacing_mm: f64) -> Vec<Sample> {
        let n = self.points.len();
        let mut out = Vec::with_capacity((self.perimeter_mm / spacing_mm) as usize + n);
        let mut carry = spacing_mm / 2.0;
        for e in 0..n {
            let (a, b) = (self.points[e], self.points[(e + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            let normal = [dy / len, -dx / len];
            let mut t = carry;
            while t < len {
                out.push(Sample { p: [a[0] + dx * t / len, a[1] + dy * t / len], n: normal, edge: e as u32 });
                t += spacing_mm;
            }
            carry = t - len;
        }
        out
    }

    /// Whether edge `j` belongs to the smooth stretch around edge `e`.
    fn is_local(&self, e: usize, j: usize) -> bool {
        let n = self.points.len();
        let (back, fwd) = self.smooth[e];
        let ahead = (j + n - e) % n;
        ahead <= fwd || n - ahead <= back
    }
}

/// Area, centroid and central second moments (xx, xy, yy) of a closed polygon.
fn central_moments(points: &[[f64; 2]]) -> (f64, [f64; 2], [f64; 3]) {
    let n = points.len();
    let (mut a2, mut cx, mut cy, mut xx, mut xy, mut yy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    // About the first vertex, for numerical range.
    let r = points.first().copied().unwrap_or([0.0, 0.0]);
    for i in 0..n {
        let (p, q) = (points[i], points[(i + 1) % n]);
        let (x0, y0, x1, y1) = (p[0] - r[0], p[1] - r[1], q[0] - r[0], q[1] - r[1]);
        let cross = x0 * y1 - x1 * y0;
        a2 += cross;
        cx += (x0 + x1) * cross;
        cy += (y0 + y1) * cross;
        xx += (x0 * x0 + x0 * x1 + x1 * x1) * cross;
        yy += (y0 * y0 + y0 * y1 + y1 * y1) * cross;
        xy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * cross;
    }
    let area = a2 / 2.0;
    if area.abs() < 1e-300 {
        return (0.0, r, [0.0; 3]);
    }
    let (mx, my) = (cx / (3.0 * a2), cy / (3.0 * a2));
    let (sxx, syy, sxy) = (xx / 12.0, yy / 12.0, xy / 24.0);
    let sign = area.signum();
    let central = [sign * sxx - area.abs() * mx * mx, sign * sxy - area.abs() * mx * my, sign * syy - area.abs() * my * my];
    (area.abs(), [mx + r[0], my + r[1]], central)
}

/// Direction of the major principal axis of central moments (xx, xy, yy), radians in (−π/2, π/2],
/// and the ratio of the smaller to the larger principal moment.
fn principal_axis(m: [f64; 3]) -> (f64, f64) {
    let angle = 0.5 * (2.0 * m[1]).atan2(m[0] - m[2]);
    let mean = (m[0] + m[2]) / 2.0;
    let spread = (((m[0] - m[2]) / 2.0).powi(2) + m[1] * m[1]).sqrt();
    (angle, if mean + spread > 0.0 { (mean - spread) / (mean + spread) } else { 1.0 })
}

/// One sample of the model's outline.
#[derive(Debug, Clone, Copy)]
struct Sample {
    /// Position, frame-local mm.
    p: [f64; 2],
    /// Outward unit normal (away from the material), frame-local.
    n: [f64; 2],
    /// The edge it lies on.
    edge: u32,
}

/// Half-height of the scan window across the edge in the first pass (where the start may be a
/// couple of pixels off), px.
const FIRST_HALF: i64 = 6;
/// Half-height of the scan window in the later passes, px.
const HALF: i64 = 4;
/// Depth of the level samples beyond each end of the window, px.
const LEVEL_DEPTH: i64 = 3;
/// Half-width of a scan strip across its column for the mask test (the column's half pixel and
/// a pixel for blur), px.
const STRIP_HALF_WIDTH: f64 = 1.5;
/// Samples (each way) whose level sums are averaged for a sample's face and background levels.
const LEVEL_RUN: usize = 20;
/// Passes of scanning and fitting.
const PASSES: usize = 3;
/// Tukey's biweight constant, in robust standard deviations.
const TUKEY_C: f64 = 4.685;
/// Smallest scatter the robust weights assume, px.
const MIN_SIGMA_PX: f64 = 0.02;
/// A sample whose edge lies within this many robust standard deviations (and at least
/// [`MIN_INLIER_GATE_PX`]) of the fitted outline counts as matched.
const INLIER_SIGMAS: f64 = 4.0;
/// Smallest gate of a matched sample, px.
const MIN_INLIER_GATE_PX: f64 = 0.5;
/// Fewest scanned samples a registration needs.
const MIN_SCANNED: usize = 24;
/// Least contrast between face and background, grey levels.
const MIN_CONTRAST: f64 = 10.0;

/// A registered outline: the pose and how well the outline explains the edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Registration {
    /// The pose.
    pub pose: FramePose,
    /// Outline samples (about one per pixel) whose scan strip lies in the image.
    pub in_view: usize,
    /// Of those, the ones measured: no other part of the outline in the strip, contrast seen.
    pub scanned: usize,
    /// Of those, the ones whose edge lies on the fitted outline (within the inlier gate).
    pub matched: usize,
    /// RMS distance of the matched samples' edges from the fitted outline, px.
    pub rms_px: f64,
    /// Robust scatter of the edge points about the fitted outline, px.
    pub sigma_px: f64,
    /// Grey level of the face beside the outline (median over the samples).
    pub face_level: f64,
    /// Grey level of the background beside the outline (median over the samples).
    pub background_level: f64,
    /// Covariance of (origin u, origin v, axis angle rad, scale px/mm) from the fit; the scale's
    /// row and column are zero when it was held.
    pub covariance: [[f64; 4]; 4],
}

impl Registration {
    /// Fraction of the measured samples whose edge lies on the fitted outline.
    pub fn score(&self) -> f64 {
        self.matched as f64 / self.scanned.max(1) as f64
    }

    /// Standard error of the image of a frame-local point (mm) from the fit, px (RMS over u, v).
    pub fn sd_px_at(&self, p_mm: [f64; 2]) -> f64 {
        let m = self.pose.map();
        let q = m.apply(p_mm);
        let d = [q[0] - m.o[0], q[1] - m.o[1]];
        let rows = [[1.0, 0.0, -d[1], d[0] / m.k], [0.0, 1.0, d[0], d[1] / m.k]];
        let c = &self.covariance;
        let var: f64 = rows.iter().map(|j| (0..4).map(|a| (0..4).map(|b| j[a] * c[a][b] * j[b]).sum::<f64>()).sum::<f64>()).sum();
        var.max(0.0).sqrt()
    }

    /// Standard error of the axis angle from the fit, degrees.
    pub fn axis_sd_deg(&self) -> f64 {
        self.covariance[2][2].max(0.0).sqrt().to_degrees()
    }
}

/// Whether the scale is fitted or held.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Fitted with the pose (the offline camera, before its pixel size is known).
    Free,
    /// Held at the start pose's (a calibrated camera).
    Held,
}

/// The model's edges in the image at a pose, binned on a grid for the strip tests.
struct EdgeGrid {
    ends: Vec<(PointPx, PointPx)>,
    origin: PointPx,
    cols: usize,
    rows: usize,
    start: Vec<u32>,
    items: Vec<u32>,
}

/// Cell size of [`EdgeGrid`], px.
const GRID_CELL: f64 = 8.0;

impl EdgeGrid {
    fn new(model: &OutlineModel, map: &Map) -> Self {
        let pts: Vec<PointPx> = model.points.iter().map(|&p| map.apply(p)).collect();
        let n = pts.len();
        let ends: Vec<(PointPx, PointPx)> = (0..n).map(|i| (pts[i], pts[(i + 1) % n])).collect();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &pts {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let origin = [lo[0] - GRID_CELL, lo[1] - GRID_CELL];
        let cols = (((hi[0] - origin[0]) / GRID_CELL) as usize + 2).min(4096);
        let rows = (((hi[1] - origin[1]) / GRID_CELL) as usize + 2).min(4096);
        let cell = |p: PointPx| (((p[0] - origin[0]) / GRID_CELL).clamp(0.0, (cols - 1) as f64) as usize, ((p[1] - origin[1]) / GRID_CELL).clamp(0.0, (rows - 1) as f64) as usize);
        let mut counts = vec![0u32; cols * rows + 1];
        let span = |(a, b): &(PointPx, PointPx)| {
            let (c0, r0) = cell([a[0].min(b[0]), a[1].min(b[1])]);
            let (c1, r1) = cell([a[0].max(b[0]), a[1].max(b[1])]);
            (c0, r0, c1, r1)
        };
        for e in &ends {
            let (c0, r0, c1, r1) = span(e);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    counts[r * cols + c + 1] += 1;
                }
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut items = vec![0u32; *counts.last().unwrap_or(&0) as usize];
        for (i, e) in ends.iter().enumerate() {
            let (c0, r0, c1, r1) = span(e);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let slot = &mut fill[r * cols + c];
                    items[*slot as usize] = i as u32;
                    *slot += 1;
                }
            }
        }
        Self { ends, origin, cols, rows, start: counts, items }
    }

    /// Whether an edge that is not local to `edge` crosses the box [lo, hi].
    fn foreign_edge_in(&self, model: &OutlineModel, edge: usize, lo: PointPx, hi: PointPx) -> bool {
        let c0 = ((lo[0] - self.origin[0]) / GRID_CELL).floor().max(0.0) as usize;
        let r0 = ((lo[1] - self.origin[1]) / GRID_CELL).floor().max(0.0) as usize;
        let c1 = (((hi[0] - self.origin[0]) / GRID_CELL).floor().max(0.0) as usize).min(self.cols - 1);
        let r1 = (((hi[1] - self.origin[1]) / GRID_CELL).floor().max(0.0) as usize).min(self.rows - 1);
        for r in r0.min(self.rows - 1)..=r1 {
            for c in c0.min(self.cols - 1)..=c1 {
                let cell = r * self.cols + c;
                for &j in &self.items[self.start[cell] as usize..self.start[cell + 1] as usize] {
                    let j = j as usize;
                    if !model.is_local(edge, j) && segment_meets_box(self.ends[j].0, self.ends[j].1, lo, hi) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// Whether the segment a→b meets the axis-aligned box [lo, hi] (Liang–Barsky).
fn segment_meets_box(a: PointPx, b: PointPx, lo: PointPx, hi: PointPx) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let d = [b[0] - a[0], b[1] - a[1]];
    for k in 0..2 {
        for (p, q) in [(-d[k], a[k] - lo[k]), (d[k], hi[k] - a[k])] {
            if p == 0.0 {
                if q < 0.0 {
                    return false;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    t0 <= t1
}

/// One measured sample: its index and its sub-pixel edge point.
#[derive(Debug, Clone, Copy)]
struct Scan {
    k: usize,
    edge: PointPx,
}

/// Raw sums of one sample's scan before the levels are known.
struct RawScan {
    k: usize,
    columns: bool,
    s: i64,
    first: i64,
    last: i64,
    sum: f64,
    face: f64,
    background: f64,
    face_before: bool,
}

/// Scan every sample at the pose `map` with windows of ±`half` px: the edge points and the
/// number of samples in view, with the median face and background levels.
fn scan(img: &GrayImage, model: &OutlineModel, samples: &[Sample], map: &Map, half: i64) -> (Vec<Scan>, usize, f64, f64) {
    let grid = EdgeGrid::new(model, map);
    let (w, h) = (img.width() as i64, img.height() as i64);
    let raw = img.as_raw();
    let mut raws: Vec<RawScan> = Vec::with_capacity(samples.len());
    let mut in_view = 0;
    for (k, smp) in samples.iter().enumerate() {
        let m = map.apply(smp.p);
        let n = map.direction(smp.n);
        let columns = n[1].abs() >= n[0].abs();
        let (ms, mq, ns, nq, len_s, len_q) = if columns { (m[0], m[1], n[0], n[1], w, h) } else { (m[1], m[0], n[1], n[0], h, w) };
        let s = ms.round();
        let q0 = mq - ns * (s - ms) / nq;
        let (s, centre) = (s as i64, q0.round() as i64);
        let (first, last) = (centre - half, centre + half);
        if s < 0 || s >= len_s || first - LEVEL_DEPTH < 0 || last + LEVEL_DEPTH >= len_q {
            continue;
        }
        in_view += 1;
        let (q_lo, q_hi) = ((first - LEVEL_DEPTH) as f64 - 0.5, (last + LEVEL_DEPTH) as f64 + 0.5);
        let (s_lo, s_hi) = (s as f64 - STRIP_HALF_WIDTH, s as f64 + STRIP_HALF_WIDTH);
        let (lo, hi) = if columns { ([s_lo, q_lo], [s_hi, q_hi]) } else { ([q_lo, s_lo], [q_hi, s_hi]) };
        if grid.foreign_edge_in(model, smp.edge as usize, lo, hi) {
            continue;
        }
        let at = |q: i64| raw[(if columns { q * w + s } else { s * w + q }) as usize] as f64;
        let sum: f64 = (first..=last).map(at).sum();
        let before = (first - LEVEL_DEPTH..first).map(at).sum::<f64>() / LEVEL_DEPTH as f64;
        let after = (last + 1..=last + LEVEL_DEPTH).map(at).sum::<f64>() / LEVEL_DEPTH as f64;
        // The face lies against the normal: at lower q where the normal points to +q.
        let face_before = nq > 0.0;
        let (face, background) = if face_before { (before, after) } else { (after, before) };
        raws.push(RawScan { k, columns, s, first, last, sum, face, background, face_before });
    }
    // Levels: running means over neighbouring samples along the outline (cyclic).
    let count = raws.len();
    let mut scans = Vec::with_capacity(count);
    if count == 0 {
        return (scans, in_view, f64::NAN, f64::NAN);
    }
    let run = LEVEL_RUN.min((count - 1) / 2);
    let mut prefix = vec![(0.0, 0.0); 3 * count + 1];
    for i in 0..3 * count {
        let r = &raws[i % count];
        prefix[i + 1] = (prefix[i].0 + r.face, prefix[i].1 + r.background);
    }
    let window = (2 * half + 1) as f64;
    let len = (2 * run + 1) as f64;
    for (i, r) in raws.iter().enumerate() {
        let (a, b) = (i + count - run, i + count + run + 1);
        let (face, background) = ((prefix[b].0 - prefix[a].0) / len, (prefix[b].1 - prefix[a].1) / len);
        let contrast = face - background;
        if contrast.abs() < MIN_CONTRAST {
            continue;
        }
        let covered = (r.sum - window * background) / contrast;
        let e = if r.face_before { r.first as f64 - 0.5 + covered } else { r.last as f64 + 0.5 - covered };
        let edge = if r.columns { [r.s as f64, e] } else { [e, r.s as f64] };
        scans.push(Scan { k: r.k, edge });
    }
    let mut faces: Vec<f64> = raws.iter().map(|r| r.face).collect();
    let mut backgrounds: Vec<f64> = raws.iter().map(|r| r.background).collect();
    (scans, in_view, super::contours::median(&mut faces), super::contours::median(&mut backgrounds))
}

/// Residual (edge beyond the model's tangent line at the sample, along the outward normal, px)
/// and its derivatives by (origin u, origin v, angle, scale).
#[inline]
fn residual(map: &Map, smp: &Sample, edge: PointPx) -> (f64, [f64; 4]) {
    let m = map.apply(smp.p);
    let n = map.direction(smp.n);
    let (ex, ey) = (edge[0] - m[0], edge[1] - m[1]);
    let r = n[0] * ex + n[1] * ey;
    let (dx, dy) = (m[0] - map.o[0], m[1] - map.o[1]);
    // d/dφ: the normal turns (perp n · (e − m)) and the point moves (perp (m − o)).
    let d_angle = (-n[1] * ex + n[0] * ey) - (n[0] * -dy + n[1] * dx);
    let d_scale = -(n[0] * dx + n[1] * dy) / map.k;
    (r, [-n[0], -n[1], d_angle, d_scale])
}

/// Tukey's biweight of a residual at scale `c`.
#[inline]
fn tukey(r: f64, c: f64) -> f64 {
    let u = r / c;
    if u.abs() >= 1.0 { 0.0 } else { (1.0 - u * u).powi(2) }
}

/// Robust scale of residuals: 1.4826 × the median absolute residual, at least [`MIN_SIGMA_PX`].
fn robust_sigma(residuals: &mut [f64]) -> f64 {
    for r in residuals.iter_mut() {
        *r = r.abs();
    }
    (1.4826 * super::contours::median(residuals)).max(MIN_SIGMA_PX)
}

/// Registers the outline `model` onto the image's edges from the pose `start` (which must lie
/// within a couple of pixels of the frame along the whole outline), fitting the scale or holding
/// it. `None` when too little of the outline is in view and measurable, or the fit fails.
pub fn register(img: &GrayImage, model: &OutlineModel, start: FramePose, scale: Scale) -> Option<Registration> {
    if !(start.px_per_mm > 0.0 && start.px_per_mm.is_finite()) || !start.origin_px.iter().all(|v| v.is_finite()) || !start.axis_deg.is_finite() {
        return None;
    }
    let spacing_mm = (1.0 / start.px_per_mm).max(model.perimeter_mm / MAX_SAMPLES as f64);
    let samples = model.samples(spacing_mm);
    let free = scale == Scale::Free;
    // The largest move of an outline point per unit of each parameter, px.
    let reach_mm = (model.hi[0] - model.lo[0]).hypot(model.hi[1] - model.lo[1]);
    let moved = |a: &FramePose, b: &FramePose| {
        (a.origin_px[0] - b.origin_px[0]).hypot(a.origin_px[1] - b.origin_px[1]) + (wrap_deg(a.axis_deg - b.axis_deg).to_radians().abs() * a.px_per_mm + (a.px_per_mm - b.px_per_mm).abs()) * reach_mm
    };
    let mut pose = start;
    let mut last = None;
    let mut fits = Vec::new();
    for pass in 0..PASSES {
        let before = pose;
        let (scans, in_view, face, background) = scan(img, model, &samples, &pose.map(), if pass == 0 { FIRST_HALF } else { HALF });
        if scans.len() < MIN_SCANNED || !(face - background).is_finite() {
            return None;
        }
        for _ in 0..MAX_ITERATIONS {
            let map = pose.map();
            fits.clear();
            fits.extend(scans.iter().map(|s| residual(&map, &samples[s.k], s.edge)));
            let (jtj, jtr, _) = normal_equations(&fits, free);
            let step = jtj.lu().solve(&(-jtr))?;
            let next = FramePose {
                origin_px: [pose.origin_px[0] + step[0], pose.origin_px[1] + step[1]],
                axis_deg: wrap_deg(pose.axis_deg + step[2].to_degrees()),
                px_per_mm: pose.px_per_mm + step[3],
            };
            if !(next.px_per_mm > 0.0) {
                return None;
            }
            let small = moved(&next, &pose) < CONVERGED_PX;
            pose = next;
            if small {
                break;
            }
        }
        last = Some((scans, in_view, face, background));
        if pass > 0 && moved(&pose, &before) < SETTLED_PX {
            break;
        }
    }
    let (scans, in_view, face_level, background_level) = last?;
    // Statistics at the final pose.
    let map = pose.map();
    fits.clear();
    fits.extend(scans.iter().map(|s| residual(&map, &samples[s.k], s.edge)));
    let (mut info, _, sigma) = normal_equations(&fits, free);
    let gate = (INLIER_SIGMAS * sigma).max(MIN_INLIER_GATE_PX);
    let matched: Vec<f64> = fits.iter().map(|(r, _)| *r).filter(|r| r.abs() <= gate).collect();
    let rms_px = (matched.iter().map(|r| r * r).sum::<f64>() / matched.len().max(1) as f64).sqrt();
    let unknowns = if free { 4 } else { 3 };
    if !free {
        info[(3, 3)] = 1.0;
    }
    let inverse = info.try_inverse()?;
    let mut covariance = [[0.0; 4]; 4];
    for a in 0..unknowns {
        for b in 0..unknowns {
            covariance[a][b] = sigma * sigma * inverse[(a, b)];
        }
    }
    Some(Registration { pose, in_view, scanned: scans.len(), matched: matched.len(), rms_px, sigma_px: sigma, face_level, background_level, covariance })
}

/// Most samples along an outline (coarser than a pixel beyond it).
const MAX_SAMPLES: usize = 3000;
/// Gauss–Newton iterations per pass, at most.
const MAX_ITERATIONS: usize = 10;
/// A later pass that moves no outline point further than this ends the fit, px (the next one
/// would move them by a few per cent of it).
const SETTLED_PX: f64 = 0.05;
/// A Gauss–Newton step that moves no outline point further than this ends a pass, px.
const CONVERGED_PX: f64 = 1e-3;

/// The Tukey-weighted normal equations of residuals with their derivatives (the scale's held
/// where `free` is false: its row is the identity), and the robust scatter they were weighted by.
fn normal_equations(fits: &[(f64, [f64; 4])], free: bool) -> (nalgebra::Matrix4<f64>, nalgebra::Vector4<f64>, f64) {
    let mut abs: Vec<f64> = fits.iter().map(|(r, _)| *r).collect();
    let sigma = robust_sigma(&mut abs);
    let c = TUKEY_C * sigma;
    let mut jtj = nalgebra::Matrix4::<f64>::zeros();
    let mut jtr = nalgebra::Vector4::<f64>::zeros();
    for (r, j) in fits {
        let wt = tukey(*r, c);
        if wt == 0.0 {
            continue;
        }
        let j = nalgebra::Vector4::new(j[0], j[1], j[2], if free { j[3] } else { 0.0 });
        jtj += wt * j * j.transpose();
        jtr += wt * j * *r;
    }
    if !free {
        jtj[(3, 3)] = 1.0;
    }
    (jtj, jtr, sigma)
}

/// Start poses of the model from a region's sub-pixel border (px): the model's centroid on the
/// region's, its principal axis on the region's (both senses; four quarter turns for a nearly
/// isotropic outline), its scale from the areas, or `px_per_mm` where it is known.
pub fn start_poses(model: &OutlineModel, border_px: &[PointPx], px_per_mm: Option<f64>) -> Vec<FramePose> {
    // The border in image axes is the model's mirror image: flip v to compare like for like.
    let flipped: Vec<[f64; 2]> = border_px.iter().map(|p| [p[0], -p[1]]).collect();
    let (area, centroid, moments) = central_moments(&flipped);
    if !(area > 0.0) {
        return Vec::new();
    }
    let k = px_per_mm.unwrap_or_else(|| (area / model.area_mm2).sqrt());
    let (image_axis, _) = principal_axis(moments);
    let (model_axis, ratio) = principal_axis(model.moments);
    let turns: &[f64] = if ratio > 0.8 { &[0.0, 90.0, 180.0, 270.0] } else { &[0.0, 180.0] };
    let centre_px = [centroid[0], -centroid[1]];
    turns
        .iter()
        .map(|t| {
            // Image direction of the model's x axis: the axes' difference in the flipped frame is
            // a rotation there, which the flip turns into the image sense.
            let axis_deg = wrap_deg(-(image_axis - model_axis).to_degrees() + t);
            let probe = FramePose { origin_px: [0.0, 0.0], axis_deg, px_per_mm: k };
            let c = probe.to_image(model.centroid_mm);
            FramePose { origin_px: [centre_px[0] - c[0], centre_px[1] - c[1]], ..probe }
        })
        .collect()
}

/// What a frame model shows at a point: the map [`HoleProbes`] predicts the image by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum Ground {
    /// Outside the outline (dark).
    Background,
    /// On the frame's face (bright).
    Material,
    /// In a hole (dark).
    Hole,
    /// Within a cell of an edge: either.
    Edge,
}

impl Ground {
    /// Whether the image is dark there; `None` near an edge.
    fn dark(self) -> Option<bool> {
        match self {
            Ground::Background | Ground::Hole => Some(true),
            Ground::Material => Some(false),
            Ground::Edge => None,
        }
    }
}

/// The model's ground on a grid of square cells (frame-local mm): each cell's centre classified
/// by scanlines, cells next to a change of class marked as edge.
#[derive(Debug, Clone, PartialEq)]
struct GroundMap {
    origin: [f64; 2],
    cell_mm: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Ground>,
}

/// At most about this many cells in a [`GroundMap`] (cells of a pixel, or coarser beyond it).
const MAX_GROUND_CELLS: f64 = 4e5;

impl GroundMap {
    fn new(model: &OutlineModel, holes: &[&Polygon], px_per_mm: f64) -> Self {
        let (w, h) = (model.hi[0] - model.lo[0], model.hi[1] - model.lo[1]);
        let cell_mm = (1.0 / px_per_mm).max((w * h / MAX_GROUND_CELLS).sqrt());
        let origin = [model.lo[0] - 2.0 * cell_mm, model.lo[1] - 2.0 * cell_mm];
        let (nx, ny) = ((w / cell_mm) as usize + 5, (h / cell_mm) as usize + 5);
        let mut cells = vec![Ground::Background; nx * ny];
        let outline: Vec<[f64; 2]> = model.points.clone();
        let rings: Vec<Vec<[f64; 2]>> = holes.iter().map(|h| h.points.iter().map(|p| [p.x, p.y]).collect()).collect();
        let mut crossings = Vec::new();
        for (ring, ground) in std::iter::once((&outline, Ground::Material)).chain(rings.iter().map(|r| (r, Ground::Hole))) {
            let (y0, y1) = ring.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p[1]), hi.max(p[1])));
            let first_row = ((y0 - origin[1]) / cell_mm - 0.5).ceil().max(0.0) as usize;
            let last_row = (((y1 - origin[1]) / cell_mm - 0.5).floor().max(-1.0) + 1.0).min(ny as f64) as usize;
            for iy in first_row..last_row {
                let y = origin[1] + (iy as f64 + 0.5) * cell_mm;
                let row = &mut cells[iy * nx..(iy + 1) * nx];
                crossings.clear();
                let n = ring.len();
                for i in 0..n {
                    let (a, b) = (ring[i], ring[(i + 1) % n]);
                    if (a[1] > y) != (b[1] > y) {
                        crossings.push(a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]));
                    }
                }
                crossings.sort_by(f64::total_cmp);
                for pair in crossings.chunks_exact(2) {
                    let first = ((pair[0] - origin[0]) / cell_mm - 0.5).ceil().max(0.0) as usize;
                    let last = ((pair[1] - origin[0]) / cell_mm - 0.5).floor().min((nx - 1) as f64);
                    if last < 0.0 {
                        continue;
                    }
                    for c in row.iter_mut().take(last as usize + 1).skip(first) {
                        // A hole's cells are holes only on material (holes lie inside the outline).
                        if ground == Ground::Material || *c == Ground::Material {
                            *c = ground;
                        }
                    }
                }
            }
        }
        let class = cells.clone();
        for iy in 0..ny {
            for ix in 0..nx {
                let here = class[iy * nx + ix];
                let differs = (iy.saturating_sub(1)..(iy + 2).min(ny)).any(|y| (ix.saturating_sub(1)..(ix + 2).min(nx)).any(|x| class[y * nx + x] != here));
                if differs {
                    cells[iy * nx + ix] = Ground::Edge;
                }
            }
        }
        Self { origin, cell_mm, nx, ny, cells }
    }

    /// The ground at a frame-local point (background beyond the map).
    fn at(&self, p: [f64; 2]) -> Ground {
        let (x, y) = (((p[0] - self.origin[0]) / self.cell_mm).floor(), ((p[1] - self.origin[1]) / self.cell_mm).floor());
        if x < 0.0 || y < 0.0 || x >= self.nx as f64 || y >= self.ny as f64 {
            return Ground::Background;
        }
        self.cells[y as usize * self.nx + x as usize]
    }
}

/// Where a frame's holes tell it from its turn by 180°: points inside the holes and on the
/// material around them (frame-local mm), and a map of the model's ground (outline and holes)
/// that says what each pose predicts at any image point.
#[derive(Debug, Clone, PartialEq)]
pub struct HoleProbes {
    points: Vec<[f64; 2]>,
    ground: GroundMap,
}

/// Width of the ring of probes on the material around a hole, px.
const PROBE_RING_PX: f64 = 4.0;
/// About this many probes of each kind (inside, around) in all (more where small holes get their
/// least).
const MAX_PROBES: usize = 1500;
/// Least number of probes of each kind a hole is given (where it has room for them).
const MIN_HOLE_PROBES: usize = 24;
/// Fewest probe points where the two turns predict different ground for the holes to tell them.
pub const MIN_TELLING_PROBES: usize = 10;

impl HoleProbes {
    /// The probes of holes `holes_mm` (frame-local mm) in the outline `model` for an image at
    /// `px_per_mm`.
    pub fn new(model: &OutlineModel, holes_mm: &[Polygon], px_per_mm: f64) -> Self {
        let ring = PROBE_RING_PX / px_per_mm;
        let holes: Vec<&Polygon> = holes_mm.iter().filter(|h| h.points.len() >= 3 && h.area().abs() > 0.0).collect();
        let ground = GroundMap::new(model, &holes, px_per_mm);
        // Grids whose steps keep the probes near MAX_PROBES of each kind, shared out by area but
        // at least MIN_HOLE_PROBES to a hole that has room (a view that shows one small hole
        // can still tell the turn by it), and at most one per pixel.
        let interior: Vec<f64> = holes.iter().map(|h| h.area().abs()).collect();
        let rings: Vec<f64> = holes.iter().map(|h| h.edges().map(|(a, b)| (b - a).norm()).sum::<f64>() * ring).collect();
        let step_for = |area: f64, total: f64| {
            let count = (MAX_PROBES as f64 * area / total.max(1e-12)).max(MIN_HOLE_PROBES as f64);
            (area / count).sqrt().max(1.0 / px_per_mm)
        };
        let (total_interior, total_ring) = (interior.iter().sum::<f64>(), rings.iter().sum::<f64>());
        let mut points = Vec::new();
        for (i, hole) in holes.iter().enumerate() {
            let (lo, hi) = hole.bounding_box();
            for (step, grow, want) in [(step_for(interior[i], total_interior), 0.0, Ground::Hole), (step_for(rings[i], total_ring), ring, Ground::Material)] {
                let (nx, ny) = (((hi.x - lo.x + 2.0 * grow) / step) as usize + 1, ((hi.y - lo.y + 2.0 * grow) / step) as usize + 1);
                for iy in 0..ny {
                    for ix in 0..nx {
                        let p = [lo.x - grow + (ix as f64 + 0.5) * step, lo.y - grow + (iy as f64 + 0.5) * step];
                        if ground.at(p) == want && (want == Ground::Hole || hole.boundary_distance(P2::new(p[0], p[1])) <= ring) {
                            points.push(p);
                        }
                    }
                }
            }
        }
        Self { points, ground }
    }

    /// Whether there are no probes (no holes with room for them).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// How the image sides with the pose `first` against `other` where their predictions of the
    /// holes differ: at each probe point of either pose that falls in the image, each pose
    /// predicts dark (a hole, or beyond the outline) or bright (the face); over the points where
    /// they disagree, the fraction that the image (against the middle of `face` and
    /// `background`) shows as `first` predicts less the fraction it shows as `other` does, in
    /// [−1, 1]. `None` when they disagree at fewer than [`MIN_TELLING_PROBES`] points.
    pub fn turn_margin(&self, img: &GrayImage, first: &FramePose, other: &FramePose, face: f64, background: f64) -> Option<f64> {
        let (a, b) = (first.map(), other.map());
        let mid = (face + background) / 2.0;
        let bright_face = face > background;
        let (w, h) = (img.width() as f64, img.height() as f64);
        let (mut telling, mut score) = (0usize, 0i64);
        for &p in &self.points {
            for from in [&a, &b] {
                let q = from.apply(p);
                let (u, v) = (q[0].round(), q[1].round());
                if u < 0.0 || v < 0.0 || u >= w || v >= h {
                    continue;
                }
                let (Some(dark_a), Some(dark_b)) = (self.ground.at(a.inverse(q)).dark(), self.ground.at(b.inverse(q)).dark()) else { continue };
                if dark_a == dark_b {
                    continue;
                }
                let value = img.get_pixel(u as u32, v as u32)[0] as f64;
                let dark = (value > mid) != bright_face;
                telling += 1;
                score += if dark == dark_a { 1 } else { -1 };
            }
        }
        (telling >= MIN_TELLING_PROBES).then(|| score as f64 / telling as f64)
    }

    /// The fraction of probes whose ground the turn by 180° about `about_mm` changes from dark to
    /// bright or back: the holes' own asymmetry, on the drawing alone.
    fn turn_asymmetry(&self, about_mm: [f64; 2]) -> f64 {
        let changed = self
            .points
            .iter()
            .filter(|&&p| {
                let turned = [2.0 * about_mm[0] - p[0], 2.0 * about_mm[1] - p[1]];
                matches!((self.ground.at(p).dark(), self.ground.at(turned).dark()), (Some(x), Some(y)) if x != y)
            })
            .count();
        changed as f64 / self.points.len().max(1) as f64
    }
}

/// The outline alone tells a pose from its turn by 180° when their scores differ by this much.
pub const OUTLINE_TURN_MARGIN: f64 = 0.01;
/// The holes tell a pose from its turn when the image sides with one by this margin
/// ([`HoleProbes::turn_margin`]).
pub const HOLE_TURN_MARGIN: f64 = 0.5;

/// What told a registered pose from its turn by 180°.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TurnEvidence {
    /// Score of the kept pose less that of its turn ([`Registration::score`]).
    pub outline_margin: f64,
    /// How the image sides with the kept pose against its turn at the hole probes where they
    /// disagree ([`HoleProbes::turn_margin`]), when the holes told anything.
    pub hole_margin: Option<f64>,
}

/// Of a registered pose and its turn by 180° (each registered on its own), the one the outline
/// or, where the outline cannot tell, the holes show; an error naming why when neither tells
/// them apart or they disagree.
pub fn resolve_turn(img: &GrayImage, first: Registration, turn: Option<Registration>, probes: Option<&HoleProbes>) -> Result<(Registration, TurnEvidence), String> {
    let Some(turn) = turn else {
        let outline_margin = first.score();
        return Ok((first, TurnEvidence { outline_margin, hole_margin: None }));
    };
    let outline = first.score() - turn.score();
    let holes = probes.filter(|p| !p.is_empty()).and_then(|p| p.turn_margin(img, &first.pose, &turn.pose, first.face_level, first.background_level));
    let keep_first = match holes {
        Some(h) if outline.abs() >= OUTLINE_TURN_MARGIN && h.abs() >= HOLE_TURN_MARGIN && (outline > 0.0) != (h > 0.0) => {
            return Err(format!("the outline (score margin {outline:+.3}) and the holes (margin {h:+.3}) show opposite turns"));
        }
        _ if outline.abs() >= OUTLINE_TURN_MARGIN => outline > 0.0,
        Some(h) if h.abs() >= HOLE_TURN_MARGIN => h > 0.0,
        _ => {
            let holes = holes.map_or("the holes in view tell nothing".to_string(), |h| format!("hole margin {h:+.3}"));
            return Err(format!("the frame looks the same turned by 180° (outline score margin {outline:+.3}, {holes})"));
        }
    };
    let sign = if keep_first { 1.0 } else { -1.0 };
    let evidence = TurnEvidence { outline_margin: sign * outline, hole_margin: holes.map(|h| sign * h) };
    Ok((if keep_first { first } else { turn }, evidence))
}

/// How a frame model differs from itself turned by 180° about its outline's centroid, as the
/// online stage can see it at `px_per_mm`: the fraction of the outline's samples that lie
/// further than a pixel from the turned outline, and the fraction of hole probes that the turn
/// moves onto the other kind of ground.
pub fn turn_asymmetry(model: &OutlineModel, holes_mm: &[Polygon], px_per_mm: f64) -> (f64, f64) {
    let c = model.centroid_mm;
    let turned = Polygon::new(model.points.iter().map(|p| P2::new(2.0 * c[0] - p[0], 2.0 * c[1] - p[1])).collect());
    let samples = model.samples(1.0 / px_per_mm);
    let off = samples.iter().filter(|s| turned.boundary_distance(P2::new(s.p[0], s.p[1])) * px_per_mm > 1.0).count();
    let outline = off as f64 / samples.len().max(1) as f64;
    let holes = HoleProbes::new(model, holes_mm, px_per_mm).turn_asymmetry(c);
    (outline, holes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(l: f64, w: f64) -> Polygon {
        Polygon::new(vec![P2::new(-l / 2.0, -w / 2.0), P2::new(l / 2.0, -w / 2.0), P2::new(l / 2.0, w / 2.0), P2::new(-l / 2.0, w / 2.0)])
    }

    #[test]
    fn pose_maps_round_trip_and_the_turn_keeps_its_centre() {
        let pose = FramePose { origin_px: [300.5, 200.25], axis_deg: 12.5, px_per_mm: 4.0 };
        let p = [13.0, -7.5];
        let q = pose.to_image(p);
        let back = pose.to_model(q);
        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
        // +y of the frame points up on screen (towards −v) when the axis points to +u.
        let square = FramePose { axis_deg: 0.0, ..pose };
        assert!(square.to_image([0.0, 1.0])[1] < square.origin_px[1]);
        let turned = pose.turned([2.0, 3.0]);
        let (a, b) = (pose.to_image([2.0, 3.0]), turned.to_image([2.0, 3.0]));
        assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
        let (c, d) = (pose.to_image([10.0, 3.0]), turned.to_image([-6.0, 3.0]));
        assert!((c[0] - d[0]).abs() < 1e-9 && (c[1] - d[1]).abs() < 1e-9, "{c:?} {d:?}");
    }

    #[test]
    fn moments_of_a_rectangle_match_the_closed_form() {
        let pts: Vec<[f64; 2]> = rect(10.0, 4.0).points.iter().map(|p| [p.x + 3.0, p.y - 1.0]).collect();
        let (area, c, m) = central_moments(&pts);
        assert!((area - 40.0).abs() < 1e-9 && (c[0] - 3.0).abs() < 1e-9 && (c[1] + 1.0).abs() < 1e-9);
        assert!((m[0] - 10.0f64.powi(3) * 4.0 / 12.0).abs() < 1e-9 && m[1].abs() < 1e-9 && (m[2] - 4.0f64.powi(3) * 10.0 / 12.0).abs() < 1e-9, "{m:?}");
        let (axis, ratio) = principal_axis(m);
        assert!(axis.abs() < 1e-12 && (ratio - 0.16).abs() < 1e-9);
    }

    #[test]
    fn smooth_stretches_stop_at_sharp_corners_and_run_along_arcs() {
        let square = OutlineModel::new(&rect(10.0, 10.0)).unwrap();
        assert!(square.smooth.iter().all(|&s| s == (0, 0)));
        // A circle of 80 edges turns 4.5° per vertex: six edges each way stay under 30°.
        let circle = Polygon::new((0..80).map(|i| {
            let a = i as f64 * 4.5f64.to_radians();
            P2::new(a.cos(), a.sin())
        }).collect());
        let model = OutlineModel::new(&circle).unwrap();
        assert!(model.smooth.iter().all(|&s| s == (6, 6)), "{:?}", &model.smooth[..3]);
        assert!(model.is_local(0, 79) && model.is_local(0, 6) && !model.is_local(0, 7) && !model.is_local(0, 73));
    }

    #[test]
    fn segment_box_test_agrees_with_sampling() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(21);
        for _ in 0..2000 {
            let a = [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
            let b = [rng.random_range(-5.0..5.0), rng.random_range(-5.0..5.0)];
            let (lo, hi) = ([-1.0, -0.5], [1.5, 2.0]);
            let sampled = (0..=4000).any(|i| {
                let t = i as f64 / 4000.0;
                let p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
                p[0] >= lo[0] && p[0] <= hi[0] && p[1] >= lo[1] && p[1] <= hi[1]
            });
            let exact = segment_meets_box(a, b, lo, hi);
            // Sampling can only miss a grazing crossing.
            assert!(exact || !sampled, "{a:?} {b:?}");
        }
    }

    #[test]
    fn turned_copies_show_the_asymmetry_of_a_tab_and_of_holes() {
        let plain = OutlineModel::new(&rect(100.0, 50.0)).unwrap();
        let (outline, holes) = turn_asymmetry(&plain, &[], 4.0);
        assert!(outline == 0.0 && holes == 0.0);
        // A 2 mm tab 20 mm wide on the right end.
        let tab = Polygon::new(vec![P2::new(-50.0, -25.0), P2::new(50.0, -25.0), P2::new(50.0, -10.0), P2::new(52.0, -10.0), P2::new(52.0, 10.0), P2::new(50.0, 10.0), P2::new(50.0, 25.0), P2::new(-50.0, 25.0)]);
        let tabbed = OutlineModel::new(&tab).unwrap();
        let hole = Polygon::new(vec![P2::new(20.0, -5.0), P2::new(30.0, -5.0), P2::new(30.0, 5.0), P2::new(20.0, 5.0)]);
        let (outline, holes) = turn_asymmetry(&tabbed, &[hole.clone()], 4.0);
        assert!(outline > 0.05, "{outline}");
        // Every probe inside the hole lands on material when turned (the ring around it stays
        // on material).
        assert!(holes > 0.4, "{holes}");
        let twin = Polygon::new(hole.points.iter().map(|p| P2::new(-p.x, -p.y)).collect());
        let (_, paired) = turn_asymmetry(&plain, &[hole, twin], 4.0);
        assert!(paired < 0.01, "{paired}");
    }
}
