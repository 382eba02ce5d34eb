//! The offline stage of seed 000 (§4.1–4.2, §4.4): what the cell learns at a changeover from the
//! offline camera's photos of a new frame model — the pixel calibration (eq. 8, Table 8), the
//! measured outline and holes, the hole-avoiding grasp plan, Mark0 (eqs. 12–13) and the online
//! locate template built from the measured outline. Only images and nominal specs go in.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::ControlError;
use super::guidance::{MarkOffset, offline_mark};
use crate::calib::{PixelScale, pixel_scale};
use crate::geom::{P2, Polygon};
use crate::grasp::{GraspInput, GraspPlan, HoleShape, NozzleSquare, OutlineMeasure, SearchMode, SearchParams, plan_within_bound};
use crate::scenario::Suction;
use crate::vision::{OfflineParams, OfflineResult, PointPx, Template, analyze};

/// How far from p4 the online template reaches, online px (the corner and about 70 mm of
/// each side at 0.245 mm/px).
pub const TEMPLATE_EXTENT_PX: f64 = 300.0;

/// What the changeover learnt about one frame model.
#[derive(Debug, Clone)]
pub struct FramePlan {
    /// The frame model's name.
    pub model: String,
    /// The offline measurement the plan was made from.
    pub offline: OfflineResult,
    /// The grasp plan, in offline image px.
    pub grasp: GraspPlan,
    /// Mark0: the grasp point relative to p4.
    pub grip: MarkOffset,
    /// The outline centre relative to p4 (for reporting where the frame is).
    pub centre: MarkOffset,
    /// The suction rotation γ relative to the frame's axis, degrees (image sense).
    pub gamma_deg: f64,
    /// The grasp point in the frame's local coordinates (x along its length, y across, origin at
    /// the outline centre), mm.
    pub grip_local_mm: [f64; 2],
    /// The online locate template, scaled to the online camera.
    pub template: Template,
    /// The frame's nominal thickness (from its drawing), mm.
    pub thickness_mm: f64,
    /// The bound the plan's cup angle was searched within.
    pub gamma_bound: GammaBound,
}

/// Eq. 8 over several offline photos (Table 8): the paper's `C_pixel = 2(a + b)` of each photo's
/// fitted rectangle against `2(L + W)` of the drawing's bounding rectangle, `rect_perimeter_mm`
/// (like for like: the sub-pixel contour's length grows with sensor noise, and the rounded
/// perimeter against the rectangle's would bias d_p by the corners).
pub fn pixel_calibration(images: &[GrayImage], rect_perimeter_mm: f64) -> Result<PixelScale, ControlError> {
    let measured = images
        .iter()
        .map(|img| analyze(img, &OfflineParams::default()).map(|r| 2.0 * (r.outline.length_px + r.outline.width_px)))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(pixel_scale(&measured, &vec![rect_perimeter_mm; measured.len()])?)
}

fn p2(p: PointPx) -> P2 {
    P2::new(p[0], p[1])
}

/// The planner's input from the offline measurement (px).
pub fn grasp_input(offline: &OfflineResult) -> GraspInput {
    let o = &offline.outline;
    let holes = offline
        .holes
        .iter()
        .map(|h| if h.circular { HoleShape::Circle { center: p2(h.center_px), radius: h.radius_px } } else { HoleShape::Polygon(Polygon::new(h.contour_px.iter().copied().map(p2).collect())) })
        .collect();
    GraspInput {
        outline: OutlineMeasure {
            center: p2(o.center_px),
            angle_rad: o.angle_deg.to_radians(),
            corners: o.corners_px.map(p2),
            contour: Some(Polygon::new(o.contour_px.iter().copied().map(p2).collect())),
        },
        holes,
    }
}

/// The bound on the plan's cup angle: the cups' adjust range less the placement's rotation play.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GammaBound {
    /// The bound on |γ|, degrees.
    pub bound_deg: f64,
    /// Whether the plan's |γ| is within it (false: no hole-free placement is).
    pub within: bool,
    /// The clearance of the best plan within the whole adjust range, when the bound traded
    /// clearance away, mm.
    pub wider_clearance_mm: Option<f64>,
    /// That plan's γ, degrees.
    pub wider_gamma_deg: Option<f64>,
}

/// Plan the grasp of a measured frame (px) with `mode` for the nominal suction head at
/// `d_p_mm_per_px`, keeping |γ| within the cups' adjust range less `angle_play_deg`, the
/// placement's rotation play, where a hole-free placement allows (see
/// [`crate::grasp::plan_within_bound`]).
pub fn bounded_grasp(offline: &OfflineResult, d_p_mm_per_px: f64, suction: &Suction, angle_play_deg: f64, mode: SearchMode) -> Result<(GraspPlan, GammaBound), ControlError> {
    let square = NozzleSquare { pitch: suction.pitch_mm / d_p_mm_per_px, radius: suction.nozzle_radius_mm / d_p_mm_per_px };
    let range = suction.adjust_range_deg;
    let b = plan_within_bound(&grasp_input(offline), &square, &SearchParams::new(mode, &square), (range - angle_play_deg).max(0.0).to_radians(), range.to_radians())?;
    let bound = GammaBound {
        bound_deg: b.bound_rad.to_degrees(),
        within: b.within_bound,
        wider_clearance_mm: b.wider.as_ref().map(|w| w.clearance * d_p_mm_per_px),
        wider_gamma_deg: b.wider.as_ref().map(|w| w.gamma.to_degrees()),
    };
    Ok((b.plan, bound))
}

/// Plan a frame model from one offline photo: measure it, plan the grasp with `mode` for the
/// nominal suction head (scaled by the calibrated `d_p_mm_per_px`) with |γ| bounded by the cups'
/// adjust range less `angle_play_deg` ([`bounded_grasp`]), and build the online template at
/// `online_mm_per_px`; `thickness_mm` is the drawing's.
pub fn plan_frame(model: &str, thickness_mm: f64, image: &GrayImage, d_p_mm_per_px: f64, online_mm_per_px: f64, suction: &Suction, angle_play_deg: f64, mode: SearchMode) -> Result<FramePlan, ControlError> {
    let offline = analyze(image, &OfflineParams::default())?;
    let (grasp, gamma_bound) = bounded_grasp(&offline, d_p_mm_per_px, suction, angle_play_deg, mode)?;
    if !grasp.feasible {
        return Err(ControlError::NoFeasibleGrasp { model: model.to_string(), overlap_mm2: grasp.overlap_area * d_p_mm_per_px * d_p_mm_per_px });
    }
    let o = &offline.outline;
    let p4 = o.corners_px[3];
    let offset = |p: PointPx| {
        let (d, t) = offline_mark(p, p4, o.angle_deg);
        MarkOffset { d_offline_mm: d * d_p_mm_per_px, vartheta_deg: t }
    };
    let grip_px = [grasp.center.x, grasp.center.y];
    let grip_local_mm = local_mm(&offline, grip_px, d_p_mm_per_px);
    let template = Template::from_outline(o, d_p_mm_per_px, online_mm_per_px, TEMPLATE_EXTENT_PX)?;
    Ok(FramePlan {
        model: model.to_string(),
        grip: offset(grip_px),
        centre: offset(o.center_px),
        gamma_deg: grasp.gamma.to_degrees(),
        grip_local_mm,
        grasp,
        template,
        offline,
        thickness_mm,
        gamma_bound,
    })
}

/// An offline image point in the frame's local coordinates as measured (x along its length,
/// y across, origin at the outline centre), mm.
pub fn local_mm(offline: &OfflineResult, p: PointPx, d_p_mm_per_px: f64) -> [f64; 2] {
    let o = &offline.outline;
    let (s, c) = o.angle_deg.to_radians().sin_cos();
    let (du, dv) = (p[0] - o.center_px[0], p[1] - o.center_px[1]);
    // Image axes along and across the frame; image v points down, the frame's y up.
    [(du * c + dv * s) * d_p_mm_per_px, -(-du * s + dv * c) * d_p_mm_per_px]
}

/// The summary of a frame plan that reports carry (Table 7's columns and the plan).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FramePlanSummary {
    /// The frame model.
    pub model: String,
    /// The grasp point O_j in the offline image, px.
    pub grip_px: PointPx,
    /// The mark point p4 in the offline image, px.
    pub p4_px: PointPx,
    /// d_offline (eq. 12), px.
    pub d_offline_px: f64,
    /// d_offline, mm.
    pub d_offline_mm: f64,
    /// ϑ relative to the frame axis, degrees.
    pub vartheta_deg: f64,
    /// γ, degrees.
    pub gamma_deg: f64,
    /// Smallest cup-to-edge clearance of the plan, mm.
    pub clearance_mm: f64,
    /// The bound on |γ| the plan was searched within (absent in reports written before it).
    #[serde(default)]
    pub gamma_bound: Option<GammaBound>,
}

impl FramePlan {
    /// The reported summary, with the pixel size `d_p_mm_per_px` the plan was made at.
    pub fn summary(&self, d_p_mm_per_px: f64) -> FramePlanSummary {
        FramePlanSummary {
            model: self.model.clone(),
            grip_px: [self.grasp.center.x, self.grasp.center.y],
            p4_px: self.offline.outline.corners_px[3],
            d_offline_px: self.grip.d_offline_mm / d_p_mm_per_px,
            d_offline_mm: self.grip.d_offline_mm,
            vartheta_deg: self.grip.vartheta_deg,
            gamma_deg: self.gamma_deg,
            clearance_mm: self.grasp.clearance * d_p_mm_per_px,
            gamma_bound: Some(self.gamma_bound),
        }
    }

    /// The planned nozzle cups' centres in the frame's local coordinates as measured, mm
    /// (numbered as [`GraspPlan::nozzles`]).
    pub fn cups_local_mm(&self, d_p_mm_per_px: f64) -> [[f64; 2]; 4] {
        self.grasp.nozzles.map(|n| local_mm(&self.offline, [n.x, n.y], d_p_mm_per_px))
    }
}
