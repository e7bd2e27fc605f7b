// Point sprites by vertex pulling: sprite k is vertices 3k..3k+2 of one non-instanced draw
// (lavapipe pays a fixed cost per instance, about a microsecond, so true instancing of
// 3-vertex sprites is several times slower there), one triangle each enclosing the sprite's
// square (the rest discarded: half the triangle setups of a quad), sized in pixels in
// screen space, depth-tested. The point sprite k draws is k itself (select 0), order[k]
// (select 1: a sample's indices or a progressive LOD prefix), or k * stride (select 2). Colour from the score through the colour-map
// table, the point's packed RGB, its sampled flag or its filter-bank band.
// Mirror: render/uniforms.rs `ViewUniform` (112 bytes).

struct View {
    view_proj: mat4x4<f32>,
    viewport: vec2<f32>,     // this view's size in pixels
    point_size: f32,         // sprite diameter in pixels
    color_mode: u32,         // 0 score, 1 rgb, 2 sampled, 3 band
    score_lo: f32,           // score (or log score) mapped to table entry 0
    score_hi: f32,           // ... and to entry 255
    log_scale: u32,          // 1: map log(score)
    select: u32,             // 0 all, 1 order buffer, 2 stride
    stride: u32,
    highlight: u32,          // 1: fade points without sample_bit
    sample_bit: u32,         // flag bit meaning "in this view's sample"
    round: u32,              // 1: discard outside the disc, shade as a sphere
};

@group(0) @binding(0) var<uniform> view: View;
@group(0) @binding(1) var<storage, read> lut: array<vec4<f32>>;       // 256 colours
@group(1) @binding(0) var<storage, read> positions: array<f32>;       // 3 N
@group(1) @binding(1) var<storage, read> scores: array<f32>;          // N
@group(1) @binding(2) var<storage, read> flags: array<u32>;           // N: bit 0 graph sample, bit 1 uniform sample, bits 8..15 band + 1
@group(1) @binding(3) var<storage, read> rgb: array<u32>;             // N: packed RGBA8
@group(2) @binding(0) var<storage, read> order: array<u32>;           // point indices

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) color: vec3<f32>,
    @location(1) corner: vec2<f32>,
};

fn band_color(b: u32) -> vec3<f32> {
    switch b % 6u {
        case 0u: { return vec3<f32>(0.90, 0.30, 0.10); }
        case 1u: { return vec3<f32>(0.15, 0.55, 0.95); }
        case 2u: { return vec3<f32>(0.20, 0.80, 0.30); }
        case 3u: { return vec3<f32>(0.85, 0.20, 0.80); }
        case 4u: { return vec3<f32>(0.95, 0.85, 0.15); }
        default: { return vec3<f32>(0.10, 0.85, 0.85); }
    }
}

@vertex
fn vs_main(@builtin(vertex_index) v: u32) -> VsOut {
    let ii = v / 3u;
    let vi = v - 3u * ii;
    var p = ii;
    if view.select == 1u {
        p = order[ii];
    } else if view.select == 2u {
        p = ii * view.stride;
    }
    let pos = vec3<f32>(positions[3u * p], positions[3u * p + 1u], positions[3u * p + 2u]);
    var corners = array<vec2<f32>, 3>(vec2<f32>(-1.0, -1.0), vec2<f32>(3.0, -1.0), vec2<f32>(-1.0, 3.0));
    let corner = corners[vi];
    let f = flags[p];
    let in_sample = (f & view.sample_bit) != 0u;

    var color: vec3<f32>;
    if view.color_mode == 0u {
        var s = scores[p];
        if view.log_scale == 1u {
            s = log(max(s, 1e-30));
        }
        let t = clamp((s - view.score_lo) / max(view.score_hi - view.score_lo, 1e-30), 0.0, 1.0);
        color = lut[u32(t * 255.0 + 0.5)].rgb;
    } else if view.color_mode == 1u {
        color = unpack4x8unorm(rgb[p]).rgb;
    } else if view.color_mode == 2u {
        color = select(vec3<f32>(0.55, 0.57, 0.62), vec3<f32>(1.0, 0.45, 0.05), in_sample);
    } else {
        let band = (f >> 8u) & 255u;
        color = select(vec3<f32>(0.45, 0.45, 0.48), band_color(band - 1u), band > 0u);
    }

    var clip = view.view_proj * vec4<f32>(pos, 1.0);
    var size = view.point_size;
    if view.highlight == 1u {
        if in_sample {
            size = size * 1.5 + 1.0;
            clip.z = clip.z - 2e-4 * clip.w;   // drawn over its faded neighbours
        } else {
            color = mix(color, vec3<f32>(0.5, 0.5, 0.5), 0.75) * 0.7;
        }
    }
    clip = vec4<f32>(clip.xy + corner * size / view.viewport * clip.w, clip.z, clip.w);
    var out: VsOut;
    out.clip = clip;
    out.color = color;
    out.corner = corner;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    var c = in.color;
    if max(in.corner.x, in.corner.y) > 1.0 {
        discard;
    }
    if view.round == 1u {
        let r2 = dot(in.corner, in.corner);
        if r2 > 1.0 {
            discard;
        }
        c = c * (0.6 + 0.4 * sqrt(1.0 - r2));
    }
    return vec4<f32>(c, 1.0);
}
