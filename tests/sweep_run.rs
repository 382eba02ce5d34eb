//! The sweep's mechanics, driven by a stand-in runner (not the closed loop): threads, resume after a
//! kill, shards and merging, summaries, JUnit and the HTML report.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use celltwin::scenario::Scenario;
use celltwin::sweep::{self, Axis, Plan, RunnerError, ScenarioSource, Shard, SweepError, SweepOptions, TrialOutcome, TrialRunner, files};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A deterministic stand-in for the closed loop, for testing the sweep machinery only: it draws a
/// placement from the scenario's play with the trial's seeded RNG, fails a rotation beyond the
/// suction cups' range or an error beyond tolerance, and returns a small PNG for each failure.
struct TestRunner;

impl TrialRunner for TestRunner {
    type Prepared = Scenario;

    fn prepare(&self, s: &Scenario) -> Result<Scenario, RunnerError> {
        Ok(s.clone())
    }

    fn run(&self, s: &Scenario, trial: u64) -> Result<TrialOutcome, RunnerError> {
        let mut rng = ChaCha8Rng::seed_from_u64(s.spec.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ trial);
        let p = &s.spec.placement;
        let (dx, dy) = (rng.random_range(-p.offset_mm..=p.offset_mm), rng.random_range(-p.offset_mm..=p.offset_mm));
        let angle = rng.random_range(-p.angle_deg..=p.angle_deg);
        let (ex, ey, ea) = (0.1 * dx + rng.random_range(-0.05..0.05), 0.1 * dy + rng.random_range(-0.05..0.05), 0.02 * angle);
        let tol = &s.spec.acceptance;
        let failure = if angle.abs() > s.spec.suction.adjust_range_deg {
            Some(("rotation_beyond_adjust_range", format!("rotated {angle:.1}° beyond ±{}°", s.spec.suction.adjust_range_deg)))
        } else if ex.abs() > tol.place_tolerance_mm || ey.abs() > tol.place_tolerance_mm {
            Some(("placed_out_of_tolerance", format!("placed {ex:.2}, {ey:.2} mm off")))
        } else {
            None
        };
        let placed = failure.as_ref().is_none_or(|(c, _)| *c == "placed_out_of_tolerance");
        let render_png = failure.as_ref().map(|_| {
            let img = image::GrayImage::from_fn(8, 6, |u, v| image::Luma([((u * 31 + v * 17) % 256) as u8]));
            let mut png = Vec::new();
            img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
            png
        });
        Ok(TrialOutcome {
            success: failure.is_none(),
            failure: failure.as_ref().map(|(c, _)| c.to_string()),
            cause: failure.map(|(_, why)| why),
            place_error_mm_x: placed.then_some(ex),
            place_error_mm_y: placed.then_some(ey),
            place_error_deg: placed.then_some(ea),
            cycle_s: Some(4.0 + 0.01 * angle.abs()),
            placement_dx_mm: Some(dx),
            placement_dy_mm: Some(dy),
            placement_angle_deg: Some(angle),
            extra: [("frame".to_string(), serde_json::json!(s.spec.frames[(trial as usize) % s.spec.frames.len()]))].into_iter().collect(),
            render_png,
        })
    }
}

/// Fails with an internal error once `left` trials have run, like a sweep killed halfway.
struct StopsAfter {
    left: AtomicU64,
}

impl TrialRunner for StopsAfter {
    type Prepared = Scenario;

    fn prepare(&self, s: &Scenario) -> Result<Scenario, RunnerError> {
        Ok(s.clone())
    }

    fn run(&self, s: &Scenario, trial: u64) -> Result<TrialOutcome, RunnerError> {
        if self.left.fetch_update(Ordering::SeqCst, Ordering::SeqCst, |n| n.checked_sub(1)).is_err() {
            return Err("killed".into());
        }
        TestRunner.run(s, trial)
    }
}

/// Counts the prepared states built and alive at once.
#[derive(Default)]
struct CountsPrepared {
    built: AtomicU64,
    alive: Arc<AtomicU64>,
    max_alive: Arc<AtomicU64>,
}

/// A prepared state that counts itself alive until dropped.
struct Counted {
    scenario: Scenario,
    alive: Arc<AtomicU64>,
}

impl Drop for Counted {
    fn drop(&mut self) {
        self.alive.fetch_sub(1, Ordering::SeqCst);
    }
}

impl TrialRunner for CountsPrepared {
    type Prepared = Counted;

    fn prepare(&self, s: &Scenario) -> Result<Counted, RunnerError> {
        self.built.fetch_add(1, Ordering::SeqCst);
        let now = self.alive.fetch_add(1, Ordering::SeqCst) + 1;
        self.max_alive.fetch_max(now, Ordering::SeqCst);
        Ok(Counted { scenario: s.clone(), alive: Arc::clone(&self.alive) })
    }

    fn run(&self, p: &Counted, trial: u64) -> Result<TrialOutcome, RunnerError> {
        TestRunner.run(&p.scenario, trial)
    }
}

fn plan_of(sets: &[&str]) -> Plan {
    let src = ScenarioSource::read(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml")).unwrap();
    let axes: Vec<Axis> = sets.iter().map(|a| a.parse().unwrap()).collect();
    Plan::new(vec![src], axes, 3).unwrap()
}

/// A grid of 3 × 2 points, 3 seeds × 7 trials each: 126 trials, some failing.
fn grid() -> Plan {
    plan_of(&["placement.angle_deg=2,10,30", "placement.offset_mm=3,12", "trials=7"])
}

fn opts(jobs: usize, shard: Shard, resume: bool) -> SweepOptions {
    SweepOptions { jobs, shard, resume }
}

fn run(plan: &Plan, runner: &impl TrialRunner, dir: &Path, o: SweepOptions) -> Result<sweep::RunStats, SweepError> {
    sweep::run(plan, runner, dir, &o, &mut |_| {})
}

fn read(dir: &Path, name: &str) -> String {
    fs::read_to_string(dir.join(name)).unwrap()
}

fn sorted_lines(text: &str) -> Vec<String> {
    let mut lines: Vec<(u64, String)> = text.lines().map(|l| (serde_json::from_str::<serde_json::Value>(l).unwrap()["trial_id"].as_u64().unwrap(), l.to_string())).collect();
    lines.sort();
    lines.into_iter().map(|(_, l)| l).collect()
}

#[test]
fn one_and_two_threads_give_identical_results() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = grid();
    let stats = run(&plan, &TestRunner, a.path(), opts(1, Shard::ALL, false)).unwrap();
    assert_eq!(stats.ran, 126);
    run(&plan, &TestRunner, b.path(), opts(2, Shard::ALL, false)).unwrap();
    let sa = sweep::write_summary(a.path()).unwrap();
    sweep::write_summary(b.path()).unwrap();
    for f in [files::TRIALS, files::SUMMARY_JSON, files::SUMMARY_CSV, files::MANIFEST] {
        assert_eq!(read(a.path(), f), read(b.path(), f), "{f}");
    }
    let ids: Vec<u64> = read(a.path(), files::TRIALS).lines().map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["trial_id"].as_u64().unwrap()).collect();
    assert_eq!(ids, (0..126).collect::<Vec<_>>(), "a finished run's trials.jsonl is sorted by trial id");
    assert!(sa.points.iter().any(|p| !p.failures.is_empty()) && sa.points.iter().any(|p| p.failures.is_empty()));
}

#[test]
fn each_scenario_instance_is_prepared_once_and_dropped_when_its_trials_are_done() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = grid();
    let counting = CountsPrepared::default();
    run(&plan, &counting, a.path(), opts(2, Shard::ALL, false)).unwrap();
    assert_eq!(counting.built.load(Ordering::SeqCst), 6 * 3, "one per grid point × seed replica");
    assert!(counting.max_alive.load(Ordering::SeqCst) <= 3, "at most jobs + 1 alive: {}", counting.max_alive.load(Ordering::SeqCst));
    assert_eq!(counting.alive.load(Ordering::SeqCst), 0);
    run(&plan, &TestRunner, b.path(), opts(2, Shard::ALL, false)).unwrap();
    assert_eq!(read(a.path(), files::TRIALS), read(b.path(), files::TRIALS));
}

#[test]
fn a_killed_sweep_keeps_what_finished_and_resumes_to_the_uninterrupted_result() {
    let (whole, cut) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let plan = grid();
    run(&plan, &TestRunner, whole.path(), opts(2, Shard::ALL, false)).unwrap();
    let killed = run(&plan, &StopsAfter { left: AtomicU64::new(63) }, cut.path(), opts(2, Shard::ALL, false)).unwrap_err();
    assert!(matches!(killed, SweepError::Runner { .. }), "{killed}");
    let trials = cut.path().join(files::TRIALS);
    let kept = read(cut.path(), files::TRIALS);
    assert_eq!(kept.lines().count(), 63, "every finished trial was flushed");
    // a kill in the middle of a write leaves a torn last line
    let torn = kept.len() - kept.lines().last().unwrap().len() / 2 - 1;
    fs::write(&trials, &kept.as_bytes()[..torn]).unwrap();
    let refused = run(&plan, &TestRunner, cut.path(), opts(2, Shard::ALL, false)).unwrap_err();
    assert!(matches!(refused, SweepError::OutputInUse { .. }), "without --resume results are never overwritten: {refused}");
    let stats = run(&plan, &TestRunner, cut.path(), opts(2, Shard::ALL, true)).unwrap();
    assert_eq!((stats.resumed, stats.ran), (62, 64));
    assert_eq!(read(cut.path(), files::TRIALS), read(whole.path(), files::TRIALS));
    let other = plan_of(&["placement.angle_deg=2,10", "trials=7"]);
    let e = run(&other, &TestRunner, cut.path(), opts(2, Shard::ALL, true)).unwrap_err();
    assert!(e.to_string().contains("different sweep"), "{e}");
}

#[test]
fn four_shards_merged_equal_the_unsharded_sweep() {
    let root = tempfile::tempdir().unwrap();
    let plan = grid();
    let whole = root.path().join("whole");
    run(&plan, &TestRunner, &whole, opts(2, Shard::ALL, false)).unwrap();
    sweep::write_summary(&whole).unwrap();
    let shards: Vec<PathBuf> = (1..=4).map(|k| root.path().join(format!("shard-{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        let stats = run(&plan, &TestRunner, dir, opts(1, Shard::new(k as u32 + 1, 4).unwrap(), false)).unwrap();
        assert!((31..=32).contains(&stats.ran), "shard {k}: {}", stats.ran);
    }
    let merged = root.path().join("merged");
    let (_, missing) = sweep::merge(&shards[..3], &merged).unwrap();
    assert_eq!(missing, 31, "a merge that lacks a shard says how many trials are missing");
    fs::remove_dir_all(&merged).unwrap();
    let (_, missing) = sweep::merge(&shards, &merged).unwrap();
    assert_eq!(missing, 0);
    sweep::write_summary(&merged).unwrap();
    let all: Vec<String> = shards.iter().flat_map(|d| read(d, files::TRIALS).lines().map(str::to_string).collect::<Vec<_>>()).collect();
    assert_eq!(sorted_lines(&all.join("\n")), sorted_lines(&read(&whole, files::TRIALS)));
    for f in [files::TRIALS, files::SUMMARY_JSON, files::SUMMARY_CSV, files::MANIFEST] {
        assert_eq!(read(&merged, f), read(&whole, f), "{f}");
    }
    let renders = |d: &Path| fs::read_dir(d.join(files::RENDERS)).unwrap().count();
    assert!(renders(&whole) > 0);
    assert_eq!(renders(&merged), renders(&whole));
    let other = root.path().join("other");
    run(&plan_of(&["placement.angle_deg=2", "trials=7"]), &TestRunner, &other, opts(1, Shard::ALL, false)).unwrap();
    let e = sweep::merge(&[shards[0].clone(), other], &root.path().join("bad")).unwrap_err();
    assert!(matches!(e, SweepError::Mismatch { .. }), "{e}");
}

#[test]
fn junit_xml_is_well_formed_with_one_case_per_point_failed_below_acceptance() {
    let dir = tempfile::tempdir().unwrap();
    let plan = grid();
    run(&plan, &TestRunner, dir.path(), opts(2, Shard::ALL, false)).unwrap();
    let summary = sweep::write_summary(dir.path()).unwrap();
    assert!(!summary.accepted);
    let xml = sweep::junit_xml(&summary);
    let mut reader = quick_xml::Reader::from_str(&xml);
    let (mut cases, mut failures, mut messages) = (0, 0, Vec::new());
    loop {
        match reader.read_event().unwrap() {
            quick_xml::events::Event::Eof => break,
            quick_xml::events::Event::Start(e) | quick_xml::events::Event::Empty(e) => match e.name().as_ref() {
                b"testcase" => cases += 1,
                b"failure" => {
                    failures += 1;
                    messages.push(e.try_get_attribute("message").unwrap().unwrap().unescape_value().unwrap().to_string());
                }
                _ => {}
            },
            _ => {}
        }
    }
    assert_eq!(cases, plan.points.len());
    assert_eq!(failures, summary.points.iter().filter(|p| !p.accepted).count());
    assert!(failures > 0 && failures < cases);
    assert!(messages.iter().any(|m| m.contains("success rate") && m.contains("rotation_beyond_adjust_range")), "{messages:?}");
}

#[test]
fn the_report_is_one_html_file_with_its_plots_renders_and_scenario() {
    let dir = tempfile::tempdir().unwrap();
    run(&grid(), &TestRunner, dir.path(), opts(2, Shard::ALL, false)).unwrap();
    let html = celltwin::report::report_html(dir.path()).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.trim_end().ends_with("</html>"));
    for title in ["Place error x", "Place error y", "Place error angle", "Place error vs placement offset", "Angle error vs placement angle", "Success vs placement.angle_deg", "Success vs placement.offset_mm"] {
        assert!(html.contains(&format!("<title>{title}</title>")), "plot {title}");
    }
    assert!(html.matches("<svg").count() >= 7 && html.matches("class=\"bar\"").count() > 10 && html.matches("class=\"dot\"").count() > 100);
    assert!(html.contains("<h3>rotation_beyond_adjust_range</h3>"));
    assert!(html.contains("src=\"data:image/png;base64,iVBORw0KGgo"), "renders are inlined as PNG data URIs");
    assert!(html.contains("[cameras.online]"), "the scenario's text");
    assert!(!html.contains("http://") || html.matches("http://").count() == html.matches("http://www.w3.org/2000/svg").count(), "no network reference");
}

#[test]
fn the_merge_and_report_commands_write_junit_and_html_and_exit_1_on_failed_acceptance() {
    let root = tempfile::tempdir().unwrap();
    let plan = grid();
    let shards: Vec<PathBuf> = (1..=2).map(|k| root.path().join(format!("shard-{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        run(&plan, &TestRunner, dir, opts(1, Shard::new(k as u32 + 1, 2).unwrap(), false)).unwrap();
    }
    let (merged, junit) = (root.path().join("merged"), root.path().join("junit.xml"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("merge").args(&shards).arg("--out").arg(&merged).arg("--junit").arg(&junit).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("NOT MET"));
    assert!(read(root.path(), "junit.xml").contains("<failure type=\"acceptance\""));
    assert!(merged.join(files::SUMMARY_CSV).exists());
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("report").arg(&merged).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(read(&merged, "report.html").contains("<svg"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("merge").arg(&shards[0]).arg("--out").arg(&merged).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "merging into a directory with results is refused");
}

/// A sweep directory cut by a kill in the middle of writing a record: its records and the torn
/// last line, and how many records are complete.
fn torn_sweep(dir: &Path) -> usize {
    run(&grid(), &TestRunner, dir, opts(2, Shard::ALL, false)).unwrap();
    let text = read(dir, files::TRIALS);
    let last = text.lines().last().unwrap();
    fs::write(dir.join(files::TRIALS), &text.as_bytes()[..text.len() - last.len() / 2 - 1]).unwrap();
    text.lines().count() - 1
}

#[test]
fn a_torn_last_line_is_a_trial_not_done_for_merge_and_report() {
    let root = tempfile::tempdir().unwrap();
    let cut = root.path().join("cut");
    let complete = torn_sweep(&cut);
    assert_eq!(sweep::read_records(&cut).unwrap().len(), complete);
    let summary = sweep::write_summary(&cut).unwrap();
    assert_eq!((summary.trials as usize, summary.planned), (complete, grid().trial_count()), "the summary counts the torn trial as not run");
    let merged = root.path().join("merged");
    let (_, missing) = sweep::merge(std::slice::from_ref(&cut), &merged).unwrap();
    assert_eq!(missing, 1, "merge takes the torn trial as missing");
    assert_eq!(read(&merged, files::TRIALS).lines().count(), complete);
    assert!(read(&merged, files::TRIALS).ends_with('\n'));
    let celltwin = |args: &[&std::ffi::OsStr]| std::process::Command::new(env!("CARGO_BIN_EXE_celltwin")).args(args).output().unwrap();
    let out = celltwin(&["report".as_ref(), cut.as_os_str()]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let out = celltwin(&["merge".as_ref(), cut.as_os_str(), "--out".as_ref(), root.path().join("merged-cli").as_os_str()]);
    assert_eq!(out.status.code(), Some(1), "not an error, an incomplete result: {}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 planned trials are in none"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Runs a child process of this test binary: the test `name` (an ignored one) with `env`, as the
/// user nobody when this process is root (so that file permissions hold), with a file-size limit
/// when `fsize` is given. Returns its stdout.
fn child(name: &str, env: &[(&str, &Path)], drop_root: bool, fsize: Option<u64>) -> String {
    use std::os::unix::process::CommandExt;
    let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
    cmd.args(["--ignored", "--exact", name, "--nocapture", "--test-threads=1"]);
    for (k, v) in env {
        cmd.env(k, v);
    }
    // SAFETY: the closure only calls async-signal-safe setrlimit between fork and exec.
    if let Some(bytes) = fsize {
        unsafe {
            cmd.pre_exec(move || {
                let limit = libc::rlimit { rlim_cur: bytes, rlim_max: bytes };
                if libc::setrlimit(libc::RLIMIT_FSIZE, &limit) == 0 { Ok(()) } else { Err(std::io::Error::last_os_error()) }
            });
        }
    }
    if drop_root && unsafe { libc::geteuid() } == 0 {
        cmd.uid(65534).gid(65534);
    }
    let out = cmd.output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "the child failed: {stdout}{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

/// The child of the file-size and read-only tests: run (or resume) the grid into
/// `CELLTWIN_TEST_DIR` and print the error it ends with.
#[test]
#[ignore = "the child process of the file-size and read-only tests"]
fn child_sweep_that_cannot_write() {
    let dir = PathBuf::from(std::env::var_os("CELLTWIN_TEST_DIR").expect("run by a parent test"));
    // As `celltwin` does: a file-size limit is then a write error, not SIGXFSZ.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    let e = run(&grid(), &TestRunner, &dir, opts(2, Shard::ALL, std::env::var_os("CELLTWIN_TEST_RESUME").is_some())).unwrap_err();
    println!("SWEEP ERROR: {e}");
}

#[test]
fn a_file_size_limit_stops_the_sweep_with_a_clear_error_and_keeps_every_record_before_it() {
    let (whole, cut) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    run(&grid(), &TestRunner, whole.path(), opts(2, Shard::ALL, false)).unwrap();
    let full = read(whole.path(), files::TRIALS).len() as u64;
    let limit = full / 3;
    assert!((read(whole.path(), files::MANIFEST).len() as u64) < limit, "the manifest fits under the limit");
    let out = child("child_sweep_that_cannot_write", &[("CELLTWIN_TEST_DIR", cut.path())], false, Some(limit));
    let message = out.lines().find_map(|l| l.split_once("SWEEP ERROR: ").map(|(_, m)| m)).unwrap_or_else(|| panic!("{out}"));
    assert!(message.contains("trials.jsonl") && message.contains("could not be recorded") && message.contains("File too large"), "{message}");
    let text = read(cut.path(), files::TRIALS);
    assert!(text.ends_with('\n') && text.len() as u64 <= limit, "no torn line is left");
    let kept: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert!(!kept.is_empty() && message.contains(&format!("the {} trials recorded before it are intact", kept.len())), "{message}");
    let whole_text = read(whole.path(), files::TRIALS);
    let whole_lines: Vec<&str> = whole_text.lines().collect();
    for line in text.lines() {
        assert!(whole_lines.contains(&line), "a kept record is the record the trial gives");
    }
    serde_json::from_str::<serde_json::Value>(&read(cut.path(), files::MANIFEST)).expect("sweep.json intact");
    let stats = run(&grid(), &TestRunner, cut.path(), opts(2, Shard::ALL, true)).unwrap();
    assert_eq!(stats.resumed as usize, kept.len());
    assert_eq!(read(cut.path(), files::TRIALS), read(whole.path(), files::TRIALS), "resumed with room, the sweep is whole");
}

#[test]
fn a_read_only_output_directory_is_a_clear_error_and_its_records_stay() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("sweep");
    let killed = run(&grid(), &StopsAfter { left: AtomicU64::new(40) }, &dir, opts(2, Shard::ALL, false)).unwrap_err();
    assert!(matches!(killed, SweepError::Runner { .. }));
    let before: Vec<(String, Vec<u8>)> = [files::TRIALS, files::MANIFEST].iter().map(|f| (f.to_string(), fs::read(dir.join(f)).unwrap())).collect();
    use std::os::unix::fs::PermissionsExt;
    let mode = |p: &Path, m: u32| fs::set_permissions(p, fs::Permissions::from_mode(m)).unwrap();
    mode(root.path(), 0o755);
    for f in [files::TRIALS, files::MANIFEST] {
        mode(&dir.join(f), 0o444);
    }
    mode(&dir.join(files::RENDERS), 0o555);
    mode(&dir, 0o555);
    let out = child("child_sweep_that_cannot_write", &[("CELLTWIN_TEST_DIR", &dir), ("CELLTWIN_TEST_RESUME", Path::new("1"))], true, None);
    mode(&dir, 0o755);
    let message = out.lines().find_map(|l| l.split_once("SWEEP ERROR: ").map(|(_, m)| m)).unwrap_or_else(|| panic!("{out}"));
    assert!(message.contains("cannot write to the output directory") && message.contains("Permission denied"), "{message}");
    for (f, bytes) in before {
        assert_eq!(fs::read(dir.join(&f)).unwrap(), bytes, "{f} is as it was");
    }
}

#[test]
fn a_record_naming_a_render_outside_its_directory_is_corrupt_and_merge_writes_nothing_there() {
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("sweep");
    run(&grid(), &TestRunner, &dir, opts(2, Shard::ALL, false)).unwrap();
    let text = read(&dir, files::TRIALS);
    let (i, line) = text.lines().enumerate().find(|(_, l)| l.contains("\"render\":\"renders/")).unwrap();
    let mut rec: serde_json::Value = serde_json::from_str(line).unwrap();
    rec["render"] = serde_json::json!("../../outside.png");
    let tampered: Vec<String> = text.lines().enumerate().map(|(k, l)| if k == i { rec.to_string() } else { l.to_string() }).collect();
    fs::write(dir.join(files::TRIALS), tampered.join("\n") + "\n").unwrap();
    let e = sweep::merge(std::slice::from_ref(&dir), &root.path().join("a/b")).unwrap_err();
    assert!(matches!(e, SweepError::Corrupt { line: Some(_), .. }) && e.to_string().contains("names the render `../../outside.png`"), "{e}");
    assert!(!root.path().join("outside.png").exists());
    assert!(celltwin::report::report_html(&dir).is_err(), "the report refuses it too");
}

#[test]
fn a_records_file_that_is_a_device_is_an_error_not_an_endless_read() {
    let dir = tempfile::tempdir().unwrap();
    run(&grid(), &TestRunner, dir.path(), opts(2, Shard::ALL, false)).unwrap();
    fs::remove_file(dir.path().join(files::TRIALS)).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.path().join(files::TRIALS)).unwrap();
    let e = sweep::read_records(dir.path()).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = run(&grid(), &TestRunner, dir.path(), opts(2, Shard::ALL, true)).unwrap_err();
    assert!(e.to_string().contains("not a regular file"), "{e}");
}
