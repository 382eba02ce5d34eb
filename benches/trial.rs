//! Closed-loop trials per second: the 4 × 50 grasping scenario's trials (`grasping-4x50-fast`, no MSAA) (fresh world, one online
//! render, the locate, the cycle's physics) with the renderer, meshes, calibrations and plans
//! built once. Criterion's element throughput is trials per second; the bench also prints the
//! mean wall-clock split by stage.

use std::path::Path;

use celltwin::scenario::Scenario;
use celltwin::trial::{PipelineOptions, Twin};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let scenario = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/grasping-4x50-fast.toml")).unwrap();
    let twin = Twin::new(&scenario, PipelineOptions::default()).unwrap();
    let mut group = c.benchmark_group("trial");
    group.sample_size(10).throughput(Throughput::Elements(4));
    let mut next = 0u64;
    let mut split = [0.0f64; 5];
    let mut runs = 0.0;
    group.bench_function("grasping_4x50_fast_four_trials", |b| {
        b.iter(|| {
            for _ in 0..4 {
                let w = twin.run_trial(next % 200).unwrap().wall;
                next += 1;
                for (acc, v) in split.iter_mut().zip([w.physics_s, w.render_s, w.vision_s, w.planning_s, w.total_s]) {
                    *acc += v;
                }
                runs += 1.0;
            }
        })
    });
    group.finish();
    let [p, r, v, l, t] = split.map(|s| s / runs * 1e3);
    eprintln!("mean per trial over {runs} trials: {t:.1} ms (physics {p:.1}, render {r:.1}, vision {v:.1}, planning {l:.2}) -> {:.1} trials/s", 1e3 / t);
}

criterion_group!(benches, bench);
criterion_main!(benches);
