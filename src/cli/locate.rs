//! `celltwin locate --image FRAME.png --template TEMPLATE [--json]`: finds the frame in an online
//! image by edge template matching and prints the mark point p4 and the angle θ.

use std::path::PathBuf;

use celltwin::vision::{self, LocateParams, Template};

/// Arguments of `locate`.
#[derive(Debug, clap::Args)]
pub struct LocateArgs {
    /// Online camera image.
    #[arg(long)]
    pub image: PathBuf,
    /// Template JSON (written by `analyze --template-out`; format in `vision::locate`).
    #[arg(long)]
    pub template: PathBuf,
    /// Print JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
}

/// Template points farther than this from p4 (online px) are not a frame's: `vision::locate`'s
/// integer pixel offsets would overflow on them. (`Template::load` does not bound them yet.)
const MAX_TEMPLATE_OFFSET_PX: f64 = 1e6;

/// Runs the location and prints it; a frame that is not found is an error (exit 2).
pub fn run(args: &LocateArgs) -> anyhow::Result<i32> {
    let img = vision::load_gray(&args.image)?;
    let template = Template::load(&args.template)?;
    if let Some(p) = template.points.iter().find(|p| p[0].abs().max(p[1].abs()) > MAX_TEMPLATE_OFFSET_PX) {
        anyhow::bail!("{}: template point ({}, {}) px lies beyond ±{MAX_TEMPLATE_OFFSET_PX} px of p4; expected a frame's outline near p4", args.template.display(), p[0], p[1]);
    }
    let start = std::time::Instant::now();
    let found = vision::locate(&img, &template, &LocateParams::default())?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    if args.json {
        let mut v = serde_json::to_value(found)?;
        v["timing_ms"] = serde_json::json!({ "total": ms });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{}: mark p4 ({:.3}, {:.3}) px, θ {:.4}°, score {:.3}, Hausdorff {:.2} px, {} template points in view; {:.1} ms",
            args.image.display(),
            found.mark_px[0],
            found.mark_px[1],
            found.theta_deg,
            found.score,
            found.hausdorff_px,
            found.points_in_view,
            ms
        );
    }
    Ok(0)
}
