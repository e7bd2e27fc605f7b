//! Headless tests of the point renderer: a generated scene drawn offscreen with a fixed
//! camera, checked by robust image statistics (background vs covered fractions in regions
//! where the scene must or must not be, colour-map endpoints present where the scores put
//! them), never by pixel-exact goldens. They need a GPU adapter (lavapipe in CI) and fail
//! loudly without one unless PCRESAMPLE_ALLOW_NO_GPU=1 is set by hand.

use glam::Vec3;
use pcresample_core::generate::{generate, Scene};
use pcresample_core::{GpuContext, PointCloud};
use pcresample_viewer::camera::OrbitCamera;
use pcresample_viewer::colormap::ColorMap;
use pcresample_viewer::render::offscreen::{render_image, Image};
use pcresample_viewer::render::{
    CloudBuffers, ColorMode, OrderSlot, PointRenderer, ScoreScale, Selection, Style, ViewDraw, COLOR_FORMAT,
    FLAG_GRAPH, FLAG_UNIFORM,
};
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

const SIZE: u32 = 200;
const BG: [f32; 3] = [0.0, 0.0, 0.0];

/// The unit sphere, scored by height: score = (z + 1) / 2.
fn sphere(n: usize) -> (Vec<[f32; 3]>, Vec<f32>) {
    let cloud = PointCloud::from_f64(&generate(Scene::Sphere, n, 3)).expect("finite");
    let pts = cloud.positions().to_vec();
    let scores = pts.iter().map(|p| (p[2] + 1.0) * 0.5).collect();
    (pts, scores)
}

fn camera() -> OrbitCamera {
    let mut cam = OrbitCamera {
        yaw: 0.3,
        pitch: 0.0,
        ..Default::default()
    };
    cam.fit(Vec3::splat(-1.0), Vec3::splat(1.0), 1.0);
    cam
}

fn style(cam: &OrbitCamera) -> Style {
    Style {
        point_size: 3.0,
        color_mode: ColorMode::Score,
        scale: ScoreScale {
            lo: 0.1,
            hi: 0.9,
            log: false,
        },
        round: false,
        edl: 0.0,
        background: BG,
        near_far: cam.near_far(),
    }
}

fn view(cam: &OrbitCamera, rect: [f32; 4], selection: Selection) -> ViewDraw {
    ViewDraw {
        rect,
        view_proj: cam.view_proj(rect[2] / rect[3]),
        selection,
        highlight: false,
        sample_bit: FLAG_GRAPH,
    }
}

fn is_bg(p: [u8; 4]) -> bool {
    p[0] < 3 && p[1] < 3 && p[2] < 3
}

/// Share of covered pixels in the box x0..x1, y0..y1.
fn covered(img: &Image, x0: u32, x1: u32, y0: u32, y1: u32) -> f64 {
    let mut c = 0;
    for y in y0..y1 {
        for x in x0..x1 {
            c += usize::from(!is_bg(img.pixel(x, y)));
        }
    }
    c as f64 / f64::from((x1 - x0) * (y1 - y0))
}

/// Pixels within 2 levels of `want`, and their mean row.
fn matching(img: &Image, want: [u8; 3]) -> (usize, f64) {
    let (mut n, mut ysum) = (0usize, 0f64);
    for y in 0..img.height {
        for x in 0..img.width {
            let p = img.pixel(x, y);
            if (0..3).all(|c| p[c].abs_diff(want[c]) <= 2) {
                n += 1;
                ysum += f64::from(y);
            }
        }
    }
    (n, if n > 0 { ysum / n as f64 } else { f64::NAN })
}

struct Setup {
    ctx: Arc<GpuContext>,
    renderer: PointRenderer,
    cloud: CloudBuffers,
}

fn setup(n: usize) -> Option<Setup> {
    let ctx = gpu()?;
    let renderer = PointRenderer::new(&ctx.device, COLOR_FORMAT);
    let (pts, scores) = sphere(n);
    let mut cloud = CloudBuffers::new(&renderer, &ctx.device, &pts, None);
    cloud.set_scores(&renderer, &ctx.device, &ctx.queue, &scores);
    Some(Setup { ctx, renderer, cloud })
}

fn render(s: &Setup, views: &[ViewDraw], st: &Style) -> Image {
    let target = s.renderer.target(&s.ctx.device, [SIZE, SIZE]);
    let img = render_image(&s.ctx.device, &s.ctx.queue, &s.renderer, &target, &s.cloud, views, st).expect("render");
    // VIEWER_TEST_DUMP=DIR writes every rendered frame there as a PPM, to look at by hand.
    if let Ok(dir) = std::env::var("VIEWER_TEST_DUMP") {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static K: AtomicUsize = AtomicUsize::new(0);
        let mut ppm = format!("P6 {} {} 255\n", img.width, img.height).into_bytes();
        for px in img.rgba.chunks(4) {
            ppm.extend_from_slice(&px[..3]);
        }
        let k = K.fetch_add(1, Ordering::SeqCst);
        std::fs::write(format!("{dir}/img{k}.ppm"), ppm).expect("dump");
    }
    img
}

#[test]
fn sphere_covers_the_centre_not_the_corners_and_shows_both_colour_map_ends() {
    let Some(s) = setup(40_000) else { return };
    let cam = camera();
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    let img = render(&s, &[view(&cam, full, Selection::All)], &style(&cam));
    let (a, b) = (SIZE * 2 / 5, SIZE * 3 / 5);
    let centre = covered(&img, a, b, a, b);
    assert!(centre > 0.95, "centre covered {centre:.3}");
    let corner = SIZE / 10;
    for (x0, y0) in [
        (0, 0),
        (SIZE - corner, 0),
        (0, SIZE - corner),
        (SIZE - corner, SIZE - corner),
    ] {
        let c = covered(&img, x0, x0 + corner, y0, y0 + corner);
        assert!(c < 0.01, "corner at {x0},{y0} covered {c:.3}");
    }
    // Scores below lo / above hi clamp to the table's ends: the bottom and top caps.
    let (n_lo, y_lo) = matching(&img, ColorMap::Turbo.rgb8(0.0));
    let (n_hi, y_hi) = matching(&img, ColorMap::Turbo.rgb8(1.0));
    assert!(n_lo > 100 && n_hi > 100, "endpoint pixels: low {n_lo}, high {n_hi}");
    assert!(
        y_hi < y_lo,
        "high scores (top, z up) at row {y_hi:.0}, low ones at {y_lo:.0}"
    );
    // The colour map switches without new points.
    let mut r = s.renderer;
    r.set_color_map(&s.ctx.queue, ColorMap::Viridis);
    let s = Setup { renderer: r, ..s };
    let img = render(&s, &[view(&cam, full, Selection::All)], &style(&cam));
    assert!(
        matching(&img, ColorMap::Viridis.rgb8(1.0)).0 > 100,
        "viridis top end missing"
    );
    assert_eq!(
        matching(&img, ColorMap::Turbo.rgb8(1.0)).0,
        0,
        "turbo colours after the switch"
    );
}

#[test]
fn selections_draw_fewer_points_and_side_by_side_fills_both_halves() {
    let Some(mut s) = setup(40_000) else { return };
    let cam = camera();
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    let st = Style {
        point_size: 2.0,
        ..style(&cam)
    };
    let all = covered(&render(&s, &[view(&cam, full, Selection::All)], &st), 0, SIZE, 0, SIZE);
    let few: Vec<u32> = (0..40_000).step_by(100).collect();
    s.cloud
        .set_order(&s.renderer, &s.ctx.device, &s.ctx.queue, OrderSlot::Graph, &few);
    let sub = covered(
        &render(&s, &[view(&cam, full, Selection::Order(OrderSlot::Graph, 400))], &st),
        0,
        SIZE,
        0,
        SIZE,
    );
    let stride = covered(
        &render(&s, &[view(&cam, full, Selection::Stride(100))], &st),
        0,
        SIZE,
        0,
        SIZE,
    );
    assert!(all > 0.06, "all points cover {all:.3}");
    assert!(
        sub > 0.002 && sub < all * 0.5,
        "400 of 40000 cover {sub:.3} vs {all:.3}"
    );
    assert!(
        stride > 0.002 && stride < all * 0.5,
        "every 100th covers {stride:.3} vs {all:.3}"
    );
    // An order prefix longer than the buffer is clamped, not read past its end.
    let clamped = covered(
        &render(
            &s,
            &[view(&cam, full, Selection::Order(OrderSlot::Graph, 1_000_000))],
            &st,
        ),
        0,
        SIZE,
        0,
        SIZE,
    );
    assert!((clamped - sub).abs() < 1e-9, "prefix clamp: {clamped} vs {sub}");

    let h = SIZE as f32;
    let half = h / 2.0;
    let mut narrow = cam;
    narrow.fit(Vec3::splat(-1.0), Vec3::splat(1.0), 0.5);
    let views = [
        view(&narrow, [0.0, 0.0, half, h], Selection::All),
        view(&narrow, [half, 0.0, half, h], Selection::Order(OrderSlot::Graph, 400)),
    ];
    let img = render(&s, &views, &st);
    let (q, m) = (SIZE / 4, SIZE / 2);
    let left = covered(&img, q - 5, q + 5, m - 5, m + 5);
    let right = covered(&img, m + q - 5, m + q + 5, m - 5, m + 5);
    let seam = covered(&img, m - 2, m + 2, 0, SIZE);
    assert!(left > 0.9, "left view centre covered {left:.3}");
    assert!(
        right > 0.0 && right < left,
        "right view (400 points) centre covered {right:.3}"
    );
    assert!(seam < 0.05, "the two views overlap at the seam: {seam:.3}");
}

#[test]
fn eye_dome_lighting_darkens_without_changing_coverage_and_highlight_fades_others() {
    let Some(s) = setup(40_000) else { return };
    let cam = camera();
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    let flat = style(&cam);
    let lit = Style { edl: 1.0, ..flat };
    let a = render(&s, &[view(&cam, full, Selection::All)], &flat);
    let b = render(&s, &[view(&cam, full, Selection::All)], &lit);
    let (ca, cb) = (covered(&a, 0, SIZE, 0, SIZE), covered(&b, 0, SIZE, 0, SIZE));
    assert!((ca - cb).abs() < 0.01, "coverage {ca:.3} vs {cb:.3} with EDL");
    let sum = |img: &Image| {
        img.rgba
            .chunks(4)
            .map(|p| p[..3].iter().map(|&v| u64::from(v)).sum::<u64>())
            .sum::<u64>()
    };
    assert!(sum(&b) < sum(&a), "EDL did not darken anything");

    // Highlight: no point has the sample flag, so every point is faded (darker).
    let hv = ViewDraw {
        highlight: true,
        ..view(&cam, full, Selection::All)
    };
    let c = render(&s, &[hv], &flat);
    assert!(
        sum(&c) * 10 < sum(&a) * 8,
        "faded frame not darker: {} vs {}",
        sum(&c),
        sum(&a)
    );
    // Flag half the points: those are drawn in full colour again.
    let flags: Vec<u32> = (0..40_000u32)
        .map(|i| if i % 2 == 0 { FLAG_GRAPH } else { 0 })
        .collect();
    s.cloud.set_flags(&s.ctx.queue, &flags);
    let d = render(&s, &[hv], &flat);
    assert!(sum(&d) > sum(&c), "sampled points not highlighted");
}

#[test]
fn a_recompute_on_the_same_device_feeds_the_sample_views() {
    use pcresample_viewer::compute::{compute, extras, load, Params, SampleMode, Source};
    use pcresample_viewer::stats;
    let Some(ctx) = gpu() else { return };
    let scene = load(&Source::Demo(20_000)).expect("demo city");
    let engine = pcresample_core::Engine::Gpu(ctx.clone());
    let params = Params {
        graph: pcresample_core::GraphConfig::default(),
        filter: pcresample_core::filter::Filter::default(),
        mode: SampleMode::Single(pcresample_core::sample::SamplerKind::Distinct),
        ratio: 0.05,
        seed: 3,
        floor: 0.0,
        weights: Default::default(),
    };
    let (tx, _rx) = std::sync::mpsc::channel();
    let c = compute(&engine, &scene.cloud, &scene.signals, &params, 1, &tx).expect("recompute");
    assert_eq!(c.sample.indices.len(), 1000);
    let main = pcresample_viewer::compute::Main {
        cloud: &scene.cloud,
        reference: &scene.reference,
        scores: &c.scores,
        on_gpu: c.gpu.as_ref(),
        sample: &c.sample.indices,
    };
    let e = extras(&engine, &main, 3, 1, &tx).expect("extras");
    assert_eq!(e.uniform.len(), 1000);
    assert_eq!(e.lod.len(), 20_000, "the LOD order covers every point of a small cloud");
    let mut sorted = e.lod.clone();
    sorted.sort_unstable();
    sorted.dedup();
    assert_eq!(sorted.len(), 20_000, "the LOD order is a permutation");

    // The renderer fed from core's buffers on the GPU (what the app does after a recompute
    // on its own device) ...
    let renderer = PointRenderer::new(&ctx.device, COLOR_FORMAT);
    let mut cloud = CloudBuffers::new(&renderer, &ctx.device, scene.cloud.positions(), None);
    let on_gpu = c.gpu.as_ref().expect("a GPU recompute leaves its buffers");
    let [uniform, lod] = e.gpu.as_ref().expect("and the extras theirs");
    cloud.show_from_gpu(&renderer, &ctx, on_gpu, 1000).expect("bind");
    cloud
        .show_extras_from_gpu(&renderer, &ctx, (uniform, 1000), (lod, 20_000))
        .expect("bind extras");
    // ... draws what uploading the host copies draws.
    let mut uploaded = CloudBuffers::new(&renderer, &ctx.device, scene.cloud.positions(), None);
    uploaded.set_scores(&renderer, &ctx.device, &ctx.queue, &c.scores);
    uploaded.set_flags(&ctx.queue, &stats::flags(20_000, &c.sample.indices, &e.uniform, None));
    uploaded.set_order(&renderer, &ctx.device, &ctx.queue, OrderSlot::Graph, &c.sample.indices);
    uploaded.set_order(&renderer, &ctx.device, &ctx.queue, OrderSlot::Uniform, &e.uniform);
    uploaded.set_order(&renderer, &ctx.device, &ctx.queue, OrderSlot::Lod, &e.lod);
    let mut cam = OrbitCamera::default();
    cam.fit(scene.bounds.0, scene.bounds.1, 1.0);
    let st = Style {
        color_mode: ColorMode::Sampled,
        ..style(&cam)
    };
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    let a = Setup {
        ctx: ctx.clone(),
        renderer,
        cloud,
    };
    let b = Setup {
        ctx,
        renderer: PointRenderer::new(&a.ctx.device, COLOR_FORMAT),
        cloud: uploaded,
    };
    for (sel, sample_bit, mode) in [
        (Selection::All, FLAG_GRAPH, ColorMode::Sampled),
        (Selection::All, FLAG_GRAPH, ColorMode::Score),
        (Selection::All, FLAG_UNIFORM, ColorMode::Sampled),
        (
            Selection::Order(OrderSlot::Uniform, 1000),
            FLAG_UNIFORM,
            ColorMode::Score,
        ),
        (Selection::Order(OrderSlot::Lod, 3000), FLAG_GRAPH, ColorMode::Score),
    ] {
        let v = ViewDraw {
            sample_bit,
            ..view(&cam, full, sel)
        };
        let st = Style { color_mode: mode, ..st };
        let (ia, ib) = (render(&a, &[v], &st), render(&b, &[v], &st));
        assert!(
            ia.rgba == ib.rgba,
            "{sel:?} {mode:?}: GPU-bound and uploaded buffers draw differently"
        );
    }
    let s = a;
    let orange = [255, 115, 13];
    let count = |img: &Image, want: [u8; 3]| matching(img, want).0;
    // Every point: the sampled ones orange, the rest grey.
    let all = render(&s, &[view(&cam, full, Selection::All)], &st);
    let grey = [140, 145, 158];
    assert!(
        count(&all, orange) > 50 && count(&all, grey) > count(&all, orange),
        "sampled vs not"
    );
    // The sample alone: orange only.
    let only = render(&s, &[view(&cam, full, Selection::Order(OrderSlot::Graph, 1000))], &st);
    assert!(count(&only, orange) > 50, "sample view empty");
    assert_eq!(count(&only, grey), 0, "points outside the sample drawn");
    // A LOD prefix draws fewer pixels than every point, more than nothing.
    let lod = covered(
        &render(&s, &[view(&cam, full, Selection::Order(OrderSlot::Lod, 2000))], &st),
        0,
        SIZE,
        0,
        SIZE,
    );
    let every = covered(&all, 0, SIZE, 0, SIZE);
    assert!(lod > 0.0 && lod < every, "LOD prefix covers {lod:.3}, all {every:.3}");
}

#[test]
fn rgb_and_band_modes_draw_the_points_own_colours() {
    let Some(s) = setup(40_000) else { return };
    let cam = camera();
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    // Upper half of the sphere pure green, lower half pure blue (packed RGBA8, little endian).
    let (pts, _) = sphere(40_000);
    let rgb: Vec<u32> = pts
        .iter()
        .map(|p| if p[2] > 0.0 { 0xff00_ff00 } else { 0xffff_0000 })
        .collect();
    s.cloud.set_rgb(&s.ctx.queue, &rgb);
    let img = render(
        &s,
        &[view(&cam, full, Selection::All)],
        &Style {
            color_mode: ColorMode::Rgb,
            ..style(&cam)
        },
    );
    let (g, yg) = matching(&img, [0, 255, 0]);
    let (b, yb) = matching(&img, [0, 0, 255]);
    assert!(g > 100 && b > 100, "rgb pixels: green {g}, blue {b}");
    assert!(yg < yb, "green (z > 0) drawn above blue");
    // Band mode: band 1 points take the first band colour, unflagged ones grey.
    let flags: Vec<u32> = (0..40_000u32)
        .map(|i| if i % 2 == 0 { FLAG_GRAPH | (1 << 8) } else { 0 })
        .collect();
    s.cloud.set_flags(&s.ctx.queue, &flags);
    let img = render(
        &s,
        &[view(&cam, full, Selection::All)],
        &Style {
            color_mode: ColorMode::Band,
            ..style(&cam)
        },
    );
    assert!(matching(&img, [230, 77, 26]).0 > 100, "band colour missing");
    assert!(
        matching(&img, [115, 115, 122]).0 > 100,
        "points without a band not grey"
    );
}

#[test]
fn a_streaming_pool_draws_only_its_ranges() {
    let Some(ctx) = gpu() else { return };
    let renderer = PointRenderer::new(&ctx.device, COLOR_FORMAT);
    let (pts, scores) = sphere(40_000);
    let (top, bottom): (Vec<usize>, Vec<usize>) = (0..pts.len()).partition(|&i| pts[i][2] > 0.0);
    // Two "nodes" in slots of 30,000 points: the top half at 0, the bottom half at 30,000.
    let pool = CloudBuffers::with_capacity(&renderer, &ctx.device, 60_000);
    for (start, part) in [(0u32, &top), (30_000, &bottom)] {
        let p: Vec<[f32; 3]> = part.iter().map(|&i| pts[i]).collect();
        let s: Vec<f32> = part.iter().map(|&i| scores[i]).collect();
        pool.write_points(&ctx.queue, start, &p, &s, &vec![0xffff_ffff; p.len()]);
    }
    let s = Setup {
        ctx,
        renderer,
        cloud: pool,
    };
    let cam = camera();
    let full = [0.0, 0.0, SIZE as f32, SIZE as f32];
    let st = style(&cam);
    let (upper, lower) = ((SIZE * 3 / 10, SIZE * 9 / 20), (SIZE * 11 / 20, SIZE * 7 / 10));
    let draw = |s: &mut Setup, ranges: Vec<std::ops::Range<u32>>| {
        s.cloud.ranges = ranges;
        let img = render(s, &[view(&cam, full, Selection::Ranges)], &st);
        let mid = (SIZE * 2 / 5, SIZE * 3 / 5);
        (
            covered(&img, mid.0, mid.1, upper.0, upper.1),
            covered(&img, mid.0, mid.1, lower.0, lower.1),
        )
    };
    let mut s = s;
    let (nt, nb) = (u32::try_from(top.len()).unwrap(), u32::try_from(bottom.len()).unwrap());
    let one = |r: std::ops::Range<u32>| std::iter::once(r).collect::<Vec<_>>();
    let (t, b) = draw(&mut s, one(0..nt));
    assert!(t > 0.9 && b < 0.05, "top node only: upper {t:.2}, lower {b:.2}");
    let (t, b) = draw(&mut s, vec![0..nt, 30_000..30_000 + nb]);
    assert!(t > 0.9 && b > 0.9, "both nodes: upper {t:.2}, lower {b:.2}");
    let (t, b) = draw(&mut s, vec![]);
    assert!(t == 0.0 && b == 0.0, "no range: upper {t:.2}, lower {b:.2}");
    // A prefix of a range draws part of it (fewer covered pixels, same place).
    let (part, _) = draw(&mut s, one(0..200));
    assert!(part > 0.0 && part < 0.5, "a 200-point prefix: upper {part:.2}");
}
