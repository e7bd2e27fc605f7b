//! CPU-only checks of the WGSL sources: every module parses and validates with naga, has its
//! entry points with the Rust workgroup size, shares constants with `consts`, and every
//! `layout` struct has the size and field offsets of its WGSL twin.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use pcresample_shaders::{bind, consts, layout, log2, Kernel, ALL, SUBGROUP_MODULES};
use std::mem::{offset_of, size_of};

fn parse(name: &str, source: &str) -> naga::Module {
    naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name}.wgsl: {}", e.emit_to_string(source)))
}

#[test]
fn every_shader_parses_and_validates() {
    let subgroups = SUBGROUP_MODULES.iter().map(|s| (s, Capabilities::SUBGROUP));
    for (spec, caps) in ALL.iter().map(|s| (s, Capabilities::empty())).chain(subgroups) {
        let module = parse(spec.name, spec.source);
        Validator::new(ValidationFlags::all(), caps)
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}.wgsl: {}", spec.name, e.emit_to_string(spec.source)));
        for entry in spec.entry_points {
            let ep = module
                .entry_points
                .iter()
                .find(|ep| ep.name == *entry)
                .unwrap_or_else(|| panic!("{}.wgsl has no entry point {entry}", spec.name));
            assert_eq!(
                ep.workgroup_size,
                [consts::WORKGROUP_SIZE, 1, 1],
                "{}::{entry} workgroup size",
                spec.name
            );
        }
        assert_eq!(
            module.entry_points.len(),
            spec.entry_points.len(),
            "{} entry points listed",
            spec.name
        );
    }
}

fn const_u32(module: &naga::Module, name: &str) -> Option<u32> {
    module.constants.iter().find_map(|(_, c)| {
        if c.name.as_deref() != Some(name) {
            return None;
        }
        match module.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => Some(v),
            naga::Expression::Literal(naga::Literal::AbstractInt(v)) => u32::try_from(v).ok(),
            _ => None,
        }
    })
}

#[test]
fn entry_points_are_unique() {
    // A `Kernel` is named after its entry point: a name in two modules could not say which
    // module it means.
    let mut seen = std::collections::HashMap::new();
    for spec in ALL.iter().chain(SUBGROUP_MODULES) {
        for entry in spec.entry_points {
            if let Some(other) = seen.insert(*entry, spec.name) {
                panic!("entry point {entry} in both {other}.wgsl and {}.wgsl", spec.name);
            }
        }
    }
}

#[test]
fn subgroup_modules_need_the_capability() {
    // The portable path must stay portable and the fast path must really use subgroups.
    for spec in SUBGROUP_MODULES {
        let module = parse(spec.name, spec.source);
        assert!(
            Validator::new(ValidationFlags::all(), Capabilities::empty())
                .validate(&module)
                .is_err(),
            "{} validates without subgroups",
            spec.name
        );
    }
}

#[test]
fn constants_match_rust() {
    // Every named constant (modes included) has its value in each module that defines it,
    // and each is defined somewhere; a mode constant in WGSL must be one of them.
    let mut seen = 0;
    let mut found = std::collections::BTreeSet::new();
    for spec in ALL {
        let module = parse(spec.name, spec.source);
        for &(name, value) in consts::NAMED {
            if let Some(v) = const_u32(&module, name) {
                assert_eq!(v, value, "{}.wgsl: {name}", spec.name);
                seen += 1;
                found.insert(name);
            }
        }
        for (_, c) in module.constants.iter() {
            let Some(name) = c.name.as_deref() else { continue };
            let modes = ["OP_", "FINISH_", "FILTER_", "RADIUS_", "ROWS_", "KEYS_", "DRAW_"];
            if modes.iter().any(|p| name.starts_with(p)) {
                assert!(
                    consts::NAMED.iter().any(|&(n, _)| n == name),
                    "{}.wgsl: mode constant {name} has no Rust twin in consts::NAMED",
                    spec.name
                );
            }
        }
    }
    for &(name, _) in consts::NAMED {
        assert!(found.contains(name), "consts::{name} is defined in no WGSL module");
    }
    assert!(seen >= ALL.len() * 4, "constants were found ({seen})");
}

/// (offset, size) of every member of the WGSL struct `name`, and its span.
fn wgsl_layout(spec_name: &str, name: &str) -> (Vec<(String, u32)>, u32) {
    let spec = ALL.iter().find(|s| s.name == spec_name).expect("module");
    let module = parse(spec.name, spec.source);
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                let fields = members
                    .iter()
                    .map(|m| (m.name.clone().unwrap_or_default(), m.offset))
                    .collect();
                return (fields, *span);
            }
        }
    }
    panic!("{spec_name}.wgsl has no struct {name}");
}

macro_rules! check_layout {
    ($module:literal, $ty:ident, [$($field:ident),+]) => {{
        let (fields, span) = wgsl_layout($module, stringify!($ty));
        assert_eq!(span as usize, size_of::<layout::$ty>(), "{} size", stringify!($ty));
        let rust = [$((stringify!($field), offset_of!(layout::$ty, $field))),+];
        assert_eq!(fields.len(), rust.len(), "{} field count", stringify!($ty));
        for ((wname, woff), (rname, roff)) in fields.iter().zip(rust) {
            assert_eq!(wname, rname, "{} field order", stringify!($ty));
            assert_eq!(*woff as usize, roff, "{}.{} offset", stringify!($ty), rname);
        }
    }};
}

#[test]
fn layouts_match_wgsl() {
    check_layout!(
        "graph_matvec",
        MatvecParams,
        [row0, rows, groups_x, budget, op, _pad0, h, weight]
    );
    check_layout!(
        "graph_probes",
        ProbeParams,
        [
            row0,
            rows,
            groups_x,
            budget,
            n,
            block,
            op,
            first_probe,
            k0,
            k1,
            slot,
            groups,
            alpha,
            beta,
            gamma,
            inv_probes,
            source,
            _pad0,
            _pad1,
            _pad2
        ]
    );
    check_layout!(
        "graph_filter",
        FilterParams,
        [row0, rows, groups_x, budget, mode, sigma, skip, _pad1]
    );
    check_layout!("cdf", CdfParams, [n, groups_x, scale, offset, lift, gain, _pad0, _pad1]);
    check_layout!("scan", WeightStats, [bad, first_bad, positive, _pad]);
    check_layout!(
        "sample",
        SampleParams,
        [
            n, draws, levels, groups_x, len, key0, key1, mode, draw, offset, base, tile_base, chunk_len, keys_out,
            mark_bit, _pad0, _pad1
        ]
    );
    check_layout!(
        "radix_select",
        SelectParams,
        [n, groups_x, base, tile_base, tiles, shift, count, round]
    );
    check_layout!("radix_select", SelectState, [prefix, mask, rank, _pad]);
    check_layout!(
        "scan",
        ScanTileParams,
        [n, groups_x, tile_base, is_f32, inclusive, in_place, validate, base]
    );
    check_layout!("bbox", ReduceParams, [n, groups_x, _pad0, _pad1]);
    check_layout!("radix_sort", SortParams, [n, groups_x, shift, tiles]);
    check_layout!(
        "grid_hash",
        GridParams,
        [origin, bits, order, n, groups_x, dir_bits, dir_shift]
    );
    check_layout!(
        "knn_search",
        SearchParams,
        [
            origin,
            extra,
            bits,
            order,
            n,
            k,
            row0,
            rows,
            groups_x,
            budget,
            dir_bits,
            dir_shift,
            max_level,
            start_level,
            mode,
            list_mode,
            list_in,
            list_out,
            block_level,
            _pad1,
            _pad2,
            _pad3,
            _pad4,
            _pad5
        ]
    );
    check_layout!(
        "graph_weights",
        EdgeParams,
        [
            row0,
            rows,
            edges,
            groups_x,
            stride,
            out_base,
            budget,
            sums,
            sigma_scale,
            sample_k,
            sample_block,
            sample_stride
        ]
    );
}

#[test]
fn state_layouts_match_wgsl() {
    for (module, name, row) in [
        ("knn_search", "SearchState", layout::SEARCH_STATE_ROW_BYTES),
        ("graph_weights", "WeightState", layout::WEIGHT_STATE_ROW_BYTES),
        ("graph_filter", "FilterState", layout::FILTER_STATE_ROW_BYTES),
    ] {
        let (fields, _) = wgsl_layout(module, name);
        let rows = fields.iter().find(|(n, _)| n == "rows").expect("rows member");
        assert_eq!(u64::from(rows.1), layout::STATE_HEADER_BYTES, "{name} header");
        let stride = if name == "WeightState" { 8 } else { 32 };
        assert_eq!(row, stride, "{name} row bytes");
    }
    // local_covariance indexes FilterState's vec4 rows COVARIANCE_STATE_VEC4S at a time
    // (that constant is checked against the WGSL by constants_match_rust).
    assert_eq!(
        layout::COVARIANCE_STATE_ROW_BYTES,
        16 * u64::from(consts::COVARIANCE_STATE_VEC4S)
    );
}

#[test]
fn covariance_line_floor_matches_rust() {
    let spec = ALL
        .iter()
        .find(|s| s.name == "graph_filter")
        .expect("graph_filter.wgsl");
    let module = parse(spec.name, spec.source);
    let (_, c) = module
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some("COVARIANCE_MIN_MINORS"))
        .expect("COVARIANCE_MIN_MINORS");
    let value = match module.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::F32(v)) => v,
        #[allow(clippy::cast_possible_truncation, reason = "the literal is an f32 constant")]
        naga::Expression::Literal(naga::Literal::AbstractFloat(v)) => v as f32,
        ref other => panic!("COVARIANCE_MIN_MINORS is {other:?}"),
    };
    assert_eq!(value.to_bits(), consts::COVARIANCE_MIN_MINORS.to_bits());
}

/// The components of constant `name`, a `vec4<i32>`, if the module defines one.
fn const_vec4_i32(module: &naga::Module, name: &str) -> Option<[i32; 4]> {
    let (_, c) = module.constants.iter().find(|(_, c)| c.name.as_deref() == Some(name))?;
    let naga::Expression::Compose { components, .. } = &module.global_expressions[c.init] else {
        return None;
    };
    let values: Vec<i32> = components
        .iter()
        .filter_map(|&e| match module.global_expressions[e] {
            naga::Expression::Literal(naga::Literal::I32(v)) => Some(v),
            naga::Expression::Literal(naga::Literal::AbstractInt(v)) => i32::try_from(v).ok(),
            _ => None,
        })
        .collect();
    values.try_into().ok()
}

#[test]
fn log2_key_constants_match_rust() {
    let spec = ALL.iter().find(|s| s.name == "sample").expect("sample.wgsl");
    let module = parse(spec.name, spec.source);
    assert_eq!(const_u32(&module, "KEY_BIAS"), Some(160 << 23), "KEY_BIAS");
    assert_eq!(log2::PIECES, 4, "one vec4 component per piece");
    for (prefix, poly) in [("L", &log2::LOG2_POLY), ("P", &log2::PHI_POLY)] {
        for (k, want) in poly.iter().enumerate() {
            let name = format!("{prefix}{k}");
            assert_eq!(const_vec4_i32(&module, &name), Some(*want), "{name} of sample.wgsl");
        }
    }
}

/// The source of module `path` (`["sample", "random"]`) of crate `root`, if it exists.
fn module_source(root: &std::path::Path, path: &[&str]) -> Option<String> {
    let dir = path.iter().fold(root.to_path_buf(), |d, s| d.join(s));
    let file = if path.is_empty() {
        root.join("lib.rs")
    } else {
        dir.with_extension("rs")
    };
    std::fs::read_to_string(file)
        .or_else(|_| std::fs::read_to_string(dir.join("mod.rs")))
        .ok()
}

/// Whether `source` defines an item called `name` (a function, type, constant or module).
fn defines(source: &str, name: &str) -> bool {
    [
        "fn ", "struct ", "enum ", "const ", "static ", "mod ", "type ", "trait ",
    ]
    .iter()
    .any(|kind| {
        source.match_indices(&format!("{kind}{name}")).any(|(at, m)| {
            let next = source[at + m.len()..].chars().next().unwrap_or(' ');
            !(next.is_alphanumeric() || next == '_')
        })
    })
}

#[test]
fn every_mirror_a_shader_names_exists() {
    // "Mirror: sample::random::{log2_lin, es_key}" in a WGSL comment must name modules of
    // pcresample_core (or consts/layout of this crate) and items defined in them: a mirror
    // renamed or removed leaves no stale pointer behind.
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let core = here.join("../core/src");
    let shaders = here.join("src");
    let path_re = |s: &str| -> Vec<String> {
        // Paths: words joined by ::, optionally ending in ::{a, b, ...}.
        let mut out = Vec::new();
        let bytes: Vec<char> = s.chars().collect();
        let mut i = 0;
        while i < bytes.len() {
            let start = i;
            while i < bytes.len() && (bytes[i].is_alphanumeric() || bytes[i] == '_' || bytes[i] == ':') {
                i += 1;
            }
            let mut word: String = bytes[start..i].iter().collect();
            if i < bytes.len() && bytes[i] == '{' && word.ends_with("::") {
                let close = bytes[i..].iter().position(|&c| c == '}').map_or(bytes.len(), |p| i + p);
                word.extend(&bytes[i..=close.min(bytes.len() - 1)]);
                i = close;
            }
            if word.contains("::") {
                out.push(word.trim_end_matches(':').to_owned());
            }
            i += 1;
        }
        out
    };
    let mut checked = 0;
    for spec in ALL {
        for line in spec
            .source
            .lines()
            .filter_map(|l| l.split_once("Mirror:").map(|(_, m)| m))
        {
            for path in path_re(line) {
                let (head, items) = match path.split_once("::{") {
                    Some((h, list)) => (
                        h.to_owned(),
                        list.trim_end_matches('}')
                            .split(',')
                            .map(str::trim)
                            .filter(|s| !s.is_empty() && *s != "...")
                            .map(str::to_owned)
                            .collect::<Vec<_>>(),
                    ),
                    None => (path.clone(), Vec::new()),
                };
                let segs: Vec<&str> = head.split("::").collect();
                let root = if matches!(segs[0], "consts" | "layout") {
                    &shaders
                } else {
                    &core
                };
                // The longest prefix that is a module; the rest are items in it (Type::method).
                let (depth, source) = (0..=segs.len())
                    .rev()
                    .find_map(|d| module_source(root, &segs[..d]).map(|s| (d, s)))
                    .unwrap_or_else(|| panic!("{}.wgsl: no module for `{path}`", spec.name));
                let mut names: Vec<String> = segs[depth..].iter().map(|s| (*s).to_owned()).collect();
                names.extend(items);
                assert!(
                    depth > 0 || !names.is_empty(),
                    "{}.wgsl: `{path}` names nothing",
                    spec.name
                );
                for name in &names {
                    assert!(
                        defines(&source, name),
                        "{}.wgsl names the mirror `{path}`: `{name}` is not defined in {}",
                        spec.name,
                        segs[..depth].join("::")
                    );
                }
                checked += 1;
            }
        }
    }
    assert!(checked >= 30, "only {checked} mirrors named in the shaders");
}

/// The source of the module a mirror path names and the items it must define: the longest
/// prefix of `path` that is a module of core, then the rest (`Type::method`: both names).
fn mirror_items(path: &str) -> Option<(String, Vec<String>)> {
    let core = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../core/src");
    let segs: Vec<&str> = path.split("::").collect();
    let (depth, source) = (1..=segs.len())
        .rev()
        .find_map(|d| module_source(&core, &segs[..d]).map(|s| (d, s)))?;
    Some((source, segs[depth..].iter().map(|s| (*s).to_owned()).collect()))
}

/// Whether `FILE::TEST_FN` names a `#[test]` function of that file (workspace-relative).
fn test_exists(spec: &str) -> bool {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let Some((file, name)) = spec.rsplit_once("::") else {
        return false;
    };
    let Ok(source) = std::fs::read_to_string(root.join(file)) else {
        return false;
    };
    let lines: Vec<&str> = source.lines().collect();
    lines.iter().enumerate().any(|(k, l)| {
        l.trim_start().starts_with(&format!("fn {name}("))
            && lines[k.saturating_sub(3)..k].iter().any(|a| a.trim() == "#[test]")
    })
}

#[test]
fn every_entry_point_names_its_mirror_and_its_comparison_test() {
    let mut checked = 0;
    for spec in ALL.iter().chain(pcresample_shaders::SUBGROUP_MODULES) {
        for entry in spec.entry_points {
            let listed: Vec<_> = spec.mirrors.iter().filter(|m| m.entry == *entry).collect();
            assert_eq!(
                listed.len(),
                1,
                "{}.wgsl: `{entry}` needs one Mirror in its ShaderSpec",
                spec.name
            );
            let m = listed[0];
            if m.cpu == "-" {
                assert!(m.test.len() > 20, "{}: `{entry}` has no mirror: say why", spec.name);
                continue;
            }
            let (source, items) =
                mirror_items(m.cpu).unwrap_or_else(|| panic!("{}: no module for `{}`", spec.name, m.cpu));
            for item in &items {
                assert!(
                    defines(&source, item),
                    "{}: mirror `{}`: `{item}` is not defined",
                    spec.name,
                    m.cpu
                );
            }
            assert!(
                test_exists(m.test),
                "{}: `{entry}`'s comparison test `{}` does not exist",
                spec.name,
                m.test
            );
            checked += 1;
        }
        for m in spec.mirrors {
            assert!(
                spec.entry_points.contains(&m.entry),
                "{}: Mirror for unknown entry `{}`",
                spec.name,
                m.entry
            );
        }
    }
    assert!(checked >= 39, "only {checked} mirrors checked");
}

#[test]
fn every_entry_point_is_a_kernel_and_every_kernel_an_entry_point() {
    let mut listed = 0;
    for spec in ALL.iter().chain(SUBGROUP_MODULES) {
        for entry in spec.entry_points {
            listed += 1;
            let kernel = Kernel::ALL
                .iter()
                .find(|k| k.name() == *entry)
                .unwrap_or_else(|| panic!("{}::{entry} has no Kernel variant", spec.name));
            assert_eq!(kernel.spec().name, spec.name, "{entry}: Kernel names another module");
        }
    }
    assert_eq!(Kernel::ALL.len(), listed, "a Kernel names no listed entry point");
    for (i, k) in Kernel::ALL.iter().enumerate() {
        assert_eq!(k.index(), i, "{k:?} is not at its index in Kernel::ALL");
        let subgroup = SUBGROUP_MODULES.iter().any(|s| s.name == k.spec().name);
        assert_eq!(k.needs_subgroups(), subgroup, "{k:?}");
    }
}

/// The module's bindings in group 0 other than the uniform params at 0: (name in capitals,
/// slot), sorted by slot; panics unless binding 0 is the uniform `params`.
fn reflected_bindings(name: &str, source: &str) -> Vec<(String, u32)> {
    let module = parse(name, source);
    let mut out = Vec::new();
    for (_, g) in module.global_variables.iter() {
        let Some(b) = &g.binding else { continue };
        assert_eq!(b.group, 0, "{name}.wgsl: {:?} outside group 0", g.name);
        let var = g.name.clone().unwrap_or_default();
        if b.binding == 0 {
            assert_eq!(var, "params", "{name}.wgsl: binding 0 is not `params`");
            assert_eq!(g.space, naga::AddressSpace::Uniform, "{name}.wgsl: params not uniform");
            continue;
        }
        out.push((var.to_uppercase(), b.binding));
    }
    out.sort_by_key(|&(_, s)| s);
    out
}

#[test]
fn bindings_are_declared_by_name_and_match_naga() {
    let modules: Vec<_> = ALL.iter().chain(SUBGROUP_MODULES).collect();
    for spec in &modules {
        let declared = bind::BY_MODULE
            .iter()
            .find(|(m, _)| *m == spec.name)
            .unwrap_or_else(|| panic!("bind:: has no list for {}.wgsl", spec.name))
            .1;
        let mut declared: Vec<(String, u32)> = declared.iter().map(|&(n, s)| (n.to_owned(), s)).collect();
        declared.sort_by_key(|&(_, s)| s);
        assert_eq!(
            declared,
            reflected_bindings(spec.name, spec.source),
            "bind::{} differs from the bindings naga reflects",
            spec.name
        );
    }
    for (m, _) in bind::BY_MODULE {
        assert!(modules.iter().any(|s| s.name == *m), "bind::{m} names no module");
    }
}

#[test]
fn every_kernel_names_the_params_struct_of_its_module() {
    for &kernel in Kernel::ALL {
        let spec = kernel.spec();
        let module = parse(spec.name, spec.source);
        let params = module
            .global_variables
            .iter()
            .find(|(_, g)| g.name.as_deref() == Some("params"))
            .unwrap_or_else(|| panic!("{}.wgsl has no params uniform", spec.name))
            .1;
        let ty = module.types[params.ty].name.clone().unwrap_or_default();
        assert_eq!(ty, kernel.params(), "{kernel}: params struct");
    }
}
