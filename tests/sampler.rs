//! The samplers: GPU against the CPU mirror, statistics with fixed seeds, edge cases.

use crate::common::gpu;
use pcresample::generate::SplitMix;
use pcresample::sample::{sample_cpu, sample_gpu, Sample, SampleRequest, SamplerKind};

const ALL: [SamplerKind; 5] = [
    SamplerKind::Iid,
    SamplerKind::Systematic,
    SamplerKind::Distinct,
    SamplerKind::Top,
    SamplerKind::Uniform,
];

fn random_weights(n: usize, seed: u64, zeros: bool) -> Vec<f32> {
    let mut r = SplitMix::new(seed);
    (0..n)
        .map(|_| {
            if zeros && r.below(5) == 0 {
                0.0
            } else {
                (r.unit() * r.unit() * 10.0) as f32
            }
        })
        .collect()
}

/// Counts per point of a sample (0 for points not chosen).
fn counts(s: &Sample, n: usize) -> Vec<u64> {
    let mut c = vec![0u64; n];
    for (&i, &m) in s.indices.iter().zip(&s.multiplicity) {
        c[i as usize] += u64::from(m);
    }
    c
}

#[test]
fn gpu_draws_what_the_cpu_draws() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(100_000, 1, true);
    for kind in ALL {
        for floor in [0.0, 0.2] {
            let req = SampleRequest {
                uniform_floor: floor,
                ..SampleRequest::new(kind, 5_000, 42)
            };
            let g = sample_gpu(&ctx, &w, &req).expect("gpu");
            let c = sample_cpu(&w, &req).expect("cpu");
            assert_eq!(g.draws, c.draws);
            let (cg, cc) = (counts(&g, w.len()), counts(&c, w.len()));
            let differing = cg.iter().zip(&cc).filter(|(a, b)| a != b).count();
            // Only a uniform within f32 rounding of a CDF boundary (or a key within rounding
            // of another) may land differently: the two paths do the same float operations.
            assert!(differing <= 5, "{kind} floor {floor}: {differing} points differ");
            if matches!(kind, SamplerKind::Distinct | SamplerKind::Top | SamplerKind::Uniform) {
                assert_eq!(g.indices.len(), 5_000, "{kind}: M distinct points");
            }
        }
    }
}

#[test]
fn iid_follows_the_distribution() {
    // Chi-square goodness of fit, 50 cells, 49 degrees of freedom: the critical value at
    // p = 1e-4 is 94.6 (scipy.stats.chi2.ppf(1 - 1e-4, 49)). Fixed seeds, so the test is
    // deterministic; a correct sampler fails it for one seed in 10,000.
    let Some(ctx) = gpu() else { return };
    let w: Vec<f32> = (0..50).map(|i| 1.0 / ((i + 1) as f32).powf(1.5)).collect();
    let total: f64 = w.iter().map(|&v| f64::from(v)).sum();
    let m = 200_000usize;
    for seed in [1u64, 2, 3] {
        let s = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Iid, m, seed)).expect("gpu");
        let c = counts(&s, w.len());
        let chi2: f64 = c
            .iter()
            .zip(&w)
            .map(|(&o, &wi)| {
                let e = m as f64 * f64::from(wi) / total;
                (o as f64 - e).powi(2) / e
            })
            .sum();
        assert!(chi2 < 94.6, "seed {seed}: chi2 {chi2:.1} over 49 dof");
        for (k, (&i, &p)) in s.indices.iter().zip(&s.probability).enumerate() {
            let want = f64::from(w[i as usize]) / total;
            assert!((f64::from(p) - want).abs() < 1e-6 * want.max(1e-3), "pi of {i}");
            let rw = 1.0 / (m as f64 * want);
            assert!((f64::from(s.weight[k]) - rw).abs() < 1e-4 * rw, "weight of {i}");
        }
    }
}

#[test]
fn seeds_reproduce_and_differ() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(10_000, 2, false);
    let req = SampleRequest::new(SamplerKind::Iid, 2_000, 7);
    let a = sample_gpu(&ctx, &w, &req).expect("gpu");
    let b = sample_gpu(&ctx, &w, &req).expect("gpu");
    assert_eq!(a, b, "same seed, same draws");
    let c = sample_gpu(&ctx, &w, &SampleRequest { seed: 8, ..req }).expect("gpu");
    assert_ne!(a.indices, c.indices, "another seed, other draws");
}

#[test]
fn systematic_takes_floor_or_ceil() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(1_000, 3, true);
    let total: f64 = w.iter().map(|&v| f64::from(v)).sum();
    for m in [777usize, 5_000] {
        let s = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Systematic, m, 11)).expect("gpu");
        let c = counts(&s, w.len());
        for (i, (&got, &wi)) in c.iter().zip(&w).enumerate() {
            let e = m as f64 * f64::from(wi) / total;
            assert!(
                got == e.floor() as u64 || got == e.ceil() as u64,
                "point {i}: taken {got} times, M pi = {e:.4}"
            );
        }
        assert_eq!(c.iter().sum::<u64>(), m as u64);
    }
}

/// Exact inclusion probabilities of successive sampling of 2 from `w` (without
/// replacement, each draw proportional to the remaining weights).
fn inclusion_two(w: &[f64]) -> Vec<f64> {
    let s: f64 = w.iter().sum();
    (0..w.len())
        .map(|i| {
            let first = w[i] / s;
            let second: f64 = (0..w.len())
                .filter(|&j| j != i)
                .map(|j| w[j] / s * w[i] / (s - w[j]))
                .sum();
            first + second
        })
        .collect()
}

#[test]
fn distinct_follows_without_replacement_theory() {
    // 20,000 seeds on the CPU mirror (the GPU draws the same: checked on 100 of them).
    let Some(ctx) = gpu() else { return };
    let w = [1.0f32, 2.0, 3.0, 4.0, 10.0];
    let theory = inclusion_two(&w.map(f64::from));
    let runs = 20_000u64;
    let mut hits = [0u64; 5];
    for seed in 0..runs {
        let s = sample_cpu(&w, &SampleRequest::new(SamplerKind::Distinct, 2, seed)).expect("cpu");
        assert_eq!(s.indices.len(), 2);
        assert_ne!(s.indices[0], s.indices[1], "no duplicates");
        for &i in &s.indices {
            hits[i as usize] += 1;
        }
        if seed < 100 {
            let g = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Distinct, 2, seed)).expect("gpu");
            assert_eq!(g.indices, s.indices, "seed {seed}: GPU and CPU");
        }
    }
    for i in 0..5 {
        let p = theory[i];
        let sd = (p * (1.0 - p) / runs as f64).sqrt();
        let f = hits[i] as f64 / runs as f64;
        assert!(
            (f - p).abs() < 4.0 * sd,
            "point {i}: frequency {f:.4}, theory {p:.4} (4 sd = {:.4})",
            4.0 * sd
        );
    }
}

#[test]
fn distinct_prefixes_are_nested_and_top_is_sorted() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(20_000, 4, true);
    let big = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Distinct, 2_000, 5)).expect("gpu");
    let small = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Distinct, 200, 5)).expect("gpu");
    assert_eq!(&big.indices[..200], &small.indices[..], "progressive order");
    assert!(
        big.indices.iter().all(|&i| w[i as usize] > 0.0),
        "zero weights never chosen"
    );
    let top = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Top, 100, 0)).expect("gpu");
    let mut sorted: Vec<u32> = (0..w.len() as u32).collect();
    sorted.sort_by(|&a, &b| w[b as usize].total_cmp(&w[a as usize]).then(a.cmp(&b)));
    assert_eq!(top.indices, &sorted[..100]);
}

#[test]
fn two_to_the_25_equal_weights_keep_both_ends() {
    // 2^25 equal weights, 2^20 draws: the first and the last 1% of the indices must get
    // their share within 4 standard deviations; a single f32 running sum could not.
    let Some(ctx) = gpu() else { return };
    let n = 1usize << 25;
    let w = vec![1.0f32; n];
    let m = 1usize << 20;
    for seed in [99u64, 100, 101] {
        let s = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Iid, m, seed)).expect("gpu");
        let edge = n / 100;
        let p = edge as f64 / n as f64;
        let sd = (m as f64 * p * (1.0 - p)).sqrt();
        let (mut first, mut last) = (0u64, 0u64);
        for (&i, &k) in s.indices.iter().zip(&s.multiplicity) {
            if (i as usize) < edge {
                first += u64::from(k);
            }
            if i as usize >= n - edge {
                last += u64::from(k);
            }
        }
        let e = m as f64 * p;
        eprintln!("seed {seed}: first {first} last {last} expected {e:.0} +- {sd:.0}");
        assert!(
            (first as f64 - e).abs() < 4.0 * sd,
            "first 1%: {first}, expected {e:.0} +- {sd:.0}"
        );
        assert!(
            (last as f64 - e).abs() < 4.0 * sd,
            "last 1%: {last}, expected {e:.0} +- {sd:.0}"
        );
    }
}

#[test]
fn edge_cases() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(1_000, 6, true);
    for kind in ALL {
        let s = sample_gpu(&ctx, &w, &SampleRequest::new(kind, 0, 1)).expect("M = 0");
        assert!(s.indices.is_empty(), "{kind}: M = 0");
    }
    let all = sample_gpu(
        &ctx,
        &vec![1.0; 777],
        &SampleRequest::new(SamplerKind::Distinct, 777, 1),
    )
    .expect("M = N");
    let mut got = all.indices.clone();
    got.sort_unstable();
    assert_eq!(got, (0..777).collect::<Vec<u32>>());
    let mut one = vec![0.0f32; 500];
    one[123] = 2.5;
    let iid = sample_gpu(&ctx, &one, &SampleRequest::new(SamplerKind::Iid, 1_000, 1)).expect("one point");
    assert_eq!(
        (iid.indices.as_slice(), iid.multiplicity.as_slice()),
        (&[123u32][..], &[1000u32][..])
    );
    let d1 = sample_gpu(&ctx, &one, &SampleRequest::new(SamplerKind::Distinct, 1, 1)).expect("one point");
    assert_eq!(d1.indices, vec![123]);
    let err = sample_gpu(&ctx, &one, &SampleRequest::new(SamplerKind::Distinct, 2, 1))
        .unwrap_err()
        .to_string();
    assert!(err.contains("only 1 point"), "{err}");
    let err = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Distinct, 1_001, 1))
        .unwrap_err()
        .to_string();
    assert!(err.contains("at most N = 1000"), "{err}");
    let iid = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Iid, 50_000, 3)).expect("zeros");
    assert!(
        iid.indices.iter().all(|&i| w[i as usize] > 0.0),
        "zero weights never drawn"
    );
    for bad in [f32::NAN, -1.0, f32::INFINITY] {
        let mut b = w.clone();
        b[321] = bad;
        for s in [
            sample_gpu(&ctx, &b, &SampleRequest::new(SamplerKind::Iid, 10, 1)),
            sample_cpu(&b, &SampleRequest::new(SamplerKind::Iid, 10, 1)),
        ] {
            let e = s.unwrap_err().to_string();
            assert!(e.contains("index 321"), "{bad}: {e}");
        }
    }
}
