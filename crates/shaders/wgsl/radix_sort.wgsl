// radix_sort.wgsl: one stable counting-sort pass of an LSD radix sort on u32 keys with a u32
// payload, RADIX_BITS bits per pass. radix_count histograms each TILE's digits with
// workgroup atomics into counts[digit * tiles + tile] (digit-major, so an exclusive scan
// of `counts` gives every (digit, tile) its first output slot); radix_scatter then writes
// each element to its slot. Invocation t owns ITEMS_PER_THREAD consecutive elements and a
// scan across invocations ranks equal digits, so the pass is stable: elements of one cell
// stay in point-index order and the sort is deterministic. Mirror: a stable sort by key
// (cpu::grid_hash::SortedGrid sorts the cells so; tests/kernels.rs checks against std's).

// Mirror: consts::RADIX_BITS.
const RADIX_BITS: u32 = 4u;
const RADIX: u32 = 16u;

// Mirror: layout::SortParams.
struct SortParams {
    n: u32,        // keys
    groups_x: u32, // workgroups along x
    shift: u32,    // bit offset of this pass's digit
    tiles: u32,    // ceil(n / TILE)
}

@group(0) @binding(0) var<uniform> params: SortParams;
@group(0) @binding(1) var<storage, read> keys_in: array<u32>;          // n
@group(0) @binding(2) var<storage, read> vals_in: array<u32>;          // n
@group(0) @binding(3) var<storage, read_write> counts: array<u32>;     // RADIX * tiles (+1)
@group(0) @binding(4) var<storage, read_write> keys_out: array<u32>;   // n
@group(0) @binding(5) var<storage, read_write> vals_out: array<u32>;   // n

var<workgroup> hist: array<atomic<u32>, RADIX>;
// Per-invocation digit counts, two 16-bit lanes per word (digit d in word d/2): 8 KiB.
var<workgroup> ranks: array<array<u32, 8>, WORKGROUP_SIZE>;

fn digit(key: u32) -> u32 {
    return (key >> params.shift) & (RADIX - 1u);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn radix_count(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    if lid < RADIX {
        atomicStore(&hist[lid], 0u);
    }
    workgroupBarrier();
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            atomicAdd(&hist[digit(keys_in[base + j])], 1u);
        }
    }
    workgroupBarrier();
    if lid < RADIX && tile < params.tiles {
        counts[lid * params.tiles + tile] = atomicLoad(&hist[lid]);
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn radix_scatter(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    var mine: array<u32, 8>;
    for (var w = 0u; w < 8u; w = w + 1u) {
        mine[w] = 0u;
    }
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let d = digit(keys_in[base + j]);
            mine[d >> 1u] = mine[d >> 1u] + (1u << ((d & 1u) * 16u));
        }
    }
    // Inclusive Hillis-Steele scan of the packed counts across invocations
    // (a tile holds at most TILE = 2048 elements, so no 16-bit lane overflows).
    ranks[lid] = mine;
    workgroupBarrier();
    for (var s = 1u; s < WORKGROUP_SIZE; s = s << 1u) {
        var add: array<u32, 8>;
        for (var w = 0u; w < 8u; w = w + 1u) {
            add[w] = 0u;
        }
        if lid >= s {
            add = ranks[lid - s];
        }
        workgroupBarrier();
        for (var w = 0u; w < 8u; w = w + 1u) {
            ranks[lid][w] = ranks[lid][w] + add[w];
        }
        workgroupBarrier();
    }
    var before = ranks[lid];
    for (var w = 0u; w < 8u; w = w + 1u) {
        before[w] = before[w] - mine[w];
    }
    var seen: array<u32, 8>;
    for (var w = 0u; w < 8u; w = w + 1u) {
        seen[w] = 0u;
    }
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            let key = keys_in[base + j];
            let d = digit(key);
            let lane = (d & 1u) * 16u;
            let rank = ((before[d >> 1u] >> lane) & 0xffffu) + ((seen[d >> 1u] >> lane) & 0xffffu);
            seen[d >> 1u] = seen[d >> 1u] + (1u << lane);
            let dst = counts[d * params.tiles + tile] + rank;
            keys_out[dst] = key;
            vals_out[dst] = vals_in[base + j];
        }
    }
}
