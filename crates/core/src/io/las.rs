//! LAS and LAZ (1.0–1.4). `.las` is read straight from a memory map: the public header
//! (magic, version, point data offset, format, record length, count, scale, offset), then
//! every fixed-size record, xyz scaled to f64, with `intensity` (u16), `return_number`,
//! `number_of_returns`, `classification` (u8) and, for formats with colour, `red`, `green`,
//! `blue` (u16) as columns. `.laz` (and any LAS whose format byte flags compression) goes
//! through the `las` crate with its `laz` decoder. The header's bounds are not trusted: the
//! pipeline computes its own from the points.
//!
//! [`write_selected`] (in `las_write.rs`) writes chosen points as LAS or LAZ, keeping the
//! input's header (scale, offset, version, format, CRS and other VLRs) and each chosen
//! point's whole record.

use super::progress::Progress;
use super::{bad, las_extra, map, unwind, Column, Format, ScalarType, Table};

pub use super::las_write::write_selected;
use crate::error::Result;
use std::cell::Cell;
use std::path::Path;

/// Column names of the LAS attributes, in order.
const NAMES: [&str; 8] = [
    "intensity",
    "return_number",
    "number_of_returns",
    "classification",
    "red",
    "green",
    "blue",
    "gps_time",
];

/// Reads a LAS or LAZ file.
pub fn read(path: &Path, progress: &Progress) -> Result<Table> {
    let data = map(path)?;
    if data.len() < 4 || &data[..4] != b"LASF" {
        return Err(bad(path, "not a LAS/LAZ file (no `LASF` magic at offset 0)"));
    }
    if data.len() < 227 {
        return Err(bad(
            path,
            format!("LAS header truncated: {} bytes, at least 227 needed", data.len()),
        ));
    }
    let format_byte = data[104];
    if format_byte & 0xc0 != 0 || Format::of(path)? == Format::Laz {
        check_chunk_table(path, &data)?;
        drop(data);
        return read_with_las_crate(path, progress);
    }
    read_raw(path, &data, progress)
}

/// A LAZ file's point data starts with the offset of its chunk table (or -1, and then the
/// offset is the file's last 8 bytes); the table must lie inside the file.
fn check_chunk_table(path: &Path, d: &[u8]) -> Result<()> {
    let at = u32_at(d, 96) as usize;
    let read = |o: usize| {
        d.get(o..o + 8)
            .map(|b| i64::from_le_bytes(b.try_into().unwrap_or_default()))
    };
    let mut table = read(at).ok_or_else(|| bad(path, format!("LAZ point data truncated at offset {at}")))?;
    let from = if table == -1 { d.len().saturating_sub(8) } else { at };
    if table == -1 {
        table = read(from).unwrap_or(-1);
    }
    let end = d.len() as u64;
    match u64::try_from(table) {
        Ok(t) if t >= at as u64 + 8 && t + 8 <= end => Ok(()),
        _ => Err(bad(
            path,
            format!(
                "LAZ chunk table missing: the offset stored at byte {from} is {table}, the chunk table \
                 needs at least 8 bytes between offset {} and the end of the file ({end})",
                at + 8
            ),
        )),
    }
}

pub(super) fn u16_at(d: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([d[o], d[o + 1]])
}
pub(super) fn u32_at(d: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}
pub(super) fn f64_at(d: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(d[o..o + 8].try_into().unwrap_or_default())
}

/// Where a format's fields sit: (minimum record length, colour offset, gps offset,
/// extended (6+) layout).
pub(super) fn layout(format: u8) -> Option<(usize, Option<usize>, Option<usize>, bool)> {
    Some(match format {
        0 => (20, None, None, false),
        1 => (28, None, Some(20), false),
        2 => (26, Some(20), None, false),
        3 => (34, Some(28), Some(20), false),
        4 => (57, None, Some(20), false),
        5 => (63, Some(28), Some(20), false),
        6 => (30, None, Some(22), true),
        7 => (36, Some(30), Some(22), true),
        8 => (38, Some(30), Some(22), true),
        9 => (59, None, Some(22), true),
        10 => (67, Some(30), Some(22), true),
        _ => return None,
    })
}

pub(super) fn read_raw(path: &Path, d: &[u8], progress: &Progress) -> Result<Table> {
    let (major, minor) = (d[24], d[25]);
    let header_size = usize::from(u16_at(d, 94));
    let offset = u32_at(d, 96) as usize;
    let format = d[104];
    let record = usize::from(u16_at(d, 105));
    let mut count = u64::from(u32_at(d, 107));
    if (major, minor) >= (1, 4) && header_size >= 375 && d.len() >= 255 {
        let wide = u64::from_le_bytes(d[247..255].try_into().unwrap_or_default());
        if wide != 0 {
            count = wide;
        }
    }
    let (min_len, colour, gps, extended) = layout(format).ok_or_else(|| {
        bad(
            path,
            format!("unknown LAS point data format {format} (header offset 104)"),
        )
    })?;
    if record < min_len {
        return Err(bad(
            path,
            format!("point format {format} needs records of at least {min_len} bytes, the header says {record}"),
        ));
    }
    let n = usize::try_from(count).map_err(|_| bad(path, "point count does not fit memory"))?;
    let available = d.len().saturating_sub(offset) / record;
    if offset > d.len() || available < n {
        return Err(bad(
            path,
            format!(
                "point data truncated: the header declares {n} records of {record} bytes from offset {offset}, \
                 the file holds {available} (it ends at offset {})",
                d.len()
            ),
        ));
    }
    let scale = [f64_at(d, 131), f64_at(d, 139), f64_at(d, 147)];
    let origin = [f64_at(d, 155), f64_at(d, 163), f64_at(d, 171)];
    let mut xyz = Vec::with_capacity(n);
    let mut intensity = Vec::with_capacity(2 * n);
    let mut ret = Vec::with_capacity(n);
    let mut rets = Vec::with_capacity(n);
    let mut class = Vec::with_capacity(n);
    let mut rgb = colour.map(|_| {
        [
            Vec::with_capacity(2 * n),
            Vec::with_capacity(2 * n),
            Vec::with_capacity(2 * n),
        ]
    });
    let mut time = gps.map(|_| Vec::with_capacity(8 * n));
    for r in d[offset..offset + n * record].chunks_exact(record) {
        let c = |a: usize| f64::from(i32::from_le_bytes([r[4 * a], r[4 * a + 1], r[4 * a + 2], r[4 * a + 3]]));
        xyz.push([0, 1, 2].map(|a| c(a) * scale[a] + origin[a]));
        progress.tick(xyz.len(), n);
        intensity.extend_from_slice(&r[12..14]);
        if extended {
            ret.push(r[14] & 0x0f);
            rets.push(r[14] >> 4);
            class.push(r[16]);
        } else {
            ret.push(r[14] & 0x07);
            rets.push((r[14] >> 3) & 0x07);
            class.push(r[15] & 0x1f);
        }
        if let (Some(o), Some(ch)) = (colour, rgb.as_mut()) {
            for (k, v) in ch.iter_mut().enumerate() {
                v.extend_from_slice(&r[o + 2 * k..o + 2 * k + 2]);
            }
        }
        if let (Some(o), Some(t)) = (gps, time.as_mut()) {
            t.extend_from_slice(&r[o..o + 8]);
        }
    }
    let mut columns = vec![
        col(NAMES[0], ScalarType::U16, intensity),
        col(NAMES[1], ScalarType::U8, ret),
        col(NAMES[2], ScalarType::U8, rets),
        col(NAMES[3], ScalarType::U8, class),
    ];
    if let Some([r, g, b]) = rgb {
        columns.push(col(NAMES[4], ScalarType::U16, r));
        columns.push(col(NAMES[5], ScalarType::U16, g));
        columns.push(col(NAMES[6], ScalarType::U16, b));
    }
    if let Some(t) = time {
        columns.push(col(NAMES[7], ScalarType::F64, t));
    }
    // Extra bytes described by a LASF_Spec 4 VLR: one column each, bytes as stored.
    let described = las_extra::vlrs(d, header_size, u32_at(d, 100), offset)
        .into_iter()
        .find(|(user, id, _)| user == "LASF_Spec" && *id == 4)
        .map(|(_, _, data)| las_extra::parse(data))
        .unwrap_or_default();
    for dim in described {
        let (at, size) = (min_len + dim.offset, dim.ty.size());
        if at + size > record || columns.iter().any(|c| c.name == dim.name) {
            continue;
        }
        let mut data = Vec::with_capacity(n * size);
        for r in d[offset..offset + n * record].chunks_exact(record) {
            data.extend_from_slice(&r[at..at + size]);
        }
        columns.push(col(&dim.name, dim.ty, data));
    }
    Ok(Table {
        xyz,
        columns,
        format: Format::Las,
        skipped: 0,
    })
}

fn col(name: &str, ty: ScalarType, data: Vec<u8>) -> Column {
    Column {
        name: name.to_owned(),
        ty,
        data,
    }
}

/// Reads any LAS or LAZ file through the `las` crate's point iterator (the LAZ path; for
/// `.las` the baseline that `pcresample bench --stage read` compares the own reader with).
/// A panic in the decoder (corrupted LAZ data in a debug build) is an error naming the file
/// and the points decoded before it.
pub fn read_with_las_crate(path: &Path, progress: &Progress) -> Result<Table> {
    let reached = Cell::new(0);
    unwind::guarded(path, &reached, || decode_with_las_crate(path, &reached, progress))
}

fn decode_with_las_crate(path: &Path, reached: &Cell<u64>, progress: &Progress) -> Result<Table> {
    let mut reader = las::Reader::from_path(path).map_err(|e| bad(path, format!("LAS/LAZ header: {e}")))?;
    let header = reader.header().clone();
    let declared = header.number_of_points();
    // Room for what the file can hold (a header may claim any count; checked at the end).
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    let n = usize::try_from(declared.min(file_len)).unwrap_or(0);
    let format = header.point_format();
    let mut xyz = Vec::with_capacity(n);
    let mut cols: Vec<Vec<u8>> = vec![Vec::with_capacity(2 * n), Vec::new(), Vec::new(), Vec::new()];
    let mut rgb = [Vec::new(), Vec::new(), Vec::new()];
    let mut time = Vec::new();
    let dims = header
        .vlrs()
        .iter()
        .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
        .map(|v| las_extra::parse(&v.data))
        .unwrap_or_default();
    let mut extra: Vec<Vec<u8>> = vec![Vec::new(); dims.len()];
    // In batches of a typical LAZ chunk (50,000 points), counting the points decoded.
    let mut batch = Vec::new();
    loop {
        reached.set(xyz.len() as u64);
        progress.at(xyz.len(), usize::try_from(declared).unwrap_or(usize::MAX));
        batch.clear();
        let got = reader
            .read_points_into(50_000, &mut batch)
            .map_err(|e| bad(path, format!("points from {} of {declared}: {e}", xyz.len())))?;
        if got == 0 {
            break;
        }
        for p in &batch {
            xyz.push([p.x, p.y, p.z]);
            cols[0].extend_from_slice(&p.intensity.to_le_bytes());
            cols[1].push(p.return_number);
            cols[2].push(p.number_of_returns);
            cols[3].push(u8::from(p.classification));
            if let Some(c) = p.color {
                for (v, x) in rgb.iter_mut().zip([c.red, c.green, c.blue]) {
                    v.extend_from_slice(&x.to_le_bytes());
                }
            }
            if let Some(t) = p.gps_time {
                time.extend_from_slice(&t.to_le_bytes());
            }
            for (dim, out) in dims.iter().zip(&mut extra) {
                if let Some(b) = p.extra_bytes.get(dim.offset..dim.offset + dim.ty.size()) {
                    out.extend_from_slice(b);
                }
            }
        }
    }
    if xyz.len() as u64 != declared {
        return Err(bad(
            path,
            format!("the header declares {declared} points, the file holds {}", xyz.len()),
        ));
    }
    let [a, b, c, d] = <[Vec<u8>; 4]>::try_from(cols).unwrap_or_default();
    let mut columns = vec![
        col(NAMES[0], ScalarType::U16, a),
        col(NAMES[1], ScalarType::U8, b),
        col(NAMES[2], ScalarType::U8, c),
        col(NAMES[3], ScalarType::U8, d),
    ];
    if format.has_color {
        let [r, g, b] = rgb;
        columns.push(col(NAMES[4], ScalarType::U16, r));
        columns.push(col(NAMES[5], ScalarType::U16, g));
        columns.push(col(NAMES[6], ScalarType::U16, b));
    }
    if format.has_gps_time {
        columns.push(col(NAMES[7], ScalarType::F64, time));
    }
    for (dim, data) in dims.into_iter().zip(extra) {
        if data.len() == xyz.len() * dim.ty.size() && !columns.iter().any(|c| c.name == dim.name) {
            columns.push(col(&dim.name, dim.ty, data));
        }
    }
    Ok(Table {
        xyz,
        columns,
        format: Format::Laz,
        skipped: 0,
    })
}
