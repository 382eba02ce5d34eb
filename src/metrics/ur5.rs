//! Metrics over a UR5 conveyor run (seed 001 §3): success rate, missed and failed parts by class,
//! detection error and tracking error at the grasp against the truth, the time to clear the belt,
//! cycle time, wall-clock per part and the real-time factor, and the acceptance check.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{AcceptanceResult, Stats};
use crate::scenario::{Acceptance, TrackingStrategy};
use crate::trial::ur5::{BeltWall, PartClass, PartRecord};

/// A UR5 run's summary (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ur5Summary {
    /// Scenario name.
    pub scenario: String,
    /// The tracking strategy.
    pub strategy: TrackingStrategy,
    /// The belt speed, mm/s.
    pub belt_speed_mm_s: f64,
    /// Parts on the belt.
    pub parts: usize,
    /// Parts in their type's bin.
    pub successes: usize,
    /// successes / parts.
    pub success_rate: f64,
    /// Parts that were never picked (not detected, or missed: they left the reachable window).
    pub missed: usize,
    /// Failures by class.
    pub failures: BTreeMap<String, usize>,
    /// Detection error in the plane over the detected parts, mm.
    pub detection_error_mm: Option<Stats>,
    /// Detection error in height (the measured depth's), mm.
    pub detection_error_z_mm: Option<Stats>,
    /// Tracking error at the grasp over the grasped parts, mm.
    pub tracking_error_at_grasp_mm: Option<Stats>,
    /// Simulated time from the start of tracking to the release over the bin (successes), s.
    pub cycle_time_s: Option<Stats>,
    /// Time to clear the belt: the first part on it to the last one resolved, summed over the
    /// belt runs, s (simulated).
    pub time_to_clear_s: f64,
    /// Simulated time of the runs, s.
    pub simulated_s: f64,
    /// Wall-clock of the runs (setup excluded), s.
    pub wall_s: f64,
    /// Wall-clock of the setup (renderer, hand-eye calibration), s.
    pub setup_wall_s: f64,
    /// Wall-clock per part, s.
    pub wall_per_part_s: f64,
    /// Simulated seconds per wall second of the runs.
    pub real_time_factor: f64,
    /// Wall-clock of the runs by stage, s.
    pub wall: BeltWall,
    /// Whether the acceptance thresholds are met, and if not, why.
    pub acceptance: AcceptanceResult,
}

/// Summarise a UR5 run's part records (every belt run's) and its wall-clock against
/// `acceptance`.
pub fn summarise(scenario: &str, belt_speed_mm_s: f64, strategy: TrackingStrategy, records: &[PartRecord], wall: &BeltWall, simulated_s: f64, setup_wall_s: f64, acceptance: &Acceptance) -> Ur5Summary {
    let parts = records.len();
    let successes = records.iter().filter(|r| r.outcome.class == PartClass::Success).count();
    let success_rate = if parts == 0 { 0.0 } else { successes as f64 / parts as f64 };
    let mut failures = BTreeMap::new();
    for r in records.iter().filter(|r| r.outcome.class != PartClass::Success) {
        *failures.entry(r.outcome.class.name().to_string()).or_insert(0) += 1;
    }
    let missed = records.iter().filter(|r| matches!(r.outcome.class, PartClass::NotDetected | PartClass::Missed)).count();
    let detection: Vec<f64> = records.iter().filter_map(|r| r.detection_error_mm).collect();
    let detection_z: Vec<f64> = records.iter().filter_map(|r| r.detection_error_xyz_mm.map(|e| e[2])).collect();
    let tracking: Vec<f64> = records.iter().filter_map(|r| r.tracking_error_at_grasp_mm).collect();
    let cycles: Vec<f64> = records.iter().filter(|r| r.outcome.class == PartClass::Success).filter_map(|r| r.cycle_s).collect();
    // One belt run's records share its clear time: sum the distinct runs' (by their first trial).
    let mut runs: BTreeMap<u64, f64> = BTreeMap::new();
    for r in records {
        runs.entry(r.belt_run).or_insert(r.belt_clear_s);
    }
    let time_to_clear_s = runs.values().sum();
    let (detection_error_mm, tracking_error_at_grasp_mm) = (Stats::of_any(&detection), Stats::of_any(&tracking));
    let mut missed_thresholds = Vec::new();
    if success_rate < acceptance.min_success_rate {
        missed_thresholds.push(format!("success rate {success_rate:.4} < {}", acceptance.min_success_rate));
    }
    if let Some(s) = detection_error_mm.filter(|s| s.max > acceptance.max_detection_error_mm) {
        missed_thresholds.push(format!("max detection error {:.3} mm > {} mm", s.max, acceptance.max_detection_error_mm));
    }
    if let Some(s) = tracking_error_at_grasp_mm.filter(|s| s.max > acceptance.max_tracking_error_mm) {
        missed_thresholds.push(format!("max tracking error at the grasp {:.3} mm > {} mm", s.max, acceptance.max_tracking_error_mm));
    }
    Ur5Summary {
        scenario: scenario.to_string(),
        strategy,
        belt_speed_mm_s,
        parts,
        successes,
        success_rate,
        missed,
        failures,
        detection_error_mm,
        detection_error_z_mm: Stats::of_any(&detection_z),
        tracking_error_at_grasp_mm,
        cycle_time_s: Stats::of_any(&cycles),
        time_to_clear_s,
        simulated_s,
        wall_s: wall.total_s,
        setup_wall_s,
        wall_per_part_s: if parts == 0 { 0.0 } else { wall.total_s / parts as f64 },
        real_time_factor: if wall.total_s > 0.0 { simulated_s / wall.total_s } else { 0.0 },
        wall: *wall,
        acceptance: AcceptanceResult { met: missed_thresholds.is_empty(), missed: missed_thresholds },
    }
}
