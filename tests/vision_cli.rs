//! `celltwin analyze` and `celltwin locate` on files: JSON fields, bad files, no frame.

use std::path::Path;
use std::process::{Command, Output};

use celltwin::vision::synth::{offline_scene, online_scene, OFFLINE_MM_PER_PX, ONLINE_MM_PER_PX};

fn celltwin(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_celltwin")).args(args).output().expect("binary runs")
}

fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn analyze_prints_px_mm_and_timing_and_writes_a_template_that_locate_uses() {
    let dir = tempfile::tempdir().unwrap();
    let photo = dir.path().join("frame.png");
    offline_scene([1296.0, 972.0], -6.0, 3.0, 8).render().save(&photo).unwrap();
    let template = dir.path().join("template.json");
    let d = OFFLINE_MM_PER_PX.to_string();
    let online = ONLINE_MM_PER_PX.to_string();
    // Without the frame model there is only the rectangle, and no template.
    let out = celltwin(&["analyze", "--image", path_str(&photo), "--mm-per-px", &d, "--template-out", path_str(&template), "--online-mm-per-px", &online]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("frame model"), "{}", String::from_utf8_lossy(&out.stderr));
    let model = dir.path().join("frame.toml");
    std::fs::write(&model, offline_scene([0.0, 0.0], 0.0, 0.0, 0).model_file("synthetic", OFFLINE_MM_PER_PX)).unwrap();
    let out = celltwin(&["analyze", "--image", path_str(&photo), "--model", path_str(&model), "--mm-per-px", &d, "--json", "--template-out", path_str(&template), "--online-mm-per-px", &online]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["outline"]["center_px"][0].as_f64().unwrap() - 1296.0).abs() < 0.05);
    assert!((v["outline"]["angle_deg"].as_f64().unwrap() + 6.0).abs() < 0.02);
    assert_eq!(v["outline"]["corners_px"].as_array().unwrap().len(), 4);
    assert!(v["outline"]["perimeter_px"].as_f64().unwrap() > 4000.0);
    assert_eq!(v["holes"].as_array().unwrap().len(), 12);
    assert!(v["holes"][0]["radius_px"].is_number() && v["holes"][0]["area_px2"].is_number());
    assert!((v["outline_mm"]["length_mm"].as_f64().unwrap() - 1720.0 * OFFLINE_MM_PER_PX).abs() < 0.01);
    // The frame's pose: its model's origin (the scene's centre) and +x axis.
    assert!((v["frame"]["origin_px"][0].as_f64().unwrap() - 1296.0).abs() < 0.05 && (v["frame"]["origin_px"][1].as_f64().unwrap() - 972.0).abs() < 0.05);
    assert!((v["frame"]["axis_deg"].as_f64().unwrap() + 6.0).abs() < 0.02);
    assert!(v["holes_mm"][0]["radius_mm"].is_number());
    for stage in ["blur", "threshold", "close", "contours", "rectangle", "circles", "total"] {
        assert!(v["timing_ms"][stage].is_number(), "timing of {stage}");
    }

    let frame = dir.path().join("online.png");
    online_scene([480.2, 360.6], 9.0, 3.0, 9).render().save(&frame).unwrap();
    let out = celltwin(&["locate", "--image", path_str(&frame), "--template", path_str(&template), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["mark_px"][0].as_f64().unwrap() - 480.2).abs() < 0.1 && (v["mark_px"][1].as_f64().unwrap() - 360.6).abs() < 0.1);
    assert!((v["theta_deg"].as_f64().unwrap() - 9.0).abs() < 0.05);
}

#[test]
fn bad_image_files_name_the_file_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.png");
    image::GrayImage::from_pixel(64, 48, image::Luma([90])).save(&good).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    let cases: [(&str, &[u8]); 3] = [("empty.png", b""), ("truncated.png", &bytes[..bytes.len() / 2]), ("text.png", b"not an image at all")];
    for (name, content) in cases {
        let path = dir.path().join(name);
        std::fs::write(&path, content).unwrap();
        let out = celltwin(&["analyze", "--image", path_str(&path)]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(String::from_utf8_lossy(&out.stderr).contains(name), "{name}: {}", String::from_utf8_lossy(&out.stderr));
    }
    let missing = dir.path().join("missing.png");
    assert_eq!(celltwin(&["analyze", "--image", path_str(&missing)]).status.code(), Some(2));
    // A readable image without a frame: "no outline found", exit 2, no panic.
    let out = celltwin(&["analyze", "--image", path_str(&good)]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("no outline found") && !stderr.contains("panicked"), "{stderr}");
    // A bad template file is named too.
    let template = dir.path().join("template.json");
    std::fs::write(&template, "[1, 2").unwrap();
    let out = celltwin(&["locate", "--image", path_str(&good), "--template", path_str(&template)]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("template.json"));
}
