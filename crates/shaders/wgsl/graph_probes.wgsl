// graph_probes.wgsl: graph filters applied to a block of random probe vectors at once
// (probe-major: entry r * n + i is probe r at point i, cell order), for the quantities
// that need h(A) itself rather than h(A) X: the row norms |h(A)_i|^2 of a polynomial and
// the leverage scores of the ideal low-pass (Chebyshev recurrence).
// probe_init: out = z (random +-1 from the point's input index and the probe number, or
//   with params.source = PROBE_SIGNAL a given signal read from u), acc = gamma z.
// probe_step: out = alpha (A u) + beta out; acc = acc + gamma out (A from params.op:
//   0 W, 1 D^-1 W, 2 D^-1/2 W D^-1/2, 3 D - W as sum_j W_ij (u_i - u_j)). One edge chunk
//   of rows per dispatch; a row longer than the loop budget is counted in `status`.
// probe_moment: partials[slot * groups + g] += sum over workgroup g of z . u (z in acc),
//   the Chebyshev moments z^T T_k(A) z of the eigenvalue count.
// probe_square: score_i += inv_probes * sum_r acc_(r,i)^2.
// gram_partials: per-workgroup sums of x, y, z and their products (the 3x3 Gram matrix of
//   the coordinates, for their spectral norm).
// Mirror: filter::probes::cpu and filter::signals::spectral_norm.

// params.source of probe_init. Mirror: consts::{PROBE_RANDOM, PROBE_SIGNAL}.
const PROBE_RANDOM: u32 = 0u;
const PROBE_SIGNAL: u32 = 1u;

// Mirror: layout::ProbeParams.
struct ProbeParams {
    row0: u32,        // first row of the chunk (probe_step)
    rows: u32,        // probe_step: rows in the chunk (the others cover n points)
    groups_x: u32,    // workgroups along x
    budget: u32,      // longest row computed
    n: u32,           // points
    block: u32,       // probes in this block
    op: u32,          // the shift operator, see above
    first_probe: u32, // global number of the block's first probe
    k0: u32,          // generator key
    k1: u32,
    slot: u32,        // probe_moment: moment slot
    groups: u32,      // probe_moment: workgroups of one moment
    alpha: f32,
    beta: f32,
    gamma: f32,
    inv_probes: f32,  // probe_square: 1 / number of probes
    source: u32,      // probe_init: PROBE_RANDOM or PROBE_SIGNAL (read from u)
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: ProbeParams;
@group(0) @binding(1) var<storage, read> offsets: array<u32>;             // n + 1, global
@group(0) @binding(2) var<storage, read> edges: array<vec2<u32>>;         // chunk: (j, bits of W)
@group(0) @binding(3) var<storage, read> degrees: array<f32>;             // n
@group(0) @binding(4) var<storage, read> u: array<f32>;                   // block * n
@group(0) @binding(5) var<storage, read_write> out: array<f32>;           // block * n
@group(0) @binding(6) var<storage, read_write> acc: array<f32>;           // block * n
@group(0) @binding(7) var<storage, read_write> status: array<atomic<u32>>; // [0]: rows too long
@group(0) @binding(8) var<storage, read> perm: array<u32>;                // n: cell -> input
@group(0) @binding(9) var<storage, read_write> partials: array<f32>;      // slots * groups
@group(0) @binding(10) var<storage, read_write> score: array<f32>;        // n
@group(0) @binding(11) var<storage, read> xs: array<f32>;                 // n
@group(0) @binding(12) var<storage, read> ys: array<f32>;                 // n
@group(0) @binding(13) var<storage, read> zs: array<f32>;                 // n

const GRAM_TERMS: u32 = 9u;
var<workgroup> shared_sum: array<f32, WORKGROUP_SIZE>;
var<workgroup> shared_gram: array<array<f32, 9>, WORKGROUP_SIZE>;

// +1 or -1 for probe r at input point i. Mirror: filter::probes::probe_sign.
fn probe_sign(r: u32, i: u32) -> f32 {
    let bits = random_u32(params.k0 ^ pcg_hash(r), params.k1, i);
    return select(-1.0, 1.0, (bits >> 31u) == 1u);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_init(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = linear_index(gid, params.groups_x);
    if t >= params.n * params.block {
        return;
    }
    let i = t % params.n;
    let r = t / params.n;
    var z = probe_sign(params.first_probe + r, perm[i]);
    if params.source == PROBE_SIGNAL {
        // A given signal (cell order, in u) instead of a random probe.
        z = u[t];
    }
    out[t] = z;
    acc[t] = params.gamma * z;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_step(@builtin(global_invocation_id) gid: vec3<u32>) {
    let t = linear_index(gid, params.groups_x);
    if t >= params.rows * params.block {
        return;
    }
    let local = t % params.rows;
    let r = t / params.rows;
    let i = params.row0 + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    if last - first > params.budget {
        if r == 0u {
            atomicAdd(&status[0], 1u);
        }
        return;
    }
    let base = r * params.n;
    let ui = u[base + i];
    var sum = 0.0;
    var wsum = 0.0;
    for (var e = first; e < last; e = e + 1u) {
        let edge = edges[e];
        let j = edge.x;
        let w = bitcast<f32>(edge.y);
        sum = sum + op_term(params.op, w, ui, u[base + j], j);
        wsum = wsum + w;
    }
    let au = op_finish(params.op, sum, wsum, i);
    let v = params.alpha * au + params.beta * out[base + i];
    out[base + i] = v;
    acc[base + i] = acc[base + i] + params.gamma * v;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_moment(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let g = linear_group(wid, params.groups_x);
    let items = params.n * params.block;
    let start = (g * WORKGROUP_SIZE + lid.x) * ITEMS_PER_THREAD;
    var s = 0.0;
    for (var k = 0u; k < ITEMS_PER_THREAD; k = k + 1u) {
        let t = start + k;
        if t < items {
            s = s + acc[t] * u[t];
        }
    }
    shared_sum[lid.x] = s;
    workgroupBarrier();
    for (var half = WORKGROUP_SIZE / 2u; half > 0u; half = half / 2u) {
        if lid.x < half {
            shared_sum[lid.x] = shared_sum[lid.x] + shared_sum[lid.x + half];
        }
        workgroupBarrier();
    }
    if lid.x == 0u && g < params.groups {
        let at = params.slot * params.groups + g;
        partials[at] = partials[at] + shared_sum[0];
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn probe_square(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    var s = 0.0;
    for (var r = 0u; r < params.block; r = r + 1u) {
        let v = acc[r * params.n + i];
        s = s + v * v;
    }
    score[i] = score[i] + params.inv_probes * s;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gram_partials(
    @builtin(local_invocation_id) lid: vec3<u32>,
    @builtin(workgroup_id) wid: vec3<u32>,
) {
    let g = linear_group(wid, params.groups_x);
    let start = (g * WORKGROUP_SIZE + lid.x) * ITEMS_PER_THREAD;
    var t = array<f32, 9>(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (var k = 0u; k < ITEMS_PER_THREAD; k = k + 1u) {
        let i = start + k;
        if i < params.n {
            let p = vec3<f32>(xs[i], ys[i], zs[i]);
            t[0] = t[0] + p.x;
            t[1] = t[1] + p.y;
            t[2] = t[2] + p.z;
            t[3] = t[3] + p.x * p.x;
            t[4] = t[4] + p.x * p.y;
            t[5] = t[5] + p.x * p.z;
            t[6] = t[6] + p.y * p.y;
            t[7] = t[7] + p.y * p.z;
            t[8] = t[8] + p.z * p.z;
        }
    }
    shared_gram[lid.x] = t;
    workgroupBarrier();
    for (var half = WORKGROUP_SIZE / 2u; half > 0u; half = half / 2u) {
        if lid.x < half {
            for (var m = 0u; m < GRAM_TERMS; m = m + 1u) {
                shared_gram[lid.x][m] = shared_gram[lid.x][m] + shared_gram[lid.x + half][m];
            }
        }
        workgroupBarrier();
    }
    if lid.x == 0u && g < params.groups {
        for (var m = 0u; m < GRAM_TERMS; m = m + 1u) {
            partials[g * GRAM_TERMS + m] = shared_gram[0][m];
        }
    }
}
