//! Each GPU stage against its CPU mirror, exactly (integers) or bit for bit (the float
//! stages do the same operations in the same order).

use crate::common::gpu;
use pcresample::generate::{generate, Scene, SplitMix};
use pcresample::gpu::readback::{read_f32, read_u32};
use pcresample::gpu::stages::{exclusive_scan_u32, radix_sort_u32};
use pcresample::graph::cpu::{self, grid_hash::SortedGrid};
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::graph::GridLayout;
use pcresample::sample::{cpu::build_cdf, gpu::cdf_levels_gpu};
use pcresample::{GraphConfig, PointCloud};

/// Sizes around the tile (2048) and workgroup (256) boundaries, and a multi-level one.
const SIZES: [usize; 9] = [0, 1, 255, 256, 257, 2047, 2049, 100_003, 4_194_305];

#[test]
fn prefix_sum_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(1);
    for n in SIZES {
        let data: Vec<u32> = (0..n).map(|_| r.below(1000) as u32).collect();
        assert_eq!(
            exclusive_scan_u32(&ctx, &data).expect("scan"),
            cpu::exclusive_scan(&data),
            "n = {n}"
        );
    }
}

#[test]
fn radix_sort_is_stable_and_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(2);
    for n in [1usize, 257, 2049, 300_001] {
        let keys: Vec<u32> = (0..n).map(|_| r.below(5000) as u32).collect();
        let vals: Vec<u32> = (0..n as u32).collect();
        let (k, v) = radix_sort_u32(&ctx, &keys, &vals, 13).expect("sort");
        let mut want: Vec<(u32, u32)> = keys.iter().copied().zip(vals.iter().copied()).collect();
        want.sort_by_key(|&(key, _)| key); // stable: equal keys keep their order
        assert_eq!(k, want.iter().map(|p| p.0).collect::<Vec<_>>(), "keys, n = {n}");
        assert_eq!(v, want.iter().map(|p| p.1).collect::<Vec<_>>(), "values, n = {n}");
    }
}

#[test]
fn grid_hash_matches_cpu() {
    // bbox -> layout, cell_keys, radix sort, gather_points: the GPU's cell order and sorted
    // coordinates equal the CPU mirror's exactly.
    let Some(ctx) = gpu() else { return };
    for (scene, n) in [(Scene::City, 30_000), (Scene::Line, 5_000), (Scene::Sphere, 2_049)] {
        let cloud = PointCloud::from_f64(&generate(scene, n, 3)).expect("finite");
        let g = build_graph_gpu(&ctx, &cloud, &GraphConfig::default()).expect("gpu");
        let (lo, hi) = cpu::bbox(cloud.positions());
        let layout = GridLayout::new(lo, hi, n);
        assert_eq!(g.layout, layout, "{scene:?}: layout from the GPU box");
        let grid = SortedGrid::build(cloud.positions(), layout);
        let bytes = n as u64 * 4;
        use pcresample::gpu::buffers::Slice;
        assert_eq!(
            read_u32(&ctx, Slice::head(&g.perm, bytes)).expect("perm"),
            grid.perm,
            "{scene:?}: cell order"
        );
        let xs = read_f32(&ctx, Slice::head(&g.sorted[0], bytes)).expect("xs");
        assert_eq!(xs, grid.xs, "{scene:?}: sorted x");
    }
}

#[test]
fn cdf_matches_cpu_bit_for_bit() {
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(4);
    for n in SIZES.iter().copied().filter(|&n| n > 0) {
        let w: Vec<f32> = (0..n)
            .map(|_| if r.below(4) == 0 { 0.0 } else { r.unit() as f32 })
            .collect();
        let g = cdf_levels_gpu(&ctx, &w).expect("gpu cdf");
        let c = build_cdf(&w);
        assert_eq!(g.len(), c.len(), "levels, n = {n}");
        for (l, (a, b)) in g.iter().zip(&c).enumerate() {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "level {l}, n = {n}");
            for tile in a.chunks(2048) {
                assert!(
                    tile.windows(2).all(|p| p[0] <= p[1]),
                    "level {l}, n = {n}: each tile's CDF is monotone"
                );
            }
        }
    }
}

#[test]
fn the_gpu_timer_measures_submitted_work() {
    let Some(ctx) = gpu() else { return };
    if ctx.is_software() {
        assert!(ctx.has_timestamps(), "lavapipe offers timestamp queries");
    }
    let cloud = pcresample::PointCloud::from_f64(&pcresample::generate::generate(
        pcresample::generate::Scene::City,
        200_000,
        3,
    ))
    .expect("finite");
    let config = pcresample::GraphConfig::default();
    assert_eq!(ctx.stop_gpu_timer().expect("idle"), None, "no timer running");
    let started = ctx.start_gpu_timer();
    let t = std::time::Instant::now();
    let g = pcresample::graph::gpu::build_graph_gpu(&ctx, &cloud, &config).expect("graph");
    // Other tests share the context: their batches in this window count too, and all of
    // them run (the queue is serial) before stop_gpu_timer's wait returns.
    let gpu_s = ctx.stop_gpu_timer().expect("timer");
    let wall = t.elapsed().as_secs_f64();
    drop(g);
    if started {
        let s = gpu_s.expect("seconds");
        eprintln!("graph of 200k points: GPU timestamps {s:.4} s, wall {wall:.4} s");
        assert!(s > 0.0 && s <= wall * 1.05, "GPU time {s} vs wall {wall}");
    } else {
        assert_eq!(gpu_s, None);
    }
}
