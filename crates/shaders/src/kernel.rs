//! [`Kernel`]: every compute entry point as a value, so host code names a kernel the compiler
//! checks instead of a string. `tests/validate.rs` checks the list against [`crate::ALL`] and
//! [`crate::SUBGROUP_MODULES`] both ways.

use crate::ShaderSpec;

macro_rules! kernels {
    ($($variant:ident = $spec:ident $entry:literal,)+) => {
        /// One compute entry point of one WGSL module.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum Kernel {
            $(
                #[doc = concat!("`", $entry, "` in `", stringify!($spec), "`.")]
                $variant,
            )+
        }

        impl Kernel {
            /// Every kernel, in module order.
            pub const ALL: &'static [Kernel] = &[$(Kernel::$variant),+];

            /// The WGSL entry point's name.
            pub const fn name(self) -> &'static str {
                match self {
                    $(Kernel::$variant => $entry,)+
                }
            }

            /// The module that defines it.
            pub const fn spec(self) -> &'static ShaderSpec {
                match self {
                    $(Kernel::$variant => &crate::$spec,)+
                }
            }
        }
    };
}

kernels! {
    BboxPoints = BBOX "bbox_points",
    BboxPartials = BBOX "bbox_partials",
    RadixCount = RADIX_SORT "radix_count",
    RadixScatter = RADIX_SORT "radix_scatter",
    CellKeys = GRID_HASH "cell_keys",
    GatherPoints = GRID_HASH "gather_points",
    BuildDirectory = GRID_HASH "build_directory",
    KnnSearch = KNN_SEARCH "knn_search",
    RadiusSearch = RADIUS_SEARCH "radius_search",
    RowCounts = GRAPH_WEIGHTS "row_counts",
    CompactRows = GRAPH_WEIGHTS "compact_rows",
    EdgeLengthSum = GRAPH_WEIGHTS "edge_length_sum",
    SumPartials = GRAPH_WEIGHTS "sum_partials",
    EdgeWeights = GRAPH_WEIGHTS "edge_weights",
    LocalVariation = GRAPH_FILTER "local_variation",
    Matvec = GRAPH_MATVEC "matvec",
    RowNormsLinear = GRAPH_MATVEC "row_norms_linear",
    AddSquares = GRAPH_MATVEC "add_squares",
    Gather = GRAPH_MATVEC "gather",
    FinishScores = GRAPH_MATVEC "finish_scores",
    ProbeInit = GRAPH_PROBES "probe_init",
    ProbeStep = GRAPH_PROBES "probe_step",
    ProbeMoment = GRAPH_PROBES "probe_moment",
    ProbeSquare = GRAPH_PROBES "probe_square",
    GramPartials = GRAPH_PROBES "gram_partials",
    ApplyFloor = CDF "apply_floor",
    CopyF32 = CDF "copy_f32",
    DrawTiles = SAMPLE "draw_tiles",
    DrawPoints = SAMPLE "draw_points",
    DrawKeys = SAMPLE "draw_keys",
    MarkIndices = SAMPLE "mark_indices",
    SelectHistogram = RADIX_SELECT "select_histogram",
    SelectPick = RADIX_SELECT "select_pick",
    SelectCount = RADIX_SELECT "select_count",
    SelectScatter = RADIX_SELECT "select_scatter",
    GscanTotals = SCAN "gscan_totals",
    GscanApply = SCAN "gscan_apply",
    GscanLocal = SCAN "gscan_local",
    GscanTotalsSg = SCAN_SUBGROUP "gscan_totals_sg",
    GscanApplySg = SCAN_SUBGROUP "gscan_apply_sg",
}

impl Kernel {
    /// Position in [`Kernel::ALL`] (a dense index for tables of pipelines).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Whether the kernel needs subgroup operations (built only on devices that have them).
    pub fn needs_subgroups(self) -> bool {
        crate::SUBGROUP_MODULES.iter().any(|s| s.name == self.spec().name)
    }
}

impl Kernel {
    /// The storage bindings of the kernel's module (see [`crate::bind`]); the kernel itself
    /// may use fewer.
    pub fn bindings(self) -> &'static [(&'static str, u32)] {
        let module = self.spec().name;
        crate::bind::BY_MODULE
            .iter()
            .find(|(m, _)| *m == module)
            .map_or(&[], |(_, list)| list)
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
