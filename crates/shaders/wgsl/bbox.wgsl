// bbox.wgsl: bounding box of the cloud by a two-stage min/max reduction.
// bbox_points: each workgroup reduces one TILE of points into partials[2g] (min) and
// partials[2g+1] (max); bbox_partials reduces `n` such pairs the same way, until one is left.
// Mirror: graph::cpu::bbox.

// Mirror: layout::ReduceParams.
struct ReduceParams {
    n: u32,        // elements (points, or partial pairs) to reduce
    groups_x: u32, // workgroups along x of the 2D dispatch
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: ReduceParams;
@group(0) @binding(1) var<storage, read> xs: array<f32>;           // n
@group(0) @binding(2) var<storage, read> ys: array<f32>;           // n
@group(0) @binding(3) var<storage, read> zs: array<f32>;           // n
@group(0) @binding(4) var<storage, read> partials_in: array<vec4<f32>>;   // 2n
@group(0) @binding(5) var<storage, read_write> partials_out: array<vec4<f32>>; // 2 per group

var<workgroup> wg_min: array<vec3<f32>, WORKGROUP_SIZE>;
var<workgroup> wg_max: array<vec3<f32>, WORKGROUP_SIZE>;

const BIG: f32 = 3.0e38;

fn finish(lid: u32, group: u32, lo_in: vec3<f32>, hi_in: vec3<f32>) {
    wg_min[lid] = lo_in;
    wg_max[lid] = hi_in;
    workgroupBarrier();
    for (var s = WORKGROUP_SIZE / 2u; s > 0u; s = s >> 1u) {
        if lid < s {
            wg_min[lid] = min(wg_min[lid], wg_min[lid + s]);
            wg_max[lid] = max(wg_max[lid], wg_max[lid + s]);
        }
        workgroupBarrier();
    }
    if lid == 0u {
        partials_out[2u * group] = vec4<f32>(wg_min[0], 0.0);
        partials_out[2u * group + 1u] = vec4<f32>(wg_max[0], 0.0);
    }
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn bbox_points(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    var lo = vec3<f32>(BIG);
    var hi = vec3<f32>(-BIG);
    let base = group * TILE + lid;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        let i = base + j * WORKGROUP_SIZE;
        if i < params.n {
            let p = vec3<f32>(xs[i], ys[i], zs[i]);
            lo = min(lo, p);
            hi = max(hi, p);
        }
    }
    finish(lid, group, lo, hi);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn bbox_partials(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let group = linear_group(wid, params.groups_x);
    var lo = vec3<f32>(BIG);
    var hi = vec3<f32>(-BIG);
    let base = group * TILE + lid;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        let i = base + j * WORKGROUP_SIZE;
        if i < params.n {
            lo = min(lo, partials_in[2u * i].xyz);
            hi = max(hi, partials_in[2u * i + 1u].xyz);
        }
    }
    finish(lid, group, lo, hi);
}
