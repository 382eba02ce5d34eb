//! The UR5 conveyor cell in the closed loop: a few parts on the belt, detected, tracked, picked
//! and placed in their bins, for both tracking strategies.

use celltwin::control::tracking::detect::DepthSource;
use celltwin::scenario::{Scenario, TrackingStrategy};
use celltwin::trial::ur5::{PartClass, Ur5Options, Ur5Twin};

fn scenario(parts: u32) -> Scenario {
    let mut s = Scenario::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ur5-conveyor-40.toml"))).unwrap();
    s.spec.trials = parts;
    s.spec.consecutive_loads = parts;
    s
}

#[test]
fn a_few_parts_are_picked_into_their_bins_by_conveyor_tracking_and_by_the_pid_chase() {
    let s = scenario(2);
    for strategy in [TrackingStrategy::Conveyor, TrackingStrategy::Pid] {
        let twin = Ur5Twin::new(&s, Ur5Options { depth: DepthSource::Stereo, strategy: Some(strategy) }).unwrap();
        let run = twin.run_group(0).unwrap();
        for p in &run.parts {
            let r = &p.record;
            eprintln!("{strategy:?} part {} ({}): {:?} {} det {:?} mm, grasp {:?} mm, cycle {:?} s", r.trial, r.model, r.outcome.class, r.outcome.cause, r.detection_error_mm, r.tracking_error_at_grasp_mm, r.cycle_s);
        }
        eprintln!("simulated {:.1} s in {:.1} s wall ({:?})", run.simulated_s, run.wall.total_s, run.wall);
        let ok = run.parts.iter().filter(|p| p.record.outcome.class == PartClass::Success).count();
        assert_eq!(ok, run.parts.len(), "{strategy:?}");
    }
}
