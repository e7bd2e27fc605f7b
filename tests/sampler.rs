//! The samplers: GPU against the CPU mirror, statistics with fixed seeds, edge cases.

use crate::common::gpu;
use pcresample::generate::SplitMix;
use pcresample::sample::cpu::build_cdf;
use pcresample::sample::gpu::cdf_levels_gpu_chunked;
use pcresample::sample::select::cpu::{select_smallest, select_threshold};
use pcresample::sample::select::select_smallest_gpu;
use pcresample::sample::{
    sample_cpu, sample_gpu, sample_gpu_with, GpuSampleOptions, Sample, SampleRequest, SamplerKind,
};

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

/// A sampler under test: the CPU mirror or the GPU path.
type Draw<'a> = &'a dyn Fn(&[f32], &SampleRequest) -> Result<Sample, String>;

/// Runs `check` on the CPU mirror, then on the GPU (`gpu()` fails loudly without an adapter;
/// PCRESAMPLE_ALLOW_NO_GPU=1 skips only the GPU half).
fn on_cpu_then_gpu(check: impl Fn(&str, Draw<'_>)) {
    check("cpu", &|w, r| sample_cpu(w, r).map_err(|e| e.to_string()));
    if let Some(ctx) = gpu() {
        check("gpu", &|w, r| sample_gpu(&ctx, w, r).map_err(|e| e.to_string()));
    }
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
            // The same points in the same order, probabilities and design weights: the two
            // paths do the same correctly rounded float operations (+, -, *, comparisons)
            // and the keys are integer arithmetic.
            assert_eq!(g, c, "{kind} floor {floor}: GPU and CPU samples differ");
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
    let w: Vec<f32> = (0..50).map(|i| 1.0 / ((i + 1) as f32).powf(1.5)).collect();
    let total: f64 = w.iter().map(|&v| f64::from(v)).sum();
    let m = 200_000usize;
    on_cpu_then_gpu(|path, draw| {
        for seed in [1u64, 2, 3] {
            let s = draw(&w, &SampleRequest::new(SamplerKind::Iid, m, seed)).expect(path);
            let c = counts(&s, w.len());
            let chi2: f64 = c
                .iter()
                .zip(&w)
                .map(|(&o, &wi)| {
                    let e = m as f64 * f64::from(wi) / total;
                    (o as f64 - e).powi(2) / e
                })
                .sum();
            assert!(chi2 < 94.6, "{path} seed {seed}: chi2 {chi2:.1} over 49 dof");
            for (k, (&i, &p)) in s.indices.iter().zip(&s.probability).enumerate() {
                let want = f64::from(w[i as usize]) / total;
                assert!((f64::from(p) - want).abs() < 1e-6 * want.max(1e-3), "{path}: pi of {i}");
                let rw = 1.0 / (m as f64 * want);
                assert!((f64::from(s.weight[k]) - rw).abs() < 1e-4 * rw, "{path}: weight of {i}");
            }
        }
    });
}

#[test]
fn seeds_reproduce_and_differ() {
    let w = random_weights(10_000, 2, false);
    let req = SampleRequest::new(SamplerKind::Iid, 2_000, 7);
    on_cpu_then_gpu(|path, draw| {
        let a = draw(&w, &req).expect(path);
        assert_eq!(Ok(a.clone()), draw(&w, &req), "{path}: same seed, same draws");
        let c = draw(&w, &SampleRequest { seed: 8, ..req }).expect(path);
        assert_ne!(a.indices, c.indices, "{path}: another seed, other draws");
    });
}

#[test]
fn systematic_takes_floor_or_ceil() {
    let w = random_weights(1_000, 3, true);
    let total: f64 = w.iter().map(|&v| f64::from(v)).sum();
    on_cpu_then_gpu(|path, draw| {
        for m in [777usize, 5_000] {
            let s = draw(&w, &SampleRequest::new(SamplerKind::Systematic, m, 11)).expect(path);
            let c = counts(&s, w.len());
            for (i, (&got, &wi)) in c.iter().zip(&w).enumerate() {
                let e = m as f64 * f64::from(wi) / total;
                assert!(
                    got == e.floor() as u64 || got == e.ceil() as u64,
                    "{path} point {i}: taken {got} times, M pi = {e:.4}"
                );
            }
            assert_eq!(c.iter().sum::<u64>(), m as u64, "{path}");
        }
    });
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
    // 20,000 seeds on the CPU mirror (the GPU draws the same: checked on 100 of them, when
    // an adapter opens).
    let w = [1.0f32, 2.0, 3.0, 4.0, 10.0];
    let theory = inclusion_two(&w.map(f64::from));
    let runs = 20_000u64;
    let mut hits = [0u64; 5];
    let mut first = Vec::new();
    for seed in 0..runs {
        let s = sample_cpu(&w, &SampleRequest::new(SamplerKind::Distinct, 2, seed)).expect("cpu");
        assert_eq!(s.indices.len(), 2);
        assert_ne!(s.indices[0], s.indices[1], "no duplicates");
        for &i in &s.indices {
            hits[i as usize] += 1;
        }
        if seed < 100 {
            first.push(s.indices);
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
    let Some(ctx) = gpu() else { return };
    for (seed, cpu) in (0u64..).zip(&first) {
        let g = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Distinct, 2, seed)).expect("gpu");
        assert_eq!(&g.indices, cpu, "seed {seed}: GPU and CPU");
    }
}

#[test]
fn distinct_prefixes_are_nested_and_top_is_sorted() {
    let w = random_weights(20_000, 4, true);
    let mut sorted: Vec<u32> = (0..w.len() as u32).collect();
    sorted.sort_by(|&a, &b| w[b as usize].total_cmp(&w[a as usize]).then(a.cmp(&b)));
    on_cpu_then_gpu(|path, draw| {
        let big = draw(&w, &SampleRequest::new(SamplerKind::Distinct, 2_000, 5)).expect(path);
        let small = draw(&w, &SampleRequest::new(SamplerKind::Distinct, 200, 5)).expect(path);
        assert_eq!(&big.indices[..200], &small.indices[..], "{path}: progressive order");
        assert!(
            big.indices.iter().all(|&i| w[i as usize] > 0.0),
            "{path}: zero weights never chosen"
        );
        let top = draw(&w, &SampleRequest::new(SamplerKind::Top, 100, 0)).expect(path);
        assert_eq!(top.indices, &sorted[..100], "{path}");
    });
}

/// Draws of the weights' indices `lo..hi` in a sample.
fn draws_in(s: &Sample, lo: usize, hi: usize) -> u64 {
    s.indices
        .iter()
        .zip(&s.multiplicity)
        .filter(|(&i, _)| (lo..hi).contains(&(i as usize)))
        .map(|(_, &k)| u64::from(k))
        .sum()
}

#[test]
fn small_weights_behind_a_huge_one_keep_their_share() {
    // One weight of 2^26, then 2^22 weights of 1: a single f32 running sum stays near 2^26,
    // whose spacing is 8, so every unit weight would add nothing and the last ones would
    // never be drawn. The first and the last 1% of the small weights must each get their
    // share of 2^20 draws within 4 standard deviations (the CI-sized twin of the 2^25
    // test below).
    let Some(ctx) = gpu() else { return };
    let small = 1usize << 22;
    let mut w = vec![1.0f32; small + 1];
    w[0] = (1u32 << 26) as f32;
    let m = 1usize << 20;
    let total = (1u64 << 26) as f64 + small as f64;
    for (path, seed) in [("gpu", 7u64), ("gpu", 8), ("cpu", 7)] {
        let req = SampleRequest::new(SamplerKind::Iid, m, seed);
        let s = if path == "gpu" {
            sample_gpu(&ctx, &w, &req)
        } else {
            sample_cpu(&w, &req)
        }
        .expect(path);
        let edge = small / 100;
        let p = edge as f64 / total;
        let (e, sd) = (m as f64 * p, (m as f64 * p * (1.0 - p)).sqrt());
        let first = draws_in(&s, 1, 1 + edge);
        let last = draws_in(&s, small + 1 - edge, small + 1);
        eprintln!("{path} seed {seed}: first {first} last {last} expected {e:.0} +- {sd:.0}");
        assert!(
            (first as f64 - e).abs() < 4.0 * sd,
            "{path} first 1%: {first}, expected {e:.0} +- {sd:.0}"
        );
        assert!(
            (last as f64 - e).abs() < 4.0 * sd,
            "{path} last 1%: {last}, expected {e:.0} +- {sd:.0}"
        );
    }
}

#[test]
#[ignore = "2^25 weights: a quarter of a minute on lavapipe; the test above is its CI-sized twin"]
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
        let (first, last) = (draws_in(&s, 0, edge), draws_in(&s, n - edge, n));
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
    let w = random_weights(1_000, 6, true);
    let mut one = vec![0.0f32; 500];
    one[123] = 2.5;
    on_cpu_then_gpu(|path, draw| {
        for kind in ALL {
            let s = draw(&w, &SampleRequest::new(kind, 0, 1)).expect(path);
            assert!(s.indices.is_empty(), "{path} {kind}: M = 0");
        }
        let all = draw(&[1.0; 777], &SampleRequest::new(SamplerKind::Distinct, 777, 1)).expect(path);
        let mut got = all.indices.clone();
        got.sort_unstable();
        assert_eq!(got, (0..777).collect::<Vec<u32>>(), "{path}: M = N");
        let iid = draw(&one, &SampleRequest::new(SamplerKind::Iid, 1_000, 1)).expect(path);
        assert_eq!(
            (iid.indices.as_slice(), iid.multiplicity.as_slice()),
            (&[123u32][..], &[1000u32][..]),
            "{path}: one point"
        );
        let d1 = draw(&one, &SampleRequest::new(SamplerKind::Distinct, 1, 1)).expect(path);
        assert_eq!(d1.indices, vec![123], "{path}");
        let err = draw(&one, &SampleRequest::new(SamplerKind::Distinct, 2, 1)).unwrap_err();
        assert!(err.contains("only 1 point"), "{path}: {err}");
        let err = draw(&w, &SampleRequest::new(SamplerKind::Distinct, 1_001, 1)).unwrap_err();
        assert!(err.contains("at most N = 1000"), "{path}: {err}");
        let iid = draw(&w, &SampleRequest::new(SamplerKind::Iid, 50_000, 3)).expect(path);
        assert!(
            iid.indices.iter().all(|&i| w[i as usize] > 0.0),
            "{path}: zero weights never drawn"
        );
        for bad in [f32::NAN, -1.0, f32::INFINITY] {
            let mut b = w.clone();
            b[321] = bad;
            for kind in ALL {
                let e = draw(&b, &SampleRequest::new(kind, 10, 1)).unwrap_err();
                assert!(e.contains("index 321"), "{path} {kind} {bad}: {e}");
            }
        }
        // Sums past f32's range: inside one tile, and only across tiles (level 1); uniform
        // draws without the weights but checks them alike.
        for huge in [vec![3e38f32; 2], vec![1e35f32; 5_000]] {
            for kind in ALL {
                let e = draw(&huge, &SampleRequest::new(kind, 1, 1)).unwrap_err();
                assert!(e.contains("overflows f32"), "{path} {kind}: {e}");
            }
        }
    });
}

/// Chunks of three tiles (6,144 points): 20,000 points span four chunks, the last partial.
const SMALL_CHUNKS: GpuSampleOptions = GpuSampleOptions {
    chunk_points: Some(3 * 2048),
    full_sort: false,
};

#[test]
fn chunked_cdf_is_the_unchunked_cdf() {
    let Some(ctx) = gpu() else { return };
    for n in [2_048usize, 6_145, 20_000] {
        let w = random_weights(n, 9, true);
        let chunked = cdf_levels_gpu_chunked(&ctx, &w, Some(3 * 2048)).expect("chunked");
        let cpu = build_cdf(&w);
        assert_eq!(chunked.len(), cpu.len(), "n = {n}: levels");
        for (l, (a, b)) in chunked.iter().zip(&cpu).enumerate() {
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "n = {n}: level {l} bit for bit");
        }
    }
}

#[test]
fn chunked_sampling_is_unchunked_sampling() {
    // Chunking changes no arithmetic: every sampler gives exactly the unchunked result, which
    // is exactly the CPU mirror's.
    let Some(ctx) = gpu() else { return };
    let w = random_weights(20_000, 10, true);
    for kind in ALL {
        for floor in [0.0, 0.2] {
            let req = SampleRequest {
                uniform_floor: floor,
                ..SampleRequest::new(kind, 3_000, 17)
            };
            let chunked = sample_gpu_with(&ctx, &w, &req, &SMALL_CHUNKS).expect("chunked");
            let whole = sample_gpu(&ctx, &w, &req).expect("whole");
            assert_eq!(chunked, whole, "{kind} floor {floor}: chunked = unchunked");
            let c = sample_cpu(&w, &req).expect("cpu");
            assert_eq!(chunked, c, "{kind} floor {floor}: chunked GPU and CPU samples differ");
        }
    }
    let mut bad = w.clone();
    bad[19_001] = f32::NAN;
    let e = sample_gpu_with(&ctx, &bad, &SampleRequest::new(SamplerKind::Iid, 10, 1), &SMALL_CHUNKS)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("index 19001"),
        "bad weight in the last chunk named by its global index: {e}"
    );
}

/// Keys with many ties (a few distinct values), or spread over all 32 bits.
fn test_keys(n: usize, seed: u64, distinct_values: u64) -> Vec<u32> {
    let mut r = SplitMix::new(seed);
    (0..n)
        .map(|_| {
            if distinct_values == 0 {
                (r.next_u64() >> 32) as u32
            } else {
                0x3f00_0000 + r.below(distinct_values) as u32 * 0x0101
            }
        })
        .collect()
}

#[test]
fn radix_select_cpu_mirror_is_a_stable_sort_prefix() {
    for (n, values) in [(1usize, 0u64), (1_000, 0), (5_000, 3), (4_097, 1), (10_000, 600)] {
        let keys = test_keys(n, n as u64, values);
        let mut oracle: Vec<u32> = (0..n as u32).collect();
        oracle.sort_by_key(|&i| keys[i as usize]);
        for m in [1, n / 3 + 1, n / 2, n] {
            let m = m.clamp(1, n);
            let (t, rank) = select_threshold(&keys, m);
            assert_eq!(t, keys[oracle[m - 1] as usize], "n {n} m {m}: threshold");
            let below = keys.iter().filter(|&&k| k < t).count();
            assert_eq!(below + rank, m - 1, "n {n} m {m}: rank among equal keys");
            assert_eq!(select_smallest(&keys, m), &oracle[..m], "n {n} m {m}");
        }
    }
}

#[test]
fn radix_select_gpu_matches_cpu() {
    let Some(ctx) = gpu() else { return };
    for (n, values) in [
        (1usize, 0u64),
        (777, 0),
        (20_000, 0),
        (20_000, 2),
        (9_000, 1),
        (30_001, 1_000),
    ] {
        let keys = test_keys(n, 100 + n as u64, values);
        for m in [1, 17, n / 20 + 1, n - 1, n] {
            let m = m.clamp(1, n);
            let want = select_smallest(&keys, m);
            for chunk in [None, Some(2 * 2048)] {
                let got = select_smallest_gpu(&ctx, &keys, m, chunk).expect("gpu select");
                let first = got.iter().zip(&want).position(|(a, b)| a != b);
                assert!(
                    got.len() == want.len() && first.is_none(),
                    "n {n} ({values} values) m {m} chunk {chunk:?}: {} of {} indices, first difference at {first:?}",
                    got.len(),
                    want.len()
                );
            }
        }
    }
}

#[test]
fn radix_select_equals_the_full_sort() {
    let Some(ctx) = gpu() else { return };
    let w = random_weights(50_000, 12, true);
    let sort = GpuSampleOptions {
        full_sort: true,
        ..Default::default()
    };
    for kind in [SamplerKind::Distinct, SamplerKind::Top, SamplerKind::Uniform] {
        for m in [1usize, 2_500, 39_000] {
            let req = SampleRequest::new(kind, m, 3);
            let a = sample_gpu(&ctx, &w, &req).expect("select");
            let b = sample_gpu_with(&ctx, &w, &req, &sort).expect("full sort");
            assert!(a == b, "{kind} m {m}: select and full sort differ");
        }
    }
    // All scores equal: the threshold ties every key, and the index order decides.
    let flat = vec![0.5f32; 10_000];
    let top = sample_gpu(&ctx, &flat, &SampleRequest::new(SamplerKind::Top, 1_234, 0)).expect("top");
    assert!(top.indices == (0..1_234).collect::<Vec<u32>>(), "flat top: index order");
}

#[test]
fn past_one_binding() {
    // 2^25 + 3,000 weights: 128 MiB + 12 KB of f32, more than lavapipe binds at once, so the
    // weights, level 0 of the CDF and the keys take two chunks on it.
    let Some(ctx) = gpu() else { return };
    let n = (1usize << 25) + 3_000;
    let mut w = vec![1.0f32; n];
    for (i, v) in w.iter_mut().enumerate().skip(n - 3_000) {
        *v = 1_000.0 + (i % 7) as f32;
    }
    let iid = SampleRequest::new(SamplerKind::Iid, 1 << 16, 5);
    let g = sample_gpu(&ctx, &w, &iid).expect("iid past one binding");
    let c = sample_cpu(&w, &iid).expect("cpu");
    assert_eq!(g, c, "iid past one binding: GPU and CPU samples differ");
    let cg = counts(&g, n);
    // The last 3,000 points hold 3e6 / (2^25 + 3e6) = 8.2% of the mass.
    let tail: u64 = cg[n - 3_000..].iter().sum();
    let p = 3_000.0 * 1_003.0 / (3_000.0 * 1_003.0 + (n - 3_000) as f64);
    let (e, sd) = (65_536.0 * p, (65_536.0 * p * (1.0 - p)).sqrt());
    assert!(
        (tail as f64 - e).abs() < 4.0 * sd,
        "tail draws {tail}, expected {e:.0} +- {sd:.0}"
    );
    let top = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Top, 3_500, 0)).expect("top");
    let mut want: Vec<u32> = (n as u32 - 3_000..n as u32).collect();
    want.sort_by(|&a, &b| w[b as usize].total_cmp(&w[a as usize]).then(a.cmp(&b)));
    want.extend(0..500);
    assert!(top.indices == want, "top crosses the chunk boundary");
    let d = SampleRequest::new(SamplerKind::Distinct, 20_000, 6);
    let (gd, cd) = (
        sample_gpu(&ctx, &w, &d).expect("distinct"),
        sample_cpu(&w, &d).expect("cpu"),
    );
    assert!(gd.indices == cd.indices, "distinct past one binding");
}

#[test]
fn general_scan_matches_cpu_on_both_paths() {
    use pcresample::gpu::scan::cpu as prefix_sum;
    use pcresample::gpu::scan::ScanOptions;
    use pcresample::gpu::stages::{scan_f32, scan_u32};
    let Some(ctx) = gpu() else { return };
    if ctx.info.name.contains("llvmpipe") {
        assert!(
            ctx.has_subgroups(),
            "lavapipe offers subgroups: the fast path must be built"
        );
    }
    let mut r = SplitMix::new(21);
    for n in [1usize, 255, 2_048, 2_049, 20_000, 4_200_000] {
        let u: Vec<u32> = (0..n).map(|_| (r.next_u64() >> 36) as u32 | 0x8000_0000).collect();
        let f: Vec<f32> = (0..n).map(|_| r.unit() as f32).collect();
        for inclusive in [false, true] {
            let want_u = prefix_sum::scan_u32(&u, inclusive);
            let want_f = prefix_sum::scan_f32(&f, inclusive);
            let exact: Vec<f64> = {
                let mut acc = 0f64;
                f.iter()
                    .map(|&v| {
                        let before = acc;
                        acc += f64::from(v);
                        if inclusive {
                            acc
                        } else {
                            before
                        }
                    })
                    .collect()
            };
            for (k, (&a, &b)) in want_f.iter().zip(&exact).enumerate() {
                assert!(
                    (f64::from(a) - b).abs() <= 1e-5 * b.max(1.0),
                    "mirror vs f64 at {k}: {a} vs {b}"
                );
            }
            for portable in [true, false] {
                for chunk in [None, Some(3 * 2048)] {
                    if n > 100_000 && chunk.is_some() {
                        continue;
                    }
                    let opts = ScanOptions {
                        inclusive,
                        portable,
                        chunk_elements: chunk,
                    };
                    let what = format!("n {n} inclusive {inclusive} portable {portable} chunk {chunk:?}");
                    let gu = scan_u32(&ctx, &u, &opts).expect("gpu u32");
                    assert!(
                        gu == want_u,
                        "{what}: u32 differs at {:?}",
                        gu.iter().zip(&want_u).position(|(a, b)| a != b)
                    );
                    let gf = scan_f32(&ctx, &f, &opts).expect("gpu f32");
                    assert_eq!(gf.len(), n, "{what}");
                    if portable {
                        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert!(bits(&gf) == bits(&want_f), "{what}: f32 not bit for bit");
                    } else {
                        for (k, (&a, &b)) in gf.iter().zip(&want_f).enumerate() {
                            let tol = 2e-6 * f64::from(b.abs()).max(1.0);
                            assert!(
                                (f64::from(a) - f64::from(b)).abs() <= tol,
                                "{what}: f32 at {k}: {a} vs {b}"
                            );
                        }
                    }
                }
            }
        }
    }
}

/// Tile-local scans by definition (u32, wrapping): every TILE of `data` scanned on its own,
/// each next level over the tile totals of the one below, up to one tile.
fn naive_hierarchy(data: &[u32], inclusive: bool) -> Vec<Vec<u32>> {
    let mut levels = Vec::new();
    let mut input = data.to_vec();
    loop {
        let mut level = Vec::with_capacity(input.len());
        let mut totals = Vec::new();
        for tile in input.chunks(2048) {
            let mut acc = 0u32;
            for &v in tile {
                let before = acc;
                acc = acc.wrapping_add(v);
                level.push(if inclusive { acc } else { before });
            }
            totals.push(acc);
        }
        let single = input.len() <= 2048;
        levels.push(level);
        if single {
            return levels;
        }
        input = totals;
    }
}

#[test]
fn hierarchical_scan_matches_cpu() {
    // The general scan's hierarchical mode (what the CDF uses): u32 exactly as the tile-local
    // scans by definition, f32 bit for bit as the CPU mirror, inclusive and exclusive, chunked
    // or not; 4.2M elements take three levels.
    use pcresample::gpu::scan::cpu as prefix_sum;
    use pcresample::gpu::scan::ScanOptions;
    use pcresample::gpu::stages::{hierarchical_scan_f32, hierarchical_scan_u32};
    let Some(ctx) = gpu() else { return };
    let mut r = SplitMix::new(23);
    for (n, levels) in [(1usize, 1usize), (2_048, 1), (2_049, 2), (20_000, 2), (4_200_000, 3)] {
        let u: Vec<u32> = (0..n).map(|_| (r.next_u64() >> 36) as u32 | 0x8000_0000).collect();
        let f: Vec<f32> = (0..n).map(|_| r.unit() as f32).collect();
        for inclusive in [false, true] {
            let want_u = naive_hierarchy(&u, inclusive);
            assert_eq!(want_u.len(), levels, "n {n}: levels");
            assert!(
                prefix_sum::hierarchical_scan_u32(&u, inclusive) == want_u,
                "n {n} inclusive {inclusive}: u32 mirror"
            );
            let want_f = prefix_sum::hierarchical_scan_f32(&f, inclusive);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for chunk in [None, Some(3 * 2048), Some(256 * 2048)] {
                if n > 100_000 && chunk == Some(3 * 2048) {
                    continue;
                }
                let what = format!("n {n} inclusive {inclusive} chunk {chunk:?}");
                let opts = ScanOptions {
                    inclusive,
                    portable: true,
                    chunk_elements: chunk,
                };
                let gu = hierarchical_scan_u32(&ctx, &u, &opts).expect("gpu u32");
                assert_eq!(gu.len(), levels, "{what}: u32 levels");
                for (l, (a, b)) in gu.iter().zip(&want_u).enumerate() {
                    assert!(
                        a == b,
                        "{what}: u32 level {l} differs at {:?}",
                        a.iter().zip(b).position(|(x, y)| x != y)
                    );
                }
                let gf = hierarchical_scan_f32(&ctx, &f, &opts).expect("gpu f32");
                assert_eq!(gf.len(), levels, "{what}: f32 levels");
                for (l, (a, b)) in gf.iter().zip(&want_f).enumerate() {
                    assert!(bits(a) == bits(b), "{what}: f32 level {l} not bit for bit");
                }
            }
        }
    }
}

#[test]
#[ignore = "10^8 weights: about 3 GB and a minute on lavapipe; run with --release -- --ignored"]
fn hundred_million_weights() {
    // 10^8 weights (400 MB of f32, three chunks on lavapipe): the first and the last 1% of the
    // indices get their share of iid draws within 4 standard deviations, and distinct
    // sampling matches the CPU path.
    let Some(ctx) = gpu() else { return };
    let n = 100_000_000usize;
    let w = vec![1.0f32; n];
    let m = 1usize << 20;
    let s = sample_gpu(&ctx, &w, &SampleRequest::new(SamplerKind::Iid, m, 3)).expect("iid");
    let c = counts(&s, n);
    let edge = n / 100;
    let (e, sd) = (m as f64 * 0.01, (m as f64 * 0.01 * 0.99).sqrt());
    for (what, got) in [
        ("first", c[..edge].iter().sum::<u64>()),
        ("last", c[n - edge..].iter().sum()),
    ] {
        assert!(
            (got as f64 - e).abs() < 4.0 * sd,
            "{what} 1%: {got}, expected {e:.0} +- {sd:.0}"
        );
    }
    let d = SampleRequest::new(SamplerKind::Distinct, 100_000, 4);
    let (gd, cd) = (
        sample_gpu(&ctx, &w, &d).expect("distinct"),
        sample_cpu(&w, &d).expect("cpu"),
    );
    assert!(gd.indices == cd.indices, "distinct over 10^8 weights");
}

#[test]
fn a_uniform_floor_lets_distinct_take_zero_weight_points() {
    // Half the weights are zero: without a floor a distinct sample holds at most the other
    // half; with a floor every point has a positive weight, so M up to N works.
    let w: Vec<f32> = (0..1000)
        .map(|i| if i % 2 == 0 { 0.0 } else { 1.0 + i as f32 })
        .collect();
    let plain = SampleRequest::new(SamplerKind::Distinct, 800, 5);
    assert!(sample_cpu(&w, &plain).is_err(), "800 of 500 positive points");
    let floored = SampleRequest {
        uniform_floor: 0.1,
        ..plain
    };
    let s = sample_cpu(&w, &floored).expect("cpu with a floor");
    assert_eq!(s.indices.len(), 800);
    assert!(
        s.indices.iter().any(|&i| i % 2 == 0),
        "zero-weight points are drawn through the floor"
    );
    let Some(ctx) = gpu() else { return };
    assert!(sample_gpu(&ctx, &w, &plain).is_err());
    let g = sample_gpu(&ctx, &w, &floored).expect("gpu with a floor");
    assert_eq!(g.indices, s.indices, "GPU and CPU draw the same points");
}

/// Weights over a wide range (2^-140 .. 2^40, subnormals included), ties and zeros.
fn wide_weights(n: usize, seed: u64) -> Vec<f32> {
    let mut r = SplitMix::new(seed);
    (0..n)
        .map(|i| match i % 10 {
            0 => 0.0,
            1 => 1.5,
            2 => f32::from_bits(1 + r.below(0x7f_ffff) as u32),
            _ => (2f64.powf(r.unit() * 180.0 - 140.0)) as f32,
        })
        .collect()
}

#[test]
fn key_samplers_rank_identically_on_gpu_and_cpu() {
    // The keys are integer arithmetic on both sides (sample.wgsl `log2_neg_ln`,
    // `log2_weight`), so the rank order (not only the set) is the same bit for bit, also at
    // M = N where every near-tie of two keys shows.
    let Some(ctx) = gpu() else { return };
    let sets = [
        ("random", random_weights(100_000, 3, true)),
        ("wide", wide_weights(100_000, 4)),
        ("equal", vec![0.25f32; 30_000]),
    ];
    let mut report = Vec::new();
    for (name, w) in &sets {
        let positive = w.iter().filter(|&&v| v > 0.0).count();
        for kind in [SamplerKind::Distinct, SamplerKind::Top, SamplerKind::Uniform] {
            for floor in [0.0, 0.2] {
                for m in [5_000, positive] {
                    let req = SampleRequest {
                        uniform_floor: floor,
                        ..SampleRequest::new(kind, m, 42)
                    };
                    let g = sample_gpu(&ctx, w, &req).expect("gpu");
                    let c = sample_cpu(w, &req).expect("cpu");
                    let differing = g.indices.iter().zip(&c.indices).filter(|(a, b)| a != b).count();
                    if differing > 0 || g.indices.len() != c.indices.len() {
                        report.push(format!(
                            "{name} {kind} floor {floor} m {m}: {differing} positions differ"
                        ));
                    }
                }
            }
        }
    }
    assert!(
        report.is_empty(),
        "GPU and CPU rank orders differ:\n{}",
        report.join("\n")
    );
}

/// Mean and standard error of the mean.
fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[test]
fn design_weights_estimate_n_and_totals() {
    // Horvitz–Thompson over 400 seeds: Σ weight estimates N and Σ weight x estimates Σ x for
    // distinct (Rosén's inclusion probabilities, also for a prefix and with a floor),
    // uniform (N / M) and iid (1 / (M π) per draw, times the multiplicity). The paper's
    // 1 / (M π) for distinct, the former weight, is far off (tested too).
    let n = 20_000;
    let mut r = SplitMix::new(8);
    let w: Vec<f32> = (0..n).map(|_| (0.01 + 10.0 * r.unit() * r.unit()) as f32).collect();
    let x: Vec<f64> = (0..n).map(|i| 1.0 + (i % 37) as f64).collect();
    let total_x: f64 = x.iter().sum();
    let cases = [
        (SamplerKind::Distinct, 0.0, None),
        (SamplerKind::Distinct, 0.0, Some(1_000)),
        (SamplerKind::Distinct, 0.3, None),
        (SamplerKind::Uniform, 0.0, None),
        (SamplerKind::Iid, 0.0, None),
    ];
    for (kind, floor, prefix) in cases {
        let (mut sum_w, mut sum_wx, mut old) = (Vec::new(), Vec::new(), Vec::new());
        for seed in 0..400 {
            let req = SampleRequest {
                uniform_floor: floor,
                ..SampleRequest::new(kind, 4_000, seed)
            };
            let full = sample_cpu(&w, &req).expect("sample");
            let s = prefix.map_or(full.clone(), |m| full.prefix(m));
            let m = s.indices.len() as f64;
            let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
            for k in 0..s.indices.len() {
                let (i, wt) = (
                    s.indices[k] as usize,
                    f64::from(s.weight[k]) * f64::from(s.multiplicity[k]),
                );
                a += wt;
                b += wt * x[i];
                c += 1.0 / (m * f64::from(s.probability[k]));
            }
            sum_w.push(a);
            sum_wx.push(b);
            old.push(c);
        }
        let what = format!("{kind} floor {floor} prefix {prefix:?}");
        let (mw, se_w) = mean_se(&sum_w);
        let (mx, se_x) = mean_se(&sum_wx);
        // The standard errors are small enough for the test to mean something.
        assert!(
            se_w < 0.01 * n as f64 && se_x < 0.01 * total_x,
            "{what}: se {se_w}, {se_x}"
        );
        let n = n as f64;
        assert!(
            (mw - n).abs() <= 4.0 * se_w + 1e-9 * n,
            "{what}: mean Σ w = {mw}, N = {n}, se {se_w}"
        );
        assert!(
            (mx - total_x).abs() <= 4.0 * se_x + 1e-9 * total_x,
            "{what}: mean Σ w x = {mx}, Σ x = {total_x}, se {se_x}"
        );
        if kind == SamplerKind::Distinct && prefix.is_none() {
            // At a sampling fraction of 20%, 1 / (M π) overestimates N (Σ π_i / (M p_i)).
            let (mo, se_o) = mean_se(&old);
            assert!(
                (mo - n).abs() > 10.0 * se_o,
                "{what}: 1 / (M π) would not be biased: {mo}"
            );
        }
    }
}

#[test]
fn top_and_scores_write_no_weight() {
    let w = random_weights(1_000, 2, false);
    let names = |s: &Sample| -> Vec<String> { s.columns(&w).into_iter().map(|c| c.name).collect() };
    let top = sample_cpu(&w, &SampleRequest::new(SamplerKind::Top, 100, 0)).expect("top");
    assert!(top.weight.is_empty(), "top is a score rank: no design weight");
    assert_eq!(names(&top), ["score", "multiplicity", "index"]);
    assert_eq!(names(&Sample::every_point(&w)), ["score", "multiplicity", "index"]);
    let d = sample_cpu(&w, &SampleRequest::new(SamplerKind::Distinct, 100, 0)).expect("distinct");
    assert_eq!(names(&d), ["score", "weight", "multiplicity", "index"]);
    // A prefix has its own, larger weights: each point is less likely in a smaller sample.
    let p = d.prefix(10);
    assert!(p.weight.iter().zip(&d.weight).all(|(a, b)| a > b), "prefix weights");
}
