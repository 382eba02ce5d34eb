//! The frame's holes go through: a ray over a hole sees what lies below the frame, and the holes'
//! walls are visible, darker than the top face under the near-coaxial ring light.

use celltwin::geom::P2;
use celltwin::render::{Antialiasing, Camera, Instance, Intrinsics, Mesh, Renderer, RingLight, Scene};
use celltwin::scenario::Scenario;
use nalgebra::{Isometry3, Point3, Vector3};

#[test]
fn a_ray_over_a_hole_sees_the_background_and_one_over_material_sees_the_frame() {
    let scenario = Scenario::default_embedded().unwrap();
    let model = &scenario.frames[0];
    let spec = &scenario.spec.cameras.online;
    let renderer = Renderer::new(Antialiasing::from_settings(&scenario.spec.render)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let mesh = renderer.upload(&Mesh::frame(model).unwrap()).unwrap();
    let wd = spec.working_distance_mm * 1e-3;
    let camera = Camera::looking_down(Intrinsics::from_spec(spec), Vector3::new(0.0, 0.0, model.thickness_m + wd), 0.0);
    // Nothing but the frame: a hole shows the black, empty background at depth 0.
    let scene = Scene {
        instances: vec![Instance { mesh, pose_world_from_model: Isometry3::identity(), albedo: 0.8 }],
        light: RingLight { intensity: 1.0, radius_m: 0.037, ambient: 0.05, working_distance_m: wd },
    };
    let frame = renderer.render_ideal(&scene, &camera, 1.0, true).unwrap();
    let depth = frame.depth.as_ref().unwrap();
    let pixel = |x: f64, y: f64| {
        let [u, v] = camera.project(&Point3::new(x, y, model.thickness_m)).unwrap();
        (u.round() as u32, v.round() as u32)
    };
    // Centres of the battery window, the earpiece screw hole and the flex slot, then material.
    for &(x, y) in &[(0.040, 0.0), (-0.055, 0.020), (0.010, -0.005)] {
        assert!(!model.is_material(P2::new(x, y)));
        let (u, v) = pixel(x, y);
        assert_eq!(frame.image.get_pixel(u, v).0[0], 0, "hole at ({x}, {y}) is not dark");
        assert_eq!(depth.get_pixel(u, v).0[0], 0.0, "hole at ({x}, {y}) hit a surface");
    }
    let (u, v) = pixel(0.0, 0.025);
    assert!(frame.image.get_pixel(u, v).0[0] > 150);
    assert!((depth.get_pixel(u, v).0[0] as f64 - wd).abs() < 1e-4);
}

#[test]
fn hole_walls_are_visible_and_darker_than_the_top_face() {
    let scenario = Scenario::default_embedded().unwrap();
    let model = &scenario.frames[0];
    let spec = &scenario.spec.cameras.offline;
    let renderer = Renderer::new(Antialiasing::from_settings(&scenario.spec.render)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let mesh = renderer.upload(&Mesh::frame(model).unwrap()).unwrap();
    let (t, wd) = (model.thickness_m, spec.working_distance_mm * 1e-3);
    let camera = Camera::looking_down(Intrinsics::from_spec(spec), Vector3::new(0.0, 0.0, t + wd), 0.0);
    let light = RingLight { intensity: 1.0, radius_m: 0.037, ambient: 0.05, working_distance_m: wd };
    let scene = Scene { instances: vec![Instance { mesh, pose_world_from_model: Isometry3::identity(), albedo: 0.8 }], light };
    let image = renderer.render_ideal(&scene, &camera, 1.0, false).unwrap().image;
    let grey = |x: f64, y: f64, z: f64| {
        let [u, v] = camera.project(&Point3::new(x, y, z)).unwrap();
        image.get_pixel(u.round() as u32, v.round() as u32).0[0]
    };
    // The battery window spans x = 25..55 mm; seen from the axis, its far wall (x = 55 mm, facing
    // the camera) shows about 2 px wide at 0.084 mm/px.
    let (wall, top) = (grey(0.055, 0.0, t / 2.0), grey(0.0, 0.025, t));
    let ambient_only = (0.8 * 0.05 * 255.0) as u8;
    assert!(wall > ambient_only && wall < top / 2, "wall {wall}, top face {top}, ambient alone {ambient_only}");
}
