//! The scenario's camera views: the offline camera over a frame lying on its dark stand, and the
//! online camera at the gantry's photo position over a pallet at the loading station.

use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::{Camera, Frame, Instance, Intrinsics, Mesh, MeshId, RenderError, Renderer, RingLight, Scene, Sensor};
use crate::scenario::{CameraSpec, FrameModel, Scenario, ScenarioFile};

/// Size of the offline camera's stand, m (it fills the offline field of view, 219 × 164 mm).
const STAND_SIZE_M: [f64; 3] = [0.4, 0.3, 0.02];
/// Thickness of the belt's box under its surface, m.
const BELT_THICKNESS_M: f64 = 0.01;
/// Play of the frame's pose on the offline stand: ± offset (m) and ± angle (rad).
const OFFLINE_PLAY: (f64, f64) = (1e-3, 2f64 * std::f64::consts::PI / 180.0);

/// The meshes of a scenario's cell, uploaded once to a renderer.
#[derive(Debug, Clone, PartialEq)]
pub struct CellMeshes {
    /// One solid per frame model, in the scenario's order.
    pub frames: Vec<MeshId>,
    /// The in-process pallet with its pocket (origin at its bottom centre).
    pub pallet: MeshId,
    /// The belt's box (origin at its bottom centre; top face is the belt surface).
    pub belt: MeshId,
    /// The offline camera's dark stand (origin at its bottom centre).
    pub stand: MeshId,
}

impl CellMeshes {
    /// Build and upload the scenario's meshes.
    pub fn upload(renderer: &Renderer, scenario: &Scenario) -> Result<CellMeshes, RenderError> {
        let frames = scenario.frames.iter().map(|m| renderer.upload(&Mesh::frame(m)?)).collect::<Result<_, _>>()?;
        let conveyor = &scenario.spec.conveyor;
        Ok(CellMeshes {
            frames,
            pallet: renderer.upload(&Mesh::pallet(&scenario.spec.pallet)?)?,
            belt: renderer.upload(&Mesh::cuboid([conveyor.length_mm * 1e-3, conveyor.width_mm * 1e-3, BELT_THICKNESS_M])?)?,
            stand: renderer.upload(&Mesh::cuboid(STAND_SIZE_M)?)?,
        })
    }

    /// Every mesh id, frames first.
    pub fn ids(&self) -> impl Iterator<Item = MeshId> + '_ {
        self.frames.iter().copied().chain([self.pallet, self.belt, self.stand])
    }
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::new(Vector3::new(x, y, z), Vector3::z() * yaw)
}

fn belt_height_m(spec: &ScenarioFile) -> f64 {
    spec.layout.belt_height_mm * 1e-3
}

/// Height of the pallet pocket's floor in the cell frame, m.
fn pocket_floor_m(spec: &ScenarioFile) -> f64 {
    belt_height_m(spec) + (spec.pallet.size_mm[2] - spec.pallet.pocket_depth_mm) * 1e-3
}

fn camera_over(spec: &CameraSpec, xy_m: [f64; 2], target_z_m: f64) -> Camera {
    let center = Vector3::new(xy_m[0], xy_m[1], target_z_m + spec.working_distance_mm * 1e-3);
    Camera::looking_down(Intrinsics::from_spec(spec), center, spec.yaw_deg.to_radians())
}

/// The offline camera as mounted: over its stand (top at the belt height), at its working
/// distance from the top face of a frame `thickness_m` thick lying on the stand.
pub fn offline_camera(spec: &ScenarioFile, thickness_m: f64) -> Camera {
    let c = &spec.cameras.offline;
    camera_over(c, [c.position_mm[0] * 1e-3, c.position_mm[1] * 1e-3], belt_height_m(spec) + thickness_m)
}

/// The online camera with the gantry's TCP at its photo position (R axis at 0), at its working
/// distance from the top face of a frame `thickness_m` thick in the pocket of a pallet.
pub fn online_camera(spec: &ScenarioFile, thickness_m: f64) -> Camera {
    let c = &spec.cameras.online;
    let tcp = spec.gantry.photo_position_mm;
    let xy = [(tcp[0] + c.position_mm[0]) * 1e-3, (tcp[1] + c.position_mm[1]) * 1e-3];
    camera_over(c, xy, pocket_floor_m(spec) + thickness_m)
}

/// A frame pose in the pallet's pocket (pallet frame): a rotation within the placement play,
/// shrunk until the rotated frame fits the pocket, and an offset within what play remains.
fn pocket_pose(spec: &ScenarioFile, model: &FrameModel, rng: &mut ChaCha8Rng) -> (f64, f64, f64) {
    let (lo, hi) = model.outline.bounding_box();
    let half = [(hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0];
    let pocket = spec.pallet.pocket_mm.map(|v| v * 0.5e-3);
    let mut angle = spec.placement.angle_deg.to_radians() * rng.random_range(-1.0..=1.0);
    let play = |a: f64| {
        let (s, c) = (a.sin().abs(), a.cos().abs());
        [pocket[0] - (half[0] * c + half[1] * s), pocket[1] - (half[0] * s + half[1] * c)]
    };
    for _ in 0..16 {
        if play(angle).iter().all(|&p| p >= 0.0) {
            break;
        }
        angle /= 2.0;
    }
    let max_offset = spec.placement.offset_mm * 1e-3;
    let [px, py] = play(angle).map(|p| p.clamp(0.0, max_offset));
    (rng.random_range(-1.0..=1.0) * px, rng.random_range(-1.0..=1.0) * py, angle)
}

/// Render the scenario's camera views of its first frame model, seeded: `"offline"`, the frame
/// lying on the offline stand (centred under the camera at a small random offset), and
/// `"online"`, a pallet at the loading station with the frame in its pocket, seen from the
/// gantry's photo position. Each view passes through its camera's sensor model.
pub fn cell_views(scenario: &Scenario, renderer: &Renderer, meshes: &CellMeshes, seed: u64) -> Result<Vec<(String, Frame)>, RenderError> {
    let spec = &scenario.spec;
    let (Some(model), Some(&frame_mesh)) = (scenario.frames.first(), meshes.frames.first()) else {
        return Err(RenderError::InvalidMesh { name: "frame".into(), problem: "the scenario has no frame model".into() });
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let light = &spec.light;
    let belt_z = belt_height_m(spec);
    let t = model.thickness_m;

    let offline = offline_camera(spec, t);
    let centre = offline.pose_world_from_camera.translation.vector;
    let (dx, dy, da) = (
        rng.random_range(-1.0..=1.0) * OFFLINE_PLAY.0,
        rng.random_range(-1.0..=1.0) * OFFLINE_PLAY.0,
        rng.random_range(-1.0..=1.0) * OFFLINE_PLAY.1,
    );
    let offline_scene = Scene {
        instances: vec![
            Instance { mesh: meshes.stand, pose_world_from_model: pose(centre.x, centre.y, belt_z - STAND_SIZE_M[2], 0.0), albedo: light.belt_albedo },
            Instance { mesh: frame_mesh, pose_world_from_model: pose(centre.x + dx, centre.y + dy, belt_z, da), albedo: light.frame_albedo },
        ],
        light: RingLight::from_spec(light, &spec.cameras.offline),
    };

    let online = online_camera(spec, t);
    let [sx, sy] = spec.layout.loading_station_mm.map(|v| v * 1e-3);
    let belt_yaw = spec.conveyor.direction_deg.to_radians();
    let pallet = pose(sx, sy, belt_z, belt_yaw);
    let (px, py, pa) = pocket_pose(spec, model, &mut rng);
    let online_scene = Scene {
        instances: vec![
            Instance { mesh: meshes.belt, pose_world_from_model: pose(sx, sy, belt_z - BELT_THICKNESS_M, belt_yaw), albedo: light.belt_albedo },
            Instance { mesh: meshes.pallet, pose_world_from_model: pallet, albedo: light.pallet_albedo },
            Instance { mesh: frame_mesh, pose_world_from_model: pallet * pose(px, py, pocket_floor_m(spec) - belt_z, pa), albedo: light.frame_albedo },
        ],
        light: RingLight::from_spec(light, &spec.cameras.online),
    };

    let mut views = Vec::with_capacity(2);
    for (name, scene, camera, camera_spec) in
        [("offline", offline_scene, offline, &spec.cameras.offline), ("online", online_scene, online, &spec.cameras.online)]
    {
        let frame = renderer.render(&scene, &camera, &Sensor::from_spec(camera_spec), false, &mut rng)?;
        views.push((name.to_string(), frame));
    }
    Ok(views)
}
