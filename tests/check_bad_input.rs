//! `celltwin check` on bad frame-model and scenario files: each class of mistake gets a message
//! naming the file, the line and the field, exit code 2, and no panic.

use std::path::{Path, PathBuf};
use std::process::Command;

const FRAME: &str = r#"name = "frame-t"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 145.0
width_mm = 70.0
corner_radius_mm = 6.0
[[holes]]
kind = "circle"
center_mm = [-50.0, 10.0]
radius_mm = 2.0
[[holes]]
kind = "slot"
center_mm = [10.0, -5.0]
length_mm = 12.0
width_mm = 4.0
angle_deg = 0.0
"#;

const SCENARIO: &str = r#"name = "t"
cell = "gantry"
seed = 7
trials = 3
frames = ["frame.toml"]
[cameras.online]
resolution_px = [720, 540]
pixel_pitch_um = 6.9
focal_length_mm = 50.0
working_distance_mm = 1775.4
mount = "tool"
"#;

struct Outcome {
    code: Option<i32>,
    stdout: String,
    stderr: String,
}

fn check(dir: &Path, name: &str) -> Outcome {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("check").arg(dir.join(name)).output().unwrap();
    Outcome {
        code: out.status.code(),
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Asserts exit code 2, no panic, and a message with `file:line` and every `needle`.
fn assert_rejected(o: &Outcome, file: &str, line: usize, needles: &[&str]) {
    assert_eq!(o.code, Some(2), "stdout: {}\nstderr: {}", o.stdout, o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert!(o.stderr.contains(&format!("{file}:{line}")), "expected {file}:{line} in: {}", o.stderr);
    for n in needles {
        assert!(o.stderr.contains(n), "expected `{n}` in: {}", o.stderr);
    }
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.contains(needle)).expect(needle) + 1
}

#[test]
fn good_files_pass() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    write(dir.path(), "scenario.toml", SCENARIO);
    for f in ["frame.toml", "scenario.toml"] {
        let o = check(dir.path(), f);
        assert_eq!(o.code, Some(0), "{f}: {}", o.stderr);
        assert!(o.stdout.contains("is valid"), "{}", o.stdout);
    }
}

#[test]
fn frame_model_syntax_error() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("radius_mm = 2.0", "radius_mm = = 2.0");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "= ="), &[]);
}

#[test]
fn frame_model_unknown_key() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("radius_mm = 2.0", "raduis_mm = 2.0");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "raduis_mm"), &["unknown field `raduis_mm`"]);
}

#[test]
fn frame_model_negative_size() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("width_mm = 70.0", "width_mm = -70.0");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "-70.0"), &["outline.width_mm", "from 10 to 400"]);
}

#[test]
fn frame_model_size_beyond_any_phone_frame() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("length_mm = 145.0", "length_mm = 1e300");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "1e300"), &["outline.length_mm", "from 10 to 400"]);
}

#[test]
fn frame_model_hole_below_what_can_be_machined() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("radius_mm = 2.0", "radius_mm = 1e-9");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "1e-9"), &["holes[0].radius_mm", "machined", "at least 0.1 mm across"]);
}

#[test]
fn frame_model_hole_outside_the_outline() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("center_mm = [-50.0, 10.0]", "center_mm = [-50.0, 34.5]");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "[[holes]]"), &["holes[0]", "outline"]);
}

#[test]
fn frame_model_overlapping_holes() {
    let dir = tempfile::tempdir().unwrap();
    let text = FRAME.replace("center_mm = [10.0, -5.0]", "center_mm = [-45.0, 10.0]");
    write(dir.path(), "frame.toml", &text);
    let line = text.lines().enumerate().filter(|(_, l)| l.contains("[[holes]]")).nth(1).unwrap().0 + 1;
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line, &["holes[1]", "overlaps holes[0]"]);
}

#[test]
fn frame_model_self_intersecting_polygon() {
    let dir = tempfile::tempdir().unwrap();
    let text = format!("{FRAME}[[holes]]\nkind = \"polygon\"\npoints_mm = [[20.0, 0.0], [30.0, 10.0], [30.0, 0.0], [20.0, 10.0]]\n");
    write(dir.path(), "frame.toml", &text);
    assert_rejected(&check(dir.path(), "frame.toml"), "frame.toml", line_of(&text, "points_mm"), &["holes[2].points_mm", "intersects itself"]);
}

#[test]
fn missing_files() {
    let dir = tempfile::tempdir().unwrap();
    let o = check(dir.path(), "nowhere.toml");
    assert_eq!(o.code, Some(2));
    assert!(o.stderr.contains("nowhere.toml") && o.stderr.contains("cannot read"), "{}", o.stderr);
    // A scenario naming a frame model that does not exist.
    write(dir.path(), "scenario.toml", SCENARIO);
    let o = check(dir.path(), "scenario.toml");
    assert_eq!(o.code, Some(2));
    assert!(o.stderr.contains("frame.toml") && o.stderr.contains("cannot read"), "{}", o.stderr);
}

#[test]
fn scenario_syntax_error() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = SCENARIO.replace("seed = 7", "seed = 7 7");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "seed"), &[]);
}

#[test]
fn scenario_unknown_key() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = SCENARIO.replace("focal_length_mm", "focal_lenght_mm");
    write(dir.path(), "scenario.toml", &text);
    let o = check(dir.path(), "scenario.toml");
    assert_rejected(&o, "scenario.toml", line_of(&text, "focal_lenght_mm"), &["focal_lenght_mm"]);
}

#[test]
fn scenario_negative_size() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = SCENARIO.replace("pixel_pitch_um = 6.9", "pixel_pitch_um = -6.9");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "-6.9"), &["cameras.online.pixel_pitch_um"]);
}

#[test]
fn scenario_field_left_to_its_default_but_invalid_points_at_its_section() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = format!("{SCENARIO}[suction]\npitch_mm = 6.0\n");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "[suction]"), &["suction.nozzle_radius_mm", "overlap"]);
}

#[test]
fn scenario_calibration_out_of_range_or_unknown_procedure() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = format!("{SCENARIO}[calibration]\ngrid_stations = [1, 15]\n");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "grid_stations"), &["calibration.grid_stations[0]", "between 2 and 100"]);
    let text = format!("{SCENARIO}[calibration]\nnine_point = \"ten_point\"\n");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "ten_point"), &["ten_point", "camera_grid"]);
}

#[test]
fn scenario_head_adjusted_less_often_than_every_load_with_a_camera_that_turns_with_r() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "frame.toml", FRAME);
    let text = format!("{SCENARIO}[suction]\nadjust_every_loads = 2\n");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "adjust_every_loads"), &["suction.adjust_every_loads", "carriage"]);
    let text = format!("{}[suction]\nadjust_every_loads = 2\n", SCENARIO.replace("mount = \"tool\"", "mount = \"carriage\""));
    write(dir.path(), "scenario.toml", &text);
    assert_eq!(check(dir.path(), "scenario.toml").code, Some(0), "on the Z carriage the camera does not turn with R");
    let text = SCENARIO.replace("trials = 3", "trials = 3\nconsecutive_loads = 0");
    write(dir.path(), "scenario.toml", &text);
    assert_rejected(&check(dir.path(), "scenario.toml"), "scenario.toml", line_of(&text, "consecutive_loads"), &["consecutive_loads", "from 1 to 64"]);
}
