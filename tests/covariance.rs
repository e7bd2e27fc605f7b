//! The covariance filter (`Filter::Covariance`, graph_filter.wgsl's `local_covariance`):
//! GPU against its CPU mirror, known answers (planes and lines score 0, a cube's edges and
//! corners far above its faces, invariance), and the kernel's resumed and split passes.

use crate::common::{gpu, no_shared_data, shared_data};
use pcresample::filter::gpu::{local_covariance_on_gpu, CovarianceLimits};
use pcresample::filter::{self, ops, Filter, Signals};
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::{Config, Engine, GraphConfig, GraphKind, Pipeline, PointCloud};

const SQUARED: Filter = Filter::Covariance { power: 2 };

/// Largest relative difference of `a` against `b`, over the points where `b` is above
/// `floor` (as tests/filters.rs does for the high-pass).
fn max_rel(a: &[f32], b: &[f32], floor: f64) -> f64 {
    a.iter()
        .zip(b)
        .filter(|(_, &y)| f64::from(y) > floor)
        .map(|(&x, &y)| (f64::from(x) - f64::from(y)).abs() / f64::from(y))
        .fold(0.0, f64::max)
}

fn mean(s: &[f32]) -> f64 {
    s.iter().map(|&v| f64::from(v)).sum::<f64>() / s.len().max(1) as f64
}

fn knn(k: u32) -> GraphConfig {
    GraphConfig {
        kind: GraphKind::knn(k),
        ..Default::default()
    }
}

fn cpu_scores(points: &[[f64; 3]], k: u32, f: Filter) -> Vec<f32> {
    let cloud = PointCloud::from_f64(points).expect("finite");
    let graph = cpu::build_graph(&cloud, &knn(k)).expect("graph");
    filter::cpu::scores(cloud.positions(), &graph, f)
}

fn top(scores: &[f32], m: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    idx.truncate(m);
    idx
}

/// GPU scores (both powers) against the CPU mirror on `cloud`; returns the largest relative
/// difference of the squared scores.
fn compare(ctx: &std::sync::Arc<pcresample::gpu::GpuContext>, cloud: &PointCloud, k: u32, what: &str) -> f64 {
    let g = build_graph_gpu(ctx, cloud, &knn(k)).expect("gpu graph");
    let c = cpu::build_graph(cloud, &knn(k)).expect("cpu graph");
    let mut worst = 0.0;
    for f in [SQUARED, Filter::Covariance { power: 1 }] {
        let on_gpu = filter::gpu::scores(&g, f).expect("gpu scores");
        let on_cpu = filter::cpu::scores(cloud.positions(), &c, f);
        let rel = max_rel(&on_gpu, &on_cpu, 1e-3 * mean(&on_cpu));
        eprintln!("{what}, knn:{k}, {f}: GPU vs CPU max relative difference {rel:.2e}");
        // Measured on lavapipe: see the commit message (exp, division and fused
        // multiply-adds differ in the last bits; det / q amplifies them a little).
        assert!(rel < 1e-3, "{what} {f}: GPU vs CPU max relative difference {rel:e}");
        if f == SQUARED {
            worst = rel;
            assert!(mean(&on_cpu) > 0.0, "{what}: some point has a non-zero score");
        }
    }
    worst
}

#[test]
fn gpu_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let city = PointCloud::from_f64(&generate(Scene::City, 50_000, 2)).expect("finite");
    for k in [10, 30] {
        compare(&ctx, &city, k, "city 50k");
    }
    if no_shared_data() {
        return;
    }
    let bunny = pcresample::io::read_points(&shared_data("bun_zipper_res2.ply")).expect("bunny");
    compare(
        &ctx,
        &PointCloud::from_f64(&bunny).expect("finite"),
        30,
        "bun_zipper_res2",
    );
}

#[test]
fn pipeline_runs_it_on_both_paths_and_keeps_scores_on_the_gpu() {
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(&generate(Scene::City, 20_000, 5)).expect("finite");
    let config = Config::default()
        .graph(GraphKind::knn(30))
        .filter(SQUARED)
        .count(1_000)
        .seed(3);
    let on_cpu = Pipeline::new(&Engine::Cpu(2), config.clone())
        .and_then(|p| p.run(&cloud))
        .expect("cpu run");
    let gpu_engine = Engine::Gpu(ctx.clone());
    let on_gpu = Pipeline::new(&gpu_engine, config.clone().keep_on_gpu(true))
        .and_then(|p| p.run(&cloud))
        .expect("gpu run");
    assert_eq!(on_cpu.sample.indices.len(), 1_000);
    assert_eq!(on_gpu.sample.indices.len(), 1_000);
    let rel = max_rel(&on_gpu.scores, &on_cpu.scores, 1e-3 * mean(&on_cpu.scores));
    assert!(rel < 1e-3, "pipeline scores: GPU vs CPU {rel:e}");
    // The buffer left on the device is what was read back, and what final_scores_on_gpu gives.
    let kept = on_gpu.gpu.expect("keep_on_gpu");
    let n = cloud.len() as u64;
    let device = pcresample::gpu::readback::read_f32(&ctx, pcresample::gpu::buffers::Slice::head(&kept.scores, n * 4))
        .expect("read");
    assert_eq!(device, on_gpu.scores);
    // Power 1 is the square root of the kernel's covr², finished on the device.
    let g = build_graph_gpu(&ctx, &cloud, &knn(30)).expect("graph");
    let raw = ops::to_input_order(&g, &filter::gpu::scores_on_gpu(&g, SQUARED).expect("raw")).expect("read");
    let one = filter::gpu::final_scores_on_gpu(&g, Filter::Covariance { power: 1 }, &Signals::default())
        .and_then(|b| pcresample::gpu::readback::read_f32(&ctx, pcresample::gpu::buffers::Slice::head(&b, n * 4)))
        .expect("power 1");
    for (&r, &s) in raw.iter().zip(&one) {
        assert!((r.sqrt() - s).abs() <= 2.4e-7 * s.max(f32::MIN_POSITIVE), "{r} {s}");
    }
    // Attributes do not combine with this score: refused on both paths.
    let values = vec![0.5f32; cloud.len()];
    let signals = Signals {
        attributes: vec![pcresample::filter::Attribute {
            values: &values,
            weight: 1.0,
        }],
        ..Default::default()
    };
    assert!(filter::gpu::final_scores_on_gpu(&g, SQUARED, &signals).is_err());
    let c = cpu::build_graph(&cloud, &knn(30)).expect("graph");
    assert!(filter::cpu::scores_with(cloud.positions(), &c, SQUARED, &signals).is_err());
}

#[test]
fn parses_and_prints() {
    for (text, f) in [
        ("covariance", SQUARED),
        ("covariance:2", SQUARED),
        ("covariance:1", Filter::Covariance { power: 1 }),
    ] {
        assert_eq!(text.parse::<Filter>().expect(text), f);
    }
    assert_eq!(SQUARED.to_string(), "covariance");
    assert_eq!(Filter::Covariance { power: 1 }.to_string(), "covariance:1");
    assert!("covariance:3".parse::<Filter>().is_err());
}

#[test]
fn planes_and_lines_score_zero() {
    let mut r = SplitMix::new(4);
    // A tilted plane far from the origin (recentring keeps f32 digits for the shape).
    let plane: Vec<[f64; 3]> = (0..5_000)
        .map(|_| {
            let (u, v) = (r.unit() * 10.0, r.unit() * 10.0);
            [u + 300.0, v - 20.0, 0.3 * u + 0.2 * v + 5.0]
        })
        .collect();
    let s = cpu_scores(&plane, 30, Filter::Covariance { power: 1 });
    let hi = s.iter().fold(0f32, |m, &v| m.max(v));
    assert!(hi < 1e-3, "plane: largest covr {hi:e}");
    let line: Vec<[f64; 3]> = (0..500)
        .map(f64::from)
        .map(|t| [t * 0.01, t * 0.02, -t * 0.005])
        .collect();
    let s = cpu_scores(&line, 10, SQUARED);
    assert!(s.iter().all(|&v| v == 0.0), "line: every score is 0");
}

/// Distance of a point of the unit cube's surface to the nearest of its 12 edges.
fn edge_distance(p: [f64; 3]) -> f64 {
    // On the face whose coordinate is 0 or 1, the others' distances to 0 or 1.
    let d: Vec<f64> = p.iter().map(|&c| c.min(1.0 - c)).collect();
    let face = (0..3).min_by(|&a, &b| d[a].total_cmp(&d[b])).expect("three");
    (0..3).filter(|&a| a != face).map(|a| d[a]).fold(f64::MAX, f64::min)
}

#[test]
fn cube_edges_and_corners_outscore_its_faces() {
    let n = 20_000;
    let pts = generate(Scene::Cube, n, 7);
    let spacing = (6.0 / n as f64).sqrt();
    let s = cpu_scores(&pts, 30, SQUARED);
    let near: Vec<bool> = pts.iter().map(|&p| edge_distance(p) < spacing).collect();
    let far: Vec<bool> = pts.iter().map(|&p| edge_distance(p) > 4.0 * spacing).collect();
    let mean_of = |mask: &[bool]| {
        let v: Vec<f32> = s.iter().zip(mask).filter(|(_, &m)| m).map(|(&x, _)| x).collect();
        mean(&v)
    };
    let (edge, face) = (mean_of(&near), mean_of(&far));
    assert!(edge > 1e3 * face, "edges {edge:e} vs faces {face:e}");
    let t = top(&s, n / 20);
    let hits = t.iter().filter(|&&i| near[i]).count() as f64 / t.len() as f64;
    let t2 = top(&s, n / 10);
    let hits2 = t2.iter().filter(|&&i| edge_distance(pts[i]) < 2.0 * spacing).count() as f64 / t2.len() as f64;
    eprintln!("cube: top 5% within one spacing of an edge {hits:.3}, top 10% within two {hits2:.3}");
    assert!(hits > 0.8, "top 5% within one spacing of an edge: {hits:.3}");
    assert!(hits2 > 0.8, "top 10% within two spacings of an edge: {hits2:.3}");
    // The 8 corners score like the edges (measured: ranks 2 to 1,351 of 20,000), not above
    // them: the point nearest each is in the top 10%.
    let t10 = top(&s, n / 10);
    for corner in 0..8 {
        let c = [corner & 1, (corner >> 1) & 1, (corner >> 2) & 1].map(f64::from);
        let nearest = (0..n)
            .min_by(|&a, &b| {
                let d = |i: usize| (0..3).map(|k| (pts[i][k] - c[k]).powi(2)).sum::<f64>();
                d(a).total_cmp(&d(b))
            })
            .expect("points");
        assert!(
            t10.contains(&nearest),
            "corner {c:?}: its nearest point is in the top 10%"
        );
    }
}

#[test]
fn invariant_under_rotation_translation_and_scale() {
    let base = generate(Scene::City, 20_000, 6);
    let s0 = cpu_scores(&base, 30, SQUARED);
    // A rotation about the axis (1, 2, 2) / 3 by 0.8 rad (Rodrigues), a shift and a scale.
    let (s, c) = 0.8f64.sin_cos();
    let a = [1.0 / 3.0, 2.0 / 3.0, 2.0 / 3.0];
    let rot: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let cross = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]][i][j];
            let id = if i == j { 1.0 } else { 0.0 };
            c * id + s * cross + (1.0 - c) * a[i] * a[j]
        })
    });
    for (scale, shift) in [(1.0, [5e5, 4e6, 100.0]), (25.0, [0.0; 3]), (0.01, [-7.0, 3.0, 1.0])] {
        let moved: Vec<[f64; 3]> = base
            .iter()
            .map(|p| std::array::from_fn(|i| scale * (0..3).map(|j| rot[i][j] * p[j]).sum::<f64>() + shift[i]))
            .collect();
        let s1 = cpu_scores(&moved, 30, SQUARED);
        let rel = max_rel(&s1, &s0, 1e-2 * mean(&s0));
        let l1: f64 = filter::distribution(&s1)
            .iter()
            .zip(filter::distribution(&s0))
            .map(|(&x, y)| (f64::from(x) - f64::from(y)).abs())
            .sum();
        eprintln!("scale {scale}: max relative difference {rel:.2e}, L1 of pi {l1:.2e}");
        assert!(l1 < 1e-2, "scale {scale}: L1 distance of pi {l1:e}");
        assert!(rel < 1e-2, "scale {scale}: max relative difference {rel:e}");
    }
}

#[test]
fn resumed_and_split_passes_give_the_same_bits() {
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(&generate(Scene::Hinge, 3_000, 8)).expect("finite");
    let g = build_graph_gpu(&ctx, &cloud, &knn(30)).expect("graph");
    let read = |limits| {
        let (buf, passes) = local_covariance_on_gpu(&g, limits).expect("covariance");
        (ops::to_input_order(&g, &buf).expect("read"), passes)
    };
    let (whole, one) = read(CovarianceLimits::default());
    assert_eq!(one as usize, g.chunks.len(), "one pass per chunk by default");
    // 7 iterations a pass: every row of 30 edges stops and resumes 4 times or more; 64 rows
    // of state: 47 dispatches.
    let (small, passes) = read(CovarianceLimits {
        budget: 7,
        max_state_rows: 64,
    });
    assert!(passes >= 47 * 5, "resumed passes: {passes}");
    assert!(
        whole.iter().zip(&small).all(|(a, b)| a.to_bits() == b.to_bits()),
        "resumed and split passes change no bit"
    );
    assert!(local_covariance_on_gpu(
        &g,
        CovarianceLimits {
            budget: 0,
            ..Default::default()
        }
    )
    .is_err());
}
