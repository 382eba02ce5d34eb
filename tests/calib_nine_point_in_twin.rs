//! Seed 000's nine-point calibration (Table 9, eq. 11) performed in the twin — rendered photos of
//! a target, the real vision, a technician's laser alignment and the gantry's repeatability —
//! scored against the twin's true pixel → robot mapping across the whole field of view (issue
//! 5's acceptance: ≤ 0.05 mm). The true mapping back-projects a pixel through the online camera
//! as it truly hangs at the photo position (repeatability offset zero) onto the target's top
//! plane.
//!
//! The default procedure (`camera_grid`: one target, laser readings averaged, the camera carried
//! over a grid of stations across the view) must meet the acceptance over six seeds with the
//! paper's hardware noise still in every pair; the paper's nine placements are run beside it on
//! the same seeds to show what the procedure buys.

use celltwin::scenario::{NinePointProcedure, Scenario};
use celltwin::trial::calibrate::nine_point_calibration;
use celltwin::trial::imaging::{Imaging, tool_camera};
use nalgebra::{Isometry3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Thickness of the nine-point target (trial::imaging's TARGET_MODEL), m.
const TARGET_THICKNESS_M: f64 = 0.0015;
const SEEDS: [u64; 6] = [1, 2, 3, 4, 5, 6];

/// The worst error (mm) of each seed's map over a 9 × 7 grid spanning the view, and its fit RMS.
fn worst_errors(scenario: &Scenario, imaging: &Imaging) -> Vec<(f64, f64)> {
    let spec = &scenario.spec;
    let photo = spec.gantry.photo_position_mm;
    let tcp = Isometry3::translation(photo[0] * 1e-3, photo[1] * 1e-3, 0.0);
    let camera = tool_camera(scenario, scenario.frames[0].thickness_m, &tcp);
    let plane_z = (spec.layout.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm) * 1e-3 + TARGET_THICKNESS_M;
    let k = &camera.intrinsics;
    let true_map = |u: f64, v: f64| {
        let ray = camera.pose_world_from_camera.rotation * Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        let c = camera.pose_world_from_camera.translation.vector;
        let s = (plane_z - c.z) / ray.z;
        [(c.x + s * ray.x) * 1e3, (c.y + s * ray.y) * 1e3]
    };
    SEEDS
        .iter()
        .map(|&seed| {
            let run = nine_point_calibration(scenario, imaging, &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
            let mut worst = 0.0f64;
            for i in 0..=8 {
                for j in 0..=6 {
                    let (u, v) = (f64::from(k.width - 1) * i as f64 / 8.0, f64::from(k.height - 1) * j as f64 / 6.0);
                    let (m, t) = (run.fit.map.apply(u, v), true_map(u, v));
                    worst = worst.max((m[0] - t[0]).hypot(m[1] - t[1]));
                }
            }
            println!("{:?} seed {seed}: {} pairs, worst map error across the view {worst:.4} mm, fit rms {:.4} mm", spec.calibration.nine_point, run.stations.len(), run.fit.rms_mm);
            (worst, run.fit.rms_mm)
        })
        .collect()
}

#[test]
fn the_nine_point_map_made_in_the_twin_matches_the_true_mapping_across_the_view() {
    let mut scenario = Scenario::default_embedded().unwrap();
    assert_eq!(scenario.spec.calibration.nine_point, NinePointProcedure::CameraGrid);
    assert_eq!(scenario.spec.gantry.repeatability_mm, 0.1, "the paper's hardware");
    let imaging = Imaging::new(&scenario).unwrap();
    let grid = worst_errors(&scenario, &imaging);
    scenario.spec.calibration.nine_point = NinePointProcedure::Paper;
    let paper = worst_errors(&scenario, &imaging);
    for (seed, &(worst, rms)) in SEEDS.iter().zip(&grid) {
        assert!(worst <= 0.05, "seed {seed}: worst map error {worst} mm across the view");
        // ±0.1 mm uniform per axis at every photo: about 0.082 mm RMS, so the noise is all there.
        assert!((0.06..0.11).contains(&rms), "seed {seed}: fit rms {rms} mm");
    }
    let max = |v: &[(f64, f64)]| v.iter().map(|w| w.0).fold(0.0, f64::max);
    assert!(max(&grid) < 0.5 * max(&paper), "camera grid {} mm, paper {} mm", max(&grid), max(&paper));
}
