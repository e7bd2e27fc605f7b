//! What a LAS/LAZ header says, for `pcresample info`: version, point format, record length,
//! scale and offset, the coordinate reference system (the name in a WKT VLR, or a summary of
//! the GeoTIFF key directory: EPSG codes, citations, linear unit), the VLRs and EVLRs, and
//! the point-record fields the readers turn into columns. Read from the uncompressed
//! header, so LAZ costs no decoding.

use super::las::{f64_at, fields_of, u16_at, u32_at};
use super::{bad, las_extra, map, ScalarType};
use crate::error::Result;
use std::path::Path;

/// One variable-length record (or extended one, LAS 1.4) of a LAS header.
#[derive(Debug, Clone, PartialEq)]
pub struct VlrInfo {
    /// User id (`LASF_Projection`, `LASF_Spec`, `copc`, ...).
    pub user_id: String,
    /// Record id.
    pub record_id: u16,
    /// The description field.
    pub description: String,
    /// Bytes of data.
    pub length: u64,
    /// True for an EVLR (after the points).
    pub extended: bool,
}

/// The header of a LAS/LAZ file.
#[derive(Debug, Clone, PartialEq)]
pub struct LasInfo {
    /// Major, minor version (1.0 to 1.4).
    pub version: (u8, u8),
    /// Point data record format (0–10).
    pub point_format: u8,
    /// LAZ (LASzip-compressed points).
    pub compressed: bool,
    /// Bytes per point record (extra bytes included).
    pub record_length: u16,
    /// Points the header declares.
    pub points: u64,
    /// Scale per axis.
    pub scale: [f64; 3],
    /// Offset per axis.
    pub offset: [f64; 3],
    /// The CRS, summarised (None when the file has no CRS record).
    pub crs: Option<String>,
    /// VLRs, then EVLRs.
    pub vlrs: Vec<VlrInfo>,
    /// The point-record fields read as columns (name, type), in column order.
    pub fields: Vec<(String, ScalarType)>,
}

/// Reads the header of the LAS/LAZ file `path`.
pub fn info(path: &Path) -> Result<LasInfo> {
    let d = map(path)?;
    if d.len() < 227 || &d[..4] != b"LASF" {
        return Err(bad(path, "not a LAS/LAZ file (no `LASF` header)"));
    }
    let version = (d[24], d[25]);
    let header_size = usize::from(u16_at(&d, 94));
    let offset_to_points = u32_at(&d, 96) as usize;
    let format = d[104] & 0x3f;
    let record_length = u16_at(&d, 105);
    let mut points = u64::from(u32_at(&d, 107));
    let wide = version >= (1, 4) && header_size >= 375 && d.len() >= 375;
    if wide {
        let n = u64::from_le_bytes(d[247..255].try_into().unwrap_or_default());
        if n != 0 {
            points = n;
        }
    }
    let mut records: Vec<(VlrInfo, &[u8])> = las_extra::vlrs(&d, header_size, u32_at(&d, 100), offset_to_points)
        .into_iter()
        .map(|(user_id, record_id, data)| {
            (
                VlrInfo {
                    user_id,
                    record_id,
                    description: String::new(),
                    length: data.len() as u64,
                    extended: false,
                },
                data,
            )
        })
        .collect();
    // Descriptions: 32 bytes after each 54-byte VLR header's first 22.
    let mut at = header_size;
    for (v, data) in &mut records {
        v.description = text(&d[at + 22..at + 54]);
        at += 54 + data.len();
    }
    if wide {
        let mut at = usize::try_from(u64::from_le_bytes(d[235..243].try_into().unwrap_or_default())).unwrap_or(0);
        for _ in 0..u32_at(&d, 243) {
            let Some(h) = d.get(at..at + 60).filter(|_| at > 0) else {
                break;
            };
            let length = u64::from_le_bytes(h[20..28].try_into().unwrap_or_default());
            let end = usize::try_from(length).ok().and_then(|l| (at + 60).checked_add(l));
            let data = end.and_then(|e| d.get(at + 60..e)).unwrap_or_default();
            records.push((
                VlrInfo {
                    user_id: text(&h[2..18]),
                    record_id: u16::from_le_bytes([h[18], h[19]]),
                    description: text(&h[28..60]),
                    length,
                    extended: true,
                },
                data,
            ));
            at = end.unwrap_or(usize::MAX);
        }
    }
    let compressed = d[104] & 0x80 != 0 || records.iter().any(|(v, _)| v.user_id == "laszip encoded");
    let described = records
        .iter()
        .find(|(v, _)| v.user_id == "LASF_Spec" && v.record_id == 4)
        .map(|(_, data)| las_extra::parse(data))
        .unwrap_or_default();
    let fields = fields_of(format, usize::from(record_length), described);
    Ok(LasInfo {
        version,
        point_format: format,
        compressed,
        record_length,
        points,
        scale: [f64_at(&d, 131), f64_at(&d, 139), f64_at(&d, 147)],
        offset: [f64_at(&d, 155), f64_at(&d, 163), f64_at(&d, 171)],
        crs: crs(&records),
        vlrs: records.into_iter().map(|(v, _)| v).collect(),
        fields,
    })
}

fn text(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).trim().to_owned()
}

/// The CRS records summarised: a WKT's name (and top-level EPSG code), and the GeoTIFF keys.
fn crs(records: &[(VlrInfo, &[u8])]) -> Option<String> {
    let find = |id: u16| {
        records
            .iter()
            .find(|(v, _)| v.user_id == "LASF_Projection" && v.record_id == id)
            .map(|(_, d)| *d)
    };
    let mut parts = Vec::new();
    if let Some(w) = find(2112) {
        parts.push(format!("WKT {}", wkt_name(&text(w))));
    }
    if let Some(keys) = find(34735) {
        parts.push(format!("GeoTIFF {}", geotiff(keys, find(34737).unwrap_or_default())));
    }
    (!parts.is_empty()).then(|| parts.join("; "))
}

/// `NAME (KEYWORD, EPSG:CODE)` of a WKT (1 or 2) string: the first keyword's quoted name and
/// the authority code at the top level, if any.
pub(crate) fn wkt_name(wkt: &str) -> String {
    let Some(open) = wkt.find('[') else {
        return format!("(unreadable WKT, {} characters)", wkt.len());
    };
    let keyword = wkt[..open].trim();
    let name = wkt[open + 1..]
        .trim_start()
        .strip_prefix('"')
        .and_then(|r| r.split('"').next())
        .unwrap_or("?");
    // The CRS's own authority is the AUTHORITY/ID node at depth 1.
    let mut depth = 0usize;
    let mut code = None;
    for (i, c) in wkt.char_indices() {
        match c {
            '[' | '(' => depth += 1,
            ']' | ')' => depth = depth.saturating_sub(1),
            _ if depth == 1 => {
                let rest = &wkt[i..];
                for tag in ["AUTHORITY[", "ID["] {
                    if let Some(body) = rest.strip_prefix(tag) {
                        let f: Vec<&str> = body
                            .split(']')
                            .next()
                            .unwrap_or("")
                            .split(',')
                            .map(|s| s.trim().trim_matches('"'))
                            .collect();
                        if f.len() >= 2 {
                            code = Some(format!("{}:{}", f[0], f[1]));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    match code {
        Some(c) => format!("{name} ({keyword}, {c})"),
        None => format!("{name} ({keyword})"),
    }
}

/// The GeoTIFF key directory (LAS `LASF_Projection` 34735) summarised: the projected or
/// geographic CRS code (or its citation when user-defined), the vertical CRS and the linear
/// unit. `ascii` is the GeoAsciiParams record (34737) that citations point into.
pub(crate) fn geotiff(keys: &[u8], ascii: &[u8]) -> String {
    let words: Vec<u16> = keys.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
    let n = words.get(3).copied().map_or(0, usize::from);
    let mut get = std::collections::BTreeMap::new();
    for k in words.get(4..).unwrap_or_default().chunks_exact(4).take(n) {
        get.insert(k[0], (k[1], k[2], k[3]));
    }
    let value = |id: u16| get.get(&id).filter(|(loc, ..)| *loc == 0).map(|(.., v)| *v);
    let citation = |id: u16| {
        get.get(&id).filter(|(loc, ..)| *loc == 34737).map(|&(_, count, at)| {
            let (at, count) = (usize::from(at), usize::from(count));
            let s = ascii.get(at..(at + count).min(ascii.len())).unwrap_or_default();
            text(s).trim_end_matches('|').replace('|', "; ")
        })
    };
    let defined = |v: u16| v != 0 && v != 32767;
    let mut parts = Vec::new();
    match (value(3072), value(2048)) {
        (Some(p), _) if defined(p) => parts.push(format!("projected EPSG:{p}")),
        (_, Some(g)) if defined(g) && value(3072).is_none() => parts.push(format!("geographic EPSG:{g}")),
        (p, _) => {
            let kind = if p.is_some() { "projected" } else { "geographic" };
            match citation(3073).or_else(|| citation(1026)).or_else(|| citation(2049)) {
                Some(c) => parts.push(format!("user-defined {kind} CRS \"{c}\"")),
                None => parts.push(format!("user-defined {kind} CRS")),
            }
        }
    }
    if let Some(v) = value(4096).filter(|&v| defined(v)) {
        parts.push(format!("vertical EPSG:{v}"));
    }
    if let Some(u) = value(3076) {
        let name = match u {
            9001 => "metre",
            9002 => "foot",
            9003 => "US survey foot",
            _ => "unit",
        };
        parts.push(format!("{name} (EPSG:{u})"));
    }
    parts.join(", ")
}
