//! Offline pixel calibration (seed 000 eq. 8, Table 8) and online active-vision self-calibration
//! (eqs. 9–10) on the paper's data and on simulated measurements.

use celltwin::calib::{active_vision_calibration, pixel_scale, rounded_rect_perimeter, ActiveStation, CalibError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Table 8: pixel perimeters of ten images of a 431 mm frame.
const TABLE8_PX: [f64; 10] = [5068.59, 5046.51, 5137.71, 5035.55, 5170.65, 5186.00, 5131.65, 5177.38, 5026.84, 5114.53];

#[test]
fn table8_mean_is_0_08436_mm_per_px() {
    let s = pixel_scale(&TABLE8_PX, &[431.0; 10]).unwrap();
    eprintln!("Table 8: mean {:.6} std {:.6} range {:.5}..{:.5}", s.mean_mm_per_px, s.std_mm_per_px, s.min_mm_per_px, s.max_mm_per_px);
    assert!((s.mean_mm_per_px - 0.08436).abs() < 5e-6, "{}", s.mean_mm_per_px);
    // The table's rounded per-image column.
    let printed = [0.0850, 0.0854, 0.0839, 0.0856, 0.0834, 0.0831, 0.0840, 0.0832, 0.0857, 0.0843];
    for (got, want) in s.per_image_mm_per_px.iter().zip(printed) {
        assert!((got - want).abs() < 5e-5, "{got} {want}");
    }
    assert!(s.std_mm_per_px > 0.0009 && s.std_mm_per_px < 0.0011);
}

/// A 150 × 72 mm frame with 6 mm corner radii seen at 0.08436 mm/px; the bounding rectangle's sides
/// are measured with 0.3 px noise per side.
#[test]
fn bounding_box_against_nominal_box_is_within_0_1_percent_and_paper_pairing_is_biased() {
    let (w, h, r, scale) = (150.0, 72.0, 6.0, 0.08436);
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let noise = Normal::new(0.0, 0.3).unwrap();
    let measured: Vec<f64> = (0..10).map(|_| 2.0 * (w / scale + noise.sample(&mut rng) + h / scale + noise.sample(&mut rng))).collect();
    let like_for_like = pixel_scale(&measured, &[rounded_rect_perimeter(w, h, 0.0); 10]).unwrap();
    let err = (like_for_like.mean_mm_per_px / scale - 1.0).abs();
    eprintln!("d_p error, 2(a+b) against 2(W+H): {:.4} %", 100.0 * err);
    assert!(err < 1e-3, "{err}");
    // The paper's pairing: 2(a+b) against the true (rounded) perimeter; biased by (8−2π)r/2(W+H).
    let paper = pixel_scale(&measured, &[rounded_rect_perimeter(w, h, r); 10]).unwrap();
    let bias = paper.mean_mm_per_px / like_for_like.mean_mm_per_px - 1.0;
    eprintln!("paper pairing bias: {:.3} %", 100.0 * bias);
    assert!((bias + (8.0 - 2.0 * std::f64::consts::PI) * r / (2.0 * (w + h))).abs() < 1e-12);
}

#[test]
fn pixel_scale_rejects_bad_input() {
    assert!(matches!(pixel_scale(&[], &[]), Err(CalibError::TooFew { .. })));
    assert!(matches!(pixel_scale(&[1.0, 2.0], &[1.0]), Err(CalibError::LengthMismatch { .. })));
    assert!(matches!(pixel_scale(&[1.0, 0.0], &[1.0, 1.0]), Err(CalibError::BadValue { index: 1, .. })));
    assert!(matches!(pixel_scale(&[1.0], &[f64::NAN]), Err(CalibError::BadValue { index: 0, .. })));
}

/// The eye-in-hand camera: `d` mm/px, rotated `angle_deg` against the robot, v against robot Y.
/// Returns the target's pixel position for a robot position (the target fixed at the origin).
fn camera(d: f64, angle_deg: f64) -> impl Fn([f64; 2]) -> [f64; 2] {
    move |r| {
        let (s, c) = angle_deg.to_radians().sin_cos();
        // The target moves opposite to the camera; image u along robot X rotated by the angle.
        let (x, y) = (-r[0], -r[1]);
        let (xc, yc) = (c * x + s * y, -s * x + c * y);
        [360.0 + xc / d, 270.0 - yc / d]
    }
}

#[test]
fn three_stations_reproduce_eqs_9_and_10() {
    let cam = camera(0.245, 0.0);
    let (lx, ly) = (20.0, 15.0);
    let st = |r: [f64; 2]| ActiveStation { robot_mm: r, target_px: cam(r) };
    let a = active_vision_calibration(&[st([0.0, 0.0]), st([lx, 0.0]), st([0.0, ly])]).unwrap();
    let (px, py) = (lx / 0.245, ly / 0.245);
    assert!((a.d_x_mm_per_px - lx / px).abs() < 1e-12 && (a.d_y_mm_per_px - ly / py).abs() < 1e-12);
    assert!(a.x_axis_angle_deg.abs() < 1e-9, "{}", a.x_axis_angle_deg);
    assert!((a.y_axis_angle_deg + 90.0).abs() < 1e-9, "{}", a.y_axis_angle_deg);
}

#[test]
fn noisy_grid_gives_d_x_d_y_within_0_2_percent_and_the_axis_angle() {
    let (d, angle) = (0.245, 1.3);
    let cam = camera(d, angle);
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (px, mm) = (Normal::new(0.0, 0.1).unwrap(), Normal::new(0.0, 0.02).unwrap());
    // A 5 × 5 grid of ±20 mm steps; the encoders report the position with 0.02 mm noise.
    let stations: Vec<ActiveStation> = (0..25)
        .map(|k| {
            let r = [-20.0 + 10.0 * (k % 5) as f64, -20.0 + 10.0 * (k / 5) as f64];
            let p = cam(r);
            ActiveStation { robot_mm: [r[0] + mm.sample(&mut rng), r[1] + mm.sample(&mut rng)], target_px: [p[0] + px.sample(&mut rng), p[1] + px.sample(&mut rng)] }
        })
        .collect();
    let a = active_vision_calibration(&stations).unwrap();
    let (ex, ey) = (a.d_x_mm_per_px / d - 1.0, a.d_y_mm_per_px / d - 1.0);
    eprintln!("d_x error {:.4} %, d_y error {:.4} %, x axis {:.3}°, y axis {:.3}°, skew {:.3}°, rms {:.3} px", 100.0 * ex, 100.0 * ey, a.x_axis_angle_deg, a.y_axis_angle_deg, a.skew_deg, a.residual_rms_px);
    assert!(ex.abs() < 2e-3 && ey.abs() < 2e-3);
    // Robot +X appears at +angle from u (towards +v), robot +Y at −90° + angle (v runs against Y).
    assert!((a.x_axis_angle_deg - angle).abs() < 0.05, "{}", a.x_axis_angle_deg);
    assert!((a.y_axis_angle_deg + 90.0 - angle).abs() < 0.05, "{}", a.y_axis_angle_deg);
    assert!(a.skew_deg.abs() < 0.05);
}

#[test]
fn active_calibration_rejects_degenerate_moves() {
    let cam = camera(0.245, 0.0);
    let along_x: Vec<ActiveStation> = (0..4).map(|i| ActiveStation { robot_mm: [5.0 * i as f64, 0.0], target_px: cam([5.0 * i as f64, 0.0]) }).collect();
    assert!(matches!(active_vision_calibration(&along_x), Err(CalibError::Degenerate { .. })));
    let frozen: Vec<ActiveStation> = [[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]].iter().map(|&r| ActiveStation { robot_mm: r, target_px: [100.0, 100.0] }).collect();
    assert!(matches!(active_vision_calibration(&frozen), Err(CalibError::Degenerate { .. })));
    assert!(matches!(active_vision_calibration(&along_x[..2]), Err(CalibError::TooFew { .. })));
}
