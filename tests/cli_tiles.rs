//! Tiled runs from the command line: `resample --tile-points` (and `--memory`, which tiles
//! an input too large for it) writes the in-memory run's file byte for byte, on a
//! 2M-point generated city and on a real LAS scan; `pcresample tiles plan / sigma / run /
//! finish` as separate jobs write it too; missing, damaged and foreign tile results are
//! refused by name; `score` and `denoise` in tiles write the in-memory files; what a tiled
//! run does not do (or `--device gpu`) is a usage error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn pcresample() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pcresample"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pcresample-cli-tiles-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn run(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = pcresample();
    c.arg("-q").args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().expect("run")
}

fn ok(o: &Output, what: &str) {
    assert!(o.status.success(), "{what}: {}", String::from_utf8_lossy(&o.stderr));
}

fn same_file(a: &Path, b: &Path) {
    let (x, y) = (std::fs::read(a).expect("a"), std::fs::read(b).expect("b"));
    assert!(!x.is_empty(), "{} is empty", a.display());
    assert!(x == y, "{} and {} differ", a.display(), b.display());
}

/// `tiles plan`, then every tile's `sigma` and `run` (in reverse order: jobs run in any
/// order), then `finish` to `out`. Returns the plan's path and its tile count.
fn tile_jobs(input: &Path, dir: &Path, tile_points: &str, extra: &[&str], out: &Path) -> (PathBuf, usize) {
    let plan = dir.join("plan.json");
    let mut args = vec!["tiles", "plan", "--tile-points", tile_points];
    args.extend_from_slice(extra);
    args.push("-o");
    ok(&run(&args, &[&plan, input]), "tiles plan");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&plan).expect("plan")).expect("JSON");
    let n = v["tiles"].as_array().expect("tiles").len();
    for pass in ["sigma", "run"] {
        for t in (0..n).rev() {
            ok(&run(&["tiles", pass, "--tile", &t.to_string()], &[&plan]), pass);
        }
    }
    ok(&run(&["tiles", "finish", "-o"], &[out, &plan]), "tiles finish");
    (plan, n)
}

#[test]
fn tiled_resample_writes_the_in_memory_file_on_2m_points() {
    let dir = temp_dir("2m");
    let city = dir.join("city.ply");
    ok(
        &run(&["generate", "city", "--points", "2000000", "-o"], &[&city]),
        "generate",
    );
    let (mem, tiled, auto) = (dir.join("mem.ply"), dir.join("tiled.ply"), dir.join("auto.ply"));
    ok(
        &run(&["resample", "--device", "cpu", "-o"], &[&mem, &city]),
        "in memory",
    );
    ok(
        &run(&["resample", "--tile-points", "300000", "-o"], &[&tiled, &city]),
        "tiled",
    );
    same_file(&mem, &tiled);
    // A budget the in-memory job would not fit tiles the input unasked, with a warning.
    let o = pcresample()
        .args(["resample", "--memory", "64M", "-o"])
        .arg(&auto)
        .arg(&city)
        .output()
        .expect("run");
    ok(&o, "--memory");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("running in tiles"), "{err}");
    assert!(!err.contains("more than --memory"), "64M holds the tiled run: {err}");
    same_file(&mem, &auto);
    std::fs::remove_dir_all(dir).ok();
}

/// A budget below what even the tiled run holds (the whole cloud's scores and sample) is
/// said, and the run still writes the in-memory file.
#[test]
fn a_budget_below_the_tiled_runs_floor_is_warned_of() {
    let dir = temp_dir("floor");
    let city = dir.join("city.ply");
    ok(
        &run(&["generate", "city", "--points", "300000", "-o"], &[&city]),
        "generate",
    );
    let (mem, small) = (dir.join("mem.ply"), dir.join("small.ply"));
    ok(
        &run(&["resample", "--device", "cpu", "-o"], &[&mem, &city]),
        "in memory",
    );
    // Not quiet: the warnings are the point.
    let o = pcresample()
        .args(["resample", "--memory", "2M", "-o"])
        .arg(&small)
        .arg(&city)
        .output()
        .expect("run");
    ok(&o, "--memory 2M");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("city.ply: even in tiles the job holds at least") && err.contains("over the budget of 2 MiB"),
        "{err}"
    );
    same_file(&mem, &small);
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn tile_jobs_write_the_in_memory_file() {
    let dir = temp_dir("jobs");
    let city = dir.join("city.ply");
    ok(
        &run(&["generate", "city", "--points", "150000", "-o"], &[&city]),
        "generate",
    );
    let (mem, fin) = (dir.join("mem.ply"), dir.join("fin.ply"));
    let opts = ["--ratio", "0.02", "--sampler", "distinct", "--seed", "5"];
    let mut args = vec!["resample", "--device", "cpu"];
    args.extend_from_slice(&opts);
    args.push("-o");
    ok(&run(&args, &[&mem, &city]), "in memory");
    let (plan, n) = tile_jobs(&city, &dir, "20000", &opts, &fin);
    assert!(n >= 5, "{n} tiles");
    same_file(&mem, &fin);
    // A retried job replaces its result; finish gives the same file again.
    ok(&run(&["tiles", "run", "--tile", "2"], &[&plan]), "retry");
    ok(&run(&["tiles", "finish", "-o"], &[&fin, &plan]), "finish again");
    same_file(&mem, &fin);
    let tiles = dir.join("plan.tiles");
    // Each sigma pass keeps its grid's order for the tile's second pass; an order that is
    // not the tile's (entries swapped, cut short, another tile's) is sorted again, so the
    // file stays the same.
    let order = |t: usize| tiles.join(format!("tile-{t:05}.order"));
    for t in 0..n {
        assert!(order(t).is_file(), "tile {t} kept no order");
    }
    let mut swapped = std::fs::read(order(2)).expect("order");
    let len = swapped.len();
    let (a, b) = (swapped[len - 8..len - 4].to_vec(), swapped[len - 4..].to_vec());
    swapped[len - 8..len - 4].copy_from_slice(&b);
    swapped[len - 4..].copy_from_slice(&a);
    std::fs::write(order(2), swapped).expect("swap");
    let cut = std::fs::read(order(3)).expect("order");
    std::fs::write(order(3), &cut[..cut.len() - 4]).expect("cut");
    std::fs::copy(order(1), order(4)).expect("copy");
    for t in ["2", "3", "4"] {
        ok(&run(&["tiles", "run", "--tile", t], &[&plan]), "run with a bad order");
    }
    ok(
        &run(&["tiles", "finish", "-o"], &[&fin, &plan]),
        "finish after bad orders",
    );
    same_file(&mem, &fin);
    // A damaged result names its tile and file.
    let scores = tiles.join("tile-00003.scores");
    let mut bytes = std::fs::read(&scores).expect("scores");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 1;
    std::fs::write(&scores, &bytes).expect("damage");
    let o = run(&["tiles", "finish", "-o"], &[&fin, &plan]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("tile 3") && err.contains("damaged"),
        "{err}"
    );
    assert!(err.contains("tile-00003.scores"), "{err}");
    // A missing result says which job to run.
    std::fs::remove_file(&scores).expect("remove");
    let o = run(&["tiles", "finish", "-o"], &[&fin, &plan]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("tiles run PLAN --tile 3"), "{err}");
    // `run` needs every tile's sigma pass.
    std::fs::remove_file(tiles.join("tile-00001.sigma")).expect("remove");
    let o = run(&["tiles", "run", "--tile", "3"], &[&plan]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("tiles sigma PLAN --tile 1"), "{err}");
    // A result of another plan is refused.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).expect("dir");
    let other_plan = other.join("plan.json");
    ok(
        &run(
            &["tiles", "plan", "--tile-points", "30000", "-o"],
            &[&other_plan, &city],
        ),
        "plan",
    );
    ok(&run(&["tiles", "sigma", "--tile", "0"], &[&other_plan]), "sigma");
    std::fs::copy(
        other.join("plan.tiles/tile-00000.sigma"),
        tiles.join("tile-00000.sigma"),
    )
    .expect("copy");
    let o = run(&["tiles", "run", "--tile", "0"], &[&plan]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("another plan"), "{err}");
    // A tile past the plan.
    let o = run(&["tiles", "sigma", "--tile", "999"], &[&plan]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("999"), "{err}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn what_tiles_do_not_do_is_a_usage_error() {
    let dir = temp_dir("usage");
    let city = dir.join("city.ply");
    ok(
        &run(&["generate", "city", "--points", "5000", "-o"], &[&city]),
        "generate",
    );
    let out = dir.join("o.ply");
    for (args, says) in [
        (vec!["--ratios", "0.01,0.02"], "--ratios is not run in tiles"),
        (vec!["--filter", "low-pass"], "needs the whole cloud in memory"),
        (vec!["--graph", "radius:0.5"], "needs the whole cloud in memory"),
    ] {
        let mut a = vec!["resample", "--tile-points", "1000"];
        a.extend_from_slice(&args);
        a.push("-o");
        let o = run(&a, &[&out, &city]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    // Tiles run on the CPU path: --device gpu is refused, not ignored.
    for args in [
        vec!["resample", "--tile-points", "1000", "--device", "gpu", "-o"],
        vec!["score", "--tile-points", "1000", "--device", "gpu", "-o"],
        vec!["resample", "--memory", "1K", "--device", "gpu", "-o"],
    ] {
        let o = run(&args, &[&out, &city]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("--device gpu runs in memory"), "{args:?}: {err}");
    }
    let o = run(
        &["tiles", "plan", "--tile-points", "1000", "--device", "gpu", "-o"],
        &[&dir.join("p.json"), &city],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("drop --device gpu"));
    for command in ["score", "denoise"] {
        let o = run(&[command, "--tile-points", "1000", "-o"], &[&dir.join("o.csv"), &city]);
        assert_eq!(o.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&o.stderr).contains("writes PLY or LAS/LAZ"));
    }
    let o = run(
        &["denoise", "--tile-points", "1000", "--graph", "radius:0.5", "-o"],
        &[&out, &city],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("denoises on a kNN graph"));
    let o = run(
        &["denoise", "--tile-points", "1000", "--device", "gpu", "-o"],
        &[&out, &city],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--device gpu runs in memory"));
    assert!(!out.exists(), "no output written");
    std::fs::remove_dir_all(dir).ok();
}

/// `score` and `denoise` in tiles write the in-memory file byte for byte: every point,
/// batch by batch (PLY), forced by --tile-points and chosen by --memory, with a fixed sigma
/// and another k too.
#[test]
fn tiled_score_and_denoise_write_the_in_memory_file() {
    let dir = temp_dir("score");
    let city = dir.join("city.ply");
    ok(
        &run(&["generate", "city", "--points", "400000", "-o"], &[&city]),
        "generate",
    );
    for (command, extra) in [
        ("score", vec![]),
        ("score", vec!["--filter", "high-pass", "--sigma", "0.05"]),
        ("denoise", vec![]),
        ("denoise", vec!["--graph", "knn:16", "--sigma", "0.05"]),
    ] {
        let (mem, tiled, auto) = (dir.join("mem.ply"), dir.join("tiled.ply"), dir.join("auto.ply"));
        let mut a = vec![command, "--device", "cpu"];
        a.extend_from_slice(&extra);
        a.push("-o");
        ok(&run(&a, &[&mem, &city]), "in memory");
        let mut a = vec![command, "--tile-points", "70000"];
        a.extend_from_slice(&extra);
        a.push("-o");
        ok(&run(&a, &[&tiled, &city]), "tiled");
        same_file(&mem, &tiled);
        let mut a = vec![command, "--memory", "16M"];
        a.extend_from_slice(&extra);
        a.push("-o");
        ok(&run(&a, &[&auto, &city]), "--memory");
        same_file(&mem, &auto);
    }
    // No bucket folder is left beside the output.
    let left: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn tiled_score_and_denoise_of_a_las_scan_write_the_in_memory_file() {
    if crate::common::no_shared_data() {
        return;
    }
    let input = crate::common::shared_data("autzen_trim.las");
    let dir = temp_dir("score-las");
    for (command, ext) in [
        ("score", "las"),
        ("score", "ply"),
        ("denoise", "laz"),
        ("denoise", "ply"),
    ] {
        let (mem, tiled) = (dir.join(format!("mem.{ext}")), dir.join(format!("tiled.{ext}")));
        ok(&run(&[command, "--device", "cpu", "-o"], &[&mem, &input]), "in memory");
        ok(
            &run(&[command, "--tile-points", "30000", "-o"], &[&tiled, &input]),
            "tiled",
        );
        same_file(&mem, &tiled);
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn tiled_resample_of_a_las_scan_writes_the_in_memory_file() {
    if crate::common::no_shared_data() {
        return;
    }
    let input = crate::common::shared_data("autzen_trim.las");
    let dir = temp_dir("las");
    let (mem, tiled, fin) = (dir.join("mem.las"), dir.join("tiled.las"), dir.join("fin.las"));
    ok(
        &run(&["resample", "--device", "cpu", "-o"], &[&mem, &input]),
        "in memory",
    );
    ok(
        &run(&["resample", "--tile-points", "2000000", "-o"], &[&tiled, &input]),
        "tiled",
    );
    same_file(&mem, &tiled);
    let (_, n) = tile_jobs(&input, &dir, "2000000", &[], &fin);
    eprintln!("autzen_trim.las: {n} tiles, the in-memory file");
    same_file(&mem, &fin);
    std::fs::remove_dir_all(dir).ok();
}
