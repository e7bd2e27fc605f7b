//! `#[repr(C)]` mirrors of the WGSL uniform and storage structs. Field for field the same as
//! the WGSL struct named in each doc comment; `tests/validate.rs` compares sizes and offsets
//! with naga's layout of the WGSL source. Fields are `u32`, `f32` or 4-vectors, never vec3.

use bytemuck::{Pod, Zeroable};

/// Mirror of `ReduceParams` (bbox.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct ReduceParams {
    /// Elements to reduce.
    pub n: u32,
    /// Workgroups along x of the 2D dispatch.
    pub groups_x: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Mirror of `SortParams` (radix_sort.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct SortParams {
    /// Keys.
    pub n: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Bit offset of this pass's digit.
    pub shift: u32,
    /// Tiles of `TILE` keys.
    pub tiles: u32,
}

/// Mirror of `GridParams` (grid_hash.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct GridParams {
    /// xyz: grid origin; w: 1 / h0.
    pub origin: [f32; 4],
    /// xyz: bits per axis; w: total bits.
    pub bits: [u32; 4],
    /// Axes by increasing bit count.
    pub order: [u32; 4],
    /// Points.
    pub n: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// The directory has 2^dir_bits + 1 entries.
    pub dir_bits: u32,
    /// Total bits minus dir_bits.
    pub dir_shift: u32,
}

/// Mirror of `SearchParams` (search_common.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct SearchParams {
    /// xyz: grid origin; w: 1 / h0.
    pub origin: [f32; 4],
    /// x: h0; y: coverage epsilon; z: squared radius (f32::MAX = none); w: unused.
    pub extra: [f32; 4],
    /// xyz: bits per axis; w: total bits.
    pub bits: [u32; 4],
    /// Axes by increasing bit count.
    pub order: [u32; 4],
    /// Points.
    pub n: u32,
    /// List capacity per row.
    pub k: u32,
    /// First row of the chunk.
    pub row0: u32,
    /// Rows in the chunk.
    pub rows: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Loop iterations per invocation and pass.
    pub budget: u32,
    /// Directory bits.
    pub dir_bits: u32,
    /// Directory shift.
    pub dir_shift: u32,
    /// Level whose one cell holds the whole grid.
    pub max_level: u32,
    /// knn: the highest level a row's search starts at.
    pub start_level: u32,
    /// radius: `RADIUS_COUNT` or `RADIUS_FILL`.
    pub mode: u32,
    /// 0: invocation i serves row i; 1: rows come from the work list at `list_in`.
    pub list_mode: u32,
    /// vec4 offset in the state rows of the rows to serve.
    pub list_in: u32,
    /// vec4 offset in the state rows where unfinished rows are appended.
    pub list_out: u32,
    /// radius: the level the block is taken at.
    pub block_level: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
    /// Padding.
    pub _pad3: u32,
    /// Padding.
    pub _pad4: u32,
    /// Padding.
    pub _pad5: u32,
}

/// Mirror of `EdgeParams` (graph_weights.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct EdgeParams {
    /// First row of the chunk.
    pub row0: u32,
    /// Rows in the chunk.
    pub rows: u32,
    /// Edges in the chunk.
    pub edges: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// compact_rows: list capacity per row.
    pub stride: u32,
    /// First output slot of the sums.
    pub out_base: u32,
    /// edge_weights: loop iterations per invocation and pass.
    pub budget: u32,
    /// sum_partials: partial sums to reduce.
    pub sums: u32,
    /// sigma = `sums[0] * sigma_scale`.
    pub sigma_scale: f32,
    /// edge_length_sum: edges per row of a kNN graph, whose sampled rows alone count
    /// (row r when `(r / sample_block) % sample_stride == 0`); 0: every edge counts.
    pub sample_k: u32,
    /// See `sample_k`.
    pub sample_block: u32,
    /// See `sample_k`.
    pub sample_stride: u32,
}

/// Mirror of `FilterParams` (graph_filter.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct FilterParams {
    /// First row of the chunk.
    pub row0: u32,
    /// Rows in the chunk.
    pub rows: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Loop iterations per invocation and pass.
    pub budget: u32,
    /// 0: local variation (high-pass), 1: pairwise.
    pub mode: u32,
    /// Sigma of the graph's weights.
    pub sigma: f32,
    /// `local_covariance`: rows of the chunk before this dispatch's first (its state holds
    /// only the dispatch's rows; `local_variation` ignores it).
    pub skip: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Mirror of `MatvecParams` (graph_matvec.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct MatvecParams {
    /// First row of the chunk.
    pub row0: u32,
    /// Rows (points) from `row0`: one edge chunk, or every point (`row0` = 0).
    pub rows: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Longest row computed.
    pub budget: u32,
    /// The operator: 0 W, 1 transition, 2 normalised, 3 Laplacian, 4 transition high-pass.
    pub op: u32,
    /// Padding.
    pub _pad0: u32,
    /// Horner coefficient of x.
    pub h: f32,
    /// add_squares: the weight.
    pub weight: f32,
}

/// Mirror of `ProbeParams` (graph_probes.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct ProbeParams {
    /// First row of the chunk (probe_step).
    pub row0: u32,
    /// Rows in the chunk (probe_step).
    pub rows: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Longest row computed.
    pub budget: u32,
    /// Points.
    pub n: u32,
    /// Probes in this block.
    pub block: u32,
    /// The shift operator: 0 W, 1 transition, 2 normalised, 3 Laplacian.
    pub op: u32,
    /// Global number of the block's first probe.
    pub first_probe: u32,
    /// Generator key, first word.
    pub k0: u32,
    /// Generator key, second word.
    pub k1: u32,
    /// probe_moment: the moment slot.
    pub slot: u32,
    /// probe_moment, gram_partials: workgroups of one reduction.
    pub groups: u32,
    /// Factor of A u.
    pub alpha: f32,
    /// Factor of the previous output.
    pub beta: f32,
    /// Factor of the output added to the accumulator.
    pub gamma: f32,
    /// probe_square: 1 / number of probes.
    pub inv_probes: f32,
    /// probe_init: `PROBE_RANDOM`, or `PROBE_SIGNAL` to start from the signal in `u`.
    pub source: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// Bytes of one row of `FilterState` (`local_variation`).
pub const FILTER_STATE_ROW_BYTES: u64 = 32;
/// Bytes of one row of `FilterState` in `local_covariance`.
pub const COVARIANCE_STATE_ROW_BYTES: u64 = 16 * crate::consts::COVARIANCE_STATE_VEC4S as u64;

/// Mirror of `CdfParams` (cdf.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct CdfParams {
    /// Elements of this chunk.
    pub n: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// apply_floor: w' = w * scale + offset.
    pub scale: f32,
    /// apply_floor offset.
    pub offset: f32,
    /// cap_in_order: p = min(1, (w + lift) * gain), the sum rounded before the product.
    pub lift: f32,
    /// cap_in_order gain.
    pub gain: f32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Mirror of `WeightStats` (scan_common.wgsl): what `gscan_local` counts when it validates
/// f32 input (the CDF's weights).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct WeightStats {
    /// NaN, infinite or negative elements.
    pub bad: u32,
    /// Smallest global index of one (u32::MAX: none).
    pub first_bad: u32,
    /// Elements > 0.
    pub positive: u32,
    /// Padding.
    pub _pad: u32,
}

/// Mirror of `SampleParams` (sample.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct SampleParams {
    /// Points.
    pub n: u32,
    /// Draws M.
    pub draws: u32,
    /// CDF levels (1 to 4).
    pub levels: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Elements of levels 0..3.
    pub len: [u32; 4],
    /// Generator key of the dispatch's stream.
    pub key0: u32,
    /// Generator key, second word.
    pub key1: u32,
    /// draw_keys: 0 = distinct, 1 = top, 2 = uniform.
    pub mode: u32,
    /// draw_tiles / draw_points: `DRAW_SYSTEMATIC`, else i.i.d.
    pub draw: u32,
    /// Systematic: the uniform offset in (0, 1).
    pub offset: f32,
    /// Global index of the chunk's element 0.
    pub base: u32,
    /// Global level-0 tile of the chunk's first tile.
    pub tile_base: u32,
    /// Elements of the chunk.
    pub chunk_len: u32,
    /// draw_keys: `KEYS_WITH_INDICES` to write each key's point index, else the keys alone.
    pub keys_out: u32,
    /// mark_indices: the bit set in `marks`.
    pub mark_bit: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
}

/// Mirror of `SelectParams` (radix_select.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct SelectParams {
    /// Keys of this chunk.
    pub n: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Global index of the chunk's key 0.
    pub base: u32,
    /// Global tile of the chunk's first tile.
    pub tile_base: u32,
    /// Tiles of all chunks.
    pub tiles: u32,
    /// select_histogram / select_pick: bit offset of this pass's digit.
    pub shift: u32,
    /// M: keys selected.
    pub count: u32,
    /// select_histogram / select_pick: pass number (its histogram region; `pass` is reserved in WGSL).
    pub round: u32,
}

/// Mirror of `SelectState` (radix_select.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct SelectState {
    /// High key bits fixed so far (after the last pass: the threshold key T).
    pub prefix: u32,
    /// Which bits `prefix` fixes.
    pub mask: u32,
    /// Rank (from 0) of the M-th smallest key among the keys that match `prefix`.
    pub rank: u32,
    /// Padding.
    pub _pad: u32,
}

/// Mirror of `ScanTileParams` (scan_common.wgsl).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, Pod, Zeroable)]
pub struct ScanTileParams {
    /// Elements of this chunk.
    pub n: u32,
    /// Workgroups along x.
    pub groups_x: u32,
    /// Global tile of the chunk's first tile.
    pub tile_base: u32,
    /// 1: f32 elements (as bits); 0: u32.
    pub is_f32: u32,
    /// gscan_apply*, gscan_local: 1 = inclusive, 0 = exclusive.
    pub inclusive: u32,
    /// gscan_apply*: 1 = in place (read the output binding).
    pub in_place: u32,
    /// gscan_local, f32: 1 = count bad elements (NaN, infinite, negative) into the
    /// `WeightStats` binding and scan them as 0.
    pub validate: u32,
    /// gscan_local: global index of the chunk's element 0 (for `first_bad`).
    pub base: u32,
}

/// Bytes of the header (`unfinished` counter and padding) of `SearchState` / `WeightState`.
pub const STATE_HEADER_BYTES: u64 = 16;
/// Bytes of one row of `SearchState`.
pub const SEARCH_STATE_ROW_BYTES: u64 = 32;
/// Bytes of one row of `WeightState`.
pub const WEIGHT_STATE_ROW_BYTES: u64 = 8;

/// A uniform params struct and the WGSL struct it mirrors. Each [`crate::Kernel`] names its
/// struct ([`crate::Kernel::params`]); `Batch::dispatch` in core refuses (in debug builds)
/// params of another type, and `tests/validate.rs` checks each module's `params` uniform
/// against the kernels' structs.
pub trait Params: Pod {
    /// The WGSL struct's name.
    const WGSL: &'static str;
}

macro_rules! params {
    ($($t:ident),+ $(,)?) => {
        $(impl Params for $t {
            const WGSL: &'static str = stringify!($t);
        })+
    };
}

params!(
    ReduceParams,
    SortParams,
    GridParams,
    SearchParams,
    EdgeParams,
    FilterParams,
    MatvecParams,
    ProbeParams,
    CdfParams,
    SampleParams,
    SelectParams,
    ScanTileParams,
);
