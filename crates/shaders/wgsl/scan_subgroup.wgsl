// scan_subgroup.wgsl: the subgroup fast path of the general scan (see scan_common.wgsl),
// built only when the device has wgpu::Features::SUBGROUP. Invocations are laid out by
// (subgroup, lane), so a subgroup's lanes own consecutive elements; subgroupAdd and
// subgroupExclusiveAdd combine the per-invocation sums inside a subgroup, and invocation 0
// combines the per-subgroup totals (32 on lavapipe, whose subgroups have 8 lanes).
// Assumes full subgroups (256 is a multiple of every subgroup size). f32 sums are grouped
// differently from the portable path, so they agree with it to rounding, u32 exactly.
// (naga 30 takes subgroup builtins without `enable subgroups;`, which it does not parse.)

var<workgroup> sg_partial: array<u32, WORKGROUP_SIZE>;

fn sg_total(x: u32) -> u32 {
    if params.is_f32 == 1u {
        return bitcast<u32>(subgroupAdd(bitcast<f32>(x)));
    }
    return subgroupAdd(x);
}

fn sg_exclusive(x: u32) -> u32 {
    if params.is_f32 == 1u {
        return bitcast<u32>(subgroupExclusiveAdd(bitcast<f32>(x)));
    }
    return subgroupExclusiveAdd(x);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gscan_totals_sg(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(subgroup_id) sid: u32,
    @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_size) sg_size: u32,
    @builtin(num_subgroups) groups: u32,
) {
    let tile = linear_group(wid, params.groups_x);
    let t = sg_total(thread_total(tile * TILE + (sid * sg_size + lane) * ITEMS_PER_THREAD));
    if lane == 0u {
        sg_partial[sid] = t;
    }
    workgroupBarrier();
    if sid == 0u && lane == 0u && tile * TILE < params.n {
        var acc = 0u;
        for (var k = 0u; k < groups; k = k + 1u) {
            acc = combine(acc, sg_partial[k]);
        }
        scan_sums[params.tile_base + tile] = acc;
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gscan_apply_sg(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(subgroup_id) sid: u32,
    @builtin(subgroup_invocation_id) lane: u32,
    @builtin(subgroup_size) sg_size: u32,
    @builtin(num_subgroups) groups: u32,
) {
    let tile = linear_group(wid, params.groups_x);
    let base = tile * TILE + (sid * sg_size + lane) * ITEMS_PER_THREAD;
    var run: array<u32, ITEMS_PER_THREAD>;
    let s = apply_run(base, &run);
    let before = sg_exclusive(s);
    let total = sg_total(s);
    if lane == 0u {
        sg_partial[sid] = total;
    }
    workgroupBarrier();
    if sid == 0u && lane == 0u {
        var acc = 0u;
        for (var k = 0u; k < groups; k = k + 1u) {
            let e = acc;
            acc = combine(acc, sg_partial[k]);
            sg_partial[k] = e;
        }
    }
    workgroupBarrier();
    if tile * TILE >= params.n {
        return;
    }
    let offset = combine(scan_sums[params.tile_base + tile], combine(sg_partial[sid], before));
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            scan_out[base + j] = combine(offset, run[j]);
        }
    }
}
