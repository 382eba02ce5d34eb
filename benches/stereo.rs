//! Milliseconds per depth frame, one thread: block matching of the default RGB-D camera's IR pair
//! (848 × 480, 96 disparities, 7 × 7 SAD windows, left–right check, speckle removal) rendered over
//! a belt with parts at 0.4 m; then the whole measurement the pipeline runs per frame (disparity,
//! depth, point cloud, registration to the 640 × 480 colour imager). Before criterion's wall-clock
//! figures (which a loaded machine inflates), each prints the thread's CPU time per frame over a
//! fixed number of frames, from /proc/thread-self/schedstat where the kernel provides it.
//!
//! Seed 002 (issue 14): milliseconds per grasp, one thread, from the two 1600 × 1200 images of
//! the calibrated stereo head (and the empty scene's two) to the two 3D grasp points —
//! segmentation, silhouettes, profile matching, classification, skeleton grasp, epipolar
//! correspondence, both triangulations (`control::stereo_grasp::grasp_from_views`) — for a lying
//! cylinder, a standing one and a sphere 50–90 cm away.

use std::time::Duration;

use celltwin::calib::PinholeIntrinsics;
use celltwin::render::{Antialiasing, Camera, ColorInstance, ColorScene, Mesh, Renderer, RgbdCamera, RingLight};
use celltwin::scenario::{RgbdSpec, Scenario};
use celltwin::vision::stereo::{StereoMatcher, StereoParams, StereoRig, depth_from_disparity, point_cloud, register_depth};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn pinhole(k: &celltwin::render::Intrinsics) -> PinholeIntrinsics {
    PinholeIntrinsics { fx_px: k.fx, fy_px: k.fy, cx_px: k.cx, cy_px: k.cy }
}

/// This thread's CPU time so far, ns (Linux; `None` elsewhere).
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat").ok()?.split_whitespace().next()?.parse().ok()
}

/// Print the thread's CPU time per call of `f` over `calls` calls.
fn print_cpu_per_call(name: &str, calls: u32, mut f: impl FnMut()) {
    let Some(start) = thread_cpu_ns() else { return };
    for _ in 0..calls {
        f();
    }
    if let Some(end) = thread_cpu_ns() {
        println!("{name}: {:.2} ms CPU per frame (mean of {calls}, one thread)", (end - start) as f64 * 1e-6 / calls as f64);
    }
}

fn bench(c: &mut Criterion) {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter");
    let scenario = Scenario::default_embedded().expect("default scenario");
    let belt = renderer.upload(&Mesh::cuboid([2.0, 2.0, 0.01]).unwrap()).unwrap();
    let block = renderer.upload(&Mesh::cuboid([0.04, 0.04, 0.03]).unwrap()).unwrap();
    let frame = renderer.upload(&Mesh::frame(&scenario.frames[0]).unwrap()).unwrap();
    let spec = RgbdSpec::default();
    let camera = RgbdCamera::from_spec(&spec);
    let module = Camera::looking_down(camera.ir, Vector3::new(0.0, 0.0, 0.4), 0.0).pose_world_from_camera;
    let part = |mesh, x: f64, y: f64, yaw: f64, rgb: [f64; 3]| ColorInstance { mesh, pose_world_from_model: Isometry3::new(Vector3::new(x, y, 0.0), Vector3::z() * yaw), albedo_rgb: rgb, albedo_ir: 0.6 };
    let scene = ColorScene {
        instances: vec![
            ColorInstance { mesh: belt, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.01), albedo_rgb: [0.1; 3], albedo_ir: 0.3 },
            part(block, 0.05, 0.03, 0.3, [0.8, 0.1, 0.1]),
            part(block, -0.08, -0.04, -0.2, [0.1, 0.2, 0.8]),
            part(frame, -0.02, 0.08, 0.1, [0.8; 3]),
        ],
        light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: 0.9, working_distance_m: 0.4 },
    };
    let shot = camera.render(&renderer, &scene, &module, false, &mut ChaCha8Rng::seed_from_u64(1)).expect("render");
    let rig = StereoRig { intrinsics: pinhole(&camera.ir), baseline_m: spec.baseline_mm * 1e-3 };
    let params = StereoParams::for_depth_range(&rig, spec.depth_range_mm[0] * 1e-3, spec.depth_range_mm[1] * 1e-3).expect("range");
    let mut matcher = StereoMatcher::new();
    let mut disparity = || matcher.disparity(&shot.ir_left, &shot.ir_right, &params).expect("disparity");
    print_cpu_per_call("stereo/disparity_848x480_96", 30, || {
        std::hint::black_box(disparity());
    });
    c.bench_function("stereo/disparity_848x480_96", |b| b.iter(&mut disparity));
    let color = pinhole(&camera.color);
    let color_from_depth = camera.module_from_color.inverse();
    let mut measure = || {
        let depth = depth_from_disparity(&disparity(), &rig);
        let cloud = point_cloud(&depth, &rig.intrinsics);
        (cloud.len(), register_depth(&depth, &rig.intrinsics, &color, (camera.color.width, camera.color.height), &color_from_depth))
    };
    print_cpu_per_call("stereo/depth_cloud_registered_848x480", 30, || {
        std::hint::black_box(measure());
    });
    c.bench_function("stereo/depth_cloud_registered_848x480", |b| b.iter(&mut measure));
    grasp_points(c);
}

/// Seed 002's two images to two 3D grasp points.
fn grasp_points(c: &mut Criterion) {
    use celltwin::control::stereo_grasp::{grasp_from_views, StereoGraspParams};
    use celltwin::trial::stereo::{attention_region, calibrate_head, cell_head_spec, nominal_up, place_object, settled_views, HEAD_VIEWS};
    use celltwin::world::stereo_head::StereoHead;
    use celltwin::world::table::Family;
    let renderer = Renderer::new(Antialiasing::sampled(4, 1)).expect("a graphics adapter");
    let spec = cell_head_spec();
    let mut head = StereoHead::built(&spec, &mut ChaCha8Rng::seed_from_u64(2));
    let (run, _) = calibrate_head(&renderer, &head, HEAD_VIEWS, &mut ChaCha8Rng::seed_from_u64(21)).expect("calibration");
    let params = StereoGraspParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for family in [Family::LyingCylinder, Family::StandingCylinder, Family::Sphere] {
        let (spot, object) = place_object(family, &spec, &mut rng);
        let [pan, tilt] = spec.aim_at(&nalgebra::Point3::from(spot));
        head.point(pan, tilt);
        let (reference, after) = settled_views(&renderer, &head, &object, &mut rng).expect("render");
        let regions = [attention_region(&reference[0]), attention_region(&reference[1])];
        let up = nominal_up(&head);
        let mut grasp = || grasp_from_views([&reference[0], &reference[1]], [&after[0], &after[1]], regions, &run.calibration, &up, &params).expect("a grasp");
        let name = format!("stereo/grasp_points_1600x1200_{}", family.name());
        print_cpu_per_call(&name, 10, || {
            std::hint::black_box(grasp());
        });
        c.bench_function(&name, |b| b.iter(&mut grasp));
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
