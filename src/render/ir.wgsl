// The infrared pass of an active stereo camera (appended to shade.wgsl): what an IR imager sees of
// the module's dot projector on Lambertian surfaces, plus uniform ambient infrared.
//
// The projector is a pinhole light whose image is the dot pattern: a surface point p (camera
// frame, m) lies in the projector's frame at q = R (p − c), where it receives the pattern's
// texel at the projection of q, falling off with the square of its distance to the projector
// centre c and with the cosine of the incidence angle. Both IR views evaluate the same pattern
// at the same surface point, so they see the same dots there. The pattern is bilinearly sampled;
// outside it (or behind the projector) there are no dots. Shadows of the projector are not
// traced: with the projector between the two imagers, a surface point hidden from it by a body
// wider than the baseline is hidden from one of the imagers too, where stereo matching fails
// anyway.

struct ProjectorView {
    // rows of R (projector from camera), w unused
    r0: vec4<f32>,
    r1: vec4<f32>,
    r2: vec4<f32>,
    // c (projector centre in the camera frame, m), then intensity × reference distance² (m²)
    centre: vec4<f32>,
    // fx / W, fy / H, (cx + 0.5) / W, (cy + 0.5) / H of the pattern texture: texture coordinates
    k: vec4<f32>,
};

@group(1) @binding(0) var<uniform> projector: ProjectorView;
@group(1) @binding(1) var pattern: texture_2d<f32>;
@group(1) @binding(2) var pattern_sampler: sampler;

@fragment
fn fs_ir(f: VertexOut) -> @location(0) vec4<f32> {
    let to_projector = projector.centre.xyz - f.p;
    let d2 = dot(to_projector, to_projector);
    let q = -vec3<f32>(dot(projector.r0.xyz, to_projector), dot(projector.r1.xyz, to_projector), dot(projector.r2.xyz, to_projector));
    let iz = 1.0 / max(q.z, 1e-6);
    let uv = vec2<f32>(projector.k.x * q.x * iz + projector.k.z, projector.k.y * q.y * iz + projector.k.w);
    let inside = q.z > 0.0 && all(uv >= vec2<f32>(0.0)) && all(uv <= vec2<f32>(1.0));
    let dots = textureSampleLevel(pattern, pattern_sampler, clamp(uv, vec2<f32>(0.0), vec2<f32>(1.0)), 0.0).r;
    let cosine = max(dot(f.n, to_projector), 0.0) * inverseSqrt(max(d2, 1e-12));
    let irradiance = select(0.0, dots * cosine * projector.centre.w / max(d2, 1e-12), inside);
    let radiance = f.albedo.x * (view.light.x + irradiance) * view.light.z;
    return vec4<f32>(radiance, 0.0, 0.0, 1.0);
}
