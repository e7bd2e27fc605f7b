//! Binding slots of every module's storage buffers, named after the WGSL globals:
//! `bind::grid_hash::SORTED_X` is `@binding(6) var<storage, read_write> sorted_x` in
//! grid_hash.wgsl. Binding 0 is always the uniform `params`. Declared once here; host code
//! binds buffers by these names, and `tests/validate.rs` checks every list against naga's
//! reflection of the module (same names, same slots, none missing or extra).

macro_rules! slots {
    ($($module:ident { $($name:ident = $slot:literal),+ $(,)? })+) => {
        $(
            #[doc = concat!("Storage bindings of `", stringify!($module), ".wgsl`.")]
            pub mod $module {
                $(
                    #[doc = concat!("`@binding(", stringify!($slot), ")`.")]
                    pub const $name: u32 = $slot;
                )+
                /// Every binding of the module: (WGSL name in capitals, slot).
                pub const ALL: &[(&str, u32)] = &[$((stringify!($name), $slot)),+];
            }
        )+

        /// Each module's storage bindings, by module name.
        pub const BY_MODULE: &[(&str, &[(&str, u32)])] = &[$((stringify!($module), $module::ALL)),+];
    };
}

slots! {
    bbox { XS = 1, YS = 2, ZS = 3, PARTIALS_IN = 4, PARTIALS_OUT = 5 }
    radix_sort { KEYS_IN = 1, VALS_IN = 2, COUNTS = 3, KEYS_OUT = 4, VALS_OUT = 5 }
    grid_hash { XS = 1, YS = 2, ZS = 3, KEYS = 4, VALS = 5, SORTED_X = 6, SORTED_Y = 7, SORTED_Z = 8, DIR = 9 }
    knn_search { XS = 1, YS = 2, ZS = 3, CODES = 4, DIR = 5, STATE = 6, PERM = 7, EDGES = 8 }
    radius_search { XS = 1, YS = 2, ZS = 3, CODES = 4, DIR = 5, STATE = 6, OFFSETS = 7, EDGES = 8 }
    graph_weights { SEARCH_STATE = 1, COUNTS = 2, OFFSETS = 3, LIST = 4, EDGES = 5, SUMS_IN = 6, SUMS_OUT = 7, DEGREES = 8, WSTATE = 9 }
    graph_filter { XS = 1, YS = 2, ZS = 3, OFFSETS = 4, EDGES = 5, DEGREES = 6, SCORE = 7, STATE = 8 }
    graph_matvec { OFFSETS = 1, EDGES = 2, DEGREES = 3, X = 4, Y = 5, OUT = 6, STATUS = 7, PERM = 8 }
    graph_probes { OFFSETS = 1, EDGES = 2, DEGREES = 3, U = 4, OUT = 5, ACC = 6, STATUS = 7, PERM = 8, PARTIALS = 9, SCORE = 10, XS = 11, YS = 12, ZS = 13 }
    cdf { WEIGHTS = 1, OUT = 2, ORDER = 3 }
    sample { CDF0 = 1, CDF1 = 2, CDF2 = 3, CDF3 = 4, DRAWN = 5, WEIGHTS = 6, KEYS = 7, VALS = 8, TILE_OF = 9, RESID = 10, MARKS = 11, ORDER = 12 }
    radix_select { KEYS = 1, HIST = 2, STATE = 3, COUNTS = 4, OUT_KEYS = 5, OUT_VALS = 6 }
    scan { SCAN_IN = 1, SCAN_OUT = 2, SCAN_SUMS = 3, SCAN_STATS = 4 }
    scan_subgroup { SCAN_IN = 1, SCAN_OUT = 2, SCAN_SUMS = 3, SCAN_STATS = 4 }
}
