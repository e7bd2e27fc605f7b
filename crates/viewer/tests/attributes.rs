//! The loaded file's attributes in the viewer: a coloured scan's RGB reaches the renderer
//! (drawn offscreen in the rgb colour mode, the picture's colours are the file's), the demo
//! has none, and the export keeps the input's attribute columns for the chosen points.
//! The render test needs a GPU adapter (lavapipe in CI) and fails loudly without one unless
//! PCRESAMPLE_ALLOW_NO_GPU=1 is set by hand; the export test runs on the CPU path.

use pcresample_core::io::{self, ReadOptions};
use pcresample_core::GpuContext;
use pcresample_viewer::attributes::Weights;
use pcresample_viewer::camera::OrbitCamera;
use pcresample_viewer::compute::{compute, extras, load, LoadedCloud, Params, SampleMode, Source};
use pcresample_viewer::render::offscreen::render_image;
use pcresample_viewer::render::{
    CloudBuffers, ColorMode, PointRenderer, ScoreScale, Selection, Style, ViewDraw, COLOR_FORMAT, FLAG_GRAPH,
};
use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::Arc;

fn gpu() -> Option<Arc<GpuContext>> {
    match GpuContext::new_headless() {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("PCRESAMPLE_ALLOW_NO_GPU").as_deref() == Ok("1") => {
            eprintln!("SKIPPED (PCRESAMPLE_ALLOW_NO_GPU=1): {e}");
            None
        }
        Err(e) => panic!(
            "GPU tests need an adapter: {e}\nOn Debian/Ubuntu install lavapipe with \
             `apt-get install mesa-vulkan-drivers`; set PCRESAMPLE_ALLOW_NO_GPU=1 only to skip by hand."
        ),
    }
}

/// True (after one line on stderr) when ../shared/data is absent; see the root tests'
/// `common::no_shared_data` (PCRESAMPLE_SHARED_DATA=required makes it a failure).
fn no_shared_data() -> bool {
    static ABSENT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ABSENT.get_or_init(|| {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
        // PCRESAMPLE_SHARED_DATA=absent plays a clone without the folder (to check the skips).
        let absent =
            !dir.join("README.md").is_file() || std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() == Ok("absent");
        if absent {
            assert!(
                std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() != Ok("required"),
                "{} is absent and PCRESAMPLE_SHARED_DATA=required",
                dir.display()
            );
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: {} is absent, so the viewer tests on real scans return early",
                dir.display()
            );
        }
        absent
    })
}

fn shared_data(name: &str) -> PathBuf {
    assert!(
        std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() != Ok("absent"),
        "{name}: this test reads ../shared/data without returning on `no_shared_data()` first"
    );
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data")
        .join(name)
}

fn milk() -> LoadedCloud {
    let path = shared_data("milk_color.pcd");
    load(&Source::File(path.clone())).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn a_coloured_scan_is_drawn_in_its_own_colours() {
    if no_shared_data() {
        return;
    }
    let scene = milk();
    let rgb = scene.rgb.as_ref().expect("milk_color.pcd has a packed rgba field");
    assert_eq!(rgb.len(), scene.cloud.len());
    let palette: HashSet<u32> = rgb.iter().map(|c| c & 0x00ff_ffff).collect();
    assert!(palette.len() > 50, "only {} distinct colours", palette.len());
    assert_eq!(scene.rgb_from, "rgb");
    assert!(
        load(&Source::Demo(1000)).expect("demo").rgb.is_none(),
        "the demo has no colour"
    );
    let bunny = load(&Source::File(shared_data("bun_zipper_res4.ply"))).expect("bun_zipper_res4.ply");
    assert_eq!(bunny.rgb_from, "intensity", "the bunny has intensity and no colour");
    let greys: HashSet<u32> = bunny.rgb.as_ref().expect("intensity as grey").iter().copied().collect();
    assert!(greys.len() > 5, "only {} grey levels", greys.len());

    let Some(ctx) = gpu() else { return };
    let renderer = PointRenderer::new(&ctx.device, COLOR_FORMAT);
    let cloud = CloudBuffers::new(&renderer, &ctx.device, scene.cloud.positions(), scene.rgb.as_deref());
    let mut cam = OrbitCamera::default();
    cam.fit(scene.bounds.0, scene.bounds.1, 1.0);
    let size = 200u32;
    let style = Style {
        point_size: 3.0,
        color_mode: ColorMode::Rgb,
        scale: ScoreScale {
            lo: 0.0,
            hi: 1.0,
            log: false,
        },
        round: false,
        edl: 0.0,
        background: [0.0, 0.0, 0.0],
        near_far: cam.near_far(),
    };
    let view = ViewDraw {
        rect: [0.0, 0.0, size as f32, size as f32],
        view_proj: cam.view_proj(1.0),
        selection: Selection::All,
        highlight: false,
        sample_bit: FLAG_GRAPH,
    };
    let target = renderer.target(&ctx.device, [size, size]);
    let img = render_image(&ctx.device, &ctx.queue, &renderer, &target, &cloud, &[view], &style).expect("render");
    let covered: Vec<[u8; 3]> = img
        .rgba
        .chunks(4)
        .map(|p| [p[0], p[1], p[2]])
        .filter(|p| p.iter().any(|&v| v > 2))
        .collect();
    assert!(covered.len() > 2000, "{} pixels covered", covered.len());
    let drawn: HashSet<[u8; 3]> = covered.iter().copied().collect();
    assert!(drawn.len() > 30, "only {} distinct colours drawn", drawn.len());
    let in_file = covered.iter().filter(|p| palette.contains(&pack(**p))).count();
    assert!(
        in_file * 10 >= covered.len() * 9,
        "{in_file} of {} drawn pixels have a colour of the file",
        covered.len()
    );
}

fn pack(p: [u8; 3]) -> u32 {
    u32::from(p[0]) | (u32::from(p[1]) << 8) | (u32::from(p[2]) << 16)
}

fn params(rgb_weight: f32) -> Params {
    Params {
        graph: pcresample_core::GraphConfig::default(),
        filter: pcresample_core::filter::Filter::default(),
        mode: SampleMode::Single(pcresample_core::sample::SamplerKind::Distinct),
        ratio: 0.1,
        seed: 5,
        floor: 0.0,
        weights: Weights {
            rgb: rgb_weight,
            intensity: 0.0,
        },
    }
}

/// Share of points whose scores differ by more than `rel` relative (of the larger).
fn share_differing(a: &[f32], b: &[f32], rel: f32) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .filter(|(x, y)| (**x - **y).abs() > rel * x.abs().max(y.abs()).max(1e-12))
        .count();
    d as f64 / a.len() as f64
}

#[test]
fn the_rgb_weight_changes_the_scores_alike_on_gpu_and_cpu() {
    if no_shared_data() {
        return;
    }
    let scene = milk();
    let (tx, _rx) = std::sync::mpsc::channel();
    let cpu = pcresample_core::Engine::Cpu(2);
    let plain = compute(&cpu, &scene.cloud, &scene.signals, &params(0.0), 1, &tx).expect("geometry alone");
    let coloured = compute(&cpu, &scene.cloud, &scene.signals, &params(2.0), 1, &tx).expect("with rgb");
    let changed = share_differing(&plain.scores, &coloured.scores, 0.01);
    assert!(changed > 0.2, "the rgb weight changed only {changed:.3} of the scores");
    assert_ne!(plain.sample.indices, coloured.sample.indices, "same sample with colour");
    let Some(ctx) = gpu() else { return };
    let gpu = pcresample_core::Engine::Gpu(ctx);
    let on_gpu = compute(&gpu, &scene.cloud, &scene.signals, &params(2.0), 1, &tx).expect("with rgb on the GPU");
    let off = share_differing(&on_gpu.scores, &coloured.scores, 1e-3);
    assert!(
        off < 0.01,
        "GPU and CPU scores with rgb differ at {off:.4} of the points"
    );
}

#[test]
fn the_export_keeps_the_input_attributes_of_the_chosen_points() {
    if no_shared_data() {
        return;
    }
    let scene = milk();
    let engine = pcresample_core::Engine::Cpu(2);
    let params = params(0.0);
    let (tx, _rx) = std::sync::mpsc::channel();
    let c = compute(&engine, &scene.cloud, &scene.signals, &params, 1, &tx).expect("recompute");
    // The scan has exact duplicates (zero scores): the LOD order still comes, without them.
    let main = pcresample_viewer::compute::Main {
        cloud: &scene.cloud,
        reference: &scene.reference,
        scores: &c.scores,
        on_gpu: c.gpu.as_ref(),
        sample: &c.sample.indices,
    };
    let e = extras(&engine, &main, 5, 1, &tx).expect("extras on a scan with duplicates");
    // The eval figures of both sides come with the extras.
    let f = e.figures.expect("a small scan is measured").expect("figures");
    assert!(f.sample.kept > 0 && f.uniform.kept > 0);
    let zero = c.scores.iter().filter(|&&s| s <= 0.0).count();
    assert!(zero > 0, "milk_color.pcd has duplicate points");
    assert_eq!(e.lod.len(), scene.cloud.len() - zero);
    let dir = std::env::temp_dir().join(format!("pcresample-viewer-export-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("resampled.ply");
    pcresample_viewer::attributes::export(&path, &scene, &c).expect("export");
    let back = io::read(&path, &ReadOptions::default()).expect("read the export back");
    let _ = std::fs::remove_dir_all(&dir);

    let keep = &c.sample.indices;
    assert_eq!(back.len(), keep.len());
    let src = scene.table.column("rgba").expect("input rgba column");
    let out = back.column("rgba").expect("the export keeps the rgba column");
    assert_eq!(out.ty, src.ty);
    for (k, &i) in keep.iter().enumerate() {
        assert_eq!(back.xyz[k], scene.table.xyz[i as usize], "coordinates of point {i}");
        assert_eq!(out.bytes(k), src.bytes(i as usize), "rgba of point {i}");
    }
    let index = back.column("index").expect("index column");
    let rows: Vec<f64> = (0..keep.len()).map(|k| index.get(k)).collect();
    let want_rows: Vec<f64> = keep.iter().map(|&i| f64::from(i)).collect();
    assert_eq!(rows, want_rows, "index column");
    let rgb = back.rgb().expect("colour readable from the export");
    let want = scene.table.rgb().expect("input colour");
    for (k, &i) in keep.iter().enumerate().step_by(97) {
        for ch in 0..3 {
            assert!(
                (rgb[ch][k] - want[ch][i as usize]).abs() < 1e-6,
                "channel {ch} of point {i}"
            );
        }
    }
}

#[test]
fn a_filter_bank_export_adds_the_band_column() {
    if no_shared_data() {
        return;
    }
    let scene = milk();
    let (tx, _rx) = std::sync::mpsc::channel();
    let p = Params {
        mode: SampleMode::Bank { share: 0.6 },
        ..params(1.0)
    };
    let c = compute(
        &pcresample_core::Engine::Cpu(2),
        &scene.cloud,
        &scene.signals,
        &p,
        1,
        &tx,
    )
    .expect("bank");
    let bands = c.bands.clone().expect("a bank has bands");
    let dir = std::env::temp_dir().join(format!("pcresample-viewer-bank-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("bank.ply");
    pcresample_viewer::attributes::export(&path, &scene, &c).expect("export");
    let back = io::read(&path, &ReadOptions::default()).expect("read the export back");
    let _ = std::fs::remove_dir_all(&dir);
    let band = back.column("band").expect("band column");
    let got: Vec<f64> = (0..band.len()).map(|k| band.get(k)).collect();
    let want: Vec<f64> = bands.iter().map(|&b| f64::from(b)).collect();
    assert_eq!(got, want);
    assert!(back.column("rgba").is_some(), "input colour kept");
    assert!(pcresample_viewer::attributes::export("".as_ref(), &scene, &c).is_err());
}
