//! `celltwin calibrate nine-point`: output on the paper's data, and each bad input's message and
//! exit code 2.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).args(args).output().expect("run celltwin");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn table9() -> String {
    concat!(env!("CARGO_MANIFEST_DIR"), "/assets/calib/table9.csv").to_owned()
}

#[test]
fn nine_point_json_on_table9_gives_m_and_residuals() {
    let (code, stdout, stderr) = run(&["calibrate", "nine-point", "--points", &table9(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let m13 = v["m"][0][2].as_f64().unwrap();
    assert!((m13 - 88.9156).abs() < 1e-3, "{m13}");
    assert_eq!(v["residuals_mm"].as_array().unwrap().len(), 9);
    assert!(v["rms_mm"].as_f64().unwrap() < 0.02 && v["max_mm"].as_f64().unwrap() < 0.025);
    assert_eq!(v["dropped"].as_array().unwrap().len(), 0);
}

#[test]
fn nine_point_text_prints_m_rms_and_max() {
    let (code, stdout, _) = run(&["calibrate", "nine-point", "--points", &table9()]);
    assert_eq!(code, 0);
    for needle in ["M = [[2.446872e-1", "88.9156", "rms_mm: 0.0149", "max_mm: 0.0207", "dropped: none"] {
        assert!(stdout.contains(needle), "missing `{needle}` in\n{stdout}");
    }
}

#[test]
fn nine_point_json_reports_a_dropped_outlier() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("with_outlier.csv");
    // Table 9 plus a tenth pair whose robot reading is 1.5 mm off the map.
    let text = std::fs::read_to_string(table9()).unwrap() + "400.00,300.00,187.97,214.88\n";
    std::fs::write(&path, text).unwrap();
    let (code, stdout, stderr) = run(&["calibrate", "nine-point", "--points", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["dropped"][0]["index"], 9, "{stdout}");
    assert!(v["residuals_mm"][9].as_f64().unwrap() > 1.0 && v["max_mm"].as_f64().unwrap() < 0.025);
}

fn bad(dir: &Path, name: &str, text: &str) -> (i32, String) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let (code, _, stderr) = run(&["calibrate", "nine-point", "--points", path.to_str().unwrap()]);
    (code, stderr)
}

#[test]
fn nine_point_bad_input_exits_2_naming_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let (code, err) = bad(dir.path(), "cell.csv", "u_px,v_px,x_mm,y_mm\n1,2,3,4\n5,6,seven,8\n");
    assert_eq!(code, 2);
    assert!(err.contains("cell.csv:3: column `x_mm` is `seven`"), "{err}");
    let (code, err) = bad(dir.path(), "header.csv", "u,v,x,y\n1,2,3,4\n");
    assert_eq!(code, 2);
    assert!(err.contains("header.csv:1: header is `u,v,x,y`; expected `u_px,v_px,x_mm,y_mm`"), "{err}");
    let (code, err) = bad(dir.path(), "two.csv", "u_px,v_px,x_mm,y_mm\n1,2,3,4\n5,6,7,8\n");
    assert_eq!(code, 2);
    assert!(err.contains("two.csv: nine-point calibration pairs: need at least 3, got 2"), "{err}");
    let (code, err) = bad(dir.path(), "line.csv", "u_px,v_px,x_mm,y_mm\n1,1,3,4\n2,2,7,8\n3,3,1,1\n4,4,0,0\n");
    assert_eq!(code, 2);
    assert!(err.contains("line.csv: nine-point calibration pairs are collinear"), "{err}");
    let missing = dir.path().join("missing.csv");
    let (code, _, err) = run(&["calibrate", "nine-point", "--points", missing.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("missing.csv: cannot read"), "{err}");
}
