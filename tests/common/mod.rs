//! Shared helpers: the GPU context (opened once per test binary), seeded data, graph
//! comparison with the tie rule.

use pcresample::graph::Graph;
use pcresample::GpuContext;
use std::sync::{Arc, OnceLock};

/// The test GPU. Fails loudly without an adapter, unless PCRESAMPLE_ALLOW_NO_GPU=1 was
/// set by hand (then the caller skips).
pub(crate) fn gpu() -> Option<Arc<GpuContext>> {
    static CTX: OnceLock<Result<Arc<GpuContext>, String>> = OnceLock::new();
    match CTX.get_or_init(|| GpuContext::new_headless().map_err(|e| e.to_string())) {
        Ok(ctx) => Some(ctx.clone()),
        Err(e) => {
            if std::env::var("PCRESAMPLE_ALLOW_NO_GPU").as_deref() == Ok("1") {
                eprintln!("SKIPPED (PCRESAMPLE_ALLOW_NO_GPU=1): {e}");
                None
            } else {
                panic!(
                    "GPU tests need an adapter: {e}\n\
                     On Debian/Ubuntu install lavapipe with `apt-get install mesa-vulkan-drivers`; \
                     set PCRESAMPLE_ALLOW_NO_GPU=1 only to skip these tests by hand."
                );
            }
        }
    }
}

/// True (after one line on stderr saying so) when ../shared/data, the real scans, is absent:
/// the calling test then returns early, so a clone of the repository alone tests its own
/// fixtures. CI sets PCRESAMPLE_SHARED_DATA=required, and there a missing folder fails.
pub(crate) fn no_shared_data() -> bool {
    static ABSENT: OnceLock<bool> = OnceLock::new();
    *ABSENT.get_or_init(|| {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data");
        // PCRESAMPLE_SHARED_DATA=absent plays a clone without the folder (to check the skips).
        let absent =
            !dir.join("README.md").is_file() || std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() == Ok("absent");
        if absent {
            assert!(
                std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() != Ok("required"),
                "{} is absent and PCRESAMPLE_SHARED_DATA=required: the tests on real scans must run here",
                dir.display()
            );
            // Straight to stderr: the test harness captures only print!/eprint!.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED: {} is absent, so the tests that read the real scans return early \
                 (place the data folder beside the repository to run them)",
                dir.display()
            );
        }
        absent
    })
}

/// Path of a file in ../shared/data (a test must call [`no_shared_data`] first: with
/// PCRESAMPLE_SHARED_DATA=absent, a test that does not fails here).
pub(crate) fn shared_data(name: &str) -> std::path::PathBuf {
    assert!(
        std::env::var("PCRESAMPLE_SHARED_DATA").as_deref() != Ok("absent"),
        "{name}: this test reads ../shared/data without returning on `no_shared_data()` first"
    );
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/data")
        .join(name)
}

/// Checks that `got` equals `want` (the oracle): identical rows except where a distance
/// ties the row's last kept distance within float rounding; weights, degrees and sigma
/// within `rel` relative. Returns the number of rows that differed by such a tie.
pub(crate) fn assert_same_graph(got: &Graph, want: &Graph, rel: f32, what: &str) -> usize {
    assert_eq!(got.len(), want.len(), "{what}: row count");
    let mut tie_rows = 0;
    for i in 0..want.len() {
        let (g, w) = (got.row(i), want.row(i));
        assert_eq!(g.neighbors.len(), w.neighbors.len(), "{what}: degree of row {i}");
        if g.neighbors != w.neighbors {
            let mut gs: Vec<u32> = g.neighbors.to_vec();
            let mut ws: Vec<u32> = w.neighbors.to_vec();
            gs.sort_unstable();
            ws.sort_unstable();
            if gs != ws {
                // Allowed only at the boundary: both sides' extra members lie at the last distance.
                let last = w.dist2.last().copied().unwrap_or(0.0);
                let tol = last * 1e-5 + 1e-12;
                for (t, &j) in g.neighbors.iter().enumerate() {
                    if !ws.contains(&j) {
                        assert!(
                            (g.dist2[t] - last).abs() <= tol,
                            "{what}: row {i} has {j} at d2 {} (oracle's last {last})",
                            g.dist2[t]
                        );
                    }
                }
                tie_rows += 1;
            }
        }
        for t in 0..w.neighbors.len() {
            let (a, b) = (g.dist2[t], w.dist2[t]);
            assert!((a - b).abs() <= rel * b.abs() + 1e-12, "{what}: row {i} d2 {a} vs {b}");
        }
    }
    let close = |a: f32, b: f32| (a - b).abs() <= rel * a.abs().max(b.abs()) + 1e-30;
    // A weight exp(-x) carries the f32 error of its exponent x = d2 / sigma^2: compare
    // exponents, to `rel` relative (and 1e-6 absolute for x near 0).
    let inv_s2 = 1.0 / (want.sigma as f64 * want.sigma as f64);
    let close_weight = |a: f32, b: f32, d2: f32| {
        let x = d2 as f64 * inv_s2;
        ((a as f64).ln() - (b as f64).ln()).abs() <= rel as f64 * x.max(0.1) || (a - b).abs() <= 1e-30
    };
    assert!(
        close(got.sigma, want.sigma),
        "{what}: sigma {} vs {}",
        got.sigma,
        want.sigma
    );
    for i in 0..want.len() {
        let (g, w) = (got.row(i), want.row(i));
        if g.neighbors == w.neighbors {
            for t in 0..w.weights.len() {
                assert!(
                    close_weight(g.weights[t], w.weights[t], w.dist2[t]),
                    "{what}: row {i} weight {} vs {} (d2 {})",
                    g.weights[t],
                    w.weights[t],
                    w.dist2[t]
                );
            }
            let x_max = w.dist2.iter().fold(0.1f64, |m, &d| m.max(d as f64 * inv_s2)) as f32;
            let (a, b) = (got.degrees[i], want.degrees[i]);
            assert!(
                (a - b).abs() <= rel * x_max * a.max(b) + 1e-30,
                "{what}: degree {i}: {a} vs {b}"
            );
        }
    }
    tie_rows
}

/// Rounds coordinates onto a 1/1024 grid (exact f32 distances: ties are real ties).
pub(crate) fn on_grid(points: Vec<[f64; 3]>) -> Vec<[f64; 3]> {
    points
        .into_iter()
        .map(|p| p.map(|c| (c * 1024.0).round() / 1024.0))
        .collect()
}

/// One run of the pipeline with `config` on `engine`.
pub(crate) fn run_pipeline(
    engine: &pcresample::Engine,
    config: pcresample::Config,
    cloud: &pcresample::PointCloud,
) -> pcresample::Output {
    pcresample::Pipeline::new(engine, config)
        .expect("pipeline")
        .run(cloud)
        .expect("run")
}
