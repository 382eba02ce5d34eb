//! Canny edge detection with sub-pixel edge points: Gaussian blur, Sobel gradient, non-maximum
//! suppression, hysteresis, then each edge pixel moved to the maximum of a parabola through the
//! gradient magnitudes across the edge (Devernay-style). Positions in image coordinates: pixel
//! (0, 0) is the centre of the top-left pixel, u right, v down.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::preprocess::{self, FOREGROUND};
use super::{PointPx, VisionError};

/// Tuning of [`canny`]. Thresholds are gradient magnitudes in grey levels per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CannyParams {
    /// Gaussian blur before the gradient, px (0 = none).
    pub sigma: f64,
    /// Hysteresis low threshold, grey levels / px.
    pub low: f64,
    /// Hysteresis high threshold, grey levels / px.
    pub high: f64,
}

impl Default for CannyParams {
    fn default() -> Self {
        Self { sigma: 1.0, low: 8.0, high: 20.0 }
    }
}

/// One sub-pixel edge point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EdgePoint {
    /// Sub-pixel position [u, v], px.
    pub position: PointPx,
    /// Gradient (du, dv), grey levels per px, pointing from dark to bright.
    pub gradient: [f64; 2],
}

/// Result of [`canny`]: the binary edge mask and the sub-pixel point of each edge pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeMap {
    /// 255 on edge pixels, 0 elsewhere.
    pub mask: GrayImage,
    /// One point per edge pixel, in row-major pixel order.
    pub points: Vec<EdgePoint>,
}

/// Canny edges with sub-pixel points. Errors on thresholds that are negative, non-finite or
/// `low > high`, and on a bad `sigma`.
pub fn canny(img: &GrayImage, params: &CannyParams) -> Result<EdgeMap, VisionError> {
    let (mask, gradients) = canny_with_gradients(img, params)?;
    let (gx, gy, magnitude2) = gradients;
    let w = img.width() as usize;
    let magnitude = |i: usize| (magnitude2[i] as f64).sqrt();
    let mut points = Vec::new();
    for (i, _) in mask.as_raw().iter().enumerate().filter(|(_, m)| **m != 0) {
        let (dx, dy) = (gx[i] as f64 / 8.0, gy[i] as f64 / 8.0);
        let (x, y) = ((i % w) as f64, (i / w) as f64);
        // Parabola through the magnitudes across the edge, along the quantised neighbour
        // direction used in the suppression.
        let (sx, sy) = quantised_direction(dx, dy);
        let step = sy as isize * w as isize + sx as isize;
        let (a, m, b) = (magnitude((i as isize - step) as usize), magnitude(i), magnitude((i as isize + step) as usize));
        let curvature = a - 2.0 * m + b;
        let t = if curvature < 0.0 { 0.5 * (a - b) / curvature } else { 0.0 };
        points.push(EdgePoint { position: [x + t * sx, y + t * sy], gradient: [dx, dy] });
    }
    Ok(EdgeMap { mask, points })
}

/// Canny edge mask only (255 on edge pixels), without the sub-pixel points.
pub fn canny_mask(img: &GrayImage, params: &CannyParams) -> Result<GrayImage, VisionError> {
    Ok(canny_with_gradients(img, params)?.0)
}

/// Sobel gradients (du, dv) and their squared magnitudes, in Sobel units (8 × grey levels / px).
type Gradients = (Vec<i16>, Vec<i16>, Vec<i32>);

/// The edge mask and the gradients it came from.
fn canny_with_gradients(img: &GrayImage, params: &CannyParams) -> Result<(GrayImage, Gradients), VisionError> {
    let CannyParams { sigma, low, high } = *params;
    if !(low >= 0.0 && high >= low && high.is_finite()) {
        return Err(VisionError::BadParameter {
            name: "canny thresholds",
            value: format!("low {low}, high {high}"),
            expected: "0 <= low <= high, finite",
        });
    }
    let smoothed = if sigma > 0.0 { preprocess::gaussian_blur(img, sigma)? } else { img.clone() };
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (gx, gy) = sobel(&smoothed);
    // Squared magnitudes compare like magnitudes, without a square root per pixel.
    let magnitude2: Vec<i32> = gx.iter().zip(&gy).map(|(&x, &y)| x as i32 * x as i32 + y as i32 * y as i32).collect();
    let squared = |t: f64| ((t * 8.0) * (t * 8.0)).min(i32::MAX as f64) as i32;
    let (low2, high2) = (squared(low).max(1), squared(high).max(1));
    // Non-maximum suppression along the gradient direction quantised to 4 sectors.
    let mut candidate = vec![0u8; w * h]; // 0 none, 1 weak, 2 strong
    for y in 1..h.saturating_sub(1) {
        for x in 1..w - 1 {
            let i = y * w + x;
            let m = magnitude2[i];
            if m < low2 {
                continue;
            }
            let (sx, sy) = quantised_direction(gx[i] as f64, gy[i] as f64);
            let step = sy as isize * w as isize + sx as isize;
            let (a, b) = (magnitude2[(i as isize - step) as usize], magnitude2[(i as isize + step) as usize]);
            if m > a && m >= b {
                candidate[i] = if m >= high2 { 2 } else { 1 };
            }
        }
    }
    // Hysteresis: keep weak pixels 8-connected to a strong one.
    let mut mask = vec![0u8; w * h];
    let mut stack: Vec<usize> = Vec::new();
    for start in 0..w * h {
        if candidate[start] != 2 || mask[start] != 0 {
            continue;
        }
        mask[start] = FOREGROUND;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let j = ny * w + nx;
                    if candidate[j] != 0 && mask[j] == 0 {
                        mask[j] = FOREGROUND;
                        stack.push(j);
                    }
                }
            }
        }
    }
    let mask = GrayImage::from_raw(w as u32, h as u32, mask).expect("buffer size matches");
    Ok((mask, (gx, gy, magnitude2)))
}

/// Neighbour step (du, dv) of the sector that contains the gradient direction.
fn quantised_direction(dx: f64, dy: f64) -> (f64, f64) {
    let tan22 = 0.414_213_57;
    if dy.abs() <= tan22 * dx.abs() {
        (1.0, 0.0)
    } else if dx.abs() <= tan22 * dy.abs() {
        (0.0, 1.0)
    } else if (dx > 0.0) == (dy > 0.0) {
        (1.0, 1.0)
    } else {
        (-1.0, 1.0)
    }
}

/// 3×3 Sobel gradients (du, dv) of an 8-bit image; border pixels get zero.
pub fn sobel(img: &GrayImage) -> (Vec<i16>, Vec<i16>) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let p = img.as_raw();
    let mut gx = vec![0i16; w * h];
    let mut gy = vec![0i16; w * h];
    for y in 1..h.saturating_sub(1) {
        let (up, mid, down) = (&p[(y - 1) * w..y * w], &p[y * w..(y + 1) * w], &p[(y + 1) * w..(y + 2) * w]);
        for x in 1..w - 1 {
            let at = |r: &[u8], dx: usize| r[x + dx - 1] as i16;
            gx[y * w + x] = at(up, 2) - at(up, 0) + 2 * (at(mid, 2) - at(mid, 0)) + at(down, 2) - at(down, 0);
            gy[y * w + x] = at(down, 0) - at(up, 0) + 2 * (at(down, 1) - at(up, 1)) + at(down, 2) - at(up, 2);
        }
    }
    (gx, gy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subpixel_points_of_a_straight_edge_lie_on_it() {
        // Anti-aliased edge u = 20.3 + 0.1·v (dark on the left, bright on the right), area coverage.
        let img = GrayImage::from_fn(48, 40, |x, y| {
            let mut cover = 0.0f64;
            for s in 0..16 {
                for t in 0..16 {
                    let (u, v) = (x as f64 - 0.5 + (s as f64 + 0.5) / 16.0, y as f64 - 0.5 + (t as f64 + 0.5) / 16.0);
                    if u > 20.3 + 0.1 * v {
                        cover += 1.0 / 256.0;
                    }
                }
            }
            image::Luma([(50.0 + 150.0 * cover).round() as u8])
        });
        let edges = canny(&img, &CannyParams::default()).unwrap();
        let inner: Vec<_> = edges.points.iter().filter(|p| (5.0..35.0).contains(&p.position[1])).collect();
        assert!(inner.len() >= 29);
        for p in inner {
            let err = p.position[0] - (20.3 + 0.1 * p.position[1]);
            assert!(err.abs() < 0.12, "{:?} off by {err}", p.position);
            assert!(p.gradient[0] > 0.0);
        }
    }

    #[test]
    fn flat_image_has_no_edges_and_bad_thresholds_are_refused() {
        let img = GrayImage::from_pixel(20, 20, image::Luma([90]));
        assert!(canny(&img, &CannyParams::default()).unwrap().points.is_empty());
        assert!(canny(&img, &CannyParams { sigma: 1.0, low: 5.0, high: 1.0 }).is_err());
    }
}
