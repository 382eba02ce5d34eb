//! Metrics over a run's trials: success rate, place error, vision error, cycle time and the
//! wall-clock split by stage, and the acceptance check against the scenario's thresholds; the
//! UR5 conveyor cell's in [`ur5`].

pub mod ur5;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::scenario::Acceptance;
use crate::trial::{OutcomeClass, StageTimes, TrialRecord};

/// Errors of the metrics.
#[derive(Debug, thiserror::Error)]
pub enum MetricsError {
    /// A statistic of no samples was asked for.
    #[error("no {what} to summarise")]
    Empty {
        /// Of what.
        what: &'static str,
    },
}

/// Summary statistics of a signed error: `max`, `p95`, `p99` of its magnitude, `mean` and `std`
/// of its signed values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Samples.
    pub n: usize,
    /// Largest magnitude.
    pub max: f64,
    /// Mean of the signed values.
    pub mean: f64,
    /// Standard deviation of the signed values (population).
    pub std: f64,
    /// 95th percentile of the magnitude (nearest rank).
    pub p95: f64,
    /// 99th percentile of the magnitude (nearest rank).
    pub p99: f64,
}

impl Stats {
    /// The statistics of `values`.
    pub fn of(values: &[f64], what: &'static str) -> Result<Stats, MetricsError> {
        if values.is_empty() {
            return Err(MetricsError::Empty { what });
        }
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        let mut mags: Vec<f64> = values.iter().map(|v| v.abs()).collect();
        mags.sort_by(f64::total_cmp);
        let rank = |p: f64| mags[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
        Ok(Stats { n, max: mags[n - 1], mean, std, p95: rank(0.95), p99: rank(0.99) })
    }

    /// Like [`Stats::of`], `None` for no samples.
    pub fn of_any(values: &[f64]) -> Option<Stats> {
        Stats::of(values, "values").ok()
    }
}

/// Place error statistics, x and y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlanarStats {
    /// Along x.
    pub x: Option<Stats>,
    /// Along y.
    pub y: Option<Stats>,
}

/// Wall-clock per trial by stage: mean seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WallSplit {
    /// Mean per trial.
    pub mean_per_trial: StageTimes,
    /// Trials per wall second (trials only, setup excluded).
    pub trials_per_s: f64,
}

/// A run's summary (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Trials run.
    pub trials: usize,
    /// Successes.
    pub successes: usize,
    /// successes / trials.
    pub success_rate: f64,
    /// Place error of every placed frame, mm.
    pub place_error_mm: PlanarStats,
    /// Place angle error of every placed frame, degrees.
    pub place_error_deg: Option<Stats>,
    /// Vision error (measured − true frame centre), mm.
    pub vision_error_mm: PlanarStats,
    /// Vision angle error, degrees.
    pub vision_error_deg: Option<Stats>,
    /// Simulated cycle time per pick (successes), s.
    pub cycle_time_s: Option<Stats>,
    /// Failures by class.
    pub failures: BTreeMap<String, usize>,
    /// Per frame model (seed 000 Table 10's groups).
    pub groups: BTreeMap<String, GroupSummary>,
    /// Wall-clock of the whole run (setup included), s.
    pub wall_s: f64,
    /// Wall-clock of the setup (renderer, calibrations, changeover plans), s.
    pub setup_wall_s: f64,
    /// Wall-clock per trial by stage.
    pub wall_per_trial: WallSplit,
    /// Whether the acceptance thresholds are met, and if not, why.
    pub acceptance: AcceptanceResult,
}

/// One frame model's trials (a group of Table 10).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GroupSummary {
    /// Trials.
    pub trials: usize,
    /// Successes.
    pub successes: usize,
    /// Signed place error of largest magnitude in x over the placed frames, mm.
    pub max_error_x_mm: f64,
    /// ... in y, mm.
    pub max_error_y_mm: f64,
    /// ... in angle, degrees.
    pub max_error_deg: f64,
}

fn signed_max(current: f64, value: f64) -> f64 {
    if value.abs() > current.abs() { value } else { current }
}

/// The acceptance verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AcceptanceResult {
    /// All thresholds met.
    pub met: bool,
    /// The thresholds that were missed.
    pub missed: Vec<String>,
}

/// Summarise trial records and their wall-clock times against `acceptance`.
pub fn summarise(scenario: &str, records: &[TrialRecord], walls: &[StageTimes], wall_s: f64, setup_wall_s: f64, acceptance: &Acceptance) -> Summary {
    let trials = records.len();
    let successes = records.iter().filter(|r| r.outcome.class == OutcomeClass::Success).count();
    let success_rate = if trials == 0 { 0.0 } else { successes as f64 / trials as f64 };
    let placed: Vec<_> = records.iter().filter_map(|r| r.truth.placed).collect();
    let vision: Vec<_> = records.iter().filter_map(|r| r.vision_error).collect();
    let cycles: Vec<f64> = records.iter().filter(|r| r.outcome.class == OutcomeClass::Success).filter_map(|r| r.cycle_s).collect();
    let mut failures = BTreeMap::new();
    for r in records.iter().filter(|r| r.outcome.class != OutcomeClass::Success) {
        *failures.entry(r.outcome.class.name().to_string()).or_insert(0) += 1;
    }
    let mut groups: BTreeMap<String, GroupSummary> = BTreeMap::new();
    for r in records {
        let g = groups.entry(r.model.clone()).or_default();
        g.trials += 1;
        g.successes += usize::from(r.outcome.class == OutcomeClass::Success);
        if let Some(p) = r.truth.placed {
            g.max_error_x_mm = signed_max(g.max_error_x_mm, p.x_mm);
            g.max_error_y_mm = signed_max(g.max_error_y_mm, p.y_mm);
            g.max_error_deg = signed_max(g.max_error_deg, p.yaw_deg);
        }
    }
    let n = walls.len().max(1) as f64;
    let sum = walls.iter().fold(StageTimes::default(), |a, w| StageTimes {
        physics_s: a.physics_s + w.physics_s,
        render_s: a.render_s + w.render_s,
        vision_s: a.vision_s + w.vision_s,
        planning_s: a.planning_s + w.planning_s,
        total_s: a.total_s + w.total_s,
    });
    let mean_per_trial = StageTimes { physics_s: sum.physics_s / n, render_s: sum.render_s / n, vision_s: sum.vision_s / n, planning_s: sum.planning_s / n, total_s: sum.total_s / n };
    let trials_per_s = if sum.total_s > 0.0 { walls.len() as f64 / sum.total_s } else { 0.0 };
    let successful: Vec<_> = records.iter().filter(|r| r.outcome.class == OutcomeClass::Success).filter_map(|r| r.truth.placed).collect();
    let mut missed = Vec::new();
    if success_rate < acceptance.min_success_rate {
        missed.push(format!("success rate {:.4} < {}", success_rate, acceptance.min_success_rate));
    }
    let max_xy = successful.iter().map(|p| p.x_mm.abs().max(p.y_mm.abs())).fold(0.0, f64::max);
    if max_xy > acceptance.max_place_error_mm {
        missed.push(format!("max place error {max_xy:.3} mm > {} mm", acceptance.max_place_error_mm));
    }
    let max_deg = successful.iter().map(|p| p.yaw_deg.abs()).fold(0.0, f64::max);
    if max_deg > acceptance.max_place_error_deg {
        missed.push(format!("max place angle error {max_deg:.3}° > {}°", acceptance.max_place_error_deg));
    }
    Summary {
        scenario: scenario.to_string(),
        trials,
        successes,
        success_rate,
        place_error_mm: PlanarStats { x: Stats::of_any(&placed.iter().map(|p| p.x_mm).collect::<Vec<_>>()), y: Stats::of_any(&placed.iter().map(|p| p.y_mm).collect::<Vec<_>>()) },
        place_error_deg: Stats::of_any(&placed.iter().map(|p| p.yaw_deg).collect::<Vec<_>>()),
        vision_error_mm: PlanarStats { x: Stats::of_any(&vision.iter().map(|v| v.x_mm).collect::<Vec<_>>()), y: Stats::of_any(&vision.iter().map(|v| v.y_mm).collect::<Vec<_>>()) },
        vision_error_deg: Stats::of_any(&vision.iter().map(|v| v.angle_deg).collect::<Vec<_>>()),
        cycle_time_s: Stats::of_any(&cycles),
        failures,
        groups,
        wall_s,
        setup_wall_s,
        wall_per_trial: WallSplit { mean_per_trial, trials_per_s },
        acceptance: AcceptanceResult { met: missed.is_empty(), missed },
    }
}

/// The Wilson score interval of a success rate: `successes` of `n` trials at the normal quantile
/// `z` (1.96 for 95 %). Unlike the normal approximation it stays inside [0, 1] and is not empty
/// at 0 or `n` successes; `(0, 1)` for no trials.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n) = (successes.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At the ends the interval reaches 0 or 1 exactly; keep rounding from leaving it.
    let lo = if successes == 0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if successes as f64 >= n { 1.0 } else { (centre + half).min(1.0) };
    (lo, hi)
}

/// The normal quantile of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_of_known_counts() {
        // 200 of 200: the lower bound is n / (n + z²) = 0.98116.
        let (lo, hi) = wilson_interval(200, 200, Z_95);
        assert!((lo - 200.0 / (200.0 + Z_95 * Z_95)).abs() < 1e-12 && hi == 1.0, "{lo} {hi}");
        // 81 of 263: [0.2553, 0.3662] (the closed form evaluated independently, in Python).
        let (lo, hi) = wilson_interval(81, 263, Z_95);
        assert!((lo - 0.2553).abs() < 5e-4 && (hi - 0.3662).abs() < 5e-4, "{lo} {hi}");
        assert_eq!(wilson_interval(0, 0, Z_95), (0.0, 1.0));
        assert_eq!(wilson_interval(0, 10, Z_95).0, 0.0);
    }

    #[test]
    fn stats_of_a_known_sample() {
        let s = Stats::of(&[1.0, -2.0, 3.0, -4.0], "x").unwrap();
        assert_eq!((s.n, s.max, s.mean, s.p95, s.p99), (4, 4.0, -0.5, 4.0, 4.0));
        assert!((s.std - 2.692_582_4).abs() < 1e-6);
        let many: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Stats::of(&many, "x").unwrap();
        assert_eq!((s.p95, s.p99, s.max), (95.0, 99.0, 100.0));
        assert!(Stats::of(&[], "x").is_err());
    }
}
