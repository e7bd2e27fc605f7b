// cdf.wgsl: the per-point kernels around the sampling distribution's CDF. The CDF itself
// is the general scan's hierarchical mode (gscan_local in scan.wgsl, inclusive, validating
// the weights at level 0). apply_floor mixes in the uniform floor; cap_in_order writes the
// stratified sampler's inclusion probabilities min(1, (w + lift) gain) in the spatial order
// (one buffer: the grid's order is a whole-cloud permutation); copy_f32 (one read and one
// write per element) is the bandwidth reference of the CDF's benchmark. apply_floor and
// copy_f32 run once per chunk of the per-point buffers. Mirror: sample::cpu,
// sample::stratified.

// Mirror: layout::CdfParams.
struct CdfParams {
    n: u32,          // elements of this chunk
    groups_x: u32,   // workgroups along x
    scale: f32,      // apply_floor: w' = w * scale + offset
    offset: f32,
    lift: f32,       // cap_in_order: p = min(1, (w + lift) * gain), added before the product
    gain: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: CdfParams;
@group(0) @binding(1) var<storage, read> weights: array<f32>;        // n (one chunk)
@group(0) @binding(2) var<storage, read_write> out: array<f32>;      // n
@group(0) @binding(3) var<storage, read> order: array<u32>;          // n (cap_in_order)

@compute @workgroup_size(WORKGROUP_SIZE)
fn apply_floor(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    out[i] = weights[i] * params.scale + params.offset;
}

// out[j] = min(1, (weights[order[j]] + lift) * gain): an add, then a product, each rounded
// once (no fused multiply-add can change the bits), the same on every device.
@compute @workgroup_size(WORKGROUP_SIZE)
fn cap_in_order(@builtin(global_invocation_id) gid: vec3<u32>) {
    let j = linear_index(gid, params.groups_x);
    if j >= params.n {
        return;
    }
    let v = weights[order[j]] + params.lift;
    out[j] = min(1.0, v * params.gain);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn copy_f32(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    out[i] = weights[i];
}
