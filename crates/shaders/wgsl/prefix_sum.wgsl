// prefix_sum.wgsl: exclusive scan of u32 (reduce-then-scan, no inter-workgroup waiting).
// scan_reduce: block sums of TILE elements (each invocation adds ITEMS_PER_THREAD
// consecutive elements, then one tree reduction). The host scans the block sums recursively
// with the same kernels, then scan_apply scans each tile and adds its block offset.
// Used by the counting sort (radix digits) and the CSR offsets. Mirror: cpu::prefix_sum.

// Mirror: layout::ScanParams.
struct ScanParams {
    n: u32,        // elements in `data`
    groups_x: u32, // workgroups along x
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: ScanParams;
@group(0) @binding(1) var<storage, read_write> data: array<u32>;        // n, scanned in place
@group(0) @binding(2) var<storage, read_write> block_sums: array<u32>;  // ceil(n / TILE)

var<workgroup> partial: array<u32, WORKGROUP_SIZE>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn scan_reduce(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    let base = group * TILE + lid * ITEMS_PER_THREAD;
    var sum = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            sum = sum + data[base + j];
        }
    }
    partial[lid] = sum;
    workgroupBarrier();
    for (var s = WORKGROUP_SIZE / 2u; s > 0u; s = s >> 1u) {
        if lid < s {
            partial[lid] = partial[lid] + partial[lid + s];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        block_sums[group] = partial[0];
    }
}

// Exclusive scan of one tile, offset by block_sums[group] (already exclusively scanned).
@compute @workgroup_size(WORKGROUP_SIZE)
fn scan_apply(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    let base = group * TILE + lid * ITEMS_PER_THREAD;
    var vals: array<u32, ITEMS_PER_THREAD>;
    var sum = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        var v = 0u;
        if base + j < params.n {
            v = data[base + j];
        }
        vals[j] = sum;
        sum = sum + v;
    }
    // Hillis-Steele inclusive scan of the per-invocation sums.
    partial[lid] = sum;
    workgroupBarrier();
    for (var s = 1u; s < WORKGROUP_SIZE; s = s << 1u) {
        var add = 0u;
        if lid >= s {
            add = partial[lid - s];
        }
        workgroupBarrier();
        partial[lid] = partial[lid] + add;
        workgroupBarrier();
    }
    let offset = block_sums[group] + partial[lid] - sum;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            data[base + j] = offset + vals[j];
        }
    }
}
