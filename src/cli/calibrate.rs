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
    /// Zhang's calibration in the twin: render a checkerboard at several poses through a
    /// scenario camera's true lens, find its corners, calibrate, and score against the truth
    /// (exit 1 if the reprojection RMS exceeds 0.1 px).
    Zhang(ZhangArgs),
}

/// Arguments of `calibrate zhang`.
#[derive(Debug, clap::Args)]
pub struct ZhangArgs {
    /// A scenario TOML file: its camera (sensor, lens `k1 k2 k3 p1 p2`, noise) and seed are used.
    pub scenario: PathBuf,
    /// Which camera of the scenario.
    #[arg(long, value_enum, default_value = "offline")]
    pub camera: WhichCamera,
    /// Views of the board (at least 3).
    #[arg(long, default_value_t = 12)]
    pub views: usize,
    /// Radial coefficients to fit, 0–3.
    #[arg(long, default_value_t = 2)]
    pub radial: usize,
    /// Do not fit the tangential coefficients p1, p2.
    #[arg(long)]
    pub no_tangential: bool,
    /// Also calibrate a stereo head of two such cameras this far apart, mm, each turned 3° inwards.
    #[arg(long, value_name = "MM")]
    pub stereo_baseline_mm: Option<f64>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A scenario camera.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum WhichCamera {
    /// The offline camera.
    Offline,
    /// The online camera.
    Online,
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
        CalibrateKind::Zhang(a) => zhang(a),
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

fn zhang(args: &ZhangArgs) -> anyhow::Result<i32> {
    use celltwin::calib::LensTerms;
    use celltwin::render::{Antialiasing, Intrinsics, Renderer, Sensor};
    use celltwin::trial::zhang::{stereo_calibration, zhang_calibration, Board};
    use rand::SeedableRng;

    if args.views < 3 || args.radial > 3 || args.stereo_baseline_mm.is_some_and(|b| !(b > 0.0 && b <= 2000.0)) {
        anyhow::bail!("calibrate zhang: --views {} (expected at least 3), --radial {} (expected 0–3), --stereo-baseline-mm {:?} (expected 0–2000)", args.views, args.radial, args.stereo_baseline_mm);
    }
    let scenario = celltwin::scenario::Scenario::load(&args.scenario)?;
    let spec = match args.camera {
        WhichCamera::Offline => &scenario.spec.cameras.offline,
        WhichCamera::Online => &scenario.spec.cameras.online,
    };
    let truth = Intrinsics::from_spec(spec);
    let sensor = Sensor::from_spec(spec);
    let terms = LensTerms { radial: args.radial, tangential: !args.no_tangential };
    let renderer = Renderer::new(Antialiasing::from_settings(&scenario.spec.render))?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(scenario.spec.seed);
    let start = std::time::Instant::now();
    let run = zhang_calibration(&renderer, truth, &sensor, &Board::DEFAULT, args.views, terms, &mut rng)?;
    let total_s = start.elapsed().as_secs_f64();
    let (k, lens) = (run.calibration.camera.intrinsics, run.calibration.camera.lens);
    let rel = |e: f64, t: f64| (e - t) / t;
    let mut out = json!({
        "scenario": args.scenario,
        "camera": format!("{:?}", args.camera).to_lowercase(),
        "resolution_px": [truth.width, truth.height],
        "views": args.views,
        "estimate": { "fx_px": k.fx_px, "fy_px": k.fy_px, "cx_px": k.cx_px, "cy_px": k.cy_px, "k1": lens.k1, "k2": lens.k2, "k3": lens.k3, "p1": lens.p1, "p2": lens.p2 },
        "truth": { "fx_px": truth.fx, "fy_px": truth.fy, "cx_px": truth.cx, "cy_px": truth.cy, "k1": truth.k1, "k2": truth.k2, "k3": truth.k3, "p1": truth.p1, "p2": truth.p2 },
        "error": { "fx_rel": rel(k.fx_px, truth.fx), "fy_rel": rel(k.fy_px, truth.fy), "cx_px": k.cx_px - truth.cx, "cy_px": k.cy_px - truth.cy, "k1": lens.k1 - truth.k1, "k2": lens.k2 - truth.k2, "k3": lens.k3 - truth.k3, "p1": lens.p1 - truth.p1, "p2": lens.p2 - truth.p2 },
        "closed_form": { "fx_px": run.calibration.closed_form.fx_px, "fy_px": run.calibration.closed_form.fy_px, "cx_px": run.calibration.closed_form.cx_px, "cy_px": run.calibration.closed_form.cy_px },
        "reprojection_rms_px": run.calibration.rms_px,
        "reprojection_max_px": run.calibration.max_px,
        "detection_rms_px": run.detection_rms_px,
        "time_s": { "render": run.render_s, "detect": run.detect_s, "fit": run.fit_s, "total": total_s },
    });
    let mut ok = run.calibration.rms_px <= 0.1;
    if let Some(b) = args.stereo_baseline_mm {
        let toe_in = 3f64.to_radians();
        let right_in_left = nalgebra::Isometry3::new(nalgebra::Vector3::new(b * 1e-3, 0.0, 0.0), nalgebra::Vector3::new(0.0, -2.0 * toe_in, 0.0));
        let st = stereo_calibration(&renderer, [truth, truth], right_in_left.inverse(), &sensor, &Board::DEFAULT, args.views, terms, &mut rng)?;
        let est = st.calibration.left_in_right;
        let baseline_mm = est.translation.vector.norm() * 1e3;
        out["stereo"] = json!({
            "baseline_mm": baseline_mm,
            "true_baseline_mm": b,
            "baseline_error_mm": baseline_mm - b,
            "rotation_error_deg": est.rotation.angle_to(&st.true_left_in_right.rotation).to_degrees(),
            "reprojection_rms_px": st.calibration.rms_px,
            "detection_rms_px": st.detection_rms_px,
        });
        ok &= st.calibration.rms_px <= 0.1;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out).context("serialising the result")?);
    } else {
        let e = &out["error"];
        println!("{} camera, {} × {} px, {} views of a 10 × 7 checkerboard (20 mm squares) on {}", out["camera"].as_str().unwrap_or(""), truth.width, truth.height, args.views, renderer.adapter_description());
        println!("  fx {:.3} px (true {:.3}, {:+.2e}), fy {:.3} px (true {:.3}, {:+.2e})", k.fx_px, truth.fx, e["fx_rel"].as_f64().unwrap_or(f64::NAN), k.fy_px, truth.fy, e["fy_rel"].as_f64().unwrap_or(f64::NAN));
        println!("  cx {:.3} px (true {:.3}), cy {:.3} px (true {:.3})", k.cx_px, truth.cx, k.cy_px, truth.cy);
        println!("  k1 {:.6} (true {}), k2 {:.6} (true {}), k3 {:.6} (true {}), p1 {:.3e} (true {}), p2 {:.3e} (true {})", lens.k1, truth.k1, lens.k2, truth.k2, lens.k3, truth.k3, lens.p1, truth.p1, lens.p2, truth.p2);
        println!("  reprojection RMS {:.4} px (max {:.4}); detections vs true projections {:.4} px RMS", run.calibration.rms_px, run.calibration.max_px, run.detection_rms_px);
        println!("  time: render {:.2} s, detect {:.2} s, fit {:.3} s, total {:.2} s", run.render_s, run.detect_s, run.fit_s, total_s);
        if let Some(s) = out.get("stereo") {
            println!("  stereo: baseline {:.4} mm (true {b:.1}), rotation off by {:.4}°, joint RMS {:.4} px", s["baseline_mm"].as_f64().unwrap_or(f64::NAN), s["rotation_error_deg"].as_f64().unwrap_or(f64::NAN), s["reprojection_rms_px"].as_f64().unwrap_or(f64::NAN), b = s["true_baseline_mm"].as_f64().unwrap_or(f64::NAN));
        }
    }
    Ok(if ok { 0 } else { 1 })
}
