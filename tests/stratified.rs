//! The stratified sampler: GPU against the CPU mirror, its design (inclusion probabilities
//! p_i = min(1, g v_i) summing to M, kept with frequency p_i, spread along the order), the
//! pipeline's use of the grid order, and bad input.

use crate::common::gpu;
use pcresample::generate::{self, SplitMix};
use pcresample::sample::stratified::{cap_in_order, lift, lifted, sample_in_order, solve_gain};
use pcresample::sample::{sample_cpu, sample_gpu, sample_gpu_in_order, SampleRequest, SamplerKind};
use pcresample::{Config, DeviceChoice, Engine, Pipeline, PointCloud};

/// Heavy-tailed weights (some far above the rest, so the cap at 1 binds), zeros optional.
fn weights(n: usize, seed: u64, zeros: bool) -> Vec<f32> {
    let mut r = SplitMix::new(seed);
    (0..n)
        .map(|_| {
            if zeros && r.below(4) == 0 {
                0.0
            } else if r.below(50) == 0 {
                (1000.0 * r.unit()) as f32
            } else {
                (r.unit() * r.unit()) as f32
            }
        })
        .collect()
}

/// A permutation of 0..n from `seed` (Fisher–Yates).
fn shuffled(n: usize, seed: u64) -> Vec<u32> {
    let mut r = SplitMix::new(seed);
    let mut v: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        v.swap(i, r.below(i as u64 + 1) as usize);
    }
    v
}

fn request(m: usize, seed: u64, floor: f32) -> SampleRequest {
    SampleRequest {
        uniform_floor: floor,
        ..SampleRequest::new(SamplerKind::Stratified, m, seed)
    }
}

/// The inclusion probabilities the sampler uses, in input order.
fn inclusion(w: &[f32], m: usize, floor: f32) -> Vec<f64> {
    let total: f32 = pcresample::sample::cpu::cdf_total(&pcresample::sample::cpu::build_cdf(w));
    let beta = lift(floor, total, w.len());
    let v = lifted(w, beta);
    let gain = solve_gain(&v, m);
    v.iter().map(|&x| (gain * f64::from(x)).min(1.0)).collect()
}

#[test]
fn gpu_keeps_what_the_cpu_keeps() {
    let Some(ctx) = gpu() else { return };
    let n = 60_000;
    for (case, zeros) in [(0u64, false), (1, true)] {
        let w = weights(n, 10 + case, zeros);
        let order = shuffled(n, 20 + case);
        let order_gpu = pcresample::gpu::buffers::Slice::head(&upload(&ctx, &order), n as u64 * 4);
        for floor in [0.0, 0.5, 1.0] {
            for m in [1, 3_000, 20_000] {
                let req = request(m, 7 + case, floor);
                let c = sample_in_order(&w, &order, &req).expect("cpu");
                let (g, on_gpu) = sample_gpu_in_order(&ctx, None, &w, &order_gpu, &req).expect("gpu");
                assert_eq!(g, c, "zeros {zeros} floor {floor} M {m}: GPU and CPU samples differ");
                assert_eq!(c.indices.len(), m, "zeros {zeros} floor {floor}: M distinct points");
                let back = pcresample::gpu::readback::read_u32(&ctx, on_gpu).expect("read");
                assert_eq!(back[..m], c.indices[..], "the indices left on the GPU");
            }
        }
        // Without an order both use the input order.
        let req = request(2_000, 3, 0.5);
        assert_eq!(
            sample_gpu(&ctx, &w, &req).expect("gpu"),
            sample_cpu(&w, &req).expect("cpu")
        );
    }
}

fn upload(ctx: &std::sync::Arc<pcresample::gpu::GpuContext>, data: &[u32]) -> std::sync::Arc<wgpu::Buffer> {
    let b = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("test.order"),
        size: data.len() as u64 * 4,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    ctx.queue.write_buffer(&b, 0, bytemuck::cast_slice(data));
    std::sync::Arc::new(b)
}

#[test]
fn the_inclusion_probabilities_sum_to_m_and_cap_at_one() {
    let w = weights(20_000, 1, true);
    for floor in [0.0f32, 0.3, 0.5] {
        for m in [10, 1_000, 10_000] {
            let p = inclusion(&w, m, floor);
            let sum: f64 = p.iter().sum();
            assert!(
                (sum - m as f64).abs() < 1e-6 * m as f64,
                "floor {floor} M {m}: Σp = {sum}"
            );
            let capped = p.iter().filter(|&&x| x >= 1.0).count();
            if m == 10_000 {
                assert!(capped > 100, "floor {floor}: the heavy weights are capped ({capped})");
            }
            assert!(p.iter().all(|&x| (0.0..=1.0).contains(&x)));
        }
    }
    // The f32 kernel values follow the f64 ones.
    let order: Vec<u32> = (0..w.len() as u32).collect();
    let total = pcresample::sample::cpu::cdf_total(&pcresample::sample::cpu::build_cdf(&w));
    let beta = lift(0.5, total, w.len());
    let gain = solve_gain(&lifted(&w, beta), 1_000);
    let q = cap_in_order(&w, &order, beta, gain as f32);
    let sum: f64 = q.iter().map(|&x| f64::from(x)).sum();
    assert!((sum - 1_000.0).abs() < 0.05, "Σq = {sum}");
}

#[test]
fn each_point_is_kept_with_its_inclusion_probability() {
    let n = 40;
    let m = 8;
    let w: Vec<f32> = (0..n)
        .map(|i| if i % 10 == 0 { 30.0 } else { 1.0 + (i % 7) as f32 })
        .collect();
    let order = shuffled(n, 5);
    let p = inclusion(&w, m, 0.2);
    let trials = 6_000;
    let mut kept = vec![0u32; n];
    let mut total_weight = 0.0;
    for seed in 0..trials {
        let s = sample_in_order(&w, &order, &request(m, seed, 0.2)).expect("sample");
        assert_eq!(s.indices.len(), m);
        for (&i, &wt) in s.indices.iter().zip(&s.weight) {
            kept[i as usize] += 1;
            total_weight += f64::from(wt);
        }
    }
    for i in 0..n {
        let f = f64::from(kept[i]) / trials as f64;
        let sd = (p[i] * (1.0 - p[i]) / trials as f64).sqrt();
        assert!((f - p[i]).abs() <= 5.0 * sd + 1e-9, "point {i}: kept {f}, p = {}", p[i]);
    }
    // Horvitz–Thompson: Σ 1/p over a sample estimates N.
    let mean = total_weight / trials as f64;
    assert!(
        (mean - n as f64).abs() < 0.02 * n as f64,
        "mean Σ weight {mean}, N = {n}"
    );
}

#[test]
fn every_stretch_of_the_order_gets_its_share_give_or_take_one() {
    let n = 10_000;
    let w = weights(n, 3, true);
    let order = shuffled(n, 4);
    let m = 700;
    let p = inclusion(&w, m, 0.5);
    let s = sample_in_order(&w, &order, &request(m, 11, 0.5)).expect("sample");
    let mut kept = vec![false; n];
    for &i in &s.indices {
        kept[i as usize] = true;
    }
    // Along the order, the kept count of any prefix is within one of its Σ p.
    let (mut count, mut expected) = (0.0f64, 0.0f64);
    for &i in &order {
        count += f64::from(u8::from(kept[i as usize]));
        expected += p[i as usize];
        assert!(
            (count - expected).abs() <= 1.0 + 1e-3,
            "prefix: kept {count}, Σp {expected}"
        );
    }
    // A distinct sampler has no such bound: it strays by several points somewhere.
    let d = sample_cpu(&w, &SampleRequest::new(SamplerKind::Distinct, m, 11)).expect("distinct");
    let mut kept_d = vec![false; n];
    for &i in &d.indices {
        kept_d[i as usize] = true;
    }
    let p_d = inclusion(&w, m, 0.0);
    let (mut worst, mut c, mut e) = (0.0f64, 0.0f64, 0.0f64);
    for &i in &order {
        c += f64::from(u8::from(kept_d[i as usize]));
        e += p_d[i as usize];
        worst = worst.max((c - e).abs());
    }
    assert!(
        worst > 2.0,
        "distinct strays {worst} (the bound above would then say nothing)"
    );
}

#[test]
fn a_floor_of_one_samples_evenly() {
    let w = weights(5_000, 8, true);
    let order = shuffled(5_000, 9);
    let s = sample_in_order(&w, &order, &request(500, 2, 1.0)).expect("sample");
    assert_eq!(s.indices.len(), 500);
    assert!(s.weight.iter().all(|&x| (x - 10.0).abs() < 1e-3), "every weight N / M");
}

#[test]
fn bad_requests_are_refused_with_a_reason() {
    let w = vec![0.0, 1.0, 2.0, 0.0];
    let order: Vec<u32> = vec![0, 1, 2, 3];
    let err = sample_in_order(&w, &order, &request(3, 1, 0.0)).expect_err("3 of 2 positive");
    assert!(err.to_string().contains("positive weight"), "{err}");
    // With a floor every point can be kept.
    assert_eq!(
        sample_in_order(&w, &order, &request(4, 1, 0.5)).expect("all").indices,
        order
    );
    let err = sample_in_order(&w, &[0, 1, 1, 3], &request(2, 1, 0.5)).expect_err("not a permutation");
    assert!(err.to_string().contains("permutation"), "{err}");
    // An index past the points, inside the last word of the check's bit table.
    let err = sample_in_order(&w, &[0, 1, 2, 4], &request(2, 1, 0.5)).expect_err("past the points");
    assert!(err.to_string().contains("permutation"), "{err}");
    let err = sample_in_order(&w, &[0, 1, 2, 64], &request(2, 1, 0.5)).expect_err("past the table");
    assert!(err.to_string().contains("permutation"), "{err}");
    let err = sample_in_order(&w, &[0, 1], &request(2, 1, 0.5)).expect_err("short order");
    assert!(err.to_string().contains("permutation"), "{err}");
    let err = sample_in_order(&[0.0; 4], &order, &request(2, 1, 0.0)).expect_err("all zero");
    assert!(err.to_string().contains("nothing can be drawn"), "{err}");
    let err = sample_in_order(&[1.0, f32::NAN, 1.0, 1.0], &order, &request(2, 1, 0.5)).expect_err("NaN");
    assert!(err.to_string().contains("index 1"), "{err}");
    let none = sample_in_order(&w, &order, &request(0, 1, 0.5)).expect("M = 0");
    assert!(none.indices.is_empty());
}

#[test]
fn the_stratified_pipeline_is_the_same_on_gpu_and_cpu() {
    let cloud = PointCloud::from_f64(&generate::generate(generate::Scene::City, 30_000, 3)).expect("cloud");
    let config = Config::default().sampler(SamplerKind::Stratified).count(1_500).seed(5);
    assert_eq!(config.uniform_floor, 0.6);
    let cpu = Pipeline::new(&Engine::open(DeviceChoice::Cpu).expect("cpu"), config.clone())
        .expect("pipeline")
        .run(&cloud)
        .expect("run");
    assert_eq!(cpu.sample.indices.len(), 1_500);
    if let Some(ctx) = gpu() {
        let engine = Engine::Gpu(ctx);
        let g = Pipeline::new(&engine, config)
            .expect("pipeline")
            .run(&cloud)
            .expect("run");
        assert_eq!(g.sample.indices, cpu.sample.indices, "the same points on both paths");
    }
    // Along the grid's order the sample covers the surface better than the distinct
    // sampler from the same distribution does.
    let reference = pcresample::eval::Reference::new(cloud.positions()).expect("reference");
    let distinct = Config::default()
        .sampler(SamplerKind::Distinct)
        .uniform_floor(0.5)
        .count(1_500)
        .seed(5);
    let d = Pipeline::new(&Engine::open(DeviceChoice::Cpu).expect("cpu"), distinct)
        .expect("pipeline")
        .run(&cloud)
        .expect("run");
    let h95 = |idx: &[u32]| reference.metrics(idx).expect("metrics").hausdorff95_h;
    let (spread, plain) = (h95(&cpu.sample.indices), h95(&d.sample.indices));
    assert!(
        spread < 0.9 * plain,
        "Hausdorff-95: stratified {spread} h, distinct {plain} h"
    );
}
