//! The report of a UR5 conveyor run (`celltwin run` on a `cell = "ur5"` scenario): the tracking
//! error against time of a grasped part as a PNG line plot (like seed 001's Figures 23–26), and
//! one self-contained HTML page with the summary, that plot and the failed parts' annotated
//! frames (base64 data URIs, no network).

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;
use image::{Rgb, RgbImage};

use super::plot::{Series, line_plot};
use super::{ReportError, escape, num, thumbnail};
use crate::metrics::Stats;
use crate::metrics::ur5::Ur5Summary;
use crate::trial::ur5::{PartClass, PartRecord};

/// The part whose tracking error is plotted: the first success with a trace, else the first
/// part with one.
pub fn plotted_part(records: &[PartRecord]) -> Option<&PartRecord> {
    let traced = |r: &&PartRecord| r.tracking_trace.len() >= 2;
    records.iter().filter(traced).find(|r| r.outcome.class == PartClass::Success).or_else(|| records.iter().find(traced))
}

/// The tracking error (x, y of the cell frame) of `record` against the time since tracking
/// began, as a line plot.
pub fn tracking_error_plot(record: &PartRecord, belt_speed_mm_s: f64) -> RgbImage {
    let series = |name: &str, k: usize, colour| Series { name: name.into(), points: record.tracking_trace.iter().map(|p| (p[0], p[k])).collect(), colour };
    let title = format!("TRACKING ERROR, PART {} ({}, {:?}, {} MM/S)", record.trial, record.model, record.strategy, belt_speed_mm_s);
    line_plot(&title, "TIME SINCE TRACKING BEGAN (S)", "ERROR (MM)", &[series("X", 1, Rgb([200, 40, 40])), series("Y", 2, Rgb([40, 90, 200]))])
}

/// The run directory `dir`'s report as one HTML document: `summary`, the plot at
/// `dir/plot` (if any) and the failed parts' renders `dir/renders/part-NNNNN-CLASS.png`.
pub fn run_report_html(dir: &Path, summary: &Ur5Summary, records: &[PartRecord], plot: Option<&str>) -> Result<String, ReportError> {
    let mut h = String::from(super::HEAD);
    let verdict = if summary.acceptance.met { "<span class=\"ok\">acceptance met</span>".to_string() } else { format!("<span class=\"fail\">acceptance not met</span>: {}", escape(&summary.acceptance.missed.join("; "))) };
    write!(h, "<h1>celltwin UR5 run: {}</h1>", escape(&summary.scenario)).unwrap();
    write!(h, "<p>{} parts at {} mm/s, strategy {:?}: {} in their bins ({:.1} %), {} missed; {verdict}.</p>", summary.parts, summary.belt_speed_mm_s, summary.strategy, summary.successes, 100.0 * summary.success_rate, summary.missed).unwrap();
    h.push_str("<table><tr><th class=\"l\">quantity</th><th>n</th><th>max |e|</th><th>mean</th><th>std</th><th>p95 |e|</th></tr>");
    let row = |h: &mut String, name: &str, s: Option<Stats>| {
        write!(h, "<tr><td class=\"l\">{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>", s.map_or(0, |s| s.n), num(s.map(|s| s.max), 3), num(s.map(|s| s.mean), 3), num(s.map(|s| s.std), 3), num(s.map(|s| s.p95), 3)).unwrap();
    };
    row(&mut h, "detection error in the plane (mm)", summary.detection_error_mm);
    row(&mut h, "detection error in height (mm)", summary.detection_error_z_mm);
    row(&mut h, "tracking error at the grasp (mm)", summary.tracking_error_at_grasp_mm);
    row(&mut h, "cycle time (s, simulated)", summary.cycle_time_s);
    h.push_str("</table>");
    write!(
        h,
        "<p>Time to clear the belt {:.1} s; simulated {:.1} s in {:.1} s wall ({:.2}× real time; {:.2} s a part; setup {:.1} s).</p>",
        summary.time_to_clear_s, summary.simulated_s, summary.wall_s, summary.real_time_factor, summary.wall_per_part_s, summary.setup_wall_s
    )
    .unwrap();
    if let Some(rel) = plot {
        let png = std::fs::read(dir.join(rel)).map_err(|error| ReportError::Io { path: dir.join(rel), error })?;
        write!(h, "<h2>Tracking error against time</h2><img class=\"plot\" alt=\"tracking error\" src=\"data:image/png;base64,{}\">", base64::engine::general_purpose::STANDARD.encode(png)).unwrap();
    }
    h.push_str("<h2>Failed parts</h2>");
    let failed: Vec<&PartRecord> = records.iter().filter(|r| r.outcome.class != PartClass::Success).collect();
    if failed.is_empty() {
        h.push_str("<p>No part failed.</p>");
    }
    for r in failed {
        h.push_str("<figure>");
        let rel = render_name(r);
        if dir.join(&rel).exists() {
            write!(h, "<a href=\"{}\"><img alt=\"part {}\" src=\"data:image/png;base64,{}\"></a>", escape(&rel), r.trial, base64::engine::general_purpose::STANDARD.encode(thumbnail(&dir.join(&rel))?)).unwrap();
        }
        write!(h, "<figcaption>part {} ({}): {}: {}</figcaption></figure>", r.trial, escape(&r.model), r.outcome.class.name(), escape(&r.outcome.cause)).unwrap();
    }
    h.push_str("</body></html>\n");
    Ok(h)
}

/// Where a failed part's annotated frame is written, relative to the run directory.
pub fn render_name(r: &PartRecord) -> String {
    format!("renders/part-{:05}-{}.png", r.trial, r.outcome.class.name())
}
