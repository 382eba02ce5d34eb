//! `celltwin analyze`: the changeover tool. Measures a frame — a photo (`--image`, with its frame
//! model `--model` to register) or a frame model rendered by the twin's offline camera
//! (`--frame`, TOML or DXF) — with `vision`, and, when the pixel size is known, plans where the
//! four nozzles go (`grasp`), printing JSON with `--json`, drawing the plan with `--png`, and
//! writing the plan and its online template with `--plan-out` for the online cell. Without a
//! model the outline is measured as a fitted rectangle, and no template can be made.
//!
//! The plan is made from the measurement only, never from the frame model's hole list (which
//! only tells which end of a frame whose outline looks the same turned by 180° is which).

use std::path::{Path, PathBuf};

use anyhow::Context;
use celltwin::control::changeover::{TEMPLATE_EXTENT_PX, check_turn_distinct, drawing_holes_mm, outline_model};
use celltwin::control::{GammaBound, bounded_grasp};
use celltwin::fit::{self, CupPlan};
use celltwin::grasp::{GraspPlan, SearchMode};
use celltwin::scenario::{FrameModel, Scenario};
use celltwin::trial::calibrate::{offline_pose, pixel_calibration};
use celltwin::trial::imaging::Imaging;
use celltwin::trial::overlay::polyline;
use celltwin::vision::{self, ModelFit, OfflineParams, OfflineResult, OutlineModel, Template, TurnCheck};
use image::{GrayImage, Rgb};
use imageproc::drawing::draw_hollow_circle_mut;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

/// Arguments of `analyze`.
#[derive(Debug, clap::Args)]
#[command(group = clap::ArgGroup::new("input").required(true).args(["image", "frame"]))]
pub struct AnalyzeArgs {
    /// Grayscale (or colour, converted to luma) photo of the frame on a darker background.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// The frame model (TOML, or a DXF drawing in mm) of the `--image` photo, whose outline is
    /// registered onto it: the frame's pose, and the rectangle figures on the model's bounding
    /// rectangle. Needed for a template or a plan file.
    #[arg(long, requires = "image")]
    pub model: Option<PathBuf>,
    /// A frame model (TOML, or a DXF drawing in mm): the twin renders the offline camera's view
    /// of it, calibrates the pixel size from the drawing's outline (eq. 8) and measures the photo.
    #[arg(long)]
    pub frame: Option<PathBuf>,
    /// Thickness of a DXF frame model, mm (a drawing has none).
    #[arg(long, default_value_t = celltwin::scenario::dxf::DEFAULT_DXF_THICKNESS_MM)]
    pub thickness_mm: f64,
    /// A layer of the DXF drawing that is the part (repeatable; default: every layer).
    #[arg(long = "layer", value_name = "NAME", requires = "frame")]
    pub layers: Vec<String>,
    /// Scenario whose cameras and suction head to use (default: the embedded default scenario).
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Pixel size of the offline camera, mm/px: adds the measurements in mm and plans the grasp.
    /// With `--frame` it replaces the pixel calibration.
    #[arg(long)]
    pub mm_per_px: Option<f64>,
    /// The grasp search: `max-clearance` (default: the S = 0 placement farthest from every edge)
    /// or `paper` (seed 000's breadth-first search, first S = 0 node).
    #[arg(long, default_value = "max-clearance", value_parser = ["max-clearance", "paper"])]
    pub search: String,
    /// Print JSON instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Draw the measured outline, holes and planned nozzle cups over the image into this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Write the grasp plan (`plan.json`) and its online locate template (`template.json`) into
    /// this directory, for the online cell.
    #[arg(long)]
    pub plan_out: Option<PathBuf>,
    /// Write only an online template (JSON) of the frame model's outline and the measured holes
    /// to this file; needs the frame model, --mm-per-px and --online-mm-per-px.
    #[arg(long, requires_all = ["mm_per_px", "online_mm_per_px"])]
    pub template_out: Option<PathBuf>,
    /// Pixel size of the online camera the template is scaled to, mm/px (default: the
    /// scenario's online camera as specified).
    #[arg(long)]
    pub online_mm_per_px: Option<f64>,
    /// How far from p4 the template's search reaches, online px.
    #[arg(long, default_value_t = TEMPLATE_EXTENT_PX)]
    pub template_extent_px: f64,
    /// The online locate the fit check's view must serve (`--frame`): `outline` or `template`.
    #[arg(long, value_enum, default_value = "outline")]
    pub locate: super::run::LocateArg,
}

/// Runs the measurement (and the plan) and prints it.
pub fn run(args: &AnalyzeArgs) -> anyhow::Result<i32> {
    for (name, v) in [("--mm-per-px", args.mm_per_px), ("--online-mm-per-px", args.online_mm_per_px), ("--thickness-mm", Some(args.thickness_mm))] {
        if let Some(d) = v {
            anyhow::ensure!(d > 0.0 && d.is_finite(), "{name} must be a positive number, got {d}");
        }
    }
    let scenario = match &args.scenario {
        Some(path) => Scenario::load(path)?,
        None => Scenario::default_embedded()?,
    };
    let (img, mm_per_px, source, model) = match (&args.image, &args.frame) {
        (Some(path), _) => (vision::load_gray(path)?, args.mm_per_px, path.clone(), args.model.as_deref().map(|m| load_frame(m, args.thickness_mm, &args.layers)).transpose()?),
        (None, Some(path)) => {
            let model = load_frame(path, args.thickness_mm, &args.layers)?;
            let (img, d) = photograph(&model, args, &scenario)?;
            (img, Some(d), path.clone(), Some(model))
        }
        (None, None) => unreachable!("clap requires --image or --frame"),
    };
    let online_mm_per_px = args.online_mm_per_px.unwrap_or_else(|| scenario.spec.cameras.online.mm_per_px());
    let outline = model.as_ref().map(outline_model).transpose()?;
    let result = match (&model, &outline) {
        (Some(model), Some(outline)) => {
            let holes = drawing_holes_mm(model);
            // A frame that looks the same turned by 180° is measured either way round; the online
            // cell would refuse it, so no template or plan file is written for it.
            let turn = match check_turn_distinct(model, online_mm_per_px) {
                Ok(()) => TurnCheck::Holes(&holes),
                Err(e) if args.template_out.is_none() && args.plan_out.is_none() => {
                    eprintln!("warning: {e}");
                    TurnCheck::Either
                }
                Err(e) => return Err(e.into()),
            };
            vision::analyze_frame(&img, &ModelFit { model: outline, px_per_mm: None, turn }, &OfflineParams::default())?
        }
        _ => vision::analyze(&img, &OfflineParams::default())?,
    };
    let planned = match mm_per_px {
        Some(d) => Some(plan(&result, d, &scenario, &args.search)?),
        None => None,
    };
    let plan = planned.as_ref().map(|(p, _)| p.clone());
    let template = |outline: Option<&OutlineModel>| -> anyhow::Result<Template> {
        let outline = outline.context("a template needs the frame model (--frame, or --model with --image)")?;
        Ok(Template::from_offline(&result, outline, online_mm_per_px, args.template_extent_px)?)
    };
    if let Some(path) = &args.template_out {
        template(outline.as_ref())?.save(path)?;
    }
    let mut report = report_json(&result, mm_per_px);
    if let (Some(plan), Some(d)) = (&plan, mm_per_px) {
        report["grasp"] = grasp_json(plan, d, &scenario);
    }
    if let Some(dir) = &args.plan_out {
        let (plan, d) = (plan.as_ref().context("--plan-out needs the pixel size (--mm-per-px or --frame)")?, mm_per_px.unwrap_or(1.0));
        write_plan(dir, &report, plan, d, online_mm_per_px, &template(outline.as_ref())?)?;
    }
    if let Some(path) = &args.png {
        let cups = plan.as_ref().zip(mm_per_px).map(|(p, d)| (p, scenario.spec.suction.nozzle_radius_mm / d));
        draw(&img, &result, cups, path)?;
    }
    // With a frame model and its plan, the model against the scenario's cell (fit before physics).
    let fitted = match (&model, &planned, mm_per_px) {
        (Some(m), Some((p, bound)), Some(d)) => {
            let radius = scenario.spec.suction.nozzle_radius_mm;
            let pose = *result.frame.as_ref().context("the frame model's outline was registered")?.pose();
            let cups = p.nozzles.map(|n| pose.to_model([n.x, n.y]));
            Some(fit::check(&scenario.spec, m, &CupPlan::from_photo(p, bound, cups, d, radius), args.locate.method()))
        }
        _ => None,
    };
    if let Some(f) = &fitted {
        report["fit"] = serde_json::to_value(f)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_summary(&source, &result, plan.as_ref(), mm_per_px);
        if let Some(f) = &fitted {
            super::check::print_fit(f, &args.scenario.as_ref().map_or("the default scenario".to_string(), |p| p.display().to_string()), &[]);
        }
    }
    Ok(match (&plan, &fitted) {
        (Some(p), _) if !p.feasible => 1,
        (_, Some(f)) if !f.fits() => 1,
        _ => 0,
    })
}

/// A frame model: a DXF drawing with this thickness and these layers (all when none), or a
/// frame-model file (which says both itself: `--layer` is then an error).
pub fn load_frame(path: &Path, thickness_mm: f64, layers: &[String]) -> anyhow::Result<FrameModel> {
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("dxf")) {
        let opts = celltwin::scenario::dxf::DxfOptions { thickness_mm, layers: layers.to_vec(), ..Default::default() };
        return Ok(celltwin::scenario::dxf::load(path, &opts)?);
    }
    anyhow::ensure!(layers.is_empty(), "{}: --layer applies to a DXF drawing; a frame-model file names its drawing's layers with `layers`", path.display());
    Ok(FrameModel::load(path)?)
}

/// The offline camera's photo of the frame model on its stand (a seeded pose from the
/// scenario's seed), and the pixel size: `--mm-per-px`, or eq. 8 over ten photos against the
/// drawing's outline.
fn photograph(model: &FrameModel, args: &AnalyzeArgs, scenario: &Scenario) -> anyhow::Result<(GrayImage, f64)> {
    let mut scenario = scenario.clone();
    scenario.frames = vec![model.clone()];
    let imaging = Imaging::new(&scenario)?;
    let mut rng = ChaCha8Rng::seed_from_u64(scenario.spec.seed);
    let d = match args.mm_per_px {
        Some(d) => d,
        None => pixel_calibration(&scenario, &imaging, 0, &mut rng)?.mean_mm_per_px,
    };
    let pose = offline_pose(&mut rng);
    Ok((imaging.offline_photo(&scenario, 0, pose, &mut rng)?, d))
}

/// The grasp plan for the measured frame with the scenario's suction head at `d` mm/px, its cup
/// angle bounded by the cups' adjust range less the scenario's rotation play.
fn plan(result: &OfflineResult, d: f64, scenario: &Scenario, search: &str) -> anyhow::Result<(GraspPlan, GammaBound)> {
    let mode = if search == "paper" { SearchMode::Paper } else { SearchMode::MaxClearance };
    Ok(bounded_grasp(result, d, &scenario.spec.suction, scenario.spec.placement.angle_deg, mode)?)
}

/// The `grasp` object of the report.
fn grasp_json(p: &GraspPlan, d: f64, scenario: &Scenario) -> Value {
    let s = &scenario.spec.suction;
    json!({
        "search": format!("{:?}", p.mode),
        "feasible": p.feasible,
        "center_px": [p.center.x, p.center.y],
        "center_mm": [p.center.x * d, p.center.y * d],
        "gamma_deg": p.gamma.to_degrees(),
        "nozzles_px": p.nozzles.map(|n| [n.x, n.y]),
        "nozzle_radius_mm": s.nozzle_radius_mm,
        "pitch_mm": s.pitch_mm,
        "overlap_area_mm2": p.overlap_area * d * d,
        "clearance_mm": p.clearance * d,
        "d_offline_mm": p.d_offline * d,
        "d_offline_px": p.d_offline,
        "vartheta_deg": p.vartheta.to_degrees(),
        "nodes_searched": p.nodes_searched,
    })
}

/// `plan.json` (the report with the grasp, and the template's file name) and `template.json`.
fn write_plan(dir: &Path, report: &Value, plan: &GraspPlan, d: f64, online_mm_per_px: f64, template: &Template) -> anyhow::Result<()> {
    anyhow::ensure!(plan.feasible, "no placement of the nozzles avoids every hole: no plan written");
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    template.save(&dir.join("template.json"))?;
    let plan_file = json!({
        "mm_per_px": d,
        "online_mm_per_px": online_mm_per_px,
        "template": "template.json",
        "outline": report["outline"],
        "grasp": report["grasp"],
    });
    let path = dir.join("plan.json");
    std::fs::write(&path, serde_json::to_string_pretty(&plan_file)?).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The image with the measured outline (red), its rectangle (yellow), holes (orange) and the
/// nozzle cups of radius `cups.1` px (green when the plan is feasible, magenta when not).
fn draw(img: &GrayImage, r: &OfflineResult, cups: Option<(&GraspPlan, f64)>, path: &Path) -> anyhow::Result<()> {
    let mut rgb = image::DynamicImage::ImageLuma8(img.clone()).to_rgb8();
    polyline(&mut rgb, &r.outline.contour_px, true, Rgb([255, 40, 40]));
    polyline(&mut rgb, &r.outline.corners_px, true, Rgb([255, 200, 0]));
    for h in &r.holes {
        polyline(&mut rgb, &h.contour_px, true, Rgb([255, 140, 0]));
    }
    if let Some((p, radius_px)) = cups {
        let colour = if p.feasible { Rgb([40, 230, 40]) } else { Rgb([230, 40, 230]) };
        for n in &p.nozzles {
            for dr in 0..3 {
                draw_hollow_circle_mut(&mut rgb, (n.x.round() as i32, n.y.round() as i32), radius_px.round() as i32 + dr, colour);
            }
        }
    }
    rgb.save(path).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn print_summary(source: &Path, result: &OfflineResult, plan: Option<&GraspPlan>, mm_per_px: Option<f64>) {
    let o = &result.outline;
    println!(
        "{}: outline centre ({:.3}, {:.3}) px, angle {:.4}°, {:.3} x {:.3} px, perimeter {:.2} px; {} holes; {:.1} ms",
        source.display(),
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
    if let (Some(p), Some(d)) = (plan, mm_per_px) {
        let verdict = if p.feasible { "all four nozzles on material" } else { "NO placement avoids every hole; best one shown" };
        println!(
            "grasp ({:?}): centre ({:.2}, {:.2}) px, γ {:.2}°, overlap {:.3} mm², clearance {:.3} mm, d_offline {:.3} mm, ϑ {:.2}°, {} nodes — {verdict}",
            p.mode,
            p.center.x,
            p.center.y,
            p.gamma.to_degrees(),
            p.overlap_area * d * d,
            p.clearance * d,
            p.d_offline * d,
            p.vartheta.to_degrees(),
            p.nodes_searched
        );
    }
}

/// The report: px always, mm when the pixel size is known.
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
    if let Some(f) = &r.frame {
        let reg = &f.registration;
        report["frame"] = json!({
            "origin_px": reg.pose.origin_px,
            "axis_deg": reg.pose.axis_deg,
            "px_per_mm": reg.pose.px_per_mm,
            "score": reg.score(),
            "rms_px": reg.rms_px,
            "turn": f.turn,
        });
    }
    if let Some(d) = mm_per_px {
        let mm = |p: [f64; 2]| [p[0] * d, p[1] * d];
        report["mm_per_px"] = json!(d);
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
