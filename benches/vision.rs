//! Criterion benches of the vision pipeline, single thread: the offline measurement on a
//! 2592×1944 frame (the rectangle fit of a part without a model, and the registration of a frame
//! model's outline, convex and not) and the online location on a 720×540 frame (the corner view
//! at 0.04 mm/px, and the whole frame at the twin cell's 0.245 mm/px by the template's search
//! and by the segmented outline); synthetic scenes, noise σ = 3; the checkerboard corners (9 × 6,
//! sub-pixel) on a 2592×1944 image.

use celltwin::vision::checkerboard::{find_checkerboard, Checkerboard};
use celltwin::vision::synth::{checkerboard_image, notched_offline_scene, offline_scene, online_scene, FrameScene, CELL_ONLINE_MM_PER_PX, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX};
use celltwin::vision::{analyze, analyze_frame, locate, locate_outline, LocateParams, ModelFit, OfflineParams, OutlineModel, Template, TurnCheck};
use criterion::{criterion_group, criterion_main, Criterion};

fn model_of(scene: &FrameScene) -> (OutlineModel, Vec<celltwin::geom::Polygon>) {
    (OutlineModel::new(&scene.outline_mm(OFFLINE_MM_PER_PX)).unwrap(), scene.holes_mm(OFFLINE_MM_PER_PX))
}

fn offline_pipeline(c: &mut Criterion) {
    let params = OfflineParams::default();
    let scene = offline_scene([1150.3, 822.7], -7.0, 3.0, 1);
    let img = scene.render();
    c.bench_function("offline_analyze_2592x1944", |b| b.iter(|| analyze(std::hint::black_box(&img), &params).unwrap()));
    for (name, scene) in [("offline_analyze_frame_2592x1944", scene), ("offline_analyze_frame_notched_2592x1944", notched_offline_scene([1210.7, 1003.1], -11.0, 3.0, 3))] {
        let img = scene.render();
        let (model, holes) = model_of(&scene);
        let fit = ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&holes) };
        c.bench_function(name, |b| b.iter(|| analyze_frame(std::hint::black_box(&img), &fit, &params).unwrap()));
    }
}

fn template_of(scene: &FrameScene, online_mm_per_px: f64, extent_px: f64) -> Template {
    let (model, holes) = model_of(scene);
    let fit = ModelFit { model: &model, px_per_mm: None, turn: TurnCheck::Holes(&holes) };
    let offline = analyze_frame(&scene.render(), &fit, &OfflineParams::default()).unwrap();
    Template::from_offline(&offline, &model, online_mm_per_px, extent_px).unwrap()
}

fn online_locate(c: &mut Criterion) {
    let params = LocateParams::default();
    let template = template_of(&offline_scene([1296.0, 972.0], -4.0, 3.0, 77), ONLINE_MM_PER_PX, 900.0);
    let img = online_scene([500.3, 380.7], 8.0, 3.0, 5).render();
    c.bench_function("online_locate_720x540", |b| b.iter(|| locate(std::hint::black_box(&img), &template, &params).unwrap()));
    let k = OFFLINE_MM_PER_PX / CELL_ONLINE_MM_PER_PX;
    let template = template_of(&notched_offline_scene([1296.0, 972.0], 1.5, 3.0, 7), CELL_ONLINE_MM_PER_PX, 1000.0);
    let scene = notched_offline_scene([0.0, 0.0], 8.0, 3.0, 5);
    let corner = scene.zoomed(k, (720, 540), [0.0, 0.0]).frame.center;
    let img = scene.zoomed(k, (720, 540), [361.3 - corner[0], 268.7 - corner[1]]).render();
    c.bench_function("online_locate_cell_notched_720x540", |b| b.iter(|| locate(std::hint::black_box(&img), &template, &params).unwrap()));
    c.bench_function("online_locate_outline_cell_notched_720x540", |b| b.iter(|| locate_outline(std::hint::black_box(&img), &template, &params).unwrap()));
}

fn checkerboard_corners(c: &mut Criterion) {
    let img = checkerboard_image((10, 7), 190.0, [346.3, 312.8], (2592, 1944));
    let board = Checkerboard { nx: 9, ny: 6 };
    c.bench_function("checkerboard_9x6_2592x1944", |b| b.iter(|| find_checkerboard(std::hint::black_box(&img), &board).unwrap()));
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = offline_pipeline, online_locate, checkerboard_corners
}
criterion_main!(benches);
