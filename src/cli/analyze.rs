//! `celltwin analyze --image PHOTO.png [--mm-per-px D] [--json]`: the offline measurement of a
//! frame photo (outer rectangle, holes, per-stage timing), optionally writing an online template.

use std::path::PathBuf;

use celltwin::vision::{self, OfflineParams, OfflineResult, Template};
use serde_json::{json, Value};

/// Arguments of `analyze`.
#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Grayscale (or colour, converted to luma) image of the frame on a darker background.
    #[arg(long)]
    pub image: PathBuf,
    /// Pixel size of the offline camera, mm/px: adds the measurements in mm.
    #[arg(long)]
    pub mm_per_px: Option<f64>,
    /// Print JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Write an online template (JSON) of the outline near p4 to this file; needs --mm-per-px and
    /// --online-mm-per-px.
    #[arg(long, requires_all = ["mm_per_px", "online_mm_per_px"])]
    pub template_out: Option<PathBuf>,
    /// Pixel size of the online camera the template is scaled to, mm/px.
    #[arg(long)]
    pub online_mm_per_px: Option<f64>,
    /// Extent of the template around p4, online px.
    #[arg(long, default_value_t = 900.0)]
    pub template_extent_px: f64,
}

/// Runs the measurement and prints it.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<i32> {
    if let Some(d) = args.mm_per_px {
        anyhow::ensure!(d > 0.0 && d.is_finite(), "--mm-per-px must be a positive number, got {d}");
    }
    let img = vision::load_gray(&args.image)?;
    let result = vision::analyze(&img, &OfflineParams::default())?;
    if let Some(path) = &args.template_out {
        let (offline, online) = (args.mm_per_px.expect("clap requires it"), args.online_mm_per_px.expect("clap requires it"));
        Template::from_outline(&result.outline, offline, online, args.template_extent_px)?.save(path)?;
    }
    let report = report_json(&result, args.mm_per_px);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let o = &result.outline;
        println!(
            "{}: outline centre ({:.3}, {:.3}) px, angle {:.4}°, {:.3} x {:.3} px, perimeter {:.2} px; {} holes; {:.1} ms",
            args.image.display(),
            o.center_px[0],
            o.center_px[1],
            o.angle_deg,
            o.length_px,
            o.width_px,
            o.perimeter_px,
            result.holes.len(),
            result.timing_ms.total
        );
        for (i, h) in result.holes.iter().enumerate() {
            let kind = if h.circular { "circle" } else { "enclosing circle" };
            println!("  hole {}: {kind} centre ({:.3}, {:.3}) px, radius {:.3} px, area {:.1} px²", i + 1, h.center_px[0], h.center_px[1], h.radius_px, h.area_px2);
        }
    }
    Ok(0)
}

/// The JSON report: px always, mm when the pixel size is known.
fn report_json(r: &OfflineResult, mm_per_px: Option<f64>) -> Value {
    let o = &r.outline;
    let mut report = json!({
        "outline": {
            "center_px": o.center_px,
            "angle_deg": o.angle_deg,
            "length_px": o.length_px,
            "width_px": o.width_px,
            "perimeter_px": o.perimeter_px,
            "corners_px": o.corners_px,
        },
        "holes": r.holes.iter().map(|h| json!({
            "center_px": h.center_px,
            "radius_px": h.radius_px,
            "area_px2": h.area_px2,
            "circular": h.circular,
        })).collect::<Vec<_>>(),
        "timing_ms": r.timing_ms,
    });
    if let Some(d) = mm_per_px {
        let mm = |p: [f64; 2]| [p[0] * d, p[1] * d];
        report["outline_mm"] = json!({
            "center_mm": mm(o.center_px),
            "angle_deg": o.angle_deg,
            "length_mm": o.length_px * d,
            "width_mm": o.width_px * d,
            "perimeter_mm": o.perimeter_px * d,
            "corners_mm": o.corners_px.map(mm),
        });
        report["holes_mm"] = json!(r.holes.iter().map(|h| json!({
            "center_mm": mm(h.center_px),
            "radius_mm": h.radius_px * d,
            "area_mm2": h.area_px2 * d * d,
            "circular": h.circular,
        })).collect::<Vec<_>>());
    }
    report
}
