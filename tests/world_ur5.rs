//! The UR5 from assets/ur5.urdf as a Rapier multibody: tool0 matches the DH forward kinematics,
//! and the position motors hold a pose under gravity.

use celltwin::scenario::Scenario;
use celltwin::control::arm::ArmModel;
use celltwin::port::{ArmIo, CellIo, CommandError};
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
    w.port().move_arm(q).unwrap();
    w.run_for(3.0);
    let enc = w.port().observe_arm().unwrap().joints_rad;
    let worst = enc.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!("after a 3 s move: worst joint error {:.4} mrad", worst * 1e3);
    assert!(worst < 1e-3, "{enc:?}");
    let e = w.port().move_arm([0.0, 0.0, 3.5, 0.0, 0.0, 0.0]).unwrap_err();
    assert!(matches!(e, CommandError::JointOutOfRange { joint: 3, .. }), "{e}");
    let mut plain = World::for_trial(&Scenario::default_embedded().unwrap(), 0).unwrap();
    assert_eq!(plain.port().move_arm(q), Err(CommandError::NoArm));
}

#[test]
fn in_a_ur5_cell_the_suction_head_on_tool0_picks_a_frame_from_the_fixture() {
    use celltwin::scenario::CellKind;
    use nalgebra::{Isometry3, UnitQuaternion, Vector3};
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.cell = CellKind::Ur5;
    s.spec.ur5.enabled = true;
    let mut w = World::for_trial(&s, 0).unwrap();
    let fixture = w.truth().fixture;
    w.add_frame_at(0, fixture).unwrap();
    w.run_for(0.2);
    let base = w.arm_base_pose().unwrap();
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    // Grip frame-a at (−45, 0) mm: all four cups on material.
    let grip = |lift: f64| w_grip(&w, lift);
    fn w_grip(w: &World, lift: f64) -> Isometry3<f64> {
        w.truth().frames[0].pose * Isometry3::translation(-0.045, 0.0, 1.5e-3 + lift)
    }
    let joints_for = |head: Isometry3<f64>| {
        let tool0 = base.inverse() * head * flip;
        let reference = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0];
        let d = |q: &[f64; 6]| q.iter().zip(&reference).map(|(a, b)| (a - b).powi(2)).sum::<f64>();
        ArmModel::ur5().inverse(&tool0, 0.0).into_iter().map(|s| s.joints_rad).min_by(|a, b| d(a).total_cmp(&d(b))).expect("reachable")
    };
    let at = grip(0.0);
    w.set_arm_joints(joints_for(at)).unwrap();
    w.run_for(0.05);
    let err = (w.truth().suction_head.translation.vector - at.translation.vector).norm();
    assert!(err < 2e-4, "the head reaches the grip within {err} m");
    w.port().set_vacuum(true);
    w.step();
    let seal = w.truth().seal;
    eprintln!("UR5 grip: head {:.4} mm from target, seal {:?}", err * 1e3, seal.fractions);
    assert!(seal.holding.is_some() && seal.fractions.iter().all(|f| *f == 1.0), "{seal:?}");
    // Lift 50 mm in 1 s, the joint targets following a smooth ramp (a stiff position motor
    // given the whole step at once would fling the part).
    let (q0, q1) = (joints_for(at), joints_for(Isometry3::translation(0.0, 0.0, 0.05) * at));
    for k in 1..=240 {
        let f = k as f64 / 240.0;
        let s = f * f * (3.0 - 2.0 * f);
        w.port().move_arm(std::array::from_fn(|i| q0[i] + (q1[i] - q0[i]) * s)).unwrap();
        w.step();
    }
    w.run_for(0.5);
    let t = w.truth();
    eprintln!("lifted: frame at z = {:.2} mm, still held {}", t.frames[0].pose.translation.z * 1e3, t.seal.holding.is_some());
    assert!(t.seal.holding.is_some() && t.frames[0].pose.translation.z > fixture.translation.z + 0.045);
}
