// scan.wgsl: the portable kernels of the general scan (see scan_common.wgsl). Invocation
// 0 combines the 256 partial sums sequentially. gscan_local, the hierarchical mode, is
// gscan_apply without a tile offset plus the tile's total: one read and one write of every
// element. Mirror: gpu::scan::cpu.

var<workgroup> scan_partial: array<u32, WORKGROUP_SIZE>;
var<workgroup> local_bad: atomic<u32>;
var<workgroup> local_first: atomic<u32>;
var<workgroup> local_positive: atomic<u32>;

// Invocation 0: the invocations' partial sums, in order, into their exclusive scan in
// place; returns the tile's total.
fn scan_partials() -> u32 {
    var acc = 0u;
    for (var t = 0u; t < WORKGROUP_SIZE; t = t + 1u) {
        let e = acc;
        acc = combine(acc, scan_partial[t]);
        scan_partial[t] = e;
    }
    return acc;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gscan_totals(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    scan_partial[lid] = thread_total(tile * TILE + lid * ITEMS_PER_THREAD);
    workgroupBarrier();
    if lid == 0u && tile * TILE < params.n {
        var acc = 0u;
        for (var t = 0u; t < WORKGROUP_SIZE; t = t + 1u) {
            acc = combine(acc, scan_partial[t]);
        }
        scan_sums[params.tile_base + tile] = acc;
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gscan_apply(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    var run: array<u32, ITEMS_PER_THREAD>;
    let s = apply_run(base, &run);
    scan_partial[lid] = s;
    workgroupBarrier();
    if lid == 0u {
        scan_partials();
    }
    workgroupBarrier();
    if tile * TILE >= params.n {
        return;
    }
    let offset = combine(scan_sums[params.tile_base + tile], scan_partial[lid]);
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            scan_out[base + j] = combine(offset, run[j]);
        }
    }
}

// Each tile scanned on its own (no tile offset), its total to scan_sums[tile_base + tile].
// With validate (f32): NaN, infinite and negative elements are counted, the smallest global
// index of one kept, and scanned as 0; positive elements are counted; each workgroup adds
// its counts to scan_stats once.
@compute @workgroup_size(WORKGROUP_SIZE)
fn gscan_local(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    let validate = params.validate == 1u;
    let inclusive = params.inclusive == 1u;
    if lid == 0u {
        atomicStore(&local_bad, 0u);
        atomicStore(&local_first, 0xffffffffu);
        atomicStore(&local_positive, 0u);
    }
    var run: array<u32, ITEMS_PER_THREAD>;
    var s = 0u;
    var bad = 0u;
    var first = 0xffffffffu;
    var positive = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        var v = 0u;
        if base + j < params.n {
            v = scan_in[base + j];
            if validate {
                let w = bitcast<f32>(v);
                // NaN fails both comparisons; +inf fails the second.
                if !(w >= 0.0 && w <= 3.4028235e38) {
                    bad = bad + 1u;
                    first = min(first, params.base + base + j);
                    v = 0u;
                } else if w > 0.0 {
                    positive = positive + 1u;
                }
            }
        }
        // A select, not a branch: with a branch here lavapipe ran this kernel ~15% slower.
        let before = s;
        s = combine(s, v);
        run[j] = select(before, s, inclusive);
    }
    scan_partial[lid] = s;
    workgroupBarrier();
    if validate && bad + positive > 0u {
        atomicAdd(&local_bad, bad);
        atomicMin(&local_first, first);
        atomicAdd(&local_positive, positive);
    }
    if lid == 0u {
        let acc = scan_partials();
        if tile * TILE < params.n {
            scan_sums[params.tile_base + tile] = acc;
        }
    }
    workgroupBarrier();
    if validate && lid == 0u {
        atomicAdd(&scan_stats.bad, atomicLoad(&local_bad));
        atomicMin(&scan_stats.first_bad, atomicLoad(&local_first));
        atomicAdd(&scan_stats.positive, atomicLoad(&local_positive));
    }
    if tile * TILE >= params.n {
        return;
    }
    let offset = scan_partial[lid];
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            scan_out[base + j] = combine(offset, run[j]);
        }
    }
}
