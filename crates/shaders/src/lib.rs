//! WGSL compute kernels of pcresample, and the Rust mirrors of their buffer layouts.
//!
//! Every kernel lives in `wgsl/<name>.wgsl`; the shared prelude `wgsl/common.wgsl` (constants
//! and pure helpers) is prepended at compile time, and the two search kernels also share
//! `wgsl/search_common.wgsl` (their bindings and block traversal). [`ALL`] lists every
//! module with its entry points; `tests/validate.rs` parses and validates each with naga and
//! checks every `#[repr(C)]` struct in [`layout`] against naga's view of its WGSL twin.
//! This crate has no wgpu dependency: `pcresample-core` builds the pipelines.

pub mod consts;
pub mod layout;
pub mod log2;

/// One WGSL module: its name (the file stem), full source and compute entry points.
#[derive(Debug, Clone, Copy)]
pub struct ShaderSpec {
    /// File stem, also the label of the module and its pipelines.
    pub name: &'static str,
    /// Complete WGSL source, prelude included.
    pub source: &'static str,
    /// Compute entry points defined by the module.
    pub entry_points: &'static [&'static str],
}

macro_rules! wgsl {
    ($($file:literal),+) => {
        concat!($(include_str!(concat!("../wgsl/", $file, ".wgsl")), "\n"),+)
    };
}

/// Bounding-box reduction.
pub const BBOX: ShaderSpec = ShaderSpec {
    name: "bbox",
    source: wgsl!("common", "bbox"),
    entry_points: &["bbox_points", "bbox_partials"],
};

/// One stable counting-sort pass of the LSD radix sort.
pub const RADIX_SORT: ShaderSpec = ShaderSpec {
    name: "radix_sort",
    source: wgsl!("common", "radix_sort"),
    entry_points: &["radix_count", "radix_scatter"],
};

/// Cell codes, reordering into cell order, and the cell directory.
pub const GRID_HASH: ShaderSpec = ShaderSpec {
    name: "grid_hash",
    source: wgsl!("common", "grid_hash"),
    entry_points: &["cell_keys", "gather_points", "build_directory"],
};

/// Exact k-nearest-neighbour search (optionally radius-limited).
pub const KNN_SEARCH: ShaderSpec = ShaderSpec {
    name: "knn_search",
    source: wgsl!("common", "search_common", "knn_search"),
    entry_points: &["knn_search"],
};

/// Uncapped fixed-radius search (count, then fill).
pub const RADIUS_SEARCH: ShaderSpec = ShaderSpec {
    name: "radius_search",
    source: wgsl!("common", "search_common", "radius_search"),
    entry_points: &["radius_search"],
};

/// Row counts, CSR compaction, sigma and the Gaussian weights with degrees.
pub const GRAPH_WEIGHTS: ShaderSpec = ShaderSpec {
    name: "graph_weights",
    source: wgsl!("common", "graph_weights"),
    entry_points: &[
        "row_counts",
        "compact_rows",
        "edge_length_sum",
        "sum_partials",
        "edge_weights",
    ],
};

/// Per-point features of graph filters (local variation, pairwise).
pub const GRAPH_FILTER: ShaderSpec = ShaderSpec {
    name: "graph_filter",
    source: wgsl!("common", "graph_filter"),
    entry_points: &["local_variation"],
};

/// Sparse matrix-vector products with the graph shift operators (polynomial filters).
pub const GRAPH_MATVEC: ShaderSpec = ShaderSpec {
    name: "graph_matvec",
    source: wgsl!("common", "graph_matvec"),
    entry_points: &["matvec", "row_norms_linear", "add_squares", "gather", "finish_scores"],
};

/// Graph filters on blocks of random probe vectors (row norms of polynomials, leverage
/// scores of the ideal low-pass) and the coordinates' Gram matrix.
pub const GRAPH_PROBES: ShaderSpec = ShaderSpec {
    name: "graph_probes",
    source: wgsl!("common", "graph_probes"),
    entry_points: &[
        "probe_init",
        "probe_step",
        "probe_moment",
        "probe_square",
        "gram_partials",
    ],
};

/// The uniform floor of a sampling distribution, and the copy kernel that the CDF (the
/// general scan's hierarchical mode, [`SCAN`]) is benchmarked against.
pub const CDF: ShaderSpec = ShaderSpec {
    name: "cdf",
    source: wgsl!("common", "cdf"),
    entry_points: &["apply_floor", "copy_f32"],
};

/// Draws from the CDF, sort keys of the key-based samplers, and sample flags.
pub const SAMPLE: ShaderSpec = ShaderSpec {
    name: "sample",
    source: wgsl!("common", "sample"),
    entry_points: &["draw_tiles", "draw_points", "draw_keys", "mark_indices"],
};

/// Top-M radix select of u32 keys (histogram passes, threshold, ordered compaction).
pub const RADIX_SELECT: ShaderSpec = ShaderSpec {
    name: "radix_select",
    source: wgsl!("common", "radix_select"),
    entry_points: &["select_histogram", "select_pick", "select_count", "select_scatter"],
};

/// The general scan (u32 or f32, inclusive or exclusive), portable kernels, with its
/// single-pass hierarchical mode (`gscan_local`, the sampler's CDF).
pub const SCAN: ShaderSpec = ShaderSpec {
    name: "scan",
    source: wgsl!("common", "scan_common", "scan"),
    entry_points: &["gscan_totals", "gscan_apply", "gscan_local"],
};

/// The general scan's subgroup fast path: built only on devices with subgroups.
pub const SCAN_SUBGROUP: ShaderSpec = ShaderSpec {
    name: "scan_subgroup",
    source: wgsl!("common", "scan_common", "scan_subgroup"),
    entry_points: &["gscan_totals_sg", "gscan_apply_sg"],
};

/// Modules that need subgroup operations (`wgpu::Features::SUBGROUP`; naga
/// `Capabilities::SUBGROUP`), each the fast path of a portable module in [`ALL`].
pub const SUBGROUP_MODULES: &[ShaderSpec] = &[SCAN_SUBGROUP];

/// Every module, in pipeline order.
pub const ALL: &[ShaderSpec] = &[
    BBOX,
    RADIX_SORT,
    GRID_HASH,
    KNN_SEARCH,
    RADIUS_SEARCH,
    GRAPH_WEIGHTS,
    GRAPH_FILTER,
    GRAPH_MATVEC,
    GRAPH_PROBES,
    CDF,
    SAMPLE,
    RADIX_SELECT,
    SCAN,
];
