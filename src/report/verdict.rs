//! The changeover verdict of `celltwin validate`: one self-contained HTML page that says go or
//! no-go for a frame model in a cell, and why — the fit checks, the plan drawn on the frame over
//! its clearance map, the robustness margin, the success rate with its 95 % Wilson score interval,
//! the error statistics, and every failure with its forensics.

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;
use image::{Rgba, RgbaImage};

use super::{HEAD, ReportError, escape, forensics_of, num, svg, thumbnail};
use crate::fit::margin::{ClearanceMap, Margin};
use crate::fit::{CupPlan, FitReport, Severity};
use crate::metrics::{Stats, Z_95, wilson_interval};
use crate::scenario::{FrameModel, Scenario};
use crate::sweep::{PointSummary, TrialRecord};
use crate::trial::forensics::{Forensics, leak_words};
use crate::trial::overlay::sealed_colour;

/// Cell size of the clearance map drawn on the page, mm.
const MAP_STEP_MM: f64 = 0.4;
/// Pixels per mm of the drawings of the frame.
const DRAW_PX_PER_MM: f64 = 4.0;
/// Failures drawn with their render and cups; the rest are listed.
const FAILURES_DRAWN: usize = 24;

/// The trials a verdict was reached on.
#[derive(Debug, Clone, Copy)]
pub struct Trials<'a> {
    /// The sweep directory they were written to (renders are read from it).
    pub dir: &'a Path,
    /// Their summary against the scenario's acceptance.
    pub summary: &'a PointSummary,
    /// Their records.
    pub records: &'a [TrialRecord],
    /// Wall-clock of the trials alone, s.
    pub wall_s: f64,
}

/// Everything the verdict page shows.
#[derive(Debug, Clone, Copy)]
pub struct VerdictInput<'a> {
    /// The frame model as validated.
    pub model: &'a FrameModel,
    /// Its file.
    pub frame_path: &'a Path,
    /// The cell (the scenario, its frames replaced by the model).
    pub scenario: &'a Scenario,
    /// The fit checks: on the drawing's plan, and on the changeover's plan from the photo.
    pub fits: &'a [FitReport],
    /// The changeover's plan (from the offline photo), when the twin made one.
    pub plan: Option<&'a CupPlan>,
    /// The plan's robustness margin on the drawing.
    pub margin: Option<Margin>,
    /// The trials, when they ran.
    pub trials: Option<Trials<'a>>,
    /// Why the changeover stopped before the trials, when it did (e.g. the offline measurement
    /// failed).
    pub setup_failure: Option<&'a str>,
    /// Wall-clock of the whole validation, s.
    pub wall_s: f64,
}

/// Go or no-go, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Decision {
    /// Go: the frame fits the cell and the trials meet the scenario's acceptance.
    pub go: bool,
    /// What stands against it (empty for go).
    pub reasons: Vec<String>,
    /// The success rate's 95 % Wilson score interval, when trials ran.
    pub interval: Option<(f64, f64)>,
}

/// The verdict: no-go on any misfit (before the trials), on a changeover that could not be made,
/// or when the trials miss the scenario's acceptance; go otherwise.
pub fn decide(input: &VerdictInput) -> Decision {
    let mut reasons: Vec<String> = input.fits.iter().flat_map(|f| f.misfits().map(|c| format!("{} ({} plan): {}", c.aspect.name(), f.plan.source, c.message))).collect();
    if let Some(cause) = input.setup_failure {
        reasons.push(format!("the changeover could not be made in the twin: {cause}"));
    }
    let interval = input.trials.map(|t| wilson_interval(t.summary.successes, t.summary.trials, Z_95));
    match input.trials {
        Some(t) => reasons.extend(t.summary.problems.iter().cloned()),
        None if reasons.is_empty() => reasons.push("no trials ran".into()),
        None => {}
    }
    Decision { go: reasons.is_empty(), reasons, interval }
}

/// The verdict page.
pub fn verdict_html(input: &VerdictInput, decision: &Decision) -> Result<String, ReportError> {
    let mut h = String::from(HEAD).replace("<title>celltwin sweep report</title>", "<title>celltwin changeover verdict</title>");
    h.push_str("<style>.verdict{font-size:28px;padding:.3em .6em;display:inline-block;border-radius:6px;color:#fff}.go{background:#2e7d32}.nogo{background:#c62828}svg.frame{border:1px solid #ccc;background:#fafafa}td.wrap{text-align:left;max-width:60em}</style>");
    let m = input.model;
    let s = &input.scenario.spec;
    write!(h, "<h1>Changeover verdict: {} in the cell of {}</h1>", escape(&m.name), escape(&input.scenario.source.display().to_string())).unwrap();
    let (class, word) = if decision.go { ("go", "GO") } else { ("nogo", "NO-GO") };
    write!(h, "<p><span class=\"verdict {class}\">{word}</span></p>").unwrap();
    if decision.reasons.is_empty() {
        h.push_str("<p>The frame fits the cell, and the trials meet the scenario's acceptance.</p>");
    } else {
        h.push_str("<ul>");
        for r in &decision.reasons {
            write!(h, "<li>{}</li>", escape(r)).unwrap();
        }
        h.push_str("</ul>");
    }
    write!(
        h,
        "<p>Frame model <code>{}</code>: {} holes, {:.1} g, {} mm thick. Scenario <code>{}</code>, seed {}. Validated in {:.1} s.</p>",
        escape(&input.frame_path.display().to_string()),
        m.holes.len(),
        m.mass_kg() * 1e3,
        m.thickness_m * 1e3,
        escape(&s.name),
        s.seed,
        input.wall_s
    )
    .unwrap();
    results(&mut h, input, decision);
    fit_table(&mut h, input.fits);
    plan_section(&mut h, input);
    if let Some(t) = input.trials {
        errors(&mut h, t);
        failures(&mut h, input, t)?;
    }
    // Its `trials` is what would have run; on a no-go before physics none did.
    let summary = if input.trials.is_some() { "scenario as run" } else { "scenario (no trial ran: the verdict was reached before physics)" };
    write!(h, "<h2>The cell</h2><details><summary>{summary}</summary><pre>{}</pre></details>", escape(&toml::to_string(s).unwrap_or_default())).unwrap();
    h.push_str("</body></html>\n");
    Ok(h)
}

fn results(h: &mut String, input: &VerdictInput, decision: &Decision) {
    let a = &input.scenario.spec.acceptance;
    h.push_str("<h2>Results</h2><table>");
    let row = |h: &mut String, k: &str, v: String| write!(h, "<tr><th class=\"l\">{k}</th><td class=\"l\">{v}</td></tr>").unwrap();
    match (input.trials, decision.interval) {
        (Some(t), Some((lo, hi))) => {
            let p = t.summary;
            row(h, "trials", format!("{} closed-loop trials with the scenario's placement play (±{} mm, ±{}°)", p.trials, input.scenario.spec.placement.offset_mm, input.scenario.spec.placement.angle_deg));
            row(h, "success rate", format!("{} of {}: {:.2} % (acceptance: at least {:.2} %)", p.successes, p.trials, 100.0 * p.success_rate, 100.0 * a.min_success_rate));
            let firm = if lo >= a.min_success_rate {
                "its lower bound clears the acceptance".to_string()
            } else if hi < a.min_success_rate {
                "the whole interval lies below the acceptance".to_string()
            } else {
                "it straddles the acceptance: more trials would firm the verdict".to_string()
            };
            row(h, "95 % interval", format!("{:.2} % – {:.2} % (Wilson score interval; {firm})", 100.0 * lo, 100.0 * hi));
            row(h, "wall time", format!("{:.1} s for the trials ({:.1} trials/s), {:.1} s in all", t.wall_s, p.trials as f64 / t.wall_s.max(1e-9), input.wall_s));
        }
        _ => row(h, "trials", "none ran: the verdict was reached before physics".into()),
    }
    if let Some(mg) = input.margin {
        row(h, "robustness margin", format!("all four cups stay wholly on material for a pick off by up to {:.2} mm in any direction, or turned by up to {:.2}° about the cups' centre (on the drawing)", mg.offset_mm, mg.rotation_deg));
    }
    h.push_str("</table>");
}

fn fit_table(h: &mut String, fits: &[FitReport]) {
    h.push_str("<h2>Fit before physics</h2><p>From nominal specs only: the scenario and the drawing, before any trial.</p><table><tr><th class=\"l\">plan</th><th class=\"l\">check</th><th class=\"l\">result</th><th class=\"l\">what was found</th></tr>");
    for f in fits {
        for c in &f.checks {
            let (class, word) = match c.severity {
                Severity::Fits => ("ok", "fits"),
                Severity::Note => ("", "note"),
                Severity::Misfit => ("fail", "misfit"),
            };
            write!(h, "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l {class}\">{word}</td><td class=\"wrap\">{}</td></tr>", escape(&f.plan.source), c.aspect.name(), escape(&c.message)).unwrap();
        }
    }
    h.push_str("</table>");
}

fn plan_section(h: &mut String, input: &VerdictInput) {
    let m = input.model;
    let Some(plan) = input.plan.or_else(|| input.fits.first().map(|f| &f.plan)) else { return };
    write!(
        h,
        "<h2>The plan on the frame</h2><p>The {} plan: γ = {:+.2}° (within ±{:.1}°: the cups' ±{}° less the ±{}° play), cups clear of every hole and edge by {:.2} mm. The map shows, at every point of the frame, the distance to the nearest hole or edge; a cup of {} mm radius fits where it exceeds {} mm.</p>",
        escape(&plan.source),
        plan.gamma_deg,
        plan.gamma_bound_deg,
        input.scenario.spec.suction.adjust_range_deg,
        input.scenario.spec.placement.angle_deg,
        plan.clearance_mm,
        plan.radius_mm,
        plan.radius_mm
    )
    .unwrap();
    let failed: Vec<Forensics> = input.trials.map(|t| t.records.iter().filter(|r| !r.outcome.success).filter_map(forensics_of).collect()).unwrap_or_default();
    h.push_str(&frame_svg(m, plan, &failed, true));
    let r = plan.radius_mm;
    write!(h, "<p style=\"font-size:12px\">Colour: distance to the nearest hole or edge, {} (0 mm) → {} ({r} mm, a cup's radius) → {} ({} mm and more). Blue circles: the planned cups.{}</p>", swatch(0.0, r), swatch(r, r), swatch(r + 3.0, r), r + 3.0, if failed.is_empty() { "" } else { " Filled disks: the cups of the failed trials where they truly sat, green all sealed to red none." }).unwrap();
}

fn swatch(d: f64, r: f64) -> String {
    let c = room_colour(d, r);
    format!("<span style=\"display:inline-block;width:1em;height:1em;background:rgb({},{},{})\"></span>", c[0], c[1], c[2])
}

/// The colour of a point `d` mm from the nearest hole or edge, for cups of radius `r` mm.
fn room_colour(d: f64, r: f64) -> [u8; 4] {
    let lerp = |a: [f64; 3], b: [f64; 3], t: f64| [0, 1, 2].map(|k| (a[k] + (b[k] - a[k]) * t.clamp(0.0, 1.0)) as u8);
    let (red, yellow, green) = ([214.0, 48.0, 39.0], [250.0, 204.0, 60.0], [46.0, 150.0, 70.0]);
    let [r_, g, b] = if d < r { lerp(red, yellow, d / r) } else { lerp(yellow, green, (d - r) / 3.0) };
    [r_, g, b, 255]
}

/// The frame (outline, holes) drawn in SVG, mm, with the clearance map under it when `map`, the
/// plan's cups and the failed trials' cups.
fn frame_svg(m: &FrameModel, plan: &CupPlan, failed: &[Forensics], map: bool) -> String {
    let (lo, hi) = m.outline.bounding_box();
    let (lo, hi) = ([lo.x * 1e3, lo.y * 1e3], [hi.x * 1e3, hi.y * 1e3]);
    let pad = 4.0;
    let (w, ht) = (hi[0] - lo[0] + 2.0 * pad, hi[1] - lo[1] + 2.0 * pad);
    let scale = if map { DRAW_PX_PER_MM } else { 1.6 };
    let mut s = format!(
        "<svg class=\"frame\" xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"{} {} {w} {ht}\"><g transform=\"scale(1,-1)\">",
        w * scale,
        ht * scale,
        lo[0] - pad,
        -(hi[1] + pad)
    );
    if map {
        let cm = ClearanceMap::of(m, MAP_STEP_MM);
        let mut img = RgbaImage::new(cm.size[0] as u32, cm.size[1] as u32);
        for j in 0..cm.size[1] {
            for i in 0..cm.size[0] {
                let d = cm.room_mm[j * cm.size[0] + i];
                let px = if d <= 0.0 { [0, 0, 0, 0] } else { room_colour(d, plan.radius_mm) };
                // Image rows run down, the frame's y up.
                img.put_pixel(i as u32, (cm.size[1] - 1 - j) as u32, Rgba(px));
            }
        }
        let mut png = Vec::new();
        if image::DynamicImage::ImageRgba8(img).write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).is_ok() {
            let (x0, y0) = (cm.origin_mm[0] - cm.step_mm / 2.0, cm.origin_mm[1] - cm.step_mm / 2.0);
            let (iw, ih) = (cm.size[0] as f64 * cm.step_mm, cm.size[1] as f64 * cm.step_mm);
            // The image is drawn upright, so undo the flip around it.
            write!(s, "<g transform=\"translate(0,{}) scale(1,-1)\"><image x=\"{x0}\" y=\"{y0}\" width=\"{iw}\" height=\"{ih}\" preserveAspectRatio=\"none\" href=\"data:image/png;base64,{}\"/></g>", 2.0 * y0 + ih, base64::engine::general_purpose::STANDARD.encode(png)).unwrap();
        }
    }
    let path = |shape: &crate::geom::Shape| {
        let p = shape.to_polygon(2e-5);
        let pts: Vec<String> = p.points.iter().map(|q| format!("{:.3},{:.3}", q.x * 1e3, q.y * 1e3)).collect();
        format!("M{}Z", pts.join("L"))
    };
    write!(s, "<path d=\"{}\" fill=\"none\" stroke=\"#222\" stroke-width=\"0.3\"/>", path(&m.outline)).unwrap();
    for hole in &m.holes {
        write!(s, "<path d=\"{}\" fill=\"#fff\" stroke=\"#222\" stroke-width=\"0.2\"/>", path(hole)).unwrap();
    }
    for f in failed {
        if let Some(p) = &f.pick {
            for c in &p.cups {
                let col = sealed_colour(c.sealed_fraction).0;
                write!(s, "<circle cx=\"{:.3}\" cy=\"{:.3}\" r=\"{:.3}\" fill=\"rgb({},{},{})\" fill-opacity=\"0.45\" stroke=\"none\"/>", c.centre_mm[0], c.centre_mm[1], p.radius_mm, col[0], col[1], col[2]).unwrap();
            }
        }
    }
    for c in &plan.cups_mm {
        write!(s, "<circle cx=\"{:.3}\" cy=\"{:.3}\" r=\"{:.3}\" fill=\"none\" stroke=\"#1565c0\" stroke-width=\"0.4\"/>", c[0], c[1], plan.radius_mm).unwrap();
    }
    s + "</g></svg>"
}

fn stats_row(h: &mut String, name: &str, unit: &str, s: Option<Stats>) {
    let f = |g: fn(&Stats) -> f64| num(s.as_ref().map(g), 4);
    write!(h, "<tr><td class=\"l\">{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{unit}</td></tr>", s.map_or(0, |s| s.n), f(|s| s.max), f(|s| s.mean), f(|s| s.std), f(|s| s.p95), f(|s| s.p99)).unwrap();
}

fn errors(h: &mut String, t: Trials) {
    let vision = |k: &str| -> Vec<f64> { t.records.iter().filter_map(|r| r.outcome.extra.get("vision_error").and_then(|v| v.get(k)).and_then(|v| v.as_f64())).collect() };
    let p = t.summary;
    h.push_str("<h2>Error statistics</h2><table><tr><th class=\"l\"></th><th>n</th><th>max |e|</th><th>mean</th><th>std</th><th>p95 |e|</th><th>p99 |e|</th><th class=\"l\">unit</th></tr>");
    stats_row(h, "place error x (successes)", "mm", p.place_error_mm_x);
    stats_row(h, "place error y (successes)", "mm", p.place_error_mm_y);
    stats_row(h, "place error angle (successes)", "°", p.place_error_deg);
    let (vx, vy, va) = (vision("x_mm"), vision("y_mm"), vision("angle_deg"));
    stats_row(h, "vision error x", "mm", Stats::of_any(&vx));
    stats_row(h, "vision error y", "mm", Stats::of_any(&vy));
    stats_row(h, "vision error angle", "°", Stats::of_any(&va));
    h.push_str("</table><div class=\"plots\">");
    let placed = |f: fn(&TrialRecord) -> Option<f64>| t.records.iter().filter_map(f).collect::<Vec<f64>>();
    h.push_str(&svg::histogram("Place error x", "mm", &placed(|r| r.outcome.place_error_mm_x), 24));
    h.push_str(&svg::histogram("Place error y", "mm", &placed(|r| r.outcome.place_error_mm_y), 24));
    h.push_str(&svg::histogram("Place error angle", "degrees", &placed(|r| r.outcome.place_error_deg), 24));
    h.push_str(&svg::histogram("Vision error angle", "degrees", &va, 24));
    h.push_str("</div>");
}

fn failures(h: &mut String, input: &VerdictInput, t: Trials) -> Result<(), ReportError> {
    let failed: Vec<&TrialRecord> = t.records.iter().filter(|r| !r.outcome.success).collect();
    write!(h, "<h2>Failures ({})</h2>", failed.len()).unwrap();
    if failed.is_empty() {
        h.push_str("<p>No trial failed.</p>");
        return Ok(());
    }
    h.push_str("<table><tr><th>trial</th><th class=\"l\">class</th><th class=\"l\">stage</th><th class=\"l\">physical cause</th><th class=\"l\">what the truth shows</th></tr>");
    for r in &failed {
        let (stage, cause, summary) = match forensics_of(r).and_then(|f| f.finding) {
            Some(f) => (f.stage.name().to_string(), f.cause.name().to_string(), f.summary),
            None => ("–".into(), "–".into(), r.outcome.cause.clone().unwrap_or_default()),
        };
        write!(h, "<tr><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"wrap\">{}</td></tr>", r.trial, escape(r.outcome.failure.as_deref().unwrap_or("")), escape(&stage), escape(&cause), escape(&summary)).unwrap();
    }
    h.push_str("</table><div>");
    for r in failed.iter().take(FAILURES_DRAWN) {
        h.push_str("<figure>");
        if let Some(rel) = &r.render {
            let png = thumbnail(&t.dir.join(rel))?;
            write!(h, "<img alt=\"trial {}\" src=\"data:image/png;base64,{}\">", r.trial, base64::engine::general_purpose::STANDARD.encode(png)).unwrap();
        }
        let f = forensics_of(r);
        if let (Some(f), Some(plan)) = (&f, input.plan) {
            h.push_str(&frame_svg(input.model, plan, std::slice::from_ref(f), false));
            if let Some(p) = &f.pick {
                let cups: Vec<String> = p
                    .cups
                    .iter()
                    .enumerate()
                    .map(|(k, c)| {
                        let leaks: Vec<String> = c.leaks.iter().map(|l| format!("{:.0} % {}", 100.0 * l.fraction, leak_words(&l.place))).collect();
                        format!("cup {}: {:.0} % sealed{}", k + 1, 100.0 * c.sealed_fraction, if leaks.is_empty() { String::new() } else { format!(" ({})", leaks.join(", ")) })
                    })
                    .collect();
                write!(h, "<br>{}", escape(&cups.join("; "))).unwrap();
            }
        }
        write!(h, "<figcaption>trial {}: {}</figcaption></figure>", r.trial, escape(r.outcome.failure.as_deref().unwrap_or(""))).unwrap();
    }
    h.push_str("</div>");
    if failed.len() > FAILURES_DRAWN {
        write!(h, "<p>… and {} more in the table above.</p>", failed.len() - FAILURES_DRAWN).unwrap();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn room_colours_run_red_to_yellow_below_a_cup_radius_and_on_to_green() {
        assert_eq!(room_colour(0.0, 4.0), [214, 48, 39, 255]);
        assert_eq!(room_colour(4.0, 4.0), [250, 204, 60, 255]);
        assert_eq!(room_colour(10.0, 4.0), [46, 150, 70, 255]);
    }
}
