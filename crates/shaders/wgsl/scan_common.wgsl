// scan_common.wgsl: bindings and helpers of the general scan (scan.wgsl, portable, and
// scan_subgroup.wgsl, the subgroup fast path). Reduce-then-scan over chunks of whole
// tiles, u32 or f32 (as bits) picked by a uniform, inclusive or exclusive: gscan_totals*
// writes each tile's total to scan_sums[tile_base + tile]; the host scans those totals
// (exclusive, recursively, with the same kernels); gscan_apply* then scans each tile again
// and adds its tile's offset. Invocation t owns ITEMS_PER_THREAD consecutive elements and
// adds them sequentially; the partial sums of the invocations are combined with two
// barriers in all (no tree of barriers: lavapipe pays for each). No workgroup waits on
// another (WebGPU promises no forward progress between them).
// Mirror: sample::prefix_sum.

// Mirror: layout::ScanTileParams.
struct ScanTileParams {
    n: u32,          // elements of this chunk
    groups_x: u32,   // workgroups along x
    tile_base: u32,  // global tile of this chunk's first tile (its slot in scan_sums)
    is_f32: u32,     // 1: the elements are f32 bits; 0: u32 (wrapping)
    inclusive: u32,  // gscan_apply*: 1 = inclusive, 0 = exclusive
    in_place: u32,   // gscan_apply*: 1 = read scan_out (scan_in is a stand-in)
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> params: ScanTileParams;
@group(0) @binding(1) var<storage, read> scan_in: array<u32>;         // n (one chunk)
@group(0) @binding(2) var<storage, read_write> scan_out: array<u32>;  // n (gscan_apply*)
// gscan_totals*: the tile totals (all chunks); gscan_apply*: their exclusive scan.
@group(0) @binding(3) var<storage, read_write> scan_sums: array<u32>;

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
