//! Per grid point summaries of a sweep's records, judged against each point's acceptance
//! thresholds, written as `summary.json` and `summary.csv`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{Plan, SweepError, TrialOutcome, TrialRecord, files, io, read_manifest, read_records};
use crate::metrics::Stats;

/// One grid point's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointSummary {
    /// The grid point's id.
    pub point: u32,
    /// Its scenario's name.
    pub scenario: String,
    /// Its assignments `(key, value)`.
    pub set: Vec<(String, String)>,
    /// Trials planned for the point.
    pub planned: u64,
    /// Trials found.
    pub trials: u64,
    /// Successful trials.
    pub successes: u64,
    /// `successes / trials` (0 with no trials).
    pub success_rate: f64,
    /// Place error along x over the successful trials, mm.
    pub place_error_mm_x: Option<Stats>,
    /// Place error along y over the successful trials, mm.
    pub place_error_mm_y: Option<Stats>,
    /// Angle place error over the successful trials, degrees.
    pub place_error_deg: Option<Stats>,
    /// Mean simulated cycle time, s.
    pub cycle_s_mean: Option<f64>,
    /// A UR5 point's detection error in the plane over its detected parts, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detection_error_mm: Option<Stats>,
    /// A UR5 point's tracking error at the grasp over its grasped parts, mm.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking_error_at_grasp_mm: Option<Stats>,
    /// Failed trials by class.
    pub failures: BTreeMap<String, u64>,
    /// Whether the acceptance thresholds are met (over the trials found).
    pub accepted: bool,
    /// The thresholds that are not met, in words; empty when accepted.
    pub problems: Vec<String>,
}

impl PointSummary {
    /// `key=value, ...`, or `defaults` when the grid has no axis.
    pub fn label(&self) -> String {
        if self.set.is_empty() { "defaults".to_string() } else { self.set.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(", ") }
    }
}

/// A sweep's results, grid point by grid point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Trials planned (the whole plan, every shard).
    pub planned: u64,
    /// Trials found.
    pub trials: u64,
    /// Whether every grid point meets its acceptance.
    pub accepted: bool,
    /// The grid points, by id.
    pub points: Vec<PointSummary>,
}

impl Summary {
    /// Whether the records cover the whole plan.
    pub fn complete(&self) -> bool {
        self.trials == self.planned
    }
}

/// Summarise `records` (any order) against the plan's points.
pub fn summarise(plan: &Plan, records: &[TrialRecord]) -> Summary {
    let mut by_point: Vec<Vec<&TrialRecord>> = vec![Vec::new(); plan.points.len()];
    for r in records {
        if let Some(v) = by_point.get_mut(r.point as usize) {
            v.push(r);
        }
    }
    let points: Vec<PointSummary> = plan
        .points
        .iter()
        .zip(by_point.iter_mut())
        .map(|(p, recs)| {
            recs.sort_by_key(|r| r.trial_id);
            let ok: Vec<_> = recs.iter().filter(|r| r.outcome.success).map(|r| &r.outcome).collect();
            let trials = recs.len() as u64;
            let successes = ok.len() as u64;
            let success_rate = if trials == 0 { 0.0 } else { successes as f64 / trials as f64 };
            let mut failures = BTreeMap::new();
            for r in recs.iter().filter(|r| !r.outcome.success) {
                *failures.entry(r.outcome.failure.clone().unwrap_or_else(|| "unclassified".into())).or_insert(0) += 1;
            }
            let cycles: Vec<f64> = recs.iter().filter_map(|r| r.outcome.cycle_s).collect();
            let stats = |f: fn(&TrialOutcome) -> Option<f64>| Stats::of_any(&ok.iter().filter_map(|o| f(o)).filter(|v| v.is_finite()).collect::<Vec<_>>());
            let (x, y, deg) = (stats(|o| o.place_error_mm_x), stats(|o| o.place_error_mm_y), stats(|o| o.place_error_deg));
            // A UR5 part's errors, over every part that has one (as `celltwin run` counts them).
            let extra = |key: &str| Stats::of_any(&recs.iter().filter_map(|r| r.outcome.extra.get(key).and_then(serde_json::Value::as_f64)).filter(|v| v.is_finite()).collect::<Vec<_>>());
            let (detection, tracking) = (extra("detection_error_mm"), extra("tracking_error_at_grasp_mm"));
            let a = &p.acceptance;
            let mut problems = Vec::new();
            if trials == 0 {
                problems.push("no trials".to_string());
            } else if success_rate < a.min_success_rate {
                problems.push(format!("success rate {:.2} % below {:.2} %", 100.0 * success_rate, 100.0 * a.min_success_rate));
            }
            for (what, s, limit, unit) in [
                ("x place error", x, a.max_place_error_mm, "mm"),
                ("y place error", y, a.max_place_error_mm, "mm"),
                ("angle place error", deg, a.max_place_error_deg, "°"),
                ("detection error", detection, a.max_detection_error_mm, "mm"),
                ("tracking error at the grasp", tracking, a.max_tracking_error_mm, "mm"),
            ] {
                if let Some(s) = s.filter(|s| s.max > limit) {
                    problems.push(format!("max {what} {:.3} {unit} above {limit} {unit}", s.max));
                }
            }
            if !failures.is_empty() && !problems.is_empty() {
                problems.push(format!("failures: {}", failures.iter().map(|(k, n)| format!("{k} ×{n}")).collect::<Vec<_>>().join(", ")));
            }
            PointSummary {
                point: p.id,
                scenario: p.name.clone(),
                set: p.set.clone(),
                planned: plan.point_trials(p),
                trials,
                successes,
                success_rate,
                place_error_mm_x: x,
                place_error_mm_y: y,
                place_error_deg: deg,
                cycle_s_mean: (!cycles.is_empty()).then(|| cycles.iter().sum::<f64>() / cycles.len() as f64),
                detection_error_mm: detection,
                tracking_error_at_grasp_mm: tracking,
                failures,
                accepted: problems.is_empty(),
                problems,
            }
        })
        .collect();
    Summary { planned: plan.trial_count(), trials: records.len() as u64, accepted: points.iter().all(|p| p.accepted), points }
}

/// Summarise a sweep directory's records and write `summary.json` and `summary.csv` into it.
pub fn write_summary(dir: &Path) -> Result<Summary, SweepError> {
    let plan = read_manifest(dir)?.plan;
    let summary = summarise(&plan, &read_records(dir)?);
    let json = dir.join(files::SUMMARY_JSON);
    fs::write(&json, serde_json::to_string_pretty(&summary).expect("a summary serialises") + "\n").map_err(io(&json))?;
    let csv = dir.join(files::SUMMARY_CSV);
    fs::write(&csv, summary_csv(&plan, &summary)).map_err(io(&csv))?;
    Ok(summary)
}

/// The CSV: one row per grid point, one column `set:KEY` per swept key.
fn summary_csv(plan: &Plan, summary: &Summary) -> String {
    let mut out = String::from("point,scenario");
    for a in &plan.axes {
        write!(out, ",{}", csv_field(&format!("set:{}", a.key))).unwrap();
    }
    out.push_str(",planned,trials,successes,success_rate");
    for e in ["place_error_mm_x", "place_error_mm_y", "place_error_deg", "detection_error_mm", "tracking_error_at_grasp_mm"] {
        for s in ["max", "mean", "std", "p95", "p99"] {
            write!(out, ",{e}_{s}").unwrap();
        }
    }
    out.push_str(",cycle_s_mean,failures,accepted,problems\n");
    let num = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    for p in &summary.points {
        write!(out, "{},{}", p.point, csv_field(&p.scenario)).unwrap();
        for (_, v) in &p.set {
            write!(out, ",{}", csv_field(v)).unwrap();
        }
        write!(out, ",{},{},{},{}", p.planned, p.trials, p.successes, p.success_rate).unwrap();
        for s in [p.place_error_mm_x, p.place_error_mm_y, p.place_error_deg, p.detection_error_mm, p.tracking_error_at_grasp_mm] {
            for f in [|s: Stats| s.max, |s: Stats| s.mean, |s: Stats| s.std, |s: Stats| s.p95, |s: Stats| s.p99] {
                write!(out, ",{}", num(s.map(f))).unwrap();
            }
        }
        let failures = p.failures.iter().map(|(k, n)| format!("{k}:{n}")).collect::<Vec<_>>().join(";");
        writeln!(out, ",{},{},{},{}", num(p.cycle_s_mean), csv_field(&failures), p.accepted, csv_field(&p.problems.join("; "))).unwrap();
    }
    out
}

/// Quote a CSV field when it needs it.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}
