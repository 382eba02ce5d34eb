//! Geometric fits on point sets in image coordinates (pixel (0, 0) = centre of the top-left
//! pixel, u right, v down): convex hull, minimum-area rectangle, minimum enclosing circle (Welzl),
//! algebraic and geometric circle fits, total-least-squares lines.

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::PointPx;

/// A rotated rectangle in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RotatedRect {
    /// Centre [u, v], px.
    pub center: PointPx,
    /// Angle of the long side against the +u axis, degrees in (-90, 90]; positive turns from +u
    /// towards +v (clockwise on screen).
    pub angle_deg: f64,
    /// Long side, px.
    pub length: f64,
    /// Short side, px.
    pub width: f64,
}

impl RotatedRect {
    /// The four corners p1..p4: p4 is the mark point ([`crate::geom::mark_corner_index`]: the
    /// lower-right corner while the long side lies within 45° of +u, the same corner of the frame
    /// at any angle), and p1, p2, p3, p4 run clockwise on screen, so p1→p4 runs along the long side
    /// (the bottom side; seed 000 Fig. 10b, eq. 7).
    pub fn corners(&self) -> [PointPx; 4] {
        let a = self.angle_deg.to_radians();
        let (ax, ay) = (a.cos(), a.sin());
        let long = [ax * self.length / 2.0, ay * self.length / 2.0];
        let short = [-ay * self.width / 2.0, ax * self.width / 2.0];
        let c = self.center;
        let mut pts: Vec<PointPx> = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
            .iter()
            .map(|(s, t)| [c[0] + s * long[0] + t * short[0], c[1] + s * long[1] + t * short[1]])
            .collect();
        // Sort clockwise on screen (v down): increasing atan2(v, u) about the centre.
        pts.sort_by(|p, q| {
            let ap = (p[1] - c[1]).atan2(p[0] - c[0]);
            let aq = (q[1] - c[1]).atan2(q[0] - c[0]);
            ap.total_cmp(&aq)
        });
        let lr = crate::geom::mark_corner_index(&pts, c, a);
        [pts[(lr + 1) % 4], pts[(lr + 2) % 4], pts[(lr + 3) % 4], pts[lr]]
    }
}

/// Convex hull (Andrew's monotone chain), counter-clockwise in (u, v) axes, without collinear
/// points. Fewer than three distinct points are returned as they are.
pub fn convex_hull(points: &[PointPx]) -> Vec<PointPx> {
    let mut pts: Vec<PointPx> = points.iter().copied().filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: PointPx, a: PointPx, b: PointPx| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut hull: Vec<PointPx> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &PointPx>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Minimum-area enclosing rectangle of a point set: one side lies on a convex-hull edge, so every
/// hull edge direction is tried (rotating calipers over the float hull). `None` for fewer than
/// three non-collinear points.
pub fn min_area_rect(points: &[PointPx]) -> Option<RotatedRect> {
    let hull = convex_hull(points);
    if hull.len() < 3 {
        return None;
    }
    let mut best: Option<(f64, RotatedRect)> = None;
    for i in 0..hull.len() {
        let (p, q) = (hull[i], hull[(i + 1) % hull.len()]);
        let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
        let n = dx.hypot(dy);
        let (ex, ey) = (dx / n, dy / n);
        let (mut s0, mut s1, mut t0, mut t1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for h in &hull {
            let s = h[0] * ex + h[1] * ey;
            let t = -h[0] * ey + h[1] * ex;
            s0 = s0.min(s);
            s1 = s1.max(s);
            t0 = t0.min(t);
            t1 = t1.max(t);
        }
        let area = (s1 - s0) * (t1 - t0);
        if best.as_ref().is_none_or(|(a, _)| area < *a) {
            let (sc, tc) = ((s0 + s1) / 2.0, (t0 + t1) / 2.0);
            let center = [sc * ex - tc * ey, sc * ey + tc * ex];
            best = Some((area, rect_from_axes(center, (ex, ey), s1 - s0, t1 - t0)));
        }
    }
    best.map(|(_, r)| r)
}

/// Builds a [`RotatedRect`] from a centre, one unit axis `e` and the extents along `e` and its
/// perpendicular, normalising the angle to the long side in (-90, 90].
pub fn rect_from_axes(center: PointPx, e: (f64, f64), extent_e: f64, extent_perp: f64) -> RotatedRect {
    let (mut angle, length, width) = if extent_e >= extent_perp {
        (e.1.atan2(e.0).to_degrees(), extent_e, extent_perp)
    } else {
        (e.0.atan2(-e.1).to_degrees(), extent_perp, extent_e)
    };
    while angle > 90.0 {
        angle -= 180.0;
    }
    while angle <= -90.0 {
        angle += 180.0;
    }
    RotatedRect { center, angle_deg: angle, length, width }
}

/// A circle in image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Circle {
    /// Centre [u, v], px.
    pub center: PointPx,
    /// Radius, px.
    pub radius: f64,
}

/// Smallest circle containing all points (Welzl's algorithm, iterative form, on a seeded shuffle so
/// the result is reproducible). `None` for an empty set.
pub fn min_enclosing_circle(points: &[PointPx]) -> Option<Circle> {
    let mut pts = points.to_vec();
    if pts.is_empty() {
        return None;
    }
    pts.shuffle(&mut ChaCha8Rng::seed_from_u64(0x5eed));
    let inside = |c: &Circle, p: &PointPx| (p[0] - c.center[0]).hypot(p[1] - c.center[1]) <= c.radius * (1.0 + 1e-12) + 1e-9;
    let mut c = Circle { center: pts[0], radius: 0.0 };
    for i in 1..pts.len() {
        if inside(&c, &pts[i]) {
            continue;
        }
        c = Circle { center: pts[i], radius: 0.0 };
        for j in 0..i {
            if inside(&c, &pts[j]) {
                continue;
            }
            c = circle_from_two(pts[i], pts[j]);
            for k in 0..j {
                if !inside(&c, &pts[k]) {
                    c = circle_from_three(pts[i], pts[j], pts[k]).unwrap_or(c);
                }
            }
        }
    }
    Some(c)
}

fn circle_from_two(a: PointPx, b: PointPx) -> Circle {
    let center = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
    Circle { center, radius: (a[0] - b[0]).hypot(a[1] - b[1]) / 2.0 }
}

/// Circumcircle of three points; `None` when they are collinear.
fn circle_from_three(a: PointPx, b: PointPx, c: PointPx) -> Option<Circle> {
    let (bx, by) = (b[0] - a[0], b[1] - a[1]);
    let (cx, cy) = (c[0] - a[0], c[1] - a[1]);
    let d = 2.0 * (bx * cy - by * cx);
    if d.abs() < 1e-12 {
        return None;
    }
    let ux = (cy * (bx * bx + by * by) - by * (cx * cx + cy * cy)) / d;
    let uy = (bx * (cx * cx + cy * cy) - cx * (bx * bx + by * by)) / d;
    Some(Circle { center: [a[0] + ux, a[1] + uy], radius: ux.hypot(uy) })
}

/// Algebraic (Kåsa) circle fit: least squares of `u² + v² + D·u + E·v + F` on coordinates
/// centred at the mean. `None` for fewer than three points or a degenerate (collinear) set.
pub fn fit_circle_algebraic(points: &[PointPx]) -> Option<Circle> {
    if points.len() < 3 {
        return None;
    }
    let n = points.len() as f64;
    let (mu, mv) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for p in points {
        let (x, y) = (p[0] - mu, p[1] - mv);
        let row = nalgebra::Vector3::new(x, y, 1.0);
        ata += row * row.transpose();
        atb += row * -(x * x + y * y);
    }
    let sol = ata.lu().solve(&atb)?;
    let (cx, cy) = (-sol[0] / 2.0, -sol[1] / 2.0);
    let r2 = cx * cx + cy * cy - sol[2];
    (r2 > 0.0 && r2.is_finite()).then(|| Circle { center: [cx + mu, cy + mv], radius: r2.sqrt() })
}

/// Geometric circle fit: Gauss–Newton on the orthogonal distances `|p − c| − r`, started from the
/// algebraic fit. Returns the circle and the RMS of the residuals, px.
pub fn fit_circle(points: &[PointPx]) -> Option<(Circle, f64)> {
    let mut c = fit_circle_algebraic(points)?;
    for _ in 0..20 {
        let mut jtj = nalgebra::Matrix3::<f64>::zeros();
        let mut jtr = nalgebra::Vector3::<f64>::zeros();
        for p in points {
            let (dx, dy) = (p[0] - c.center[0], p[1] - c.center[1]);
            let d = dx.hypot(dy).max(1e-12);
            let r = d - c.radius;
            let j = nalgebra::Vector3::new(-dx / d, -dy / d, -1.0);
            jtj += j * j.transpose();
            jtr += j * r;
        }
        let step = jtj.lu().solve(&(-jtr))?;
        c = Circle { center: [c.center[0] + step[0], c.center[1] + step[1]], radius: c.radius + step[2] };
        if step.norm() < 1e-10 {
            break;
        }
    }
    let rms = (points.iter().map(|p| ((p[0] - c.center[0]).hypot(p[1] - c.center[1]) - c.radius).powi(2)).sum::<f64>()
        / points.len() as f64)
        .sqrt();
    (c.radius > 0.0 && c.radius.is_finite()).then_some((c, rms))
}

/// A line `n · p = d` with unit normal `n`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// A point on the line (the centroid of the fitted points), px.
    pub point: PointPx,
    /// Unit direction.
    pub direction: [f64; 2],
}

impl Line {
    /// Signed distance of `p` from the line (positive on the left of `direction` in (u, v) axes).
    pub fn signed_distance(&self, p: PointPx) -> f64 {
        let (dx, dy) = (p[0] - self.point[0], p[1] - self.point[1]);
        self.direction[0] * dy - self.direction[1] * dx
    }

    /// Intersection with another line; `None` when (nearly) parallel.
    pub fn intersect(&self, other: &Line) -> Option<PointPx> {
        let (d1, d2) = (self.direction, other.direction);
        let denom = d1[0] * d2[1] - d1[1] * d2[0];
        if denom.abs() < 1e-12 {
            return None;
        }
        let (wx, wy) = (other.point[0] - self.point[0], other.point[1] - self.point[1]);
        let t = (wx * d2[1] - wy * d2[0]) / denom;
        Some([self.point[0] + t * d1[0], self.point[1] + t * d1[1]])
    }
}

/// Total-least-squares line through the points (principal axis of their scatter). `None` for
/// fewer than two distinct points.
pub fn fit_line(points: &[PointPx]) -> Option<Line> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mu, mv) = points.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = (p[0] - mu, p[1] - mv);
        sxx += x * x;
        sxy += x * y;
        syy += y * y;
    }
    if sxx + syy <= 0.0 {
        return None;
    }
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    Some(Line { point: [mu, mv], direction: [angle.cos(), angle.sin()] })
}

/// Joint total-least-squares fit of two perpendicular lines, one through each point set (the two
/// sides of a rectangle at a corner): the common normal minimises the summed squared distances.
/// `None` when either set has fewer than two points.
pub fn fit_perpendicular_lines(first: &[PointPx], second: &[PointPx]) -> Option<(Line, Line)> {
    let scatter = |pts: &[PointPx]| {
        if pts.len() < 2 {
            return None;
        }
        let n = pts.len() as f64;
        let (mu, mv) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0] / n, a.1 + p[1] / n));
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in pts {
            let (x, y) = (p[0] - mu, p[1] - mv);
            sxx += x * x;
            sxy += x * y;
            syy += y * y;
        }
        Some(([mu, mv], sxx, sxy, syy))
    };
    let (c1, a_xx, a_xy, a_yy) = scatter(first)?;
    let (c2, b_xx, b_xy, b_yy) = scatter(second)?;
    // The second line's direction is the first's turned by 90°: rotating its scatter by 90°
    // swaps xx and yy and negates xy, after which both share one principal direction.
    let (sxx, sxy, syy) = (a_xx + b_yy, a_xy - b_xy, a_yy + b_xx);
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let d = [angle.cos(), angle.sin()];
    Some((Line { point: c1, direction: d }, Line { point: c2, direction: [-d[1], d[0]] }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_points(rng: &mut ChaCha8Rng, n: usize) -> Vec<PointPx> {
        (0..n).map(|_| [rng.random_range(-50.0..50.0), rng.random_range(-30.0..30.0)]).collect()
    }

    #[test]
    fn min_area_rect_beats_every_sampled_direction() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..30 {
            let n = rng.random_range(3..60);
            let pts = random_points(&mut rng, n);
            let rect = min_area_rect(&pts).unwrap();
            // Slow reference: brute force over 0.05° steps never finds a smaller box.
            for step in 0..3600 {
                let a = (step as f64 * 0.05).to_radians();
                let (c, s) = (a.cos(), a.sin());
                let (mut s0, mut s1, mut t0, mut t1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for p in &pts {
                    let (x, y) = (p[0] * c + p[1] * s, -p[0] * s + p[1] * c);
                    s0 = s0.min(x);
                    s1 = s1.max(x);
                    t0 = t0.min(y);
                    t1 = t1.max(y);
                }
                assert!(rect.length * rect.width <= (s1 - s0) * (t1 - t0) + 1e-6);
            }
            // Every point lies inside the rectangle.
            let a = rect.angle_deg.to_radians();
            for p in &pts {
                let (dx, dy) = (p[0] - rect.center[0], p[1] - rect.center[1]);
                assert!((dx * a.cos() + dy * a.sin()).abs() <= rect.length / 2.0 + 1e-6);
                assert!((-dx * a.sin() + dy * a.cos()).abs() <= rect.width / 2.0 + 1e-6);
            }
        }
    }

    #[test]
    fn enclosing_circle_is_minimal_against_brute_force() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..30 {
            let n = rng.random_range(1..25);
            let pts = random_points(&mut rng, n);
            let c = min_enclosing_circle(&pts).unwrap();
            assert!(pts.iter().all(|p| (p[0] - c.center[0]).hypot(p[1] - c.center[1]) <= c.radius + 1e-6));
            // Brute force: the smallest circle through 2 or 3 of the points that holds them all.
            let mut best = f64::MAX;
            let holds = |k: &Circle| pts.iter().all(|p| (p[0] - k.center[0]).hypot(p[1] - k.center[1]) <= k.radius + 1e-7);
            for i in 0..pts.len() {
                for j in i + 1..pts.len() {
                    let k = circle_from_two(pts[i], pts[j]);
                    if holds(&k) {
                        best = best.min(k.radius);
                    }
                    for l in j + 1..pts.len() {
                        if let Some(k) = circle_from_three(pts[i], pts[j], pts[l]).filter(|k| holds(k)) {
                            best = best.min(k.radius);
                        }
                    }
                }
            }
            if pts.len() == 1 {
                best = 0.0;
            }
            assert!((c.radius - best).abs() < 1e-6, "{} vs {}", c.radius, best);
        }
    }

    #[test]
    fn circle_fits_recover_exact_and_noisy_circles() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let arc: Vec<PointPx> = (0..40).map(|i| {
            let t = i as f64 * 0.1;
            [10.0 + 7.0 * t.cos() + rng.random_range(-0.01..0.01), -3.0 + 7.0 * t.sin() + rng.random_range(-0.01..0.01)]
        }).collect();
        let (c, rms) = fit_circle(&arc).unwrap();
        assert!((c.center[0] - 10.0).abs() < 0.01 && (c.center[1] + 3.0).abs() < 0.01 && (c.radius - 7.0).abs() < 0.01);
        assert!(rms < 0.01);
        assert!(fit_circle(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_none());
    }

    #[test]
    fn corners_put_p4_lower_right_and_run_clockwise() {
        let r = RotatedRect { center: [100.0, 50.0], angle_deg: -7.0, length: 80.0, width: 40.0 };
        let [p1, p2, p3, p4] = r.corners();
        assert!(p4[0] > 100.0 && p4[1] > 50.0);
        assert!(p1[0] < 100.0 && p1[1] > 50.0, "p1 lower-left {p1:?}");
        assert!(p2[0] < 100.0 && p2[1] < 50.0 && p3[0] > 100.0 && p3[1] < 50.0);
        let theta = ((p1[1] - p4[1]) / (p1[0] - p4[0])).atan().to_degrees();
        assert!((theta + 7.0).abs() < 1e-9);
    }

    #[test]
    fn perpendicular_fit_recovers_a_rotated_corner() {
        let a = 0.3f64;
        let (d, n) = ([a.cos(), a.sin()], [-a.sin(), a.cos()]);
        let first: Vec<PointPx> = (0..50).map(|i| [5.0 + i as f64 * d[0], 2.0 + i as f64 * d[1]]).collect();
        let second: Vec<PointPx> = (0..8).map(|i| [5.0 + i as f64 * n[0], 2.0 + i as f64 * n[1]]).collect();
        let (l1, l2) = fit_perpendicular_lines(&first, &second).unwrap();
        let c = l1.intersect(&l2).unwrap();
        assert!((c[0] - 5.0).abs() < 1e-9 && (c[1] - 2.0).abs() < 1e-9);
        assert!((l1.direction[1].atan2(l1.direction[0]) - a).abs() < 1e-9);
    }

    #[test]
    fn line_fit_and_intersection() {
        let pts: Vec<PointPx> = (0..10).map(|i| [i as f64, 2.0 * i as f64 + 1.0]).collect();
        let l = fit_line(&pts).unwrap();
        assert!(l.signed_distance([3.0, 7.0]).abs() < 1e-9);
        let vertical = Line { point: [5.0, 0.0], direction: [0.0, 1.0] };
        let p = l.intersect(&vertical).unwrap();
        assert!((p[0] - 5.0).abs() < 1e-9 && (p[1] - 11.0).abs() < 1e-9);
    }
}
