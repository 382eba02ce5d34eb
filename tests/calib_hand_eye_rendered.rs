//! Issue 5: hand-eye calibration of the UR5's eye-in-hand camera in the twin — rendered views of
//! the hole-grid target, holes found by `vision::analyze`, flange poses from noisy encoder
//! readings, `calib::calibrate_hand_eye` — scored against the camera's true mount. Seeds 1–3 by
//! default; `HE_SEEDS=1,2,...` runs others (with `--nocapture` to see the figures).

use celltwin::scenario::Scenario;
use celltwin::trial::calibrate::hand_eye_calibration;
use celltwin::trial::imaging::Imaging;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn rendered_hand_eye_recovers_the_camera_mount_within_0_05_deg_and_0_2_mm() {
    let scenario = Scenario::default_embedded().unwrap();
    let imaging = Imaging::new(&scenario).unwrap();
    for seed in std::env::var("HE_SEEDS").map(|v| v.split(',').map(|x| x.parse().unwrap()).collect::<Vec<u64>>()).unwrap_or(vec![1, 2, 3]) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let run = hand_eye_calibration(&scenario, &imaging, &mut rng).unwrap();
        let (rot, tr) = (run.rotation_error_deg(), run.translation_error_mm());
        let closed = &run.estimate.closed_form_camera_in_flange;
        let nominal = &run.nominal_camera_in_flange;
        let det: Vec<String> = run.stations.iter().map(|s| format!("{:.3}/{:.3}/{:.3}", s.uncorrected_rms_px, s.detection_rms_px, s.ellipse_correction_max_px)).collect();
        eprintln!(
            "seed {seed}: rotation {rot:.4}°, translation {tr:.4} mm; closed form {:.4}° {:.4} mm; nominal mount off by {:.3}° {:.3} mm; reprojection rms {:.3} px, max {:.3} px; detection rms px (raw/corrected/largest correction) {det:?}",
            (run.true_camera_in_flange.rotation.inverse() * closed.rotation).angle().to_degrees(),
            (closed.translation.vector - run.true_camera_in_flange.translation.vector).norm() * 1e3,
            (run.true_camera_in_flange.rotation.inverse() * nominal.rotation).angle().to_degrees(),
            (nominal.translation.vector - run.true_camera_in_flange.translation.vector).norm() * 1e3,
            run.estimate.rms_px,
            run.estimate.max_px,
        );
        assert!(rot <= 0.05, "seed {seed}: rotation error {rot}°");
        assert!(tr <= 0.2, "seed {seed}: translation error {tr} mm");
    }
}
