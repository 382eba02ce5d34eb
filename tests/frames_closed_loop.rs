//! The new frame models of issue 12 in the closed loop, CI-sized: a few trials each in a cell they
//! fit place within tolerance with forensics and no finding, and `celltwin validate` gives a go
//! with its verdict page. The 2,000-trial acceptance runs are `celltwin validate ... --trials 2000`
//! (README: the changeover workflow).

use std::path::Path;
use std::process::{Command, Output};
use std::sync::OnceLock;

use celltwin::scenario::{ASSETS_DIR, FrameModel, Scenario, resolve_frame};
use celltwin::trial::{OutcomeClass, PipelineOptions, Twin};

fn cell(scenario: &str, frames: &[&str]) -> Scenario {
    let mut s = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(scenario)).unwrap();
    s.frames = frames.iter().map(|f| FrameModel::load(&resolve_frame(f, Path::new(ASSETS_DIR))).unwrap()).collect();
    s.spec.frames = frames.iter().map(|f| f.to_string()).collect();
    // Quick calibrations: a coarse camera grid.
    s.spec.calibration.grid_stations = [7, 5];
    s
}

fn sweep(s: &Scenario, trials: u64) {
    let twin = Twin::new(s, PipelineOptions::default()).unwrap();
    for i in 0..trials {
        let r = twin.run_trial(i).unwrap().record;
        eprintln!("{} trial {i}: {:?} {:?}", r.model, r.outcome, r.truth.placed);
        assert_eq!(r.outcome.class, OutcomeClass::Success, "{}: {}", r.model, r.outcome.cause);
        let f = r.forensics.as_ref().expect("every record carries its forensics");
        assert!(f.finding.is_none() && f.chain.settled.is_some() && f.stages.len() == 6, "{f:?}");
    }
}

/// frame-tight is left out: the twin tilts it on the pocket floor (tests/world_frame_flat.rs, a
/// known defect of the world's contacts), so its trials fail for a reason outside the cell.
#[test]
fn the_chamfered_and_the_windowed_frames_place_in_the_4x50_cell() {
    sweep(&cell("grasping-4x50.toml", &["frame-chamfer", "frame-window"]), 4);
}

#[test]
fn the_rim_rider_and_the_long_frame_place_in_the_wide_pocket() {
    sweep(&cell("changeover-wide.toml", &["frame-rim", "frame-long"]), 4);
}

/// `celltwin validate` on frame-chamfer with 3 trials into a temporary directory, run once for
/// the tests that read it: its output and the directory.
fn chamfer_validation() -> &'static (Output, tempfile::TempDir) {
    static RUN: OnceLock<(Output, tempfile::TempDir)> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = tempfile::tempdir().unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_celltwin"))
            .arg("validate")
            .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/frames/frame-chamfer.toml"))
            .args(["--trials", "3", "--out"])
            .arg(out.path())
            .output()
            .unwrap();
        (o, out)
    })
}

#[test]
fn validate_gives_a_go_with_its_verdict_page_for_a_frame_that_fits() {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let (o, out) = chamfer_validation();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}\n{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("verdict: GO") && stdout.contains("95 % Wilson interval") && stdout.contains("robustness margin"), "{stdout}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("validate: 3 closed-loop trials"), "the trial count is said when the trials start");
    let page = std::fs::read_to_string(out.path().join("verdict.html")).unwrap();
    for needle in [">GO<", "Wilson score interval", "robustness margin", "The plan on the frame", "data:image/png;base64", "Error statistics"] {
        assert!(page.contains(needle), "no `{needle}` in the verdict page");
    }
    assert!(!page.contains("src=\"http") && !page.contains("href=\"http"), "the page is self-contained");
    assert_eq!(std::fs::read_to_string(out.path().join("trials.jsonl")).unwrap().lines().count(), 3);
    // Run again into a copy of the directory: the previous validation is replaced.
    let again_dir = tempfile::tempdir().unwrap();
    for f in ["trials.jsonl", "verdict.html"] {
        std::fs::copy(out.path().join(f), again_dir.path().join(f)).unwrap();
    }
    let again = Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("validate").arg(manifest.join("assets/frames/frame-chamfer.toml")).args(["--trials", "2", "--out"]).arg(again_dir.path()).output().unwrap();
    assert_eq!(again.status.code(), Some(0), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read_to_string(again_dir.path().join("trials.jsonl")).unwrap().lines().count(), 2);
}

/// The checks that do not depend on the plan (pocket, fixture, the views) came out the same for
/// the drawing's plan and the photo's: the console says each once. The plan's own checks
/// (holding force, cup angle, clearance) are said for each plan.
#[test]
fn validate_prints_each_fit_check_that_does_not_depend_on_the_plan_once() {
    let (o, _) = chamfer_validation();
    let stdout = String::from_utf8_lossy(&o.stdout);
    for aspect in ["pocket", "fixture", "online view", "offline view"] {
        let lines = stdout.lines().filter(|l| l.split_whitespace().skip(1).collect::<Vec<_>>().join(" ").starts_with(aspect)).count();
        assert_eq!(lines, 1, "`{aspect}` is said {lines} times:\n{stdout}");
    }
    let plans = stdout.lines().filter(|l| l.starts_with("  ") && l.split_whitespace().nth(1) == Some("plan")).count();
    assert!((1..=2).contains(&plans), "the clearance of the drawing's plan, and of the photo's where it differs:\n{stdout}");
    assert_eq!(stdout.matches("fits the cell of").count(), 2, "a verdict line per plan:\n{stdout}");
}
