//! Reading a file batch by batch, so that a caller that keeps nothing (`pcresample info`)
//! holds a bounded buffer whatever the file's size, and a box or COPC depth decodes and
//! keeps only what is asked for.
//!
//! - LAS: batches of records straight from the memory map; LAZ: chunk by chunk, in
//!   parallel (`laz.rs`); COPC with a box or depth: only the octree nodes kept (`copc.rs`).
//!   Every batch goes through the LAS reader's record parser, so columns are the same as a
//!   whole read's.
//! - Binary PLY whose vertex element comes first and has only scalar properties: batches of
//!   vertices from the memory map (the layout `ply.rs` reads, parsed here for the stream).
//! - Anything else (ascii PLY, PCD, text, `.f32`): read whole, given as one batch.

use super::laz::{self, Columns};
use super::select::{self, Bounds};
use super::{bad, copc, las, map, Column, Format, ReadOptions, ScalarType, Table};
use crate::error::Result;
use std::path::Path;

/// Records per batch of an uncompressed file.
const BATCH: usize = 1 << 16;

/// What a scan gives each batch: its points (inside the box, non-finite ones skipped or
/// refused as `options.strict` says).
pub type Sink<'a> = dyn FnMut(Table) -> Result<()> + 'a;

/// Reads `path` batch by batch, giving each to `sink` in file order.
pub fn scan(path: &Path, options: &ReadOptions, sink: &mut Sink<'_>) -> Result<()> {
    let format = Format::of(path)?;
    match format {
        Format::Las | Format::Laz => las_batches(path, options, sink),
        Format::Ply if ply_batches(path, options, sink)? => Ok(()),
        _ => {
            let t = super::read(path, options)?;
            sink(t)
        }
    }
}

/// Reads a LAS/LAZ/COPC file with a box and/or depth: the kept points only.
pub(super) fn read_las(path: &Path, options: &ReadOptions) -> Result<Table> {
    let mut out: Option<Table> = None;
    let mut first_empty: Option<Table> = None;
    las_batches(path, options, &mut |t: Table| {
        if t.is_empty() {
            if out.is_none() && first_empty.is_none() {
                first_empty = Some(select::empty_like(t));
            }
        } else {
            select::append(&mut out, t);
        }
        Ok(())
    })?;
    match out.or(first_empty) {
        Some(t) => Ok(t),
        // Nothing decoded at all (a file of 0 points).
        None => las::read(path, &options.progress),
    }
}

fn depth_error(path: &Path, what: &str) -> crate::error::Error {
    bad(
        path,
        format!(
            "--max-depth selects levels of a COPC octree, and this {what} has none (read it whole, or choose \
             points with --bounds)"
        ),
    )
}

/// Whether `d` is a COPC file, for callers that only want to know.
pub fn is_copc(path: &Path) -> Result<bool> {
    let d = map(path)?;
    if d.len() < 227 || &d[..4] != b"LASF" {
        return Ok(false);
    }
    let h = laz::head(path, &d)?;
    Ok(copc::info(&d, h.header_size, h.offset).is_some())
}

/// The octree nodes of a COPC file that `options` (box, depth) select, as its hierarchy
/// lists them.
pub fn copc_nodes(path: &Path, options: &ReadOptions) -> Result<Vec<copc::Node>> {
    let d = map(path)?;
    if d.len() < 227 || &d[..4] != b"LASF" {
        return Err(bad(path, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
    }
    let h = laz::head(path, &d)?;
    let info = copc::info(&d, h.header_size, h.offset).ok_or_else(|| bad(path, "no COPC info VLR"))?;
    copc::nodes(path, &d, &info, options.bounds.as_ref(), options.max_depth)
}

fn las_batches(path: &Path, options: &ReadOptions, sink: &mut Sink<'_>) -> Result<()> {
    let d = map(path)?;
    if d.len() < 4 || &d[..4] != b"LASF" {
        return Err(bad(path, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
    }
    if d.len() < 227 {
        return Err(bad(
            path,
            format!("LAS header truncated: {} bytes, at least 227 needed", d.len()),
        ));
    }
    let h = laz::head(path, &d)?;
    let compressed = d[104] & 0xc0 != 0 || Format::of(path)? == Format::Laz;
    let info = copc::info(&d, h.header_size, h.offset).filter(|_| compressed);
    if options.max_depth.is_some() && info.is_none() {
        return Err(depth_error(path, "file"));
    }
    let bounds: Option<&Bounds> = options.bounds.as_ref();
    let total = usize::try_from(h.count).unwrap_or(usize::MAX);
    let mut columns = Columns::new(path, &d, &h);
    let mut done = 0usize;
    let mut give = |records: &[u8], n: u64| -> Result<()> {
        let part = columns.table(records, n)?.finish(path, options.strict)?;
        done += usize::try_from(n).unwrap_or(usize::MAX);
        options.progress.at(done, total);
        sink(select::retain(part, bounds))
    };
    if !compressed {
        let rec = h.record.max(1);
        let n = usize::try_from(h.count).unwrap_or(usize::MAX);
        let available = (d.len() - h.offset) / rec;
        if available < n {
            return Err(bad(
                path,
                format!(
                    "point data truncated: the header declares {n} records of {rec} bytes from offset {}, \
                     the file holds {available} (it ends at offset {})",
                    h.offset,
                    d.len()
                ),
            ));
        }
        let mut i = 0;
        loop {
            let k = (n - i).min(BATCH);
            let at = h.offset + i * rec;
            give(&d[at..at + k * rec], k as u64)?;
            d.release(at, at + k * rec);
            i += k;
            if i >= n {
                return Ok(());
            }
        }
    }
    let (vlr, compressor) = laz::laz_vlr(path, &d, &h)?;
    match info {
        Some(info) if bounds.is_some() || options.max_depth.is_some() => {
            let nodes = copc::nodes(path, &d, &info, bounds, options.max_depth)?;
            let chunks = copc::chunks(path, &nodes, h.offset, d.len())?;
            let reached = std::cell::Cell::new(0);
            super::unwind::guarded(path, &reached, || {
                laz::decode_chunks(path, &d, &chunks, &vlr, h.record, &mut give)
            })?;
            if chunks.is_empty() {
                give(&[], 0)?;
            }
            Ok(())
        }
        _ => laz::decode_all(path, &d, &h, &vlr, compressor, &mut give, &|a, b| d.release(a, b)),
    }
}

/// The layout of a streamable binary PLY: a first vertex element of scalar properties.
struct PlyStream {
    /// Big endian (else little).
    big: bool,
    /// Vertices declared.
    n: usize,
    props: Vec<(ScalarType, String)>,
    /// Byte offset of each property in a record.
    offs: Vec<usize>,
    /// Bytes per vertex record.
    stride: usize,
    /// Byte offset of the body.
    body: usize,
    /// The properties holding x, y and z.
    axes: [usize; 3],
}

impl PlyStream {
    /// Parses the header of `d`; None when the file is not of the streamable kind.
    fn parse(d: &[u8]) -> Option<Self> {
        let end = d.windows(11).position(|w| w == b"end_header\n")?;
        let body = end + 11;
        let header = String::from_utf8_lossy(&d[..end]);
        let mut lines = header.lines();
        if lines.next() != Some("ply") {
            return None;
        }
        let (mut big, mut count, mut props, mut in_vertex, mut elements) = (None, None, Vec::new(), false, 0);
        for line in lines {
            let w: Vec<&str> = line.split_whitespace().collect();
            match w.as_slice() {
                ["format", "binary_little_endian", _] => big = Some(false),
                ["format", "binary_big_endian", _] => big = Some(true),
                ["format", ..] => return None,
                ["element", name, n] => {
                    elements += 1;
                    in_vertex = *name == "vertex" && elements == 1;
                    if in_vertex {
                        count = n.parse::<usize>().ok();
                    }
                }
                ["property", ty, name] if in_vertex => match ScalarType::from_ply(ty) {
                    Some(t) => props.push((t, (*name).to_owned())),
                    None => return None,
                },
                ["property", ..] if in_vertex => return None,
                _ => {}
            }
        }
        let (Some(big), Some(n)) = (big, count) else {
            return None;
        };
        let find = |name: &str| props.iter().position(|(_, p)| p == name);
        let (Some(x), Some(y), Some(z)) = (find("x"), find("y"), find("z")) else {
            return None;
        };
        let mut offs = Vec::with_capacity(props.len());
        let mut stride = 0;
        for (t, _) in &props {
            offs.push(stride);
            stride += t.size();
        }
        Some(Self {
            big,
            n,
            props,
            offs,
            stride,
            body,
            axes: [x, y, z],
        })
    }

    /// The byte offsets of x, y and z when all three are little-endian f32.
    fn f32_axes(&self) -> Option<[usize; 3]> {
        let f32 = |p: usize| self.props[p].0 == ScalarType::F32;
        (!self.big && self.axes.iter().all(|&p| f32(p))).then(|| self.axes.map(|p| self.offs[p]))
    }

    /// Property `p` of the record `rec`, as f64.
    fn value(&self, rec: &[u8], p: usize, tmp: &mut [u8; 8]) -> f64 {
        let (t, o) = (self.props[p].0, self.offs[p]);
        if self.big {
            tmp[..t.size()].copy_from_slice(&rec[o..o + t.size()]);
            tmp[..t.size()].reverse();
            t.decode(&tmp[..])
        } else {
            t.decode(&rec[o..])
        }
    }

    /// The points of `k` whole records (`records`), every property but x, y, z a column;
    /// decoded on every core, a run of records or a column at a time.
    fn batch(&self, records: &[u8], k: usize) -> Table {
        use rayon::prelude::*;
        const RUN: usize = 4096;
        let [x, y, z] = self.axes;
        let mut xyz = vec![[0f64; 3]; k];
        xyz.par_chunks_mut(RUN)
            .zip(records.par_chunks(RUN * self.stride))
            .for_each(|(out, recs)| {
                let mut tmp = [0u8; 8];
                if let Some(offs) = self.f32_axes() {
                    // The common layout: little-endian f32 coordinates.
                    let f = |rec: &[u8], o: usize| {
                        f64::from(f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]))
                    };
                    for (o, rec) in out.iter_mut().zip(recs.chunks_exact(self.stride)) {
                        *o = [f(rec, offs[0]), f(rec, offs[1]), f(rec, offs[2])];
                    }
                    return;
                }
                for (o, rec) in out.iter_mut().zip(recs.chunks_exact(self.stride)) {
                    *o = [
                        self.value(rec, x, &mut tmp),
                        self.value(rec, y, &mut tmp),
                        self.value(rec, z, &mut tmp),
                    ];
                }
            });
        let columns: Vec<Column> = self
            .props
            .par_iter()
            .enumerate()
            .filter(|(p, _)| ![x, y, z].contains(p))
            .map(|(p, (t, name))| {
                let mut c = Column::with_capacity(name, *t, k);
                let (o, size) = (self.offs[p], t.size());
                for rec in records.chunks_exact(self.stride) {
                    let v = &rec[o..o + size];
                    if self.big {
                        c.data.extend(v.iter().rev());
                    } else {
                        c.data.extend_from_slice(v);
                    }
                }
                c
            })
            .collect();
        Table {
            xyz,
            columns,
            format: Format::Ply,
            skipped: 0,
        }
    }
}

/// Binary PLY in batches; `Ok(false)` when the file is not of the streamable kind.
fn ply_batches(path: &Path, options: &ReadOptions, sink: &mut Sink<'_>) -> Result<bool> {
    let d = map(path)?;
    let Some(s) = PlyStream::parse(&d) else {
        return Ok(false);
    };
    let (n, stride, body) = (s.n, s.stride, s.body);
    let whole = (d.len() - body) / stride.max(1);
    if whole < n {
        // The whole reader names the problem.
        return Ok(false);
    }
    let bounds = options.bounds.as_ref();
    let mut i = 0;
    loop {
        let k = (n - i).min(BATCH);
        let t = s
            .batch(&d[body + i * stride..body + (i + k) * stride], k)
            .finish(path, options.strict)?;
        sink(select::retain(t, bounds))?;
        d.release(body + i * stride, body + (i + k) * stride);
        i += k;
        options.progress.at(i, n);
        if i >= n {
            return Ok(true);
        }
    }
}

/// What `pcresample info` reports of a file, gathered batch by batch: nothing per point is
/// kept but a bounded sample for the spacing.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Points read (inside the box, finite).
    pub points: usize,
    /// Points skipped for a non-finite coordinate.
    pub skipped: usize,
    /// Smallest x, y, z.
    pub min: [f64; 3],
    /// Largest x, y, z.
    pub max: [f64; 3],
    /// The columns, in order: name and type.
    pub columns: Vec<(String, ScalarType)>,
    /// Whether the points have a colour ([`Table::rgb`]).
    pub rgb: bool,
    /// Every `sample_every`-th point, at most `2 * sample_max` of them (all when the file has
    /// no more than `sample_max`).
    pub sample: Vec<[f64; 3]>,
    /// The stride of `sample` (1: every point).
    pub sample_every: usize,
}

/// Reads `path` batch by batch into a [`Summary`], keeping every point for the sample up
/// to `sample_max` points, then every second, fourth, ... (the stride doubles each time the
/// sample fills, dropping every other point kept).
pub fn summarize(path: &Path, options: &ReadOptions, sample_max: usize) -> Result<Summary> {
    let mut s = Summary {
        points: 0,
        skipped: 0,
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
        columns: Vec::new(),
        rgb: false,
        sample: Vec::new(),
        sample_every: 1,
    };
    let mut first = true;
    scan(path, options, &mut |t: Table| {
        if first {
            s.columns = t.columns.iter().map(|c| (c.name.clone(), c.ty)).collect();
            s.rgb = t.rgb().is_some();
            first = false;
        }
        s.skipped += t.skipped;
        for p in &t.xyz {
            s.min = [0, 1, 2].map(|a| s.min[a].min(p[a]));
            s.max = [0, 1, 2].map(|a| s.max[a].max(p[a]));
            if s.points.is_multiple_of(s.sample_every) {
                s.sample.push(*p);
                if s.sample.len() > sample_max.max(1) {
                    s.sample_every *= 2;
                    let mut k = 0;
                    s.sample.retain(|_| {
                        k += 1;
                        k % 2 == 1
                    });
                }
            }
            s.points += 1;
        }
        Ok(())
    })?;
    Ok(s)
}
