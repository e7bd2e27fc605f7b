// common.wgsl: constants and pure helpers shared by every kernel.
// Prepended to each kernel source (see crates/shaders/src/lib.rs); keep it binding-free.

// Mirror: consts::WORKGROUP_SIZE.
const WORKGROUP_SIZE: u32 = 256u;
// Mirror: consts::ITEMS_PER_THREAD. Elements one invocation handles sequentially in the
// reduce / scan / sort kernels (few barriers matter on lavapipe).
const ITEMS_PER_THREAD: u32 = 8u;
// Mirror: consts::TILE. Elements one workgroup handles in the reduce / scan / sort kernels.
const TILE: u32 = 2048u;
// Mirror: consts::NO_NEIGHBOR. Marks an empty neighbour slot.
const NO_NEIGHBOR: u32 = 0xffffffffu;

// Graph shift operators (params.op of matvec, row_norms_linear and probe_step).
// Mirror: consts::{OP_WEIGHTS, OP_TRANSITION, OP_NORMALIZED, OP_LAPLACIAN, OP_HIGH_PASS}.
const OP_WEIGHTS: u32 = 0u;
const OP_TRANSITION: u32 = 1u;
const OP_NORMALIZED: u32 = 2u;
const OP_LAPLACIAN: u32 = 3u;
const OP_HIGH_PASS: u32 = 4u;
// finish_scores' params.op: the score is the square root. Mirror: consts::FINISH_ROOT.
const FINISH_ROOT: u32 = 1u;

// Linear invocation index of a 1D problem dispatched as a 2D grid of workgroups
// (dispatch.rs splits past 65,535 groups per dimension).
fn linear_index(gid: vec3<u32>, groups_x: u32) -> u32 {
    return gid.x + gid.y * groups_x * WORKGROUP_SIZE;
}

fn linear_group(wid: vec3<u32>, groups_x: u32) -> u32 {
    return wid.x + wid.y * groups_x;
}

// Spreads the low 10 bits of x to every third bit (bit i -> bit 3i).
fn part1by2(v: u32) -> u32 {
    var x = v & 0x000003ffu;
    x = (x ^ (x << 16u)) & 0xff0000ffu;
    x = (x ^ (x << 8u)) & 0x0300f00fu;
    x = (x ^ (x << 4u)) & 0x030c30c3u;
    x = (x ^ (x << 2u)) & 0x09249249u;
    return x;
}

// Spreads the low 16 bits of x to every second bit (bit i -> bit 2i).
fn part1by1(v: u32) -> u32 {
    var x = v & 0x0000ffffu;
    x = (x | (x << 8u)) & 0x00ff00ffu;
    x = (x | (x << 4u)) & 0x0f0f0f0fu;
    x = (x | (x << 2u)) & 0x33333333u;
    x = (x | (x << 1u)) & 0x55555555u;
    return x;
}

fn axis_of(c: vec3<u32>, a: u32) -> u32 {
    if a == 0u { return c.x; }
    if a == 1u { return c.y; }
    return c.z;
}

// Morton (Z-order) code of fine cell c on a grid with bits.xyz bits per axis (sum <= 32).
// Axes with fewer bits run out first: the low 3*b1 bits interleave all three axes, the next
// 2*(b2-b1) bits the two larger axes, the rest the largest axis alone. `order` lists the
// axes by increasing bit count. Mirror: graph::cpu::grid_hash::morton.
fn morton(c: vec3<u32>, bits: vec4<u32>, order: vec4<u32>) -> u32 {
    let b1 = axis_of(bits.xyz, order.x);
    let b2 = axis_of(bits.xyz, order.y);
    let m1 = (1u << b1) - 1u;
    var code = part1by2(c.x & m1) | (part1by2(c.y & m1) << 1u) | (part1by2(c.z & m1) << 2u);
    let s2 = 3u * b1;
    let p = axis_of(c, order.y) >> b1;
    let q = axis_of(c, order.z) >> b1;
    let d2 = b2 - b1;
    if s2 < 32u && d2 > 0u {
        let m2 = (1u << d2) - 1u;
        code = code | ((part1by1(p & m2) | (part1by1(q & m2) << 1u)) << s2);
    }
    let s3 = s2 + 2u * d2;
    if s3 < 32u {
        code = code | ((q >> d2) << s3);
    }
    return code;
}

// Number of low code bits that vary inside one cell of level l (cells 2^l fine cells wide).
fn level_shift(l: u32, bits: vec4<u32>) -> u32 {
    return min(l, bits.x) + min(l, bits.y) + min(l, bits.z);
}

// Continuous position in fine-cell units (0 at the grid origin). Multiply, never divide:
// WGSL division is not correctly rounded, and the CPU mirror must see the same cells.
fn grid_coord(p: vec3<f32>, origin: vec3<f32>, inv_h0: f32) -> vec3<f32> {
    return (p - origin) * inv_h0;
}

// Fine cell of a grid coordinate, clamped into the grid. Mirror: graph::cpu::grid_hash::fine_cell.
fn fine_cell(g: vec3<f32>, bits: vec4<u32>) -> vec3<u32> {
    let top = vec3<f32>(f32((1u << bits.x) - 1u), f32((1u << bits.y) - 1u), f32((1u << bits.z) - 1u));
    let c = clamp(floor(g), vec3<f32>(0.0), top);
    return vec3<u32>(c);
}

// 1 / sqrt(d) of a degree, 0 for an isolated point (the normalised operators' rule).
// Mirror: filter::ops (inv_sqrt in the CPU mirrors).
fn inv_sqrt_degree(d: f32) -> f32 {
    if d > 0.0 {
        return inverseSqrt(d);
    }
    return 0.0;
}

// PCG hash (Jarzynski and Olano, "Hash Functions for GPU Rendering", JCGT 2020): the
// counter-based generator of every sampler. Mirror: gpu::random.
fn pcg_hash(v: u32) -> u32 {
    let state = v * 747796405u + 2891336453u;
    let word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// 32 random bits for counter i of the stream keyed by (k0, k1) (keys derived on the host
// from the seed and the stream number).
fn random_u32(k0: u32, k1: u32, i: u32) -> u32 {
    return pcg_hash(pcg_hash(i ^ k0) ^ k1);
}

// Uniform in (0, 1): an odd multiple of 2^-24, never 0 or 1, exact in f32.
fn unit_open(bits: u32) -> f32 {
    return f32(((bits >> 9u) << 1u) | 1u) * 5.9604645e-8;
}
