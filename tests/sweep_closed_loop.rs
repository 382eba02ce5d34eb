//! The sweep on the real closed loop: records with the trial's measurements and truth, renders,
//! the same bytes on one and two threads (also when two trials run as consecutive loads in one
//! world), and one render device for all scenario instances.

use std::path::PathBuf;

use celltwin::render::Antialiasing;
use celltwin::sweep::{self, Axis, ClosedLoop, Plan, ScenarioSource, Shard, SweepOptions, files};

#[test]
fn a_closed_loop_sweep_gives_the_same_records_on_one_and_two_threads_on_one_render_device() {
    let src = ScenarioSource::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")).unwrap();
    let axes: Vec<Axis> = vec!["trials=2".parse().unwrap(), "consecutive_loads=2".parse().unwrap()];
    let plan = Plan::new(vec![src], axes, 2).unwrap();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let runner = ClosedLoop::default();
    for (dir, jobs) in [(a.path(), 1), (b.path(), 2)] {
        sweep::run(&plan, &runner, dir, &SweepOptions { jobs, shard: Shard::ALL, resume: false }, &mut |_| {}).unwrap();
    }
    assert_eq!(runner.renderers.len(), 1, "two seeds, two runs: one device");
    let scenario = celltwin::scenario::Scenario::default_embedded().unwrap();
    let renderer = runner.renderers.get(Antialiasing::from_settings(&scenario.spec.render)).unwrap();
    assert_eq!(renderer.mesh_count(), 0, "every scenario instance released its meshes");
    let text = std::fs::read_to_string(a.path().join(files::TRIALS)).unwrap();
    assert_eq!(text, std::fs::read_to_string(b.path().join(files::TRIALS)).unwrap());
    let records = sweep::read_records(a.path()).unwrap();
    assert_eq!(records.len(), 4);
    for r in &records {
        let o = &r.outcome;
        assert_eq!(o.success, o.failure.is_none(), "{r:?}");
        assert!(o.placement_dx_mm.is_some() && o.cycle_s.is_some(), "{r:?}");
        assert!(o.extra.contains_key("truth") && o.extra.contains_key("pipeline"), "the trial's own record is kept");
    }
    for pair in records.chunks(2) {
        let at = |k: usize, key: &str| pair[k].outcome.extra["pipeline"][key].as_f64().unwrap();
        assert!(at(1, "pallet_in_s") > at(0, "released_s"), "trial 1 of seed {} ran after trial 0, in its world", pair[0].seed);
    }
    let first = &records[0];
    assert!(first.render.as_ref().is_some_and(|p| a.path().join(p).exists()), "trial 0 is rendered for comparison");
}
