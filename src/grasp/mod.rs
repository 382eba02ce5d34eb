//! The offline grasp plan of seed 000 Section 4.2: where the four suction nozzles go on a frame
//! so that none of them lands on a hole.
//!
//! The planner works on *measured* geometry only — the outline and holes as the offline vision
//! found them in an image — never on a frame model's hole list. Every length is in one unit of
//! the caller's choice (pixels in the pipeline); angles are radians in the same `(u, v)`
//! coordinates. With image coordinates (v down) a positive angle turns clockwise on screen.
//!
//! Two searches share one constrained domain (eqs. 2–6: the nozzle square's centre `O_j` on the
//! frame's axis, the frame's centre inside the square):
//! - [`SearchMode::Paper`]: the breadth-first search of Figure 7, which stops at the first node
//!   whose overlap `S` (eq. 1) is zero;
//! - [`SearchMode::MaxClearance`] (default): the S = 0 placement whose nozzle cups stay farthest
//!   from every hole edge and from the outline's edge, nearest the centre among equals.
//!
//! ```
//! use celltwin::geom::P2;
//! use celltwin::grasp::{GraspInput, HoleShape, NozzleSquare, OutlineMeasure, SearchMode, SearchParams, plan_grasp};
//!
//! // A 140 × 70 frame, horizontal, with a hole right under the centred square's first nozzle.
//! let corners = [P2::new(-70.0, -35.0), P2::new(70.0, -35.0), P2::new(70.0, 35.0), P2::new(-70.0, 35.0)];
//! let input = GraspInput {
//!     outline: OutlineMeasure { center: P2::origin(), angle_rad: 0.0, corners, contour: None },
//!     holes: vec![HoleShape::Circle { center: P2::new(18.0, 18.0), radius: 2.0 }],
//! };
//! let square = NozzleSquare { pitch: 36.0, radius: 4.0 };
//! let plan = plan_grasp(&input, &square, &SearchParams::new(SearchMode::MaxClearance, &square)).unwrap();
//! assert!(plan.feasible && plan.overlap_area == 0.0 && plan.clearance > 3.9);
//! assert!((plan.d_offline - (plan.center - P2::new(70.0, 35.0)).norm()).abs() < 1e-9);
//! ```

pub mod area;
mod indexed;
mod search;
pub mod two_finger;

use crate::geom::{P2, Polygon};

/// What the offline vision measured of the frame's outline.
#[derive(Debug, Clone, PartialEq)]
pub struct OutlineMeasure {
    /// The frame's centre `I = (u, v)`.
    pub center: P2,
    /// The frame's axis angle θ (its length direction) from +u towards +v, radians.
    pub angle_rad: f64,
    /// The four corners of the minimum enclosing rectangle, in any order. The mark point `p4` of
    /// eq. 12 among them is [`crate::geom::mark_corner_index`]'s (as the vision's `corners_px[3]`).
    pub corners: [P2; 4],
    /// The measured outer contour, when the vision has one; without it the rectangle of
    /// `corners` stands for the outline.
    pub contour: Option<Polygon>,
}

/// One measured through-hole.
#[derive(Debug, Clone, PartialEq)]
pub enum HoleShape {
    /// A hole measured as a fitted circle.
    Circle {
        /// Centre.
        center: P2,
        /// Radius.
        radius: f64,
    },
    /// A hole measured as a (sub-pixel) contour polygon, either orientation.
    Polygon(Polygon),
}

/// The planner's input: the measured frame.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspInput {
    /// The outline.
    pub outline: OutlineMeasure,
    /// The holes.
    pub holes: Vec<HoleShape>,
}

/// The suction head's four equal round cups on a square, in the input's unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NozzleSquare {
    /// Distance between adjacent nozzle centres (the square's side `l`).
    pub pitch: f64,
    /// Cup radius `r`.
    pub radius: f64,
}

/// Which search plans the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SearchMode {
    /// Seed 000's breadth-first search, stopping at the first S = 0 node.
    Paper,
    /// The S = 0 placement with the largest clearance (lattice scan, then local refinement).
    #[default]
    MaxClearance,
}

/// Search settings, in the input's unit and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchParams {
    /// Which search.
    pub mode: SearchMode,
    /// Rotation increment δ.
    pub delta_rad: f64,
    /// Threshold angle: the search rotates the square by at most this much either way.
    pub max_rotation_rad: f64,
    /// Translation increment ω along the frame's axis.
    pub omega: f64,
    /// Translation limit along the axis either way (the paper's `l/2`).
    pub max_translation: f64,
    /// [`SearchMode::MaxClearance`]: a clearance this large is good enough; among placements
    /// that reach it the one nearest the centre wins.
    pub clearance_cap: f64,
}

impl SearchParams {
    /// The defaults for a nozzle square: δ = 1°, threshold 15°, ω = l/72 (0.5 mm for a 36 mm
    /// pitch), translation limit l/2, clearance cap r.
    pub fn new(mode: SearchMode, square: &NozzleSquare) -> Self {
        SearchParams {
            mode,
            delta_rad: 1f64.to_radians(),
            max_rotation_rad: 15f64.to_radians(),
            omega: square.pitch / 72.0,
            max_translation: square.pitch / 2.0,
            clearance_cap: square.radius,
        }
    }
}

/// A planned grasp, in the input's (un-rotated image) coordinates and unit.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPlan {
    /// The search that produced it.
    pub mode: SearchMode,
    /// The nozzle square's centre `O_j` (on the frame's axis).
    pub center: P2,
    /// Offset of `O_j` from the frame's centre along the axis (+ towards the frame's +length).
    pub offset: f64,
    /// The suction rotation γ relative to the frame's axis, radians (+ clockwise on screen).
    pub gamma: f64,
    /// The nozzle square's absolute angle θ + γ from +u, radians.
    pub angle: f64,
    /// The nozzle centres, numbered as in eqs. 3–6 (frame horizontal, v down: 1 lower right,
    /// 2 lower left, 3 upper left, 4 upper right).
    pub nozzles: [P2; 4],
    /// S: the summed area of the cups over holes and beyond the outline (eq. 1; the outline's
    /// part is zero on the paper's frames). Below 1e-9·r² it is rounding and reported as 0.
    pub overlap_area: f64,
    /// Smallest distance from a cup's edge to a hole's edge or the outline's edge (negative
    /// when a cup overlaps).
    pub clearance: f64,
    /// Distinct placements (search nodes) visited.
    pub nodes_searched: usize,
    /// Whether S = 0: otherwise this is the least-S node found.
    pub feasible: bool,
    /// Eq. 12: distance from `O_j` to the lower-right corner `p4`, in the input's unit.
    pub d_offline: f64,
    /// Eq. 13: angle of the line `O_j → p4` against the +u axis, radians.
    pub vartheta: f64,
}

/// Both searches' plans for one input, for comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeComparison {
    /// [`SearchMode::Paper`].
    pub paper: GraspPlan,
    /// [`SearchMode::MaxClearance`].
    pub max_clearance: GraspPlan,
}

/// Bad planner input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GraspError {
    /// A value is not acceptable.
    #[error("grasp input `{field}`: {problem}")]
    Invalid {
        /// Which value (e.g. `holes[3]`, `square.radius`).
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// Plan the grasp with the search `params.mode` selects.
pub fn plan_grasp(input: &GraspInput, square: &NozzleSquare, params: &SearchParams) -> Result<GraspPlan, GraspError> {
    search::validate(input, square, params)?;
    let scene = search::Scene::new(input, square);
    Ok(match params.mode {
        SearchMode::Paper => search::paper(&scene, params),
        SearchMode::MaxClearance => search::max_clearance(&scene, params),
    })
}

/// A plan whose cup angle was bounded: the cups' adjust range less the placement play, so that
/// every placement within the play can still be gripped square.
#[derive(Debug, Clone, PartialEq)]
pub struct BoundedPlan {
    /// The plan to use: the best within the bound, or, when no placement within it avoids every
    /// hole, the best within the whole range (then `within_bound` is false).
    pub plan: GraspPlan,
    /// The bound on |γ|, radians.
    pub bound_rad: f64,
    /// Whether |γ| of `plan` is within the bound.
    pub within_bound: bool,
    /// The best plan within the whole range, when it is clear of the holes by more than `plan`
    /// (the clearance the bound traded away).
    pub wider: Option<GraspPlan>,
}

/// Plan the grasp with |γ| at most `bound_rad` (and `params.max_rotation_rad` ignored), then
/// within `range_rad` too, to say what the bound cost (see [`BoundedPlan`]).
pub fn plan_within_bound(input: &GraspInput, square: &NozzleSquare, params: &SearchParams, bound_rad: f64, range_rad: f64) -> Result<BoundedPlan, GraspError> {
    let bound_rad = bound_rad.clamp(0.0, range_rad.max(0.0));
    let bounded = plan_grasp(input, square, &SearchParams { max_rotation_rad: bound_rad, ..*params })?;
    let wide = if range_rad > bound_rad { Some(plan_grasp(input, square, &SearchParams { max_rotation_rad: range_rad, ..*params })?) } else { None };
    let tie = search::CLEARANCE_TIE * square.radius;
    Ok(match wide {
        Some(w) if w.feasible && !bounded.feasible => BoundedPlan { plan: w, bound_rad, within_bound: false, wider: None },
        Some(w) if w.feasible && w.clearance > bounded.clearance + tie => BoundedPlan { plan: bounded, bound_rad, within_bound: true, wider: Some(w) },
        _ => BoundedPlan { plan: bounded, bound_rad, within_bound: true, wider: None },
    })
}

/// Plan the grasp with both searches (`params.mode` is ignored).
pub fn compare_modes(input: &GraspInput, square: &NozzleSquare, params: &SearchParams) -> Result<ModeComparison, GraspError> {
    search::validate(input, square, params)?;
    let scene = search::Scene::new(input, square);
    Ok(ModeComparison { paper: search::paper(&scene, params), max_clearance: search::max_clearance(&scene, params) })
}
