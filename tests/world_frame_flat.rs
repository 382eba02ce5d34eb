//! A frame with thin webs between many holes lies flat on the pocket floor like a real plate:
//! its contacts hold it wherever its outline and holes put its vertices.
//!
//! Known defect, not fixed yet: Rapier 0.36's contact clustering gathers a pair's manifolds into
//! one cluster of at most 255 points (filled in the trimesh's triangle order) and gives the
//! solver 4 contacts of it; frame-tight's trimesh makes thousands of points (its top faces lie
//! within the 2 mm prediction distance too), the 4 do not hold its centre of mass, and it tilts by
//! up to 2.6°. `contact_clustering = false` makes it lie flat (0.0000°) but the physics ~10×
//! slower; a compound of convex prisms is fast but loses the suction rays' top face (branch
//! h-tight). Run it with `cargo test --test world_frame_flat -- --ignored`.

use celltwin::scenario::{ASSETS_DIR, FrameModel, Scenario, resolve_frame};
use celltwin::world::World;

/// The angle between a frame's normal and its pallet's, degrees.
fn tilt_deg(rel: &nalgebra::Isometry3<f64>) -> f64 {
    (rel.rotation * nalgebra::Vector3::z()).z.clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
#[ignore = "known defect: Rapier's contact clustering tilts a many-holed frame (see the module doc)"]
fn a_thin_webbed_frame_lies_flat_on_the_pallet_floor_within_0_05_deg() {
    let mut s = Scenario::load(std::path::Path::new("scenarios/grasping-4x50.toml")).unwrap();
    s.spec.conveyor.speed_mm_s = 0.0;
    s.frames = vec![FrameModel::load(&resolve_frame("frame-tight", std::path::Path::new(ASSETS_DIR))).unwrap()];
    for trial in 0..4 {
        let mut w = World::for_trial(&s, trial).unwrap();
        w.add_pallet(0.0, Some(0)).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..10 {
            w.run_for(0.1);
            let t = w.truth();
            worst = worst.max(tilt_deg(&(t.pallets[0].pose.inverse() * t.frames[0].pose)));
        }
        eprintln!("trial {trial}: worst tilt over 1 s {worst:.4}°");
        assert!(worst < 0.05, "trial {trial}: frame-tight tilts by {worst:.3}° on the pocket floor");
    }
}
