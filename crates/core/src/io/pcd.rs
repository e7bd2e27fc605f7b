//! PCD (Point Cloud Library) coordinates: `ascii`, `binary` and `binary_compressed` (an LZF
//! block holding the data field by field), PCD v.5 and v0.7 headers, x/y/z of type F (4 or 8
//! bytes), I or U. Points whose x, y or z is NaN (the invalid pixels of organised RGB-D
//! frames) are skipped with a warning that says how many.

use super::bad;
use crate::error::Result;
use std::path::Path;

struct Field {
    name: String,
    size: usize,
    kind: u8,
    count: usize,
}

/// Reads the valid (finite) points of a PCD file.
pub fn read_points(path: &Path) -> Result<Vec<[f64; 3]>> {
    let data = std::fs::read(path).map_err(|e| bad(path, e))?;
    let mut at = 0usize;
    let mut fields: Vec<Field> = Vec::new();
    let (mut sizes, mut types, mut counts) = (Vec::new(), Vec::new(), Vec::new());
    let mut points = None;
    let mut width_height = (None, None);
    let mut encoding = None;
    let mut line_no = 0;
    while encoding.is_none() {
        let end = data[at..]
            .iter()
            .position(|&b| b == b'\n')
            .map(|p| at + p)
            .ok_or_else(|| bad(path, "header ends before its DATA line"))?;
        let line = String::from_utf8_lossy(&data[at..end]).trim().to_owned();
        at = end + 1;
        line_no += 1;
        if line.starts_with('#') || line.is_empty() {
            continue;
        }
        let mut words = line.split_whitespace();
        let key = words.next().unwrap_or("");
        let rest: Vec<&str> = words.collect();
        let parse_all = |what: &str| -> Result<Vec<usize>> {
            rest.iter()
                .map(|w| {
                    w.parse()
                        .map_err(|_| bad(path, format!("header line {line_no}: bad {what} `{w}`")))
                })
                .collect()
        };
        match key {
            "FIELDS" | "COLUMNS" => {
                fields = rest
                    .iter()
                    .map(|n| Field {
                        name: (*n).to_owned(),
                        size: 4,
                        kind: b'F',
                        count: 1,
                    })
                    .collect()
            }
            "SIZE" => sizes = parse_all("SIZE")?,
            "TYPE" => types = rest.iter().map(|t| t.bytes().next().unwrap_or(b'?')).collect(),
            "COUNT" => counts = parse_all("COUNT")?,
            "WIDTH" => width_height.0 = parse_all("WIDTH")?.first().copied(),
            "HEIGHT" => width_height.1 = parse_all("HEIGHT")?.first().copied(),
            "POINTS" => points = parse_all("POINTS")?.first().copied(),
            "DATA" => encoding = Some(rest.first().copied().unwrap_or("").to_owned()),
            _ => {}
        }
    }
    if fields.is_empty() {
        return Err(bad(path, "no FIELDS line"));
    }
    for (k, f) in fields.iter_mut().enumerate() {
        f.size = sizes.get(k).copied().unwrap_or(4);
        f.kind = types.get(k).copied().unwrap_or(b'F');
        f.count = counts.get(k).copied().unwrap_or(1);
        if !matches!((f.kind, f.size), (b'F', 4 | 8) | (b'I' | b'U', 1 | 2 | 4 | 8)) {
            return Err(bad(
                path,
                format!(
                    "field {} has unsupported TYPE {} SIZE {}",
                    f.name, f.kind as char, f.size
                ),
            ));
        }
    }
    let n = points
        .or(match width_height {
            (Some(w), Some(h)) => Some(w * h),
            _ => None,
        })
        .ok_or_else(|| bad(path, "no POINTS (or WIDTH and HEIGHT) line"))?;
    let index = |name: &str| {
        fields
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| bad(path, format!("no field {name}")))
    };
    let axes = [index("x")?, index("y")?, index("z")?];
    let stride: usize = fields.iter().map(|f| f.size * f.count).sum();
    let value = |bytes: &[u8], f: &Field| -> f64 {
        let mut a = [0u8; 8];
        a[..f.size].copy_from_slice(&bytes[..f.size]);
        match (f.kind, f.size) {
            (b'F', 4) => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            (b'F', _) => f64::from_le_bytes(a),
            (b'I', 1) => f64::from(a[0] as i8),
            (b'I', 2) => f64::from(i16::from_le_bytes([a[0], a[1]])),
            (b'I', 4) => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            (b'U', 1) => f64::from(a[0]),
            (b'U', 2) => f64::from(u16::from_le_bytes([a[0], a[1]])),
            (b'U', 4) => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
            #[allow(clippy::cast_precision_loss, reason = "64-bit integer coordinates, as f64")]
            (b'I', _) => i64::from_le_bytes(a) as f64,
            #[allow(clippy::cast_precision_loss, reason = "64-bit integer coordinates, as f64")]
            _ => u64::from_le_bytes(a) as f64,
        }
    };
    let mut out = Vec::with_capacity(n);
    match encoding.as_deref() {
        Some("ascii") => {
            let text = String::from_utf8_lossy(&data[at..]);
            let mut rows = text.lines().filter(|l| !l.trim().is_empty());
            let column: Vec<usize> = starts(&fields, |f| f.count);
            for i in 0..n {
                let line = rows
                    .next()
                    .ok_or_else(|| bad(path, format!("DATA ends after {i} of {n} points")))?;
                let w: Vec<&str> = line.split_whitespace().collect();
                let get = |a: usize| -> Result<f64> {
                    let s = w
                        .get(column[axes[a]])
                        .ok_or_else(|| bad(path, format!("point {i}: too few columns")))?;
                    match *s {
                        "nan" | "NaN" | "-nan" => Ok(f64::NAN),
                        s => s
                            .parse()
                            .map_err(|_| bad(path, format!("point {i}: cannot read `{s}`"))),
                    }
                };
                out.push([get(0)?, get(1)?, get(2)?]);
            }
        }
        Some("binary") => {
            let body = &data[at..];
            if body.len() < n * stride {
                return Err(bad(
                    path,
                    format!(
                        "binary data truncated: {n} points need {} bytes at offset {at}, the file has {}",
                        n * stride,
                        body.len()
                    ),
                ));
            }
            let offs: Vec<usize> = starts(&fields, |f| f.size * f.count);
            for i in 0..n {
                let rec = &body[i * stride..];
                out.push(axes.map(|k| value(&rec[offs[k]..], &fields[k])));
            }
        }
        Some("binary_compressed") => {
            let word = |o: usize| -> Result<usize> {
                data.get(o..o + 4)
                    .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
                    .ok_or_else(|| bad(path, format!("truncated at offset {o}: no compressed block sizes")))
            };
            let (packed, unpacked) = (word(at)?, word(at + 4)?);
            let block = data.get(at + 8..at + 8 + packed).ok_or_else(|| {
                bad(
                    path,
                    format!("compressed block of {packed} bytes at offset {} is truncated", at + 8),
                )
            })?;
            if unpacked != n * stride {
                return Err(bad(
                    path,
                    format!("header says {n} points of {stride} bytes, the block unpacks to {unpacked}"),
                ));
            }
            let raw = lzf_decompress(block, unpacked)
                .map_err(|e| bad(path, format!("LZF block at offset {}: {e}", at + 8)))?;
            // Field by field: all of field 0, then all of field 1, ...
            let field_at: Vec<usize> = starts(&fields, |f| n * f.size * f.count);
            for i in 0..n {
                out.push(axes.map(|k| {
                    let f = &fields[k];
                    value(&raw[field_at[k] + i * f.size * f.count..], f)
                }));
            }
        }
        other => return Err(bad(path, format!("unknown DATA encoding {other:?}"))),
    }
    let before = out.len();
    out.retain(|p| p.iter().all(|c| c.is_finite()));
    if out.len() < before {
        log::warn!(
            "{}: skipped {} of {before} points with NaN or infinite coordinates",
            path.display(),
            before - out.len()
        );
    }
    Ok(out)
}

/// Decompresses an LZF block (the format of liblzf, which PCL uses) of known size.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> std::result::Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(out_len);
    let mut i = 0;
    while i < input.len() {
        let ctrl = usize::from(input[i]);
        i += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input.get(i..i + len).ok_or("literal run past the end of the block")?;
            out.extend_from_slice(lit);
            i += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += usize::from(*input.get(i).ok_or("length byte past the end")?);
                i += 1;
            }
            let back = ((ctrl & 0x1f) << 8) + usize::from(*input.get(i).ok_or("offset byte past the end")?) + 1;
            i += 1;
            let start = out.len().checked_sub(back).ok_or("back reference before the start")?;
            for k in 0..len + 2 {
                let b = out[start + k];
                out.push(b);
            }
        }
        if out.len() > out_len {
            return Err(format!("unpacks to more than the declared {out_len} bytes"));
        }
    }
    if out.len() != out_len {
        return Err(format!("unpacks to {} bytes, the header declares {out_len}", out.len()));
    }
    Ok(out)
}

/// Where each field starts when fields follow one another and field f takes `len(f)`.
fn starts(fields: &[Field], len: impl Fn(&Field) -> usize) -> Vec<usize> {
    let mut at = 0;
    fields
        .iter()
        .map(|f| {
            let s = at;
            at += len(f);
            s
        })
        .collect()
}
