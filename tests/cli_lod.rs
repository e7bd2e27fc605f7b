//! `pcresample lod` from the command line: one or many inputs become one COPC file holding
//! every point once (read back by our reader and by the `las` crate), its root the sample of
//! the whole cloud; the same seed writes the same file; bad arguments are usage errors and a
//! failed run leaves no file behind.

use crate::common::{no_shared_data, shared_data};
use pcresample::io::{self, scan, ReadOptions};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-cli-lod-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
        .arg("-q")
        .args(args)
        .output()
        .expect("run")
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn generated(dir: &Path, scene: &str, points: &str, seed: &str) -> PathBuf {
    let p = dir.join(format!("{scene}-{seed}.ply"));
    ok(
        &run(&["generate", scene, "--points", points, "--seed", seed, "-o", s(&p)]),
        "generate",
    );
    p
}

/// The points of `path` as sorted integer steps of `scale` from `offset`, as the writer
/// quantises (a multiset).
fn steps(path: &Path, scale: &[f64], offset: &[f64]) -> Vec<[i64; 3]> {
    let t = io::read(path, &ReadOptions::default()).expect("read");
    let mut v: Vec<[i64; 3]> = t
        .xyz
        .iter()
        .map(|p| [0, 1, 2].map(|a| ((p[a] - offset[a]) / scale[a]).round() as i64))
        .collect();
    v.sort_unstable();
    v
}

#[test]
fn two_inputs_become_one_copc_file_with_every_point_once() {
    let dir = temp_dir("two");
    let a = generated(&dir, "city", "30000", "1");
    let b = generated(&dir, "cube", "20000", "2");
    let out = dir.join("both.copc.laz");
    let o = run(&[
        "lod",
        s(&a),
        s(&b),
        "-o",
        s(&out),
        "--node-points",
        "4000",
        "--json",
        "--device",
        "cpu",
    ]);
    ok(&o, "lod");
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON summary");
    assert_eq!(summary["points"], 50_000);
    assert_eq!(summary["points_per_level"][0], 4_000);
    let levels: u64 = summary["points_per_level"]
        .as_array()
        .expect("levels")
        .iter()
        .map(|v| v.as_u64().expect("count"))
        .sum();
    assert_eq!(levels, 50_000);
    let frame = |k: &str| -> Vec<f64> { (0..3).map(|a| summary[k][a].as_f64().expect(k)).collect() };
    let (scale, offset) = (frame("scale"), frame("offset"));
    // Every input point once, at the file's scale and offset.
    let mut want = steps(&a, &scale, &offset);
    want.extend(steps(&b, &scale, &offset));
    want.sort_unstable();
    assert_eq!(steps(&out, &scale, &offset), want);
    // The hierarchy's counts are the summary's; the root alone is the first level.
    let nodes = scan::copc_nodes(&out, &ReadOptions::default()).expect("nodes");
    assert_eq!(nodes.len() as u64, summary["nodes"].as_u64().expect("nodes"));
    let root = io::read(
        &out,
        &ReadOptions {
            max_depth: Some(0),
            ..ReadOptions::default()
        },
    )
    .expect("root");
    assert_eq!(root.len(), 4_000);
    assert!(root.column("score").is_some(), "the scores as extra bytes");
    // An independent decoder reads every point.
    let mut reader = las::Reader::from_path(&out).expect("las crate");
    assert_eq!(reader.points().count(), 50_000);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_same_seed_writes_the_same_file_and_another_seed_another_root() {
    let dir = temp_dir("seed");
    let a = generated(&dir, "city", "40000", "3");
    let files: Vec<Vec<u8>> = ["1", "1", "2"]
        .iter()
        .enumerate()
        .map(|(k, seed)| {
            let out = dir.join(format!("out{k}.copc.laz"));
            ok(
                &run(&[
                    "lod",
                    s(&a),
                    "-o",
                    s(&out),
                    "--node-points",
                    "3000",
                    "--seed",
                    seed,
                    "--device",
                    "cpu",
                ]),
                "lod",
            );
            let mut d = std::fs::read(&out).expect("read");
            d[90..94].fill(0); // the creation date
            d
        })
        .collect();
    assert!(files[0] == files[1], "same seed, another file");
    assert!(files[0] != files[2], "another seed, the same file");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_las_scan_keeps_its_records_integers_and_fields() {
    if no_shared_data() {
        return;
    }
    let dir = temp_dir("las");
    let input = shared_data("autzen_trim.las");
    let out = dir.join("autzen.copc.laz");
    ok(
        &run(&[
            "lod",
            s(&input),
            "-o",
            s(&out),
            "--node-points",
            "20000",
            "--device",
            "cpu",
        ]),
        "lod",
    );
    let key = |t: &io::Table, i: usize| {
        let get = |n: &str| t.column(n).map(|c| c.get(i).to_bits());
        (
            t.xyz[i].map(|c| (c * 100.0).round() as i64),
            get("intensity"),
            get("classification"),
            get("gps_time"),
            get("red"),
            get("point_source_id"),
        )
    };
    let read = |p: &Path| {
        let t = io::read(p, &ReadOptions::default()).expect("read");
        let mut v: Vec<_> = (0..t.len()).map(|i| key(&t, i)).collect();
        v.sort_unstable();
        v
    };
    assert_eq!(read(&out), read(&input));
    let info = io::las::info(&out).expect("info");
    assert_eq!(info.point_format, 7);
    assert_eq!(info.scale, io::las::info(&input).expect("info").scale);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_usage_errors_and_a_failed_run_leaves_no_file() {
    let dir = temp_dir("bad");
    let a = generated(&dir, "cube", "2000", "1");
    for (args, why) in [
        (vec!["-o", "x.laz"], "COPC file, named NAME.copc.laz"),
        (vec!["-o", "x.copc.laz", "--sampler", "iid"], "distinct points"),
        (vec!["-o", "x.copc.laz", "--ratio-per-level", "0"], "(0, 1]"),
        (vec!["-o", "x.copc.laz", "--node-points", "0"], "at least 1"),
        (vec!["-o", "x.copc.laz", "--format", "ply"], "--format is for resample"),
        (
            vec!["-o", "x.copc.laz", "--tile-points", "500", "--device", "gpu"],
            "drop --device gpu",
        ),
    ] {
        let mut all = vec!["lod", s(&a)];
        all.extend(args);
        let o = run(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {err}");
        assert!(err.contains(why), "{all:?}: {err}");
    }
    let broken = dir.join("broken.ply");
    std::fs::write(
        &broken,
        b"ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\n",
    )
    .unwrap();
    let out = dir.join("out.copc.laz");
    let o = run(&["lod", s(&a), s(&broken), "-o", s(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("broken.ply"));
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(!out.exists() && left.len() == 2, "left behind: {left:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn out_of_core_writes_the_nodes_of_the_in_memory_build_and_leaves_no_buckets() {
    let dir = temp_dir("tiled");
    let input = generated(&dir, "city", "40000", "3");
    // A second input, read after the first as one cloud (every point of both written once).
    let second = generated(&dir, "cube", "8000", "5");
    let (memory, tiled) = (dir.join("memory.copc.laz"), dir.join("tiled.copc.laz"));
    // Both inputs, the same node size and seed, and `extra`.
    let lod = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "lod",
            s(&input),
            s(&second),
            "-o",
            s(out),
            "--node-points",
            "1500",
            "--seed",
            "4",
        ];
        args.extend(extra);
        run(&args)
    };
    ok(&lod(&memory, &[]), "in memory");
    let o = lod(&tiled, &["--tile-points", "6000", "--json"]);
    ok(&o, "out of core");
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(summary["tiled"]["buckets"].as_u64() > Some(1), "{summary}");
    assert!(summary["tiled"]["coarse_nodes"].as_u64() > Some(1), "{summary}");
    let (a, b) = (
        io::CopcFile::open(&tiled).expect("tiled"),
        io::CopcFile::open(&memory).expect("memory"),
    );
    let nodes = |f: &io::CopcFile| {
        let mut v: Vec<_> = f
            .nodes()
            .iter()
            .map(|n| {
                let t = f.read_node(n).expect("node");
                let cols: Vec<_> = t.columns.iter().map(|c| (c.name.clone(), c.data.clone())).collect();
                ((n.level, n.xyz), t.xyz, cols)
            })
            .collect();
        v.sort_by_key(|n| n.0);
        v
    };
    let (got, want) = (nodes(&a), nodes(&b));
    assert!(want.len() > 8, "{} nodes", want.len());
    assert_eq!(summary["points"].as_u64(), Some(48_000), "{summary}");
    assert!(
        got == want,
        "the out-of-core file's nodes differ from the in-memory file's"
    );
    // An input over --memory is built out of core unasked (the same nodes again).
    let unasked = dir.join("unasked.copc.laz");
    let o = lod(&unasked, &["--memory", "4M", "--json"]);
    ok(&o, "over --memory");
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert!(summary["tiled"].is_object(), "{summary}");
    assert!(nodes(&io::CopcFile::open(&unasked).expect("unasked")) == want);
    std::fs::remove_file(&unasked).unwrap();
    // Only the input and the two files: the tiles' and the octree's buckets are gone.
    let mut left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["city-3.ply", "cube-5.ply", "memory.copc.laz", "tiled.copc.laz"]);
    // A filter that tiles cannot run fails cleanly, leaving nothing behind.
    let bad = dir.join("bad.copc.laz");
    let o = run(&[
        "lod",
        s(&input),
        "-o",
        s(&bad),
        "--tile-points",
        "6000",
        "--filter",
        "low-pass",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("tiled run"));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 4);
    std::fs::remove_dir_all(&dir).unwrap();
}
