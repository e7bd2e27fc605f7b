//! [`Kernel`]: every compute entry point as a value, so host code names a kernel the compiler
//! checks instead of a string. `tests/validate.rs` checks the list against [`crate::ALL`] and
//! [`crate::SUBGROUP_MODULES`] both ways.

use crate::ShaderSpec;

macro_rules! kernels {
    ($($variant:ident = $spec:ident $entry:literal $params:ident,)+) => {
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

            /// The WGSL name of its uniform params struct (the [`crate::layout`] mirror of the
            /// same name implements [`crate::layout::Params`]).
            pub const fn params(self) -> &'static str {
                match self {
                    $(Kernel::$variant => <crate::layout::$params as crate::layout::Params>::WGSL,)+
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
    BboxPoints = BBOX "bbox_points" ReduceParams,
    BboxPartials = BBOX "bbox_partials" ReduceParams,
    RadixCount = RADIX_SORT "radix_count" SortParams,
    RadixScatter = RADIX_SORT "radix_scatter" SortParams,
    CellKeys = GRID_HASH "cell_keys" GridParams,
    GatherPoints = GRID_HASH "gather_points" GridParams,
    BuildDirectory = GRID_HASH "build_directory" GridParams,
    KnnSearch = KNN_SEARCH "knn_search" SearchParams,
    RadiusSearch = RADIUS_SEARCH "radius_search" SearchParams,
    RowCounts = GRAPH_WEIGHTS "row_counts" EdgeParams,
    CompactRows = GRAPH_WEIGHTS "compact_rows" EdgeParams,
    EdgeLengthSum = GRAPH_WEIGHTS "edge_length_sum" EdgeParams,
    SumPartials = GRAPH_WEIGHTS "sum_partials" EdgeParams,
    EdgeWeights = GRAPH_WEIGHTS "edge_weights" EdgeParams,
    LocalVariation = GRAPH_FILTER "local_variation" FilterParams,
    LocalCovariance = GRAPH_FILTER "local_covariance" FilterParams,
    Matvec = GRAPH_MATVEC "matvec" MatvecParams,
    RowNormsLinear = GRAPH_MATVEC "row_norms_linear" MatvecParams,
    AddSquares = GRAPH_MATVEC "add_squares" MatvecParams,
    Gather = GRAPH_MATVEC "gather" MatvecParams,
    FinishScores = GRAPH_MATVEC "finish_scores" MatvecParams,
    ProbeInit = GRAPH_PROBES "probe_init" ProbeParams,
    ProbeStep = GRAPH_PROBES "probe_step" ProbeParams,
    ProbeMoment = GRAPH_PROBES "probe_moment" ProbeParams,
    ProbeSquare = GRAPH_PROBES "probe_square" ProbeParams,
    GramPartials = GRAPH_PROBES "gram_partials" ProbeParams,
    ApplyFloor = CDF "apply_floor" CdfParams,
    CapInOrder = CDF "cap_in_order" CdfParams,
    CopyF32 = CDF "copy_f32" CdfParams,
    DrawTiles = SAMPLE "draw_tiles" SampleParams,
    DrawPoints = SAMPLE "draw_points" SampleParams,
    DrawKeys = SAMPLE "draw_keys" SampleParams,
    MarkIndices = SAMPLE "mark_indices" SampleParams,
    MapDraws = SAMPLE "map_draws" SampleParams,
    SelectHistogram = RADIX_SELECT "select_histogram" SelectParams,
    SelectPick = RADIX_SELECT "select_pick" SelectParams,
    SelectCount = RADIX_SELECT "select_count" SelectParams,
    SelectScatter = RADIX_SELECT "select_scatter" SelectParams,
    GscanTotals = SCAN "gscan_totals" ScanTileParams,
    GscanApply = SCAN "gscan_apply" ScanTileParams,
    GscanLocal = SCAN "gscan_local" ScanTileParams,
    GscanTotalsSg = SCAN_SUBGROUP "gscan_totals_sg" ScanTileParams,
    GscanApplySg = SCAN_SUBGROUP "gscan_apply_sg" ScanTileParams,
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
