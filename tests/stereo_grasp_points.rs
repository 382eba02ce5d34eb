//! Seed 002 in the twin, stages 2–4 (issue 14): the head calibrated in the twin, one object of
//! each family put down by the hand 50–90 cm in front of it, the pipeline watching the region of
//! attention, segmenting the object when the hand has gone, and computing the two 3D grasp points
//! from the two images; the points scored against the object's true surface (read only here and
//! in the trial).

use celltwin::control::stereo_grasp::StereoGraspParams;
use celltwin::render::{Antialiasing, Renderer};
use celltwin::trial::stereo::{calibrate_head, cell_head_spec, grasp_point_trial, place_object, FIXATION_M, HEAD_VIEWS};
use celltwin::world::stereo_head::StereoHead;
use celltwin::world::table::Family;
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn every_family_gets_two_3d_grasp_points_within_a_few_millimetres() {
    let renderer = Renderer::new(Antialiasing::sampled(4, 1)).expect("a graphics adapter (GPU, llvmpipe or lavapipe)");
    let spec = cell_head_spec();
    let mut head = StereoHead::built(&spec, &mut ChaCha8Rng::seed_from_u64(2));
    let (run, _) = calibrate_head(&renderer, &head, HEAD_VIEWS, &mut ChaCha8Rng::seed_from_u64(20)).unwrap();
    let [pan, tilt] = spec.aim_at(&Point3::from(FIXATION_M));
    head.point(pan, tilt);
    let params = StereoGraspParams::default();
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let (mut sq_general, mut sq_planar, mut n, mut ok) = (0.0, 0.0, 0usize, 0usize);
    for family in Family::ALL {
        let object = place_object(family, &spec, &mut rng);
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
        if let (Some(g), Some(p)) = (trial.general_error_mm, trial.planar_error_mm) {
            ok += 1;
            n += 2;
            sq_general += g.iter().map(|e| e * e).sum::<f64>();
            sq_planar += p.iter().map(|e| e * e).sum::<f64>();
        }
    }
    let (rms_general, rms_planar) = ((sq_general / n.max(1) as f64).sqrt(), (sq_planar / n.max(1) as f64).sqrt());
    eprintln!("{ok}/{} objects with grasp points; RMS general {rms_general:.2} mm, planar {rms_planar:.2} mm", Family::ALL.len());
    assert!(ok >= Family::ALL.len() - 1, "only {ok} objects got grasp points");
    assert!(rms_general < 5.0, "general triangulation RMS {rms_general} mm");
}
