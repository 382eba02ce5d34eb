//! Offline measurement on synthetic 2592×1944 scenes with exact truth (noise σ = 3).

use celltwin::vision::synth::{offline_scene, FrameScene};
use celltwin::vision::{analyze, OfflineParams, VisionError};
use image::GrayImage;

/// Worst errors of one analysis against its scene's truth.
struct Errors {
    center: f64,
    angle_deg: f64,
    sides: f64,
    corners: f64,
    hole_center: f64,
    hole_radius: f64,
}

fn measure(scene: &FrameScene) -> Errors {
    let img = scene.render();
    let result = analyze(&img, &OfflineParams::default()).expect("outline found");
    let o = &result.outline;
    let t = scene.frame;
    let mut angle = o.angle_deg - t.angle_deg;
    angle = (angle + 90.0).rem_euclid(180.0) - 90.0;
    let truth_corners = t.corners();
    let corners = o.corners_px.iter().zip(&truth_corners).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).fold(0.0, f64::max);
    let (mut hole_center, mut hole_radius) = (0.0f64, 0.0f64);
    for (c, r) in scene.circle_truth() {
        let h = result
            .holes
            .iter()
            .filter(|h| h.circular)
            .min_by(|a, b| dist(a.center_px, c).total_cmp(&dist(b.center_px, c)))
            .expect("a circular hole");
        assert!(dist(h.center_px, c) < 2.0, "hole at {c:?} r {r} not found");
        hole_center = hole_center.max(dist(h.center_px, c));
        hole_radius = hole_radius.max((h.radius_px - r).abs());
    }
    Errors {
        center: dist(o.center_px, t.center),
        angle_deg: angle.abs(),
        sides: (o.length_px - t.length).abs().max((o.width_px - t.width).abs()),
        corners,
        hole_center,
        hole_radius,
    }
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn assert_within_acceptance(scene: &FrameScene) {
    let e = measure(scene);
    println!(
        "pose {:?} {:.2}°: centre {:.4} px, angle {:.4}°, sides {:.4} px, corners {:.4} px, hole centre {:.4} px, radius {:.4} px",
        scene.frame.center, scene.frame.angle_deg, e.center, e.angle_deg, e.sides, e.corners, e.hole_center, e.hole_radius
    );
    assert!(e.center <= 0.05, "centre error {}", e.center);
    assert!(e.angle_deg <= 0.02, "angle error {}", e.angle_deg);
    assert!(e.sides <= 0.1, "side error {}", e.sides);
    assert!(e.hole_center <= 0.1, "hole centre error {}", e.hole_center);
    assert!(e.hole_radius <= 0.15, "hole radius error {}", e.hole_radius);
}

#[test]
fn outline_and_holes_within_acceptance_at_a_tilted_pose() {
    assert_within_acceptance(&offline_scene([1150.3, 822.7], -7.0, 3.0, 1));
}

#[test]
fn outline_and_holes_within_acceptance_when_axis_aligned() {
    // Axis-aligned sides put every edge pixel at the same sub-pixel phase: guards phase bias.
    // The edges sit at multiples of 1/8 px, where 8×8 supersampling renders the coverage exactly.
    assert_within_acceptance(&offline_scene([1296.25, 971.625], 0.0, 3.0, 2));
}

#[test]
#[ignore = "accuracy sweep over random poses; run with --ignored --nocapture for the figures"]
fn accuracy_over_random_poses() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let mut worst = [0.0f64; 6];
    for k in 0..20 {
        let scene = offline_scene(
            [rng.random_range(1100.0..1500.0), rng.random_range(850.0..1100.0)],
            rng.random_range(-30.0..30.0),
            3.0,
            100 + k,
        );
        let e = measure(&scene);
        for (w, v) in worst.iter_mut().zip([e.center, e.angle_deg, e.sides, e.corners, e.hole_center, e.hole_radius]) {
            *w = w.max(v);
        }
    }
    println!("worst over 20 poses: centre {:.4} px, angle {:.4}°, sides {:.4} px, corners {:.4} px, hole centre {:.4} px, hole radius {:.4} px",
        worst[0], worst[1], worst[2], worst[3], worst[4], worst[5]);
    assert!(worst[0] <= 0.05 && worst[1] <= 0.02 && worst[2] <= 0.1 && worst[4] <= 0.1 && worst[5] <= 0.15);
}

#[test]
fn slots_and_windows_are_reported_as_non_circular_polygons_with_exact_area() {
    let scene = offline_scene([1300.0, 950.0], 12.0, 3.0, 3);
    let result = analyze(&scene.render(), &OfflineParams::default()).unwrap();
    let non_circular: Vec<_> = result.holes.iter().filter(|h| !h.circular).collect();
    assert_eq!(non_circular.len(), 3, "two slots and one window");
    // The window is 120 × 240 px: its sub-pixel polygon area is exact to a fraction of a percent.
    let window = non_circular.iter().max_by(|a, b| a.area_px2.total_cmp(&b.area_px2)).unwrap();
    assert!((window.area_px2 - 120.0 * 240.0).abs() < 0.002 * 120.0 * 240.0, "{}", window.area_px2);
    let slot_area = 300.0 * 20.0 + std::f64::consts::PI * 100.0;
    assert!(non_circular.iter().any(|h| (h.area_px2 - slot_area).abs() < 0.005 * slot_area));
}

#[test]
fn no_frame_gives_no_outline_instead_of_a_panic() {
    let flat = GrayImage::from_pixel(640, 480, image::Luma([70]));
    assert!(matches!(analyze(&flat, &OfflineParams::default()), Err(VisionError::NoOutline { .. })));
    let tiny = GrayImage::new(3, 3);
    assert!(matches!(analyze(&tiny, &OfflineParams::default()), Err(VisionError::ImageTooSmall { .. })));
}

#[test]
fn frame_cut_by_the_image_border_is_not_measured() {
    let scene = offline_scene([300.0, 900.0], 3.0, 3.0, 4);
    assert!(matches!(analyze(&scene.render(), &OfflineParams::default()), Err(VisionError::NoOutline { .. })));
}

#[test]
fn steep_and_diagonal_poses_keep_the_long_side_angle() {
    // 45° puts both side families on diagonal pixel scans; -80° makes the long side nearly
    // vertical, so the angle must stay the long side's and wrap correctly.
    for (angle, seed) in [(45.0, 5), (-80.0, 6)] {
        assert_within_acceptance(&offline_scene([1296.4, 972.3], angle, 3.0, seed));
    }
}

#[test]
fn random_images_give_results_or_errors_never_panics() {
    use celltwin::geom::{P2, Polygon};
    use celltwin::vision::{locate, locate_outline, LocateParams, OutlineModel, Template};
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
    let square = Polygon::new(vec![P2::new(-2.0, -1.0), P2::new(2.0, -1.0), P2::new(2.0, 1.0), P2::new(-2.0, 1.0)]);
    let hole = Polygon::new(vec![P2::new(0.5, -0.3), P2::new(1.2, -0.3), P2::new(1.2, 0.3), P2::new(0.5, 0.3)]);
    let template = Template::new(OutlineModel::new(&square).unwrap(), vec![hole], 0.04, 300.0).unwrap();
    for _ in 0..300 {
        let (w, h) = (rng.random_range(1..200u32), rng.random_range(1..150u32));
        let blocks: Vec<(u32, u32, u32, u32, u8)> = (0..rng.random_range(0..6))
            .map(|_| (rng.random_range(0..w), rng.random_range(0..h), rng.random_range(1..80), rng.random_range(1..60), rng.random()))
            .collect();
        let img = GrayImage::from_fn(w, h, |x, y| {
            let mut v: u8 = rng.random_range(30..60);
            for &(bx, by, bw, bh, level) in &blocks {
                if x >= bx && x < bx + bw && y >= by && y < by + bh {
                    v = level;
                }
            }
            image::Luma([v])
        });
        let _ = analyze(&img, &OfflineParams::default());
        let _ = locate(&img, &template, &LocateParams::default());
        let _ = locate_outline(&img, &template, &LocateParams::default());
    }
}
