//! The sensor model applied after readback: lens distortion (a remap of the ideal render),
//! defocus blur, Gaussian noise and quantisation to 8 bits. Every random draw comes from the
//! caller's RNG.

use image::{GrayImage, RgbImage};
use rand::Rng;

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
///
/// The noise is one independent N(0, σ²) draw per pixel: a 16-bit index from a fast stream
/// seeded by `rng` (see `IndexStream`) picks one of
/// [`NOISE_TABLE_LEN`] equiprobable quantiles of the standard normal distribution (its inverse
/// CDF at (i + ½)/2¹⁶, rescaled to unit variance), so the draws are Gaussian to within the
/// 2⁻¹⁶ quantisation of the CDF and are truncated at ±4.2σ (a 3·10⁻⁵ tail).
pub fn apply(image: &mut GrayImage, intrinsics: &Intrinsics, sensor: &Sensor, rng: &mut impl Rng) {
    let distorted = intrinsics.is_distorted();
    let blurred = sensor.defocus_px > 0.0;
    let noisy = sensor.noise_sigma > 0.0 && sensor.noise_sigma.is_finite();
    if !distorted && !blurred && !noisy {
        return;
    }
    let (w, h) = image.dimensions();
    let (w, h) = (w as usize, h as usize);
    if !distorted && !blurred {
        // Noise alone: straight from the 8-bit render, one row at a time.
        add_noise_u8(image, sensor.noise_sigma as f32, rng);
        return;
    }
    let mut values: Vec<f32> = image.as_raw().iter().map(|&v| v as f32).collect();
    if distorted {
        values = distort(&values, w, h, intrinsics);
    }
    if blurred {
        gaussian_blur(&mut values, w, h, sensor.defocus_px);
    }
    if noisy {
        add_noise_f32(&mut values, sensor.noise_sigma as f32, rng);
    }
    for (dst, v) in image.iter_mut().zip(&values) {
        *dst = v.round().clamp(0.0, 255.0) as u8;
    }
}

/// Apply the sensor model to a colour image: [`apply`] on the red, then the green, then the blue
/// channel, each with its own draws from `rng` (three sensor pixels per image pixel, as after
/// demosaicing, without the mosaic's cross-talk).
pub fn apply_rgb(image: &mut RgbImage, intrinsics: &Intrinsics, sensor: &Sensor, rng: &mut impl Rng) {
    let (w, h) = image.dimensions();
    for c in 0..3 {
        let mut channel = GrayImage::from_fn(w, h, |x, y| image::Luma([image.get_pixel(x, y).0[c]]));
        apply(&mut channel, intrinsics, sensor, rng);
        for (p, v) in image.pixels_mut().zip(channel.iter()) {
            p.0[c] = *v;
        }
    }
}

/// Number of quantiles in the noise table: one per 16-bit index.
pub const NOISE_TABLE_LEN: usize = 1 << 16;

/// The standard normal quantiles at (i + ½)/2¹⁶, rescaled to unit variance; built once.
fn standard_normal_table() -> &'static [f32; NOISE_TABLE_LEN] {
    static TABLE: std::sync::OnceLock<Box<[f32; NOISE_TABLE_LEN]>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let n = NOISE_TABLE_LEN as f64;
        let quantiles: Vec<f64> = (0..NOISE_TABLE_LEN).map(|i| inverse_normal_cdf((i as f64 + 0.5) / n)).collect();
        let variance = quantiles.iter().map(|z| z * z).sum::<f64>() / n;
        let scale = 1.0 / variance.sqrt();
        let mut table = Box::new([0.0f32; NOISE_TABLE_LEN]);
        for (t, z) in table.iter_mut().zip(&quantiles) {
            *t = (z * scale) as f32;
        }
        table
    })
}

/// Φ⁻¹(p) for 0 < p < 1: Acklam's rational approximation (relative error < 1.2·10⁻⁹).
fn inverse_normal_cdf(p: f64) -> f64 {
    const A: [f64; 6] = [-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02, 1.38357751867269e+02, -3.066479806614716e+01, 2.506628277459239e+00];
    const B: [f64; 5] = [-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02, 6.680131188771972e+01, -1.328068155288572e+01];
    const C: [f64; 6] = [-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00, -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00];
    const D: [f64; 4] = [7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00];
    let tail = |q: f64| (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5]) / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0);
    if p < 0.02425 {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - 0.02425 {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    }
}

/// The stream of table indices: xoshiro256++ (Blackman & Vigna), seeded with 256 bits drawn from
/// the caller's RNG, so a frame's noise follows the trial's seed; about ten times faster per bit
/// than ChaCha8, and of more than enough statistical quality for 16-bit indices. Each 64-bit
/// output gives four indices, low bits first.
struct IndexStream([u64; 4]);

impl IndexStream {
    fn from_rng(rng: &mut impl Rng) -> IndexStream {
        let mut state = [0u64; 4];
        while state == [0; 4] {
            rng.fill(&mut state[..]);
        }
        IndexStream(state)
    }

    #[inline(always)]
    fn next(&mut self) -> u64 {
        let s = &mut self.0;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
}

/// Add N(0, σ²) noise to an 8-bit image and round back. The image is integral, so
/// round(v + σz) = v + round(σz): the rounded, scaled table is built once per call and the
/// per-pixel work is an integer add and a clamp.
fn add_noise_u8(image: &mut GrayImage, sigma: f32, rng: &mut impl Rng) {
    let table = standard_normal_table();
    let mut offsets = Box::new([0i16; NOISE_TABLE_LEN]);
    for (o, &z) in offsets.iter_mut().zip(table.iter()) {
        *o = (sigma * z).round().clamp(-512.0, 512.0) as i16;
    }
    // Saturation by lookup, not by a data-dependent branch (dark images clip half their draws).
    let mut saturate = [0u8; 256 + 2 * 512];
    for (i, s) in saturate.iter_mut().enumerate() {
        *s = (i as i32 - 512).clamp(0, 255) as u8;
    }
    let mut stream = IndexStream::from_rng(rng);
    for pixels in image.chunks_mut(4) {
        let word = stream.next();
        for (k, v) in pixels.iter_mut().enumerate() {
            let sum = *v as i16 + offsets[(word >> (16 * k)) as u16 as usize] + 512;
            *v = saturate[sum as u16 as usize % saturate.len()];
        }
    }
}

/// Add N(0, σ²) noise to float grey levels.
fn add_noise_f32(values: &mut [f32], sigma: f32, rng: &mut impl Rng) {
    let table = standard_normal_table();
    let mut stream = IndexStream::from_rng(rng);
    for pixels in values.chunks_mut(4) {
        let word = stream.next();
        for (k, v) in pixels.iter_mut().enumerate() {
            *v += sigma * table[(word >> (16 * k)) as u16 as usize];
        }
    }
}

/// Resample the ideal render so that it shows what the distorting lens shows: each output pixel
/// takes the ideal image bilinearly at its undistorted position, found by Newton's method from
/// its left neighbour's (exact to about 1e-11 px: `Intrinsics::undistort_pixel_from`).
fn distort(ideal: &[f32], w: usize, h: usize, intrinsics: &Intrinsics) -> Vec<f32> {
    let at = |x: isize, y: isize| ideal[y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize];
    let mut out = Vec::with_capacity(w * h);
    for v in 0..h {
        let mut start = intrinsics.undistort_pixel(0.0, v as f64);
        for u in 0..w {
            let [x, y] = intrinsics.undistort_pixel_from(u as f64, v as f64, start);
            start = [x, y];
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
        Intrinsics { width: w, height: h, fx: 100.0, fy: 100.0, cx: (w as f64 - 1.0) / 2.0, cy: (h as f64 - 1.0) / 2.0, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 }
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
    fn noise_table_is_a_unit_normal() {
        let t = standard_normal_table();
        let n = t.len() as f64;
        let mean = t.iter().map(|&z| z as f64).sum::<f64>() / n;
        let var = t.iter().map(|&z| (z as f64).powi(2)).sum::<f64>() / n;
        let kurtosis = t.iter().map(|&z| (z as f64).powi(4)).sum::<f64>() / n;
        assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-6 && (kurtosis - 3.0).abs() < 0.01, "{mean} {var} {kurtosis}");
        // Quantiles: Φ⁻¹(0.975) = 1.959964 (before the 3·10⁻⁴ variance rescale).
        assert!((t[(0.975 * n) as usize] as f64 - 1.959964).abs() < 2e-3, "{}", t[(0.975 * n) as usize]);
        assert!(t.windows(2).all(|w| w[0] < w[1]));
        assert!((inverse_normal_cdf(0.5)).abs() < 1e-12 && (inverse_normal_cdf(0.001) + 3.090232).abs() < 1e-5);
    }

    #[test]
    fn noise_is_independent_from_pixel_to_pixel() {
        let mut img = GrayImage::from_pixel(300, 300, image::Luma([128]));
        let sensor = Sensor { noise_sigma: 8.0, ..Sensor::IDEAL };
        apply(&mut img, &flat_intrinsics(300, 300), &sensor, &mut ChaCha8Rng::seed_from_u64(3));
        let x: Vec<f64> = img.iter().map(|&v| v as f64 - 128.0).collect();
        let var = x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64;
        // Correlation with the right and the lower neighbour: |ρ| < 4/√N.
        for lag in [1, 300] {
            let rho = x.iter().zip(&x[lag..]).map(|(a, b)| a * b).sum::<f64>() / (x.len() - lag) as f64 / var;
            assert!(rho.abs() < 4.0 / 300.0, "lag {lag}: ρ = {rho}");
        }
    }

    #[test]
    fn noise_on_top_of_blur_has_the_requested_sigma() {
        let mut img = GrayImage::from_pixel(200, 200, image::Luma([100]));
        let sensor = Sensor { noise_sigma: 4.0, defocus_px: 1.0, ..Sensor::IDEAL };
        apply(&mut img, &flat_intrinsics(200, 200), &sensor, &mut ChaCha8Rng::seed_from_u64(5));
        let n = img.len() as f64;
        let mean = img.iter().map(|&v| v as f64).sum::<f64>() / n;
        let sd = (img.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!((mean - 100.0).abs() < 0.1 && (sd - 4.0).abs() < 0.1, "mean {mean} σ {sd}");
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

    #[test]
    fn distortion_remap_samples_the_exact_undistorted_position() {
        // Bilinear sampling reproduces a linear ramp exactly, so the remapped ramp reads back the
        // source position the remap used: compare it with a fresh Newton solve at every pixel.
        let (w, h) = (400, 300);
        let mut k = flat_intrinsics(w as u32, h as u32);
        (k.fx, k.fy, k.cx) = (500.0, 500.0, 203.0);
        (k.k1, k.k2, k.k3, k.p1, k.p2) = (-0.25, 0.08, -0.01, 2e-3, -1e-3);
        let ramp = |x: f64| 20.0 + 0.5 * x;
        let ideal: Vec<f32> = (0..w * h).map(|i| ramp((i % w) as f64) as f32).collect();
        let out = distort(&ideal, w, h, &k);
        let mut worst = 0.0f64;
        for v in 0..h {
            for u in 0..w {
                let [x, _] = k.undistort_pixel(u as f64, v as f64);
                if (1.0..w as f64 - 2.0).contains(&x) {
                    worst = worst.max(((out[v * w + u] as f64 - ramp(x)) / 0.5).abs());
                }
            }
        }
        // f32 grey levels near 200 carry about 1e-5: the position read back to 1e-4 px.
        assert!(worst < 1e-3, "remap source off by {worst:e} px");
    }
}
