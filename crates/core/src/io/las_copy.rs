//! LAS to LAS by copying: the input's header, VLRs, chosen records and EVLRs byte for byte
//! from a memory map, with only the counts, returns per number, bounds and offsets patched,
//! added columns appended as described extra bytes, and COPC records dropped (see
//! [`super::las_write`], which calls [`copy_records`] when neither side is LAZ).

use super::las::{layout, read_raw_columns, u16_at, u32_at};
use super::las_write::{is_copc, Moved};
use super::{bad, las_extra, Column, Table};
use crate::error::Result;
use std::path::Path;

/// LAS to LAS: the input's header and VLRs byte for byte with the counts, returns per number
/// and bounds of the chosen points patched in, then each chosen record as stored, then the
/// EVLRs (LAS 1.4) with their offset patched. COPC records are dropped; moved points get
/// their X, Y, Z (and the header its scale and offset) patched.
pub(super) fn copy_records(
    input: &Path,
    d: &[u8],
    output: &Path,
    keep: &[u32],
    extra: &[Column],
    moved: Moved<'_>,
) -> Result<()> {
    // Coordinates and return numbers (for the header); the records themselves are copied.
    let table = read_raw_columns(input, d, &super::Progress::default(), Some(&["return_number"]))?;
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
    let ints = moved_integers(output, &mut head, moved, n)?;
    let kept = tally(input, &table, keep, &ints, moved)?;
    let m = keep.len() as u64;
    patch_counts(output, &mut head, d, wide, m, &kept)?;
    let mut evlrs: Vec<u8> = Vec::new();
    if wide {
        let end_of_points = (offset + n * record) as u64;
        evlrs = patch_wide(&mut head, d, m, &kept.by_return, end_of_points, record + added);
    }
    super::atomic_write(output, |w| {
        let io = |e: std::io::Error| bad(output, e);
        w.write_all(&head).map_err(io)?;
        let mut buf = Vec::with_capacity(record + added);
        for (k, &i) in keep.iter().enumerate() {
            let at = offset + i as usize * record;
            buf.clear();
            buf.extend_from_slice(&d[at..at + record]);
            if let Some(q) = ints.get(i as usize) {
                for (a, v) in q.iter().enumerate() {
                    buf[4 * a..4 * a + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            for c in extra {
                buf.extend_from_slice(c.bytes(k));
            }
            w.write_all(&buf).map_err(io)?;
        }
        w.write_all(&evlrs).map_err(io)
    })
}

/// The record integers of the moved points (every point, in file order; empty when none
/// moved), with their scale and offset patched into `head`.
fn moved_integers(output: &Path, head: &mut [u8], moved: Moved<'_>, n: usize) -> Result<Vec<[i32; 3]>> {
    let mut ints: Vec<[i32; 3]> = Vec::new();
    if let Some((xyz, q)) = moved {
        if xyz.len() != n {
            return Err(bad(output, format!("{} coordinates for {n} points", xyz.len())));
        }
        #[allow(clippy::cast_possible_truncation, reason = "checked to fit i32 by quantisation()")]
        ints.extend(xyz.iter().map(|p| [0, 1, 2].map(|a| q.integer(p[a], a) as i32)));
        for a in 0..3 {
            head[131 + 8 * a..139 + 8 * a].copy_from_slice(&q.scale[a].to_le_bytes());
            head[155 + 8 * a..163 + 8 * a].copy_from_slice(&q.offset[a].to_le_bytes());
        }
    }
    Ok(ints)
}

/// What the header says of the kept points: how many of each return number, their bounds.
struct Kept {
    by_return: [u64; 15],
    lo: [f64; 3],
    hi: [f64; 3],
}

/// Counts the returns and bounds of the points `keep` (each checked to be in the file).
fn tally(input: &Path, table: &Table, keep: &[u32], ints: &[[i32; 3]], moved: Moved<'_>) -> Result<Kept> {
    let n = table.len();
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
        let p = match moved {
            Some((_, q)) => [0, 1, 2].map(|a| f64::from(ints[i][a]) * q.scale[a] + q.offset[a]),
            None => table.xyz[i],
        };
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    Ok(Kept { by_return, lo, hi })
}

/// Patches the legacy point counts (when used) and the bounds of the `m` kept points.
fn patch_counts(output: &Path, head: &mut [u8], d: &[u8], wide: bool, m: u64, kept: &Kept) -> Result<()> {
    if u32_at(d, 107) != 0 || !wide {
        let legacy = u32::try_from(m).map_err(|_| bad(output, "more than 2^32 points for a LAS before 1.4"))?;
        head[107..111].copy_from_slice(&legacy.to_le_bytes());
        for (k, c) in kept.by_return[..5].iter().enumerate() {
            let c = u32::try_from(*c).unwrap_or(u32::MAX);
            head[111 + 4 * k..115 + 4 * k].copy_from_slice(&c.to_le_bytes());
        }
    }
    let (lo, hi) = if m == 0 {
        ([0.0; 3], [0.0; 3])
    } else {
        (kept.lo, kept.hi)
    };
    for a in 0..3 {
        head[179 + 16 * a..187 + 16 * a].copy_from_slice(&hi[a].to_le_bytes());
        head[187 + 16 * a..195 + 16 * a].copy_from_slice(&lo[a].to_le_bytes());
    }
    Ok(())
}

/// LAS 1.4: patches the 64-bit counts, and the EVLRs' offset and count when they follow the
/// points (`end_of_points` in the input); returns the EVLRs kept.
fn patch_wide(
    head: &mut [u8],
    d: &[u8],
    m: u64,
    by_return: &[u64; 15],
    end_of_points: u64,
    new_record: usize,
) -> Vec<u8> {
    let mut evlrs: Vec<u8> = Vec::new();
    head[247..255].copy_from_slice(&m.to_le_bytes());
    for (k, c) in by_return.iter().enumerate() {
        head[255 + 8 * k..263 + 8 * k].copy_from_slice(&c.to_le_bytes());
    }
    let start = u64::from_le_bytes(d[235..243].try_into().unwrap_or_default());
    let count = u32_at(d, 243);
    if count > 0 && start >= end_of_points && start <= d.len() as u64 {
        let tail = &d[usize::try_from(start).unwrap_or(d.len())..];
        let (kept, left) = kept_evlrs(tail, count);
        evlrs = kept;
        let new_start = head.len() as u64 + m * new_record as u64;
        head[235..243].copy_from_slice(&new_start.to_le_bytes());
        head[243..247].copy_from_slice(&left.to_le_bytes());
    }
    evlrs
}

/// The EVLRs of `tail` (the bytes from the first EVLR on, `count` of them) but COPC's
/// hierarchy, and how many that leaves. Bytes past the last EVLR stay.
fn kept_evlrs(tail: &[u8], count: u32) -> (Vec<u8>, u32) {
    let mut out = Vec::with_capacity(tail.len());
    let (mut at, mut left) = (0usize, 0u32);
    for _ in 0..count {
        let Some(h) = tail.get(at..at + 60) else { break };
        let user = String::from_utf8_lossy(&h[2..18]).trim_end_matches('\0').to_owned();
        let id = u16::from_le_bytes([h[18], h[19]]);
        let len = u64::from_le_bytes(h[20..28].try_into().unwrap_or_default());
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (at + 60).checked_add(l))
            .map_or(tail.len(), |e| e.min(tail.len()));
        if !is_copc(&user, id) {
            out.extend_from_slice(&tail[at..end]);
            left += 1;
        }
        at = end;
    }
    out.extend_from_slice(&tail[at.min(tail.len())..]);
    (out, left)
}

/// The input's header and VLRs with `extra` described in its extra-bytes VLR (extended, or
/// added), COPC's info VLR dropped, the offset to the points, the VLR count and the record
/// length patched; and the bytes each record grows by. Without extra columns or COPC: the
/// bytes as they are.
fn header_with_extra(output: &Path, d: &[u8], extra: &[Column]) -> Result<(Vec<u8>, usize)> {
    let offset = u32_at(d, 96) as usize;
    let header_size = usize::from(u16_at(d, 94));
    let count = u32_at(d, 100);
    let vlrs = las_extra::vlrs(d, header_size, count, offset);
    let copc = vlrs.iter().any(|(user, id, _)| is_copc(user, *id));
    if extra.is_empty() && !copc {
        return Ok((d[..offset].to_vec(), 0));
    }
    let record = usize::from(u16_at(d, 105));
    let (min_len, ..) = layout(d[104]).unwrap_or((record, None, None, false));
    let added: usize = extra.iter().map(|c| c.ty.size()).sum();
    let new_record = u16::try_from(record + added)
        .map_err(|_| bad(output, format!("records of {record} bytes cannot take {added} more")))?;
    let mut head = d[..header_size].to_vec();
    let mut found = extra.is_empty();
    let mut vlr_end = header_size;
    let mut written = count;
    for (user, id, data) in &vlrs {
        if is_copc(user, *id) {
            vlr_end += 54 + data.len();
            written -= 1;
            continue;
        }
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
        written += 1;
    }
    head[100..104].copy_from_slice(&written.to_le_bytes());
    // Whatever lay between the VLRs and the points (padding, user data) stays.
    head.extend_from_slice(&d[vlr_end.min(offset)..offset]);
    let points_at = u32::try_from(head.len()).map_err(|_| bad(output, "header too long"))?;
    head[96..100].copy_from_slice(&points_at.to_le_bytes());
    head[105..107].copy_from_slice(&new_record.to_le_bytes());
    Ok((head, added))
}
