//! The HTML report of a sweep directory: one self-contained file (inline CSS and SVG, renders as
//! base64 data URIs, no network) with per grid point success rates and error statistics, plots,
//! the failures by class with their renders, and the scenarios' text.

pub mod plot;
mod svg;
pub mod ur5;
pub mod verdict;

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use base64::Engine as _;

use crate::sweep::{self, Manifest, Summary, SweepError, TrialRecord};
use crate::trial::forensics::Forensics;

/// Renders shown per failure class; the rest are counted.
const RENDERS_PER_CLASS: usize = 12;
/// Width of the renders embedded in the report, pixels.
const THUMBNAIL_WIDTH_PX: u32 = 360;

/// Everything that can go wrong writing a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The sweep directory cannot be read.
    #[error(transparent)]
    Sweep(#[from] SweepError),
    /// A render is not a readable image.
    #[error("{}: {problem}", path.display())]
    Render {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        problem: String,
    },
    /// A file cannot be read or written.
    #[error("{}: {error}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        error: std::io::Error,
    },
}

/// Write the report of sweep directory `dir` to `out`.
pub fn write_report(dir: &Path, out: &Path) -> Result<(), ReportError> {
    let html = report_html(dir)?;
    std::fs::write(out, html).map_err(|error| ReportError::Io { path: out.to_path_buf(), error })
}

/// The report of sweep directory `dir` as one HTML document.
pub fn report_html(dir: &Path) -> Result<String, ReportError> {
    let manifest = sweep::read_manifest(dir)?;
    let records = sweep::read_records(dir)?;
    let summary = sweep::summarise(&manifest.plan, &records);
    let mut h = String::from(HEAD);
    let verdict = if summary.accepted { "<span class=\"ok\">all grid points accepted</span>" } else { "<span class=\"fail\">acceptance not met</span>" };
    write!(h, "<h1>celltwin sweep: {}</h1>", escape(&dir.display().to_string())).unwrap();
    write!(h, "<p>{} of {} planned trials, {} grid points, {} seed replica(s), shard {}: {verdict}.</p>", summary.trials, summary.planned, summary.points.len(), manifest.plan.seeds, manifest.shard).unwrap();
    points_table(&mut h, &summary);
    plots(&mut h, &manifest, &summary, &records);
    failures(&mut h, dir, &summary, &records)?;
    scenarios(&mut h, &manifest);
    h.push_str("</body></html>\n");
    Ok(h)
}

const HEAD: &str = "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>celltwin sweep report</title><style>\
body{font-family:sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse;margin:.5em 0}\
td,th{border:1px solid #ccc;padding:2px 6px;font-size:13px;text-align:right}th{background:#f3f3f3}\
td.l,th.l{text-align:left}.ok{color:#2e7d32;font-weight:bold}.fail{color:#c62828;font-weight:bold}\
.plots{display:flex;flex-wrap:wrap;gap:8px}.plot{border:1px solid #ddd}pre{background:#f7f7f7;padding:.5em;font-size:12px;overflow:auto}\
figure{display:inline-block;margin:4px;font-size:11px;max-width:380px}figure img{width:360px;image-rendering:auto;border:1px solid #999}\
</style></head><body>";

/// Escape text for HTML and XML.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn num(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".to_string(), |v| format!("{v:.digits$}"))
}

fn points_table(h: &mut String, summary: &Summary) {
    // UR5 points' detection and tracking errors, when the sweep has any.
    let ur5 = summary.points.iter().any(|p| p.detection_error_mm.is_some() || p.tracking_error_at_grasp_mm.is_some());
    h.push_str("<h2>Grid points</h2><table><tr><th>point</th><th class=\"l\">scenario</th><th class=\"l\">set</th><th>trials</th><th>success</th>");
    for e in ["x mm", "y mm", "angle °"] {
        write!(h, "<th>{e} max</th><th>{e} mean</th><th>{e} p95</th>").unwrap();
    }
    if ur5 {
        for e in ["detection mm", "tracking at grasp mm"] {
            write!(h, "<th>{e} max</th><th>{e} mean</th><th>{e} p95</th>").unwrap();
        }
    }
    h.push_str("<th>cycle s</th><th class=\"l\">failures</th><th class=\"l\">acceptance</th></tr>");
    for p in &summary.points {
        write!(h, "<tr><td>{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{} / {}</td><td>{:.1} %</td>", p.point, escape(&p.scenario), escape(&p.label()), p.trials, p.planned, 100.0 * p.success_rate).unwrap();
        let errors = [p.place_error_mm_x, p.place_error_mm_y, p.place_error_deg, p.detection_error_mm, p.tracking_error_at_grasp_mm];
        for s in &errors[..if ur5 { 5 } else { 3 }] {
            write!(h, "<td>{}</td><td>{}</td><td>{}</td>", num(s.map(|s| s.max), 3), num(s.map(|s| s.mean), 3), num(s.map(|s| s.p95), 3)).unwrap();
        }
        let failures = p.failures.iter().map(|(k, n)| format!("{k} ×{n}")).collect::<Vec<_>>().join(", ");
        let verdict = if p.accepted { "<span class=\"ok\">met</span>".to_string() } else { format!("<span class=\"fail\">not met</span>: {}", escape(&p.problems.join("; "))) };
        write!(h, "<td>{}</td><td class=\"l\">{}</td><td class=\"l\">{verdict}</td></tr>", num(p.cycle_s_mean, 2), escape(&failures)).unwrap();
    }
    h.push_str("</table>");
}

fn plots(h: &mut String, manifest: &Manifest, summary: &Summary, records: &[TrialRecord]) {
    let placed = |f: fn(&TrialRecord) -> Option<f64>| records.iter().filter_map(f).collect::<Vec<f64>>();
    h.push_str("<h2>Place error</h2><div class=\"plots\">");
    h.push_str(&svg::histogram("Place error x", "mm", &placed(|r| r.outcome.place_error_mm_x), 24));
    h.push_str(&svg::histogram("Place error y", "mm", &placed(|r| r.outcome.place_error_mm_y), 24));
    h.push_str(&svg::histogram("Place error angle", "degrees", &placed(|r| r.outcome.place_error_deg), 24));
    let offset: Vec<_> = records
        .iter()
        .filter_map(|r| {
            let o = &r.outcome;
            Some((o.placement_dx_mm?.hypot(o.placement_dy_mm?), o.place_error_mm_x?.hypot(o.place_error_mm_y?), o.success))
        })
        .collect();
    h.push_str(&svg::scatter("Place error vs placement offset", "placement offset |d| (mm)", "|place error| (mm)", &offset));
    let angle: Vec<_> = records.iter().filter_map(|r| Some((r.outcome.placement_angle_deg?, r.outcome.place_error_deg?.abs(), r.outcome.success))).collect();
    h.push_str(&svg::scatter("Angle error vs placement angle", "placement angle (°)", "|angle error| (°)", &angle));
    h.push_str("</div>");
    let swept: Vec<_> = manifest.plan.axes.iter().enumerate().filter(|(_, a)| a.values.len() > 1).collect();
    if swept.is_empty() {
        return;
    }
    h.push_str("<h2>Success against each swept key</h2><div class=\"plots\">");
    for (i, axis) in swept {
        let rates: Vec<f64> = axis
            .values
            .iter()
            .map(|v| {
                let (ok, n) = summary.points.iter().filter(|p| p.set[i].1 == *v).fold((0, 0), |(ok, n), p| (ok + p.successes, n + p.trials));
                if n == 0 { 0.0 } else { ok as f64 / n as f64 }
            })
            .collect();
        h.push_str(&svg::category_line(&format!("Success vs {}", axis.key), &axis.key, "success rate", &axis.values, &rates, (0.0, 1.0)));
    }
    h.push_str("</div>");
}

fn failures(h: &mut String, dir: &Path, summary: &Summary, records: &[TrialRecord]) -> Result<(), ReportError> {
    let mut by_class: BTreeMap<&str, Vec<&TrialRecord>> = BTreeMap::new();
    for r in records.iter().filter(|r| !r.outcome.success) {
        by_class.entry(r.outcome.failure.as_deref().unwrap_or("unclassified")).or_default().push(r);
    }
    h.push_str("<h2>Failures by class</h2>");
    if by_class.is_empty() {
        h.push_str("<p>No trial failed.</p>");
        return Ok(());
    }
    h.push_str("<table><tr><th class=\"l\">class</th><th>trials</th><th class=\"l\">grid points</th></tr>");
    for (class, recs) in &by_class {
        let mut points: Vec<u32> = recs.iter().map(|r| r.point).collect();
        points.dedup();
        write!(h, "<tr><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}</td></tr>", escape(class), recs.len(), points.iter().map(u32::to_string).collect::<Vec<_>>().join(", ")).unwrap();
    }
    h.push_str("</table>");
    causes_table(h, &by_class);
    for (class, recs) in &by_class {
        write!(h, "<h3>{}</h3><div>", escape(class)).unwrap();
        for r in recs.iter().take(RENDERS_PER_CLASS) {
            let label = summary.points.get(r.point as usize).map(|p| p.label()).unwrap_or_default();
            write!(h, "<figure>").unwrap();
            if let Some(rel) = &r.render {
                let png = thumbnail(&dir.join(rel))?;
                write!(h, "<a href=\"{}\"><img alt=\"trial {}\" src=\"data:image/png;base64,{}\"></a>", escape(rel), r.trial_id, base64::engine::general_purpose::STANDARD.encode(png)).unwrap();
            }
            write!(h, "<figcaption>trial {} (point {}: {}, seed {}, trial {}): {}</figcaption></figure>", r.trial_id, r.point, escape(&label), r.seed, r.trial, escape(r.outcome.cause.as_deref().unwrap_or(""))).unwrap();
        }
        if recs.len() > RENDERS_PER_CLASS {
            write!(h, "<p>… and {} more.</p>", recs.len() - RENDERS_PER_CLASS).unwrap();
        }
        h.push_str("</div>");
    }
    Ok(())
}

/// A record's forensics (`None` for records written before trials kept them).
fn forensics_of(r: &TrialRecord) -> Option<Forensics> {
    r.outcome.extra.get("forensics").and_then(|v| serde_json::from_value(v.clone()).ok())
}

/// The failures counted by the stage and the physical cause their forensics name.
fn causes_table(h: &mut String, by_class: &BTreeMap<&str, Vec<&TrialRecord>>) {
    let mut counts: BTreeMap<(&str, String, String), Vec<u64>> = BTreeMap::new();
    for (class, recs) in by_class {
        for r in recs {
            let (stage, cause) = match forensics_of(r).and_then(|f| f.finding) {
                Some(f) => (f.stage.name().to_string(), f.cause.name().to_string()),
                None => ("–".to_string(), "no forensics in the record".to_string()),
            };
            counts.entry((class, stage, cause)).or_default().push(r.trial_id);
        }
    }
    h.push_str("<h3>By stage and physical cause</h3><table><tr><th class=\"l\">class</th><th class=\"l\">stage</th><th class=\"l\">cause</th><th>trials</th><th class=\"l\">trial ids</th></tr>");
    for ((class, stage, cause), ids) in &counts {
        let shown: Vec<String> = ids.iter().take(20).map(u64::to_string).collect();
        let more = if ids.len() > 20 { format!(" … ({} more)", ids.len() - 20) } else { String::new() };
        write!(h, "<tr><td class=\"l\">{}</td><td class=\"l\">{}</td><td class=\"l\">{}</td><td>{}</td><td class=\"l\">{}{more}</td></tr>", escape(class), escape(stage), escape(cause), ids.len(), shown.join(", ")).unwrap();
    }
    h.push_str("</table>");
}

/// A render as PNG bytes, scaled down to [`THUMBNAIL_WIDTH_PX`] when wider (the full-size file
/// stays linked next to the report).
fn thumbnail(path: &Path) -> Result<Vec<u8>, ReportError> {
    let io = |error| ReportError::Io { path: path.to_path_buf(), error };
    if !std::fs::metadata(path).map_err(io)?.is_file() {
        return Err(ReportError::Render { path: path.to_path_buf(), problem: "not a regular file".into() });
    }
    let bytes = std::fs::read(path).map_err(io)?;
    let img = image::load_from_memory(&bytes).map_err(|e| ReportError::Render { path: path.to_path_buf(), problem: e.to_string() })?;
    if img.width() <= THUMBNAIL_WIDTH_PX {
        return Ok(bytes);
    }
    let height = (u64::from(img.height()) * u64::from(THUMBNAIL_WIDTH_PX) / u64::from(img.width())).max(1) as u32;
    let small = img.resize_exact(THUMBNAIL_WIDTH_PX, height, image::imageops::FilterType::Triangle);
    let mut png = Vec::new();
    small.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(|e| ReportError::Render { path: path.to_path_buf(), problem: e.to_string() })?;
    Ok(png)
}

fn scenarios(h: &mut String, manifest: &Manifest) {
    h.push_str("<h2>Scenarios</h2>");
    if !manifest.plan.axes.is_empty() {
        let sets = manifest.plan.axes.iter().map(|a| format!("--set {}={}", a.key, a.values.join(","))).collect::<Vec<_>>().join(" ");
        write!(h, "<p>Swept: <code>{}</code>; seeds per point: {}.</p>", escape(&sets), manifest.plan.seeds).unwrap();
    }
    for s in &manifest.plan.scenarios {
        write!(h, "<h3>{}</h3><pre>{}</pre>", escape(&s.path.display().to_string()), escape(&s.text)).unwrap();
    }
}
