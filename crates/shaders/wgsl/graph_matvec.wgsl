// graph_matvec.wgsl: y = A x for one signal (one f32 per point, cell order) with a graph
// shift operator A, fused with Horner's step of a polynomial filter: out = A y + h x.
// Operators (params.op): 0 W; 1 transition D^-1 W; 2 normalised D^-1/2 W D^-1/2;
// 3 Laplacian D - W, as sum_j W_ij (y_i - y_j); 4 the high-pass response of the transition
// matrix, sum_j A_ij (y_i - y_j) (difference forms avoid f32 cancellation). A row longer
// than the loop budget is not computed: it is counted in `status` and the host reports it.
// row_norms_linear writes the row norms of a one- or two-tap polynomial (the low-pass
// F = I + D^-1/2 W D^-1/2 among them: 1 + sum_j W_ij^2 / (d_i d_j)); add_squares
// accumulates w * v_i^2 into an f32 array; gather puts a signal given in input order into
// cell order; finish_scores turns accumulated values (cell order) into scores in input
// order. Mirror: filter::ops::cpu, filter::cpu and filter::Finish.

// Mirror: layout::MatvecParams.
struct MatvecParams {
    row0: u32,       // first row of the chunk
    rows: u32,       // rows (points) from row0: one edge chunk, or every point (row0 = 0)
    groups_x: u32,   // workgroups along x
    budget: u32,     // longest row computed
    op: u32,         // the operator, see above
    _pad0: u32,
    h: f32,          // Horner coefficient of x
    weight: f32,     // add_squares: the weight
}

@group(0) @binding(0) var<uniform> params: MatvecParams;
@group(0) @binding(1) var<storage, read> offsets: array<u32>;            // n + 1, global
@group(0) @binding(2) var<storage, read> edges: array<vec2<u32>>;        // chunk: (j, bits of W)
@group(0) @binding(3) var<storage, read> degrees: array<f32>;            // n
@group(0) @binding(4) var<storage, read> x: array<f32>;                  // n
@group(0) @binding(5) var<storage, read> y: array<f32>;                  // n
@group(0) @binding(6) var<storage, read_write> out: array<f32>;          // n
@group(0) @binding(7) var<storage, read_write> status: array<atomic<u32>>; // [0]: rows too long
@group(0) @binding(8) var<storage, read> perm: array<u32>;               // n: cell -> input

@compute @workgroup_size(WORKGROUP_SIZE)
fn matvec(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    let i = params.row0 + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    if last - first > params.budget {
        atomicAdd(&status[0], 1u);
        return;
    }
    let yi = y[i];
    var acc = 0.0;
    var wsum = 0.0;
    for (var e = first; e < last; e = e + 1u) {
        let edge = edges[e];
        let j = edge.x;
        let w = bitcast<f32>(edge.y);
        acc = acc + op_term(params.op, w, yi, y[j], j);
        wsum = wsum + w;
    }
    out[i] = op_finish(params.op, acc, wsum, i) + params.h * x[i];
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn add_squares(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.rows {
        return;
    }
    let v = x[i];
    out[i] = out[i] + params.weight * v * v;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gather(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.rows {
        return;
    }
    out[i] = x[perm[i]];
}

// Scores from the accumulated values, in input order: out[perm[i]] = t, or sqrt(t) when
// params.op = FINISH_ROOT, with t = x_i * params.weight. Mirror: filter::Finish::value.
@compute @workgroup_size(WORKGROUP_SIZE)
fn finish_scores(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.rows {
        return;
    }
    let t = x[i] * params.weight;
    out[perm[i]] = select(t, sqrt(t), params.op == FINISH_ROOT);
}

// |(h0 I + h1 A)_i|^2 = (h0 + h1 a_ii)^2 + h1^2 sum_j a_ij^2 (params.h = h0, params.weight =
// h1): the exact row norms of a one- or two-tap polynomial for its rotation-variant
// distribution (a_ii = d_i for the Laplacian, 0 otherwise: the graph has no self-loops).
@compute @workgroup_size(WORKGROUP_SIZE)
fn row_norms_linear(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    let i = params.row0 + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    if last - first > params.budget {
        atomicAdd(&status[0], 1u);
        return;
    }
    let si = inv_sqrt_degree(degrees[i]);
    var norm2 = 0.0;
    var wsq = 0.0;
    var wsum = 0.0;
    for (var e = first; e < last; e = e + 1u) {
        let edge = edges[e];
        let w = bitcast<f32>(edge.y);
        let a = w * si * inv_sqrt_degree(degrees[edge.x]);
        norm2 = norm2 + a * a;
        wsq = wsq + w * w;
        wsum = wsum + w;
    }
    var off = wsq;
    var diag = 0.0;
    if params.op == OP_TRANSITION {
        off = select(0.0, wsq / (wsum * wsum), wsum > 0.0);
    } else if params.op == OP_NORMALIZED {
        off = norm2;
    } else if params.op == OP_LAPLACIAN {
        diag = wsum;
    }
    let d = params.h + params.weight * diag;
    out[i] = d * d + params.weight * params.weight * off;
}
