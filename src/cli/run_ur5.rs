//! `celltwin run` on a UR5 conveyor scenario (`cell = "ur5"`, seed 001): its belt runs in the
//! closed loop, `summary.json` (the UR5 metrics), `trials.jsonl` (one part a line, flushed after
//! each belt run), the failed parts' colour frames with the true (green) and detected (red)
//! outlines under DIR/renders/, the tracking error against time of a grasped part as
//! DIR/tracking-error.png and all of it in DIR/report.html. Exit 1 if the acceptance thresholds
//! are not met.

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use celltwin::metrics::Stats;
use celltwin::metrics::ur5::{Ur5Summary, summarise};
use celltwin::report::ur5::{plotted_part, render_name, run_report_html, tracking_error_plot};
use celltwin::scenario::{Scenario, TrackingStrategy};
use celltwin::trial::ur5::{BeltWall, PartClass, Ur5Options, Ur5Twin};

use super::progress::TrialProgress;

/// The tracking-error plot's file in the run directory.
const PLOT: &str = "tracking-error.png";

/// Run every belt run of `scenario` (with `strategy` instead of `tracking.strategy` if given),
/// writing the outputs under `out`, with progress on stderr unless `quiet`.
pub fn run_ur5(scenario: &Scenario, strategy: Option<TrackingStrategy>, out: &Path, quiet: bool) -> anyhow::Result<Ur5Summary> {
    let started = Instant::now();
    let spec = &scenario.spec;
    let mut progress = TrialProgress::new("run", u64::from(spec.trials), quiet);
    let twin = Ur5Twin::new(scenario, Ur5Options { strategy, ..Ur5Options::default() })?;
    let setup_wall_s = started.elapsed().as_secs_f64();
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let jsonl_path = out.join("trials.jsonl");
    let mut jsonl = BufWriter::new(File::create(&jsonl_path).with_context(|| format!("cannot create {}", jsonl_path.display()))?);
    let (mut records, mut wall, mut simulated_s, mut successes) = (Vec::new(), BeltWall::default(), 0.0, 0);
    for first in (0..u64::from(spec.trials)).step_by(spec.consecutive_loads.max(1) as usize) {
        let run = twin.run_group(first)?;
        for part in run.parts {
            let r = &part.record;
            serde_json::to_writer(&mut jsonl, r)?;
            jsonl.write_all(b"\n")?;
            if let Some(frame) = &part.frame {
                super::run::save_png(frame, &out.join(render_name(r)))?;
            }
            if r.outcome.class == PartClass::Success {
                successes += 1;
            } else {
                progress.note(&format!("part {} ({}): {} — {}", r.trial, r.model, r.outcome.class.name(), r.outcome.cause));
            }
            records.push(part.record);
        }
        jsonl.flush()?;
        progress.update(records.len() as u64, successes);
        simulated_s += run.simulated_s;
        wall = BeltWall { physics_s: wall.physics_s + run.wall.physics_s, render_s: wall.render_s + run.wall.render_s, vision_s: wall.vision_s + run.wall.vision_s, total_s: wall.total_s + run.wall.total_s };
    }
    progress.finish();
    let summary = summarise(&spec.name, spec.conveyor.speed_mm_s, twin.setup.strategy, &records, &wall, simulated_s, setup_wall_s, &spec.acceptance);
    fs::write(out.join("summary.json"), serde_json::to_string_pretty(&summary)?).with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    let plot = plotted_part(&records).map(|r| tracking_error_plot(r, spec.conveyor.speed_mm_s));
    if let Some(img) = &plot {
        img.save(out.join(PLOT)).with_context(|| format!("cannot write {}", out.join(PLOT).display()))?;
    }
    let html = run_report_html(out, &summary, &records, plot.as_ref().map(|_| PLOT))?;
    fs::write(out.join("report.html"), html).with_context(|| format!("cannot write {}", out.join("report.html").display()))?;
    Ok(summary)
}

fn row(name: &str, unit: &str, s: Option<Stats>) {
    match s {
        Some(s) => println!("  {name:<28} {:>9.4} {:>9.4} {:>9.4} {:>9.4}  {unit}", s.max, s.mean, s.std, s.p95),
        None => println!("  {name:<28} {:>9}", "—"),
    }
}

/// The UR5 summary as a table.
pub fn print_table(s: &Ur5Summary, out: &Path) {
    println!("scenario `{}` ({:?}, {} mm/s): {} parts, {} in their bins ({:.1} %), {} missed", s.scenario, s.strategy, s.belt_speed_mm_s, s.parts, s.successes, 100.0 * s.success_rate, s.missed);
    println!("  {:<28} {:>9} {:>9} {:>9} {:>9}", "", "max|e|", "mean", "std", "p95|e|");
    row("detection error (plane)", "mm", s.detection_error_mm);
    row("detection error (height)", "mm", s.detection_error_z_mm);
    row("tracking error at the grasp", "mm", s.tracking_error_at_grasp_mm);
    row("cycle time", "s (simulated)", s.cycle_time_s);
    for (class, n) in &s.failures {
        println!("  failures: {class}: {n}");
    }
    println!(
        "  time to clear the belt {:.1} s; simulated {:.1} s in {:.1} s wall ({:.2}x real time, {:.2} s a part: physics {:.1} s, render {:.1} s, vision {:.1} s); setup {:.1} s",
        s.time_to_clear_s, s.simulated_s, s.wall_s, s.real_time_factor, s.wall_per_part_s, s.wall.physics_s, s.wall.render_s, s.wall.vision_s, s.setup_wall_s
    );
    println!("  acceptance: {}", if s.acceptance.met { "met".to_string() } else { format!("NOT met: {}", s.acceptance.missed.join("; ")) });
    println!("  outputs: {}/summary.json, trials.jsonl, renders/, {PLOT}, report.html", out.display());
}
