//! Graph filters: GPU against the CPU mirror and an f64 oracle, and the paper's examples.

use crate::common::gpu;
use pcresample::filter::{self, cpu::local_variation_f64, Filter};
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::{GraphConfig, GraphKind, PointCloud};

const FILTERS: [Filter; 3] = [
    Filter::HighPass { power: 2 },
    Filter::HighPass { power: 1 },
    Filter::Pairwise,
];

/// Largest relative difference, ignoring scores below `floor` (near-zero local variation
/// is all cancellation).
fn max_rel(a: &[f32], b: &[f64], floor: f64) -> f64 {
    a.iter()
        .zip(b)
        .filter(|(_, &y)| y > floor)
        .map(|(&x, &y)| (f64::from(x) - y).abs() / y)
        .fold(0.0, f64::max)
}

#[test]
fn gpu_scores_match_cpu_and_f64() {
    let Some(ctx) = gpu() else { return };
    let pts = generate(Scene::City, 100_000, 2);
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig::default();
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
    let cpu_graph = cpu::build_graph(&cloud, &config).expect("cpu graph");
    let local: Vec<[f64; 3]> = cloud.positions().iter().map(|p| p.map(f64::from)).collect();
    let exact = local_variation_f64(&local, &cpu_graph);
    let mean = exact.iter().sum::<f64>() / exact.len() as f64;
    for f in FILTERS {
        let on_gpu = filter::gpu::scores(&g, f).expect("gpu scores");
        let on_cpu = filter::cpu::scores(cloud.positions(), &cpu_graph, f);
        let as_f64: Vec<f64> = on_cpu.iter().map(|&v| f64::from(v)).collect();
        let rel = max_rel(
            &on_gpu,
            &as_f64,
            1e-3 * as_f64.iter().sum::<f64>() / as_f64.len() as f64,
        );
        // Measured: about 2e-6 on lavapipe (exp and division differ in the last bits).
        assert!(rel < 1e-4, "{f}: GPU vs CPU max relative difference {rel:e}");
        if f == (Filter::HighPass { power: 2 }) {
            // The difference form keeps f32 within ~1e-5 of f64 on recentred coordinates
            // (the textbook form x_i - sum_j A_ij x_j loses whole digits here).
            for (path, scores) in [("CPU", &on_cpu), ("GPU", &on_gpu)] {
                let rel64 = max_rel(scores, &exact, 1e-3 * mean);
                eprintln!("{path} f32 vs f64 max relative error {rel64:.2e}");
                assert!(rel64 < 1e-4, "{path} f32 vs f64 max relative error {rel64:e}");
            }
        }
    }
}

fn scores_of(points: &[[f64; 3]], k: u32, f: Filter) -> Vec<f32> {
    let cloud = PointCloud::from_f64(points).expect("finite");
    let config = GraphConfig {
        kind: GraphKind::knn(k),
        ..Default::default()
    };
    let graph = cpu::build_graph(&cloud, &config).expect("graph");
    filter::cpu::scores(cloud.positions(), &graph, f)
}

fn top(scores: &[f32], m: usize) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..scores.len()).collect();
    idx.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    idx.truncate(m);
    idx
}

#[test]
fn line_endpoints_stand_out() {
    let pts: Vec<[f64; 3]> = (0..500)
        .map(f64::from)
        .map(|t| [t * 0.01, t * 0.02, -t * 0.005])
        .collect();
    let s = scores_of(&pts, 10, Filter::default());
    let mut t = top(&s, 2);
    t.sort_unstable();
    assert_eq!(t, vec![0, 499], "the two endpoints have the largest scores");
    let interior = s[20..480].iter().fold(0f32, |m, &v| m.max(v));
    assert!(
        interior < 1e-6 * s[0],
        "interior points are ~0 ({interior:e} vs {:e})",
        s[0]
    );
}

#[test]
fn polyline_corner_and_ends_stand_out() {
    let mut pts: Vec<[f64; 3]> = (0..300).map(|i| [f64::from(i) * 0.01, 0.0, 0.0]).collect();
    pts.extend((1..300).map(|i| [2.99, f64::from(i) * 0.01, 0.0]));
    let s = scores_of(&pts, 10, Filter::default());
    let t = top(&s, 12);
    assert!(
        t.contains(&0) && t.contains(&(pts.len() - 1)),
        "both ends in the top 12: {t:?}"
    );
    assert!(
        t.iter().any(|&i| (295..305).contains(&i)),
        "the corner in the top 12: {t:?}"
    );
}

/// Points on the unit cube's surface on a regular grid, with their class: 0 face, 1 edge,
/// 2 vertex.
fn cube_grid(per_side: usize) -> (Vec<[f64; 3]>, Vec<u8>) {
    let mut pts = Vec::new();
    let mut class = Vec::new();
    let m = per_side - 1;
    for x in 0..per_side {
        for y in 0..per_side {
            for z in 0..per_side {
                let on = [x, y, z].iter().filter(|&&c| c == 0 || c == m).count();
                if on >= 1 {
                    pts.push([x, y, z].map(|c| c as f64 / m as f64));
                    class.push((on - 1) as u8);
                }
            }
        }
    }
    (pts, class)
}

#[test]
fn cube_vertices_over_edges_over_faces_and_pairwise_is_worse() {
    let (pts, class) = cube_grid(30);
    let hp = scores_of(&pts, 10, Filter::default());
    let mean = |c: u8, s: &[f32]| {
        let v: Vec<f64> = s
            .iter()
            .zip(&class)
            .filter(|(_, &k)| k == c)
            .map(|(&x, _)| f64::from(x))
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(
        mean(2, &hp) > mean(1, &hp) && mean(1, &hp) > 10.0 * mean(0, &hp),
        "vertex > edge > face"
    );
    // Precision of each score's top set against the true edge points (edges and vertices).
    let truth = class.iter().filter(|&&c| c >= 1).count();
    let precision = |s: &[f32]| top(s, truth).iter().filter(|&&i| class[i] >= 1).count() as f64 / truth as f64;
    let pw = scores_of(&pts, 10, Filter::Pairwise);
    let (p_hp, p_pw) = (precision(&hp), precision(&pw));
    assert!(p_hp > 0.9, "high-pass finds the edges: precision {p_hp:.3}");
    assert!(
        p_hp > p_pw + 0.2,
        "pairwise separates the edges much worse: {p_hp:.3} vs {p_pw:.3}"
    );
}

#[test]
fn circle_and_sphere_have_no_contour() {
    let circle: Vec<[f64; 3]> = (0..2000)
        .map(|i| f64::from(i) * std::f64::consts::TAU / 2000.0)
        .map(|t| [t.cos(), t.sin(), 0.0])
        .collect();
    let s = scores_of(&circle, 10, Filter::default());
    let (lo, hi) = s.iter().fold((f32::MAX, 0f32), |(a, b), &v| (a.min(v), b.max(v)));
    // Constant and not zero: a circle's curvature is everywhere the same (all zeros would
    // pass the ratio and mean the filter saw nothing).
    assert!(lo > 0.0, "circle: scores are zero");
    assert!(hi <= lo * 1.01, "circle: constant scores ({lo:e}..{hi:e})");
    // A Fibonacci sphere: evenly spread. A kNN cut would split its rings of neighbours
    // unevenly; the paper's radius graph keeps neighbourhoods symmetric.
    let n = 5_000;
    let sphere: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            [r * phi.cos(), r * phi.sin(), z]
        })
        .collect();
    let cloud = PointCloud::from_f64(&sphere).expect("finite");
    let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt() as f32;
    let config = GraphConfig {
        kind: GraphKind::radius(8.0 * spacing),
        ..Default::default()
    };
    let graph = cpu::build_graph(&cloud, &config).expect("graph");
    let s = filter::cpu::scores(cloud.positions(), &graph, Filter::default());
    let mean = s.iter().map(|&v| f64::from(v)).sum::<f64>() / n as f64;
    let sd = (s.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    assert!(sd < 0.05 * mean, "sphere: scores near constant (cv {:.3})", sd / mean);
}

#[test]
fn high_pass_distribution_is_invariant() {
    let base = generate(Scene::City, 20_000, 6);
    let pi0 = filter::distribution(&scores_of(&base, 10, Filter::default()));
    // The reference is far from uniform (the city's contours), so a distance of zero below
    // cannot come from both falling back to the uniform distribution.
    let uniform = 1.0 / pi0.len() as f64;
    let from_uniform: f64 = pi0.iter().map(|&p| (f64::from(p) - uniform).abs()).sum();
    assert!(
        from_uniform > 0.2,
        "the city's distribution is near uniform ({from_uniform:.3})"
    );
    let (s, c) = 0.8f64.sin_cos();
    for (scale, rot, shift) in [
        (1.0, false, [5e5, 4e6, 100.0]),
        (1.0, true, [0.0; 3]),
        (25.0, false, [0.0; 3]),
    ] {
        let moved: Vec<[f64; 3]> = base
            .iter()
            .map(|p| {
                let (x, y) = if rot {
                    (c * p[0] - s * p[1], s * p[0] + c * p[1])
                } else {
                    (p[0], p[1])
                };
                [x * scale + shift[0], y * scale + shift[1], p[2] * scale + shift[2]]
            })
            .collect();
        let pi = filter::distribution(&scores_of(&moved, 10, Filter::default()));
        let l1: f64 = pi
            .iter()
            .zip(&pi0)
            .map(|(&a, &b)| (f64::from(a) - f64::from(b)).abs())
            .sum();
        assert!(l1 < 1e-2, "scale {scale} rotation {rot}: L1 distance of pi {l1:e}");
    }
}

#[test]
fn all_zero_scores_fall_back_to_uniform() {
    let pi = filter::distribution(&[0.0; 8]);
    assert!(pi.iter().all(|&p| p == 0.125));
    let mut r = SplitMix::new(1);
    let s: Vec<f32> = (0..100).map(|_| r.unit() as f32).collect();
    let pi = filter::distribution(&s);
    assert!((pi.iter().map(|&p| f64::from(p)).sum::<f64>() - 1.0).abs() < 1e-5);
    let e = filter::expected_error(&pi, &s, 10);
    assert!(e.is_finite() && e > 0.0);
}

#[test]
fn low_pass_and_polynomial_match_cpu() {
    use pcresample::filter::{Operator, Polynomial};
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(&generate(Scene::City, 30_000, 8)).expect("finite");
    let config = GraphConfig::default();
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
    let c = cpu::build_graph(&cloud, &config).expect("cpu graph");
    let mut filters = vec![Filter::LowPass, Filter::Reference];
    for op in [
        Operator::Weights,
        Operator::Transition,
        Operator::Normalized,
        Operator::Laplacian,
    ] {
        filters.push(Filter::Polynomial(
            Polynomial::new(&[0.5, -1.0, 0.25, 0.1, -0.05], op).expect("taps"),
        ));
    }
    for f in filters {
        let a = filter::gpu::scores(&g, f).expect("gpu");
        let b = filter::cpu::scores(cloud.positions(), &c, f);
        let b64: Vec<f64> = b.iter().map(|&v| f64::from(v)).collect();
        let mean = b64.iter().sum::<f64>() / b64.len() as f64;
        let rel = max_rel(&a, &b64, 1e-3 * mean);
        assert!(rel < 1e-4, "{f}: GPU vs CPU max relative difference {rel:e}");
    }
}

#[test]
fn polynomial_one_minus_transition_is_the_high_pass() {
    use pcresample::filter::{Operator, Polynomial};
    let pts = generate(Scene::Hinge, 5_000, 9);
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let graph = cpu::build_graph(&cloud, &GraphConfig::default()).expect("graph");
    let hp = filter::cpu::scores(cloud.positions(), &graph, Filter::default());
    let poly = Filter::Polynomial(Polynomial::new(&[1.0, -1.0], Operator::Transition).expect("taps"));
    let p = filter::cpu::scores(cloud.positions(), &graph, poly);
    let hp64: Vec<f64> = hp.iter().map(|&v| f64::from(v)).collect();
    let mean = hp64.iter().sum::<f64>() / hp64.len() as f64;
    // (I - A) X in the textbook form cancels; agreement is what f32 allows, far from exact.
    let top_hp = top(&hp, 250);
    let top_p = top(&p, 250);
    let common = top_hp.iter().filter(|i| top_p.contains(i)).count();
    assert!(common > 225, "same top 5%: {common} of 250");
    assert!(max_rel(&p, &hp64, 0.5 * mean) < 0.05);
}

#[test]
fn low_pass_denoises_a_noisy_sphere() {
    let Some(ctx) = gpu() else { return };
    // An evenly spread (Fibonacci) unit sphere with 1% radial noise, smoothed by the Haar
    // low-pass (I + D^-1 W) / 2.
    let mut r = SplitMix::new(10);
    let n = 20_000;
    let pts: Vec<[f64; 3]> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            let s = 1.0 + 0.01 * r.normal();
            [rho * phi.cos() * s, rho * phi.sin() * s, z * s]
        })
        .collect();
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let spacing = (4.0 * std::f64::consts::PI / n as f64).sqrt() as f32;
    let config = GraphConfig {
        kind: GraphKind::radius(4.0 * spacing),
        ..Default::default()
    };
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    let denoised = filter::gpu::denoise(&g).expect("denoise");
    let c = cpu::build_graph(&cloud, &config).expect("cpu");
    let denoised_cpu = filter::cpu::denoise(cloud.positions(), &c);
    let origin = cloud.origin();
    let radius_sd = |p: &[[f32; 3]]| {
        let r: Vec<f64> = p
            .iter()
            .map(|q| {
                (0..3)
                    .map(|a| (f64::from(q[a]) + origin[a]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let m = r.iter().sum::<f64>() / r.len() as f64;
        (r.iter().map(|v| (v - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
    };
    let (before, after) = (radius_sd(cloud.positions()), radius_sd(&denoised));
    // One application halves the weight of each point itself; repeated application or a
    // wider graph smooths more.
    assert!(after < 0.92 * before, "radial noise {before:.5} -> {after:.5}");
    let worst = denoised
        .iter()
        .zip(&denoised_cpu)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0f32, f32::max))
        .fold(0f32, f32::max);
    assert!(worst < 1e-5, "GPU and CPU denoised clouds differ by {worst:e}");
}

/// Largest ratio of the distance a denoised point moved to half the distance of its
/// farthest neighbour (a weighted average of neighbours, halved, cannot go further: <= 1).
fn worst_shift(cloud: &PointCloud, denoised: &[[f32; 3]], graph: &pcresample::Graph) -> f32 {
    (0..graph.len())
        .map(|i| {
            let (a, b) = (cloud.positions()[i], denoised[i]);
            let moved = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt();
            let reach = graph.row(i).dist2.iter().fold(0f32, |m, &d| m.max(d)).sqrt();
            if reach > 0.0 {
                moved / (0.5 * reach)
            } else {
                moved
            }
        })
        .fold(0f32, f32::max)
}

#[test]
fn denoising_keeps_flat_ground_and_a_lidar_tile_in_place() {
    if crate::common::no_shared_data() {
        return;
    }
    // A smoother must not drag points: on a plane (even the border, where degrees drop) and
    // on a LiDAR tile every point stays within its own neighbourhood. (The normalised
    // adjacency I + D^-1/2 W D^-1/2 moved the tile's points up to 304 ft.)
    let plane = PointCloud::from_f64(&generate(Scene::Plane, 20_000, 3)).expect("finite");
    let tile = pcresample::io::read_points(&crate::common::shared_data("autzen_trim.las")).expect("autzen");
    let tile = PointCloud::from_f64(&tile).expect("finite");
    for (name, cloud) in [("plane", &plane), ("autzen_trim.las", &tile)] {
        let config = GraphConfig::default();
        let c = cpu::build_graph(cloud, &config).expect("cpu graph");
        let on_cpu = filter::cpu::denoise(cloud.positions(), &c);
        let shift = worst_shift(cloud, &on_cpu, &c);
        eprintln!("{name}: largest shift / half the farthest neighbour's distance {shift:.4}");
        assert!(
            shift <= 1.0 + 1e-3,
            "{name}: a point moved {shift} x half its neighbourhood"
        );
        // Constants are kept: a flat plane stays flat.
        if name == "plane" {
            assert!(on_cpu.iter().all(|p| p[2].abs() < 1e-6), "the plane left z = 0");
        }
        if let Some(ctx) = gpu() {
            let g = build_graph_gpu(&ctx, cloud, &config).expect("gpu graph");
            let on_gpu = filter::gpu::denoise(&g).expect("denoise");
            let diff = on_gpu
                .iter()
                .zip(&on_cpu)
                .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0f32, f32::max))
                .fold(0f32, f32::max);
            let extent = cloud.positions().iter().flatten().fold(0f32, |m, v| m.max(v.abs()));
            assert!(diff <= 1e-6 * extent, "{name}: GPU vs CPU {diff} (extent {extent})");
        }
    }
}

#[test]
fn hinge_with_texture_top_covers_fold_and_texture_edge() {
    use pcresample::filter::{Attribute, Signals};
    let Some(ctx) = gpu() else { return };
    let pts = generate(Scene::Hinge, 20_000, 12);
    // Plane 0 is z = 0 with x = u in [0, 1]; plane 1 rises from the fold at x = 0. The
    // texture changes across x = 0.5 on plane 0.
    let on_plane0 = |p: &[f64; 3]| p[2] == 0.0 && p[0] >= 0.0;
    let texture: Vec<f32> = pts
        .iter()
        .map(|p| if on_plane0(p) && p[0] > 0.5 { 1.0 } else { 0.0 })
        .collect();
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig {
        kind: GraphKind::knn(30),
        ..Default::default()
    };
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    let c = cpu::build_graph(&cloud, &config).expect("cpu");
    // Weigh the texture so its step counts about as much as the fold.
    let geometry = filter::cpu::scores(cloud.positions(), &c, Filter::default());
    let mut sorted = geometry.clone();
    sorted.sort_by(f32::total_cmp);
    let p99 = sorted[sorted.len() * 99 / 100];
    let norm = pcresample::filter::signals::spectral_norm(cloud.positions()) as f32;
    // A step of 1 between neighbour sets half on each side gives a response near 1/2.
    let weight = (p99 * 4.0).sqrt() / norm;
    let signals = Signals {
        attributes: vec![Attribute {
            values: &texture,
            weight,
        }],
        c: None,
    };
    let on_gpu = filter::gpu::scores_with(&g, Filter::default(), &signals).expect("gpu");
    let on_cpu = filter::cpu::scores_with(cloud.positions(), &c, Filter::default(), &signals).expect("cpu");
    let cpu64: Vec<f64> = on_cpu.iter().map(|&v| f64::from(v)).collect();
    let mean = cpu64.iter().sum::<f64>() / cpu64.len() as f64;
    assert!(
        max_rel(&on_gpu, &cpu64, 1e-3 * mean) < 1e-4,
        "GPU and CPU agree with attributes"
    );
    // "Cover": along both lines (v in 0.1..0.9, away from the open borders, which are
    // contours too), every tenth of the length has top-10% points near the line.
    let t = top(&on_gpu, pts.len() / 10);
    let covered = |near: &dyn Fn(&[f64; 3]) -> bool| {
        (1..9)
            .filter(|&b| {
                let (lo, hi) = (f64::from(b) / 10.0, f64::from(b + 1) / 10.0);
                t.iter().any(|&i| near(&pts[i]) && (lo..hi).contains(&pts[i][1]))
            })
            .count()
    };
    let fold = covered(&|p| p[0].abs() < 0.05 && p[2].abs() < 0.05);
    let texture = covered(&|p| on_plane0(p) && (p[0] - 0.5).abs() < 0.05);
    assert_eq!(fold, 8, "the fold is covered along its length ({fold} of 8 stretches)");
    assert_eq!(
        texture, 8,
        "the texture edge is covered along its length ({texture} of 8 stretches)"
    );
    // Without the attribute the texture line holds only its share of scattered points.
    let near_texture = |t: &[usize]| {
        t.iter()
            .filter(|&&i| on_plane0(&pts[i]) && (pts[i][0] - 0.5).abs() < 0.05)
            .count()
    };
    let (with, without) = (near_texture(&t), near_texture(&top(&geometry, pts.len() / 10)));
    assert!(
        with > 3 * without,
        "the attribute draws the top set to the texture edge: {with} vs {without}"
    );
}

#[test]
fn filter_bank_shares_the_samples_without_duplicates() {
    use pcresample::{Band, Config, Pipeline};
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(&generate(Scene::City, 20_000, 13)).expect("finite");
    let bands = vec![
        Band {
            filter: Filter::HighPass { power: 2 },
            share: 0.7,
        },
        Band {
            filter: Filter::AllPass,
            share: 0.3,
        },
    ];
    let config = Config::default()
        .graph(GraphKind::knn(30))
        .bank(bands)
        .count(1_000)
        .seed(5);
    for engine in [pcresample::Engine::Gpu(ctx.clone()), pcresample::Engine::Cpu(2)] {
        let out = Pipeline::new(&engine, config.clone())
            .and_then(|p| p.run(&cloud))
            .expect("bank");
        let bands = out.bands.expect("a bank's bands");
        assert_eq!(bands.scores.len(), 2, "one score vector per band");
        assert_eq!(out.scores, bands.scores[0], "the first band's scores");
        let s = (out.sample.indices, bands.of_point);
        assert_eq!(s.0.len(), 1_000);
        let mut seen = s.0.clone();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), 1_000, "no point chosen twice");
        assert_eq!(
            s.1.iter().filter(|&&b| b == 0).count(),
            700,
            "the high-pass band's share"
        );
        assert_eq!(s.1.iter().filter(|&&b| b == 1).count(), 300, "the uniform band's share");
    }
}

#[test]
fn low_pass_response_norms_change_under_shift_unless_recentred() {
    // The paper: a rotation-variant feature such as the low-pass response F X depends on
    // where the origin is. PointCloud recentres every input, so the pipeline is immune; fed
    // raw shifted coordinates, the response-norm scores move while the theorem's
    // distribution (row norms of F, no coordinates) and the high-pass do not.
    let pts = generate(Scene::Cube, 3_000, 4);
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let shifted_pts: Vec<[f64; 3]> = pts.iter().map(|p| [p[0] + 3.0, p[1] - 2.0, p[2] + 1.0]).collect();
    let shifted_cloud = PointCloud::from_f64(&shifted_pts).expect("finite");
    let config = GraphConfig {
        kind: GraphKind::knn(16),
        ..Default::default()
    };
    let g = cpu::build_graph(&cloud, &config).expect("graph");
    let raw_shift: Vec<[f32; 3]> = cloud
        .positions()
        .iter()
        .map(|p| [p[0] + 3.0, p[1] - 2.0, p[2] + 1.0])
        .collect();
    let response =
        Filter::Polynomial(filter::Polynomial::new(&[1.0, 1.0], filter::Operator::Normalized).expect("taps"));
    let rel = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| f64::from((x - y).abs()) / f64::from(y.abs().max(1e-12)))
            .fold(0.0, f64::max)
    };
    let pi = |s: Vec<f32>| filter::distribution(&s);
    let here = pi(filter::cpu::scores(cloud.positions(), &g, response));
    let moved = pi(filter::cpu::scores(&raw_shift, &g, response));
    assert!(rel(&moved, &here) > 0.1, "the response norms ignore a shift");
    let recentred = pi(filter::cpu::scores(shifted_cloud.positions(), &g, response));
    assert!(rel(&recentred, &here) < 1e-4, "recentring undoes the shift");
    for f in [Filter::LowPass, Filter::HighPass { power: 2 }] {
        let a = pi(filter::cpu::scores(cloud.positions(), &g, f));
        let b = pi(filter::cpu::scores(&raw_shift, &g, f));
        assert!(rel(&a, &b) < 1e-3, "{f} changed under a shift");
    }
}

#[test]
fn expected_error_is_the_mean_squared_reconstruction_error() {
    use pcresample::sample::{sample_cpu, SampleRequest, SamplerKind};
    // By hand: pi = (1/2, 1/4, 1/4), |f|^2 = (1, 4, 0), M = 2: ((2-1) 1 + (4-1) 4) / 2.
    let e = filter::expected_error(&[0.5, 0.25, 0.25], &[1.0, 4.0, 0.0], 2);
    assert!((e - 6.5).abs() < 1e-9, "{e}");
    assert!(filter::expected_error(&[1.0, 0.0], &[1.0, 2.0], 3).is_infinite());
    // Monte Carlo: iid draws reweighted by 1/(M pi_i) reconstruct each feature,
    // f_hat_i = multiplicity_i * weight_i * f_i; the mean of |f_hat - f|^2 over many seeds
    // approaches the formula.
    let f2: Vec<f32> = (0..40).map(|i| ((i * 7) % 11) as f32 + 0.5).collect();
    let pi = filter::distribution(&f2.iter().map(|v| v.sqrt()).collect::<Vec<_>>());
    let m = 25;
    let want = filter::expected_error(&pi, &f2, m);
    let seeds = 4000;
    let mut total = 0.0;
    for seed in 0..seeds {
        let s = sample_cpu(&pi, &SampleRequest::new(SamplerKind::Iid, m, seed)).expect("iid");
        let mut hat = vec![0f64; f2.len()];
        for (k, &i) in s.indices.iter().enumerate() {
            hat[i as usize] = f64::from(s.multiplicity[k]) * f64::from(s.weight[k]);
        }
        total += f2
            .iter()
            .zip(&hat)
            .map(|(&f, &h)| (h - 1.0).powi(2) * f64::from(f))
            .sum::<f64>();
    }
    let got = total / f64::from(seeds as u32);
    assert!(
        (got - want).abs() < 0.05 * want,
        "Monte Carlo {got:.3} vs formula {want:.3}"
    );
}
