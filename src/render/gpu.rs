//! The headless wgpu renderer: one device, its pipelines and the uploaded meshes, reused for every
//! frame; render targets and readback buffers cached per resolution.

use std::borrow::Cow;
use std::sync::{Arc, Mutex, RwLock, mpsc};

use bytemuck::{Pod, Zeroable};
use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use rand::Rng;

use super::camera::Camera;
use super::mesh::{Mesh, Vertex};
use super::sensor::{self, Sensor};
use super::rgbd::{DotPattern, ProjectorAt};
use super::{ColorScene, RenderError, RingLight, Scene};
use crate::scenario::RenderSettings;

/// Near and far clipping distances along the optical axis, m.
const NEAR_M: f64 = 0.01;
const FAR_M: f64 = 100.0;
/// Environment variable that pins the backend: `gl` or `vulkan`.
pub const BACKEND_ENV: &str = "CELLTWIN_BACKEND";

/// The monochrome (and IR) image's render target.
const GREY_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R8Unorm;
/// The colour image's render target (alpha unused).
const RGB_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// The depth map's render target: the f32 bits of z, as GLES cannot render to R32Float.
const DEPTH_COLOR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;

/// A float depth map: z along the optical axis, m; 0 where no surface was hit.
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;

/// One rendered camera frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// The 8-bit monochrome image, after the sensor model.
    pub image: GrayImage,
    /// The depth map of the ideal (undistorted) camera, when it was asked for.
    pub depth: Option<DepthImage>,
}

/// A mesh uploaded to the renderer: a slot of its mesh table and the slot's generation, so that an
/// id released with [`Renderer::release`] never names the mesh uploaded in its place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct MeshId {
    slot: u32,
    generation: u32,
}

/// How edges are anti-aliased: analytically (the default: one sample per pixel, then each feature
/// edge's exact area coverage; see edges.wgsl), or by MSAA samples per pixel and a supersampling
/// factor per axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Antialiasing {
    /// MSAA samples per render pixel: 1 or 4.
    pub msaa: u32,
    /// Supersampling factor per axis, 1–4: the scene is rendered this much larger and
    /// box-filtered down.
    pub supersample: u32,
    /// Analytic area coverage along the meshes' feature edges, over a one-sample render (needs
    /// `msaa` 1 and `supersample` 1).
    pub analytic_edges: bool,
}

impl std::fmt::Display for Antialiasing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.analytic_edges {
            write!(f, "analytic edge coverage")
        } else {
            write!(f, "msaa {} × supersample {}", self.msaa, self.supersample)
        }
    }
}

impl Antialiasing {
    /// The default: one sample per pixel and analytic coverage along feature edges.
    pub const ANALYTIC_EDGES: Antialiasing = Antialiasing { msaa: 1, supersample: 1, analytic_edges: true };

    /// Sample-based anti-aliasing only: `msaa` samples per pixel, `supersample`² render pixels
    /// per output pixel (1 and 1: none at all).
    pub const fn sampled(msaa: u32, supersample: u32) -> Antialiasing {
        Antialiasing { msaa, supersample, analytic_edges: false }
    }

    /// The setting of a scenario's `[render]` section: analytic edges when it asks for one
    /// sample per pixel (`msaa = 1`, `supersample = 1`, the default), else sampling alone.
    pub fn from_settings(settings: &RenderSettings) -> Antialiasing {
        let analytic_edges = settings.msaa == 1 && settings.supersample == 1;
        Antialiasing { msaa: settings.msaa, supersample: settings.supersample, analytic_edges }
    }
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ViewUniform {
    k: [f32; 4],
    viewport: [f32; 4],
    light: [f32; 4],
}

#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct InstanceRaw {
    camera_from_model: [[f32; 4]; 4],
    /// Grey albedo (monochrome and IR) in x; red, green, blue albedo in x, y, z for colour.
    albedo: [f32; 4],
}

/// The uploaded meshes; the slots of released meshes are reused.
#[derive(Default)]
struct MeshTable {
    slots: Vec<MeshSlot>,
    free: Vec<u32>,
}

struct MeshSlot {
    generation: u32,
    mesh: Option<GpuMesh>,
}

impl MeshTable {
    fn insert(&mut self, mesh: GpuMesh) -> MeshId {
        match self.free.pop() {
            Some(slot) => {
                let s = &mut self.slots[slot as usize];
                s.generation += 1;
                s.mesh = Some(mesh);
                MeshId { slot, generation: s.generation }
            }
            None => {
                self.slots.push(MeshSlot { generation: 0, mesh: Some(mesh) });
                MeshId { slot: (self.slots.len() - 1) as u32, generation: 0 }
            }
        }
    }

    fn get(&self, id: MeshId) -> Option<&GpuMesh> {
        self.slots.get(id.slot as usize).filter(|s| s.generation == id.generation).and_then(|s| s.mesh.as_ref())
    }

    fn remove(&mut self, id: MeshId) {
        if let Some(s) = self.slots.get_mut(id.slot as usize).filter(|s| s.generation == id.generation && s.mesh.is_some()) {
            s.mesh = None;
            self.free.push(id.slot);
        }
    }

    fn live(&self) -> usize {
        self.slots.len() - self.free.len()
    }
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    index_count: u32,
    /// The feature edges as quads, six [`EdgeVertex`] each (none when the renderer does not
    /// anti-alias edges analytically).
    edges: Option<(wgpu::Buffer, u32)>,
}

/// One corner of a feature edge's quad: both end points (model-local) and which corner.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct EdgeVertex {
    a: [f32; 3],
    b: [f32; 3],
    corner: f32,
}

/// Render targets, and the buffer they are read back through, for one output resolution and
/// image format.
struct Targets {
    width: u32,
    height: u32,
    format: wgpu::TextureFormat,
    /// The scene is drawn here (supersampled size, MSAA samples).
    scene_view: wgpu::TextureView,
    scene_depth_view: wgpu::TextureView,
    /// The MSAA resolve target (supersampled size), when there is MSAA.
    resolve_view: Option<wgpu::TextureView>,
    /// The supersampling resolve pass's input and target, when supersampling.
    downsample: Option<(wgpu::BindGroup, wgpu::TextureView)>,
    /// The W × H single-sample texture read back.
    output: wgpu::Texture,
    readback: wgpu::Buffer,
    depth: Option<DepthTargets>,
    /// The analytic edge pass: the one-sample render bound as its input, and that render's
    /// texture, copied to `output` before the pass overwrites the edge pixels.
    edges: Option<(wgpu::BindGroup, wgpu::Texture, wgpu::TextureView)>,
}

struct DepthTargets {
    color: wgpu::Texture,
    color_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    readback: wgpu::Buffer,
}

/// What a frame needs on the GPU, used under one lock: the per-frame uniform and instance
/// buffers and the per-resolution targets.
struct FrameResources {
    view_buffer: wgpu::Buffer,
    view_bind_group: wgpu::BindGroup,
    instance_buffer: wgpu::Buffer,
    instance_capacity: usize,
    instance_data: Vec<InstanceRaw>,
    /// The mesh of each instance in `instance_data`.
    instance_meshes: Vec<MeshId>,
    /// Instance indices nearest first (by the camera-frame depth of their origin), so that the
    /// depth test rejects what lies behind before it is shaded.
    draw_order: Vec<usize>,
    targets: Vec<Targets>,
    /// The infrared pass's projector uniform, and the bind group of each dot pattern used so far
    /// (its texture with that uniform).
    projector_buffer: wgpu::Buffer,
    patterns: Vec<(DotPattern, wgpu::BindGroup)>,
}

/// The passes that follow the scene pass for one target format, as the anti-aliasing setting
/// needs them: analytic edges, or the supersampling resolve.
struct PostPasses {
    edges: Option<(wgpu::RenderPipeline, wgpu::BindGroupLayout)>,
    downsample: Option<(wgpu::RenderPipeline, wgpu::BindGroupLayout)>,
}

/// What a frame's pixels are: which scene pass draws them, into which target format.
#[derive(Debug, Clone, Copy)]
enum Shading<'a> {
    /// One grey level (the instances' grey albedo under the ring light).
    Grey,
    /// Red, green, blue (the instances' colour albedo under the ring light).
    Rgb,
    /// One grey level: the instances' (infrared) albedo under ambient light and a dot projector.
    Ir(ProjectorAt<'a>),
}

/// The uniform block of the infrared pass (ir.wgsl's `ProjectorView`).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
struct ProjectorUniform {
    rows: [[f32; 4]; 3],
    centre: [f32; 4],
    k: [f32; 4],
}

/// Bytes per pixel of a readable target format.
fn bytes_per_pixel(format: wgpu::TextureFormat) -> u32 {
    if format == GREY_FORMAT { 1 } else { 4 }
}

/// The channels a pass writes into a target of `format`.
fn write_mask(format: wgpu::TextureFormat) -> wgpu::ColorWrites {
    if format == GREY_FORMAT { wgpu::ColorWrites::RED } else { wgpu::ColorWrites::ALL }
}

/// One drawn instance, whatever the scene type: its mesh, pose and albedo (grey in the first
/// component, or red, green, blue).
struct Drawn<'a> {
    mesh: MeshId,
    pose_world_from_model: &'a nalgebra::Isometry3<f64>,
    albedo: [f64; 3],
}

/// The offscreen renderer. Build it once; upload meshes once; render many frames, from any
/// number of threads (frames are rendered one at a time on the device, the sensor model runs in
/// the caller's thread).
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    adapter: wgpu::AdapterInfo,
    antialiasing: Antialiasing,
    /// The scene passes: grey (monochrome cameras) and colour.
    shade_pipeline: wgpu::RenderPipeline,
    color_pipeline: wgpu::RenderPipeline,
    ir_pipeline: wgpu::RenderPipeline,
    depth_pipeline: wgpu::RenderPipeline,
    /// The infrared pass's group 1: projector uniform, pattern texture, its sampler.
    projector_layout: wgpu::BindGroupLayout,
    pattern_sampler: wgpu::Sampler,
    /// The passes after the scene pass, for grey and for colour targets.
    grey_post: PostPasses,
    rgb_post: PostPasses,
    meshes: RwLock<MeshTable>,
    frame: Mutex<FrameResources>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer").field("adapter", &self.adapter_description()).field("antialiasing", &self.antialiasing).finish()
    }
}

/// The backends to search: the one `CELLTWIN_BACKEND` names, else wgpu's `WGPU_BACKEND`, else all.
fn backends_from_env() -> Result<wgpu::Backends, RenderError> {
    match std::env::var(BACKEND_ENV) {
        Ok(value) => parse_backend(&value),
        Err(_) => Ok(wgpu::Backends::from_env().unwrap_or(wgpu::Backends::VULKAN | wgpu::Backends::GL)),
    }
}

/// The backend a `CELLTWIN_BACKEND` value names.
fn parse_backend(value: &str) -> Result<wgpu::Backends, RenderError> {
    match value.to_ascii_lowercase().as_str() {
        "gl" => Ok(wgpu::Backends::GL),
        "vulkan" => Ok(wgpu::Backends::VULKAN),
        _ => Err(RenderError::UnknownBackend { value: value.to_string() }),
    }
}

/// Rank of an adapter: real GPUs first; among CPU rasterisers, GL (llvmpipe) before Vulkan
/// (lavapipe), the faster of the two on the machines measured (see benches/render.rs).
fn adapter_rank(info: &wgpu::AdapterInfo) -> (u8, u8) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    };
    let backend = if info.backend == wgpu::Backend::Gl { 0 } else { 1 };
    (kind, backend)
}

fn padded_row_bytes(width: u32, bytes_per_pixel: u32) -> u32 {
    let row = width * bytes_per_pixel;
    row.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

impl Renderer {
    /// Open a device on the best adapter present (or the one `CELLTWIN_BACKEND=gl|vulkan`, or
    /// wgpu's `WGPU_BACKEND`, pins) and build the pipelines for `antialiasing`.
    pub fn new(antialiasing: Antialiasing) -> Result<Renderer, RenderError> {
        let Antialiasing { msaa, supersample, analytic_edges } = antialiasing;
        if ![1, 4].contains(&msaa) || !(1..=4).contains(&supersample) || (analytic_edges && (msaa, supersample) != (1, 1)) {
            return Err(RenderError::Antialiasing { msaa, supersample, analytic_edges });
        }
        let backends = backends_from_env()?;
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = backends;
        desc.flags = wgpu::InstanceFlags::empty().with_env();
        let instance = wgpu::Instance::new(desc);
        let adapters = pollster::block_on(instance.enumerate_adapters(backends));
        let adapter = adapters.into_iter().min_by_key(|a| adapter_rank(&a.get_info())).ok_or(RenderError::NoAdapter { backends: format!("{backends:?}") })?;
        let adapter_info = adapter.get_info();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("celltwin renderer"),
            required_features: wgpu::Features::empty(),
            required_limits: adapter.limits(),
            experimental_features: wgpu::ExperimentalFeatures::disabled(),
            memory_hints: wgpu::MemoryHints::Performance,
            trace: wgpu::Trace::Off,
        }))
        .map_err(|e| RenderError::Device { message: e.to_string() })?;
        Ok(Self::build(device, queue, adapter_info, antialiasing))
    }

    fn build(device: wgpu::Device, queue: wgpu::Queue, adapter: wgpu::AdapterInfo, antialiasing: Antialiasing) -> Renderer {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shade.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(include_str!("shade.wgsl"))),
        });
        let view_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("view"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                count: None,
            }],
        });
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&view_layout)],
            immediate_size: 0,
        });
        let ir_shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("shade.wgsl + ir.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(concat!(include_str!("shade.wgsl"), include_str!("ir.wgsl")))),
        });
        let projector_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("projector"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry { binding: 2, visibility: wgpu::ShaderStages::FRAGMENT, ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering), count: None },
            ],
        });
        let ir_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("infrared scene"),
            bind_group_layouts: &[Some(&view_layout), Some(&projector_layout)],
            immediate_size: 0,
        });
        let pattern_sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("dot pattern"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            ..Default::default()
        });
        let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes = wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4];
        let buffers = [
            Some(wgpu::VertexBufferLayout { array_stride: size_of::<Vertex>() as u64, step_mode: wgpu::VertexStepMode::Vertex, attributes: &vertex_attributes }),
            Some(wgpu::VertexBufferLayout { array_stride: size_of::<InstanceRaw>() as u64, step_mode: wgpu::VertexStepMode::Instance, attributes: &instance_attributes }),
        ];
        let scene_pipeline = |label, module: &wgpu::ShaderModule, layout: &wgpu::PipelineLayout, entry, format, samples| {
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState { module, entry_point: Some("vs_scene"), compilation_options: Default::default(), buffers: &buffers },
                primitive: wgpu::PrimitiveState { cull_mode: Some(wgpu::Face::Back), front_face: wgpu::FrontFace::Ccw, ..Default::default() },
                depth_stencil: Some(wgpu::DepthStencilState {
                    format: DEPTH_FORMAT,
                    depth_write_enabled: Some(true),
                    depth_compare: Some(wgpu::CompareFunction::Less),
                    stencil: Default::default(),
                    bias: Default::default(),
                }),
                multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
                fragment: Some(wgpu::FragmentState {
                    module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: write_mask(format) })],
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let shade_pipeline = scene_pipeline("shade", &shader, &layout, "fs_shade", GREY_FORMAT, antialiasing.msaa);
        let color_pipeline = scene_pipeline("shade colour", &shader, &layout, "fs_shade_rgb", RGB_FORMAT, antialiasing.msaa);
        let ir_pipeline = scene_pipeline("shade infrared", &ir_shader, &ir_layout, "fs_ir", GREY_FORMAT, antialiasing.msaa);
        let depth_pipeline = scene_pipeline("depth", &shader, &layout, "fs_depth", DEPTH_COLOR_FORMAT, 1);
        let post = |format| PostPasses {
            edges: antialiasing.analytic_edges.then(|| Self::edge_pipeline(&device, &view_layout, format)),
            downsample: (antialiasing.supersample > 1).then(|| Self::downsample_pipeline(&device, antialiasing, format)),
        };
        let (grey_post, rgb_post) = (post(GREY_FORMAT), post(RGB_FORMAT));
        let view_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("view"),
            size: size_of::<ViewUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let view_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("view"),
            layout: &view_layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: view_buffer.as_entire_binding() }],
        });
        let projector_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("projector"),
            size: size_of::<ProjectorUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let frame = FrameResources {
            projector_buffer,
            patterns: Vec::new(),
            view_buffer,
            view_bind_group,
            instance_buffer: Self::instance_buffer(&device, 0),
            instance_capacity: 0,
            instance_data: Vec::new(),
            instance_meshes: Vec::new(),
            draw_order: Vec::new(),
            targets: Vec::new(),
        };
        Renderer {
            device,
            queue,
            adapter,
            antialiasing,
            shade_pipeline,
            color_pipeline,
            ir_pipeline,
            depth_pipeline,
            projector_layout,
            pattern_sampler,
            grey_post,
            rgb_post,
            meshes: RwLock::new(MeshTable::default()),
            frame: Mutex::new(frame),
        }
    }

    fn edge_pipeline(device: &wgpu::Device, view_layout: &wgpu::BindGroupLayout, format: wgpu::TextureFormat) -> (wgpu::RenderPipeline, wgpu::BindGroupLayout) {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("edges.wgsl"),
            source: wgpu::ShaderSource::Wgsl(Cow::Borrowed(include_str!("edges.wgsl"))),
        });
        let scene_layout = texture_input_layout(device, "edges scene");
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("edges"),
            bind_group_layouts: &[Some(view_layout), Some(&scene_layout)],
            immediate_size: 0,
        });
        let edge_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 7 => Float32];
        let instance_attributes = wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4];
        let buffers = [
            Some(wgpu::VertexBufferLayout { array_stride: size_of::<EdgeVertex>() as u64, step_mode: wgpu::VertexStepMode::Vertex, attributes: &edge_attributes }),
            Some(wgpu::VertexBufferLayout { array_stride: size_of::<InstanceRaw>() as u64, step_mode: wgpu::VertexStepMode::Instance, attributes: &instance_attributes }),
        ];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("edges"),
            layout: Some(&layout),
            vertex: wgpu::VertexState { module: &shader, entry_point: Some("vs_edge"), compilation_options: Default::default(), buffers: &buffers },
            primitive: wgpu::PrimitiveState { cull_mode: None, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(false),
                depth_compare: Some(wgpu::CompareFunction::LessEqual),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_edge"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: write_mask(format) })],
            }),
            multiview_mask: None,
            cache: None,
        });
        (pipeline, scene_layout)
    }

    fn downsample_pipeline(device: &wgpu::Device, aa: Antialiasing, format: wgpu::TextureFormat) -> (wgpu::RenderPipeline, wgpu::BindGroupLayout) {
        let source = include_str!("downsample.wgsl").replace("{FACTOR}", &aa.supersample.to_string());
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor { label: Some("downsample.wgsl"), source: wgpu::ShaderSource::Wgsl(Cow::Owned(source)) });
        let bind_layout = texture_input_layout(device, "downsample");
        let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("downsample"),
            bind_group_layouts: &[Some(&bind_layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("downsample"),
            layout: Some(&layout),
            vertex: wgpu::VertexState { module: &shader, entry_point: Some("vs_fullscreen"), compilation_options: Default::default(), buffers: &[] },
            primitive: Default::default(),
            depth_stencil: None,
            multisample: Default::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_downsample"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: write_mask(format) })],
            }),
            multiview_mask: None,
            cache: None,
        });
        (pipeline, bind_layout)
    }

    fn instance_buffer(device: &wgpu::Device, capacity: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("instances"),
            size: (capacity.max(1) * size_of::<InstanceRaw>()) as u64,
            usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// The adapter in use, e.g. `llvmpipe (LLVM 15.0.6, 256 bits) on Gl (Cpu)`.
    pub fn adapter_description(&self) -> String {
        format!("{} on {:?} ({:?})", self.adapter.name, self.adapter.backend, self.adapter.device_type)
    }

    /// The backend in use.
    pub fn backend(&self) -> wgpu::Backend {
        self.adapter.backend
    }

    /// The anti-aliasing the pipelines were built for.
    pub fn antialiasing(&self) -> Antialiasing {
        self.antialiasing
    }

    /// Upload a mesh once; instances refer to it by the returned id.
    pub fn upload(&self, mesh: &Mesh) -> Result<MeshId, RenderError> {
        if mesh.indices.is_empty() || mesh.indices.iter().any(|&i| i as usize >= mesh.vertices.len()) {
            return Err(RenderError::InvalidMesh { name: "uploaded mesh".into(), problem: "no triangles, or an index past the vertices".into() });
        }
        use wgpu::util::DeviceExt;
        let vertices = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("mesh vertices"),
            contents: bytemuck::cast_slice(&mesh.vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let indices = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("mesh indices"),
            contents: bytemuck::cast_slice(&mesh.indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let edges = match self.antialiasing.analytic_edges {
            true => {
                let found;
                let edges = if mesh.feature_edges.is_empty() {
                    found = mesh.fold_edges();
                    &found
                } else {
                    &mesh.feature_edges
                };
                let quads: Vec<EdgeVertex> = edges.iter().flat_map(|&[a, b]| (0..6).map(move |c| EdgeVertex { a, b, corner: c as f32 })).collect();
                (!quads.is_empty()).then(|| {
                    let buffer = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                        label: Some("mesh feature edges"),
                        contents: bytemuck::cast_slice(&quads),
                        usage: wgpu::BufferUsages::VERTEX,
                    });
                    (buffer, quads.len() as u32)
                })
            }
            false => None,
        };
        let mut meshes = self.meshes.write().map_err(|_| poisoned())?;
        Ok(meshes.insert(GpuMesh { vertices, indices, index_count: mesh.indices.len() as u32, edges }))
    }

    /// Free an uploaded mesh's buffers; scenes that still name it fail with
    /// [`RenderError::UnknownMesh`]. Releasing an id twice does nothing.
    pub fn release(&self, id: MeshId) {
        self.meshes.write().unwrap_or_else(|e| e.into_inner()).remove(id);
    }

    /// How many meshes are uploaded and not released.
    pub fn mesh_count(&self) -> usize {
        self.meshes.read().unwrap_or_else(|e| e.into_inner()).live()
    }

    /// Render `scene` as `camera` sees it through `sensor`: the GPU draws the ideal pinhole image
    /// (anti-aliased, gain applied), then the sensor model adds distortion, defocus and noise,
    /// drawing from `rng`. With `with_depth`, a depth pass also produces the depth map.
    pub fn render(&self, scene: &Scene, camera: &Camera, sensor: &Sensor, with_depth: bool, rng: &mut impl Rng) -> Result<Frame, RenderError> {
        let mut frame = self.render_ideal(scene, camera, sensor.gain, with_depth)?;
        sensor::apply(&mut frame.image, &camera.intrinsics, sensor, rng);
        Ok(frame)
    }

    /// The GPU part of [`Renderer::render`]: the ideal, noise-free image with `gain` applied.
    pub fn render_ideal(&self, scene: &Scene, camera: &Camera, gain: f64, with_depth: bool) -> Result<Frame, RenderError> {
        let drawn = scene.instances.iter().map(|i| Drawn { mesh: i.mesh, pose_world_from_model: &i.pose_world_from_model, albedo: [i.albedo, 0.0, 0.0] });
        let (bytes, depth) = self.draw(drawn, &scene.light, camera, gain, Shading::Grey, with_depth)?;
        let k = &camera.intrinsics;
        let image = GrayImage::from_raw(k.width, k.height, bytes).ok_or(RenderError::Device { message: "short image readback".into() })?;
        Ok(Frame { image, depth })
    }

    /// Render `scene` in colour as `camera` sees it through `sensor`: the ideal pinhole image of
    /// every instance's colour albedo under the scene's light (the same projection, light model and
    /// anti-aliasing as [`Renderer::render`]), then the sensor model on each channel, red, green,
    /// blue in turn, drawing from `rng`.
    pub fn render_color(&self, scene: &ColorScene, camera: &Camera, sensor: &Sensor, rng: &mut impl Rng) -> Result<RgbImage, RenderError> {
        let mut image = self.render_color_ideal(scene, camera, sensor.gain)?;
        sensor::apply_rgb(&mut image, &camera.intrinsics, sensor, rng);
        Ok(image)
    }

    /// The GPU part of [`Renderer::render_color`]: the ideal, noise-free colour image with `gain`
    /// applied.
    pub fn render_color_ideal(&self, scene: &ColorScene, camera: &Camera, gain: f64) -> Result<RgbImage, RenderError> {
        let drawn = scene.instances.iter().map(|i| Drawn { mesh: i.mesh, pose_world_from_model: &i.pose_world_from_model, albedo: i.albedo_rgb });
        let (rgba, _) = self.draw(drawn, &scene.light, camera, gain, Shading::Rgb, false)?;
        let rgb: Vec<u8> = rgba.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
        let k = &camera.intrinsics;
        RgbImage::from_raw(k.width, k.height, rgb).ok_or(RenderError::Device { message: "short image readback".into() })
    }

    /// Render `scene` in the near infrared as `camera` (an IR imager) sees it through `sensor`:
    /// each instance's albedo (its infrared reflectance) under the scene light's ambient term and,
    /// when there is one, the dots of `projector` (the ring light is not used), then the sensor
    /// model, drawing from `rng`. Without a projector this is [`Renderer::render`] under ambient
    /// light alone. With `with_depth`, a depth pass also produces the depth map.
    pub fn render_ir(&self, scene: &Scene, camera: &Camera, projector: Option<ProjectorAt<'_>>, sensor: &Sensor, with_depth: bool, rng: &mut impl Rng) -> Result<Frame, RenderError> {
        let ambient = RingLight { intensity: 0.0, ..scene.light };
        let mut frame = match projector {
            None => self.render_ideal(&Scene { instances: scene.instances.clone(), light: ambient }, camera, sensor.gain, with_depth)?,
            Some(projector) => {
                let drawn = scene.instances.iter().map(|i| Drawn { mesh: i.mesh, pose_world_from_model: &i.pose_world_from_model, albedo: [i.albedo, 0.0, 0.0] });
                let (bytes, depth) = self.draw(drawn, &ambient, camera, sensor.gain, Shading::Ir(projector), with_depth)?;
                let k = &camera.intrinsics;
                let image = GrayImage::from_raw(k.width, k.height, bytes).ok_or(RenderError::Device { message: "short image readback".into() })?;
                Frame { image, depth }
            }
        };
        sensor::apply(&mut frame.image, &camera.intrinsics, sensor, rng);
        Ok(frame)
    }

    /// The bind group of the infrared pass for `pattern`, its texture uploaded on first use.
    fn pattern_bind_group(&self, res: &mut FrameResources, pattern: &DotPattern) -> Result<usize, RenderError> {
        if let Some(i) = res.patterns.iter().position(|(p, _)| p == pattern) {
            return Ok(i);
        }
        let texels = pattern.texels()?;
        use wgpu::util::DeviceExt;
        let texture = self.device.create_texture_with_data(
            &self.queue,
            &wgpu::TextureDescriptor {
                label: Some("dot pattern"),
                size: wgpu::Extent3d { width: pattern.width, height: pattern.height, depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: GREY_FORMAT,
                usage: wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &texels,
        );
        let view = texture.create_view(&Default::default());
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("projector"),
            layout: &self.projector_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: res.projector_buffer.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(&view) },
                wgpu::BindGroupEntry { binding: 2, resource: wgpu::BindingResource::Sampler(&self.pattern_sampler) },
            ],
        });
        res.patterns.push((pattern.clone(), bind_group));
        Ok(res.patterns.len() - 1)
    }

    /// Draw the instances with `shading` and read the image back (its bytes, row by row without
    /// padding), and the depth map with `with_depth`.
    fn draw<'a>(
        &self,
        drawn: impl Iterator<Item = Drawn<'a>>,
        light: &RingLight,
        camera: &Camera,
        gain: f64,
        shading: Shading,
        with_depth: bool,
    ) -> Result<(Vec<u8>, Option<DepthImage>), RenderError> {
        let k = &camera.intrinsics;
        let (width, height) = (k.width, k.height);
        let max = self.device.limits().max_texture_dimension_2d;
        let scale = self.antialiasing.supersample;
        if width == 0 || height == 0 || width.saturating_mul(scale) > max || height.saturating_mul(scale) > max {
            return Err(RenderError::Resolution { width, height, supersample: scale, max });
        }
        let uniform = view_uniform(light, camera, gain)?;
        let camera_from_world = camera.pose_world_from_camera.inverse();
        let meshes = self.meshes.read().map_err(|_| poisoned())?;
        let mut guard = self.frame.lock().map_err(|_| poisoned())?;
        let res = &mut *guard;
        res.instance_data.clear();
        res.instance_meshes.clear();
        for (i, inst) in drawn.enumerate() {
            if meshes.get(inst.mesh).is_none() {
                return Err(RenderError::UnknownMesh { instance: i });
            }
            let m = (camera_from_world * inst.pose_world_from_model).to_homogeneous();
            if !m.iter().all(|v| v.is_finite()) || !inst.albedo.iter().all(|a| a.is_finite()) {
                return Err(RenderError::NonFinite { instance: i });
            }
            let mut cols = [[0.0f32; 4]; 4];
            for (c, col) in cols.iter_mut().enumerate() {
                *col = [0, 1, 2, 3].map(|r| m[(r, c)] as f32);
            }
            let [r, g, b] = inst.albedo.map(|a| a as f32);
            res.instance_data.push(InstanceRaw { camera_from_model: cols, albedo: [r, g, b, 0.0] });
            res.instance_meshes.push(inst.mesh);
        }
        res.draw_order.clear();
        res.draw_order.extend(0..res.instance_data.len());
        let depth_of = |i: usize| res.instance_data[i].camera_from_model[3][2];
        res.draw_order.sort_by(|&i, &j| depth_of(i).total_cmp(&depth_of(j)).then(i.cmp(&j)));
        if res.instance_data.len() > res.instance_capacity {
            res.instance_capacity = res.instance_data.len().next_power_of_two();
            res.instance_buffer = Self::instance_buffer(&self.device, res.instance_capacity);
        }
        let (format, post) = match shading {
            Shading::Grey | Shading::Ir(_) => (GREY_FORMAT, &self.grey_post),
            Shading::Rgb => (RGB_FORMAT, &self.rgb_post),
        };
        let pattern = match shading {
            Shading::Ir(at) => {
                let index = self.pattern_bind_group(res, &at.projector.pattern)?;
                let uniform = projector_uniform(&at, &camera_from_world)?;
                self.queue.write_buffer(&res.projector_buffer, 0, bytemuck::bytes_of(&uniform));
                Some(index)
            }
            _ => None,
        };
        let ti = match res.targets.iter().position(|t| t.width == width && t.height == height && t.format == format) {
            Some(i) => i,
            None => {
                res.targets.push(self.targets(width, height, format, post));
                res.targets.len() - 1
            }
        };
        if with_depth && res.targets[ti].depth.is_none() {
            res.targets[ti].depth = Some(self.depth_targets(width, height));
        }
        self.queue.write_buffer(&res.view_buffer, 0, bytemuck::bytes_of(&uniform));
        if !res.instance_data.is_empty() {
            self.queue.write_buffer(&res.instance_buffer, 0, bytemuck::cast_slice(&res.instance_data));
        }
        let t = &res.targets[ti];
        let mut encoder = self.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let keep_depth = t.edges.is_some();
        let (scene_pipeline, group1) = match (shading, pattern) {
            (Shading::Ir(_), Some(i)) => (&self.ir_pipeline, Some(&res.patterns[i].1)),
            (Shading::Rgb, _) => (&self.color_pipeline, None),
            _ => (&self.shade_pipeline, None),
        };
        self.draw_scene(&mut encoder, res, &meshes, scene_pipeline, group1, &t.scene_view, t.resolve_view.as_ref(), &t.scene_depth_view, keep_depth);
        if let (Some((pipeline, _)), Some((bind_group, scene_texture, view))) = (&post.edges, &t.edges) {
            encoder.copy_texture_to_texture(
                wgpu::TexelCopyTextureInfo { texture: scene_texture, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
                wgpu::TexelCopyTextureInfo { texture: &t.output, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
                wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            );
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("edges"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
                })],
                depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                    view: &t.scene_depth_view,
                    depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Discard }),
                    stencil_ops: None,
                }),
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, &res.view_bind_group, &[]);
            pass.set_bind_group(1, bind_group, &[]);
            let stride = size_of::<InstanceRaw>() as u64;
            for &i in &res.draw_order {
                if let Some((edges, count)) = meshes.get(res.instance_meshes[i]).and_then(|m| m.edges.as_ref()) {
                    pass.set_vertex_buffer(0, edges.slice(..));
                    pass.set_vertex_buffer(1, res.instance_buffer.slice(i as u64 * stride..(i as u64 + 1) * stride));
                    pass.draw(0..*count, 0..1);
                }
            }
        }
        if let (Some((pipeline, _)), Some((bind_group, view))) = (&post.downsample, &t.downsample) {
            let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("downsample"),
                color_attachments: &[Some(color_attachment(view, None))],
                depth_stencil_attachment: None,
                timestamp_writes: None,
                occlusion_query_set: None,
                multiview_mask: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
        let bpp = bytes_per_pixel(format);
        copy_to_buffer(&mut encoder, &t.output, &t.readback, width, height, bpp);
        if let (Some(d), true) = (&t.depth, with_depth) {
            self.draw_scene(&mut encoder, res, &meshes, &self.depth_pipeline, None, &d.color_view, None, &d.depth_view, false);
            copy_to_buffer(&mut encoder, &d.color, &d.readback, width, height, 4);
        }
        let submission = self.queue.submit([encoder.finish()]);
        let image_bytes = self.read_back(&t.readback, submission.clone(), width, height, bpp)?;
        let depth = match (&t.depth, with_depth) {
            (Some(d), true) => {
                let bytes = self.read_back(&d.readback, submission, width, height, 4)?;
                let values: Vec<f32> = bytes.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect();
                Some(DepthImage::from_raw(width, height, values).ok_or(RenderError::Device { message: "short depth readback".into() })?)
            }
            _ => None,
        };
        Ok((image_bytes, depth))
    }

    #[allow(clippy::too_many_arguments)]
    fn draw_scene(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        res: &FrameResources,
        meshes: &MeshTable,
        pipeline: &wgpu::RenderPipeline,
        group1: Option<&wgpu::BindGroup>,
        color: &wgpu::TextureView,
        resolve: Option<&wgpu::TextureView>,
        depth: &wgpu::TextureView,
        keep_depth: bool,
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("scene"),
            color_attachments: &[Some(color_attachment(color, resolve))],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: depth,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: if keep_depth { wgpu::StoreOp::Store } else { wgpu::StoreOp::Discard },
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, &res.view_bind_group, &[]);
        if let Some(group) = group1 {
            pass.set_bind_group(1, group, &[]);
        }
        let stride = size_of::<InstanceRaw>() as u64;
        for &i in &res.draw_order {
            let Some(mesh) = meshes.get(res.instance_meshes[i]) else { continue };
            pass.set_vertex_buffer(0, mesh.vertices.slice(..));
            pass.set_vertex_buffer(1, res.instance_buffer.slice(i as u64 * stride..(i as u64 + 1) * stride));
            pass.set_index_buffer(mesh.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..mesh.index_count, 0, 0..1);
        }
    }

    /// Wait for `submission`, then copy the rows of a mapped readback buffer without their padding.
    fn read_back(&self, buffer: &wgpu::Buffer, submission: wgpu::SubmissionIndex, width: u32, height: u32, bytes_per_pixel: u32) -> Result<Vec<u8>, RenderError> {
        let (tx, rx) = mpsc::channel();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::Wait { submission_index: Some(submission), timeout: None })
            .map_err(|e| RenderError::Device { message: e.to_string() })?;
        rx.recv()
            .map_err(|e| RenderError::Device { message: e.to_string() })?
            .map_err(|e| RenderError::Device { message: e.to_string() })?;
        let row = (width * bytes_per_pixel) as usize;
        let padded = padded_row_bytes(width, bytes_per_pixel) as usize;
        let mut out = Vec::with_capacity(row * height as usize);
        {
            let view = buffer.slice(..).get_mapped_range().map_err(|e| RenderError::Device { message: e.to_string() })?;
            for r in view.chunks_exact(padded).take(height as usize) {
                out.extend_from_slice(&r[..row]);
            }
        }
        buffer.unmap();
        Ok(out)
    }

    fn texture(&self, label: &str, width: u32, height: u32, samples: u32, format: wgpu::TextureFormat, usage: wgpu::TextureUsages) -> wgpu::Texture {
        self.device.create_texture(&wgpu::TextureDescriptor {
            label: Some(label),
            size: wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: samples,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    }

    fn readback_buffer(&self, width: u32, height: u32, bytes_per_pixel: u32) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size: padded_row_bytes(width, bytes_per_pixel) as u64 * height as u64,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    fn targets(&self, width: u32, height: u32, format: wgpu::TextureFormat, post: &PostPasses) -> Targets {
        use wgpu::TextureUsages as U;
        let Antialiasing { msaa, supersample, analytic_edges } = self.antialiasing;
        let (sw, sh) = (width * supersample, height * supersample);
        // The single-sampled render is read back directly, or box-filtered down when supersampling,
        // or read by the edge pass and copied to the texture it draws into.
        let single_usage = if supersample > 1 || analytic_edges { U::RENDER_ATTACHMENT | U::TEXTURE_BINDING | U::COPY_SRC } else { U::RENDER_ATTACHMENT | U::COPY_SRC };
        let scene = self.texture("scene", sw, sh, msaa, format, if msaa > 1 { U::RENDER_ATTACHMENT } else { single_usage });
        let scene_view = scene.create_view(&Default::default());
        let scene_depth_view = self.texture("scene depth", sw, sh, msaa, DEPTH_FORMAT, U::RENDER_ATTACHMENT).create_view(&Default::default());
        let (single, resolve_view) = if msaa > 1 {
            let resolved = self.texture("resolve", sw, sh, 1, format, single_usage);
            let view = resolved.create_view(&Default::default());
            (resolved, Some(view))
        } else {
            (scene, None)
        };
        let (output, downsample) = match &post.downsample {
            Some((_, layout)) => {
                let input = single.create_view(&Default::default());
                let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("downsample"),
                    layout,
                    entries: &[wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&input) }],
                });
                let output = self.texture("output", width, height, 1, format, U::RENDER_ATTACHMENT | U::COPY_SRC);
                let view = output.create_view(&Default::default());
                (output, Some((bind_group, view)))
            }
            None => (single, None),
        };
        let (output, edges) = match &post.edges {
            Some((_, layout)) => {
                let input = output.create_view(&Default::default());
                let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("edges scene"),
                    layout,
                    entries: &[wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&input) }],
                });
                let edged = self.texture("edges output", width, height, 1, format, U::RENDER_ATTACHMENT | U::COPY_DST | U::COPY_SRC);
                let view = edged.create_view(&Default::default());
                (edged, Some((bind_group, output, view)))
            }
            None => (output, None),
        };
        Targets {
            width,
            height,
            format,
            scene_view,
            scene_depth_view,
            resolve_view,
            downsample,
            output,
            readback: self.readback_buffer(width, height, bytes_per_pixel(format)),
            depth: None,
            edges,
        }
    }

    fn depth_targets(&self, width: u32, height: u32) -> DepthTargets {
        use wgpu::TextureUsages as U;
        let color = self.texture("depth map", width, height, 1, DEPTH_COLOR_FORMAT, U::RENDER_ATTACHMENT | U::COPY_SRC);
        let color_view = color.create_view(&Default::default());
        let depth_view = self.texture("depth map z-buffer", width, height, 1, DEPTH_FORMAT, U::RENDER_ATTACHMENT).create_view(&Default::default());
        DepthTargets { color, color_view, depth_view, readback: self.readback_buffer(width, height, 4) }
    }
}

/// The renderers of a process that renders many scenarios (a sweep): one device per anti-aliasing
/// setting, opened on first use and shared by every scenario and thread after that.
#[derive(Debug, Default)]
pub struct RendererPool {
    renderers: Mutex<Vec<Arc<Renderer>>>,
}

impl RendererPool {
    /// The pool's renderer for `antialiasing`, opened now if it has none.
    pub fn get(&self, antialiasing: Antialiasing) -> Result<Arc<Renderer>, RenderError> {
        let mut renderers = self.renderers.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(r) = renderers.iter().find(|r| r.antialiasing == antialiasing) {
            return Ok(Arc::clone(r));
        }
        let renderer = Arc::new(Renderer::new(antialiasing)?);
        renderers.push(Arc::clone(&renderer));
        Ok(renderer)
    }

    /// How many devices the pool has opened.
    pub fn len(&self) -> usize {
        self.renderers.lock().unwrap_or_else(|e| e.into_inner()).len()
    }

    /// Whether the pool has opened none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

fn poisoned() -> RenderError {
    RenderError::Device { message: "another thread panicked while rendering".into() }
}

fn color_attachment<'a>(view: &'a wgpu::TextureView, resolve: Option<&'a wgpu::TextureView>) -> wgpu::RenderPassColorAttachment<'a> {
    wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: resolve,
        ops: wgpu::Operations { load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT), store: wgpu::StoreOp::Store },
    }
}

fn copy_to_buffer(encoder: &mut wgpu::CommandEncoder, texture: &wgpu::Texture, buffer: &wgpu::Buffer, width: u32, height: u32, bytes_per_pixel: u32) {
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo { texture, mip_level: 0, origin: wgpu::Origin3d::ZERO, aspect: wgpu::TextureAspect::All },
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(padded_row_bytes(width, bytes_per_pixel)), rows_per_image: Some(height) },
        },
        wgpu::Extent3d { width, height, depth_or_array_layers: 1 },
    );
}

/// The uniform block of one view: the camera's K, the clip range and the ring light in the
/// camera frame, normalised so that intensity 1 lights a white surface facing the lens at the
/// working distance to full scale.
fn view_uniform(light: &RingLight, camera: &Camera, gain: f64) -> Result<ViewUniform, RenderError> {
    let k = &camera.intrinsics;
    let values = [k.fx, k.fy, k.cx, k.cy, gain, light.intensity, light.radius_m, light.ambient, light.working_distance_m];
    if !values.iter().all(|v| v.is_finite()) || k.fx <= 0.0 || k.fy <= 0.0 || light.working_distance_m <= 0.0 || light.radius_m < 0.0 {
        return Err(RenderError::BadView { problem: format!("intrinsics {k:?}, gain {gain}, light {light:?}") });
    }
    // The closed form of shade.wgsl for a white surface facing the lens on the axis.
    let wd = light.working_distance_m;
    let c = wd * wd + light.radius_m * light.radius_m;
    let reference = wd * wd / (c * c);
    Ok(ViewUniform {
        k: [k.fx as f32, k.fy as f32, (k.cx + 0.5) as f32, (k.cy + 0.5) as f32],
        viewport: [(2.0 / k.width as f64) as f32, (2.0 / k.height as f64) as f32, NEAR_M as f32, FAR_M as f32],
        light: [light.ambient as f32, (light.intensity / reference) as f32, gain as f32, (light.radius_m * light.radius_m) as f32],
    })
}



/// The infrared pass's projector block for a camera at `camera_from_world`: the rotation from the
/// camera frame to the projector's, the projector centre in the camera frame, the intensity
/// scale and the pattern's intrinsics in texture coordinates.
fn projector_uniform(at: &ProjectorAt<'_>, camera_from_world: &nalgebra::Isometry3<f64>) -> Result<ProjectorUniform, RenderError> {
    let p = at.projector;
    let camera_from_projector = camera_from_world * at.pose_world_from_projector;
    let r = camera_from_projector.rotation.to_rotation_matrix();
    let c = camera_from_projector.translation.vector;
    let [fx, fy] = p.focal_texels();
    let (w, h) = (p.pattern.width as f64, p.pattern.height as f64);
    let scale = p.intensity * p.reference_distance_m * p.reference_distance_m;
    let values = [fx, fy, scale, c.x, c.y, c.z];
    if !values.iter().all(|v| v.is_finite()) || fx <= 0.0 || fy <= 0.0 || scale < 0.0 {
        return Err(RenderError::BadView { problem: format!("projector {p:?} at {:?}", at.pose_world_from_projector) });
    }
    // Rows of R_projector_from_camera = columns of R_camera_from_projector.
    let rows = [0, 1, 2].map(|i| [r[(0, i)] as f32, r[(1, i)] as f32, r[(2, i)] as f32, 0.0]);
    Ok(ProjectorUniform {
        rows,
        centre: [c.x as f32, c.y as f32, c.z as f32, scale as f32],
        // The pattern's principal point is its centre: texture coordinate 0.5.
        k: [(fx / w) as f32, (fy / h) as f32, 0.5, 0.5],
    })
}

/// A bind group layout with one unfilterable 2D float texture read by a fragment shader (the
/// input of the edge and downsample passes).
fn texture_input_layout(device: &wgpu::Device, label: &str) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        }],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backend_names_parse_and_a_typo_is_an_error_naming_the_variable() {
        assert_eq!(parse_backend("GL").unwrap(), wgpu::Backends::GL);
        assert_eq!(parse_backend("vulkan").unwrap(), wgpu::Backends::VULKAN);
        let e = parse_backend("vulkn").unwrap_err().to_string();
        assert!(e.contains("CELLTWIN_BACKEND") && e.contains("vulkn"), "{e}");
    }

    #[test]
    fn no_adapter_error_names_the_packages_to_install() {
        let e = RenderError::NoAdapter { backends: "GL".into() }.to_string();
        assert!(e.contains("libegl-mesa0") && e.contains("mesa-vulkan-drivers"), "{e}");
    }
}
