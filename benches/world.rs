//! Simulated seconds per wall second of the physics world.
//!
//! - `gantry_cell`: seed 000's cell with one pallet clamped at the loading station and its frame
//!   held by the suction head while the gantry shuttles between two poses at its limits.
//! - `busy_cell`: ten pallets with frames queueing against the loading stopper on a running belt,
//!   the gantry shuttling and the UR5 moving between two joint vectors.
//!
//! Each iteration simulates one second (240 steps); criterion's element throughput is steps per
//! second, and the bench also prints the real-time factor directly.

use std::time::Instant;

use celltwin::scenario::Scenario;
use celltwin::port::{ArmIo, CellIo, GantryTarget, Station};
use celltwin::world::{DT_S, World};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const STEPS_PER_S: u64 = (1.0 / DT_S) as u64;
const SHUTTLE: [GantryTarget; 2] = [
    GantryTarget { x_m: 0.9, y_m: 0.4, z_m: 0.0, r_rad: 1.5 },
    GantryTarget { x_m: 0.6, y_m: 0.0, z_m: 0.0, r_rad: 0.0 },
];
const ARM: [[f64; 6]; 2] = [[0.3, -1.0, 0.8, -0.5, 1.0, 0.2], [-0.4, -1.4, 1.2, -1.0, 1.4, -0.3]];

fn gantry_cell() -> World {
    let s = Scenario::default_embedded().unwrap();
    let mut w = World::for_trial(&s, 0).unwrap();
    w.add_pallet(-0.15, Some(0)).unwrap();
    w.run_for(5.0);
    let mut port = w.port();
    port.set_clamp(Station::Loading, true);
    let frame = w.truth().frames[0].pose;
    let z = s.spec.gantry.z_zero_height_mm * 1e-3 - (frame.translation.z + s.frames[0].thickness_m);
    // frame-a's clear spot for the nozzle square: turned 45° about the outline centre.
    let target = GantryTarget { x_m: frame.translation.x, y_m: frame.translation.y, z_m: z, r_rad: frame.rotation.euler_angles().2 + 0.785 };
    w.port().move_gantry(target).unwrap();
    w.run_for(1.0);
    w.port().set_vacuum(true);
    w.run_for(0.1);
    assert!(w.truth().seal.holding.is_some(), "the bench carries a held frame: {:?}", w.truth().seal);
    w
}

fn busy_cell() -> World {
    let mut s = Scenario::default_embedded().unwrap();
    s.spec.ur5.enabled = true;
    s.spec.conveyor.length_mm = 4000.0;
    let mut w = World::for_trial(&s, 0).unwrap();
    for i in 0..10 {
        w.add_pallet(-0.1 - 0.19 * i as f64, Some(0)).unwrap();
    }
    w.run_for(2.0);
    w
}

/// One simulated second: a new gantry (and arm) target, then 240 steps.
fn simulate_second(w: &mut World, k: &mut usize, arm: bool) {
    *k += 1;
    let mut port = w.port();
    port.move_gantry(SHUTTLE[*k % 2]).unwrap();
    if arm {
        port.move_arm(ARM[*k % 2], 0.0).unwrap();
    }
    for _ in 0..STEPS_PER_S {
        w.step();
    }
}

fn real_time_factor(name: &str, w: &mut World, arm: bool) {
    let mut k = 0;
    let t = Instant::now();
    let seconds = 10;
    for _ in 0..seconds {
        simulate_second(w, &mut k, arm);
    }
    let wall = t.elapsed().as_secs_f64();
    eprintln!("{name}: {:.0}× real time ({seconds} simulated s in {wall:.3} s wall)", seconds as f64 / wall);
}

fn bench(c: &mut Criterion) {
    real_time_factor("gantry_cell", &mut gantry_cell(), false);
    real_time_factor("busy_cell", &mut busy_cell(), true);
    let mut group = c.benchmark_group("world");
    group.sample_size(10).throughput(Throughput::Elements(STEPS_PER_S));
    for (name, make, arm) in [("gantry_cell", gantry_cell as fn() -> World, false), ("busy_cell", busy_cell, true)] {
        let mut w = make();
        let mut k = 0;
        group.bench_function(format!("{name}_1_simulated_s"), |b| b.iter(|| simulate_second(&mut w, &mut k, arm)));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
