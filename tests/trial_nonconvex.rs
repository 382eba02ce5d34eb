//! Issue 11 in the closed loop, on the cell of scenarios/grasping-4x50.toml: frames whose outlines
//! have notches, an end notch, a tab, antenna breaks, or look nearly the same turned by 180°
//! (scenarios/nonconvex.toml) are located, picked and placed; a frame loaded the wrong way
//! round is placed the right way round; a frame that looks the same turned by 180° is refused
//! before any trial, with the reason.
//!
//! CI runs a few trials per model; the issue's 500 per model are
//! `celltwin run scenarios/nonconvex.toml` (and `--locate template`), or
//! `cargo test --release --test trial_nonconvex -- --ignored --nocapture`.

use std::path::PathBuf;
use std::process::Command;

use celltwin::control::ControlError;
use celltwin::control::guidance::wrap_deg;
use celltwin::scenario::Scenario;
use celltwin::trial::{OutcomeClass, PipelineOptions, TrialError, Twin};
use celltwin::control::LocateMethod;

fn scenario() -> Scenario {
    Scenario::load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/nonconvex.toml")).unwrap()
}

/// Runs `trials` trials and asserts each one placed within `max_mm` and `max_deg` (the issue's
/// 0.3 mm and 0.1°); returns the worst place errors (mm, degrees).
fn assert_placed(twin: &Twin, trials: std::ops::Range<u64>, max_mm: f64, max_deg: f64) -> (f64, f64) {
    let (mut worst_mm, mut worst_deg) = (0.0f64, 0.0f64);
    for i in trials {
        let r = twin.run_trial(i).unwrap().record;
        assert_eq!(r.outcome.class, OutcomeClass::Success, "trial {i} ({}): {:?}", r.model, r.outcome);
        // The placed pose is the frame's relative to the fixture.
        let p = r.truth.placed.unwrap();
        let (dx, dy, da) = (p.x_mm, p.y_mm, wrap_deg(p.yaw_deg));
        assert!(dx.abs().max(dy.abs()) <= max_mm && da.abs() <= max_deg, "trial {i} ({}): placed {dx:+.3} mm, {dy:+.3} mm, {da:+.4}°", r.model);
        worst_mm = worst_mm.max(dx.abs()).max(dy.abs());
        worst_deg = worst_deg.max(da.abs());
    }
    (worst_mm, worst_deg)
}

#[test]
fn every_non_convex_frame_model_is_placed_within_a_third_of_a_millimetre() {
    let s = scenario();
    for locate in [LocateMethod::Outline, LocateMethod::Template] {
        let twin = Twin::new(&s, PipelineOptions { locate, ..PipelineOptions::default() }).unwrap();
        let trials = if locate == LocateMethod::Outline { 0..15 } else { 15..25 };
        let (mm, deg) = assert_placed(&twin, trials, 0.3, 0.1);
        eprintln!("{locate:?}: worst place error {mm:.3} mm, {deg:.4}°");
    }
}

/// The nearly symmetric frame-i (told by its holes) and the tabbed frame-g (told by its outline)
/// laid in the pocket turned by 180° half of the time.
#[test]
fn frames_loaded_the_wrong_way_round_are_placed_the_right_way_round() {
    let mut s = scenario();
    s.frames.retain(|m| m.name == "frame-i" || m.name == "frame-g");
    s.spec.placement.turned_fraction = 0.5;
    for locate in [LocateMethod::Outline, LocateMethod::Template] {
        let twin = Twin::new(&s, PipelineOptions { locate, ..PipelineOptions::default() }).unwrap();
        let mut turned = 0;
        for i in 0..8 {
            let r = twin.run_trial(i).unwrap().record;
            let yaw = r.truth.frame_at_capture.unwrap().yaw_deg;
            turned += (yaw.abs() > 90.0) as usize;
            assert_eq!(r.outcome.class, OutcomeClass::Success, "trial {i} ({}, laid at {yaw:+.1}°, {locate:?}): {:?}", r.model, r.outcome);
            let placed = r.truth.placed.unwrap().yaw_deg;
            assert!(wrap_deg(placed).abs() < 0.1, "trial {i}: placed at {placed:+.3}° on the fixture");
        }
        assert!(turned >= 2, "only {turned} of 8 frames were laid turned");
    }
}

const SYMMETRIC: &str = r#"name = "frame-symmetric"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 144.0
width_mm = 68.0
corner_radius_mm = 7.0
[[holes]]
kind = "rect"
center_mm = [46.0, 0.0]
size_mm = [24.0, 30.0]
corner_radius_mm = 3.0
[[holes]]
kind = "rect"
center_mm = [-46.0, 0.0]
size_mm = [24.0, 30.0]
corner_radius_mm = 3.0
[[holes]]
kind = "circle"
center_mm = [20.0, 26.0]
radius_mm = 1.0
[[holes]]
kind = "circle"
center_mm = [-20.0, -26.0]
radius_mm = 1.0
"#;

#[test]
fn a_frame_that_looks_the_same_turned_by_180_is_refused_before_the_trials() {
    let dir = tempfile::tempdir().unwrap();
    let frame = dir.path().join("frame-symmetric.toml");
    std::fs::write(&frame, SYMMETRIC).unwrap();
    let mut s = scenario();
    s.frames = vec![celltwin::scenario::FrameModel::load(&frame).unwrap()];
    match Twin::new(&s, PipelineOptions::default()) {
        Err(TrialError::Control(ControlError::SymmetricFrame { model, outline_asymmetry, hole_asymmetry })) => {
            assert_eq!(model, "frame-symmetric");
            assert!(outline_asymmetry < 0.01 && hole_asymmetry < 0.01, "{outline_asymmetry} {hole_asymmetry}");
        }
        other => panic!("expected the symmetric frame to be refused, got {:?}", other.map(|_| ())),
    }
    // The command line says why, with exit code 2, before any trial; `check` refuses it too.
    let text = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/nonconvex.toml")).unwrap();
    let scenario_path = dir.path().join("symmetric.toml");
    std::fs::write(&scenario_path, text.replace("frames = [\"frame-e\", \"frame-f\", \"frame-g\", \"frame-h\", \"frame-i\"]", "frames = [\"frame-symmetric.toml\"]")).unwrap();
    let bin = env!("CARGO_BIN_EXE_celltwin");
    let out = Command::new(bin).args(["run", scenario_path.to_str().unwrap(), "--trials", "2", "--out", dir.path().join("out").to_str().unwrap()]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("frame-symmetric") && stderr.contains("turned by 180°"), "{stderr}");
    assert!(!dir.path().join("out/trials.jsonl").exists() || std::fs::read_to_string(dir.path().join("out/trials.jsonl")).unwrap().is_empty());
    for file in [&frame, &scenario_path] {
        let out = Command::new(bin).args(["check", file.to_str().unwrap()]).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stderr).contains("turned by 180°"));
    }
}

#[test]
#[ignore = "issue-11 figures: 500 trials per model and locate; run with --release --ignored --nocapture"]
fn five_hundred_trials_per_non_convex_model() {
    let s = scenario();
    for locate in [LocateMethod::Outline, LocateMethod::Template] {
        let twin = Twin::new(&s, PipelineOptions { locate, ..PipelineOptions::default() }).unwrap();
        let (mm, deg) = assert_placed(&twin, 0..u64::from(s.spec.trials), 0.3, 0.1);
        eprintln!("{locate:?}: {} trials, worst place error {mm:.3} mm, {deg:.4}°", s.spec.trials);
    }
}
