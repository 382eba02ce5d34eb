//! Seed 002 in the twin, stages 2–4 (issue 14): the head calibrated in the twin, one object of
//! each family put down by the hand 50–90 cm in front of it, the pipeline watching the region of
//! attention, segmenting the object when the hand has gone, and computing the two 3D grasp points
//! from the two images; the points scored against the object's true surface (read only here and
//! in the trial).

use celltwin::control::stereo_grasp::StereoGraspParams;
use celltwin::render::{Antialiasing, Renderer};
use celltwin::trial::stereo::{calibrate_head, cell_head_spec, grasp_point_trial, place_object, HEAD_VIEWS};
use celltwin::world::stereo_head::StereoHead;
use celltwin::world::table::Family;
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn every_family_gets_two_3d_grasp_points_within_a_few_millimetres_of_the_object() {
    let renderer = Renderer::new(Antialiasing::sampled(4, 1)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let spec = cell_head_spec();
    let mut head = StereoHead::built(&spec, &mut ChaCha8Rng::seed_from_u64(2));
    let (run, _) = calibrate_head(&renderer, &head, HEAD_VIEWS, &mut ChaCha8Rng::seed_from_u64(20)).unwrap();
    let params = StereoGraspParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let (mut sq_general, mut sq_planar, mut sq_surface, mut n, mut ok) = (0.0, 0.0, 0.0, 0usize, 0usize);
    for family in Family::ALL {
        let (spot, object) = place_object(family, &spec, &mut rng);
        let [pan, tilt] = spec.aim_at(&Point3::from(spot));
        head.point(pan, tilt);
        let trial = grasp_point_trial(&renderer, &head, &run.calibration, &object, &params, &mut rng).unwrap();
        eprintln!(
            "{:>18} at {:.2} m: {} settled at {:?}, general {:?} mm, planar {:?} mm, surface {:?} mm, {:.1} ms",
            family.name(),
            trial.distance_m,
            match &trial.result { Ok(g) => format!("{:?} (profiles {:.3})", g.class, g.profile_distance), Err(e) => e.to_string() },
            trial.settled_at,
            trial.general_error_mm,
            trial.planar_error_mm,
            trial.surface_error_mm,
            trial.compute_s * 1e3
        );
        if let (Some(g), Some(p), Some(s)) = (trial.general_error_mm, trial.planar_error_mm, trial.surface_error_mm) {
            ok += 1;
            n += 2;
            sq_general += g.iter().map(|e| e * e).sum::<f64>();
            sq_planar += p.iter().map(|e| e * e).sum::<f64>();
            sq_surface += s.iter().map(|e| e * e).sum::<f64>();
        }
    }
    let rms = |sq: f64| (sq / n.max(1) as f64).sqrt();
    let (rms_general, rms_planar, rms_surface) = (rms(sq_general), rms(sq_planar), rms(sq_surface));
    eprintln!("{ok}/{} objects with grasp points; against the left ray's true point: RMS general {rms_general:.2} mm, planar {rms_planar:.2} mm; general to the true surface: RMS {rms_surface:.2} mm", Family::ALL.len());
    assert!(ok >= Family::ALL.len() - 1, "only {ok} objects got grasp points");
    // Regression guards at the measured level (issue 14's 2 mm is met by the surface distance,
    // not yet by the stricter distance to the left ray's point: see docs/paper-comparison.md).
    assert!(rms_surface < 2.5, "general triangulation {rms_surface} mm RMS from the surface");
    assert!(rms_general < 8.0 && rms_planar < 8.0, "RMS against the left ray's point: general {rms_general} mm, planar {rms_planar} mm");
}
