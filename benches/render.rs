//! Milliseconds per frame, render + readback to a `GrayImage` (no sensor model), of the default
//! scenario's two views: the online camera at 720×540 and the offline camera at 2592×1944, for
//! the default anti-aliasing (`edges`: one sample per pixel plus analytic coverage along feature
//! edges), the old default (`msaa4_ss1`) and one sample without anti-aliasing (`msaa1_ss1`, the
//! floor); then the default with the sensor model (noise, so its cost is the difference) and
//! with the depth map. The backend is whatever `Renderer::new` picks; pin one with
//! `CELLTWIN_BACKEND=gl|vulkan`.

use std::time::Duration;

use celltwin::render::{Antialiasing, Camera, CellMeshes, Instance, Renderer, RingLight, Scene, Sensor, offline_camera, online_camera};
use celltwin::scenario::Scenario;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The frame on a stand under a camera: the scene both views' cost is dominated by.
fn view(scenario: &Scenario, meshes: &CellMeshes, camera: &Camera, background: celltwin::render::MeshId, working_distance_mm: f64) -> Scene {
    let c = camera.pose_world_from_camera.translation.vector;
    let light = &scenario.spec.light;
    Scene {
        instances: vec![
            Instance { mesh: background, pose_world_from_model: Isometry3::translation(c.x, c.y, -0.02), albedo: light.belt_albedo },
            Instance { mesh: meshes.frames[0], pose_world_from_model: Isometry3::new(nalgebra::Vector3::new(c.x, c.y, 0.0), nalgebra::Vector3::z() * 0.03), albedo: light.frame_albedo },
        ],
        light: RingLight { intensity: light.ring_intensity, radius_m: light.ring_radius_mm * 1e-3, ambient: light.ambient, working_distance_m: working_distance_mm * 1e-3 },
    }
}

fn bench(c: &mut Criterion) {
    let scenario = Scenario::default_embedded().expect("default scenario");
    let spec = &scenario.spec;
    let t = scenario.frames[0].thickness_m;
    for (label, aa) in [("edges", Antialiasing::ANALYTIC_EDGES), ("msaa4_ss1", Antialiasing::sampled(4, 1)), ("msaa1_ss1", Antialiasing::sampled(1, 1))] {
        let renderer = Renderer::new(aa).expect("a graphics adapter");
        let meshes = CellMeshes::upload(&renderer, &scenario).expect("meshes");
        let backend = renderer.backend();
        for (name, camera, wd) in [
            ("720x540", online_camera(spec, t), spec.cameras.online.working_distance_mm),
            ("2592x1944", offline_camera(spec, t), spec.cameras.offline.working_distance_mm),
        ] {
            let scene = view(&scenario, &meshes, &camera, meshes.stand, wd);
            c.bench_function(&format!("{backend}/{label}/{name}"), |b| {
                b.iter(|| renderer.render_ideal(&scene, &camera, 1.0, false).expect("render"))
            });
        }
    }
    let renderer = Renderer::new(Antialiasing::from_settings(&spec.render)).expect("a graphics adapter");
    let meshes = CellMeshes::upload(&renderer, &scenario).expect("meshes");
    let camera = offline_camera(spec, t);
    let scene = view(&scenario, &meshes, &camera, meshes.stand, spec.cameras.offline.working_distance_mm);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let sensor = Sensor::from_spec(&spec.cameras.offline);
    c.bench_function(&format!("{}/default/2592x1944", renderer.backend()), |b| b.iter(|| renderer.render_ideal(&scene, &camera, 1.0, false).expect("render")));
    c.bench_function(&format!("{}/default/2592x1944_with_noise", renderer.backend()), |b| {
        b.iter(|| renderer.render(&scene, &camera, &sensor, false, &mut rng).expect("render"))
    });
    c.bench_function(&format!("{}/default/2592x1944_with_depth", renderer.backend()), |b| {
        b.iter(|| renderer.render_ideal(&scene, &camera, 1.0, true).expect("render"))
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_millis(500)).measurement_time(Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
