//! Meshes on a renderer that outlives them: a released mesh's id is refused, its slot serves the
//! next upload, and a scene of the new mesh renders as on a fresh renderer.

use celltwin::render::{Antialiasing, Camera, Instance, Intrinsics, Mesh, RenderError, Renderer, RingLight, Scene};
use nalgebra::{Isometry3, Vector3};

fn scene_of(mesh: celltwin::render::MeshId) -> Scene {
    Scene { instances: vec![Instance { mesh, pose_world_from_model: Isometry3::identity(), albedo: 0.8 }], light: RingLight { intensity: 0.0, radius_m: 0.0, ambient: 1.0, working_distance_m: 1.0 } }
}

#[test]
fn a_released_mesh_is_refused_and_its_slot_reused_without_aliasing() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let camera = Camera::looking_down(Intrinsics { width: 160, height: 120, fx: 200.0, fy: 200.0, cx: 79.5, cy: 59.5, k1: 0.0, k2: 0.0, k3: 0.0, p1: 0.0, p2: 0.0 }, Vector3::new(0.0, 0.0, 0.5), 0.0);
    let small = renderer.upload(&Mesh::cuboid([0.05, 0.05, 0.01]).unwrap()).unwrap();
    renderer.release(small);
    renderer.release(small);
    assert_eq!(renderer.mesh_count(), 0);
    let large = renderer.upload(&Mesh::cuboid([0.1, 0.08, 0.01]).unwrap()).unwrap();
    assert_ne!(small, large);
    assert_eq!(renderer.mesh_count(), 1);
    assert!(matches!(renderer.render_ideal(&scene_of(small), &camera, 1.0, false), Err(RenderError::UnknownMesh { instance: 0 })));
    let reused = renderer.render_ideal(&scene_of(large), &camera, 1.0, false).unwrap().image;
    let fresh = Renderer::new(Antialiasing::ANALYTIC_EDGES).unwrap();
    let id = fresh.upload(&Mesh::cuboid([0.1, 0.08, 0.01]).unwrap()).unwrap();
    assert_eq!(reused, fresh.render_ideal(&scene_of(id), &camera, 1.0, false).unwrap().image);
}
