//! `celltwin run` on a UR5 conveyor scenario: the summary, `trials.jsonl` (one part a line, the
//! same bytes for the same seed), the tracking-error plot and the HTML report, and the exit codes
//! (1 when the acceptance is missed, 2 for `--strategy` on a gantry scenario and for `sweep` of a
//! UR5 scenario).

use std::path::Path;
use std::process::Command;

const SCENARIO: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/ur5-conveyor-40.toml");

fn celltwin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_celltwin"))
}

fn run_two_parts(scenario: &Path, out: &Path) -> std::process::Output {
    celltwin().args(["run", "--trials", "2", "--strategy", "pid", "--quiet", "--json", "--out"]).arg(out).arg(scenario).output().unwrap()
}

#[test]
fn a_ur5_run_writes_summary_records_plot_and_report_and_the_same_seed_gives_the_same_records() {
    let dir = tempfile::tempdir().unwrap();
    let first = dir.path().join("first");
    let o = run_two_parts(Path::new(SCENARIO), &first);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((summary["parts"].as_u64(), summary["successes"].as_u64(), summary["strategy"].as_str()), (Some(2), Some(2), Some("pid")), "{summary}");
    assert!(summary["tracking_error_at_grasp_mm"]["max"].as_f64().unwrap() <= 1.0, "{summary}");
    assert!(summary["detection_error_mm"]["max"].as_f64().unwrap() <= 0.5, "{summary}");
    assert!(summary["real_time_factor"].as_f64().unwrap() > 0.0 && summary["acceptance"]["met"] == true);
    let records = std::fs::read(first.join("trials.jsonl")).unwrap();
    assert_eq!(records.iter().filter(|&&b| b == b'\n').count(), 2);
    let plot = image::open(first.join("tracking-error.png")).unwrap();
    assert_eq!((plot.width(), plot.height()), (720, 420));
    let html = std::fs::read_to_string(first.join("report.html")).unwrap();
    assert!(html.contains("Tracking error against time") && html.contains("data:image/png;base64,"), "the report embeds the plot");

    // The same seed with a tracking threshold no grasp can meet: the same records, exit 1.
    let text = std::fs::read_to_string(SCENARIO).unwrap().replace("[acceptance]\n", "[acceptance]\nmax_tracking_error_mm = 0.0001\n");
    let assets = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/frames");
    let text = text.replace("frames = [\"block-40\", \"block-40\", \"block-40\", \"frame-a\", \"frame-b\"]", &format!("frames = [\"{assets}/block-40.toml\", \"{assets}/block-40.toml\", \"{assets}/block-40.toml\", \"{assets}/frame-a.toml\", \"{assets}/frame-b.toml\"]"));
    let strict = dir.path().join("strict.toml");
    std::fs::write(&strict, text).unwrap();
    let second = dir.path().join("second");
    let o = run_two_parts(&strict, &second);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("tracking error at the grasp"));
    assert!(std::fs::read(second.join("trials.jsonl")).unwrap() == records, "same seed, same trials.jsonl");
}

#[test]
fn strategy_on_a_gantry_scenario_and_sweep_of_a_ur5_scenario_are_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = celltwin().args(["run", "--strategy", "pid", "--out"]).arg(dir.path().join("g")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--strategy is for a UR5 scenario"));
    let o = celltwin().args(["sweep", "--out"]).arg(dir.path().join("s")).arg(SCENARIO).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("celltwin run"));
}
