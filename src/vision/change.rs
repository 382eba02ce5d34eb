//! Change detection between two frames inside a region of attention (seed 002 §2.2): the absolute
//! difference of the (lightly blurred) frames is thresholded, opened to drop isolated pixels, and
//! reported when enough pixels changed.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::preprocess::{self, StructuringElement, FOREGROUND};
use super::VisionError;

/// An axis-aligned region of attention, px (`x`, `y` of the top-left pixel, size).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Region {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
}

/// Tuning of [`detect_change`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChangeParams {
    /// Blur of both frames before differencing, px (0 = none).
    pub blur_sigma: f64,
    /// A pixel changed when the frames differ by more than this, grey levels.
    pub min_difference: u8,
    /// Side of the square opening element that removes isolated changed pixels, px.
    pub open_size: u32,
    /// Fewest changed pixels that count as a change of the scene.
    pub min_changed_pixels: usize,
}

impl Default for ChangeParams {
    fn default() -> Self {
        Self { blur_sigma: 1.0, min_difference: 25, open_size: 3, min_changed_pixels: 50 }
    }
}

/// What changed inside the region.
#[derive(Debug, Clone, PartialEq)]
pub struct Change {
    /// Whether at least `min_changed_pixels` changed.
    pub changed: bool,
    /// Number of changed pixels after the opening.
    pub changed_pixels: usize,
    /// Bounding box of the changed pixels in full-image coordinates, if any.
    pub bounding_box: Option<Region>,
    /// Changed pixels (255) of the region, region-sized.
    pub mask: GrayImage,
}

/// Compares `before` and `after` inside `region`. Errors when the frames differ in size or the
/// region leaves the image.
pub fn detect_change(before: &GrayImage, after: &GrayImage, region: Region, params: &ChangeParams) -> Result<Change, VisionError> {
    if before.dimensions() != after.dimensions() {
        return Err(VisionError::SizeMismatch { first: before.dimensions(), second: after.dimensions() });
    }
    let fits = region.width > 0 && region.height > 0 && region.x as u64 + region.width as u64 <= before.width() as u64 && region.y as u64 + region.height as u64 <= before.height() as u64;
    if !fits {
        return Err(VisionError::BadParameter { name: "region", value: format!("{region:?}"), expected: "a non-empty region inside the image" });
    }
    let crop = |img: &GrayImage| image::imageops::crop_imm(img, region.x, region.y, region.width, region.height).to_image();
    let (mut a, mut b) = (crop(before), crop(after));
    if params.blur_sigma > 0.0 {
        a = preprocess::gaussian_blur(&a, params.blur_sigma)?;
        b = preprocess::gaussian_blur(&b, params.blur_sigma)?;
    }
    let diff: Vec<u8> = a.as_raw().iter().zip(b.as_raw()).map(|(&p, &q)| if p.abs_diff(q) > params.min_difference { FOREGROUND } else { 0 }).collect();
    let diff = GrayImage::from_raw(region.width, region.height, diff).expect("buffer size matches");
    let mask = preprocess::open(&diff, StructuringElement::Rect { width: params.open_size, height: params.open_size })?;
    let (mut x0, mut y0, mut x1, mut y1, mut n) = (u32::MAX, u32::MAX, 0, 0, 0usize);
    for (x, y, p) in mask.enumerate_pixels() {
        if p[0] != 0 {
            n += 1;
            x0 = x0.min(x);
            y0 = y0.min(y);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    let bounding_box = (n > 0).then(|| Region { x: region.x + x0, y: region.y + y0, width: x1 - x0 + 1, height: y1 - y0 + 1 });
    Ok(Change { changed: n >= params.min_changed_pixels, changed_pixels: n, bounding_box, mask })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn an_object_placed_in_the_region_is_found_and_noise_is_not() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let noisy = |rng: &mut rand_chacha::ChaCha8Rng, object: bool| {
            GrayImage::from_fn(120, 80, |x, y| {
                let base = if object && (50..70).contains(&x) && (30..45).contains(&y) { 190.0 } else { 80.0 };
                image::Luma([(base + rng.random_range(-6.0..6.0f64)).round() as u8])
            })
        };
        let (empty, again, placed) = (noisy(&mut rng, false), noisy(&mut rng, false), noisy(&mut rng, true));
        let region = Region { x: 10, y: 10, width: 100, height: 60 };
        let params = ChangeParams::default();
        assert!(!detect_change(&empty, &again, region, &params).unwrap().changed);
        let change = detect_change(&empty, &placed, region, &params).unwrap();
        assert!(change.changed);
        let bb = change.bounding_box.unwrap();
        assert!(bb.x.abs_diff(50) <= 1 && bb.y.abs_diff(30) <= 1 && bb.width.abs_diff(20) <= 2 && bb.height.abs_diff(15) <= 2, "{bb:?}");
        // An object outside the region of attention is not seen.
        let outside = Region { x: 0, y: 0, width: 40, height: 80 };
        assert!(!detect_change(&empty, &placed, outside, &params).unwrap().changed);
        assert!(detect_change(&empty, &GrayImage::new(5, 5), region, &params).is_err());
    }
}
