//! Criterion benches of the vision pipeline, single thread: the offline measurement on a
//! 2592×1944 frame and the online location on a 720×540 frame (synthetic scenes, noise σ = 3);
//! the checkerboard corners (9 × 6, sub-pixel) on a 2592×1944 image.

use celltwin::vision::checkerboard::{find_checkerboard, Checkerboard};
use celltwin::vision::synth::{checkerboard_image, offline_scene, online_scene, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX};
use celltwin::vision::{analyze, locate, LocateParams, OfflineParams, Template};
use criterion::{criterion_group, criterion_main, Criterion};

fn offline_pipeline(c: &mut Criterion) {
    let img = offline_scene([1150.3, 822.7], -7.0, 3.0, 1).render();
    let params = OfflineParams::default();
    c.bench_function("offline_analyze_2592x1944", |b| b.iter(|| analyze(std::hint::black_box(&img), &params).unwrap()));
}

fn online_locate(c: &mut Criterion) {
    let offline = analyze(&offline_scene([1296.0, 972.0], -4.0, 3.0, 77).render(), &OfflineParams::default()).unwrap();
    let template = Template::from_outline(&offline.outline, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX, 900.0).unwrap();
    let img = online_scene([500.3, 380.7], 8.0, 3.0, 5).render();
    let params = LocateParams::default();
    c.bench_function("online_locate_720x540", |b| b.iter(|| locate(std::hint::black_box(&img), &template, &params).unwrap()));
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
