//! Online location of the frame (seed 000 §4.3, issue 11): an edge template of the frame model's
//! outline, searched by a truncated-chamfer (partial directed Hausdorff) score over (u, v, θ)
//! coarse-to-fine on a pyramid of distance maps, then the model's outline registered onto the
//! image's sub-pixel edges from the best pose ([`super::register`]), its turn by 180° registered
//! too and told apart by the outline or the holes the offline stage measured. [`locate_outline`]
//! finds the same pose from the segmented outline instead of the search. Image coordinates: pixel
//! (0, 0) is the centre of the top-left pixel, u right, v down.
//!
//! The accept rule: the mark point p4 in the image, enough of the outline in view, the outline
//! explaining the edges ([`LocateParams::min_score`]), the pose pinned down by what is in view
//! (the fit's standard errors), no second pose of the search nearly as good, and the turn told.
//! Anything else is [`VisionError::NotFound`] (its reason says "ambiguous" where two poses or
//! the two turns fit alike), never a guess.
//!
//! # Template file (JSON)
//!
//! ```json
//! { "mm_per_px": 0.245, "extent_px": 1000.0,
//!   "outline_mm": [[-70.0, -34.0], [70.0, -34.0], [70.0, 34.0], [-70.0, 34.0]],
//!   "holes_mm": [[[30.0, -5.0], [40.0, -5.0], [40.0, 5.0], [30.0, 5.0]]] }
//! ```
//! `outline_mm` is the frame model's outline and `holes_mm` the holes as the offline stage measured
//! them, frame-local mm (origin and axes of the frame model, y up); `mm_per_px` is the online
//! pixel size the template is scaled to, `extent_px` how far from the mark point p4 (the
//! bounding rectangle's corner at (max x, min y)) the search's points reach, online px.

use std::path::Path;

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::edges::{self, CannyParams};
use super::offline::{self, ModelFit, OfflineParams, OfflineResult, TurnCheck};
use super::register::{self, FramePose, HoleProbes, OutlineModel, Registration, Scale, TurnEvidence};
use super::{PointPx, VisionError};
use crate::geom::{P2, Polygon};

/// An edge template of a frame model for the online camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TemplateFile", into = "TemplateFile")]
pub struct Template {
    /// Online pixel size the template is scaled to, mm/px.
    pub mm_per_px: f64,
    extent_px: f64,
    outline: OutlineModel,
    holes_mm: Vec<Polygon>,
    probes: HoleProbes,
    /// The search's points: the outline once per online pixel within `extent_px` of p4, relative
    /// to p4 in image axes with the frame's +x axis along +u.
    points: Vec<PointPx>,
}

/// A template as stored.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct TemplateFile {
    mm_per_px: f64,
    extent_px: f64,
    outline_mm: Vec<[f64; 2]>,
    #[serde(default)]
    holes_mm: Vec<Vec<[f64; 2]>>,
}

impl TryFrom<TemplateFile> for Template {
    type Error = VisionError;
    fn try_from(f: TemplateFile) -> Result<Self, VisionError> {
        let polygon = |pts: &[[f64; 2]]| Polygon::new(pts.iter().map(|p| P2::new(p[0], p[1])).collect());
        let outline = OutlineModel::new(&polygon(&f.outline_mm))?;
        Template::new(outline, f.holes_mm.iter().map(|h| polygon(h)).collect(), f.mm_per_px, f.extent_px)
    }
}

impl From<Template> for TemplateFile {
    fn from(t: Template) -> Self {
        TemplateFile {
            mm_per_px: t.mm_per_px,
            extent_px: t.extent_px,
            outline_mm: t.outline.points_mm().to_vec(),
            holes_mm: t.holes_mm.iter().map(|h| h.points.iter().map(|p| [p.x, p.y]).collect()).collect(),
        }
    }
}

/// Fewest search points a template needs.
const MIN_TEMPLATE_POINTS: usize = 20;

/// Longest outline a template takes, online px: a frame that fills a 4K-wide view is about
/// 15,000 px around; far longer is a unit error or a hostile file (the search samples the
/// outline once per pixel).
const MAX_TEMPLATE_PERIMETER_PX: f64 = 1e5;

impl Template {
    /// A template of the outline `outline` with the holes `holes_mm` (frame-local mm, as
    /// measured offline) at `online_mm_per_px`, its search reaching `extent_px` (online px) from
    /// the mark point.
    pub fn new(outline: OutlineModel, holes_mm: Vec<Polygon>, online_mm_per_px: f64, extent_px: f64) -> Result<Self, VisionError> {
        for (name, value) in [("online_mm_per_px", online_mm_per_px), ("extent_px", extent_px)] {
            if !(value > 0.0 && !value.is_nan()) {
                return Err(VisionError::BadParameter { name, value: value.to_string(), expected: "a positive number" });
            }
        }
        if holes_mm.iter().flat_map(|h| &h.points).any(|p| !(p.x.is_finite() && p.y.is_finite())) {
            return Err(VisionError::BadParameter { name: "holes_mm", value: "a non-finite coordinate".into(), expected: "finite hole coordinates" });
        }
        let k = 1.0 / online_mm_per_px;
        let ring = outline.points_mm();
        let perimeter_px = k * (0..ring.len()).map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            (b[0] - a[0]).hypot(b[1] - a[1])
        }).sum::<f64>();
        if !(perimeter_px <= MAX_TEMPLATE_PERIMETER_PX) {
            return Err(VisionError::BadParameter { name: "outline_mm", value: format!("an outline {perimeter_px:e} px around"), expected: "an outline at most 1e5 online px around (a frame's, in mm at the online pixel size); this one reaches beyond" });
        }
        // Holes lie inside the frame; one far outside (beyond the outline's own size again) is not
        // a measurement, and would make the hole probes' grids unbounded.
        let (lo, hi) = (outline.corners_mm()[0], outline.corners_mm()[2]);
        let margin = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        if holes_mm.iter().flat_map(|h| &h.points).any(|p| p.x < lo[0] - margin || p.x > hi[0] + margin || p.y < lo[1] - margin || p.y > hi[1] + margin) {
            return Err(VisionError::BadParameter { name: "holes_mm", value: "a hole vertex far outside the outline".into(), expected: "holes inside the frame's outline" });
        }
        let mark = outline.corners_mm()[3];
        let square = FramePose { origin_px: [0.0, 0.0], axis_deg: 0.0, px_per_mm: k };
        let origin = square.to_image(mark);
        let mut points: Vec<PointPx> = Vec::new();
        for p in outline.points_mm().iter().chain(std::iter::once(&outline.points_mm()[0])).collect::<Vec<_>>().windows(2) {
            let (a, b) = (square.to_image(*p[0]), square.to_image(*p[1]));
            let steps = ((b[0] - a[0]).hypot(b[1] - a[1])).ceil().max(1.0) as usize;
            for i in 0..steps {
                let t = i as f64 / steps as f64;
                let q = [a[0] + t * (b[0] - a[0]) - origin[0], a[1] + t * (b[1] - a[1]) - origin[1]];
                let far_enough = points.last().is_none_or(|l: &PointPx| (l[0] - q[0]).hypot(l[1] - q[1]) >= 1.0);
                if q[0].hypot(q[1]) <= extent_px && far_enough {
                    points.push(q);
                }
            }
        }
        if points.len() < MIN_TEMPLATE_POINTS {
            return Err(VisionError::BadParameter { name: "extent_px", value: extent_px.to_string(), expected: "an extent that takes in part of the outline" });
        }
        let probes = HoleProbes::new(&outline, &holes_mm, k);
        Ok(Self { mm_per_px: online_mm_per_px, extent_px, outline, holes_mm, probes, points })
    }

    /// The template of a frame measured offline: the model's outline `outline` and the holes of
    /// `offline` (whose model was registered) carried into the model's axes by its pose.
    pub fn from_offline(offline: &OfflineResult, outline: &OutlineModel, online_mm_per_px: f64, extent_px: f64) -> Result<Self, VisionError> {
        let fit = offline.frame.as_ref().ok_or(VisionError::BadParameter { name: "offline", value: "a measurement without a frame model".into(), expected: "an analyze_frame result" })?;
        let pose = fit.pose();
        let holes = offline
            .holes
            .iter()
            .map(|h| Polygon::new(h.contour_px.iter().map(|&q| {
                let p = pose.to_model(q);
                P2::new(p[0], p[1])
            }).collect()))
            .collect();
        Template::new(outline.clone(), holes, online_mm_per_px, extent_px)
    }

    /// The frame model's outline.
    pub fn outline(&self) -> &OutlineModel {
        &self.outline
    }

    /// The holes as measured offline, frame-local mm.
    pub fn holes_mm(&self) -> &[Polygon] {
        &self.holes_mm
    }

    /// The probes of the holes at the online scale.
    pub fn probes(&self) -> &HoleProbes {
        &self.probes
    }

    /// The search's points: the outline about once per online pixel within the extent of p4,
    /// relative to p4 in image axes with the frame's +x axis along +u, px.
    pub fn points(&self) -> &[PointPx] {
        &self.points
    }

    /// The online scale, px/mm.
    pub fn px_per_mm(&self) -> f64 {
        1.0 / self.mm_per_px
    }

    /// Reads a template from a JSON file (format in the module documentation).
    pub fn load(path: &Path) -> Result<Self, VisionError> {
        let bad = |reason: String| VisionError::BadTemplate { path: path.to_path_buf(), reason };
        let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read: {e}")))?;
        serde_json::from_str(&text).map_err(|e| bad(format!("not a template: {e}")))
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
    /// Least fraction of the measured outline samples in view whose edge lies on the registered
    /// outline ([`Registration::score`]). An occluded stretch costs its share and the samples
    /// beside it (a dark block over 80 px of one side leaves 0.78); a wrong pose leaves far less.
    pub min_score: f64,
    /// Fewest outline samples (about one per pixel) that must be in view.
    pub min_points_in_view: usize,
    /// Largest standard error of the mark point from the fit, px (0.04: the 0.1 px acceptance at
    /// 2.5 σ; an 80 px occluded stretch of one side leaves 0.032).
    pub max_mark_sd_px: f64,
    /// Largest standard error of θ from the fit, degrees.
    pub max_theta_sd_deg: f64,
    /// Edge detection.
    pub canny: CannyParams,
}

impl Default for LocateParams {
    fn default() -> Self {
        Self { angle_range_deg: 20.0, min_score: 0.7, min_points_in_view: 60, max_mark_sd_px: 0.04, max_theta_sd_deg: 0.015, canny: CannyParams::default() }
    }
}

/// Where the frame is in the online image.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Location {
    /// The frame's pose: its model's origin and +x axis in the image.
    pub pose: FramePose,
    /// The mark point p4 [u, v], px: the image of the model's bounding-rectangle corner at
    /// (max x, min y).
    pub mark_px: PointPx,
    /// The frame angle θ of eq. 7: the direction of the model's +x axis (p1 → p4) against +u,
    /// degrees in (−180, 180], positive clockwise on screen.
    pub theta_deg: f64,
    /// Fraction of the measured outline samples in view whose edge lies on the registered
    /// outline.
    pub score: f64,
    /// Directed Hausdorff distance from the in-view search points to the image edges at the
    /// search's pose, px (the outline locate has none: 0).
    pub hausdorff_px: f64,
    /// Outline samples in view at the found pose.
    pub points_in_view: usize,
    /// RMS distance of the matched edges from the registered outline, px.
    pub rms_px: f64,
    /// What told the pose from its turn by 180°.
    pub turn: TurnEvidence,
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

/// A pyramid level's distances for the exhaustive search of the top level: in a frame as wide
/// as the template's points reach on each side, each pixel in view holds 2^10 + its capped
/// distance and each pixel of the frame 0, so that one sum of these words over the template's
/// points gives, at once, the number of points in view (the high 6 bits) and the sum of their
/// distances (the low 10 bits). The sums for every position of the level are sums of whole
/// shifted slices of the padded level, one per point, without a bounds test.
struct PaddedLevel {
    width: usize,
    height: usize,
    /// Row stride of `words`, and of the sums of [`PaddedLevel::costs`].
    stride: usize,
    /// Index of the level's pixel (0, 0) in `words`.
    origin: usize,
    cap: u16,
    words: Vec<u16>,
}

/// Where the count of points in view starts in a [`PaddedLevel`] word, bits.
const COUNT_SHIFT: u32 = 10;

impl PaddedLevel {
    /// The level `map` with its distances capped at `cap`, padded for the point offsets
    /// `offsets` (of every angle the search tries).
    fn new<'a>(map: &DistanceMap, cap: u16, offsets: impl Iterator<Item = &'a [i32; 2]>) -> Self {
        let (mut lo, mut hi) = ([0i32; 2], [0i32; 2]);
        for q in offsets {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let (left, top) = ((-lo[0]) as usize, (-lo[1]) as usize);
        let stride = left + map.width + hi[0] as usize;
        let rows = top + map.height + hi[1] as usize;
        let mut words = vec![0u16; stride * rows];
        for y in 0..map.height {
            let from = &map.thirds[(y + 1) * map.stride + 1..][..map.width];
            let at = (y + top) * stride + left;
            for (w, &d) in words[at..at + map.width].iter_mut().zip(from) {
                *w = (1 << COUNT_SHIFT) | d.min(cap);
            }
        }
        Self { width: map.width, height: map.height, stride, origin: top * stride + left, cap, words }
    }

    /// For the template `offsets` (within those the level was padded for) placed at every pixel
    /// of the level: the packed sums, at index y × stride + x for the pixel (x, y) (the indices
    /// between the rows are padding).
    fn costs(&self, offsets: &[[i32; 2]], sums: &mut Vec<u16>) {
        assert!(offsets.len() < 1 << (16 - COUNT_SHIFT) && offsets.len() * (self.cap as usize) < 1 << COUNT_SHIFT, "the packed sums fit in 16 bits");
        let len = (self.height - 1) * self.stride + self.width;
        sums.clear();
        sums.resize(len, 0);
        for q in offsets {
            let at = (self.origin as isize + q[1] as isize * self.stride as isize + q[0] as isize) as usize;
            for (s, &w) in sums.iter_mut().zip(&self.words[at..at + len]) {
                *s += w;
            }
        }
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

/// Side of the fine search's square of positions, px.
const FINE_SIDE: usize = 2 * FINE_REACH_PX as usize + 1;

/// The chamfer sums of the template points, given as rounded offsets, placed at every pixel of
/// the square of side [`FINE_SIDE`] centred on (x, y): per position (row-major, from the
/// top-left) the sum of the distances (thirds of a px, each capped at `cap`) of the points in
/// view, and their number. Point by point over its square of distances, which lie in a few
/// neighbouring rows of the map.
fn patch_costs(map: &DistanceMap, offsets: &[[i32; 2]], x: i32, y: i32, cap: u16) -> ([u32; FINE_SIDE * FINE_SIDE], [u32; FINE_SIDE * FINE_SIDE]) {
    let (mut sums, mut counts) = ([0u32; FINE_SIDE * FINE_SIDE], [0u32; FINE_SIDE * FINE_SIDE]);
    let r = FINE_REACH_PX;
    for q in offsets {
        let (cx, cy) = (x + q[0], y + q[1]);
        let inside = cx - r >= 0 && cy - r >= 0 && cx + r < map.width as i32 && cy + r < map.height as i32;
        for (row, (s, n)) in sums.chunks_exact_mut(FINE_SIDE).zip(counts.chunks_exact_mut(FINE_SIDE)).enumerate() {
            let py = cy - r + row as i32;
            if inside {
                let at = (py as usize + 1) * map.stride + (cx - r) as usize + 1;
                for ((s, n), &d) in s.iter_mut().zip(n.iter_mut()).zip(&map.thirds[at..at + FINE_SIDE]) {
                    *s += d.min(cap) as u32;
                    *n += 1;
                }
            } else {
                for (col, (s, n)) in s.iter_mut().zip(n.iter_mut()).enumerate() {
                    if let Some(d) = map.at_pixel(cx - r + col as i32, py) {
                        *s += d.min(cap) as u32;
                        *n += 1;
                    }
                }
            }
        }
    }
    (sums, counts)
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

/// The search keeps a second pose only where its chamfer cost is within this factor of the best;
/// registered, it makes the location ambiguous when it lies elsewhere and scores nearly as well.
const SECOND_COST_RATIO: f64 = 1.5;
/// A second registered pose this much below the best's score does not make it ambiguous.
const SECOND_SCORE_MARGIN: f64 = 0.05;

/// Finds the frame in an online image: the template's search, the outline registered from its
/// best pose, the turn by 180° told, and the accept rule (module documentation). Returns
/// [`VisionError::NotFound`] when any of it fails.
pub fn locate(img: &GrayImage, template: &Template, params: &LocateParams) -> Result<Location, VisionError> {
    super::require_size(img, 32, 32)?;
    if !(params.angle_range_deg >= 0.0 && params.angle_range_deg <= 180.0) {
        return Err(VisionError::BadParameter { name: "angle_range_deg", value: params.angle_range_deg.to_string(), expected: "0..=180" });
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
    let candidates = search(&maps, &template.points, params);
    let Some(&best) = candidates.first() else {
        return Err(not_found(0.0, "no pose puts enough template edge in view near image edges".into()));
    };
    // Directed Hausdorff distance of the search points at the search's integer pose.
    let (c, s) = (best.theta.cos(), best.theta.sin());
    let hausdorff_px = template
        .points
        .iter()
        .filter_map(|p| maps[0].at(best.u + c * p[0] - s * p[1], best.v + s * p[0] + c * p[1]))
        .map(|d| d as f64 / 3.0)
        .fold(0.0, f64::max);

    let k = template.px_per_mm();
    let mark_mm = template.outline.corners_mm()[3];
    let start = |c: &Candidate| {
        let square = FramePose { origin_px: [0.0, 0.0], axis_deg: c.theta.to_degrees(), px_per_mm: k };
        let at = square.to_image(mark_mm);
        FramePose { origin_px: [c.u - at[0], c.v - at[1]], ..square }
    };
    let outline = &template.outline;
    let first = register::register(img, outline, start(&best), Scale::Held).ok_or_else(|| not_found(0.0, "the outline could not be registered at the search's pose".into()))?;
    if first.score() < params.min_score {
        return Err(not_found(first.score(), "the outline does not match the image's edges".into()));
    }
    let first_mark = first.pose.to_image(mark_mm);
    for other in candidates.iter().skip(1).filter(|c| c.cost <= SECOND_COST_RATIO * best.cost) {
        let elsewhere = |pose: &FramePose| {
            let m = pose.to_image(mark_mm);
            (m[0] - first_mark[0]).hypot(m[1] - first_mark[1]) > 2.0 || (pose.axis_deg - first.pose.axis_deg).abs() > 0.5
        };
        if !elsewhere(&start(other)) {
            continue;
        }
        if let Some(second) = register::register(img, outline, start(other), Scale::Held)
            && elsewhere(&second.pose)
            && second.score() >= first.score() - SECOND_SCORE_MARGIN
        {
            return Err(not_found(first.score(), format!("ambiguous: two poses fit the outline, θ {:.2}° (score {:.3}) and θ {:.2}° (score {:.3})", first.pose.axis_deg, first.score(), second.pose.axis_deg, second.score())));
        }
    }
    let turn = register::register(img, outline, first.pose.turned(outline.centroid_mm()), Scale::Held);
    let score = first.score();
    let (kept, evidence) = register::resolve_turn(img, first, turn, Some(&template.probes)).map_err(|reason| not_found(score, format!("ambiguous: {reason}")))?;
    accept(img, template, &kept, evidence, hausdorff_px, params)
}

/// Finds the frame in an online image from its segmented outline, as the offline stage measures
/// it ([`offline::analyze_frame`] at the template's scale, the turn told by its holes), with the
/// accept rule of [`locate`]. Needs the whole frame in view.
pub fn locate_outline(img: &GrayImage, template: &Template, params: &LocateParams) -> Result<Location, VisionError> {
    let fit = ModelFit { model: &template.outline, px_per_mm: Some(template.px_per_mm()), turn: TurnCheck::Probes(&template.probes) };
    let result = offline::locate_frame(img, &fit, &OfflineParams::default()).map_err(|e| match e {
        VisionError::Ambiguous { reason } => VisionError::NotFound { score: 0.0, min_score: params.min_score, reason: format!("ambiguous: {reason}") },
        other => other,
    })?;
    let frame = result.frame.expect("a registered frame");
    let turn = frame.turn.expect("the turn was told");
    accept(img, template, &frame.registration, turn, 0.0, params)
}

/// The accept rule shared by [`locate`] and [`locate_outline`].
fn accept(img: &GrayImage, template: &Template, reg: &Registration, turn: TurnEvidence, hausdorff_px: f64, params: &LocateParams) -> Result<Location, VisionError> {
    let not_found = |reason: String| VisionError::NotFound { score: reg.score(), min_score: params.min_score, reason };
    if reg.in_view < params.min_points_in_view {
        return Err(not_found(format!("only {} outline points in view (need {})", reg.in_view, params.min_points_in_view)));
    }
    if reg.score() < params.min_score {
        return Err(not_found("the outline does not match the image's edges".into()));
    }
    let mark_mm = template.outline.corners_mm()[3];
    let mark_px = reg.pose.to_image(mark_mm);
    let (w, h) = (img.width() as f64, img.height() as f64);
    if !(mark_px[0] >= 0.0 && mark_px[1] >= 0.0 && mark_px[0] <= w - 1.0 && mark_px[1] <= h - 1.0) {
        return Err(not_found(format!("the mark point ({:.1}, {:.1}) lies outside the image", mark_px[0], mark_px[1])));
    }
    let (mark_sd, theta_sd) = (reg.sd_px_at(mark_mm), reg.axis_sd_deg());
    if !(mark_sd <= params.max_mark_sd_px && theta_sd <= params.max_theta_sd_deg) {
        return Err(not_found(format!("too little of the outline is in view to pin the pose down (mark ±{mark_sd:.3} px, θ ±{theta_sd:.4}°)")));
    }
    Ok(Location { pose: reg.pose, mark_px, theta_deg: reg.pose.axis_deg, score: reg.score(), hausdorff_px, points_in_view: reg.in_view, rms_px: reg.rms_px, turn })
}

/// The template's search: exhaustive over the top pyramid level (the mark anywhere in view, θ
/// within the range), the three best distinct seeds refined level by level. Returns the refined
/// candidates, best first.
fn search(maps: &[DistanceMap], points: &[PointPx], params: &LocateParams) -> Vec<Candidate> {
    let top = maps.len() - 1;
    let factor = (1 << top) as f64;
    let top_points = thinned(points, 48);
    let extent = points.iter().map(|p| p[0].hypot(p[1])).fold(1.0, f64::max);
    let range = params.angle_range_deg.to_radians();
    let angle_step = (2.0 * factor / extent).clamp(0.2f64.to_radians(), 3f64.to_radians());
    let n_angles = (2.0 * range / angle_step).ceil() as usize + 1;
    let min_top = (params.min_points_in_view * top_points.len() / points.len()).max(6);
    let mut candidates: Vec<Candidate> = Vec::new();
    // Distances in thirds of a level pixel: each point counts at most 4 px, and a pose whose
    // mean reaches 2 px cannot be the frame.
    let (cap, bound) = (12u16, 6.0);
    let angles: Vec<(f64, Vec<[i32; 2]>)> = (0..n_angles)
        .map(|k| {
            let theta = -range + k as f64 * (2.0 * range / (n_angles - 1).max(1) as f64);
            (theta, rotated_offsets(&top_points, theta, 1.0 / factor))
        })
        .collect();
    let padded = PaddedLevel::new(&maps[top], cap, angles.iter().flat_map(|(_, o)| o));
    let mut sums = Vec::new();
    for (theta, offsets) in &angles {
        padded.costs(offsets, &mut sums);
        for y in 0..maps[top].height {
            for (x, &packed) in sums[y * padded.stride..][..maps[top].width].iter().enumerate() {
                let (n, sum) = ((packed >> COUNT_SHIFT) as usize, packed & ((1 << COUNT_SHIFT) - 1));
                // The mean distance of the points in view, thirds of a level pixel.
                let mean = sum as f64 / n.max(1) as f64;
                if n >= min_top && mean <= bound {
                    candidates.push(Candidate { u: x as f64, v: y as f64, theta: *theta, cost: mean });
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

    // Fine: local search on each finer level around each seed, ±FINE_REACH_PX and ±2 halved
    // angle steps.
    let fine_points = thinned(points, 160);
    let min_in_view = (params.min_points_in_view * fine_points.len() / points.len()).max(6);
    let mut refined = Vec::with_capacity(seeds.len());
    for seed in seeds {
        let mut c = seed;
        let mut step = angle_step;
        for level in (0..top).rev() {
            let f = (1 << level) as f64;
            step /= 2.0;
            let (u0, v0, t0) = (c.u * 2.0, c.v * 2.0, c.theta);
            c.cost = f64::INFINITY;
            for da in -2..=2 {
                let theta = t0 + da as f64 * step;
                let offsets = rotated_offsets(&fine_points, theta, 1.0 / f);
                let (sums, counts) = patch_costs(&maps[level], &offsets, u0 as i32, v0 as i32, cap);
                for (i, (&sum, &n)) in sums.iter().zip(&counts).enumerate() {
                    let (dx, dy) = ((i % FINE_SIDE) as i32 - FINE_REACH_PX, (i / FINE_SIDE) as i32 - FINE_REACH_PX);
                    let cost = sum as f64 / (n as usize).max(1) as f64;
                    if n as usize >= min_in_view && cost <= bound && cost < c.cost {
                        c = Candidate { u: u0 + dx as f64, v: v0 + dy as f64, theta, cost };
                    }
                }
            }
            if !c.cost.is_finite() {
                break;
            }
        }
        if c.cost.is_finite() {
            refined.push(c);
        }
    }
    refined.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    refined
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The sum of the capped distances of the points in view at pixel (x, y), and their number,
    /// one lookup per point.
    fn brute_force_sums(map: &DistanceMap, offsets: &[[i32; 2]], x: i32, y: i32, cap: u16) -> (u32, u32) {
        offsets.iter().filter_map(|q| map.at_pixel(x + q[0], y + q[1])).fold((0, 0), |(s, n), d| (s + d.min(cap) as u32, n + 1))
    }

    #[test]
    fn search_sums_match_one_lookup_per_point_also_where_points_leave_the_view() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        for _ in 0..20 {
            let (w, h) = (rng.random_range(8..60usize), rng.random_range(8..50usize));
            let edges: Vec<bool> = (0..w * h).map(|_| rng.random_bool(0.05)).collect();
            let map = DistanceMap::new(&edges, w, h);
            let offsets: Vec<[i32; 2]> = (0..rng.random_range(1..48)).map(|_| [rng.random_range(-70..30), rng.random_range(-20..70)]).collect();
            let padded = PaddedLevel::new(&map, 12, offsets.iter());
            let mut sums = Vec::new();
            padded.costs(&offsets, &mut sums);
            for y in 0..h {
                for x in 0..w {
                    let packed = sums[y * padded.stride + x];
                    let (s, n) = brute_force_sums(&map, &offsets, x as i32, y as i32, 12);
                    assert_eq!(((packed >> COUNT_SHIFT) as u32, (packed & ((1 << COUNT_SHIFT) - 1)) as u32), (n, s), "({x}, {y}) in {w}x{h}");
                }
            }
            let (cx, cy) = (rng.random_range(-3..w as i32 + 3), rng.random_range(-3..h as i32 + 3));
            let (patch_sums, patch_counts) = patch_costs(&map, &offsets, cx, cy, 12);
            for i in 0..FINE_SIDE * FINE_SIDE {
                let (dx, dy) = ((i % FINE_SIDE) as i32 - FINE_REACH_PX, (i / FINE_SIDE) as i32 - FINE_REACH_PX);
                assert_eq!((patch_sums[i], patch_counts[i]), brute_force_sums(&map, &offsets, cx + dx, cy + dy, 12), "patch at ({cx}, {cy}) + ({dx}, {dy})");
            }
        }
    }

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
