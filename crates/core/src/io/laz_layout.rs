//! Where a LAZ file's points are: its header ([`Head`]), the LASzip VLR, and the plan of
//! arithmetic-coded runs ([`Chunk`]s from the chunk table, a table at the end of the file,
//! layered chunks walked from their own size headers, or one pointwise stream), with the
//! damaged-file checks each layout allows. Decoding is in [`super::laz`].

use super::las::{u16_at, u32_at};
use super::{bad, las_extra, unwind};
use crate::error::Result;
use ::laz::laszip::{ChunkTable, ChunkTableEntry};
use ::laz::{LazItemType, LazVlr};
use std::io::Cursor;
use std::path::Path;

/// The public-header fields the LAZ path needs (the LAS reader parses the rest).
#[derive(Debug, Clone)]
pub(super) struct Head {
    /// Offset of the point data (and size of the header plus VLRs).
    pub(super) offset: usize,
    pub(super) header_size: usize,
    /// Points declared (the 64-bit count of LAS 1.4 when set).
    pub(super) count: u64,
    /// Bytes per uncompressed record.
    pub(super) record: usize,
    /// Whether the 64-bit count at 247 is used (LAS 1.4).
    pub(super) wide: bool,
}

/// Reads the public header of a LAS/LAZ file (magic and 227 bytes checked by the caller).
pub(super) fn head(path: &Path, d: &[u8]) -> Result<Head> {
    let header_size = usize::from(u16_at(d, 94));
    let offset = u32_at(d, 96) as usize;
    let record = usize::from(u16_at(d, 105));
    let mut count = u64::from(u32_at(d, 107));
    let wide = (d[24], d[25]) >= (1, 4) && header_size >= 375 && d.len() >= 255;
    if wide {
        let c = u64::from_le_bytes(d[247..255].try_into().unwrap_or_default());
        if c != 0 {
            count = c;
        }
    }
    if header_size < 227 || offset < header_size || offset > d.len() {
        return Err(bad(
            path,
            format!(
                "LAS header says the header is {header_size} bytes and the points start at offset {offset}; \
                 the header needs at least 227 bytes, the points start after it and inside the file ({} bytes)",
                d.len()
            ),
        ));
    }
    Ok(Head {
        offset,
        header_size,
        count,
        record,
        wide,
    })
}

/// The laszip VLR, checked: known items of the right sizes that add up to the record length.
pub(super) fn laz_vlr(path: &Path, d: &[u8], h: &Head) -> Result<(LazVlr, u16)> {
    let data = las_extra::vlrs(d, h.header_size, u32_at(d, 100), h.offset)
        .into_iter()
        .find(|(user, id, _)| user == LazVlr::USER_ID && *id == LazVlr::RECORD_ID)
        .map(|(_, _, data)| data)
        .ok_or_else(|| {
            bad(
                path,
                "LAZ without its laszip VLR (user `laszip encoded`, record 22204): cannot decode the points",
            )
        })?;
    let compressor = data.get(..2).map_or(0, |b| u16::from_le_bytes([b[0], b[1]]));
    let vlr = LazVlr::read_from(data).map_err(|e| bad(path, format!("laszip VLR: {e}")))?;
    if vlr.items().is_empty() {
        return Err(bad(path, "laszip VLR lists no point items"));
    }
    let mut total = 0usize;
    for item in vlr.items() {
        let (want, versions) = match item.item_type() {
            LazItemType::Point10 => (20, 1..=2),
            LazItemType::GpsTime => (8, 1..=2),
            LazItemType::RGB12 => (6, 1..=2),
            LazItemType::WavePacket13 => (29, 1..=2),
            LazItemType::Byte(n) => (usize::from(n), 1..=2),
            LazItemType::Point14 => (30, 3..=3),
            LazItemType::RGB14 => (6, 3..=3),
            LazItemType::RGBNIR14 => (8, 3..=3),
            LazItemType::WavePacket14 => (29, 3..=3),
            LazItemType::Byte14(n) => (usize::from(n), 3..=3),
        };
        if usize::from(item.size()) != want || want == 0 || !versions.contains(&item.version()) {
            return Err(bad(
                path,
                format!(
                    "laszip VLR: item {:?} of {} bytes, version {} is not one LASzip defines ({want} bytes, version {versions:?})",
                    item.item_type(),
                    item.size(),
                    item.version()
                ),
            ));
        }
        total += want;
    }
    let layered = vlr.items()[0].version() >= 3;
    if vlr.items().iter().any(|i| (i.version() >= 3) != layered) || total != h.record {
        return Err(bad(
            path,
            format!(
                "laszip VLR describes {total}-byte points (items {:?}), the header {}-byte records",
                vlr.items().iter().map(|i| i.item_type()).collect::<Vec<_>>(),
                h.record
            ),
        ));
    }
    if !(1..=3).contains(&compressor) || (compressor == 3) != layered {
        return Err(bad(
            path,
            format!("laszip VLR: compressor {compressor} does not fit its items (1 pointwise, 2 chunked, 3 layered for formats 6-10)"),
        ));
    }
    Ok((vlr, compressor))
}

/// One arithmetic-coded run of points: a chunk, or a whole pointwise stream.
#[derive(Debug, Clone, Copy)]
pub(super) struct Chunk {
    /// File offset of its first compressed byte.
    pub(super) at: usize,
    /// Compressed bytes.
    pub(super) bytes: usize,
    /// Points it holds.
    pub(super) points: u64,
    /// Points before it in the file (for error messages).
    pub(super) first: u64,
}

/// How a file's points are laid out.
pub(super) enum Plan {
    /// Chunks from a table: decoded in parallel.
    Chunks(Vec<Chunk>),
    /// One stream decoded in order, resetting every `chunk_size` points (`u32::MAX - 1`: never).
    Stream { chunk: Chunk, chunk_size: u32 },
}

fn i64_at(d: &[u8], o: usize) -> Option<i64> {
    d.get(o..o + 8)
        .map(|b| i64::from_le_bytes(b.try_into().unwrap_or_default()))
}

/// Finds the chunks (see the module note for the layouts).
pub(super) fn plan(path: &Path, d: &[u8], h: &Head, vlr: &LazVlr, compressor: u16) -> Result<Plan> {
    let at = h.offset;
    let end = d.len();
    if compressor == 1 {
        return Ok(Plan::Stream {
            chunk: Chunk {
                at,
                bytes: end - at,
                points: h.count,
                first: 0,
            },
            chunk_size: u32::MAX - 1,
        });
    }
    let stored = i64_at(d, at).ok_or_else(|| bad(path, format!("LAZ point data truncated at offset {at}")))?;
    let from_end = if end >= at + 16 { i64_at(d, end - 8) } else { None };
    // The offset at the point data promises a table (which must then be there); when it is
    // -1 (or any value not past it), the last 8 bytes may hold the offset, and are taken for
    // one only when they point inside the file: otherwise they are compressed points and the
    // file has no table.
    let found = if stored > at as i64 {
        Some((at, stored))
    } else {
        from_end
            .filter(|&t| t > at as i64 && t.saturating_add(16) <= end as i64)
            .map(|t| (end - 8, t))
    };
    match found {
        Some((from, table)) => from_table(path, d, h, vlr, from, table),
        None => without_table(path, d, h, vlr, compressor, (stored, from_end)),
    }
}

/// The plan of a file whose chunk table is not found: `stored` is the offset at the point
/// data, `from_end` the file's last 8 bytes.
fn without_table(
    path: &Path,
    d: &[u8],
    h: &Head,
    vlr: &LazVlr,
    compressor: u16,
    (stored, from_end): (i64, Option<i64>),
) -> Result<Plan> {
    let (at, data, end) = (h.offset, h.offset + 8, d.len());
    if vlr.uses_variable_size_chunks() {
        return Err(bad(
            path,
            format!(
                "LAZ chunk table missing: variable-size chunks need it, and neither the offset stored at byte {at} \
                 ({stored}) nor the file's last 8 bytes ({}) point past the point data",
                from_end.unwrap_or(-1)
            ),
        ));
    }
    if compressor == 3 {
        return walk_layered(path, d, data, vlr, h).map(Plan::Chunks);
    }
    // A streaming writer's file without a table: fixed-size chunks, one after the other.
    Ok(Plan::Stream {
        chunk: Chunk {
            at: data,
            bytes: end - data,
            points: h.count,
            first: 0,
        },
        chunk_size: vlr.chunk_size(),
    })
}

/// The chunks of the table at offset `table` (the offset read at byte `from`), checked
/// against the point data and the header's count.
fn from_table(path: &Path, d: &[u8], h: &Head, vlr: &LazVlr, from: usize, table: i64) -> Result<Plan> {
    let (data, end) = (h.offset + 8, d.len());
    let t = usize::try_from(table).unwrap_or(usize::MAX);
    if t.checked_add(8).is_none_or(|e| e > end) {
        return Err(bad(
            path,
            format!(
                "LAZ chunk table missing: the offset stored at byte {from} is {table}, the chunk table needs at least \
                 8 bytes between offset {data} and the end of the file ({end})"
            ),
        ));
    }
    let n = u32_at(d, t + 4) as usize;
    // Each chunk holds at least one compressed byte: a larger count is damage (and must not
    // size an allocation).
    if n > t - data {
        return Err(bad(
            path,
            format!(
                "LAZ chunk table at offset {t} lists {n} chunks, more than the {} bytes of point data can hold",
                t - data
            ),
        ));
    }
    if n == 0 {
        return if h.count == 0 {
            Ok(Plan::Chunks(Vec::new()))
        } else {
            Err(bad(
                path,
                format!(
                    "LAZ chunk table at offset {t} lists no chunk, the header declares {} points",
                    h.count
                ),
            ))
        };
    }
    let variable = vlr.uses_variable_size_chunks();
    let reached = std::cell::Cell::new(0);
    let entries = unwind::guarded(path, &reached, || {
        let mut c = Cursor::new(d);
        c.set_position(t as u64);
        ChunkTable::read(&mut c, variable).map_err(|e| bad(path, format!("LAZ chunk table at offset {t}: {e}")))
    })?;
    table_chunks(path, h, vlr, entries.as_ref(), t, n).map(Plan::Chunks)
}

/// The chunks that the `n` table `entries` (the table at offset `t`) describe, each checked
/// to fit the point data, and all of them to hold the header's count.
fn table_chunks(
    path: &Path,
    h: &Head,
    vlr: &LazVlr,
    entries: &[ChunkTableEntry],
    t: usize,
    n: usize,
) -> Result<Vec<Chunk>> {
    let data = h.offset + 8;
    let variable = vlr.uses_variable_size_chunks();
    let size = u64::from(vlr.chunk_size());
    let mut chunks = Vec::with_capacity(n);
    let (mut pos, mut first) = (data as u64, 0u64);
    for (k, e) in entries.iter().enumerate() {
        let points = if variable {
            e.point_count
        } else if k + 1 < n {
            size
        } else {
            h.count.saturating_sub(size * (n as u64 - 1))
        };
        let fits = pos.checked_add(e.byte_count).is_some_and(|e| e <= t as u64);
        // Damaged variable-size tables can list any count: no more than the header's in all.
        let counted = first.checked_add(points).is_some_and(|f| f <= h.count);
        if !fits || !counted || e.byte_count == 0 || points == 0 || (!variable && points > size) {
            return Err(bad(
                path,
                format!(
                    "LAZ chunk table at offset {t}: chunk {k} of {n} ({} bytes from offset {pos}, {points} points) \
                     does not fit the point data (offsets {data}..{t}, {} points declared, {size} per chunk)",
                    e.byte_count, h.count
                ),
            ));
        }
        chunks.push(Chunk {
            at: usize::try_from(pos).unwrap_or(usize::MAX),
            bytes: usize::try_from(e.byte_count).unwrap_or(usize::MAX),
            points,
            first,
        });
        pos += e.byte_count;
        first += points;
    }
    if first != h.count {
        return Err(bad(
            path,
            format!(
                "LAZ chunk table at offset {t} holds {first} points in {n} chunks, the header declares {}",
                h.count
            ),
        ));
    }
    Ok(chunks)
}

/// Layered chunks (formats 6–10) start with their first point raw, then their point count
/// and one size per layer; the decoder allocates each layer's size before reading it, so
/// the sizes must fit the chunk. Returns the count and the chunk's whole size in bytes.
fn layered_size(vlr: &LazVlr, body: &[u8], record: usize) -> std::result::Result<(u64, usize), String> {
    let layers: usize = vlr
        .items()
        .iter()
        .map(|i| match i.item_type() {
            LazItemType::Point14 => 9,
            LazItemType::RGBNIR14 => 2,
            LazItemType::Byte14(n) => usize::from(n),
            _ => 1,
        })
        .sum();
    let need = record + 4 + 4 * layers;
    let head = body.get(record..need).ok_or_else(|| {
        format!(
            "a layered chunk of {} bytes cannot hold its {layers} layer sizes",
            body.len()
        )
    })?;
    let word = |k: usize| {
        u64::from(u32::from_le_bytes([
            head[4 * k],
            head[4 * k + 1],
            head[4 * k + 2],
            head[4 * k + 3],
        ]))
    };
    let sum: u64 = (1..=layers).map(word).sum();
    if sum > (body.len() - need) as u64 {
        return Err(format!(
            "layer sizes add up to {sum} bytes, {} are left in the chunk",
            body.len() - need
        ));
    }
    Ok((word(0), need + usize::try_from(sum).unwrap_or(usize::MAX)))
}

/// [`layered_size`], and the count must be the one its table (or hierarchy) gives.
pub(super) fn check_layers(vlr: &LazVlr, body: &[u8], record: usize, points: u64) -> std::result::Result<(), String> {
    let (count, _) = layered_size(vlr, body, record)?;
    if count != points {
        return Err(format!(
            "the layered chunk holds {count} points, its table (or hierarchy) says {points}"
        ));
    }
    Ok(())
}

/// The chunks of a layered file without a table, found one after the other from their own
/// sizes (as LASzip readers do).
fn walk_layered(path: &Path, d: &[u8], data: usize, vlr: &LazVlr, h: &Head) -> Result<Vec<Chunk>> {
    let (mut at, mut first) = (data, 0u64);
    let mut chunks = Vec::new();
    while first < h.count {
        let (points, bytes) = layered_size(vlr, &d[at..], h.record).map_err(|why| {
            bad(
                path,
                format!("LAZ without a chunk table: the chunk at offset {at}: {why}"),
            )
        })?;
        if points == 0 || first + points > h.count {
            return Err(bad(
                path,
                format!(
                    "LAZ without a chunk table: the chunk at offset {at} holds {points} points, {} of the {} declared are left",
                    h.count - first,
                    h.count
                ),
            ));
        }
        chunks.push(Chunk {
            at,
            bytes,
            points,
            first,
        });
        first += points;
        at += bytes;
    }
    Ok(chunks)
}
