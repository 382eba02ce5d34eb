//! Preprocessing: Gaussian blur, thresholds (fixed, Otsu, local "dynamic"), binary morphology with
//! rectangle and ellipse kernels, and HSV conversion with range segmentation (seed 001 §2.4,
//! seed 002 §2.2). Binary images are `GrayImage`s holding 0 (background) and 255 (foreground).

use image::{GrayImage, RgbImage};

use super::VisionError;

/// Foreground value of binary images.
pub const FOREGROUND: u8 = 255;

/// Gaussian blur of an 8-bit image with a separable integer kernel (radius ⌈3σ⌉, weights summing
/// to 2^8 per pass, borders replicated). `sigma` must be finite and in (0, 20].
pub fn gaussian_blur(img: &GrayImage, sigma: f64) -> Result<GrayImage, VisionError> {
    if !(sigma > 0.0 && sigma <= 20.0) {
        return Err(VisionError::BadParameter {
            name: "sigma",
            value: sigma.to_string(),
            expected: "0 < sigma <= 20",
        });
    }
    let kernel = integer_gaussian_kernel(sigma);
    Ok(separable_blur(img, &kernel))
}

/// Gaussian weights for offsets -r..=r, rounded so that they sum to exactly 256.
fn integer_gaussian_kernel(sigma: f64) -> Vec<u32> {
    let radius = (3.0 * sigma).ceil() as i32;
    let raw: Vec<f64> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp()).collect();
    let sum: f64 = raw.iter().sum();
    let mut weights: Vec<u32> = raw.iter().map(|w| (w / sum * 256.0).round() as u32).collect();
    let total: i64 = weights.iter().map(|&w| w as i64).sum();
    // Put the rounding residue on the centre tap so the kernel keeps unit gain.
    let centre = radius as usize;
    weights[centre] = (weights[centre] as i64 + 256 - total) as u32;
    weights
}

/// Convolves rows then columns with the integer kernel `k` (sum 256), replicating borders; the
/// row pass is rounded back to 8 bits so both passes run on 16-bit lanes.
fn separable_blur(img: &GrayImage, k: &[u32]) -> GrayImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let r = k.len() / 2;
    let src = img.as_raw();
    let mut rows = vec![0u8; w * h];
    let mut padded = vec![0u8; w + 2 * r];
    let mut acc = vec![0u16; w];
    // Weights sum to 256, so a u16 accumulator cannot overflow (255·256 < 2^16).
    let weights: Vec<u16> = k.iter().map(|&x| x as u16).collect();
    for y in 0..h {
        let row = &src[y * w..(y + 1) * w];
        padded[..r].fill(row[0]);
        padded[r..r + w].copy_from_slice(row);
        padded[r + w..].fill(row[w - 1]);
        acc.fill(0);
        for (j, &kw) in weights.iter().enumerate() {
            for (a, &p) in acc.iter_mut().zip(&padded[j..j + w]) {
                *a = a.wrapping_add(p as u16 * kw);
            }
        }
        for (o, &a) in rows[y * w..(y + 1) * w].iter_mut().zip(&acc) {
            *o = ((a as u32 + 128) >> 8) as u8;
        }
    }
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        acc.fill(0);
        for (j, &kw) in weights.iter().enumerate() {
            let yy = (y + j).saturating_sub(r).min(h - 1);
            for (a, &p) in acc.iter_mut().zip(&rows[yy * w..(yy + 1) * w]) {
                *a = a.wrapping_add(p as u16 * kw);
            }
        }
        for (o, &a) in out[y * w..(y + 1) * w].iter_mut().zip(&acc) {
            *o = ((a as u32 + 128) >> 8) as u8;
        }
    }
    GrayImage::from_raw(w as u32, h as u32, out).expect("buffer size matches")
}

/// Otsu's threshold level of an 8-bit image (imageproc's implementation).
pub fn otsu_level(img: &GrayImage) -> u8 {
    imageproc::contrast::otsu_level(img)
}

/// Otsu's level of a 256-bin histogram: the level `t` maximising the between-class variance of
/// the classes `<= t` and `> t` (0 for an empty or single-valued histogram).
pub fn otsu_level_of_histogram(histogram: &[u64; 256]) -> u8 {
    let total: u64 = histogram.iter().sum();
    let sum_all: f64 = histogram.iter().enumerate().map(|(i, &n)| i as f64 * n as f64).sum();
    let (mut best, mut best_level) = (-1.0, 0u8);
    let (mut count_low, mut sum_low) = (0u64, 0.0);
    for (t, &n) in histogram.iter().enumerate() {
        count_low += n;
        sum_low += t as f64 * n as f64;
        let count_high = total - count_low;
        if count_low == 0 || count_high == 0 {
            continue;
        }
        let mean_low = sum_low / count_low as f64;
        let mean_high = (sum_all - sum_low) / count_high as f64;
        let between = count_low as f64 * count_high as f64 * (mean_low - mean_high).powi(2);
        if between > best {
            best = between;
            best_level = t as u8;
        }
    }
    best_level
}

/// Fixed threshold: foreground where the pixel is strictly greater than `level`.
pub fn threshold(img: &GrayImage, level: u8) -> GrayImage {
    let data = img.as_raw().iter().map(|&p| if p > level { FOREGROUND } else { 0 }).collect();
    GrayImage::from_raw(img.width(), img.height(), data).expect("buffer size matches")
}

/// Which side of the local mean a dynamic threshold keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polarity {
    /// Keep pixels brighter than the local mean by at least the offset.
    Light,
    /// Keep pixels darker than the local mean by at least the offset.
    Dark,
}

/// Local ("dynamic", HALCON `dyn_threshold`) threshold: a pixel is foreground where it differs from
/// the mean of its `(2·radius+1)²` neighbourhood by at least `offset` grey levels in the direction
/// `polarity` (seed 002 §2.2). Small slow changes melt into the background.
pub fn dynamic_threshold(img: &GrayImage, radius: u32, offset: u8, polarity: Polarity) -> Result<GrayImage, VisionError> {
    if radius == 0 {
        return Err(VisionError::BadParameter { name: "radius", value: "0".into(), expected: ">= 1" });
    }
    let mean = box_mean(img, radius);
    let data = img
        .as_raw()
        .iter()
        .zip(mean.as_raw())
        .map(|(&p, &m)| {
            let d = p as i32 - m as i32;
            let keep = match polarity {
                Polarity::Light => d >= offset as i32,
                Polarity::Dark => -d >= offset as i32,
            };
            if keep { FOREGROUND } else { 0 }
        })
        .collect();
    Ok(GrayImage::from_raw(img.width(), img.height(), data).expect("buffer size matches"))
}

/// Mean over a `(2·radius+1)²` box clipped to the image, by an integral image.
pub fn box_mean(img: &GrayImage, radius: u32) -> GrayImage {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let stride = w + 1;
    let mut integral = vec![0u64; stride * (h + 1)];
    for y in 0..h {
        let mut row_sum = 0u64;
        for x in 0..w {
            row_sum += img.as_raw()[y * w + x] as u64;
            integral[(y + 1) * stride + x + 1] = integral[y * stride + x + 1] + row_sum;
        }
    }
    let r = radius as usize;
    let mut out = vec![0u8; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let s = integral[y1 * stride + x1] + integral[y0 * stride + x0]
                - integral[y0 * stride + x1]
                - integral[y1 * stride + x0];
            let n = ((y1 - y0) * (x1 - x0)) as u64;
            out[y * w + x] = ((s + n / 2) / n) as u8;
        }
    }
    GrayImage::from_raw(w as u32, h as u32, out).expect("buffer size matches")
}

/// Structuring element of a binary morphology operation, centred on the pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StructuringElement {
    /// Axis-aligned rectangle `width` x `height` (odd sizes; an even size is rounded up).
    Rect {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// Ellipse inscribed in a `width` x `height` box (OpenCV's `MORPH_ELLIPSE` rule).
    Ellipse {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
}

impl StructuringElement {
    /// Half-width of the element on each row offset `dy` in `-ry..=ry`.
    fn row_half_widths(self) -> Result<Vec<usize>, VisionError> {
        let (w, h) = match self {
            Self::Rect { width, height } | Self::Ellipse { width, height } => (width, height),
        };
        if w == 0 || h == 0 || w > 255 || h > 255 {
            return Err(VisionError::BadParameter {
                name: "structuring element size",
                value: format!("{w}x{h}"),
                expected: "1..=255 pixels each way",
            });
        }
        let (rx, ry) = ((w / 2) as usize, (h / 2) as usize);
        Ok((0..=2 * ry)
            .map(|j| match self {
                Self::Rect { .. } => rx,
                Self::Ellipse { .. } => {
                    if ry == 0 {
                        return rx;
                    }
                    let dy = j as f64 - ry as f64;
                    let t = 1.0 - (dy * dy) / (ry as f64 * ry as f64);
                    (rx as f64 * t.max(0.0).sqrt()).round() as usize
                }
            })
            .collect())
    }
}

/// Binary dilation (non-zero input pixels are foreground; output 0/255); pixels outside the
/// image count as background.
pub fn dilate(img: &GrayImage, element: StructuringElement) -> Result<GrayImage, VisionError> {
    let half_widths = element.row_half_widths()?;
    Ok(BitImage::pack(img).dilated(&half_widths).unpack())
}

/// Binary erosion (non-zero input pixels are foreground; output 0/255); pixels outside the image
/// count as foreground, so regions touching the border do not shrink away from it.
pub fn erode(img: &GrayImage, element: StructuringElement) -> Result<GrayImage, VisionError> {
    let half_widths = element.row_half_widths()?;
    Ok(BitImage::pack(img).eroded(&half_widths).unpack())
}

/// Opening: erosion then dilation (removes foreground specks smaller than the element).
pub fn open(img: &GrayImage, element: StructuringElement) -> Result<GrayImage, VisionError> {
    let half_widths = element.row_half_widths()?;
    Ok(BitImage::pack(img).eroded(&half_widths).dilated(&half_widths).unpack())
}

/// Closing: dilation then erosion (fills background gaps smaller than the element).
pub fn close(img: &GrayImage, element: StructuringElement) -> Result<GrayImage, VisionError> {
    let half_widths = element.row_half_widths()?;
    Ok(BitImage::pack(img).dilated(&half_widths).eroded(&half_widths).unpack())
}

/// A binary image with one bit per pixel, 64 pixels per word (pixel x of a row is bit x % 64 of
/// word x / 64); bits past the row end stay zero.
struct BitImage {
    width: usize,
    height: usize,
    words_per_row: usize,
    bits: Vec<u64>,
}

impl BitImage {
    fn pack(img: &GrayImage) -> Self {
        let (width, height) = (img.width() as usize, img.height() as usize);
        let words_per_row = width.div_ceil(64);
        let mut bits = vec![0u64; words_per_row * height];
        for (row, dst) in img.as_raw().chunks_exact(width).zip(bits.chunks_exact_mut(words_per_row)) {
            for (chunk, word) in row.chunks(64).zip(dst.iter_mut()) {
                *word = chunk.iter().enumerate().fold(0u64, |acc, (j, &p)| acc | (((p != 0) as u64) << j));
            }
        }
        Self { width, height, words_per_row, bits }
    }

    fn unpack(&self) -> GrayImage {
        let mut out = vec![0u8; self.width * self.height];
        for (dst, row) in out.chunks_exact_mut(self.width).zip(self.bits.chunks_exact(self.words_per_row)) {
            for (chunk, &word) in dst.chunks_mut(64).zip(row) {
                for (j, p) in chunk.iter_mut().enumerate() {
                    *p = ((word >> j) & 1) as u8 * FOREGROUND;
                }
            }
        }
        GrayImage::from_raw(self.width as u32, self.height as u32, out).expect("buffer size matches")
    }

    /// Flips every pixel (bits past the row end stay zero).
    fn complement(mut self) -> Self {
        let tail = self.width % 64;
        let last_mask = if tail == 0 { u64::MAX } else { (1u64 << tail) - 1 };
        for row in self.bits.chunks_exact_mut(self.words_per_row) {
            row.iter_mut().for_each(|w| *w = !*w);
            if let Some(last) = row.last_mut() {
                *last &= last_mask;
            }
        }
        self
    }

    /// Erosion as the complement of the dilated complement (outside counts as foreground).
    fn eroded(self, half_widths: &[usize]) -> Self {
        self.complement().dilated(half_widths).complement()
    }

    /// Dilation by an element given as a half-width per row offset (outside is background).
    fn dilated(&self, half_widths: &[usize]) -> Self {
        let wpr = self.words_per_row;
        let mut distinct: Vec<usize> = half_widths.to_vec();
        distinct.sort_unstable();
        distinct.dedup();
        let horizontal: Vec<Vec<u64>> = distinct
            .iter()
            .map(|&rx| {
                let mut out = vec![0u64; self.bits.len()];
                for (src, dst) in self.bits.chunks_exact(wpr).zip(out.chunks_exact_mut(wpr)) {
                    spread_row(src, dst, rx);
                }
                out
            })
            .collect();
        let ry = half_widths.len() / 2;
        let mut bits = vec![0u64; self.bits.len()];
        for (j, rx) in half_widths.iter().enumerate() {
            let plane = &horizontal[distinct.binary_search(rx).expect("listed")];
            for y in 0..self.height {
                let yy = y as isize + j as isize - ry as isize;
                if yy < 0 || yy >= self.height as isize {
                    continue;
                }
                let src = &plane[yy as usize * wpr..(yy as usize + 1) * wpr];
                for (d, &s) in bits[y * wpr..(y + 1) * wpr].iter_mut().zip(src) {
                    *d |= s;
                }
            }
        }
        let tail = self.width % 64;
        if tail != 0 {
            for row in bits.chunks_exact_mut(wpr) {
                row[wpr - 1] &= (1u64 << tail) - 1;
            }
        }
        Self { width: self.width, height: self.height, words_per_row: wpr, bits }
    }
}

/// `dst` bit x = OR of `src` bits x − rx ..= x + rx (bits outside the row are zero).
fn spread_row(src: &[u64], dst: &mut [u64], rx: usize) {
    let word = |k: isize| if k >= 0 && (k as usize) < src.len() { src[k as usize] } else { 0 };
    for (k, d) in dst.iter_mut().enumerate() {
        let k = k as isize;
        let mut acc = src[k as usize];
        for s in 1..=rx {
            let (q, r) = ((s / 64) as isize, (s % 64) as u32);
            // Shift towards higher x (pixel x − s lands on x) and towards lower x.
            let (up, down) = if r == 0 {
                (word(k - q), word(k + q))
            } else {
                ((word(k - q) << r) | (word(k - q - 1) >> (64 - r)), (word(k + q) >> r) | (word(k + q + 1) << (64 - r)))
            };
            acc |= up | down;
        }
        *d = acc;
    }
}

/// A colour in HSV: hue in degrees [0, 360), saturation and value in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hsv {
    /// Hue, degrees in [0, 360).
    pub h_deg: f64,
    /// Saturation in [0, 1].
    pub s: f64,
    /// Value in [0, 1].
    pub v: f64,
}

/// Converts an 8-bit RGB colour to HSV (hexcone model).
pub fn rgb_to_hsv(r: u8, g: u8, b: u8) -> Hsv {
    let (r, g, b) = (r as f64 / 255.0, g as f64 / 255.0, b as f64 / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let delta = max - min;
    let h = if delta == 0.0 {
        0.0
    } else if max == r {
        60.0 * ((g - b) / delta).rem_euclid(6.0)
    } else if max == g {
        60.0 * ((b - r) / delta + 2.0)
    } else {
        60.0 * ((r - g) / delta + 4.0)
    };
    Hsv { h_deg: h.rem_euclid(360.0), s: if max == 0.0 { 0.0 } else { delta / max }, v: max }
}

/// Range segmentation in HSV (seed 001): foreground where `lo <= pixel <= hi` in each channel.
/// When `lo.h_deg > hi.h_deg` the hue range wraps through 0° (e.g. 340°..20° for red).
pub fn hsv_in_range(img: &RgbImage, lo: Hsv, hi: Hsv) -> GrayImage {
    let hue_ok = |h: f64| if lo.h_deg <= hi.h_deg { h >= lo.h_deg && h <= hi.h_deg } else { h >= lo.h_deg || h <= hi.h_deg };
    let data = img
        .pixels()
        .map(|p| {
            let c = rgb_to_hsv(p[0], p[1], p[2]);
            let inside = hue_ok(c.h_deg) && c.s >= lo.s && c.s <= hi.s && c.v >= lo.v && c.v <= hi.v;
            if inside { FOREGROUND } else { 0 }
        })
        .collect();
    GrayImage::from_raw(img.width(), img.height(), data).expect("buffer size matches")
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_binary(rng: &mut ChaCha8Rng, w: u32, h: u32) -> GrayImage {
        GrayImage::from_fn(w, h, |_, _| image::Luma([if rng.random_bool(0.3) { 255 } else { 0 }]))
    }

    /// Slow reference: direct max/min over the element's pixels.
    fn reference_rank(img: &GrayImage, el: StructuringElement, is_max: bool) -> GrayImage {
        let hw = el.row_half_widths().unwrap();
        let ry = hw.len() as i64 / 2;
        GrayImage::from_fn(img.width(), img.height(), |x, y| {
            let mut acc = if is_max { 0u8 } else { 255 };
            for (j, &rx) in hw.iter().enumerate() {
                for dx in -(rx as i64)..=rx as i64 {
                    let (xx, yy) = (x as i64 + dx, y as i64 + j as i64 - ry);
                    let outside = xx < 0 || yy < 0 || xx >= img.width() as i64 || yy >= img.height() as i64;
                    let p = if outside { if is_max { 0 } else { 255 } } else { img.get_pixel(xx as u32, yy as u32)[0] };
                    acc = if is_max { acc.max(p) } else { acc.min(p) };
                }
            }
            image::Luma([acc])
        })
    }

    #[test]
    fn morphology_matches_direct_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..40 {
            // Widths past 64 px and elements past 64 px exercise the word boundaries of the bitsets.
            let (iw, ih) = (rng.random_range(1..150), rng.random_range(1..20));
            let img = random_binary(&mut rng, iw, ih);
            let (w, h) = if rng.random_bool(0.2) { (rng.random_range(60..140), rng.random_range(1..4)) } else { (rng.random_range(1..8), rng.random_range(1..8)) };
            for el in [StructuringElement::Rect { width: w, height: h }, StructuringElement::Ellipse { width: w, height: h }] {
                assert_eq!(dilate(&img, el).unwrap(), reference_rank(&img, el, true));
                assert_eq!(erode(&img, el).unwrap(), reference_rank(&img, el, false));
            }
        }
    }

    #[test]
    fn histogram_otsu_matches_imageproc() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for _ in 0..10 {
            let (a, b) = (rng.random_range(20..120u8), rng.random_range(130..240u8));
            let img = GrayImage::from_fn(40, 30, |_, _| image::Luma([if rng.random_bool(0.4) { a } else { b }.saturating_add(rng.random_range(0..9))]));
            let mut histogram = [0u64; 256];
            img.as_raw().iter().for_each(|&p| histogram[p as usize] += 1);
            let ours = otsu_level_of_histogram(&histogram);
            // Both levels separate the two modes the same way.
            let split = |t: u8| img.as_raw().iter().filter(|&&p| p > t).count();
            assert_eq!(split(ours), split(otsu_level(&img)));
        }
    }

    #[test]
    fn blur_keeps_constant_images_and_unit_gain() {
        let img = GrayImage::from_pixel(17, 9, image::Luma([137]));
        assert_eq!(gaussian_blur(&img, 1.3).unwrap(), img);
        for sigma in [0.5, 1.0, 2.5] {
            assert_eq!(integer_gaussian_kernel(sigma).iter().sum::<u32>(), 256);
        }
        assert!(gaussian_blur(&img, 0.0).is_err());
        assert!(gaussian_blur(&img, f64::NAN).is_err());
    }

    #[test]
    fn dynamic_threshold_finds_a_spot_on_a_ramp_that_no_global_level_separates() {
        // Background ramps 40 → 200 across the image; a spot 30 levels above its surroundings.
        let img = GrayImage::from_fn(100, 20, |x, y| {
            let base = 40.0 + 160.0 * x as f64 / 99.0;
            let spot = (20..24).contains(&x) && (8..12).contains(&y);
            image::Luma([(base + if spot { 30.0 } else { 0.0 }).round() as u8])
        });
        let light = dynamic_threshold(&img, 5, 15, Polarity::Light).unwrap();
        let found: Vec<(u32, u32)> = light.enumerate_pixels().filter(|p| p.2[0] != 0).map(|p| (p.0, p.1)).collect();
        assert!(!found.is_empty() && found.iter().all(|&(x, y)| (20..24).contains(&x) && (8..12).contains(&y)), "{found:?}");
        assert!(dynamic_threshold(&img, 5, 15, Polarity::Dark).unwrap().pixels().all(|p| p[0] == 0));
        assert!(dynamic_threshold(&img, 0, 15, Polarity::Light).is_err());
    }

    #[test]
    fn box_mean_matches_direct_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let img = GrayImage::from_fn(23, 11, |_, _| image::Luma([rng.random()]));
        let mean = box_mean(&img, 2);
        for (x, y, p) in mean.enumerate_pixels() {
            let (mut s, mut n) = (0u32, 0u32);
            for yy in y.saturating_sub(2)..(y + 3).min(11) {
                for xx in x.saturating_sub(2)..(x + 3).min(23) {
                    s += img.get_pixel(xx, yy)[0] as u32;
                    n += 1;
                }
            }
            assert_eq!(p[0] as u32, (s + n / 2) / n);
        }
    }

    #[test]
    fn hsv_of_primaries_and_wrapping_range() {
        assert_eq!(rgb_to_hsv(255, 0, 0).h_deg, 0.0);
        assert!((rgb_to_hsv(0, 255, 0).h_deg - 120.0).abs() < 1e-9);
        assert!((rgb_to_hsv(0, 0, 255).h_deg - 240.0).abs() < 1e-9);
        let img = RgbImage::from_fn(3, 1, |x, _| image::Rgb(match x { 0 => [250, 10, 30], 1 => [10, 250, 10], _ => [250, 30, 10] }));
        let mask = hsv_in_range(&img, Hsv { h_deg: 340.0, s: 0.5, v: 0.5 }, Hsv { h_deg: 20.0, s: 1.0, v: 1.0 });
        assert_eq!(mask.as_raw(), &vec![255, 0, 255]);
    }
}
