//! Binary little-endian PLY out: x, y, z as double (exactly the input's coordinates), every
//! input attribute of the chosen points byte for byte in its declared type, then the
//! columns the run adds (score, weight, multiplicity, index, band, ...). A packed PCD colour
//! (`rgb` F4 or `rgba` U4) is kept as is and also unpacked into `red`, `green`, `blue`
//! (uchar), which CloudCompare, Open3D and MeshLab display.

use super::{atomic_write, bad, Column, ScalarType, Table};
use crate::error::Result;
use crate::sample::Sample;
use std::path::Path;

/// The columns a sample adds, one value per chosen point: `score` (f32), `weight` (the
/// paper's 1/(M π_i), f32), `multiplicity` (u32, draws of the point for iid) and `index`
/// (u32, the point's row in the input as read).
pub fn sample_columns(sample: &Sample, scores: &[f32]) -> Vec<Column> {
    let m = sample.indices.len();
    let mut score = Column::with_capacity("score", ScalarType::F32, m);
    let mut weight = Column::with_capacity("weight", ScalarType::F32, m);
    let mut mult = Column::with_capacity("multiplicity", ScalarType::U32, m);
    let mut index = Column::with_capacity("index", ScalarType::U32, m);
    for (k, &i) in sample.indices.iter().enumerate() {
        score.data.extend_from_slice(&scores[i as usize].to_le_bytes());
        weight.data.extend_from_slice(&sample.weight[k].to_le_bytes());
        mult.data.extend_from_slice(&sample.multiplicity[k].to_le_bytes());
        index.data.extend_from_slice(&i.to_le_bytes());
    }
    vec![score, weight, mult, index]
}

/// A column of u8 values (e.g. the band of a filter bank).
pub fn u8_column(name: &str, values: &[u8]) -> Column {
    Column {
        name: name.to_owned(),
        ty: ScalarType::U8,
        data: values.to_vec(),
    }
}

/// The input columns as written for the rows `keep`: renamed `input_NAME` when a run
/// column has the same name, plus unpacked `red`/`green`/`blue` for a packed colour.
pub(crate) fn output_columns(table: &Table, keep: &[u32], extra: &[Column]) -> Vec<Column> {
    let mut out: Vec<Column> = table
        .columns
        .iter()
        .map(|c| {
            let mut s = c.select(keep);
            if extra.iter().any(|e| e.name == c.name) {
                s.name = format!("input_{}", c.name);
            }
            s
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
            out.push(Column {
                name: name.to_owned(),
                ty: ScalarType::U8,
                data,
            });
        }
    }
    out
}

/// Writes the points `keep` of `table` (in that order) with the `extra` columns (one value
/// per kept point) as binary little-endian PLY, through a temporary file and a rename.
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
    let all: Vec<&Column> = cols.iter().chain(extra).collect();
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by pcresample\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\n",
        keep.len()
    );
    for c in &all {
        header.push_str(&format!("property {} {}\n", c.ty.ply_name(), c.name));
    }
    header.push_str("end_header\n");
    atomic_write(path, |w| {
        let io = |e: std::io::Error| bad(path, e);
        w.write_all(header.as_bytes()).map_err(io)?;
        let stride = 24 + all.iter().map(|c| c.ty.size()).sum::<usize>();
        let mut buf = Vec::with_capacity(stride * 4096);
        for (k, &i) in keep.iter().enumerate() {
            for c in table.xyz[i as usize] {
                buf.extend_from_slice(&c.to_le_bytes());
            }
            for c in &all {
                buf.extend_from_slice(c.bytes(k));
            }
            if buf.len() >= stride * 4096 {
                w.write_all(&buf).map_err(io)?;
                buf.clear();
            }
        }
        w.write_all(&buf).map_err(io)
    })
}
