//! The vision library on the renderer's frames, scored against the analytic projection of the
//! true geometry (issue 4's acceptance on renders): the offline measurement at 2592×1944 with
//! sensor noise σ = 3 at random poses, and the online locate at 720×540 over ±15°.

use celltwin::render::{Camera, CellMeshes, Instance, RingLight, Scene, Sensor, offline_camera, online_camera, Renderer, Antialiasing};
use celltwin::scenario::{FrameModel, Scenario, resolve_frame, ASSETS_DIR};
use celltwin::geom::Shape;
use celltwin::vision::{self, LocateParams, OfflineParams, Template};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn scenario_with_all_frames() -> Scenario {
    let mut s = Scenario::default_embedded().unwrap();
    s.frames = ["frame-a", "frame-b", "frame-c", "frame-d"].iter().map(|n| FrameModel::load(&resolve_frame(n, std::path::Path::new(ASSETS_DIR))).unwrap()).collect();
    s
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::new(Vector3::new(x, y, z), Vector3::z() * yaw)
}

/// Image of a frame-local point on the top face.
fn image_of(camera: &Camera, frame: &Isometry3<f64>, model: &FrameModel, x: f64, y: f64) -> [f64; 2] {
    camera.project(&(frame * Point3::new(x, y, model.thickness_m))).unwrap()
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

struct Worst {
    centre: f64,
    angle: f64,
    size: f64,
    hole_centre: f64,
    hole_radius: f64,
}

/// The worst offline errors over the four shipped frames at random poses.
fn offline_errors() -> Worst {
    let scenario = scenario_with_all_frames();
    let spec = &scenario.spec;
    let renderer = Renderer::new(Antialiasing::from_settings(&spec.render)).unwrap();
    let meshes = CellMeshes::upload(&renderer, &scenario).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut w = Worst { centre: 0.0, angle: 0.0, size: 0.0, hole_centre: 0.0, hole_radius: 0.0 };
    for (k, model) in scenario.frames.iter().enumerate() {
        let camera = offline_camera(spec, model.thickness_m);
        let c = camera.pose_world_from_camera.translation.vector;
        let yaw = rng.random_range(-10.0f64..10.0).to_radians();
        let frame = pose(c.x + rng.random_range(-0.01..0.01), c.y + rng.random_range(-0.01..0.01), 0.0, yaw);
        let scene = Scene {
            instances: vec![
                Instance { mesh: meshes.stand, pose_world_from_model: pose(c.x, c.y, -0.02, 0.0), albedo: spec.light.belt_albedo },
                Instance { mesh: meshes.frames[k], pose_world_from_model: frame, albedo: spec.light.frame_albedo },
            ],
            light: RingLight::from_spec(&spec.light, &spec.cameras.offline),
        };
        let img = renderer.render(&scene, &camera, &Sensor::from_spec(&spec.cameras.offline), false, &mut rng).unwrap().image;
        let r = vision::analyze(&img, &OfflineParams::default()).unwrap();

        let (lo, hi) = model.outline.bounding_box();
        let centre = image_of(&camera, &frame, model, 0.0, 0.0);
        let ends = [image_of(&camera, &frame, model, lo.x, 0.0), image_of(&camera, &frame, model, hi.x, 0.0)];
        let sides = [image_of(&camera, &frame, model, 0.0, lo.y), image_of(&camera, &frame, model, 0.0, hi.y)];
        let angle = (ends[1][1] - ends[0][1]).atan2(ends[1][0] - ends[0][0]).to_degrees();
        w.centre = w.centre.max(dist(r.outline.center_px, centre));
        w.angle = w.angle.max((r.outline.angle_deg - angle).abs());
        w.size = w.size.max((r.outline.length_px - dist(ends[0], ends[1])).abs()).max((r.outline.width_px - dist(sides[0], sides[1])).abs());
        for hole in &model.holes {
            let Shape::Circle { center, radius } = hole else { continue };
            let c_px = image_of(&camera, &frame, model, center.x, center.y);
            let r_px = dist(c_px, image_of(&camera, &frame, model, center.x + radius, center.y));
            if !(4.0..=30.0).contains(&r_px) {
                continue;
            }
            let found = r.holes.iter().min_by(|a, b| dist(a.center_px, c_px).total_cmp(&dist(b.center_px, c_px))).unwrap();
            assert!(found.circular, "{}: hole at {center:?} not measured as a circle", model.name);
            w.hole_centre = w.hole_centre.max(dist(found.center_px, c_px));
            w.hole_radius = w.hole_radius.max((found.radius_px - r_px).abs());
        }
    }
    println!("offline on renders: centre {:.4} px, angle {:.4}°, size {:.4} px, hole centre {:.4} px, radius {:.4} px", w.centre, w.angle, w.size, w.hole_centre, w.hole_radius);
    w
}

#[test]
fn offline_outline_and_hole_radii_of_rendered_frames_match_the_projected_truth() {
    let w = offline_errors();
    assert!(w.centre <= 0.05, "outline centre error {} px", w.centre);
    assert!(w.angle <= 0.02, "angle error {}°", w.angle);
    assert!(w.size <= 0.1, "length/width error {} px", w.size);
    assert!(w.hole_radius <= 0.15, "hole radius error {} px", w.hole_radius);
}

/// Off-axis holes show their inner wall inside the top rim on the side away from the axis (a
/// 0.5–3.6 px crescent here); the centres must still be those of the top rims.
#[test]
fn offline_hole_centres_of_rendered_frames_within_a_tenth_of_a_pixel() {
    let w = offline_errors();
    assert!(w.hole_centre <= 0.1, "hole centre error {} px", w.hole_centre);
}

#[test]
fn online_locate_on_rendered_frames_finds_the_mark_point_and_angle() {
    locate_errors(&["frame-a", "frame-b", "frame-c"], 11, 3);
}

/// Frame-d: chamfered corners, and an antenna break and a slot 3 and 9 mm inside the bottom side,
/// which the coarse pyramid levels merge with it. With a fine search of ±1 px these placements
/// gave a pose on the upper corner at 12.82° and a mark out of view at −13.30°.
#[test]
fn online_locate_of_a_chamfered_outline() {
    locate_errors(&["frame-d"], 20, 10);
}

/// Asserts the online acceptance over `placements` random placements of each named frame model,
/// drawn from `seed`.
fn locate_errors(names: &[&str], seed: u64, placements: usize) {
    let scenario = scenario_with_all_frames();
    let spec = &scenario.spec;
    let renderer = Renderer::new(Antialiasing::from_settings(&spec.render)).unwrap();
    let meshes = CellMeshes::upload(&renderer, &scenario).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (offline_d, online_d) = (spec.cameras.offline.mm_per_px(), spec.cameras.online.mm_per_px());
    let (mut worst_mark, mut worst_theta) = (0.0f64, 0.0f64);
    for (k, model) in scenario.frames.iter().enumerate().filter(|(_, m)| names.contains(&m.name.as_str())) {
        // The template comes from an offline photo of the same model, as at a changeover.
        let camera = offline_camera(spec, model.thickness_m);
        let c = camera.pose_world_from_camera.translation.vector;
        let scene = Scene {
            instances: vec![
                Instance { mesh: meshes.stand, pose_world_from_model: pose(c.x, c.y, -0.02, 0.0), albedo: spec.light.belt_albedo },
                Instance { mesh: meshes.frames[k], pose_world_from_model: pose(c.x, c.y, 0.0, 0.01), albedo: spec.light.frame_albedo },
            ],
            light: RingLight::from_spec(&spec.light, &spec.cameras.offline),
        };
        let photo = renderer.render(&scene, &camera, &Sensor::from_spec(&spec.cameras.offline), false, &mut rng).unwrap().image;
        let template = Template::from_outline(&vision::analyze(&photo, &OfflineParams::default()).unwrap().outline, offline_d, online_d, 300.0).unwrap();

        let camera = online_camera(spec, model.thickness_m);
        let c = camera.pose_world_from_camera.translation.vector;
        let floor = (spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm) * 1e-3;
        for _ in 0..placements {
            let yaw = rng.random_range(-15.0f64..15.0).to_radians();
            let frame = pose(c.x + rng.random_range(-0.008..0.008), c.y + rng.random_range(-0.008..0.008), floor, yaw);
            let scene = Scene {
                instances: vec![
                    Instance { mesh: meshes.belt, pose_world_from_model: pose(c.x, c.y, -0.01, 0.0), albedo: spec.light.belt_albedo },
                    Instance { mesh: meshes.frames[k], pose_world_from_model: frame, albedo: spec.light.frame_albedo },
                ],
                light: RingLight::from_spec(&spec.light, &spec.cameras.online),
            };
            let img = renderer.render(&scene, &camera, &Sensor::from_spec(&spec.cameras.online), false, &mut rng).unwrap().image;
            let found = vision::locate(&img, &template, &LocateParams::default()).unwrap_or_else(|e| panic!("{} at {:.2}°: {e}", model.name, yaw.to_degrees()));
            // p4: the lower-right corner of the outline's rectangle in the image (+x, −y).
            let (lo, hi) = model.outline.bounding_box();
            let p4 = image_of(&camera, &frame, model, hi.x, lo.y);
            let ends = [image_of(&camera, &frame, model, lo.x, 0.0), image_of(&camera, &frame, model, hi.x, 0.0)];
            let theta = (ends[1][1] - ends[0][1]).atan2(ends[1][0] - ends[0][0]).to_degrees();
            worst_mark = worst_mark.max(dist(found.mark_px, p4));
            worst_theta = worst_theta.max((found.theta_deg - theta).abs());
        }
    }
    println!("online on renders: mark {worst_mark:.4} px, θ {worst_theta:.4}°");
    assert!(worst_mark <= 0.1, "mark point error {worst_mark} px");
    assert!(worst_theta <= 0.05, "θ error {worst_theta}°");
}
