// The scene pass: pinhole projection with the camera's exact K, Lambertian shading under a ring
// of point lights around the lens, and the depth pass's camera-frame z.
//
// Everything is in the camera frame (OpenCV: x right, y down, z forward), in metres. Pixel
// (0, 0) is the centre of the top-left pixel, so NDC x = (u + 0.5) · 2 / W − 1 and
// NDC y = 1 − (v + 0.5) · 2 / H. The mapping does not depend on the render target's size, so a
// supersampled target sees exactly the same projection.

const RING_LIGHTS: u32 = 8u;

struct View {
    // fx, fy, cx + 0.5, cy + 0.5 (pixels of the output image)
    k: vec4<f32>,
    // 2 / W, 2 / H, near, far (m)
    viewport: vec4<f32>,
    // ambient, ring scale (intensity / reference irradiance), gain, unused
    light: vec4<f32>,
    // ring lights in the camera frame (m), w unused
    lights: array<vec4<f32>, RING_LIGHTS>,
};

@group(0) @binding(0) var<uniform> view: View;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
    // camera_from_model, column by column
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
    @location(6) albedo: f32,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p: vec3<f32>,
    @location(1) n: vec3<f32>,
    @location(2) @interpolate(flat) albedo: f32,
};

@vertex
fn vs_scene(v: VertexIn) -> VertexOut {
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    let p = (m * vec4<f32>(v.position, 1.0)).xyz;
    let near = view.viewport.z;
    let far = view.viewport.w;
    var out: VertexOut;
    out.clip = vec4<f32>(
        (view.k.x * p.x + view.k.z * p.z) * view.viewport.x - p.z,
        p.z - (view.k.y * p.y + view.k.w * p.z) * view.viewport.y,
        (p.z - near) * far / (far - near),
        p.z,
    );
    out.p = p;
    out.n = (m * vec4<f32>(v.normal, 0.0)).xyz;
    out.albedo = v.albedo;
    return out;
}

@fragment
fn fs_shade(f: VertexOut) -> @location(0) vec4<f32> {
    let n = normalize(f.n);
    var irradiance = 0.0;
    for (var i = 0u; i < RING_LIGHTS; i++) {
        // Lambert's cosine at the surface × the downward LED's cosine emission / distance².
        let l = view.lights[i].xyz - f.p;
        let d2 = dot(l, l);
        irradiance += max(dot(n, l), 0.0) * f.p.z / (d2 * d2);
    }
    let radiance = f.albedo * (view.light.x + view.light.y * irradiance) * view.light.z;
    return vec4<f32>(radiance, 0.0, 0.0, 1.0);
}

// The depth map stores the bits of the f32 z (m) in an R32Uint target.
@fragment
fn fs_depth(f: VertexOut) -> @location(0) vec4<u32> {
    return vec4<u32>(bitcast<u32>(f.p.z), 0u, 0u, 1u);
}
