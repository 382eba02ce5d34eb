//! The vision library on the renderer's frames, scored against the analytic projection of the
//! true geometry (issue 4's acceptance on renders, issue 11's for non-convex outlines): the
//! offline measurement at 2592×1944 with sensor noise σ = 3 at random poses, and the online
//! locate at 720×540 over ±15°. The frame's pose is its model's origin and +x axis
//! (docs/frame-model.md); the rectangle figures are the model's bounding rectangle.
//!
//! The figures for the issue-11 acceptance (20 offline poses and 20 online placements per new
//! model, both locates) come from the ignored tests:
//! `cargo test --release --test vision_on_renders -- --ignored --nocapture`.

use celltwin::control::changeover::{drawing_holes_mm, outline_model};
use celltwin::geom::Shape;
use celltwin::render::{Antialiasing, Camera, CellMeshes, Instance, Renderer, RingLight, Scene, Sensor, offline_camera, online_camera};
use celltwin::scenario::{FrameModel, Scenario, resolve_frame, ASSETS_DIR};
use celltwin::vision::{self, LocateParams, ModelFit, OfflineParams, Template, TurnCheck};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SHIPPED: [&str; 4] = ["frame-a", "frame-b", "frame-c", "frame-d"];
const NON_CONVEX: [&str; 5] = ["frame-e", "frame-f", "frame-g", "frame-h", "frame-i"];

fn scenario_with(names: &[&str]) -> Scenario {
    let mut s = Scenario::default_embedded().unwrap();
    s.frames = names.iter().map(|n| FrameModel::load(&resolve_frame(n, std::path::Path::new(ASSETS_DIR))).unwrap()).collect();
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

fn angle_error(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// The true pose's reference points in the image: the origin, the direction of +x (degrees), the
/// bounding rectangle's centre, its length and width, and the mark point p4.
struct Truth {
    origin: [f64; 2],
    axis_deg: f64,
    centre: [f64; 2],
    length: f64,
    width: f64,
    mark: [f64; 2],
}

fn truth(camera: &Camera, frame: &Isometry3<f64>, model: &FrameModel) -> Truth {
    let (lo, hi) = model.outline.bounding_box();
    let at = |x: f64, y: f64| image_of(camera, frame, model, x, y);
    let (origin, x_end) = (at(0.0, 0.0), at(0.05, 0.0));
    let (cx, cy) = ((lo.x + hi.x) / 2.0, (lo.y + hi.y) / 2.0);
    Truth {
        origin,
        axis_deg: (x_end[1] - origin[1]).atan2(x_end[0] - origin[0]).to_degrees(),
        centre: at(cx, cy),
        length: dist(at(lo.x, cy), at(hi.x, cy)),
        width: dist(at(cx, lo.y), at(cx, hi.y)),
        mark: at(hi.x, lo.y),
    }
}

#[derive(Default)]
struct Worst {
    centre: f64,
    angle: f64,
    size: f64,
    origin: f64,
    mark: f64,
    hole_centre: f64,
    hole_radius: f64,
}

impl Worst {
    fn print(&self, what: &str) {
        println!(
            "{what}: origin {:.4} px, axis {:.4}°, mark {:.4} px, rectangle centre {:.4} px, size {:.4} px, hole centre {:.4} px, radius {:.4} px",
            self.origin, self.angle, self.mark, self.centre, self.size, self.hole_centre, self.hole_radius
        );
    }
}

/// The worst offline errors over `names` at `poses` random poses each: the rectangle fit of
/// `vision::analyze` when `by_model` is false (the shipped, rectangular frames only), else the
/// registration of the frame model's outline.
fn offline_errors(names: &[&str], poses: usize, seed: u64, by_model: bool) -> Worst {
    let scenario = scenario_with(names);
    let spec = &scenario.spec;
    let renderer = Renderer::new(Antialiasing::from_settings(&spec.render)).unwrap();
    let meshes = CellMeshes::upload(&renderer, &scenario).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = Worst::default();
    for (k, model) in scenario.frames.iter().enumerate() {
        let outline = outline_model(model).unwrap();
        let holes = drawing_holes_mm(model);
        for _ in 0..poses {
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
            let t = truth(&camera, &frame, model);
            let r = if by_model {
                let r = vision::analyze_frame(&img, &ModelFit { model: &outline, px_per_mm: None, turn: TurnCheck::Holes(&holes) }, &OfflineParams::default()).unwrap_or_else(|e| panic!("{}: {e}", model.name));
                let p = r.frame.as_ref().unwrap().pose();
                w.origin = w.origin.max(dist(p.origin_px, t.origin));
                w.mark = w.mark.max(dist(r.outline.corners_px[3], t.mark));
                r
            } else {
                vision::analyze(&img, &OfflineParams::default()).unwrap()
            };
            w.centre = w.centre.max(dist(r.outline.center_px, t.centre));
            w.angle = w.angle.max(angle_error(r.outline.angle_deg, t.axis_deg));
            w.size = w.size.max((r.outline.length_px - t.length).abs()).max((r.outline.width_px - t.width).abs());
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
    }
    w.print(&format!("offline on renders ({}, {} poses each, {})", names.join(" "), poses, if by_model { "model registered" } else { "rectangle fit" }));
    w
}

#[test]
fn offline_outline_and_hole_radii_of_rendered_frames_match_the_projected_truth() {
    for by_model in [false, true] {
        let w = offline_errors(&SHIPPED, 1, 4, by_model);
        assert!(w.centre <= 0.05, "outline centre error {} px", w.centre);
        assert!(w.angle <= 0.02, "angle error {}°", w.angle);
        assert!(w.size <= 0.1, "length/width error {} px", w.size);
        assert!(w.hole_radius <= 0.15, "hole radius error {} px", w.hole_radius);
        assert!(w.origin <= 0.05 && w.mark <= 0.05, "origin {} px, mark {} px", w.origin, w.mark);
    }
}

/// Off-axis holes show their inner wall inside the top rim on the side away from the axis (a
/// 0.5–3.6 px crescent here); the centres must still be those of the top rims.
#[test]
fn offline_hole_centres_of_rendered_frames_within_a_tenth_of_a_pixel() {
    let w = offline_errors(&SHIPPED, 1, 4, false);
    assert!(w.hole_centre <= 0.1, "hole centre error {} px", w.hole_centre);
}

/// Issue 11: notched sides, an end notch, a tab, antenna breaks and a near-symmetric outline,
/// registered offline: the pose within 0.05 px and 0.02°.
#[test]
fn offline_pose_of_rendered_non_convex_frames_by_registration() {
    let w = offline_errors(&NON_CONVEX, 1, 41, true);
    assert!(w.origin <= 0.05 && w.mark <= 0.05, "origin {} px, mark {} px", w.origin, w.mark);
    assert!(w.angle <= 0.02, "axis error {}°", w.angle);
    assert!(w.size <= 0.1 && w.centre <= 0.05, "rectangle size {} px, centre {} px", w.size, w.centre);
}

#[test]
#[ignore = "issue-11 figures: 20 offline poses per new frame model; run with --release --ignored --nocapture"]
fn offline_pose_of_non_convex_frames_over_random_poses() {
    for name in NON_CONVEX {
        let w = offline_errors(&[name], 20, 4100, true);
        assert!(w.origin <= 0.05 && w.mark <= 0.05 && w.angle <= 0.02, "{name}");
    }
}

#[test]
fn online_locate_on_rendered_frames_finds_the_mark_point_and_angle() {
    locate_errors(&["frame-a", "frame-b", "frame-c"], 11, 3, Method::Template);
}

/// Frame-d: chamfered corners, and an antenna break and a slot 3 and 9 mm inside the bottom side,
/// which the coarse pyramid levels merge with it. With a fine search of ±1 px these placements
/// gave a pose on the upper corner at 12.82° and a mark out of view at −13.30°.
#[test]
fn online_locate_of_a_chamfered_outline() {
    locate_errors(&["frame-d"], 20, 10, Method::Template);
}

#[test]
fn online_outline_locate_on_rendered_frames() {
    locate_errors(&SHIPPED, 12, 2, Method::Outline);
}

/// Issue 11 online: each new model at a few placements by both locates.
#[test]
fn online_locate_of_rendered_non_convex_frames() {
    locate_errors(&NON_CONVEX, 42, 2, Method::Template);
    locate_errors(&NON_CONVEX, 43, 2, Method::Outline);
}

#[test]
#[ignore = "issue-11 figures: 20 online placements per new frame model and locate; run with --release --ignored --nocapture"]
fn online_locate_of_non_convex_frames_over_random_placements() {
    for name in NON_CONVEX {
        for method in [Method::Template, Method::Outline] {
            locate_errors(&[name], 4200, 20, method);
        }
    }
}

#[derive(Debug, Clone, Copy)]
enum Method {
    Template,
    Outline,
}

/// Asserts the online acceptance over `placements` random placements of each named frame model,
/// drawn from `seed`, located by `method`.
fn locate_errors(names: &[&str], seed: u64, placements: usize, method: Method) {
    let scenario = scenario_with(names);
    let spec = &scenario.spec;
    let renderer = Renderer::new(Antialiasing::from_settings(&spec.render)).unwrap();
    let meshes = CellMeshes::upload(&renderer, &scenario).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let online_d = spec.cameras.online.mm_per_px();
    let (mut worst_mark, mut worst_theta, mut worst_origin) = (0.0f64, 0.0f64, 0.0f64);
    for (k, model) in scenario.frames.iter().enumerate() {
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
        let outline = outline_model(model).unwrap();
        let holes = drawing_holes_mm(model);
        let offline = vision::analyze_frame(&photo, &ModelFit { model: &outline, px_per_mm: None, turn: TurnCheck::Holes(&holes) }, &OfflineParams::default()).unwrap();
        let template = Template::from_offline(&offline, &outline, online_d, 1000.0).unwrap();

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
            let found = match method {
                Method::Template => vision::locate(&img, &template, &LocateParams::default()),
                Method::Outline => vision::locate_outline(&img, &template, &LocateParams::default()),
            }
            .unwrap_or_else(|e| panic!("{} at {:.2}° ({method:?}): {e}", model.name, yaw.to_degrees()));
            let t = truth(&camera, &frame, model);
            worst_mark = worst_mark.max(dist(found.mark_px, t.mark));
            worst_origin = worst_origin.max(dist(found.pose.origin_px, t.origin));
            worst_theta = worst_theta.max(angle_error(found.theta_deg, t.axis_deg));
        }
    }
    println!("online on renders ({}, {placements} placements each, {method:?}): mark {worst_mark:.4} px, origin {worst_origin:.4} px, θ {worst_theta:.4}°", names.join(" "));
    assert!(worst_mark <= 0.1 && worst_origin <= 0.1, "mark point error {worst_mark} px, origin {worst_origin} px");
    assert!(worst_theta <= 0.05, "θ error {worst_theta}°");
}
