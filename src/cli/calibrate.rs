//! `celltwin calibrate …`: calibrations an engineer runs on a real cell's data.

use std::path::PathBuf;

use anyhow::Context;
use celltwin::calib::{fit_nine_point, read_pairs_csv, CalibError, OutlierRule};
use serde_json::json;

/// Arguments of `calibrate`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Which calibration.
    #[command(subcommand)]
    pub kind: CalibrateKind,
}

/// The calibrations.
#[derive(Debug, clap::Subcommand)]
pub enum CalibrateKind {
    /// Fit the pixel → robot affine map (seed 000 eq. 11) to pairs from a CSV file.
    NinePoint(NinePointArgs),
}

/// Arguments of `calibrate nine-point`.
#[derive(Debug, clap::Args)]
pub struct NinePointArgs {
    /// CSV with the header `u_px,v_px,x_mm,y_mm` and one pair a row (at least three, not collinear).
    #[arg(long)]
    pub points: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Keep every pair (no outlier rejection).
    #[arg(long)]
    pub no_reject: bool,
    /// Drop a pair whose leave-one-out residual exceeds this many median residuals [default: 3].
    #[arg(long, value_name = "K")]
    pub k_mad: Option<f64>,
    /// ... and exceeds this many mm [default: 0.1].
    #[arg(long, value_name = "MM")]
    pub floor_mm: Option<f64>,
}

/// Run `calibrate`.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<i32> {
    match &args.kind {
        CalibrateKind::NinePoint(a) => nine_point(a),
    }
}

fn nine_point(args: &NinePointArgs) -> anyhow::Result<i32> {
    let pairs = read_pairs_csv(&args.points)?;
    let default = OutlierRule::default();
    let rule = if args.no_reject { OutlierRule::NONE } else { OutlierRule { k_mad: args.k_mad.unwrap_or(default.k_mad), floor_mm: args.floor_mm.unwrap_or(default.floor_mm), ..default } };
    let fit = fit_nine_point(&pairs, &rule).map_err(|e| CalibError::InFile { path: args.points.clone(), problem: Box::new(e) })?;
    let [dx, dy] = fit.map.mm_per_px();
    if args.json {
        let out = json!({
            "points": args.points,
            "pairs": pairs.len(),
            "m": fit.map.m,
            "mm_per_px": [dx, dy],
            "rms_mm": fit.rms_mm,
            "max_mm": fit.max_mm,
            "residuals_mm": fit.residuals_mm,
            "dropped": fit.dropped,
        });
        println!("{}", serde_json::to_string_pretty(&out).context("serialising the result")?);
        return Ok(0);
    }
    let m = fit.map.m;
    println!("{}: {} pairs", args.points.display(), pairs.len());
    println!("M = [[{:.6e}, {:.6e}, {:.4}],", m[0][0], m[0][1], m[0][2]);
    println!("     [{:.6e}, {:.6e}, {:.4}]]", m[1][0], m[1][1], m[1][2]);
    println!("mm_per_px: u {dx:.5}, v {dy:.5}");
    println!("rms_mm: {:.4}  max_mm: {:.4} (over {} kept pairs)", fit.rms_mm, fit.max_mm, pairs.len() - fit.dropped.len());
    println!("residuals_mm (pair: u_px, v_px -> residual):");
    for (i, (p, r)) in pairs.iter().zip(&fit.residuals_mm).enumerate() {
        let mark = if fit.dropped.iter().any(|d| d.index == i) { "  (dropped)" } else { "" };
        println!("  {i:>3}: {:>9.2}, {:>9.2} -> {r:.4}{mark}", p.u_px, p.v_px);
    }
    match fit.dropped.as_slice() {
        [] => println!("dropped: none"),
        dropped => println!("dropped: {}", dropped.iter().map(|d| format!("pair {} ({:.3} mm leave-one-out)", d.index, d.residual_mm)).collect::<Vec<_>>().join(", ")),
    }
    Ok(0)
}
