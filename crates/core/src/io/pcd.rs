//! PCD (Point Cloud Library): `ascii`, `binary` and `binary_compressed` (an LZF block
//! holding the data field by field), PCD v.5 and v0.7 headers, x/y/z of type F (4 or 8
//! bytes), I or U; every other field (`rgb` F4 with packed colour bits, `rgba` U4,
//! `intensity`, normals, ...) becomes a column of its declared type (a field with COUNT > 1
//! one column per element, `name_0`, `name_1`, ...; padding fields `_` dropped). Points whose
//! x, y or z is NaN (the invalid pixels of organised RGB-D frames) are skipped by
//! [`super::read`] with a warning that says how many.

use super::progress::Progress;
use super::{bad, Column, Format, ScalarType, Table};
use crate::error::Result;
use std::path::Path;

struct Field {
    name: String,
    size: usize,
    kind: u8,
    count: usize,
}

/// The header's keyword values as written (the last line of each kind wins), unchecked.
#[derive(Default)]
struct Keywords {
    fields: Vec<Field>,
    sizes: Vec<usize>,
    types: Vec<u8>,
    counts: Vec<usize>,
    points: Option<usize>,
    width_height: (Option<usize>, Option<usize>),
    encoding: Option<String>,
}

/// A checked header: typed fields, the point count, the DATA encoding and where it starts.
struct Header {
    fields: Vec<Field>,
    /// Points declared.
    n: usize,
    encoding: Option<String>,
    /// Byte offset of the data.
    body: usize,
    /// Lines in the header (for ascii line numbers).
    lines: usize,
}

/// Where each field of a point goes: x, y, z by field index, every other field's elements
/// to an output column (`slots[field][element]`).
struct Layout {
    axes: [usize; 3],
    /// Bytes per binary record.
    stride: usize,
    types: Vec<ScalarType>,
    slots: Vec<Vec<Option<usize>>>,
}

/// Reads every point of a PCD file (NaN points included; [`super::read`] drops them).
pub fn read(path: &Path, progress: &Progress) -> Result<Table> {
    let data = super::map(path)?;
    let h = parse_header(path, &data)?;
    let n = h.n;
    let (axes, stride) = axes_and_stride(path, &h.fields, n)?;
    // Room for what the file can hold (the count is checked against the data below).
    let room = n.min(data.len());
    let (l, mut columns) = layout(&h.fields, axes, stride, room);
    let mut out = Vec::with_capacity(room);
    let dest = (&mut out, &mut columns[..]);
    match h.encoding.as_deref() {
        Some("ascii") => read_ascii(path, &data, &h, &l, dest, progress)?,
        Some("binary") => read_binary(path, &data, &h, &l, dest, progress)?,
        Some("binary_compressed") => read_compressed(path, &data, &h, &l, dest, progress)?,
        other => return Err(bad(path, format!("unknown DATA encoding {other:?}"))),
    }
    Ok(Table {
        xyz: out,
        columns,
        format: Format::Pcd,
        skipped: 0,
    })
}

/// Reads the header lines up to DATA: the keywords, the data's offset and the lines read.
fn keywords(path: &Path, data: &[u8]) -> Result<(Keywords, usize, usize)> {
    let mut kw = Keywords::default();
    let mut at = 0usize;
    let mut line_no = 0;
    while kw.encoding.is_none() {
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
                kw.fields = rest
                    .iter()
                    .map(|n| Field {
                        name: (*n).to_owned(),
                        size: 4,
                        kind: b'F',
                        count: 1,
                    })
                    .collect()
            }
            "SIZE" => kw.sizes = parse_all("SIZE")?,
            "TYPE" => kw.types = rest.iter().map(|t| t.bytes().next().unwrap_or(b'?')).collect(),
            "COUNT" => kw.counts = parse_all("COUNT")?,
            "WIDTH" => kw.width_height.0 = parse_all("WIDTH")?.first().copied(),
            "HEIGHT" => kw.width_height.1 = parse_all("HEIGHT")?.first().copied(),
            "POINTS" => kw.points = parse_all("POINTS")?.first().copied(),
            "DATA" => kw.encoding = Some(rest.first().copied().unwrap_or("").to_owned()),
            "VERSION" | "VIEWPOINT" => {}
            other => {
                return Err(bad(
                    path,
                    format!(
                        "header line {line_no}: unknown keyword `{}` (not a PCD file?)",
                        other.chars().take(24).collect::<String>().escape_debug()
                    ),
                ))
            }
        }
    }
    Ok((kw, at, line_no))
}

/// Reads and checks the header: every field of a known type and count, a point count.
fn parse_header(path: &Path, data: &[u8]) -> Result<Header> {
    let (kw, body, lines) = keywords(path, data)?;
    let mut fields = kw.fields;
    if fields.is_empty() {
        return Err(bad(path, "no FIELDS line"));
    }
    for (k, f) in fields.iter_mut().enumerate() {
        f.size = kw.sizes.get(k).copied().unwrap_or(4);
        f.kind = kw.types.get(k).copied().unwrap_or(b'F');
        f.count = kw.counts.get(k).copied().unwrap_or(1);
        if f.count == 0 || f.count > 1 << 16 {
            return Err(bad(
                path,
                format!("field {} has COUNT {}, expected 1 to 65536", f.name, f.count),
            ));
        }
        if ScalarType::from_pcd(f.kind, f.size).is_none() {
            return Err(bad(
                path,
                format!(
                    "field {} has unsupported TYPE {} SIZE {}",
                    f.name, f.kind as char, f.size
                ),
            ));
        }
    }
    let n = kw
        .points
        .or(match kw.width_height {
            (Some(w), Some(h)) => w.checked_mul(h),
            _ => None,
        })
        .ok_or_else(|| bad(path, "no POINTS (or WIDTH and HEIGHT) line"))?;
    Ok(Header {
        fields,
        n,
        encoding: kw.encoding,
        body,
        lines,
    })
}

/// The fields holding x, y and z, and the bytes per record (checked to fit in memory for
/// `n` points).
fn axes_and_stride(path: &Path, fields: &[Field], n: usize) -> Result<([usize; 3], usize)> {
    let index = |name: &str| {
        fields
            .iter()
            .position(|f| f.name == name)
            .ok_or_else(|| bad(path, format!("no field {name}")))
    };
    let axes = [index("x")?, index("y")?, index("z")?];
    let stride: usize = fields.iter().map(|f| f.size * f.count).sum();
    if n.checked_mul(stride).is_none_or(|b| b > isize::MAX as usize) {
        return Err(bad(
            path,
            format!("POINTS {n} of {stride} bytes cannot be held in memory"),
        ));
    }
    Ok((axes, stride))
}

/// The output columns (room for `room` values each) and where each field's elements go.
fn layout(fields: &[Field], axes: [usize; 3], stride: usize, room: usize) -> (Layout, Vec<Column>) {
    let n_cols = |f: &Field| if f.name == "_" { 0 } else { f.count };
    // Output column of each (field, element); x, y and z are not columns.
    let mut columns: Vec<Column> = Vec::new();
    let mut slots: Vec<Vec<Option<usize>>> = Vec::new();
    for (k, f) in fields.iter().enumerate() {
        let ty = ScalarType::from_pcd(f.kind, f.size).unwrap_or(ScalarType::F32);
        slots.push(
            (0..f.count)
                .map(|e| {
                    if axes.contains(&k) || e >= n_cols(f) {
                        return None;
                    }
                    let name = if f.count == 1 {
                        f.name.clone()
                    } else {
                        format!("{}_{e}", f.name)
                    };
                    columns.push(Column::with_capacity(&name, ty, room));
                    Some(columns.len() - 1)
                })
                .collect(),
        );
    }
    let types: Vec<ScalarType> = fields
        .iter()
        .map(|f| ScalarType::from_pcd(f.kind, f.size).unwrap_or(ScalarType::F32))
        .collect();
    let l = Layout {
        axes,
        stride,
        types,
        slots,
    };
    (l, columns)
}

/// `DATA ascii`: one point per non-empty line, the values of each field in turn.
fn read_ascii(
    path: &Path,
    data: &[u8],
    h: &Header,
    l: &Layout,
    (out, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let (n, fields) = (h.n, &h.fields);
    let text = String::from_utf8_lossy(&data[h.body..]);
    let mut rows = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let column: Vec<usize> = starts(fields, |f| f.count);
    let total: usize = fields.iter().map(|f| f.count).sum();
    for i in 0..n {
        progress.tick(i, n);
        let (no, line) = rows
            .next()
            .ok_or_else(|| bad(path, format!("DATA ends after {i} of {n} points")))?;
        let line_no = h.lines + 1 + no;
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.len() < total {
            return Err(bad(
                path,
                format!("line {line_no} (point {i}): {} values, expected {total}", w.len()),
            ));
        }
        let mut p = [0.0; 3];
        for (k, f) in fields.iter().enumerate() {
            for e in 0..f.count {
                let word = w[column[k] + e];
                let fail = || {
                    bad(
                        path,
                        format!("line {line_no} (point {i}): cannot read {} `{word}`", f.name),
                    )
                };
                if let Some(a) = l.axes.iter().position(|&x| x == k) {
                    p[a] = match word {
                        "nan" | "NaN" | "-nan" => f64::NAN,
                        s => super::ply::as_declared(s.parse().map_err(|_| fail())?, l.types[k]),
                    };
                } else if let Some(c) = l.slots[k][e] {
                    super::ply::encode_text(word, l.types[k], &mut columns[c].data).ok_or_else(fail)?;
                }
            }
        }
        out.push(p);
    }
    Ok(())
}

/// `DATA binary`: `n` records of `stride` bytes, the fields one after the other.
fn read_binary(
    path: &Path,
    data: &[u8],
    h: &Header,
    l: &Layout,
    (out, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let (n, stride, at) = (h.n, l.stride, h.body);
    let body = &data[at..];
    if body.len() < n * stride {
        return Err(bad(
            path,
            format!(
                "binary data truncated: {n} points of {stride} bytes need {} bytes from offset {at}, the file has {}",
                n * stride,
                body.len()
            ),
        ));
    }
    let offs: Vec<usize> = starts(&h.fields, |f| f.size * f.count);
    for rec in body[..n * stride].chunks_exact(stride.max(1)) {
        out.push(l.axes.map(|k| l.types[k].decode(&rec[offs[k]..])));
        progress.tick(out.len(), n);
        for (k, f) in h.fields.iter().enumerate() {
            for (e, slot) in l.slots[k].iter().enumerate() {
                if let Some(c) = *slot {
                    let o = offs[k] + e * f.size;
                    columns[c].data.extend_from_slice(&rec[o..o + f.size]);
                }
            }
        }
    }
    Ok(())
}

/// `DATA binary_compressed`: the two block sizes, then one LZF block holding the data field
/// by field.
fn read_compressed(
    path: &Path,
    data: &[u8],
    h: &Header,
    l: &Layout,
    (out, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let (n, stride, at, fields) = (h.n, l.stride, h.body, &h.fields);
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
    let raw = lzf_decompress(block, unpacked).map_err(|e| bad(path, format!("LZF block at offset {}: {e}", at + 8)))?;
    // Field by field: all of field 0, then all of field 1, ...
    let field_at: Vec<usize> = starts(fields, |f| n * f.size * f.count);
    for i in 0..n {
        progress.tick(i, n);
        out.push(l.axes.map(|k| {
            let f = &fields[k];
            l.types[k].decode(&raw[field_at[k] + i * f.size * f.count..])
        }));
    }
    for (k, f) in fields.iter().enumerate() {
        for (e, slot) in l.slots[k].iter().enumerate() {
            if let Some(c) = *slot {
                let col = &mut columns[c].data;
                for i in 0..n {
                    let o = field_at[k] + (i * f.count + e) * f.size;
                    col.extend_from_slice(&raw[o..o + f.size]);
                }
            }
        }
    }
    Ok(())
}

/// Decompresses an LZF block (the format of liblzf, which PCL uses) of known size.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> std::result::Result<Vec<u8>, String> {
    // LZF expands at most ~90x (a 264-byte back reference from 2 bytes).
    let mut out = Vec::with_capacity(out_len.min(input.len().saturating_mul(132)));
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
