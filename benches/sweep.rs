//! The sweep machinery's own cost per trial (planning aside): 1,000 trials of a runner that does
//! no work, on 1 and 2 threads, each record appended and flushed, the file sorted at the end.

use std::path::PathBuf;

use celltwin::scenario::Scenario;
use celltwin::sweep::{self, Axis, Plan, RunnerError, ScenarioSource, Shard, SweepOptions, TrialOutcome, TrialRunner};
use criterion::{Criterion, criterion_group, criterion_main};

/// Returns a fixed successful outcome: no trial is simulated.
struct NoWork;

impl TrialRunner for NoWork {
    type Prepared = ();

    fn prepare(&self, _: &Scenario) -> Result<(), RunnerError> {
        Ok(())
    }

    fn run(&self, (): &(), trial: u64) -> Result<TrialOutcome, RunnerError> {
        let e = trial as f64 * 1e-4;
        Ok(TrialOutcome {
            success: true,
            failure: None,
            cause: None,
            place_error_mm_x: Some(e),
            place_error_mm_y: Some(-e),
            place_error_deg: Some(e / 10.0),
            cycle_s: Some(4.2),
            placement_dx_mm: Some(1.0),
            placement_dy_mm: Some(-1.0),
            placement_angle_deg: Some(2.0),
            extra: Default::default(),
            render_png: None,
        })
    }
}

fn bench(c: &mut Criterion) {
    let src = ScenarioSource::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")).unwrap();
    let axes: Vec<Axis> = ["placement.angle_deg=2,5", "trials=50"].iter().map(|a| a.parse().unwrap()).collect();
    let plan = Plan::new(vec![src], axes, 10).unwrap();
    assert_eq!(plan.trial_count(), 1000);
    let mut g = c.benchmark_group("sweep");
    g.sample_size(10);
    for jobs in [1, 2] {
        g.bench_function(format!("1000 trials of no work/{jobs} threads"), |b| {
            b.iter(|| {
                let dir = tempfile::tempdir().unwrap();
                sweep::run(&plan, &NoWork, dir.path(), &SweepOptions { jobs, shard: Shard::ALL, resume: false }, &mut |_| {}).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
