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

/// Tuning of [`segment_placed`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentParams {
    /// Radius of the box mean both frames are smoothed with before they are compared, px.
    pub smooth_radius: u32,
    /// The threshold is this many times the noise of the difference, estimated in the region's
    /// border band (where nothing has changed once the hand has gone) …
    pub noise_factor: f64,
    /// … and at least this, grey levels.
    pub min_offset: u8,
    /// Width of the region's border band, px.
    pub band_px: u32,
    /// Side of the square elements of the closing, then the opening, of the changed pixels, px.
    pub close_size: u32,
    /// See `close_size`.
    pub open_size: u32,
    /// Fewest pixels of a placed object.
    pub min_area_px: usize,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self { smooth_radius: 1, noise_factor: 6.0, min_offset: 12, band_px: 16, close_size: 3, open_size: 3, min_area_px: 200 }
    }
}

/// An object segmented by [`segment_placed`].
#[derive(Debug, Clone, PartialEq)]
pub struct Placed {
    /// The object's pixels (255) within their bounding box (2 px margin) inside the region's
    /// inner part (the region less its border band).
    pub mask: GrayImage,
    /// The mask's top-left pixel in the image.
    pub origin: [u32; 2],
    /// Its pixel count.
    pub area_px: usize,
    /// The threshold used, grey levels.
    pub threshold: f64,
}

/// The object that appeared between `reference` (the empty scene) and `after` (the hand gone)
/// inside `region` (§2.2): the difference of the two smoothed frames is thresholded by a dynamic
/// threshold — a multiple of the difference's noise in the region's border band, where nothing
/// has changed, so that small changes melt into the static background — closed, opened, and
/// the largest 8-connected component kept. `None` when nothing large enough appeared.
pub fn segment_placed(reference: &GrayImage, after: &GrayImage, region: Region, params: &SegmentParams) -> Result<Option<Placed>, VisionError> {
    if reference.dimensions() != after.dimensions() {
        return Err(VisionError::SizeMismatch { first: reference.dimensions(), second: after.dimensions() });
    }
    let b = params.band_px;
    let fits = region.width > 2 * b + 2 && region.height > 2 * b + 2 && region.x as u64 + region.width as u64 <= reference.width() as u64 && region.y as u64 + region.height as u64 <= reference.height() as u64;
    if !fits {
        return Err(VisionError::BadParameter { name: "region", value: format!("{region:?}"), expected: "a region inside the image, wider and taller than twice its border band" });
    }
    let crop = |img: &GrayImage| preprocess::box_mean(&image::imageops::crop_imm(img, region.x, region.y, region.width, region.height).to_image(), params.smooth_radius.max(1));
    let (a, c) = (crop(reference), crop(after));
    let (w, h) = (region.width as usize, region.height as usize);
    let diff: Vec<f64> = a.as_raw().iter().zip(c.as_raw()).map(|(&p, &q)| f64::from(p) - f64::from(q)).collect();
    // The band's noise: the RMS difference there.
    let in_band = |x: usize, y: usize| x < b as usize || y < b as usize || x >= w - b as usize || y >= h - b as usize;
    let (mut sum, mut n) = (0.0, 0usize);
    for y in 0..h {
        for x in (0..w).filter(|&x| in_band(x, y)) {
            sum += diff[y * w + x].powi(2);
            n += 1;
        }
    }
    let threshold = (params.noise_factor * (sum / n.max(1) as f64).sqrt()).max(f64::from(params.min_offset));
    let (iw, ih) = (w - 2 * b as usize, h - 2 * b as usize);
    let changed: Vec<u8> = (0..ih).flat_map(|y| (0..iw).map(move |x| (x + b as usize, y + b as usize))).map(|(x, y)| if diff[y * w + x].abs() > threshold { FOREGROUND } else { 0 }).collect();
    let changed = GrayImage::from_raw(iw as u32, ih as u32, changed).expect("buffer size matches");
    let closed = preprocess::close(&changed, StructuringElement::Rect { width: params.close_size, height: params.close_size })?;
    let opened = preprocess::open(&closed, StructuringElement::Rect { width: params.open_size, height: params.open_size })?;
    let labels = imageproc::region_labelling::connected_components(&opened, imageproc::region_labelling::Connectivity::Eight, image::Luma([0u8]));
    let mut counts: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    for p in labels.pixels().filter(|p| p[0] != 0) {
        *counts.entry(p[0]).or_default() += 1;
    }
    let Some((&label, &area_px)) = counts.iter().max_by_key(|&(l, c)| (*c, std::cmp::Reverse(*l))) else { return Ok(None) };
    if area_px < params.min_area_px {
        return Ok(None);
    }
    // The component's bounding box with a 2 px margin.
    let (mut x0, mut y0, mut x1, mut y1) = (u32::MAX, u32::MAX, 0, 0);
    for (x, y, _) in labels.enumerate_pixels().filter(|(_, _, p)| p[0] == label) {
        (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
    }
    let (x0, y0) = (x0.saturating_sub(2), y0.saturating_sub(2));
    let (x1, y1) = ((x1 + 2).min(iw as u32 - 1), (y1 + 2).min(ih as u32 - 1));
    let mask = GrayImage::from_fn(x1 - x0 + 1, y1 - y0 + 1, |x, y| image::Luma([if labels.get_pixel(x + x0, y + y0)[0] == label { FOREGROUND } else { 0 }]));
    Ok(Some(Placed { mask, origin: [region.x + b + x0, region.y + b + y0], area_px, threshold }))
}

/// What [`Attention::observe`] saw in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Watch {
    /// Nothing moves in the region.
    Quiet,
    /// Something (the hand) is in the region or moving in it.
    Alarm,
    /// The hand has left and the scene is still: the inner region may be segmented.
    Settled,
}

/// The region of attention watched frame by frame (§2.2): any change between two consecutive
/// frames raises the alarm; once the region's border band is back to the empty scene and two
/// consecutive frames agree, the scene has settled.
#[derive(Debug, Clone)]
pub struct Attention {
    /// The region.
    pub region: Region,
    /// The empty scene.
    pub reference: GrayImage,
    previous: GrayImage,
    alarmed: bool,
    params: ChangeParams,
    band_px: u32,
}

impl Attention {
    /// Start watching `region` of the empty scene `reference`; `band_px` is the border band
    /// that must be clear again for the hand to have left.
    pub fn new(reference: GrayImage, region: Region, band_px: u32, params: ChangeParams) -> Attention {
        Attention { region, previous: reference.clone(), reference, alarmed: false, params, band_px }
    }

    /// Look at the next frame.
    pub fn observe(&mut self, frame: &GrayImage) -> Result<Watch, VisionError> {
        let moving = detect_change(&self.previous, frame, self.region, &self.params)?.changed;
        self.previous = frame.clone();
        if moving {
            self.alarmed = true;
            return Ok(Watch::Alarm);
        }
        if !self.alarmed {
            return Ok(Watch::Quiet);
        }
        // The band: the region's four edges, each `band_px` deep.
        let r = self.region;
        let b = self.band_px.min(r.width / 2).min(r.height / 2).max(1);
        let edges = [Region { height: b, ..r }, Region { y: r.y + r.height - b, height: b, ..r }, Region { width: b, ..r }, Region { x: r.x + r.width - b, width: b, ..r }];
        for edge in edges {
            if detect_change(&self.reference, frame, edge, &ChangeParams { min_changed_pixels: self.params.min_changed_pixels.min(edge.width as usize * edge.height as usize / 4).max(1), ..self.params })?.changed {
                return Ok(Watch::Alarm);
            }
        }
        self.alarmed = false;
        Ok(Watch::Settled)
    }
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
