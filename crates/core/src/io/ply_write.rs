//! Binary little-endian PLY out: x, y, z as double (exactly the input's coordinates), every
//! input attribute of the chosen points byte for byte in its declared type, then the
//! columns the run adds (score, weight, multiplicity, index, band, ...). A packed PCD colour
//! (`rgb` F4 or `rgba` U4) is kept as is and also unpacked into `red`, `green`, `blue`
//! (uchar), which CloudCompare, Open3D and MeshLab display.

use super::{atomic_write, bad, Column, ScalarType, Table};
use crate::error::Result;
use std::borrow::Cow;
use std::path::Path;

/// A column of u8 values (e.g. the band of a filter bank).
pub fn u8_column(name: &str, values: &[u8]) -> Column {
    Column {
        name: name.to_owned(),
        ty: ScalarType::U8,
        data: values.to_vec(),
    }
}

/// A column as written: an input column read at the kept rows (`by_input`), or a column
/// with one value per kept point (added, or unpacked colour).
pub(crate) struct OutColumn<'a> {
    pub(crate) name: String,
    pub(crate) col: Cow<'a, Column>,
    pub(crate) by_input: bool,
}

impl OutColumn<'_> {
    /// The row of `col` that output row `k` reads.
    pub(crate) fn row(&self, k: usize, keep: &[u32]) -> usize {
        if self.by_input {
            keep[k] as usize
        } else {
            k
        }
    }
}

/// Every column written for the rows `keep`: the input's (renamed `input_NAME` when an added
/// column has the same name), unpacked `red`/`green`/`blue` for a packed colour, then `extra`.
pub(crate) fn output_columns<'a>(table: &'a Table, keep: &[u32], extra: &'a [Column]) -> Vec<OutColumn<'a>> {
    let mut out: Vec<OutColumn<'a>> = table
        .columns
        .iter()
        .map(|c| OutColumn {
            name: if extra.iter().any(|e| e.name == c.name) {
                format!("input_{}", c.name)
            } else {
                c.name.clone()
            },
            col: Cow::Borrowed(c),
            by_input: true,
        })
        .collect();
    let has_channels = ["red", "green", "blue"].iter().all(|n| table.column(n).is_some());
    let packed = table
        .column("rgb")
        .or_else(|| table.column("rgba"))
        .filter(|c| c.ty.size() == 4);
    if let (false, Some(p)) = (has_channels, packed) {
        for (name, shift) in [("red", 16), ("green", 8), ("blue", 0)] {
            let data = keep
                .iter()
                .map(|&i| ((p.bits32(i as usize) >> shift) & 0xff) as u8)
                .collect();
            out.push(OutColumn {
                name: name.to_owned(),
                col: Cow::Owned(Column {
                    name: name.to_owned(),
                    ty: ScalarType::U8,
                    data,
                }),
                by_input: false,
            });
        }
    }
    out.extend(extra.iter().map(|c| OutColumn {
        name: c.name.clone(),
        col: Cow::Borrowed(c),
        by_input: false,
    }));
    out
}

/// Copies column values of `S` bytes into their slot of each row of `buf`.
fn interleave<const S: usize>(
    src: &[u8],
    rows: impl Iterator<Item = usize>,
    buf: &mut [u8],
    stride: usize,
    off: usize,
) {
    for (r, k) in rows.enumerate() {
        let at = r * stride + off;
        buf[at..at + S].copy_from_slice(&src[k * S..k * S + S]);
    }
}

/// Rows per block of output (a few MiB).
const BLOCK: usize = 1 << 16;

/// Writes the points `keep` of `table` (in that order) with the `extra` columns (one value
/// per kept point) as binary little-endian PLY, through a temporary file and a rename. Rows
/// are assembled column by column, a block at a time.
pub fn write(path: &Path, table: &Table, keep: &[u32], extra: &[Column]) -> Result<()> {
    check_extra(path, keep.len(), extra)?;
    let cols = output_columns(table, keep, extra);
    let layout = Layout::of(&cols, keep.len() as u64);
    atomic_write(path, |w| {
        w.write_all(layout.header.as_bytes()).map_err(|e| bad(path, e))?;
        write_rows(path, w, table, keep, &cols, &layout)
    })
}

/// What [`write_batches`] hands its caller: called with each batch and its added columns.
pub type Emit<'a> = dyn FnMut(&Table, &[Column]) -> Result<()> + 'a;

/// Writes `n` points that arrive in batches as binary little-endian PLY, as [`write()`] writes
/// them, holding one batch at a time: `batches(emit)` calls `emit(batch, extra)` for each
/// batch in order (every batch with the same columns, `extra` one value per batch point).
/// An error if the batches hold other than `n` points or change their columns; the file
/// appears only when all went well.
pub fn write_batches(path: &Path, n: u64, batches: &mut dyn FnMut(&mut Emit<'_>) -> Result<()>) -> Result<()> {
    atomic_write(path, |w| {
        let mut first: Option<(Layout, Vec<(String, ScalarType)>)> = None;
        let mut written = 0u64;
        batches(&mut |table, extra| {
            let len = table.len();
            check_extra(path, len, extra)?;
            let keep: Vec<u32> = (0..u32::try_from(len).map_err(|_| bad(path, "a batch of 2^32 points"))?).collect();
            let cols = output_columns(table, &keep, extra);
            let schema: Vec<(String, ScalarType)> = cols.iter().map(|c| (c.name.clone(), c.col.ty)).collect();
            if first.is_none() {
                let layout = Layout::of(&cols, n);
                w.write_all(layout.header.as_bytes()).map_err(|e| bad(path, e))?;
                first = Some((layout, schema.clone()));
            }
            let Some((layout, expected)) = &first else {
                unreachable!("set above")
            };
            if &schema != expected {
                return Err(bad(path, "the input's batches changed their columns"));
            }
            written += len as u64;
            if written > n {
                return Err(bad(path, format!("more than the {n} points announced")));
            }
            write_rows(path, w, table, &keep, &cols, layout)
        })?;
        if written != n || first.is_none() {
            return Err(bad(path, format!("{written} points written of the {n} announced")));
        }
        Ok(())
    })
}

fn check_extra(path: &Path, rows: usize, extra: &[Column]) -> Result<()> {
    for e in extra {
        if e.len() != rows {
            return Err(bad(
                path,
                format!("column {} has {} values for {rows} points", e.name, e.len()),
            ));
        }
    }
    Ok(())
}

/// The header and the byte layout of a row.
struct Layout {
    header: String,
    offs: Vec<usize>,
    stride: usize,
}

impl Layout {
    fn of(cols: &[OutColumn<'_>], n: u64) -> Self {
        let mut header = format!(
            "ply\nformat binary_little_endian 1.0\ncomment written by pcresample\nelement vertex {n}\n\
             property double x\nproperty double y\nproperty double z\n"
        );
        let mut offs = Vec::with_capacity(cols.len());
        let mut stride = 24;
        for c in cols {
            header.push_str(&format!("property {} {}\n", c.col.ty.ply_name(), c.name));
            offs.push(stride);
            stride += c.col.ty.size();
        }
        header.push_str("end_header\n");
        Self { header, offs, stride }
    }
}

/// The rows `keep` of `table` with `cols`, a block at a time.
fn write_rows(
    path: &Path,
    w: &mut dyn std::io::Write,
    table: &Table,
    keep: &[u32],
    cols: &[OutColumn<'_>],
    layout: &Layout,
) -> Result<()> {
    let io = |e: std::io::Error| bad(path, e);
    let stride = layout.stride;
    let mut buf = vec![0u8; stride * BLOCK.min(keep.len())];
    for start in (0..keep.len()).step_by(BLOCK) {
        let ks = &keep[start..keep.len().min(start + BLOCK)];
        let buf = &mut buf[..ks.len() * stride];
        for (r, &i) in ks.iter().enumerate() {
            let p = table.xyz[i as usize];
            for (a, c) in p.iter().enumerate() {
                buf[r * stride + 8 * a..r * stride + 8 * a + 8].copy_from_slice(&c.to_le_bytes());
            }
        }
        for (c, &off) in cols.iter().zip(&layout.offs) {
            let rows = (start..start + ks.len()).map(|k| c.row(k, keep));
            let src = &c.col.data;
            match c.col.ty.size() {
                1 => interleave::<1>(src, rows, buf, stride, off),
                2 => interleave::<2>(src, rows, buf, stride, off),
                4 => interleave::<4>(src, rows, buf, stride, off),
                _ => interleave::<8>(src, rows, buf, stride, off),
            }
        }
        w.write_all(buf).map_err(io)?;
    }
    Ok(())
}
