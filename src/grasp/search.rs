//! The two grasp searches over the constrained domain of eqs. 2–6, in the frame-horizontal
//! coordinates of Section 4.2.2 (origin at the frame's centre, +x along its axis).

use std::f64::consts::{FRAC_1_SQRT_2, PI};

use nalgebra::{Rotation2, Vector2};

use super::area::{circle_circle_area, circle_polygon_area};
use super::indexed::IndexedPolygon;
use super::{GraspError, GraspInput, GraspPlan, HoleShape, NozzleSquare, SearchMode, SearchParams};
use crate::geom::{P2, Polygon};

/// Clearances closer than this fraction of the cup radius count as equal (the first in the
/// search order, the one nearer the centre, wins): about the offline vision's measurement error,
/// so that noise does not flip the choice between near-equal placements.
pub(super) const CLEARANCE_TIE: f64 = 0.01;
/// A cup whose clearance is at least minus this fraction of its radius touches at most: its
/// overlap S is rounding (far below [`area_tolerance`]).
const CONTACT: f64 = 1e-9;
/// At most this many lattice nodes (rotations × translations) in one search.
const MAX_NODES: f64 = 4.0e6;

/// A hole in frame-horizontal coordinates with its bounding circle.
#[derive(Debug, Clone)]
struct Hole {
    kind: HoleKind,
    /// Bounding circle: every point of the hole lies within `reach` of `center`.
    center: P2,
    reach: f64,
}

#[derive(Debug, Clone)]
enum HoleKind {
    Circle(f64),
    Polygon(IndexedPolygon),
}

impl Hole {
    /// Area of the cup (`c`, `r`) over the hole.
    fn overlap(&self, c: P2, r: f64) -> f64 {
        if (c - self.center).norm() >= r + self.reach {
            return 0.0;
        }
        match &self.kind {
            HoleKind::Circle(radius) => circle_circle_area(c, r, self.center, *radius),
            HoleKind::Polygon(p) => {
                let inside = p.contains(c);
                if p.distance(c, r) >= r {
                    return if inside { PI * r * r } else { 0.0 };
                }
                circle_polygon_area(c, r, &p.polygon)
            }
        }
    }

    /// Signed distance from `c` to the hole's edge (negative inside), or a lower bound of it
    /// when that bound is at least `enough`.
    fn distance(&self, c: P2, enough: f64) -> f64 {
        let d = (c - self.center).norm();
        match &self.kind {
            HoleKind::Circle(radius) => d - radius,
            HoleKind::Polygon(p) => {
                if d - self.reach >= enough {
                    return d - self.reach;
                }
                if p.contains(c) { -p.distance(c, f64::INFINITY) } else { p.distance(c, enough) }
            }
        }
    }
}

/// The measured frame turned horizontal, with the nozzle square, ready to evaluate placements.
#[derive(Debug, Clone)]
pub(super) struct Scene {
    holes: Vec<Hole>,
    outline: IndexedPolygon,
    square: NozzleSquare,
    /// Frame centre and axis angle in the image, to map results back.
    center: P2,
    theta: f64,
    /// The mark point `p4`, in the image.
    p4: P2,
}

impl Scene {
    /// Pre-rotate the measured frame by −θ about its centre (Section 4.2.2).
    pub(super) fn new(input: &GraspInput, square: &NozzleSquare) -> Scene {
        let o = &input.outline;
        let to_local = Rotation2::new(-o.angle_rad);
        let local = |p: &P2| P2::from(to_local * (p - o.center));
        let local_poly = |p: &Polygon| Polygon::new(p.points.iter().map(local).collect()).counter_clockwise();
        let holes = input
            .holes
            .iter()
            .map(|h| match h {
                HoleShape::Circle { center, radius } => Hole { kind: HoleKind::Circle(*radius), center: local(center), reach: *radius },
                HoleShape::Polygon(p) => {
                    let poly = local_poly(p);
                    let (lo, hi) = poly.bounding_box();
                    let center = P2::from((lo.coords + hi.coords) / 2.0);
                    let reach = poly.points.iter().map(|q| (q - center).norm()).fold(0.0, f64::max);
                    Hole { kind: HoleKind::Polygon(IndexedPolygon::new(poly)), center, reach }
                }
            })
            .collect();
        let outline = IndexedPolygon::new(match &o.contour {
            Some(c) => local_poly(c),
            None => rectangle(&o.corners.map(|c| local(&c))),
        });
        let corners = o.corners.map(|c| [c.x, c.y]);
        let p4 = o.corners[crate::geom::mark_corner_index(&corners, [o.center.x, o.center.y], o.angle_rad)];
        Scene { holes, outline, square: *square, center: o.center, theta: o.angle_rad, p4 }
    }

    /// The same scene keeping only the holes that reach within `margin` of where a cup can be
    /// (the cropped search domain of Figure 8d, grown by `margin`).
    fn cropped(&self, params: &SearchParams, margin: f64) -> Scene {
        let reach = FRAC_1_SQRT_2 * self.square.pitch;
        let hx = params.max_translation + reach + self.square.radius + margin;
        let hy = reach + self.square.radius + margin;
        let keep = |h: &&Hole| h.center.x.abs() - h.reach <= hx && h.center.y.abs() - h.reach <= hy;
        Scene { holes: self.holes.iter().filter(keep).cloned().collect(), outline: self.outline.clone(), ..*self }
    }

    /// Cup centres for the square at offset `t` along the axis and rotation `gamma`, numbered
    /// as in eqs. 3–6.
    fn cups(&self, t: f64, gamma: f64) -> [P2; 4] {
        let h = self.square.pitch / 2.0;
        let rot = Rotation2::new(gamma);
        [(h, h), (-h, h), (-h, -h), (h, -h)].map(|(x, y)| P2::new(t, 0.0) + rot * Vector2::new(x, y))
    }

    /// S: the cups' area over holes and beyond the outline.
    fn overlap(&self, cups: &[P2; 4]) -> f64 {
        let r = self.square.radius;
        cups.iter()
            .map(|&c| {
                let holes: f64 = self.holes.iter().map(|h| h.overlap(c, r)).sum();
                let on_outline = self.outline.contains(c) && self.outline.distance(c, r) >= r;
                let outside = if on_outline { 0.0 } else { PI * r * r - circle_polygon_area(c, r, &self.outline.polygon) };
                holes + outside
            })
            .sum()
    }

    /// Smallest signed distance from a cup's edge to a hole's edge or the outline's edge
    /// (negative when a cup overlaps). Returns early with a value below `floor` as soon as the
    /// result is known to be below it.
    fn clearance(&self, cups: &[P2; 4], floor: f64) -> f64 {
        let r = self.square.radius;
        let mut best = f64::INFINITY;
        for &c in cups {
            let edge = if self.outline.contains(c) { self.outline.distance(c, best + r) } else { -self.outline.distance(c, f64::INFINITY) };
            best = best.min(edge - r);
            for h in &self.holes {
                best = best.min(h.distance(c, best + r) - r);
                if best < floor {
                    return best;
                }
            }
            if best < floor {
                return best;
            }
        }
        best
    }

    /// The plan for a placement.
    fn plan(&self, mode: SearchMode, full: &Scene, t: f64, gamma: f64, nodes: usize) -> GraspPlan {
        let cups = self.cups(t, gamma);
        let s = full.overlap(&cups);
        let feasible = s <= area_tolerance(&self.square);
        let overlap_area = if feasible { 0.0 } else { s };
        let clearance = full.clearance(&cups, f64::NEG_INFINITY);
        let to_image = Rotation2::new(self.theta);
        let image = |p: P2| self.center + to_image * p.coords;
        let center = image(P2::new(t, 0.0));
        let d = self.p4 - center;
        GraspPlan {
            mode,
            center,
            offset: t,
            gamma,
            angle: self.theta + gamma,
            nozzles: cups.map(image),
            overlap_area,
            clearance,
            nodes_searched: nodes,
            feasible,
            d_offline: d.norm(),
            vartheta: d.y.atan2(d.x),
        }
    }
}

/// The rectangle through four corners given in any order, counter-clockwise.
fn rectangle(corners: &[P2; 4]) -> Polygon {
    let mid = P2::from(corners.iter().fold(Vector2::zeros(), |s, c| s + c.coords) / 4.0);
    let mut pts = corners.to_vec();
    pts.sort_by(|a, b| (a.y - mid.y).atan2(a.x - mid.x).total_cmp(&(b.y - mid.y).atan2(b.x - mid.x)));
    Polygon::new(pts)
}

/// S below this counts as zero (rounding of the exact areas at tangency).
fn area_tolerance(square: &NozzleSquare) -> f64 {
    1e-9 * square.radius * square.radius
}

/// Eqs. 3–6: the frame's centre (the origin) strictly inside the nozzle square, each nozzle
/// on its side of it.
fn constraints_hold(cups: &[P2; 4]) -> bool {
    let [n1, n2, n3, n4] = cups;
    n1.x > 0.0 && n4.x > 0.0 && n2.x < 0.0 && n3.x < 0.0 && n1.y > 0.0 && n2.y > 0.0 && n3.y < 0.0 && n4.y < 0.0
}

/// Steps `0, +1, −1, +2, −2, …` up to ±`max / step`.
fn alternating(step: f64, max: f64) -> impl Iterator<Item = f64> + Clone {
    let n = (max / step + 1e-9).floor() as i64;
    (0..=2 * n).map(move |i| if i == 0 { 0.0 } else if i % 2 == 1 { step * ((i + 1) / 2) as f64 } else { -step * (i / 2) as f64 })
}

/// The constrained lattice in the order of Figure 7: at each position along the axis (the frame
/// centre, then ±ω, ±2ω, … alternately) every rotation (0, then δ clockwise, δ counter-
/// clockwise, 2δ, …), keeping only nodes that satisfy eqs. 3–6.
fn lattice<'a>(scene: &'a Scene, params: &SearchParams) -> impl Iterator<Item = (f64, f64, [P2; 4])> + 'a {
    let rotations = alternating(params.delta_rad, params.max_rotation_rad);
    alternating(params.omega, params.max_translation)
        .flat_map(move |t| rotations.clone().map(move |g| (t, g)))
        .map(|(t, g)| (t, g, scene.cups(t, g)))
        .filter(|(_, _, cups)| constraints_hold(cups))
}

/// Seed 000's search: the first lattice node with S = 0, else the least-S node. S = 0 is
/// tested as "no cup reaches into a hole or past the outline" (clearance ≥ 0, up to
/// [`CONTACT`]), which is the same predicate found with distances alone; the exact areas are
/// computed only when no node has S = 0.
pub(super) fn paper(full: &Scene, params: &SearchParams) -> GraspPlan {
    let scene = full.cropped(params, 0.0);
    let contact = -CONTACT * scene.square.radius;
    let mut nodes = 0;
    for (t, g, cups) in lattice(&scene, params) {
        nodes += 1;
        if scene.clearance(&cups, contact) >= contact {
            return scene.plan(SearchMode::Paper, full, t, g, nodes);
        }
    }
    // The same nodes again (not counted twice), now for their areas.
    let mut best = (f64::INFINITY, 0.0, 0.0);
    for (t, g, cups) in lattice(&scene, params) {
        let s = scene.overlap(&cups);
        if s < best.0 {
            best = (s, t, g);
        }
    }
    scene.plan(SearchMode::Paper, full, best.1, best.2, nodes)
}

/// The S = 0 placement with the largest clearance (capped at `params.clearance_cap`), nearest
/// the centre among equals: a scan of the lattice in the paper's order, then a pattern search
/// below the lattice's spacing and a slide towards the centre within the tie. Without any S = 0
/// node, the paper's least-S node.
pub(super) fn max_clearance(full: &Scene, params: &SearchParams) -> GraspPlan {
    let cap = params.clearance_cap;
    let scene = full.cropped(params, cap);
    let tie = CLEARANCE_TIE * scene.square.radius;
    let score = |cups: &[P2; 4], floor: f64| scene.clearance(cups, floor).min(cap);
    let mut best: Option<(f64, f64, f64)> = None;
    let mut nodes = 0;
    for (t, g, cups) in lattice(&scene, params) {
        nodes += 1;
        let floor = best.map_or(-CONTACT * scene.square.radius, |b| b.0 + tie);
        let c = score(&cups, floor);
        if c >= floor && best.is_none_or(|b| c > b.0 + tie) {
            best = Some((c, t, g));
            if c >= cap - tie {
                break;
            }
        }
    }
    let Some((mut c, mut t, mut g)) = best else {
        let mut plan = paper(full, params);
        plan.mode = SearchMode::MaxClearance;
        plan.nodes_searched = nodes;
        return plan;
    };
    // Below the lattice's spacing: the score at a node of the constrained domain, if at least
    // `floor`.
    let mut probe = |t: f64, g: f64, floor: f64| {
        let cups = scene.cups(t, g);
        if t.abs() > params.max_translation || g.abs() > params.max_rotation_rad || !constraints_hold(&cups) {
            return None;
        }
        nodes += 1;
        Some(score(&cups, floor)).filter(|&c| c >= floor)
    };
    // Hill-climb from the chosen node. Gains under the tie do not count either: on a ridge of
    // equal clearance noise would otherwise walk the square away.
    let (mut step_t, mut step_g) = (params.omega / 2.0, params.delta_rad / 2.0);
    while c < cap - tie && step_t > params.omega / 64.0 {
        let moves = [(step_t, 0.0), (-step_t, 0.0), (0.0, step_g), (0.0, -step_g)];
        match moves.iter().find_map(|&(dt, dg)| probe(t + dt, g + dg, c + tie).map(|nc| (nc, t + dt, g + dg))) {
            Some(better) => (c, t, g) = better,
            None => (step_t, step_g) = (step_t / 2.0, step_g / 2.0),
        }
    }
    // Then slide towards the centre (and γ = 0) while the clearance stays within the tie.
    let keep = c - tie;
    for k in 1..=6 {
        let (step_t, step_g) = (params.omega / f64::from(1 << k), params.delta_rad / f64::from(1 << k));
        loop {
            let nt = t - step_t * t.signum();
            let slid_t = t.abs() >= step_t && probe(nt, g, keep).is_some();
            if slid_t {
                t = nt;
            }
            let ng = g - step_g * g.signum();
            let slid_g = g.abs() >= step_g && probe(t, ng, keep).is_some();
            if slid_g {
                g = ng;
            }
            if !slid_t && !slid_g {
                break;
            }
        }
    }
    scene.plan(SearchMode::MaxClearance, full, t, g, nodes)
}

/// Check the input for values the search cannot use.
pub(super) fn validate(input: &GraspInput, square: &NozzleSquare, params: &SearchParams) -> Result<(), GraspError> {
    let bad = |field: &str, problem: &str| Err(GraspError::Invalid { field: field.to_string(), problem: problem.to_string() });
    let finite = |p: &P2| p.x.is_finite() && p.y.is_finite();
    let o = &input.outline;
    if !finite(&o.center) || !o.angle_rad.is_finite() || !o.corners.iter().all(finite) {
        return bad("outline", "a coordinate or the angle is not finite");
    }
    if rectangle(&o.corners).area() <= 0.0 {
        return bad("outline.corners", "the corners enclose no area");
    }
    if let Some(c) = &o.contour
        && (c.points.len() < 3 || !c.points.iter().all(finite) || c.area() == 0.0)
    {
        return bad("outline.contour", "not a polygon with at least 3 finite vertices and an area");
    }
    for (i, h) in input.holes.iter().enumerate() {
        let ok = match h {
            HoleShape::Circle { center, radius } => finite(center) && radius.is_finite() && *radius > 0.0,
            HoleShape::Polygon(p) => p.points.len() >= 3 && p.points.iter().all(finite),
        };
        if !ok {
            return bad(&format!("holes[{i}]"), "not a circle with a finite positive radius or a polygon with at least 3 finite vertices");
        }
    }
    if !(square.radius.is_finite() && square.radius > 0.0 && square.pitch.is_finite() && square.pitch > 2.0 * square.radius) {
        return bad("square", "the cup radius must be positive and less than half the pitch");
    }
    let positive = [(params.delta_rad, "params.delta_rad"), (params.omega, "params.omega")];
    for (v, field) in positive {
        if !(v.is_finite() && v > 0.0) {
            return bad(field, "must be a finite number > 0");
        }
    }
    let non_negative = [
        (params.max_rotation_rad, "params.max_rotation_rad"),
        (params.max_translation, "params.max_translation"),
        (params.clearance_cap, "params.clearance_cap"),
    ];
    for (v, field) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return bad(field, "must be a finite number >= 0");
        }
    }
    let nodes = (2.0 * params.max_rotation_rad / params.delta_rad + 1.0) * (2.0 * params.max_translation / params.omega + 1.0);
    if nodes > MAX_NODES {
        return bad("params", &format!("{nodes:.0} lattice nodes; at most {MAX_NODES:.0} (raise delta_rad or omega)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lattice_visits_the_centre_first_then_rotations_then_translations() {
        let v: Vec<f64> = alternating(1.0, 2.5).collect();
        assert_eq!(v, [0.0, 1.0, -1.0, 2.0, -2.0]);
    }

    #[test]
    fn constraints_admit_the_centred_square_and_reject_a_shift_by_half_the_pitch() {
        let square = NozzleSquare { pitch: 36.0, radius: 4.0 };
        let corners = [P2::new(-70.0, -35.0), P2::new(70.0, -35.0), P2::new(70.0, 35.0), P2::new(-70.0, 35.0)];
        let input = GraspInput {
            outline: super::super::OutlineMeasure { center: P2::origin(), angle_rad: 0.0, corners, contour: None },
            holes: vec![],
        };
        let scene = Scene::new(&input, &square);
        assert!(constraints_hold(&scene.cups(0.0, 0.0)));
        assert!(constraints_hold(&scene.cups(17.9, 0.0)));
        assert!(!constraints_hold(&scene.cups(18.0, 0.0)));
        assert!(!constraints_hold(&scene.cups(0.0, 46f64.to_radians())));
    }
}
