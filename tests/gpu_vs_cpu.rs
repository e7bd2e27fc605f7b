//! The GPU graph and the CPU path against the kiddo oracle, on the shapes that break grids.

use crate::common::{assert_same_graph, gpu, on_grid, shared_data};
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::graph::cpu;
use pcresample::graph::gpu::{build_graph_gpu, build_graph_gpu_with, GpuGraphOptions};
use pcresample::graph::oracle::reference_graph;
use pcresample::{GraphConfig, GraphKind, PointCloud, Sigma};

fn configs() -> Vec<GraphConfig> {
    vec![
        GraphConfig::default(),
        GraphConfig {
            kind: GraphKind::knn(1),
            sigma: Sigma::Fixed(0.05),
        },
        GraphConfig {
            kind: GraphKind::knn(64),
            ..Default::default()
        },
    ]
}

fn radius_configs(radius: f32) -> Vec<GraphConfig> {
    vec![
        GraphConfig {
            kind: GraphKind::radius(radius),
            ..Default::default()
        },
        GraphConfig {
            kind: GraphKind::Radius { radius, max: Some(7) },
            ..Default::default()
        },
    ]
}

/// GPU (default and with tiny budgets and chunks), CPU and oracle agree; rows that differ
/// from the oracle only by a tie within float rounding stay under 1% of the rows.
fn check(name: &str, points: &[[f64; 3]], configs: &[GraphConfig]) {
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(points).expect("finite");
    for config in configs {
        let what = format!("{name} {}", config.kind);
        let want = reference_graph(&cloud, config).expect("oracle");
        let few = |ties: usize, on: &str| {
            assert!(
                ties * 100 <= cloud.len().max(100),
                "{what} {on}: {ties} of {} rows differ from the oracle by ties",
                cloud.len()
            );
        };
        let cpu_graph = cpu::build_graph(&cloud, config).expect("cpu");
        few(
            assert_same_graph(&cpu_graph, &want, 1e-5, &format!("{what} cpu")),
            "cpu",
        );
        let g = build_graph_gpu(&ctx, &cloud, config).expect("gpu");
        few(
            assert_same_graph(&g.read().expect("read"), &want, 1e-5, &format!("{what} gpu")),
            "gpu",
        );
        let small = GpuGraphOptions {
            budget: 400,
            max_chunk_rows: 128,
        };
        let g2 = build_graph_gpu_with(&ctx, &cloud, config, small).expect("gpu small budget");
        let small = format!("{what} gpu, budget 400, 128-row chunks");
        few(
            assert_same_graph(&g2.read().expect("read"), &want, 1e-5, &small),
            "gpu small",
        );
    }
}

/// Past 2^18 points a kNN graph's sigma comes from a sixteenth of its rows: the GPU's
/// reduction skips the other rows' edges as the CPU's and the oracle's do.
#[test]
fn sigma_of_a_large_knn_graph() {
    let Some(ctx) = gpu() else { return };
    let n = pcresample::graph::sigma::ALL_ROWS + 30_000;
    let cloud = PointCloud::from_f64(&generate(Scene::City, n, 4)).expect("finite");
    let config = GraphConfig {
        kind: GraphKind::knn(5),
        ..Default::default()
    };
    let cpu_graph = cpu::build_graph(&cloud, &config).expect("cpu");
    let gpu_graph = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    let (want, got) = (f64::from(cpu_graph.sigma), f64::from(gpu_graph.sigma));
    assert!((got - want).abs() <= 1e-5 * want, "gpu sigma {got} vs cpu {want}");
    let all = cpu_graph.dist2.iter().map(|&d| f64::from(d.sqrt())).sum::<f64>() / cpu_graph.dist2.len() as f64;
    assert!(
        (all - want).abs() > 1e-4 * want,
        "the test tells the rules apart: {all} vs {want}"
    );
    // Every edge counts on a radius graph.
    let radius = GraphConfig {
        kind: GraphKind::Radius {
            radius: 0.02,
            max: Some(8),
        },
        ..Default::default()
    };
    let (c, g) = (
        cpu::build_graph(&cloud, &radius).expect("cpu"),
        build_graph_gpu(&ctx, &cloud, &radius).expect("gpu"),
    );
    let all = c.dist2.iter().map(|&d| f64::from(d.sqrt())).sum::<f64>() / c.dist2.len() as f64;
    assert!(
        (f64::from(c.sigma) - all).abs() <= 1e-6 * all,
        "cpu radius sigma over every edge"
    );
    assert!(
        (f64::from(g.sigma) - all).abs() <= 1e-5 * all,
        "gpu radius sigma over every edge"
    );
}

#[test]
fn uniform_cube() {
    let pts = generate(Scene::UniformCube, 3000, 1);
    check("uniform cube", &pts, &configs());
    check("uniform cube", &pts, &radius_configs(0.08));
}

#[test]
fn plane_and_sphere() {
    check("plane", &generate(Scene::Plane, 2500, 2), &configs());
    check("sphere", &generate(Scene::Sphere, 2500, 3), &configs());
    check("sphere", &generate(Scene::Sphere, 2500, 3), &radius_configs(0.06));
}

#[test]
fn grid_quantised_ties() {
    // A 1/1024 grid makes many exactly equal distances: the tie rule must decide them.
    let pts = on_grid(
        generate(Scene::Cube, 2000, 4)
            .into_iter()
            .map(|p| p.map(|c| c * 0.05))
            .collect(),
    );
    check("quantised cube", &pts, &configs());
}

#[test]
fn duplicates() {
    let mut r = SplitMix::new(5);
    let base = generate(Scene::UniformCube, 300, 5);
    let pts: Vec<[f64; 3]> = (0..2000).map(|_| base[r.below(300) as usize]).collect();
    check("duplicates", &pts, &configs());
    check("duplicates", &pts, &radius_configs(0.1));
}

#[test]
fn anisotropic() {
    let line: Vec<[f64; 3]> = (0..2000)
        .map(|i| [f64::from(i) * 0.37, 1e-3 * f64::from(i % 7), 0.0])
        .collect();
    check("long thin line", &line, &configs());
    let mut r = SplitMix::new(6);
    let sheet: Vec<[f64; 3]> = (0..2000)
        .map(|_| [r.range(0.0, 500.0), r.range(0.0, 300.0), r.range(0.0, 1e-3)])
        .collect();
    check("flat sheet", &sheet, &configs());
}

#[test]
fn clusters_far_apart() {
    let mut r = SplitMix::new(7);
    let centres = [[0.0, 0.0, 0.0], [1e4, 0.0, 0.0], [0.0, 3e3, 7e3], [5e3, 5e3, 5e3]];
    let pts: Vec<[f64; 3]> = (0..2400)
        .map(|i| {
            let c = centres[i % 4];
            [c[0] + r.normal(), c[1] + r.normal(), c[2] + r.normal()]
        })
        .collect();
    check("clusters far apart", &pts, &configs());
    check("clusters far apart", &pts, &radius_configs(0.5));
}

#[test]
fn tiny_clouds() {
    check("two points", &[[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]], &configs());
    let five = generate(Scene::UniformCube, 5, 8);
    check("five points, k = 10", &five, &configs());
    check("five points", &five, &radius_configs(0.5));
    let Some(ctx) = gpu() else { return };
    let one = PointCloud::from_f64(&[[1.0, 1.0, 1.0]]).expect("finite");
    let g = build_graph_gpu(&ctx, &one, &GraphConfig::default())
        .expect("gpu")
        .read()
        .expect("read");
    assert_eq!(g.edge_count(), 0);
    assert_eq!(g.degrees, vec![0.0]);
    assert!(!g.sigma.is_nan());
}

#[test]
fn real_scan_bunny() {
    if crate::common::no_shared_data() {
        return;
    }
    let path = shared_data("bun_zipper_res2.ply");
    let pts = pcresample_core_test_ply(&path);
    assert_eq!(pts.len(), 8171, "{}", path.display());
    check("bun_zipper_res2.ply", &pts, &[GraphConfig::default()]);
    check("bun_zipper_res2.ply", &pts, &radius_configs(0.004));
}

/// The vertices of an ascii PLY (enough for the Stanford files used here).
fn pcresample_core_test_ply(path: &std::path::Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let mut n = 0usize;
    for line in lines.by_ref() {
        if let Some(rest) = line.strip_prefix("element vertex ") {
            n = rest.trim().parse().expect("vertex count");
        }
        if line.trim() == "end_header" {
            break;
        }
    }
    lines
        .take(n)
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .take(3)
                .map(|s| s.parse().expect("number"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

#[test]
fn the_loop_budget_is_chosen_per_adapter() {
    use pcresample::gpu::context::{loop_budget_for, HARDWARE_BUDGET};
    use pcresample::graph::gpu::SEARCH_BUDGET;
    let llvmpipe = "llvmpipe (LLVM 15.0.6, 256 bits)";
    assert_eq!(loop_budget_for(wgpu::DeviceType::Cpu, llvmpipe), SEARCH_BUDGET);
    assert_eq!(loop_budget_for(wgpu::DeviceType::Other, llvmpipe), SEARCH_BUDGET);
    assert_eq!(
        loop_budget_for(wgpu::DeviceType::DiscreteGpu, "NVIDIA H100"),
        HARDWARE_BUDGET
    );
    let Some(ctx) = gpu() else { return };
    assert!(ctx.is_software(), "this test runs on lavapipe");
    assert_eq!(ctx.loop_budget(), SEARCH_BUDGET, "{}", ctx.info.name);
    // The hardware budget's single pass gives the graph of lavapipe's budgeted passes, on a
    // cloud small enough that no invocation nears lavapipe's 65,535-iteration stop.
    let cloud = PointCloud::from_f64(&generate(Scene::City, 3_000, 2)).expect("finite");
    let config = GraphConfig::default();
    let budgeted = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    let one = GpuGraphOptions {
        budget: HARDWARE_BUDGET,
        ..GpuGraphOptions::default()
    };
    let single = build_graph_gpu_with(&ctx, &cloud, &config, one).expect("gpu, hardware budget");
    assert_eq!(
        single.stats.search_passes, single.stats.chunks,
        "one search pass per chunk"
    );
    let want = budgeted.read().expect("read");
    assert_eq!(
        assert_same_graph(&single.read().expect("read"), &want, 0.0, "hardware budget"),
        0
    );
}
