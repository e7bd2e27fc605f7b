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
    for e in extra {
        if e.len() != keep.len() {
            return Err(bad(
                path,
                format!("column {} has {} values for {} points", e.name, e.len(), keep.len()),
            ));
        }
    }
    let cols = output_columns(table, keep, extra);
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by pcresample\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\n",
        keep.len()
    );
    let mut offs = Vec::with_capacity(cols.len());
    let mut stride = 24;
    for c in &cols {
        header.push_str(&format!("property {} {}\n", c.col.ty.ply_name(), c.name));
        offs.push(stride);
        stride += c.col.ty.size();
    }
    header.push_str("end_header\n");
    atomic_write(path, |w| {
        let io = |e: std::io::Error| bad(path, e);
        w.write_all(header.as_bytes()).map_err(io)?;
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
            for (c, &off) in cols.iter().zip(&offs) {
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
    })
}
