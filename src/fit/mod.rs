//! Fit before physics: a frame model checked against the cell it will run in, from nominal specs
//! only (the scenario and the frame model's drawing), before any trial runs.
//!
//! [`check`] looks at the pallet's pocket over the whole placement envelope (every turn of the
//! play: does the turned frame still lie flat, or does it ride the rim), the place fixture, the
//! online camera's view over the envelope (the whole outline for the outline locate, the corner
//! region for the template locate) and the offline camera's, the cups' holding force at the
//! cell's accelerations, the plan's cup angle γ against the cups' adjust range less the play, and
//! the plan's clearance. Each [`FitCheck`] says what it found with the numbers. [`margin`] gives
//! the plan's robustness margin and the clearance map of a frame.
//!
//! It is neither pipeline nor scoring: it reads no image, no truth and no world, only the specs a
//! changeover engineer has, and it may use any module's nominal geometry (the render cameras'
//! projection, the suction model's pressure balance, the grasp search on the drawing).

pub mod margin;

use nalgebra::{Isometry3, Point3, Rotation2, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::control::{GammaBound, LocateMethod};
use crate::control::changeover::TEMPLATE_EXTENT_PX;
use crate::geom::{P2, Polygon, Shape, mark_corner_index};
use crate::grasp::{GraspInput, GraspPlan, HoleShape, NozzleSquare, OutlineMeasure, SearchMode, SearchParams, plan_within_bound};
use crate::render::{Camera, offline_camera, online_camera};
use crate::scenario::{FrameModel, ScenarioFile};
use crate::world::{CUP_SAMPLES, GRAVITY_M_S2, POCKET_CLEARANCE_M, disk_samples, nozzle_centres, peak_pressure};

/// Tessellation of outlines and holes for the checks, m.
const SAGITTA_M: f64 = 1e-5;
/// Angles sampled over the rotation play.
const PLAY_STEPS: usize = 80;
/// Background the vision needs between the outline and the image's border, px.
const VIEW_MARGIN_PX: f64 = 3.0;
/// Offset and rotation play of a frame on the offline camera's stand (as the changeover lays it):
/// ± m, ± degrees.
const OFFLINE_PLAY: (f64, f64) = (1e-3, 2.0);
/// Below this clearance the plan is tight: every error of the pick eats into it, mm.
const TIGHT_CLEARANCE_MM: f64 = 1.0;

/// Errors of the fit check.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// The grasp search refused the drawing's geometry.
    #[error(transparent)]
    Grasp(#[from] crate::grasp::GraspError),
}

/// Where the plan's cups sit on the frame, in the frame model's coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CupPlan {
    /// Whence the plan: `drawing` (planned on the model's nominal geometry) or `photo` (the
    /// changeover's plan from the offline photo).
    pub source: String,
    /// The four cups' centres, mm.
    pub cups_mm: [[f64; 2]; 4],
    /// The cups' radius, mm.
    pub radius_mm: f64,
    /// The cup angle γ relative to the frame's axis, degrees.
    pub gamma_deg: f64,
    /// The plan's clearance as its search found it, mm.
    pub clearance_mm: f64,
    /// Whether all four cups are on material.
    pub feasible: bool,
    /// The bound |γ| was searched within, degrees.
    pub gamma_bound_deg: f64,
    /// Whether |γ| is within it.
    pub within_bound: bool,
    /// The clearance and γ of the best plan within the whole adjust range, when the bound traded
    /// clearance for the cup angle (mm, degrees).
    pub traded: Option<[f64; 2]>,
}

impl CupPlan {
    /// The changeover's plan made from the offline photo (`grasp` in px at `d_p_mm_per_px`,
    /// searched within `bound`), its cups at `cups_mm` in the frame's coordinates as measured.
    pub fn from_photo(grasp: &GraspPlan, bound: &GammaBound, cups_mm: [[f64; 2]; 4], d_p_mm_per_px: f64, radius_mm: f64) -> CupPlan {
        CupPlan {
            source: "photo".into(),
            cups_mm,
            radius_mm,
            gamma_deg: grasp.gamma.to_degrees(),
            clearance_mm: grasp.clearance * d_p_mm_per_px,
            feasible: grasp.feasible,
            gamma_bound_deg: bound.bound_deg,
            within_bound: bound.within,
            traded: bound.wider_clearance_mm.zip(bound.wider_gamma_deg).map(|(c, g)| [c, g]),
        }
    }
}

/// How a check came out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// It fits.
    Fits,
    /// It fits, with something to know.
    Note,
    /// It does not fit: the cell will fail on it.
    Misfit,
}

/// What was checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Aspect {
    /// The pallet's pocket over the placement envelope.
    Pocket,
    /// The place fixture.
    Fixture,
    /// The online camera's view over the envelope.
    OnlineView,
    /// The offline camera's view of the frame on its stand.
    OfflineView,
    /// The cups' holding force at the cell's accelerations.
    Holding,
    /// The plan's cup angle against the adjust range less the play.
    CupAngle,
    /// The plan's clearance.
    Plan,
}

impl Aspect {
    /// The aspect's name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Aspect::Pocket => "pocket",
            Aspect::Fixture => "fixture",
            Aspect::OnlineView => "online view",
            Aspect::OfflineView => "offline view",
            Aspect::Holding => "holding force",
            Aspect::CupAngle => "cup angle",
            Aspect::Plan => "plan",
        }
    }
}

/// One check's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitCheck {
    /// What was checked.
    pub aspect: Aspect,
    /// How it came out.
    pub severity: Severity,
    /// What was found, with the numbers.
    pub message: String,
}

/// A frame model against a cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The frame model.
    pub model: String,
    /// Its mass, g.
    pub mass_g: f64,
    /// The plan the checks used.
    pub plan: CupPlan,
    /// The checks, in the order of the cycle.
    pub checks: Vec<FitCheck>,
}

impl FitReport {
    /// Whether nothing misfits.
    pub fn fits(&self) -> bool {
        self.misfits().next().is_none()
    }

    /// The checks that misfit.
    pub fn misfits(&self) -> impl Iterator<Item = &FitCheck> {
        self.checks.iter().filter(|c| c.severity == Severity::Misfit)
    }
}

/// The grasp plan made on the drawing's nominal geometry (mm, model coordinates), with |γ|
/// bounded by the cups' adjust range less the rotation play as the changeover bounds it.
pub fn nominal_plan(spec: &ScenarioFile, model: &FrameModel) -> Result<CupPlan, FitError> {
    let mm = |p: &P2| P2::new(p.x * 1e3, p.y * 1e3);
    let poly_mm = |s: &Shape| Polygon::new(s.to_polygon(SAGITTA_M).points.iter().map(mm).collect());
    let (lo, hi) = model.outline.bounding_box();
    let (lo, hi) = (mm(&lo), mm(&hi));
    let holes = model
        .holes
        .iter()
        .map(|h| match h {
            Shape::Circle { center, radius } => HoleShape::Circle { center: mm(center), radius: radius * 1e3 },
            other => HoleShape::Polygon(poly_mm(other)),
        })
        .collect();
    let input = GraspInput {
        outline: OutlineMeasure {
            center: P2::origin(),
            angle_rad: 0.0,
            corners: [P2::new(lo.x, lo.y), P2::new(hi.x, lo.y), P2::new(hi.x, hi.y), P2::new(lo.x, hi.y)],
            contour: Some(poly_mm(&model.outline)),
        },
        holes,
    };
    let s = &spec.suction;
    let square = NozzleSquare { pitch: s.pitch_mm, radius: s.nozzle_radius_mm };
    let range = s.adjust_range_deg;
    let b = plan_within_bound(&input, &square, &SearchParams::new(SearchMode::MaxClearance, &square), (range - spec.placement.angle_deg).max(0.0).to_radians(), range.to_radians())?;
    let cups = |p: &GraspPlan| p.nozzles.map(|n| [n.x, n.y]);
    Ok(CupPlan {
        source: "drawing".into(),
        cups_mm: cups(&b.plan),
        radius_mm: s.nozzle_radius_mm,
        gamma_deg: b.plan.gamma.to_degrees(),
        clearance_mm: b.plan.clearance,
        feasible: b.plan.feasible,
        gamma_bound_deg: b.bound_rad.to_degrees(),
        within_bound: b.within_bound,
        traded: b.wider.as_ref().map(|w| [w.clearance, w.gamma.to_degrees()]),
    })
}

/// Check `model` against the cell of `spec` with the cups where `plan` puts them, for the online
/// locate `locate`.
pub fn check(spec: &ScenarioFile, model: &FrameModel, plan: &CupPlan, locate: LocateMethod) -> FitReport {
    let outline = model.outline.to_polygon(SAGITTA_M);
    let checks = vec![
        pocket(spec, &outline),
        fixture(spec, &outline),
        online_view(spec, model, &outline, locate),
        offline_view(spec, model, &outline),
        holding(spec, model, plan),
        cup_angle(spec, plan),
        plan_clearance(plan),
    ];
    FitReport { model: model.name.clone(), mass_g: model.mass_kg() * 1e3, plan: plan.clone(), checks }
}

/// Half extents of the outline turned by `angle` (rad) about its origin, m.
fn half_extent(outline: &Polygon, angle: f64) -> (f64, f64) {
    let (s, c) = angle.sin_cos();
    outline.points.iter().fold((0.0f64, 0.0f64), |(hx, hy), p| (hx.max((c * p.x - s * p.y).abs()), hy.max((s * p.x + c * p.y).abs())))
}

/// The play's angles, rad, both ends included.
fn play_angles(angle_deg: f64) -> impl Iterator<Item = f64> {
    let a = angle_deg.to_radians();
    (0..=PLAY_STEPS).map(move |i| -a + 2.0 * a * i as f64 / PLAY_STEPS as f64)
}

/// How far the outline turned by `angle` reaches past the pocket's walls less the clearance a
/// frame keeps from them (positive: it overlaps the rim even centred), along the pocket's length
/// and width, m.
fn overlap(spec: &ScenarioFile, outline: &Polygon, angle: f64) -> [f64; 2] {
    let (hx, hy) = half_extent(outline, angle);
    [hx - spec.pallet.pocket_mm[0] * 0.5e-3 + POCKET_CLEARANCE_M, hy - spec.pallet.pocket_mm[1] * 0.5e-3 + POCKET_CLEARANCE_M]
}

fn pocket(spec: &ScenarioFile, outline: &Polygon) -> FitCheck {
    let p = &spec.placement;
    let [pl, pw] = spec.pallet.pocket_mm;
    let worst = play_angles(p.angle_deg).map(|a| (a, overlap(spec, outline, a))).max_by(|x, y| x.1[0].max(x.1[1]).total_cmp(&y.1[0].max(y.1[1]))).expect("the play has angles");
    let (angle, [ox, oy]) = worst;
    let (hx, hy) = half_extent(outline, angle);
    let check = |severity, message| FitCheck { aspect: Aspect::Pocket, severity, message };
    if ox.max(oy) > 0.0 {
        let flat = largest_flat_turn(spec, outline, p.angle_deg);
        let turns = if flat <= 0.0 { "at every turn".to_string() } else { format!("turned beyond {flat:.2}° of the ±{}° play", p.angle_deg) };
        return check(
            Severity::Misfit,
            format!(
                "at {:+.1}° the frame needs {:.1} × {:.1} mm of the pocket's {pl} × {pw} mm and overlaps its rim by {:.2} mm even centred: {turns} it will rest tilted on the pocket's rim",
                angle.to_degrees(),
                2e3 * hx,
                2e3 * hy,
                1e3 * ox.max(oy)
            ),
        );
    }
    // Within the pocket at every turn; the offsets the play allows beyond the room are laid
    // against the wall.
    let room = [-ox, -oy].map(|r| r * 1e3);
    let (axis, least) = if room[0] <= room[1] { ("length", room[0]) } else { ("width", room[1]) };
    if least < p.offset_mm {
        return check(
            Severity::Note,
            format!(
                "at {:+.1}° and {:+.1} mm along the pocket's {axis} the frame would overlap the rim by {:.2} mm: the pocket leaves ±{least:.2} mm of the ±{} mm offset play there, so the frame lies against the wall (the twin lays such draws at the wall)",
                angle.to_degrees(),
                p.offset_mm,
                p.offset_mm - least,
                p.offset_mm
            ),
        );
    }
    check(Severity::Fits, format!("the frame lies flat over the whole play (±{} mm, ±{}°) with at least {least:.2} mm to the pocket's walls", p.offset_mm, p.angle_deg))
}

/// The largest turn (degrees, the smaller of the two senses) at which the outline still fits the
/// pocket centred.
fn largest_flat_turn(spec: &ScenarioFile, outline: &Polygon, play_deg: f64) -> f64 {
    let fits = |a: f64| overlap(spec, outline, a.to_radians()).iter().all(|&o| o <= 0.0);
    if !fits(0.0) {
        return 0.0;
    }
    [1.0, -1.0]
        .iter()
        .map(|&sign| {
            let (mut lo, mut hi) = (0.0, play_deg);
            for _ in 0..40 {
                let mid = (lo + hi) / 2.0;
                if fits(sign * mid) { lo = mid } else { hi = mid }
            }
            lo
        })
        .fold(f64::INFINITY, f64::min)
}

/// The frame placed square on the fixture's plate: it fits with at least the acceptance's place
/// tolerance to spare along each axis (every placement the acceptance takes then lies on the
/// plate); less room, none, or an overhang is a note with the numbers.
fn fixture(spec: &ScenarioFile, outline: &Polygon) -> FitCheck {
    // The fixture's plate has the pocket's size; the frame is placed square on its centre.
    let (hx, hy) = half_extent(outline, 0.0);
    let spare = (spec.pallet.pocket_mm[0] * 0.5e-3 - hx).min(spec.pallet.pocket_mm[1] * 0.5e-3 - hy) * 1e3;
    let [pl, pw] = spec.pallet.pocket_mm;
    let tol = spec.acceptance.place_tolerance_mm;
    let (severity, message) = if spare < -1e-6 {
        (Severity::Note, format!("placed square the frame overhangs the fixture's {pl} × {pw} mm plate by {:.2} mm", -spare))
    } else if spare < tol {
        (
            Severity::Note,
            format!(
                "placed square the frame lies on the fixture's {pl} × {pw} mm plate with only {:.2} mm to spare, less than the ±{tol} mm place tolerance: a placement within tolerance overhangs it by up to {:.2} mm",
                spare.max(0.0),
                tol - spare.max(0.0)
            ),
        )
    } else {
        (Severity::Fits, format!("placed square the frame lies on the fixture's {pl} × {pw} mm plate with {spare:.2} mm to spare (the place tolerance is ±{tol} mm)"))
    };
    FitCheck { aspect: Aspect::Fixture, severity, message }
}

/// The frame's poses over the placement envelope at the loading station (the pallet against its
/// stopper), as the twin draws them: every turn of the play with the offsets at the corners of
/// what the pocket leaves.
fn envelope(spec: &ScenarioFile, outline: &Polygon) -> Vec<Isometry3<f64>> {
    let l = &spec.layout;
    let floor = (l.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm) * 1e-3;
    let station = Isometry3::new(Vector3::new(l.loading_station_mm[0] * 1e-3, l.loading_station_mm[1] * 1e-3, floor), Vector3::z() * spec.conveyor.direction_deg.to_radians());
    let off = spec.placement.offset_mm * 1e-3;
    let mut poses = Vec::new();
    for a in play_angles(spec.placement.angle_deg) {
        let room = overlap(spec, outline, a).map(|o| (-o).max(0.0));
        for (sx, sy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let d = Vector3::new(sx * off.min(room[0]), sy * off.min(room[1]), 0.0);
            poses.push(station * Isometry3::new(d, Vector3::z() * a));
        }
    }
    poses
}

/// The smallest distance from `points` (frame-local, m, on the top face) at any of `poses` to the
/// border of `camera`'s image, px (negative: outside).
fn view_room(camera: &Camera, size: [u32; 2], points: &[P2], poses: &[Isometry3<f64>], top_m: f64) -> f64 {
    let (w, h) = (f64::from(size[0]) - 1.0, f64::from(size[1]) - 1.0);
    poses
        .iter()
        .flat_map(|pose| points.iter().map(move |p| pose * Point3::new(p.x, p.y, top_m)))
        .map(|q| camera.project(&q).map_or(f64::NEG_INFINITY, |[u, v]| u.min(v).min(w - u).min(h - v)))
        .fold(f64::INFINITY, f64::min)
}

fn online_view(spec: &ScenarioFile, model: &FrameModel, outline: &Polygon, locate: LocateMethod) -> FitCheck {
    let camera = online_camera(spec, model.thickness_m);
    let c = &spec.cameras.online;
    let poses = envelope(spec, outline);
    let (needed, what): (Vec<P2>, String) = match locate {
        LocateMethod::Outline => (outline.points.clone(), "the whole outline (outline locate)".into()),
        LocateMethod::Template => {
            let reach = TEMPLATE_EXTENT_PX * c.mm_per_px() * 1e-3;
            let corner = template_corner(&camera, model, &poses[poses.len() / 2]);
            (outline.points.iter().copied().filter(|p| (p - corner).norm() <= reach).collect(), format!("the template's corner region ({:.0} mm around p4)", reach * 1e3))
        }
    };
    let room = view_room(&camera, c.resolution_px, &needed, &poses, model.thickness_m);
    let mm = c.mm_per_px();
    let p = &spec.placement;
    if room < VIEW_MARGIN_PX {
        FitCheck {
            aspect: Aspect::OnlineView,
            severity: Severity::Misfit,
            message: format!(
                "over the placement envelope (±{} mm, ±{}°) {what} comes within {room:.1} px ({:.2} mm) of the online image's border; the vision needs {VIEW_MARGIN_PX} px",
                p.offset_mm,
                p.angle_deg,
                room * mm
            ),
        }
    } else {
        FitCheck { aspect: Aspect::OnlineView, severity: Severity::Fits, message: format!("{what} stays at least {room:.0} px ({:.1} mm) inside the online image over the envelope", room * mm) }
    }
}

/// The mark point p4 of the outline's bounding rectangle as the online image shows it (frame-local,
/// m): the corner the template locate is built around.
fn template_corner(camera: &Camera, model: &FrameModel, pose: &Isometry3<f64>) -> P2 {
    let (lo, hi) = model.outline.bounding_box();
    let corners = [P2::new(lo.x, lo.y), P2::new(hi.x, lo.y), P2::new(hi.x, hi.y), P2::new(lo.x, hi.y)];
    let px = |p: P2| camera.project(&(pose * Point3::new(p.x, p.y, model.thickness_m))).unwrap_or([0.0, 0.0]);
    let image: Vec<[f64; 2]> = corners.iter().map(|&c| px(c)).collect();
    let (o, x) = (px(P2::origin()), px(P2::new(1e-2, 0.0)));
    let axis = (x[1] - o[1]).atan2(x[0] - o[0]);
    corners[mark_corner_index(&image, o, axis)]
}

fn offline_view(spec: &ScenarioFile, model: &FrameModel, outline: &Polygon) -> FitCheck {
    let camera = offline_camera(spec, model.thickness_m);
    let c = &spec.cameras.offline;
    let centre = camera.pose_world_from_camera.translation.vector;
    let base = spec.layout.belt_height_mm * 1e-3;
    let (d, a) = (OFFLINE_PLAY.0, OFFLINE_PLAY.1.to_radians());
    let poses: Vec<Isometry3<f64>> = [(-1.0, -1.0, -1.0), (1.0, 1.0, 1.0), (-1.0, 1.0, 1.0), (1.0, -1.0, -1.0), (1.0, 1.0, -1.0), (-1.0, -1.0, 1.0)]
        .iter()
        .map(|&(sx, sy, sa)| Isometry3::new(Vector3::new(centre.x + sx * d, centre.y + sy * d, base), Vector3::z() * sa * a))
        .collect();
    let room = view_room(&camera, c.resolution_px, &outline.points, &poses, model.thickness_m);
    let mm = c.mm_per_px();
    if room < VIEW_MARGIN_PX {
        FitCheck { aspect: Aspect::OfflineView, severity: Severity::Misfit, message: format!("on its stand the frame comes within {room:.1} px ({:.2} mm) of the offline image's border: the changeover cannot measure it", room * mm) }
    } else {
        FitCheck { aspect: Aspect::OfflineView, severity: Severity::Fits, message: format!("on its stand the frame stays {room:.0} px ({:.1} mm) inside the offline image", room * mm) }
    }
}

/// The centre of mass of the frame's material, frame-local, m (z at half the thickness).
fn centre_of_mass(model: &FrameModel) -> Vector3<f64> {
    let moment = |s: &Shape| {
        let p = s.to_polygon(SAGITTA_M);
        let a = p.area().abs();
        (a, p.centroid().coords * a)
    };
    let (a0, m0) = moment(&model.outline);
    let (a, m) = model.holes.iter().map(moment).fold((a0, m0), |(a, m), (ah, mh)| (a - ah, m - mh));
    let c = m / a;
    Vector3::new(c.x, c.y, model.thickness_m / 2.0)
}

/// The largest peak suction pressure the plan's sealed cups must supply at the cell's worst
/// accelerations, Pa, and the case in words.
pub fn worst_pressure(spec: &ScenarioFile, model: &FrameModel, plan: &CupPlan) -> (f64, String) {
    let s = &spec.suction;
    let nozzles = nozzle_centres(s);
    let cups: Vec<Vector2<f64>> = plan.cups_mm.iter().map(|c| Vector2::new(c[0], c[1]) * 1e-3).collect();
    // The head frame from the frame's: the rotation that takes the planned square onto the head's.
    let (cn, cc) = (nozzles.iter().sum::<Vector2<f64>>() / 4.0, cups.iter().sum::<Vector2<f64>>() / 4.0);
    let (dn, dc) = (nozzles[0] - nozzles[2], cups[0] - cups[2]);
    let turn = Rotation2::new(dn.y.atan2(dn.x) - dc.y.atan2(dc.x));
    let com_local = centre_of_mass(model);
    let com_xy = turn * (com_local.xy() - cc) + cn;
    // The frame's top face at the tip plane: its centre of mass half a thickness below.
    let com = Vector3::new(com_xy.x, com_xy.y, -model.thickness_m / 2.0);
    let r = s.nozzle_radius_mm * 1e-3;
    let samples = disk_samples(CUP_SAMPLES);
    let sealed: Vec<Vector2<f64>> = nozzles.iter().flat_map(|n| samples.iter().map(move |p| n + p * r)).collect();
    let da = std::f64::consts::PI * r * r / CUP_SAMPLES as f64;
    let g = &spec.gantry;
    let (a, alpha, omega) = (g.max_accel_mm_s2 * 1e-3, g.max_accel_deg_s2.to_radians(), g.max_speed_deg_s.to_radians());
    let m = model.mass_kg();
    let rh = Vector3::new(com.x, com.y, 0.0);
    let mut worst = (0.0, String::new());
    let mut consider = |accel: Vector3<f64>, alpha: f64, omega: f64, what: String| {
        let a_com = accel + Vector3::z().cross(&rh) * alpha - rh * omega * omega;
        let peak = peak_pressure(&sealed, da, com, (a_com + Vector3::new(0.0, 0.0, GRAVITY_M_S2)) * m);
        if peak > worst.0 {
            worst = (peak, what);
        }
    };
    consider(Vector3::new(0.0, 0.0, a), 0.0, 0.0, format!("lifting at {a:.1} m/s²"));
    for k in 0..16 {
        let phi = k as f64 * std::f64::consts::TAU / 16.0;
        let accel = Vector3::new(phi.cos(), phi.sin(), 0.0) * a * std::f64::consts::SQRT_2;
        for (al, om, how) in [(0.0, 0.0, ""), (alpha, 0.0, " while R accelerates"), (-alpha, 0.0, " while R accelerates"), (0.0, omega, " while R turns at full speed")] {
            consider(accel, al, om, format!("x and y at {a:.1} m/s² each{how}"));
        }
    }
    worst
}

fn holding(spec: &ScenarioFile, model: &FrameModel, plan: &CupPlan) -> FitCheck {
    let s = &spec.suction;
    let (peak, case) = worst_pressure(spec, model, plan);
    let need_kpa = peak * s.safety_factor * 1e-3;
    let margin = s.vacuum_kpa / need_kpa;
    let mass = model.mass_kg() * 1e3;
    let message = format!(
        "the frame ({mass:.1} g) needs a peak of {:.1} kPa × safety {} = {need_kpa:.1} kPa under its cups at the cell's worst acceleration ({case}); the vacuum gives {} kPa",
        peak * 1e-3,
        s.safety_factor,
        s.vacuum_kpa
    );
    if margin < 1.0 {
        FitCheck { aspect: Aspect::Holding, severity: Severity::Misfit, message: format!("{message}: the cups cannot hold it (margin {margin:.2}×)") }
    } else {
        FitCheck { aspect: Aspect::Holding, severity: Severity::Fits, message: format!("{message}: margin {margin:.1}×") }
    }
}

/// An angle reduced by quarter turns into (−45°, 45°], degrees.
fn residue(deg: f64) -> f64 {
    let r = deg.rem_euclid(90.0);
    if r > 45.0 { r - 90.0 } else { r }
}

/// The share of a uniform rotation play `±play_deg` at which the cups would have to turn beyond
/// `range_deg` to grip at `gamma_deg`, and the largest turn needed.
pub fn beyond_range(gamma_deg: f64, play_deg: f64, range_deg: f64) -> (f64, f64) {
    let n = 2001;
    let (mut beyond, mut worst) = (0usize, 0.0f64);
    for i in 0..n {
        let theta = -play_deg + 2.0 * play_deg * i as f64 / (n - 1) as f64;
        let need = residue(theta + gamma_deg);
        worst = if need.abs() > worst.abs() { need } else { worst };
        beyond += usize::from(need.abs() > range_deg);
    }
    (beyond as f64 / n as f64, worst)
}

fn cup_angle(spec: &ScenarioFile, plan: &CupPlan) -> FitCheck {
    let (range, play) = (spec.suction.adjust_range_deg, spec.placement.angle_deg);
    let g = plan.gamma_deg;
    let (share, worst) = beyond_range(g, play, range);
    let check = |severity, message| FitCheck { aspect: Aspect::CupAngle, severity, message };
    if share > 0.0 {
        let why = if plan.within_bound { String::new() } else { format!(" (no hole-free placement has |γ| ≤ {:.1}°)", plan.gamma_bound_deg) };
        return check(
            Severity::Misfit,
            format!(
                "the plan turns the cups by γ = {g:+.2}°{why}: with the ±{play}° play the pick needs up to {worst:+.2}°, beyond the cups' ±{range}° for {:.0} % of placements (they end rotation_beyond_adjust_range)",
                100.0 * share
            ),
        );
    }
    match plan.traded {
        Some([clearance, gamma]) => check(
            Severity::Note,
            format!(
                "γ = {g:+.2}° keeps the pick within the cups' ±{range}° over the ±{play}° play; it trades clearance for it: {:.2} mm here against {clearance:.2} mm at γ = {gamma:+.2}°",
                plan.clearance_mm
            ),
        ),
        None => check(Severity::Fits, format!("γ = {g:+.2}°: the pick needs at most {worst:+.2}° over the ±{play}° play, within the cups' ±{range}°")),
    }
}

fn plan_clearance(plan: &CupPlan) -> FitCheck {
    let c = plan.clearance_mm;
    let (severity, message) = if !plan.feasible || c < 0.0 {
        (Severity::Misfit, format!("no placement keeps all four cups on material (the best overlaps by {:.2} mm)", -c))
    } else if c < TIGHT_CLEARANCE_MM {
        (Severity::Note, format!("the cups clear the nearest hole or edge by only {c:.2} mm: every error of the pick beyond it leaks"))
    } else {
        (Severity::Fits, format!("the cups clear the nearest hole or edge by {c:.2} mm"))
    };
    FitCheck { aspect: Aspect::Plan, severity, message: format!("{message} (plan from the {})", plan.source) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_share_beyond_the_range_is_the_part_of_the_play_past_it() {
        // Issue 11's plan: γ = −13.7° with a ±4° play and ±15° cups: θ < −1.3° needs more.
        let (share, worst) = beyond_range(-13.7, 4.0, 15.0);
        assert!((share - 2.7 / 8.0).abs() < 0.01 && (worst + 17.7).abs() < 1e-9, "{share} {worst}");
        assert_eq!(beyond_range(-10.0, 4.0, 15.0).0, 0.0);
        // Quarter turns: a cup square at 80° grips as one at −10°.
        assert_eq!(beyond_range(80.0, 4.0, 15.0).0, 0.0);
    }
}
