//! Seed 002's pipeline from the two images to the two 3D grasp points: the object segmented in
//! each view by change detection against the empty scene (§2.2), its silhouette traced and
//! refined to the sub-pixel edge, the two silhouettes matched by dynamic programming on their
//! centroidal profiles (§3.1, with the similarity check), the object classed from a rough
//! triangulation (§2.1: lying, standing, spherical), the 2D grasp found on the left silhouette
//! from its skeleton (§2.3), its points carried to the right view by the profiles'
//! correspondence and moved from there onto the nearest crossing of the right silhouette with
//! the point's epipolar line (the paper keeps the profiles' correspondence, whose errors it finds
//! "at the limit of what can be tolerated"; the calibrated head makes the line available), and
//! both triangulated by the paper's planar model (eqs. 1–7) and by the
//! calibrated cameras ([`crate::vision::triangulate`]).
//!
//! Pipeline: it reads the images, its own stereo calibration, the head's encoder angles and the
//! nominal spec only.

use image::GrayImage;
use nalgebra::{Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::calib::StereoCalibration;
use crate::grasp::two_finger::{find_grasp, Grasp2d, GraspSearch, ObjectClass};
use crate::vision::change::{segment_placed, Placed, Region, SegmentParams};
use crate::vision::contour_match::{centroidal_profile, match_profiles, Profile};
use crate::vision::contours::{border_levels, find_contours, polygon_area, refine_border};
use crate::vision::skeleton::{skeleton_segments, thin, Segment};
use crate::vision::triangulate::{triangulate_general, PlanarHead};
use crate::vision::{PointPx, VisionError};

/// Tuning of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StereoGraspParams {
    /// Segmentation by change detection.
    pub segment: SegmentParams,
    /// Samples of each centroidal profile at most (about one per pixel of contour below this).
    pub max_profile_samples: usize,
    /// Band of the dynamic programme around the best cyclic shift, samples.
    pub match_band: usize,
    /// Profiles further apart than this are refused (the views differ too much).
    pub max_profile_distance: f64,
    /// The gripper's usable opening, m (smallest, largest).
    pub opening_m: [f64; 2],
    /// Stop the grasp search at this stability.
    pub stability_threshold: f64,
    /// A silhouette whose profile's radii stay within this ratio (max / min) is spherical.
    pub spherical_ratio: f64,
    /// An object whose triangulated height exceeds this fraction of its width stands.
    pub standing_ratio: f64,
    /// How far from the profiles' correspondence the right grasp point may move to meet its
    /// epipolar line, px.
    pub epipolar_reach_px: f64,
}

impl Default for StereoGraspParams {
    fn default() -> Self {
        Self {
            segment: SegmentParams::default(),
            max_profile_samples: 720,
            match_band: 24,
            max_profile_distance: 0.2,
            opening_m: [0.004, 0.085],
            stability_threshold: 0.85,
            spherical_ratio: 1.12,
            standing_ratio: 0.9,
            epipolar_reach_px: 25.0,
        }
    }
}

/// Why no grasp came out.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
pub enum StereoGraspError {
    /// No object segmented, or no usable silhouette, in one view.
    #[error("no contour in the {side} image")]
    NoContour {
        /// "left" or "right".
        side: &'static str,
    },
    /// The two silhouettes' profiles differ too much (§3.1's check).
    #[error("the views' profiles do not match (distance {distance:.3})")]
    NoMatch {
        /// The profiles' distance.
        distance: f64,
    },
    /// No cut of the skeleton fits the gripper.
    #[error("no grasp on the silhouette")]
    NoGrasp,
    /// A grasp point did not triangulate.
    #[error("a grasp point does not triangulate")]
    Triangulation,
    /// An image operation failed.
    #[error("{0}")]
    Vision(String),
}

impl From<VisionError> for StereoGraspError {
    fn from(e: VisionError) -> Self {
        StereoGraspError::Vision(e.to_string())
    }
}

/// One view's silhouette.
#[derive(Debug, Clone)]
pub struct Silhouette {
    /// The segmented object.
    pub placed: Placed,
    /// Its outer border, refined to the sub-pixel edge, image px.
    pub contour: Vec<PointPx>,
    /// Its centroidal profile.
    pub profile: Profile,
}

/// The pipeline's result.
#[derive(Debug, Clone)]
pub struct StereoGrasp {
    /// The class decided from the rough triangulation.
    pub class: ObjectClass,
    /// The rough distance to the object (its silhouettes' centroids triangulated), m.
    pub rough_distance_m: f64,
    /// The grasp on the left silhouette.
    pub left: Grasp2d,
    /// Its points' partners on the right silhouette, px.
    pub right_px: [PointPx; 2],
    /// The profiles' distance (similarity: 0 identical).
    pub profile_distance: f64,
    /// The two grasp points by the calibrated cameras, left camera frame, m.
    pub general_m: [Point3<f64>; 2],
    /// The two grasp points by the planar model, left camera frame, m.
    pub planar_m: [Point3<f64>; 2],
}

/// The object's silhouette in one view: segmented against the empty scene inside `region`, its
/// longest outer border refined to the edge between object and background.
pub fn silhouette(reference: &GrayImage, after: &GrayImage, region: Region, params: &StereoGraspParams, side: &'static str) -> Result<Silhouette, StereoGraspError> {
    let placed = segment_placed(reference, after, region, &params.segment)?.ok_or(StereoGraspError::NoContour { side })?;
    let [ox, oy] = placed.origin.map(f64::from);
    let outer = find_contours(&placed.mask).into_iter().filter(|c| !c.is_hole).max_by_key(|c| c.points.len()).ok_or(StereoGraspError::NoContour { side })?;
    let border: Vec<PointPx> = outer.points_px().into_iter().map(|[x, y]| [x + ox, y + oy]).collect();
    if border.len() < 8 {
        return Err(StereoGraspError::NoContour { side });
    }
    let (a, b) = border_levels(after, &border, 2.0);
    let refined = refine_border(after, &border, (a + b) / 2.0, 2.0);
    let contour = if refined.len() * 10 >= border.len() * 9 && polygon_area(&refined) > 0.0 { refined } else { border };
    let samples = (crate::vision::contours::polygon_perimeter(&contour).round() as usize).clamp(64, params.max_profile_samples);
    let profile = centroidal_profile(&contour, samples).ok_or(StereoGraspError::NoContour { side })?;
    Ok(Silhouette { placed, contour, profile })
}

/// The class of §2.1 from the matched silhouettes: spherical when the left profile is nearly
/// round; else standing when the triangulated top and bottom of the silhouette are further apart
/// along `up` (the cell's vertical in the left camera frame) than `standing_ratio` × the
/// triangulated width; else lying.
fn classify(left: &Profile, right: &Profile, partner: &[usize], calibration: &StereoCalibration, up: &Vector3<f64>, params: &StereoGraspParams) -> ObjectClass {
    let (lo, hi) = left.radii.iter().fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    if hi / lo.max(1e-9) < params.spherical_ratio {
        return ObjectClass::Spherical;
    }
    let extreme = |key: &dyn Fn(&PointPx) -> f64| (0..left.points.len()).max_by(|&i, &j| key(&left.points[i]).total_cmp(&key(&left.points[j]))).unwrap_or(0);
    let point = |i: usize| {
        let (l, r) = (left.points[i], right.points[partner[i]]);
        triangulate_general(calibration, &Point2::new(l[0], l[1]), &Point2::new(r[0], r[1]))
    };
    let (top, bottom, leftmost, rightmost) = (extreme(&|p| -p[1]), extreme(&|p| p[1]), extreme(&|p| -p[0]), extreme(&|p| p[0]));
    let (Some(t), Some(b), Some(l), Some(r)) = (point(top), point(bottom), point(leftmost), point(rightmost)) else { return ObjectClass::Lying };
    let height = (t - b).dot(up).abs();
    let across = (r - l) - up * (r - l).dot(up);
    if height > params.standing_ratio * across.norm() { ObjectClass::Standing } else { ObjectClass::Lying }
}

/// From the two views before (`reference`: the empty scene) and after the object was put down,
/// the two 3D grasp points. `regions` are the regions of attention (left, right); `up` is the
/// cell's vertical in the left camera frame (from the head's encoders and its nominal
/// mounting).
pub fn grasp_from_views(reference: [&GrayImage; 2], after: [&GrayImage; 2], regions: [Region; 2], calibration: &StereoCalibration, up: &Vector3<f64>, params: &StereoGraspParams) -> Result<StereoGrasp, StereoGraspError> {
    let left = silhouette(reference[0], after[0], regions[0], params, "left")?;
    let right_raw = silhouette(reference[1], after[1], regions[1], params, "right")?;
    // The same sample count for both profiles.
    let n = left.profile.radii.len();
    let right = if right_raw.profile.radii.len() == n { right_raw.profile.clone() } else { centroidal_profile(&right_raw.contour, n).ok_or(StereoGraspError::NoContour { side: "right" })? };
    let m = match_profiles(&left.profile, &right, params.match_band).ok_or(StereoGraspError::NoMatch { distance: f64::INFINITY })?;
    if m.distance > params.max_profile_distance {
        return Err(StereoGraspError::NoMatch { distance: m.distance });
    }
    let centroid_l = Point2::new(left.profile.centroid[0], left.profile.centroid[1]);
    let centroid_r = Point2::new(right.centroid[0], right.centroid[1]);
    let rough = triangulate_general(calibration, &centroid_l, &centroid_r).ok_or(StereoGraspError::Triangulation)?;
    let class = classify(&left.profile, &right, &m.partner, calibration, up, params);
    let f = calibration.left.camera.intrinsics.fx_px;
    let px_per_m = f / rough.z.max(1e-3);
    let search = GraspSearch { opening_px: params.opening_m.map(|o| o * px_per_m), threshold: params.stability_threshold, step_px: 2.0, parallel_reach_px: 4.0 };
    let skeleton = skeleton_segments(&thin(&left.placed.mask), 1.5);
    let origin = left.placed.origin.map(f64::from);
    let mut segments: Vec<_> = skeleton.into_iter().map(|s| Segment { start: [s.start[0] + origin[0], s.start[1] + origin[1]], end: [s.end[0] + origin[0], s.end[1] + origin[1]] }).collect();
    if class == ObjectClass::Spherical {
        // A disc's skeleton is a point: cut it across through its centroid (a frontal grasp).
        let [cx, cy] = left.profile.centroid;
        let r = (left.placed.area_px as f64 / std::f64::consts::PI).sqrt();
        segments.insert(0, Segment { start: [cx, cy - 0.5 * r], end: [cx, cy + 0.5 * r] });
    }
    let grasp = find_grasp(&left.placed.mask, origin, &segments, left.profile.centroid, class, &search).ok_or(StereoGraspError::NoGrasp)?;
    // Each grasp point's nearest profile sample, its partner's place on the right, then the
    // crossing of the right silhouette's border with the point's epipolar line nearest to it.
    let partner_of = |p: &PointPx| {
        let i = (0..n).min_by(|&i, &j| dist2(&left.profile.points[i], p).total_cmp(&dist2(&left.profile.points[j], p))).unwrap_or(0);
        let (q, r) = (left.profile.points[i], right.points[m.partner[i]]);
        [r[0] + p[0] - q[0], r[1] + p[1] - q[1]]
    };
    let right_borders = borders(&right_raw);
    let right_px = [0, 1].map(|k| {
        let predicted = partner_of(&grasp.points[k]);
        epipolar_crossing(calibration, &grasp.points[k], rough.z, &right_borders, &predicted, params.epipolar_reach_px).unwrap_or(predicted)
    });
    let planar_head = PlanarHead::from_calibration(calibration);
    let mut general = [Point3::origin(); 2];
    let mut planar = [Point3::origin(); 2];
    for k in 0..2 {
        let (l, r) = (Point2::new(grasp.points[k][0], grasp.points[k][1]), Point2::new(right_px[k][0], right_px[k][1]));
        general[k] = triangulate_general(calibration, &l, &r).ok_or(StereoGraspError::Triangulation)?;
        planar[k] = planar_head.triangulate(&l, &r).ok_or(StereoGraspError::Triangulation)?;
    }
    Ok(StereoGrasp { class, rough_distance_m: rough.coords.norm(), left: grasp, right_px, profile_distance: m.distance, general_m: general, planar_m: planar })
}

/// Every border of a silhouette's mask (outer and holes), image px: the outer one refined.
fn borders(s: &Silhouette) -> Vec<Vec<PointPx>> {
    let [ox, oy] = s.placed.origin.map(f64::from);
    let mut out = vec![s.contour.clone()];
    out.extend(find_contours(&s.placed.mask).into_iter().filter(|c| c.is_hole).map(|c| c.points_px().into_iter().map(|[x, y]| [x + ox, y + oy]).collect()));
    out
}

/// Where the epipolar line of the left pixel `left` (its point between 0.8 and 1.25 × `depth_m`,
/// projected into the right camera) crosses a border of `borders`, the crossing nearest to
/// `predicted` within `reach_px`.
fn epipolar_crossing(calibration: &StereoCalibration, left: &PointPx, depth_m: f64, borders: &[Vec<PointPx>], predicted: &PointPx, reach_px: f64) -> Option<PointPx> {
    let cam = &calibration.left.camera;
    let k = &cam.intrinsics;
    let [x, y] = cam.lens.undistort((left[0] - k.cx_px) / k.fx_px, (left[1] - k.cy_px) / k.fy_px)?;
    let ends: Vec<Point2<f64>> = [0.8, 1.25].iter().filter_map(|f| calibration.right.camera.project(&(calibration.left_in_right * Point3::new(x * depth_m * f, y * depth_m * f, depth_m * f)))).collect();
    let [a, b] = ends.as_slice() else { return None };
    let d = b - a;
    let normal = Vector3::new(-d.y, d.x, 0.0).normalize();
    let side = |p: &PointPx| (p[0] - a.x) * normal.x + (p[1] - a.y) * normal.y;
    let mut best: Option<(f64, PointPx)> = None;
    for border in borders {
        for i in 0..border.len() {
            let (p, q) = (border[i], border[(i + 1) % border.len()]);
            let (sp, sq) = (side(&p), side(&q));
            if (sp <= 0.0) == (sq <= 0.0) {
                continue;
            }
            let t = sp / (sp - sq);
            let c = [p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])];
            let off = dist2(&c, predicted).sqrt();
            if off <= reach_px && best.is_none_or(|(o, _)| off < o) {
                best = Some((off, c));
            }
        }
    }
    best.map(|(_, c)| c)
}

fn dist2(a: &PointPx, b: &PointPx) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}
