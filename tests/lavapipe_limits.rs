//! Inputs that exceed a naive kernel's loop budget (lavapipe silently stops an invocation
//! after 65,535 loop iterations): the graph must stay exact, recovering by extra passes.

use crate::common::{assert_same_graph, gpu};
use pcresample::generate::SplitMix;
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::graph::oracle::reference_graph;
use pcresample::{GraphConfig, GraphKind, PointCloud};

#[test]
fn hundred_thousand_identical_points() {
    let Some(ctx) = gpu() else { return };
    let pts = vec![[3.25, -1.5, 8.0]; 100_000];
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig::default();
    let g = build_graph_gpu(&ctx, &cloud, &config)
        .expect("gpu")
        .read()
        .expect("read");
    let c = cpu::build_graph(&cloud, &config).expect("cpu");
    // Every neighbour is at distance 0, so the tie rule picks the 10 smallest other indices.
    for i in [0usize, 1, 5, 9, 10, 11, 54_321, 99_999] {
        let want: Vec<u32> = (0..11u32).filter(|&j| j as usize != i).take(10).collect();
        assert_eq!(g.row(i).neighbors, &want[..], "gpu row {i}");
        assert_eq!(c.row(i).neighbors, &want[..], "cpu row {i}");
    }
    assert!(g.weights.iter().all(|&w| w == 1.0), "zero-length edges weigh 1");
    assert_eq!(g.sigma, 0.0);
    assert_eq!(g, c, "gpu and cpu agree bit for bit");
}

#[test]
fn dense_cluster_inside_one_coarse_cell() {
    // 2,000 points spread over a 100 m box (a grid sized for them has ~10 m cells) and a
    // 70,000-point cluster inside one 5 m cube of it.
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(11);
    let mut pts: Vec<[f64; 3]> = (0..2000)
        .map(|_| [r.range(0.0, 100.0), r.range(0.0, 100.0), r.range(0.0, 100.0)])
        .collect();
    pts.extend((0..70_000).map(|_| [r.range(40.0, 45.0), r.range(40.0, 45.0), r.range(40.0, 45.0)]));
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig::default();
    let want = reference_graph(&cloud, &config).expect("oracle");
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    assert_same_graph(&g.read().expect("read"), &want, 1e-5, "dense cluster gpu");
    assert_same_graph(
        &cpu::build_graph(&cloud, &config).expect("cpu"),
        &want,
        1e-5,
        "dense cluster cpu",
    );
}

#[test]
fn points_denser_than_the_finest_cell_take_extra_passes() {
    // 3,000 distinct points inside one finest cell (1e-6 wide, in a box 1 wide): every
    // query must look at all of them, far more than one pass's budget allows.
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(12);
    let mut pts: Vec<[f64; 3]> = (0..3000)
        .map(|_| {
            [
                r.range(0.5, 0.500_001),
                r.range(0.5, 0.500_001),
                r.range(0.5, 0.500_001),
            ]
        })
        .collect();
    pts.push([0.0, 0.0, 0.0]);
    pts.push([1.0, 1.0, 1.0]);
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig::default();
    let want = reference_graph(&cloud, &config).expect("oracle");
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    assert!(
        g.stats.search_passes > 1,
        "the budget was exceeded and recovered ({} passes)",
        g.stats.search_passes
    );
    assert_same_graph(&g.read().expect("read"), &want, 1e-5, "sub-cell cluster gpu");
}

#[test]
fn lidar_strip_overlap() {
    // A 200 m x 200 m ground with 1 point/m2, and two overlapping flight strips at 10x
    // density, plus trees (vertical scatter): density jumps by 10x and 20x.
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(13);
    let mut pts = Vec::new();
    for _ in 0..40_000 {
        pts.push([r.range(0.0, 200.0), r.range(0.0, 200.0), r.range(0.0, 0.05)]);
    }
    for (x0, x1) in [(60.0, 110.0), (90.0, 140.0)] {
        for _ in 0..100_000 {
            pts.push([r.range(x0, x1), r.range(0.0, 200.0), r.range(0.0, 0.05)]);
        }
    }
    for _ in 0..5_000 {
        let (x, y) = (r.range(0.0, 200.0), r.range(0.0, 200.0));
        pts.push([x + r.normal(), y + r.normal(), r.range(2.0, 15.0)]);
    }
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    for config in [
        GraphConfig::default(),
        GraphConfig {
            kind: GraphKind::Radius {
                radius: 0.6,
                max: Some(16),
            },
            ..Default::default()
        },
    ] {
        let want = reference_graph(&cloud, &config).expect("oracle");
        let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
        assert_same_graph(
            &g.read().expect("read"),
            &want,
            1e-5,
            &format!("strips {} gpu", config.kind),
        );
        assert_same_graph(
            &cpu::build_graph(&cloud, &config).expect("cpu"),
            &want,
            1e-5,
            &format!("strips {} cpu", config.kind),
        );
    }
}

/// 20 million points: more than one 128 MiB binding holds as vec4 or as edges, so the
/// build must split coordinates and edge chunks across bindings. Minutes on lavapipe, so
/// run by hand: `cargo test --release --test tests twenty_million -- --ignored`.
#[test]
#[ignore = "minutes on lavapipe; run by hand"]
fn twenty_million_points() {
    let Some(ctx) = gpu() else { return };
    let n = 20_000_000;
    let cloud =
        PointCloud::from_f64(&pcresample::generate::generate(pcresample::generate::Scene::City, n, 9)).expect("finite");
    let config = GraphConfig::default();
    let g = build_graph_gpu(&ctx, &cloud, &config).expect("gpu");
    assert!(
        g.chunks.len() > 1,
        "edges span several bindings ({} chunks)",
        g.chunks.len()
    );
    let gpu_graph = g.read().expect("read");
    let cpu_graph = cpu::build_graph(&cloud, &config).expect("cpu");
    assert_eq!(gpu_graph.len(), n);
    let mut differing = 0;
    for i in (0..n).step_by(997) {
        if gpu_graph.row(i).neighbors != cpu_graph.row(i).neighbors {
            differing += 1;
        }
    }
    assert!(differing <= n / 997 / 1000, "{differing} sampled rows differ");
    assert!((gpu_graph.sigma - cpu_graph.sigma).abs() <= 1e-5 * cpu_graph.sigma);
}
