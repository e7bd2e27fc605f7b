// scan.wgsl: the portable kernels of the general scan (see scan_common.wgsl). Invocation
// 0 combines the 256 partial sums sequentially. Mirror: sample::prefix_sum.

var<workgroup> scan_partial: array<u32, WORKGROUP_SIZE>;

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
    var s = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        var v = 0u;
        if base + j < params.n {
            v = apply_input(base + j);
        }
        if params.inclusive == 1u {
            s = combine(s, v);
            run[j] = s;
        } else {
            run[j] = s;
            s = combine(s, v);
        }
    }
    scan_partial[lid] = s;
    workgroupBarrier();
    if lid == 0u {
        var acc = 0u;
        for (var t = 0u; t < WORKGROUP_SIZE; t = t + 1u) {
            let e = acc;
            acc = combine(acc, scan_partial[t]);
            scan_partial[t] = e;
        }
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
