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
    let methods = ["uniform", "voxel", "fps", "poisson", "default", "high-pass", "pairwise"];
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
