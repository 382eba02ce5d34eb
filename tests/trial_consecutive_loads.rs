//! Loads one after another in one world (seed 000 §4.5, scenarios/continuous.toml): each pallet
//! flows in after the last has been released, the frame is turned by 90° to the fixture, the head
//! carries its angle from load to load and is brought back to its reference every two loads, and a
//! trial replayed alone gives the same record as in its group.

use std::path::PathBuf;

use celltwin::scenario::Scenario;
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin};

#[test]
fn consecutive_loads_carry_the_head_angle_and_adjust_it_every_two_loads() {
    let mut s = Scenario::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/continuous.toml")).unwrap();
    assert_eq!((s.spec.consecutive_loads, s.spec.suction.adjust_every_loads, s.spec.layout.place_yaw_deg), (4, 2, 90.0));
    s.spec.trials = 4;
    let twin = Twin::new(&s, PipelineOptions::default()).unwrap();
    let runs = twin.run_group(0).unwrap();
    assert_eq!(runs.len(), 4);
    let travel = s.spec.gantry.travel_r_deg;
    for (k, run) in runs.iter().enumerate() {
        let r = &run.record;
        let g = r.pipeline.guidance.unwrap();
        eprintln!(
            "load {k}: {:?}, adjusted {}, pallet in {:.2} s, clamped {:.2} s, released {:.2} s, R at P1 {:+.2}°, at P3 {:+.2}°, placed {:?}",
            r.outcome.class, r.pipeline.head_adjusted, r.pipeline.pallet_in_s.unwrap(), r.pipeline.clamped_s.unwrap(), r.pipeline.released_s.unwrap(), g.p1.r_deg, g.p3.r_deg, r.truth.placed
        );
        assert_eq!(r.outcome.class, OutcomeClass::Success, "load {k}: {:?}", r.outcome);
        assert_eq!(r.pipeline.head_adjusted, k % 2 == 0, "load {k}");
        for angle in [g.p1.r_deg, g.p3.r_deg] {
            assert!((travel[0]..=travel[1]).contains(&angle), "load {k}: R = {angle}° outside the travel");
        }
        assert!((g.p3.r_deg - g.p1.r_deg - 90.0).abs() < 6.0, "load {k}: the frame is turned by 90° to the fixture, not {}", g.p3.r_deg - g.p1.r_deg);
        if k > 0 {
            let before = &runs[k - 1].record;
            assert!(r.pipeline.pallet_in_s.unwrap() > before.pipeline.released_s.unwrap(), "load {k}: its pallet came in before the last was released");
            let left_at = before.pipeline.guidance.unwrap().p3.r_deg;
            if r.pipeline.head_adjusted {
                // Back to the reference, then to the period's start: a quarter turn below it.
                assert!(g.p1.r_deg < -45.0, "load {k}: adjusted, yet picked at {}°", g.p1.r_deg);
            } else {
                assert!((g.p1.r_deg - left_at).abs() < 45.0, "load {k}: the head was left at {left_at}° but picked at {}°", g.p1.r_deg);
            }
        }
    }
    let alone = twin.run_trial(3).unwrap();
    assert_eq!(serde_json::to_string(&alone.record).unwrap(), serde_json::to_string(&runs[3].record).unwrap(), "trial 3 replayed alone");
}
