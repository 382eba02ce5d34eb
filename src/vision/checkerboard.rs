//! Checkerboard detection for camera calibration: the inner corners of a planar checkerboard,
//! found from the image alone, ordered on the board's grid and refined to sub-pixel accuracy.
//!
//! 1. Saddle candidates: the determinant of the Hessian of the image blurred with σ =
//!    [`SADDLE_SIGMA_PX`] is strongly negative at an X-junction of four squares (and a quarter as
//!    strongly at an L-shaped outer corner); local minima below a fraction of the strongest one.
//! 2. The ring test: around a true inner corner the intensity changes sign four times on a circle
//!    (dark, light, dark, light); outer corners and edge clutter change it twice and are dropped.
//! 3. Sub-pixel refinement (the gradient-orthogonality criterion of OpenCV's `cornerSubPix`):
//!    every image gradient near the corner is orthogonal to the line from the corner to where it
//!    is measured, so the corner solves a 2 × 2 least-squares system; iterated to 1e-4 px. The
//!    gradients are taken at whole pixels of the image blurred by σ = 2 px, which keeps the
//!    squared-gradient weights from locking the corner to the pixel grid (to < 0.01 px).
//! 4. Ordering: a lattice grown from the corner nearest the middle along its nearest neighbours,
//!    each new corner predicted by a homography fitted to those found; the lattice must have
//!    exactly the board's inner corners. Its orientation is fixed by the handedness of the face
//!    (seen from the front) and by the colour of the square at the board's origin, which is dark:
//!    a board with an even number of squares one way and odd the other is not symmetric under a
//!    half turn, so the order is unique.
//!
//! The corner at index `i + nx·j` is column `i`, row `j` (`nx × ny` inner corners), next to the
//! dark square (0, 0) for `i = j = 0`.

use std::collections::HashMap;

use image::GrayImage;
use nalgebra::{DMatrix, Matrix3, Vector3};

use super::{require_size, PointPx, VisionError};

/// Blur σ for the saddle response, px.
pub const SADDLE_SIGMA_PX: f64 = 1.5;
/// Candidates keep a saddle response of at least this fraction of the strongest one.
const SADDLE_FRACTION: f32 = 0.15;
/// Non-maximum suppression radius of the saddle response, px.
const SUPPRESSION_RADIUS_PX: i32 = 4;
/// Radius of the ring test, px: inside the smallest square the board's image may show (the
/// refinement's window, ±[`REFINE_HALF_WINDOW`] px, needs squares of about 16 px or more).
const RING_RADIUS_PX: f64 = 4.0;
/// Samples on the ring.
const RING_SAMPLES: usize = 32;
/// Half-size of the sub-pixel refinement window, px.
const REFINE_HALF_WINDOW: i32 = 8;
/// σ of the refinement's Gaussian weight around the corner, px: small enough against the
/// window that its truncation does not pull the corner.
const REFINE_WEIGHT_SIGMA_PX: f64 = 2.5;
/// Blur σ of the image whose gradients the refinement uses, px. An area-sampled edge is not
/// band-limited, so squared gradients sampled at whole pixels pull the corner towards the pixel
/// grid by an amount that falls with the blur: 0.022 px at σ = 1, 0.008 px at σ = 2 (1D model,
/// edge at a third of a pixel).
const REFINE_SIGMA_PX: f64 = 2.0;
/// A corner is accepted into the lattice within this fraction of the local grid spacing.
const LATTICE_TOLERANCE: f64 = 0.3;

/// The nominal board the detector looks for: its count of inner corners (squares − 1 each way).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Checkerboard {
    /// Inner corners along the board's x (columns).
    pub nx: usize,
    /// Inner corners along the board's y (rows).
    pub ny: usize,
}

impl Checkerboard {
    /// Checks that the board can be ordered uniquely: at least 3 × 3 inner corners, and `nx + ny`
    /// odd (an even and an odd number of squares), so that no half turn maps it onto itself.
    pub fn check(&self) -> Result<(), VisionError> {
        if self.nx < 3 || self.ny < 3 || (self.nx + self.ny) % 2 == 0 {
            return Err(VisionError::BadParameter {
                name: "checkerboard inner corners",
                value: format!("{} x {}", self.nx, self.ny),
                expected: "at least 3 x 3, one count odd and the other even",
            });
        }
        Ok(())
    }
}

/// The board's inner corners in `image`, sub-pixel, in the board's order (see the module doc).
pub fn find_checkerboard(image: &GrayImage, board: &Checkerboard) -> Result<Vec<PointPx>, VisionError> {
    board.check()?;
    require_size(image, 32, 32)?;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let raw: Vec<f32> = image.as_raw().iter().map(|&v| f32::from(v)).collect();
    let coarse = blur(&raw, w, h, SADDLE_SIGMA_PX);
    let fine = blur(&raw, w, h, REFINE_SIGMA_PX);
    let candidates: Vec<PointPx> = saddle_candidates(&coarse, w, h)
        .into_iter()
        .filter(|&p| ring_sign_changes(&raw, w, h, p) == 4)
        .filter_map(|p| refine_corner(&fine, w, h, p))
        .collect();
    let lattice = grow_lattice(&candidates, board)?;
    orient(lattice, &candidates, &coarse, w, h, board)
}

/// Separable Gaussian blur of an f32 image, borders replicated.
fn blur(src: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f32> = (-r..=r).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            tmp[y * w + x] = (-r..=r).map(|i| k[(i + r) as usize] * src[y * w + (x as isize + i).clamp(0, w as isize - 1) as usize]).sum();
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] = (-r..=r).map(|i| k[(i + r) as usize] * tmp[(y as isize + i).clamp(0, h as isize - 1) as usize * w + x]).sum();
        }
    }
    out
}

/// Pixels where `−det(Hessian)` is a local maximum above [`SADDLE_FRACTION`] of the largest.
fn saddle_candidates(img: &[f32], w: usize, h: usize) -> Vec<PointPx> {
    let mut score = vec![0.0f32; w * h];
    for y in 1..h - 1 {
        for x in 1..w - 1 {
            let at = |dx: isize, dy: isize| img[(y as isize + dy) as usize * w + (x as isize + dx) as usize];
            let ixx = at(1, 0) - 2.0 * at(0, 0) + at(-1, 0);
            let iyy = at(0, 1) - 2.0 * at(0, 0) + at(0, -1);
            let ixy = (at(1, 1) - at(-1, 1) - at(1, -1) + at(-1, -1)) / 4.0;
            score[y * w + x] = (ixy * ixy - ixx * iyy).max(0.0);
        }
    }
    let best = score.iter().copied().fold(0.0f32, f32::max);
    if best <= 0.0 {
        return Vec::new();
    }
    let floor = SADDLE_FRACTION * best;
    let r = SUPPRESSION_RADIUS_PX;
    let mut out = Vec::new();
    for y in r as usize..h - r as usize {
        for x in r as usize..w - r as usize {
            let s = score[y * w + x];
            if s < floor {
                continue;
            }
            let is_max = (-r..=r).all(|dy| {
                (-r..=r).all(|dx| {
                    let o = score[(y as i32 + dy) as usize * w + (x as i32 + dx) as usize];
                    // Ties go to the first pixel in raster order.
                    o < s || (o == s && (dy, dx) >= (0, 0))
                })
            });
            if is_max {
                out.push([x as f64, y as f64]);
            }
        }
    }
    out
}

/// Bilinear sample, borders replicated.
fn sample(img: &[f32], w: usize, h: usize, x: f64, y: f64) -> f32 {
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let top = img[y0 * w + x0] * (1.0 - fx) + img[y0 * w + x1] * fx;
    let bottom = img[y1 * w + x0] * (1.0 - fx) + img[y1 * w + x1] * fx;
    top * (1.0 - fy) + bottom * fy
}

/// How often the intensity crosses its ring mean on a circle of [`RING_RADIUS_PX`] around `p`.
fn ring_sign_changes(img: &[f32], w: usize, h: usize, p: PointPx) -> usize {
    let ring: Vec<f32> = (0..RING_SAMPLES)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / RING_SAMPLES as f64;
            sample(img, w, h, p[0] + RING_RADIUS_PX * t.cos(), p[1] + RING_RADIUS_PX * t.sin())
        })
        .collect();
    let (lo, hi) = ring.iter().fold((f32::MAX, f32::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if hi - lo < 20.0 {
        return 0;
    }
    let mid = (lo + hi) / 2.0;
    (0..RING_SAMPLES).filter(|&k| (ring[k] > mid) != (ring[(k + 1) % RING_SAMPLES] > mid)).count()
}

/// `cornerSubPix`: the point `q` minimising `Σ wᵢ (gᵢ · (q − pᵢ))²` over the pixels `pᵢ` of the
/// window around `q` (`gᵢ` the image gradient there, `wᵢ` a Gaussian of `|pᵢ − q|`), iterated;
/// `None` if the system is singular or the corner runs off by more than the window.
fn refine_corner(img: &[f32], w: usize, h: usize, start: PointPx) -> Option<PointPx> {
    let mut q = start;
    let r = REFINE_HALF_WINDOW;
    let sigma2 = REFINE_WEIGHT_SIGMA_PX.powi(2);
    let at = |x: i64, y: i64| f64::from(img[y.clamp(0, h as i64 - 1) as usize * w + x.clamp(0, w as i64 - 1) as usize]);
    for _ in 0..20 {
        let (cx, cy) = (q[0].round() as i64, q[1].round() as i64);
        let (mut a, mut b, mut c, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for y in cy - i64::from(r)..=cy + i64::from(r) {
            for x in cx - i64::from(r)..=cx + i64::from(r) {
                let gx = (at(x + 1, y) - at(x - 1, y)) / 2.0;
                let gy = (at(x, y + 1) - at(x, y - 1)) / 2.0;
                let (px, py) = (x as f64, y as f64);
                let wt = (-((px - q[0]).powi(2) + (py - q[1]).powi(2)) / (2.0 * sigma2)).exp();
                let (gxx, gxy, gyy) = (wt * gx * gx, wt * gx * gy, wt * gy * gy);
                (a, b, c) = (a + gxx, b + gxy, c + gyy);
                bx += gxx * px + gxy * py;
                by += gxy * px + gyy * py;
            }
        }
        let det = a * c - b * b;
        if det.abs() < 1e-9 * (a * c).max(1e-300) {
            return None;
        }
        let next = [(c * bx - b * by) / det, (a * by - b * bx) / det];
        let step = (next[0] - q[0]).hypot(next[1] - q[1]);
        q = next;
        if (q[0] - start[0]).hypot(q[1] - start[1]) > f64::from(r) || !(0.0..(w - 1) as f64).contains(&q[0]) || !(0.0..(h - 1) as f64).contains(&q[1]) {
            return None;
        }
        if step < 1e-4 {
            break;
        }
    }
    Some(q)
}

/// Plain DLT homography from lattice coordinates to pixels (pixels centred and scaled first).
fn lattice_homography(pairs: &[([f64; 2], PointPx)]) -> Matrix3<f64> {
    let n = pairs.len() as f64;
    let c = pairs.iter().fold([0.0, 0.0], |s, p| [s[0] + p.1[0] / n, s[1] + p.1[1] / n]);
    let s = pairs.iter().map(|p| (p.1[0] - c[0]).hypot(p.1[1] - c[1])).sum::<f64>() / n;
    let mut a = DMatrix::zeros(2 * pairs.len(), 9);
    for (k, (g, p)) in pairs.iter().enumerate() {
        let (u, v) = ((p[0] - c[0]) / s, (p[1] - c[1]) / s);
        let x = [g[0], g[1], 1.0];
        for q in 0..3 {
            a[(2 * k, q)] = x[q];
            a[(2 * k, 6 + q)] = -u * x[q];
            a[(2 * k + 1, 3 + q)] = x[q];
            a[(2 * k + 1, 6 + q)] = -v * x[q];
        }
    }
    let eig = (a.transpose() * &a).symmetric_eigen();
    let (k, _) = eig.eigenvalues.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)).unwrap_or((0, &0.0));
    let hv = eig.eigenvectors.column(k);
    let hn = Matrix3::new(hv[0], hv[1], hv[2], hv[3], hv[4], hv[5], hv[6], hv[7], hv[8]);
    Matrix3::new(s, 0.0, c[0], 0.0, s, c[1], 0.0, 0.0, 1.0) * hn
}

/// Apply a lattice homography.
fn apply(h: &Matrix3<f64>, i: f64, j: f64) -> PointPx {
    let q = h * Vector3::new(i, j, 1.0);
    [q.x / q.z, q.y / q.z]
}

/// Grow a lattice over the candidates from the one nearest their middle: lattice point → index.
fn grow_lattice(candidates: &[PointPx], board: &Checkerboard) -> Result<HashMap<(i32, i32), usize>, VisionError> {
    let needed = board.nx * board.ny;
    let not_found = |reason: String| VisionError::NotFound { score: 0.0, min_score: 1.0, reason: format!("checkerboard {} x {}: {reason}", board.nx, board.ny) };
    if candidates.len() < needed {
        return Err(not_found(format!("{} corner candidates, the board has {needed}", candidates.len())));
    }
    let dist = |a: PointPx, b: PointPx| (a[0] - b[0]).hypot(a[1] - b[1]);
    let n = candidates.len() as f64;
    let middle = candidates.iter().fold([0.0, 0.0], |s, p| [s[0] + p[0] / n, s[1] + p[1] / n]);
    let seed = (0..candidates.len()).min_by(|&a, &b| dist(candidates[a], middle).total_cmp(&dist(candidates[b], middle))).unwrap_or(0);
    let origin = candidates[seed];
    let mut near: Vec<usize> = (0..candidates.len()).filter(|&k| k != seed).collect();
    near.sort_by(|&a, &b| dist(candidates[a], origin).total_cmp(&dist(candidates[b], origin)));
    let dir = |k: usize| [candidates[k][0] - origin[0], candidates[k][1] - origin[1]];
    let ex = dir(near[0]);
    let ey = near[1..]
        .iter()
        .map(|&k| dir(k))
        .find(|d| (ex[0] * d[0] + ex[1] * d[1]).abs() < 0.7 * ex[0].hypot(ex[1]) * d[0].hypot(d[1]))
        .ok_or_else(|| not_found("the corners near the middle lie on one line".into()))?;
    let mut lattice: HashMap<(i32, i32), usize> = HashMap::from([((0, 0), seed)]);
    let mut used = vec![false; candidates.len()];
    used[seed] = true;
    let mut h = Matrix3::new(ex[0], ey[0], origin[0], ex[1], ey[1], origin[1], 0.0, 0.0, 1.0);
    let reach = board.nx.max(board.ny) as i32;
    loop {
        let mut added = false;
        let frontier: Vec<(i32, i32)> = lattice
            .keys()
            .flat_map(|&(i, j)| [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)])
            .filter(|g| !lattice.contains_key(g) && g.0.abs() <= reach && g.1.abs() <= reach)
            .collect();
        for g in frontier {
            if lattice.contains_key(&g) {
                continue;
            }
            let p = apply(&h, f64::from(g.0), f64::from(g.1));
            let spacing = dist(p, apply(&h, f64::from(g.0) + 1.0, f64::from(g.1))).min(dist(p, apply(&h, f64::from(g.0), f64::from(g.1) + 1.0)));
            let best = (0..candidates.len()).filter(|&k| !used[k]).min_by(|&a, &b| dist(candidates[a], p).total_cmp(&dist(candidates[b], p)));
            if let Some(k) = best.filter(|&k| dist(candidates[k], p) < LATTICE_TOLERANCE * spacing) {
                lattice.insert(g, k);
                used[k] = true;
                added = true;
            }
        }
        if !added {
            break;
        }
        if lattice.len() >= 4 {
            let pairs: Vec<([f64; 2], PointPx)> = lattice.iter().map(|(&(i, j), &k)| ([f64::from(i), f64::from(j)], candidates[k])).collect();
            h = lattice_homography(&pairs);
        }
    }
    let (imin, imax) = lattice.keys().fold((i32::MAX, i32::MIN), |(a, b), g| (a.min(g.0), b.max(g.0)));
    let (jmin, jmax) = lattice.keys().fold((i32::MAX, i32::MIN), |(a, b), g| (a.min(g.1), b.max(g.1)));
    let (cols, rows) = ((imax - imin + 1) as usize, (jmax - jmin + 1) as usize);
    let fits = (cols, rows) == (board.nx, board.ny) || (cols, rows) == (board.ny, board.nx);
    if lattice.len() != needed || !fits {
        return Err(not_found(format!("found a lattice of {} corners spanning {cols} x {rows}", lattice.len())));
    }
    Ok(lattice.into_iter().map(|((i, j), k)| ((i - imin, j - jmin), k)).collect())
}

/// Put the lattice in the board's order: board x along the lattice axis with `nx` corners, the
/// face seen from the front (board +x then +y turn like image u then −v), the dark square at
/// the origin.
fn orient(lattice: HashMap<(i32, i32), usize>, candidates: &[PointPx], img: &[f32], w: usize, h: usize, board: &Checkerboard) -> Result<Vec<PointPx>, VisionError> {
    let (nx, ny) = (board.nx as i32, board.ny as i32);
    let cols = lattice.keys().map(|g| g.0).max().unwrap_or(0) + 1;
    // Transpose if the lattice's first axis has the board's ny corners.
    let mut grid: HashMap<(i32, i32), usize> = if cols == nx { lattice } else { lattice.into_iter().map(|((i, j), k)| ((j, i), k)).collect() };
    let at = |grid: &HashMap<(i32, i32), usize>, i: i32, j: i32| candidates[grid[&(i, j)]];
    // Handedness: from the front, image(+x) × image(+y) < 0 with v down.
    let (o, px, py) = (at(&grid, 0, 0), at(&grid, 1, 0), at(&grid, 0, 1));
    let cross = (px[0] - o[0]) * (py[1] - o[1]) - (px[1] - o[1]) * (py[0] - o[0]);
    if cross > 0.0 {
        grid = grid.into_iter().map(|((i, j), k)| ((i, ny - 1 - j), k)).collect();
    }
    // The square diagonally outside corner (0, 0) is dark; its neighbour along x is light.
    let pairs: Vec<([f64; 2], PointPx)> = grid.iter().map(|(&(i, j), &k)| ([f64::from(i), f64::from(j)], candidates[k])).collect();
    let hm = lattice_homography(&pairs);
    let shade = |i: f64, j: f64| {
        let p = apply(&hm, i, j);
        sample(img, w, h, p[0], p[1])
    };
    let origin_is_dark = shade(-0.5, -0.5) + shade(0.5, 0.5) < shade(0.5, -0.5) + shade(-0.5, 0.5);
    if !origin_is_dark {
        grid = grid.into_iter().map(|((i, j), k)| ((nx - 1 - i, ny - 1 - j), k)).collect();
    }
    Ok((0..ny).flat_map(|j| (0..nx).map(move |i| (i, j))).map(|g| candidates[grid[&g]]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::synth::checkerboard_image as board_image;

    #[test]
    fn finds_every_inner_corner_of_a_synthetic_board_in_order_to_0_02_px() {
        let origin = [37.3, 21.6];
        let pitch = 23.7;
        let img = board_image((10, 7), pitch, origin, (300, 220));
        let board = Checkerboard { nx: 9, ny: 6 };
        let corners = find_checkerboard(&img, &board).unwrap();
        assert_eq!(corners.len(), 54);
        // Seen from the front, board y runs up the image (−v): the board's dark origin square
        // is the image's bottom-left one, and row j of corners lies at v = origin + (6 − j)·pitch.
        let mut worst = 0.0f64;
        for j in 0..6 {
            for i in 0..9 {
                let p = corners[i + 9 * j];
                let expected = [origin[0] + (i + 1) as f64 * pitch, origin[1] + (6 - j) as f64 * pitch];
                worst = worst.max((p[0] - expected[0]).hypot(p[1] - expected[1]));
            }
        }
        assert!(worst < 0.02, "worst corner error {worst} px");
    }

    #[test]
    fn refuses_a_board_that_a_half_turn_maps_onto_itself() {
        let img = GrayImage::new(64, 64);
        assert!(matches!(find_checkerboard(&img, &Checkerboard { nx: 8, ny: 6 }), Err(VisionError::BadParameter { .. })));
    }

    #[test]
    fn reports_a_partly_hidden_board() {
        // Only 8 of the 10 columns of squares fit in the image.
        let img = board_image((10, 7), 30.0, [20.0, 20.0], (260, 260));
        let err = find_checkerboard(&img, &Checkerboard { nx: 9, ny: 6 }).unwrap_err();
        assert!(err.to_string().contains("checkerboard 9 x 6"), "{err}");
    }
}
