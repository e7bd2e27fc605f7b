//! `pcresample eval` end to end: every method's row on a generated file and on a real
//! scan, the text table, and its errors.

use std::process::{Command, Output};

fn pcresample() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
}

fn run(args: &[&std::ffi::OsStr]) -> Output {
    pcresample().args(args).output().expect("run")
}

fn json(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("one JSON object")
}

/// A row by method name.
fn row<'a>(v: &'a serde_json::Value, method: &str) -> &'a serde_json::Value {
    v["methods"]
        .as_array()
        .expect("methods")
        .iter()
        .find(|r| r["method"] == method)
        .unwrap_or_else(|| panic!("no {method} row: {v}"))
}

#[test]
fn eval_measures_every_method_on_a_generated_cube() {
    let dir = std::env::temp_dir().join(format!("pcresample-test-{}-eval", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("cube.f32");
    let o = pcresample()
        .args(["-q", "generate", "cube", "--points", "4000", "-o"])
        .arg(&file)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = json(&run(&[
        "-q".as_ref(),
        "eval".as_ref(),
        file.as_os_str(),
        "--trials=3".as_ref(),
        "--json".as_ref(),
    ]));
    assert_eq!(
        (v["command"].as_str(), v["points"].as_u64(), v["target"].as_u64()),
        (Some("eval"), Some(4000), Some(200))
    );
    let methods = [
        "uniform",
        "voxel",
        "fps",
        "poisson",
        "default",
        "graph-auto",
        "stratified",
        "high-pass-stratified",
        "distinct",
        "high-pass",
        "pairwise",
    ];
    assert_eq!(
        v["methods"].as_array().expect("rows").len(),
        methods.len(),
        "every method by default"
    );
    for m in methods {
        let r = row(&v, m);
        let kept = r["kept"].as_u64().expect("kept");
        assert!(kept.abs_diff(200) <= 10, "{m}: {kept} of 200");
        for key in ["chamfer_h", "hausdorff95_h", "normal_deviation_deg", "seconds"] {
            let x = r[key].as_f64().unwrap_or_else(|| panic!("{m}: {key} in {r}"));
            assert!(x.is_finite() && x >= 0.0, "{m}: {key} = {x}");
        }
        assert!(r["icp_rotation_deg"]["median"].as_f64().is_some(), "{m}: {r}");
    }
    let f = |m: &str, key: &str| row(&v, m)[key].as_f64().expect("number");
    assert!(
        f("fps", "hausdorff95_h") < f("uniform", "hausdorff95_h"),
        "FPS covers better: {v}"
    );
    assert!(
        f("high-pass", "feature_ratio") > 1.5,
        "high-pass keeps the cube's edges: {v}"
    );
    // The text table: one line per chosen method, in the order asked.
    let o = run(&[
        "eval".as_ref(),
        file.as_os_str(),
        "--methods=fps,uniform".as_ref(),
        "--trials=1".as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let firsts: Vec<&str> = text
        .lines()
        .skip(2)
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(firsts, ["fps", "uniform"], "{text}");
    // --plot: an SVG with one labelled marker per method and the goal's guides.
    let svg = dir.join("tradeoff.svg");
    let o = run(&[
        "-q".as_ref(),
        "eval".as_ref(),
        file.as_os_str(),
        "--methods=uniform,fps,high-pass".as_ref(),
        "--trials=1".as_ref(),
        "--plot".as_ref(),
        svg.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let drawn = std::fs::read_to_string(&svg).expect("the plot was written");
    assert!(
        drawn.starts_with("<svg") && drawn.trim_end().ends_with("</svg>"),
        "{drawn}"
    );
    for label in ["uniform", "fps", "high-pass", "goal: left of uniform", "Hausdorff-95"] {
        assert!(drawn.contains(label), "the plot shows {label}");
    }
    // A wrong extension is a usage error (2); a missing folder fails like any output's (1).
    for (bad, code, says) in [
        ("tradeoff.png", 2, "writes SVG"),
        ("no/such/dir/t.svg", 1, "does not exist"),
    ] {
        let out = dir.join(bad);
        let o = run(&["eval".as_ref(), file.as_os_str(), "--plot".as_ref(), out.as_os_str()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{bad}: {err}");
        assert!(err.contains(says), "{bad}: {err}");
        assert!(!out.exists(), "{bad}: nothing written");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn eval_errors_name_the_file_or_the_argument() {
    let o = run(&["eval".as_ref(), "/no/such/scan.ply".as_ref()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("/no/such/scan.ply"),
        "names the file"
    );
    for bad in ["--methods=uniform,bogus", "--ratio=0", "--trials=0", "--format=ply"] {
        let o = run(&["eval".as_ref(), "/no/such/scan.ply".as_ref(), bad.as_ref()]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad} is a usage error: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn eval_a_real_scan() {
    if crate::common::no_shared_data() {
        return;
    }
    let input = crate::common::shared_data("bun_zipper_res3.ply");
    let v = json(&run(&[
        "-q".as_ref(),
        "eval".as_ref(),
        input.as_os_str(),
        "--ratio=0.1".as_ref(),
        "--methods=uniform,fps,default".as_ref(),
        "--trials=2".as_ref(),
        "--json".as_ref(),
    ]));
    assert_eq!((v["points"].as_u64(), v["target"].as_u64()), (Some(1889), Some(189)));
    let h = v["spacing_h"].as_f64().expect("h");
    assert!(h > 1e-4 && h < 1e-2, "the bunny's spacing is millimetres: {h}");
    let f = |m: &str, key: &str| row(&v, m)[key].as_f64().expect("number");
    assert!(f("fps", "chamfer_h") < f("uniform", "chamfer_h"), "{v}");
    assert!(f("default", "feature_ratio") > f("uniform", "feature_ratio"), "{v}");
}

/// Writes `points` as a header-less `.xyz` text file (f64 `{:?}` round-trips exactly).
fn write_xyz(path: &std::path::Path, points: &[[f64; 3]]) {
    let text: String = points
        .iter()
        .map(|p| format!("{:?} {:?} {:?}\n", p[0], p[1], p[2]))
        .collect();
    std::fs::write(path, text).expect("write xyz");
}

#[test]
fn eval_extra_rows_measure_a_peers_file() {
    let dir = std::env::temp_dir().join(format!("pcresample-test-{}-eval-extra", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // A 40 x 40 grid of spacing 0.01 (h) in z = 2, off the origin as scans are.
    let grid: Vec<[f64; 3]> = (0..40)
        .flat_map(|i| (0..40).map(move |j| [10.0 + 0.01 * f64::from(i), 20.0 + 0.01 * f64::from(j), 2.0]))
        .collect();
    let (input, subset, shifted) = (dir.join("grid.xyz"), dir.join("subset.xyz"), dir.join("shifted.xyz"));
    write_xyz(&input, &grid);
    // Every other row: the cloud's own points, as a peer's FPS would be.
    let rows: Vec<[f64; 3]> = grid
        .iter()
        .copied()
        .step_by(80)
        .flat_map(|p| (0..40).map(move |j| [p[0], p[1] + 0.01 * f64::from(j), p[2]]))
        .collect();
    write_xyz(&subset, &rows);
    // The whole grid 0.25 h above itself: every distance either way is 0.25 h.
    write_xyz(
        &shifted,
        &grid.iter().map(|p| [p[0], p[1], p[2] + 0.0025]).collect::<Vec<_>>(),
    );
    let extra = |name: &str, file: &std::path::Path, at: &str| format!("--extra={name}={}{at}", file.display());
    let v = json(&run(&[
        "-q".as_ref(),
        "eval".as_ref(),
        input.as_os_str(),
        "--methods=uniform".as_ref(),
        "--trials=1".as_ref(),
        "--json".as_ref(),
        extra("peer-rows", &subset, "@1.5").as_ref(),
        extra("peer-up", &shifted, "").as_ref(),
    ]));
    let names: Vec<&str> = v["methods"]
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| r["method"].as_str().expect("name"))
        .collect();
    assert_eq!(
        names,
        ["uniform", "peer-rows", "peer-up"],
        "extras after the methods, in order"
    );
    let (rows_row, up) = (row(&v, "peer-rows"), row(&v, "peer-up"));
    assert_eq!(
        (rows_row["kept"].as_u64(), rows_row["on_cloud"].as_u64()),
        (Some(800), Some(800)),
        "{rows_row}"
    );
    assert_eq!(rows_row["seconds"].as_f64(), Some(1.5), "the peer's seconds as given");
    assert_eq!(rows_row["file"].as_str(), Some(subset.to_str().expect("utf-8")));
    assert_eq!(row(&v, "uniform")["on_cloud"], row(&v, "uniform")["kept"]);
    assert!(row(&v, "uniform").get("file").is_none(), "built-in rows name no file");
    assert_eq!(
        (up["kept"].as_u64(), up["on_cloud"].as_u64()),
        (Some(1600), Some(0)),
        "{up}"
    );
    assert!(up["seconds"].is_null(), "no seconds given: {up}");
    for key in ["chamfer_h", "hausdorff95_h"] {
        let x = up[key].as_f64().expect(key);
        assert!((x - 0.25).abs() < 1e-3, "{key} of a copy 0.25 h off: {x}");
    }
    assert!(up["normal_deviation_deg"].as_f64().expect("normal") < 1e-6, "{up}");
    // The table marks the rows that are not the cloud's points and says where each came from.
    let o = run(&[
        "eval".as_ref(),
        input.as_os_str(),
        "--methods=uniform".as_ref(),
        "--trials=1".as_ref(),
        extra("peer-rows", &subset, "@1.5").as_ref(),
        extra("peer-up", &shifted, "").as_ref(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let firsts: Vec<&str> = text
        .lines()
        .skip(2)
        .take(3)
        .filter_map(|l| l.split_whitespace().next())
        .collect();
    assert_eq!(firsts, ["uniform", "peer-rows", "peer-up*"], "{text}");
    assert!(
        text.contains("peer-up: --extra") && text.contains("0 of 1600 kept points are the cloud's own"),
        "{text}"
    );
    let up_line = text.lines().find(|l| l.starts_with("peer-up*")).expect("peer-up row");
    assert_eq!(up_line.split_whitespace().nth(2), Some("-"), "no seconds: {up_line}");
    // The plot draws them too.
    let svg = dir.join("extra.svg");
    let o = run(&[
        "-q".as_ref(),
        "eval".as_ref(),
        input.as_os_str(),
        "--methods=uniform".as_ref(),
        "--trials=1".as_ref(),
        extra("peer-up", &shifted, "").as_ref(),
        "--plot".as_ref(),
        svg.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let drawn = std::fs::read_to_string(&svg).expect("the plot was written");
    for label in ["uniform", "peer-up*", "not points of the input cloud"] {
        assert!(drawn.contains(label), "the plot shows {label}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn eval_extra_errors_name_the_value_or_the_file() {
    let dir = std::env::temp_dir().join(format!("pcresample-test-{}-eval-extra-errors", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let input = dir.join("line.xyz");
    write_xyz(
        &input,
        &(0..50)
            .map(|i| [f64::from(i), 0.5 * f64::from(i % 7), 0.0])
            .collect::<Vec<_>>(),
    );
    let empty = dir.join("empty.xyz");
    std::fs::write(&empty, "").expect("write");
    let eval = |extras: &[String]| {
        let mut args: Vec<&std::ffi::OsStr> = vec!["eval".as_ref(), input.as_os_str(), "--methods=uniform".as_ref()];
        args.extend(extras.iter().map(std::ffi::OsStr::new));
        let o = run(&args);
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let at = |name: &str, file: &std::path::Path| format!("--extra={name}={}", file.display());
    let missing = dir.join("no-such-peer.ply");
    for (extras, code, says) in [
        (vec!["--extra=peer.ply".to_owned()], 2, "expected NAME=FILE"),
        (vec!["--extra=fps=peer.ply".to_owned()], 2, "built-in"),
        (vec!["--extra=p=x.ply@-2".to_owned()], 2, "≥ 0"),
        (vec![at("p", &input), at("p", &input)], 2, "`p` is given twice"),
        (vec![at("p", &missing)], 1, "no-such-peer.ply"),
        (vec![at("p", &empty)], 1, "holds no point"),
    ] {
        let (got, err) = eval(&extras);
        assert_eq!(got, Some(code), "{extras:?}: {err}");
        assert!(err.contains(says), "{extras:?}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
