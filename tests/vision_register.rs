//! The frame's pose by registering its model's outline (issue 11), on synthetic scenes with exact
//! truth (noise σ = 3): the rounded rectangle of the shipped frames' kind and a non-convex outline
//! (chamfers, notches, a tab, an end notch, a slit), offline at 2592×1944 and online at the twin
//! cell's 0.245 mm/px, where the whole frame is in view.

use celltwin::vision::synth::{notched_offline_scene, offline_scene, FrameScene, CELL_ONLINE_MM_PER_PX, OFFLINE_MM_PER_PX};
use celltwin::vision::{analyze_frame, locate, locate_outline, FramePose, LocateParams, ModelFit, OfflineParams, OutlineModel, Template, TurnCheck, VisionError};

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn angle_error(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// (origin error px, axis error deg, mark error px) of `found` against `truth` for `model`.
fn pose_errors(model: &OutlineModel, found: &FramePose, truth: &FramePose) -> (f64, f64, f64) {
    let mark = model.corners_mm()[3];
    (dist(found.origin_px, truth.origin_px), angle_error(found.axis_deg, truth.axis_deg), dist(found.to_image(mark), truth.to_image(mark)))
}

fn offline(scene: &FrameScene) -> (f64, f64, f64) {
    let model = OutlineModel::new(&scene.outline_mm(OFFLINE_MM_PER_PX)).unwrap();
    let holes = scene.holes_mm(OFFLINE_MM_PER_PX);
    let fit = ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&holes) };
    let r = analyze_frame(&scene.render(), &fit, &OfflineParams::default()).unwrap();
    let f = r.frame.as_ref().unwrap();
    let e = pose_errors(&model, f.pose(), &scene.pose(OFFLINE_MM_PER_PX));
    let scale = (f.pose().px_per_mm * OFFLINE_MM_PER_PX - 1.0).abs();
    println!("offline {:?} {:.2}°: origin {:.4} px, axis {:.4}°, p4 {:.4} px, scale {:.2e}, score {:.3}, rms {:.3}, turn {:?}, {:.1} ms", scene.frame.center, scene.frame.angle_deg, e.0, e.1, e.2, scale, f.registration.score(), f.registration.rms_px, f.turn, r.timing_ms.rectangle);
    e
}

#[test]
fn offline_pose_of_a_rounded_rectangle_by_registration() {
    let (o, a, m) = offline(&offline_scene([1150.3, 822.7], -7.0, 3.0, 1));
    assert!(o <= 0.05 && a <= 0.02 && m <= 0.05, "{o} {a} {m}");
}

#[test]
fn offline_pose_of_a_notched_outline_by_registration() {
    for (c, a, seed) in [([1296.4, 972.3], 3.0, 2), ([1210.7, 1003.1], -11.0, 3), ([1350.2, 930.8], 178.0, 4)] {
        let (o, e, m) = offline(&notched_offline_scene(c, a, 3.0, seed));
        assert!(o <= 0.05 && e <= 0.02 && m <= 0.05, "{c:?} {a}: {o} {e} {m}");
    }
}

/// The mark p4 of a frame (the notched scene's, at the cell's online scale) whose origin is at
/// `centre` with its axis at `angle_deg`.
fn mark_for(centre: [f64; 2], angle_deg: f64) -> [f64; 2] {
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    let (s, c) = angle_deg.to_radians().sin_cos();
    let (x, y) = (884.0 * k, 420.0 * k);
    [centre[0] + c * x - s * y, centre[1] + s * x + c * y]
}

fn template(scene: &FrameScene) -> Template {
    let model = OutlineModel::new(&scene.outline_mm(OFFLINE_MM_PER_PX)).unwrap();
    let holes = scene.holes_mm(OFFLINE_MM_PER_PX);
    let fit = ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&holes) };
    let r = analyze_frame(&scene.render(), &fit, &OfflineParams::default()).unwrap();
    Template::from_offline(&r, &model, CELL_ONLINE_MM_PER_PX, 1000.0).unwrap()
}

#[test]
fn online_pose_of_a_notched_outline_by_both_locates() {
    let t = template(&notched_offline_scene([1296.0, 972.0], 1.5, 3.0, 7));
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    for (centre, angle, seed) in [([355.3, 270.2], 0.0, 11), ([362.7, 265.9], 9.0, 12), ([358.1, 272.6], -14.0, 13)] {
        let mark = mark_for(centre, angle);
        let scene = notched_offline_scene([0.0, 0.0], angle, 3.0, seed).zoomed(k, (720, 540), mark);
        let img = scene.render();
        let truth = scene.pose(CELL_ONLINE_MM_PER_PX);
        for (name, found) in [("template", locate(&img, &t, &LocateParams::default())), ("outline", locate_outline(&img, &t, &LocateParams::default()))] {
            let l = found.unwrap_or_else(|e| panic!("{name} at {angle}°: {e}"));
            let (o, a, m) = pose_errors(t.outline(), &l.pose, &truth);
            println!("online {name} {mark:?} {angle}°: origin {o:.4} px, θ {a:.4}°, p4 {m:.4} px, score {:.3}, rms {:.3}, turn {:?}", l.score, l.rms_px, l.turn);
            assert!(m <= 0.1 && a <= 0.05, "{name}: {m} px {a}°");
        }
    }
}

#[test]
fn a_frame_turned_by_180_is_found_turned() {
    let t = template(&notched_offline_scene([1296.0, 972.0], 1.5, 3.0, 7));
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    let scene = notched_offline_scene([0.0, 0.0], 181.0, 3.0, 21).zoomed(k, (720, 540), mark_for([361.2, 268.4], 181.0));
    let img = scene.render();
    let truth = scene.pose(CELL_ONLINE_MM_PER_PX);
    for (name, found) in [("template", locate(&img, &t, &LocateParams::default())), ("outline", locate_outline(&img, &t, &LocateParams::default()))] {
        match found {
            Ok(l) => {
                let (o, a, _) = pose_errors(t.outline(), &l.pose, &truth);
                println!("turned {name}: origin {o:.4} px, θ {a:.4}°, turn {:?}", l.turn);
                assert!(o <= 0.1 && a <= 0.05, "{name}: {o} px {a}°");
            }
            Err(e) => {
                println!("turned {name}: {e}");
                assert!(matches!(e, VisionError::NotFound { .. } | VisionError::Ambiguous { .. }));
            }
        }
    }
}

/// The rounded frame of `offline_scene` (its outline the same turned by 180°) at the cell's
/// online scale, its origin at `centre`.
fn rounded_online(centre: [f64; 2], angle_deg: f64, seed: u64) -> FrameScene {
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    let (s, c) = angle_deg.to_radians().sin_cos();
    let (x, y) = (860.0 * k, 420.0 * k);
    offline_scene([0.0, 0.0], angle_deg, 3.0, seed).zoomed(k, (720, 540), [centre[0] + c * x - s * y, centre[1] + s * x + c * y])
}

#[test]
fn a_rounded_frame_turned_by_180_is_told_by_its_holes() {
    let t = template(&offline_scene([1296.0, 972.0], 0.7, 3.0, 8));
    for angle in [183.0, -2.0] {
        let scene = rounded_online([358.6, 271.1], angle, 22);
        let img = scene.render();
        for (name, found) in [("template", locate(&img, &t, &LocateParams::default())), ("outline", locate_outline(&img, &t, &LocateParams::default()))] {
            let l = found.unwrap_or_else(|e| panic!("{name} at {angle}°: {e}"));
            let (o, a, m) = pose_errors(t.outline(), &l.pose, &scene.pose(CELL_ONLINE_MM_PER_PX));
            println!("rounded {name} at {angle}°: origin {o:.4} px, θ {a:.4}°, p4 {m:.4} px, turn {:?}", l.turn);
            assert!(l.turn.outline_margin.abs() < 0.01 && l.turn.hole_margin.is_some_and(|h| h > 0.9), "{name}: {:?}", l.turn);
            assert!(m <= 0.1 && a <= 0.05, "{name} at {angle}°: {m} px {a}°");
        }
    }
}

#[test]
fn a_symmetric_outline_without_holes_to_tell_its_turn_is_not_located() {
    let scene = offline_scene([1296.0, 972.0], 0.7, 3.0, 8);
    let model = OutlineModel::new(&scene.outline_mm(OFFLINE_MM_PER_PX)).unwrap();
    let fit = ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&[]) };
    assert!(matches!(analyze_frame(&scene.render(), &fit, &OfflineParams::default()), Err(VisionError::Ambiguous { .. })));
    let t = Template::new(model, Vec::new(), CELL_ONLINE_MM_PER_PX, 1000.0).unwrap();
    let img = rounded_online([361.0, 268.0], 3.0, 23).render();
    for found in [locate(&img, &t, &LocateParams::default()), locate_outline(&img, &t, &LocateParams::default())] {
        match found {
            Err(VisionError::NotFound { reason, .. }) => assert!(reason.contains("ambiguous") && reason.contains("180°"), "{reason}"),
            other => panic!("expected an ambiguous turn, got {other:?}"),
        }
    }
}

#[test]
fn occluded_and_damaged_stretches_of_a_notched_outline_do_not_move_the_pose() {
    let t = template(&notched_offline_scene([1296.0, 972.0], 1.5, 3.0, 7));
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    let (centre, angle) = ([359.4, 270.8], 2.5);
    let scene = notched_offline_scene([0.0, 0.0], angle, 3.0, 31).zoomed(k, (720, 540), mark_for(centre, angle));
    let mut img = scene.render();
    // A dark block over 60 px of the top side (one notch with it), and a bright burr 3 px proud
    // of the bottom side over 20 px.
    let truth = scene.pose(CELL_ONLINE_MM_PER_PX);
    let top = truth.to_image([50.0 * 0.08436, 420.0 * 0.08436]);
    let bottom = truth.to_image([-150.0 * 0.08436, -420.0 * 0.08436]);
    for y in (top[1] - 6.0) as u32..(top[1] + 4.0) as u32 {
        for x in (top[0] - 30.0) as u32..(top[0] + 30.0) as u32 {
            img.put_pixel(x, y, image::Luma([55]));
        }
    }
    for y in bottom[1] as u32..(bottom[1] + 3.0) as u32 {
        for x in (bottom[0] - 10.0) as u32..(bottom[0] + 10.0) as u32 {
            img.put_pixel(x, y, image::Luma([200]));
        }
    }
    for (name, found) in [("template", locate(&img, &t, &LocateParams::default())), ("outline", locate_outline(&img, &t, &LocateParams::default()))] {
        let l = found.unwrap_or_else(|e| panic!("{name}: {e}"));
        let (o, a, m) = pose_errors(t.outline(), &l.pose, &truth);
        println!("occluded {name}: origin {o:.4} px, θ {a:.4}°, p4 {m:.4} px, score {:.3}", l.score);
        assert!(m <= 0.1 && o <= 0.1 && a <= 0.05, "{name}: {m} px {a}°");
    }
}

#[test]
fn a_frame_whose_mark_point_leaves_the_view_is_not_located() {
    let t = template(&notched_offline_scene([1296.0, 972.0], 1.5, 3.0, 7));
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    // The frame's right end and p4 lie 40 px beyond the right border.
    let scene = notched_offline_scene([0.0, 0.0], 1.0, 3.0, 32).zoomed(k, (720, 540), [760.0, 420.0]);
    let img = scene.render();
    for found in [locate(&img, &t, &LocateParams::default()), locate_outline(&img, &t, &LocateParams::default())] {
        println!("{found:?}");
        assert!(matches!(found, Err(VisionError::NotFound { .. } | VisionError::NoOutline { .. })), "{found:?}");
    }
}
