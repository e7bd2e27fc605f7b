//! Filters of h(A) itself: the ideal low-pass (Chebyshev probes against the exact dense
//! eigendecomposition), probe row norms of polynomials, the symmetrised graph, and the
//! spectral norm of the coordinates on the GPU.

use crate::common::{gpu, shared_data};
use pcresample::filter::chebyshev::IdealLowPass;
use pcresample::filter::exact::Spectrum;
use pcresample::filter::{self, ops, probes, Operator, Polynomial};
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::{Graph, GraphConfig, PointCloud};

fn bunny() -> PointCloud {
    let pts = pcresample::io::read_points(&shared_data("bun_zipper_res3.ply")).expect("bunny");
    PointCloud::from_f64(&pts).expect("finite")
}

/// Mean of |a_i - b_i| / b_i.
fn mean_rel(a: &[f32], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (f64::from(x) - y).abs() / y)
        .sum::<f64>()
        / b.len() as f64
}

fn max_rel32(a: &[f32], b: &[f32]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| f64::from((x - y).abs()) / f64::from(y.abs().max(1e-12)))
        .fold(0.0, f64::max)
}

#[test]
fn ideal_low_pass_estimates_the_exact_leverage_scores_on_the_bunny() {
    if crate::common::no_shared_data() {
        return;
    }
    let cloud = bunny();
    let config = GraphConfig::default();
    let sym = cpu::build_graph(&cloud, &config).expect("graph").symmetrised();
    let ctx = gpu();
    let gpu_sym = ctx.as_ref().map(|c| {
        build_graph_gpu(c, &cloud, &config)
            .expect("gpu graph")
            .symmetrised()
            .expect("symmetrised")
    });
    let spectrum = Spectrum::new(&sym).expect("dense");
    for band in [50u32, 200] {
        let (exact, cutoff) = spectrum.leverage_scores(band as usize);
        let total: f64 = exact.iter().sum();
        assert!((total - f64::from(band)).abs() < 1e-6, "leverage scores sum to b");
        let f = IdealLowPass::new(band);
        let (est, info) = probes::leverage_scores_cpu(&sym, &f);
        let err = mean_rel(&est, &exact);
        eprintln!(
            "b = {band}: CPU probe estimate mean relative error {err:.4} (order {}, {} probes), \
             cutoff {:.4} vs exact {cutoff:.4}, count {:.1}",
            f.order, f.probes, info.cutoff, info.count
        );
        assert!(err <= 0.15, "b = {band}: mean relative error {err}");
        if let Some(g) = &gpu_sym {
            let (buf, ginfo) = probes::leverage_scores_on_gpu(g, &f).expect("gpu leverage");
            let got = ops::to_input_order(g, &buf).expect("read");
            let gerr = mean_rel(&got, &exact);
            let mirror = max_rel32(&got, &est);
            eprintln!(
                "b = {band}: GPU mean relative error {gerr:.4}, max relative difference to the CPU mirror {mirror:.2e}"
            );
            assert!(gerr <= 0.15, "b = {band}: GPU mean relative error {gerr}");
            assert!(mirror < 1e-4, "b = {band}: GPU vs CPU mirror {mirror}");
            assert!((ginfo.cutoff - info.cutoff).abs() < 1e-4, "same cutoff");
        }
    }
}

/// Dense h(A) row norms from the CPU mirror applied to every unit vector (small N).
fn dense_row_norms(g: &Graph, p: &Polynomial) -> Vec<f64> {
    let n = g.len();
    let mut norms = vec![0f64; n];
    for j in 0..n {
        let mut e = vec![0f32; n];
        e[j] = 1.0;
        // Column j of h(A); summing squares by row over all columns gives the row norms.
        let col = ops::polynomial_of_cpu(g, p.operator.code(), p.coefficients(), &e);
        for (s, v) in norms.iter_mut().zip(col) {
            *s += f64::from(v) * f64::from(v);
        }
    }
    norms
}

#[test]
fn polynomial_row_norms_are_exact_for_two_taps_and_estimated_beyond() {
    if crate::common::no_shared_data() {
        return;
    }
    let pts = pcresample::io::read_points(&shared_data("bun_zipper_res4.ply")).expect("bunny");
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let config = GraphConfig::default();
    let g = cpu::build_graph(&cloud, &config).expect("graph");
    let ctx = gpu();
    let gg = ctx
        .as_ref()
        .map(|c| build_graph_gpu(c, &cloud, &config).expect("gpu graph"));
    for op in [
        Operator::Weights,
        Operator::Transition,
        Operator::Normalized,
        Operator::Laplacian,
    ] {
        for taps in [&[0.7f32][..], &[0.5, -0.5], &[1.0, -0.5, 0.25, -0.125]] {
            let p = Polynomial::new(taps, op).expect("taps");
            let want = dense_row_norms(&g, &p);
            let got = probes::polynomial_row_norms_cpu(&g, &p, 128, 7);
            let err = mean_rel(&got, &want);
            let bound = if taps.len() <= 2 { 1e-5 } else { 0.15 };
            eprintln!("{op} {taps:?}: CPU row norms mean relative error {err:.2e}");
            assert!(err <= bound, "{op} {taps:?}: {err}");
            if let Some(gg) = &gg {
                let buf = probes::polynomial_row_norms_on_gpu(gg, &p, 128, 7).expect("gpu row norms");
                let on_gpu = ops::to_input_order(gg, &buf).expect("read");
                let diff = max_rel32(&on_gpu, &got);
                assert!(diff < 1e-4, "{op} {taps:?}: GPU vs CPU mirror {diff}");
            }
        }
    }
}

#[test]
fn the_symmetrised_graph_keeps_every_edge_both_ways() {
    if crate::common::no_shared_data() {
        return;
    }
    let cloud = bunny();
    let config = GraphConfig::default();
    let g = cpu::build_graph(&cloud, &config).expect("graph");
    assert!(!g.is_symmetric(), "a kNN graph of a scan is directed");
    let s = g.symmetrised();
    assert!(s.is_symmetric());
    assert!(s.edge_count() > g.edge_count() && s.edge_count() <= 2 * g.edge_count());
    for i in 0..g.len() {
        let row = s.row(i);
        assert!(
            g.row(i).neighbors.iter().all(|j| row.neighbors.contains(j)),
            "row {i} lost an edge"
        );
        let d: f32 = row.weights.iter().sum();
        assert!((d - s.degrees[i]).abs() <= 1e-5 * d, "degree of row {i}");
    }
    assert_eq!(s.symmetrised(), s, "symmetrising twice changes nothing");
    let Some(ctx) = gpu() else { return };
    let gg = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
    let back = gg.symmetrised().expect("symmetrised").read().expect("read");
    let want = gg.read().expect("read").symmetrised();
    assert_eq!(back.offsets, want.offsets);
    assert_eq!(back.neighbors, want.neighbors);
    assert_eq!(back.weights, want.weights);
}

#[test]
fn spectral_norm_on_the_gpu_matches_the_cpu() {
    let Some(ctx) = gpu() else { return };
    for (scene, n) in [
        (pcresample::generate::Scene::City, 100_000),
        (pcresample::generate::Scene::Sphere, 3_000),
    ] {
        let cloud = PointCloud::from_f64(&pcresample::generate::generate(scene, n, 5)).expect("finite");
        let g = build_graph_gpu(&ctx, &cloud, &GraphConfig::default()).expect("graph");
        let want = filter::signals::spectral_norm(cloud.positions());
        let got = filter::gpu::spectral_norm_on_gpu(&g).expect("gpu norm");
        assert!((got - want).abs() <= 1e-5 * want, "{scene:?}: {got} vs {want}");
    }
}

#[test]
fn ideal_low_pass_and_variant_polynomials_parse_and_score_on_both_paths() {
    if crate::common::no_shared_data() {
        return;
    }
    let f: filter::Filter = "ideal-low-pass:40,30,16,3".parse().expect("parse");
    assert_eq!(f.to_string(), "ideal-low-pass:40,30,16,3");
    assert!("ideal-low-pass:0".parse::<filter::Filter>().is_err());
    assert!("ideal-low-pass:10,0".parse::<filter::Filter>().is_err());
    let v: filter::Filter = "polynomial-rv:1,-0.5,0.25@normalized#32".parse().expect("parse");
    assert_eq!(v.to_string(), "polynomial-rv:1,-0.5,0.25@normalized#32");
    let cloud = bunny();
    let config = GraphConfig::default();
    let g = cpu::build_graph(&cloud, &config).expect("graph");
    for f in [f, v] {
        let on_cpu = filter::cpu::scores(cloud.positions(), &g, f);
        assert!(on_cpu.iter().all(|s| s.is_finite() && *s > 0.0), "{f}: positive scores");
        if let Some(ctx) = gpu() {
            let gg = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
            let on_gpu = filter::gpu::scores(&gg, f).expect("gpu scores");
            let d = max_rel32(&on_gpu, &on_cpu);
            eprintln!("{f}: GPU vs CPU max relative difference {d:.2e}");
            assert!(d < 1e-4, "{f}: GPU vs CPU {d}");
        }
    }
}

#[test]
fn ideal_low_pass_with_an_attribute_agrees_on_both_paths() {
    if crate::common::no_shared_data() {
        return;
    }
    use pcresample::filter::{Attribute, Filter, Signals};
    let cloud = bunny();
    let config = GraphConfig::default();
    let g = cpu::build_graph(&cloud, &config).expect("graph");
    // A texture: a smooth ramp along y plus a step.
    let tex: Vec<f32> = cloud
        .positions()
        .iter()
        .map(|p| 10.0 * p[1] + if p[0] > 0.0 { 0.05 } else { 0.0 })
        .collect();
    let f = Filter::IdealLowPass(IdealLowPass {
        probes: 32,
        ..IdealLowPass::new(60)
    });
    let signals = |w: f32| Signals {
        attributes: vec![Attribute {
            values: &tex,
            weight: w,
        }],
        c: None,
    };
    let plain = filter::cpu::scores(cloud.positions(), &g, f);
    let zero = filter::cpu::scores_with(cloud.positions(), &g, f, &signals(0.0)).expect("cpu");
    assert!(max_rel32(&zero, &plain) < 1e-6, "weight 0 leaves the scores");
    let with = filter::cpu::scores_with(cloud.positions(), &g, f, &signals(2.0)).expect("cpu");
    assert!(max_rel32(&with, &plain) > 1e-2, "the attribute changes the scores");
    assert!(
        with.iter().zip(&plain).all(|(a, b)| a >= b),
        "an attribute only adds energy"
    );
    let Some(ctx) = gpu() else { return };
    let gg = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
    let on_gpu = filter::gpu::scores_with(&gg, f, &signals(2.0)).expect("gpu");
    let diff = max_rel32(&on_gpu, &with);
    eprintln!("ideal low-pass with an attribute: GPU vs CPU {diff:.2e}");
    assert!(diff < 1e-4, "GPU vs CPU {diff}");
}

#[test]
fn ideal_low_pass_and_row_norms_stay_finite_on_degenerate_clouds() {
    use pcresample::filter::Filter;
    let filters: [Filter; 3] = [
        "ideal-low-pass:2,20,8".parse().expect("parse"),
        "ideal-low-pass:500".parse().expect("parse"),
        "polynomial-rv:1,-0.5,0.25@normalized#8".parse().expect("parse"),
    ];
    let clouds: Vec<Vec<[f64; 3]>> = vec![
        vec![[1.0, 2.0, 3.0]],
        vec![[0.5, 0.5, 0.5]; 6],
        (0..40).map(|i| [f64::from(i % 4), f64::from(i / 4), 0.0]).collect(),
    ];
    for pts in &clouds {
        let cloud = PointCloud::from_f64(pts).expect("finite");
        let config = GraphConfig::default();
        let g = cpu::build_graph(&cloud, &config).expect("graph");
        for f in filters {
            let s = filter::cpu::scores(cloud.positions(), &g, f);
            assert!(
                s.iter().all(|v| v.is_finite() && *v >= 0.0),
                "{f} on {} points: {s:?}",
                pts.len()
            );
            let pi = filter::distribution(&s);
            assert!((pi.iter().map(|&p| f64::from(p)).sum::<f64>() - 1.0).abs() < 1e-5);
            if let Some(ctx) = gpu() {
                let gg = build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
                let on_gpu = filter::gpu::scores(&gg, f).expect("gpu scores");
                assert!(
                    max_rel32(&on_gpu, &s) < 1e-4,
                    "{f} on {} points: GPU {on_gpu:?} vs CPU {s:?}",
                    pts.len()
                );
            }
        }
    }
}
