// Analytic edge anti-aliasing: after the scene is drawn once with one sample at each pixel centre,
// every feature edge of every instance (a mesh crease: rims, box edges, hole outlines) is drawn
// as a thin quad around its projection. For each pixel whose centre lies within half a pixel of
// the projected edge, measured across the edge's minor image axis, the pixel's value becomes the
// exact area-weighted mix of the two sides of the edge in that pixel's row (or column):
// c · lo + (1 − c) · hi, where lo and hi are the render's neighbours on either side along the
// minor axis (their centres lie at least half a pixel from the edge, on its two sides) and c is
// the fraction of the pixel's strip on the lo side. Per row (column), the sum of the values across
// the edge is then exactly the area coverage of a straight edge, at any angle and any sub-pixel
// phase: no sample pattern quantises it.
//
// Hidden edges are rejected by the scene's depth buffer: the edge is pulled towards the camera by
// a relative EDGE_DEPTH_PULL (0.05 % of its distance, 0.15 mm at 0.3 m), so an edge lying on the
// visible surface passes and one under a surface (a box's far upright edge behind its face) fails.
// Coordinates: as shade.wgsl; `fb` coordinates are framebuffer pixels with centres at i + 0.5.

struct View {
    k: vec4<f32>,
    viewport: vec4<f32>,
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> view: View;
@group(1) @binding(0) var scene: texture_2d<f32>;

const EDGE_DEPTH_PULL: f32 = 5e-4;

struct EdgeIn {
    @location(0) a: vec3<f32>,
    @location(1) b: vec3<f32>,
    @location(7) corner: f32,
    @location(2) m0: vec4<f32>,
    @location(3) m1: vec4<f32>,
    @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>,
};

struct EdgeOut {
    @builtin(position) clip: vec4<f32>,
    // s at the edge's first end, t there, dt/ds, 1 when the edge is steep (s = v, t = u)
    @location(0) @interpolate(flat) line: vec4<f32>,
    // the s range [s0, s1) of pixel centres this edge handles
    @location(1) @interpolate(flat) range: vec2<f32>,
};

fn to_fb(p: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(view.k.x * p.x / p.z + view.k.z, view.k.y * p.y / p.z + view.k.w);
}

@vertex
fn vs_edge(e: EdgeIn) -> EdgeOut {
    let m = mat4x4<f32>(e.m0, e.m1, e.m2, e.m3);
    var pa = (m * vec4<f32>(e.a, 1.0)).xyz;
    var pb = (m * vec4<f32>(e.b, 1.0)).xyz;
    let near = view.viewport.z;
    let far = view.viewport.w;
    var out: EdgeOut;
    out.line = vec4<f32>(0.0);
    out.range = vec2<f32>(0.0);
    // Outside the clip volume: nothing drawn.
    out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
    let zmin = near * 1.01;
    if (pa.z < zmin && pb.z < zmin) {
        return out;
    }
    if (pa.z < zmin) {
        pa = mix(pa, pb, (zmin - pa.z) / (pb.z - pa.z));
    }
    if (pb.z < zmin) {
        pb = mix(pb, pa, (zmin - pb.z) / (pa.z - pb.z));
    }
    let ua = to_fb(pa);
    let ub = to_fb(pb);
    let d = ub - ua;
    let steep = abs(d.y) > abs(d.x);
    let sa = select(ua.x, ua.y, steep);
    let ta = select(ua.y, ua.x, steep);
    let sb = select(ub.x, ub.y, steep);
    let tb = select(ub.y, ub.x, steep);
    if (abs(sb - sa) < 1e-6) {
        return out;
    }
    let slope = (tb - ta) / (sb - sa);
    let s0 = min(sa, sb);
    let s1 = max(sa, sb);
    // Two triangles: corners (s end, t side) = (0,0) (1,0) (0,1) (0,1) (1,0) (1,1).
    let c = u32(e.corner);
    let hi_s = c == 1u || c == 4u || c == 5u;
    let hi_t = c == 2u || c == 3u || c == 5u;
    let s = select(s0 - 0.5, s1 + 0.5, hi_s);
    let t = ta + slope * (s - sa) + select(-1.0, 1.0, hi_t);
    let fb = select(vec2<f32>(s, t), vec2<f32>(t, s), steep);
    // 1/z is affine along the projected edge.
    let f = clamp((s - sa) / (sb - sa), 0.0, 1.0);
    let z = (1.0 - EDGE_DEPTH_PULL) / mix(1.0 / pa.z, 1.0 / pb.z, f);
    out.clip = vec4<f32>(fb.x * view.viewport.x - 1.0, 1.0 - fb.y * view.viewport.y, (z - near) * far / ((far - near) * z), 1.0);
    out.line = vec4<f32>(sa, ta, slope, select(0.0, 1.0, steep));
    out.range = vec2<f32>(s0, s1);
    return out;
}

@fragment
fn fs_edge(f: EdgeOut) -> @location(0) vec4<f32> {
    let steep = f.line.w > 0.5;
    let s = select(f.clip.x, f.clip.y, steep);
    let t = select(f.clip.y, f.clip.x, steep);
    if (s < f.range.x || s >= f.range.y) {
        discard;
    }
    // Signed distance from the pixel centre to the edge along t.
    let d = f.line.y + f.line.z * (s - f.line.x) - t;
    if (abs(d) > 0.5) {
        discard;
    }
    let px = vec2<i32>(floor(f.clip.xy));
    let step = select(vec2<i32>(0, 1), vec2<i32>(1, 0), steep);
    let last = vec2<i32>(textureDimensions(scene)) - vec2<i32>(1, 1);
    // Every channel of a colour target; a grey target keeps only red.
    let lo = textureLoad(scene, clamp(px - step, vec2<i32>(0, 0), last), 0);
    let hi = textureLoad(scene, clamp(px + step, vec2<i32>(0, 0), last), 0);
    let c = clamp(d + 0.5, 0.0, 1.0);
    return vec4<f32>((c * lo + (1.0 - c) * hi).xyz, 1.0);
}
