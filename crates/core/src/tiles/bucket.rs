//! The tiles' buckets: one more streaming pass sorts every point into its tile's file and
//! into the files of the tiles whose halo holds it, so each tile pass reads its own points
//! instead of the whole input (without buckets each tile scans the input: T scans a pass).
//! A bucket holds its points in input order: recentred f32 coordinates and the input
//! index (u32 when the plan has fewer than 2^32 points, else u64: 16 or 20 bytes a point),
//! then a footer with the plan's hash, the tile, the count, the halo radius it was cut
//! with and the record's size. Beside it, a tile's first pass keeps its grid's order (4
//! bytes a point) so that the second pass skips the sort.

use super::files::plan_hash;
use super::plan::{recentre, Plan};
use super::region::Region;
use crate::error::Result;
use crate::graph::cpu::memory::{filled, reserved};
use crate::io::bad;
use crate::io::progress::Progress;
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"PCRPTS01";
/// Bytes of a record with a u64 index (the only size before the footer named it).
const WIDE: usize = 20;
const FOOTER: usize = 40;
/// Tiles written by one pass over the input (open files).
const TILES_PER_PASS: usize = 512;
/// Points a worker places at a time.
const CHUNK: usize = 1 << 14;

/// The bucket file of tile `t` in `dir`.
pub fn bucket_file(dir: &Path, t: usize) -> PathBuf {
    dir.join(format!("tile-{t:05}.points"))
}

/// Sorts the plan's points into one bucket per tile in `dir` (created if needed), each
/// tile's own points and those within `plan.halo` of its cells. One pass over the input
/// per 512 tiles; `progress` moves over the passes.
pub fn split(plan: &Plan, dir: &Path, progress: &Progress) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| bad(dir, e))?;
    let t = std::time::Instant::now();
    let region = Region::new(plan.layout(), plan.level, &plan.tiles);
    let borders = region.borders(plan.halo);
    let hash = plan_hash(plan);
    let t_count = plan.tiles.len();
    let passes = t_count.div_ceil(TILES_PER_PASS);
    let record = record_size(plan);
    for (pass, first) in (0..t_count).step_by(TILES_PER_PASS).enumerate() {
        let last = (first + TILES_PER_PASS).min(t_count);
        let buffer = (64usize << 20) / (last - first);
        let mut out = Vec::with_capacity(last - first);
        for t in first..last {
            let path = bucket_file(dir, t);
            let file = std::fs::File::create(&path).map_err(|e| bad(&path, e))?;
            out.push((
                path,
                std::io::BufWriter::with_capacity(buffer.clamp(16 << 10, 1 << 20), file),
                0u64,
            ));
        }
        let mut base = 0u64;
        let options = plan.read.options(&Progress::default());
        plan.scan(&options, &mut |batch| {
            // Each chunk's records per tile, in parallel; then written in input order.
            let chunks: Vec<Vec<Vec<u8>>> = batch
                .xyz
                .par_chunks(CHUNK)
                .enumerate()
                .map(|(c, points)| {
                    let mut records = vec![Vec::new(); last - first];
                    let mut halos = Vec::new();
                    for (j, p) in points.iter().enumerate() {
                        let q = recentre(p, plan.origin);
                        let index = base + (c * CHUNK + j) as u64;
                        let own = region.tiles_of(&borders, q, &mut halos);
                        for &t in std::iter::once(&own).chain(&halos) {
                            let t = t as usize;
                            if (first..last).contains(&t) {
                                let r = &mut records[t - first];
                                for v in q {
                                    r.extend_from_slice(&v.to_le_bytes());
                                }
                                if record == WIDE {
                                    r.extend_from_slice(&index.to_le_bytes());
                                } else {
                                    #[allow(clippy::cast_possible_truncation, reason = "the plan has < 2^32 points")]
                                    r.extend_from_slice(&(index as u32).to_le_bytes());
                                }
                            }
                        }
                    }
                    records
                })
                .collect();
            for records in chunks {
                for ((path, w, n), r) in out.iter_mut().zip(records) {
                    w.write_all(&r).map_err(|e| bad(path, e))?;
                    *n += (r.len() / record) as u64;
                }
            }
            base += batch.xyz.len() as u64;
            Ok(())
        })?;
        for (t, (path, mut w, n)) in (first..).zip(out) {
            let mut foot = Vec::with_capacity(FOOTER);
            foot.extend_from_slice(MAGIC);
            foot.extend_from_slice(&hash.to_le_bytes());
            foot.extend_from_slice(&(t as u64).to_le_bytes());
            foot.extend_from_slice(&n.to_le_bytes());
            foot.extend_from_slice(&plan.halo.to_le_bytes());
            #[allow(clippy::cast_possible_truncation, reason = "16 or 20")]
            foot.extend_from_slice(&(record as u32).to_le_bytes());
            w.write_all(&foot).and_then(|()| w.flush()).map_err(|e| bad(&path, e))?;
        }
        progress.at(pass + 1, passes);
    }
    log::debug!("splitting: {t_count} buckets in {:.2} s", t.elapsed().as_secs_f64());
    Ok(())
}

/// Bytes a record takes in `plan`'s buckets: a u32 index below 2^32 points, else u64.
fn record_size(plan: &Plan) -> usize {
    if plan.points <= u64::from(u32::MAX) {
        16
    } else {
        WIDE
    }
}

/// A bucket's points (input order), their input indices, and its halo radius.
pub(crate) type Bucket = (Vec<[f32; 3]>, Vec<u64>, f32);

/// Tile `t`'s bucket in `dir`: its points (input order), their input indices and the
/// halo radius it was cut with; `None` when there is no bucket. A bucket of another plan
/// or tile, or a damaged one, is an error naming the file.
pub(crate) fn read_bucket(dir: &Path, plan: &Plan, t: usize) -> Result<Option<Bucket>> {
    let path = bucket_file(dir, t);
    let bytes = match read_whole(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(bad(&path, e)),
    };
    let damaged = |why: &str| {
        bad(
            &path,
            format!("tile {t}'s points are damaged ({why}): plan the tiles again"),
        )
    };
    if bytes.len() < FOOTER {
        return Err(damaged("cut short"));
    }
    let (body, foot) = bytes.split_at(bytes.len() - FOOTER);
    let word = |at: usize| u64::from_le_bytes(foot[at..at + 8].try_into().expect("8 bytes"));
    if &foot[..8] != MAGIC {
        return Err(damaged("no footer"));
    }
    if word(8) != plan_hash(plan) {
        return Err(bad(
            &path,
            format!("tile {t}'s points belong to another plan: plan the tiles again"),
        ));
    }
    let halo = f32::from_le_bytes(foot[32..36].try_into().expect("4 bytes"));
    let record = match u32::from_le_bytes(foot[36..40].try_into().expect("4 bytes")) {
        0 => WIDE,
        r => r as usize,
    };
    if record != record_size(plan) {
        return Err(damaged("its records are not of this plan's size"));
    }
    if word(16) != t as u64 || word(24) != (body.len() / record) as u64 || !body.len().is_multiple_of(record) {
        return Err(damaged("its footer does not match its records"));
    }
    let f = |b: &[u8]| f32::from_le_bytes(b.try_into().expect("4 bytes"));
    let n = body.len() / record;
    let (mut points, mut global) = (filled(n, [0f32; 3]), filled(n, 0u64));
    const RUN: usize = 1 << 14;
    points
        .par_chunks_mut(RUN)
        .zip(global.par_chunks_mut(RUN))
        .zip(body.par_chunks(RUN * record))
        .for_each(|((points, global), records)| {
            for ((p, g), r) in points.iter_mut().zip(global).zip(records.chunks_exact(record)) {
                *g = if record == WIDE {
                    u64::from_le_bytes(r[12..20].try_into().expect("8 bytes"))
                } else {
                    u64::from(u32::from_le_bytes(r[12..16].try_into().expect("4 bytes")))
                };
                *p = [f(&r[0..4]), f(&r[4..8]), f(&r[8..12])];
            }
        });
    Ok(Some((points, global, halo)))
}

/// Tile `t`'s grid order in `dir`, kept by its first pass for its second.
fn order_file(dir: &Path, t: usize) -> PathBuf {
    dir.join(format!("tile-{t:05}.order"))
}

const ORDER_MAGIC: &[u8; 8] = b"PCRORD01";

/// Keeps tile `t`'s grid order (sorted position -> the tile's point) in `dir`, so that
/// its second pass skips the sort. Only a cache: renamed into place whole but not synced
/// (a damaged one fails [`crate::graph::cpu::grid_hash::SortedGrid::with_order`]'s check
/// and the grid is sorted again).
pub(crate) fn write_order(dir: &Path, plan: &Plan, t: usize, perm: &[u32]) -> Result<()> {
    let path = order_file(dir, t);
    let mut bytes = Vec::with_capacity(32 + 4 * perm.len());
    bytes.extend_from_slice(ORDER_MAGIC);
    for word in [plan_hash(plan), t as u64, perm.len() as u64] {
        bytes.extend_from_slice(&word.to_le_bytes());
    }
    bytes.extend(perm.iter().flat_map(|v| v.to_le_bytes()));
    let staged = crate::io::staging::Staged::new(&path);
    std::fs::write(staged.path(), &bytes)
        .and_then(|()| staged.commit(&path))
        .map_err(|e| bad(&path, e))
}

/// Tile `t`'s kept grid order for `n` points, when `dir` holds one of this plan.
pub(crate) fn read_order(dir: &Path, plan: &Plan, t: usize, n: usize) -> Option<Vec<u32>> {
    let bytes = read_whole(&order_file(dir, t)).ok()?;
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let fits = bytes.len() == 32 + 4 * n && &bytes[..8] == ORDER_MAGIC;
    if !fits || word(8) != plan_hash(plan) || word(16) != t as u64 || word(24) != n as u64 {
        return None;
    }
    let mut perm = filled(n, 0u32);
    const RUN: usize = 1 << 14;
    perm.par_chunks_mut(RUN)
        .zip(bytes[32..].par_chunks(4 * RUN))
        .for_each(|(perm, words)| {
            for (v, w) in perm.iter_mut().zip(words.chunks_exact(4)) {
                *v = u32::from_le_bytes(w.try_into().expect("4 bytes"));
            }
        });
    Some(perm)
}

/// The whole file, into memory backed by huge pages where the system allows (a tiled run
/// reads each bucket twice: tens of MB each time).
fn read_whole(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let len = usize::try_from(file.metadata()?.len()).map_err(std::io::Error::other)?;
    let mut bytes = reserved(len);
    file.read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{generate, Scene};
    use crate::io::ReadOptions;
    use crate::Config;

    /// Every bucket of `plan` in `dir`, read back.
    fn all(dir: &Path, plan: &Plan) -> Vec<Bucket> {
        (0..plan.tiles.len())
            .map(|t| read_bucket(dir, plan, t).expect("read").expect("a bucket"))
            .collect()
    }

    #[test]
    fn a_plan_past_2_to_the_32_points_writes_u64_indices_and_reads_the_same_points() {
        let dir = std::env::temp_dir().join(format!("pcresample-buckets-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let input = dir.join("cloud.ply");
        let points = generate(Scene::City, 20_000, 3);
        crate::io::stream::write_points(&input, points.len(), points.iter().copied(), &mut |_| {}).expect("write");
        let plan = Plan::build(&input, &ReadOptions::default(), &Config::default(), 4_000).expect("plan");
        assert!(plan.tiles.len() > 2);
        let (narrow, wide) = (dir.join("narrow"), dir.join("wide"));
        split(&plan, &narrow, &Progress::default()).expect("split");
        let mut big = plan.clone();
        big.points = 1 << 32;
        split(&big, &wide, &Progress::default()).expect("split");
        let size = |d: &Path| {
            std::fs::metadata(bucket_file(d, 0))
                .expect("bucket")
                .len()
                .saturating_sub(FOOTER as u64)
        };
        assert_eq!(size(&narrow) * 20, size(&wide) * 16, "16- and 20-byte records");
        assert_eq!(all(&narrow, &plan), all(&wide, &big));
        // A bucket read with the other plan's record size is refused by name.
        std::fs::copy(bucket_file(&narrow, 1), bucket_file(&wide, 1)).expect("copy");
        let err = read_bucket(&wide, &big, 1).expect_err("another plan's bucket");
        assert!(err.to_string().contains("tile-00001.points"), "{err}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
