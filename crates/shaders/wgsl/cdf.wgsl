// cdf.wgsl: the sampling distribution as a hierarchical CDF. cdf_tiles turns each TILE of
// weights into its local inclusive CDF and writes the tile's total to `sums`, which is the
// next level's input; the host repeats until one tile is left. Within a tile, invocation t
// adds its ITEMS_PER_THREAD consecutive weights sequentially, invocation 0 adds the 256
// partial sums sequentially into offsets, and each value is offset + running sum: the CDF
// is monotone by construction (zero weights repeat the previous value exactly), and an
// f32 value never has to resolve a weight against more than one tile's total, so a
// 10^8-point CDF stays exact enough at both ends. Level 0 also validates the weights.
// Inputs larger than one storage binding come in chunks of whole tiles (one dispatch per
// chunk, `base` and `tile_base` place it): tiles never straddle chunks, so the chunked CDF
// is the same as an unchunked one, and the tile totals of all chunks form one level 1.
// apply_floor mixes in the uniform floor, copy_f32 is the bandwidth reference of the
// benchmark. Mirror: sample::cdf.

// Mirror: layout::CdfParams.
struct CdfParams {
    n: u32,          // elements of this level
    groups_x: u32,   // workgroups along x
    validate: u32,   // 1 at level 0: count bad and positive weights
    base: u32,       // global index of element 0 (level 0 is chunked across buffers)
    scale: f32,      // apply_floor: w' = w * scale + offset
    offset: f32,
    tile_base: u32,  // global tile of this chunk's first tile (its slot in `sums`)
    _pad0: u32,
}

// Mirror: layout::WeightStats.
struct WeightStats {
    bad: atomic<u32>,        // NaN, infinite or negative weights
    first_bad: atomic<u32>,  // smallest index of one (0xffffffff: none)
    positive: atomic<u32>,   // weights > 0
    _pad: u32,
}

@group(0) @binding(0) var<uniform> params: CdfParams;
@group(0) @binding(1) var<storage, read> weights: array<f32>;            // n (one chunk)
@group(0) @binding(2) var<storage, read_write> cdf: array<f32>;          // n: local inclusive CDF
@group(0) @binding(3) var<storage, read_write> sums: array<f32>;         // tiles of every chunk
@group(0) @binding(4) var<storage, read_write> stats: WeightStats;
@group(0) @binding(5) var<storage, read_write> out: array<f32>;          // n (apply_floor, copy_f32)

var<workgroup> partial: array<f32, WORKGROUP_SIZE>;
var<workgroup> wg_bad: atomic<u32>;
var<workgroup> wg_first: atomic<u32>;
var<workgroup> wg_positive: atomic<u32>;

@compute @workgroup_size(WORKGROUP_SIZE)
fn cdf_tiles(@builtin(local_invocation_index) lid: u32, @builtin(workgroup_id) wid: vec3<u32>) {
    let tile = linear_group(wid, params.groups_x);
    let base = tile * TILE + lid * ITEMS_PER_THREAD;
    if lid == 0u {
        atomicStore(&wg_bad, 0u);
        atomicStore(&wg_first, 0xffffffffu);
        atomicStore(&wg_positive, 0u);
    }
    var running: array<f32, ITEMS_PER_THREAD>;
    var r = 0.0;
    var bad = 0u;
    var first = 0xffffffffu;
    var positive = 0u;
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        var w = 0.0;
        if base + j < params.n {
            w = weights[base + j];
            // NaN fails both comparisons; +inf fails the second.
            if !(w >= 0.0 && w <= 3.4028235e38) {
                bad = bad + 1u;
                first = min(first, params.base + base + j);
                w = 0.0;
            } else if w > 0.0 {
                positive = positive + 1u;
            }
        }
        r = r + w;
        running[j] = r;
    }
    partial[lid] = r;
    workgroupBarrier();
    if params.validate == 1u && bad + positive > 0u {
        atomicAdd(&wg_bad, bad);
        atomicMin(&wg_first, first);
        atomicAdd(&wg_positive, positive);
    }
    if lid == 0u {
        var acc = 0.0;
        for (var t = 0u; t < WORKGROUP_SIZE; t = t + 1u) {
            let e = acc;
            acc = acc + partial[t];
            partial[t] = e;
        }
        sums[params.tile_base + tile] = acc;
    }
    workgroupBarrier();
    let offset = partial[lid];
    for (var j = 0u; j < ITEMS_PER_THREAD; j = j + 1u) {
        if base + j < params.n {
            cdf[base + j] = offset + running[j];
        }
    }
    if params.validate == 1u && lid == 0u {
        atomicAdd(&stats.bad, atomicLoad(&wg_bad));
        atomicMin(&stats.first_bad, atomicLoad(&wg_first));
        atomicAdd(&stats.positive, atomicLoad(&wg_positive));
    }
}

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
