//! Golden outputs: `pcresample resample` on every real scan, with the default options (the
//! covariance filter and the blue-noise sampler), with `--sampler stratified` (the default
//! before blue-noise) and with `--sampler distinct --filter high-pass` (the defaults before
//! both, on the same kNN k = 10 graph) on the CPU path
//! and a fixed seed, writes files whose digests are pinned in `tests/golden/resample.txt`. A refactor must leave every byte of them as it was; a change
//! of behaviour that is meant (a new default, a fixed bug) renews the digests with
//! `PCRESAMPLE_BLESS=1` and says so in its commit.

use super::common::{no_shared_data, shared_data};
use std::collections::BTreeMap;
use std::process::Command;

/// The scans in ../shared/data that `resample` reads (all of them but the README).
const SCANS: &[&str] = &[
    "1.2-with-color.copc.laz",
    "autzen_trim.las",
    "bun000.ply",
    "bun_zipper.ply",
    "bun_zipper_res2.ply",
    "bun_zipper_res3.ply",
    "bun_zipper_res4.ply",
    "bunny.pcd",
    "happyStandRight_0.ply",
    "igea.ply",
    "milk_cartoon_all_small_clorox.pcd",
    "milk_color.pcd",
    "region_growing_rgb_tutorial.pcd",
    "room_scan1.pcd",
    "table_scene_mug_stereo_textured.pcd",
    "test.laz",
    "zurich.laz",
];

/// 64-bit FNV-1a of a file's bytes.
fn digest(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn golden_path() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/resample.txt")
}

/// The runs pinned: (key prefix, extra arguments).
const VARIANTS: &[(&str, &[&str])] = &[
    ("", &[]),
    ("stratified:", &["--sampler", "stratified"]),
    ("distinct:", &["--sampler", "distinct", "--filter", "high-pass"]),
];

/// `scan digest` lines (`stratified:scan digest`, `distinct:scan digest` for the others).
fn read_golden() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(golden_path()).unwrap_or_default();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| l.split_once(' '))
        .map(|(k, v)| (k.to_string(), v.trim().to_string()))
        .collect()
}

#[test]
fn resample_outputs_are_byte_for_byte_the_pinned_ones() {
    if no_shared_data() {
        return;
    }
    let dir = std::env::temp_dir().join(format!("pcresample-golden-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let mut got = BTreeMap::new();
    for (prefix, extra) in VARIANTS {
        for scan in SCANS {
            let out = dir.join(format!("{scan}.ply"));
            let run = Command::new(env!("CARGO_BIN_EXE_pcresample"))
                .args(["-q", "resample", "--device", "cpu", "--seed", "7"])
                .args(*extra)
                .arg("-o")
                .arg(&out)
                .arg(shared_data(scan))
                .output()
                .expect("run pcresample");
            assert!(
                run.status.success(),
                "resample {scan} {extra:?}: {}",
                String::from_utf8_lossy(&run.stderr)
            );
            let bytes = std::fs::read(&out).expect("output");
            got.insert(format!("{prefix}{scan}"), format!("{:016x}", digest(&bytes)));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    if std::env::var("PCRESAMPLE_BLESS").as_deref() == Ok("1") {
        let mut text = String::from(
            "# FNV-1a 64 of `pcresample -q resample --device cpu --seed 7 -o OUT.ply SCAN`\n\
             # (stratified:SCAN: with --sampler stratified; distinct:SCAN: with --sampler\n\
             # distinct --filter high-pass; tests/golden.rs;\n\
             # renew with PCRESAMPLE_BLESS=1 only for a meant change)\n",
        );
        for (scan, d) in &got {
            text += &format!("{scan} {d}\n");
        }
        std::fs::write(golden_path(), text).expect("write the digests");
        return;
    }
    let want = read_golden();
    let changed: Vec<String> = got
        .iter()
        .filter(|(scan, d)| want.get(*scan) != Some(d))
        .map(|(scan, d)| format!("{scan}: {d}, pinned {}", want.get(scan).map_or("none", String::as_str)))
        .collect();
    assert!(
        changed.is_empty(),
        "resample's output changed for {} scan(s) (a refactor must not change a byte; renew \
         with PCRESAMPLE_BLESS=1 only for a meant change):\n{}",
        changed.len(),
        changed.join("\n")
    );
}
