//! The UR5 from assets/ur5.urdf as a Rapier multibody: tool0 matches the DH forward kinematics,
//! and the position motors hold a pose under gravity.

use celltwin::scenario::Scenario;
use celltwin::control::arm::ArmModel;
use celltwin::port::{ArmIo, CommandError};
use celltwin::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn arm_world() -> World {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.ur5.enabled = true;
    World::for_trial(&s, 0).unwrap()
}

#[test]
fn tool0_of_the_multibody_matches_dh_forward_kinematics_for_100_random_joint_vectors() {
    let mut w = arm_world();
    let base = w.arm_base_pose().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let (mut worst_mm, mut worst_mrad) = (0.0f64, 0.0f64);
    for _ in 0..100 {
        let q: [f64; 6] = std::array::from_fn(|i| rng.random_range(-1.0..1.0) * if i == 2 { 3.0 } else { 6.2 });
        w.set_arm_joints(q).unwrap();
        let enc = w.port().observe_arm().unwrap().joints_rad;
        for (a, b) in enc.iter().zip(&q) {
            assert!((a - b).abs() < 1e-5, "encoder {enc:?} vs {q:?}");
        }
        let sim = w.truth().arm_tool0.unwrap();
        let dh = base * ArmModel::ur5().forward(&q);
        let e = dh.inverse() * sim;
        worst_mm = worst_mm.max(e.translation.vector.norm() * 1e3);
        worst_mrad = worst_mrad.max(e.rotation.angle() * 1e3);
    }
    let base_after = w.arm_base_pose().unwrap();
    assert!((base_after.translation.vector - nalgebra::Vector3::new(1.0, 0.35, 0.0)).norm() < 1e-6, "{base_after:?}");
    assert!((base_after.rotation.angle() - std::f64::consts::PI).abs() < 1e-6, "the base stays where the scenario mounts it");
    eprintln!("tool0 vs DH over 100 joint vectors: worst {worst_mm:.5} mm, {worst_mrad:.5} mrad");
    assert!(worst_mm < 0.1 && worst_mrad < 0.1);
}

#[test]
fn the_arm_holds_a_pose_under_gravity_within_one_milliradian() {
    let mut w = arm_world();
    for q in [[0.0, -1.2, 1.0, -1.4, -1.57, 0.0], [1.0, -0.3, -0.5, 0.4, 1.2, -2.0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]] {
        w.set_arm_joints(q).unwrap();
        w.run_for(2.0);
        let enc = w.port().observe_arm().unwrap().joints_rad;
        let worst = enc.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        eprintln!("{q:?}: worst joint error after 2 s {:.4} mrad", worst * 1e3);
        assert!(worst < 1e-3, "{enc:?}");
    }
}

#[test]
fn the_arm_follows_joint_targets_and_refuses_ones_past_its_limits() {
    let mut w = arm_world();
    let q = [0.5, -1.0, 0.8, -0.9, -1.2, 0.3];
    w.port().move_arm(q, 0.0).unwrap();
    w.run_for(3.0);
    let enc = w.port().observe_arm().unwrap().joints_rad;
    let worst = enc.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!("after a 3 s move: worst joint error {:.4} mrad", worst * 1e3);
    assert!(worst < 1e-3, "{enc:?}");
    let e = w.port().move_arm([0.0, 0.0, 3.5, 0.0, 0.0, 0.0], 0.0).unwrap_err();
    assert!(matches!(e, CommandError::JointOutOfRange { joint: 3, .. }), "{e}");
    let mut plain = World::for_trial(&Scenario::default_embedded().unwrap(), 0).unwrap();
    assert_eq!(plain.port().move_arm(q, 0.0), Err(CommandError::NoArm));
}

#[test]
fn a_servo_command_moves_the_setpoints_linearly_over_its_duration() {
    let mut w = arm_world();
    let (q0, q1) = ([0.0, -1.2, 1.0, -1.4, -1.57, 0.0], [0.2, -1.1, 0.9, -1.3, -1.47, 0.1]);
    w.set_arm_joints(q0).unwrap();
    w.port().move_arm(q1, 0.5).unwrap();
    w.run_for(0.25);
    let mid = w.port().observe_arm().unwrap().joints_rad;
    // The drives' reference filter (6 Hz, critically damped, rates fed forward) leaves a transient
    // of a few mrad on these 0.2–0.4 rad/s ramps; a step instead of a ramp would be 100 mrad off.
    for j in 0..6 {
        let want = (q0[j] + q1[j]) / 2.0;
        assert!((mid[j] - want).abs() < 4e-3, "joint {j} at {} halfway, not {want}", mid[j]);
    }
    w.run_for(0.35);
    let end = w.port().observe_arm().unwrap().joints_rad;
    assert!(end.iter().zip(&q1).all(|(a, b)| (a - b).abs() < 1e-3), "{end:?}");
    assert!(matches!(w.port().move_arm(q1, f64::NAN), Err(CommandError::NonFinite { .. })));
}

#[test]
fn in_a_ur5_cell_the_suction_cup_on_the_tool_picks_a_frame_from_the_stopped_belt() {
    use celltwin::scenario::CellKind;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.cell = CellKind::Ur5;
    s.spec.ur5.enabled = true;
    s.spec.conveyor.speed_mm_s = 0.0;
    let tool_m = s.spec.ur5.tool_length_mm * 1e-3;
    let mut w = World::for_trial(&s, 0).unwrap();
    let l = &s.spec.layout;
    w.add_frame_at(0, Isometry3::translation(l.loading_station_mm[0] * 1e-3, l.loading_station_mm[1] * 1e-3, l.belt_height_mm * 1e-3)).unwrap();
    w.run_for(0.2);
    let base = w.arm_base_pose().unwrap();
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    // The cup on frame-a at (−8, 6) mm: on material, near the centre of mass (one 8 mm cup far
    // from it cannot carry the moment).
    let grip = |w: &World, lift: f64| w.truth().frames[0].pose * Isometry3::translation(-0.008, 0.006, 1.5e-3 + lift);
    let joints_for = |head: Isometry3<f64>| {
        let tool0 = base.inverse() * head * flip * Translation3::new(0.0, 0.0, -tool_m);
        let reference = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0];
        let d = |q: &[f64; 6]| q.iter().zip(&reference).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        ArmModel::ur5().inverse(&tool0, 0.0).into_iter().map(|s| s.joints_rad).min_by(|a, b| d(a).total_cmp(&d(b))).expect("reachable")
    };
    let at = grip(&w, 0.0);
    w.set_arm_joints(joints_for(at)).unwrap();
    w.run_for(0.05);
    let err = (w.truth().suction_head.translation.vector - at.translation.vector).norm();
    assert!(err < 2e-4, "the cup reaches the grip within {err} m");
    w.port().set_suction(true);
    w.step();
    let seal = w.truth().seal;
    eprintln!("UR5 grip: cup {:.4} mm from target, seal {:?}", err * 1e3, seal.fractions);
    assert!(seal.holding.is_some() && seal.fractions[0] == 1.0, "{seal:?}");
    assert!(w.port().observe_arm().unwrap().cup_sealed);
    // Lift 50 mm in 1 s on a smooth ramp, a servo command per step.
    let (q0, q1) = (joints_for(at), joints_for(Isometry3::translation(0.0, 0.0, 0.05) * at));
    for k in 1..=240 {
        let f = k as f64 / 240.0;
        let s = f * f * (3.0 - 2.0 * f);
        w.port().move_arm(std::array::from_fn(|i| q0[i] + (q1[i] - q0[i]) * s), 1.0 / 240.0).unwrap();
        w.step();
    }
    w.run_for(0.5);
    let t = w.truth();
    eprintln!("lifted: frame at z = {:.2} mm, still held {}", t.frames[0].pose.translation.z * 1e3, t.seal.holding.is_some());
    assert!(t.seal.holding.is_some() && t.frames[0].pose.translation.z > l.belt_height_mm * 1e-3 + 0.045);
}
