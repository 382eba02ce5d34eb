//! The offline stage of seed 000 (§4.1–4.2, §4.4): what the cell learns at a changeover from the
//! offline camera's photos of a new frame model — the pixel calibration (eq. 8, Table 8), the
//! measured pose, outline and holes, the hole-avoiding grasp plan, Mark0 (eqs. 12–13) and the
//! online locate template. Only images and nominal specs go in: the frame model's drawing gives
//! the outline that is registered onto the photo (the frame's pose is its model's origin and
//! +x axis, docs/frame-model.md) and, where the outline looks the same turned by 180°, the hole
//! layout that tells the photo's turn; the holes that the grasp plan and the online stage use
//! are the measured ones.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::ControlError;
use super::guidance::{MarkOffset, offline_mark};
use crate::calib::{PixelScale, pixel_scale};
use crate::geom::{P2, Polygon, Shape};
use crate::grasp::{GraspInput, GraspPlan, HoleShape, NozzleSquare, OutlineMeasure, SearchMode, SearchParams, plan_within_bound};
use crate::scenario::{FrameModel, Suction};
use crate::vision::register::{OUTLINE_TURN_MARGIN, turn_asymmetry};
use crate::vision::{ModelFit, OfflineParams, OfflineResult, OutlineModel, PointPx, Template, TurnCheck, analyze_frame};

/// How far from p4 the online template's search reaches, online px: the whole frame (a
/// 147 × 72 mm frame is about 660 px across at 0.245 mm/px).
pub const TEMPLATE_EXTENT_PX: f64 = 1000.0;

/// Chord error of the drawing's arcs in the outline and holes the pipeline uses, m.
const DRAWING_SAGITTA_M: f64 = 1e-6;

/// A frame model's outline tells its turn by 180° where at least this multiple of what the
/// online decision needs ([`OUTLINE_TURN_MARGIN`]) lies off its turned copy.
const TURN_SAFETY: f64 = 2.0;

/// A frame model's holes tell its turn by 180° where the turn moves at least this fraction of
/// their probes (inside and around them) onto the other kind of ground: far more than the
/// online decision needs ([`crate::vision::register::MIN_TELLING_PROBES`] points that the image
/// sides with by [`crate::vision::register::HOLE_TURN_MARGIN`]) in any view of the whole frame.
const MIN_HOLE_ASYMMETRY: f64 = 0.05;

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
    /// The frame's origin (its model's) relative to p4 (where the frame is).
    pub centre: MarkOffset,
    /// The suction rotation γ relative to the frame's axis, degrees (image sense).
    pub gamma_deg: f64,
    /// The grasp point in the frame's local coordinates (the model's: x along its length, y
    /// across, origin the model's), mm.
    pub grip_local_mm: [f64; 2],
    /// The planned nozzle cups' centres in the frame model's coordinates, mm (numbered as
    /// [`GraspPlan::nozzles`]).
    pub cups_local_mm: [[f64; 2]; 4],
    /// The online locate template (the model's outline and the measured holes), scaled to the
    /// online camera.
    pub template: Template,
    /// The frame's nominal thickness (from its drawing), mm.
    pub thickness_mm: f64,
    /// The bound the plan's cup angle was searched within.
    pub gamma_bound: GammaBound,
}

/// A drawing's shape in frame-local mm.
fn shape_mm(shape: &Shape) -> Polygon {
    Polygon::new(shape.to_polygon(DRAWING_SAGITTA_M).points.iter().map(|p| P2::new(p.x * 1e3, p.y * 1e3)).collect())
}

/// The drawing's holes in frame-local mm (only to tell a frame's turn by 180°, never measured
/// geometry).
pub fn drawing_holes_mm(model: &FrameModel) -> Vec<Polygon> {
    model.holes.iter().map(shape_mm).collect()
}

/// The frame model's outline, from its drawing, prepared for registration.
pub fn outline_model(model: &FrameModel) -> Result<OutlineModel, ControlError> {
    Ok(OutlineModel::new(&shape_mm(&model.outline))?)
}

/// Eq. 8 over several offline photos (Table 8): the paper's `C_pixel = 2(a + b)` of each photo's
/// rectangle against `2(L + W)` of the drawing's bounding rectangle, `rect_perimeter_mm` (like
/// for like: the sub-pixel contour's length grows with sensor noise, and the rounded perimeter
/// against the rectangle's would bias d_p by the corners). The rectangle is the model's bounding
/// rectangle in its own axes as the registration of `outline` sizes it, so a notch or a tab
/// moves nothing.
pub fn pixel_calibration(images: &[GrayImage], outline: &OutlineModel, rect_perimeter_mm: f64) -> Result<PixelScale, ControlError> {
    let fit = ModelFit { model: outline, px_per_mm: None, turn: TurnCheck::Either };
    let measured = images
        .iter()
        .map(|img| analyze_frame(img, &fit, &OfflineParams::default()).map(|r| 2.0 * (r.outline.length_px + r.outline.width_px)))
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

/// Refuses a frame model that the online stage could not tell from itself turned by 180°: its
/// drawing's outline and holes differ from their turned copies by too little at the online
/// scale `online_mm_per_px`.
pub fn check_turn_distinct(model: &FrameModel, online_mm_per_px: f64) -> Result<(), ControlError> {
    let outline = outline_model(model)?;
    let holes = drawing_holes_mm(model);
    let (outline_asymmetry, hole_asymmetry) = turn_asymmetry(&outline, &holes, 1.0 / online_mm_per_px);
    if outline_asymmetry < TURN_SAFETY * OUTLINE_TURN_MARGIN && hole_asymmetry < MIN_HOLE_ASYMMETRY {
        return Err(ControlError::SymmetricFrame { model: model.name.clone(), outline_asymmetry, hole_asymmetry });
    }
    Ok(())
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

/// Plan a frame model from one offline photo: register its drawing's outline and measure it,
/// plan the grasp with `mode` for the nominal suction head (scaled by the calibrated
/// `d_p_mm_per_px`) with |γ| bounded by the cups' adjust range less `angle_play_deg`
/// ([`bounded_grasp`]), and build the online template at `online_mm_per_px`. Refuses a model
/// that looks the same turned by 180° ([`check_turn_distinct`]).
pub fn plan_frame(model: &FrameModel, image: &GrayImage, d_p_mm_per_px: f64, online_mm_per_px: f64, suction: &Suction, angle_play_deg: f64, mode: SearchMode) -> Result<FramePlan, ControlError> {
    check_turn_distinct(model, online_mm_per_px)?;
    let outline = outline_model(model)?;
    let drawing_holes = drawing_holes_mm(model);
    let fit = ModelFit { model: &outline, px_per_mm: None, turn: TurnCheck::Holes(&drawing_holes) };
    let offline = analyze_frame(image, &fit, &OfflineParams::default())?;
    let (grasp, gamma_bound) = bounded_grasp(&offline, d_p_mm_per_px, suction, angle_play_deg, mode)?;
    if !grasp.feasible {
        return Err(ControlError::NoFeasibleGrasp { model: model.name.clone(), overlap_mm2: grasp.overlap_area * d_p_mm_per_px * d_p_mm_per_px });
    }
    let pose = *offline.frame.as_ref().expect("analyze_frame registers the model").pose();
    let p4 = offline.outline.corners_px[3];
    let offset = |p: PointPx| {
        let (d, t) = offline_mark(p, p4, pose.axis_deg);
        MarkOffset { d_offline_mm: d * d_p_mm_per_px, vartheta_deg: t }
    };
    let grip_px = [grasp.center.x, grasp.center.y];
    let template = Template::from_offline(&offline, &outline, online_mm_per_px, TEMPLATE_EXTENT_PX)?;
    Ok(FramePlan {
        model: model.name.clone(),
        grip: offset(grip_px),
        centre: offset(pose.origin_px),
        gamma_deg: grasp.gamma.to_degrees(),
        grip_local_mm: pose.to_model(grip_px),
        cups_local_mm: grasp.nozzles.map(|n| pose.to_model([n.x, n.y])),
        grasp,
        template,
        offline,
        thickness_mm: model.thickness_m * 1e3,
        gamma_bound,
    })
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

}
