//! `celltwin kin fk` / `kin ik`: the JSON keys and values the issue specifies, exit 1 out of
//! reach, exit 2 for a value that is not a number.

use std::process::Command;

fn kin(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_celltwin")).arg("kin").args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn fk_then_ik_on_the_command_line_returns_the_joints_and_a_pose_out_of_reach_exits_1() {
    let q = ["10", "-80", "90", "-100", "-90", "30"];
    let (code, out, err) = kin(&[&["fk"], &q[..], &["--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let p: Vec<f64> = v["position_mm"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let rpy: Vec<f64> = v["rpy_deg"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let rows = v["rotation"].as_array().unwrap();
    assert_eq!((p.len(), rpy.len(), rows.len()), (3, 3, 3));
    // R = Rz·Ry·Rx: the printed rotation and angles agree.
    let r = nalgebra::UnitQuaternion::from_euler_angles(rpy[0].to_radians(), rpy[1].to_radians(), rpy[2].to_radians()).to_rotation_matrix();
    for (i, row) in rows.iter().enumerate() {
        for j in 0..3 {
            assert!((row[j].as_f64().unwrap() - r[(i, j)]).abs() < 1e-9);
        }
    }
    let pose: Vec<String> = p.iter().chain(&rpy).map(|x| format!("{x:.9}")).collect();
    let (code, out, err) = kin(&[&["ik"], &pose.iter().map(String::as_str).collect::<Vec<_>>()[..], &["--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let sols = v["solutions_deg"].as_array().unwrap();
    assert!(!sols.is_empty() && sols.len() <= 8);
    let want: Vec<f64> = q.iter().map(|s| s.parse().unwrap()).collect();
    let found = sols.iter().any(|s| s.as_array().unwrap().iter().zip(&want).all(|(a, b)| (a.as_f64().unwrap() - b).abs() < 1e-5));
    assert!(found, "{want:?} not among {sols:?}");

    let (code, _, err) = kin(&["ik", "2000", "0", "0", "0", "0", "0"]);
    assert_eq!(code, 1);
    assert!(err.contains("out of the UR5's reach"), "{err}");
}

#[test]
fn a_value_that_is_not_a_number_exits_2_naming_it() {
    let (code, _, err) = kin(&["ik", "400", "-100", "abc", "0", "0", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("Z = `abc`"), "{err}");
    let (code, _, err) = kin(&["fk", "1", "2", "3", "4", "5", "nan"]);
    assert_eq!(code, 2);
    assert!(err.contains("Q6"), "{err}");
    let (code, _, _) = kin(&["fk", "1", "2", "3"]);
    assert_eq!(code, 2);
}
