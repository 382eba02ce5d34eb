//! The sensor model applied after readback: lens distortion (a remap of the ideal render),
//! defocus blur, Gaussian noise and quantisation to 8 bits. Every random draw comes from the
//! caller's RNG.

use image::GrayImage;
use rand::Rng;
use rand_distr::{Distribution, Normal};

use super::camera::Intrinsics;
use crate::scenario::CameraSpec;

/// The imperfections of a camera's sensor and lens beyond the ideal pinhole render.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Exposure × gain: scales the rendered radiance before quantisation.
    pub gain: f64,
    /// Gaussian noise, σ in grey levels (0–255).
    pub noise_sigma: f64,
    /// Gaussian defocus blur, σ in pixels (0 = sharp).
    pub defocus_px: f64,
}

impl Sensor {
    /// A perfect sensor: unit gain, no noise, no blur.
    pub const IDEAL: Sensor = Sensor { gain: 1.0, noise_sigma: 0.0, defocus_px: 0.0 };

    /// The sensor of a camera as the scenario specifies it.
    pub fn from_spec(spec: &CameraSpec) -> Sensor {
        Sensor { gain: spec.gain, noise_sigma: spec.noise_sigma, defocus_px: spec.defocus_px }
    }
}

/// Apply distortion (from `intrinsics`), defocus and noise to an ideal render, in place. Does
/// nothing, and draws nothing from `rng`, when the lens is ideal and the sensor has no blur or
/// noise. Distorted pixels whose ideal source lies outside the render take the nearest edge
/// pixel.
pub fn apply(image: &mut GrayImage, intrinsics: &Intrinsics, sensor: &Sensor, rng: &mut impl Rng) {
    if !intrinsics.is_distorted() && sensor.defocus_px <= 0.0 && sensor.noise_sigma <= 0.0 {
        return;
    }
    let (w, h) = image.dimensions();
    let (w, h) = (w as usize, h as usize);
    let mut values: Vec<f32> = image.as_raw().iter().map(|&v| v as f32).collect();
    if intrinsics.is_distorted() {
        values = distort(&values, w, h, intrinsics);
    }
    if sensor.defocus_px > 0.0 {
        gaussian_blur(&mut values, w, h, sensor.defocus_px);
    }
    if let (true, Ok(normal)) = (sensor.noise_sigma > 0.0, Normal::new(0.0f32, sensor.noise_sigma as f32)) {
        for v in &mut values {
            *v += normal.sample(rng);
        }
    }
    for (dst, v) in image.iter_mut().zip(&values) {
        *dst = v.round().clamp(0.0, 255.0) as u8;
    }
}

/// Resample the ideal render so that it shows what the distorting lens shows: each output pixel
/// takes the ideal image bilinearly at its undistorted position.
fn distort(ideal: &[f32], w: usize, h: usize, intrinsics: &Intrinsics) -> Vec<f32> {
    let at = |x: isize, y: isize| ideal[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize];
    let mut out = Vec::with_capacity(w * h);
    for v in 0..h {
        for u in 0..w {
            let [x, y] = intrinsics.undistort_pixel(u as f64, v as f64);
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
            let (x0, y0) = (x0 as isize, y0 as isize);
            let top = at(x0, y0) * (1.0 - fx) + at(x0 + 1, y0) * fx;
            let bottom = at(x0, y0 + 1) * (1.0 - fx) + at(x0 + 1, y0 + 1) * fx;
            out.push(top * (1.0 - fy) + bottom * fy);
        }
    }
    out
}

/// Separable Gaussian blur of σ `sigma` px with clamped borders, in place.
fn gaussian_blur(values: &mut [f32], w: usize, h: usize, sigma: f64) {
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius).map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32).collect();
    let sum: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= sum);
    let mut tmp = vec![0.0f32; values.len()];
    let taps = |get: &dyn Fn(isize) -> f32| kernel.iter().enumerate().map(|(k, &c)| c * get(k as isize - radius)).sum::<f32>();
    for y in 0..h {
        let row = &values[y * w..(y + 1) * w];
        for x in 0..w {
            tmp[y * w + x] = taps(&|d| row[(x as isize + d).clamp(0, w as isize - 1) as usize]);
        }
    }
    for y in 0..h {
        for x in 0..w {
            values[y * w + x] = taps(&|d| tmp[(y as isize + d).clamp(0, h as isize - 1) as usize * w + x]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn flat_intrinsics(w: u32, h: u32) -> Intrinsics {
        Intrinsics { width: w, height: h, fx: 100.0, fy: 100.0, cx: (w as f64 - 1.0) / 2.0, cy: (h as f64 - 1.0) / 2.0, k1: 0.0, k2: 0.0 }
    }

    #[test]
    fn noise_has_the_requested_sigma_and_follows_the_seed() {
        let base = GrayImage::from_pixel(200, 200, image::Luma([128]));
        let sensor = Sensor { noise_sigma: 4.0, ..Sensor::IDEAL };
        let k = flat_intrinsics(200, 200);
        let render = |seed| {
            let mut img = base.clone();
            apply(&mut img, &k, &sensor, &mut ChaCha8Rng::seed_from_u64(seed));
            img
        };
        let (a, b, c) = (render(7), render(7), render(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let n = a.len() as f64;
        let mean = a.iter().map(|&v| v as f64).sum::<f64>() / n;
        let var = a.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!((mean - 128.0).abs() < 0.1 && (var.sqrt() - 4.0).abs() < 0.1, "mean {mean} σ {}", var.sqrt());
    }

    #[test]
    fn blur_keeps_a_flat_image_flat_and_spreads_a_step() {
        let mut img = GrayImage::from_fn(64, 8, |x, _| image::Luma([if x < 32 { 0 } else { 200 }]));
        let sensor = Sensor { defocus_px: 2.0, ..Sensor::IDEAL };
        apply(&mut img, &flat_intrinsics(64, 8), &sensor, &mut ChaCha8Rng::seed_from_u64(0));
        assert_eq!(img.get_pixel(0, 4).0[0], 0);
        assert_eq!(img.get_pixel(63, 4).0[0], 200);
        let (left, right) = (img.get_pixel(31, 4).0[0] as i32, img.get_pixel(32, 4).0[0] as i32);
        assert!((left - 80).abs() < 10 && (right - 120).abs() < 10, "{left} {right}");
    }
}
