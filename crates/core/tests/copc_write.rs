//! The COPC writer and the node-by-node reader: the hierarchy lists every node with its
//! points, the file reads back whole and by depth, an independent decoder (the `las` crate)
//! reads it, LAS scales are kept, and `CopcFile` reads each node on its own.

#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_precision_loss,
    reason = "test arithmetic on small, known values"
)]

use pcresample_core::generate::{generate, Scene};
use pcresample_core::io::copc_write::{quantisation, snap, write, CopcWritten};
use pcresample_core::io::las::Quantisation;
use pcresample_core::io::{read, scan, Column, CopcFile, Format, Progress, ReadOptions, ScalarType, Table};
use pcresample_core::lod::{build, Lod, LodConfig};
use std::path::Path;

fn column<T: Copy>(name: &str, ty: ScalarType, values: &[T], bytes: impl Fn(T) -> Vec<u8>) -> Column {
    Column {
        name: name.to_owned(),
        ty,
        data: values.iter().flat_map(|&v| bytes(v)).collect(),
    }
}

/// A cloud with LAS fields, an 8-bit colour and a column of its own.
fn table(n: usize) -> Table {
    let xyz: Vec<[f64; 3]> = generate(Scene::Cube, n, 7)
        .into_iter()
        .map(|p| [1000.0 + 10.0 * p[0], 2000.0 + 10.0 * p[1], 10.0 * p[2]])
        .collect();
    let k: Vec<u32> = (0..n as u32).collect();
    let u8s = |f: fn(u32) -> u8| k.iter().map(|&i| f(i)).collect::<Vec<u8>>();
    Table {
        xyz,
        columns: vec![
            column("intensity", ScalarType::U16, &k, |i| {
                ((i * 7) as u16).to_le_bytes().to_vec()
            }),
            column("return_number", ScalarType::U8, &u8s(|i| (i % 3 + 1) as u8), |v| {
                vec![v]
            }),
            column("number_of_returns", ScalarType::U8, &u8s(|_| 3), |v| vec![v]),
            column("classification", ScalarType::U8, &u8s(|i| (i % 20) as u8), |v| vec![v]),
            column("scan_angle_rank", ScalarType::I8, &u8s(|i| (i % 90) as u8), |v| vec![v]),
            column("gps_time", ScalarType::F64, &k, |i| {
                (f64::from(i) * 0.5).to_le_bytes().to_vec()
            }),
            column("red", ScalarType::U8, &u8s(|i| (i % 256) as u8), |v| vec![v]),
            column("green", ScalarType::U8, &u8s(|i| (i / 3 % 256) as u8), |v| vec![v]),
            column("blue", ScalarType::U8, &u8s(|_| 255), |v| vec![v]),
            column("curvature", ScalarType::F32, &k, |i| {
                (i as f32 * 0.25).to_le_bytes().to_vec()
            }),
            column("score", ScalarType::F32, &k, |_| 9f32.to_le_bytes().to_vec()),
        ],
        format: Format::Ply,
        skipped: 0,
    }
}

struct Written {
    path: std::path::PathBuf,
    table: Table,
    lod: Lod,
    q: Quantisation,
    scores: Vec<f32>,
    out: CopcWritten,
}

fn write_one(n: usize, name: &str) -> Written {
    let mut table = table(n);
    let q = quantisation(Path::new(name), &table.xyz, None).unwrap();
    snap(&mut table.xyz, &q);
    let scores: Vec<f32> = table.xyz.iter().map(|p| (p[0] - 1000.0).abs() as f32).collect();
    let config = LodConfig {
        node_points: 700,
        ..LodConfig::default()
    };
    let lod = build(&table.xyz, &scores, q.scale[0], &config, &Progress::default()).unwrap();
    let path = std::env::temp_dir().join(format!("pcresample-copc-{}-{name}", std::process::id()));
    let added = [column("score", ScalarType::F32, &scores, |v| v.to_le_bytes().to_vec())];
    let out = write(
        &path,
        &table,
        &lod,
        &q,
        &added,
        Some(b"LOCAL_CS[\"test\"]\0"),
        &Progress::default(),
    )
    .unwrap();
    Written {
        path,
        table,
        lod,
        q,
        scores,
        out,
    }
}

#[test]
fn the_hierarchy_lists_every_node_with_its_points_and_the_file_reads_back_whole() {
    let w = write_one(6_000, "whole.copc.laz");
    assert_eq!(w.out.point_format, 7, "colour");
    assert_eq!(w.out.extra_fields, ["curvature", "input_score", "score"]);
    let nodes = scan::copc_nodes(&w.path, &ReadOptions::default()).unwrap();
    assert_eq!(nodes.len(), w.lod.nodes.len());
    for (got, want) in nodes.iter().zip(&w.lod.nodes) {
        assert_eq!((got.level as u32, got.xyz.map(|c| c as u32)), (want.level, want.xyz));
        assert_eq!(got.points as usize, want.points.len());
    }
    // The whole file, by our reader, as a multiset of records.
    let back = read(&w.path, &ReadOptions::default()).unwrap();
    assert_eq!(back.len(), w.table.len());
    let key = |t: &Table, i: usize, q: &Quantisation| {
        let ints = [0, 1, 2].map(|a| ((t.xyz[i][a] - q.offset[a]) / q.scale[a]).round() as i64);
        let get = |n: &str| t.column(n).map(|c| c.get(i).to_bits());
        (
            ints,
            get("intensity"),
            get("classification"),
            get("gps_time"),
            get("curvature"),
        )
    };
    let mut want: Vec<_> = (0..w.table.len()).map(|i| key(&w.table, i, &w.q)).collect();
    let mut got: Vec<_> = (0..back.len()).map(|i| key(&back, i, &w.q)).collect();
    want.sort_unstable();
    got.sort_unstable();
    assert_eq!(got, want);
    // Fields moved to their LAS 1.4 places: 8-bit colour to 16 bits, the angle rank to steps.
    let gps = back.column("gps_time").unwrap();
    for i in 0..back.len() {
        let src = (gps.get(i) / 0.5) as usize;
        assert_eq!(back.column("red").unwrap().get(i), (src % 256) as f64 * 257.0);
        assert_eq!(
            back.column("scan_angle").unwrap().get(i),
            ((src % 90) as f64 / 0.006).round()
        );
        assert_eq!(back.column("return_number").unwrap().get(i), (src % 3 + 1) as f64);
        assert_eq!(back.column("input_score").unwrap().get(i), 9.0);
        assert_eq!(back.column("score").unwrap().get(i), f64::from(w.scores[src]));
    }
    std::fs::remove_file(&w.path).unwrap();
}

#[test]
fn reading_to_a_depth_gives_the_nodes_down_to_it() {
    let w = write_one(6_000, "depth.copc.laz");
    for depth in 0..=w.lod.depth() {
        let options = ReadOptions {
            max_depth: Some(depth),
            ..ReadOptions::default()
        };
        let back = read(&w.path, &options).unwrap();
        let want: usize = w
            .lod
            .nodes
            .iter()
            .filter(|n| n.level <= depth)
            .map(|n| n.points.len())
            .sum();
        assert_eq!(back.len(), want, "depth {depth}");
    }
    std::fs::remove_file(&w.path).unwrap();
}

#[test]
fn an_independent_decoder_reads_the_header_and_every_point() {
    let w = write_one(3_000, "las-crate.copc.laz");
    let mut reader = las::Reader::from_path(&w.path).unwrap();
    let header = reader.header().clone();
    assert_eq!(header.number_of_points(), 3_000);
    assert_eq!((header.version().major, header.version().minor), (1, 4));
    assert_eq!(header.point_format().to_u8().unwrap(), 7);
    assert!(header.vlrs().iter().any(|v| v.user_id == "copc" && v.record_id == 1));
    let points: Vec<las::Point> = reader.points().collect::<std::result::Result<_, _>>().unwrap();
    assert_eq!(points.len(), 3_000);
    let b = header.bounds();
    assert!(points
        .iter()
        .all(|p| p.x >= b.min.x && p.x <= b.max.x && p.z >= b.min.z && p.z <= b.max.z));
    std::fs::remove_file(&w.path).unwrap();
}

#[test]
fn a_las_scale_is_kept_and_a_cloud_without_one_gets_ten_million_steps() {
    let xyz = [[0.0, 0.0, 0.0], [100.0, 5.0, 1.0]];
    let q = quantisation(Path::new("x.copc.laz"), &xyz, None).unwrap();
    assert_eq!(q.scale, [1e-5; 3]);
    assert_eq!(q.offset, [0.0; 3]);
    let own = quantisation(Path::new("x.copc.laz"), &xyz, Some(([0.01; 3], [1.0; 3]))).unwrap();
    assert_eq!((own.scale, own.offset, own.widened), ([0.01; 3], [1.0; 3], false));
}

#[test]
fn every_node_reads_back_its_points_and_together_they_are_the_file() {
    let dir = std::env::temp_dir().join(format!("pcresample-copc-file-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("city.copc.laz");
    let mut table = pcresample_core::io::Table {
        xyz: pcresample_core::generate::generate(pcresample_core::generate::Scene::City, 20_000, 2),
        columns: Vec::new(),
        format: pcresample_core::io::Format::Ply,
        skipped: 0,
    };
    let q = pcresample_core::io::copc_write::quantisation(&path, &table.xyz, None).unwrap();
    pcresample_core::io::copc_write::snap(&mut table.xyz, &q);
    let scores = vec![1.0; table.len()];
    let config = pcresample_core::lod::LodConfig {
        node_points: 3_000,
        ..Default::default()
    };
    let lod = pcresample_core::lod::build(&table.xyz, &scores, q.scale[0], &config, &Default::default()).unwrap();
    pcresample_core::io::copc_write::write(&path, &table, &lod, &q, &[], None, &Default::default()).unwrap();

    let file = CopcFile::open(&path).unwrap();
    assert_eq!(file.nodes(), scan::copc_nodes(&path, &ReadOptions::default()).unwrap());
    assert_eq!(file.points(), 20_000);
    let (lo, hi) = file.bounds();
    for a in 0..3 {
        let (l, h) = table
            .xyz
            .iter()
            .fold((f64::MAX, f64::MIN), |(l, h), p| (l.min(p[a]), h.max(p[a])));
        assert!((lo[a] - l).abs() < 1e-9 && (hi[a] - h).abs() < 1e-9, "axis {a}");
    }
    let mut all: Vec<[u64; 3]> = Vec::new();
    for (node, want) in file.nodes().iter().zip(&lod.nodes) {
        let t = file.read_node(node).unwrap();
        let mut got: Vec<[u64; 3]> = t.xyz.iter().map(|p| p.map(f64::to_bits)).collect();
        let mut own: Vec<[u64; 3]> = want
            .points
            .iter()
            .map(|&i| table.xyz[i as usize].map(f64::to_bits))
            .collect();
        got.sort_unstable();
        own.sort_unstable();
        assert_eq!(got, own, "node {:?}", node.xyz);
        all.extend(got);
    }
    let mut whole: Vec<[u64; 3]> = read(&path, &ReadOptions::default())
        .unwrap()
        .xyz
        .iter()
        .map(|p| p.map(f64::to_bits))
        .collect();
    all.sort_unstable();
    whole.sort_unstable();
    assert_eq!(all, whole);
    pcresample_core::io::write_f32(&dir.join("x.f32"), &[[0.0; 3]]).unwrap();
    assert!(CopcFile::open(&dir.join("x.f32"))
        .unwrap_err()
        .to_string()
        .contains("x.f32"));
    let las = dir.join("plain.laz");
    pcresample_core::io::las::write_selected(&path, &las, &[0, 1, 2], true, &[]).unwrap();
    assert!(CopcFile::open(&las)
        .unwrap_err()
        .to_string()
        .contains("no COPC info VLR"));
    std::fs::remove_dir_all(&dir).unwrap();
}
