// radix_select.wgsl: the M smallest u32 keys of a (possibly chunked) array, in index order
// per class, without sorting all of them. Most significant digit first, SELECT_BITS per
// pass: select_histogram counts the digits of the keys that match the prefix found so far
// (workgroup atomics, then one global add per bin), select_pick walks the histogram and
// fixes the digit that holds the rank M - 1. After 32 / SELECT_BITS passes the prefix is
// the threshold key T (the M-th smallest) and `rank` says how many keys equal to T belong to
// the M. select_count counts per tile the keys < T and == T into counts[tile] and
// counts[tiles + tile] (class-major, so one exclusive scan of `counts` gives every
// (class, tile) its first output slot, all "< T" before all "== T"); select_scatter writes
// each key with its global index to its slot when the slot is below M. The output is
// every key < T in index order, then the first keys == T in index order: a stable sort of
// it by key gives exactly the first M of a stable sort of all keys. Chunks run one
// dispatch each, placed by `base` and `tile_base`. Mirror: sample::select::cpu.

// Mirror: consts::SELECT_BITS.
const SELECT_BITS: u32 = 8u;
const SELECT_BINS: u32 = 256u;

// Mirror: layout::SelectParams.
struct SelectParams {
    n: u32,          // keys of this chunk
    groups_x: u32,   // workgroups along x
    base: u32,       // global index of this chunk's key 0
    tile_base: u32,  // global tile of this chunk's first tile
    tiles: u32,      // tiles of all chunks
    shift: u32,      // select_histogram / select_pick: bit offset of this pass's digit
    count: u32,      // M
    round: u32,      // select_histogram / select_pick: pass number (histogram region)
}

// Mirror: layout::SelectState.
struct SelectState {
    prefix: u32,  // high key bits fixed so far; after the last pass the threshold T
    mask: u32,    // which bits prefix fixes
    rank: u32,    // rank (from 0) of the M-th smallest key among keys matching prefix
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: SelectParams;
@group(0) @binding(1) var<storage, read> keys: array<u32>;              // n (one chunk)
@group(0) @binding(2) var<storage, read_write> hist: array<atomic<u32>>; // passes * SELECT_BINS
@group(0) @binding(3) var<storage, read_write> state: SelectState;
@group(0) @binding(4) var<storage, read_write> counts: array<u32>;      // 2 * tiles + 1
@group(0) @binding(5) var<storage, read_write> out_keys: array<u32>;    // M
@group(0) @binding(6) var<storage, read_write> out_vals: array<u32>;    // M: global indices

var<workgroup> local_hist: array<atomic<u32>, SELECT_BINS>;
var<workgroup> wg_less: atomic<u32>;
var<workgroup> wg_equal: atomic<u32>;
// Per-invocation (less, equal) counts, two 16-bit lanes per word (a tile has 2048 keys).
var<workgroup> ranks: array<u32, WORKGROUP_SIZE>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn select_histogram(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    atomicStore(&local_hist[lid], 0u);
    workgroupBarrier();
    let prefix = state.prefix;
    let mask = state.mask;
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let key = keys[base + j];
            if (key & mask) == prefix {
                atomicAdd(&local_hist[(key >> params.shift) & (SELECT_BINS - 1u)], 1u);
            }
        }
    }
    workgroupBarrier();
    let c = atomicLoad(&local_hist[lid]);
    if c > 0u {
        atomicAdd(&hist[params.round * SELECT_BINS + lid], c);
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn select_pick(@builtin(local_invocation_index) lid: u32) {
    if lid != 0u {
        return;
    }
    var acc = 0u;
    let rank = state.rank;
    for (var b = 0u; b < SELECT_BINS; b = b + 1u) {
        let c = atomicLoad(&hist[params.round * SELECT_BINS + b]);
        if acc + c > rank {
            state.prefix = state.prefix | (b << params.shift);
            state.mask = state.mask | ((SELECT_BINS - 1u) << params.shift);
            state.rank = rank - acc;
            return;
        }
        acc = acc + c;
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn select_count(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    if lid == 0u {
        atomicStore(&wg_less, 0u);
        atomicStore(&wg_equal, 0u);
    }
    workgroupBarrier();
    let t = state.prefix;
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    var less = 0u;
    var equal = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let key = keys[base + j];
            less = less + u32(key < t);
            equal = equal + u32(key == t);
        }
    }
    if less > 0u {
        atomicAdd(&wg_less, less);
    }
    if equal > 0u {
        atomicAdd(&wg_equal, equal);
    }
    workgroupBarrier();
    if lid == 0u && tile * TILE < params.n {
        counts[params.tile_base + tile] = atomicLoad(&wg_less);
        counts[params.tiles + params.tile_base + tile] = atomicLoad(&wg_equal);
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn select_scatter(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    let t = state.prefix;
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    var mine = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let key = keys[base + j];
            mine = mine + u32(key < t) + (u32(key == t) << 16u);
        }
    }
    // Inclusive Hillis-Steele scan of the packed counts across invocations.
    ranks[lid] = mine;
    workgroupBarrier();
    for (var s = 1u; s < WORKGROUP_SIZE; s = s << 1u) {
        var add = 0u;
        if lid >= s {
            add = ranks[lid - s];
        }
        workgroupBarrier();
        ranks[lid] = ranks[lid] + add;
        workgroupBarrier();
    }
    if tile * TILE >= params.n {
        return;
    }
    let before = ranks[lid] - mine;
    var next_less = counts[params.tile_base + tile] + (before & 0xffffu);
    var next_equal = counts[params.tiles + params.tile_base + tile] + (before >> 16u);
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let key = keys[base + j];
            var dst = params.count;
            if key < t {
                dst = next_less;
                next_less = next_less + 1u;
            } else if key == t {
                dst = next_equal;
                next_equal = next_equal + 1u;
            }
            if dst < params.count {
                out_keys[dst] = key;
                out_vals[dst] = params.base + base + j;
            }
        }
    }
}
