//! The readers' mutation campaign: valid small files of every variant (the LAS/LAZ fixtures
//! of `tests/fixtures/las`, PLY ascii and binary both ways, PCD ascii, binary and
//! `binary_compressed`, CSV and XYZ text, and the shared COPC and pointwise LAZ scans when
//! ../shared/data is there), each mutated with seeded edits: bit flips, byte runs, truncation
//! at every header field, lying counts and offsets, huge dimensions, zero sizes, NaN and
//! infinite values, duplicated header lines, wrong magic. Every mutant is read in-process,
//! on a thread with a time bound, through `io::read` (whole, and with a box; COPC also by
//! depth) and `io::scan::scan` (the `info` path). Each read must return points or an
//! `Error::File` naming the file; never panic, never hang, and never hold more than
//! `ALLOWED_FACTOR` times the file's size (plus `SLACK`) at its peak, measured by the
//! counting allocator below (this binary's own, which is why the campaign is a test binary
//! of its own).
//!
//! `cargo test --test fuzz` runs the quick campaign (CI: a few thousand mutants, about a
//! minute); `scripts/fuzz.sh HOURS` the long one (`PCRESAMPLE_FUZZ_SECONDS`, a new seed per
//! round). A mutant that fails is written to `target/fuzz-failures/`; keep it as a
//! regression fixture in `tests/fixtures/fuzz/` (read by `regressions_stay_fixed`).

#![allow(clippy::cast_possible_truncation, reason = "test arithmetic on small, known values")]

use pcresample::generate::SplitMix;
use pcresample::io::{self, Bounds, ReadOptions};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::{Duration, Instant};

/// Bytes live now, and the most since the last reset.
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// A single request above this is refused (it would be the 48 GB of a lying count): the
/// refusal aborts the process, after one line naming the request.
const HARD_CAP: usize = 4 << 30;

struct Counting;

// SAFETY: forwards to the system allocator, adding bookkeeping only.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if layout.size() > HARD_CAP {
            refuse(layout.size());
            return std::ptr::null_mut();
        }
        // SAFETY: same layout as asked.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if layout.size() > HARD_CAP {
            refuse(layout.size());
            return std::ptr::null_mut();
        }
        // SAFETY: same layout as asked.
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `p` came from `alloc` with this layout.
        unsafe { System.dealloc(p, layout) }
    }
    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        if new > HARD_CAP {
            refuse(new);
            return std::ptr::null_mut();
        }
        // SAFETY: forwarded as received.
        let q = unsafe { System.realloc(p, layout, new) };
        if !q.is_null() {
            if new >= layout.size() {
                let now = LIVE.fetch_add(new - layout.size(), Ordering::Relaxed) + new - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                LIVE.fetch_sub(layout.size() - new, Ordering::Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// The case being read, for the line `refuse` writes (set before each read).
static CASE: Mutex<String> = Mutex::new(String::new());

fn refuse(size: usize) {
    use std::io::Write;
    let case = CASE.try_lock().map(|c| c.clone()).unwrap_or_default();
    let _ = writeln!(
        std::io::stderr(),
        "OVERSIZE ALLOCATION of {size} bytes refused while reading {case}"
    );
}

/// A read may hold this many times its file's size at its peak...
const ALLOWED_FACTOR: usize = 64;
/// ...plus this much (decoder state, thread pools, a batch of records).
const SLACK: usize = 64 << 20;
/// A read lasting longer than this is a hang.
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// Reads run one at a time (the allocator's peak is global).
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A valid seed file: name (its extension picks the reader) and bytes.
struct Seed {
    name: String,
    bytes: Vec<u8>,
}

fn lzf_literals(data: &[u8]) -> Vec<u8> {
    // LZF with literal runs only (a control byte of run length - 1 < 32, then the bytes):
    // valid input for the binary_compressed reader.
    let mut out = Vec::new();
    for run in data.chunks(32) {
        out.push((run.len() - 1) as u8);
        out.extend_from_slice(run);
    }
    out
}

fn seeds() -> Vec<Seed> {
    let mut v = Vec::new();
    let las_dir = repo().join("tests/fixtures/las");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&las_dir)
        .expect("tests/fixtures/las")
        .map(|e| e.expect("entry").path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("las" | "laz")))
        .collect();
    names.sort();
    for p in names {
        v.push(Seed {
            name: p.file_name().expect("name").to_string_lossy().into_owned(),
            bytes: std::fs::read(&p).expect("fixture"),
        });
    }
    let pts: Vec<[f32; 3]> = (0..40)
        .map(|i| [i as f32 * 0.5, (i * i % 17) as f32, -(i as f32)])
        .collect();
    let head = |fmt: &str| {
        format!(
            "ply\nformat {fmt} 1.0\ncomment seed\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n\
             property uchar red\nproperty ushort intensity\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
            pts.len()
        )
    };
    let mut ascii = head("ascii");
    let (mut le, mut be) = (
        head("binary_little_endian").into_bytes(),
        head("binary_big_endian").into_bytes(),
    );
    for (i, p) in pts.iter().enumerate() {
        ascii.push_str(&format!("{} {} {} {} {}\n", p[0], p[1], p[2], i % 256, i * 300));
        for c in p {
            le.extend_from_slice(&c.to_le_bytes());
            be.extend_from_slice(&c.to_be_bytes());
        }
        le.push((i % 256) as u8);
        be.push((i % 256) as u8);
        le.extend_from_slice(&((i * 300) as u16).to_le_bytes());
        be.extend_from_slice(&((i * 300) as u16).to_be_bytes());
    }
    ascii.push_str("3 0 1 2\n");
    le.extend_from_slice(&[3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    be.extend_from_slice(&[3, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 2]);
    v.push(Seed {
        name: "ascii.ply".into(),
        bytes: ascii.into_bytes(),
    });
    v.push(Seed {
        name: "little.ply".into(),
        bytes: le,
    });
    v.push(Seed {
        name: "big.ply".into(),
        bytes: be,
    });
    let pcd_head = |data: &str| {
        format!(
            "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH {}\nHEIGHT 1\n\
             VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {data}\n",
            pts.len(),
            pts.len()
        )
    };
    let mut pcd_ascii = pcd_head("ascii");
    let mut pcd_bin = pcd_head("binary").into_bytes();
    let mut fields = vec![Vec::new(); 4];
    for (i, p) in pts.iter().enumerate() {
        pcd_ascii.push_str(&format!("{} {} {} {}\n", p[0], p[1], p[2], i * 70_000));
        for (k, c) in p.iter().enumerate() {
            pcd_bin.extend_from_slice(&c.to_le_bytes());
            fields[k].extend_from_slice(&c.to_le_bytes());
        }
        pcd_bin.extend_from_slice(&((i * 70_000) as u32).to_le_bytes());
        fields[3].extend_from_slice(&((i * 70_000) as u32).to_le_bytes());
    }
    let raw: Vec<u8> = fields.concat();
    let packed = lzf_literals(&raw);
    let mut pcd_lzf = pcd_head("binary_compressed").into_bytes();
    pcd_lzf.extend_from_slice(&(packed.len() as u32).to_le_bytes());
    pcd_lzf.extend_from_slice(&(raw.len() as u32).to_le_bytes());
    pcd_lzf.extend_from_slice(&packed);
    v.push(Seed {
        name: "ascii.pcd".into(),
        bytes: pcd_ascii.into_bytes(),
    });
    v.push(Seed {
        name: "binary.pcd".into(),
        bytes: pcd_bin,
    });
    v.push(Seed {
        name: "lzf.pcd".into(),
        bytes: pcd_lzf,
    });
    let mut csv = String::from("x,y,z,intensity\n");
    let mut xyz = String::from("# a comment\n");
    for (i, p) in pts.iter().enumerate() {
        csv.push_str(&format!("{},{},{},{}\n", p[0], p[1], p[2], i));
        xyz.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
    }
    v.push(Seed {
        name: "points.csv".into(),
        bytes: csv.into_bytes(),
    });
    v.push(Seed {
        name: "points.xyz".into(),
        bytes: xyz.into_bytes(),
    });
    let f32s: Vec<u8> = pts.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    v.push(Seed {
        name: "points.f32".into(),
        bytes: f32s,
    });
    let shared = repo().join("../shared/data");
    for name in ["test.laz", "1.2-with-color.copc.laz"] {
        if let Ok(bytes) = std::fs::read(shared.join(name)) {
            v.push(Seed {
                name: name.into(),
                bytes,
            });
        }
    }
    v
}

/// Offsets of the LAS header fields (start of each), and for LAZ the chunk-table offset.
const LAS_FIELDS: [usize; 24] = [
    0, 4, 6, 8, 24, 26, 90, 94, 96, 100, 104, 105, 107, 111, 131, 155, 179, 227, 235, 243, 247, 255, 375, 429,
];

/// Header lines of a text header (PLY, PCD), as byte ranges.
fn header_lines(b: &[u8]) -> Vec<(usize, usize)> {
    let end = b
        .windows(10)
        .position(|w| w == b"end_header")
        .or_else(|| b.windows(5).position(|w| w == b"DATA "))
        .map_or(b.len().min(400), |e| e + 10);
    let mut out = Vec::new();
    let mut at = 0;
    while at < end.min(b.len()) {
        let e = b[at..].iter().position(|&c| c == b'\n').map_or(b.len(), |k| at + k + 1);
        out.push((at, e));
        at = e;
    }
    out
}

/// One seeded mutation of `seed`; returns the mutant and what was done.
fn mutate(seed: &Seed, rng: &mut SplitMix) -> (Vec<u8>, String) {
    let mut b = seed.bytes.clone();
    let len = b.len().max(1) as u64;
    let las = seed.bytes.starts_with(b"LASF");
    let lines = if las { Vec::new() } else { header_lines(&b) };
    let kind = rng.below(11);
    let what = match kind {
        0 => {
            let n = 1 + rng.below(8);
            for _ in 0..n {
                let at = rng.below(len) as usize;
                if let Some(v) = b.get_mut(at) {
                    *v ^= 1 << rng.below(8);
                }
            }
            format!("{n} bit flips")
        }
        1 => {
            let at = rng.below(len) as usize;
            let run = 1 + rng.below(64) as usize;
            let v = [0u8, 0xff, rng.next_u64() as u8][rng.below(3) as usize];
            let end = (at + run).min(b.len());
            b[at.min(end)..end].fill(v);
            format!("run of {run} x {v:#04x} at {at}")
        }
        2 => {
            let at = if las {
                LAS_FIELDS[rng.below(LAS_FIELDS.len() as u64) as usize] + rng.below(3) as usize
            } else if !lines.is_empty() && rng.below(2) == 0 {
                let (s, e) = lines[rng.below(lines.len() as u64) as usize];
                s + rng.below((e - s) as u64 + 1) as usize
            } else {
                rng.below(len) as usize
            };
            b.truncate(at.min(b.len()));
            format!("truncated at {at}")
        }
        3 | 4 if las => {
            // Lying counts and offsets, zero sizes, huge values in the header fields.
            let fields: [(usize, usize); 12] = [
                (94, 2),
                (96, 4),
                (100, 4),
                (105, 2),
                (107, 4),
                (235, 8),
                (243, 4),
                (247, 8),
                (375 + 54 + 40, 8),
                (375 + 54 + 48, 8),
                (375 + 54 + 24, 8),
                (24, 2),
            ];
            let (at, size) = fields[rng.below(fields.len() as u64) as usize];
            let old = b.get(at..at + size).map_or(0, |s| {
                let mut w = [0u8; 8];
                w[..size].copy_from_slice(s);
                u64::from_le_bytes(w)
            });
            let v: u64 = match rng.below(7) {
                0 => 0,
                1 => u64::MAX,
                2 => u64::from(u32::MAX),
                3 => old.wrapping_add(1),
                4 => old.wrapping_sub(1),
                5 => 1 << 31,
                _ => rng.next_u64() % (len * 2),
            };
            if let Some(s) = b.get_mut(at..at + size) {
                s.copy_from_slice(&v.to_le_bytes()[..size]);
            }
            // The LAZ chunk-table offset and the laszip VLR's chunk size too, sometimes.
            if seed.name.ends_with(".laz") && rng.below(2) == 0 {
                let off = u32::from_le_bytes(b[96..100].try_into().unwrap_or_default()) as usize;
                let t = [-1i64, 0, len as i64 * 4, len as i64 - 8, i64::MAX][rng.below(5) as usize];
                if let Some(s) = b.get_mut(off..off + 8) {
                    s.copy_from_slice(&t.to_le_bytes());
                }
            }
            format!("header field at {at} ({size} bytes) = {v}")
        }
        3 | 4 if !lines.is_empty() => {
            // A number in a header line replaced: lying counts, huge dimensions, zero sizes.
            let (s, e) = lines[rng.below(lines.len() as u64) as usize];
            let line = String::from_utf8_lossy(&b[s..e]).into_owned();
            let words: Vec<&str> = line.split_whitespace().collect();
            let k = rng.below(words.len().max(1) as u64) as usize;
            let v = [
                "0",
                "-1",
                "4294967295",
                "4294967296",
                "1000000000000",
                "1e20",
                "nan",
                "3",
            ][rng.below(8) as usize];
            let mut new: Vec<String> = words.iter().map(|w| (*w).to_owned()).collect();
            if let Some(w) = new.get_mut(k) {
                *w = v.to_owned();
            }
            let new = new.join(" ") + "\n";
            b.splice(s..e, new.bytes());
            format!("header line `{}` -> `{}`", line.trim(), new.trim())
        }
        5 => {
            // NaN and infinite values: in text, as words; in binary, f32/f64 bit patterns.
            let text = !las && !seed.name.ends_with(".f32") && std::str::from_utf8(&b).is_ok();
            if text {
                let s = String::from_utf8_lossy(&b).into_owned();
                let at = rng.below(len) as usize;
                let cut = s.char_indices().map(|(i, _)| i).find(|&i| i >= at).unwrap_or(s.len());
                let word = ["nan", "inf", "-inf", "NaN", "1e400"][rng.below(5) as usize];
                b = format!("{}{word} {}", &s[..cut], &s[cut..]).into_bytes();
                format!("`{word}` at {cut}")
            } else {
                let at = (rng.below(len) as usize) & !3;
                let v: [u8; 4] =
                    [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX][rng.below(4) as usize].to_le_bytes();
                if let Some(s) = b.get_mut(at..at + 4) {
                    s.copy_from_slice(&v);
                }
                // LAS scale factors and offsets.
                if las && rng.below(2) == 0 {
                    let f = 131 + 8 * rng.below(6) as usize;
                    let x = [f64::NAN, f64::INFINITY, 0.0, 1e300][rng.below(4) as usize];
                    b[f..f + 8].copy_from_slice(&x.to_le_bytes());
                }
                format!("non-finite bits at {at}")
            }
        }
        6 if !lines.is_empty() => {
            let (s, e) = lines[rng.below(lines.len() as u64) as usize];
            let line = b[s..e].to_vec();
            b.splice(s..s, line.iter().copied());
            format!("header line `{}` duplicated", String::from_utf8_lossy(&line).trim())
        }
        7 => {
            let n = 1 + rng.below(4) as usize;
            for k in 0..n.min(b.len()) {
                b[k] = rng.next_u64() as u8;
            }
            format!("magic: first {n} bytes replaced")
        }
        8 => {
            // A block of bytes moved elsewhere (offsets that point at the wrong data).
            let at = rng.below(len) as usize;
            let n = (1 + rng.below(256) as usize).min(b.len() - at.min(b.len()));
            let block: Vec<u8> = b[at.min(b.len())..at.min(b.len()) + n].to_vec();
            let to = rng.below(len) as usize;
            b.splice(to.min(b.len())..to.min(b.len()), block);
            format!("{n} bytes from {at} inserted at {to}")
        }
        9 => {
            let at = rng.below(len) as usize;
            let n = 1 + rng.below(64) as usize;
            let end = (at + n).min(b.len());
            b.drain(at.min(end)..end);
            format!("{n} bytes removed at {at}")
        }
        _ => {
            let at = rng.below(len) as usize;
            b.truncate(at);
            format!("truncated at {at}")
        }
    };
    (b, what)
}

/// What one read did wrong, if anything.
fn check_read(path: &Path, options: ReadOptions, scan: bool, file_len: usize) -> Result<(), String> {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
    let (tx, rx) = mpsc::channel();
    let p = path.to_path_buf();
    let base = LIVE.load(Ordering::Relaxed);
    PEAK.store(base, Ordering::Relaxed);
    std::thread::spawn(move || {
        let got = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            if scan {
                let mut n = 0;
                io::scan::scan(&p, &options, &mut |t| {
                    n += t.len();
                    Ok(())
                })
                .map(|()| n)
            } else {
                io::read(&p, &options).map(|t| t.len())
            }
        }));
        let _ = tx.send(got.map_err(|e| {
            e.downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| e.downcast_ref::<String>().cloned())
                .unwrap_or_default()
        }));
    });
    let got = rx
        .recv_timeout(TIME_LIMIT)
        .map_err(|_| format!("no answer within {TIME_LIMIT:?} (a hang)"))?;
    let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
    match got {
        Err(panic) => return Err(format!("panicked: {panic}")),
        Ok(Err(e)) => {
            let name = path.file_name().expect("name").to_string_lossy().into_owned();
            if !matches!(e, pcresample::Error::File { .. }) || !e.to_string().contains(&name) {
                return Err(format!("an error that is not Error::File naming the file: {e:?}"));
            }
        }
        Ok(Ok(_)) => {}
    }
    let allowed = ALLOWED_FACTOR * file_len + SLACK;
    if peak > allowed {
        return Err(format!(
            "held {peak} bytes at its peak, more than {allowed} for a {file_len}-byte file"
        ));
    }
    Ok(())
}

/// The reads of one mutant: whole; with a box (batch paths); the info scan; COPC by depth.
fn check_all(path: &Path, file_len: usize) -> Result<(), String> {
    let boxed = ReadOptions {
        bounds: Bounds::parse("-1e12,-1e12,-1e12,1e12,1e12,1e12").ok(),
        ..Default::default()
    };
    check_read(path, ReadOptions::default(), false, file_len)?;
    check_read(path, boxed.clone(), false, file_len)?;
    check_read(path, ReadOptions::default(), true, file_len)?;
    if path.to_string_lossy().ends_with(".copc.laz") {
        let deep = ReadOptions {
            max_depth: Some(1),
            ..boxed
        };
        check_read(path, deep, false, file_len)?;
    }
    Ok(())
}

/// Runs mutants of every seed until `budget` mutants or `deadline`; returns (tried, failures).
fn campaign(seed: u64, budget: usize, deadline: Instant) -> (usize, Vec<String>) {
    let seeds = seeds();
    let dir = std::env::temp_dir().join(format!("pcresample-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let keep = repo().join("target/fuzz-failures");
    let mut rng = SplitMix::new(seed);
    let mut failures = Vec::new();
    let mut tried = 0;
    while tried < budget && Instant::now() < deadline {
        let s = &seeds[tried % seeds.len()];
        let (bytes, what) = mutate(s, &mut rng);
        // The seed's name keeps the extension the reader goes by (".copc.laz" included).
        let path = dir.join(format!("m{tried}-{}", s.name));
        std::fs::write(&path, &bytes).expect("write");
        *CASE.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = format!("{} ({what})", path.display());
        if std::env::var_os("PCRESAMPLE_FUZZ_TRACE").is_some() {
            // Each case before its read: the last line names what a crash (an abort) was reading.
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "case {tried}: {} ({what})", s.name);
            std::fs::copy(&path, std::env::temp_dir().join("pcresample-fuzz-last")).expect("copy");
        }
        if let Err(why) = check_all(&path, bytes.len()) {
            std::fs::create_dir_all(&keep).expect("dir");
            let kept = keep.join(format!("seed{seed}-m{tried}-{}", s.name));
            std::fs::write(&kept, &bytes).expect("keep");
            failures.push(format!("{} from {} ({what}): {why}", kept.display(), s.name));
        }
        let _ = std::fs::remove_file(&path);
        tried += 1;
    }
    let _ = std::fs::remove_dir_all(&dir);
    (tried, failures)
}

/// The quick campaign (CI), or the long one when PCRESAMPLE_FUZZ_SECONDS is set
/// (`scripts/fuzz.sh`), which prints its figures for the README.
#[test]
fn mutation_campaign() {
    let long = std::env::var("PCRESAMPLE_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok());
    let seed = std::env::var("PCRESAMPLE_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20_261_216);
    let t = Instant::now();
    let (tried, failures) = match long {
        Some(secs) => campaign(seed, usize::MAX, t + Duration::from_secs(secs)),
        None => campaign(seed, 6_000, t + Duration::from_secs(100)),
    };
    let line = format!(
        "mutation campaign (seed {seed}): {tried} mutants, {} reads each, in {:.1} s: {} failures",
        "3-4",
        t.elapsed().as_secs_f64(),
        failures.len()
    );
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
    assert!(
        tried >= 1_000 || long.is_some(),
        "{line}: too few mutants for the quick run"
    );
    assert!(failures.is_empty(), "{line}:\n{}", failures.join("\n"));
}

/// Every input that once failed (tests/fixtures/fuzz) is read with the same checks.
#[test]
fn regressions_stay_fixed() {
    let dir = repo().join("tests/fixtures/fuzz");
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return;
    };
    let mut failures = Vec::new();
    for e in entries {
        let path = e.expect("entry").path();
        if path.extension().is_some_and(|x| x == "md") {
            continue;
        }
        let len = std::fs::metadata(&path).map_or(0, |m| m.len() as usize);
        if let Err(why) = check_all(&path, len) {
            failures.push(format!("{}: {why}", path.display()));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
