//! Planar target pose and eye-in-hand hand-eye calibration (AX = XB) from simulated stations: the
//! robot's true poses render the target's corners, the corners get pixel noise, and the encoders
//! report the poses with their own noise.

use celltwin::calib::{calibrate_hand_eye, estimate_target_pose, park_martin, CalibError, HandEyeNoise, HandEyeStation, PinholeIntrinsics};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A RealSense-D435i-like colour camera, 1280×720.
const INTRINSICS: PinholeIntrinsics = PinholeIntrinsics { fx_px: 910.0, fy_px: 910.0, cx_px: 640.0, cy_px: 360.0 };

/// A 9×6 checkerboard's inner corners, 25 mm squares, centred on the target origin.
fn board() -> Vec<Point2<f64>> {
    (0..6).flat_map(|r| (0..9).map(move |c| Point2::new((c as f64 - 4.0) * 0.025, (r as f64 - 2.5) * 0.025))).collect()
}

/// Camera on the flange: 60 mm off-axis, 40 mm forward, looking along the flange's Z, slightly turned.
fn true_camera_in_flange() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(0.06, -0.012, 0.04), UnitQuaternion::from_euler_angles(0.02, -0.03, 1.57))
}

fn true_target_in_base() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(0.45, 0.10, 0.02), UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3))
}

/// Flange poses that look at the target from ~0.4 m, tilted up to ±34° about varied axes.
fn true_flange_poses(n: usize, rng: &mut ChaCha8Rng) -> Vec<Isometry3<f64>> {
    let x = true_camera_in_flange();
    (0..n)
        .map(|_| {
            let tilt = UnitQuaternion::from_euler_angles(rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6), rng.random_range(-0.5..0.5));
            // Camera looks down at the target (camera Z towards the target, i.e. along −Z of the target).
            let look_down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
            let offset = Vector3::new(rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03), 0.0);
            let cam_in_target = Isometry3::from_parts(Translation3::from(offset), tilt) * Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.4), look_down);
            // Camera looks along its +Z: cam_in_target has Z pointing at the target origin roughly.
            true_target_in_base() * cam_in_target * x.inverse()
        })
        .collect()
}

struct Noise {
    corner_px: f64,
    robot_mm: f64,
    robot_deg: f64,
}

fn stations(n: usize, noise: &Noise, seed: u64) -> Vec<HandEyeStation> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let poses = true_flange_poses(n, &mut rng);
    let (px, mm, deg) = (Normal::new(0.0, noise.corner_px).unwrap(), Normal::new(0.0, noise.robot_mm * 1e-3).unwrap(), Normal::new(0.0, noise.robot_deg.to_radians()).unwrap());
    let x = true_camera_in_flange();
    poses
        .iter()
        .map(|e| {
            let target_in_camera = (e * x).inverse() * true_target_in_base();
            let target_px = board()
                .iter()
                .map(|p| {
                    let q = INTRINSICS.project(&(target_in_camera * Point3::new(p.x, p.y, 0.0))).expect("in front");
                    assert!((0.0..1280.0).contains(&q.x) && (0.0..720.0).contains(&q.y), "corner out of view: {q}");
                    Point2::new(q.x + px.sample(&mut rng), q.y + px.sample(&mut rng))
                })
                .collect();
            let encoder_error = Isometry3::new(
                Vector3::new(mm.sample(&mut rng), mm.sample(&mut rng), mm.sample(&mut rng)),
                Vector3::new(deg.sample(&mut rng), deg.sample(&mut rng), deg.sample(&mut rng)),
            );
            HandEyeStation { flange_in_base: e * encoder_error, target_px }
        })
        .collect()
}

fn errors(estimate: &Isometry3<f64>, truth: &Isometry3<f64>) -> (f64, f64) {
    let e = truth.inverse() * estimate;
    (e.rotation.angle().to_degrees(), e.translation.vector.norm() * 1e3)
}

#[test]
fn target_pose_is_recovered_from_noisy_corners() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.1).unwrap();
    let truth = Isometry3::from_parts(Translation3::new(0.03, -0.02, 0.4), UnitQuaternion::from_euler_angles(0.3, -0.2, 0.8));
    let detections: Vec<Point2<f64>> = board()
        .iter()
        .map(|p| {
            let q = INTRINSICS.project(&(truth * Point3::new(p.x, p.y, 0.0))).unwrap();
            Point2::new(q.x + noise.sample(&mut rng), q.y + noise.sample(&mut rng))
        })
        .collect();
    let pose = estimate_target_pose(&INTRINSICS, &board(), &detections).unwrap();
    let (rot_deg, trans_mm) = errors(&pose.target_in_camera, &truth);
    eprintln!("target pose: {rot_deg:.4}° {trans_mm:.4} mm, rms {:.3} px", pose.rms_px);
    assert!(rot_deg < 0.05 && trans_mm < 0.3, "{rot_deg} {trans_mm}");
    assert!(pose.rms_px < 0.15);
}

#[test]
fn target_pose_rejects_bad_input() {
    let b = board();
    assert!(matches!(estimate_target_pose(&INTRINSICS, &b[..3], &b[..3]), Err(CalibError::TooFew { needed: 4, .. })));
    assert!(matches!(estimate_target_pose(&INTRINSICS, &b, &b[..10]), Err(CalibError::LengthMismatch { .. })));
    let line: Vec<Point2<f64>> = (0..6).map(|i| Point2::new(i as f64 * 0.01, 0.0)).collect();
    assert!(matches!(estimate_target_pose(&INTRINSICS, &line, &line), Err(CalibError::Degenerate { .. })));
    let bad = PinholeIntrinsics { fx_px: 0.0, ..INTRINSICS };
    assert!(matches!(estimate_target_pose(&bad, &b, &b), Err(CalibError::BadValue { .. })));
}

#[test]
fn park_martin_is_exact_on_noiseless_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let flange = true_flange_poses(6, &mut rng);
    let x = true_camera_in_flange();
    let views: Vec<Isometry3<f64>> = flange.iter().map(|e| (e * x).inverse() * true_target_in_base()).collect();
    let (rot_deg, trans_mm) = errors(&park_martin(&flange, &views).unwrap(), &x);
    assert!(rot_deg < 1e-9 && trans_mm < 1e-9, "{rot_deg} {trans_mm}");
}

#[test]
fn hand_eye_meets_0_05_deg_and_0_2_mm_at_realistic_noise() {
    let noise = Noise { corner_px: 0.1, robot_mm: 0.02, robot_deg: 0.01 };
    for (seed, n) in (1..=8).flat_map(|s| [(s, 10), (s + 100, 15)]) {
        let he = calibrate_hand_eye(&INTRINSICS, &board(), &stations(n, &noise, seed), &HandEyeNoise::default()).unwrap();
        let (rot_deg, trans_mm) = errors(&he.camera_in_flange, &true_camera_in_flange());
        let (cf_rot, cf_trans) = errors(&he.closed_form_camera_in_flange, &true_camera_in_flange());
        eprintln!("{n} stations: refined {rot_deg:.4}° {trans_mm:.4} mm; closed form {cf_rot:.4}° {cf_trans:.4} mm; rms {:.3} px, {:?}", he.rms_px, he.motion_residuals);
        assert!(rot_deg <= 0.05 && trans_mm <= 0.2, "{n} stations: {rot_deg}° {trans_mm} mm");
        let (t_rot, t_trans) = errors(&he.target_in_base, &true_target_in_base());
        assert!(t_rot < 0.05 && t_trans < 0.5, "{t_rot} {t_trans}");
    }
}

#[test]
fn hand_eye_names_the_station_with_bad_detections() {
    let noise = Noise { corner_px: 0.1, robot_mm: 0.02, robot_deg: 0.01 };
    let mut st = stations(6, &noise, 9);
    st[4].target_px.truncate(20);
    let err = calibrate_hand_eye(&INTRINSICS, &board(), &st, &HandEyeNoise::default()).unwrap_err();
    assert!(matches!(err, CalibError::AtStation { station: 4, .. }), "{err}");
    let bad_noise = HandEyeNoise { corner_px: 0.0, ..HandEyeNoise::default() };
    assert!(matches!(calibrate_hand_eye(&INTRINSICS, &board(), &stations(6, &noise, 9), &bad_noise), Err(CalibError::BadValue { .. })));
}

#[test]
fn hand_eye_rejects_rotations_about_one_axis() {
    let x = true_camera_in_flange();
    let flange: Vec<Isometry3<f64>> = (0..5).map(|i| Isometry3::new(Vector3::new(0.4, 0.0, 0.4), Vector3::z() * (0.2 * i as f64))).collect();
    let views: Vec<Isometry3<f64>> = flange.iter().map(|e| (e * x).inverse() * true_target_in_base()).collect();
    assert!(matches!(park_martin(&flange, &views), Err(CalibError::DegenerateMotions { .. })));
    assert!(matches!(park_martin(&flange[..2], &views[..2]), Err(CalibError::TooFew { needed: 3, .. })));
}
