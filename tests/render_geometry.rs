//! Geometry acceptance: a frame model rendered at a known pose, without noise; the outline's four
//! virtual corners located from its straight edges (sub-pixel) must match the analytic pinhole
//! projection of the true top-face corners within 0.1 px at 2592×1944 and at 720×540, and the
//! depth on the top face must be within 0.5 mm.

use celltwin::geom::Shape;
use celltwin::render::{Antialiasing, Camera, Frame, Instance, Intrinsics, Mesh, Renderer, RingLight, Scene};
use celltwin::scenario::{CameraSpec, FrameModel, Scenario};
use image::GrayImage;
use nalgebra::{Isometry3, Point3, Vector3};

/// Half-width of the window across an edge in which coverage is summed, px.
const WINDOW_PX: i64 = 6;

struct Setup {
    camera: Camera,
    frame_pose: Isometry3<f64>,
    frame: Frame,
}

/// The frame lying on a dark stand (top at z = 0) under a camera looking straight down at its
/// working distance from the frame's top face; the frame rotated 3° and slightly off-centre.
fn render_frame(renderer: &Renderer, model: &FrameModel, spec: &CameraSpec) -> Setup {
    let t = model.thickness_m;
    let camera = Camera::looking_down(Intrinsics::from_spec(spec), Vector3::new(0.0, 0.0, t + spec.working_distance_mm * 1e-3), 0.0);
    let frame_pose = Isometry3::new(Vector3::new(0.37e-3, -0.21e-3, 0.0), Vector3::z() * 3f64.to_radians());
    let frame_mesh = renderer.upload(&Mesh::frame(model).unwrap()).unwrap();
    let stand = renderer.upload(&Mesh::cuboid([0.4, 0.3, 0.02]).unwrap()).unwrap();
    let scene = Scene {
        instances: vec![
            Instance { mesh: stand, pose_world_from_model: Isometry3::translation(0.0, 0.0, -0.02), albedo: 0.12 },
            Instance { mesh: frame_mesh, pose_world_from_model: frame_pose, albedo: 0.8 },
        ],
        light: RingLight { intensity: 1.0, radius_m: 0.037, ambient: 0.05, working_distance_m: spec.working_distance_mm * 1e-3 },
    };
    let frame = renderer.render_ideal(&scene, &camera, 1.0, true).expect("render");
    Setup { camera, frame_pose, frame }
}

/// A line `a·u + b·v = c` fitted to edge points.
#[derive(Debug, Clone, Copy)]
struct Line {
    a: f64,
    b: f64,
    c: f64,
}

fn intersect(l: Line, m: Line) -> [f64; 2] {
    let det = l.a * m.b - l.b * m.a;
    [(l.c * m.b - l.b * m.c) / det, (l.a * m.c - l.c * m.a) / det]
}

/// Locate the straight edge between the image points `p` and `q` (its approximate ends) with
/// sub-pixel precision: in each column (or row, for steep edges) across it, the edge position is
/// the window start plus the summed, normalised coverage, which is exact for area-coverage
/// anti-aliasing of a straight edge. Returns the least-squares line through those positions.
fn fit_edge(image: &GrayImage, p: [f64; 2], q: [f64; 2]) -> Line {
    let steep = (q[1] - p[1]).abs() > (q[0] - p[0]).abs();
    // Work in (s, t) = (along, across) image axes.
    let (ps, pt, qs, qt) = if steep { (p[1], p[0], q[1], q[0]) } else { (p[0], p[1], q[0], q[1]) };
    let at = |s: i64, t: i64| -> f64 {
        let (u, v) = if steep { (t, s) } else { (s, t) };
        image.get_pixel(u as u32, v as u32).0[0] as f64
    };
    let (s0, s1) = (ps.min(qs).ceil() as i64, ps.max(qs).floor() as i64);
    let (mut n, mut ss, mut st, mut sss, mut sst) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for s in s0..=s1 {
        let guess = pt + (qt - pt) * (s as f64 - ps) / (qs - ps);
        let (t0, t1) = (guess.round() as i64 - WINDOW_PX, guess.round() as i64 + WINDOW_PX);
        let (first, last) = ((at(s, t0) + at(s, t0 + 1)) / 2.0, (at(s, t1) + at(s, t1 - 1)) / 2.0);
        let coverage: f64 = (t0..=t1).map(|t| (at(s, t) - last) / (first - last)).sum();
        let edge = t0 as f64 - 0.5 + coverage;
        n += 1.0;
        ss += s as f64;
        st += edge;
        sss += (s * s) as f64;
        sst += s as f64 * edge;
    }
    // t = α + β s
    let beta = (n * sst - ss * st) / (n * sss - ss * ss);
    let alpha = (st - beta * ss) / n;
    if steep { Line { a: 1.0, b: -beta, c: alpha } } else { Line { a: -beta, b: 1.0, c: alpha } }
}

/// Errors (px) between the located and the projected virtual corners of the outline.
fn corner_errors(model: &FrameModel, setup: &Setup) -> Vec<f64> {
    let Shape::Rect { size: [l, w], corner_radius: r, .. } = model.outline else { panic!("frame-a's outline is a rounded rectangle") };
    let (hl, hw, t) = (l / 2.0, w / 2.0, model.thickness_m);
    let world = |x: f64, y: f64| setup.frame_pose * Point3::new(x, y, t);
    let px = |x: f64, y: f64| setup.camera.project(&world(x, y)).unwrap();
    // The straight part of each side, kept clear of the corner arcs.
    let (ml, mw) = (hl - r - 1e-3, hw - r - 1e-3);
    let sides = [
        (px(-ml, hw), px(ml, hw)),
        (px(hl, -mw), px(hl, mw)),
        (px(-ml, -hw), px(ml, -hw)),
        (px(-hl, -mw), px(-hl, mw)),
    ];
    let lines: Vec<Line> = sides.iter().map(|&(p, q)| fit_edge(&setup.frame.image, p, q)).collect();
    let corners = [(-hl, hw), (hl, hw), (hl, -hw), (-hl, -hw)];
    corners
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| {
            let found = intersect(lines[(i + 3) % 4], lines[i]);
            let truth = px(x, y);
            ((found[0] - truth[0]).powi(2) + (found[1] - truth[1]).powi(2)).sqrt()
        })
        .collect()
}

/// Largest |depth − working distance| over pixels on the frame's top face, m.
fn top_face_depth_error(model: &FrameModel, setup: &Setup, working_distance_m: f64) -> f64 {
    let depth = setup.frame.depth.as_ref().expect("depth was asked for");
    [(0.0, 0.025), (-0.05, -0.01), (0.06, -0.03), (-0.01, 0.0)]
        .iter()
        .map(|&(x, y)| {
            assert!(model.is_material(celltwin::geom::P2::new(x, y)));
            let [u, v] = setup.camera.project(&(setup.frame_pose * Point3::new(x, y, model.thickness_m))).unwrap();
            (depth.get_pixel(u.round() as u32, v.round() as u32).0[0] as f64 - working_distance_m).abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn outline_corners_match_the_pinhole_projection_and_top_face_depth_is_exact() {
    let scenario = Scenario::default_embedded().unwrap();
    let model = &scenario.frames[0];
    let renderer = Renderer::new(Antialiasing::from_settings(&scenario.spec.render)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    for spec in [&scenario.spec.cameras.offline, &scenario.spec.cameras.online] {
        let setup = render_frame(&renderer, model, spec);
        let errors = corner_errors(model, &setup);
        let depth_error = top_face_depth_error(model, &setup, spec.working_distance_mm * 1e-3);
        let [w, h] = spec.resolution_px;
        println!("{w}×{h} on {}: corner errors {errors:.4?} px, depth error {:.4} mm", renderer.adapter_description(), depth_error * 1e3);
        assert!(errors.iter().all(|&e| e < 0.1), "{w}×{h}: corner errors {errors:?} px");
        assert!(depth_error < 0.5e-3, "{w}×{h}: depth error {depth_error} m");
    }
}
