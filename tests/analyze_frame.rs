//! `celltwin analyze --frame`: the changeover tool, end to end — the twin renders the offline
//! camera's view of each shipped frame model, calibrates the pixel size from the drawing, the
//! vision measures the photo and the planner places the nozzles. The plan is then checked
//! against the frame model's true geometry (only this test reads it).

use std::path::Path;
use std::process::Command;

use celltwin::geom::P2;
use celltwin::scenario::{FrameModel, Scenario};
use serde_json::Value;

fn analyze(frame: &Path, extra: &[&str]) -> (Option<i32>, Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("analyze").arg("--frame").arg(frame).arg("--json").args(extra).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let report = serde_json::from_slice(&out.stdout).unwrap_or(Value::Null);
    (out.status.code(), report, stderr)
}

fn xy(v: &Value) -> [f64; 2] {
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

#[test]
fn every_shipped_frame_gets_four_nozzles_on_material_from_its_rendered_photo() {
    let assets = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/frames");
    let suction = Scenario::default_embedded().unwrap().spec.suction;
    for name in ["frame-a", "frame-b", "frame-c", "frame-d"] {
        let path = assets.join(format!("{name}.toml"));
        let (code, r, stderr) = analyze(&path, &[]);
        assert_eq!(code, Some(0), "{name}: {stderr}");
        let g = &r["grasp"];
        assert_eq!(g["feasible"], Value::Bool(true), "{name}: {g}");
        assert_eq!(g["overlap_area_mm2"].as_f64().unwrap(), 0.0, "{name}");
        let d = r["mm_per_px"].as_f64().unwrap();
        assert!((d - 0.08436).abs() < 0.0001, "{name}: calibrated {d} mm/px");

        // The truth: map each planned cup into the frame's own coordinates through the measured
        // outline, then sample the cup's disk against the model.
        let model = FrameModel::load(&path).unwrap();
        let centre = xy(&r["outline"]["center_px"]);
        let (s, c) = r["outline"]["angle_deg"].as_f64().unwrap().to_radians().sin_cos();
        let cup = suction.nozzle_radius_mm * 1e-3;
        for n in g["nozzles_px"].as_array().unwrap() {
            let [u, v] = xy(n);
            let (du, dv) = (u - centre[0], v - centre[1]);
            let local = P2::new((du * c + dv * s) * d * 1e-3, (du * s - dv * c) * d * 1e-3);
            for i in 0..16 {
                for k in 1..=4 {
                    // 0.1 mm inside the rim covers the measurement's error.
                    let rho = (cup - 1e-4) * k as f64 / 4.0;
                    let a = std::f64::consts::TAU * i as f64 / 16.0;
                    let p = P2::new(local.x + rho * a.cos(), local.y + rho * a.sin());
                    assert!(model.is_material(p), "{name}: nozzle at {local:?} m touches a hole at {p:?}");
                }
            }
        }
        assert!(g["clearance_mm"].as_f64().unwrap() > 1.0, "{name}: {g}");
    }
}

#[test]
fn the_plan_file_and_its_template_are_written_for_the_online_cell() {
    let dir = tempfile::tempdir().unwrap();
    let frame = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/frames/frame-a.toml");
    let (code, _, stderr) = analyze(&frame, &["--plan-out", dir.path().to_str().unwrap(), "--png", dir.path().join("plan.png").to_str().unwrap(), "--search", "paper"]);
    assert_eq!(code, Some(0), "{stderr}");
    let plan: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["grasp"]["search"], "Paper");
    assert!(plan["grasp"]["d_offline_mm"].as_f64().unwrap() > 10.0);
    celltwin::vision::Template::load(&dir.path().join("template.json")).unwrap();
    let png = image::open(dir.path().join("plan.png")).unwrap();
    assert_eq!((png.width(), png.height()), (2592, 1944));
}

#[test]
fn a_frame_model_with_no_metal_for_the_nozzles_is_reported_infeasible() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("name = \"sieve\"\nthickness_mm = 1.5\n[outline]\nkind = \"rounded_rect\"\nlength_mm = 145.0\nwidth_mm = 70.0\ncorner_radius_mm = 6.0\n");
    for i in 0..13 {
        for j in 0..6 {
            text += &format!("[[holes]]\nkind = \"circle\"\ncenter_mm = [{}, {}]\nradius_mm = 4.0\n", -60.0 + 10.0 * i as f64, -25.0 + 10.0 * j as f64);
        }
    }
    let path = dir.path().join("sieve.toml");
    std::fs::write(&path, text).unwrap();
    let (code, r, stderr) = analyze(&path, &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(r["grasp"]["feasible"], Value::Bool(false));
    assert!(r["grasp"]["overlap_area_mm2"].as_f64().unwrap() > 0.0);
}
