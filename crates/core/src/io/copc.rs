//! COPC 1.0 (cloud-optimised point cloud, <https://copc.io>): a LAS 1.4 LAZ file (point
//! formats 6–8, layered chunks) whose chunks are the nodes of an octree. The first VLR
//! (`copc`, record 1) gives the root cube (centre, half size) and where the root hierarchy
//! page lies; a hierarchy page is a list of 32-byte entries (key `level, x, y, z` as i32,
//! offset u64, byte size i32, point count i32): a count > 0 is a node's chunk at that offset,
//! 0 an empty node, -1 a child page at that offset (holding the key's subtree).
//!
//! Reading by box and depth walks the pages from the root, skips every subtree whose cube
//! misses the box or lies deeper than the depth, and decodes only the chunks of the nodes
//! kept (in parallel, [`super::laz::decode_chunks`]); the box then filters the points of
//! those chunks. A whole COPC file is read as the LAZ file it is.
//!
//! The hierarchy is parsed here (about 100 lines) rather than with the `las` crate's
//! `copc` module, which slices its pages without bounds checks (damaged offsets panic).

use super::laz::Chunk;
use super::select::Bounds;
use super::{bad, las_extra};
use crate::error::Result;
use std::collections::HashSet;
use std::path::Path;

/// The COPC info VLR's octree cube and root page.
#[derive(Debug, Clone, Copy)]
pub(super) struct Info {
    centre: [f64; 3],
    halfsize: f64,
    root_offset: u64,
    root_size: u64,
}

/// One octree node with points, as the hierarchy lists it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Node {
    /// Depth (0: the root).
    pub level: i32,
    /// Position among the `2^level` cubes per axis.
    pub xyz: [i32; 3],
    /// File offset of the node's chunk.
    pub offset: u64,
    /// Compressed bytes.
    pub bytes: u32,
    /// Points in the chunk.
    pub points: u32,
}

fn f64_at(d: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(d[o..o + 8].try_into().unwrap_or_default())
}
fn u64_at(d: &[u8], o: usize) -> u64 {
    u64::from_le_bytes(d[o..o + 8].try_into().unwrap_or_default())
}
fn i32_at(d: &[u8], o: usize) -> i32 {
    i32::from_le_bytes(d[o..o + 4].try_into().unwrap_or_default())
}

/// The COPC info VLR of a LAS file, if it has one.
pub(super) fn info(d: &[u8], header_size: usize, offset: usize) -> Option<Info> {
    let vlrs = las_extra::vlrs(d, header_size, super::las::u32_at(d, 100), offset);
    let (_, _, v) = vlrs.into_iter().find(|(user, id, _)| user == "copc" && *id == 1)?;
    (v.len() >= 56).then(|| Info {
        centre: [f64_at(v, 0), f64_at(v, 8), f64_at(v, 16)],
        halfsize: f64_at(v, 24),
        root_offset: u64_at(v, 40),
        root_size: u64_at(v, 48),
    })
}

impl Info {
    /// The root cube: centre and half side.
    pub(super) fn root(&self) -> ([f64; 3], f64) {
        (self.centre, self.halfsize)
    }

    /// The cube of the node `level, x, y, z`.
    fn cube(&self, level: i32, xyz: [i32; 3]) -> ([f64; 3], [f64; 3]) {
        let side = 2.0 * self.halfsize / f64::from(1u32 << level.clamp(0, 31));
        let lo: [f64; 3] = [0, 1, 2].map(|a| self.centre[a] - self.halfsize + side * f64::from(xyz[a]));
        (lo, lo.map(|v| v + side))
    }
}

/// Every node with points whose cube meets `bounds` and whose level is at most `max_depth`
/// (all of them for `None`), in hierarchy order; damaged pages are errors.
pub(super) fn nodes(
    path: &Path,
    d: &[u8],
    info: &Info,
    bounds: Option<&Bounds>,
    max_depth: Option<u32>,
) -> Result<Vec<Node>> {
    let wanted = |level: i32, xyz: [i32; 3]| {
        let deep = max_depth.is_some_and(|m| i64::from(level) > i64::from(m));
        let (lo, hi) = info.cube(level, xyz);
        !deep && bounds.is_none_or(|b| b.meets(&lo, &hi))
    };
    if !(info.halfsize.is_finite() && info.halfsize > 0.0 && info.centre.iter().all(|c| c.is_finite())) {
        return Err(bad(
            path,
            format!(
                "COPC info VLR: root cube of half size {} around {:?}",
                info.halfsize, info.centre
            ),
        ));
    }
    let mut out = Vec::new();
    let mut pages = vec![(info.root_offset, info.root_size)];
    let mut seen = HashSet::new();
    // Pages may not overlap, so every entry read is a distinct 32 bytes of the file.
    let mut budget = d.len() / 32;
    while let Some((at, size)) = pages.pop() {
        if !seen.insert(at) {
            continue;
        }
        let page = usize::try_from(at)
            .ok()
            .zip(usize::try_from(size).ok())
            .and_then(|(a, s)| d.get(a..a.checked_add(s)?))
            .filter(|p| p.len() % 32 == 0)
            .ok_or_else(|| {
                bad(
                    path,
                    format!("COPC hierarchy page of {size} bytes at offset {at} is not whole 32-byte entries inside the file ({} bytes)", d.len()),
                )
            })?;
        budget = budget.checked_sub(page.len() / 32).ok_or_else(|| {
            bad(
                path,
                "COPC hierarchy: its pages list more entries than the file can hold (pages overlap)",
            )
        })?;
        for e in page.chunks_exact(32) {
            let (level, xyz) = (i32_at(e, 0), [i32_at(e, 4), i32_at(e, 8), i32_at(e, 12)]);
            let (offset, bytes, points) = (u64_at(e, 16), i32_at(e, 24), i32_at(e, 28));
            let side = 1i64 << level.clamp(0, 31);
            if !(0..=30).contains(&level) || xyz.iter().any(|&v| !(0..side).contains(&i64::from(v))) {
                return Err(bad(
                    path,
                    format!("COPC hierarchy entry at offset {at}: key {level}-{xyz:?} lies outside the octree"),
                ));
            }
            if !wanted(level, xyz) {
                continue;
            }
            match points {
                -1 => pages.push((offset, u64::try_from(bytes).unwrap_or(u64::MAX))),
                0 => {}
                p if p > 0 && bytes > 0 => out.push(Node {
                    level,
                    xyz,
                    offset,
                    bytes: bytes.unsigned_abs(),
                    points: p.unsigned_abs(),
                }),
                _ => {
                    return Err(bad(
                        path,
                        format!("COPC hierarchy entry {level}-{xyz:?}: {points} points in {bytes} bytes"),
                    ))
                }
            }
        }
    }
    Ok(out)
}

/// The chunks of `nodes`, checked to lie in the point data (`from..to`).
pub(super) fn chunks(path: &Path, nodes: &[Node], from: usize, to: usize) -> Result<Vec<Chunk>> {
    let mut first = 0u64;
    nodes
        .iter()
        .map(|n| {
            let at = usize::try_from(n.offset).unwrap_or(usize::MAX);
            let bytes = n.bytes as usize;
            if at < from || at.checked_add(bytes).is_none_or(|e| e > to) {
                return Err(bad(
                    path,
                    format!(
                        "COPC node {}-{:?}: {bytes} bytes at offset {at} lie outside the point data ({from}..{to})",
                        n.level, n.xyz
                    ),
                ));
            }
            let c = Chunk {
                at,
                bytes,
                points: u64::from(n.points),
                first,
            };
            first += c.points;
            Ok(c)
        })
        .collect()
}
