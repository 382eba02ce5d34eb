// Supersampling resolve: each output pixel is the mean of the FACTOR × FACTOR block of render
// pixels under it (already MSAA-resolved): an area-coverage box filter. FACTOR is substituted.

const FACTOR: i32 = {FACTOR};

@group(0) @binding(0) var scene: texture_2d<f32>;

@vertex
fn vs_fullscreen(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let uv = vec2<f32>(f32((i << 1u) & 2u), f32(i & 2u));
    return vec4<f32>(uv * 2.0 - 1.0, 0.0, 1.0);
}

@fragment
fn fs_downsample(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let base = vec2<i32>(pos.xy) * FACTOR;
    // Every channel of a colour target; a grey target keeps only red.
    var sum = vec3<f32>(0.0);
    for (var j = 0; j < FACTOR; j++) {
        for (var i = 0; i < FACTOR; i++) {
            sum += textureLoad(scene, base + vec2<i32>(i, j), 0).xyz;
        }
    }
    return vec4<f32>(sum / f32(FACTOR * FACTOR), 1.0);
}
