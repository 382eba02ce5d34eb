//! The cell's calibrations performed in the twin by the paper's procedures (§4.4, §5.3.2): the
//! offline pixel calibration from photos of a frame (Table 8) and the nine-point calibration of
//! the online camera (Table 9); and the hand-eye calibration of the UR5's eye-in-hand camera from
//! rendered views of a hole-grid target (issue 5, [`hand_eye_calibration`]). The twin plays the
//! technician — it places the target and jogs the nozzle's laser onto it, with the alignment noise
//! a person has, or drives the arm — while the pipeline measures the photos and fits the
//! calibrations.

use nalgebra::{Isometry3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use super::TrialError;
use super::imaging::Imaging;
use crate::calib::{ActiveCalibration, ActiveStation, NinePointFit, OutlierRule, PixelScale, PointPair, active_vision_calibration, fit_nine_point};
use crate::control::{self, ControlError};
use crate::scenario::{NinePointProcedure, Scenario};
use crate::vision::{OfflineParams, analyze};
use crate::port::{CellIo, GantryTarget};
use crate::world::World;

/// Photos taken for the offline pixel calibration (Table 8 has ten).
pub const PIXEL_CALIBRATION_PHOTOS: usize = 10;
/// The frame's play on the offline stand: ± offset (m) and ± angle (rad).
pub const OFFLINE_PLAY: (f64, f64) = (1e-3, 0.035);
/// How precisely a technician centres the nozzle's laser spot on the target, σ per axis, mm.
pub const LASER_ALIGNMENT_SIGMA_MM: f64 = 0.03;
/// Spacing of the nine target positions' grid around the image centre, mm (x, y): with their
/// jitter the 20 mm targets cover most of the 176 × 132 mm field of view and stay inside it.
const TARGET_SPAN_MM: [f64; 2] = [55.0, 40.0];
/// How far from the middle of the view the camera-grid procedure's target may be laid, ± mm.
const TARGET_LAYING_MM: f64 = 5.0;
/// Distance kept between the target's centre and the edge of the view in the camera-grid
/// procedure, mm: the 20 mm target's half-extent at any yaw (13.3 mm with its 2 mm corners) plus
/// 2 mm.
const TARGET_VIEW_MARGIN_MM: f64 = 15.3;
/// Step of the active-vision calibration's moves, mm: nine stations per axis span ±40 mm, which
/// keeps the 20 mm target inside the 176 × 132 mm view.
const ACTIVE_STEP_MM: f64 = 10.0;

/// A random pose of a frame on the offline stand.
pub fn offline_pose(rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    let (d, a) = OFFLINE_PLAY;
    (rng.random_range(-d..=d), rng.random_range(-d..=d), rng.random_range(-a..=a))
}

/// Table 8: ten offline photos of frame model `model`, measured by the pipeline (its drawing's
/// outline registered) against the drawing's bounding rectangle.
pub fn pixel_calibration(scenario: &Scenario, imaging: &Imaging, model: usize, rng: &mut ChaCha8Rng) -> Result<PixelScale, TrialError> {
    let photos = (0..PIXEL_CALIBRATION_PHOTOS).map(|_| imaging.offline_photo(scenario, model, offline_pose(rng), rng)).collect::<Result<Vec<_>, _>>()?;
    let (lo, hi) = scenario.frames[model].outline.bounding_box();
    let outline = control::changeover::outline_model(&scenario.frames[model])?;
    Ok(control::pixel_calibration(&photos, &outline, 2e3 * ((hi.x - lo.x) + (hi.y - lo.y)))?)
}

/// One station of the nine-point calibration, with the truth beside what was recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NinePointStation {
    /// What the pipeline recorded: the target's pixel and the encoders with the laser on it.
    pub pair: PointPair,
    /// Where the target truly was as the camera at the photo position sees it, mm: its true
    /// position, less (camera-grid procedure) the camera's displacement from the photo position
    /// as the encoders read it.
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

/// Seed 000 eqs. 9–10: with a target at rest in the online camera's view, the gantry moves the
/// camera by known steps along X and along Y (nine stations each, [`ACTIVE_STEP_MM`] apart, about
/// the photo position); the pipeline measures the target's centre in each photo and fits d_x,
/// d_y (and the axes' angles) by least squares against the encoder readings.
pub fn active_calibration(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<ActiveCalibration, TrialError> {
    let spec = &scenario.spec;
    let mut world = World::new(scenario, rng.clone())?;
    let photo = spec.gantry.photo_position_mm;
    let view = spec.cameras.online.position_mm;
    let height = spec.layout.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm;
    let target = Isometry3::new(Vector3::new((photo[0] + view[0]) * 1e-3, (photo[1] + view[1]) * 1e-3, height * 1e-3), Vector3::z() * rng.random_range(-0.3..=0.3));
    let mut stations = Vec::with_capacity(18);
    for axis in 0..2 {
        for k in -4..=4 {
            let mut p = photo;
            p[axis] += ACTIVE_STEP_MM * f64::from(k);
            world.port().move_gantry(GantryTarget { x_m: p[0] * 1e-3, y_m: p[1] * 1e-3, z_m: 0.0, r_rad: 0.0 })?;
            settle(&mut world)?;
            let image = imaging.target_photo(scenario, target, &world.truth().tcp, rng)?;
            let measured = analyze(&image, &OfflineParams::default()).map_err(|e| TrialError::Calibration { station: stations.len(), reason: e.to_string() })?;
            let reading = world.port().observe().gantry.position;
            stations.push(ActiveStation { robot_mm: [reading.x_m * 1e3, reading.y_m * 1e3], target_px: measured.outline.center_px });
        }
    }
    Ok(active_vision_calibration(&stations).map_err(ControlError::from)?)
}

/// The nine-point calibration of the online camera by the scenario's procedure
/// (`[calibration] nine_point`): [`NinePointProcedure::Paper`] runs [`paper_nine_point`],
/// [`NinePointProcedure::CameraGrid`] runs [`camera_grid_nine_point`].
pub fn nine_point_calibration(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<NinePointRun, TrialError> {
    match scenario.spec.calibration.nine_point {
        NinePointProcedure::Paper => paper_nine_point(scenario, imaging, rng),
        NinePointProcedure::CameraGrid => camera_grid_nine_point(scenario, imaging, rng),
    }
}

/// Table 9 / eq. 19: nine targets on a jittered 3 × 3 grid in the online camera's view at the
/// photo position; the pipeline measures each target's centre in the photo; the technician jogs
/// the laser onto it and the encoders are read.
///
/// Each pair carries the gantry's repeatability at the photo position (the camera rides on the
/// gantry, so its ±0.1 mm shifts the target's image: σ ≈ 0.058 mm per axis) and the
/// technician's alignment (σ [`LASER_ALIGNMENT_SIGMA_MM`]); nine such pairs fix the map to about
/// 0.1 mm at the edges of the view.
pub fn paper_nine_point(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<NinePointRun, TrialError> {
    let mut world = World::new(scenario, rng.clone())?;
    let photo = photo_target(scenario);
    let centre = view_centre_mm(scenario);
    let height = target_height_mm(scenario);
    let align = alignment_noise()?;
    let mut stations = Vec::with_capacity(9);
    for i in 0..9 {
        let cell = [(i % 3) as f64 - 1.0, (i / 3) as f64 - 1.0];
        let target_mm = [0, 1].map(|k| centre[k] + TARGET_SPAN_MM[k] * (cell[k] + rng.random_range(-0.25..=0.25)));
        let target = Isometry3::new(Vector3::new(target_mm[0] * 1e-3, target_mm[1] * 1e-3, height * 1e-3), Vector3::z() * rng.random_range(-0.3..=0.3));
        world.port().move_gantry(photo)?;
        settle(&mut world)?;
        let [u_px, v_px] = target_pixel(scenario, imaging, &world, target, i, rng)?;
        let reading = laser_on(&mut world, target_mm, &align, rng)?;
        stations.push(NinePointStation { pair: PointPair { u_px, v_px, x_mm: reading[0], y_mm: reading[1] }, true_target_mm: target_mm });
    }
    fit_stations(stations, &OutlierRule::default())
}

/// The nine-point calibration as a careful engineer runs it on an eye-in-hand gantry camera
/// (`[calibration] nine_point = "camera_grid"`).
///
/// The pairs of [`paper_nine_point`] are dominated by the gantry's repeatability at the photo
/// position, which moves the camera and hence the target's image (σ ≈ 0.058 mm per axis at
/// ±0.1 mm), and no choice of nine points averages that out. Here the technician lays one target
/// near the middle of the view and aligns the laser on it `laser_alignments` times, each from the
/// photo position, and the readings are averaged; then the gantry carries the camera over
/// `grid_stations` positions chosen from that reading so that the target's image lands on a grid
/// spanning the whole view (rows in a serpentine), one photo and one encoder reading per station.
/// Seen from the photo position, the camera's displacement is the target's: each station gives
/// the pair (target pixel, averaged laser reading + photo position − encoder reading). The
/// repeatability still enters every pair, but hundreds of independent pairs spread to the edges
/// of the view average it down, and the laser's error is one shared translation, averaged over
/// the alignments. Outliers are rejected as in [`fit_nine_point`], up to a tenth of the pairs.
pub fn camera_grid_nine_point(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<NinePointRun, TrialError> {
    let spec = &scenario.spec;
    let cal = &spec.calibration;
    let mut world = World::new(scenario, rng.clone())?;
    let photo = photo_target(scenario);
    let photo_mm = spec.gantry.photo_position_mm;
    let centre = view_centre_mm(scenario);
    let height = target_height_mm(scenario);
    let align = alignment_noise()?;
    // The twin lays the target somewhere near the middle of the view.
    let true_mm = centre.map(|c| c + rng.random_range(-TARGET_LAYING_MM..=TARGET_LAYING_MM));
    let target = Isometry3::new(Vector3::new(true_mm[0] * 1e-3, true_mm[1] * 1e-3, height * 1e-3), Vector3::z() * rng.random_range(-0.3..=0.3));
    let mut sum = [0.0; 2];
    for _ in 0..cal.laser_alignments {
        world.port().move_gantry(photo)?;
        settle(&mut world)?;
        let r = laser_on(&mut world, true_mm, &align, rng)?;
        sum = [sum[0] + r[0], sum[1] + r[1]];
    }
    let target_mm = sum.map(|v| v / f64::from(cal.laser_alignments));
    // The grid of image positions, in the camera's axes (nominal view), turned into the cell frame.
    let online = &spec.cameras.online;
    let half = [0, 1].map(|k| f64::from(online.resolution_px[k]) * 0.5 * online.pixel_pitch_um * 1e-3 * online.working_distance_mm / online.focal_length_mm);
    let span = half.map(|h| (h - TARGET_VIEW_MARGIN_MM).max(0.0));
    let (sin, cos) = online.yaw_deg.to_radians().sin_cos();
    let [nx, ny] = cal.grid_stations;
    let along = |i: u32, n: u32| 2.0 * f64::from(i) / f64::from(n - 1) - 1.0;
    let mut stations = Vec::with_capacity((nx * ny) as usize);
    for j in 0..ny {
        for i in 0..nx {
            let i = if j % 2 == 0 { i } else { nx - 1 - i };
            let (a, b) = (along(i, nx) * span[0], along(j, ny) * span[1]);
            let shift = [a * cos - b * sin, a * sin + b * cos];
            // The target's image lies `shift` from the view's centre when the camera is `shift`
            // short of where it would see the target in the centre.
            let at = [0, 1].map(|k| target_mm[k] - (centre[k] - photo_mm[k]) - shift[k]);
            world.port().move_gantry(GantryTarget { x_m: at[0] * 1e-3, y_m: at[1] * 1e-3, z_m: 0.0, r_rad: 0.0 })?;
            settle(&mut world)?;
            let [u_px, v_px] = target_pixel(scenario, imaging, &world, target, stations.len(), rng)?;
            let r = world.port().observe().gantry.position;
            let moved = [r.x_m * 1e3 - photo_mm[0], r.y_m * 1e3 - photo_mm[1]];
            stations.push(NinePointStation {
                pair: PointPair { u_px, v_px, x_mm: target_mm[0] - moved[0], y_mm: target_mm[1] - moved[1] },
                true_target_mm: [true_mm[0] - moved[0], true_mm[1] - moved[1]],
            });
        }
    }
    let rule = OutlierRule { max_dropped: stations.len() / 10, ..OutlierRule::default() };
    fit_stations(stations, &rule)
}

/// The gantry at the photo position.
fn photo_target(scenario: &Scenario) -> GantryTarget {
    let p = scenario.spec.gantry.photo_position_mm;
    GantryTarget { x_m: p[0] * 1e-3, y_m: p[1] * 1e-3, z_m: 0.0, r_rad: 0.0 }
}

/// The centre of the online camera's view at the photo position (nominal mount), mm.
fn view_centre_mm(scenario: &Scenario) -> [f64; 2] {
    let (p, view) = (scenario.spec.gantry.photo_position_mm, scenario.spec.cameras.online.position_mm);
    [p[0] + view[0], p[1] + view[1]]
}

/// Height of the pallet pocket's floor, where a calibration target lies, mm.
fn target_height_mm(scenario: &Scenario) -> f64 {
    let spec = &scenario.spec;
    spec.layout.belt_height_mm + spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm
}

/// The technician's laser alignment error per axis.
fn alignment_noise() -> Result<Normal<f64>, TrialError> {
    Normal::new(0.0, LASER_ALIGNMENT_SIGMA_MM).map_err(|e| TrialError::Stuck { what: e.to_string() })
}

/// The online camera's photo of the target from where the gantry truly is, measured by the
/// pipeline: the target's centre, px.
fn target_pixel(scenario: &Scenario, imaging: &Imaging, world: &World, target: Isometry3<f64>, station: usize, rng: &mut ChaCha8Rng) -> Result<[f64; 2], TrialError> {
    let image = imaging.target_photo(scenario, target, &world.truth().tcp, rng)?;
    let measured = analyze(&image, &OfflineParams::default()).map_err(|e| TrialError::Calibration { station, reason: e.to_string() })?;
    Ok(measured.outline.center_px)
}

/// The technician jogs the nozzle's laser onto the target at `target_mm` (with their alignment
/// error); the encoders are read, mm.
fn laser_on(world: &mut World, target_mm: [f64; 2], align: &Normal<f64>, rng: &mut ChaCha8Rng) -> Result<[f64; 2], TrialError> {
    let jog = [0, 1].map(|k| target_mm[k] + align.sample(rng));
    world.port().move_gantry(GantryTarget { x_m: jog[0] * 1e-3, y_m: jog[1] * 1e-3, z_m: 0.0, r_rad: 0.0 })?;
    settle(world)?;
    let reading = world.port().observe().gantry.position;
    Ok([reading.x_m * 1e3, reading.y_m * 1e3])
}

/// Fit eq. 11 to the stations' pairs under `rule`.
fn fit_stations(stations: Vec<NinePointStation>, rule: &OutlierRule) -> Result<NinePointRun, TrialError> {
    let pairs: Vec<PointPair> = stations.iter().map(|s| s.pair).collect();
    let fit = fit_nine_point(&pairs, rule).map_err(ControlError::from)?;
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
            let plan = control::plan_frame(model, &photo, d_p_mm_per_px, online_mm_per_px, &scenario.spec.suction, scenario.spec.placement.angle_deg, crate::grasp::SearchMode::MaxClearance)?;
            let s = plan.summary(d_p_mm_per_px);
            rows.push(StabilityRow { model: s.model, grip_px: s.grip_px, p4_px: s.p4_px, d_offline_px: s.d_offline_px });
        }
    }
    Ok(rows)
}

// ---------------------------------------------------------------------------------------------
// Hand-eye calibration of the UR5's eye-in-hand camera (issue 5).
// ---------------------------------------------------------------------------------------------

/// Columns and rows of the hand-eye target's hole grid.
pub const HAND_EYE_GRID: (usize, usize) = (9, 7);
/// Hole pitch of the hand-eye target, m.
pub const HAND_EYE_PITCH_M: f64 = 0.018;
/// Radius of the grid's holes, m; the marker hole at grid (0, 0) is larger.
pub const HAND_EYE_HOLE_RADIUS_M: f64 = 0.0025;
/// Radius of the marker hole (grid point 0, at the target's −x, −y corner), m.
pub const HAND_EYE_MARKER_RADIUS_M: f64 = 0.004;
/// Joint encoder noise, σ per joint, rad.
pub const ENCODER_SIGMA_RAD: f64 = 1e-5;
/// Stations of the hand-eye calibration.
pub const HAND_EYE_STATIONS: usize = 12;

/// The eye-in-hand camera the calibration is run with: an RGB-D-like colour camera (a RealSense
/// D435-class module at 720 × 540: 3.45 µm pixels, 2.76 mm lens, so f = 800 px, about 48° × 37°
/// field of view), no lens distortion (the pipeline's pinhole model; a real cell undistorts
/// first), focused at 0.4 m, noise σ 2 grey levels. The scenario's online camera is a 50 mm
/// telephoto at 1.8 m, which no UR5 can hold over a target, so it is not used here.
pub fn hand_eye_camera_spec() -> crate::scenario::CameraSpec {
    crate::scenario::CameraSpec {
        resolution_px: [720, 540],
        pixel_pitch_um: 3.45,
        focal_length_mm: 2.76,
        working_distance_mm: 400.0,
        mount: crate::scenario::Mount::Tool,
        position_mm: [0.0, 0.0, 0.0],
        yaw_deg: 0.0,
        noise_sigma: 2.0,
        k1: 0.0,
        k2: 0.0,
        k3: 0.0,
        p1: 0.0,
        p2: 0.0,
        gain: 1.0,
        defocus_px: 0.0,
    }
}

/// The hand-eye target as a frame model: a 0.1 mm photo-etched sheet (thin, so that the hole walls
/// do not show under tilt) with a 9 × 7 grid of 5 mm holes at 18 mm pitch and one 8 mm marker hole
/// at the −x, −y corner of the grid. Generated as TOML so it goes through the same parser as any
/// frame model.
pub fn hand_eye_target_toml() -> String {
    let (nx, ny) = HAND_EYE_GRID;
    let mut s = String::from("name = \"hand-eye target\"\nthickness_mm = 0.1\n[outline]\nkind = \"rounded_rect\"\n");
    s += &format!("length_mm = {}\nwidth_mm = {}\ncorner_radius_mm = 3.0\n", (nx as f64 + 0.8) * HAND_EYE_PITCH_M * 1e3, (ny as f64 + 0.8) * HAND_EYE_PITCH_M * 1e3);
    for (k, p) in hand_eye_target_points().iter().enumerate() {
        let r = if k == 0 { HAND_EYE_MARKER_RADIUS_M } else { HAND_EYE_HOLE_RADIUS_M };
        s += &format!("[[holes]]\nkind = \"circle\"\ncenter_mm = [{}, {}]\nradius_mm = {}\n", p.x * 1e3, p.y * 1e3, r * 1e3);
    }
    s
}

/// The target's nominal hole centres in its top face's plane (z = 0), m, row by row from the
/// marker: point `i + nx·j` is at column `i`, row `j`.
pub fn hand_eye_target_points() -> Vec<nalgebra::Point2<f64>> {
    let (nx, ny) = HAND_EYE_GRID;
    (0..ny).flat_map(|j| (0..nx).map(move |i| nalgebra::Point2::new((i as f64 - (nx as f64 - 1.0) / 2.0) * HAND_EYE_PITCH_M, (j as f64 - (ny as f64 - 1.0) / 2.0) * HAND_EYE_PITCH_M))).collect()
}

/// One hand-eye station, with the truth beside what the pipeline got.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeStationRun {
    /// What the pipeline got: flange pose from the encoder readings and the hole centres.
    pub station: crate::calib::HandEyeStation,
    /// The true joint angles, rad.
    pub true_joints: [f64; 6],
    /// The encoder readings, rad.
    pub read_joints: [f64; 6],
    /// RMS over the holes of (corrected detection − true projection of the hole centre), px.
    pub detection_rms_px: f64,
    /// The same without the pipeline's perspective (ellipse-centre) correction, px.
    pub uncorrected_rms_px: f64,
    /// The largest perspective correction the pipeline applied to a hole centre, px.
    pub ellipse_correction_max_px: f64,
}

/// The hand-eye calibration and the truth it is scored against.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeRun {
    /// The stations.
    pub stations: Vec<HandEyeStationRun>,
    /// The pipeline's result.
    pub estimate: crate::calib::HandEye,
    /// The true camera-in-flange transform (nominal mount plus the seeded perturbation).
    pub true_camera_in_flange: Isometry3<f64>,
    /// The nominal mount (what the drawing says).
    pub nominal_camera_in_flange: Isometry3<f64>,
    /// The true target pose in the robot's base frame.
    pub true_target_in_base: Isometry3<f64>,
}

impl HandEyeRun {
    /// Rotation error of the estimate, degrees.
    pub fn rotation_error_deg(&self) -> f64 {
        (self.true_camera_in_flange.rotation.inverse() * self.estimate.camera_in_flange.rotation).angle().to_degrees()
    }

    /// Translation error of the estimate, mm.
    pub fn translation_error_mm(&self) -> f64 {
        (self.estimate.camera_in_flange.translation.vector - self.true_camera_in_flange.translation.vector).norm() * 1e3
    }
}

/// The nominal camera mount on tool0: 70 mm off the flange axis along flange −y, 35 mm out along
/// the flange's z, looking along the flange's z, image u along the flange's x.
pub fn nominal_camera_in_flange() -> Isometry3<f64> {
    Isometry3::translation(0.0, -0.07, 0.035)
}

/// A look-at pose in the target frame: the camera at `eye` looking at `aim`, its x axis as near
/// the target's x as the view direction allows, then rolled by `roll` about the optical axis.
pub(crate) fn look_at(eye: nalgebra::Vector3<f64>, aim: nalgebra::Vector3<f64>, roll: f64) -> Isometry3<f64> {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    let z = (aim - eye).normalize();
    let x_ref = Vector3::x();
    let x = (x_ref - z * x_ref.dot(&z)).normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(nalgebra::Translation3::from(eye), UnitQuaternion::from_rotation_matrix(&r) * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll))
}

/// Issue 5: hand-eye calibration of the UR5's eye-in-hand camera in the twin.
///
/// The twin plays the robot and the world: it draws the camera's true mount (the nominal one
/// plus a few mm and about a degree, seeded), places the hole-grid target on the table in front
/// of the arm, picks [`HAND_EYE_STATIONS`] stations that look at it from 0.36–0.42 m with tilts of
/// 20–35° at spread azimuths, solves the UR5's inverse kinematics for each, renders the
/// camera's view from the true joint angles, and reads the encoders with noise
/// ([`ENCODER_SIGMA_RAD`]). The pipeline gets only the flange poses from the readings (forward
/// kinematics), the rendered images, the nominal intrinsics and the target's nominal geometry:
/// `vision::analyze` finds the holes, [`order_grid`] matches them to the target's points by the
/// marker hole and a homography, [`correct_ellipse_centres`] removes the perspective offset of
/// each hole's image centre from its centre's projection, and `calib::calibrate_hand_eye` fits.
pub fn hand_eye_calibration(scenario: &Scenario, imaging: &Imaging, rng: &mut ChaCha8Rng) -> Result<HandEyeRun, TrialError> {
    hand_eye_calibration_of(scenario, imaging, &hand_eye_camera_spec(), nominal_camera_in_flange(), rng)
}

/// [`hand_eye_calibration`] of the camera `spec` whose nominal mount on tool0 is `nominal`.
pub fn hand_eye_calibration_of(scenario: &Scenario, imaging: &Imaging, spec: &crate::scenario::CameraSpec, nominal: Isometry3<f64>, rng: &mut ChaCha8Rng) -> Result<HandEyeRun, TrialError> {
    use crate::calib::{HandEyeNoise, HandEyeStation, PinholeIntrinsics, calibrate_hand_eye};
    use crate::render::{Camera, Instance, Intrinsics, Mesh, RingLight, Scene, Sensor};
    use crate::scenario::FrameModel;
    use crate::control::arm::ArmModel;

    let arm = ArmModel::ur5();
    let model = FrameModel::parse(std::path::Path::new("<hand-eye target>"), &hand_eye_target_toml())?;
    let mesh = imaging.renderer.upload(&Mesh::frame(&model)?)?;
    let intrinsics = Intrinsics::from_spec(spec);
    let nominal_intrinsics = PinholeIntrinsics { fx_px: intrinsics.fx, fy_px: intrinsics.fy, cx_px: intrinsics.cx, cy_px: intrinsics.cy };
    let target_m = hand_eye_target_points();

    // Truth: the camera's mount, the base in the cell, the target on the table.
    let mount_t = Vector3::from_fn(|_, _| rng.random_range(-3e-3..=3e-3));
    let mount_r = Vector3::from_fn(|_, _| rng.random_range(-1.0f64..=1.0).to_radians());
    let true_x = nominal * Isometry3::new(mount_t, mount_r);
    let ur5 = &scenario.spec.ur5;
    let base_in_cell = Isometry3::new(Vector3::new(ur5.base_mm[0], ur5.base_mm[1], ur5.base_mm[2]) * 1e-3, Vector3::z() * ur5.base_yaw_deg.to_radians());
    let target_in_base = Isometry3::new(Vector3::new(0.45 + rng.random_range(-0.02..=0.02), 0.1 + rng.random_range(-0.02..=0.02), 0.0), Vector3::z() * rng.random_range(-0.3..=0.3));
    let model_in_target = Isometry3::translation(0.0, 0.0, -model.thickness_m);
    let light = RingLight::from_spec(&scenario.spec.light, spec);
    let sensor = Sensor::from_spec(spec);
    let encoder = Normal::new(0.0, ENCODER_SIGMA_RAD).map_err(|e| TrialError::Stuck { what: e.to_string() })?;
    let radii: Vec<f64> = (0..target_m.len()).map(|k| if k == 0 { HAND_EYE_MARKER_RADIUS_M } else { HAND_EYE_HOLE_RADIUS_M }).collect();

    let mut stations = Vec::with_capacity(HAND_EYE_STATIONS);
    let mut attempts = 0;
    while stations.len() < HAND_EYE_STATIONS {
        attempts += 1;
        if attempts > 20 * HAND_EYE_STATIONS {
            return Err(TrialError::Stuck { what: "no reachable hand-eye station found".into() });
        }
        let i = stations.len();
        let azimuth = std::f64::consts::TAU * (i as f64 + rng.random_range(-0.3..=0.3)) / HAND_EYE_STATIONS as f64;
        let tilt = rng.random_range(20.0f64..=35.0).to_radians();
        let distance = rng.random_range(0.36..=0.42);
        let dir = Vector3::new(tilt.sin() * azimuth.cos(), tilt.sin() * azimuth.sin(), tilt.cos());
        let aim = Vector3::new(rng.random_range(-0.005..=0.005), rng.random_range(-0.005..=0.005), 0.0);
        let camera_in_target = look_at(aim + dir * distance, aim, rng.random_range(-20.0f64..=20.0).to_radians());
        let flange = target_in_base * camera_in_target * true_x.inverse();
        // The arm's configuration nearest to an elbow-up, wrist-down pose.
        let reference = [0.2, -1.9, 1.9, -1.6, -1.57, 0.0];
        let Some(q) = arm.inverse(&flange, 0.0).into_iter().map(|s| s.joints_rad).min_by(|a, b| {
            let d = |q: &[f64; 6]| q.iter().zip(&reference).map(|(x, r)| (x - r).powi(2)).sum::<f64>();
            d(a).total_cmp(&d(b))
        }) else {
            continue;
        };
        let reached = arm.forward(&q);
        let camera = Camera { intrinsics, pose_world_from_camera: base_in_cell * reached * true_x };
        let scene = Scene { instances: vec![Instance { mesh, pose_world_from_model: base_in_cell * target_in_base * model_in_target, albedo: scenario.spec.light.frame_albedo }], light };
        let image = imaging.renderer.render(&scene, &camera, &sensor, false, rng)?.image;
        let read: [f64; 6] = std::array::from_fn(|k| q[k] + encoder.sample(rng));

        // Pipeline side: only the image, the readings and nominal models from here on.
        let err = |reason: String| TrialError::HandEye { station: i, reason };
        let measured = analyze(&image, &OfflineParams::default()).map_err(|e| err(e.to_string()))?;
        let holes: Vec<(nalgebra::Point2<f64>, f64)> = measured.holes.iter().map(|h| (nalgebra::Point2::new(h.centroid_px[0], h.centroid_px[1]), h.area_px2)).collect();
        let ordered = order_grid(&holes, HAND_EYE_GRID).map_err(err)?;
        let corrected = correct_ellipse_centres(&nominal_intrinsics, &target_m, &radii, &ordered).map_err(|e| err(e.to_string()))?;

        // Scoring only: the detections against the true projections.
        let truth_px: Vec<[f64; 2]> = target_m.iter().map(|p| camera.project(&(base_in_cell * target_in_base * nalgebra::Point3::new(p.x, p.y, 0.0))).unwrap_or([f64::NAN; 2])).collect();
        let rms = |pts: &[nalgebra::Point2<f64>]| (pts.iter().zip(&truth_px).map(|(p, t)| (p.x - t[0]).powi(2) + (p.y - t[1]).powi(2)).sum::<f64>() / pts.len() as f64).sqrt();
        stations.push(HandEyeStationRun {
            detection_rms_px: rms(&corrected),
            uncorrected_rms_px: rms(&ordered),
            ellipse_correction_max_px: ordered.iter().zip(&corrected).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max),
            station: HandEyeStation { flange_in_base: arm.forward(&read), target_px: corrected },
            true_joints: q,
            read_joints: read,
        });
    }
    // Encoder noise of 1e-5 rad per joint moves the flange by ~0.01 mm and ~0.001°.
    let noise = HandEyeNoise { corner_px: 0.05, robot_mm: 0.01, robot_deg: 0.002 };
    let pipeline: Vec<HandEyeStation> = stations.iter().map(|s| s.station.clone()).collect();
    let estimate = calibrate_hand_eye(&nominal_intrinsics, &target_m, &pipeline, &noise).map_err(ControlError::from)?;
    Ok(HandEyeRun { stations, estimate, true_camera_in_flange: true_x, nominal_camera_in_flange: nominal, true_target_in_base: target_in_base })
}

/// Match detected holes (image centre, area px²) to a `grid` (columns, rows) target whose point
/// `i + nx·j` is column `i`, row `j` and whose point 0 is the one marker hole, larger than the
/// rest: the marker is the largest hole, its two nearest neighbours span the grid's axes (the
/// one that turns clockwise in the image, v down, is +x: the target's face is seen from the
/// front), and a homography fitted to the matched holes predicts the others, grown outwards.
/// Pipeline code: it reads only the detections. Every grid point must be found exactly once.
pub fn order_grid(holes: &[(nalgebra::Point2<f64>, f64)], grid: (usize, usize)) -> Result<Vec<nalgebra::Point2<f64>>, String> {
    use nalgebra::Point2;
    let (nx, ny) = grid;
    if holes.len() < nx * ny {
        return Err(format!("{} holes found, the target has {}", holes.len(), nx * ny));
    }
    let (m, _) = holes.iter().enumerate().max_by(|a, b| a.1.1.total_cmp(&b.1.1)).ok_or("no holes")?;
    let origin = holes[m].0;
    let mut near: Vec<usize> = (0..holes.len()).filter(|&k| k != m).collect();
    near.sort_by(|&a, &b| (holes[a].0 - origin).norm().total_cmp(&(holes[b].0 - origin).norm()));
    let (a, b) = (holes[near[0]].0 - origin, holes[near[1]].0 - origin);
    // Seen from the front, target +x then +y turn the image's way with u × v < 0 (v runs down).
    let (ex, ey) = if a.x * b.y - a.y * b.x < 0.0 { (a, b) } else { (b, a) };
    let mut assigned: Vec<Option<usize>> = vec![None; nx * ny];
    assigned[0] = Some(m);
    let mut predict: Box<dyn Fn(f64, f64) -> Point2<f64>> = Box::new(move |i, j| origin + ex * i + ey * j);
    let mut radius = 1.5;
    loop {
        let mut changed = false;
        for j in 0..ny {
            for i in 0..nx {
                let g = i + nx * j;
                if assigned[g].is_some() || (i as f64).hypot(j as f64) > radius {
                    continue;
                }
                let p = predict(i as f64, j as f64);
                let (k, d) = holes.iter().enumerate().map(|(k, h)| (k, (h.0 - p).norm())).min_by(|x, y| x.1.total_cmp(&y.1)).ok_or("no holes")?;
                if d < 0.3 * ex.norm().min(ey.norm()) && !assigned.contains(&Some(k)) {
                    assigned[g] = Some(k);
                    changed = true;
                }
            }
        }
        let found: Vec<(Point2<f64>, Point2<f64>)> = assigned.iter().enumerate().filter_map(|(g, k)| k.map(|k| (Point2::new((g % nx) as f64, (g / nx) as f64), holes[k].0))).collect();
        if found.len() == nx * ny {
            return Ok(assigned.iter().map(|k| holes[k.unwrap_or(0)].0).collect());
        }
        if !changed && radius > (nx as f64).hypot(ny as f64) {
            return Err(format!("matched {} of {} grid holes", found.len(), nx * ny));
        }
        if found.len() >= 4 {
            let h = grid_homography(&found);
            predict = Box::new(move |i, j| {
                let q = h * nalgebra::Vector3::new(i, j, 1.0);
                Point2::new(q.x / q.z, q.y / q.z)
            });
        }
        radius += 1.5;
    }
}

/// Plain DLT homography from grid coordinates to pixels (pixels centred and scaled first).
fn grid_homography(pairs: &[(nalgebra::Point2<f64>, nalgebra::Point2<f64>)]) -> nalgebra::Matrix3<f64> {
    use nalgebra::{DMatrix, Matrix3};
    let n = pairs.len() as f64;
    let c = pairs.iter().map(|p| p.1.coords).sum::<nalgebra::Vector2<f64>>() / n;
    let s = pairs.iter().map(|p| (p.1.coords - c).norm()).sum::<f64>() / n;
    let mut a = DMatrix::zeros(2 * pairs.len(), 9);
    for (k, (g, p)) in pairs.iter().enumerate() {
        let (u, v) = ((p.x - c.x) / s, (p.y - c.y) / s);
        let x = [g.x, g.y, 1.0];
        for q in 0..3 {
            a[(2 * k, q)] = x[q];
            a[(2 * k, 6 + q)] = -u * x[q];
            a[(2 * k + 1, 3 + q)] = x[q];
            a[(2 * k + 1, 6 + q)] = -v * x[q];
        }
    }
    let svd = (a.transpose() * &a).symmetric_eigen();
    let (k, _) = svd.eigenvalues.iter().enumerate().min_by(|x, y| x.1.total_cmp(y.1)).unwrap_or((0, &0.0));
    let h = svd.eigenvectors.column(k);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    Matrix3::new(s, 0.0, c.x, 0.0, s, c.y, 0.0, 0.0, 1.0) * hn
}

/// Samples of a hole's rim used to predict its image's centre.
const RIM_SAMPLES: usize = 360;

/// Perspective correction of hole centres: a circle's image is an ellipse whose centre is not the
/// image of the circle's centre. Estimate the target's pose from the detections, predict for each
/// hole (nominal centre `target_m[k]`, radius `radii_m[k]`) the offset of its image's area
/// centroid from its centre's projection, subtract it, and repeat once with the corrected points.
/// Pipeline code: nominal intrinsics and geometry, and the pose it estimates itself.
pub fn correct_ellipse_centres(intrinsics: &crate::calib::PinholeIntrinsics, target_m: &[nalgebra::Point2<f64>], radii_m: &[f64], detected_px: &[nalgebra::Point2<f64>]) -> Result<Vec<nalgebra::Point2<f64>>, crate::calib::CalibError> {
    use nalgebra::{Point2, Point3};
    let mut corrected = detected_px.to_vec();
    for _ in 0..2 {
        let pose = crate::calib::estimate_target_pose(intrinsics, target_m, &corrected)?.target_in_camera;
        for (k, (c, r)) in target_m.iter().zip(radii_m).enumerate() {
            let rim: Vec<Point2<f64>> = (0..RIM_SAMPLES)
                .filter_map(|s| {
                    let t = std::f64::consts::TAU * s as f64 / RIM_SAMPLES as f64;
                    intrinsics.project(&(pose * Point3::new(c.x + r * t.cos(), c.y + r * t.sin(), 0.0)))
                })
                .collect();
            let (Some(centroid), Some(centre)) = (polygon_centroid(&rim), intrinsics.project(&(pose * Point3::new(c.x, c.y, 0.0)))) else {
                continue;
            };
            corrected[k] = detected_px[k] - (centroid - centre);
        }
    }
    Ok(corrected)
}

/// Area centroid of a closed polygon.
fn polygon_centroid(p: &[nalgebra::Point2<f64>]) -> Option<nalgebra::Point2<f64>> {
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for k in 0..p.len() {
        let (p0, p1) = (p[k], p[(k + 1) % p.len()]);
        let w = p0.x * p1.y - p1.x * p0.y;
        a += w;
        cx += (p0.x + p1.x) * w;
        cy += (p0.y + p1.y) * w;
    }
    (a.abs() > 1e-12).then(|| nalgebra::Point2::new(cx / (3.0 * a), cy / (3.0 * a)))
}
