//! LAS and LAZ (1.0–1.4). `.las` is read straight from a memory map: the public header
//! (magic, version, point data offset, format, record length, count, scale, offset), then
//! every fixed-size record, xyz scaled to f64, with `intensity` (u16), `return_number`,
//! `number_of_returns`, `classification` (u8) and, for formats with colour, `red`, `green`,
//! `blue` (u16) as columns. `.laz` (and any LAS whose format byte flags compression) goes
//! through the `las` crate with its `laz` decoder. The header's bounds are not trusted: the
//! pipeline computes its own from the points.
//!
//! [`write_selected`] writes chosen points as LAS or LAZ, keeping the input's header (scale,
//! offset, version, format, CRS and other VLRs) and each chosen point's whole record.

use super::{bad, las_extra, map, temp_name, Column, Format, ScalarType, Table};
use crate::error::Result;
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
pub fn read(path: &Path) -> Result<Table> {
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
        return read_with_las_crate(path);
    }
    read_raw(path, &data)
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

fn u16_at(d: &[u8], o: usize) -> u16 {
    u16::from_le_bytes([d[o], d[o + 1]])
}
fn u32_at(d: &[u8], o: usize) -> u32 {
    u32::from_le_bytes([d[o], d[o + 1], d[o + 2], d[o + 3]])
}
fn f64_at(d: &[u8], o: usize) -> f64 {
    f64::from_le_bytes(d[o..o + 8].try_into().unwrap_or_default())
}

/// Where a format's fields sit: (minimum record length, colour offset, gps offset,
/// extended (6+) layout).
fn layout(format: u8) -> Option<(usize, Option<usize>, Option<usize>, bool)> {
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

fn read_raw(path: &Path, d: &[u8]) -> Result<Table> {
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
pub fn read_with_las_crate(path: &Path) -> Result<Table> {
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
    // In batches, so the parallel LAZ decoder works on whole chunks at a time.
    let mut batch = Vec::new();
    loop {
        batch.clear();
        let got = reader
            .read_points_into(1 << 20, &mut batch)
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
    Ok(Table {
        xyz,
        columns,
        format: Format::Laz,
        skipped: 0,
    })
}

/// Writes the points `keep` of the LAS/LAZ file `input` (in that order) to `output`, LAZ
/// when `compress`, with the input's header (version, point format, scale, offset, VLRs
/// such as the CRS; counts and bounds recomputed), via a temporary file and a rename.
///
/// LAS to LAS also appends the `extra` columns (one value per kept point, e.g. score,
/// weight, index) to each record as described extra bytes; LAZ output (through the `las`
/// crate) carries the records only.
pub fn write_selected(input: &Path, output: &Path, keep: &[u32], compress: bool, extra: &[Column]) -> Result<()> {
    {
        let d = map(input)?;
        if !compress && d.len() >= 227 && &d[..4] == b"LASF" && d[104] & 0xc0 == 0 && Format::of(input)? == Format::Las
        {
            return copy_records(input, &d, output, keep, extra);
        }
    }
    let mut reader = las::Reader::from_path(input).map_err(|e| bad(input, e))?;
    let mut builder = las::Builder::from(reader.header().clone());
    builder.point_format.is_compressed = compress;
    // The LASzip VLR describes the input's compression; the writer adds its own.
    builder
        .vlrs
        .retain(|v| !(v.user_id == "laszip encoded" && v.record_id == 22204));
    let header = builder.into_header().map_err(|e| bad(output, e))?;
    // Gather the chosen records in one pass over the input, then write them in `keep` order.
    let mut slot = std::collections::HashMap::with_capacity(keep.len());
    for (k, &i) in keep.iter().enumerate() {
        slot.entry(i).or_insert(k);
    }
    let mut chosen: Vec<Option<las::Point>> = vec![None; keep.len()];
    for (i, p) in reader.points().enumerate() {
        let p = p.map_err(|e| bad(input, format!("point {i}: {e}")))?;
        if let Some(&k) = u32::try_from(i).ok().and_then(|i| slot.get(&i)) {
            chosen[k] = Some(p);
        }
    }
    // LAS before 1.4 counts returns 1 to 5 only; a file holding later returns is written as
    // 1.4 (the records are unchanged), or the writer's check refuses it.
    let mut header = header;
    if chosen.iter().flatten().any(|p| p.return_number > 5) && header.version() < las::Version::new(1, 4) {
        let mut b = las::Builder::from(header);
        b.version = las::Version::new(1, 4);
        header = b.into_header().map_err(|e| bad(output, e))?;
    }
    let tmp = temp_name(output);
    let result = (|| {
        let file = std::fs::File::create(&tmp).map_err(|e| bad(&tmp, e))?;
        let mut w = las::Writer::new(std::io::BufWriter::new(file), header).map_err(|e| bad(output, e))?;
        let mut written = Ok(());
        for &i in keep {
            let p = chosen[slot[&i]].clone();
            written = match p {
                Some(p) => w.write_point(p).map_err(|e| bad(output, e)),
                None => Err(bad(input, format!("point {i} is past the end of the file"))),
            };
            if written.is_err() {
                break;
            }
        }
        if written.is_ok() {
            written = w.close().map_err(|e| bad(output, e));
        }
        if written.is_err() {
            // The writer's Drop would try to finish the file again (and the laz encoder
            // can panic on a half-written stream): drop it without finishing.
            std::mem::forget(w);
            return written;
        }
        drop(w);
        std::fs::rename(&tmp, output).map_err(|e| bad(output, e))
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// LAS to LAS: the input's header and VLRs byte for byte with the counts, returns per number
/// and bounds of the chosen points patched in, then each chosen record as stored, then the
/// EVLRs (LAS 1.4) with their offset patched.
fn copy_records(input: &Path, d: &[u8], output: &Path, keep: &[u32], extra: &[Column]) -> Result<()> {
    let table = read_raw(input, d)?;
    let offset = u32_at(d, 96) as usize;
    let record = usize::from(u16_at(d, 105));
    let header_size = usize::from(u16_at(d, 94));
    let wide = (d[24], d[25]) >= (1, 4) && header_size >= 375 && offset >= 375;
    let n = table.len();
    for c in extra {
        if c.len() != keep.len() {
            return Err(bad(
                output,
                format!("column {} has {} values for {} points", c.name, c.len(), keep.len()),
            ));
        }
    }
    let (mut head, added) = header_with_extra(output, d, extra)?;
    let m = keep.len() as u64;
    let mut by_return = [0u64; 15];
    let returns = table.column("return_number").map(|c| &c.data);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &i in keep {
        let i = i as usize;
        if i >= n {
            return Err(bad(
                input,
                format!("point {i} is past the end of the file ({n} points)"),
            ));
        }
        if let Some(r) = returns.and_then(|r| r.get(i)).filter(|&&r| (1..=15).contains(&r)) {
            by_return[usize::from(*r) - 1] += 1;
        }
        for a in 0..3 {
            lo[a] = lo[a].min(table.xyz[i][a]);
            hi[a] = hi[a].max(table.xyz[i][a]);
        }
    }
    if u32_at(d, 107) != 0 || !wide {
        let legacy = u32::try_from(m).map_err(|_| bad(output, "more than 2^32 points for a LAS before 1.4"))?;
        head[107..111].copy_from_slice(&legacy.to_le_bytes());
        for (k, c) in by_return[..5].iter().enumerate() {
            let c = u32::try_from(*c).unwrap_or(u32::MAX);
            head[111 + 4 * k..115 + 4 * k].copy_from_slice(&c.to_le_bytes());
        }
    }
    if m == 0 {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    for a in 0..3 {
        head[179 + 16 * a..187 + 16 * a].copy_from_slice(&hi[a].to_le_bytes());
        head[187 + 16 * a..195 + 16 * a].copy_from_slice(&lo[a].to_le_bytes());
    }
    let mut evlrs: &[u8] = &[];
    if wide {
        head[247..255].copy_from_slice(&m.to_le_bytes());
        for (k, c) in by_return.iter().enumerate() {
            head[255 + 8 * k..263 + 8 * k].copy_from_slice(&c.to_le_bytes());
        }
        let start = u64::from_le_bytes(d[235..243].try_into().unwrap_or_default());
        let count = u32_at(d, 243);
        let end_of_points = (offset + n * record) as u64;
        if count > 0 && start >= end_of_points && start <= d.len() as u64 {
            evlrs = &d[usize::try_from(start).unwrap_or(d.len())..];
            let new_start = head.len() as u64 + m * (record + added) as u64;
            head[235..243].copy_from_slice(&new_start.to_le_bytes());
        }
    }
    super::atomic_write(output, |w| {
        let io = |e: std::io::Error| bad(output, e);
        w.write_all(&head).map_err(io)?;
        let mut buf = Vec::with_capacity(record + added);
        for (k, &i) in keep.iter().enumerate() {
            let at = offset + i as usize * record;
            buf.clear();
            buf.extend_from_slice(&d[at..at + record]);
            for c in extra {
                buf.extend_from_slice(c.bytes(k));
            }
            w.write_all(&buf).map_err(io)?;
        }
        w.write_all(evlrs).map_err(io)
    })
}

/// The input's header and VLRs with `extra` described in its extra-bytes VLR (extended, or
/// added), the offset to the points, the VLR count and the record length patched; and the
/// bytes each record grows by. Without extra columns: the bytes as they are.
fn header_with_extra(output: &Path, d: &[u8], extra: &[Column]) -> Result<(Vec<u8>, usize)> {
    let offset = u32_at(d, 96) as usize;
    if extra.is_empty() {
        return Ok((d[..offset].to_vec(), 0));
    }
    let header_size = usize::from(u16_at(d, 94));
    let record = usize::from(u16_at(d, 105));
    let (min_len, ..) = layout(d[104]).unwrap_or((record, None, None, false));
    let count = u32_at(d, 100);
    let vlrs = las_extra::vlrs(d, header_size, count, offset);
    let added: usize = extra.iter().map(|c| c.ty.size()).sum();
    let new_record = u16::try_from(record + added)
        .map_err(|_| bad(output, format!("records of {record} bytes cannot take {added} more")))?;
    let mut head = d[..header_size].to_vec();
    let mut found = false;
    let mut vlr_end = header_size;
    for (user, id, data) in &vlrs {
        if user == "LASF_Spec" && *id == 4 && !found {
            found = true;
            let gap = (record - min_len).saturating_sub(las_extra::described_len(data));
            let mut body = data.to_vec();
            las_extra::rename_clashes(&mut body, extra);
            body.extend_from_slice(&las_extra::entries(extra, gap));
            let len = u16::try_from(body.len()).map_err(|_| bad(output, "extra-bytes VLR too long"))?;
            head.extend_from_slice(&d[vlr_end..vlr_end + 54]);
            let at = head.len() - 54;
            head[at + 20..at + 22].copy_from_slice(&len.to_le_bytes());
            head.extend_from_slice(&body);
        } else {
            head.extend_from_slice(&d[vlr_end..vlr_end + 54 + data.len()]);
        }
        vlr_end += 54 + data.len();
    }
    if !found {
        head.extend_from_slice(&las_extra::vlr(&las_extra::entries(extra, record - min_len)));
        head[100..104].copy_from_slice(&(count + 1).to_le_bytes());
    }
    // Whatever lay between the VLRs and the points (padding, user data) stays.
    head.extend_from_slice(&d[vlr_end.min(offset)..offset]);
    let points_at = u32::try_from(head.len()).map_err(|_| bad(output, "header too long"))?;
    head[96..100].copy_from_slice(&points_at.to_le_bytes());
    head[105..107].copy_from_slice(&new_record.to_le_bytes());
    Ok((head, added))
}
