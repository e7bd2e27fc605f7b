//! The command line as a new user meets it: exit codes (2 for every malformed, out-of-range
//! or contradictory argument, before any work; 1 for runtime failures; 130 when
//! interrupted), nested ratio files named as given, messages, help examples, completions
//! and the manual page.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pcresample() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-usage-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn run(args: &[&str]) -> Output {
    pcresample().args(args).output().expect("run pcresample")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A small cloud of `n` points (a generated cube, raw f32).
fn cube(dir: &Path, n: usize) -> PathBuf {
    let file = dir.join("cube.f32");
    let o = pcresample()
        .args(["-q", "generate", "cube", "--points", &n.to_string(), "-o"])
        .arg(&file)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    file
}

/// Files in `dir` other than `keep`.
fn others(dir: &Path, keep: &[&str]) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| !keep.contains(&n.as_str()))
        .collect();
    names.sort();
    names
}

#[test]
fn every_bad_argument_is_a_usage_error_before_any_work() {
    let dir = temp_dir("usage");
    let input = cube(&dir, 453);
    let input = input.to_str().expect("utf-8 path");
    let out = dir.join("out.ply");
    let out = out.to_str().expect("utf-8 path");
    let cases: &[(&[&str], &str)] = &[
        (&["--ratio", "1.5"], "must be in (0, 1]"),
        (&["--ratio", "-0.1"], "must be in (0, 1]"),
        (&["--ratio", "0"], "must be in (0, 1]"),
        (&["--filter", "foo"], "filter"),
        (&["--sampler", "bogus"], "sampler"),
        (&["--uniform-floor", "2"], "between 0 and 1"),
        (&["--uniform-floor", "-0.5"], "between 0 and 1"),
        (&["--count", "454"], "holds 453 points"),
        (&["--count", "0"], "at least 1"),
        (&["--count", "-3"], "at least 1"),
        (&["--graph", "knn:0"], "knn"),
        (&["--sigma", "0"], "sigma"),
        (&["--sigma", "-1"], "sigma"),
        (&["--c", "-2"], "positive"),
        (&["--seed", "-3"], "-3"),
        (&["--ratios", "0.1,0.10"], "same ratio"),
        (&["--ratios", "0.1,2"], "must be in (0, 1]"),
        (&["--ratios", "0.1,0.2", "--sampler", "iid"], "progressive sampler"),
        (
            &["--filter", "bank:high-pass=0.7,low-pass=0.3", "--sampler", "iid"],
            "not honoured",
        ),
        (&["--filter", "bank:high-pass=0.7,low-pass=0.2"], "sum to 1"),
        (&["--filter", "bank:high-pass=1.5"], "(0, 1]"),
        (
            &["--filter", "bank:high-pass=0.5,low-pass=0.5", "--ratios", "0.1,0.2"],
            "--ratios",
        ),
        (&["--preset", "reference"], "radius"),
        (&["--preset", "bogus"], "bogus"),
        (&["--attributes", "rgb:1"], "no attribute `rgb`"),
        (&["--attributes", "rgb:x"], "bad weight `x` for `rgb`"),
        (&["--attributes", ":2"], "no attribute name"),
        (&["--format", "foo"], "foo"),
        (&["--c", "2"], "give --attributes too"),
        (&["--filter", "covariance", "--attributes", "rgb:1"], "geometry alone"),
        (&["--filter", "pairwise", "--attributes", "rgb:1"], "geometry alone"),
        (&["--uniform-floor", "0.2", "--sampler", "top"], "neither uses it"),
        (&["--columns", "x,y,z"], "--columns names the columns of a text input"),
        (&["--format", "las"], "LAS/LAZ input"),
    ];
    for (extra, says) in cases {
        let mut args = vec!["resample", input, "-o", out, "--device", "cpu"];
        args.extend_from_slice(extra);
        let o = run(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{extra:?} should be a usage error (2): {err}");
        assert!(err.contains(says), "{extra:?}: the message should say `{says}`: {err}");
        assert!(!err.contains("panicked"), "{extra:?}: {err}");
        assert_eq!(
            others(&dir, &["cube.f32"]),
            Vec::<String>::new(),
            "{extra:?} wrote something"
        );
    }
    let bad_elsewhere: &[(&[&str], &str)] = &[
        (&["resample", input, "-o", out, "--device", "quantum"], "quantum"),
        (&["info", input, "--format", "foo"], "foo"),
        (&["info", input, "--format", "ply"], "info writes no file"),
        (
            &["score", input, "-o", out, "--filter", "bank:high-pass=1"],
            "score takes one filter",
        ),
        (&["generate", "nowhere", "-o", out], "nowhere"),
        (&["generate", "cube", "--points", "0", "-o", out], "at least 1"),
        (&["generate", "cube", "--noise", "-1", "-o", out], "non-negative"),
        (&["demo", "--ratio", "2"], "must be in (0, 1]"),
        (&["bench", "--stage", "nope"], "nope"),
        (&["bench", "--stage", "read"], "needs an INPUT"),
        (&["bench", "--device", "cpu", "--paths", "cpu"], "not --device"),
        (&["completions", "tcsh"], "tcsh"),
    ];
    for (args, says) in bad_elsewhere {
        let o = run(args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?} should be a usage error (2): {err}");
        assert!(err.contains(says), "{args:?}: the message should say `{says}`: {err}");
    }
    // A runtime failure is 1: the input does not exist.
    let missing = dir.join("missing.ply");
    let o = run(&[
        "resample",
        missing.to_str().expect("path"),
        "-o",
        out,
        "--device",
        "cpu",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing.ply"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ratio_files_are_named_as_given_and_a_refused_run_keeps_old_files() {
    let dir = temp_dir("ratios");
    let input = cube(&dir, 2000);
    let out = dir.join("c.ply");
    // The README's promise: a failed run replaces no existing file.
    std::fs::write(dir.join("c-0.1.ply"), "old").expect("write");
    let o = pcresample()
        .args(["-q", "resample", "--device", "cpu", "--ratios", "0.1,0.10"])
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(dir.join("c-0.1.ply")).expect("old file"), "old");
    assert_eq!(others(&dir, &["cube.f32", "c-0.1.ply"]), Vec::<String>::new());
    let o = pcresample()
        .args([
            "-q",
            "resample",
            "--device",
            "cpu",
            "--ratios",
            "0.10,0.2,5e-2",
            "--json",
        ])
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let files: Vec<&str> = v["outputs"]
        .as_array()
        .expect("outputs")
        .iter()
        .map(|f| f["file"].as_str().expect("file"))
        .collect();
    for (name, points) in [("c-0.10.ply", 200), ("c-0.2.ply", 400), ("c-5e-2.ply", 100)] {
        let path = dir.join(name);
        assert!(files.contains(&path.to_str().expect("path")), "{name} in {files:?}");
        let t = pcresample::io::read(&path, &Default::default()).expect("read back");
        assert_eq!(t.len(), points, "{name}");
    }
    assert_eq!(std::fs::read_to_string(dir.join("c-0.1.ply")).expect("old file"), "old");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Waits up to `secs` for a file whose name starts with `prefix` to appear in `dir`.
fn wait_for(dir: &Path, prefix: &str, secs: u64) -> bool {
    let until = std::time::Instant::now() + std::time::Duration::from_secs(secs);
    while std::time::Instant::now() < until {
        if others(dir, &[]).iter().any(|n| n.starts_with(prefix)) {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    false
}

#[test]
fn an_interrupted_run_leaves_no_staged_file() {
    for (signal, name) in [(libc::SIGINT, "int"), (libc::SIGTERM, "term")] {
        let dir = temp_dir(&format!("signal-{name}"));
        let out = dir.join("big.ply");
        let mut child = pcresample()
            .args(["-q", "generate", "city", "--points", "100000000", "-o"])
            .arg(&out)
            .spawn()
            .expect("spawn");
        assert!(
            wait_for(&dir, ".big.ply.partial-", 60),
            "the staged file never appeared"
        );
        let pid = i32::try_from(child.id()).expect("pid");
        // SAFETY: sends a signal to the child this test spawned and still owns.
        assert_eq!(unsafe { libc::kill(pid, signal) }, 0, "kill");
        let status = child.wait().expect("wait");
        assert_eq!(status.code(), Some(130), "{name}: exit status {status:?}");
        assert_eq!(others(&dir, &[]), Vec::<String>::new(), "{name}: files left behind");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn messages_read_as_the_errors_do() {
    let dir = temp_dir("messages");
    // A warning (a point with a NaN coordinate is skipped) prints as `pcresample: warning:`.
    let csv = dir.join("nan.csv");
    std::fs::write(&csv, "x,y,z\n0,0,0\n1,0,0\n0,1,0\nnan,1,1\n1,1,0\n0,0,1\n").expect("write");
    let o = pcresample().arg("info").arg(&csv).output().expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("pcresample: warning: ") && err.contains("skipped 1 of 6"),
        "{err}"
    );
    assert!(!err.contains("[WARN"), "{err}");
    // -v on the CPU fallback does not tell a user who has a software adapter to install one.
    let input = cube(&dir, 500);
    let out = dir.join("o.ply");
    let o = pcresample()
        .args(["-v", "resample", "--ratio", "0.1"])
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let stdout = String::from_utf8_lossy(&o.stdout);
    if err.contains("using the CPU path") {
        assert!(!err.contains("Install a Vulkan driver"), "{err}");
    }
    // Without a display the adapter probe prints no stray error line (Mesa's device-select
    // layer would print `error: XDG_RUNTIME_DIR is invalid ...`).
    let o = pcresample()
        .args(["resample", "--ratio", "0.1", "--device", "auto"])
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .env_remove("NODEVICE_SELECT")
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let quiet_err = stderr(&o);
    assert!(
        !quiet_err.contains("error"),
        "a successful run printed an error line: {quiet_err}"
    );
    // The default filter is summarised with the name the help offers.
    assert!(stdout.contains("filter covariance,"), "{stdout}");
    assert!(!stdout.contains("covariance:2"), "{stdout}");
    // `score` keeps every point: no sampler or seed in its summary.
    let o = pcresample()
        .args(["score", "--device", "cpu"])
        .arg(&input)
        .arg("-o")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("500 scored") && !stdout.contains("sampler") && !stdout.contains("seed"),
        "{stdout}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_completions_and_manual() {
    for sub in [
        "demo",
        "resample",
        "score",
        "denoise",
        "info",
        "eval",
        "bench",
        "generate",
        "completions",
        "man",
    ] {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success(), "{sub}: {}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("Examples:\n  pcresample "),
            "{sub} --help has no example:\n{text}"
        );
    }
    for (shell, marker) in [
        ("bash", "complete -F"),
        ("zsh", "#compdef pcresample"),
        ("fish", "complete -c pcresample"),
    ] {
        let o = run(&["completions", shell]);
        assert!(o.status.success(), "{shell}: {}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(text.contains(marker) && text.contains("resample"), "{shell}: {text}");
    }
    let o = run(&["man"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let page = String::from_utf8_lossy(&o.stdout);
    assert!(page.starts_with(".ie") || page.contains(".TH pcresample"), "{page}");
    assert!(
        page.contains(".TH pcresample-resample") && page.contains("uniform\\-floor"),
        "{page}"
    );
}

/// Extreme coordinates are an error or a graph, never a panic: a cloud of subnormal extent
/// (all points within 1e-38) is one cell of duplicates, a span past f32's range is refused.
#[test]
fn extreme_coordinates_neither_panic_nor_mislead() {
    let dir = temp_dir("extreme");
    let tiny = dir.join("tiny.xyz");
    std::fs::write(
        &tiny,
        "x y z\n1e-40 0 0\n2e-40 1e-41 0\n3e-40 0 1e-39\n0 0 0\n5e-41 2e-40 3e-40\n",
    )
    .expect("write");
    let o = pcresample().args(["info", "--json"]).arg(&tiny).output().expect("run");
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["points"], 5, "{v}");
    let huge = dir.join("huge.xyz");
    std::fs::write(&huge, "x y z\n1e300 0 0\n-1e300 1 0\n0 0 1\n0 5 0\n").expect("write");
    let o = pcresample().args(["info"]).arg(&huge).output().expect("run");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("past f32's range") && !stderr(&o).contains("panicked"),
        "{}",
        stderr(&o)
    );
    // The GPU path builds the same (degenerate) graph as the CPU for the tiny cloud.
    if let Some(ctx) = crate::common::gpu() {
        let t = pcresample::io::read(&tiny, &Default::default()).expect("read");
        let cloud = t.cloud().expect("cloud");
        let config = pcresample::GraphConfig {
            kind: pcresample::GraphKind::knn(2),
            ..Default::default()
        };
        let cpu = pcresample::graph::cpu::build_graph(&cloud, &config).expect("cpu graph");
        let gpu = pcresample::graph::gpu::build_graph_gpu(&ctx, &cloud, &config)
            .and_then(|g| g.read())
            .expect("gpu graph");
        assert_eq!(cpu.len(), 5);
        assert_eq!(gpu.len(), 5);
        for i in 0..5 {
            assert_eq!(cpu.row(i).neighbors.len(), 2, "row {i}");
            assert_eq!(gpu.row(i).neighbors.len(), 2, "row {i}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_interrupted_out_of_core_lod_leaves_no_buckets() {
    let dir = temp_dir("signal-lod");
    let input = dir.join("city.ply");
    let o = pcresample()
        .args(["-q", "generate", "city", "--points", "1000000", "-o"])
        .arg(&input)
        .output()
        .expect("generate");
    assert!(o.status.success(), "{}", stderr(&o));
    let mut child = pcresample()
        .args(["-q", "lod", "--tile-points", "50000", "-o"])
        .arg(dir.join("city.copc.laz"))
        .arg(&input)
        .spawn()
        .expect("spawn");
    assert!(
        wait_for(&dir, ".city.copc.laz.lod-", 120),
        "the octree's buckets never appeared"
    );
    let pid = i32::try_from(child.id()).expect("pid");
    // SAFETY: sends a signal to the child this test spawned and still owns.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0, "kill");
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130), "exit status {status:?}");
    assert_eq!(others(&dir, &["city.ply"]), Vec::<String>::new(), "left behind");
    let _ = std::fs::remove_dir_all(&dir);
}
