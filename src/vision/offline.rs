//! The offline measurement of a phone frame (seed 000 §4.1, Tables 4–5): blur → Otsu threshold →
//! closing → contours with hierarchy → outer rectangle from sub-pixel straight-side fits → holes
//! from sub-pixel borders (circle fit when circular, always polygon and area).
//!
//! All positions are in image coordinates: pixel (0, 0) is the centre of the top-left pixel, u
//! right, v down; lengths in px, areas in px².

use std::time::Instant;

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::contours::{self, Contour};
use super::fit::{self, Line, RotatedRect};
use super::preprocess::{self, StructuringElement};
use super::{PointPx, VisionError};

/// Tuning of [`analyze`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OfflineParams {
    /// Gaussian blur before thresholding, px.
    pub blur_sigma: f64,
    /// Side of the square closing element, px (fills specks smaller than it; keep it below the
    /// smallest hole diameter).
    pub close_size: u32,
    /// Smallest outline area accepted, px².
    pub min_outline_area_px2: f64,
    /// Smallest hole area kept, px² (smaller background specks are ignored).
    pub min_hole_area_px2: f64,
    /// A hole is reported as circular when the RMS residual of its circle fit is below this, px.
    pub circle_rms_max_px: f64,
}

impl Default for OfflineParams {
    fn default() -> Self {
        Self { blur_sigma: 1.0, close_size: 3, min_outline_area_px2: 2000.0, min_hole_area_px2: 12.0, circle_rms_max_px: 0.2 }
    }
}

/// The frame's outer rectangle (seed 000 Table 4, Fig. 10b).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outline {
    /// Centre of the fitted rectangle [u, v], px.
    pub center_px: PointPx,
    /// Angle of the long side against +u, degrees in (-90, 90], positive clockwise on screen.
    pub angle_deg: f64,
    /// Long side a of the fitted rectangle, px.
    pub length_px: f64,
    /// Short side b of the fitted rectangle, px.
    pub width_px: f64,
    /// Perimeter of the sub-pixel outer border (rounded corners included), px.
    pub perimeter_px: f64,
    /// Corners p1..p4 of the fitted rectangle (virtual corners of the straight sides), clockwise on
    /// screen, p4 the lower-right one (largest u + v), p1→p4 the bottom side.
    pub corners_px: [PointPx; 4],
    /// The sub-pixel outer border as a closed polygon, px.
    pub contour_px: Vec<PointPx>,
}

impl Outline {
    /// The fitted rectangle.
    pub fn rect(&self) -> RotatedRect {
        RotatedRect { center: self.center_px, angle_deg: self.angle_deg, length: self.length_px, width: self.width_px }
    }
}

/// One hole of the frame (seed 000 Table 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hole {
    /// Centre [u, v], px: of the fitted circle when `circular`, else of the minimum enclosing
    /// circle of the sub-pixel border.
    pub center_px: PointPx,
    /// Radius, px: of the fitted circle when `circular`, else of the minimum enclosing circle.
    pub radius_px: f64,
    /// Whether a circle fits the border within [`OfflineParams::circle_rms_max_px`].
    pub circular: bool,
    /// RMS residual of the geometric circle fit, px.
    pub circle_rms_px: f64,
    /// Area enclosed by the sub-pixel border, px².
    pub area_px2: f64,
    /// Area centroid of the sub-pixel border [u, v], px.
    pub centroid_px: PointPx,
    /// The sub-pixel border as a closed polygon, px (exact shape for non-circular holes).
    pub contour_px: Vec<PointPx>,
}

/// Wall-clock time of each stage of [`analyze`], ms.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimings {
    /// Finding the bright region's box on a 4-px grid, cropping to it, and the Gaussian blur.
    pub blur: f64,
    /// Otsu level and threshold.
    pub threshold: f64,
    /// Morphological closing.
    pub close: f64,
    /// Contour tracing with hierarchy.
    pub contours: f64,
    /// Outer rectangle (sub-pixel side fits).
    pub rectangle: f64,
    /// Holes (sub-pixel borders and circle fits).
    pub circles: f64,
    /// Sum of the stages.
    pub total: f64,
}

/// Result of the offline measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OfflineResult {
    /// The frame's outer rectangle.
    pub outline: Outline,
    /// Holes inside the outline, largest first.
    pub holes: Vec<Hole>,
    /// Otsu level used for the binary image.
    pub threshold_level: u8,
    /// Time per stage, ms.
    pub timing_ms: StageTimings,
}

/// Runs the offline measurement on a grayscale photo of a bright frame on a darker background.
///
/// Errors: [`VisionError::ImageTooSmall`] below 16×16 px, [`VisionError::BadParameter`] for
/// invalid parameters, [`VisionError::NoOutline`] when no closed outline of sufficient size lies
/// fully inside the image.
pub fn analyze(img: &GrayImage, params: &OfflineParams) -> Result<OfflineResult, VisionError> {
    super::require_size(img, 16, 16)?;
    let mut timing = StageTimings::default();
    let mut clock = Instant::now();
    let mut lap = |slot: &mut f64| {
        let now = Instant::now();
        *slot = (now - clock).as_secs_f64() * 1e3;
        clock = now;
    };

    // Segmentation runs only inside the box holding the bright pixels (found on a 4-px grid of
    // the raw image against its Otsu level): everything outside it is background anyway.
    const GRID: usize = 4;
    let mut histogram = [0u64; 256];
    let (w, raw) = (img.width() as usize, img.as_raw());
    for row in raw.chunks_exact(w).step_by(GRID) {
        for x in (0..w).step_by(GRID) {
            histogram[row[x] as usize] += 1;
        }
    }
    let roi = bright_box(img, preprocess::otsu_level_of_histogram(&histogram), GRID, 12)
        .ok_or_else(|| VisionError::NoOutline { reason: "no pixel above the Otsu level".into() })?;
    let crop = image::imageops::crop_imm(img, roi.0, roi.1, roi.2, roi.3).to_image();
    let blurred = preprocess::gaussian_blur(&crop, params.blur_sigma)?;
    lap(&mut timing.blur);
    let level = preprocess::otsu_level(&blurred);
    let binary = preprocess::threshold(&blurred, level);
    lap(&mut timing.threshold);
    let closed = preprocess::close(&binary, StructuringElement::Rect { width: params.close_size, height: params.close_size })?;
    lap(&mut timing.close);
    let mut borders = contours::find_contours(&closed);
    for b in &mut borders {
        b.points.iter_mut().for_each(|p| *p = [p[0] + roi.0 as i32, p[1] + roi.1 as i32]);
    }
    lap(&mut timing.contours);

    let (outer_index, outer) = largest_outer_border(&borders, img, params)?;
    let outline = fit_outline(img, outer)?;
    lap(&mut timing.rectangle);

    let mut holes: Vec<Hole> = borders
        .iter()
        .filter(|c| c.is_hole && c.parent == Some(outer_index) && c.points.len() >= 4)
        .filter_map(|c| measure_hole(img, c, params))
        .collect();
    holes.sort_by(|a, b| b.area_px2.total_cmp(&a.area_px2));
    lap(&mut timing.circles);
    timing.total = timing.blur + timing.threshold + timing.close + timing.contours + timing.rectangle + timing.circles;
    Ok(OfflineResult { outline, holes, threshold_level: level, timing_ms: timing })
}

/// Box (x, y, width, height) around the pixels brighter than `level` on a `step`-px grid, grown by
/// `step + margin` px and clipped to the image; `None` when no sampled pixel is brighter.
fn bright_box(img: &GrayImage, level: u8, step: usize, margin: usize) -> Option<(u32, u32, u32, u32)> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for (y, row) in img.as_raw().chunks_exact(w).enumerate().step_by(step) {
        for x in (0..w).step_by(step) {
            if row[x] > level {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if x0 == usize::MAX {
        return None;
    }
    let grow = step + margin;
    let (x0, y0) = (x0.saturating_sub(grow), y0.saturating_sub(grow));
    let (x1, y1) = ((x1 + grow).min(w - 1), (y1 + grow).min(h - 1));
    Some((x0 as u32, y0 as u32, (x1 - x0 + 1) as u32, (y1 - y0 + 1) as u32))
}

/// The outer border enclosing the largest area that does not touch the image border.
fn largest_outer_border<'a>(borders: &'a [Contour], img: &GrayImage, params: &OfflineParams) -> Result<(usize, &'a Contour), VisionError> {
    let (w, h) = (img.width() as i32, img.height() as i32);
    let mut best: Option<(f64, usize)> = None;
    let mut touching = 0;
    for (i, c) in borders.iter().enumerate().filter(|(_, c)| !c.is_hole) {
        let area = contours::polygon_area(&c.points_px());
        if area < params.min_outline_area_px2 {
            continue;
        }
        if c.points.iter().any(|p| p[0] <= 1 || p[1] <= 1 || p[0] >= w - 2 || p[1] >= h - 2) {
            touching += 1;
            continue;
        }
        if best.is_none_or(|(a, _)| area > a) {
            best = Some((area, i));
        }
    }
    match best {
        Some((_, i)) => Ok((i, &borders[i])),
        None if touching > 0 => Err(VisionError::NoOutline { reason: format!("{touching} large region(s) touch the image border") }),
        None => Err(VisionError::NoOutline {
            reason: format!("no bright region of at least {} px² (Otsu level {})", params.min_outline_area_px2, preprocess::otsu_level(img)),
        }),
    }
}

/// Fits the outer rectangle: a coarse minimum-area rectangle of the traced border, then one
/// sub-pixel line per side (straight parts only) and their intersections as corners.
fn fit_outline(img: &GrayImage, outer: &Contour) -> Result<Outline, VisionError> {
    let traced = outer.points_px();
    let no_outline = |reason: &str| VisionError::NoOutline { reason: reason.to_string() };
    let coarse = fit::min_area_rect(&traced).ok_or_else(|| no_outline("degenerate outer border"))?;
    let (inside_level, outside_level) = side_levels(img, &coarse);
    let corners = coarse.corners();
    let mut lines = Vec::with_capacity(4);
    for i in 0..4 {
        let (a, b) = (corners[i], corners[(i + 1) % 4]);
        let points = side_edge_points(img, a, b, coarse.center, inside_level, outside_level);
        lines.push(fit_straight_part(&points).ok_or_else(|| no_outline("too few edge points on a side"))?);
    }
    // Corner k lies between side k-1 (corner k-1 → k) and side k (corner k → k+1).
    let mut fitted = [[0.0; 2]; 4];
    for k in 0..4 {
        fitted[k] = lines[(k + 3) % 4].intersect(&lines[k]).ok_or_else(|| no_outline("parallel sides"))?;
    }
    let rect = rect_from_corners(&fitted);
    let level = (inside_level + outside_level) / 2.0;
    let contour_px = contours::refine_border(img, &traced, level, 2.0);
    Ok(Outline {
        center_px: rect.center,
        angle_deg: rect.angle_deg,
        length_px: rect.length,
        width_px: rect.width,
        perimeter_px: contours::polygon_perimeter(&contour_px),
        corners_px: rect.corners(),
        contour_px,
    })
}

/// Rectangle through four (nearly rectangular) corners in order: centre = mean of the corners,
/// sides = mean of opposite side lengths, angle = mean direction of the two long sides.
pub fn rect_from_corners(c: &[PointPx; 4]) -> RotatedRect {
    let side = |i: usize| {
        let (p, q) = (c[i], c[(i + 1) % 4]);
        [q[0] - p[0], q[1] - p[1]]
    };
    let len = |d: [f64; 2]| d[0].hypot(d[1]);
    let (s0, s1, s2, s3) = (side(0), side(1), side(2), side(3));
    let extent_a = (len(s0) + len(s2)) / 2.0;
    let extent_b = (len(s1) + len(s3)) / 2.0;
    // Sides 0 and 2 run opposite ways: average s0 and -s2.
    let dir = [s0[0] - s2[0], s0[1] - s2[1]];
    let n = len(dir);
    let center = [(c[0][0] + c[1][0] + c[2][0] + c[3][0]) / 4.0, (c[0][1] + c[1][1] + c[2][1] + c[3][1]) / 4.0];
    fit::rect_from_axes(center, (dir[0] / n, dir[1] / n), extent_a, extent_b)
}

/// Half-height of the scan window across an edge, px.
const SCAN_HALF: i64 = 4;
/// Depth of the level samples beyond each end of the scan window, px.
const LEVEL_DEPTH: i64 = 3;
/// Number of neighbouring columns the local levels are averaged over (odd).
const LEVEL_RUN: usize = 41;

/// Mean grey levels inside and outside the coarse rectangle.
fn side_levels(img: &GrayImage, rect: &RotatedRect) -> (f64, f64) {
    let corners = rect.corners();
    let sides: Vec<(PointPx, PointPx)> = (0..4).map(|i| (corners[i], corners[(i + 1) % 4])).collect();
    levels_across_sides(img, &sides, rect.center)
}

/// Mean grey levels inside and outside a polygon's sides, sampled 5–7 px either side of the middle
/// half of each side (away from corners and holes); `inner` is any point inside.
pub(crate) fn levels_across_sides(img: &GrayImage, sides: &[(PointPx, PointPx)], inner: PointPx) -> (f64, f64) {
    let (mut sum_in, mut n_in, mut sum_out, mut n_out) = (0.0, 0usize, 0.0, 0usize);
    for &(a, b) in sides {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        let outward = outward_normal(a, b, inner);
        let steps = (len / 2.0) as usize;
        for k in 0..steps {
            let t = 0.25 + 0.5 * k as f64 / steps as f64;
            let p = [a[0] + t * dx, a[1] + t * dy];
            for d in [5.0, 6.0, 7.0] {
                if let Some(v) = pixel_at(img, [p[0] - d * outward[0], p[1] - d * outward[1]]) {
                    sum_in += v;
                    n_in += 1;
                }
                if let Some(v) = pixel_at(img, [p[0] + d * outward[0], p[1] + d * outward[1]]) {
                    sum_out += v;
                    n_out += 1;
                }
            }
        }
    }
    (sum_in / n_in.max(1) as f64, sum_out / n_out.max(1) as f64)
}

fn pixel_at(img: &GrayImage, p: PointPx) -> Option<f64> {
    let (u, v) = (p[0].round(), p[1].round());
    (u >= 0.0 && v >= 0.0 && u < img.width() as f64 && v < img.height() as f64).then(|| img.get_pixel(u as u32, v as u32)[0] as f64)
}

fn outward_normal(a: PointPx, b: PointPx, center: PointPx) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    let mut n = [-dy / len, dx / len];
    let mid = [(a[0] + b[0]) / 2.0 - center[0], (a[1] + b[1]) / 2.0 - center[1]];
    if n[0] * mid[0] + n[1] * mid[1] < 0.0 {
        n = [-n[0], -n[1]];
    }
    n
}

/// Sub-pixel edge points along the side a→b of a coarse rectangle by area summation: for each
/// pixel column (or row, for steep sides) crossing the side, the covered fraction
/// `(I − outside)/(inside − outside)` summed over a window across the edge gives the edge position
/// at that column's centre exactly for a straight anti-aliased edge, whatever its sub-pixel phase.
///
/// The inside and outside levels are local: sampled just beyond the window on either side of the
/// edge and averaged over [`LEVEL_RUN`] neighbouring columns, since a ring light falls off towards
/// the image's edges (a frame's ends are a few per cent darker than its middle, which with one
/// global level would pull the ends' edges inwards by a tenth of a pixel). `inside`/`outside` are
/// the fallback where a column has no samples (at the image border).
pub fn side_edge_points(img: &GrayImage, a: PointPx, b: PointPx, center: PointPx, inside: f64, outside: f64) -> Vec<PointPx> {
    let outward = outward_normal(a, b, center);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    // Scan along the image axis closest to the edge normal.
    let scan_columns = dx.abs() >= dy.abs();
    let (along_a, along_b, across_a, across_b) = if scan_columns { (a[0], b[0], a[1], b[1]) } else { (a[1], b[1], a[0], b[0]) };
    let inside_before = if scan_columns { outward[1] > 0.0 } else { outward[0] > 0.0 };
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (len_along, len_across) = if scan_columns { (w, h) } else { (h, w) };
    let lo = along_a.min(along_b).ceil() as i64;
    let hi = along_a.max(along_b).floor() as i64;
    let raw = img.as_raw();
    let at = |s: i64, q: i64| raw[(if scan_columns { q * w + s } else { s * w + q }) as usize] as f64;
    // Per column: the window, its summed grey level, and the level sums just outside it.
    struct Column {
        s: i64,
        first: i64,
        last: i64,
        sum: f64,
        before: f64,
        after: f64,
    }
    let mut columns = Vec::with_capacity((hi - lo + 1).max(0) as usize);
    for s in lo.max(0)..=hi.min(len_along - 1) {
        let t = (s as f64 - along_a) / (along_b - along_a);
        let predicted = across_a + t * (across_b - across_a);
        let (first, last) = (predicted.round() as i64 - SCAN_HALF, predicted.round() as i64 + SCAN_HALF);
        if first - LEVEL_DEPTH < 0 || last + LEVEL_DEPTH >= len_across {
            continue;
        }
        let sum = (first..=last).map(|q| at(s, q)).sum();
        let before = (first - LEVEL_DEPTH..first).map(|q| at(s, q)).sum::<f64>() / LEVEL_DEPTH as f64;
        let after = (last + 1..=last + LEVEL_DEPTH).map(|q| at(s, q)).sum::<f64>() / LEVEL_DEPTH as f64;
        columns.push(Column { s, first, last, sum, before, after });
    }
    let window = (2 * SCAN_HALF + 1) as f64;
    let mut points = Vec::with_capacity(columns.len());
    for (i, c) in columns.iter().enumerate() {
        let run = &columns[i.saturating_sub(LEVEL_RUN / 2)..(i + LEVEL_RUN / 2 + 1).min(columns.len())];
        let mean = |f: fn(&Column) -> f64| run.iter().map(f).sum::<f64>() / run.len() as f64;
        let (before, after) = (mean(|c| c.before), mean(|c| c.after));
        let (inside_level, outside_level) = if run.is_empty() { (inside, outside) } else if inside_before { (before, after) } else { (after, before) };
        let contrast = inside_level - outside_level;
        if contrast.abs() < 1e-6 {
            continue;
        }
        let covered = (c.sum - window * outside_level) / contrast;
        let edge = if inside_before { c.first as f64 - 0.5 + covered } else { c.last as f64 + 0.5 - covered };
        points.push(if scan_columns { [c.s as f64, edge] } else { [edge, c.s as f64] });
    }
    points
}

/// Line through the straight part of a side's edge points (see [`straight_part_inliers`]).
fn fit_straight_part(points: &[PointPx]) -> Option<Line> {
    fit::fit_line(&straight_part_inliers(points)?)
}

/// The edge points on the straight part of a side: a first line fit on the middle 60 %, then
/// every point within 3 robust standard deviations (at least 0.1 px) of it, twice, so rounded
/// corners drop out whatever their radius.
pub(crate) fn straight_part_inliers(points: &[PointPx]) -> Option<Vec<PointPx>> {
    let n = points.len();
    if n < 10 {
        return None;
    }
    let mut line = fit::fit_line(&points[n / 5..n - n / 5])?;
    let mut kept = Vec::new();
    for _ in 0..2 {
        let mut residuals: Vec<f64> = points[n / 5..n - n / 5].iter().map(|p| line.signed_distance(*p).abs()).collect();
        let sigma = 1.4826 * contours::median(&mut residuals);
        let gate = (3.0 * sigma).max(0.1);
        kept = points.iter().copied().filter(|p| line.signed_distance(*p).abs() <= gate).collect();
        line = fit::fit_line(&kept)?;
    }
    Some(kept)
}

/// Sub-pixel border, area, circle fit and enclosing circle of one hole border.
fn measure_hole(img: &GrayImage, border: &Contour, params: &OfflineParams) -> Option<Hole> {
    let traced = border.points_px();
    let (a, b) = contours::border_levels(img, &traced, 2.0);
    let polygon = contours::refine_border(img, &traced, (a + b) / 2.0, 2.5);
    if polygon.len() < 4 {
        return None;
    }
    let area = contours::polygon_area(&polygon);
    if area < params.min_hole_area_px2 {
        return None;
    }
    let centroid = contours::polygon_centroid(&polygon)?;
    let fitted = fit::fit_circle(&polygon);
    let circular = fitted.is_some_and(|(_, rms)| rms <= params.circle_rms_max_px);
    let (circle, rms) = match fitted {
        Some((c, rms)) if circular => (c, rms),
        _ => (fit::min_enclosing_circle(&polygon)?, fitted.map_or(f64::INFINITY, |(_, r)| r)),
    };
    Some(Hole {
        center_px: circle.center,
        radius_px: circle.radius,
        circular,
        circle_rms_px: rms,
        area_px2: area,
        centroid_px: centroid,
        contour_px: polygon,
    })
}
