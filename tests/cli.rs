//! The `pcresample` binary end to end: demo, generate, bench, and its errors.

use std::process::Command;

fn pcresample() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn demo_runs_and_high_pass_finds_more_edges() {
    let out = temp_dir("demo");
    let o = pcresample()
        .args(["-q", "demo", "--points", "40000", "--device", "cpu", "--json", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    assert!(
        o.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object");
    let runs = v["runs"].as_array().expect("runs");
    let share = |name: &str| {
        runs.iter().find(|r| r["name"] == name).expect("run")["on_edges_share"]
            .as_f64()
            .expect("share")
    };
    assert!(
        share("default") > 1.5 * share("uniform"),
        "the default keeps more edge points: {v}"
    );
    for r in runs {
        let file = r["file"].as_str().expect("file");
        let pts = pcresample::io::read_points(std::path::Path::new(file)).expect("own reader opens the output");
        assert_eq!(pts.len() as u64, r["points_out"].as_u64().expect("count"), "{file}");
    }
}

#[test]
fn generate_then_bench_a_file() {
    let dir = temp_dir("bench");
    let file = dir.join("cube.f32");
    let o = pcresample()
        .args(["-q", "generate", "cube", "--points", "3000", "-o"])
        .arg(&file)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = pcresample()
        .args(["bench", "--paths", "cpu", "--repeat", "1", "--json"])
        .arg(&file)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["results"][0]["points"], 3000);
    // The whole job on both paths, as resample runs it by default (the covariance filter on
    // knn:30, 5% by the blue-noise sampler), with its stages.
    let o = pcresample()
        .args(["bench", "--stage", "job", "--repeat", "1", "--json"])
        .arg(&file)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let row = &v["results"][0];
    assert_eq!((v["stage"].as_str(), row["count"].as_u64()), (Some("job"), Some(150)));
    let what = [&row["filter"], &row["graph"], &row["sampler"]].map(|v| v.as_str().unwrap_or_default().to_string());
    assert_eq!(
        what,
        ["covariance", "knn:30", "blue-noise"],
        "the job is resample's default"
    );
    for path in ["gpu", "cpu"] {
        let wall = row[format!("{path}_seconds")].as_f64().expect("wall time");
        let s = &row[format!("{path}_stage_seconds")];
        let parts: f64 = ["graph", "filter", "sample"]
            .iter()
            .map(|k| s[k].as_f64().expect("stage"))
            .sum();
        assert!(
            wall > 0.0 && parts <= wall * 1.01 + 1e-3,
            "{path}: stages {parts} within {wall}"
        );
    }
}

#[test]
fn errors_name_the_problem_and_exit_codes_differ() {
    let o = pcresample()
        .args(["bench", "/no/such/file.ply", "--paths", "cpu"])
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/no/such/file.ply"), "names the file: {err}");
    let o = pcresample().args(["demo", "--graph", "knn:0"]).output().expect("run");
    assert_eq!(o.status.code(), Some(2), "a bad argument is a usage error");
    assert!(String::from_utf8_lossy(&o.stderr).contains("k must be 1 to 64"));
    let o = pcresample().args(["frobnicate"]).output().expect("run");
    assert_eq!(o.status.code(), Some(2));
}

/// `--preset reference` takes `--sigma` and refuses the options it fixes; `bench` refuses
/// what a stage would ignore, and `--stage filter` runs on INPUT with `--graph`.
#[test]
fn presets_and_bench_honour_or_refuse_options() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("preset");
    let bunny = crate::common::shared_data("bun_zipper_res4.ply");
    let out = dir.join("p.ply");
    let preset = [
        "resample",
        "--preset=reference",
        "--graph=radius:0.01",
        "--device=cpu",
        "-q",
    ];
    for extra in ["--filter=low-pass", "--sampler=iid", "--uniform-floor=0.1"] {
        let o = pcresample()
            .args(preset)
            .arg(extra)
            .arg(&bunny)
            .arg("-o")
            .arg(&out)
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(2), "{extra} is a usage error");
        let flag = extra.split('=').next().expect("flag");
        assert!(String::from_utf8_lossy(&o.stderr).contains(flag), "{extra}");
    }
    assert!(!out.exists());
    let mut args: Vec<&std::ffi::OsStr> = preset.iter().map(|a| a.as_ref()).collect();
    args.extend([
        bunny.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--sigma=0.003".as_ref(),
        "--json".as_ref(),
    ]);
    let v = run_ok(&args);
    assert_eq!(
        (v["sigma_rule"].as_str(), v["filter"].as_str()),
        (Some("0.003"), Some("reference")),
        "{v}"
    );
    assert!((v["sigma"].as_f64().expect("sigma") - 0.003).abs() < 1e-9, "{v}");
    for (extra, what) in [
        (["--stage=sample"], "takes no INPUT"),
        (["--device=cpu"], "not --device"),
    ] {
        let o = pcresample().arg("bench").args(extra).arg(&bunny).output().expect("run");
        assert_eq!(o.status.code(), Some(2), "{extra:?} is a usage error");
        assert!(String::from_utf8_lossy(&o.stderr).contains(what), "{extra:?}");
    }
    if crate::common::gpu().is_none() {
        return; // PCRESAMPLE_ALLOW_NO_GPU=1: the filter stage needs an adapter.
    }
    let v = run_ok(&[
        "bench".as_ref(),
        bunny.as_os_str(),
        "--stage=filter".as_ref(),
        "--graph=knn:8".as_ref(),
        "--repeat=1".as_ref(),
        "--json".as_ref(),
    ]);
    let rows = v["results"].as_array().expect("rows");
    assert!(!rows.is_empty());
    for r in rows {
        assert_eq!(
            (r["points"].as_u64(), r["graph"].as_str()),
            (Some(453), Some("knn:8")),
            "{r}"
        );
    }
}

#[test]
fn resample_a_real_scan_and_map_back() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("resample");
    let input = crate::common::shared_data("zurich.laz");
    let out = dir.join("kept.ply");
    let o = pcresample()
        .args([
            "-q", "resample", "--ratio", "0.02", "--graph", "knn:20", "--device", "cpu", "--json", "-o",
        ])
        .arg(&out)
        .arg(&input)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["points_in"], 656_837, "every point of zurich.laz read");
    assert!(v["sigma"].as_f64().expect("sigma") > 0.0);
    let kept = pcresample::io::read(&out, &Default::default()).expect("own reader");
    assert_eq!(kept.len() as u64, v["points_out"].as_u64().expect("count"));
    // The index column maps back to identical input points.
    let original = pcresample::io::read_points(&input).expect("input");
    let index = kept.column("index").expect("index column");
    for k in (0..kept.len()).step_by(97) {
        let i = index.get(k) as usize;
        assert_eq!(kept.xyz[k], original[i], "row {k} is input point {i}");
    }
    // Refuses to overwrite its input.
    let o = pcresample()
        .args(["-q", "resample", "-o"])
        .arg(&out)
        .arg(&out)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("refusing to overwrite the input"));
}

#[test]
fn info_and_denoise_real_scans() {
    if crate::common::no_shared_data() {
        return;
    }
    let input = crate::common::shared_data("bun_zipper_res2.ply");
    let o = pcresample().args(["info", "--json"]).arg(&input).output().expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["points"], 8171);
    let spacing = v["median_spacing"].as_f64().expect("spacing");
    assert!(spacing > 1e-4 && spacing < 1e-2, "bunny spacing {spacing} m");
    let dir = temp_dir("denoise");
    let out = dir.join("smooth.ply");
    let o = pcresample()
        .args(["-q", "denoise", "--device", "cpu", "-o"])
        .arg(&out)
        .arg(&input)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let smooth = pcresample::io::read_points(&out).expect("own reader");
    let original = pcresample::io::read_points(&input).expect("input");
    assert_eq!(smooth.len(), original.len());
    let moved = smooth.iter().zip(&original).filter(|(a, b)| a != b).count();
    assert!(moved > original.len() / 2, "denoising moves points ({moved})");
    let far = smooth
        .iter()
        .zip(&original)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    assert!(far < 20.0 * spacing, "but only locally (at most {far} m)");
    // The summary names the sigma `auto` chose (the graph's own) and the time per stage.
    let v = run_ok(&[
        "-q".as_ref(),
        "denoise".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
        "-o".as_ref(),
        out.as_os_str(),
        input.as_os_str(),
    ]);
    let cloud = pcresample::PointCloud::from_f64(&original).expect("cloud");
    let want = pcresample::graph::cpu::build_graph(&cloud, &Default::default())
        .expect("graph")
        .sigma;
    let got = v["sigma"].as_f64().expect("sigma");
    assert!(
        (got - f64::from(want)).abs() <= 1e-6 * f64::from(want),
        "{got} vs {want}"
    );
    assert_eq!(v["sigma_rule"], "auto");
    for stage in ["read", "graph", "filter", "write"] {
        assert!(v["seconds"][stage].as_f64().is_some_and(|s| s >= 0.0), "{stage}: {v}");
    }
}

fn run_ok(args: &[&std::ffi::OsStr]) -> serde_json::Value {
    let o = pcresample().args(args).output().expect("run");
    assert!(o.status.success(), "{:?}: {}", args, String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

fn table(path: &std::path::Path) -> pcresample::io::Table {
    pcresample::io::read(path, &Default::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// A real coloured LiDAR scan through `resample` with colour and intensity signals: the output
/// opens with the project's reader, `index` maps back to identical input points, and every
/// input attribute is preserved byte for byte.
#[test]
fn resample_with_attributes_keeps_them_byte_for_byte() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("attributes");
    let input = crate::common::shared_data("autzen_trim.las");
    let out = dir.join("kept.ply");
    let v = run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--ratio=0.03".as_ref(),
        "--attributes=rgb:0.5,intensity:0.002".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(v["attributes"][0]["channels"], 3, "rgb is three channels: {v}");
    assert_eq!(v["attributes"][1]["name"], "intensity");
    let original = table(&input);
    let kept = table(&out);
    assert_eq!(kept.len(), 3300);
    let index = kept.column("index").expect("index");
    for k in 0..kept.len() {
        let i = index.get(k) as usize;
        assert_eq!(kept.xyz[k], original.xyz[i], "row {k}");
        for c in &original.columns {
            assert_eq!(
                kept.column(&c.name).expect("kept").bytes(k),
                c.bytes(i),
                "{} of row {k}",
                c.name
            );
        }
    }
    for name in ["score", "weight", "multiplicity"] {
        assert!(kept.column(name).is_some(), "{name}");
    }
    // Colour changes the choice: without the signals another sample comes out.
    let plain = dir.join("plain.ply");
    run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        plain.as_os_str(),
        "--ratio=0.03".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_ne!(table(&plain).column("index"), kept.column("index"));
}

/// `--ratios` writes nested samples (prefixes of one progressive sample); `bank:` writes the band.
#[test]
fn nested_ratios_and_filter_banks() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("ratios");
    let input = crate::common::shared_data("bun_zipper_res2.ply");
    let out = dir.join("b.ply");
    let v = run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--ratios=0.01,0.05,0.2".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(v["outputs"].as_array().expect("outputs").len(), 3);
    let idx = |r: &str| {
        table(&dir.join(format!("b-{r}.ply")))
            .column("index")
            .expect("index")
            .data
            .clone()
    };
    let (a, b, c) = (idx("0.01"), idx("0.05"), idx("0.2"));
    assert_eq!((a.len() / 4, b.len() / 4, c.len() / 4), (82, 409, 1634));
    assert!(c.starts_with(&b) && b.starts_with(&a), "nested");
    let bank = dir.join("bank.csv");
    let v = run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        bank.as_os_str(),
        "--count=200".as_ref(),
        "--filter=bank:high-pass=0.7,polynomial:1,-1=0.3".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(v["bands"][1]["filter"], "polynomial:1,-1@transition", "{v}");
    let t = table(&bank);
    let band = t.column("band").expect("band");
    let ones = (0..t.len()).filter(|&k| band.get(k) == 1.0).count();
    assert_eq!((t.len(), ones), (200, 60));
}

/// Failed runs exit 1 with the file and the problem, and leave no file behind.
#[test]
fn failed_runs_leave_nothing_behind() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("failures");
    let empty = dir.join("empty.ply");
    std::fs::write(
        &empty,
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n",
    )
    .expect("write");
    let nan = dir.join("nan.xyz");
    std::fs::write(&nan, "1 2 3\n4 5 6\n7 8 9\n1 nan 2\n3 3 3\n").expect("write");
    let bunny = crate::common::shared_data("bun_zipper_res4.ply");
    let out = dir.join("out");
    // Bad files fail at run time (1); arguments the file cannot honour are usage errors (2).
    let cases: [(&std::path::Path, &[&str], &str, i32); 5] = [
        (&empty, &["resample"], "holds no point", 1),
        (&nan, &["resample", "--strict"], "the first is point 3 (--strict)", 1),
        (
            &bunny,
            &["resample", "--format=las"],
            "LAS/LAZ output needs a LAS/LAZ input",
            2,
        ),
        (
            &bunny,
            &["score", "--attributes=rgb:1"],
            "has no attribute `rgb` (it has: confidence, intensity)",
            2,
        ),
        (
            &bunny,
            &["resample", "--filter=bank:nonsense=1"],
            "invalid filter `nonsense`",
            2,
        ),
    ];
    for (input, args, what, code) in cases {
        let o = pcresample()
            .args(args)
            .arg(input)
            .args(["--device=cpu", "-o"])
            .arg(out.with_extension("ply"))
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(code), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(what), "{args:?}: {err}");
    }
    let o = pcresample()
        .args(["resample", "--device=cpu", "-o"])
        .arg(dir.join("missing/out.ply"))
        .arg(&bunny)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing does not exist"));
    let mut left: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("e").file_name())
        .collect();
    left.sort();
    assert_eq!(left, ["empty.ply", "nan.xyz"], "no output, no temporary file");
    // Without --strict the NaN row is skipped and counted.
    let v = run_ok(&[
        "-q".as_ref(),
        "score".as_ref(),
        nan.as_os_str(),
        "-o".as_ref(),
        dir.join("s.csv").as_os_str(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(
        (v["points_in"].as_u64(), v["skipped_non_finite"].as_u64()),
        (Some(4), Some(1))
    );
    assert_eq!(table(&dir.join("s.csv")).len(), 4);
    // `score` draws nothing: no sampler or seed in the summary, no design weight written.
    assert!(v["sampler"].is_null() && v["seed"].is_null(), "{v}");
    assert!(
        table(&dir.join("s.csv")).column("weight").is_none(),
        "score writes no weight"
    );
}

/// A failed `--ratios` run neither replaces nor deletes a file that existed before it: a bad
/// later ratio fails before any write, and a folder in the way of a later output fails
/// before any rename; a successful run replaces the old files.
#[test]
fn failed_ratios_keep_existing_files() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("ratios_keep");
    let bunny = crate::common::shared_data("bun_zipper_res4.ply");
    let out = dir.join("k.ply");
    let old = dir.join("k-0.1.ply");
    std::fs::write(&old, "old").expect("write");
    std::fs::create_dir(dir.join("k-0.3.ply")).expect("dir");
    for (ratios, what, code) in [("0.1,2", "`2` must be in (0, 1]", 2), ("0.1,0.3", "is a folder", 1)] {
        let o = pcresample()
            .args(["resample", "--device=cpu", "--ratios", ratios, "-o"])
            .arg(&out)
            .arg(&bunny)
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(code), "{ratios}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(what), "{ratios}: {err}");
        assert_eq!(std::fs::read_to_string(&old).expect("kept"), "old", "{ratios}");
        let mut left: Vec<_> = std::fs::read_dir(&dir)
            .expect("dir")
            .map(|e| e.expect("e").file_name())
            .collect();
        left.sort();
        assert_eq!(left, ["k-0.1.ply", "k-0.3.ply"], "{ratios}: no output, no staged file");
    }
    run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        bunny.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--ratios=0.1,0.2".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(table(&old).len(), 45);
    assert_eq!(table(&dir.join("k-0.2.ply")).len(), 91);
}

/// `generate` streams PLY and .f32 with the same points, deterministically.
#[test]
fn generate_streams_ply_and_f32() {
    let dir = temp_dir("generate");
    let gen = |scene: &str, file: &str, extra: &[&str]| {
        let o = pcresample()
            .args(["-q", "generate", scene, "--points", "5001", "-o"])
            .arg(dir.join(file))
            .args(extra)
            .output()
            .expect("run");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(dir.join(file)).expect("file")
    };
    let ply = gen("cone", "cone.ply", &[]);
    let f32s = gen("cone", "cone.f32", &[]);
    assert_eq!(ply, gen("cone", "again.ply", &[]), "deterministic");
    assert!(ply.ends_with(&f32s), "the PLY body is the .f32 triples");
    let t = table(&dir.join("cone.ply"));
    assert_eq!(t.len(), 5001);
    let want = pcresample::generate::generate(pcresample::generate::Scene::Cone, 5001, 1);
    for (got, want) in t.xyz.iter().zip(&want) {
        for a in 0..3 {
            assert_eq!(got[a], f64::from(want[a] as f32));
        }
    }
    // Noise moves points off the sphere.
    gen("sphere", "s.ply", &[]);
    gen("sphere", "n.ply", &["--noise", "0.05"]);
    let off = |f: &str| {
        table(&dir.join(f))
            .xyz
            .iter()
            .map(|p| ((p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt() - 1.0).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        off("s.ply") < 1e-6 && off("n.ply") > 0.05,
        "{} {}",
        off("s.ply"),
        off("n.ply")
    );
}

/// LAS in, LAZ out, LAS out: the second run's score and index are its own, the first's
/// kept as `input_score`, `input_index`.
#[test]
fn las_outputs_carry_scores_and_chain() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("las-chain");
    let input = crate::common::shared_data("autzen_trim.las");
    let first = dir.join("first.laz");
    let second = dir.join("second.las");
    for (from, to) in [(input.as_path(), first.as_path()), (first.as_path(), second.as_path())] {
        run_ok(&[
            "-q".as_ref(),
            "resample".as_ref(),
            from.as_os_str(),
            "-o".as_ref(),
            to.as_os_str(),
            "--ratio=0.1".as_ref(),
            "--device=cpu".as_ref(),
            "--json".as_ref(),
        ]);
    }
    let (a, b, c) = (table(&input), table(&first), table(&second));
    assert_eq!((b.len(), c.len()), (11_000, 1_100));
    let (bi, ci, cin) = (
        b.column("index").expect("index"),
        c.column("index").expect("index"),
        c.column("input_index").expect("the first run's index"),
    );
    for k in 0..c.len() {
        let j = ci.get(k) as usize;
        assert_eq!(c.xyz[k], b.xyz[j], "second row {k} is first-run row {j}");
        assert_eq!(cin.get(k), bi.get(j));
        assert_eq!(c.xyz[k], a.xyz[bi.get(j) as usize], "and an input point");
    }
}

/// A PCD with packed colour (`rgba` U4) through `resample --attributes rgb`: the packed
/// value is kept byte for byte and unpacked into red, green, blue for other tools.
#[test]
fn packed_pcd_colour_survives_resampling() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("pcd-colour");
    let input = crate::common::shared_data("milk_color.pcd");
    let out = dir.join("milk.ply");
    let v = run_ok(&[
        "-q".as_ref(),
        "resample".as_ref(),
        input.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--ratio=0.05".as_ref(),
        "--attributes=rgb:2".as_ref(),
        "--device=cpu".as_ref(),
        "--json".as_ref(),
    ]);
    assert_eq!(v["points_out"], 685);
    let (a, b) = (table(&input), table(&out));
    let (src, kept, index) = (
        a.column("rgba").expect("rgba"),
        b.column("rgba").expect("rgba kept"),
        b.column("index").expect("index"),
    );
    for k in 0..b.len() {
        let i = index.get(k) as usize;
        assert_eq!(b.xyz[k], a.xyz[i]);
        assert_eq!(kept.bytes(k), src.bytes(i), "rgba of row {k}");
        let bits = src.bits32(i);
        assert_eq!(b.column("red").expect("red").get(k), f64::from((bits >> 16) & 0xff));
        assert_eq!(b.column("blue").expect("blue").get(k), f64::from(bits & 0xff));
    }
}

#[test]
fn progressive_samples_carry_their_rank() {
    if crate::common::no_shared_data() {
        return;
    }
    let dir = temp_dir("rank");
    let input = crate::common::shared_data("bun_zipper_res3.ply");
    for (sampler, ranked) in [("distinct", true), ("top", true), ("iid", false)] {
        let out = dir.join(format!("{sampler}.ply"));
        let st = pcresample()
            .args([
                "-q",
                "resample",
                "--device",
                "cpu",
                "--count",
                "60",
                "--sampler",
                sampler,
                "-o",
            ])
            .arg(&out)
            .arg(&input)
            .status()
            .expect("run");
        assert!(st.success(), "{sampler}");
        let t = pcresample::io::read(&out, &Default::default()).expect("read back");
        match t.column("rank") {
            Some(rank) => {
                assert!(ranked, "{sampler} has no rank order");
                let r: Vec<f64> = (0..t.len()).map(|i| rank.get(i)).collect();
                let want: Vec<f64> = (0..t.len()).map(|i| i as f64).collect();
                assert_eq!(r, want, "{sampler}: rows are in rank order");
            }
            None => assert!(!ranked, "{sampler}: no rank column"),
        }
    }
}
