//! Online location on synthetic 720×540 scenes with exact truth (noise σ = 3), with a template
//! built from the offline analysis of the same frame model.

use std::sync::OnceLock;

use celltwin::vision::synth::{offline_scene, online_scene, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX};
use celltwin::vision::{analyze_frame, locate, LocateParams, ModelFit, OfflineParams, OutlineModel, Template, TurnCheck, VisionError};
use image::GrayImage;

fn template() -> &'static Template {
    static T: OnceLock<Template> = OnceLock::new();
    T.get_or_init(|| {
        let scene = offline_scene([1296.0, 972.0], -4.0, 3.0, 77);
        let model = OutlineModel::new(&scene.outline_mm(OFFLINE_MM_PER_PX)).unwrap();
        let holes = scene.holes_mm(OFFLINE_MM_PER_PX);
        let offline = analyze_frame(&scene.render(), &ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&holes) }, &OfflineParams::default()).unwrap();
        Template::from_offline(&offline, &model, ONLINE_MM_PER_PX, 900.0).unwrap()
    })
}

/// (mark error px, θ error deg) at one placement.
fn errors(mark: [f64; 2], angle_deg: f64, seed: u64) -> (f64, f64) {
    let scene = online_scene(mark, angle_deg, 3.0, seed);
    let found = locate(&scene.render(), template(), &LocateParams::default()).expect("frame found");
    let err = (found.mark_px[0] - mark[0]).hypot(found.mark_px[1] - mark[1]);
    println!("mark {mark:?} θ {angle_deg}: found {:?} θ {:.4}, score {:.3}, hausdorff {:.2} px", found.mark_px, found.theta_deg, found.score, found.hausdorff_px);
    (err, (found.theta_deg - angle_deg).abs())
}

#[test]
fn mark_and_angle_within_acceptance_at_the_rotation_limits() {
    for (mark, angle, seed) in [([500.3, 380.7], 15.0, 1), ([430.6, 330.2], -15.0, 2), ([560.1, 410.9], 0.0, 3)] {
        let (e, a) = errors(mark, angle, seed);
        assert!(e <= 0.1, "mark error {e} px");
        assert!(a <= 0.05, "angle error {a}°");
    }
}

#[test]
#[ignore = "accuracy sweep; run with --ignored --nocapture for the figures"]
fn accuracy_over_random_placements() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(99);
    let (mut worst_mark, mut worst_angle) = (0.0f64, 0.0f64);
    for k in 0..30 {
        let mark = [rng.random_range(250.0..680.0), rng.random_range(220.0..500.0)];
        let (e, a) = errors(mark, rng.random_range(-15.0..15.0), 1000 + k);
        worst_mark = worst_mark.max(e);
        worst_angle = worst_angle.max(a);
    }
    println!("worst over 30 placements: mark {worst_mark:.4} px, θ {worst_angle:.4}°");
    assert!(worst_mark <= 0.1 && worst_angle <= 0.05);
}

#[test]
fn frame_out_of_view_is_not_found() {
    // The corner lies 200 px beyond the right border: only a strip of the bottom side would show.
    let scene = online_scene([920.0, 300.0], 5.0, 3.0, 4);
    assert!(matches!(locate(&scene.render(), template(), &LocateParams::default()), Err(VisionError::NotFound { .. })));
    let empty = GrayImage::from_pixel(720, 540, image::Luma([60]));
    assert!(matches!(locate(&empty, template(), &LocateParams::default()), Err(VisionError::NotFound { .. })));
}

#[test]
fn template_round_trips_through_json_and_bad_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.json");
    template().save(&path).unwrap();
    let loaded = Template::load(&path).unwrap();
    assert_eq!(loaded.points().len(), template().points().len());
    assert_eq!(loaded.holes_mm().len(), template().holes_mm().len());
    // serde_json parses floats to within an ulp or so, not always bit-exact.
    let worst = loaded.points().iter().zip(template().points()).map(|(a, b)| (a[0] - b[0]).abs().max((a[1] - b[1]).abs())).fold(0.0, f64::max);
    assert!(worst < 1e-9);
    std::fs::write(&path, "{\"mm_per_px\": 0.04").unwrap();
    assert!(matches!(Template::load(&path), Err(VisionError::BadTemplate { .. })));
}

#[test]
fn clutter_beside_the_frame_does_not_move_the_mark() {
    // A bright block with its own right-angle corners sits below-right of the frame corner.
    let (mark, angle) = ([400.4, 300.3], -6.0);
    let mut img = online_scene(mark, angle, 3.0, 12).render();
    for y in 420..520 {
        for x in 520..700 {
            img.put_pixel(x, y, image::Luma([195]));
        }
    }
    let found = locate(&img, template(), &LocateParams::default()).expect("frame found");
    assert!((found.mark_px[0] - mark[0]).hypot(found.mark_px[1] - mark[1]) <= 0.1, "{found:?}");
    assert!((found.theta_deg - angle).abs() <= 0.05);
}

#[test]
fn corner_at_the_edge_of_view_is_located_accurately_or_not_at_all() {
    // Placements where one or both straight sides at p4 leave the image after a few pixels: a
    // short side may not tilt the corner, so each is either within acceptance or NotFound.
    for (mark, angle) in [([200.0, 200.0], 5.0), ([175.0, 180.0], -10.0), ([705.0, 530.0], 12.0), ([715.0, 300.0], -14.0), ([400.0, 535.0], 3.0), ([300.0, 170.0], 15.0)] {
        let scene = online_scene(mark, angle, 3.0, 50);
        match locate(&scene.render(), template(), &LocateParams::default()) {
            Ok(f) => {
                let err = (f.mark_px[0] - mark[0]).hypot(f.mark_px[1] - mark[1]);
                println!("{mark:?} {angle}°: {err:.4} px, dθ {:.4}°", f.theta_deg - angle);
                assert!(err <= 0.1 && (f.theta_deg - angle).abs() <= 0.05, "{mark:?} {angle}°: {err} px, θ {}", f.theta_deg);
            }
            Err(e) => {
                println!("{mark:?} {angle}°: {e}");
                assert!(matches!(e, VisionError::NotFound { .. }), "{e}");
            }
        }
    }
}

#[test]
fn occluded_stretch_of_a_side_does_not_move_the_mark() {
    // A dark block hides 80 px of the bottom side, halfway along its visible part.
    let (mark, angle) = ([560.2, 380.4], 4.0);
    let mut img = online_scene(mark, angle, 3.0, 13).render();
    for y in 330..420 {
        for x in 200..280 {
            img.put_pixel(x, y, image::Luma([50]));
        }
    }
    let found = locate(&img, template(), &LocateParams::default()).expect("frame found");
    let err = (found.mark_px[0] - mark[0]).hypot(found.mark_px[1] - mark[1]);
    assert!(err <= 0.1 && (found.theta_deg - angle).abs() <= 0.05, "{err} px, θ {}", found.theta_deg);
}
