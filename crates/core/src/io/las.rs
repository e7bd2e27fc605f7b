//! LAS and LAZ (1.0–1.4). `.las` is read straight from a memory map: the public header
//! (magic, version, point data offset, format, record length, count, scale, offset), then
//! every fixed-size record, xyz scaled to f64, with every other field of the point format
//! as a column (`fields`: intensity, returns, classification and its flags, scan angle,
//! user data, point source id, colour, gps time, NIR, waveform packet) and the described
//! extra bytes; taken column by column from blocks of records on rayon's threads. `.laz`
//! (and any LAS whose format byte flags compression) goes through `laz.rs` (the `laz`
//! decoder, chunk by chunk), whose records this reader parses, giving the same columns.
//! The header's bounds are not trusted: the pipeline computes its own from the points.
//!
//! [`write_selected`] (in `las_write.rs`) writes chosen points as LAS or LAZ, keeping the
//! input's header (scale, offset, version, format, CRS and other VLRs) and each chosen
//! point's whole record.

use super::progress::Progress;
use super::{bad, las_extra, map, unwind, Column, Format, ScalarType, Table};

pub use super::las_info::{info, LasInfo, VlrInfo};
pub use super::las_write::{write_moved, write_selected, Quantisation};
use crate::error::Result;
use std::cell::Cell;
use std::path::Path;

/// What one LAS point field is (the `las` crate path reads it from a decoded point).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Intensity,
    Return,
    Returns,
    Class,
    ScanDirection,
    Edge,
    Synthetic,
    KeyPoint,
    Withheld,
    Overlap,
    Channel,
    ScanAngleRank,
    ScanAngle,
    UserData,
    SourceId,
    Red,
    Green,
    Blue,
    GpsTime,
    Nir,
    WavePacket,
    WaveOffset,
    WaveSize,
    WaveLocation,
    WaveXt,
    WaveYt,
    WaveZt,
    /// Described extra bytes (the readers add these from the VLR).
    Extra,
}

/// One column of a LAS point format: its name and type, the byte of the record it is read
/// from, and for a bit field its shift and mask (else the value's bytes as stored).
#[derive(Clone, Debug)]
pub(super) struct Field {
    pub(super) name: String,
    pub(super) ty: ScalarType,
    at: usize,
    bits: Option<(u8, u8)>,
    kind: Kind,
}

/// Every field of point format `format` (0–10) but x, y, z, in column order: intensity,
/// return_number, number_of_returns, classification, scan_direction (1: left to right),
/// edge_of_flight_line, synthetic, key_point, withheld, for formats 6–10 overlap and
/// scanner_channel, then scan_angle_rank (i8 degrees, formats 0–5) or scan_angle (i16 in
/// 0.006° steps, formats 6–10), user_data, point_source_id, red/green/blue, gps_time, nir,
/// and the waveform packet fields (formats 4, 5, 9, 10). Flags are u8 0/1.
pub(super) fn fields(format: u8) -> Vec<Field> {
    use Kind::*;
    use ScalarType::{F32, F64, I16, I8, U16, U32, U64, U8};
    let Some((_, colour, gps, extended)) = layout(format) else {
        return Vec::new();
    };
    let f = |name: &str, ty, at, bits, kind| Field {
        name: name.to_owned(),
        ty,
        at,
        bits,
        kind,
    };
    let mut v = vec![f("intensity", U16, 12, None, Intensity)];
    if extended {
        v.extend([
            f("return_number", U8, 14, Some((0, 15)), Return),
            f("number_of_returns", U8, 14, Some((4, 15)), Returns),
            f("classification", U8, 16, None, Class),
            f("scan_direction", U8, 15, Some((6, 1)), ScanDirection),
            f("edge_of_flight_line", U8, 15, Some((7, 1)), Edge),
            f("synthetic", U8, 15, Some((0, 1)), Synthetic),
            f("key_point", U8, 15, Some((1, 1)), KeyPoint),
            f("withheld", U8, 15, Some((2, 1)), Withheld),
            f("overlap", U8, 15, Some((3, 1)), Overlap),
            f("scanner_channel", U8, 15, Some((4, 3)), Channel),
            f("scan_angle", I16, 18, None, ScanAngle),
            f("user_data", U8, 17, None, UserData),
            f("point_source_id", U16, 20, None, SourceId),
        ]);
    } else {
        v.extend([
            f("return_number", U8, 14, Some((0, 7)), Return),
            f("number_of_returns", U8, 14, Some((3, 7)), Returns),
            f("classification", U8, 15, Some((0, 31)), Class),
            f("scan_direction", U8, 14, Some((6, 1)), ScanDirection),
            f("edge_of_flight_line", U8, 14, Some((7, 1)), Edge),
            f("synthetic", U8, 15, Some((5, 1)), Synthetic),
            f("key_point", U8, 15, Some((6, 1)), KeyPoint),
            f("withheld", U8, 15, Some((7, 1)), Withheld),
            f("scan_angle_rank", I8, 16, None, ScanAngleRank),
            f("user_data", U8, 17, None, UserData),
            f("point_source_id", U16, 18, None, SourceId),
        ]);
    }
    if let Some(o) = colour {
        v.extend([
            f("red", U16, o, None, Red),
            f("green", U16, o + 2, None, Green),
            f("blue", U16, o + 4, None, Blue),
        ]);
    }
    if let Some(o) = gps {
        v.push(f("gps_time", F64, o, None, GpsTime));
    }
    if matches!(format, 8 | 10) {
        v.push(f("nir", U16, 36, None, Nir));
    }
    let wave = match format {
        4 => Some(28),
        5 => Some(34),
        9 => Some(30),
        10 => Some(38),
        _ => None,
    };
    if let Some(o) = wave {
        v.extend([
            f("wave_packet_descriptor_index", U8, o, None, WavePacket),
            f("waveform_data_offset", U64, o + 1, None, WaveOffset),
            f("waveform_packet_size", U32, o + 9, None, WaveSize),
            f("return_point_waveform_location", F32, o + 13, None, WaveLocation),
            f("waveform_x_t", F32, o + 17, None, WaveXt),
            f("waveform_y_t", F32, o + 21, None, WaveYt),
            f("waveform_z_t", F32, o + 25, None, WaveZt),
        ]);
    }
    v
}

/// (name, type) of every column the readers make of a record of point format `format`,
/// `record` bytes long, with the described extra bytes.
pub(super) fn fields_of(format: u8, record: usize, described: Vec<las_extra::ExtraDim>) -> Vec<(String, ScalarType)> {
    let min_len = layout(format).map_or(record, |l| l.0);
    with_extra(format, min_len, record, described)
        .into_iter()
        .map(|f| (f.name, f.ty))
        .collect()
}

/// The fields of `format` followed by the extra bytes an extra-bytes VLR (`described`)
/// names, those that fit a record of `record` bytes and clash with no earlier name.
fn with_extra(format: u8, min_len: usize, record: usize, described: Vec<las_extra::ExtraDim>) -> Vec<Field> {
    let mut v = fields(format);
    for dim in described {
        let at = min_len + dim.offset;
        if at + dim.ty.size() > record || v.iter().any(|c| c.name == dim.name) {
            continue;
        }
        v.push(Field {
            name: dim.name,
            ty: dim.ty,
            at,
            bits: None,
            kind: Kind::Extra,
        });
    }
    v
}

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
        return super::laz::read(path, &data, progress);
    }
    read_raw(path, &data, progress)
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
    read_raw_columns(path, d, progress, None)
}

/// [`read_raw`] making only the columns named in `only` (every column when None).
pub(super) fn read_raw_columns(path: &Path, d: &[u8], progress: &Progress, only: Option<&[&str]>) -> Result<Table> {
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
    let (min_len, ..) = layout(format).ok_or_else(|| {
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
    // Extra bytes described by a LASF_Spec 4 VLR: one column each, bytes as stored.
    let described = las_extra::vlrs(d, header_size, u32_at(d, 100), offset)
        .into_iter()
        .find(|(user, id, _)| user == "LASF_Spec" && *id == 4)
        .map(|(_, _, data)| las_extra::parse(data))
        .unwrap_or_default();
    let mut specs = with_extra(format, min_len, record, described);
    if let Some(only) = only {
        specs.retain(|f| only.contains(&f.name.as_str()));
    }
    let records = &d[offset..offset + n * record];
    let mut xyz = vec![[0.0; 3]; n];
    let mut outs: Vec<Vec<u8>> = specs.iter().map(|f| vec![0u8; n * f.ty.size()]).collect();
    // Blocks of records (a few hundred KiB, in cache while each column is taken from them),
    // on rayon's threads; each block writes its own slice of every column.
    const BLOCK: usize = 1 << 13;
    let mut parts: Vec<Vec<&mut [u8]>> = Vec::with_capacity(n.div_ceil(BLOCK));
    {
        let mut chunks: Vec<_> = outs
            .iter_mut()
            .zip(&specs)
            .map(|(o, f)| o.chunks_mut(BLOCK * f.ty.size()))
            .collect();
        for _ in 0..n.div_ceil(BLOCK) {
            parts.push(chunks.iter_mut().map(|c| c.next().unwrap_or_default()).collect());
        }
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    use rayon::prelude::*;
    records
        .par_chunks(BLOCK * record)
        .zip(xyz.par_chunks_mut(BLOCK))
        .zip(parts.into_par_iter())
        .for_each(|((recs, xyz), cols)| {
            for (p, r) in xyz.iter_mut().zip(recs.chunks_exact(record)) {
                let c = |a: usize| f64::from(i32::from_le_bytes([r[4 * a], r[4 * a + 1], r[4 * a + 2], r[4 * a + 3]]));
                *p = [0, 1, 2].map(|a| c(a) * scale[a] + origin[a]);
            }
            for (f, out) in specs.iter().zip(cols) {
                take(f, recs, record, out);
            }
            let k = done.fetch_add(xyz.len(), std::sync::atomic::Ordering::Relaxed);
            progress.at(k + xyz.len(), n);
        });
    let columns = specs
        .iter()
        .zip(outs)
        .map(|(f, data)| col(&f.name, f.ty, data))
        .collect();
    Ok(Table {
        xyz,
        columns,
        format: Format::Las,
        skipped: 0,
    })
}

/// Field `f` of every record of `recs` into `out` (one value per record).
fn take(f: &Field, recs: &[u8], record: usize, out: &mut [u8]) {
    fn copy<const S: usize>(recs: &[u8], record: usize, at: usize, out: &mut [u8]) {
        for (o, r) in out.chunks_exact_mut(S).zip(recs.chunks_exact(record)) {
            o.copy_from_slice(&r[at..at + S]);
        }
    }
    match (f.bits, f.ty.size()) {
        (Some((shift, mask)), _) => {
            for (o, r) in out.iter_mut().zip(recs.chunks_exact(record)) {
                *o = (r[f.at] >> shift) & mask;
            }
        }
        (None, 1) => copy::<1>(recs, record, f.at, out),
        (None, 2) => copy::<2>(recs, record, f.at, out),
        (None, 4) => copy::<4>(recs, record, f.at, out),
        _ => copy::<8>(recs, record, f.at, out),
    }
}

fn col(name: &str, ty: ScalarType, data: Vec<u8>) -> Column {
    Column {
        name: name.to_owned(),
        ty,
        data,
    }
}

/// Reads any LAS or LAZ file through the `las` crate's point iterator (the baseline that
/// `pcresample bench --stage read` compares the own readers with).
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
    let code = format.to_u8().map_err(|e| bad(path, e))?;
    let dims = header
        .vlrs()
        .iter()
        .find(|v| v.user_id == "LASF_Spec" && v.record_id == 4)
        .map(|v| las_extra::parse(&v.data))
        .unwrap_or_default();
    let (min_len, ..) = layout(code).ok_or_else(|| bad(path, format!("unknown LAS point data format {code}")))?;
    let record = min_len + usize::from(format.extra_bytes);
    // The same columns as the memory-mapped reader (extra bytes at their offset past the
    // standard fields).
    let specs = with_extra(code, min_len, record, dims);
    let mut xyz = Vec::with_capacity(n);
    let mut outs: Vec<Vec<u8>> = specs.iter().map(|f| Vec::with_capacity(n * f.ty.size())).collect();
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
        // Field by field over cache-sized runs of points: one match per field and run.
        for run in batch.chunks(2048) {
            xyz.extend(run.iter().map(|p| [p.x, p.y, p.z]));
            for (f, out) in specs.iter().zip(&mut outs) {
                put(f, run, format.is_extended, min_len, out);
            }
        }
    }
    if xyz.len() as u64 != declared {
        return Err(bad(
            path,
            format!("the header declares {declared} points, the file holds {}", xyz.len()),
        ));
    }
    let columns = specs
        .iter()
        .zip(outs)
        .map(|(f, data)| col(&f.name, f.ty, data))
        .collect();
    Ok(Table {
        xyz,
        columns,
        format: Format::Laz,
        skipped: 0,
    })
}

/// Appends field `f` of each decoded point of `run` to `out`, as the record stores it.
fn put(f: &Field, run: &[las::Point], extended: bool, min_len: usize, out: &mut Vec<u8>) {
    use Kind::*;
    macro_rules! each {
        (|$p:ident| $bytes:expr) => {
            for $p in run {
                out.extend_from_slice(&$bytes);
            }
        };
    }
    match f.kind {
        Intensity => each!(|p| p.intensity.to_le_bytes()),
        Return => each!(|p| [p.return_number]),
        Returns => each!(|p| [p.number_of_returns]),
        // Formats 0–5 keep class 12 (overlap) in the classification bits; the crate turns
        // it into class 1 with its overlap flag.
        Class => each!(|p| {
            let c = u8::from(p.classification);
            [if !extended && p.is_overlap && c == 1 { 12 } else { c }]
        }),
        ScanDirection => each!(|p| [u8::from(p.scan_direction == las::point::ScanDirection::LeftToRight)]),
        Edge => each!(|p| [u8::from(p.is_edge_of_flight_line)]),
        Synthetic => each!(|p| [u8::from(p.is_synthetic)]),
        KeyPoint => each!(|p| [u8::from(p.is_key_point)]),
        Withheld => each!(|p| [u8::from(p.is_withheld)]),
        Overlap => each!(|p| [u8::from(p.is_overlap)]),
        Channel => each!(|p| [p.scanner_channel]),
        #[allow(clippy::cast_possible_truncation, reason = "the crate's f32 holds the stored i8")]
        ScanAngleRank => each!(|p| (p.scan_angle.round() as i8).to_le_bytes()),
        // The crate's f32 is the stored i16 times 0.006 (f32): dividing back and rounding
        // recovers it exactly.
        #[allow(clippy::cast_possible_truncation, reason = "the stored i16, recovered")]
        ScanAngle => each!(|p| ((p.scan_angle / 0.006_f32).round() as i16).to_le_bytes()),
        UserData => each!(|p| [p.user_data]),
        SourceId => each!(|p| p.point_source_id.to_le_bytes()),
        Red => each!(|p| p.color.unwrap_or_default().red.to_le_bytes()),
        Green => each!(|p| p.color.unwrap_or_default().green.to_le_bytes()),
        Blue => each!(|p| p.color.unwrap_or_default().blue.to_le_bytes()),
        GpsTime => each!(|p| p.gps_time.unwrap_or(0.0).to_le_bytes()),
        Nir => each!(|p| p.nir.unwrap_or(0).to_le_bytes()),
        WavePacket => each!(|p| [p.waveform.unwrap_or_default().wave_packet_descriptor_index]),
        WaveOffset => each!(|p| p
            .waveform
            .unwrap_or_default()
            .byte_offset_to_waveform_data
            .to_le_bytes()),
        WaveSize => each!(|p| p
            .waveform
            .unwrap_or_default()
            .waveform_packet_size_in_bytes
            .to_le_bytes()),
        WaveLocation => each!(|p| p
            .waveform
            .unwrap_or_default()
            .return_point_waveform_location
            .to_le_bytes()),
        WaveXt => each!(|p| p.waveform.unwrap_or_default().x_t.to_le_bytes()),
        WaveYt => each!(|p| p.waveform.unwrap_or_default().y_t.to_le_bytes()),
        WaveZt => each!(|p| p.waveform.unwrap_or_default().z_t.to_le_bytes()),
        Extra => {
            let (at, size) = (f.at - min_len, f.ty.size());
            for p in run {
                match p.extra_bytes.get(at..at + size) {
                    Some(b) => out.extend_from_slice(b),
                    None => out.resize(out.len() + size, 0),
                }
            }
        }
    }
}
