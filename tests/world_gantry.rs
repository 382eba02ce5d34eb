//! The 4-axis gantry: trapezoidal moves under the limits, repeatability, encoders, travel limits.

use celltwin::scenario::Scenario;
use celltwin::port::{Axis, CellIo, CommandError, GantryTarget};
use celltwin::world::World;

fn settle(w: &mut World) -> f64 {
    let t0 = w.time_s();
    while !w.port().observe().gantry.in_position {
        w.step();
        assert!(w.time_s() - t0 < 10.0, "the move never ends");
    }
    w.time_s() - t0
}

#[test]
fn the_gantry_reaches_commanded_poses_within_its_repeatability() {
    let s = Scenario::default_embedded().unwrap();
    let z0 = s.spec.gantry.z_zero_height_mm * 1e-3;
    let mut w = World::for_trial(&s, 7).unwrap();
    let mut worst = 0.0f64;
    for i in 0..20 {
        let f = i as f64 / 19.0;
        let target = GantryTarget { x_m: 0.1 + 1.0 * f, y_m: -0.8 + 1.9 * (1.0 - f), z_m: 0.15 * f, r_rad: (-2.5 + 5.0 * f) };
        w.port().move_gantry(target).unwrap();
        settle(&mut w);
        let enc = w.port().observe().gantry.position;
        assert!((enc.x_m - target.x_m).abs() < 1e-6 && (enc.z_m - target.z_m).abs() < 1e-6 && (enc.r_rad - target.r_rad).abs() < 1e-5, "{enc:?}");
        let tcp = w.truth().tcp;
        let err = [tcp.translation.x - target.x_m, tcp.translation.y - target.y_m, tcp.translation.z - (z0 - target.z_m)];
        worst = err.iter().fold(worst, |m, e| m.max(e.abs()));
        let r_err = (tcp.rotation.inverse() * nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), target.r_rad)).angle();
        assert!(r_err < 1e-5, "R error {r_err}");
    }
    eprintln!("worst TCP error over 20 moves: {:.4} mm (repeatability ±0.1 mm)", worst * 1e3);
    assert!(worst <= 1e-4 + 2e-6 && worst > 1e-5, "{worst}");
}

#[test]
fn a_move_takes_the_trapezoidal_time_of_the_speed_and_acceleration_limits() {
    let s = Scenario::default_embedded().unwrap();
    let mut w = World::for_trial(&s, 0).unwrap();
    let start = w.port().observe().gantry.position;
    w.port().move_gantry(GantryTarget { x_m: start.x_m - 0.5, ..start }).unwrap();
    let t = settle(&mut w);
    // 0.5 m at 1 m/s and 5 m/s²: 0.2 s up, 0.3 s cruising, 0.2 s down (seen to a step or two).
    eprintln!("0.5 m move: {t:.4} s (0.7 s expected)");
    assert!((t - 0.7).abs() <= 2.0 / 240.0, "{t}");
    let here = w.port().observe().gantry.position;
    w.port().move_gantry(GantryTarget { z_m: 0.01, ..here }).unwrap();
    let t = settle(&mut w);
    // 10 mm is a triangle: 2·sqrt(0.01/5) s.
    assert!((t - 2.0 * (0.01f64 / 5.0).sqrt()).abs() <= 2.0 / 240.0, "{t}");
}

#[test]
fn a_target_outside_the_travel_is_refused_naming_the_axis_and_the_limit() {
    let s = Scenario::default_embedded().unwrap();
    let mut w = World::for_trial(&s, 0).unwrap();
    let ok = GantryTarget { x_m: 0.5, y_m: 0.0, z_m: 0.1, r_rad: 0.0 };
    let cases = [
        (GantryTarget { x_m: 1.3, ..ok }, Axis::X, "1200"),
        (GantryTarget { y_m: -1.25, ..ok }, Axis::Y, "-1200"),
        (GantryTarget { z_m: 0.21, ..ok }, Axis::Z, "200"),
        (GantryTarget { r_rad: 3.3, ..ok }, Axis::R, "180"),
    ];
    for (target, axis, limit) in cases {
        let e = w.port().move_gantry(target).unwrap_err();
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(matches!(e, CommandError::OutOfTravel { axis: a, .. } if a == axis), "{e:?}");
        assert!(msg.contains(&format!("gantry {axis} ")) && msg.contains(limit) && msg.contains(axis.unit()), "{msg}");
    }
    assert!(w.port().observe().gantry.in_position, "a refused target does not move the gantry");
    assert!(matches!(w.port().move_gantry(GantryTarget { x_m: f64::NAN, ..ok }), Err(CommandError::NonFinite { .. })));
}
