//! Seed 002's stereo head calibrated in the twin (issue 14, stage 1): the head built with seeded
//! deviations from its spec, a 400 × 280 mm checkerboard rendered at 20 pose pairs through both
//! true lenses, Zhang's method with κ alone, scored against the built head (which only this test
//! and the trial read). Acceptance: focal lengths and principal points within 0.1 % (the
//! principal point relative to its own value, the stricter reading), κ within 2 %, the baseline
//! within 0.1 mm.

use celltwin::render::{Antialiasing, Renderer};
use celltwin::scenario::stereo::StereoHeadSpec;
use celltwin::trial::stereo::{calibrate_head, HEAD_VIEWS};
use celltwin::world::stereo_head::StereoHead;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn stereo_head_calibration_meets_the_issue_acceptance() {
    let renderer = Renderer::new(Antialiasing::ANALYTIC_EDGES).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let head = StereoHead::built(&StereoHeadSpec::MINERVA, &mut ChaCha8Rng::seed_from_u64(2));
    let (run, score) = calibrate_head(&renderer, &head, HEAD_VIEWS, &mut ChaCha8Rng::seed_from_u64(21)).unwrap();
    let (focal, principal, kappa) = score.worst();
    eprintln!("{}", serde_json::to_string(&score).unwrap());
    eprintln!("worst: focal {focal:.2e}, principal point {principal:.2e}, κ {kappa:.2e}; baseline {:+.4} mm", score.baseline_error_mm);
    assert!(run.detection_rms_px < 0.1, "corners off the true projections by {} px RMS", run.detection_rms_px);
    assert!(focal < 1e-3, "focal length off by {focal:e}");
    assert!(principal < 1e-3, "principal point off by {principal:e} of its value");
    assert!(kappa < 0.02, "κ off by {kappa:e}");
    assert!(score.baseline_error_mm.abs() < 0.1, "baseline off by {} mm", score.baseline_error_mm);
    assert!(score.rotation_error_deg < 0.02, "relative rotation off by {}°", score.rotation_error_deg);
}
