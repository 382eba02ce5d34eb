//! The sweep on the real closed loop: records with the trial's measurements and truth, renders,
//! and the same bytes on one and two threads.

use std::path::PathBuf;

use celltwin::sweep::{self, Axis, ClosedLoop, Plan, ScenarioSource, Shard, SweepOptions, files};

#[test]
fn a_closed_loop_sweep_gives_the_same_records_on_one_and_two_threads() {
    let src = ScenarioSource::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")).unwrap();
    let axes: Vec<Axis> = vec!["trials=3".parse().unwrap()];
    let plan = Plan::new(vec![src], axes, 1).unwrap();
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (dir, jobs) in [(a.path(), 1), (b.path(), 2)] {
        sweep::run(&plan, &ClosedLoop::default(), dir, &SweepOptions { jobs, shard: Shard::ALL, resume: false }, &mut |_| {}).unwrap();
    }
    let text = std::fs::read_to_string(a.path().join(files::TRIALS)).unwrap();
    assert_eq!(text, std::fs::read_to_string(b.path().join(files::TRIALS)).unwrap());
    let records = sweep::read_records(a.path()).unwrap();
    assert_eq!(records.len(), 3);
    for r in &records {
        let o = &r.outcome;
        assert_eq!(o.success, o.failure.is_none(), "{r:?}");
        assert!(o.placement_dx_mm.is_some() && o.cycle_s.is_some(), "{r:?}");
        assert!(o.extra.contains_key("truth") && o.extra.contains_key("pipeline"), "the trial's own record is kept");
    }
    let first = &records[0];
    assert!(first.render.as_ref().is_some_and(|p| a.path().join(p).exists()), "trial 0 is rendered for comparison");
}
