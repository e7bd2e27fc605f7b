// cdf.wgsl: the per-point kernels around the sampling distribution's CDF. The CDF itself
// is the general scan's hierarchical mode (gscan_local in scan.wgsl, inclusive, validating
// the weights at level 0). apply_floor mixes in the uniform floor; copy_f32 (one read and
// one write per element) is the bandwidth reference of the CDF's benchmark. Both run once
// per chunk of the per-point buffers. Mirror: sample::cpu.

// Mirror: layout::CdfParams.
struct CdfParams {
    n: u32,          // elements of this chunk
    groups_x: u32,   // workgroups along x
    scale: f32,      // apply_floor: w' = w * scale + offset
    offset: f32,
}

@group(0) @binding(0) var<uniform> params: CdfParams;
@group(0) @binding(1) var<storage, read> weights: array<f32>;        // n (one chunk)
@group(0) @binding(2) var<storage, read_write> out: array<f32>;      // n

@compute @workgroup_size(WORKGROUP_SIZE)
fn apply_floor(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    out[i] = weights[i] * params.scale + params.offset;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn copy_f32(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    out[i] = weights[i];
}
