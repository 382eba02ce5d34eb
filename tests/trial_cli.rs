//! `celltwin run`: the summary on stdout with `--json`, `summary.json`, `trials.jsonl` with one
//! line per trial, renders of failures and a few successes, and the exit codes (1 when the
//! acceptance is missed, 2 for a scenario that does not exist).

use std::process::Command;

fn celltwin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_celltwin"))
}

#[test]
fn run_json_prints_the_summary_and_writes_the_records_and_renders() {
    let out = tempfile::tempdir().unwrap();
    let o = celltwin().args(["run", "--trials", "2", "--seed", "5", "--json", "--out"]).arg(out.path()).output().unwrap();
    assert!(o.status.code() == Some(0) || o.status.code() == Some(1), "{:?}: {}", o.status, String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["trials"], 2);
    for key in ["successes", "success_rate", "failures", "wall_s", "place_error_deg"] {
        assert!(summary.get(key).is_some(), "no `{key}` in {summary}");
    }
    for stat in ["max", "mean", "std", "p95", "p99"] {
        assert!(summary["place_error_mm"]["x"][stat].is_number() && summary["place_error_mm"]["y"][stat].is_number(), "place_error_mm.{{x,y}}.{stat}");
    }
    assert_eq!(o.status.code() == Some(0), summary["acceptance"]["met"] == true);
    let jsonl = std::fs::read_to_string(out.path().join("trials.jsonl")).unwrap();
    assert_eq!(jsonl.lines().count(), 2);
    let on_disk: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(on_disk["trials"], 2);
    let renders = std::fs::read_dir(out.path().join("renders")).unwrap().count();
    assert!(renders >= 1, "a few successes are drawn too");
}

#[test]
fn a_missed_acceptance_exits_1_and_a_missing_scenario_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let strict = dir.path().join("strict.toml");
    let text = celltwin::scenario::DEFAULT_SCENARIO.replace("place_tolerance_mm = 1.5", "place_tolerance_mm = 0.001");
    std::fs::write(&strict, text.replace("frames = [\"frame-a\"]", &format!("frames = [{:?}]", concat!(env!("CARGO_MANIFEST_DIR"), "/assets/frames/frame-a.toml")))).unwrap();
    let o = celltwin().args(["run", "--trials", "1", "--out"]).arg(dir.path().join("out")).arg(&strict).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("placed_out_of_tolerance"));
    let o = celltwin().args(["run", "no-such-scenario.toml", "--out"]).arg(dir.path().join("none")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
}
