//! The closed loop with the real renderer and the real vision: a handful of trials of the default
//! scenario place their frames within tolerance, the same seed gives the same records byte for
//! byte (on a renderer of its own and on a shared one), and a frame turned beyond the suction cups' range is classified as such and drawn.

use celltwin::scenario::Scenario;
use celltwin::render::RendererPool;
use celltwin::trial::imaging::Imaging;
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin, overlay};

fn records(twin: &Twin, trials: std::ops::Range<u64>) -> String {
    trials.map(|i| serde_json::to_string(&twin.run_trial(i).unwrap().record).unwrap() + "\n").collect()
}

#[test]
fn a_handful_of_trials_place_their_frames_within_tolerance_and_replay_byte_for_byte_on_a_shared_renderer() {
    let s = Scenario::default_embedded().unwrap();
    let twin = Twin::new(&s, PipelineOptions::default()).unwrap();
    for i in 0..3 {
        let run = twin.run_trial(i).unwrap();
        let r = &run.record;
        let v = r.vision_error.unwrap();
        eprintln!("trial {i}: {:?}, placed {:?}, vision error {v:?}, cycle {:?} s, wall {:?}", r.outcome, r.truth.placed, r.cycle_s, run.wall);
        assert_eq!(r.outcome.class, OutcomeClass::Success, "{:?}", r.outcome);
        assert!(v.x_mm.abs() < 1.0 && v.y_mm.abs() < 1.0 && v.angle_deg.abs() < 0.5, "{v:?}");
        assert!(r.pipeline.switches_at_pick == Some([true; 4]));
    }
    let first = records(&twin, 0..3);
    let pool = RendererPool::default();
    let mut other = s.clone();
    other.frames.reverse();
    // Freed slots on the shared device, for the twin's meshes to reuse.
    drop(Imaging::shared(&pool, &other).unwrap());
    let again = records(&Twin::shared(&pool, &s, PipelineOptions::default()).unwrap(), 0..3);
    assert!(first == again, "the same seed gave different trials.jsonl lines on a shared renderer");
}

#[test]
fn a_frame_turned_beyond_the_cups_range_is_classified_and_drawn() {
    let mut s = Scenario::default_embedded().unwrap();
    // A wide pocket and a misplaced tail of ±25°: the cups adjust by ±15° only.
    s.spec.pallet.size_mm = [230.0, 180.0, 12.0];
    s.spec.pallet.pocket_mm = [210.0, 160.0];
    s.spec.placement.misplaced_fraction = 1.0;
    s.spec.placement.misplaced_angle_deg = 25.0;
    s.spec.placement.misplaced_offset_mm = 1.0;
    let twin = Twin::new(&s, PipelineOptions::default()).unwrap();
    let mut seen = false;
    for i in 0..12 {
        let run = twin.run_trial(i).unwrap();
        let r = &run.record;
        let true_yaw = r.truth.frame_at_capture.unwrap().yaw_deg;
        eprintln!("trial {i}: true yaw {true_yaw:+.2}°, {:?}", r.outcome);
        if r.outcome.class == OutcomeClass::RotationBeyondAdjustRange {
            assert!(true_yaw.abs() > 14.0, "classified beyond range at {true_yaw}°");
            let capture = run.capture.as_ref().unwrap();
            let drawn = overlay::annotate(capture, r, &twin.setup, &twin.scenario, 0);
            assert_eq!(drawn.dimensions(), capture.image.dimensions());
            assert!(drawn.pixels().any(|p| p.0[0] != p.0[1]), "the overlay draws in colour");
            seen = true;
            break;
        }
        if true_yaw.abs() < 14.0 {
            assert_ne!(r.outcome.class, OutcomeClass::RotationBeyondAdjustRange);
        }
    }
    assert!(seen, "no trial of a ±25° tail was turned beyond the ±15° range");
}
