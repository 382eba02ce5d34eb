//! Exact intersection areas of a disk (a nozzle cup) with circles and polygons.
//!
//! The circle–polygon area is the standard exact decomposition: the polygon is a signed sum of
//! triangles (disk centre, edge start, edge end), and the disk ∩ triangle area of each is a sum of
//! circular sectors and one triangle, found from where the edge crosses the circle.

use crate::geom::{P2, Polygon};
use nalgebra::Vector2;

/// Area of the intersection of two disks (the lens), exact.
pub fn circle_circle_area(c1: P2, r1: f64, c2: P2, r2: f64) -> f64 {
    let d = (c2 - c1).norm();
    if d >= r1 + r2 {
        return 0.0;
    }
    let (small, large) = if r1 < r2 { (r1, r2) } else { (r2, r1) };
    if d <= large - small {
        return std::f64::consts::PI * small * small;
    }
    // Half-angles subtended at each centre by the common chord.
    let a1 = ((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1)).clamp(-1.0, 1.0).acos();
    let a2 = ((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2)).clamp(-1.0, 1.0).acos();
    r1 * r1 * (a1 - a1.sin() * a1.cos()) + r2 * r2 * (a2 - a2.sin() * a2.cos())
}

/// Area of the intersection of the disk (`center`, `radius`) with a simple polygon of either
/// orientation, exact (up to rounding).
pub fn circle_polygon_area(center: P2, radius: f64, polygon: &Polygon) -> f64 {
    polygon
        .edges()
        .map(|(a, b)| disk_triangle_signed_area(a - center, b - center, radius))
        .sum::<f64>()
        .abs()
}

/// Signed area of the disk of `radius` at the origin intersected with the triangle
/// (origin, `a`, `b`); positive when `a → b` turns counter-clockwise about the origin.
fn disk_triangle_signed_area(a: Vector2<f64>, b: Vector2<f64>, radius: f64) -> f64 {
    let d = b - a;
    let len2 = d.norm_squared();
    let r2 = radius * radius;
    let sector = |u: Vector2<f64>, v: Vector2<f64>| 0.5 * r2 * u.perp(&v).atan2(u.dot(&v));
    if len2 == 0.0 {
        return 0.0;
    }
    // Points of the line a + t·d on the circle: t² len2 + 2 t (a·d) + |a|² − r² = 0.
    let half_b = a.dot(&d);
    let disc = half_b * half_b - len2 * (a.norm_squared() - r2);
    if disc <= 0.0 {
        return sector(a, b);
    }
    let s = disc.sqrt();
    let t1 = ((-half_b - s) / len2).clamp(0.0, 1.0);
    let t2 = ((-half_b + s) / len2).clamp(0.0, 1.0);
    let (p1, p2) = (a + d * t1, a + d * t2);
    sector(a, p1) + 0.5 * p1.perp(&p2) + sector(p2, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Shape;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Fraction of a disk covered by `inside`, by a seeded Monte-Carlo estimate, times its area.
    fn monte_carlo(center: P2, radius: f64, n: usize, seed: u64, inside: impl Fn(P2) -> bool) -> f64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut hits = 0usize;
        let mut total = 0usize;
        while total < n {
            let p = P2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if p.coords.norm_squared() > 1.0 {
                continue;
            }
            total += 1;
            if inside(center + p.coords * radius) {
                hits += 1;
            }
        }
        std::f64::consts::PI * radius * radius * hits as f64 / n as f64
    }

    #[test]
    fn lens_area_matches_monte_carlo_and_limits() {
        let (c1, r1) = (P2::new(0.0, 0.0), 4.0);
        for (c2, r2) in [(P2::new(5.0, 1.0), 3.0), (P2::new(-1.0, 0.5), 6.0), (P2::new(0.3, 0.2), 1.0), (P2::new(7.5, 0.0), 3.5)] {
            let exact = circle_circle_area(c1, r1, c2, r2);
            let mc = monte_carlo(c1, r1, 400_000, 7, |p| (p - c2).norm() <= r2);
            assert!((exact - mc).abs() < 0.01 * std::f64::consts::PI * r1 * r1, "{c2} {r2}: {exact} vs {mc}");
            assert!((exact - circle_circle_area(c2, r2, c1, r1)).abs() < 1e-12, "symmetric");
        }
        assert_eq!(circle_circle_area(c1, 1.0, P2::new(2.0, 0.0), 1.0), 0.0);
        assert!((circle_circle_area(c1, 1.0, P2::new(0.2, 0.0), 3.0) - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn disk_polygon_area_matches_monte_carlo_for_every_hole_kind() {
        let holes = [
            Shape::Slot { center: P2::new(3.0, -1.0), length: 12.0, width: 4.0, angle: 0.4 },
            Shape::Rect { center: P2::new(-4.0, 2.0), size: [6.0, 3.0], angle: -0.3, corner_radius: 0.8 },
            Shape::Polygon(Polygon::new(vec![P2::new(-2.0, -6.0), P2::new(5.0, -3.0), P2::new(-1.0, 1.0), P2::new(0.0, -3.0)])),
        ];
        let (center, radius) = (P2::new(0.5, -0.5), 4.0);
        for (i, hole) in holes.iter().enumerate() {
            let poly = hole.to_polygon(1e-6);
            let exact = circle_polygon_area(center, radius, &poly);
            let mut cw = poly.clone();
            cw.points.reverse();
            assert!((exact - circle_polygon_area(center, radius, &cw)).abs() < 1e-12, "orientation-free");
            let mc = monte_carlo(center, radius, 400_000, 11 + i as u64, |p| poly.contains(p));
            assert!((exact - mc).abs() < 0.01 * std::f64::consts::PI * radius * radius, "{hole:?}: {exact} vs {mc}");
        }
    }

    #[test]
    fn disk_polygon_area_covers_inside_outside_and_enclosing_cases() {
        let square = Shape::Rect { center: P2::origin(), size: [10.0, 10.0], angle: 0.0, corner_radius: 0.0 }.to_polygon(1.0);
        let pi = std::f64::consts::PI;
        assert!((circle_polygon_area(P2::new(1.0, 1.0), 2.0, &square) - 4.0 * pi).abs() < 1e-12, "disk inside");
        assert!(circle_polygon_area(P2::new(9.0, 0.0), 2.0, &square).abs() < 1e-12, "disk outside");
        assert!((circle_polygon_area(P2::origin(), 20.0, &square) - 100.0).abs() < 1e-9, "square inside the disk");
        assert!((circle_polygon_area(P2::new(5.0, 0.0), 1.0, &square) - pi / 2.0).abs() < 1e-12, "half on an edge");
        assert!((circle_polygon_area(P2::new(5.0, 5.0), 1.0, &square) - pi / 4.0).abs() < 1e-12, "quarter at a corner");
        // A disk against a fine tessellation of a circle (4096 sides) agrees with the exact lens.
        let circle = Shape::Circle { center: P2::new(3.0, 1.0), radius: 2.5 }.to_polygon(1e-9);
        let lens = circle_circle_area(P2::origin(), 2.0, P2::new(3.0, 1.0), 2.5);
        assert!((circle_polygon_area(P2::origin(), 2.0, &circle) - lens).abs() < 1e-5);
    }
}
