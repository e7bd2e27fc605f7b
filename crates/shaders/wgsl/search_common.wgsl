// search_common.wgsl: what knn_search and radius_search share. The grid is a hierarchy of
// levels: a level-l cell is 2^l fine cells wide and, the codes being Morton codes, its points
// are one contiguous range of the sorted arrays. A search scans a "block" of 2x2x2 cells of
// one level, chosen on the side of the query's cell nearest to the query, and may climb to
// the next level, whose block contains the previous one. Every loop iteration is charged to
// a per-invocation budget (lavapipe stops any invocation after 65,535 loop iterations in
// total, silently); a search that runs out saves its state and the host runs another pass.
// Mirror: graph::cpu::search.

// params.mode of the radius search, params.list_mode of both searches.
// Mirror: consts::{RADIUS_COUNT, RADIUS_FILL, ROWS_ALL, ROWS_LISTED}.
const RADIUS_COUNT: u32 = 0u;
const RADIUS_FILL: u32 = 1u;
const ROWS_ALL: u32 = 0u;
const ROWS_LISTED: u32 = 1u;

// Mirror: layout::SearchParams.
struct SearchParams {
    origin: vec4<f32>,   // xyz: grid origin; w: 1 / h0
    extra: vec4<f32>,    // x: h0; y: coverage epsilon; z: squared radius (f32 max = none); w: unused
    bits: vec4<u32>,     // xyz: bits per axis; w: total bits
    order: vec4<u32>,    // axes by increasing bit count
    n: u32,              // points
    k: u32,              // list capacity (knn) / unused (radius)
    row0: u32,           // first row (sorted point index) of this chunk
    rows: u32,           // rows in this chunk
    groups_x: u32,       // workgroups along x
    budget: u32,         // loop iterations one invocation may spend in one pass
    dir_bits: u32,
    dir_shift: u32,
    max_level: u32,      // the level whose single cell holds the whole grid
    start_level: u32,    // knn: the highest level a row's search starts at
    mode: u32,           // radius: RADIUS_COUNT or RADIUS_FILL
    list_mode: u32,      // ROWS_ALL: invocation i serves row i; ROWS_LISTED: row list_get(list_in, i)
    list_in: u32,        // vec4 offset in state.rows of the rows to serve (list_mode 1)
    list_out: u32,       // vec4 offset in state.rows where unfinished rows are appended
    block_level: u32,    // radius: the level the block is taken at
    _pad1: u32,
    _pad2: u32,
    _pad3: u32,
    _pad4: u32,
    _pad5: u32,
}

// state.rows holds two vec4<u32> per row, then two work lists of row indices (4 per vec4):
// a pass appends its unfinished rows to list_out, and the next pass serves only those.
// Resume state of one row:
// [0] = (level | flags << 16, cell in block 0..8, next sorted index, end of cell range)
// [1] = (count, block lo x, block lo y, block lo z) with block lo as bitcast i32.
struct SearchState {
    unfinished: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    rows: array<vec4<u32>>,
}

const FLAG_STARTED: u32 = 1u;
const FLAG_DONE: u32 = 2u;
const NO_RANGE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: SearchParams;
@group(0) @binding(1) var<storage, read> xs: array<f32>;    // n, sorted (cell order)
@group(0) @binding(2) var<storage, read> ys: array<f32>;    // n
@group(0) @binding(3) var<storage, read> zs: array<f32>;    // n
@group(0) @binding(4) var<storage, read> codes: array<u32>; // n, sorted cell codes
@group(0) @binding(5) var<storage, read> dir: array<u32>;   // 2^dir_bits + 1
@group(0) @binding(6) var<storage, read_write> state: SearchState;

var<private> budget_left: u32;

fn point(i: u32) -> vec3<f32> {
    return vec3<f32>(xs[i], ys[i], zs[i]);
}

fn dist2(a: vec3<f32>, b: vec3<f32>) -> f32 {
    let d = a - b;
    return d.x * d.x + d.y * d.y + d.z * d.z;
}

// First sorted index whose code is >= c; codes >= 2^total bits give n.
fn lower_bound(c: u32, beyond: bool) -> u32 {
    if beyond {
        return params.n;
    }
    let p = c >> params.dir_shift;
    var lo = dir[p];
    var hi = dir[p + 1u];
    if (c & ((1u << params.dir_shift) - 1u)) == 0u {
        return lo;
    }
    while lo < hi {
        budget_left = budget_left - 1u;
        let mid = (lo + hi) / 2u;
        if codes[mid] < c {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    return lo;
}

// Sorted index range [x, y) of the level-l cell c; empty when c lies outside the grid.
fn cell_range(c: vec3<i32>, l: u32) -> vec2<u32> {
    let b = params.bits;
    if any(c < vec3<i32>(0)) {
        return vec2<u32>(0u, 0u);
    }
    let cu = vec3<u32>(c);
    let top = vec3<u32>((1u << b.x) - 1u, (1u << b.y) - 1u, (1u << b.z) - 1u) >> vec3<u32>(l);
    if any(cu > top) {
        return vec2<u32>(0u, 0u);
    }
    let first = cu << vec3<u32>(l);
    let lo = morton(first, b, params.order);
    let shift = level_shift(l, b);
    // One past the cell's last code, or "beyond" when that is 2^32 or past the used bits.
    var beyond = false;
    var hi = 0u;
    if shift >= 32u {
        beyond = true;
    } else {
        let span = 1u << shift;
        if lo > 0xffffffffu - span || (b.w < 32u && lo + span >= (1u << b.w)) {
            beyond = true;
        } else {
            hi = lo + span;
        }
    }
    return vec2<u32>(lower_bound(lo, false), lower_bound(hi, beyond));
}

// Lower corner of the 2x2x2 block of level-l cells nearest to grid coordinate g.
fn first_block(g: vec3<f32>, l: u32) -> vec3<i32> {
    let s = ldexp(g, vec3<i32>(-i32(l)));
    let c = floor(s);
    let upper = (s - c) >= vec3<f32>(0.5);
    return vec3<i32>(c) - select(vec3<i32>(1), vec3<i32>(0), upper);
}

// The level-(l+1) block that contains the level-l block with lower corner b.
fn next_block(b: vec3<i32>, g: vec3<f32>, l: u32) -> vec3<i32> {
    var out: vec3<i32>;
    for (var a = 0u; a < 3u; a = a + 1u) {
        let bv = b[a];
        if (bv & 1) != 0 {
            out[a] = (bv - 1) / 2;
        } else {
            let parent = bv / 2;
            let s = ldexp(g[a], -i32(l + 1u));
            let upper = (s - f32(parent)) >= 0.5;
            out[a] = select(parent - 1, parent, upper);
        }
    }
    return out;
}

// Distance from the query to the nearest point outside the block (f32 max when the block
// reaches past the grid on every side), minus the rounding allowance.
fn coverage(b: vec3<i32>, g: vec3<f32>, l: u32) -> f32 {
    var cov = 3.0e38;
    let w = f32(1u << l);
    for (var a = 0u; a < 3u; a = a + 1u) {
        let cells = f32(1u << params.bits[a]);
        let lo = f32(b[a]) * w;
        let hi = f32(b[a] + 2) * w;
        if lo > 0.0 {
            cov = min(cov, (g[a] - lo) * params.extra.x);
        }
        if hi < cells {
            cov = min(cov, (hi - g[a]) * params.extra.x);
        }
    }
    if cov >= 3.0e38 {
        return cov;
    }
    return max(cov - params.extra.y, 0.0);
}

fn block_cell(b: vec3<i32>, cell: u32) -> vec3<i32> {
    return b + vec3<i32>(i32(cell & 1u), i32((cell >> 1u) & 1u), i32((cell >> 2u) & 1u));
}

// The block walk both searches share: the cursor (cell 0..8 of the 2x2x2 block, the
// position in that cell's range of the sorted points, and its end) steps to the next point
// of block `b` at `level`, charging one iteration to the budget. Returns the point, or
// NO_RANGE when this step moved on to the next cell (the caller checks `cell < 8u`).
struct Cursor {
    cell: u32,
    pos: u32,
    end: u32,
}

fn step(c: ptr<function, Cursor>, b: vec3<i32>, level: u32) -> u32 {
    budget_left = budget_left - 1u;
    if (*c).pos == NO_RANGE {
        let r = cell_range(block_cell(b, (*c).cell), level);
        (*c).pos = r.x;
        (*c).end = r.y;
    }
    if (*c).pos >= (*c).end {
        (*c).cell = (*c).cell + 1u;
        (*c).pos = NO_RANGE;
        return NO_RANGE;
    }
    let j = (*c).pos;
    (*c).pos = j + 1u;
    return j;
}

fn save_state(local: u32, level: u32, flags: u32, cell: u32, pos: u32, end: u32, count: u32, b: vec3<i32>) {
    state.rows[2u * local] = vec4<u32>(level | (flags << 16u), cell, pos, end);
    state.rows[2u * local + 1u] = vec4<u32>(count, bitcast<u32>(b.x), bitcast<u32>(b.y), bitcast<u32>(b.z));
}

// The chunk row this invocation serves, or NO_RANGE when it has none.
fn served_row(invocation: u32) -> u32 {
    if invocation >= params.rows {
        return NO_RANGE;
    }
    if params.list_mode == ROWS_ALL {
        return invocation;
    }
    let at = params.list_in + invocation / 4u;
    return state.rows[at][invocation % 4u];
}

// Records that `local` must continue in another pass.
fn defer_row(local: u32) {
    let slot = atomicAdd(&state.unfinished, 1u);
    let at = params.list_out + slot / 4u;
    state.rows[at][slot % 4u] = local;
}
