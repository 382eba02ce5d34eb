//! `celltwin run` and `celltwin sweep` on a UR5 conveyor scenario: the summary, `trials.jsonl`
//! (one part a line, the same bytes for the same seed), the tracking-error plot and the HTML
//! report; the sweep's records under its global ids, its summaries, JUnit, resume and report; the
//! exit codes (1 when the acceptance is missed, 2 for `--strategy` on a gantry scenario and for a
//! cell the pipeline cannot set up, which leaves no output behind).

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
fn strategy_on_a_gantry_scenario_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = celltwin().args(["run", "--strategy", "pid", "--out"]).arg(dir.path().join("g")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--strategy is for a UR5 scenario"));
}

#[test]
fn a_ur5_run_whose_waiting_pose_is_out_of_reach_is_refused_and_creates_no_output_directories() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(SCENARIO).unwrap().replace("camera_height_mm = 400.0", "camera_height_mm = 1900.0");
    let assets = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/frames");
    let text = text.replace("frames = [\"block-40\", \"block-40\", \"block-40\", \"frame-a\", \"frame-b\"]", &format!("frames = [\"{assets}/block-40.toml\", \"{assets}/block-40.toml\", \"{assets}/block-40.toml\", \"{assets}/frame-a.toml\", \"{assets}/frame-b.toml\"]"));
    let refused = dir.path().join("refused.toml");
    std::fs::write(&refused, text).unwrap();
    let out = dir.path().join("out");
    let o = run_two_parts(&refused, &out);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("waiting pose"), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!out.exists(), "nothing was written, so no output directory (nor an empty renders/) is left");
}

/// `celltwin sweep` of the 40 mm/s scenario cut to belt runs of two parts, two seeds.
fn sweep_two_belts(out: &Path, extra: &[&str]) -> std::process::Output {
    celltwin().args(["sweep", "--quiet", "--seeds", "2", "--jobs", "2", "--set", "trials=2", "--set", "consecutive_loads=2"]).args(extra).arg("--out").arg(out).arg(SCENARIO).output().unwrap()
}

#[test]
fn a_ur5_sweep_records_every_part_under_the_sweeps_ids_gives_the_same_bytes_twice_and_resumes() {
    use celltwin::sweep::{self, files};
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let junit = dir.path().join("junit.xml");
    let o = sweep_two_belts(&a, &["--junit", junit.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let records = sweep::read_records(&a).unwrap();
    let ids: Vec<(u64, u64, u64)> = records.iter().map(|r| (r.trial_id, r.seed, r.trial)).collect();
    assert_eq!(ids, [(0, 1, 0), (1, 1, 1), (2, 2, 0), (3, 2, 1)], "one record per part, global ids over two seeds' belt runs");
    for r in &records {
        let x = &r.outcome.extra;
        assert!(r.outcome.success, "{r:?}");
        assert!(x["detection_error_mm"].as_f64().is_some_and(|e| e <= 0.5) && x["tracking_error_at_grasp_mm"].as_f64().is_some_and(|e| e <= 1.0), "{x:?}");
        assert_eq!((x["strategy"].as_str(), x["belt_run"].as_u64()), (Some("conveyor"), Some(0)), "the part's own record, its belt run's first trial");
        assert!(x.contains_key("pipeline") && x.contains_key("truth") && x.contains_key("tracking_trace"));
    }
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(a.join(files::SUMMARY_JSON)).unwrap()).unwrap();
    let point = &summary["points"][0];
    assert_eq!((point["trials"].as_u64(), point["successes"].as_u64(), point["accepted"].as_bool()), (Some(4), Some(4), Some(true)), "{point}");
    assert!(point["detection_error_mm"]["max"].as_f64().is_some() && point["tracking_error_at_grasp_mm"]["max"].as_f64().is_some(), "{point}");
    assert!(std::fs::read_to_string(&junit).unwrap().contains("<testcase"), "JUnit written");

    let o = sweep_two_belts(&b, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(b.join(files::TRIALS)).unwrap();
    assert!(std::fs::read(a.join(files::TRIALS)).unwrap() == bytes, "same plan, same trials.jsonl");

    // Seed 2's belt run lost: --resume runs it again and gives the same bytes.
    let text = String::from_utf8(bytes.clone()).unwrap();
    let kept: String = text.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(b.join(files::TRIALS), kept).unwrap();
    let o = sweep_two_belts(&b, &["--resume"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 resumed"), "{}", String::from_utf8_lossy(&o.stdout));
    assert!(std::fs::read(b.join(files::TRIALS)).unwrap() == bytes, "resumed, the same trials.jsonl");

    let o = celltwin().arg("report").arg(&a).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(a.join("report.html")).unwrap();
    assert!(html.contains("detection mm max") && html.contains("tracking at grasp mm max"), "the report shows the UR5 errors");
}
