// grid_hash.wgsl: the grid hash. cell_keys gives every point the Morton code of its fine
// cell (and its index as payload, for the radix sort); gather_points reorders the
// coordinates into cell order; build_directory writes, for every value p of the code's
// top dir_bits bits, the first sorted point whose code has a prefix >= p, so a cell lookup
// is two directory reads plus a short binary search. Mirror: graph::cpu::grid_hash.

// Mirror: layout::GridParams.
struct GridParams {
    origin: vec4<f32>,   // xyz: grid origin; w: 1 / h0 (inverse finest cell size)
    bits: vec4<u32>,     // xyz: bits per axis; w: total bits
    order: vec4<u32>,    // axes by increasing bit count
    n: u32,              // points
    groups_x: u32,       // workgroups along x
    dir_bits: u32,       // directory has 2^dir_bits + 1 entries
    dir_shift: u32,      // total bits - dir_bits
}

@group(0) @binding(0) var<uniform> params: GridParams;
@group(0) @binding(1) var<storage, read> xs: array<f32>;             // n, input order
@group(0) @binding(2) var<storage, read> ys: array<f32>;             // n
@group(0) @binding(3) var<storage, read> zs: array<f32>;             // n
@group(0) @binding(4) var<storage, read_write> keys: array<u32>;     // n: cell code
@group(0) @binding(5) var<storage, read_write> vals: array<u32>;     // n: point index / perm
@group(0) @binding(6) var<storage, read_write> sorted_x: array<f32>; // n, cell order
@group(0) @binding(7) var<storage, read_write> sorted_y: array<f32>; // n
@group(0) @binding(8) var<storage, read_write> sorted_z: array<f32>; // n
@group(0) @binding(9) var<storage, read_write> dir: array<u32>;      // 2^dir_bits + 1

@compute @workgroup_size(WORKGROUP_SIZE)
fn cell_keys(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    let g = grid_coord(vec3<f32>(xs[i], ys[i], zs[i]), params.origin.xyz, params.origin.w);
    keys[i] = morton(fine_cell(g, params.bits), params.bits, params.order);
    vals[i] = i;
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn gather_points(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = linear_index(gid, params.groups_x);
    if i >= params.n {
        return;
    }
    let src = vals[i];
    sorted_x[i] = xs[src];
    sorted_y[i] = ys[src];
    sorted_z[i] = zs[src];
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn build_directory(@builtin(global_invocation_id) gid: vec3<u32>) {
    let p = linear_index(gid, params.groups_x);
    let entries = (1u << params.dir_bits) + 1u;
    if p >= entries {
        return;
    }
    if p == entries - 1u {
        dir[p] = params.n;
        return;
    }
    // First sorted index whose code prefix is >= p (keys are sorted).
    var lo = 0u;
    var hi = params.n;
    while lo < hi {
        let mid = (lo + hi) / 2u;
        if (keys[mid] >> params.dir_shift) < p {
            lo = mid + 1u;
        } else {
            hi = mid;
        }
    }
    dir[p] = lo;
}
