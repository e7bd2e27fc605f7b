//! CPU-only checks of the renderer's WGSL, as `crates/shaders/tests/validate.rs` does for
//! the compute kernels: both modules parse and validate with naga, have the entry points the
//! pipelines name, and their uniform structs have the size and field offsets of the Rust
//! mirrors in `render/uniforms.rs`.

use naga::valid::{Capabilities, ValidationFlags, Validator};
use pcresample_viewer::render::uniforms::{CompositeUniform, ViewUniform};
use std::mem::{offset_of, size_of};

const POINTS: &str = include_str!("../src/render/points.wgsl");
const COMPOSITE: &str = include_str!("../src/render/composite.wgsl");

fn module(name: &str, source: &str) -> naga::Module {
    let module =
        naga::front::wgsl::parse_str(source).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    Validator::new(ValidationFlags::all(), Capabilities::empty())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    module
}

fn entry_points(module: &naga::Module) -> Vec<(String, naga::ShaderStage)> {
    module.entry_points.iter().map(|e| (e.name.clone(), e.stage)).collect()
}

/// The members (name, offset) and size of struct `name` as naga lays it out.
fn layout(module: &naga::Module, name: &str) -> (Vec<(String, usize)>, usize) {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).expect("layout");
    let inner = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .map(|(_, t)| &t.inner)
        .unwrap_or_else(|| panic!("no struct {name}"));
    let naga::TypeInner::Struct { members, span } = inner else {
        panic!("{name} is not a struct")
    };
    let fields = members
        .iter()
        .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
        .collect();
    (fields, *span as usize)
}

fn assert_mirrors(module: &naga::Module, name: &str, size: usize, rust: &[(&str, usize)]) {
    let (fields, span) = layout(module, name);
    assert_eq!(span, size, "{name} size");
    let wgsl: Vec<(&str, usize)> = fields.iter().map(|(n, o)| (n.as_str(), *o)).collect();
    assert_eq!(wgsl, rust, "{name} members (name, offset) against the Rust mirror");
}

#[test]
fn points_wgsl_validates_and_view_matches_its_mirror() {
    let m = module("points.wgsl", POINTS);
    let stages = entry_points(&m);
    assert!(
        stages.iter().any(|(_, s)| *s == naga::ShaderStage::Vertex),
        "{stages:?}"
    );
    assert!(
        stages.iter().any(|(_, s)| *s == naga::ShaderStage::Fragment),
        "{stages:?}"
    );
    assert_mirrors(
        &m,
        "View",
        size_of::<ViewUniform>(),
        &[
            ("view_proj", offset_of!(ViewUniform, view_proj)),
            ("viewport", offset_of!(ViewUniform, viewport)),
            ("point_size", offset_of!(ViewUniform, point_size)),
            ("color_mode", offset_of!(ViewUniform, color_mode)),
            ("score_lo", offset_of!(ViewUniform, score_lo)),
            ("score_hi", offset_of!(ViewUniform, score_hi)),
            ("log_scale", offset_of!(ViewUniform, log_scale)),
            ("select", offset_of!(ViewUniform, select)),
            ("stride", offset_of!(ViewUniform, stride)),
            ("highlight", offset_of!(ViewUniform, highlight)),
            ("sample_bit", offset_of!(ViewUniform, sample_bit)),
            ("round", offset_of!(ViewUniform, round)),
        ],
    );
}

#[test]
fn composite_wgsl_validates_and_composite_matches_its_mirror() {
    let m = module("composite.wgsl", COMPOSITE);
    let stages = entry_points(&m);
    assert_eq!(
        stages.iter().filter(|(_, s)| *s == naga::ShaderStage::Fragment).count(),
        2,
        "fs_composite and fs_edl: {stages:?}"
    );
    assert_mirrors(
        &m,
        "Composite",
        size_of::<CompositeUniform>(),
        &[
            ("background", offset_of!(CompositeUniform, background)),
            ("near", offset_of!(CompositeUniform, near)),
            ("far", offset_of!(CompositeUniform, far)),
            ("edl_strength", offset_of!(CompositeUniform, edl_strength)),
            ("edl_radius", offset_of!(CompositeUniform, edl_radius)),
            ("size", offset_of!(CompositeUniform, size)),
            ("origin", offset_of!(CompositeUniform, origin)),
        ],
    );
}

#[test]
fn the_pipelines_name_entry_points_that_exist() {
    // render/pipelines.rs looks the entry points up by name when it builds its pipelines.
    let source = include_str!("../src/render/pipelines.rs");
    let names: Vec<String> = [module("points.wgsl", POINTS), module("composite.wgsl", COMPOSITE)]
        .iter()
        .flat_map(|m| entry_points(m).into_iter().map(|(n, _)| n))
        .collect();
    let mut named = 0;
    for quoted in source.split("entry_point: Some(\"").skip(1) {
        let name = &quoted[..quoted.find('"').expect("closing quote")];
        assert!(
            names.iter().any(|n| n == name),
            "render/pipelines.rs names `{name}`, not in {names:?}"
        );
        named += 1;
    }
    assert!(named >= 4, "found {named} entry-point names in render/pipelines.rs");
}
