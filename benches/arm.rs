//! The UR5's nominal model (`control::arm`): microseconds per forward kinematics, per closed-form
//! inverse kinematics (all solutions) and per nearest-solution choice, over 1,000 random poses
//! cycled; and one planned Cartesian line (a 270 mm move sampled at 100 Hz).

use celltwin::control::arm::trajectory::{CartesianLimits, CartesianLine, JointLimits};
use celltwin::control::arm::ArmModel;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Isometry3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn kinematics(c: &mut Criterion) {
    let arm = ArmModel::ur5();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let qs: Vec<[f64; 6]> = (0..1000).map(|_| std::array::from_fn(|_| rng.random_range(-3.1..3.1))).collect();
    let poses: Vec<_> = qs.iter().map(|q| arm.forward(q)).collect();
    let mut k = 0;
    c.bench_function("arm_forward", |b| {
        b.iter(|| {
            k = (k + 1) % qs.len();
            arm.forward(std::hint::black_box(&qs[k]))
        })
    });
    c.bench_function("arm_inverse_all_solutions", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            arm.inverse(std::hint::black_box(&poses[k]), 0.0)
        })
    });
    c.bench_function("arm_nearest_solution", |b| {
        b.iter(|| {
            k = (k + 1) % poses.len();
            arm.nearest(std::hint::black_box(&poses[k]), &qs[(k + 1) % qs.len()])
        })
    });
    let q0 = [0.2, -1.6, 1.6, -1.57, -1.57, 0.0];
    let from = arm.forward(&q0);
    let to = Isometry3::from_parts(Translation3::from(from.translation.vector + Vector3::new(-0.15, 0.2, -0.1)), from.rotation);
    let jl = JointLimits { speed_rad_s: [3.15, 3.15, 3.15, 3.2, 3.2, 3.2], accel_rad_s2: [15.0; 6] };
    let cl = CartesianLimits { speed_m_s: 0.5, accel_m_s2: 2.0, angular_speed_rad_s: 2.0, angular_accel_rad_s2: 8.0 };
    c.bench_function("arm_cartesian_line_100hz", |b| b.iter(|| CartesianLine::plan(&arm, from, to, q0, Vector3::new(0.04, 0.0, 0.0), &cl, &jl, 0.01).unwrap()));
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
