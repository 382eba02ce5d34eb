//! Progress of `run` and `sweep` on stderr: summary lines when stderr is not a terminal (a CI
//! log), a progress bar when it is, never both, nothing with `--quiet`. Real closed-loop trials,
//! a few of them.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")
}

/// Runs celltwin with stderr piped (not a terminal); returns (exit code, stdout, stderr).
fn celltwin(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).args(args).output().unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The plain progress lines of `label` in `stderr`: `label: D/T trials, S successes, R trials/s, ETA …`.
fn progress_lines<'a>(stderr: &'a str, label: &str) -> Vec<&'a str> {
    stderr.lines().filter(|l| l.starts_with(&format!("{label}: ")) && l.contains(" trials, ") && l.contains(" successes, ") && l.contains(" trials/s, ETA ")).collect()
}

#[test]
fn sweep_and_run_write_progress_lines_to_a_log_and_nothing_when_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    let (code, stdout, stderr) = celltwin(&["sweep", scenario().to_str().unwrap(), "--set", "trials=2", "--jobs", "1", "--out", out.to_str().unwrap()]);
    assert!(matches!(code, Some(0 | 1)), "{stdout}{stderr}");
    let lines = progress_lines(&stderr, "sweep");
    assert!(lines.first().is_some_and(|l| l.starts_with("sweep: 0/2 trials, 0 successes")), "a line when the sweep starts: {stderr}");
    assert!(lines.last().is_some_and(|l| l.starts_with("sweep: 2/2 trials, ")), "a last line with every trial: {stderr}");
    assert!(!stderr.contains('\r') && !stderr.contains("\x1b["), "no bar on a log: {stderr:?}");
    let successes: u64 = lines.last().unwrap().split(", ").nth(1).unwrap().trim_end_matches(" successes").parse().unwrap();
    let records = std::fs::read_to_string(out.join("trials.jsonl")).unwrap();
    assert_eq!(successes as usize, records.matches("\"success\":true").count(), "the successes counted are the records'");

    let run_out = dir.path().join("run");
    let (code, stdout, stderr) = celltwin(&["run", scenario().to_str().unwrap(), "--trials", "1", "--out", run_out.to_str().unwrap()]);
    assert!(matches!(code, Some(0 | 1)), "{stdout}{stderr}");
    assert!(progress_lines(&stderr, "run").last().is_some_and(|l| l.starts_with("run: 1/1 trials, ")), "{stderr}");
    let (code, stdout, stderr) = celltwin(&["run", scenario().to_str().unwrap(), "--trials", "1", "--quiet", "--out", run_out.to_str().unwrap()]);
    assert!(matches!(code, Some(0 | 1)), "{stdout}{stderr}");
    assert!(progress_lines(&stderr, "run").is_empty() && !stderr.contains("trial 0 ("), "--quiet: {stderr}");
}

#[test]
fn run_draws_a_bar_on_a_terminal_and_no_lines() {
    // `script` gives the command a pseudo-terminal (util-linux); without it there is no terminal
    // to test on.
    if Command::new("script").arg("--version").output().is_err() {
        eprintln!("no `script` command: the terminal case is not tested here");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let command = format!("{} run {} --trials 1 --out {}", env!("CARGO_BIN_EXE_celltwin"), scenario().display(), dir.path().join("run").display());
    let out = Command::new("script").args(["-qfec", &command, "/dev/null"]).output().unwrap();
    let screen = String::from_utf8_lossy(&out.stdout);
    assert!(screen.contains("run [") && screen.contains("1/1 trials, ") && screen.contains(" successes, "), "a bar: {screen:?}");
    assert!(progress_lines(&screen, "run").is_empty(), "no summary lines beside the bar: {screen:?}");
}
