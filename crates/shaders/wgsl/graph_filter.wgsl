// graph_filter.wgsl: per-point features of graph filters, on the graph from grid_hash /
// knn_search (rows and neighbours in cell order).
// local_variation: the Haar high-pass I - A with the transition matrix A = D^-1 W, in the
// difference form sum_j A_ij (x_i - x_j) (the textbook x_i - sum_j A_ij x_j cancels badly in
// f32), with A computed from exp(-(d_ij^2 - d_min^2) / sigma^2) so a row whose weights all
// underflow still gets a proper average of its nearest points (no 0/0). It writes each row's
// squared response norm over x, y, z to `score`; mode 1 writes the pairwise baseline
// sum_j W_ij |x_i - x_j|^2 instead. Loops are charged to a budget and resume in further
// passes, as the searches do. Mirror: filter::cpu.
// local_covariance: the graph-weighted local covariance C_i = sum_j A_ij d_j d_j^T - e_i e_i^T
// (d_j = x_j - x_i, e_i = sum_j A_ij d_j), a second-order graph filter of the coordinates, and
// from it an eigen-solve-free surface variation covr = lambda0 / tr C with lambda0 ~ det C / q
// (q the sum of C's 2x2 principal minors); it writes covr^2. Same row walk, weights and
// underflow handling as local_variation, but 13 words of state per row (4 vec4).

// Mirror: layout::FilterParams.
struct FilterParams {
    row0: u32,       // first row of the chunk
    rows: u32,       // rows in the chunk
    groups_x: u32,   // workgroups along x
    budget: u32,     // loop iterations per invocation and pass
    mode: u32,       // 0: local variation (high-pass), 1: pairwise
    sigma: f32,      // sigma of the graph's weights
    skip: u32,       // local_covariance: rows of the chunk before this dispatch's first
    _pad1: u32,
}

// Resume state of a row: [0] = (phase, next edge, sum of weights bits, d_min bits),
// [1] = (accumulated vector bits, unused). Phases: 0 start, 1 finding d_min (rows whose
// stored weights all underflowed), 2 accumulating, 3 done. local_covariance keeps
// COVARIANCE_STATE_VEC4S vec4 per row: [0] as above, [1] = (sum w d, sum w d_x d_x),
// [2] = (sum w d_y d_y, sum w d_z d_z, sum w d_x d_y, sum w d_x d_z), [3] = (sum w d_y d_z, 0..).
struct FilterState {
    unfinished: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    rows: array<vec4<u32>>,
}

@group(0) @binding(0) var<uniform> params: FilterParams;
@group(0) @binding(1) var<storage, read> xs: array<f32>;               // n, cell order
@group(0) @binding(2) var<storage, read> ys: array<f32>;               // n
@group(0) @binding(3) var<storage, read> zs: array<f32>;               // n
@group(0) @binding(4) var<storage, read> offsets: array<u32>;          // n + 1, global
@group(0) @binding(5) var<storage, read> edges: array<vec2<u32>>;      // chunk: (j, bits of W)
@group(0) @binding(6) var<storage, read> degrees: array<f32>;          // n, cell order
@group(0) @binding(7) var<storage, read_write> score: array<f32>;      // n, cell order
@group(0) @binding(8) var<storage, read_write> state: FilterState;     // 2 (4) vec4 per row

fn point(i: u32) -> vec3<f32> {
    return vec3<f32>(xs[i], ys[i], zs[i]);
}

const PHASE_MIN: u32 = 1u;
const PHASE_SUM: u32 = 2u;
const PHASE_DONE: u32 = 3u;

// params.mode. Mirror: consts::{FILTER_HIGH_PASS, FILTER_PAIRWISE}.
// FILTER_HIGH_PASS: |sum_j A_ij (x_i - x_j)|^2 with A = D^-1 W (the local variation);
// FILTER_PAIRWISE: sum_j W_ij |x_i - x_j|^2.
const FILTER_HIGH_PASS: u32 = 0u;
const FILTER_PAIRWISE: u32 = 1u;
// 1 / sigma^2 of the shifted weights, 1 where sigma^2 is 0 or past f32's range.
fn shift_scale(s: f32) -> f32 {
    if s > 0.0 && s * s > 0.0 && s * s < 3.0e38 {
        return 1.0 / (s * s);
    }
    return 1.0;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn local_variation(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    let i = params.row0 + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    let head = state.rows[2u * local];
    var phase = head.x;
    if phase == PHASE_DONE {
        return;
    }
    let tail = state.rows[2u * local + 1u];
    var e = head.y;
    var sum_w = bitcast<f32>(head.z);
    var dmin = bitcast<f32>(head.w);
    var acc = vec3<f32>(bitcast<f32>(tail.x), bitcast<f32>(tail.y), bitcast<f32>(tail.z));
    let q = point(i);
    // Stored weights serve unless all of the row's underflowed (degree 0): then weights are
    // recomputed shifted by the row's smallest squared distance, exp(-(d^2 - d_min^2) / s^2).
    let shifted = params.mode == FILTER_HIGH_PASS && !(degrees[i] > 0.0);
    if phase == 0u {
        e = first;
        sum_w = 0.0;
        acc = vec3<f32>(0.0);
        dmin = 3.0e38;
        phase = select(PHASE_SUM, PHASE_MIN, shifted);
    }
    let k2 = shift_scale(params.sigma);
    var left = params.budget;
    loop {
        if phase == PHASE_MIN && e >= last {
            phase = PHASE_SUM;
            e = first;
        }
        if phase == PHASE_SUM && e >= last {
            break;
        }
        if left == 0u {
            state.rows[2u * local] = vec4<u32>(phase, e, bitcast<u32>(sum_w), bitcast<u32>(dmin));
            state.rows[2u * local + 1u] = vec4<u32>(bitcast<u32>(acc.x), bitcast<u32>(acc.y), bitcast<u32>(acc.z), 0u);
            atomicAdd(&state.unfinished, 1u);
            return;
        }
        left = left - 1u;
        let edge = edges[e];
        let diff = q - point(edge.x);
        let d2 = dot(diff, diff);
        e = e + 1u;
        if phase == PHASE_MIN {
            dmin = min(dmin, d2);
            continue;
        }
        var w = bitcast<f32>(edge.y);
        if shifted {
            w = exp(-(d2 - dmin) * k2);
        }
        if params.mode == FILTER_HIGH_PASS {
            sum_w = sum_w + w;
            acc = acc + w * diff;
        } else {
            sum_w = sum_w + w * d2;
        }
    }
    var out = 0.0;
    if params.mode == FILTER_PAIRWISE {
        out = sum_w;
    } else if sum_w > 0.0 {
        let r = acc / sum_w;
        out = dot(r, r);
    }
    score[i] = out;
    state.rows[2u * local] = vec4<u32>(PHASE_DONE, 0u, 0u, 0u);
}

// Mirror: consts::COVARIANCE_STATE_VEC4S. State vec4s per row of local_covariance.
const COVARIANCE_STATE_VEC4S: u32 = 4u;
// Mirror: consts::COVARIANCE_MIN_MINORS. Below this sum of 2x2 principal minors of
// C / tr C the neighbourhood is a line (lambda1 / tr C under ~3e-5), where det C / q is
// rounding noise over rounding noise: covr is 0 there.
const COVARIANCE_MIN_MINORS: f32 = 1e-5;

// covr of a row from its sums (w: sum of weights, s1: sum w d, sd: sum w d_a d_a, so: sum w
// (d_x d_y, d_x d_z, d_y d_z)), squared. C is divided by its trace first (covr is
// scale-invariant, and C / tr C keeps det and q far from f32's range ends), so
// covr = det(C') / q(C') with q(C') the sum of its 2x2 principal minors (= (1 - tr C'^2) / 2,
// the minors' form cancels less); 0 for an empty row, a point (tr C <= 0) or a line; at most
// 1/9 (det / q <= lambda0 <= tr / 3, equality for isotropic C), clamped there against
// rounding. Mirror: filter::cpu::covariance_score.
fn covariance_score(w: f32, s1: vec3<f32>, sd: vec3<f32>, so: vec3<f32>) -> f32 {
    if !(w > 0.0) {
        return 0.0;
    }
    let m = s1 / w;
    let dg = sd / w - m * m;
    let od = so / w - m.xxy * m.yzz;
    let t = dg.x + dg.y + dg.z;
    if !(t > 0.0) {
        return 0.0;
    }
    let a = dg / t;
    let b = od / t;
    let q = a.x * a.y - b.x * b.x + a.x * a.z - b.y * b.y + a.y * a.z - b.z * b.z;
    if !(q > COVARIANCE_MIN_MINORS) {
        return 0.0;
    }
    let det = a.x * (a.y * a.z - b.z * b.z) - b.x * (b.x * a.z - b.z * b.y) + b.y * (b.x * b.z - a.y * b.y);
    let c = min(max(det, 0.0) / q, 1.0 / 9.0);
    return c * c;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn local_covariance(@builtin(global_invocation_id) gid: vec3<u32>) {
    let local = linear_index(gid, params.groups_x);
    if local >= params.rows {
        return;
    }
    let i = params.row0 + params.skip + local;
    let row = row_range(i, params.row0);
    let first = row.first;
    let last = row.last;
    let at = COVARIANCE_STATE_VEC4S * local;
    let head = state.rows[at];
    var phase = head.x;
    if phase == PHASE_DONE {
        return;
    }
    let r1 = state.rows[at + 1u];
    let r2 = state.rows[at + 2u];
    let r3 = state.rows[at + 3u];
    var e = head.y;
    var sum_w = bitcast<f32>(head.z);
    var dmin = bitcast<f32>(head.w);
    var s1 = vec3<f32>(bitcast<f32>(r1.x), bitcast<f32>(r1.y), bitcast<f32>(r1.z));
    var sd = vec3<f32>(bitcast<f32>(r1.w), bitcast<f32>(r2.x), bitcast<f32>(r2.y));
    var so = vec3<f32>(bitcast<f32>(r2.z), bitcast<f32>(r2.w), bitcast<f32>(r3.x));
    let q = point(i);
    // As local_variation: shifted weights exp(-(d^2 - d_min^2) / s^2) where every stored
    // weight underflowed. A = D^-1 W is the same for any row-constant factor of W.
    let shifted = !(degrees[i] > 0.0);
    if phase == 0u {
        e = first;
        sum_w = 0.0;
        s1 = vec3<f32>(0.0);
        sd = vec3<f32>(0.0);
        so = vec3<f32>(0.0);
        dmin = 3.0e38;
        phase = select(PHASE_SUM, PHASE_MIN, shifted);
    }
    let k2 = shift_scale(params.sigma);
    var left = params.budget;
    loop {
        if phase == PHASE_MIN && e >= last {
            phase = PHASE_SUM;
            e = first;
        }
        if phase == PHASE_SUM && e >= last {
            break;
        }
        if left == 0u {
            state.rows[at] = vec4<u32>(phase, e, bitcast<u32>(sum_w), bitcast<u32>(dmin));
            state.rows[at + 1u] = vec4<u32>(bitcast<u32>(s1.x), bitcast<u32>(s1.y), bitcast<u32>(s1.z), bitcast<u32>(sd.x));
            state.rows[at + 2u] = vec4<u32>(bitcast<u32>(sd.y), bitcast<u32>(sd.z), bitcast<u32>(so.x), bitcast<u32>(so.y));
            state.rows[at + 3u] = vec4<u32>(bitcast<u32>(so.z), 0u, 0u, 0u);
            atomicAdd(&state.unfinished, 1u);
            return;
        }
        left = left - 1u;
        let edge = edges[e];
        let d = point(edge.x) - q;
        let d2 = dot(d, d);
        e = e + 1u;
        if phase == PHASE_MIN {
            dmin = min(dmin, d2);
            continue;
        }
        var w = bitcast<f32>(edge.y);
        if shifted {
            w = exp(-(d2 - dmin) * k2);
        }
        let wd = w * d;
        sum_w = sum_w + w;
        s1 = s1 + wd;
        sd = sd + wd * d;
        so = so + wd.xxy * d.yzz;
    }
    score[i] = covariance_score(sum_w, s1, sd, so);
    state.rows[at] = vec4<u32>(PHASE_DONE, 0u, 0u, 0u);
}
