//! The `render` stage (see ARCHITECTURE.md): the cell as its cameras see it.
//!
//! A headless wgpu [`Renderer`] (a GPU, or Mesa's llvmpipe / lavapipe on a CPU-only machine)
//! draws a [`Scene`] (mesh instances at cell-frame poses, lit by a ring light around the lens)
//! through a pinhole [`Camera`] whose matrix K is exactly the one [`Camera::project`] uses, then
//! a [`Sensor`] model adds lens distortion, defocus and Gaussian noise from the caller's RNG.
//! Monochrome frames ([`Renderer::render`]) shade each instance's grey albedo; colour frames
//! ([`Renderer::render_color`]) shade a [`ColorScene`]'s red, green and blue albedo with the same
//! camera, light and anti-aliasing, and the sensor model runs on each channel.
//!
//! Conventions: cell frame in metres, z up; camera frame OpenCV (x right, y down, z along the
//! optical axis); pixel (0, 0) is the centre of the top-left pixel.
//!
//! Meshes are uploaded once ([`Renderer::upload`]) and freed when done ([`Renderer::release`]);
//! a scene is a plain list of instances, cheap to rebuild every frame. A process that renders many
//! scenarios shares one device per anti-aliasing setting through a [`RendererPool`].

mod camera;
mod gpu;
mod mesh;
mod rgbd;
mod sensor;
mod views;

use nalgebra::Isometry3;

pub use camera::{Camera, Intrinsics};
pub use gpu::{Antialiasing, BACKEND_ENV, DepthImage, Frame, MeshId, Renderer, RendererPool};
pub use mesh::{FEATURE_ANGLE_RAD, MESH_SAGITTA_M, Mesh, Vertex};
pub use rgbd::{DotPattern, Projector, ProjectorAt, RgbdCamera, RgbdFrame};
pub use sensor::Sensor;
pub use views::{CellMeshes, cell_views, offline_camera, online_camera};

use crate::scenario::{CameraSpec, Light};

/// What can go wrong while rendering.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// No adapter (GPU or software rasteriser) was found.
    #[error(
        "no graphics adapter found for backends {backends}: install Mesa's software rasterisers, \
         `apt-get install -y --no-install-recommends libegl1 libegl-mesa0 libgl1-mesa-dri` for GL \
         or `apt-get install -y --no-install-recommends mesa-vulkan-drivers libvulkan1` for Vulkan"
    )]
    NoAdapter {
        /// The backends that were searched.
        backends: String,
    },
    /// `CELLTWIN_BACKEND` names no backend this build has.
    #[error("{BACKEND_ENV}={value:?} is not a backend; expected `gl` or `vulkan`")]
    UnknownBackend {
        /// The variable's value.
        value: String,
    },
    /// The device failed or was lost.
    #[error("graphics device error: {message}")]
    Device {
        /// What wgpu said.
        message: String,
    },
    /// The anti-aliasing setting is not one the renderer supports.
    #[error(
        "anti-aliasing msaa = {msaa}, supersample = {supersample}, analytic edges {analytic_edges}: expected msaa 1 or 4 and \
         supersample 1 to 4, and analytic edges only over msaa 1 and supersample 1"
    )]
    Antialiasing {
        /// MSAA samples asked for.
        msaa: u32,
        /// Supersampling factor asked for.
        supersample: u32,
        /// Whether analytic edge coverage was asked for.
        analytic_edges: bool,
    },
    /// The image size is empty or too large for the device.
    #[error("a {width}×{height} image supersampled {supersample}× exceeds the device's {max}-pixel texture limit (or is empty)")]
    Resolution {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
        /// Supersampling factor.
        supersample: u32,
        /// The device's largest texture side.
        max: u32,
    },
    /// A mesh cannot be built or uploaded.
    #[error("mesh `{name}`: {problem}")]
    InvalidMesh {
        /// Which mesh.
        name: String,
        /// What is wrong.
        problem: String,
    },
    /// A scene instance refers to a mesh this renderer does not have.
    #[error("scene instance {instance} refers to a mesh that was not uploaded to this renderer")]
    UnknownMesh {
        /// Index of the instance in the scene.
        instance: usize,
    },
    /// A scene instance has a non-finite pose or albedo.
    #[error("scene instance {instance} has a non-finite pose or albedo")]
    NonFinite {
        /// Index of the instance in the scene.
        instance: usize,
    },
    /// The camera or the light cannot form an image.
    #[error("cannot render this view: {problem}")]
    BadView {
        /// What is wrong.
        problem: String,
    },
}

/// The ring light around a camera's lens: point lights on a circle around the camera centre in
/// the image plane, shining along the optical axis, plus uniform ambient light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingLight {
    /// Intensity; 1 lights a white diffuse surface facing the lens at `working_distance_m` to
    /// full scale.
    pub intensity: f64,
    /// Ring radius around the optical axis, m.
    pub radius_m: f64,
    /// Ambient light, fraction of full scale on a white surface.
    pub ambient: f64,
    /// Distance at which `intensity` is normalised, m.
    pub working_distance_m: f64,
}

impl RingLight {
    /// The scenario's ring light on a camera, normalised at the camera's working distance.
    pub fn from_spec(light: &Light, camera: &CameraSpec) -> RingLight {
        RingLight {
            intensity: light.ring_intensity,
            radius_m: light.ring_radius_mm * 1e-3,
            ambient: light.ambient,
            working_distance_m: camera.working_distance_mm * 1e-3,
        }
    }
}

/// One drawn object: an uploaded mesh at a cell-frame pose with a diffuse albedo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instance {
    /// The mesh.
    pub mesh: MeshId,
    /// Pose of the mesh's frame in the cell frame.
    pub pose_world_from_model: Isometry3<f64>,
    /// Diffuse reflectance, 0–1.
    pub albedo: f64,
}

/// What one camera frame shows: the instances and the light.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The objects.
    pub instances: Vec<Instance>,
    /// The ring light of the camera taking the picture.
    pub light: RingLight,
}

/// One object as a colour camera sees it: an uploaded mesh at a cell-frame pose with a diffuse
/// albedo per channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ColorInstance {
    /// The mesh.
    pub mesh: MeshId,
    /// Pose of the mesh's frame in the cell frame.
    pub pose_world_from_model: Isometry3<f64>,
    /// Diffuse reflectance of red, green and blue light, 0–1 each.
    pub albedo_rgb: [f64; 3],
    /// Diffuse reflectance in the near infrared (the band of an RGB-D camera's IR imagers and
    /// dot projector), 0–1.
    pub albedo_ir: f64,
}

impl ColorInstance {
    /// A grey object: `instance`'s albedo in every channel and in the infrared.
    pub fn grey(instance: &Instance) -> ColorInstance {
        let a = instance.albedo;
        ColorInstance { mesh: instance.mesh, pose_world_from_model: instance.pose_world_from_model, albedo_rgb: [a; 3], albedo_ir: a }
    }
}

/// What one colour camera frame shows: the instances in colour and the light.
#[derive(Debug, Clone, PartialEq)]
pub struct ColorScene {
    /// The objects.
    pub instances: Vec<ColorInstance>,
    /// The light on the scene (ambient, and a ring around the lens if any).
    pub light: RingLight,
}

impl ColorScene {
    /// The monochrome scene in grey: every instance's albedo in every channel.
    pub fn grey(scene: &Scene) -> ColorScene {
        ColorScene { instances: scene.instances.iter().map(ColorInstance::grey).collect(), light: scene.light }
    }
}
