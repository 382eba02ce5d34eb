//! Closed-loop trials per second on the 4 × 50 grasping experiment (a world per trial or per group
//! of consecutive loads, one online render per load, the locate, the cycle's physics; renderer,
//! meshes, calibrations and plans built once):
//!
//! - `outline`: `scenarios/grasping-4x50.toml` as shipped (the default whole-outline locate);
//! - `template`: the same with seed 000's edge-template locate;
//! - `continuous`: `scenarios/continuous.toml`, four consecutive loads to a world (the pallets
//!   flowing in between, the head adjusted every two loads), run a group at a time.
//!
//! Criterion's element throughput is trials per second; the bench also prints the mean
//! wall-clock split by stage.

use std::path::Path;

use celltwin::control::LocateMethod;
use celltwin::scenario::Scenario;
use celltwin::trial::{PipelineOptions, Twin};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

const TRIALS_PER_ITERATION: u64 = 4;

fn bench_config(c: &mut Criterion, name: &str, file: &str, locate: LocateMethod) {
    let scenario = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(file)).unwrap();
    let twin = Twin::new(&scenario, PipelineOptions { locate, ..PipelineOptions::default() }).unwrap();
    let mut group = c.benchmark_group("trial");
    group.sample_size(10).throughput(Throughput::Elements(TRIALS_PER_ITERATION));
    let (mut next, mut runs, mut split) = (0u64, 0.0, [0.0f64; 5]);
    group.bench_function(name, |b| {
        b.iter(|| {
            let mut done = 0;
            while done < TRIALS_PER_ITERATION {
                for run in twin.run_group(next % u64::from(scenario.spec.trials)).unwrap() {
                    let w = run.wall;
                    (next, done, runs) = (next + 1, done + 1, runs + 1.0);
                    for (acc, v) in split.iter_mut().zip([w.physics_s, w.render_s, w.vision_s, w.planning_s, w.total_s]) {
                        *acc += v;
                    }
                }
            }
        })
    });
    group.finish();
    let [p, r, v, l, t] = split.map(|s| s / runs * 1e3);
    eprintln!("{name}: mean per trial over {runs} trials: {t:.1} ms (physics {p:.1}, render {r:.1}, vision {v:.1}, planning {l:.2}) -> {:.1} trials/s", 1e3 / t);
}

fn bench(c: &mut Criterion) {
    bench_config(c, "outline", "grasping-4x50.toml", LocateMethod::Outline);
    bench_config(c, "template", "grasping-4x50.toml", LocateMethod::Template);
    bench_config(c, "continuous", "continuous.toml", LocateMethod::Outline);
}

criterion_group!(benches, bench);
criterion_main!(benches);
