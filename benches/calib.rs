//! Calibration timings: the nine-point fit on Table 9 and the full hand-eye solve (15 stations,
//! 54 corners each: target poses, Park–Martin, refinement), and the closed form alone; Zhang's
//! calibration (12 views of 54 corners, k1 k2 p1 p2) and a stereo pair (12 view pairs).

use celltwin::calib::{calibrate_stereo, calibrate_zhang, CameraModel, LensTerms, calibrate_hand_eye, fit_nine_point, park_martin, read_pairs_csv, HandEyeNoise, HandEyeStation, OutlierRule, PinholeIntrinsics};
use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use std::hint::black_box;
use std::path::Path;

const K: PinholeIntrinsics = PinholeIntrinsics { fx_px: 910.0, fy_px: 910.0, cx_px: 640.0, cy_px: 360.0 };

fn board() -> Vec<Point2<f64>> {
    (0..6).flat_map(|r| (0..9).map(move |c| Point2::new((c as f64 - 4.0) * 0.025, (r as f64 - 2.5) * 0.025))).collect()
}

/// Noise-free stations on a deterministic spiral of views (noise does not change the work done).
fn stations(n: usize) -> (Vec<HandEyeStation>, Vec<Isometry3<f64>>) {
    let x = Isometry3::from_parts(Translation3::new(0.06, -0.012, 0.04), UnitQuaternion::from_euler_angles(0.02, -0.03, 1.57));
    let target = Isometry3::from_parts(Translation3::new(0.45, 0.10, 0.02), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3));
    let look_down = Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.4), UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0));
    let mut out = Vec::new();
    let mut views = Vec::new();
    for i in 0..n {
        let a = i as f64 * 2.4;
        let tilt = Isometry3::new(Vector3::zeros(), Vector3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.4 * (0.7 * a).sin()));
        let flange = target * tilt * look_down * x.inverse();
        let view = (flange * x).inverse() * target;
        let px = board().iter().filter_map(|p| K.project(&(view * Point3::new(p.x, p.y, 0.0)))).collect();
        out.push(HandEyeStation { flange_in_base: flange, target_px: px });
        views.push(view);
    }
    (out, views)
}

fn bench(c: &mut Criterion) {
    let pairs = read_pairs_csv(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/calib/table9.csv"))).unwrap();
    c.bench_function("nine_point_fit_table9", |b| b.iter(|| fit_nine_point(black_box(&pairs), &OutlierRule::default()).unwrap()));
    let (st, views) = stations(15);
    let flange: Vec<Isometry3<f64>> = st.iter().map(|s| s.flange_in_base).collect();
    c.bench_function("park_martin_15_stations", |b| b.iter(|| park_martin(black_box(&flange), black_box(&views)).unwrap()));
    let target = board();
    c.bench_function("hand_eye_full_15_stations", |b| b.iter(|| calibrate_hand_eye(&K, &target, black_box(&st), &HandEyeNoise::default()).unwrap()));
}

/// 12 views of the board through a distorting 2592 × 1944 camera, and the same views through a
/// second camera 120 mm to its right.
fn zhang_views() -> (Vec<Vec<Point2<f64>>>, Vec<Vec<Point2<f64>>>) {
    let camera = CameraModel { intrinsics: PinholeIntrinsics { fx_px: 5454.5, fy_px: 5454.5, cx_px: 1301.0, cy_px: 968.0 }, lens: celltwin::lens::BrownConrady { k1: -0.2, k2: 0.1, k3: 0.0, p1: 5e-4, p2: -3e-4 } };
    let right = Isometry3::new(Vector3::new(-0.12, 0.0, 0.0), Vector3::new(0.0, 0.1, 0.0));
    let mut views = (Vec::new(), Vec::new());
    for i in 0..12 {
        let a = i as f64 * 2.4;
        let pose = Isometry3::new(Vector3::new(0.01 * a.cos(), 0.01 * a.sin(), 0.55), Vector3::new(0.5 * a.cos(), 0.5 * a.sin(), 0.3 * (0.7 * a).sin()));
        let project = |cam: &Isometry3<f64>| board().iter().map(|p| camera.project(&(cam * pose * Point3::new(p.x, p.y, 0.0))).unwrap()).collect();
        views.0.push(project(&Isometry3::identity()));
        views.1.push(project(&right));
    }
    views
}

fn zhang(c: &mut Criterion) {
    let (left, right) = zhang_views();
    let target = board();
    c.bench_function("zhang_12_views_k1k2p1p2", |b| b.iter(|| calibrate_zhang(&target, black_box(&left), LensTerms::STANDARD).unwrap()));
    c.bench_function("zhang_stereo_12_view_pairs", |b| b.iter(|| calibrate_stereo(&target, black_box(&left), black_box(&right), LensTerms::STANDARD).unwrap()));
}

criterion_group!(benches, bench);
criterion_group! {
    name = zhang_benches;
    config = Criterion::default().sample_size(10);
    targets = zhang
}
criterion_main!(benches, zhang_benches);
