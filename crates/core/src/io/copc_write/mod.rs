//! COPC 1.0 out (<https://copc.io>): a level-of-detail octree ([`crate::lod`]) written as a
//! LAS 1.4 LAZ file of point format 6, 7 (colour) or 8 (colour and NIR), one variable-size
//! LAZ chunk per octree node, the `copc` info VLR first and the hierarchy as one EVLR page.
//!
//! The table's LAS fields (intensity, returns, classification and its flags, scan angle,
//! user data, point source, GPS time, colour, NIR) go to their LAS 1.4 places; every other
//! column, and the added ones (the scores), to described extra bytes. Colour is 16-bit:
//! 16-bit columns are copied, 8-bit ones scaled by 257, floats in [0, 1] by 65535. The
//! coordinates are stored with the scale and offset of [`quantisation`], which keeps a LAS
//! input's own, so a LAS input's X, Y, Z come back as they were.
//!
//! The record layout is in `record.rs`, the header, VLRs and COPC info in `header.rs`.
//! Chunks are compressed in parallel, a batch of nodes at a time, and written in the order of
//! the nodes (level by level); the file is staged and renamed into place when whole.

#![allow(
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    reason = "LAS fields are clamped to their ranges before the casts; counts are below 2^32"
)]

use super::las_write::{quantisation as fit, Quantisation};
use super::{bad, las_extra, staging, Column, Progress, Table};
use header::{evlr_header, header, info, vlr_bytes};
pub use record::unit_colours;
use record::Layout;

mod header;
mod record;
use crate::error::Result;
use laz::laszip::{ChunkTable, ChunkTableEntry, LazItemRecordBuilder, LazVlr, LazVlrBuilder};
use rayon::prelude::*;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

/// Points compressed per parallel batch of nodes.
const BATCH_POINTS: usize = 1 << 20;
/// Steps across the widest span when the input has no scale of its own (about f32's
/// precision).
const STEPS: f64 = 1e7;

/// A LAS scale and offset, per axis.
pub type ScaleOffset = ([f64; 3], [f64; 3]);

/// The scale and offset of a COPC file for points `xyz`: a LAS input's `own` (widened, with
/// a warning, only when a point leaves what they store), else per axis a power of ten giving
/// about 10^7 steps across the widest span, the offset a whole number of steps at the
/// lowest point.
pub fn quantisation(output: &Path, xyz: &[[f64; 3]], own: Option<ScaleOffset>) -> Result<Quantisation> {
    if let Some((scale, offset)) = own {
        return fit(output, xyz, scale, offset);
    }
    let lo = [0, 1, 2].map(|a| xyz.iter().fold(f64::INFINITY, |m, p| m.min(p[a])));
    let hi = [0, 1, 2].map(|a| xyz.iter().fold(f64::NEG_INFINITY, |m, p| m.max(p[a])));
    if xyz.is_empty() {
        return Ok(Quantisation {
            scale: [1e-3; 3],
            offset: [0.0; 3],
            widened: false,
        });
    }
    let span = (0..3).map(|a| hi[a] - lo[a]).fold(f64::MIN_POSITIVE, f64::max);
    let scale = 10f64.powf((span / STEPS).log10().ceil());
    let offset = lo.map(|l| (l / scale).floor() * scale);
    fit(output, xyz, [scale; 3], offset)
}

/// What a LAS/LAZ input gives its COPC file: scale, offset and WKT CRS.
#[derive(Debug, Clone, PartialEq)]
pub struct LasFrame {
    /// Scale per axis.
    pub scale: [f64; 3],
    /// Offset per axis.
    pub offset: [f64; 3],
    /// The WKT CRS (the `LASF_Projection` record 2112), if the file has one.
    pub wkt: Option<Vec<u8>>,
}

/// The [`LasFrame`] of the LAS/LAZ file `path`; `None` for other files.
pub fn las_frame(path: &Path) -> Result<Option<LasFrame>> {
    if !matches!(super::Format::of(path)?, super::Format::Las | super::Format::Laz) {
        return Ok(None);
    }
    let d = super::map(path)?;
    if d.len() < 227 || &d[..4] != b"LASF" {
        return Err(bad(path, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
    }
    let f = |o: usize| super::las::f64_at(&d, o);
    let header_size = usize::from(u16::from_le_bytes([d[94], d[95]]));
    let points_at = super::las::u32_at(&d, 96) as usize;
    let wkt = las_extra::vlrs(&d, header_size, super::las::u32_at(&d, 100), points_at)
        .into_iter()
        .find(|(user, id, _)| user == "LASF_Projection" && *id == 2112)
        .map(|(_, _, data)| data.to_vec());
    Ok(Some(LasFrame {
        scale: [f(131), f(139), f(147)],
        offset: [f(155), f(163), f(171)],
        wkt,
    }))
}

/// Moves every point onto the grid of `q` (what the file will store), so that the octree is
/// built on the stored coordinates and every point stays in its node's cube.
pub fn snap(xyz: &mut [[f64; 3]], q: &Quantisation) {
    xyz.par_iter_mut().for_each(|p| {
        *p = [0, 1, 2].map(|a| q.offset[a] + q.scale[a] * q.integer(p[a], a));
    });
}

/// The root cube of an octree.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cube {
    /// Centre.
    pub centre: [f64; 3],
    /// Half the side.
    pub halfsize: f64,
}

/// Spreads the 21 low bits of `v` to every third bit.
fn spread(v: u32) -> u64 {
    let mut x = u64::from(v) & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    (x | x << 2) & 0x1249_2492_4924_9249
}

/// The Morton code of a cell: x in bit 0 of every triple, y in bit 1, z in bit 2.
pub fn morton(cell: [u32; 3]) -> u64 {
    spread(cell[0]) | spread(cell[1]) << 1 | spread(cell[2]) << 2
}

/// One node of an octree to write: its key and its points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OctreeNode {
    /// Depth (0: the root).
    pub level: u32,
    /// Position among the `2^level` cubes per axis.
    pub xyz: [u32; 3],
    /// Indices of its points into the table.
    pub points: Vec<u32>,
}

/// An octree of a table's points, every point in one node inside the node's cube (the
/// level-of-detail build, [`crate::lod`], fills one).
#[derive(Debug, Clone, PartialEq)]
pub struct Octree {
    /// The root cube.
    pub cube: Cube,
    /// Every node with points, level by level (root first); a node's parent comes before it.
    pub nodes: Vec<OctreeNode>,
}

impl Octree {
    /// The deepest level with points.
    pub fn depth(&self) -> u32 {
        self.nodes.iter().map(|n| n.level).max().unwrap_or(0)
    }

    /// Points per level, root first.
    pub fn points_per_level(&self) -> Vec<usize> {
        let mut out = vec![0; self.depth() as usize + 1];
        for n in &self.nodes {
            out[n.level as usize] += n.points.len();
        }
        out
    }
}

/// What [`write()`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct CopcWritten {
    /// Point data record format (6, 7 or 8).
    pub point_format: u8,
    /// Bytes per record.
    pub record_length: usize,
    /// The extra-bytes fields, in record order.
    pub extra_fields: Vec<String>,
    /// Bytes of the file.
    pub bytes: u64,
}

/// Writes the octree `lod` of the points of `table` (coordinates on the grid of `q`, see [`snap`]) as a
/// COPC file at `path`, with the `added` columns (one value per point) as extra bytes and
/// `wkt` (a WKT CRS, the `LASF_Projection` record 2112) when given.
pub fn write(
    path: &Path,
    table: &Table,
    lod: &Octree,
    q: &Quantisation,
    added: &[Column],
    wkt: Option<&[u8]>,
    progress: &Progress,
) -> Result<CopcWritten> {
    let unit = unit_colours(table);
    let mut w = Writer::create(path, table, added, &unit, q, wkt, lod.cube)?;
    w.nodes(table, added, &lod.nodes, progress)?;
    w.finish()
}

/// A COPC file written node by node (what [`write()`] does for a whole octree in memory,
/// and the level-of-detail build out of core does a part of the cloud at a time): the
/// header and VLRs first, then each call's chunks, then the chunk table and the hierarchy;
/// staged, and renamed into place by [`Writer::finish`] only.
pub struct Writer {
    path: std::path::PathBuf,
    staged: staging::Staged,
    w: std::io::BufWriter<std::fs::File>,
    vlr: LazVlr,
    q: Quantisation,
    cube: Cube,
    unit: Vec<String>,
    format: u8,
    record: usize,
    extra_fields: Vec<String>,
    points_at: u64,
    vlr_count: u32,
    at: u64,
    chunks: ChunkTable,
    /// Per node: key, offset, bytes, points.
    entries: Vec<(u32, [u32; 3], u64, usize, usize)>,
    stats: Stats,
}

/// What the header sums over every point written.
#[derive(Debug, Clone)]
struct Stats {
    points: usize,
    lo: [i32; 3],
    hi: [i32; 3],
    by_return: [u64; 15],
    gps: (f64, f64),
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            points: 0,
            lo: [i32::MAX; 3],
            hi: [i32::MIN; 3],
            by_return: [0; 15],
            gps: (f64::INFINITY, f64::NEG_INFINITY),
        }
    }
}

impl Stats {
    /// One point: its stored integers, return number and GPS time (when the file has them).
    fn add(&mut self, p: [i32; 3], ret: Option<f64>, gps: Option<f64>) {
        self.points += 1;
        self.lo = [0, 1, 2].map(|a| self.lo[a].min(p[a]));
        self.hi = [0, 1, 2].map(|a| self.hi[a].max(p[a]));
        if let Some(v) = ret.map(|v| v as usize).filter(|v| (1..=15).contains(v)) {
            self.by_return[v - 1] += 1;
        }
        if let Some(t) = gps {
            self.gps = (self.gps.0.min(t), self.gps.1.max(t));
        }
    }

    fn merge(&mut self, o: &Self) {
        self.points += o.points;
        self.lo = [0, 1, 2].map(|a| self.lo[a].min(o.lo[a]));
        self.hi = [0, 1, 2].map(|a| self.hi[a].max(o.hi[a]));
        for (a, b) in self.by_return.iter_mut().zip(&o.by_return) {
            *a += b;
        }
        self.gps = (self.gps.0.min(o.gps.0), self.gps.1.max(o.gps.1));
    }
}

impl Writer {
    /// Starts a COPC file at `path` whose points have the columns of `schema` (names and
    /// types; its rows are not read) and the `added` ones, `unit` the float colour columns
    /// in [0, 1] ([`unit_colours`] of every point), coordinates on the grid of `q` inside
    /// `cube`.
    pub fn create(
        path: &Path,
        schema: &Table,
        added: &[Column],
        unit: &[String],
        q: &Quantisation,
        wkt: Option<&[u8]>,
        cube: Cube,
    ) -> Result<Self> {
        let layout = Layout::of(schema, added, unit);
        let record = layout.record_length();
        let extra_len = record - layout.base;
        let items = LazItemRecordBuilder::default_for_point_format_id(layout.format, extra_len as u16)
            .map_err(|e| bad(path, format!("LAZ items of point format {}: {e}", layout.format)))?;
        let vlr = LazVlrBuilder::new(items).with_variable_chunk_size().build();
        let staged = staging::Staged::new(path);
        let tmp = staged.path().to_path_buf();
        let file = std::fs::File::create(&tmp)
            .map_err(|e| bad(path, format!("cannot create the temporary file {}: {e}", tmp.display())))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        let io = |e: std::io::Error| bad(&tmp, e);
        let mut vlrs = Vec::new();
        vlrs.extend(vlr_bytes("copc", 1, "copc info", &[0u8; 160]));
        let mut laz = Vec::new();
        vlr.write_to(&mut laz).map_err(io)?;
        vlrs.extend(vlr_bytes("laszip encoded", 22204, "lazperf variant", &laz));
        let names: Vec<Column> = layout
            .extra
            .iter()
            .map(|(c, name)| Column {
                name: name.clone(),
                ty: c.ty,
                data: Vec::new(),
            })
            .collect();
        if !names.is_empty() {
            vlrs.extend(las_extra::vlr(&las_extra::entries(&names, 0)));
        }
        let vlr_count = 2 + u32::from(!names.is_empty()) + u32::from(wkt.is_some());
        if let Some(wkt) = wkt {
            vlrs.extend(vlr_bytes("LASF_Projection", 2112, "WKT", wkt));
        }
        let points_at = 375 + vlrs.len() as u64;
        w.write_all(&[0u8; 375]).map_err(io)?;
        w.write_all(&vlrs).map_err(io)?;
        w.write_all(&(-1i64).to_le_bytes()).map_err(io)?;
        Ok(Self {
            path: path.to_path_buf(),
            staged,
            w,
            vlr,
            q: *q,
            cube,
            unit: unit.to_vec(),
            format: layout.format,
            record,
            extra_fields: layout.extra.iter().map(|(_, n)| n.clone()).collect(),
            points_at,
            vlr_count,
            at: points_at + 8,
            chunks: ChunkTable::default(),
            entries: Vec::new(),
            stats: Stats::default(),
        })
    }

    /// Writes `nodes`, whose points index `table` (with the columns of the schema) and
    /// `added` (one value per row of `table`), one LAZ chunk each, compressed in parallel a
    /// batch of about 2^20 points at a time; `progress` counts their points.
    pub fn nodes(&mut self, table: &Table, added: &[Column], nodes: &[OctreeNode], progress: &Progress) -> Result<()> {
        let layout = Layout::of(table, added, &self.unit);
        if layout.format != self.format || layout.record_length() != self.record {
            return Err(bad(
                &self.path,
                format!(
                    "a part's records (format {}, {} bytes) differ from the file's (format {}, {} bytes)",
                    layout.format,
                    layout.record_length(),
                    self.format,
                    self.record
                ),
            ));
        }
        let total: usize = nodes.iter().map(|n| n.points.len()).sum();
        let (mut first, mut done) = (0, 0);
        while first < nodes.len() {
            progress.check()?;
            let (mut last, mut points) = (first, 0);
            while last < nodes.len() && (last == first || points + nodes[last].points.len() <= BATCH_POINTS) {
                points += nodes[last].points.len();
                last += 1;
            }
            self.batch(table, &layout, &nodes[first..last])?;
            done += points;
            progress.at(done, total);
            first = last;
        }
        Ok(())
    }

    /// One batch of [`Writer::nodes`]: each node's chunk and its points' share of the
    /// header's sums in parallel, then written in order.
    fn batch(&mut self, table: &Table, layout: &Layout<'_>, nodes: &[OctreeNode]) -> Result<()> {
        let (record, q, vlr) = (self.record, &self.q, &self.vlr);
        let returns = table.column("return_number");
        let gps = table.column("gps_time");
        let done: Vec<(Vec<u8>, Stats)> = nodes
            .par_iter()
            .map(|node| {
                let mut raw = vec![0u8; node.points.len() * record];
                let mut s = Stats::default();
                for (k, &i) in node.points.iter().enumerate() {
                    let i = i as usize;
                    let p = table.xyz[i];
                    let int = [0, 1, 2].map(|a| q.integer(p[a], a) as i32);
                    layout.encode(i, int, &mut raw[k * record..(k + 1) * record]);
                    s.add(int, returns.map(|r| r.get(i)), gps.map(|g| g.get(i)));
                }
                Ok((compress(vlr, &raw)?, s))
            })
            .collect::<std::io::Result<_>>()
            .map_err(|e| bad(self.staged.path(), e))?;
        for (node, (chunk, s)) in nodes.iter().zip(done) {
            self.w.write_all(&chunk).map_err(|e| bad(self.staged.path(), e))?;
            self.chunks.push(ChunkTableEntry {
                point_count: node.points.len() as u64,
                byte_count: chunk.len() as u64,
            });
            self.entries
                .push((node.level, node.xyz, self.at, chunk.len(), node.points.len()));
            self.at += chunk.len() as u64;
            self.stats.merge(&s);
        }
        Ok(())
    }

    /// Writes the chunk table, the hierarchy (nodes by level, then Morton order), the header and the
    /// COPC info, and renames the file into place.
    pub fn finish(mut self) -> Result<CopcWritten> {
        let tmp = self.staged.path().to_path_buf();
        let io = |e: std::io::Error| bad(&tmp, e);
        let chunk_table_at = self.at;
        let mut ct = Vec::new();
        self.chunks.write_to(&mut ct, &self.vlr).map_err(io)?;
        self.w.write_all(&ct).map_err(io)?;
        let evlr_at = self.at + ct.len() as u64;
        let mut entries = std::mem::take(&mut self.entries);
        entries.sort_by_key(|e| (e.0, morton(e.1)));
        let mut page = Vec::with_capacity(32 * entries.len());
        for (level, xyz, offset, bytes, points) in &entries {
            for v in [*level, xyz[0], xyz[1], xyz[2]] {
                page.extend_from_slice(&(v as i32).to_le_bytes());
            }
            page.extend_from_slice(&offset.to_le_bytes());
            page.extend_from_slice(&(*bytes as i32).to_le_bytes());
            page.extend_from_slice(&(*points as i32).to_le_bytes());
        }
        self.w
            .write_all(&evlr_header("copc", 1000, "EPT hierarchy", page.len() as u64))
            .map_err(io)?;
        self.w.write_all(&page).map_err(io)?;
        let root_page_at = evlr_at + 60;
        let end = root_page_at + page.len() as u64;
        let root = entries.iter().find(|e| e.0 == 0).map_or(1, |e| e.4.max(1));
        let s = &self.stats;
        let bounds = (s.points > 0).then_some((s.lo, s.hi));
        let header = header(
            &self.q,
            bounds,
            &s.by_return,
            (self.format, self.record),
            (self.points_at, self.vlr_count),
            (evlr_at, s.points),
        );
        let gps = if s.gps.0 <= s.gps.1 { s.gps } else { (0.0, 0.0) };
        let info = info(self.cube, root, gps, (root_page_at, page.len() as u64));
        let mut file = self.w.into_inner().map_err(|e| bad(&tmp, e.error()))?;
        let mut patch = |offset: u64, bytes: &[u8]| -> std::io::Result<()> {
            file.seek(SeekFrom::Start(offset))?;
            file.write_all(bytes)
        };
        patch(0, &header).map_err(io)?;
        patch(375 + 54, &info).map_err(io)?;
        patch(self.points_at, &chunk_table_at.to_le_bytes()).map_err(io)?;
        file.sync_all().map_err(io)?;
        drop(file);
        self.staged.commit(&self.path).map_err(|e| bad(&self.path, e))?;
        Ok(CopcWritten {
            point_format: self.format,
            record_length: self.record,
            extra_fields: self.extra_fields,
            bytes: end,
        })
    }
}

/// One LAZ chunk of the records `raw` (without the stream's chunk-table offset).
fn compress(vlr: &LazVlr, raw: &[u8]) -> std::io::Result<Vec<u8>> {
    let mut c = laz::LasZipCompressor::new(std::io::Cursor::new(Vec::new()), vlr.clone())
        .map_err(|e| std::io::Error::other(e.to_string()))?;
    c.compress_many(raw)?;
    c.finish_current_chunk()?;
    let mut bytes = c.into_inner().into_inner();
    bytes.drain(..8);
    Ok(bytes)
}
