//! The CPU path's graph-free single-hop scores (`filter::local`): the same bits as the
//! stored graph followed by `filter::cpu::scores`, with the same sigma and grid order, on
//! clouds that cross sigma's summing chunks, hold duplicates, or have fewer points than k;
//! and the pipeline's CPU run, which takes that path, against the graph path.

use pcresample::filter::{self, local, Filter};
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::graph::cpu;
use pcresample::io::progress::Progress;
use pcresample::{Config, Engine, GraphConfig, GraphKind, Pipeline, PointCloud, SamplerKind, Sigma};

const FILTERS: [Filter; 5] = [
    Filter::Covariance { power: 2 },
    Filter::Covariance { power: 1 },
    Filter::HighPass { power: 2 },
    Filter::HighPass { power: 1 },
    Filter::Pairwise,
];

/// Asserts the graph-free scores, sigma and order equal the graph path's, bit for bit.
fn same_as_graph(points: &[[f64; 3]], config: &GraphConfig, what: &str) {
    let cloud = PointCloud::from_f64(points).expect("finite");
    let (graph, order) = cpu::build_graph_ordered(&cloud, config).expect("graph");
    for f in FILTERS {
        let want = filter::cpu::scores(cloud.positions(), &graph, f);
        let progress = Progress::watched();
        let got = local::scores(&cloud, config, f, &progress)
            .expect("scores")
            .unwrap_or_else(|| panic!("{what}: {f} on {} takes the local path", config.kind));
        assert!((progress.fraction() - 0.95).abs() < 1e-5, "{what}: every row reported");
        assert_eq!(got.sigma.to_bits(), graph.sigma.to_bits(), "{what}: sigma of {f}");
        assert_eq!(got.order, order, "{what}: grid order of {f}");
        let differ = want
            .iter()
            .zip(&got.scores)
            .filter(|(a, b)| a.to_bits() != b.to_bits())
            .count();
        assert_eq!(differ, 0, "{what}: {f} differs at {differ} of {} points", want.len());
    }
}

fn knn(k: u32, sigma: Sigma) -> GraphConfig {
    GraphConfig {
        kind: GraphKind::knn(k),
        sigma,
    }
}

/// Past 2^18 points sigma comes from a sixteenth of the rows: the graph-free pass that
/// searches only those rows gives the stored graph's sigma and scores, and that sigma is
/// the sampled rows' mean, not the mean of every edge.
#[test]
fn same_bits_as_the_graph_when_sigma_samples_rows() {
    let n = pcresample::graph::sigma::ALL_ROWS + 20_000;
    let pts = generate(Scene::City, n, 5);
    let config = knn(6, Sigma::Auto);
    same_as_graph(&pts, &config, "city past 2^18 points");
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let (graph, _) = cpu::build_graph_ordered(&cloud, &config).expect("graph");
    let all = graph.dist2.iter().map(|&d| f64::from(d.sqrt())).sum::<f64>() / graph.dist2.len() as f64;
    let sigma = f64::from(graph.sigma);
    assert!(
        (sigma - all).abs() < 0.05 * all,
        "sampled {sigma} near every edge's {all}"
    );
    assert!(
        (sigma - all).abs() > 1e-6 * all,
        "sampled {sigma} is not every edge's mean {all}"
    );
}

#[test]
fn same_bits_as_the_graph_on_generated_scenes() {
    // 30 000 points x k = 30: 900 000 edges, 14 of sigma's chunks, rows across borders.
    for (scene, n, k) in [
        (Scene::City, 30_000, 30),
        (Scene::Cube, 20_000, 7),
        (Scene::Hinge, 5_000, 10),
    ] {
        let pts = generate(scene, n, 3);
        same_as_graph(&pts, &knn(k, Sigma::Auto), &format!("{scene:?} {n} k {k}"));
    }
    let pts = generate(Scene::Sphere, 4_000, 2);
    same_as_graph(&pts, &knn(12, Sigma::Fixed(0.05)), "sphere, fixed sigma");
}

#[test]
fn same_bits_with_duplicates_underflow_and_tiny_clouds() {
    // Every point twice and a few many times: rows of zero distances, ties by index.
    let mut rng = SplitMix::new(9);
    let mut pts: Vec<[f64; 3]> = (0..3_000).map(|_| [rng.unit(), rng.unit(), 0.0]).collect();
    pts.extend_from_within(..);
    pts.extend(std::iter::repeat_n([0.5, 0.5, 0.0], 40));
    same_as_graph(&pts, &knn(10, Sigma::Auto), "duplicates");
    // A sigma far below the spacing: every weight underflows, the rows are rescaled.
    same_as_graph(&pts[..3_000], &knn(10, Sigma::Fixed(1e-6)), "underflow");
    // Fewer points than k + 1: k becomes n - 1.
    same_as_graph(&pts[..5], &knn(10, Sigma::Auto), "5 points, k 10");
    same_as_graph(&pts[..2], &knn(1, Sigma::Auto), "2 points");
}

#[test]
fn applies_only_to_single_hop_filters_on_knn() {
    let none = Progress::default();
    let cloud = PointCloud::from_f64(&generate(Scene::Cube, 500, 1)).expect("finite");
    let radius = GraphConfig {
        kind: GraphKind::radius(0.1),
        ..Default::default()
    };
    assert!(local::scores(&cloud, &radius, Filter::HighPass { power: 2 }, &none)
        .expect("ok")
        .is_none());
    for f in [Filter::LowPass, Filter::AllPass, Filter::Reference] {
        assert!(
            local::scores(&cloud, &knn(10, Sigma::Auto), f, &none)
                .expect("ok")
                .is_none(),
            "{f}"
        );
    }
    let one = PointCloud::from_f64(&[[0.0; 3]]).expect("finite");
    assert!(local::scores(&one, &knn(10, Sigma::Auto), Filter::Pairwise, &none)
        .expect("ok")
        .is_none());
    let bad = knn(0, Sigma::Auto);
    assert!(
        local::scores(&cloud, &bad, Filter::Pairwise, &none).is_err(),
        "k = 0 is refused"
    );
}

#[test]
fn the_pipelines_cpu_run_keeps_what_the_graph_path_keeps() {
    // The pipeline takes the local path; its scores, sigma and sample must be those of the
    // graph, scores and sampler run by hand.
    let pts = generate(Scene::City, 20_000, 4);
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    for sampler in [SamplerKind::Stratified, SamplerKind::Distinct] {
        let config = Config::default().sampler(sampler).ratio(0.05).seed(3);
        let progress = Progress::watched();
        let out = Pipeline::new(&Engine::Cpu(2), config.clone())
            .expect("pipeline")
            .with_progress(progress.clone())
            .run(&cloud)
            .expect("run");
        assert_eq!(progress.fraction(), 1.0, "{sampler}: the run reports its end");
        let (graph, order) = cpu::build_graph_ordered(&cloud, &config.graph).expect("graph");
        let scores = filter::cpu::scores(cloud.positions(), &graph, config.filter);
        assert_eq!(out.scores, scores, "{sampler}: scores");
        assert_eq!(out.sigma.to_bits(), graph.sigma.to_bits(), "{sampler}: sigma");
        let request = pcresample::sample::SampleRequest {
            uniform_floor: config.uniform_floor,
            ..pcresample::sample::SampleRequest::new(sampler, config.size.resolve(cloud.len()), 3)
        };
        let want = if sampler == SamplerKind::Stratified {
            pcresample::sample::stratified::sample_in_order(&scores, &order, &request).expect("sample")
        } else {
            pcresample::sample::sample_cpu(&scores, &request).expect("sample")
        };
        assert_eq!(out.sample.indices, want.indices, "{sampler}: indices");
    }
}

#[test]
fn denoising_without_a_graph_gives_the_graphs_bits() {
    let mut rng = SplitMix::new(4);
    let mut noisy: Vec<[f64; 3]> = generate(Scene::Sphere, 6_000, 3)
        .into_iter()
        .map(|p| p.map(|v| v + 0.01 * rng.normal()))
        .collect();
    noisy.extend_from_within(..50);
    for (pts, config, what) in [
        (&noisy, knn(10, Sigma::Auto), "noisy sphere with duplicates"),
        (&noisy, knn(20, Sigma::Fixed(0.02)), "fixed sigma"),
        (
            &generate(Scene::City, 30_000, 2),
            knn(10, Sigma::Auto),
            "city, 5 sigma chunks",
        ),
    ] {
        let cloud = PointCloud::from_f64(pts).expect("finite");
        let graph = cpu::build_graph(&cloud, &config).expect("graph");
        let want = filter::cpu::denoise(cloud.positions(), &graph);
        let got = local::denoise(&cloud, &config, &Progress::default())
            .expect("denoise")
            .expect("kNN takes the local path");
        assert_eq!(got.sigma.to_bits(), graph.sigma.to_bits(), "{what}: sigma");
        let differ = want
            .iter()
            .zip(&got.positions)
            .filter(|(a, b)| a.map(f32::to_bits) != b.map(f32::to_bits))
            .count();
        assert_eq!(differ, 0, "{what}: {differ} points differ");
        // And the engine's CPU denoise, which takes this path.
        let d = Engine::Cpu(2).denoise(&cloud, &config).expect("engine");
        assert!(d.positions == got.positions, "{what}: the engine's denoise");
    }
}
