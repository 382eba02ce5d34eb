//! The scenario file: which cell, which cameras, which frame models, how many trials, what counts
//! as success. Every key is documented in docs/scenario.md; unknown keys are errors.
//!
//! A scenario is read in two stages (as ripgrep reads its flags): the TOML is deserialised into
//! the typed sections below, whose field names carry the file's units (`_mm`, `_deg`, `_um`),
//! then [`Scenario::load`] validates them and loads the frame models it names. Stages that need
//! SI units convert with the accessor methods (`..._m()`, `..._rad()`).

pub mod dxf;
pub mod error;
pub mod frame_model;
pub mod stereo;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use error::{InputError, Location};
pub use frame_model::FrameModel;
use error::{SourceText, read_text};

/// The scenario that `celltwin` runs when it is given none.
pub const DEFAULT_SCENARIO: &str = include_str!("../../scenarios/default.toml");
/// The path the embedded default scenario's frame names resolve against.
pub const ASSETS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets");

/// Which cell the scenario describes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CellKind {
    /// Seed 000: the 4-axis right-angle gantry with a 4-nozzle suction head.
    Gantry,
    /// Seed 001: the UR5 with an eye-in-hand camera tracking parts on the conveyor.
    Ur5,
}

/// The whole scenario file, as written (units in the field names).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// A short name for reports.
    pub name: String,
    /// Which cell.
    pub cell: CellKind,
    /// The seed every random draw derives from.
    pub seed: u64,
    /// Number of trials.
    pub trials: u32,
    /// Trials run in groups of this many consecutive loads, one world per group: the pallets
    /// flow in one after another and the head carries its state from load to load. 1: every trial
    /// in a fresh world.
    #[serde(default = "one_load")]
    pub consecutive_loads: u32,
    /// Frame models: names of files in `assets/frames/` (without `.toml`) or paths relative to the
    /// scenario file. Trials cycle through them.
    pub frames: Vec<String>,
    /// Where the frame lies in the pallet's pocket.
    #[serde(default)]
    pub placement: Placement,
    /// The two cameras of seed 000.
    #[serde(default)]
    pub cameras: Cameras,
    /// The ring lights and the surfaces' reflectance.
    #[serde(default)]
    pub light: Light,
    /// Renderer quality settings.
    #[serde(default)]
    pub render: RenderSettings,
    /// The cell's layout: stations and heights.
    #[serde(default)]
    pub layout: Layout,
    /// The conveyor belt.
    #[serde(default)]
    pub conveyor: Conveyor,
    /// The in-process pallet.
    #[serde(default)]
    pub pallet: Pallet,
    /// The 4-axis right-angle gantry.
    #[serde(default)]
    pub gantry: Gantry,
    /// The 4-nozzle suction head.
    #[serde(default)]
    pub suction: Suction,
    /// The UR5 arm (seed 001).
    #[serde(default)]
    pub ur5: Ur5,
    /// The parts riding the belt of a UR5 cell (seed 001 §3), one type per frame model.
    #[serde(default)]
    pub parts: Parts,
    /// How a UR5 cell tracks and grasps parts on the moving belt (seed 001 §2.6).
    #[serde(default)]
    pub tracking: Tracking,
    /// How the cell's calibrations are performed in the twin.
    #[serde(default)]
    pub calibration: Calibration,
    /// What the trials must reach.
    #[serde(default)]
    pub acceptance: Acceptance,
}

/// Placement randomisation of a frame in the pallet's pocket (uniform within the play, plus an
/// optional "misplaced" tail for failure studies).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Placement {
    /// Offset play, ± mm along each pallet axis.
    pub offset_mm: f64,
    /// Rotation play, ± degrees.
    pub angle_deg: f64,
    /// Fraction of trials (0–1) drawn from the wider "misplaced" tail instead.
    pub misplaced_fraction: f64,
    /// Offset play of a misplaced frame, ± mm.
    pub misplaced_offset_mm: f64,
    /// Rotation play of a misplaced frame, ± degrees.
    pub misplaced_angle_deg: f64,
    /// Fraction of trials (0–1) whose frame is laid turned by a further 180° (loaded the wrong way
    /// round): the cell must tell it from its turn and place it the right way round.
    pub turned_fraction: f64,
}

impl Default for Placement {
    fn default() -> Self {
        Placement { offset_mm: 3.0, angle_deg: 5.0, misplaced_fraction: 0.0, misplaced_offset_mm: 6.0, misplaced_angle_deg: 20.0, turned_fraction: 0.0 }
    }
}

/// Where a camera is mounted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mount {
    /// On a fixed bracket; `position_mm` is in the cell frame.
    Fixed,
    /// On the robot's tool, turning with the gantry's R axis; `position_mm` is relative to the
    /// TCP at R = 0.
    Tool,
    /// On the gantry's Z carriage beside the R axis: it moves with X, Y and Z but does not turn
    /// with R; `position_mm` is relative to the TCP.
    Carriage,
}

/// A monochrome camera as specified on its data sheet, plus the imperfections the twin adds.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// `[width, height]` in pixels.
    pub resolution_px: [u32; 2],
    /// Pixel pitch, µm (square pixels).
    pub pixel_pitch_um: f64,
    /// Lens focal length, mm.
    pub focal_length_mm: f64,
    /// Distance from the lens to the frame's top face when imaging it, mm.
    pub working_distance_mm: f64,
    /// Mounting.
    pub mount: Mount,
    /// Camera centre: cell frame for a fixed camera (z is ignored: the working distance sets the
    /// height), TCP frame for a tool camera. mm.
    #[serde(default)]
    pub position_mm: [f64; 3],
    /// Rotation of the image's u axis from the cell's +x about the (downward) optical axis, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
    /// Gaussian sensor noise, standard deviation in grey levels (0–255).
    #[serde(default)]
    pub noise_sigma: f64,
    /// First radial distortion coefficient (Brown–Conrady, OpenCV's convention, normalised
    /// image coordinates: see `crate::lens`).
    #[serde(default)]
    pub k1: f64,
    /// Second radial distortion coefficient.
    #[serde(default)]
    pub k2: f64,
    /// Third radial distortion coefficient.
    #[serde(default)]
    pub k3: f64,
    /// First tangential (decentring) distortion coefficient.
    #[serde(default)]
    pub p1: f64,
    /// Second tangential (decentring) distortion coefficient.
    #[serde(default)]
    pub p2: f64,
    /// Exposure × gain: scales the rendered radiance before quantisation.
    #[serde(default = "one")]
    pub gain: f64,
    /// Gaussian defocus blur, σ in pixels (0 = sharp).
    #[serde(default)]
    pub defocus_px: f64,
}

fn one() -> f64 {
    1.0
}

fn one_load() -> u32 {
    1
}

impl CameraSpec {
    /// Focal length in pixels.
    pub fn focal_px(&self) -> f64 {
        self.focal_length_mm * 1e3 / self.pixel_pitch_um
    }

    /// Size of one pixel on the object plane at the working distance, mm per pixel.
    pub fn mm_per_px(&self) -> f64 {
        self.working_distance_mm / self.focal_px()
    }
}

/// The cell's cameras: seed 000's online and offline cameras, seed 001's RGB-D camera.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Cameras {
    /// The offline camera (seed 000 Tables 1–2: 2592×1944, 2.2 µm, 12 mm lens) over the
    /// changeover station, which sees the whole frame.
    pub offline: CameraSpec,
    /// The online camera on the gantry's tool (720×540, 6.9 µm, 50 mm lens).
    pub online: CameraSpec,
    /// The UR5's eye-in-hand RGB-D camera (seed 001 §2.4, a RealSense D435i).
    pub rgbd: RgbdSpec,
}

/// An active stereo RGB-D camera as its data sheet gives it (seed 001 §2.4: a RealSense D435i):
/// two infrared imagers on a horizontal baseline with a dot projector between them, and a colour
/// imager beside them, in one module. The module frame is the left IR imager's (OpenCV axes: x
/// right, y down, z along the optical axis), as the D435i's depth frame; the right imager sits at
/// `+baseline_mm` along x and the others where their `_position_mm` say, all looking along z.
/// Defaults: the D435i's depth stream at 848 × 480 (the D435's best depth resolution: 87° × 58°
/// field of view, 50 mm baseline, 30 fps) and its colour stream at 640 × 480 (a 4:3 crop of the
/// 1920 × 1080 sensor's 69° × 42°: 54.5° × 42°).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RgbdSpec {
    /// Depth (IR) stream resolution, `[width, height]` px.
    pub ir_resolution_px: [u32; 2],
    /// Horizontal field of view of the IR imagers at that resolution, degrees (square pixels,
    /// principal point at the image centre).
    pub ir_hfov_deg: f64,
    /// Distance between the two IR imagers' centres, mm.
    pub baseline_mm: f64,
    /// IR sensor noise, σ in grey levels.
    pub ir_noise_sigma: f64,
    /// IR exposure × gain.
    pub ir_gain: f64,
    /// Uniform ambient infrared (room light through the IR-pass filters), fraction of full scale
    /// on a white surface.
    pub ir_ambient: f64,
    /// Colour stream resolution, `[width, height]` px.
    pub color_resolution_px: [u32; 2],
    /// Horizontal field of view of the colour imager at that resolution, degrees.
    pub color_hfov_deg: f64,
    /// Colour imager centre in the module frame, mm.
    pub color_position_mm: [f64; 3],
    /// Colour sensor noise, σ in grey levels per channel.
    pub color_noise_sigma: f64,
    /// Colour exposure × gain.
    pub color_gain: f64,
    /// Whether the IR dot projector is on (the D435i's laser emitter).
    pub projector: bool,
    /// Projector centre in the module frame, mm.
    pub projector_position_mm: [f64; 3],
    /// Projector field of view, `[horizontal, vertical]` degrees.
    pub projector_fov_deg: [f64; 2],
    /// Number of dots the projector casts over its field of view.
    pub projector_dots: u32,
    /// A dot's peak irradiance on a white surface facing the projector at `working_distance_mm`,
    /// fraction of full scale; it falls off with the squared distance.
    pub projector_intensity: f64,
    /// The distance the projector's intensity is given at, mm.
    pub working_distance_mm: f64,
    /// The depth range the stereo matcher searches (its disparity window), `[near, far]` mm.
    pub depth_range_mm: [f64; 2],
    /// Nominal mount: the module frame's origin in the UR5's tool0 frame, mm.
    pub mount_mm: [f64; 3],
    /// Nominal mount: the module frame's rotation in tool0, `[rx, ry, rz]` degrees with
    /// R = Rz·Ry·Rx.
    pub mount_rpy_deg: [f64; 3],
}

impl Default for RgbdSpec {
    fn default() -> Self {
        RgbdSpec {
            ir_resolution_px: [848, 480],
            ir_hfov_deg: 87.0,
            baseline_mm: 50.0,
            ir_noise_sigma: 2.0,
            ir_gain: 1.0,
            ir_ambient: 0.1,
            color_resolution_px: [640, 480],
            color_hfov_deg: 54.5,
            color_position_mm: [-15.0, 0.0, 0.0],
            color_noise_sigma: 2.0,
            color_gain: 1.0,
            projector: true,
            projector_position_mm: [25.0, 0.0, 0.0],
            projector_fov_deg: [86.0, 57.0],
            projector_dots: 20_000,
            projector_intensity: 1.0,
            working_distance_mm: 400.0,
            depth_range_mm: [200.0, 1000.0],
            mount_mm: [0.0, -70.0, 35.0],
            mount_rpy_deg: [0.0, 0.0, 0.0],
        }
    }
}

impl RgbdSpec {
    /// Focal length of the IR imagers, px.
    pub fn ir_focal_px(&self) -> f64 {
        focal_from_hfov(self.ir_resolution_px[0], self.ir_hfov_deg)
    }

    /// Focal length of the colour imager, px.
    pub fn color_focal_px(&self) -> f64 {
        focal_from_hfov(self.color_resolution_px[0], self.color_hfov_deg)
    }
}

/// The focal length (px) of a pinhole `width_px` wide whose horizontal field of view is `hfov_deg`.
fn focal_from_hfov(width_px: u32, hfov_deg: f64) -> f64 {
    width_px as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan()
}

impl Default for Cameras {
    fn default() -> Self {
        Cameras {
            offline: CameraSpec {
                resolution_px: [2592, 1944],
                pixel_pitch_um: 2.2,
                focal_length_mm: 12.0,
                // 0.08436 mm/px as calibrated in seed 000 Table 8.
                working_distance_mm: 460.15,
                mount: Mount::Fixed,
                position_mm: [-400.0, 0.0, 0.0],
                yaw_deg: 0.0,
                noise_sigma: 3.0,
                k1: 0.0,
                k2: 0.0,
                k3: 0.0,
                p1: 0.0,
                p2: 0.0,
                gain: 1.0,
                defocus_px: 0.0,
            },
            online: CameraSpec {
                resolution_px: [720, 540],
                pixel_pitch_um: 6.9,
                focal_length_mm: 50.0,
                // 0.245 mm/px as calibrated in seed 000 Section 5.3.2.
                working_distance_mm: 1775.4,
                mount: Mount::Tool,
                position_mm: [0.0, 60.0, 0.0],
                yaw_deg: 0.0,
                noise_sigma: 3.0,
                k1: 0.0,
                k2: 0.0,
                k3: 0.0,
                p1: 0.0,
                p2: 0.0,
                gain: 1.0,
                defocus_px: 0.0,
            },
            rgbd: RgbdSpec::default(),
        }
    }
}

/// Ring lights around the lenses and the reflectance of the surfaces they light.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Light {
    /// Ring-light intensity; 1 lights a white diffuse surface under the lens to full scale.
    pub ring_intensity: f64,
    /// Ring-light radius around the optical axis, mm (Wordop HDR-74: 37 mm).
    pub ring_radius_mm: f64,
    /// Uniform ambient light, as a fraction of full scale on a white surface.
    pub ambient: f64,
    /// Diffuse reflectance (albedo, 0–1) of the frame's machined metal.
    pub frame_albedo: f64,
    /// Albedo of the pallet.
    pub pallet_albedo: f64,
    /// Albedo of the belt and the background.
    pub belt_albedo: f64,
    /// The frame's colour for colour cameras: red, green, blue albedo (0–1 each); grey
    /// (`frame_albedo` in every channel) when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frame_rgb: Option<[f64; 3]>,
    /// The pallet's colour; grey (`pallet_albedo`) when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pallet_rgb: Option<[f64; 3]>,
    /// The belt's colour; grey (`belt_albedo`) when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub belt_rgb: Option<[f64; 3]>,
}

impl Default for Light {
    fn default() -> Self {
        Light { ring_intensity: 1.0, ring_radius_mm: 37.0, ambient: 0.05, frame_albedo: 0.8, pallet_albedo: 0.3, belt_albedo: 0.12, frame_rgb: None, pallet_rgb: None, belt_rgb: None }
    }
}

impl Light {
    /// The frame's red, green, blue albedo (`frame_rgb`, else grey).
    pub fn frame_color(&self) -> [f64; 3] {
        self.frame_rgb.unwrap_or([self.frame_albedo; 3])
    }

    /// The pallet's red, green, blue albedo (`pallet_rgb`, else grey).
    pub fn pallet_color(&self) -> [f64; 3] {
        self.pallet_rgb.unwrap_or([self.pallet_albedo; 3])
    }

    /// The belt's red, green, blue albedo (`belt_rgb`, else grey).
    pub fn belt_color(&self) -> [f64; 3] {
        self.belt_rgb.unwrap_or([self.belt_albedo; 3])
    }
}

/// Renderer quality settings.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderSettings {
    /// MSAA samples per pixel: 1 or 4. With 1 sample and no supersampling (the default), the
    /// renderer anti-aliases the meshes' feature edges analytically (exact area coverage).
    pub msaa: u32,
    /// Supersampling factor per axis (1 = none): the frame is rendered this many times larger
    /// and box-filtered down.
    pub supersample: u32,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings { msaa: 1, supersample: 1 }
    }
}

/// Stations of the cell, in the cell frame (x along the conveyor, z up, mm).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Layout {
    /// The loading station: where the stopper holds a pallet (pallet centre, x/y).
    pub loading_station_mm: [f64; 2],
    /// The place station P3 (assembly fixture centre, x/y).
    pub place_station_mm: [f64; 2],
    /// The unloading (discharge) station downstream on the belt, where the emptied pallet is
    /// stopped, sensed and clamped (pallet centre, x/y).
    pub unloading_station_mm: [f64; 2],
    /// Height of the conveyor's belt surface above the cell floor.
    pub belt_height_mm: f64,
    /// Height of the place fixture's surface.
    pub fixture_height_mm: f64,
    /// The place fixture's angle about z, degrees counter-clockwise from the conveyor's pallets
    /// (seed 000 eq. 18 turns the frame by 90° between P1 and P3).
    pub place_yaw_deg: f64,
}

impl Default for Layout {
    fn default() -> Self {
        Layout {
            loading_station_mm: [600.0, 0.0],
            place_station_mm: [600.0, 500.0],
            unloading_station_mm: [1000.0, 0.0],
            belt_height_mm: 0.0,
            fixture_height_mm: 0.0,
            place_yaw_deg: 0.0,
        }
    }
}

/// The conveyor belt.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Conveyor {
    /// Belt surface speed, mm/s (0–100).
    pub speed_mm_s: f64,
    /// Direction of travel in the cell's x/y plane, degrees from +x.
    pub direction_deg: f64,
    /// Belt width, mm.
    pub width_mm: f64,
    /// Belt length, mm.
    pub length_mm: f64,
    /// The belt encoder's resolution: belt travel per count, mm.
    pub encoder_mm_per_count: f64,
}

impl Default for Conveyor {
    fn default() -> Self {
        Conveyor { speed_mm_s: 40.0, direction_deg: 0.0, width_mm: 200.0, length_mm: 1600.0, encoder_mm_per_count: 0.01 }
    }
}

/// The in-process pallet: a carrier with a shallow pocket.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pallet {
    /// Outer `[length, width, height]`, mm.
    pub size_mm: [f64; 3],
    /// Pocket `[length, width]`, mm (frame size plus play).
    pub pocket_mm: [f64; 2],
    /// Pocket depth, mm.
    pub pocket_depth_mm: f64,
    /// Pallet mass, kg.
    pub mass_kg: f64,
}

impl Default for Pallet {
    fn default() -> Self {
        Pallet { size_mm: [190.0, 120.0, 12.0], pocket_mm: [160.0, 92.0], pocket_depth_mm: 1.0, mass_kg: 0.4 }
    }
}

/// The 4-axis right-angle gantry (seed 000 Section 3.2).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Gantry {
    /// X travel `[min, max]`, mm.
    pub travel_x_mm: [f64; 2],
    /// Y travel, mm.
    pub travel_y_mm: [f64; 2],
    /// Z travel, mm (0 at the top; the head descends with z).
    pub travel_z_mm: [f64; 2],
    /// R travel, degrees.
    pub travel_r_deg: [f64; 2],
    /// Linear speed limit per axis, mm/s.
    pub max_speed_mm_s: f64,
    /// Linear acceleration limit per axis, mm/s².
    pub max_accel_mm_s2: f64,
    /// Rotary speed limit, deg/s.
    pub max_speed_deg_s: f64,
    /// Rotary acceleration limit, deg/s².
    pub max_accel_deg_s2: f64,
    /// Repeatability, ± mm (seed 000: ±0.1 mm).
    pub repeatability_mm: f64,
    /// Where the online camera takes its picture of a pallet at the loading station: TCP x/y, mm.
    pub photo_position_mm: [f64; 2],
    /// Height of the nozzle tips above the cell floor with the Z axis at 0 (its top), mm; the tips
    /// are at `z_zero_height_mm - z` for a Z-axis position `z`.
    pub z_zero_height_mm: f64,
}

impl Default for Gantry {
    fn default() -> Self {
        Gantry {
            travel_x_mm: [0.0, 1200.0],
            travel_y_mm: [-1200.0, 1500.0],
            travel_z_mm: [0.0, 200.0],
            travel_r_deg: [-180.0, 180.0],
            max_speed_mm_s: 1000.0,
            max_accel_mm_s2: 5000.0,
            max_speed_deg_s: 360.0,
            max_accel_deg_s2: 1800.0,
            repeatability_mm: 0.1,
            photo_position_mm: [600.0, -60.0],
            z_zero_height_mm: 190.0,
        }
    }
}

/// The suction head: four equal circular nozzles in a square.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Suction {
    /// Distance between adjacent nozzles (the square's side), mm.
    pub pitch_mm: f64,
    /// Nozzle cup radius, mm.
    pub nozzle_radius_mm: f64,
    /// Offset L of the nozzle square's centre from the TCP (seed 000 eqs. 16–17), mm.
    pub tcp_offset_mm: f64,
    /// Vacuum: pressure difference across a sealed cup, kPa.
    pub vacuum_kpa: f64,
    /// The grip holds while the holding force exceeds the required force times this factor.
    pub safety_factor: f64,
    /// Rotation range of the suction cups relative to the R axis, ± degrees (seed 000's failure:
    /// a workpiece rotated beyond it cannot be gripped square).
    pub adjust_range_deg: f64,
    /// The suction head's angle is brought back to its reference (R = 0) before the photo of
    /// every this many loads (seed 000 §4.5: every two); in between, the head stays where the
    /// last place left it and picks at the quarter turn of the grasp angle nearest to it. 1 returns
    /// it for every load; more than 1 needs an online camera that does not turn with R
    /// (`cameras.online.mount = "carriage"`).
    pub adjust_every_loads: u32,
}

impl Default for Suction {
    fn default() -> Self {
        Suction { pitch_mm: 36.0, nozzle_radius_mm: 4.0, tcp_offset_mm: 0.0, vacuum_kpa: 60.0, safety_factor: 2.0, adjust_range_deg: 15.0, adjust_every_loads: 1 }
    }
}

/// The UR5 arm of seed 001 and its tool.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ur5 {
    /// Whether the cell has the arm.
    pub enabled: bool,
    /// Base position in the cell frame, mm.
    pub base_mm: [f64; 3],
    /// Base rotation about z, degrees.
    pub base_yaw_deg: f64,
    /// The true arm's link lengths and offsets (the URDF joint origins) differ from the data
    /// sheet's by a seeded draw within ± this, mm: the pipeline plans with the data sheet.
    pub link_error_mm: f64,
    /// The planner's joint speed limit, deg/s.
    pub joint_speed_deg_s: f64,
    /// The planner's joint acceleration limit, deg/s².
    pub joint_accel_deg_s2: f64,
    /// The planner's tool speed limit, mm/s.
    pub tool_speed_mm_s: f64,
    /// The planner's tool acceleration limit, mm/s².
    pub tool_accel_mm_s2: f64,
    /// The suction cup's lip below tool0 along the tool's axis, mm.
    pub tool_length_mm: f64,
    /// The suction cup's radius, mm.
    pub cup_radius_mm: f64,
}

impl Default for Ur5 {
    fn default() -> Self {
        Ur5 {
            enabled: false,
            base_mm: [1000.0, 350.0, 0.0],
            base_yaw_deg: 180.0,
            link_error_mm: 0.0,
            joint_speed_deg_s: 180.0,
            joint_accel_deg_s2: 360.0,
            tool_speed_mm_s: 600.0,
            tool_accel_mm_s2: 1500.0,
            tool_length_mm: 100.0,
            cup_radius_mm: 8.0,
        }
    }
}

/// How a part type is told from the belt in the colour image.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Segmentation {
    /// A coloured part: HSV thresholds around its hue (seed 001 §2.4.3 (a)).
    Hsv,
    /// A metal part: grey thresholding of bright, unsaturated pixels.
    Grey,
}

/// One type of part on the belt (the frame model at the same place in `frames`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PartType {
    /// Its colour: red, green, blue albedo, 0–1 each.
    pub rgb: [f64; 3],
    /// How it is segmented.
    pub segment: Segmentation,
    /// Centre of its bin in the cell frame (x, y), mm.
    pub bin_mm: [f64; 2],
}

/// The parts riding a UR5 cell's belt: the trials are parts, `consecutive_loads` of them on one
/// belt run in one world.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Parts {
    /// Gap from one part's centre to the next one's along the belt, `[min, max]` mm (uniform).
    pub gap_mm: [f64; 2],
    /// Offset of a part's centre across the belt from its middle, ± mm (uniform).
    pub across_mm: f64,
    /// Yaw of a part on the belt, ± degrees (uniform).
    pub yaw_deg: f64,
    /// Where parts are put on the belt, mm along it from its origin (`layout.loading_station_mm`).
    pub spawn_mm: f64,
    /// A bin's inner `[length, width, height]`, mm.
    pub bin_size_mm: [f64; 3],
    /// The part types, one per entry of `frames`, in the same order.
    pub types: Vec<PartType>,
}

impl Default for Parts {
    fn default() -> Self {
        Parts { gap_mm: [150.0, 250.0], across_mm: 40.0, yaw_deg: 180.0, spawn_mm: -690.0, bin_size_mm: [180.0, 160.0, 60.0], types: Vec::new() }
    }
}

/// How the UR5 follows a part on the moving belt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackingStrategy {
    /// Seed 001 §2.6: a PID chase of the part's position predicted from its detection and the
    /// belt's nominal speed (eqs. 8–14), at `tracking.rate_hz`.
    Pid,
    /// Industrial conveyor tracking: the belt's encoder and the detection give the part's
    /// predicted pose; the arm intercepts it on planned trajectories in the belt's moving frame.
    Conveyor,
}

/// The UR5 cell's tracking loop (seed 001 §2.6).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tracking {
    /// Which strategy.
    pub strategy: TrackingStrategy,
    /// The control loop's rate, Hz (the paper: 100).
    pub rate_hz: f64,
    /// How often the waiting arm takes a picture of the belt, Hz.
    pub detect_hz: f64,
    /// The PID's proportional gains along x, y, z (eq. 14, per control period).
    pub kp: [f64; 3],
    /// The integral gains.
    pub ki: [f64; 3],
    /// The derivative gains.
    pub kd: [f64; 3],
    /// The PID descends once the horizontal error has stayed below this, mm.
    pub match_tolerance_mm: f64,
    /// ... for this long, s.
    pub match_time_s: f64,
    /// Height of the cup above the part's top face while matching the belt, mm.
    pub hover_mm: f64,
    /// How far the cup is pressed onto the part at the grasp, mm.
    pub press_mm: f64,
    /// The reachable window along the belt, `[start, end]` mm from its origin: a part predicted
    /// past the end before it can be grasped is missed.
    pub window_mm: [f64; 2],
    /// Where the waiting camera looks, mm along the belt from its origin.
    pub wait_mm: f64,
    /// The waiting camera's height above the belt, mm.
    pub camera_height_mm: f64,
}

impl Default for Tracking {
    fn default() -> Self {
        Tracking {
            strategy: TrackingStrategy::Conveyor,
            rate_hz: 100.0,
            detect_hz: 4.0,
            kp: [0.1, 0.1, 0.1],
            ki: [0.002, 0.002, 0.002],
            kd: [0.05, 0.05, 0.05],
            match_tolerance_mm: 0.5,
            match_time_s: 0.2,
            hover_mm: 40.0,
            press_mm: 1.0,
            window_mm: [-400.0, 400.0],
            wait_mm: -330.0,
            camera_height_mm: 400.0,
        }
    }
}

/// How the nine-point calibration of the online camera collects its pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NinePointProcedure {
    /// Seed 000 §5.3.2 as printed: nine target placements in the view at the photo position, one
    /// photo and one laser alignment each.
    Paper,
    /// One target laid in the view and aligned to by the laser `laser_alignments` times (readings
    /// averaged); the gantry then carries the camera over a grid of `grid_stations` positions so
    /// that the target's image crosses the whole view, one photo and one encoder reading each.
    CameraGrid,
}

/// The calibrations performed in the twin.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Calibration {
    /// How the nine-point pairs are collected.
    pub nine_point: NinePointProcedure,
    /// [`NinePointProcedure::CameraGrid`]: camera stations across the view (along u, along v).
    pub grid_stations: [u32; 2],
    /// [`NinePointProcedure::CameraGrid`]: laser alignments on the target, each from a fresh
    /// approach; their encoder readings are averaged.
    pub laser_alignments: u32,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration { nine_point: NinePointProcedure::CameraGrid, grid_stations: [21, 15], laser_alignments: 16 }
    }
}

/// Thresholds a run must reach; the run exits 1 otherwise.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Acceptance {
    /// Minimum success rate, 0–1.
    pub min_success_rate: f64,
    /// A placement counts as a success within this error in x and in y, mm.
    pub place_tolerance_mm: f64,
    /// ... and within this angle error, degrees.
    pub place_tolerance_deg: f64,
    /// Maximum place error over the successful trials, mm.
    pub max_place_error_mm: f64,
    /// Maximum angle error over the successful trials, degrees.
    pub max_place_error_deg: f64,
    /// A UR5 cell's largest detection error (detected minus true part centre in the plane, at
    /// the exposure), mm.
    pub max_detection_error_mm: f64,
    /// A UR5 cell's largest tracking error at the grasp (the cup's centre against the part's
    /// grasp point in the plane when the valve opens), mm.
    pub max_tracking_error_mm: f64,
}

impl Default for Acceptance {
    fn default() -> Self {
        Acceptance { min_success_rate: 0.99, place_tolerance_mm: 1.5, place_tolerance_deg: 0.5, max_place_error_mm: 0.5, max_place_error_deg: 0.2, max_detection_error_mm: 0.5, max_tracking_error_mm: 1.0 }
    }
}

/// A validated scenario with its frame models loaded.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file (or `<default>` for the embedded scenario).
    pub source: PathBuf,
    /// The sections as written.
    pub spec: ScenarioFile,
    /// The frame models, in the order of `spec.frames`.
    pub frames: Vec<FrameModel>,
}

impl Scenario {
    /// Read, validate and load a scenario file and the frame models it names.
    pub fn load(path: &Path) -> Result<Scenario, InputError> {
        let text = read_text(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        Self::parse(path, &text, base)
    }

    /// The embedded default scenario, with frame models from the crate's `assets/`.
    pub fn default_embedded() -> Result<Scenario, InputError> {
        Self::parse(Path::new("<default scenario>"), DEFAULT_SCENARIO, Path::new(ASSETS_DIR))
    }

    /// Parse and validate scenario text. Frame paths resolve against `base_dir`; bare names
    /// resolve to `assets/frames/NAME.toml` (next to `base_dir`, or the crate's own assets).
    pub fn parse(path: &Path, text: &str, base_dir: &Path) -> Result<Scenario, InputError> {
        let src = SourceText { path, text };
        let spec: ScenarioFile = src.parse()?;
        validate(&src, &spec)?;
        let mut frames = Vec::with_capacity(spec.frames.len());
        for (i, name) in spec.frames.iter().enumerate() {
            // A frame model that cannot be read is the scenario's mistake: name its line.
            let model = FrameModel::load(&resolve_frame(name, base_dir)).map_err(|e| match e {
                InputError::Io { path, error } => src.invalid(format!("frames[{i}]"), format!("cannot read the frame model {}: {error}", path.display()), "a frame model: a name in assets/frames, or a .toml or .dxf path relative to the scenario"),
                other => other,
            })?;
            frames.push(model);
        }
        Ok(Scenario { source: path.to_path_buf(), spec, frames })
    }
}

/// Where a frame entry of a scenario points.
pub fn resolve_frame(name: &str, base_dir: &Path) -> PathBuf {
    let as_path = Path::new(name);
    if name.ends_with(".toml") || name.ends_with(".dxf") || as_path.components().count() > 1 {
        return base_dir.join(as_path);
    }
    let candidates = [
        base_dir.join("frames").join(format!("{name}.toml")),
        base_dir.join("../assets/frames").join(format!("{name}.toml")),
        Path::new(ASSETS_DIR).join("frames").join(format!("{name}.toml")),
    ];
    candidates.iter().find(|p| p.exists()).cloned().unwrap_or_else(|| candidates[2].clone())
}

fn check_range(src: &SourceText, field: &str, value: f64, lo: f64, hi: f64) -> Result<(), InputError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(src.invalid(field, format!("{value} is out of range"), format!("a number in [{lo}, {hi}]")))
    }
}

fn check_positive(src: &SourceText, field: &str, value: f64) -> Result<(), InputError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(src.invalid(field, format!("{value} is not positive"), "a finite number > 0"))
    }
}

fn check_travel(src: &SourceText, field: &str, t: [f64; 2]) -> Result<(), InputError> {
    if t[0].is_finite() && t[1].is_finite() && t[0] < t[1] {
        Ok(())
    } else {
        Err(src.invalid(field, format!("[{}, {}] is not an interval", t[0], t[1]), "[min, max] with min < max"))
    }
}

fn validate_camera(src: &SourceText, name: &str, c: &CameraSpec) -> Result<(), InputError> {
    let f = |k: &str| format!("cameras.{name}.{k}");
    for (i, &n) in c.resolution_px.iter().enumerate() {
        if !(16..=16384).contains(&n) {
            return Err(src.invalid(f("resolution_px"), format!("{} = {n} pixels", ["width", "height"][i]), "between 16 and 16384 pixels"));
        }
    }
    check_positive(src, &f("pixel_pitch_um"), c.pixel_pitch_um)?;
    check_positive(src, &f("focal_length_mm"), c.focal_length_mm)?;
    check_positive(src, &f("working_distance_mm"), c.working_distance_mm)?;
    check_range(src, &f("noise_sigma"), c.noise_sigma, 0.0, 64.0)?;
    check_range(src, &f("k1"), c.k1, -1.0, 1.0)?;
    check_range(src, &f("k2"), c.k2, -1.0, 1.0)?;
    check_range(src, &f("k3"), c.k3, -1.0, 1.0)?;
    check_range(src, &f("p1"), c.p1, -0.05, 0.05)?;
    check_range(src, &f("p2"), c.p2, -0.05, 0.05)?;
    check_range(src, &f("gain"), c.gain, 0.01, 100.0)?;
    check_range(src, &f("defocus_px"), c.defocus_px, 0.0, 20.0)?;
    if !c.position_mm.iter().chain([&c.yaw_deg]).all(|v| v.is_finite()) {
        return Err(src.invalid(f("position_mm"), "a coordinate is not finite", "finite numbers"));
    }
    Ok(())
}

fn validate_rgbd(src: &SourceText, c: &RgbdSpec) -> Result<(), InputError> {
    let f = |k: &str| format!("cameras.rgbd.{k}");
    for (key, res) in [("ir_resolution_px", c.ir_resolution_px), ("color_resolution_px", c.color_resolution_px)] {
        for (i, &n) in res.iter().enumerate() {
            if !(16..=4096).contains(&n) {
                return Err(src.invalid(format!("{}[{i}]", f(key)), format!("{} = {n} pixels", ["width", "height"][i]), "between 16 and 4096 pixels"));
            }
        }
    }
    check_range(src, &f("ir_hfov_deg"), c.ir_hfov_deg, 1.0, 150.0)?;
    check_range(src, &f("color_hfov_deg"), c.color_hfov_deg, 1.0, 150.0)?;
    check_range(src, &f("baseline_mm"), c.baseline_mm, 1.0, 1000.0)?;
    check_range(src, &f("ir_noise_sigma"), c.ir_noise_sigma, 0.0, 64.0)?;
    check_range(src, &f("color_noise_sigma"), c.color_noise_sigma, 0.0, 64.0)?;
    check_range(src, &f("ir_gain"), c.ir_gain, 0.01, 100.0)?;
    check_range(src, &f("color_gain"), c.color_gain, 0.01, 100.0)?;
    check_range(src, &f("ir_ambient"), c.ir_ambient, 0.0, 10.0)?;
    for (i, v) in c.projector_fov_deg.iter().enumerate() {
        check_range(src, &format!("{}[{i}]", f("projector_fov_deg")), *v, 1.0, 150.0)?;
    }
    if !(1..=1_000_000).contains(&c.projector_dots) {
        return Err(src.invalid(f("projector_dots"), format!("{} dots", c.projector_dots), "between 1 and 1000000"));
    }
    check_range(src, &f("projector_intensity"), c.projector_intensity, 0.0, 100.0)?;
    check_positive(src, &f("working_distance_mm"), c.working_distance_mm)?;
    let [near, far] = c.depth_range_mm;
    if !(near.is_finite() && far.is_finite() && near > 0.0 && near < far) {
        return Err(src.invalid(f("depth_range_mm"), format!("[{near}, {far}] is not a range"), "[near, far] with 0 < near < far"));
    }
    for (key, v) in [("color_position_mm", c.color_position_mm), ("projector_position_mm", c.projector_position_mm), ("mount_mm", c.mount_mm), ("mount_rpy_deg", c.mount_rpy_deg)] {
        if !v.iter().all(|x| x.is_finite()) {
            return Err(src.invalid(f(key), "a coordinate is not finite", "finite numbers"));
        }
    }
    Ok(())
}

fn validate(src: &SourceText, s: &ScenarioFile) -> Result<(), InputError> {
    if s.name.trim().is_empty() {
        return Err(src.invalid("name", "the name is empty", "a short scenario name"));
    }
    if s.frames.is_empty() {
        return Err(src.invalid("frames", "no frame model is named", "at least one frame model"));
    }
    if s.cell == CellKind::Gantry && !(1..=64).contains(&s.consecutive_loads) {
        return Err(src.invalid("consecutive_loads", format!("{} loads", s.consecutive_loads), "an integer from 1 to 64"));
    }
    if s.trials == 0 || s.trials > 10_000_000 {
        return Err(src.invalid("trials", format!("{} trials", s.trials), "between 1 and 10000000"));
    }
    let p = &s.placement;
    check_range(src, "placement.offset_mm", p.offset_mm, 0.0, 100.0)?;
    check_range(src, "placement.angle_deg", p.angle_deg, 0.0, 180.0)?;
    check_range(src, "placement.misplaced_fraction", p.misplaced_fraction, 0.0, 1.0)?;
    check_range(src, "placement.misplaced_offset_mm", p.misplaced_offset_mm, 0.0, 100.0)?;
    check_range(src, "placement.misplaced_angle_deg", p.misplaced_angle_deg, 0.0, 180.0)?;
    check_range(src, "placement.turned_fraction", p.turned_fraction, 0.0, 1.0)?;
    validate_camera(src, "offline", &s.cameras.offline)?;
    validate_camera(src, "online", &s.cameras.online)?;
    validate_rgbd(src, &s.cameras.rgbd)?;
    let l = &s.light;
    check_range(src, "light.ring_intensity", l.ring_intensity, 0.0, 100.0)?;
    check_range(src, "light.ring_radius_mm", l.ring_radius_mm, 0.0, 1000.0)?;
    check_range(src, "light.ambient", l.ambient, 0.0, 10.0)?;
    check_range(src, "light.frame_albedo", l.frame_albedo, 0.0, 1.0)?;
    check_range(src, "light.pallet_albedo", l.pallet_albedo, 0.0, 1.0)?;
    check_range(src, "light.belt_albedo", l.belt_albedo, 0.0, 1.0)?;
    for (key, rgb) in [("light.frame_rgb", l.frame_rgb), ("light.pallet_rgb", l.pallet_rgb), ("light.belt_rgb", l.belt_rgb)] {
        for (i, v) in rgb.iter().flatten().enumerate() {
            check_range(src, &format!("{key}[{i}]"), *v, 0.0, 1.0)?;
        }
    }
    if ![1, 4].contains(&s.render.msaa) {
        return Err(src.invalid("render.msaa", format!("{} samples", s.render.msaa), "1 or 4"));
    }
    if !(1..=4).contains(&s.render.supersample) {
        return Err(src.invalid("render.supersample", format!("{}", s.render.supersample), "1, 2, 3 or 4"));
    }
    check_range(src, "conveyor.speed_mm_s", s.conveyor.speed_mm_s, 0.0, 500.0)?;
    check_range(src, "conveyor.direction_deg", s.conveyor.direction_deg, -360.0, 360.0)?;
    check_positive(src, "conveyor.width_mm", s.conveyor.width_mm)?;
    check_positive(src, "conveyor.length_mm", s.conveyor.length_mm)?;
    check_range(src, "conveyor.encoder_mm_per_count", s.conveyor.encoder_mm_per_count, 1e-4, 10.0)?;
    for (i, v) in s.pallet.size_mm.iter().enumerate() {
        check_positive(src, &format!("pallet.size_mm[{i}]"), *v)?;
    }
    for (i, v) in s.pallet.pocket_mm.iter().enumerate() {
        check_positive(src, &format!("pallet.pocket_mm[{i}]"), *v)?;
        if *v >= s.pallet.size_mm[i] {
            return Err(src.invalid(format!("pallet.pocket_mm[{i}]"), "the pocket is not smaller than the pallet", format!("less than pallet.size_mm[{i}] = {}", s.pallet.size_mm[i])));
        }
    }
    check_range(src, "pallet.pocket_depth_mm", s.pallet.pocket_depth_mm, 0.0, s.pallet.size_mm[2])?;
    check_positive(src, "pallet.mass_kg", s.pallet.mass_kg)?;
    let g = &s.gantry;
    check_travel(src, "gantry.travel_x_mm", g.travel_x_mm)?;
    check_travel(src, "gantry.travel_y_mm", g.travel_y_mm)?;
    check_travel(src, "gantry.travel_z_mm", g.travel_z_mm)?;
    check_travel(src, "gantry.travel_r_deg", g.travel_r_deg)?;
    check_positive(src, "gantry.max_speed_mm_s", g.max_speed_mm_s)?;
    check_positive(src, "gantry.max_accel_mm_s2", g.max_accel_mm_s2)?;
    check_positive(src, "gantry.max_speed_deg_s", g.max_speed_deg_s)?;
    check_positive(src, "gantry.max_accel_deg_s2", g.max_accel_deg_s2)?;
    check_range(src, "gantry.repeatability_mm", g.repeatability_mm, 0.0, 10.0)?;
    check_range(src, "gantry.z_zero_height_mm", g.z_zero_height_mm, -10_000.0, 10_000.0)?;
    for (field, v) in [("layout.loading_station_mm", s.layout.loading_station_mm), ("layout.place_station_mm", s.layout.place_station_mm), ("layout.unloading_station_mm", s.layout.unloading_station_mm)] {
        if !v.iter().all(|c| c.is_finite()) {
            return Err(src.invalid(field, "a coordinate is not finite", "finite numbers"));
        }
    }
    check_range(src, "layout.place_yaw_deg", s.layout.place_yaw_deg, -180.0, 180.0)?;
    let u = &s.suction;
    check_positive(src, "suction.pitch_mm", u.pitch_mm)?;
    check_positive(src, "suction.nozzle_radius_mm", u.nozzle_radius_mm)?;
    if 2.0 * u.nozzle_radius_mm >= u.pitch_mm {
        return Err(src.invalid("suction.nozzle_radius_mm", "neighbouring nozzles overlap", format!("less than half the pitch ({} mm)", u.pitch_mm / 2.0)));
    }
    check_range(src, "suction.tcp_offset_mm", u.tcp_offset_mm, -1000.0, 1000.0)?;
    check_range(src, "suction.vacuum_kpa", u.vacuum_kpa, 0.0, 101.325)?;
    check_range(src, "suction.safety_factor", u.safety_factor, 1.0, 100.0)?;
    check_range(src, "suction.adjust_range_deg", u.adjust_range_deg, 0.0, 180.0)?;
    if !(1..=8).contains(&u.adjust_every_loads) {
        return Err(src.invalid("suction.adjust_every_loads", format!("{} loads", u.adjust_every_loads), "an integer from 1 to 8"));
    }
    if u.adjust_every_loads > 1 && s.cameras.online.mount == Mount::Tool {
        return Err(src.invalid(
            "suction.adjust_every_loads",
            "the online camera turns with R (cameras.online.mount = \"tool\"), so the head must return to R = 0 for every photo",
            "1, or an online camera on the Z carriage (mount = \"carriage\")",
        ));
    }
    let c = &s.calibration;
    for (i, n) in c.grid_stations.iter().enumerate() {
        if !(2..=100).contains(n) {
            return Err(src.invalid(format!("calibration.grid_stations[{i}]"), format!("{n} stations"), "between 2 and 100"));
        }
    }
    if !(1..=1000).contains(&c.laser_alignments) {
        return Err(src.invalid("calibration.laser_alignments", format!("{} alignments", c.laser_alignments), "between 1 and 1000"));
    }
    if s.cell == CellKind::Ur5 {
        validate_ur5_cell(src, s)?;
    }
    let a = &s.acceptance;
    check_range(src, "acceptance.min_success_rate", a.min_success_rate, 0.0, 1.0)?;
    check_positive(src, "acceptance.place_tolerance_mm", a.place_tolerance_mm)?;
    check_positive(src, "acceptance.place_tolerance_deg", a.place_tolerance_deg)?;
    check_positive(src, "acceptance.max_place_error_mm", a.max_place_error_mm)?;
    check_positive(src, "acceptance.max_place_error_deg", a.max_place_error_deg)?;
    check_positive(src, "acceptance.max_detection_error_mm", a.max_detection_error_mm)?;
    check_positive(src, "acceptance.max_tracking_error_mm", a.max_tracking_error_mm)?;
    Ok(())
}

/// The keys of a UR5 cell: the arm and its tool, the parts and their bins, the tracking loop.
fn validate_ur5_cell(src: &SourceText, s: &ScenarioFile) -> Result<(), InputError> {
    if !s.ur5.enabled {
        return Err(src.invalid("ur5.enabled", "a UR5 cell without its arm", "true for cell = \"ur5\""));
    }
    if !(1..=100_000).contains(&s.consecutive_loads) {
        return Err(src.invalid("consecutive_loads", format!("{} parts", s.consecutive_loads), "an integer from 1 to 100000 (parts on one belt run)"));
    }
    let u = &s.ur5;
    if !u.base_mm.iter().chain([&u.base_yaw_deg]).all(|v| v.is_finite()) {
        return Err(src.invalid("ur5.base_mm", "a coordinate is not finite", "finite numbers"));
    }
    check_range(src, "ur5.link_error_mm", u.link_error_mm, 0.0, 10.0)?;
    check_range(src, "ur5.joint_speed_deg_s", u.joint_speed_deg_s, 1.0, 180.0)?;
    check_range(src, "ur5.joint_accel_deg_s2", u.joint_accel_deg_s2, 1.0, 5000.0)?;
    check_range(src, "ur5.tool_speed_mm_s", u.tool_speed_mm_s, 1.0, 1000.0)?;
    check_range(src, "ur5.tool_accel_mm_s2", u.tool_accel_mm_s2, 1.0, 20_000.0)?;
    check_range(src, "ur5.tool_length_mm", u.tool_length_mm, 20.0, 400.0)?;
    check_range(src, "ur5.cup_radius_mm", u.cup_radius_mm, 1.0, 50.0)?;
    let p = &s.parts;
    if p.types.len() != s.frames.len() {
        return Err(src.invalid("parts.types", format!("{} part types for {} frame models", p.types.len(), s.frames.len()), "one [[parts.types]] entry per entry of `frames`, in the same order"));
    }
    check_travel(src, "parts.gap_mm", p.gap_mm)?;
    check_positive(src, "parts.gap_mm", p.gap_mm[0])?;
    check_range(src, "parts.across_mm", p.across_mm, 0.0, s.conveyor.width_mm / 2.0)?;
    check_range(src, "parts.yaw_deg", p.yaw_deg, 0.0, 180.0)?;
    check_range(src, "parts.spawn_mm", p.spawn_mm, -s.conveyor.length_mm / 2.0, s.conveyor.length_mm / 2.0)?;
    for (i, v) in p.bin_size_mm.iter().enumerate() {
        check_range(src, &format!("parts.bin_size_mm[{i}]"), *v, 10.0, 2000.0)?;
    }
    for (k, t) in p.types.iter().enumerate() {
        for (c, v) in ["red", "green", "blue"].iter().zip(t.rgb) {
            check_range(src, &format!("parts.types[{k}].rgb ({c})"), v, 0.0, 1.0)?;
        }
        if !t.bin_mm.iter().all(|v| v.is_finite()) {
            return Err(src.invalid(format!("parts.types[{k}].bin_mm"), "a coordinate is not finite", "finite numbers"));
        }
    }
    let t = &s.tracking;
    check_range(src, "tracking.rate_hz", t.rate_hz, 10.0, 1000.0)?;
    check_range(src, "tracking.detect_hz", t.detect_hz, 0.1, 60.0)?;
    for (key, gains, hi) in [("tracking.kp", t.kp, 1.0), ("tracking.ki", t.ki, 1.0), ("tracking.kd", t.kd, 1.0)] {
        for (axis, g) in ["x", "y", "z"].iter().zip(gains) {
            check_range(src, &format!("{key} ({axis})"), g, 0.0, hi)?;
        }
    }
    check_positive(src, "tracking.match_tolerance_mm", t.match_tolerance_mm)?;
    check_range(src, "tracking.match_time_s", t.match_time_s, 0.0, 10.0)?;
    check_range(src, "tracking.hover_mm", t.hover_mm, 5.0, 500.0)?;
    check_range(src, "tracking.press_mm", t.press_mm, 0.0, 3.0)?;
    check_travel(src, "tracking.window_mm", t.window_mm)?;
    check_range(src, "tracking.wait_mm", t.wait_mm, -s.conveyor.length_mm / 2.0, s.conveyor.length_mm / 2.0)?;
    check_range(src, "tracking.camera_height_mm", t.camera_height_mm, 100.0, 2000.0)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_default_and_shipped_frames_load() {
        let s = Scenario::default_embedded().unwrap();
        assert_eq!(s.frames.len(), 1);
        assert!((s.spec.cameras.offline.mm_per_px() - 0.08436).abs() < 1e-5);
        assert!((s.spec.cameras.online.mm_per_px() - 0.245).abs() < 1e-4);
        for name in ["frame-a", "frame-b", "frame-c", "frame-d"] {
            let m = FrameModel::load(&resolve_frame(name, Path::new(ASSETS_DIR))).unwrap();
            assert!(m.mass_kg() > 0.005 && m.mass_kg() < 0.05, "{name}: {} kg", m.mass_kg());
        }
    }

    #[test]
    fn body_colours_default_to_their_grey_albedo_and_a_bad_one_names_its_line() {
        let s = Scenario::default_embedded().unwrap();
        let l = &s.spec.light;
        assert_eq!((l.frame_color(), l.pallet_color(), l.belt_color()), ([0.8; 3], [0.3; 3], [0.12; 3]));
        let text = format!("{DEFAULT_SCENARIO}\n[light]\nframe_rgb = [0.9, 0.1, 0.05]\n");
        let s = Scenario::parse(Path::new("s.toml"), &text, Path::new(ASSETS_DIR)).unwrap();
        assert_eq!((s.spec.light.frame_color(), s.spec.light.belt_color()), ([0.9, 0.1, 0.05], [0.12; 3]));
        let bad = format!("{DEFAULT_SCENARIO}\n[light]\nbelt_rgb = [0.1, 1.5, 0.1]\n");
        let e = Scenario::parse(Path::new("s.toml"), &bad, Path::new(ASSETS_DIR)).unwrap_err().to_string();
        let line = bad.lines().position(|l| l.starts_with("belt_rgb")).unwrap() + 1;
        assert!(e.starts_with(&format!("s.toml:{line}")) && e.contains("light.belt_rgb[1]") && e.contains("[0, 1]"), "{e}");
    }

    #[test]
    fn the_rgbd_camera_defaults_to_a_d435i_and_a_bad_key_names_its_line() {
        let s = Scenario::default_embedded().unwrap();
        let c = &s.spec.cameras.rgbd;
        assert_eq!((c.ir_resolution_px, c.baseline_mm, c.color_resolution_px), ([848, 480], 50.0, [640, 480]));
        let text = format!("{DEFAULT_SCENARIO}\n[cameras.rgbd]\nbaseline_mm = 55.0\nprojector = false\n");
        let s = Scenario::parse(Path::new("s.toml"), &text, Path::new(ASSETS_DIR)).unwrap();
        assert!(s.spec.cameras.rgbd.baseline_mm == 55.0 && !s.spec.cameras.rgbd.projector);
        let bad = format!("{DEFAULT_SCENARIO}\n[cameras.rgbd]\ndepth_range_mm = [900.0, 300.0]\n");
        let e = Scenario::parse(Path::new("s.toml"), &bad, Path::new(ASSETS_DIR)).unwrap_err().to_string();
        let line = bad.lines().position(|l| l.starts_with("depth_range_mm")).unwrap() + 1;
        assert!(e.starts_with(&format!("s.toml:{line}")) && e.contains("cameras.rgbd.depth_range_mm") && e.contains("near < far"), "{e}");
    }

    #[test]
    fn an_unknown_key_is_an_error_with_its_line() {
        let text = DEFAULT_SCENARIO.replace("noise_sigma = 3.0\n\n[cameras.online]", "noise_sigmaa = 3.0\n\n[cameras.online]");
        let e = Scenario::parse(Path::new("s.toml"), &text, Path::new(ASSETS_DIR)).unwrap_err().to_string();
        assert!(e.contains("noise_sigmaa") && e.starts_with("s.toml:"), "{e}");
    }
}
