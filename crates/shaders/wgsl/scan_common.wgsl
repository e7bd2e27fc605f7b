// scan_common.wgsl: bindings and helpers of the general scan (scan.wgsl, portable, and
// scan_subgroup.wgsl, the subgroup fast path). Reduce-then-scan over chunks of whole
// tiles, u32 or f32 (as bits) picked by a uniform, inclusive or exclusive: gscan_totals*
// writes each tile's total to scan_sums[tile_base + tile]; the host scans those totals
// (exclusive, recursively, with the same kernels); gscan_apply* then scans each tile again
// and adds its tile's offset. The hierarchical mode is one pass, gscan_local (portable
// only): each tile scanned on its own, its total to scan_sums (the next level's input),
// optionally validating f32 input into scan_stats. Invocation t owns ITEMS_PER_THREAD
// consecutive elements and adds them sequentially; the partial sums of the invocations
// are combined with two barriers in all (no tree of barriers: lavapipe pays for each). No
// workgroup waits on another (WebGPU promises no forward progress between them).
// Mirror: gpu::scan::cpu.

// Mirror: layout::ScanTileParams.
struct ScanTileParams {
    n: u32,          // elements of this chunk
    groups_x: u32,   // workgroups along x
    tile_base: u32,  // global tile of this chunk's first tile (its slot in scan_sums)
    is_f32: u32,     // 1: the elements are f32 bits; 0: u32 (wrapping)
    inclusive: u32,  // gscan_apply*, gscan_local: 1 = inclusive, 0 = exclusive
    in_place: u32,   // gscan_apply*: 1 = read scan_out (scan_in is a stand-in)
    validate: u32,   // gscan_local, f32: 1 = count bad elements into scan_stats, scan them as 0
    base: u32,       // gscan_local: global index of this chunk's element 0 (for first_bad)
}

// Mirror: layout::WeightStats.
struct WeightStats {
    bad: atomic<u32>,        // NaN, infinite or negative elements
    first_bad: atomic<u32>,  // smallest global index of one (0xffffffff: none)
    positive: atomic<u32>,   // elements > 0
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: ScanTileParams;
@group(0) @binding(1) var<storage, read> scan_in: array<u32>;         // n (one chunk)
@group(0) @binding(2) var<storage, read_write> scan_out: array<u32>;  // n (gscan_apply*, gscan_local)
// gscan_totals*, gscan_local: the tile totals (all chunks); gscan_apply*: their exclusive scan.
@group(0) @binding(3) var<storage, read_write> scan_sums: array<u32>;
@group(0) @binding(4) var<storage, read_write> scan_stats: WeightStats;  // gscan_local, validate

fn combine(a: u32, b: u32) -> u32 {
    if params.is_f32 == 1u {
        return bitcast<u32>(bitcast<f32>(a) + bitcast<f32>(b));
    }
    return a + b;
}

// Sum of the ITEMS_PER_THREAD elements from `base` (0 past n), added in order.
fn thread_total(base: u32) -> u32 {
    var s = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            s = combine(s, scan_in[base + j]);
        }
    }
    return s;
}

// Element i of this chunk, as gscan_apply* reads it (in place: from scan_out).
fn apply_input(i: u32) -> u32 {
    if params.in_place == 1u {
        return scan_out[i];
    }
    return scan_in[i];
}

// gscan_apply*: this invocation's ITEMS_PER_THREAD elements from `base` scanned in order
// into `run` (inclusive or exclusive per params), returning their sum. A select, not a
// branch, picks the mode: lavapipe runs the branch ~15% slower (see gscan_local).
fn apply_run(base: u32, run: ptr<function, array<u32, ITEMS_PER_THREAD>>) -> u32 {
    let inclusive = params.inclusive == 1u;
    var s = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        var v = 0u;
        if base + j < params.n {
            v = apply_input(base + j);
        }
        let before = s;
        s = combine(s, v);
        (*run)[j] = select(before, s, inclusive);
    }
    return s;
}
