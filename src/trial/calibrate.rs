//! The cell's calibrations performed in the twin by the paper's procedures (§4.4, §5.3.2): the
//! offline pixel calibration from photos of a frame (Table 8) and the nine-point calibration of
//! the online camera (Table 9). The twin plays the technician — it places the target and jogs the
//! nozzle's laser onto it, with the alignment noise a person has — while the pipeline measures the
//! photos and fits the calibrations.

use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::TrialError;
use super::imaging::Imaging;
use crate::calib::{NinePointFit, OutlierRule, PixelScale, PointPair, fit_nine_point};
use crate::control::{self, ControlError};
use crate::scenario::Scenario;
use crate::vision::{OfflineParams, analyze};
use crate::world::{CellIo, GantryTarget, World};

/// Photos taken for the offline pixel calibration (Table 8 has ten).
pub const PIXEL_CALIBRATION_PHOTOS: usize = 10;
/// The frame's play on the offline stand: ± offset (m) and ± angle (rad).
pub const OFFLINE_PLAY: (f64, f64) = (1e-3, 0.035);
/// How precisely a technician centres the nozzle's laser spot on the target, σ per axis, mm.
pub const LASER_ALIGNMENT_SIGMA_MM: f64 = 0.03;
/// Spacing of the nine target positions' grid around the image centre, mm (x, y): with their
/// jitter the 20 mm targets cover most of the 176 × 132 mm field of view and stay inside it.
const TARGET_SPAN_MM: [f64; 2] = [55.0, 40.0];

/// A random pose of a frame on the offline stand.
pub fn offline_pose(rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    let (d, a) = OFFLINE_PLAY;
    (rng.random_range(-d..=d), rng.random_range(-d..=d), rng.random_range(-a..=a))
}

/// Table 8: ten offline photos of frame model `model`, measured by the pipeline against the
/// drawing's bounding rectangle.
pub fn pixel_calibration(scenario: &Scenario, imaging: &Imaging, model: usize, rng: &mut ChaCha8Rng) -> Result<PixelScale, TrialError> {
    let photos = (0..PIXEL_CALIBRATION_PHOTOS).map(|_| imaging.offline_photo(scenario, model, offline_pose(rng), rng)).collect::<Result<Vec<_>, _>>()?;
    let (lo, hi) = scenario.frames[model].outline.bounding_box();
    Ok(control::pixel_calibration(&photos, 2e3 * ((hi.x - lo.x) + (hi.y - lo.y)))?)
}

/// One station of the nine-point calibration, with the truth beside what was recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NinePointStation {
    /// What the pipeline recorded: the target's pixel and the encoders with the laser on it.
    pub pair: PointPair,
    /// Where the target truly was, mm.
    pub true_target_mm: [f64; 2],
}

/// The nine-point calibration and its stations.
#[derive(Debug, Clone, PartialEq)]
pub struct NinePointRun {
    /// The stations.
    pub stations: Vec<NinePointStation>,
    /// The least-squares fit (eq. 11).
    pub fit: NinePointFit,
}

fn settle(world: &mut World) -> Result<(), TrialError> {
    let t0 = world.time_s();
    while !world.port().observe().gantry.in_position {
        world.step();
        if world.time_s() - t0 > 10.0 {
            return Err(TrialError::Stuck { what: "the gantry did not reach its calibration target".into() });
        }
    }
    Ok(())
}

/// Table 9 / eq. 19: nine targets on a jittered 3 × 3 grid in the online camera's view at the
/// photo position; the pipeline measures each target's centre in the photo; the technician jogs
/// the laser onto it and the encoders are read.
pub fn nine_point_calibration(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<NinePointRun, TrialError> {
    let spec = &scenario.spec;
    let mut world = World::new(scenario, rng.clone())?;
    let photo = GantryTarget { x_m: spec.gantry.photo_position_mm[0] * 1e-3, y_m: spec.gantry.photo_position_mm[1] * 1e-3, z_m: 0.0, r_rad: 0.0 };
    let view = spec.cameras.online.position_mm;
    let centre = [spec.gantry.photo_position_mm[0] + view[0], spec.gantry.photo_position_mm[1] + view[1]];
    let height = spec.layout.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm;
    let align = Normal::new(0.0, LASER_ALIGNMENT_SIGMA_MM).map_err(|e| TrialError::Stuck { what: e.to_string() })?;
    let mut stations = Vec::with_capacity(9);
    for i in 0..9 {
        let cell = [(i % 3) as f64 - 1.0, (i / 3) as f64 - 1.0];
        let target_mm = [0, 1].map(|k| centre[k] + TARGET_SPAN_MM[k] * (cell[k] + rng.random_range(-0.25..=0.25)));
        let target = Isometry3::new(Vector3::new(target_mm[0] * 1e-3, target_mm[1] * 1e-3, height * 1e-3), Vector3::z() * rng.random_range(-0.3..=0.3));
        world.port().move_gantry(photo)?;
        settle(&mut world)?;
        let image = imaging.target_photo(scenario, target, &world.truth().tcp, rng)?;
        let measured = analyze(&image, &OfflineParams::default()).map_err(|e| TrialError::Calibration { station: i, reason: e.to_string() })?;
        let jog = [0, 1].map(|k| target_mm[k] + align.sample(rng));
        world.port().move_gantry(GantryTarget { x_m: jog[0] * 1e-3, y_m: jog[1] * 1e-3, z_m: 0.0, r_rad: 0.0 })?;
        settle(&mut world)?;
        let reading = world.port().observe().gantry.position;
        let [u_px, v_px] = measured.outline.center_px;
        stations.push(NinePointStation { pair: PointPair { u_px, v_px, x_mm: reading.x_m * 1e3, y_mm: reading.y_m * 1e3 }, true_target_mm: target_mm });
    }
    let pairs: Vec<PointPair> = stations.iter().map(|s| s.pair).collect();
    let fit = fit_nine_point(&pairs, &OutlierRule::default()).map_err(ControlError::from)?;
    Ok(NinePointRun { stations, fit })
}

/// One row of the stability experiment (Table 7): a plan made from one offline photo.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StabilityRow {
    /// Frame model.
    pub model: String,
    /// The grasp point O_j (the mark point), offline px.
    pub grip_px: [f64; 2],
    /// The edge point p4, offline px.
    pub p4_px: [f64; 2],
    /// d_offline (eq. 12), px.
    pub d_offline_px: f64,
}

/// Seed 000 §5.3.1 (Table 7): `photos` offline photos of every frame model at random poses on the
/// stand, each measured and planned by the pipeline; d_offline should not depend on the pose.
pub fn offline_stability(scenario: &Scenario, imaging: &Imaging, d_p_mm_per_px: f64, online_mm_per_px: f64, photos: usize, rng: &mut ChaCha8Rng) -> Result<Vec<StabilityRow>, TrialError> {
    let mut rows = Vec::with_capacity(photos * scenario.frames.len());
    for (k, model) in scenario.frames.iter().enumerate() {
        for _ in 0..photos {
            let (dx, dy, _) = offline_pose(rng);
            // Table 7's four placements lie across the field of view.
            let pose = (dx * 10.0, dy * 10.0, rng.random_range(-0.05..=0.05));
            let photo = imaging.offline_photo(scenario, k, pose, rng)?;
            let plan = control::plan_frame(&model.name, model.thickness_m * 1e3, &photo, d_p_mm_per_px, online_mm_per_px, &scenario.spec.suction, crate::grasp::SearchMode::MaxClearance)?;
            let s = plan.summary(d_p_mm_per_px);
            rows.push(StabilityRow { model: s.model, grip_px: s.grip_px, p4_px: s.p4_px, d_offline_px: s.d_offline_px });
        }
    }
    Ok(rows)
}
