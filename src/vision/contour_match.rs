//! Two views' apparent contours matched point to point (seed 002 §3.1, after its refs. 2 and 3):
//! each closed contour becomes a *centroidal profile* (its distance from the area centroid at
//! equal arc-length steps, divided by its mean so that the two views' scales do not matter), and
//! dynamic programming aligns the two profiles monotonically around the contour. The alignment's
//! mean cost is the similarity measure the paper checks before it trusts the correspondences: two
//! views of one smooth object give nearly the same profile; a polyhedron seen from two sides does
//! not (its Figure 3).
//!
//! The profiles are cyclic: the starting offset of the second is first found as the cyclic shift
//! that minimises the profiles' L1 distance, then the dynamic programme aligns within a band
//! around that shift (`O(n·w)` for `n` samples and band `w`, against the paper's `O(mn)`).

use super::contours::{polygon_centroid, polygon_perimeter};
use super::PointPx;

/// A closed contour resampled at equal arc length, with its centroidal profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// The resampled contour points, px.
    pub points: Vec<PointPx>,
    /// Each point's distance from the centroid over the mean distance.
    pub radii: Vec<f64>,
    /// Each point's direction from the centroid, rad (image axes).
    pub angles: Vec<f64>,
    /// The contour's area centroid, px.
    pub centroid: PointPx,
}

/// The alignment of two profiles.
#[derive(Debug, Clone, PartialEq)]
pub struct ProfileMatch {
    /// For each sample `i` of the first profile, its partner in the second.
    pub partner: Vec<usize>,
    /// Mean local cost along the alignment (|Δ normalised radius| + weighted |Δ direction|): 0 for
    /// identical shapes.
    pub distance: f64,
}

/// The centroidal profile of the closed contour `contour` with `samples` points; `None` for a
/// degenerate contour (under three points, zero area or length).
pub fn centroidal_profile(contour: &[PointPx], samples: usize) -> Option<Profile> {
    if contour.len() < 3 || samples < 3 {
        return None;
    }
    let centroid = polygon_centroid(contour)?;
    let length = polygon_perimeter(contour);
    if !(length > 0.0) {
        return None;
    }
    let step = length / samples as f64;
    let mut points = Vec::with_capacity(samples);
    let (mut edge, mut walked) = (0usize, 0.0f64);
    for k in 0..samples {
        let target = k as f64 * step;
        loop {
            let (p, q) = (contour[edge % contour.len()], contour[(edge + 1) % contour.len()]);
            let len = (q[0] - p[0]).hypot(q[1] - p[1]);
            if walked + len >= target || edge + 1 >= contour.len() {
                let t = if len > 0.0 { ((target - walked) / len).clamp(0.0, 1.0) } else { 0.0 };
                points.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
                break;
            }
            walked += len;
            edge += 1;
        }
    }
    let raw: Vec<f64> = points.iter().map(|p| (p[0] - centroid[0]).hypot(p[1] - centroid[1])).collect();
    let mean = raw.iter().sum::<f64>() / samples as f64;
    if !(mean > 0.0) {
        return None;
    }
    let angles = points.iter().map(|p| (p[1] - centroid[1]).atan2(p[0] - centroid[0])).collect();
    Some(Profile { radii: raw.iter().map(|r| r / mean).collect(), angles, points, centroid })
}

/// Weight of a sample's direction from the centroid in the local cost, per radian: two views of
/// a stereo head see the object at nearly the same roll, which tells the two ends of a
/// symmetric silhouette apart (its radii alone repeat every half turn).
const ANGLE_WEIGHT: f64 = 0.25;

/// Align profile `b` to profile `a` (same sample count) by dynamic programming within `band`
/// samples of the best cyclic shift; `None` when the counts differ or are zero. The local cost
/// is the radii's difference plus [`ANGLE_WEIGHT`] × the directions' difference.
pub fn match_profiles(a: &Profile, b: &Profile, band: usize) -> Option<ProfileMatch> {
    let n = a.radii.len();
    if n == 0 || b.radii.len() != n {
        return None;
    }
    let turn = |x: f64, y: f64| {
        let d = (x - y).rem_euclid(std::f64::consts::TAU);
        d.min(std::f64::consts::TAU - d)
    };
    let cost = |i: usize, j: usize| (a.radii[i] - b.radii[j]).abs() + ANGLE_WEIGHT * turn(a.angles[i], b.angles[j]);
    let shift = (0..n)
        .map(|s| (s, (0..n).map(|i| cost(i, (i + s) % n)).sum::<f64>()))
        .min_by(|x, y| x.1.total_cmp(&y.1))
        .map_or(0, |(s, _)| s);
    let w = band.max(1).min(n);
    // cost[i][k]: best cost aligning a[..=i] with b'[..=j], j = i + k − w (b' = b shifted).
    let width = 2 * w + 1;
    let local = |i: usize, j: usize| cost(i, (j + shift) % n);
    let mut cost = vec![f64::INFINITY; n * width];
    let mut steps = vec![0u32; n * width];
    for i in 0..n {
        for k in 0..width {
            let j = i as i64 + k as i64 - w as i64;
            if j < 0 || j >= n as i64 {
                continue;
            }
            let j = j as usize;
            let here = local(i, j);
            if i == 0 && j == 0 {
                cost[k] = here;
                steps[k] = 1;
                continue;
            }
            // Predecessors: (i − 1, j − 1) at k, (i − 1, j) at k + 1, (i, j − 1) at k − 1.
            let mut best = (f64::INFINITY, 0u32);
            if i > 0 && j > 0 {
                best = min_by_cost(best, (cost[(i - 1) * width + k], steps[(i - 1) * width + k]));
            }
            if i > 0 && k + 1 < width {
                best = min_by_cost(best, (cost[(i - 1) * width + k + 1], steps[(i - 1) * width + k + 1]));
            }
            if j > 0 && k > 0 {
                best = min_by_cost(best, (cost[i * width + k - 1], steps[i * width + k - 1]));
            }
            cost[i * width + k] = best.0 + here;
            steps[i * width + k] = best.1 + 1;
        }
    }
    let end = (n - 1) * width + w;
    if !cost[end].is_finite() {
        return None;
    }
    // Backtrack: each sample of `a` keeps the first partner the path gives it.
    let mut partner = vec![usize::MAX; n];
    let (mut i, mut k) = (n - 1, w);
    loop {
        let j = i + k - w;
        partner[i] = (j + shift) % n;
        if i == 0 && j == 0 {
            break;
        }
        let diag = (i > 0 && j > 0).then(|| cost[(i - 1) * width + k]).unwrap_or(f64::INFINITY);
        let up = (i > 0 && k + 1 < width).then(|| cost[(i - 1) * width + k + 1]).unwrap_or(f64::INFINITY);
        let left = (j > 0 && k > 0).then(|| cost[i * width + k - 1]).unwrap_or(f64::INFINITY);
        if diag <= up && diag <= left {
            i -= 1;
        } else if up <= left {
            (i, k) = (i - 1, k + 1);
        } else {
            k -= 1;
        }
    }
    Some(ProfileMatch { partner, distance: cost[end] / f64::from(steps[end]) })
}

fn min_by_cost(a: (f64, u32), b: (f64, u32)) -> (f64, u32) {
    if b.0 < a.0 {
        b
    } else {
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An ellipse with a bump (so the profile has one distinguished place), `n` points, centred at
    /// `c`, scaled by `s`, the contour starting at angle `start`.
    fn blob(n: usize, c: PointPx, s: f64, start: f64, stretch: f64) -> Vec<PointPx> {
        (0..n)
            .map(|k| {
                let t = start + std::f64::consts::TAU * k as f64 / n as f64;
                let r = s * (1.0 + 0.25 * (-((t - 1.0).rem_euclid(std::f64::consts::TAU) - 0.0).powi(2) * 4.0).exp());
                [c[0] + stretch * r * 1.6 * t.cos(), c[1] + r * t.sin()]
            })
            .collect()
    }

    #[test]
    fn a_shifted_and_scaled_copy_matches_with_zero_distance_and_the_right_partners() {
        let contour = blob(720, [300.0, 200.0], 80.0, 0.0, 1.0);
        let a = centroidal_profile(&contour, 240).unwrap();
        // The same shape elsewhere, 10 % larger, traced from a different start (vertex 200).
        let moved: Vec<PointPx> = (0..720).map(|k| contour[(k + 200) % 720]).map(|p| [1.1 * p[0] + 40.0, 1.1 * p[1] + 10.0]).collect();
        let b = centroidal_profile(&moved, 240).unwrap();
        let m = match_profiles(&a, &b, 12).unwrap();
        assert!(m.distance < 2e-3, "{}", m.distance);
        // Each partner is where the sample moved to, within a sample's spacing.
        let spacing = crate::vision::contours::polygon_perimeter(&moved) / 240.0;
        for (i, &j) in m.partner.iter().enumerate() {
            let p = a.points[i];
            let (q, r) = ([1.1 * p[0] + 40.0, 1.1 * p[1] + 10.0], b.points[j]);
            assert!((q[0] - r[0]).hypot(q[1] - r[1]) < 1.5 * spacing, "sample {i}: partner {j} at {r:?}, expected near {q:?}");
        }
    }

    #[test]
    fn a_different_shape_is_further_than_a_slightly_different_view() {
        let a = centroidal_profile(&blob(720, [300.0, 200.0], 80.0, 0.0, 1.0), 240).unwrap();
        let near = centroidal_profile(&blob(720, [300.0, 200.0], 80.0, 0.0, 0.97), 240).unwrap();
        let square: Vec<PointPx> = (0..400).map(|k| {
            let s = k as f64 / 100.0;
            match k / 100 { 0 => [s * 100.0, 0.0], 1 => [100.0, (s - 1.0) * 100.0], 2 => [(3.0 - s) * 100.0, 100.0], _ => [0.0, (4.0 - s) * 100.0] }
        }).collect();
        let far = centroidal_profile(&square, 240).unwrap();
        let (dn, df) = (match_profiles(&a, &near, 12).unwrap().distance, match_profiles(&a, &far, 12).unwrap().distance);
        assert!(dn < 0.02 && df > 3.0 * dn, "near {dn}, far {df}");
    }

    #[test]
    fn degenerate_contours_have_no_profile() {
        assert_eq!(centroidal_profile(&[[0.0, 0.0], [1.0, 0.0]], 10), None);
        assert_eq!(centroidal_profile(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], 10), None);
    }
}
