//! The eye-in-hand RGB-D camera of seed 001 (§2.4, a RealSense D435i): two infrared imagers on a
//! horizontal baseline that see the dots of an infrared projector between them, and a colour
//! imager beside them. [`RgbdCamera::render`] gives what the module's sensors deliver, a colour
//! frame and the rectified left and right IR frames, each through its sensor model; depth is not
//! rendered but measured from the IR pair by the pipeline (`vision::stereo`), as the D435i's
//! vision processor does. The renderer's exact depth map of the left imager comes along for
//! scoring only.
//!
//! The module frame is the left IR imager's (OpenCV axes), the D435i's depth frame. The imagers'
//! optical axes are parallel and their image rows aligned, so the IR pair is rectified by
//! construction (a real module rectifies on the chip with its factory calibration).

use image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Camera, ColorScene, DepthImage, Instance, Intrinsics, RenderError, Renderer, RingLight, Scene, Sensor};
use crate::scenario::RgbdSpec;

/// The dot pattern's texels per IR pixel along each axis (at equal angles from the axes): a dot
/// spans several texels, so bilinear sampling draws it smoothly.
const TEXELS_PER_PIXEL: f64 = 2.0;
/// A dot's Gaussian σ, in IR pixels: about the width of a D435 dot in its 848 × 480 images.
const DOT_SIGMA_PX: f64 = 0.8;
/// The seed of the projector's dot pattern: a module's pattern is fixed (its diffractive optics),
/// the same for every trial and every scenario seed.
const PATTERN_SEED: u64 = 0x0435;

/// A projector's pseudo-random dot pattern: one Gaussian dot at a seeded random place in each cell
/// of a regular grid over the texture (dense and even, yet without a period along any row), on
/// black. Dots within 4σ of the texture's border are left out and a dot is drawn out to 3σ, so the
/// pattern ends in black.
#[derive(Debug, Clone, PartialEq)]
pub struct DotPattern {
    /// Texture width, texels.
    pub width: u32,
    /// Texture height, texels.
    pub height: u32,
    /// Number of dots over the whole texture (grid cells).
    pub dots: u32,
    /// A dot's Gaussian σ, texels.
    pub dot_sigma_texels: f64,
    /// Seed of the dots' places.
    pub seed: u64,
}

impl DotPattern {
    /// The 8-bit texture, row by row from the top-left texel: each texel the sum of the dots'
    /// Gaussians there (peak 1 = 255), clamped to 1.
    pub fn texels(&self) -> Result<Vec<u8>, RenderError> {
        let bad = |problem: String| RenderError::BadView { problem: format!("dot pattern: {problem}") };
        let (w, h) = (self.width as usize, self.height as usize);
        if w == 0 || h == 0 || self.dots == 0 || !(self.dot_sigma_texels > 0.0 && self.dot_sigma_texels.is_finite()) {
            return Err(bad(format!("{self:?} has no dots")));
        }
        let cell = ((w * h) as f64 / self.dots as f64).sqrt();
        let (cols, rows) = ((w as f64 / cell).round().max(1.0) as usize, (h as f64 / cell).round().max(1.0) as usize);
        let (cw, ch) = (w as f64 / cols as f64, h as f64 / rows as f64);
        let sigma = self.dot_sigma_texels;
        let reach = (3.0 * sigma).ceil() as isize;
        let mut value = vec![0.0f32; w * h];
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        for j in 0..rows {
            for i in 0..cols {
                // Texel (0, 0)'s centre is at (0.5, 0.5) in these coordinates.
                let (x, y) = ((i as f64 + rng.random::<f64>()) * cw, (j as f64 + rng.random::<f64>()) * ch);
                if x < 4.0 * sigma || y < 4.0 * sigma || x > w as f64 - 4.0 * sigma || y > h as f64 - 4.0 * sigma {
                    continue;
                }
                let (tx, ty) = (x.floor() as isize, y.floor() as isize);
                for v in (ty - reach).max(0)..=(ty + reach).min(h as isize - 1) {
                    for u in (tx - reach).max(0)..=(tx + reach).min(w as isize - 1) {
                        let (dx, dy) = (u as f64 + 0.5 - x, v as f64 + 0.5 - y);
                        value[v as usize * w + u as usize] += (-(dx * dx + dy * dy) / (2.0 * sigma * sigma)).exp() as f32;
                    }
                }
            }
        }
        Ok(value.iter().map(|&v| (v.min(1.0) * 255.0).round() as u8).collect())
    }
}

/// An infrared dot projector: a pinhole light (OpenCV axes, the pattern's top-left texel up and
/// left of its axis) whose image is a [`DotPattern`] spanning its field of view.
#[derive(Debug, Clone, PartialEq)]
pub struct Projector {
    /// The pattern.
    pub pattern: DotPattern,
    /// Field of view, `[horizontal, vertical]`, rad.
    pub fov_rad: [f64; 2],
    /// A dot's peak irradiance on a white surface facing the projector at
    /// `reference_distance_m`, fraction of full scale (falling off with the squared distance).
    pub intensity: f64,
    /// The distance `intensity` is given at, m.
    pub reference_distance_m: f64,
}

impl Projector {
    /// Focal lengths of the pattern texture, `[fx, fy]` texels.
    pub fn focal_texels(&self) -> [f64; 2] {
        let [h, v] = self.fov_rad;
        [self.pattern.width as f64 / 2.0 / (h / 2.0).tan(), self.pattern.height as f64 / 2.0 / (v / 2.0).tan()]
    }
}

/// A projector at a pose in the cell.
#[derive(Debug, Clone, Copy)]
pub struct ProjectorAt<'a> {
    /// The projector.
    pub projector: &'a Projector,
    /// Its frame in the cell frame.
    pub pose_world_from_projector: Isometry3<f64>,
}

/// What the RGB-D module delivers for one exposure (all three imagers at once).
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdFrame {
    /// The colour frame.
    pub color: RgbImage,
    /// The left IR frame (the depth frame's imager), rectified.
    pub ir_left: GrayImage,
    /// The right IR frame, rectified.
    pub ir_right: GrayImage,
    /// Truth, for scoring only: the left IR imager's exact depth map (z, m; 0 where nothing was
    /// hit), when it was asked for.
    pub depth_truth: Option<DepthImage>,
}

/// The RGB-D module as rendered: its imagers, their places in the module frame, its projector.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbdCamera {
    /// Intrinsics of both IR imagers (identical: rectified).
    pub ir: Intrinsics,
    /// Intrinsics of the colour imager.
    pub color: Intrinsics,
    /// The right IR imager in the module frame (the baseline along +x).
    pub module_from_right_ir: Isometry3<f64>,
    /// The colour imager in the module frame.
    pub module_from_color: Isometry3<f64>,
    /// The projector in the module frame.
    pub module_from_projector: Isometry3<f64>,
    /// The dot projector; `None` when it is off.
    pub projector: Option<Projector>,
    /// The IR imagers' sensor model.
    pub ir_sensor: Sensor,
    /// The colour imager's sensor model (applied per channel).
    pub color_sensor: Sensor,
    /// Uniform ambient infrared, fraction of full scale on a white surface.
    pub ir_ambient: f64,
}

fn pinhole(resolution: [u32; 2], focal_px: f64) -> Intrinsics {
    let [width, height] = resolution;
    Intrinsics { width, height, fx: focal_px, fy: focal_px, cx: (width as f64 - 1.0) / 2.0, cy: (height as f64 - 1.0) / 2.0, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 }
}

fn at_mm(p: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(Vector3::from(p) * 1e-3), Default::default())
}

impl RgbdCamera {
    /// The module a scenario specifies (as built: the true module equals its data sheet).
    pub fn from_spec(spec: &RgbdSpec) -> RgbdCamera {
        let ir = pinhole(spec.ir_resolution_px, spec.ir_focal_px());
        let fov_rad = spec.projector_fov_deg.map(f64::to_radians);
        // The pattern's texel pitch: 1 / TEXELS_PER_PIXEL of an IR pixel near the axis.
        let texture_focal = TEXELS_PER_PIXEL * ir.fx;
        let pattern = DotPattern {
            width: (2.0 * texture_focal * (fov_rad[0] / 2.0).tan()).round() as u32,
            height: (2.0 * texture_focal * (fov_rad[1] / 2.0).tan()).round() as u32,
            dots: spec.projector_dots,
            dot_sigma_texels: DOT_SIGMA_PX * TEXELS_PER_PIXEL,
            seed: PATTERN_SEED,
        };
        let projector = spec.projector.then(|| Projector { pattern, fov_rad, intensity: spec.projector_intensity, reference_distance_m: spec.working_distance_mm * 1e-3 });
        RgbdCamera {
            ir,
            color: pinhole(spec.color_resolution_px, spec.color_focal_px()),
            module_from_right_ir: at_mm([spec.baseline_mm, 0.0, 0.0]),
            module_from_color: at_mm(spec.color_position_mm),
            module_from_projector: at_mm(spec.projector_position_mm),
            projector,
            ir_sensor: Sensor { gain: spec.ir_gain, noise_sigma: spec.ir_noise_sigma, defocus_px: 0.0 },
            color_sensor: Sensor { gain: spec.color_gain, noise_sigma: spec.color_noise_sigma, defocus_px: 0.0 },
            ir_ambient: spec.ir_ambient,
        }
    }

    /// The left IR imager (the module frame) at `pose_world_from_module`.
    pub fn left_ir_camera(&self, pose_world_from_module: &Isometry3<f64>) -> Camera {
        Camera { intrinsics: self.ir, pose_world_from_camera: *pose_world_from_module }
    }

    /// The right IR imager with the module at `pose_world_from_module`.
    pub fn right_ir_camera(&self, pose_world_from_module: &Isometry3<f64>) -> Camera {
        Camera { intrinsics: self.ir, pose_world_from_camera: pose_world_from_module * self.module_from_right_ir }
    }

    /// The colour imager with the module at `pose_world_from_module`.
    pub fn color_camera(&self, pose_world_from_module: &Isometry3<f64>) -> Camera {
        Camera { intrinsics: self.color, pose_world_from_camera: pose_world_from_module * self.module_from_color }
    }

    /// The scene in the infrared: every instance's IR albedo under the ambient infrared.
    fn ir_scene(&self, scene: &ColorScene) -> Scene {
        let instances = scene.instances.iter().map(|i| Instance { mesh: i.mesh, pose_world_from_model: i.pose_world_from_model, albedo: i.albedo_ir }).collect();
        Scene { instances, light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: self.ir_ambient, working_distance_m: 1.0 } }
    }

    /// One exposure of the module at `pose_world_from_module` (its true pose): the left IR frame,
    /// the right IR frame and the colour frame (`scene` under its light), in that order through
    /// their sensor models, drawing from `rng`; with `with_truth`, the left imager's exact depth.
    pub fn render(&self, renderer: &Renderer, scene: &ColorScene, pose_world_from_module: &Isometry3<f64>, with_truth: bool, rng: &mut impl Rng) -> Result<RgbdFrame, RenderError> {
        let ir_scene = self.ir_scene(scene);
        let projector = self.projector.as_ref().map(|projector| ProjectorAt { projector, pose_world_from_projector: pose_world_from_module * self.module_from_projector });
        let left = renderer.render_ir(&ir_scene, &self.left_ir_camera(pose_world_from_module), projector, &self.ir_sensor, with_truth, rng)?;
        let right = renderer.render_ir(&ir_scene, &self.right_ir_camera(pose_world_from_module), projector, &self.ir_sensor, false, rng)?;
        let color = renderer.render_color(scene, &self.color_camera(pose_world_from_module), &self.color_sensor, rng)?;
        Ok(RgbdFrame { color, ir_left: left.image, ir_right: right.image, depth_truth: left.depth })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dot_pattern_has_its_dots_evenly_spread_and_a_black_border() {
        let pattern = DotPattern { width: 400, height: 300, dots: 3000, dot_sigma_texels: 1.6, seed: 1 };
        let t = pattern.texels().unwrap();
        assert_eq!(t, pattern.texels().unwrap(), "deterministic");
        assert_ne!(t, DotPattern { seed: 2, ..pattern.clone() }.texels().unwrap());
        // Local maxima above half the peak: the dots.
        let (w, h) = (400usize, 300usize);
        let at = |x: usize, y: usize| t[y * w + x];
        let peaks: Vec<(usize, usize)> = (1..h - 1)
            .flat_map(|y| (1..w - 1).map(move |x| (x, y)))
            .filter(|&(x, y)| at(x, y) > 128 && (0..9).all(|k| (k == 4) || at(x + k % 3 - 1, y + k / 3 - 1) < at(x, y) || (k < 4 && at(x + k % 3 - 1, y + k / 3 - 1) == at(x, y))))
            .collect();
        // Dots closer than about 2σ merge into one peak, and a few fall in the border.
        assert!(peaks.len() > 2000 && peaks.len() <= 3000, "{} dots", peaks.len());
        // Every 20 × 20 window holds dots (the grid keeps them even).
        for y0 in (10..h - 30).step_by(20) {
            for x0 in (10..w - 30).step_by(20) {
                assert!(peaks.iter().any(|&(x, y)| (x0..x0 + 20).contains(&x) && (y0..y0 + 20).contains(&y)), "no dot near ({x0}, {y0})");
            }
        }
        assert!((0..w).all(|x| at(x, 0) == 0 && at(x, h - 1) == 0) && (0..h).all(|y| at(0, y) == 0 && at(w - 1, y) == 0));
    }

    #[test]
    fn the_default_module_is_a_d435i_at_848_by_480() {
        let cam = RgbdCamera::from_spec(&RgbdSpec::default());
        assert_eq!((cam.ir.width, cam.ir.height), (848, 480));
        // 87° horizontal field of view: f = 424 / tan 43.5° = 446.80 px.
        assert!((cam.ir.fx - 424.0 / 43.5f64.to_radians().tan()).abs() < 1e-9 && (cam.ir.fx - 446.80).abs() < 0.01, "{}", cam.ir.fx);
        assert!((cam.module_from_right_ir.translation.vector - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-12);
        let p = cam.projector.as_ref().unwrap();
        // Two texels per IR pixel near the axis.
        assert!((p.focal_texels()[0] - 2.0 * cam.ir.fx).abs() < 1.0 && (p.focal_texels()[1] - 2.0 * cam.ir.fx).abs() < 1.0);
    }
}
