// sample.wgsl: drawing from the hierarchical CDF (the general scan's hierarchical mode,
// gscan_local in scan.wgsl, inclusive). A draw descends from the top
// level (one tile) to the points: at each level a binary search finds the first element
// of the chosen tile whose local CDF exceeds the target. iid takes a fresh uniform per
// level (P(i) = P(tile) P(i | tile), exactly the distribution); systematic carries one
// global position down, subtracting the chosen element's start at each level. Level 0 may
// span several buffers (chunks of whole tiles), so a draw runs in two steps: draw_tiles
// descends the levels above 0 and writes each draw's level-0 tile (and, for systematic,
// the remaining position); draw_points then runs once per chunk and finishes the draws
// whose tile lies in that chunk. draw_keys writes sort keys for the key-based samplers:
// Efraimidis-Spirakis keys, ordered as -ln(u) / w (distinct, uniform: its log2 in fixed
// point, integer arithmetic only), or the inverted bits of the score (top). mark_indices
// sets a flag bit for the points of a list of indices (a
// renderer's sample flags). map_draws turns draws of the stratified sampler, positions in
// the spatial order, into point indices. Mirror: sample::cpu.

// params.mode of draw_keys, params.mark_bit of draw_keys and of draw_tiles / draw_points.
// Mirror: consts::{KEYS_DISTINCT, KEYS_TOP, KEYS_UNIFORM, KEYS_WITH_INDICES, DRAW_SYSTEMATIC}.
const KEYS_DISTINCT: u32 = 0u;
const KEYS_TOP: u32 = 1u;
const KEYS_UNIFORM: u32 = 2u;
const KEYS_WITH_INDICES: u32 = 1u;
const DRAW_SYSTEMATIC: u32 = 1u;

// Mirror: layout::SampleParams.
struct SampleParams {
    n: u32,            // points (draw_keys: of this chunk)
    draws: u32,        // M
    levels: u32,       // CDF levels (1 to 4)
    groups_x: u32,     // workgroups along x
    len: vec4<u32>,    // elements of levels 0..3 (level 0: all chunks)
    key0: u32,         // generator key of this dispatch's stream
    key1: u32,
    mode: u32,         // draw_keys: KEYS_DISTINCT, KEYS_TOP or KEYS_UNIFORM
    draw: u32,         // draw_tiles / draw_points: DRAW_SYSTEMATIC, else i.i.d.
    offset: f32,       // systematic: the uniform offset in (0, 1)
    base: u32,         // global index of this chunk's element 0
    tile_base: u32,    // global level-0 tile of this chunk's first tile
    chunk_len: u32,    // elements of this chunk
    keys_out: u32,     // draw_keys: KEYS_WITH_INDICES, else the keys alone
    mark_bit: u32,     // mark_indices: the bit set in marks
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: SampleParams;
@group(0) @binding(1) var<storage, read> cdf0: array<f32>;          // level 0 (one chunk)
@group(0) @binding(2) var<storage, read> cdf1: array<f32>;
@group(0) @binding(3) var<storage, read> cdf2: array<f32>;
@group(0) @binding(4) var<storage, read> cdf3: array<f32>;
@group(0) @binding(5) var<storage, read_write> drawn: array<u32>;   // M point indices
@group(0) @binding(6) var<storage, read> weights: array<f32>;       // n (draw_keys)
@group(0) @binding(7) var<storage, read_write> keys: array<u32>;    // n (draw_keys)
@group(0) @binding(8) var<storage, read_write> vals: array<u32>;    // n (draw_keys)
@group(0) @binding(9) var<storage, read_write> tile_of: array<u32>; // M: level-0 tile of each draw
@group(0) @binding(10) var<storage, read_write> resid: array<f32>;  // M: systematic position in it
@group(0) @binding(11) var<storage, read_write> marks: array<atomic<u32>>; // n flags (mark_indices)
@group(0) @binding(12) var<storage, read> order: array<u32>;        // n: position -> point (map_draws)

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
fn draw_tiles(@builtin(global_invocation_id) gid: vec3<u32>) {
    let d = linear_index(gid, params.groups_x);
    if d >= params.draws {
        return;
    }
    let top = params.levels - 1u;
    var t = 0.0;
    if params.draw == DRAW_SYSTEMATIC {
        t = (f32(d) + params.offset) / f32(params.draws) * cdf_at(top, params.len[top] - 1u);
    }
    var e = 0u;
    for (var level = top; level > 0u; level = level - 1u) {
        let lo = e * TILE;
        let hi = tile_end(level, e);
        if params.draw == DRAW_SYSTEMATIC {
            t = clamp(t, 0.0, below(cdf_at(level, hi - 1u)));
        } else {
            let total = cdf_at(level, hi - 1u);
            // One uniform per (draw, level): counter d * 4 + level.
            let u = unit_open(random_u32(params.key0, params.key1, d * 4u + level));
            t = min(u * total, below(total));
        }
        e = search(level, lo, hi, t);
        if params.draw == DRAW_SYSTEMATIC && e > lo {
            t = t - cdf_at(level, e - 1u);
        }
    }
    tile_of[d] = e;
    resid[d] = t;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn draw_points(@builtin(global_invocation_id) gid: vec3<u32>) {
    let d = linear_index(gid, params.groups_x);
    if d >= params.draws {
        return;
    }
    let tile = tile_of[d];
    if tile < params.tile_base || tile - params.tile_base >= (params.chunk_len + TILE - 1u) / TILE {
        return;
    }
    let lo = (tile - params.tile_base) * TILE;
    let hi = min(lo + TILE, params.chunk_len);
    let total = cdf0[hi - 1u];
    var t = 0.0;
    if params.draw == DRAW_SYSTEMATIC {
        t = clamp(resid[d], 0.0, below(total));
    } else {
        let u = unit_open(random_u32(params.key0, params.key1, d * 4u));
        t = min(u * total, below(total));
    }
    drawn[d] = params.base + search(0u, lo, hi, t);
}

// The Efraimidis-Spirakis keys in integer arithmetic only, so every device computes the same
// bits as the CPU (sample::random): WGSL's log and f32 division are not correctly rounded,
// and a driver may fuse a * b + c. Mirror: sample::random::{log2_fix, es_key, ...}.

// The polynomials of pcresample_shaders::log2 (LOG2_POLY, PHI_POLY): component p of Lk
// (Pk) multiplies s^k on piece p, in units of 2^-30. Constants, not tables: lavapipe runs
// each lane's load on its own.
const L0 = vec4<i32>(2, 345667661, 628098704, 866890748);
const L1 = vec4<i32>(387270421, 309816382, 258180328, 221297427);
const L2 = vec4<i32>(-48407518, -30981331, -21514934, -15806925);
const L3 = vec4<i32>(8060192, 4128997, 2389985, 1505217);
const L4 = vec4<i32>(-1489159, -614064, -297136, -160688);
const L5 = vec4<i32>(265325, 90487, 37250, 17506);
const L6 = vec4<i32>(-31602, -9429, -3450, -1459);
const P0 = vec4<i32>(1, 102274831, 217483427, 349805010);
const P1 = vec4<i32>(96817625, 108186932, 122909195, 142818056);
const P2 = vec4<i32>(5042594, 6411589, 8456982, 11728553);
const P3 = vec4<i32>(378140, 548652, 842878, 1399831);
const P4 = vec4<i32>(33110, 55026, 99105, 199782);
const P5 = vec4<i32>(2907, 5357, 10678, 23213);
const P6 = vec4<i32>(454, 1041, 2744, 8810);

// floor(y s / 2^32), exactly, from 16-bit halves (WGSL has no 64-bit integers).
fn mul_high(y: i32, s: u32) -> i32 {
    let a = bitcast<u32>(y);
    let a0 = a & 0xffffu;
    let a1 = a >> 16u;
    let s0 = s & 0xffffu;
    let s1 = s >> 16u;
    let mid = a1 * s0 + ((a0 * s0) >> 16u);
    let mid2 = a0 * s1 + (mid & 0xffffu);
    let high = a1 * s1 + (mid >> 16u) + (mid2 >> 16u);
    // For y < 0, a = y + 2^32, so a s / 2^32 = y s / 2^32 + s.
    return bitcast<i32>(high - select(0u, s, y < 0));
}

// Coefficient k on piece p of log2(1 + t) (phi false) or phi (phi true).
fn coef(l: vec4<i32>, q: vec4<i32>, p: u32, phi: bool) -> i32 {
    let c = select(l, q, phi);
    return select(select(c.x, c.y, p == 1u), select(c.z, c.w, p == 3u), p >= 2u);
}

// The polynomial of piece p at s / 2^32, in units of 2^-30 (Horner, each product floored).
fn poly(p: u32, s: u32, phi: bool) -> i32 {
    var y = coef(L6, P6, p, phi);
    y = coef(L5, P5, p, phi) + mul_high(y, s);
    y = coef(L4, P4, p, phi) + mul_high(y, s);
    y = coef(L3, P3, p, phi) + mul_high(y, s);
    y = coef(L2, P2, p, phi) + mul_high(y, s);
    y = coef(L1, P1, p, phi) + mul_high(y, s);
    return coef(L0, P0, p, phi) + mul_high(y, s);
}

// log2(x / 2^31) in units of 2^-30, in [0, 2^30], for x >= 2^31: piece = the two bits
// below the leading one, s = the bits below those.
fn log2_fix(x: u32) -> u32 {
    return u32(clamp(poly((x >> 29u) & 3u, x << 3u, false), 0, 1 << 30));
}

// log2(x) in units of 2^-23 (rounded) for x > 0.
fn log2_int(x: u32) -> u32 {
    let z = countLeadingZeros(x);
    return ((31u - z) << 23u) + ((log2_fix(x << z) + 64u) >> 7u);
}

// log2(-ln(u)) in units of 2^-23 (i32 bits) for u = unit_open(bits) = j 2^-24: below 1/2,
// log2(24 - log2 j) + log2(ln 2); above, with k = 2^24 - j, log2 k - 24 + phi(k 2^-24).
// The halves are chosen by select (the same operations for every u).
fn log2_neg_ln(bits: u32) -> u32 {
    let j = ((bits >> 9u) << 1u) | 1u;
    let k = (1u << 24u) - j;
    let hi = j > (1u << 23u);
    let s = select(j, k, hi);
    let zs = countLeadingZeros(s);
    let y = ((31u - zs) << 26u) + ((log2_fix(s << zs) + 8u) >> 4u); // log2 j or log2 k, 2^-26
    let l = (24u << 26u) - y;
    let zl = countLeadingZeros(l);
    let n = l << zl;
    let f = poly(select((n >> 29u) & 3u, k >> 21u, hi), select(n << 3u, k << 11u, hi), hi);
    let q = (u32(max(f, 0)) + 64u) >> 7u;
    let above = ((y + 4u) >> 3u) - (24u << 23u);
    let below = ((31u - zl) << 23u) - (26u << 23u) - 4435614u; // log2(ln 2) 2^23 = -4435614
    return select(below, above, hi) + q;
}

// log2(w) in units of 2^-23 (i32 bits) for w > 0 finite, subnormals included.
fn log2_weight(w: f32) -> u32 {
    let b = bitcast<u32>(w);
    let e = b >> 23u;
    let m = b & 0x7fffffu;
    if e == 0u {
        return log2_int(m) - (149u << 23u);
    }
    return (e << 23u) - (127u << 23u) + ((log2_fix(0x80000000u | (m << 8u)) + 64u) >> 7u);
}

// log2(-ln(u) / w) 2^23 + KEY_BIAS: in (8, 314) 2^23, ordered as -ln(u) / w.
const KEY_BIAS: u32 = 1342177280u; // 160 << 23

@compute @workgroup_size(WORKGROUP_SIZE)
fn draw_keys(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.n {
        return;
    }
    let i = params.base + local;
    let w = weights[local];
    var key = 0xffffffffu;
    if params.mode == KEYS_TOP {
        key = ~bitcast<u32>(max(w, 0.0));
    } else {
        let e = log2_neg_ln(random_u32(params.key0, params.key1, i));
        if params.mode == KEYS_UNIFORM {
            key = e + KEY_BIAS;
        } else if w > 0.0 {
            key = e - log2_weight(w) + KEY_BIAS;
        }
    }
    keys[local] = key;
    if params.keys_out == KEYS_WITH_INDICES {
        vals[local] = i;
    }
}

// flags[drawn[k]] |= params.mark_bit for k < params.draws (atomic: a list may repeat a point).
@compute @workgroup_size(WORKGROUP_SIZE)
fn mark_indices(@builtin(global_invocation_id) gid: vec3<u32>) {
    let k = linear_index(gid, params.groups_x);
    if k >= params.draws {
        return;
    }
    atomicOr(&marks[drawn[k]], params.mark_bit);
}

// drawn[d] = order[drawn[d]] for the M draws.
@compute @workgroup_size(WORKGROUP_SIZE)
fn map_draws(@builtin(global_invocation_id) gid: vec3<u32>) {
    let d = linear_index(gid, params.groups_x);
    if d >= params.draws {
        return;
    }
    drawn[d] = order[drawn[d]];
}
