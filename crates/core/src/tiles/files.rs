//! The tiles' results on disk, for tile jobs run apart (`pcresample tiles`): one small
//! binary file per tile and pass, beside the plan. Each starts with a magic, the pass, a
//! hash of the plan and the tile, and ends with a checksum of everything before it, so a
//! result of another plan, another tile, or a damaged or cut file is refused by name.
//! Written to a temporary file and renamed, so a retried job replaces a result whole.

use super::plan::Plan;
use super::tile::{SigmaPart, TileScores};
use crate::error::Result;
use crate::filter::local::ChunkPart;
use crate::io::{atomic_write, bad};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"PCRTILE1";
const SIGMA: u32 = 1;
const SCORES: u32 = 2;

/// The folder of a plan's tile results: `PLAN.json` -> `PLAN.tiles/`.
pub fn folder(plan_path: &Path) -> PathBuf {
    let stem = plan_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    plan_path.with_file_name(format!("{stem}.tiles"))
}

/// The file of tile `t`'s first pass.
pub fn sigma_file(plan_path: &Path, t: usize) -> PathBuf {
    folder(plan_path).join(format!("tile-{t:05}.sigma"))
}

/// The file of tile `t`'s scores.
pub fn scores_file(plan_path: &Path, t: usize) -> PathBuf {
    folder(plan_path).join(format!("tile-{t:05}.scores"))
}

/// A hash of the plan's JSON: results carry it, so a result of another plan is refused.
pub fn plan_hash(plan: &Plan) -> u64 {
    hash(plan.to_json().as_bytes())
}

/// FNV-1a over 8-byte words (then the tail), 64 bits.
fn hash(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut words = bytes.chunks_exact(8);
    for w in &mut words {
        h ^= u64::from_le_bytes(w.try_into().expect("8 bytes"));
        h = h.wrapping_mul(0x0000_0100_0000_01b3).rotate_left(29);
    }
    for &b in words.remainder() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

fn header(kind: u32, plan: &Plan, t: usize) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&plan_hash(plan).to_le_bytes());
    out.extend_from_slice(&(t as u64).to_le_bytes());
    out
}

fn finish_and_write(path: &Path, mut out: Vec<u8>) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| bad(dir, e))?;
    }
    let h = hash(&out);
    out.extend_from_slice(&h.to_le_bytes());
    atomic_write(path, |w| w.write_all(&out).map_err(|e| bad(path, e)))
}

/// Writes tile `part.tile`'s first pass to `path`.
pub fn write_sigma(path: &Path, plan: &Plan, part: &SigmaPart) -> Result<()> {
    let mut out = header(SIGMA, plan, part.tile);
    out.extend_from_slice(&part.halo.to_le_bytes());
    out.extend_from_slice(&(part.parts.len() as u64).to_le_bytes());
    for p in &part.parts {
        match p {
            ChunkPart::Whole { chunk, sum } => {
                out.push(0);
                out.extend_from_slice(&chunk.to_le_bytes());
                out.extend_from_slice(&sum.to_le_bytes());
            }
            ChunkPart::Piece { chunk, first, d2 } => {
                out.push(1);
                out.extend_from_slice(&chunk.to_le_bytes());
                out.extend_from_slice(&first.to_le_bytes());
                out.extend_from_slice(&(d2.len() as u64).to_le_bytes());
                out.extend_from_slice(bytemuck::cast_slice(d2));
            }
        }
    }
    out.extend_from_slice(&part.rows.to_le_bytes());
    finish_and_write(path, out)
}

/// Writes tile `s.tile`'s scores to `path`.
pub fn write_scores(path: &Path, plan: &Plan, s: &TileScores) -> Result<()> {
    let mut out = header(SCORES, plan, s.tile);
    out.reserve(s.indices.len() * 12 + 24);
    out.extend_from_slice(&(s.indices.len() as u64).to_le_bytes());
    out.extend_from_slice(&s.underflowed.to_le_bytes());
    out.extend_from_slice(bytemuck::cast_slice(&s.indices));
    out.extend_from_slice(bytemuck::cast_slice(&s.scores));
    finish_and_write(path, out)
}

/// A result file being read: the bytes after the header, checked.
struct Reader<'a> {
    path: &'a Path,
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| bad(self.path, "cut short (a damaged tile result: run the tile again)"))?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8 bytes")))
    }

    fn len(&mut self) -> Result<usize> {
        let n = self.u64()?;
        usize::try_from(n).map_err(|_| bad(self.path, "a length past memory (a damaged tile result)"))
    }
}

/// Little-endian f32s.
fn f32s(raw: &[u8]) -> Vec<f32> {
    raw.chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes")))
        .collect()
}

/// Little-endian u64s.
fn u64s(raw: &[u8]) -> Vec<u64> {
    raw.chunks_exact(8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
        .collect()
}

/// Reads and checks the file of tile `t`'s pass `kind`; `what` names the pass in errors,
/// `command` the `pcresample tiles` command that writes it.
fn open(path: &Path, plan: &Plan, t: usize, kind: u32, (what, command): (&str, &str)) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| {
        bad(
            path,
            format!("tile {t}'s {what} cannot be read ({e}): run `pcresample tiles {command} PLAN --tile {t}`"),
        )
    })?;
    let damaged = |why: &str| {
        bad(
            path,
            format!("tile {t}'s {what} is damaged ({why}): run the tile again"),
        )
    };
    if bytes.len() < MAGIC.len() + 28 || &bytes[..8] != MAGIC {
        return Err(damaged("not a pcresample tile result"));
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    if hash(body).to_le_bytes() != sum {
        return Err(damaged("its checksum does not match"));
    }
    let word = |at: usize| u64::from_le_bytes(body[at..at + 8].try_into().expect("8 bytes"));
    if u32::from_le_bytes(body[8..12].try_into().expect("4 bytes")) != kind {
        return Err(damaged("a result of the other pass"));
    }
    if word(12) != plan_hash(plan) {
        return Err(bad(
            path,
            format!("tile {t}'s {what} belongs to another plan: run the tile again with this one"),
        ));
    }
    if word(20) != t as u64 {
        return Err(damaged(&format!("it holds tile {}", word(20))));
    }
    Ok(body.to_vec())
}

const BODY: usize = 28;

/// Reads tile `t`'s first pass from `path`.
pub fn read_sigma(path: &Path, plan: &Plan, t: usize) -> Result<SigmaPart> {
    let body = open(path, plan, t, SIGMA, ("sigma", "sigma"))?;
    let mut r = Reader {
        path,
        bytes: &body,
        at: BODY,
    };
    let halo = f32::from_le_bytes(r.take(4)?.try_into().expect("4 bytes"));
    let count = r.len()?;
    let mut parts = Vec::with_capacity(count.min(1 << 20));
    for _ in 0..count {
        let tag = r.take(1)?[0];
        let chunk = r.u64()?;
        parts.push(match tag {
            0 => ChunkPart::Whole {
                chunk,
                sum: f64::from_bits(r.u64()?),
            },
            1 => {
                let first = r.u64()?;
                let n = r.len()?;
                let raw = r.take(n.checked_mul(4).ok_or_else(|| bad(path, "a damaged length"))?)?;
                ChunkPart::Piece {
                    chunk,
                    first,
                    d2: f32s(raw),
                }
            }
            _ => return Err(bad(path, format!("tile {t}'s sigma is damaged (a bad part)"))),
        });
    }
    let rows = r.u64()?;
    if r.at != body.len() {
        return Err(bad(
            path,
            format!("tile {t}'s sigma is damaged (bytes past its end, or of an older build): run the tile again"),
        ));
    }
    Ok(SigmaPart {
        tile: t,
        halo,
        parts,
        rows,
    })
}

/// Reads tile `t`'s scores from `path`.
pub fn read_scores(path: &Path, plan: &Plan, t: usize) -> Result<TileScores> {
    let body = open(path, plan, t, SCORES, ("scores", "run"))?;
    let mut r = Reader {
        path,
        bytes: &body,
        at: BODY,
    };
    let n = r.len()?;
    let underflowed = r.u64()?;
    let raw = r.take(n.checked_mul(8).ok_or_else(|| bad(path, "a damaged length"))?)?;
    let indices = u64s(raw);
    let scores = f32s(r.take(n * 4)?);
    Ok(TileScores {
        tile: t,
        indices,
        scores,
        underflowed,
    })
}
