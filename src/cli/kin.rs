//! `celltwin kin fk Q1 … Q6 [--json]` and `celltwin kin ik X Y Z RX RY RZ [--json]`: the UR5's
//! nominal forward and inverse kinematics (`control::arm`) in the scenario's units — joints in
//! degrees, positions in mm, orientations as roll, pitch, yaw in degrees with R = Rz·Ry·Rx. `ik`
//! exits 1 when the pose is out of reach; a value that is not a finite number exits 2.

use anyhow::bail;
use celltwin::control::arm::{ArmModel, rotation_rpy, rpy};
use nalgebra::{Isometry3, Translation3};
use serde_json::json;

/// Arguments of `kin`.
#[derive(Debug, clap::Args)]
pub struct KinArgs {
    /// Which direction.
    #[command(subcommand)]
    pub kind: KinKind,
}

/// `fk` or `ik`.
#[derive(Debug, clap::Subcommand)]
pub enum KinKind {
    /// tool0's pose in the base frame for joint angles Q1 … Q6 (degrees).
    Fk(ValuesArgs),
    /// Every joint solution (degrees) for tool0 at X Y Z (mm), RX RY RZ (degrees, R = Rz·Ry·Rx).
    Ik(ValuesArgs),
}

/// Six numbers and `--json`.
#[derive(Debug, clap::Args)]
pub struct ValuesArgs {
    /// The six values.
    #[arg(num_args = 6, required = true, allow_negative_numbers = true, value_name = "VALUE")]
    pub values: Vec<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Parse the six values as finite numbers; `names` name them in the error.
fn numbers(values: &[String], names: [&str; 6]) -> anyhow::Result<[f64; 6]> {
    if values.len() != 6 {
        bail!("expected 6 values ({}), got {}", names.join(" "), values.len());
    }
    let mut out = [0.0; 6];
    for (i, v) in values.iter().enumerate() {
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => out[i] = x,
            _ => bail!("{} = `{v}` is not a finite number", names[i]),
        }
    }
    Ok(out)
}

/// Run `kin`; the exit code is 1 for a pose out of reach.
pub fn run(args: &KinArgs) -> anyhow::Result<i32> {
    let arm = ArmModel::ur5();
    match &args.kind {
        KinKind::Fk(a) => {
            let q = numbers(&a.values, ["Q1", "Q2", "Q3", "Q4", "Q5", "Q6"])?.map(f64::to_radians);
            let t = arm.forward(&q);
            let p = t.translation.vector * 1e3;
            let m = *t.rotation.to_rotation_matrix().matrix();
            let rows: Vec<[f64; 3]> = (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect();
            let angles = rpy(&t.rotation).map(f64::to_degrees);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&json!({ "position_mm": [p.x, p.y, p.z], "rotation": rows, "rpy_deg": angles }))?);
            } else {
                println!("tool0 at ({:.4}, {:.4}, {:.4}) mm, roll/pitch/yaw ({:.4}, {:.4}, {:.4})°", p.x, p.y, p.z, angles[0], angles[1], angles[2]);
                for r in rows {
                    println!("  [{:>10.6} {:>10.6} {:>10.6}]", r[0], r[1], r[2]);
                }
            }
            Ok(0)
        }
        KinKind::Ik(a) => {
            let v = numbers(&a.values, ["X", "Y", "Z", "RX", "RY", "RZ"])?;
            let pose = Isometry3::from_parts(Translation3::new(v[0] * 1e-3, v[1] * 1e-3, v[2] * 1e-3), rotation_rpy(v[3].to_radians(), v[4].to_radians(), v[5].to_radians()));
            let solutions: Vec<[f64; 6]> = arm.inverse(&pose, 0.0).iter().map(|s| s.joints_rad.map(f64::to_degrees)).collect();
            if a.json {
                println!("{}", serde_json::to_string_pretty(&json!({ "solutions_deg": solutions }))?);
            } else if !solutions.is_empty() {
                println!("{} solution(s), joints 1–6 in degrees:", solutions.len());
                for s in &solutions {
                    println!("  {}", s.iter().map(|x| format!("{x:>9.4}")).collect::<Vec<_>>().join(" "));
                }
            }
            if solutions.is_empty() {
                eprintln!("the pose ({}, {}, {}) mm, ({}, {}, {})° is out of the UR5's reach", v[0], v[1], v[2], v[3], v[4], v[5]);
                return Ok(1);
            }
            Ok(0)
        }
    }
}
