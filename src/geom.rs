//! 2D shapes shared by meshes, colliders and the grasp search.
//!
//! Everything here is unit-agnostic `f64` geometry: the frame model stores metres, the grasp
//! planner works in pixels. Polygons are closed implicitly (the last vertex connects to the
//! first) and [`Shape::to_polygon`] returns them counter-clockwise.

use nalgebra::{Point2, Vector2};

/// A 2D point.
pub type P2 = Point2<f64>;

/// A planar shape: a frame outline or one of its holes.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A disk.
    Circle {
        /// Centre.
        center: P2,
        /// Radius.
        radius: f64,
    },
    /// A stadium: a rectangle with semicircular ends. `length` is the overall length along the
    /// axis (end to end), `width` the diameter of the ends.
    Slot {
        /// Centre.
        center: P2,
        /// Overall length along the axis.
        length: f64,
        /// Width (end diameter).
        width: f64,
        /// Axis angle from +x, radians, counter-clockwise.
        angle: f64,
    },
    /// A rectangle of size `[length, width]` with optionally rounded corners.
    Rect {
        /// Centre.
        center: P2,
        /// `[length along the axis, width across it]`.
        size: [f64; 2],
        /// Axis angle from +x, radians, counter-clockwise.
        angle: f64,
        /// Corner radius (0 for sharp corners).
        corner_radius: f64,
    },
    /// A simple polygon.
    Polygon(Polygon),
}

impl Shape {
    /// The exact area.
    pub fn area(&self) -> f64 {
        match self {
            Shape::Circle { radius, .. } => std::f64::consts::PI * radius * radius,
            Shape::Slot { length, width, .. } => {
                let r = width / 2.0;
                (length - width) * width + std::f64::consts::PI * r * r
            }
            Shape::Rect { size, corner_radius, .. } => {
                let r = *corner_radius;
                size[0] * size[1] - (4.0 - std::f64::consts::PI) * r * r
            }
            Shape::Polygon(p) => p.area().abs(),
        }
    }

    /// The centre of a parametric shape, or the centroid of a polygon.
    pub fn center(&self) -> P2 {
        match self {
            Shape::Circle { center, .. } | Shape::Slot { center, .. } | Shape::Rect { center, .. } => *center,
            Shape::Polygon(p) => p.centroid(),
        }
    }

    /// The shape as a counter-clockwise polygon whose edges deviate from the true boundary by at
    /// most `max_sagitta` (the chord error of tessellated arcs). Vertices lie on the boundary.
    pub fn to_polygon(&self, max_sagitta: f64) -> Polygon {
        match self {
            Shape::Circle { center, radius } => {
                let n = arc_segments(*radius, std::f64::consts::TAU, max_sagitta).max(8);
                Polygon::new(
                    (0..n)
                        .map(|i| {
                            let a = std::f64::consts::TAU * i as f64 / n as f64;
                            center + Vector2::new(a.cos(), a.sin()) * *radius
                        })
                        .collect(),
                )
            }
            Shape::Slot { center, length, width, angle } => {
                let r = width / 2.0;
                let half = ((length - width) / 2.0).max(0.0);
                let local = rounded_box(half, 0.0, r, max_sagitta);
                Polygon::new(local.into_iter().map(|p| transform(p, *center, *angle)).collect())
            }
            Shape::Rect { center, size, angle, corner_radius } => {
                let r = corner_radius.clamp(0.0, size[0].min(size[1]) / 2.0);
                let local = rounded_box(size[0] / 2.0 - r, size[1] / 2.0 - r, r, max_sagitta);
                Polygon::new(local.into_iter().map(|p| transform(p, *center, *angle)).collect())
            }
            Shape::Polygon(p) => p.counter_clockwise(),
        }
    }

    /// Whether `p` lies inside the shape (the boundary counts as inside).
    pub fn contains(&self, p: P2) -> bool {
        self.signed_distance(p) <= 0.0
    }

    /// Signed distance from `p` to the boundary: negative inside, positive outside.
    pub fn signed_distance(&self, p: P2) -> f64 {
        match self {
            Shape::Circle { center, radius } => (p - center).norm() - radius,
            Shape::Slot { center, length, width, angle } => {
                let q = untransform(p, *center, *angle);
                let half = ((length - width) / 2.0).max(0.0);
                let dx = (q.x.abs() - half).max(0.0);
                (dx * dx + q.y * q.y).sqrt() - width / 2.0
            }
            Shape::Rect { center, size, angle, corner_radius } => {
                let q = untransform(p, *center, *angle);
                let r = corner_radius.clamp(0.0, size[0].min(size[1]) / 2.0);
                let dx = q.x.abs() - (size[0] / 2.0 - r);
                let dy = q.y.abs() - (size[1] / 2.0 - r);
                let outside = Vector2::new(dx.max(0.0), dy.max(0.0)).norm();
                outside + dx.max(dy).min(0.0) - r
            }
            Shape::Polygon(poly) => {
                let d = poly.boundary_distance(p);
                if poly.contains(p) { -d } else { d }
            }
        }
    }

    /// Axis-aligned bounding box `(min, max)`.
    pub fn bounding_box(&self) -> (P2, P2) {
        match self {
            Shape::Circle { center, radius } => {
                (center - Vector2::repeat(*radius), center + Vector2::repeat(*radius))
            }
            _ => self.to_polygon(f64::INFINITY).bounding_box(),
        }
    }
}

/// Number of equal segments that approximate an arc of `radius` spanning `sweep` radians with a
/// chord error of at most `max_sagitta`.
pub fn arc_segments(radius: f64, sweep: f64, max_sagitta: f64) -> usize {
    if radius <= 0.0 || sweep <= 0.0 {
        return 1;
    }
    let ratio = (1.0 - max_sagitta / radius).clamp(-1.0, 1.0);
    let max_step = 2.0 * ratio.acos();
    if max_step <= 0.0 { 4096 } else { ((sweep / max_step).ceil() as usize).clamp(1, 4096) }
}

/// A box with half extents `(hx, hy)` grown by corner arcs of radius `r`, counter-clockwise,
/// centred at the origin. With `hy = 0` it is a stadium.
fn rounded_box(hx: f64, hy: f64, r: f64, max_sagitta: f64) -> Vec<P2> {
    let corners = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)];
    if r <= 0.0 {
        return corners.iter().map(|&(x, y)| P2::new(x, y)).collect();
    }
    let n = arc_segments(r, std::f64::consts::FRAC_PI_2, max_sagitta).max(2);
    let mut pts = Vec::with_capacity(4 * (n + 1));
    for (k, &(cx, cy)) in corners.iter().enumerate() {
        let start = k as f64 * std::f64::consts::FRAC_PI_2;
        for i in 0..=n {
            // Skip the duplicate point where two arcs meet on a degenerate (zero-length) side.
            if i == 0 && k > 0 && ((k % 2 == 1 && hx == 0.0) || (k % 2 == 0 && hy == 0.0)) {
                continue;
            }
            let a = start + std::f64::consts::FRAC_PI_2 * i as f64 / n as f64;
            pts.push(P2::new(cx + r * a.cos(), cy + r * a.sin()));
        }
    }
    // The last arc ends where the first began (to rounding, relative to the size).
    if (hy == 0.0 || hx == 0.0)
        && let (Some(first), Some(last)) = (pts.first(), pts.last())
        && (first - last).norm() < 1e-12 * (hx + hy + r)
    {
        pts.pop();
    }
    pts
}

fn transform(p: P2, center: P2, angle: f64) -> P2 {
    let (s, c) = angle.sin_cos();
    P2::new(center.x + c * p.x - s * p.y, center.y + s * p.x + c * p.y)
}

fn untransform(p: P2, center: P2, angle: f64) -> P2 {
    let (s, c) = angle.sin_cos();
    let d = p - center;
    P2::new(c * d.x + s * d.y, -s * d.x + c * d.y)
}

/// A closed polygon (the last vertex joins the first).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    /// The vertices, in order.
    pub points: Vec<P2>,
}

impl Polygon {
    /// A polygon from its vertices.
    pub fn new(points: Vec<P2>) -> Self {
        Polygon { points }
    }

    /// Signed area: positive when counter-clockwise.
    pub fn area(&self) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.points[i], self.points[(i + 1) % n]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0
    }

    /// The area centroid.
    pub fn centroid(&self) -> P2 {
        let n = self.points.len();
        let (mut cx, mut cy, mut a2) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            let cross = a.x * b.y - b.x * a.y;
            a2 += cross;
            cx += (a.x + b.x) * cross;
            cy += (a.y + b.y) * cross;
        }
        if a2.abs() < f64::EPSILON {
            let s = self.points.iter().fold(Vector2::zeros(), |acc, p| acc + p.coords);
            return P2::from(s / n.max(1) as f64);
        }
        P2::new(cx / (3.0 * a2), cy / (3.0 * a2))
    }

    /// The same polygon, counter-clockwise.
    pub fn counter_clockwise(&self) -> Polygon {
        let mut p = self.clone();
        if p.area() < 0.0 {
            p.points.reverse();
        }
        p
    }

    /// The edges as `(start, end)` pairs.
    pub fn edges(&self) -> impl Iterator<Item = (P2, P2)> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Whether `p` is inside (even-odd rule).
    pub fn contains(&self, p: P2) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Unsigned distance from `p` to the nearest edge.
    pub fn boundary_distance(&self, p: P2) -> f64 {
        self.edges().map(|(a, b)| point_segment_distance(p, a, b)).fold(f64::INFINITY, f64::min)
    }

    /// Axis-aligned bounding box `(min, max)`.
    pub fn bounding_box(&self) -> (P2, P2) {
        let mut lo = P2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = P2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in &self.points {
            lo = P2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = P2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        (lo, hi)
    }

    /// The first pair of non-adjacent edges that cross or touch, as edge indices, if any.
    /// `None` means the polygon is simple (given at least three distinct vertices).
    pub fn self_intersection(&self) -> Option<(usize, usize)> {
        let n = self.points.len();
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[(i + 1) % n]);
            for j in i + 1..n {
                let adjacent = j == i + 1 || (i == 0 && j == n - 1);
                if adjacent {
                    continue;
                }
                let (c, d) = (self.points[j], self.points[(j + 1) % n]);
                if segments_intersect(a, b, c, d) {
                    return Some((i, j));
                }
            }
        }
        None
    }
}

/// Distance from `p` to the segment `ab`.
pub fn point_segment_distance(p: P2, a: P2, b: P2) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 { ((p - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + ab * t)).norm()
}

fn orient(a: P2, b: P2, c: P2) -> f64 {
    (b - a).perp(&(c - a))
}

/// Whether the closed segments `ab` and `cd` share a point.
pub fn segments_intersect(a: P2, b: P2, c: P2, d: P2) -> bool {
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0)) && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0)) {
        return true;
    }
    let on = |p: P2, q: P2, r: P2, o: f64| {
        o == 0.0 && r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    on(c, d, a, d1) || on(c, d, b, d2) || on(a, b, c, d3) || on(a, b, d, d4)
}

/// Distance between two segments (0 when they intersect).
pub fn segment_segment_distance(a: P2, b: P2, c: P2, d: P2) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

/// Smallest distance between the boundaries of two polygons (0 when they cross).
pub fn boundary_gap(a: &Polygon, b: &Polygon) -> f64 {
    let mut best = f64::INFINITY;
    for (p, q) in a.edges() {
        for (r, s) in b.edges() {
            best = best.min(segment_segment_distance(p, q, r, s));
            if best == 0.0 {
                return 0.0;
            }
        }
    }
    best
}

/// Index of the mark point p4 of seed 000 (Fig. 10b, eq. 12) among the four corners of a frame's
/// rectangle, in image axes (u right, v down): the corner furthest along the frame's axis (the
/// long side's direction `axis_angle_rad`, from +u towards +v) plus across it towards the axis
/// turned by +90° (towards +v while the axis points to +u), i.e. the largest sum of the two
/// frame-local coordinates about `center`. That is the lower-right corner while the axis lies
/// within 45° of +u, and the same corner of the frame at any angle, as the vision's corner order
/// and the grasp planner both need. `corners` may come in any order; 0 when it is empty.
pub fn mark_corner_index(corners: &[[f64; 2]], center: [f64; 2], axis_angle_rad: f64) -> usize {
    let (c, s) = (axis_angle_rad.cos(), axis_angle_rad.sin());
    let along_plus_across = |p: &[f64; 2]| {
        let (du, dv) = (p[0] - center[0], p[1] - center[1]);
        (du * c + dv * s) + (-du * s + dv * c)
    };
    (0..corners.len()).max_by(|&i, &j| along_plus_across(&corners[i]).total_cmp(&along_plus_across(&corners[j]))).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shapes() -> Vec<Shape> {
        vec![
            Shape::Circle { center: P2::new(1.0, 2.0), radius: 3.0 },
            Shape::Slot { center: P2::new(-1.0, 0.5), length: 12.0, width: 4.0, angle: 0.3 },
            Shape::Rect { center: P2::new(0.0, 0.0), size: [30.0, 20.0], angle: -0.2, corner_radius: 3.0 },
            Shape::Rect { center: P2::new(5.0, 5.0), size: [10.0, 6.0], angle: 1.0, corner_radius: 0.0 },
        ]
    }

    #[test]
    fn tessellated_area_converges_to_exact_area() {
        for s in shapes() {
            let poly = s.to_polygon(1e-6);
            let rel = (poly.area() - s.area()).abs() / s.area();
            assert!(poly.area() > 0.0, "{s:?} must be counter-clockwise");
            assert!(rel < 1e-5, "{s:?}: polygon area {} vs exact {}", poly.area(), s.area());
        }
    }

    #[test]
    fn tessellation_respects_the_chord_error() {
        for s in shapes() {
            let tol = 1e-3;
            let poly = s.to_polygon(tol);
            for (a, b) in poly.edges() {
                let mid = P2::from((a.coords + b.coords) / 2.0);
                assert!(s.signed_distance(a).abs() < 1e-9, "vertex off the boundary of {s:?}");
                assert!(s.signed_distance(mid).abs() <= tol * 1.0001, "chord too far from {s:?}");
            }
        }
    }

    #[test]
    fn signed_distance_agrees_with_the_polygon() {
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for s in shapes() {
            let poly = Shape::Polygon(s.to_polygon(1e-7));
            for _ in 0..500 {
                let p = P2::new(next() * 40.0 - 20.0, next() * 40.0 - 20.0);
                let (d1, d2) = (s.signed_distance(p), poly.signed_distance(p));
                assert!((d1 - d2).abs() < 1e-5, "{s:?} at {p}: {d1} vs {d2}");
            }
        }
    }

    #[test]
    fn slot_polygons_are_simple_at_any_scale() {
        // The last arc's end met the first arc's start only to rounding, which for a slot 20
        // units wide left a near-duplicate vertex (a self-touching polygon).
        for scale in [1e-3, 1.0, 20.0, 1e3] {
            let slot = Shape::Slot { center: P2::new(-50.0 * scale, -300.0 * scale), length: 320.0 * scale, width: 20.0 * scale, angle: 0.0 };
            let poly = slot.to_polygon(0.01 * scale);
            assert_eq!(poly.self_intersection(), None, "scale {scale}: {} vertices", poly.points.len());
        }
    }

    #[test]
    fn bow_tie_is_not_simple_and_square_is() {
        let square = Polygon::new(vec![P2::new(0.0, 0.0), P2::new(1.0, 0.0), P2::new(1.0, 1.0), P2::new(0.0, 1.0)]);
        assert_eq!(square.self_intersection(), None);
        let bow = Polygon::new(vec![P2::new(0.0, 0.0), P2::new(1.0, 1.0), P2::new(1.0, 0.0), P2::new(0.0, 1.0)]);
        assert!(bow.self_intersection().is_some());
    }

    #[test]
    fn boundary_gap_of_separated_and_crossing_circles() {
        let a = Shape::Circle { center: P2::new(0.0, 0.0), radius: 1.0 }.to_polygon(1e-8);
        let b = Shape::Circle { center: P2::new(3.0, 0.0), radius: 1.0 }.to_polygon(1e-8);
        let c = Shape::Circle { center: P2::new(1.5, 0.0), radius: 1.0 }.to_polygon(1e-8);
        assert!((boundary_gap(&a, &b) - 1.0).abs() < 1e-6);
        assert_eq!(boundary_gap(&a, &c), 0.0);
    }

    #[test]
    fn mark_corner_is_the_same_corner_of_the_frame_at_any_angle() {
        // A 80 × 40 rectangle; its mark corner in frame-local axes is (+40, +20).
        for k in -179..=179 {
            let a = (k as f64).to_radians();
            let (c, s) = (a.cos(), a.sin());
            let at = |x: f64, y: f64| [10.0 + x * c - y * s, -5.0 + x * s + y * c];
            let corners = [at(-40.0, 20.0), at(40.0, -20.0), at(40.0, 20.0), at(-40.0, -20.0)];
            assert_eq!(mark_corner_index(&corners, [10.0, -5.0], a), 2, "axis at {k}°");
        }
    }
}
