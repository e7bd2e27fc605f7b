// The point pass's finishing passes, each one full-screen triangle:
// - fs_edl (eye-dome lighting; Boucheny 2009: darken a pixel by how much nearer its
//   neighbours are, in log depth, so surfaces and silhouettes read without normals) runs
//   inside the point target, depth-tested against the point pass's depth (read only, at
//   depth 1 with "greater": only pixels a point covers are shaded) and multiplied into the
//   colour by blending. Background pixels cost nothing, which matters on lavapipe: there a
//   full-screen shader with the eye-dome loop costs ~30 ms at 1280×800 even where it
//   returns early.
// - fs_composite copies the target into the caller's pass, background where no point was
//   drawn (alpha 0: the point pass clears to transparent and writes alpha 1).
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
@group(0) @binding(1) var color_tex: texture_2d<f32>;    // fs_composite only
@group(0) @binding(2) var depth_tex: texture_depth_2d;   // fs_edl only

fn full_screen(vi: u32, z: f32) -> vec4<f32> {
    let x = f32((vi << 1u) & 2u);
    let y = f32(vi & 2u);
    return vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, z, 1.0);
}

@vertex
fn vs_full(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    return full_screen(vi, 0.0);
}

// At the far plane: with depth compare "greater" only covered pixels pass.
@vertex
fn vs_far(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    return full_screen(vi, 1.0);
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

// The eye-dome factor of a covered pixel, multiplied into its colour by the blend state.
@fragment
fn fs_edl(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let px = vec2<i32>(frag.xy);
    let here = log_depth(px);
    let r = comp.edl_radius;
    var sum = 0.0;
    for (var k = 0; k < 8; k = k + 1) {
        let a = f32(k) * 0.7853982;
        let off = vec2<i32>(round(vec2<f32>(cos(a), sin(a)) * r));
        sum = sum + max(0.0, here - log_depth(px + off));
    }
    let f = exp(-sum * comp.edl_strength * 4.0);
    return vec4<f32>(f, f, f, 1.0);
}

@fragment
fn fs_composite(@builtin(position) frag: vec4<f32>) -> @location(0) vec4<f32> {
    let px = vec2<i32>(frag.xy - comp.origin);
    let c = textureLoad(color_tex, px, 0);
    if c.a == 0.0 {
        return comp.background;
    }
    return vec4<f32>(c.rgb, 1.0);
}
