//! The projection the GPU uses is exactly the camera's K: the intensity centroid of a small
//! bright disk rendered at a known 3D point matches `Camera::project` of its centre, for an
//! off-centre principal point and unequal focal lengths; with radial distortion, the sensor
//! model moves it to the distorted projection.

use celltwin::geom::{P2, Shape};
use celltwin::render::{Antialiasing, Camera, Instance, Intrinsics, Mesh, Renderer, RingLight, Scene};
use image::GrayImage;
use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;

/// Intensity centroid of the pixels within `radius` px of `around`.
fn centroid(image: &GrayImage, around: [f64; 2], radius: f64) -> [f64; 2] {
    let (mut m, mut mu, mut mv) = (0.0, 0.0, 0.0);
    for (u, v, p) in image.enumerate_pixels() {
        let (du, dv) = (u as f64 - around[0], v as f64 - around[1]);
        if du * du + dv * dv <= radius * radius {
            let w = p.0[0] as f64;
            (m, mu, mv) = (m + w, mu + w * u as f64, mv + w * v as f64);
        }
    }
    [mu / m, mv / m]
}

#[test]
fn disk_centroids_match_the_projection_of_their_centres() {
    // The finest anti-aliasing (64 coverage samples per pixel), so that the sample pattern does
    // not bias the centroid: this test guards the projection.
    let renderer = Renderer::new(Antialiasing::sampled(4, 4)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let intrinsics = Intrinsics { width: 640, height: 480, fx: 1000.0, fy: 1100.0, cx: 300.3, cy: 250.7, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 };
    let camera = Camera::looking_down(intrinsics, Vector3::new(0.01, -0.02, 0.5), 0.3);
    // A disk of 4 mm radius (8–9 px), its top face 0.5 m below the camera; 1 µm thin, so that
    // its wall, seen off-axis, does not shift the centroid.
    let disk = Shape::Circle { center: P2::origin(), radius: 4e-3 }.to_polygon(1e-7);
    let mesh = renderer.upload(&Mesh::extruded("disk", &disk, &[], -1e-6, 0.0).unwrap()).unwrap();
    let light = RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 0.5 };
    let mut worst: f64 = 0.0;
    for &(x, y) in &[(0.01, -0.02), (0.07, 0.02), (-0.05, -0.07), (0.06, -0.08), (-0.03, 0.04)] {
        let centre = Point3::new(x, y, 0.0);
        let scene = Scene { instances: vec![Instance { mesh, pose_world_from_model: Isometry3::translation(x, y, 0.0), albedo: 1.0 }], light };
        let frame = renderer.render_ideal(&scene, &camera, 1.0, false).unwrap();
        let expected = camera.project(&centre).unwrap();
        let found = centroid(&frame.image, expected, 20.0);
        let error = ((found[0] - expected[0]).powi(2) + (found[1] - expected[1]).powi(2)).sqrt();
        worst = worst.max(error);
        assert!(error < 0.015, "disk at ({x}, {y}): centroid {found:?} vs projection {expected:?}");
    }
    println!("worst centroid error {worst:.4} px on {}", renderer.adapter_description());
}

#[test]
fn distorted_render_matches_the_distorted_projection() {
    let renderer = Renderer::new(Antialiasing::sampled(4, 4)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let intrinsics = Intrinsics { width: 640, height: 480, fx: 1000.0, fy: 1000.0, cx: 319.5, cy: 239.5, k1: -0.3, k2: 0.1, k3: 0.0, p1: 0.0, p2: 0.0 };
    let camera = Camera::looking_down(intrinsics, Vector3::new(0.0, 0.0, 0.5), 0.0);
    let disk = Shape::Circle { center: P2::origin(), radius: 3e-3 }.to_polygon(1e-7);
    let mesh = renderer.upload(&Mesh::extruded("disk", &disk, &[], -1e-6, 0.0).unwrap()).unwrap();
    let light = RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 0.5 };
    // Normalised radius ≈ 0.25: barrel distortion pulls the disk ~5 px towards the centre.
    let (x, y) = (0.1, -0.07);
    let scene = Scene { instances: vec![Instance { mesh, pose_world_from_model: Isometry3::translation(x, y, 0.0), albedo: 1.0 }], light };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let frame = renderer.render(&scene, &camera, &celltwin::render::Sensor::IDEAL, false, &mut rng).unwrap();
    let centre = Point3::new(x, y, 0.0);
    let distorted = camera.project(&centre).unwrap();
    let ideal = camera.ideal().project(&centre).unwrap();
    let found = centroid(&frame.image, distorted, 15.0);
    let error = ((found[0] - distorted[0]).powi(2) + (found[1] - distorted[1]).powi(2)).sqrt();
    let shift = ((ideal[0] - distorted[0]).powi(2) + (ideal[1] - distorted[1]).powi(2)).sqrt();
    println!("distortion shift {shift:.2} px, centroid error {error:.4} px");
    assert!(shift > 3.0, "the test disk must move visibly: {shift} px");
    assert!(error < 0.1, "centroid {found:?} vs distorted projection {distorted:?} (ideal {ideal:?})");
}

#[test]
fn zero_distortion_leaves_the_render_byte_identical_to_the_ideal_pinhole() {
    // The shipped cameras have no lens keys: all five coefficients default to zero.
    let cameras = celltwin::scenario::Cameras::default();
    for spec in [&cameras.offline, &cameras.online] {
        assert!(!Intrinsics::from_spec(spec).is_distorted());
    }
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let intrinsics = Intrinsics::from_spec(&cameras.online);
    let camera = Camera::looking_down(intrinsics, Vector3::new(0.0, 0.0, 0.5), 0.2);
    let plate = Shape::Rect { center: P2::origin(), size: [0.03, 0.02], angle: 0.3, corner_radius: 2e-3 }.to_polygon(1e-6);
    let mesh = renderer.upload(&Mesh::extruded("plate", &plate, &[], -1e-3, 0.0).unwrap()).unwrap();
    let light = RingLight { intensity: 0.6, radius_m: 0.05, ambient: 0.2, working_distance_m: 0.5 };
    let scene = Scene { instances: vec![Instance { mesh, pose_world_from_model: Isometry3::translation(0.004, -0.003, 0.0), albedo: 0.9 }], light };
    let sensor = celltwin::render::Sensor { gain: 1.0, noise_sigma: 0.0, defocus_px: 0.0 };
    let render = |camera: &Camera| renderer.render(&scene, camera, &sensor, false, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3)).unwrap().image.into_raw();
    let ideal = renderer.render_ideal(&scene, &camera, 1.0, false).unwrap().image.into_raw();
    assert!(render(&camera) == ideal, "a lens with every coefficient zero changed the render");
    // The comparison sees a lens of p1 = 5e-3 (it moves the plate's edges by about 0.1 px).
    let decentred = Camera { intrinsics: Intrinsics { p1: 5e-3, ..intrinsics }, ..camera };
    assert!(render(&decentred) != ideal);
}
