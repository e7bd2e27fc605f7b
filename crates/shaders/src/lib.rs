//! WGSL compute kernels of pcresample, and the Rust mirrors of their buffer layouts.
//!
//! Every kernel lives in `wgsl/<name>.wgsl`; the shared prelude `wgsl/common.wgsl` (constants
//! and pure helpers) is prepended at compile time, and the two search kernels also share
//! `wgsl/search_common.wgsl` (their bindings and block traversal). [`ALL`] lists every
//! module with its entry points; `tests/validate.rs` parses and validates each with naga and
//! checks every `#[repr(C)]` struct in [`layout`] against naga's view of its WGSL twin, every
//! [`Kernel`] against the entry points, and every slot in [`bind`] against naga's reflection.
//! This crate has no wgpu dependency: `pcresample-core` builds the pipelines.

pub mod bind;
pub mod consts;
pub mod kernel;
pub mod layout;
pub mod log2;

pub use kernel::Kernel;

/// One WGSL module: its name (the file stem), full source and compute entry points.
#[derive(Debug, Clone, Copy)]
pub struct ShaderSpec {
    /// File stem, also the label of the module and its pipelines.
    pub name: &'static str,
    /// Complete WGSL source, prelude included.
    pub source: &'static str,
    /// Compute entry points defined by the module.
    pub entry_points: &'static [&'static str],
    /// Each entry point's CPU mirror and the test that compares the two.
    pub mirrors: &'static [Mirror],
}

/// An entry point's CPU mirror in `pcresample-core` and the test comparing them.
#[derive(Debug, Clone, Copy)]
pub struct Mirror {
    /// The entry point.
    pub entry: &'static str,
    /// The mirror's path from core's root (`graph::cpu::search::knn_row`), or `-` for a
    /// kernel with nothing to mirror (then `test` says why).
    pub cpu: &'static str,
    /// `FILE::TEST_FN` of the comparison test (FILE relative to the workspace root).
    pub test: &'static str,
}

const fn m(entry: &'static str, cpu: &'static str, test: &'static str) -> Mirror {
    Mirror { entry, cpu, test }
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
    mirrors: &[
        m(
            "bbox_points",
            "graph::cpu::bbox",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
        m(
            "bbox_partials",
            "graph::cpu::bbox",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
    ],
};

/// One stable counting-sort pass of the LSD radix sort.
pub const RADIX_SORT: ShaderSpec = ShaderSpec {
    name: "radix_sort",
    source: wgsl!("common", "radix_sort"),
    entry_points: &["radix_count", "radix_scatter"],
    mirrors: &[
        m(
            "radix_count",
            "graph::cpu::grid_hash::SortedGrid::build",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
        m(
            "radix_scatter",
            "graph::cpu::grid_hash::SortedGrid::build",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
    ],
};

/// Cell codes, reordering into cell order, and the cell directory.
pub const GRID_HASH: ShaderSpec = ShaderSpec {
    name: "grid_hash",
    source: wgsl!("common", "grid_hash"),
    entry_points: &["cell_keys", "gather_points", "build_directory"],
    mirrors: &[
        m(
            "cell_keys",
            "graph::cpu::grid_hash::cell_keys",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
        m(
            "gather_points",
            "graph::cpu::grid_hash::SortedGrid::build",
            "tests/kernels.rs::grid_hash_matches_cpu",
        ),
        m(
            "build_directory",
            "graph::cpu::grid_hash::build_directory",
            "tests/gpu_vs_cpu.rs::uniform_cube",
        ),
    ],
};

/// Exact k-nearest-neighbour search (optionally radius-limited).
pub const KNN_SEARCH: ShaderSpec = ShaderSpec {
    name: "knn_search",
    source: wgsl!("common", "search_common", "knn_search"),
    entry_points: &["knn_search"],
    mirrors: &[m(
        "knn_search",
        "graph::cpu::search::knn_row",
        "tests/gpu_vs_cpu.rs::uniform_cube",
    )],
};

/// Uncapped fixed-radius search (count, then fill).
pub const RADIUS_SEARCH: ShaderSpec = ShaderSpec {
    name: "radius_search",
    source: wgsl!("common", "search_common", "radius_search"),
    entry_points: &["radius_search"],
    mirrors: &[m(
        "radius_search",
        "graph::cpu::search::radius_row",
        "tests/gpu_vs_cpu.rs::uniform_cube",
    )],
};

/// Row counts, CSR compaction, sigma and the Gaussian weights with degrees.
pub const GRAPH_WEIGHTS: ShaderSpec = ShaderSpec {
    name: "graph_weights",
    source: wgsl!("common", "graph_rows", "graph_weights"),
    entry_points: &[
        "row_counts",
        "compact_rows",
        "edge_length_sum",
        "sum_partials",
        "edge_weights",
    ],
    mirrors: &[
        m(
            "row_counts",
            "graph::csr::Graph::from_rows",
            "tests/gpu_vs_cpu.rs::uniform_cube",
        ),
        m(
            "compact_rows",
            "graph::csr::Graph::from_rows",
            "tests/gpu_vs_cpu.rs::uniform_cube",
        ),
        m(
            "edge_length_sum",
            "graph::sigma::knn_mean",
            "tests/gpu_vs_cpu.rs::sigma_of_a_large_knn_graph",
        ),
        m(
            "sum_partials",
            "graph::csr::mean_edge_length",
            "tests/gpu_vs_cpu.rs::uniform_cube",
        ),
        m(
            "edge_weights",
            "graph::csr::Graph::weigh",
            "tests/gpu_vs_cpu.rs::uniform_cube",
        ),
    ],
};

/// Per-point features of graph filters (local variation, pairwise, local covariance).
pub const GRAPH_FILTER: ShaderSpec = ShaderSpec {
    name: "graph_filter",
    source: wgsl!("common", "graph_rows", "graph_filter"),
    entry_points: &["local_variation", "local_covariance"],
    mirrors: &[
        m(
            "local_variation",
            "filter::cpu::scores",
            "tests/filters.rs::gpu_scores_match_cpu_and_f64",
        ),
        m(
            "local_covariance",
            "filter::cpu::local_covariance",
            "tests/covariance.rs::gpu_matches_cpu",
        ),
    ],
};

/// Sparse matrix-vector products with the graph shift operators (polynomial filters).
pub const GRAPH_MATVEC: ShaderSpec = ShaderSpec {
    name: "graph_matvec",
    source: wgsl!("common", "graph_rows", "graph_matvec"),
    entry_points: &["matvec", "row_norms_linear", "add_squares", "gather", "finish_scores"],
    mirrors: &[
        m(
            "matvec",
            "filter::ops::cpu::matvec_cpu",
            "tests/filters.rs::hinge_with_texture_top_covers_fold_and_texture_edge",
        ),
        m(
            "row_norms_linear",
            "filter::ops::cpu::linear_row_norms_cpu",
            "tests/filters.rs::low_pass_and_polynomial_match_cpu",
        ),
        m(
            "add_squares",
            "filter::cpu::scores_with",
            "tests/filters.rs::hinge_with_texture_top_covers_fold_and_texture_edge",
        ),
        m(
            "gather",
            "filter::cpu::scores_with",
            "tests/filters.rs::hinge_with_texture_top_covers_fold_and_texture_edge",
        ),
        m(
            "finish_scores",
            "filter::Finish::value",
            "tests/filters.rs::gpu_scores_match_cpu_and_f64",
        ),
    ],
};

/// Graph filters on blocks of random probe vectors (row norms of polynomials, leverage
/// scores of the ideal low-pass) and the coordinates' Gram matrix.
pub const GRAPH_PROBES: ShaderSpec = ShaderSpec {
    name: "graph_probes",
    source: wgsl!("common", "graph_rows", "graph_probes"),
    entry_points: &[
        "probe_init",
        "probe_step",
        "probe_moment",
        "probe_square",
        "gram_partials",
    ],
    mirrors: &[
        m(
            "probe_init",
            "filter::probes::cpu::probe_block",
            "tests/spectral.rs::polynomial_row_norms_are_exact_for_two_taps_and_estimated_beyond",
        ),
        m(
            "probe_step",
            "filter::probes::cpu::step_block_cpu",
            "tests/spectral.rs::polynomial_row_norms_are_exact_for_two_taps_and_estimated_beyond",
        ),
        m(
            "probe_moment",
            "filter::probes::cpu::moments_cpu",
            "tests/spectral.rs::ideal_low_pass_estimates_the_exact_leverage_scores_on_the_bunny",
        ),
        m(
            "probe_square",
            "filter::probes::cpu::probe_norms_cpu",
            "tests/spectral.rs::polynomial_row_norms_are_exact_for_two_taps_and_estimated_beyond",
        ),
        m(
            "gram_partials",
            "filter::signals::spectral_norm",
            "tests/spectral.rs::spectral_norm_on_the_gpu_matches_the_cpu",
        ),
    ],
};

/// The uniform floor of a sampling distribution, and the copy kernel that the CDF (the
/// general scan's hierarchical mode, [`SCAN`]) is benchmarked against.
pub const CDF: ShaderSpec = ShaderSpec {
    name: "cdf",
    source: wgsl!("common", "cdf"),
    entry_points: &["apply_floor", "cap_in_order", "copy_f32"],
    mirrors: &[
        m(
            "apply_floor",
            "sample::cpu::apply_floor",
            "tests/sampler.rs::gpu_draws_what_the_cpu_draws",
        ),
        m(
            "cap_in_order",
            "sample::stratified::cap_in_order",
            "tests/stratified.rs::gpu_keeps_what_the_cpu_keeps",
        ),
        m(
            "copy_f32",
            "-",
            "the bandwidth baseline of `bench` (a plain copy): nothing to mirror",
        ),
    ],
};

/// Draws from the CDF, sort keys of the key-based samplers, and sample flags.
pub const SAMPLE: ShaderSpec = ShaderSpec {
    name: "sample",
    source: wgsl!("common", "sample"),
    entry_points: &["draw_tiles", "draw_points", "draw_keys", "mark_indices", "map_draws"],
    mirrors: &[
        m(
            "draw_tiles",
            "sample::cpu::draw_iid",
            "tests/sampler.rs::gpu_draws_what_the_cpu_draws",
        ),
        m(
            "draw_points",
            "sample::cpu::draw_iid",
            "tests/sampler.rs::gpu_draws_what_the_cpu_draws",
        ),
        m(
            "draw_keys",
            "sample::cpu::draw_key",
            "tests/sampler.rs::gpu_draws_what_the_cpu_draws",
        ),
        m(
            "mark_indices",
            "sample::cpu::mark",
            "tests/resident.rs::marks_set_on_the_gpu_match_the_cpu_mirror",
        ),
        m(
            "map_draws",
            "sample::stratified::sample_in_order",
            "tests/stratified.rs::gpu_keeps_what_the_cpu_keeps",
        ),
    ],
};

/// Top-M radix select of u32 keys (histogram passes, threshold, ordered compaction).
pub const RADIX_SELECT: ShaderSpec = ShaderSpec {
    name: "radix_select",
    source: wgsl!("common", "radix_select"),
    entry_points: &["select_histogram", "select_pick", "select_count", "select_scatter"],
    mirrors: &[
        m(
            "select_histogram",
            "sample::select::cpu::select_threshold",
            "tests/sampler.rs::radix_select_gpu_matches_cpu",
        ),
        m(
            "select_pick",
            "sample::select::cpu::select_threshold",
            "tests/sampler.rs::radix_select_gpu_matches_cpu",
        ),
        m(
            "select_count",
            "sample::select::cpu::select_smallest",
            "tests/sampler.rs::radix_select_gpu_matches_cpu",
        ),
        m(
            "select_scatter",
            "sample::select::cpu::select_smallest",
            "tests/sampler.rs::radix_select_gpu_matches_cpu",
        ),
    ],
};

/// The general scan (u32 or f32, inclusive or exclusive), portable kernels, with its
/// single-pass hierarchical mode (`gscan_local`, the sampler's CDF).
pub const SCAN: ShaderSpec = ShaderSpec {
    name: "scan",
    source: wgsl!("common", "scan_common", "scan"),
    entry_points: &["gscan_totals", "gscan_apply", "gscan_local"],
    mirrors: &[
        m(
            "gscan_totals",
            "gpu::scan::cpu::scan_f32",
            "tests/sampler.rs::general_scan_matches_cpu_on_both_paths",
        ),
        m(
            "gscan_apply",
            "gpu::scan::cpu::scan_f32",
            "tests/sampler.rs::general_scan_matches_cpu_on_both_paths",
        ),
        m(
            "gscan_local",
            "gpu::scan::cpu::hierarchical_scan_f32",
            "tests/sampler.rs::hierarchical_scan_matches_cpu",
        ),
    ],
};

/// The general scan's subgroup fast path: built only on devices with subgroups.
pub const SCAN_SUBGROUP: ShaderSpec = ShaderSpec {
    name: "scan_subgroup",
    source: wgsl!("common", "scan_common", "scan_subgroup"),
    entry_points: &["gscan_totals_sg", "gscan_apply_sg"],
    mirrors: &[
        m(
            "gscan_totals_sg",
            "gpu::scan::cpu::scan_u32",
            "tests/sampler.rs::general_scan_matches_cpu_on_both_paths",
        ),
        m(
            "gscan_apply_sg",
            "gpu::scan::cpu::scan_u32",
            "tests/sampler.rs::general_scan_matches_cpu_on_both_paths",
        ),
    ],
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
