//! Zhang's calibration in the twin: a checkerboard rendered through a distorting lens at several
//! poses, its corners found from the images, the camera (and a stereo pair's relative pose)
//! calibrated and scored against the truth, which only this test reads.

use celltwin::calib::LensTerms;
use celltwin::render::{Antialiasing, Intrinsics, Renderer, Sensor};
use celltwin::trial::zhang::{stereo_calibration, zhang_calibration, Board};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A 1024 × 768 machine-vision camera (4.5 µm pixels, 8 mm lens: f = 1778 px) with barrel
/// distortion of about 15 px in the image's corners, tangential terms and a principal point
/// off the image's centre.
fn camera() -> Intrinsics {
    Intrinsics { width: 1024, height: 768, fx: 1777.8, fy: 1777.8, cx: 520.3, cy: 377.8, k1: -0.21, k2: 0.12, k3: 0.0, p1: 6e-4, p2: -4e-4 }
}

/// The largest distance, px, between where the estimated and the true lens put a ray, over a
/// grid across the image (the distortion alone, on the true intrinsics).
fn distortion_field_error_px(estimate: &celltwin::lens::BrownConrady, truth: &Intrinsics) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..=16 {
        for j in 0..=12 {
            let (u, v) = (f64::from(truth.width) * i as f64 / 16.0, f64::from(truth.height) * j as f64 / 12.0);
            let [xu, yu] = truth.lens().undistort((u - truth.cx) / truth.fx, (v - truth.cy) / truth.fy).unwrap();
            let ([xe, ye], [xt, yt]) = (estimate.distort(xu, yu), truth.lens().distort(xu, yu));
            worst = worst.max(((xe - xt) * truth.fx).hypot((ye - yt) * truth.fy));
        }
    }
    worst
}

fn relative_error(estimate: f64, truth: f64) -> f64 {
    (estimate - truth).abs() / truth.abs()
}

#[test]
fn zhang_on_rendered_checkerboards_recovers_intrinsics_and_distortion() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let sensor = Sensor { gain: 1.0, noise_sigma: 2.0, defocus_px: 0.0 };
    let truth = camera();
    let run = zhang_calibration(&renderer, truth, &sensor, &Board::DEFAULT, 15, LensTerms::STANDARD, &mut rng).unwrap();
    let (k, lens) = (run.calibration.camera.intrinsics, run.calibration.camera.lens);
    eprintln!(
        "detections vs truth {:.4} px; reprojection RMS {:.4} px (max {:.3}); fx {:.2e} fy {:.2e} cx {:.3} px cy {:.3} px; k1 {:.5} (true {}) k2 {:.5} p1 {:.2e} p2 {:.2e}; distortion field off by {:.3} px at most; render {:.2} s detect {:.2} s fit {:.3} s",
        run.detection_rms_px,
        run.calibration.rms_px,
        run.calibration.max_px,
        relative_error(k.fx_px, truth.fx),
        relative_error(k.fy_px, truth.fy),
        k.cx_px - truth.cx,
        k.cy_px - truth.cy,
        lens.k1,
        truth.k1,
        lens.k2,
        lens.p1,
        lens.p2,
        distortion_field_error_px(&lens, &truth),
        run.render_s,
        run.detect_s,
        run.fit_s
    );
    assert!(run.detection_rms_px < 0.1, "corner detections off the true projections by {} px RMS", run.detection_rms_px);
    assert!(run.calibration.rms_px < 0.1, "reprojection RMS {} px", run.calibration.rms_px);
    assert!(relative_error(k.fx_px, truth.fx) < 1e-3 && relative_error(k.fy_px, truth.fy) < 1e-3, "focal lengths {} {}", k.fx_px, k.fy_px);
    assert!((k.cx_px - truth.cx).abs() < 0.001 * truth.fx && (k.cy_px - truth.cy).abs() < 0.001 * truth.fx, "principal point {} {}", k.cx_px, k.cy_px);
    // k1 and k2 trade against each other (their sum is what the board's extent pins down), so k1
    // alone is loose; the distortion they give together is tight.
    assert!(relative_error(lens.k1, truth.k1) < 0.05, "k1 {} against {}", lens.k1, truth.k1);
    assert!(distortion_field_error_px(&lens, &truth) < 0.5, "distortion field off by {} px", distortion_field_error_px(&lens, &truth));
    // The closed form alone, ignoring the lens, is much worse: the refinement did the work.
    assert!(relative_error(run.calibration.closed_form.fx_px, truth.fx) > relative_error(k.fx_px, truth.fx));
}

#[test]
fn stereo_calibration_on_rendered_views_recovers_the_baseline() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let sensor = Sensor { gain: 1.0, noise_sigma: 2.0, defocus_px: 0.0 };
    // Seed 002's head: two cameras 120 mm apart, each turned 3° inwards, radial distortion κ
    // only, calibrated with the seed's model (κ alone).
    let left = Intrinsics { k2: 0.0, p1: 0.0, p2: 0.0, ..camera() };
    let right = Intrinsics { fx: 1782.0, fy: 1781.0, cx: 506.0, cy: 390.5, k1: -0.19, ..left };
    let right_in_left = Isometry3::new(Vector3::new(0.12, 0.0, 0.0), Vector3::new(0.0, -6f64.to_radians(), 0.0));
    let run = stereo_calibration(&renderer, [left, right], right_in_left.inverse(), &sensor, &Board::DEFAULT, 6, LensTerms { radial: 1, tangential: false }, &mut rng).unwrap();
    let est = run.calibration.left_in_right;
    let baseline_err_mm = (est.translation.vector.norm() - run.true_left_in_right.translation.vector.norm()).abs() * 1e3;
    let rotation_err_deg = est.rotation.angle_to(&run.true_left_in_right.rotation).to_degrees();
    let k1_err = [relative_error(run.calibration.left.camera.lens.k1, left.k1), relative_error(run.calibration.right.camera.lens.k1, right.k1)];
    eprintln!("stereo: detections {:.4} px, joint RMS {:.4} px, baseline off by {baseline_err_mm:.4} mm, rotation by {rotation_err_deg:.4}°, κ off by {:.4} / {:.4}", run.detection_rms_px, run.calibration.rms_px, k1_err[0], k1_err[1]);
    assert!(baseline_err_mm < 0.1, "baseline off by {baseline_err_mm} mm");
    assert!(rotation_err_deg < 0.05, "relative rotation off by {rotation_err_deg}°");
    assert!(k1_err.iter().all(|&e| e < 0.02), "κ relative errors {k1_err:?}");
    assert!(run.calibration.rms_px < 0.1, "{}", run.calibration.rms_px);
}
