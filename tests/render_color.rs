//! Colour frames: each channel is exactly the monochrome render of that channel's albedo (same
//! camera, light, anti-aliasing), a grey scene renders grey, and the sensor noise is drawn per
//! channel: the requested σ in each, independent across channels, following the seed.

use celltwin::render::{Antialiasing, Camera, ColorInstance, ColorScene, Instance, Intrinsics, Mesh, Renderer, RingLight, Scene, Sensor};
use celltwin::scenario::Scenario;
use image::{GrayImage, RgbImage};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A red frame on a blue-grey pallet on a dark green belt, under the online camera's ring light,
/// seen tilted so that walls and edges at every angle show.
fn colored_scene(renderer: &Renderer, scenario: &Scenario) -> (ColorScene, Camera) {
    let model = &scenario.frames[0];
    let frame = renderer.upload(&Mesh::frame(model).unwrap()).unwrap();
    let pallet = renderer.upload(&Mesh::pallet(&scenario.spec.pallet).unwrap()).unwrap();
    let belt = renderer.upload(&Mesh::cuboid([0.6, 0.3, 0.01]).unwrap()).unwrap();
    let floor = (scenario.spec.pallet.size_mm[2] - scenario.spec.pallet.pocket_depth_mm) * 1e-3;
    let at = |mesh, pose, albedo_rgb: [f64; 3]| ColorInstance { mesh, pose_world_from_model: pose, albedo_rgb, albedo_ir: albedo_rgb[0] };
    let scene = ColorScene {
        instances: vec![
            at(belt, Isometry3::translation(0.0, 0.0, -0.01), [0.05, 0.2, 0.08]),
            at(pallet, Isometry3::identity(), [0.25, 0.3, 0.45]),
            at(frame, Isometry3::new(Vector3::new(0.001, -0.002, floor), Vector3::z() * 0.05), [0.85, 0.15, 0.1]),
        ],
        light: RingLight { intensity: 1.0, radius_m: 0.037, ambient: 0.05, working_distance_m: 0.4 },
    };
    let intrinsics = Intrinsics { width: 320, height: 240, fx: 300.0, fy: 300.0, cx: 159.5, cy: 119.5, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
    let mut camera = Camera::looking_down(intrinsics, Vector3::new(0.02, 0.03, 0.4), 0.3);
    camera.pose_world_from_camera = Isometry3::rotation(Vector3::x() * 0.25) * camera.pose_world_from_camera;
    (scene, camera)
}

/// The monochrome scene whose albedo is channel `c` of every instance's colour.
fn channel_scene(scene: &ColorScene, c: usize) -> Scene {
    let instances = scene.instances.iter().map(|i| Instance { mesh: i.mesh, pose_world_from_model: i.pose_world_from_model, albedo: i.albedo_rgb[c] }).collect();
    Scene { instances, light: scene.light }
}

fn channel(image: &RgbImage, c: usize) -> GrayImage {
    GrayImage::from_fn(image.width(), image.height(), |x, y| image::Luma([image.get_pixel(x, y).0[c]]))
}

#[test]
fn each_colour_channel_is_the_monochrome_render_of_its_albedo_for_every_antialiasing() {
    let scenario = Scenario::default_embedded().unwrap();
    for aa in [Antialiasing::ANALYTIC_EDGES, Antialiasing::sampled(4, 2)] {
        let renderer = Renderer::new(aa).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
        let (scene, camera) = colored_scene(&renderer, &scenario);
        let color = renderer.render_color_ideal(&scene, &camera, 1.0).unwrap();
        for c in 0..3 {
            let grey = renderer.render_ideal(&channel_scene(&scene, c), &camera, 1.0, false).unwrap().image;
            let got = channel(&color, c);
            let differing = got.iter().zip(grey.iter()).filter(|(a, b)| a != b).count();
            assert_eq!(differing, 0, "{aa}: channel {c} differs from its monochrome render in {differing} pixels");
        }
        // The frame is red, the pallet bluish: not a grey image.
        let reddish = color.pixels().filter(|p| p.0[0] as u32 > 2 * p.0[1].max(p.0[2]) as u32 && p.0[0] > 60).count();
        assert!(reddish > 5000, "{aa}: {reddish} red pixels");
        // A grey scene renders grey.
        let grey_scene = ColorScene::grey(&channel_scene(&scene, 0));
        let grey = renderer.render_color_ideal(&grey_scene, &camera, 1.0).unwrap();
        assert!(grey.pixels().all(|p| p.0[0] == p.0[1] && p.0[1] == p.0[2]), "{aa}: a grey scene is not grey");
    }
}

#[test]
fn colour_noise_has_the_requested_sigma_in_each_channel_independently_and_follows_the_seed() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let plate = renderer.upload(&Mesh::cuboid([1.0, 1.0, 0.01]).unwrap()).unwrap();
    // A plate filling the view under ambient light only: flat grey levels 100, 60, 140.
    let scene = ColorScene {
        instances: vec![ColorInstance { mesh: plate, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: [100.0 / 255.0, 60.0 / 255.0, 140.0 / 255.0], albedo_ir: 0.5 }],
        light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 0.4 },
    };
    let intrinsics = Intrinsics { width: 256, height: 192, fx: 200.0, fy: 200.0, cx: 127.5, cy: 95.5, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
    let camera = Camera::looking_down(intrinsics, Vector3::new(0.0, 0.0, 0.3), 0.0);
    let sensor = Sensor { noise_sigma: 5.0, ..Sensor::IDEAL };
    let render = |seed| renderer.render_color(&scene, &camera, &sensor, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let (a, b, other) = (render(3), render(3), render(4));
    assert_eq!(a, b, "same seed, same bytes");
    assert_ne!(a, other, "another seed, other noise");
    let residual: Vec<Vec<f64>> = (0..3).map(|c| a.pixels().map(|p| p.0[c] as f64 - [100.0, 60.0, 140.0][c]).collect()).collect();
    let n = residual[0].len() as f64;
    for (c, r) in residual.iter().enumerate() {
        let mean = r.iter().sum::<f64>() / n;
        let sd = (r.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(mean.abs() < 0.1 && (sd - 5.0).abs() < 0.15, "channel {c}: mean {mean:.3}, σ {sd:.3}");
    }
    for (c, d) in [(0, 1), (1, 2), (0, 2)] {
        let rho = residual[c].iter().zip(&residual[d]).map(|(x, y)| x * y).sum::<f64>() / n / 25.0;
        assert!(rho.abs() < 4.0 / n.sqrt(), "channels {c} and {d} correlate: ρ = {rho:.4}");
    }
}
