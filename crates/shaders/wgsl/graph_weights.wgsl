// graph_weights.wgsl: from squared distances to the weighted graph.
// row_counts copies each row's neighbour count out of the search state (the CSR offsets are
// its exclusive scan); compact_rows moves capped rows from the fixed-stride search list into
// the CSR; edge_length_sum adds sqrt(d2) over each TILE of edges (the mean edge length is
// the default sigma; on a large kNN graph only the sampled rows' edges), sum_partials
// reduces such sums; edge_weights turns d2 into
// W = exp(-d2 / sigma^2) in place and sums each row into its degree, charging a loop
// budget like the searches. Mirror: graph::csr::{Graph, weigh, mean_edge_length},
// graph::sigma::{SigmaRows, knn_mean}.

// Mirror: layout::EdgeParams.
struct EdgeParams {
    row0: u32,       // first row of the chunk
    rows: u32,       // rows in the chunk
    edges: u32,      // edges in the chunk
    groups_x: u32,   // workgroups along x
    stride: u32,     // compact_rows: list capacity per row
    out_base: u32,   // edge_length_sum / sum_partials: first output slot
    budget: u32,     // edge_weights: loop iterations per invocation and pass
    sums: u32,       // sum_partials: partial sums to reduce
    sigma_scale: f32, // sigma = sums[0] * sigma_scale
    sample_k: u32,     // edge_length_sum: kNN edges per row, only sampled rows count (0: all)
    sample_block: u32, // row r is sampled when (r / sample_block) % sample_stride == 0
    sample_stride: u32,
}

// Resume state of edge_weights: (next edge, partial degree bits), per row.
struct WeightState {
    unfinished: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    rows: array<vec2<u32>>,
}

@group(0) @binding(0) var<uniform> params: EdgeParams;
@group(0) @binding(1) var<storage, read> search_state: array<vec4<u32>>; // 1 header + 2 per row
@group(0) @binding(2) var<storage, read_write> counts: array<u32>;       // n (+1)
@group(0) @binding(3) var<storage, read> offsets: array<u32>;            // n + 1
@group(0) @binding(4) var<storage, read> list: array<vec2<u32>>;         // rows * stride
@group(0) @binding(5) var<storage, read_write> edges: array<vec2<u32>>;  // chunk edges
@group(0) @binding(6) var<storage, read> sums_in: array<f32>;            // partial sums
@group(0) @binding(7) var<storage, read_write> sums_out: array<f32>;     // partial sums
@group(0) @binding(8) var<storage, read_write> degrees: array<f32>;      // n
@group(0) @binding(9) var<storage, read_write> wstate: WeightState;

var<workgroup> wg_sum: array<f32, WORKGROUP_SIZE>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn row_counts(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    counts[params.row0 + local] = search_state[1u + 2u * local + 1u].x;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn compact_rows(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    // `offsets` holds this chunk's local exclusive offsets here (params.row0 = 0).
    let dst = offsets[local];
    let len = offsets[local + 1u] - dst;
    for (var t = 0u; t < len; t = t + 1u) {
        edges[dst + t] = list[local * params.stride + t];
    }
}

fn reduce_sum(lid: u32, group: u32, v: f32) {
    wg_sum[lid] = v;
    workgroupBarrier();
    for (var s = WORKGROUP_SIZE / 2u; s > 0u; s = s >> 1u) {
        if lid < s {
            wg_sum[lid] = wg_sum[lid] + wg_sum[lid + s];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        sums_out[params.out_base + group] = wg_sum[0];
    }
}

// Whether chunk edge e counts toward sigma: every edge, or on a large kNN graph those of
// the sampled rows (Mirror: graph::sigma::SigmaRows).
fn sampled(e: u32) -> bool {
    if params.sample_k == 0u {
        return true;
    }
    let row = params.row0 + e / params.sample_k;
    return (row / params.sample_block) % params.sample_stride == 0u;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn edge_length_sum(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    let base = group * TILE + lid;
    var s = 0.0;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        let e = base + j * WORKGROUP_SIZE;
        if e < params.edges && sampled(e) {
            s = s + sqrt(bitcast<f32>(edges[e].y));
        }
    }
    reduce_sum(lid, group, s);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn sum_partials(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    let base = group * TILE + lid;
    var s = 0.0;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        let e = base + j * WORKGROUP_SIZE;
        if e < params.sums {
            s = s + sums_in[e];
        }
    }
    reduce_sum(lid, group, s);
}

// Inverse squared sigma; a zero or non-finite sigma (every edge of zero length) becomes 1,
// which gives those edges the weight exp(0) = 1.
fn inv_sigma2() -> f32 {
    let sigma = sums_in[0] * params.sigma_scale;
    if !(sigma > 0.0) || sigma > 3.0e38 {
        return 1.0;
    }
    let s2 = sigma * sigma;
    if !(s2 > 0.0) || s2 > 3.0e38 {
        return 1.0;
    }
    return 1.0 / s2;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn edge_weights(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    let i = params.row0 + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    let saved = wstate.rows[local];
    var e = max(first, saved.x);
    var degree = bitcast<f32>(saved.y);
    let inv_s2 = inv_sigma2();
    var left = params.budget;
    while e < last {
        if left == 0u {
            wstate.rows[local] = vec2<u32>(e, bitcast<u32>(degree));
            atomicAdd(&wstate.unfinished, 1u);
            return;
        }
        left = left - 1u;
        let edge = edges[e];
        let w = exp(-bitcast<f32>(edge.y) * inv_s2);
        edges[e] = vec2<u32>(edge.x, bitcast<u32>(w));
        degree = degree + w;
        e = e + 1u;
    }
    degrees[i] = degree;
    wstate.rows[local] = vec2<u32>(last, bitcast<u32>(degree));
}
