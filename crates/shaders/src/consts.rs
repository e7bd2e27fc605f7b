//! Constants shared by the kernels and the host. Each mirrors a `const` in the WGSL sources
//! (named the same); `tests/validate.rs` checks they agree.

/// Invocations per workgroup of every kernel.
pub const WORKGROUP_SIZE: u32 = 256;
/// Elements one invocation handles sequentially in the reduce, scan and sort kernels.
pub const ITEMS_PER_THREAD: u32 = 8;
/// Elements one workgroup handles in the reduce, scan and sort kernels.
pub const TILE: u32 = WORKGROUP_SIZE * ITEMS_PER_THREAD;
/// Marks an empty neighbour slot.
pub const NO_NEIGHBOR: u32 = u32::MAX;
/// Bits of the key sorted per radix pass.
pub const RADIX_BITS: u32 = 4;
/// Capacity of a search's private neighbour list (largest k, or radius cap).
pub const MAX_LIST: u32 = 128;
/// Most workgroups per dispatch dimension (WebGPU's default limit).
pub const MAX_GROUPS_PER_DIM: u32 = 65_535;
/// Key bits per pass of the top-M radix select (radix_select.wgsl).
pub const SELECT_BITS: u32 = 8;

// Graph shift operators: `params.op` of graph_matvec.wgsl's matvec and row_norms_linear and
// of graph_probes.wgsl's probe_step.
/// The adjacency W.
pub const OP_WEIGHTS: u32 = 0;
/// The transition matrix D⁻¹W.
pub const OP_TRANSITION: u32 = 1;
/// The normalised adjacency D^-½WD^-½.
pub const OP_NORMALIZED: u32 = 2;
/// The Laplacian D − W, as Σ_j W_ij (y_i − y_j).
pub const OP_LAPLACIAN: u32 = 3;
/// The high-pass response of the transition matrix, Σ_j A_ij (y_i − y_j) (matvec only).
pub const OP_HIGH_PASS: u32 = 4;
/// `params.op` of graph_matvec.wgsl's finish_scores: the score is the square root.
pub const FINISH_ROOT: u32 = 1;
/// graph_filter.wgsl's `params.mode`: the local variation (high-pass).
pub const FILTER_HIGH_PASS: u32 = 0;
/// graph_filter.wgsl's `params.mode`: the pairwise local variation.
pub const FILTER_PAIRWISE: u32 = 1;
/// State vec4s per row of graph_filter.wgsl's `local_covariance` (`local_variation` has 2).
pub const COVARIANCE_STATE_VEC4S: u32 = 4;
/// `local_covariance`: the sum of 2×2 principal minors of C / tr C below which a
/// neighbourhood counts as a line (λ1 / tr C under about 3e-5) and covr is 0, not
/// rounding noise over rounding noise. An f32, checked by `tests/validate.rs` on its own.
pub const COVARIANCE_MIN_MINORS: f32 = 1e-5;
/// The radius search's `params.mode`: count each row's neighbours.
pub const RADIUS_COUNT: u32 = 0;
/// The radius search's `params.mode`: write them (second pass).
pub const RADIUS_FILL: u32 = 1;
/// The searches' `params.list_mode`: invocation i serves row i.
pub const ROWS_ALL: u32 = 0;
/// The searches' `params.list_mode`: invocations serve the listed (deferred) rows.
pub const ROWS_LISTED: u32 = 1;
/// sample.wgsl draw_keys' `params.mode`: Efraimidis–Spirakis keys (distinct).
pub const KEYS_DISTINCT: u32 = 0;
/// draw_keys' `params.mode`: the weights themselves (top).
pub const KEYS_TOP: u32 = 1;
/// draw_keys' `params.mode`: keys of unit weights (uniform).
pub const KEYS_UNIFORM: u32 = 2;
/// draw_keys' `params.keys_out`: also write each key's point index (the full sort).
pub const KEYS_WITH_INDICES: u32 = 1;
/// draw_tiles' and draw_points' `params.draw`: systematic draws (else iid).
pub const DRAW_SYSTEMATIC: u32 = 1;
/// probe_init's `params.source`: random +-1 probes.
pub const PROBE_RANDOM: u32 = 0;
/// probe_init's `params.source`: the given signal in `u`.
pub const PROBE_SIGNAL: u32 = 1;
/// Every named constant above with its WGSL name, for the naga check in tests/validate.rs.
pub const NAMED: &[(&str, u32)] = &[
    ("WORKGROUP_SIZE", WORKGROUP_SIZE),
    ("ITEMS_PER_THREAD", ITEMS_PER_THREAD),
    ("TILE", TILE),
    ("NO_NEIGHBOR", NO_NEIGHBOR),
    ("RADIX_BITS", RADIX_BITS),
    ("MAX_LIST", MAX_LIST),
    ("SELECT_BITS", SELECT_BITS),
    ("OP_WEIGHTS", OP_WEIGHTS),
    ("OP_TRANSITION", OP_TRANSITION),
    ("OP_NORMALIZED", OP_NORMALIZED),
    ("OP_LAPLACIAN", OP_LAPLACIAN),
    ("OP_HIGH_PASS", OP_HIGH_PASS),
    ("FINISH_ROOT", FINISH_ROOT),
    ("FILTER_HIGH_PASS", FILTER_HIGH_PASS),
    ("FILTER_PAIRWISE", FILTER_PAIRWISE),
    ("COVARIANCE_STATE_VEC4S", COVARIANCE_STATE_VEC4S),
    ("RADIUS_COUNT", RADIUS_COUNT),
    ("RADIUS_FILL", RADIUS_FILL),
    ("ROWS_ALL", ROWS_ALL),
    ("ROWS_LISTED", ROWS_LISTED),
    ("KEYS_DISTINCT", KEYS_DISTINCT),
    ("KEYS_TOP", KEYS_TOP),
    ("KEYS_UNIFORM", KEYS_UNIFORM),
    ("KEYS_WITH_INDICES", KEYS_WITH_INDICES),
    ("DRAW_SYSTEMATIC", DRAW_SYSTEMATIC),
    ("PROBE_RANDOM", PROBE_RANDOM),
    ("PROBE_SIGNAL", PROBE_SIGNAL),
];
