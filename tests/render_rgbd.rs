//! The RGB-D module's imagers: both IR views see the projector's dots fixed on the surfaces (so
//! the right view is the left one shifted by the disparity f·B/Z), a flat surface without the
//! projector is featureless, the dots dim with the squared distance, the colour imager sees the
//! scene from its own place, and frames follow the seed.

use celltwin::render::{Antialiasing, Camera, ColorInstance, ColorScene, Mesh, MeshId, Renderer, RgbdCamera, RingLight};
use celltwin::scenario::RgbdSpec;
use image::GrayImage;
use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn renderer() -> Renderer {
    Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)")
}

/// The module looking straight down at the plane z = 0 from `height_m`, image u along +x.
fn module_over(camera: &RgbdCamera, height_m: f64) -> Isometry3<f64> {
    Camera::looking_down(camera.ir, Vector3::new(0.0, 0.0, height_m), 0.0).pose_world_from_camera
}

/// A grey plane filling every view, its top face at z = 0.
fn plane_scene(plane: MeshId, albedo: f64) -> ColorScene {
    ColorScene {
        instances: vec![ColorInstance { mesh: plane, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: [albedo; 3], albedo_ir: albedo }],
        light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: 0.5, working_distance_m: 0.4 },
    }
}

fn noiseless(spec: &RgbdSpec) -> RgbdCamera {
    let mut camera = RgbdCamera::from_spec(spec);
    camera.ir_sensor.noise_sigma = 0.0;
    camera.color_sensor.noise_sigma = 0.0;
    camera
}

/// Mean |left(u, v) − right(u − shift, v)| over the image's interior.
fn shifted_difference(left: &GrayImage, right: &GrayImage, shift: u32) -> f64 {
    let (w, h) = left.dimensions();
    let (mut sum, mut n) = (0.0, 0.0);
    for v in 40..h - 40 {
        for u in 150..w - 40 {
            sum += (left.get_pixel(u, v).0[0] as f64 - right.get_pixel(u - shift, v).0[0] as f64).abs();
            n += 1.0;
        }
    }
    sum / n
}

fn mean_and_sd(image: &GrayImage) -> (f64, f64) {
    let n = image.len() as f64;
    let mean = image.iter().map(|&v| v as f64).sum::<f64>() / n;
    (mean, (image.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n).sqrt())
}

#[test]
fn both_ir_views_see_the_same_dots_the_right_one_shifted_by_the_disparity() {
    let renderer = renderer();
    let plane = renderer.upload(&Mesh::cuboid([4.0, 4.0, 0.01]).unwrap()).unwrap();
    let spec = RgbdSpec::default();
    let camera = noiseless(&spec);
    // A plane 56 px of disparity away: Z = f·B / 56 ≈ 0.399 m.
    let z = camera.ir.fx * spec.baseline_mm * 1e-3 / 56.0;
    let frame = camera.render(&renderer, &plane_scene(plane, 0.6), &module_over(&camera, z), true, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let (_, sd) = mean_and_sd(&frame.ir_left);
    assert!(sd > 10.0, "the dots give the plane texture: σ = {sd:.1}");
    let at_disparity = shifted_difference(&frame.ir_left, &frame.ir_right, 56);
    for other in [53, 55, 57, 59] {
        let elsewhere = shifted_difference(&frame.ir_left, &frame.ir_right, other);
        assert!(elsewhere > 5.0 * at_disparity, "shift {other}: {elsewhere:.2} against {at_disparity:.2} at 56 px");
    }
    assert!(at_disparity < 1.0, "mean |left − shifted right| = {at_disparity:.2}");
    let depth = frame.depth_truth.unwrap();
    assert!((depth.get_pixel(424, 240).0[0] as f64 - z).abs() < 1e-5);
}

#[test]
fn without_the_projector_a_flat_surface_is_featureless_and_with_it_the_dots_dim_with_the_squared_distance() {
    let renderer = renderer();
    let plane = renderer.upload(&Mesh::cuboid([8.0, 8.0, 0.01]).unwrap()).unwrap();
    let spec = RgbdSpec::default();
    let dark = noiseless(&RgbdSpec { projector: false, ..spec.clone() });
    let frame = dark.render(&renderer, &plane_scene(plane, 0.6), &module_over(&dark, 0.4), false, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    let level = (0.6 * spec.ir_ambient * 255.0).round() as u8;
    assert!(frame.ir_left.iter().chain(frame.ir_right.iter()).all(|&v| v == level), "ambient light alone: every pixel at {level}");

    // The dots' mean excess over the ambient level in the image's centre, at 0.4 m and 0.8 m.
    let lit = noiseless(&spec);
    let excess = |z: f64| {
        let f = lit.render(&renderer, &plane_scene(plane, 0.6), &module_over(&lit, z), false, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        let centre = image::imageops::crop_imm(&f.ir_left, 124, 60, 600, 360).to_image();
        mean_and_sd(&centre).0 - level as f64
    };
    // Within the spread of the dots' count between the two crops (they see other parts of the
    // pattern: the projector sits 25 mm beside the imager).
    let ratio = excess(0.4) / excess(0.8);
    assert!((ratio - 4.0).abs() < 0.25, "dots at 0.4 m are {ratio:.2}× as bright as at 0.8 m");
}

#[test]
fn the_colour_imager_sees_the_scene_from_its_place_beside_the_pair_and_frames_follow_the_seed() {
    let renderer = renderer();
    let plane = renderer.upload(&Mesh::cuboid([4.0, 4.0, 0.01]).unwrap()).unwrap();
    let tile = renderer.upload(&Mesh::cuboid([0.02, 0.02, 0.002]).unwrap()).unwrap();
    let spec = RgbdSpec::default();
    let camera = noiseless(&spec);
    let module = module_over(&camera, 0.4);
    let mut scene = plane_scene(plane, 0.3);
    let centre = Point3::new(0.03, -0.02, 0.002);
    scene.instances.push(ColorInstance { mesh: tile, pose_world_from_model: Isometry3::translation(centre.x, centre.y, 0.0), albedo_rgb: [0.9, 0.1, 0.1], albedo_ir: 0.3 });
    let frame = camera.render(&renderer, &scene, &module, false, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    // The red tile's centroid in the colour frame is where the colour imager projects its centre.
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for (u, v, p) in frame.color.enumerate_pixels() {
        let redness = (p.0[0] as f64 - p.0[1] as f64) / (0.8 * 0.5 * 255.0);
        if redness > 0.0 {
            (su, sv, n) = (su + redness * u as f64, sv + redness * v as f64, n + redness);
        }
    }
    let [eu, ev] = camera.color_camera(&module).project(&centre).unwrap();
    assert!(n > 100.0 && (su / n - eu).abs() < 0.1 && (sv / n - ev).abs() < 0.1, "red tile at ({:.2}, {:.2}), expected ({eu:.2}, {ev:.2})", su / n, sv / n);
    // 15 mm to the side of the left imager, the tile is 15 mm·f/Z further right in the colour frame
    // than in a colour imager at the left imager's place would see it.
    let at_left = Camera { intrinsics: camera.color, pose_world_from_camera: module }.project(&centre).unwrap();
    assert!((eu - at_left[0] - 0.015 * camera.color.fx / 0.398).abs() < 0.05);

    let noisy = RgbdCamera::from_spec(&spec);
    let render = |seed| noisy.render(&renderer, &scene, &module, false, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let (a, b, c) = (render(5), render(5), render(6));
    assert_eq!(a, b, "same seed, same bytes");
    assert!(a.ir_left != c.ir_left && a.ir_right != c.ir_right && a.color != c.color, "another seed, other noise");
}
