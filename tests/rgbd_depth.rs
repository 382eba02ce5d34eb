//! Depth measured the way a D435i measures it, scored against the renderer's exact depth map:
//! the RGB-D module's IR pair rendered with its dot projector, matched by `vision::stereo` with
//! only the nominal intrinsics and baseline of the scenario's camera spec, compared pixel by pixel
//! with the left imager's true depth (scoring only) inside the central 80 % of the view.
//!
//! The acceptance of issue 13: at the working distance (0.4 m) the depth error is within the
//! D435i data sheet's figure (≤ 2 % at 2 m, so ≤ 0.5 % at 0.4 m). The CI tests check a few
//! distances, a scene with parts, and the known failure modes (no texture without the projector,
//! occlusion); `depth_error_table` (ignored) gathers the whole table:
//! `cargo test --release --test rgbd_depth -- --ignored --nocapture`.

use celltwin::calib::PinholeIntrinsics;
use celltwin::render::{Antialiasing, Camera, ColorInstance, ColorScene, DepthImage, Mesh, MeshId, Renderer, RgbdCamera, RgbdFrame, RingLight};
use celltwin::scenario::{RgbdSpec, Scenario};
use celltwin::vision::stereo::{DepthMap, StereoMatcher, StereoParams, StereoRig};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The meshes of the test scenes.
struct Meshes {
    /// A 4 m square plate (a wall, or the belt), top face at z = 0.
    plane: MeshId,
    /// A 40 × 40 × 30 mm block (the paper's coloured blocks).
    block: MeshId,
    /// The default scenario's phone frame.
    frame: MeshId,
}

fn setup() -> (Renderer, Meshes) {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let scenario = Scenario::default_embedded().unwrap();
    let meshes = Meshes {
        plane: renderer.upload(&Mesh::cuboid([4.0, 4.0, 0.01]).unwrap()).unwrap(),
        block: renderer.upload(&Mesh::cuboid([0.04, 0.04, 0.03]).unwrap()).unwrap(),
        frame: renderer.upload(&Mesh::frame(&scenario.frames[0]).unwrap()).unwrap(),
    };
    (renderer, meshes)
}

/// The pipeline's view of the module: the nominal rectified intrinsics and baseline of the spec,
/// and the disparity window of its depth range.
fn nominal(spec: &RgbdSpec) -> (StereoRig, StereoParams) {
    let [w, h] = spec.ir_resolution_px;
    let f = spec.ir_focal_px();
    let rig = StereoRig { intrinsics: PinholeIntrinsics { fx_px: f, fy_px: f, cx_px: (w as f64 - 1.0) / 2.0, cy_px: (h as f64 - 1.0) / 2.0 }, baseline_m: spec.baseline_mm * 1e-3 };
    let params = StereoParams::for_depth_range(&rig, spec.depth_range_mm[0] * 1e-3, spec.depth_range_mm[1] * 1e-3).unwrap();
    (rig, params)
}

/// The module looking straight down from `height_m` above the plane z = 0.
fn module_over(camera: &RgbdCamera, height_m: f64) -> Isometry3<f64> {
    Camera::looking_down(camera.ir, Vector3::new(0.0, 0.0, height_m), 0.3).pose_world_from_camera
}

fn light() -> RingLight {
    RingLight { intensity: 0.0, radius_m: 0.0, ambient: 0.8, working_distance_m: 0.4 }
}

/// A flat, textureless grey target (IR albedo 0.6) filling the view.
fn flat_target(m: &Meshes) -> ColorScene {
    ColorScene { instances: vec![ColorInstance { mesh: m.plane, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: [0.6; 3], albedo_ir: 0.6 }], light: light() }
}

/// A dark belt (IR albedo 0.3) with blocks and phone frames on it around the view's centre.
fn parts_on_belt(m: &Meshes) -> ColorScene {
    let part = |mesh, x: f64, y: f64, yaw: f64, rgb: [f64; 3], ir| ColorInstance { mesh, pose_world_from_model: Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * yaw), albedo_rgb: rgb, albedo_ir: ir };
    ColorScene {
        instances: vec![
            ColorInstance { mesh: m.plane, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: [0.1, 0.12, 0.1], albedo_ir: 0.3 },
            part(m.block, 0.05, 0.03, 0.3, [0.8, 0.1, 0.1], 0.6),
            part(m.block, -0.08, -0.04, -0.2, [0.1, 0.2, 0.8], 0.6),
            part(m.block, 0.10, -0.07, 0.7, [0.1, 0.7, 0.2], 0.6),
            part(m.frame, -0.03, 0.09, 0.1, [0.8; 3], 0.8),
            part(m.frame, 0.02, -0.11, -0.4, [0.8; 3], 0.8),
        ],
        light: light(),
    }
}

/// Depth error statistics against the truth.
#[derive(Debug, Clone, Copy)]
struct Score {
    /// Mean true depth of the scored pixels, m.
    z_m: f64,
    /// Mean error (measured − true), mm.
    mean_mm: f64,
    /// Standard deviation of the error, mm.
    sigma_mm: f64,
    /// RMS error as a percentage of the true depth.
    rms_percent: f64,
    /// Measured pixels over pixels with a true surface.
    fill: f64,
    /// Measured pixels off their true depth by more than 2 % of it (gross errors), fraction.
    gross: f64,
}

/// The central 80 % of the view (in width and height).
fn in_roi(u: u32, v: u32, w: u32, h: u32) -> bool {
    u >= w / 10 && u < w - w / 10 && v >= h / 10 && v < h - h / 10
}

fn score(measured: &DepthMap, truth: &DepthImage) -> Score {
    let (w, h) = measured.dimensions();
    let (mut surfaces, mut z, mut errors, mut gross) = (0usize, 0.0, Vec::new(), 0usize);
    for (u, v, t) in truth.enumerate_pixels() {
        let t = t.0[0] as f64;
        if t <= 0.0 || !in_roi(u, v, w, h) {
            continue;
        }
        surfaces += 1;
        let m = measured.get_pixel(u, v).0[0] as f64;
        if m > 0.0 {
            z += t;
            errors.push(((m - t) * 1e3, (m - t) / t));
            gross += ((m - t).abs() > 0.02 * t) as usize;
        }
    }
    let n = errors.len().max(1) as f64;
    let mean = errors.iter().map(|e| e.0).sum::<f64>() / n;
    let sigma = (errors.iter().map(|e| (e.0 - mean).powi(2)).sum::<f64>() / n).sqrt();
    let rms = (errors.iter().map(|e| e.1 * e.1).sum::<f64>() / n).sqrt() * 100.0;
    Score { z_m: z / n, mean_mm: mean, sigma_mm: sigma, rms_percent: rms, fill: errors.len() as f64 / surfaces.max(1) as f64, gross: gross as f64 / n }
}

/// One exposure of `scene` from `height_m`, its measured depth and its score.
fn measure(renderer: &Renderer, camera: &RgbdCamera, spec: &RgbdSpec, scene: &ColorScene, height_m: f64, seed: u64) -> (RgbdFrame, DepthMap, Score) {
    let frame = camera.render(renderer, scene, &module_over(camera, height_m), true, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    let (rig, params) = nominal(spec);
    let depth = StereoMatcher::new().depth(&frame.ir_left, &frame.ir_right, &rig, &params).unwrap();
    let s = score(&depth, frame.depth_truth.as_ref().unwrap());
    (frame, depth, s)
}

fn row(name: &str, s: &Score) -> String {
    format!("| {name} | {:.3} | {:+.2} | {:.2} | {:.3} | {:.1} | {:.2} |", s.z_m, s.mean_mm, s.sigma_mm, s.rms_percent, 100.0 * s.fill, 100.0 * s.gross)
}

#[test]
fn depth_at_the_working_distance_is_within_the_data_sheet_figure_with_the_plane_filled() {
    let (renderer, m) = setup();
    let spec = RgbdSpec::default();
    let camera = RgbdCamera::from_spec(&spec);
    for (z, max_rms_percent, min_fill) in [(0.3, 0.5, 0.9), (0.4, 0.5, 0.95), (0.7, 1.0, 0.9)] {
        let (_, _, s) = measure(&renderer, &camera, &spec, &flat_target(&m), z, 1);
        println!("{}", row(&format!("flat {z} m"), &s));
        assert!(s.rms_percent <= max_rms_percent && s.mean_mm.abs() <= 0.002 * z * 1e3, "flat target at {z} m: {s:?}");
        assert!(s.fill >= min_fill && s.gross < 0.001, "flat target at {z} m: {s:?}");
    }
    let (_, _, s) = measure(&renderer, &camera, &spec, &parts_on_belt(&m), 0.4, 2);
    println!("{}", row("parts 0.4 m", &s));
    assert!(s.rms_percent <= 0.5 && s.fill >= 0.85 && s.gross < 0.01, "parts on the belt at 0.4 m: {s:?}");
}

#[test]
fn a_textureless_surface_without_the_projector_gives_holes_not_depth() {
    let (renderer, m) = setup();
    let spec = RgbdSpec { projector: false, ..RgbdSpec::default() };
    let camera = RgbdCamera::from_spec(&spec);
    let (_, depth, s) = measure(&renderer, &camera, &spec, &flat_target(&m), 0.4, 3);
    let measured = depth.iter().filter(|&&z| z > 0.0).count();
    assert!(measured < 20, "{measured} pixels measured on a featureless wall without the projector: {s:?}");
}

#[test]
fn occluded_pixels_are_holes_and_depth_edges_keep_their_surfaces_depth() {
    let (renderer, m) = setup();
    let spec = RgbdSpec::default();
    let camera = RgbdCamera::from_spec(&spec);
    // Tall blocks on the belt: beside each, a band of belt seen from the left imager is hidden
    // from the right one.
    let mut scene = parts_on_belt(&m);
    let tower = renderer.upload(&Mesh::cuboid([0.03, 0.05, 0.12]).unwrap()).unwrap();
    scene.instances.push(ColorInstance { mesh: tower, pose_world_from_model: Isometry3::translation(-0.01, -0.01, 0.0), albedo_rgb: [0.5; 3], albedo_ir: 0.6 });
    let height = 0.45;
    let module = module_over(&camera, height);
    let frame = camera.render(&renderer, &scene, &module, true, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    let right = camera.render(&renderer, &scene, &(module * camera.module_from_right_ir), true, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    let (truth_left, truth_right) = (frame.depth_truth.as_ref().unwrap(), right.depth_truth.as_ref().unwrap());
    let (rig, params) = nominal(&spec);
    let depth = StereoMatcher::new().depth(&frame.ir_left, &frame.ir_right, &rig, &params).unwrap();
    let k = camera.ir;
    let (w, h) = depth.dimensions();
    let (mut occluded, mut occluded_holes, mut near_edges, mut wrong_near_edges) = (0, 0, 0, 0);
    for (u, v, t) in truth_left.enumerate_pixels() {
        let z = t.0[0] as f64;
        if z <= 0.0 || !in_roi(u, v, w, h) {
            continue;
        }
        // The surface point of this left pixel, seen from the right imager: hidden when the right
        // view's truth there is nearer than the point.
        let p = Point3::new((u as f64 - k.cx) * z / k.fx, (v as f64 - k.cy) * z / k.fy, z);
        let in_right = camera.module_from_right_ir.inverse_transform_point(&p);
        let ur = (k.fx * in_right.x / in_right.z + k.cx).round();
        if ur < 0.0 || ur >= w as f64 {
            continue;
        }
        let seen = truth_right.get_pixel(ur as u32, v).0[0] as f64;
        let measured = depth.get_pixel(u, v).0[0] as f64;
        if seen < in_right.z - 0.005 {
            occluded += 1;
            occluded_holes += (measured == 0.0) as u32;
        }
        // Pixels within 4 px of a depth step of the truth.
        let step = (u.saturating_sub(4)..(u + 5).min(w)).any(|x| (truth_left.get_pixel(x, v).0[0] as f64 - z).abs() > 0.01);
        if step && measured > 0.0 {
            near_edges += 1;
            wrong_near_edges += ((measured - z).abs() > 0.02 * z) as u32;
        }
    }
    println!("occluded {occluded}, holes {occluded_holes}; measured near edges {near_edges}, wrong {wrong_near_edges}");
    assert!(occluded > 1000, "the scene has an occluded band: {occluded} pixels");
    assert!(occluded_holes as f64 >= 0.95 * occluded as f64, "{occluded_holes} of {occluded} occluded pixels are holes");
    assert!(near_edges > 500 && (wrong_near_edges as f64) < 0.05 * near_edges as f64, "{wrong_near_edges} of {near_edges} measured pixels near depth steps are more than 2 % off");
}

/// The depth error table of the RGB-D module against the truth, over the working range: a flat
/// textureless target facing the module, and parts on a belt under it, several seeds each.
#[test]
#[ignore = "figure gathering: cargo test --release --test rgbd_depth -- --ignored --nocapture"]
fn depth_error_table() {
    let (renderer, m) = setup();
    let spec = RgbdSpec::default();
    let camera = RgbdCamera::from_spec(&spec);
    println!("| scene | Z (m) | mean error (mm) | σ (mm) | RMS (% of Z) | fill (%) | gross > 2 % (%) |");
    println!("|---|---|---|---|---|---|---|");
    for (name, scene) in [("flat target", flat_target(&m)), ("parts on belt", parts_on_belt(&m))] {
        for z in [0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0] {
            let scores: Vec<Score> = (0..3).map(|seed| measure(&renderer, &camera, &spec, &scene, z, 100 + seed).2).collect();
            let avg = |f: fn(&Score) -> f64| scores.iter().map(f).sum::<f64>() / scores.len() as f64;
            let s = Score { z_m: avg(|s| s.z_m), mean_mm: avg(|s| s.mean_mm), sigma_mm: avg(|s| s.sigma_mm), rms_percent: avg(|s| s.rms_percent), fill: avg(|s| s.fill), gross: avg(|s| s.gross) };
            println!("{}", row(name, &s));
        }
    }
}
