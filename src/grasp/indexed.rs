//! A polygon with its edges grouped in runs under bounding boxes, so that distance and
//! point-in-polygon queries skip the runs that cannot matter: the search asks them thousands of
//! times of the same hole and outline contours.

use crate::geom::{P2, Polygon, point_segment_distance};

/// Edges per run.
const RUN: usize = 12;

/// A run of consecutive edges `start..end` and their bounding box.
#[derive(Debug, Clone)]
struct Run {
    lo: P2,
    hi: P2,
    start: usize,
    end: usize,
}

/// A polygon indexed for repeated queries.
#[derive(Debug, Clone)]
pub(super) struct IndexedPolygon {
    /// The polygon, counter-clockwise.
    pub(super) polygon: Polygon,
    runs: Vec<Run>,
}

impl IndexedPolygon {
    /// Index a polygon.
    pub(super) fn new(polygon: Polygon) -> Self {
        let n = polygon.points.len();
        let runs = (0..n)
            .step_by(RUN)
            .map(|start| {
                let end = (start + RUN).min(n);
                let (mut lo, mut hi) = (polygon.points[start], polygon.points[start]);
                for i in start..=end {
                    let p = polygon.points[i % n];
                    lo = P2::new(lo.x.min(p.x), lo.y.min(p.y));
                    hi = P2::new(hi.x.max(p.x), hi.y.max(p.y));
                }
                Run { lo, hi, start, end }
            })
            .collect();
        IndexedPolygon { polygon, runs }
    }

    fn edge(&self, i: usize) -> (P2, P2) {
        let p = &self.polygon.points;
        (p[i], p[(i + 1) % p.len()])
    }

    /// Whether `c` is inside (even-odd rule, as [`Polygon::contains`]).
    pub(super) fn contains(&self, c: P2) -> bool {
        let mut inside = false;
        for run in &self.runs {
            if c.y < run.lo.y || c.y > run.hi.y || c.x > run.hi.x {
                continue;
            }
            for i in run.start..run.end {
                let (a, b) = self.edge(i);
                if (a.y > c.y) != (b.y > c.y) && c.x < a.x + (c.y - a.y) * (b.x - a.x) / (b.y - a.y) {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Distance from `c` to the nearest edge when it is below `enough`; otherwise some value of
    /// at least `enough`.
    pub(super) fn distance(&self, c: P2, enough: f64) -> f64 {
        let mut best = enough;
        for run in &self.runs {
            let dx = (run.lo.x - c.x).max(c.x - run.hi.x).max(0.0);
            let dy = (run.lo.y - c.y).max(c.y - run.hi.y).max(0.0);
            if dx * dx + dy * dy >= best * best {
                continue;
            }
            for i in run.start..run.end {
                let (a, b) = self.edge(i);
                best = best.min(point_segment_distance(c, a, b));
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Shape;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn indexed_queries_agree_with_the_plain_polygon() {
        let shapes = [
            Shape::Rect { center: P2::new(1.0, -2.0), size: [30.0, 12.0], angle: 0.4, corner_radius: 3.0 },
            Shape::Polygon(Polygon::new(vec![P2::new(-9.0, -6.0), P2::new(8.0, -3.0), P2::new(-1.0, 1.0), P2::new(2.0, 9.0), P2::new(-4.0, 4.0)])),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for s in shapes {
            let poly = s.to_polygon(1e-3);
            let indexed = IndexedPolygon::new(poly.clone());
            for _ in 0..2000 {
                let c = P2::new(rng.random_range(-25.0..25.0), rng.random_range(-25.0..25.0));
                assert_eq!(indexed.contains(c), poly.contains(c), "{c}");
                let d = poly.boundary_distance(c);
                assert!((indexed.distance(c, f64::INFINITY) - d).abs() < 1e-12);
                let enough = rng.random_range(0.0..10.0);
                let cut = indexed.distance(c, enough);
                assert!(if d < enough { (cut - d).abs() < 1e-12 } else { cut >= enough }, "{c}: {cut} vs {d} below {enough}");
            }
        }
    }
}
