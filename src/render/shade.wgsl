// The scene pass: pinhole projection with the camera's exact K, Lambertian shading under a ring
// light around the lens, and the depth pass's camera-frame z.
//
// Everything is in the camera frame (OpenCV: x right, y down, z forward), in metres. Pixel
// (0, 0) is the centre of the top-left pixel, so NDC x = (u + 0.5) · 2 / W − 1 and
// NDC y = 1 − (v + 0.5) · 2 / H. The mapping does not depend on the render target's size, so a
// supersampled target sees exactly the same projection.

struct View {
    // fx, fy, cx + 0.5, cy + 0.5 (pixels of the output image)
    k: vec4<f32>,
    // 2 / W, 2 / H, near, far (m)
    viewport: vec4<f32>,
    // ambient, ring scale (intensity / reference irradiance), gain, ring radius² (m²)
    light: vec4<f32>,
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
    // grey albedo in x (monochrome cameras); red, green, blue albedo in x, y, z (colour)
    @location(6) albedo: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) p: vec3<f32>,
    // Meshes have flat normals (one per face, unit length, rigidly moved): no interpolation and
    // no normalisation needed.
    @location(1) @interpolate(flat) n: vec3<f32>,
    @location(2) @interpolate(flat) albedo: vec4<f32>,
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

// Irradiance from a continuous ring of downward LEDs of radius r around the lens (in the plane
// z = 0 of the camera frame), each LED emitting with a cosine about the optical axis: the mean
// over the ring angle θ of  max(n·l, 0) · (p.z / d) / d²,  with l = L(θ) − p and d = |l|.
// Writing n·l = a + b·cos(θ − φ) (a = −n·p, b = r·|n_xy|) and d² = c − e·cos(θ − ψ)
// (c = |p|² + r², e = 2r·|p_xy|):
// - when the whole ring lies in front of the surface (a ≥ b), the mean has the closed form
//   p.z · (a·c + 2r²·(n_xy · p_xy)) / (c² − e²)^(3/2)  (from ∫dθ/(c − e cos θ)² = 2πc/(c² − e²)^(3/2)
//   and ∫cos θ dθ/(c − e cos θ)² = 2πe/(c² − e²)^(3/2));
// - a surface that sees part of the ring (a wall near the optical axis) takes d² ≈ c, which is
//   off by e/c (under 3 % for the cameras of seed 000), and the exact mean of the clipped cosine:
//   p.z / c² · (a·α + b·sin α) / π  with cos α = −a / b, which is 0 for a ≤ −b (the surface
//   faces away from the whole ring) and a for a ≥ b.
// No loops and no library transcendentals: llvmpipe runs both sides of a branch, so both forms
// are evaluated and selected, sharing one division; acos is the Abramowitz–Stegun 4.4.45
// polynomial (error < 7e-5 rad).
fn ring_irradiance(p: vec3<f32>, n: vec3<f32>, r2: f32) -> f32 {
    let a = -dot(n, p);
    let b2 = r2 * dot(n.xy, n.xy);
    let c = dot(p, p) + r2;
    // a ≥ b = √b2 ≥ 0
    let whole = a >= 0.0 && a * a >= b2;
    let q = c * c - 4.0 * r2 * dot(p.xy, p.xy);
    let whole_num = a * c + 2.0 * r2 * dot(n.xy, p.xy);
    let inv_b = inverseSqrt(max(b2, 1e-30));
    let t = clamp(a * inv_b, -1.0, 1.0);
    let alpha = acos_fast(-t);
    let part_num = b2 * inv_b * (t * alpha + sqrt(1.0 - t * t));
    let num = select(part_num, whole_num, whole);
    let den = select(3.14159265 * c * c, q * sqrt(q), whole);
    return p.z * num / den;
}

fn acos_fast(x: f32) -> f32 {
    let ax = abs(x);
    let r = sqrt(1.0 - ax) * (1.5707288 + ax * (-0.2121144 + ax * (0.0742610 - 0.0187293 * ax)));
    return select(r, 3.14159265 - r, x < 0.0);
}

@fragment
fn fs_shade(f: VertexOut) -> @location(0) vec4<f32> {
    let irradiance = ring_irradiance(f.p, f.n, view.light.w);
    let radiance = f.albedo.x * (view.light.x + view.light.y * irradiance) * view.light.z;
    return vec4<f32>(radiance, 0.0, 0.0, 1.0);
}

// The colour pass: the same light on each channel's albedo.
@fragment
fn fs_shade_rgb(f: VertexOut) -> @location(0) vec4<f32> {
    let irradiance = ring_irradiance(f.p, f.n, view.light.w);
    let radiance = f.albedo.xyz * (view.light.x + view.light.y * irradiance) * view.light.z;
    return vec4<f32>(radiance, 1.0);
}

// The depth map stores the bits of the f32 z (m) in an R32Uint target.
@fragment
fn fs_depth(f: VertexOut) -> @location(0) vec4<u32> {
    return vec4<u32>(bitcast<u32>(f.p.z), 0u, 0u, 1u);
}
