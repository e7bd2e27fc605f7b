//! LAS and LAZ out: [`write_selected`]. LAS to LAS copies the input's header, VLRs, chosen
//! records and EVLRs byte for byte from a memory map, patching only the counts, returns per
//! number, bounds and offsets, and appends added columns (score, weight, ...) as described
//! extra bytes. LAZ in or out goes through the `las` crate (records only).

use super::las::{layout, read_raw, u16_at, u32_at};
use super::{bad, las_extra, map, temp_name, unwind, Column, Format};
use crate::error::Result;
use std::path::Path;

/// Writes the points `keep` of the LAS/LAZ file `input` (in that order) to `output`, LAZ
/// when `compress`, with the input's header (version, point format, scale, offset, VLRs
/// such as the CRS; counts and bounds recomputed), via a temporary file and a rename.
///
/// The `extra` columns (one value per kept point, e.g. score, weight, index) are appended to
/// each record as described extra bytes (LAS and LAZ alike).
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
    if !extra.is_empty() {
        let had = usize::from(builder.point_format.extra_bytes);
        let added: usize = extra.iter().map(|c| c.ty.size()).sum();
        builder.point_format.extra_bytes =
            u16::try_from(had + added).map_err(|_| bad(output, format!("records cannot take {added} more bytes")))?;
        match builder
            .vlrs
            .iter_mut()
            .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
        {
            Some(v) => {
                let gap = had.saturating_sub(las_extra::described_len(&v.data));
                las_extra::rename_clashes(&mut v.data, extra);
                v.data.extend_from_slice(&las_extra::entries(extra, gap));
            }
            None => builder.vlrs.push(las::Vlr {
                user_id: "LASF_Spec".into(),
                record_id: 4,
                description: "extra bytes".into(),
                data: las_extra::entries(extra, had),
            }),
        }
    }
    let header = builder.into_header().map_err(|e| bad(output, e))?;
    // Gather the chosen records in one pass over the input, then write them in `keep` order.
    let mut slot = std::collections::HashMap::with_capacity(keep.len());
    for (k, &i) in keep.iter().enumerate() {
        slot.entry(i).or_insert(k);
    }
    let mut chosen: Vec<Option<las::Point>> = vec![None; keep.len()];
    let reached = std::cell::Cell::new(0);
    unwind::guarded(input, &reached, || {
        for (i, p) in reader.points().enumerate() {
            reached.set(i as u64);
            let p = p.map_err(|e| bad(input, format!("point {i}: {e}")))?;
            if let Some(&k) = u32::try_from(i).ok().and_then(|i| slot.get(&i)) {
                chosen[k] = Some(p);
            }
        }
        Ok(())
    })?;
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
        for (k, &i) in keep.iter().enumerate() {
            let p = chosen[slot[&i]].clone();
            written = match p {
                Some(mut p) => {
                    for c in extra {
                        p.extra_bytes.extend_from_slice(c.bytes(k));
                    }
                    w.write_point(p).map_err(|e| bad(output, e))
                }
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
    let table = read_raw(input, d, &super::Progress::default())?;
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
