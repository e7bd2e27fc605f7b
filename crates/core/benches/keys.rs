//! Criterion benchmark of each kNN row's last step: keeping the k = 30 smallest of 30, 60,
//! 80 and 256 search keys, sorted, as the search does (AVX2 sorting networks where the CPU
//! has them) against linear-time selection and `sort_unstable` alone. The keys have the
//! search's form: squared distance bits << 32 | a unique index.
//!
//! `cargo bench -p pcresample-core --features bench --bench keys`

use criterion::{criterion_main, BenchmarkId, Criterion, Throughput};
use pcresample_core::graph::cpu::keys::{keep_smallest_sorted, select_and_sort};

/// `sets` sets of `n` keys: random squared distances of points in a unit box, unique
/// indices.
fn key_sets(n: usize, sets: usize) -> Vec<Vec<u64>> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    #[allow(clippy::cast_precision_loss, reason = "random bits to a float")]
    let mut unit = move || (next() >> 40) as f32 / (1u64 << 24) as f32;
    (0..sets)
        .map(|set| {
            (0..n)
                .map(|i| {
                    let d2 = unit() * unit() + unit() * unit() + unit() * unit();
                    (u64::from(d2.to_bits()) << 32) | ((set * n + i) as u64 & 0xffff_ffff)
                })
                .collect()
        })
        .collect()
}

fn keys(c: &mut Criterion) {
    const K: usize = 30;
    const SETS: usize = 1000;
    let mut group = c.benchmark_group("knn_keys_k30");
    for n in [30, 60, 80, 256] {
        let sets = key_sets(n, SETS);
        group.throughput(Throughput::Elements(SETS as u64));
        let mut work = Vec::with_capacity(n);
        for (name, keep) in [
            ("networks", keep_smallest_sorted as fn(&mut Vec<u64>, usize)),
            ("select_and_sort", select_and_sort),
        ] {
            group.bench_with_input(BenchmarkId::new(name, n), &sets, |b, sets| {
                b.iter(|| {
                    let mut last = 0;
                    for set in sets {
                        work.clear();
                        work.extend_from_slice(set);
                        keep(&mut work, K);
                        last ^= work[K - 1];
                    }
                    last
                })
            });
        }
    }
    group.finish();
}

#[allow(missing_docs, reason = "criterion generates the function")]
mod group {
    criterion::criterion_group!(benches, super::keys);
}
criterion_main!(group::benches);
