//! The offline measurement of a phone frame (seed 000 §4.1, Tables 4–5): blur → Otsu threshold →
//! closing → contours with hierarchy → the outline → holes from sub-pixel borders (always polygon
//! and area; when circular, a circle fitted to the top rim by area-summed edge points, robust to
//! the inner wall an off-axis hole shows).
//!
//! The outline is measured one of two ways. [`analyze_frame`] registers the frame model's outline
//! onto the image ([`super::register`]): the frame's pose (its model's origin and +x axis) for
//! any simple polygon outline, and the rectangle figures of the paper computed on the model's
//! bounding rectangle in its own axes, carried through that pose. [`analyze`], for a part with
//! no model (a calibration target), fits a rectangle: the traced border's minimum-area rectangle,
//! then one sub-pixel line per straight side, intersected for the corners.
//!
//! All positions are in image coordinates: pixel (0, 0) is the centre of the top-left pixel, u
//! right, v down; lengths in px, areas in px².

use std::time::Instant;

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::contours::{self, Contour};
use super::fit::{self, Line, RotatedRect};
use super::preprocess::{self, StructuringElement};
use super::register::{self, FramePose, HoleProbes, OutlineModel, Registration, Scale, TurnEvidence};
use super::{PointPx, VisionError};
use crate::geom::Polygon;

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

/// The frame's outer rectangle (seed 000 Table 4, Fig. 10b). From [`analyze_frame`]: the frame
/// model's bounding rectangle in its own axes as the registered pose puts it in the image; from
/// [`analyze`]: the rectangle fitted to the straight sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outline {
    /// Centre of the rectangle [u, v], px.
    pub center_px: PointPx,
    /// Angle of the rectangle's length against +u, degrees, positive clockwise on screen: the
    /// model's +x axis in (−180, 180] from [`analyze_frame`], the long side in (−90, 90] from
    /// [`analyze`].
    pub angle_deg: f64,
    /// Length a of the rectangle (along the model's x axis, or the long side), px.
    pub length_px: f64,
    /// Width b of the rectangle, px.
    pub width_px: f64,
    /// Perimeter of the sub-pixel outer border (rounded corners included), px.
    pub perimeter_px: f64,
    /// Corners p1..p4 of the rectangle, clockwise on screen, p4 the mark point, p1→p4 the bottom
    /// side: from [`analyze_frame`] the images of the model's corners
    /// ([`OutlineModel::corners_mm`]: p4 at (max x, min y)); from [`analyze`] the virtual corners
    /// of the straight sides, p4 the lower-right one while the long side lies within 45° of +u
    /// ([`crate::geom::mark_corner_index`]).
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
    /// Whether a circle fits the hole's edge within [`OfflineParams::circle_rms_max_px`]: first
    /// the sub-pixel border within twice that, then the top rim fitted to area-summed edge points
    /// (the points off the rim dropped) within it.
    pub circular: bool,
    /// RMS residual of the geometric circle fit (of the rim's kept edge points when the border
    /// was close enough to a circle to measure them), px.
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
    /// The outline: the model's registration, or the rectangle's sub-pixel side fits.
    pub rectangle: f64,
    /// Holes (sub-pixel borders and circle fits).
    pub circles: f64,
    /// Sum of the stages.
    pub total: f64,
}

/// The frame's pose from [`analyze_frame`]: the registration of its model's outline and what
/// told it from its turn by 180°.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameFit {
    /// The registration (its pose is the frame's).
    pub registration: Registration,
    /// How the turn was told, when it was.
    pub turn: Option<TurnEvidence>,
}

impl FrameFit {
    /// The frame's pose.
    pub fn pose(&self) -> &FramePose {
        &self.registration.pose
    }
}

/// Result of the offline measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OfflineResult {
    /// The frame's outer rectangle.
    pub outline: Outline,
    /// The frame's pose, when its model was registered ([`analyze_frame`]).
    pub frame: Option<FrameFit>,
    /// Holes inside the outline, largest first.
    pub holes: Vec<Hole>,
    /// Otsu level used for the binary image.
    pub threshold_level: u8,
    /// Time per stage, ms.
    pub timing_ms: StageTimings,
}

/// Runs the offline measurement on a grayscale photo of a bright part on a darker background,
/// with a rectangle fitted to its outline (for a part without a model; frames: [`analyze_frame`]).
///
/// Errors: [`VisionError::ImageTooSmall`] below 16×16 px, [`VisionError::BadParameter`] for
/// invalid parameters, [`VisionError::NoOutline`] when no closed outline of sufficient size lies
/// fully inside the image.
pub fn analyze(img: &GrayImage, params: &OfflineParams) -> Result<OfflineResult, VisionError> {
    measure(img, params, None, true)
}

/// How [`analyze_frame`] tells a frame from itself turned by 180°.
#[derive(Debug, Clone, Copy)]
pub enum TurnCheck<'a> {
    /// Not at all: the better-scoring turn is kept. For figures that do not depend on it (the
    /// pixel size).
    Either,
    /// By the outline, then by these probes of the holes.
    Probes(&'a HoleProbes),
    /// By the outline, then by these holes (frame-local mm), probed at the registered scale.
    Holes(&'a [Polygon]),
}

/// The frame model's outline to register, at a known scale (image px per mm) or a fitted one,
/// and how the turn is told.
#[derive(Debug, Clone, Copy)]
pub struct ModelFit<'a> {
    /// The outline.
    pub model: &'a OutlineModel,
    /// The scale, px/mm, when the camera is calibrated; `None` fits it.
    pub px_per_mm: Option<f64>,
    /// How the turn by 180° is told.
    pub turn: TurnCheck<'a>,
}

/// Least [`Registration::score`] of a registered outline: a frame whose edges the model explains
/// worse is not the model's.
pub const MIN_FRAME_SCORE: f64 = 0.8;

/// Runs the offline measurement of a frame on a grayscale photo of it (bright, on a darker
/// background): its pose by registering its model's outline, the rectangle figures on the
/// model's bounding rectangle, and the holes.
///
/// Errors: as [`analyze`], and [`VisionError::NoOutline`] when the model's outline does not fit
/// the image ([`MIN_FRAME_SCORE`]), [`VisionError::Ambiguous`] when the frame cannot be told
/// from itself turned by 180°.
pub fn analyze_frame(img: &GrayImage, fit: &ModelFit, params: &OfflineParams) -> Result<OfflineResult, VisionError> {
    measure(img, params, Some(fit), true)
}

/// [`analyze_frame`] without measuring the holes (what the online stage needs of it).
pub(crate) fn locate_frame(img: &GrayImage, fit: &ModelFit, params: &OfflineParams) -> Result<OfflineResult, VisionError> {
    measure(img, params, Some(fit), false)
}

fn measure(img: &GrayImage, params: &OfflineParams, fit: Option<&ModelFit>, with_holes: bool) -> Result<OfflineResult, VisionError> {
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
    let (outline, frame) = match fit {
        Some(fit) => {
            let (outline, frame) = register_outline(img, outer, fit)?;
            (outline, Some(frame))
        }
        None => (fit_outline(img, outer)?, None),
    };
    lap(&mut timing.rectangle);

    let mut holes: Vec<Hole> = if with_holes {
        borders
            .iter()
            .filter(|c| c.is_hole && c.parent == Some(outer_index) && c.points.len() >= 4)
            .filter_map(|c| measure_hole(img, c, params))
            .collect()
    } else {
        Vec::new()
    };
    holes.sort_by(|a, b| b.area_px2.total_cmp(&a.area_px2));
    lap(&mut timing.circles);
    timing.total = timing.blur + timing.threshold + timing.close + timing.contours + timing.rectangle + timing.circles;
    Ok(OfflineResult { outline, frame, holes, threshold_level: level, timing_ms: timing })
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

/// The outline by registering the model ([`analyze_frame`]): start poses from the sub-pixel
/// border's moments, each registered, the better kept unless its turn by 180° is what the image
/// shows; the rectangle figures on the model's bounding rectangle through the kept pose.
fn register_outline(img: &GrayImage, outer: &Contour, fit: &ModelFit) -> Result<(Outline, FrameFit), VisionError> {
    let traced = outer.points_px();
    let (a, b) = contours::border_levels(img, &traced, 2.0);
    let contour_px = contours::refine_border(img, &traced, (a + b) / 2.0, 2.0);
    let model = fit.model;
    let scale = if fit.px_per_mm.is_some() { Scale::Held } else { Scale::Free };
    let starts = register::start_poses(model, &contour_px, fit.px_per_mm);
    let fits: Vec<Option<Registration>> = starts.iter().map(|&start| register::register(img, model, start, scale)).collect();
    let best = (0..fits.len())
        .filter(|&i| fits[i].is_some())
        .max_by(|&i, &j| {
            let score = |k: usize| fits[k].as_ref().map_or(0.0, Registration::score);
            score(i).total_cmp(&score(j))
        })
        .ok_or_else(|| VisionError::NoOutline { reason: "the frame model's outline could not be registered on the border".into() })?;
    // The start poses come in turns by 180° of one another (half the list apart).
    let first = fits[best].clone().expect("kept a registration");
    let turn = fits[(best + fits.len() / 2) % fits.len()].clone();
    let probes;
    let (kept, turn) = match fit.turn {
        TurnCheck::Either => (first, None),
        TurnCheck::Probes(p) => {
            let (kept, evidence) = register::resolve_turn(img, first, turn, Some(p)).map_err(|reason| VisionError::Ambiguous { reason })?;
            (kept, Some(evidence))
        }
        TurnCheck::Holes(holes) => {
            probes = HoleProbes::new(model, holes, first.pose.px_per_mm);
            let (kept, evidence) = register::resolve_turn(img, first, turn, Some(&probes)).map_err(|reason| VisionError::Ambiguous { reason })?;
            (kept, Some(evidence))
        }
    };
    if kept.score() < MIN_FRAME_SCORE {
        return Err(VisionError::NoOutline { reason: format!("the frame model's outline explains only {:.0} % of the edges (need {:.0} %)", 100.0 * kept.score(), 100.0 * MIN_FRAME_SCORE) });
    }
    let pose = kept.pose;
    let (lo, hi) = model.bounding_box_mm();
    let outline = Outline {
        center_px: pose.to_image([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0]),
        angle_deg: pose.axis_deg,
        length_px: (hi[0] - lo[0]) * pose.px_per_mm,
        width_px: (hi[1] - lo[1]) * pose.px_per_mm,
        perimeter_px: contours::polygon_perimeter(&contour_px),
        corners_px: model.corners_mm().map(|c| pose.to_image(c)),
        contour_px,
    };
    Ok((outline, FrameFit { registration: kept, turn }))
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

/// Fits the top rim of a circular hole around a first estimate: [`circle_edge_points`], then
/// [`fit_top_rim`], twice (the second pass re-centres the scan windows on the first fit). Returns
/// the circle and the RMS residual of the points it kept; `None` when too few points are left.
fn refit_circle(img: &GrayImage, first: fit::Circle) -> Option<(fit::Circle, f64)> {
    let mut circle = first;
    let mut rms = f64::INFINITY;
    for _ in 0..2 {
        (circle, rms) = fit_top_rim(&circle_edge_points(img, circle)?)?;
    }
    Some((circle, rms))
}

/// Smallest scatter of the edge points that [`fit_top_rim`] assumes, px.
const MIN_RIM_SIGMA_PX: f64 = 0.02;

/// At most this many starting points (evenly spread) of the three-point circles of
/// [`fit_top_rim`], for each of its two spreads.
const RIM_START_POINTS: usize = 24;

/// Edge points further than this many robust standard deviations from the circle are dropped.
const RIM_GATE: f64 = 2.5;

/// Geometric circle fit of a hole's edge points to its top rim, robust to a part of the rim that
/// is off. Off the optical axis a camera sees part of the inner wall of a through-hole on the side
/// away from the axis, inside the top rim, and the edge points there leave the rim (inwards where
/// a dim wall adds to the dark sums, either way where the wall's bottom rim lies within a pixel
/// of the top rim), while the rest of the rim is clean. So the first circle is the least median
/// of squares one among the circles through three points spread over half or two thirds of the
/// rim (which can all lie on its clean part; up to [`RIM_START_POINTS`] of each), the scatter σ comes from its median residual
/// (Rousseeuw's estimate), and the points within [`RIM_GATE`]·σ of the circle are fitted, then
/// those within that of the new fit (σ now from its RMS), until the kept set settles. (A wall lit as brightly as the
/// face would turn the dark region into a symmetric lens, whose far arc no fit of the image alone
/// can tell from the rim.) Returns the circle and the RMS residual of the kept points; `None`
/// when fewer than half the points (or [`MIN_CIRCLE_POINTS`]) are kept.
fn fit_top_rim(points: &[PointPx]) -> Option<(fit::Circle, f64)> {
    let n = points.len();
    if n < MIN_CIRCLE_POINTS {
        return None;
    }
    let residual = |c: &fit::Circle, p: &PointPx| (p[0] - c.center[0]).hypot(p[1] - c.center[1]) - c.radius;
    let (first, _) = fit::fit_circle(points)?;
    let mut around: Vec<PointPx> = points.to_vec();
    around.sort_by(|a, b| {
        let angle = |p: &PointPx| (p[1] - first.center[1]).atan2(p[0] - first.center[0]);
        angle(a).total_cmp(&angle(b))
    });
    let mut best: Option<(fit::Circle, f64)> = None;
    let mut absolute = Vec::with_capacity(n);
    for spread in [n / 4, n / 3] {
        for i in (0..n).step_by(n.div_ceil(RIM_START_POINTS)) {
            let Some(circle) = circle_through(around[i], around[(i + spread) % n], around[(i + 2 * spread) % n]) else { continue };
            absolute.clear();
            absolute.extend(points.iter().map(|p| residual(&circle, p).abs()));
            let median = contours::median(&mut absolute);
            if best.is_none_or(|(_, m)| median < m) {
                best = Some((circle, median));
            }
        }
    }
    let (mut circle, median) = best?;
    let mut sigma = 1.4826 * (1.0 + 5.0 / (n - 3) as f64) * median;
    let (mut kept, mut rms) = (0, f64::INFINITY);
    for _ in 0..10 {
        let gate = RIM_GATE * sigma.max(MIN_RIM_SIGMA_PX);
        let inliers: Vec<PointPx> = points.iter().copied().filter(|p| residual(&circle, p).abs() <= gate).collect();
        if inliers.len() < MIN_CIRCLE_POINTS.max(n / 2) {
            return None;
        }
        if inliers.len() == kept {
            break;
        }
        kept = inliers.len();
        (circle, rms) = fit::fit_circle(&inliers)?;
        // The RMS of a three-parameter fit underestimates the scatter by √((k − 3)/k).
        sigma = rms * (kept as f64 / (kept - 3) as f64).sqrt();
    }
    Some((circle, rms))
}

/// The circle through three points; `None` when they are (nearly) collinear.
fn circle_through(a: PointPx, b: PointPx, c: PointPx) -> Option<fit::Circle> {
    let (bx, by, cx, cy) = (b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    if d.abs() < 1e-9 {
        return None;
    }
    let (b2, c2) = (bx * bx + by * by, cx * cx + cy * cy);
    let (ux, uy) = ((cy * b2 - by * c2) / d, (bx * c2 - cx * b2) / d);
    Some(fit::Circle { center: [a[0] + ux, a[1] + uy], radius: ux.hypot(uy) })
}

/// Depth of the scan window inside a hole's predicted edge, px: enough for a focused edge's
/// transition, and short, so a dim wall seen inside the rim (see [`fit_top_rim`]) and the noise
/// of the dark pixels add little to the sums.
const HOLE_SCAN_INWARD: i64 = 2;

/// Fewest area-summed edge points [`circle_edge_points`] returns.
const MIN_CIRCLE_POINTS: usize = 12;

/// Sub-pixel edge points of a dark circular hole in a bright face near `circle`, by area summation
/// as in [`side_edge_points`]: each pixel column crossing the top or bottom arc (and each row
/// crossing the left or right arc, where the edge is steeper than 45°) sums the dark fraction
/// `(bright − I)/(bright − dark)` over a window from [`SCAN_HALF`] px outside to
/// [`HOLE_SCAN_INWARD`] px inside the predicted edge (cut at the hole's centre line), which puts the edge at that column's centre exactly for a straight
/// anti-aliased edge, whatever its sub-pixel phase. The levels are the hole's own: the median
/// inside `radius − 2` px and in the ring 5–7 px beyond the edge. `None` when fewer than
/// [`MIN_CIRCLE_POINTS`] points fit in the image or there is no contrast.
fn circle_edge_points(img: &GrayImage, circle: fit::Circle) -> Option<Vec<PointPx>> {
    let ([cu, cv], r) = (circle.center, circle.radius);
    let (w, h) = (img.width() as i64, img.height() as i64);
    let raw = img.as_raw();
    let (mut dark, mut bright) = (Vec::new(), Vec::new());
    let reach = (r + SCAN_HALF as f64 + 4.0).ceil() as i64;
    for v in (cv.round() as i64 - reach).max(0)..=(cv.round() as i64 + reach).min(h - 1) {
        for u in (cu.round() as i64 - reach).max(0)..=(cu.round() as i64 + reach).min(w - 1) {
            let d = (u as f64 - cu).hypot(v as f64 - cv);
            let value = raw[(v * w + u) as usize] as f64;
            if d <= r - 2.0 {
                dark.push(value);
            } else if (r + 5.0..=r + 7.0).contains(&d) {
                bright.push(value);
            }
        }
    }
    if dark.is_empty() || bright.is_empty() {
        return None;
    }
    let (dark, bright) = (contours::median(&mut dark), contours::median(&mut bright));
    if bright - dark < 1.0 {
        return None;
    }
    let mut points = Vec::new();
    let half_chord = r / std::f64::consts::SQRT_2;
    // Axis 0: columns (s = u, q = v) for the top and bottom arcs; axis 1: rows for the sides.
    for axis in 0..2 {
        let (cs, cq, len_s, len_q) = if axis == 0 { (cu, cv, w, h) } else { (cv, cu, h, w) };
        let at = |s: i64, q: i64| raw[(if axis == 0 { q * w + s } else { s * w + q }) as usize] as f64;
        let centre_line = cq.round() as i64;
        for s in (cs - half_chord).ceil() as i64..=(cs + half_chord).floor() as i64 {
            if s < 0 || s >= len_s {
                continue;
            }
            let depth = (r * r - (s as f64 - cs).powi(2)).max(0.0).sqrt();
            for sign in [-1.0, 1.0] {
                // Window from SCAN_HALF px outside the predicted edge's pixel to HOLE_SCAN_INWARD
                // px inside it, cut at the centre line (the other arc's edge lies beyond it).
                let edge_pixel = (cq + sign * depth).round() as i64;
                let (first, last) = if sign < 0.0 {
                    (edge_pixel - SCAN_HALF, (edge_pixel + HOLE_SCAN_INWARD).min(centre_line))
                } else {
                    ((edge_pixel - HOLE_SCAN_INWARD).max(centre_line), edge_pixel + SCAN_HALF)
                };
                if first < 0 || last >= len_q {
                    continue;
                }
                let covered: f64 = (first..=last).map(|q| (bright - at(s, q)) / (bright - dark)).sum();
                let edge = if sign < 0.0 { last as f64 + 0.5 - covered } else { first as f64 - 0.5 + covered };
                points.push(if axis == 0 { [s as f64, edge] } else { [edge, s as f64] });
            }
        }
    }
    (points.len() >= MIN_CIRCLE_POINTS).then_some(points)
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
    // A border that a circle roughly fits is measured again: area-summed edge points around the
    // first circle, fitted as the outer envelope of what is seen through the hole (see
    // `fit_top_rim`).
    let fitted = fit::fit_circle(&polygon).map(|(c, rms)| if rms <= 2.0 * params.circle_rms_max_px { refit_circle(img, c).unwrap_or((c, rms)) } else { (c, rms) });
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn top_rim_fit_drops_edge_points_pulled_inwards_by_a_visible_wall() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let (center, radius) = ([40.3, 27.8], 6.0);
        // 48 points with 0.04 px noise; over a quarter of the rim (the side away from the axis,
        // where the wall's bottom rim lies within a pixel of the top rim) they are 0.35–0.5 px off,
        // mostly inwards.
        let points: Vec<PointPx> = (0..48)
            .map(|k| {
                let a = k as f64 / 48.0 * std::f64::consts::TAU;
                let off_rim = if a.cos() < -0.7 { if k % 3 == 0 { 0.35 } else { -0.5 + 0.1 * (k % 2) as f64 } } else { 0.0 };
                let r = radius + off_rim + rng.random_range(-0.07..0.07);
                [center[0] + r * a.cos(), center[1] + r * a.sin()]
            })
            .collect();
        let off = |c: &fit::Circle| (c.center[0] - center[0]).hypot(c.center[1] - center[1]);
        let (plain, _) = fit::fit_circle(&points).unwrap();
        let (rim, rms) = fit_top_rim(&points).unwrap();
        assert!(off(&plain) > 0.05, "the wall biases a plain fit: {}", off(&plain));
        assert!(off(&rim) < 0.02 && (rim.radius - radius).abs() < 0.02 && rms < 0.05, "rim fit {rim:?} ({} px off), rms {rms}", off(&rim));
    }
}
