//! The blue-noise sampler, the default: the same points on the GPU and the CPU, better
//! coverage than the stratified draw it thins while it keeps the contours, its pool, and
//! clear errors where it cannot run.

use crate::common::{gpu, run_pipeline};
use pcresample::generate;
use pcresample::sample::stratified::sample_in_order;
use pcresample::sample::{blue_noise, sample_cpu, SampleRequest, SamplerKind};
use pcresample::{Config, DeviceChoice, Engine, PointCloud};

fn city(n: usize) -> PointCloud {
    PointCloud::from_f64(&generate::generate(generate::Scene::City, n, 3)).expect("cloud")
}

#[test]
fn the_default_is_blue_noise_and_the_gpu_keeps_what_its_cpu_mirror_keeps() {
    // 30k points at 5%: the pool (2^13 or 6 M = 9k) is smaller than the cloud.
    let cloud = city(30_000);
    let config = Config::default().count(1_500).seed(5);
    assert_eq!(config.sampler, SamplerKind::BlueNoise);
    assert_eq!(config.uniform_floor, 0.5);
    let cpu_engine = Engine::open(DeviceChoice::Cpu).expect("cpu");
    let cpu = run_pipeline(&cpu_engine, config.clone(), &cloud);
    assert_eq!(cpu.sample.indices.len(), 1_500);
    assert!(
        cpu.sample.indices.windows(2).all(|w| w[0] < w[1]),
        "ascending, distinct"
    );
    // Design weights 1 / p_i of the target probabilities: they sum to about N.
    let total: f64 = cpu.sample.weight.iter().map(|&w| f64::from(w)).sum();
    assert!((total / 30_000.0 - 1.0).abs() < 0.15, "Σ 1/p = {total}");
    if let Some(ctx) = gpu() {
        let engine = Engine::Gpu(ctx);
        let g = run_pipeline(&engine, config.clone().keep_on_gpu(true), &cloud);
        let on_gpu = g.gpu.as_ref().expect("kept on the GPU");
        assert_eq!(on_gpu.indices.size, 1_500 * 4, "the thinned indices, not the pool's");
        // The GPU's draw of the pool and the host's elimination against the CPU mirror, on
        // the GPU's own scores: the same points and weights.
        let (_, order) = pcresample::graph::cpu::build_graph_ordered(&cloud, &config.graph).expect("grid order");
        let request = SampleRequest {
            uniform_floor: config.uniform_floor,
            ..SampleRequest::new(SamplerKind::BlueNoise, 1_500, 5)
        };
        let pool = sample_in_order(&g.scores, &order, &blue_noise::pool_request(&request, cloud.len())).expect("pool");
        let at: Vec<[f32; 3]> = pool.indices.iter().map(|&i| cloud.positions()[i as usize]).collect();
        let mirror = blue_noise::refine(&pool, at, &g.scores, &request).expect("refine");
        assert_eq!(
            g.sample.indices, mirror.indices,
            "the GPU path keeps what its CPU mirror keeps"
        );
        assert_eq!(g.sample.weight, mirror.weight);
        // The GPU's scores differ from the CPU's in the last bits, which moves a few of the
        // pool's draws; the two paths keep nearly the same points.
        assert_ne!(g.scores, cpu.scores, "(if equal, the paths should agree exactly)");
        let mut both = 0;
        for i in &g.sample.indices {
            both += usize::from(cpu.sample.indices.binary_search(i).is_ok());
        }
        assert!(both >= 1_350, "{both} of 1500 points in common");
    }
}

#[test]
fn it_covers_better_than_the_stratified_draw_and_keeps_the_contours() {
    let cloud = city(40_000);
    let engine = Engine::open(DeviceChoice::Cpu).expect("cpu");
    let reference = pcresample::eval::Reference::new(cloud.positions()).expect("reference");
    let measure = |config: Config| {
        reference
            .metrics(&run_pipeline(&engine, config, &cloud).sample.indices)
            .expect("metrics")
    };
    let blue = measure(Config::default().count(2_000).seed(2));
    let stratified = measure(Config::default().sampler(SamplerKind::Stratified).count(2_000).seed(2));
    let uniform = measure(Config::default().sampler(SamplerKind::Uniform).count(2_000).seed(2));
    assert!(
        blue.hausdorff95_h < 0.95 * stratified.hausdorff95_h && blue.chamfer_h < stratified.chamfer_h,
        "blue-noise H95 {} / Chamfer {}, stratified {} / {}",
        blue.hausdorff95_h,
        blue.chamfer_h,
        stratified.hausdorff95_h,
        stratified.chamfer_h
    );
    assert!(
        blue.feature_share >= 2.0 * uniform.feature_share.max(0.1),
        "feature share {} against uniform's {}",
        blue.feature_share,
        uniform.feature_share
    );
}

#[test]
fn a_small_cloud_is_its_own_pool_and_a_large_one_draws_six_times_m() {
    assert_eq!(blue_noise::pool_size(5_000, 250), 5_000);
    assert_eq!(blue_noise::pool_size(1_000_000, 50_000), 300_000);
    assert_eq!(blue_noise::pool_size(1_000_000, 500), 8_192);
    assert_eq!(blue_noise::pool_size(1_000_000, 2_000), 12_000);
    let r = blue_noise::pool_request(&SampleRequest::new(SamplerKind::BlueNoise, 50_000, 3), 1_000_000);
    assert_eq!((r.kind, r.count, r.seed), (SamplerKind::Stratified, 300_000, 3));
}

#[test]
fn without_positions_it_is_a_clear_error() {
    let w = vec![1.0f32; 100];
    let err = sample_cpu(&w, &SampleRequest::new(SamplerKind::BlueNoise, 10, 1)).expect_err("no positions");
    assert!(err.to_string().contains("Pipeline"), "{err}");
    if let Some(ctx) = gpu() {
        let err = pcresample::sample::sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::BlueNoise, 10, 1))
            .expect_err("no positions");
        assert!(err.to_string().contains("Pipeline"), "{err}");
    }
    // refine checks that the positions belong to the pool.
    let pool_request = SampleRequest::new(SamplerKind::Stratified, 20, 1);
    let pool = pcresample::sample::stratified::sample_in_order(&w, &(0..100).collect::<Vec<u32>>(), &pool_request)
        .expect("pool");
    let err = blue_noise::refine(
        &pool,
        vec![[0.0; 3]; 3],
        &w,
        &SampleRequest::new(SamplerKind::BlueNoise, 10, 1),
    )
    .expect_err("three positions for twenty points");
    assert!(err.to_string().contains("one per pool point"), "{err}");
}
