//! Offline pixel calibration (seed 000, eq. 8 and Table 8): `d_p = C_mm / C_pixel` from a frame of
//! known size seen in several images.
//!
//! # Which perimeter is compared with which
//!
//! The paper measures `C_pixel = 2(a + b)`, with `a` and `b` the sides of the frame's minimum-area
//! rectangle in the image, and divides the frame's actual perimeter `C_mm` by it. A phone frame has
//! rounded corners, so its true perimeter is shorter than its bounding rectangle's by
//! `(8 − 2π)·r` for a corner radius `r` (see [`rounded_rect_perimeter`]); mixing the two biases
//! `d_p` low by that fraction (2.3 % for r = 6 mm on a 150 × 72 mm frame). [`pixel_scale`]
//! therefore takes, per image, a measured pixel length and the physical length *of the same
//! construction*: either `2(a + b)` in pixels with `2(W + H)` of the frame's nominal bounding box in
//! mm (the paper's measurement, without its bias), or a contour length in pixels with the true
//! perimeter in mm. The result is only as good as that pairing.

use serde::Serialize;

use super::error::{check_values, CalibError};

/// The pixel scale of a camera from several images, with its spread.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PixelScale {
    /// Mean of the per-image scales (the paper's estimate), mm per pixel.
    pub mean_mm_per_px: f64,
    /// Sample standard deviation of the per-image scales (0 for one image), mm per pixel.
    pub std_mm_per_px: f64,
    /// Smallest per-image scale, mm per pixel.
    pub min_mm_per_px: f64,
    /// Largest per-image scale, mm per pixel.
    pub max_mm_per_px: f64,
    /// `reference_mm[i] / measured_px[i]` for every image, mm per pixel.
    pub per_image_mm_per_px: Vec<f64>,
}

/// Eq. 8 over several images: `d_p,i = reference_mm[i] / measured_px[i]`, then mean and spread.
///
/// `measured_px[i]` is a length measured in image `i` (pixels) and `reference_mm[i]` the physical
/// length of the same construction (see the module documentation for which pairs are unbiased).
/// Errors: no images, lengths that differ, or a length that is not finite and positive.
pub fn pixel_scale(measured_px: &[f64], reference_mm: &[f64]) -> Result<PixelScale, CalibError> {
    if measured_px.len() != reference_mm.len() {
        return Err(CalibError::LengthMismatch { what: "pixel calibration: measured against reference lengths", left: measured_px.len(), right: reference_mm.len() });
    }
    if measured_px.is_empty() {
        return Err(CalibError::TooFew { what: "pixel calibration images", needed: 1, got: 0 });
    }
    check_values("measured pixel length", measured_px, true)?;
    check_values("reference length (mm)", reference_mm, true)?;
    let per_image: Vec<f64> = reference_mm.iter().zip(measured_px).map(|(mm, px)| mm / px).collect();
    let (mean, std) = mean_std(&per_image);
    Ok(PixelScale {
        mean_mm_per_px: mean,
        std_mm_per_px: std,
        min_mm_per_px: per_image.iter().copied().fold(f64::INFINITY, f64::min),
        max_mm_per_px: per_image.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        per_image_mm_per_px: per_image,
    })
}

/// Perimeter of a `width × height` rectangle whose corners are rounded with radius `radius`:
/// `2(width + height) − (8 − 2π)·radius` (any unit; `radius = 0` gives the paper's `2(a + b)`).
pub fn rounded_rect_perimeter(width: f64, height: f64, radius: f64) -> f64 {
    2.0 * (width + height) - (8.0 - 2.0 * std::f64::consts::PI) * radius
}

/// Mean and sample standard deviation (0 for fewer than two values).
pub(crate) fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}
