//! Skeleton (medial axis) of a binary region by Zhang–Suen thinning, split into straight line
//! segments (seed 002 §2.3: grasp search starts at the longest skeleton segment). Coordinates:
//! pixel (0, 0) is the centre of the top-left pixel, u right, v down.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::preprocess::FOREGROUND;
use super::PointPx;

/// A straight piece of a skeleton.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Segment {
    /// One end [u, v], px.
    pub start: PointPx,
    /// The other end [u, v], px.
    pub end: PointPx,
}

impl Segment {
    /// Length, px.
    pub fn length(&self) -> f64 {
        (self.end[0] - self.start[0]).hypot(self.end[1] - self.start[1])
    }
}

/// One-pixel-wide 8-connected skeleton of the non-zero region (Zhang–Suen thinning); pixels on
/// the image border are treated as background neighbours.
pub fn thin(binary: &GrayImage) -> GrayImage {
    let (w, h) = (binary.width() as usize, binary.height() as usize);
    let mut px: Vec<bool> = binary.as_raw().iter().map(|&p| p != 0).collect();
    let get = |px: &[bool], x: isize, y: isize| x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h && px[y as usize * w + x as usize];
    let mut changed = true;
    let mut removal = Vec::new();
    while changed {
        changed = false;
        for pass in 0..2 {
            removal.clear();
            for y in 0..h as isize {
                for x in 0..w as isize {
                    if !px[y as usize * w + x as usize] {
                        continue;
                    }
                    // Neighbours P2..P9 clockwise from north.
                    let n = [
                        get(&px, x, y - 1), get(&px, x + 1, y - 1), get(&px, x + 1, y), get(&px, x + 1, y + 1),
                        get(&px, x, y + 1), get(&px, x - 1, y + 1), get(&px, x - 1, y), get(&px, x - 1, y - 1),
                    ];
                    let count = n.iter().filter(|&&b| b).count();
                    let transitions = (0..8).filter(|&i| !n[i] && n[(i + 1) % 8]).count();
                    let (p2, p4, p6, p8) = (n[0], n[2], n[4], n[6]);
                    // First pass: P2·P4·P6 = 0 and P4·P6·P8 = 0; second pass: P2·P4·P8 = 0 and P2·P6·P8 = 0.
                    let cond = if pass == 0 { !p4 || !p6 || (!p2 && !p8) } else { !p2 || !p8 || (!p4 && !p6) };
                    if (2..=6).contains(&count) && transitions == 1 && cond {
                        removal.push(y as usize * w + x as usize);
                    }
                }
            }
            for &i in &removal {
                px[i] = false;
            }
            changed |= !removal.is_empty();
        }
    }
    let data = px.iter().map(|&b| if b { FOREGROUND } else { 0 }).collect();
    GrayImage::from_raw(w as u32, h as u32, data).expect("buffer size matches")
}

/// Splits a one-pixel-wide skeleton into straight segments: pixel chains are traced between end
/// points and junctions, then each chain is cut (Douglas–Peucker) where it deviates from a straight
/// line by more than `tolerance_px`. Segments come longest first.
pub fn skeleton_segments(skeleton: &GrayImage, tolerance_px: f64) -> Vec<Segment> {
    let (w, h) = (skeleton.width() as i64, skeleton.height() as i64);
    let on = |x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && skeleton.as_raw()[(y * w + x) as usize] != 0;
    let neighbours = |x: i64, y: i64| {
        let mut out = Vec::with_capacity(8);
        for dy in -1..=1 {
            for dx in -1..=1 {
                if (dx, dy) != (0, 0) && on(x + dx, y + dy) {
                    out.push((x + dx, y + dy));
                }
            }
        }
        out
    };
    let is_node = |x: i64, y: i64| neighbours(x, y).len() != 2;
    let mut visited_step = std::collections::HashSet::new();
    let mut chains: Vec<Vec<(i64, i64)>> = Vec::new();
    let mut trace = |start: (i64, i64), next: (i64, i64), chains: &mut Vec<Vec<(i64, i64)>>| {
        if !visited_step.insert((start, next)) {
            return;
        }
        let mut chain = vec![start, next];
        let (mut prev, mut cur) = (start, next);
        while !is_node(cur.0, cur.1) && cur != start {
            let Some(&n) = neighbours(cur.0, cur.1).iter().find(|&&n| n != prev) else { break };
            prev = cur;
            cur = n;
            chain.push(cur);
        }
        visited_step.insert((cur, prev));
        chains.push(chain);
    };
    for y in 0..h {
        for x in 0..w {
            if on(x, y) && is_node(x, y) {
                for n in neighbours(x, y) {
                    trace((x, y), n, &mut chains);
                }
            }
        }
    }
    // Closed loops without any node: start anywhere on them.
    for y in 0..h {
        for x in 0..w {
            if on(x, y) && !is_node(x, y) && !chains.iter().any(|c| c.contains(&(x, y))) {
                let n = neighbours(x, y)[0];
                trace((x, y), n, &mut chains);
            }
        }
    }
    let mut segments = Vec::new();
    for chain in chains {
        let pts: Vec<PointPx> = chain.iter().map(|&(x, y)| [x as f64, y as f64]).collect();
        split_straight(&pts, tolerance_px, &mut segments);
    }
    segments.sort_by(|a, b| b.length().total_cmp(&a.length()));
    segments
}

/// Douglas–Peucker: one segment if every point is within `tolerance` of the chord, else split at
/// the farthest point.
fn split_straight(pts: &[PointPx], tolerance: f64, out: &mut Vec<Segment>) {
    let (a, b) = (pts[0], pts[pts.len() - 1]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len = dx.hypot(dy);
    let distance = |p: &PointPx| {
        if len < 1e-9 { (p[0] - a[0]).hypot(p[1] - a[1]) } else { ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len }
    };
    let (far_index, far) = pts.iter().enumerate().map(|(i, p)| (i, distance(p))).fold((0, 0.0), |acc, x| if x.1 > acc.1 { x } else { acc });
    if far > tolerance && far_index > 0 && far_index < pts.len() - 1 {
        split_straight(&pts[..=far_index], tolerance, out);
        split_straight(&pts[far_index..], tolerance, out);
    } else if len > 0.0 {
        out.push(Segment { start: a, end: b });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skeleton_of_a_bar_is_its_centre_line() {
        let bar = GrayImage::from_fn(60, 21, |x, y| image::Luma([if (5..55).contains(&x) && (6..15).contains(&y) { 255 } else { 0 }]));
        let skel = thin(&bar);
        let pts: Vec<(u32, u32)> = skel.enumerate_pixels().filter(|p| p.2[0] != 0).map(|p| (p.0, p.1)).collect();
        assert!(!pts.is_empty());
        // Away from the ends the skeleton is the middle row.
        assert!(pts.iter().filter(|p| (15..45).contains(&p.0)).all(|p| p.1 == 10));
        let segs = skeleton_segments(&skel, 1.0);
        assert!(segs[0].length() > 35.0, "{segs:?}");
    }

    #[test]
    fn an_l_shape_splits_into_two_long_segments() {
        let l = GrayImage::from_fn(60, 60, |x, y| {
            let arm1 = (5..55).contains(&x) && (45..52).contains(&y);
            let arm2 = (5..12).contains(&x) && (5..52).contains(&y);
            image::Luma([if arm1 || arm2 { 255 } else { 0 }])
        });
        let segs = skeleton_segments(&thin(&l), 1.5);
        assert!(segs.len() >= 2);
        assert!(segs[0].length() > 30.0 && segs[1].length() > 30.0, "{segs:?}");
        assert!(skeleton_segments(&GrayImage::new(10, 10), 1.0).is_empty());
    }
}
