//! The trial's cameras: render scenes built from the world's visual poses (or from a calibration
//! target's pose) with the shared [`Renderer`], through the scenario's camera and sensor models.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use rand_chacha::ChaCha8Rng;

use super::TrialError;
use crate::render::{Antialiasing, Camera, CellMeshes, Instance, Intrinsics, Mesh, MeshId, Renderer, RendererPool, RingLight, Scene, Sensor, offline_camera, online_camera};
use crate::scenario::{FrameModel, Mount, Scenario};
use crate::world::{VisualPose, VisualTag};

/// Thickness of [`CellMeshes::belt`]'s box below the belt surface, m (as `render::views` builds it).
const BELT_BOX_THICKNESS_M: f64 = 0.01;
/// Thickness of the offline camera's stand, m (as `render::views` builds it).
const STAND_THICKNESS_M: f64 = 0.02;

/// The nine-point calibration target: a 20 mm white square with rounded corners.
const TARGET_MODEL: &str = r#"
name = "nine-point target"
thickness_mm = 1.5
[outline]
kind = "rounded_rect"
length_mm = 20.0
width_mm = 20.0
corner_radius_mm = 2.0
"#;

/// A renderer and the scenario's meshes on it, reused by every trial; the meshes are released
/// when the imaging is dropped (the renderer may serve other scenarios).
#[derive(Debug)]
pub struct Imaging {
    /// The renderer (its own, or one shared through a [`RendererPool`]).
    pub renderer: Arc<Renderer>,
    /// The scenario's meshes.
    pub meshes: CellMeshes,
    /// The nine-point calibration target's mesh.
    pub target: MeshId,
}

impl Imaging {
    /// Start a renderer of its own and upload the scenario's meshes.
    pub fn new(scenario: &Scenario) -> Result<Imaging, TrialError> {
        Imaging::on(Arc::new(Renderer::new(Antialiasing::from_settings(&scenario.spec.render))?), scenario)
    }

    /// Upload the scenario's meshes to `pool`'s renderer for the scenario's anti-aliasing.
    pub fn shared(pool: &RendererPool, scenario: &Scenario) -> Result<Imaging, TrialError> {
        Imaging::on(pool.get(Antialiasing::from_settings(&scenario.spec.render))?, scenario)
    }

    fn on(renderer: Arc<Renderer>, scenario: &Scenario) -> Result<Imaging, TrialError> {
        let target_model = FrameModel::parse(std::path::Path::new("<nine-point target>"), TARGET_MODEL)?;
        let target = renderer.upload(&Mesh::frame(&target_model)?)?;
        let meshes = CellMeshes::upload(&renderer, scenario).inspect_err(|_| renderer.release(target))?;
        Ok(Imaging { renderer, meshes, target })
    }

    /// The render scene of the world's visual bodies, lit by `light`.
    pub fn world_scene(&self, scenario: &Scenario, poses: &[VisualPose], light: RingLight) -> Scene {
        let l = &scenario.spec.light;
        let instances = poses
            .iter()
            .filter_map(|v| match v.tag {
                VisualTag::Belt => Some(Instance { mesh: self.meshes.belt, pose_world_from_model: v.pose * Isometry3::translation(0.0, 0.0, -BELT_BOX_THICKNESS_M), albedo: l.belt_albedo }),
                VisualTag::Pallet(_) => Some(Instance { mesh: self.meshes.pallet, pose_world_from_model: v.pose, albedo: l.pallet_albedo }),
                VisualTag::Frame { model, .. } => self.meshes.frames.get(model).map(|&mesh| Instance { mesh, pose_world_from_model: v.pose, albedo: l.frame_albedo }),
                _ => None,
            })
            .collect();
        Scene { instances, light }
    }

    /// Render `scene` through `camera` with the sensor of the scenario's camera `spec`.
    pub fn shoot(&self, scene: &Scene, camera: &Camera, spec: &crate::scenario::CameraSpec, rng: &mut ChaCha8Rng) -> Result<image::GrayImage, TrialError> {
        Ok(self.renderer.render(scene, camera, &Sensor::from_spec(spec), false, rng)?.image)
    }

    /// The offline camera's photo of a frame of `model` lying on its stand at `pose_on_stand`
    /// (x, y offset from under the camera, m, and yaw, rad).
    pub fn offline_photo(&self, scenario: &Scenario, model: usize, pose_on_stand: (f64, f64, f64), rng: &mut ChaCha8Rng) -> Result<image::GrayImage, TrialError> {
        let spec = &scenario.spec;
        let frame = &scenario.frames[model];
        let camera = offline_camera(spec, frame.thickness_m);
        let c = camera.pose_world_from_camera.translation.vector;
        let belt_z = spec.layout.belt_height_mm * 1e-3;
        let (dx, dy, yaw) = pose_on_stand;
        let scene = Scene {
            instances: vec![
                Instance { mesh: self.meshes.stand, pose_world_from_model: Isometry3::translation(c.x, c.y, belt_z - STAND_THICKNESS_M), albedo: spec.light.belt_albedo },
                Instance { mesh: self.meshes.frames[model], pose_world_from_model: Isometry3::new(Vector3::new(c.x + dx, c.y + dy, belt_z), Vector3::z() * yaw), albedo: spec.light.frame_albedo },
            ],
            light: RingLight::from_spec(&spec.light, &spec.cameras.offline),
        };
        self.shoot(&scene, &camera, &spec.cameras.offline, rng)
    }

    /// The online camera's photo of the nine-point target at `target` (cell frame) over the belt,
    /// with the TCP truly at `tcp`.
    pub fn target_photo(&self, scenario: &Scenario, target: Isometry3<f64>, tcp: &Isometry3<f64>, rng: &mut ChaCha8Rng) -> Result<image::GrayImage, TrialError> {
        let spec = &scenario.spec;
        let belt = Isometry3::translation(spec.layout.loading_station_mm[0] * 1e-3, spec.layout.loading_station_mm[1] * 1e-3, spec.layout.belt_height_mm * 1e-3 - BELT_BOX_THICKNESS_M);
        let scene = Scene {
            instances: vec![
                Instance { mesh: self.meshes.belt, pose_world_from_model: belt, albedo: spec.light.belt_albedo },
                Instance { mesh: self.target, pose_world_from_model: target, albedo: spec.light.frame_albedo },
            ],
            light: RingLight::from_spec(&spec.light, &spec.cameras.online),
        };
        self.shoot(&scene, &tool_camera(scenario, scenario.frames[0].thickness_m, tcp), &spec.cameras.online, rng)
    }
}

impl Drop for Imaging {
    fn drop(&mut self) {
        self.meshes.ids().chain([self.target]).for_each(|id| self.renderer.release(id));
    }
}

/// The online camera as mounted on the head, with the TCP truly at `tcp` (its height set for a
/// frame `thickness_m` thick in a pallet's pocket, as `render::online_camera` has it): on the
/// tool it turns with R, on the Z carriage it does not.
pub fn tool_camera(scenario: &Scenario, thickness_m: f64, tcp: &Isometry3<f64>) -> Camera {
    let spec = &scenario.spec;
    let c = &spec.cameras.online;
    let nominal = online_camera(spec, thickness_m);
    let turn = if c.mount == Mount::Carriage { nalgebra::UnitQuaternion::identity() } else { tcp.rotation };
    let offset = turn * Vector3::new(c.position_mm[0] * 1e-3, c.position_mm[1] * 1e-3, 0.0);
    let centre = Vector3::new(tcp.translation.x + offset.x, tcp.translation.y + offset.y, nominal.pose_world_from_camera.translation.z);
    Camera::looking_down(Intrinsics::from_spec(c), centre, c.yaw_deg.to_radians() + turn.euler_angles().2)
}

/// Project a frame model's outline (at `pose`) into `camera`'s image, px.
pub fn project_outline(camera: &Camera, model: &FrameModel, pose: &Isometry3<f64>) -> Vec<[f64; 2]> {
    model
        .outline
        .to_polygon(1e-4)
        .points
        .iter()
        .filter_map(|p| camera.project(&(pose * Point3::new(p.x, p.y, model.thickness_m))))
        .collect()
}
