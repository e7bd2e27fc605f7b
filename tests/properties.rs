//! Properties of the graph: determinism, invariance under rigid motion and scale, and the
//! rejection of non-finite input.

use crate::common::gpu;
use pcresample::generate::{generate, Scene};
use pcresample::graph::cpu;
use pcresample::graph::gpu::build_graph_gpu;
use pcresample::{Error, GraphConfig, GraphKind, PointCloud};

#[test]
fn two_runs_give_bit_identical_graphs() {
    let Some(ctx) = gpu() else { return };
    let cloud = PointCloud::from_f64(&generate(Scene::City, 20_000, 3)).expect("finite");
    for config in [
        GraphConfig::default(),
        GraphConfig {
            kind: GraphKind::radius(1.0),
            ..Default::default()
        },
    ] {
        let a = build_graph_gpu(&ctx, &cloud, &config)
            .expect("gpu")
            .read()
            .expect("read");
        let b = build_graph_gpu(&ctx, &cloud, &config)
            .expect("gpu")
            .read()
            .expect("read");
        let bits = |g: &pcresample::Graph| {
            (
                g.weights.iter().map(|w| w.to_bits()).collect::<Vec<_>>(),
                g.degrees.iter().map(|w| w.to_bits()).collect::<Vec<_>>(),
            )
        };
        assert_eq!(a.neighbors, b.neighbors, "{}", config.kind);
        assert_eq!(bits(&a), bits(&b), "{}", config.kind);
        assert_eq!(a.sigma.to_bits(), b.sigma.to_bits());
    }
}

fn transform(points: &[[f64; 3]], scale: f64, angle: f64, shift: [f64; 3]) -> Vec<[f64; 3]> {
    let (s, c) = angle.sin_cos();
    points
        .iter()
        .map(|p| {
            let (x, y, z) = (p[0] * scale, p[1] * scale, p[2] * scale);
            // Rotation about the axis (1, 1, 1) / sqrt(3) would mix all axes; two plane
            // rotations do it more simply.
            let (x, y) = (c * x - s * y, s * x + c * y);
            let (y, z) = (c * y - s * z, s * y + c * z);
            [x + shift[0], y + shift[1], z + shift[2]]
        })
        .collect()
}

#[test]
fn shift_rotation_and_scale_leave_the_graph_unchanged() {
    let Some(ctx) = gpu() else { return };
    let base = generate(Scene::Sphere, 5_000, 4);
    let config = GraphConfig::default();
    let reference = build_graph_gpu(&ctx, &PointCloud::from_f64(&base).expect("finite"), &config)
        .expect("gpu")
        .read()
        .expect("read");
    for (scale, angle, shift) in [
        (1.0, 0.0, [5e5, -3e6, 250.0]),
        (1.0, 0.7, [0.0; 3]),
        (37.5, 0.0, [0.0; 3]),
        (0.01, 1.9, [1e4, 1e4, 1e4]),
    ] {
        let moved = PointCloud::from_f64(&transform(&base, scale, angle, shift)).expect("finite");
        for g in [
            build_graph_gpu(&ctx, &moved, &config)
                .expect("gpu")
                .read()
                .expect("read"),
            cpu::build_graph(&moved, &config).expect("cpu"),
        ] {
            let mut differing = 0;
            for i in 0..g.len() {
                let (a, b) = (g.row(i), reference.row(i));
                let mut sa = a.neighbors.to_vec();
                let mut sb = b.neighbors.to_vec();
                sa.sort_unstable();
                sb.sort_unstable();
                if sa != sb {
                    differing += 1;
                    continue;
                }
                for (t, &j) in a.neighbors.iter().enumerate() {
                    let u = b.neighbors.iter().position(|&x| x == j).expect("same set");
                    assert!(
                        (a.weights[t] - b.weights[u]).abs() <= 1e-4 * b.weights[u] + 1e-6,
                        "weight of edge ({i}, {j})"
                    );
                }
            }
            // Rounding can swap near-equal k-th neighbours; it must stay rare.
            assert!(
                differing <= g.len() / 500,
                "scale {scale} angle {angle}: {differing} rows differ"
            );
            assert!(
                (g.sigma / reference.sigma - scale as f32).abs() <= 1e-4 * scale as f32,
                "sigma scales with the cloud"
            );
        }
    }
}

#[test]
fn non_finite_coordinates_are_rejected() {
    let mut pts = generate(Scene::Cube, 100, 1);
    pts[17][1] = f64::NAN;
    pts[40][2] = f64::INFINITY;
    match PointCloud::from_f64(&pts) {
        Err(Error::NonFinite { count, first }) => {
            assert_eq!((count, first), (2, 17));
            let msg = PointCloud::from_f64(&pts).unwrap_err().to_string();
            assert!(msg.contains('2') && msg.contains("17"), "{msg}");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

#[test]
fn far_from_origin_coordinates_keep_their_precision() {
    // LiDAR in UTM metres: 1 cm spacing at 6e5 m. Recentring keeps the spacing resolvable.
    let pts: Vec<[f64; 3]> = (0..1000)
        .map(|i| [636_000.0 + 0.01 * f64::from(i), 849_000.0, 410.0])
        .collect();
    let cloud = PointCloud::from_f64(&pts).expect("finite");
    let g = cpu::build_graph(
        &cloud,
        &GraphConfig {
            kind: GraphKind::knn(2),
            ..Default::default()
        },
    )
    .expect("cpu");
    let row = g.row(500);
    let mut n = row.neighbors.to_vec();
    n.sort_unstable();
    assert_eq!(n, vec![499, 501]);
    assert!(
        (row.dist2[0].sqrt() - 0.01).abs() < 1e-5,
        "spacing {}",
        row.dist2[0].sqrt()
    );
}

#[test]
fn underflowed_rows_are_counted_alike_on_both_paths() {
    // sigma far below the spacing: every weight of every row underflows to 0.
    let pts = pcresample::generate::generate(pcresample::generate::Scene::Sphere, 2_000, 9);
    let cloud = pcresample::PointCloud::from_f64(&pts).expect("finite");
    for (sigma, want_all) in [(pcresample::Sigma::Fixed(1e-7), true), (pcresample::Sigma::Auto, false)] {
        let config = pcresample::GraphConfig {
            sigma,
            ..Default::default()
        };
        let g = pcresample::graph::cpu::build_graph(&cloud, &config).expect("graph");
        let rows = g.underflowed_rows();
        assert_eq!(
            rows == g.len(),
            want_all,
            "{sigma:?}: {rows} of {} rows underflowed",
            g.len()
        );
        if !want_all {
            assert_eq!(rows, 0);
        }
        if let Some(ctx) = crate::common::gpu() {
            let gg = pcresample::graph::gpu::build_graph_gpu(&ctx, &cloud, &config).expect("gpu graph");
            assert_eq!(gg.underflowed_rows().expect("read"), rows, "{sigma:?}: GPU count");
        }
    }
}
