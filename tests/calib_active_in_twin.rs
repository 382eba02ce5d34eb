//! Seed 000 eqs. 9–10 in the twin: the gantry steps the online camera over a target, the real
//! renderer draws each photo, the real vision finds the target, and the fitted pixel size matches
//! the camera's true one within 0.2 % (issue 5's acceptance), with the gantry's ±0.1 mm
//! repeatability between the encoder readings and where the camera truly is.

use celltwin::scenario::Scenario;
use celltwin::trial::calibrate::active_calibration;
use celltwin::trial::imaging::Imaging;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn active_vision_calibration_in_the_twin_finds_the_true_pixel_size_within_0_2_percent() {
    let scenario = Scenario::default_embedded().unwrap();
    let imaging = Imaging::new(&scenario).unwrap();
    // The target's top lies where a frame-a top lies in a pallet's pocket (both 1.5 mm thick),
    // which is where the online camera's working distance is measured: its true pixel size there.
    assert_eq!(scenario.frames[0].thickness_m, 0.0015);
    let truth = scenario.spec.cameras.online.mm_per_px();
    for seed in [1, 2, 3, 4, 5, 6] {
        let fit = active_calibration(&scenario, &imaging, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
        let (ex, ey) = ((fit.d_x_mm_per_px / truth - 1.0) * 100.0, (fit.d_y_mm_per_px / truth - 1.0) * 100.0);
        println!("seed {seed}: d_x {:.6} ({ex:+.4} %), d_y {:.6} ({ey:+.4} %), axes {:.4}° / {:.4}°, residual {:.3} px", fit.d_x_mm_per_px, fit.d_y_mm_per_px, fit.x_axis_angle_deg, fit.y_axis_angle_deg, fit.residual_rms_px);
        assert!(ex.abs() <= 0.2 && ey.abs() <= 0.2, "seed {seed}: d_x {ex:+.4} %, d_y {ey:+.4} %");
    }
}
