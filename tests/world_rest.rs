//! A frame resting in a pallet's pocket: it sinks less than 0.05 mm and drifts less than 0.01 mm
//! over 5 s with the belt stopped; its seeded placement stays in the pocket.

use celltwin::scenario::Scenario;
use celltwin::world::World;

#[test]
fn a_frame_resting_on_a_pallet_sinks_less_than_50_um_and_drifts_less_than_10_um_in_5_s() {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.conveyor.speed_mm_s = 0.0;
    let floor_m = (s.spec.pallet.size_mm[2] - s.spec.pallet.pocket_depth_mm) * 1e-3;
    let mut w = World::for_trial(&s, 3).unwrap();
    w.add_pallet(0.0, Some(0)).unwrap();
    w.run_for(0.5);
    let t0 = w.truth();
    w.run_for(5.0);
    let t1 = w.truth();
    for t in [&t0, &t1] {
        let floor = t.pallets[0].pose.translation.z + floor_m;
        let frame_sink = floor - t.frames[0].pose.translation.z;
        let pallet_sink = -t.pallets[0].pose.translation.z;
        eprintln!("t = {:.2} s: frame sinks {:.4} mm into the pocket floor, pallet {:.4} mm into the belt", t.time_s, frame_sink * 1e3, pallet_sink * 1e3);
        assert!(frame_sink.abs() < 5e-5 && pallet_sink.abs() < 5e-5);
    }
    let drift = (t1.frames[0].pose.translation.vector - t0.frames[0].pose.translation.vector).norm();
    let turn = (t1.frames[0].pose.rotation.inverse() * t0.frames[0].pose.rotation).angle();
    let drift_rel = ((t1.pallets[0].pose.inverse() * t1.frames[0].pose).translation.vector
        - (t0.pallets[0].pose.inverse() * t0.frames[0].pose).translation.vector)
        .norm();
    eprintln!("drift over 5 s: {:.5} mm (relative to the pallet {:.5} mm), {:.4} mrad", drift * 1e3, drift_rel * 1e3, turn * 1e3);
    assert!(drift < 1e-5 && drift_rel < 1e-5 && turn < 1e-4);
}

#[test]
fn seeded_placements_differ_between_trials_and_repeat_within_one() {
    let s = Scenario::default_embedded().unwrap();
    let place = |trial| {
        let mut w = World::for_trial(&s, trial).unwrap();
        w.add_pallet(0.0, Some(0)).unwrap();
        let t = w.truth();
        t.pallets[0].pose.inverse() * t.frames[0].pose
    };
    let (a, b, c) = (place(1), place(1), place(2));
    assert_eq!(a, b);
    assert_ne!(a, c);
    for trial in 0..20 {
        let p = place(trial);
        assert!(p.translation.x.abs() <= 3.0e-3 + 1e-9 && p.translation.y.abs() <= 3.0e-3 + 1e-9, "{p:?}");
        assert!(p.rotation.angle() <= 5f64.to_radians() + 1e-9);
    }
}

#[test]
fn a_pallet_with_an_unknown_frame_model_or_no_position_is_refused() {
    use celltwin::world::WorldError;
    let s = Scenario::default_embedded().unwrap();
    let mut w = World::for_trial(&s, 0).unwrap();
    assert_eq!(w.add_pallet(0.0, Some(5)), Err(WorldError::NoSuchFrameModel { index: 5, count: 1 }));
    assert!(matches!(w.add_pallet(f64::NAN, None), Err(WorldError::NonFinite { .. })));
    assert!(w.truth().pallets.is_empty());
    let (p, f) = w.add_pallet(0.0, Some(0)).unwrap();
    assert_eq!((p.0, f.map(|f| f.0)), (0, Some(0)));
}
