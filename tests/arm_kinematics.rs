//! The UR5's nominal model (`control::arm`): the closed-form inverse kinematics against forward
//! kinematics over 10,000 random joint vectors, and trajectories that keep their limits, follow
//! their line and are refused where they would hit the cell.

use celltwin::control::arm::collision::{CellObstacles, Obstacle, ToolGeometry};
use celltwin::control::arm::trajectory::{CartesianLimits, CartesianLine, JointLimits, JointMove, PlanError};
use celltwin::control::arm::{ArmModel, tool_down, wrap_pi};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn every_solution_of_10000_random_reachable_poses_reproduces_the_pose_and_the_original_joints_are_among_them() {
    let arm = ArmModel::ur5();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let (mut worst_m, mut worst_rad, mut worst_joint_rad) = (0.0f64, 0.0f64, 0.0f64);
    let mut counts = [0usize; 9];
    for k in 0..10_000 {
        let q: [f64; 6] = std::array::from_fn(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI));
        let pose = arm.forward(&q);
        let solutions = arm.inverse(&pose, q[5]);
        counts[solutions.len()] += 1;
        for s in &solutions {
            let e = arm.forward(&s.joints_rad).inverse() * pose;
            worst_m = worst_m.max(e.translation.vector.norm());
            worst_rad = worst_rad.max(e.rotation.angle());
        }
        let nearest = solutions
            .iter()
            .map(|s| s.joints_rad.iter().zip(&q).map(|(a, b)| wrap_pi(a - b).abs()).fold(0.0, f64::max))
            .fold(f64::INFINITY, f64::min);
        worst_joint_rad = worst_joint_rad.max(nearest);
        assert!(nearest < 1e-9, "pose {k}: the original joints {q:?} are not among {solutions:?} (nearest {nearest:e} rad)");
    }
    eprintln!("10000 poses: solutions per pose {counts:?}; worst FK residual {worst_m:.2e} m, {worst_rad:.2e} rad; worst original-joint match {worst_joint_rad:.2e} rad");
    assert!(worst_m <= 1e-9 && worst_rad <= 1e-9, "{worst_m} m, {worst_rad} rad");
}

fn limits() -> (JointLimits, CartesianLimits) {
    (
        JointLimits { speed_rad_s: [3.15, 3.15, 3.15, 3.2, 3.2, 3.2], accel_rad_s2: [15.0; 6] },
        CartesianLimits { speed_m_s: 0.5, accel_m_s2: 2.0, angular_speed_rad_s: 2.0, angular_accel_rad_s2: 8.0 },
    )
}

#[test]
fn a_joint_move_starts_and_ends_at_rest_together_within_the_limits() {
    let (jl, _) = limits();
    let (from, to) = ([0.0, -1.5, 1.5, -1.57, -1.57, 0.0], [1.2, -1.0, 0.7, -1.2, -1.57, 2.5]);
    let m = JointMove::plan(from, to, &jl).unwrap();
    let n = 4000;
    let dt = m.duration_s() / n as f64;
    let mut last = m.at(0.0);
    for k in 1..=n {
        let now = m.at(k as f64 * dt);
        for j in 0..6 {
            assert!(now.1[j].abs() <= jl.speed_rad_s[j] + 1e-9);
            assert!((now.1[j] - last.1[j]).abs() / dt <= jl.accel_rad_s2[j] * (1.0 + 1e-6) + 1e-6);
        }
        last = now;
    }
    assert_eq!(m.at(m.duration_s()).0, to);
    assert!(m.at(m.duration_s()).1.iter().all(|v| *v == 0.0));
    // Joint 6 travels farthest and sets the time: 2.5 rad at 3.2 rad/s and 15 rad/s² is a
    // trapezoid of 2.5/3.2 + 3.2/15 s.
    assert!((m.duration_s() - (2.5 / 3.2 + 3.2 / 15.0)).abs() < 1e-9, "{}", m.duration_s());
}

#[test]
fn a_cartesian_line_keeps_the_tool_on_the_line_and_the_joints_within_their_speed() {
    let arm = ArmModel::ur5();
    let (jl, cl) = limits();
    let q0 = [0.2, -1.6, 1.6, -1.57, -1.57, 0.0];
    let from = arm.forward(&q0);
    let to = Isometry3::from_parts(Translation3::from(from.translation.vector + Vector3::new(-0.15, 0.2, -0.1)), from.rotation);
    for drift in [Vector3::zeros(), Vector3::new(0.04, 0.0, 0.0)] {
        let line = CartesianLine::plan(&arm, from, to, q0, drift, &cl, &jl, 0.01).unwrap();
        for (k, q) in line.joints.iter().enumerate() {
            let t = k as f64 * line.dt_s;
            let want = line.pose_at(t, drift * t);
            let e = arm.forward(q).inverse() * want;
            assert!(e.translation.vector.norm() < 1e-9 && e.rotation.angle() < 1e-9, "sample {k}");
            if k > 0 {
                let prev = line.joints[k - 1];
                assert!((0..6).all(|j| (q[j] - prev[j]).abs() / line.dt_s <= jl.speed_rad_s[j] * (1.0 + 1e-9)));
            }
        }
        let end = line.pose_at(line.duration_s(), drift * line.duration_s());
        assert!((end.translation.vector - to.translation.vector - drift * line.duration_s()).norm() < 1e-12);
        assert!((line.velocity_at(line.duration_s()) - drift).norm() < 1e-12, "the line ends moving with its frame");
        eprintln!("line of {:.0} mm, drift {:?} m/s: {:.3} s", (to.translation.vector - from.translation.vector).norm() * 1e3, drift, line.duration_s());
    }
}

#[test]
fn a_line_through_the_wrist_singularity_is_slowed_or_refused_never_jumped() {
    let arm = ArmModel::ur5();
    let (jl, cl) = limits();
    // tool0 down; a line across the point where the wrist centre passes over joint 5's axis.
    let q0 = [0.0, -1.4, 1.4, -1.57, 0.3, 0.0];
    let from = arm.forward(&q0);
    let q1 = [0.0, -1.4, 1.4, -1.57, -0.3, 0.0];
    let to = arm.forward(&q1);
    match CartesianLine::plan(&arm, from, to, q0, Vector3::zeros(), &cl, &jl, 0.005) {
        Ok(line) => {
            for w in line.joints.windows(2) {
                assert!((0..6).all(|j| (w[1][j] - w[0][j]).abs() / line.dt_s <= jl.speed_rad_s[j] * (1.0 + 1e-9)));
            }
        }
        Err(e) => assert!(matches!(e, PlanError::JointSpeed { .. }), "{e}"),
    }
}

#[test]
fn a_plan_that_would_put_the_tool_through_the_belt_is_refused() {
    let arm = ArmModel::ur5();
    let (jl, cl) = limits();
    let tool = ToolGeometry::straight(0.1, 0.015, Point3::new(0.0, -0.07, 0.035), 0.02);
    let cell = CellObstacles {
        obstacles: vec![Obstacle { name: "belt".into(), pose: Isometry3::translation(-0.45, 0.0, -0.05), half_extents: Vector3::new(0.25, 0.15, 0.05) }],
        arm_margin_m: 0.02,
        tool_margin_m: 0.0,
    };
    let q0 = arm.nearest(&Isometry3::from_parts(Translation3::new(-0.45, -0.1, 0.3), tool_down(0.0)), &[0.0, -1.5, 1.5, -1.57, -1.57, 0.0]).unwrap();
    let from = arm.forward(&q0);
    let above = Isometry3::from_parts(Translation3::new(-0.45, 0.05, 0.1 + 0.003), from.rotation);
    let through = Isometry3::from_parts(Translation3::new(-0.45, 0.05, 0.1 - 0.01), from.rotation);
    let ok = CartesianLine::plan(&arm, from, above, q0, Vector3::zeros(), &cl, &jl, 0.01).unwrap();
    ok.check_clearance(&arm, &tool, &cell).unwrap();
    let bad = CartesianLine::plan(&arm, from, through, q0, Vector3::zeros(), &cl, &jl, 0.01).unwrap();
    let e = bad.check_clearance(&arm, &tool, &cell).unwrap_err();
    eprintln!("{e}");
    assert!(matches!(e, PlanError::Collision { ref obstacle, .. } if obstacle == "belt"), "{e}");
    let m = JointMove::plan(q0, bad.joints[bad.joints.len() - 1], &jl).unwrap();
    assert!(m.check_clearance(&arm, &tool, &cell, 0.01).is_err());
}
