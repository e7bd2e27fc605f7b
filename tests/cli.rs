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
        share("high-pass") > 1.5 * share("uniform"),
        "high-pass keeps more edge points: {v}"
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

#[test]
fn resample_a_real_scan_and_map_back() {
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
    let kept = pcresample::io::read_points(&out).expect("own reader");
    assert_eq!(kept.len() as u64, v["points_out"].as_u64().expect("count"));
    // The index column maps back to identical input points.
    let original = pcresample::io::read_points(&input).expect("input");
    let bytes = std::fs::read(&out).expect("output");
    let body = bytes.windows(11).position(|w| w == b"end_header\n").expect("header") + 11;
    let record = 8 * 3 + 4 * 4;
    for (k, p) in kept.iter().enumerate().step_by(97) {
        let at = body + k * record + 8 * 3 + 12;
        let index = u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes")) as usize;
        assert_eq!(*p, original[index], "row {k} is input point {index}");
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
}
