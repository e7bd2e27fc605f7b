//! COPC: the shared `1.2-with-color.copc.laz` (65 nodes on 4 levels) read whole, by depth
//! and by box, with the node counts checked against its hierarchy, parsed here from the
//! COPC 1.0 layout (info VLR at 375, root page of 32-byte entries).

use crate::common::{no_shared_data, shared_data};
use pcresample::io::{read, Bounds, ReadOptions};

/// (level, x, y, z, points) of every node in the root hierarchy page.
fn hierarchy(d: &[u8]) -> Vec<(i32, [i32; 3], i32)> {
    let vlr = 375 + 54;
    let u64_at = |o: usize| u64::from_le_bytes(d[o..o + 8].try_into().expect("8"));
    let i32_at = |o: usize| i32::from_le_bytes(d[o..o + 4].try_into().expect("4"));
    assert_eq!(&d[377..381], b"copc", "the COPC info VLR comes first");
    let (at, size) = (u64_at(vlr + 40) as usize, u64_at(vlr + 48) as usize);
    (0..size / 32)
        .map(|k| {
            let e = at + 32 * k;
            (
                i32_at(e),
                [i32_at(e + 4), i32_at(e + 8), i32_at(e + 12)],
                i32_at(e + 28),
            )
        })
        .collect()
}

#[test]
fn copc_reads_whole_by_depth_and_by_box() {
    if no_shared_data() {
        return;
    }
    let path = shared_data("1.2-with-color.copc.laz");
    let nodes = hierarchy(&std::fs::read(&path).expect("read"));
    let per_level: Vec<usize> = (0..4).map(|l| nodes.iter().filter(|n| n.0 == l).count()).collect();
    assert_eq!(per_level, [1, 4, 12, 48], "README: 65 nodes on 4 levels");
    let whole = read(&path, &ReadOptions::default()).expect("whole");
    assert_eq!(whole.len(), 1_065);
    assert!(whole.column("red").is_some() && whole.column("gps_time").is_some());
    // By depth: exactly the points of the nodes down to that level, as the hierarchy counts them.
    for depth in 0..4u32 {
        let want: i32 = nodes.iter().filter(|n| n.0 <= depth as i32).map(|n| n.2).sum();
        let options = ReadOptions {
            max_depth: Some(depth),
            ..Default::default()
        };
        let t = read(&path, &options).expect("by depth");
        assert_eq!(t.len(), want as usize, "depth {depth}");
        let listed = pcresample::io::scan::copc_nodes(&path, &options).expect("nodes");
        assert_eq!(listed.len(), nodes.iter().filter(|n| n.0 <= depth as i32).count());
        // Every point read is a point of the whole file.
        let all: std::collections::HashSet<[u64; 3]> = whole.xyz.iter().map(|p| p.map(f64::to_bits)).collect();
        assert!(
            t.xyz.iter().all(|p| all.contains(&p.map(f64::to_bits))),
            "depth {depth}"
        );
    }
    // By box: the same points as filtering the whole file, from fewer nodes than all.
    let b = Bounds::parse("635619,848899,400,637000,851000,600").expect("box");
    let options = ReadOptions {
        bounds: Some(b),
        ..Default::default()
    };
    let t = read(&path, &options).expect("by box");
    let want: Vec<[f64; 3]> = whole.xyz.iter().copied().filter(|p| b.contains(p)).collect();
    let key = |v: &[[f64; 3]]| {
        let mut k: Vec<[u64; 3]> = v.iter().map(|p| p.map(f64::to_bits)).collect();
        k.sort_unstable();
        k
    };
    assert_eq!(t.len(), 188, "laspy counts 188 points in the box");
    assert_eq!(key(&t.xyz), key(&want));
    assert_eq!(t.column("red").expect("red").len(), 188);
    let listed = pcresample::io::scan::copc_nodes(&path, &options).expect("nodes");
    assert!(
        listed.len() < nodes.len(),
        "{} of {} nodes decoded",
        listed.len(),
        nodes.len()
    );
    // Box and depth together; a box that misses everything gives no point, not an error.
    let both = ReadOptions {
        bounds: Some(b),
        max_depth: Some(1),
        ..Default::default()
    };
    let t = read(&path, &both).expect("both");
    assert!(t.len() < 188 && t.xyz.iter().all(|p| b.contains(p)));
    let far = ReadOptions {
        bounds: Some(Bounds::parse("0,0,0,1,1,1").expect("box")),
        ..Default::default()
    };
    assert_eq!(read(&path, &far).expect("far").len(), 0);
}

#[test]
fn max_depth_needs_a_copc_file_and_bounds_filter_any_format() {
    if no_shared_data() {
        return;
    }
    let depth = ReadOptions {
        max_depth: Some(2),
        ..Default::default()
    };
    for name in ["zurich.laz", "autzen_trim.las", "bun_zipper_res4.ply"] {
        let e = read(&shared_data(name), &depth).expect_err(name).to_string();
        assert!(e.contains(name) && e.contains("COPC"), "{e}");
    }
    // --bounds on a LAS (batch by batch) and a PLY (after the read) keeps the points inside.
    let b = Bounds::parse("636500,849000,-1e9,637000,849300,1e9").expect("box");
    for name in ["autzen_trim.las", "zurich.laz"] {
        let whole = read(&shared_data(name), &ReadOptions::default()).expect(name);
        let boxed = read(
            &shared_data(name),
            &ReadOptions {
                bounds: Some(b),
                ..Default::default()
            },
        )
        .expect(name);
        let want: Vec<usize> = (0..whole.len()).filter(|&i| b.contains(&whole.xyz[i])).collect();
        assert_eq!(boxed.len(), want.len(), "{name}");
        for (k, &i) in want.iter().enumerate().step_by(97) {
            assert_eq!(boxed.xyz[k], whole.xyz[i], "{name} point {k}");
            for c in &whole.columns {
                assert_eq!(
                    boxed.column(&c.name).expect("column").bytes(k),
                    c.bytes(i),
                    "{name} {}",
                    c.name
                );
            }
        }
    }
    let bunny = Bounds::parse("-1,0.1,-1,1,1,1").expect("box");
    let t = read(
        &shared_data("bun_zipper_res4.ply"),
        &ReadOptions {
            bounds: Some(bunny),
            ..Default::default()
        },
    )
    .expect("ply");
    assert!(!t.is_empty() && t.len() < 453 && t.xyz.iter().all(|p| bunny.contains(p)));
}

/// `info` takes `--bounds` and `--max-depth` and reports the points read; a bad box is a
/// usage error (exit 2), a depth on a file without an octree a named failure (exit 1).
#[test]
fn info_reads_by_box_and_depth() {
    if no_shared_data() {
        return;
    }
    let info = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_pcresample"))
            .arg("info")
            .args(args)
            .output()
            .expect("run")
    };
    let copc = shared_data("1.2-with-color.copc.laz");
    let copc = copc.to_str().expect("utf-8");
    for (args, points) in [
        (vec![copc, "--json"], 1_065),
        (vec![copc, "--json", "--max-depth", "1"], 90),
        (
            vec![copc, "--json", "--bounds", "635619,848899,400,637000,851000,600"],
            188,
        ),
    ] {
        let out = info(&args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        assert_eq!(v["points"], points, "{args:?}");
    }
    let out = info(&[copc, "--bounds", "1,2,3"]);
    assert_eq!(out.status.code(), Some(2), "a box of 3 numbers is a usage error");
    assert!(String::from_utf8_lossy(&out.stderr).contains("expected 6"));
    // LAS/LAZ output copies records by file index: refused after a partial read.
    let out = std::env::temp_dir().join(format!("pcresample-copc-{}.laz", std::process::id()));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_pcresample"))
        .args(["resample", copc, "-o"])
        .arg(&out)
        .args(["--max-depth", "1", "--device", "cpu", "-q"])
        .output()
        .expect("run");
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("needs the whole input"));
    assert!(!out.exists());
    let zurich = shared_data("zurich.laz");
    let out = info(&[zurich.to_str().expect("utf-8"), "--max-depth", "2"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("zurich.laz") && err.contains("--max-depth") && err.contains("COPC"),
        "{err}"
    );
}

/// The streaming `info` (batches, a bounded sample) agrees with a whole read: count, box
/// and attributes, on every LAS/LAZ fixture of the repository.
#[test]
fn info_summary_matches_a_whole_read() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/las");
    for e in std::fs::read_dir(&dir).expect("fixtures") {
        let path = e.expect("entry").path();
        if path.extension().is_some_and(|x| x == "json") {
            continue;
        }
        let t = read(&path, &ReadOptions::default()).expect("read");
        let s = pcresample::io::scan::summarize(&path, &ReadOptions::default(), 16).expect("summary");
        assert_eq!(s.points, t.len(), "{}", path.display());
        let names: Vec<&str> = t.columns.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(s.columns.iter().map(|(n, _)| n.as_str()).collect::<Vec<_>>(), names);
        assert_eq!(s.rgb, t.rgb().is_some());
        for a in 0..3 {
            assert_eq!(s.min[a], t.xyz.iter().map(|p| p[a]).fold(f64::INFINITY, f64::min));
        }
        // A sample of at most 16: every k-th point from the first, k the smallest power of
        // two that fits (100 points: every 8th, 13 points).
        let (n, k) = (t.len(), s.sample_every);
        assert!(k.is_power_of_two() && n.div_ceil(k) <= 16 && (k == 1 || n.div_ceil(k / 2) > 16));
        assert_eq!(s.sample.len(), n.div_ceil(k), "{}", path.display());
        assert_eq!(s.sample[1], t.xyz[k]);
    }
}
