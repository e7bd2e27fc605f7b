// sample.wgsl: drawing from the hierarchical CDF (cdf.wgsl). A draw descends from the top
// level (one tile) to the points: at each level a binary search finds the first element
// of the chosen tile whose local CDF exceeds the target. draw_iid takes a fresh uniform per
// level (P(i) = P(tile) P(i | tile), exactly the distribution); draw_systematic carries one
// global position down, subtracting the chosen element's start at each level. draw_keys
// writes sort keys for the key-based samplers: Efraimidis-Spirakis keys -ln(u) / w
// (distinct, uniform), or the inverted bits of the score (top), with the point index as
// payload for the radix sort. Mirror: sample::cpu.

// Mirror: layout::SampleParams.
struct SampleParams {
    n: u32,            // points
    draws: u32,        // M
    levels: u32,       // CDF levels (1 to 4)
    groups_x: u32,     // workgroups along x
    len: vec4<u32>,    // elements of levels 0..3
    key0: u32,         // generator key of this dispatch's stream
    key1: u32,
    mode: u32,         // draw_keys: 0 = distinct, 1 = top, 2 = uniform
    _pad0: u32,
    offset: f32,       // draw_systematic: the uniform offset in (0, 1)
    _pad1: u32,
    _pad2: u32,
    _pad3: u32,
}

@group(0) @binding(0) var<uniform> params: SampleParams;
@group(0) @binding(1) var<storage, read> cdf0: array<f32>;
@group(0) @binding(2) var<storage, read> cdf1: array<f32>;
@group(0) @binding(3) var<storage, read> cdf2: array<f32>;
@group(0) @binding(4) var<storage, read> cdf3: array<f32>;
@group(0) @binding(5) var<storage, read_write> drawn: array<u32>;   // M point indices
@group(0) @binding(6) var<storage, read> weights: array<f32>;       // n (draw_keys)
@group(0) @binding(7) var<storage, read_write> keys: array<u32>;    // n (draw_keys)
@group(0) @binding(8) var<storage, read_write> vals: array<u32>;    // n (draw_keys)

fn cdf_at(level: u32, i: u32) -> f32 {
    switch level {
        case 0u: { return cdf0[i]; }
        case 1u: { return cdf1[i]; }
        case 2u: { return cdf2[i]; }
        default: { return cdf3[i]; }
    }
}

// Largest f32 below a positive x.
fn below(x: f32) -> f32 {
    return bitcast<f32>(bitcast<u32>(x) - 1u);
}

// First element of [lo, hi) whose CDF exceeds t (t below the tile's total).
fn search(level: u32, lo_in: u32, hi_in: u32, t: f32) -> u32 {
    var lo = lo_in;
    var hi = hi_in - 1u;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if cdf_at(level, mid) > t {
            hi = mid;
        } else {
            lo = mid + 1u;
        }
    }
    return lo;
}

fn tile_end(level: u32, tile: u32) -> u32 {
    return min((tile + 1u) * TILE, params.len[level]);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn draw_iid(@builtin(global_invocation_id) gid: vec3<u32>) {
    let d = linear_index(gid, params.groups_x);
    if d >= params.draws {
        return;
    }
    var e = 0u;
    for (var l = params.levels; l > 0u; l = l - 1u) {
        let level = l - 1u;
        let lo = e * TILE;
        let hi = tile_end(level, e);
        let total = cdf_at(level, hi - 1u);
        // One uniform per (draw, level): counter d * 4 + level.
        let u = unit_open(random_u32(params.key0, params.key1, d * 4u + level));
        let t = min(u * total, below(total));
        e = search(level, lo, hi, t);
    }
    drawn[d] = e;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn draw_systematic(@builtin(global_invocation_id) gid: vec3<u32>) {
    let d = linear_index(gid, params.groups_x);
    if d >= params.draws {
        return;
    }
    let top = params.levels - 1u;
    var t = (f32(d) + params.offset) / f32(params.draws) * cdf_at(top, params.len[top] - 1u);
    var e = 0u;
    for (var l = params.levels; l > 0u; l = l - 1u) {
        let level = l - 1u;
        let lo = e * TILE;
        let hi = tile_end(level, e);
        t = clamp(t, 0.0, below(cdf_at(level, hi - 1u)));
        e = search(level, lo, hi, t);
        if e > lo {
            t = t - cdf_at(level, e - 1u);
        }
    }
    drawn[d] = e;
}

// -ln(u) for u in (0, 1); near 1 by its series, where log's absolute error would dominate.
fn neg_log(u: f32) -> f32 {
    let v = 1.0 - u;
    if v < 0.015625 {
        return v + v * v * (0.5 + v * (0.33333334 + v * (0.25 + v * 0.2)));
    }
    return -log(u);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn draw_keys(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    let w = weights[i];
    var key = 0x7f800000u;
    if params.mode == 1u {
        key = ~bitcast<u32>(max(w, 0.0));
    } else {
        let e = neg_log(unit_open(random_u32(params.key0, params.key1, i)));
        if params.mode == 2u {
            key = bitcast<u32>(e);
        } else if w > 0.0 {
            key = bitcast<u32>(e / w);
        }
    }
    keys[i] = key;
    vals[i] = i;
}
