// Composite: one full-screen triangle that reads the point pass's colour and depth and
// writes the final image, background where nothing was drawn, and with eye-dome lighting
// (Boucheny 2009: darken a pixel by how much nearer its neighbours are, in log depth) so
// surfaces and silhouettes read without normals.
// Mirror: render/uniforms.rs `CompositeUniform` (48 bytes).

struct Composite {
    background: vec4<f32>,
    near: f32,
    far: f32,
    edl_strength: f32,       // 0: off
    edl_radius: f32,         // pixels
    size: vec2<u32>,         // target size in pixels
    origin: vec2<f32>,       // top-left of this rectangle in the attachment, pixels
};

@group(0) @binding(0) var<uniform> comp: Composite;
@group(0) @binding(1) var color_tex: texture_2d<f32>;
@group(0) @binding(2) var depth_tex: texture_depth_2d;

@vertex
fn vs_full(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let x = f32((vi << 1u) & 2u);
    let y = f32(vi & 2u);
    return vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
}

fn log_depth(px: vec2<i32>) -> f32 {
    let q = clamp(px, vec2<i32>(0, 0), vec2<i32>(comp.size) - vec2<i32>(1, 1));
    let d = textureLoad(depth_tex, q, 0);
    if d >= 1.0 {
        return log2(comp.far) + 1.0;   // background: far behind everything
    }
    let z = comp.near * comp.far / (comp.far - d * (comp.far - comp.near));
    return log2(z);
}

@fragment
fn fs_composite(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let px = vec2<i32>(frag.xy - comp.origin);
    let d = textureLoad(depth_tex, px, 0);
    if d >= 1.0 {
        return comp.background;
    }
    var c = textureLoad(color_tex, px, 0).rgb;
    if comp.edl_strength > 0.0 {
        let here = log_depth(px);
        let r = comp.edl_radius;
        var sum = 0.0;
        for (var k = 0; k < 8; k = k + 1) {
            let a = f32(k) * 0.7853982;
            let off = vec2<i32>(round(vec2<f32>(cos(a), sin(a)) * r));
            sum = sum + max(0.0, here - log_depth(px + off));
        }
        c = c * exp(-sum * comp.edl_strength * 4.0);
    }
    return vec4<f32>(c, 1.0);
}
