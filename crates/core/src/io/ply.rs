//! PLY reader: ascii, binary_little_endian and binary_big_endian; the `vertex` element's
//! x, y, z of any scalar type, and every other scalar vertex property (normals, red, green,
//! blue, alpha, intensity, confidence, ...) kept as a [`Column`] of its declared type; list
//! properties of the vertex element are skipped with a warning.
//! Elements after `vertex` (faces, range grids) are ignored; header lines that are not PLY
//! keywords (the Stanford scans' stray `bye`) are skipped. Binary data is parsed straight
//! from a memory map, one pass, property by property.

use super::progress::Progress;
use super::{bad, map, Column, Format, ScalarType, Table};
use crate::error::Result;
use std::path::Path;

/// One property of a vertex record: scalar property `k` of `Header::props`, or a list
/// (count type, item type) that is skipped.
#[derive(Clone, Copy)]
enum Slot {
    Scalar(usize),
    List(ScalarType, ScalarType),
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

struct Header {
    encoding: Encoding,
    count: usize,
    props: Vec<(ScalarType, String)>,
    /// The vertex element's layout when it holds list properties (skipped), else empty.
    layout: Vec<Slot>,
    /// Byte offset of the body.
    body: usize,
    /// Lines in the header (for ascii line numbers).
    lines: usize,
}

fn parse_header(path: &Path, data: &[u8]) -> Result<Header> {
    if !data.starts_with(b"ply") || !matches!(data.get(3), Some(b'\n' | b'\r')) {
        return Err(bad(path, "not a PLY file (no `ply` magic at offset 0)"));
    }
    let end = data
        .windows(10)
        .position(|w| w == b"end_header")
        .ok_or_else(|| bad(path, "no end_header line (truncated header?)"))?;
    let mut body = end + 10;
    if data.get(body) == Some(&b'\r') {
        body += 1;
    }
    if data.get(body) == Some(&b'\n') {
        body += 1;
    }
    let header = String::from_utf8_lossy(&data[..end]);
    let mut encoding = None;
    let mut count = None;
    let mut props = Vec::new();
    let mut layout = Vec::new();
    let mut lists = Vec::new();
    let mut in_vertex = false;
    let mut vertex_first = true;
    let mut lines = 1;
    for (no, line) in header.lines().enumerate() {
        lines = no + 2;
        let at = |what: String| bad(path, format!("header line {}: {what}", no + 1));
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", f, _] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    _ => return Err(at(format!("unknown format `{f}`"))),
                })
            }
            ["element", "vertex", n] => {
                count = Some(n.parse::<usize>().map_err(|_| at(format!("bad vertex count `{n}`")))?);
                in_vertex = true;
            }
            ["element", ..] => {
                if count.is_none() {
                    vertex_first = false;
                }
                in_vertex = false;
            }
            ["property", "list", count, item, name] if in_vertex => {
                let c = ScalarType::from_ply(count)
                    .filter(|t| !matches!(t, ScalarType::F32 | ScalarType::F64))
                    .ok_or_else(|| at(format!("bad list count type `{count}` of `{name}`")))?;
                let i = ScalarType::from_ply(item)
                    .ok_or_else(|| at(format!("unknown list item type `{item}` of `{name}`")))?;
                layout.push(Slot::List(c, i));
                lists.push((*name).to_owned());
            }
            ["property", "list", ..] if in_vertex => return Err(at(format!("bad list property `{line}`"))),
            ["property", ty, name] if in_vertex => {
                let t =
                    ScalarType::from_ply(ty).ok_or_else(|| at(format!("unknown property type `{ty}` of `{name}`")))?;
                layout.push(Slot::Scalar(props.len()));
                props.push((t, (*name).to_owned()));
            }
            _ => {}
        }
    }
    let encoding = encoding.ok_or_else(|| bad(path, "no format line in the header"))?;
    let count = count.ok_or_else(|| bad(path, "no vertex element in the header"))?;
    if !vertex_first {
        return Err(bad(path, "the vertex element is not the first element"));
    }
    if lists.is_empty() {
        layout.clear();
    } else {
        log::warn!(
            "{}: skipped the vertex list propert{} {} (only scalar properties are read)",
            path.display(),
            if lists.len() == 1 { "y" } else { "ies" },
            lists.join(", ")
        );
    }
    Ok(Header {
        encoding,
        count,
        props,
        layout,
        body,
        lines,
    })
}

/// Reads the vertices of a PLY file with all their scalar properties.
pub fn read(path: &Path, progress: &Progress) -> Result<Table> {
    let data = map(path)?;
    let h = parse_header(path, &data)?;
    let find = |name: &str| {
        h.props
            .iter()
            .position(|(_, p)| p == name)
            .ok_or_else(|| bad(path, format!("no vertex property `{name}`")))
    };
    let axes = [find("x")?, find("y")?, find("z")?];
    // Room for what the file can hold: a header may claim any count (each vertex takes at
    // least one byte), and the count is checked against the data below.
    let room = h.count.min(data.len());
    let (slot, mut columns) = output_columns(&h, &axes, room);
    let mut xyz = Vec::with_capacity(room);
    let body = &data[h.body..];
    let dest = (&mut xyz, &mut columns[..]);
    if h.encoding == Encoding::Ascii {
        read_ascii(path, body, &h, (&axes, &slot), dest, progress)?;
    } else if !h.layout.is_empty() {
        read_binary_lists(path, body, &h, (&axes, &slot), dest, progress)?;
    } else {
        read_binary(path, body, &h, (&axes, &slot), dest, progress)?;
    }
    Ok(Table {
        xyz,
        columns,
        format: Format::Ply,
        skipped: 0,
    })
}

/// The output column of each property (None for x, y, z), and the columns, with room for
/// `room` values each.
fn output_columns(h: &Header, axes: &[usize; 3], room: usize) -> (Vec<Option<usize>>, Vec<Column>) {
    let mut columns: Vec<Column> = Vec::new();
    let slot: Vec<Option<usize>> = h
        .props
        .iter()
        .enumerate()
        .map(|(p, (ty, name))| {
            if axes.contains(&p) {
                None
            } else {
                columns.push(Column::with_capacity(name, *ty, room));
                Some(columns.len() - 1)
            }
        })
        .collect();
    (slot, columns)
}

/// Binary vertices of scalar properties only (fixed-size records), either byte order.
fn read_binary(
    path: &Path,
    body: &[u8],
    h: &Header,
    (axes, slot): (&[usize; 3], &[Option<usize>]),
    (xyz, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let n = h.count;
    let sizes: Vec<usize> = h.props.iter().map(|(t, _)| t.size()).collect();
    let stride: usize = sizes.iter().sum();
    let whole = body.len() / stride.max(1);
    if whole < n || n.checked_mul(stride).is_none() {
        return Err(bad(
            path,
            format!(
                "binary vertex data truncated: the header declares {n} vertices of {stride} bytes \
                 from offset {}, the file holds {whole} (it ends at offset {})",
                h.body,
                h.body + body.len()
            ),
        ));
    }
    let big = h.encoding == Encoding::Big;
    let mut offs = Vec::with_capacity(sizes.len());
    let mut o = 0;
    for s in &sizes {
        offs.push(o);
        o += s;
    }
    let ax: [(usize, ScalarType); 3] = axes.map(|k| (offs[k], h.props[k].0));
    let cols: Vec<(usize, usize, usize)> = slot
        .iter()
        .enumerate()
        .filter_map(|(p, s)| s.map(|c| (offs[p], sizes[p], c)))
        .collect();
    let mut tmp = [0u8; 8];
    for rec in body[..n * stride].chunks_exact(stride) {
        let mut p = [0.0; 3];
        for (a, &(off, ty)) in ax.iter().enumerate() {
            p[a] = if big {
                let s = ty.size();
                tmp[..s].copy_from_slice(&rec[off..off + s]);
                tmp[..s].reverse();
                ty.decode(&tmp)
            } else {
                ty.decode(&rec[off..])
            };
        }
        xyz.push(p);
        progress.tick(xyz.len(), n);
        for &(off, size, c) in &cols {
            let v = &rec[off..off + size];
            if big {
                tmp[..size].copy_from_slice(v);
                tmp[..size].reverse();
                columns[c].data.extend_from_slice(&tmp[..size]);
            } else {
                columns[c].data.extend_from_slice(v);
            }
        }
    }
    Ok(())
}

/// Ascii vertices: one per non-empty line, list properties left out ([`scalar_words`]).
fn read_ascii(
    path: &Path,
    body: &[u8],
    h: &Header,
    (axes, slot): (&[usize; 3], &[Option<usize>]),
    (xyz, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let text = String::from_utf8_lossy(body);
    let mut rows = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    for i in 0..h.count {
        progress.tick(i, h.count);
        let (no, line) = rows.next().ok_or_else(|| {
            bad(
                path,
                format!(
                    "the file ends after {i} of the {} vertices its header declares",
                    h.count
                ),
            )
        })?;
        let line_no = h.lines + 1 + no;
        let mut words: Vec<&str> = line.split_whitespace().collect();
        if !h.layout.is_empty() {
            words = scalar_words(&words, &h.layout).ok_or_else(|| {
                bad(
                    path,
                    format!("line {line_no} (vertex {i}): a list runs past the end of the line"),
                )
            })?;
        }
        if words.len() < h.props.len() {
            return Err(bad(
                path,
                format!(
                    "line {line_no} (vertex {i}): {} values, expected {}",
                    words.len(),
                    h.props.len()
                ),
            ));
        }
        let mut p = [0.0; 3];
        for (k, ((ty, name), word)) in h.props.iter().zip(&words).enumerate() {
            let fail = || {
                bad(
                    path,
                    format!("line {line_no} (vertex {i}): cannot read {name} `{word}` as {ty}"),
                )
            };
            if let Some(a) = axes.iter().position(|&x| x == k) {
                p[a] = as_declared(parse_float(word).ok_or_else(fail)?, *ty);
            } else if let Some(c) = slot[k] {
                encode_text(word, *ty, &mut columns[c].data).ok_or_else(fail)?;
            }
        }
        xyz.push(p);
    }
    Ok(())
}

/// The words of an ascii vertex line that hold its scalar properties, in order (each list's
/// count and items left out); None when a list's count is bad or its items run short.
fn scalar_words<'a>(words: &[&'a str], layout: &[Slot]) -> Option<Vec<&'a str>> {
    let mut out = Vec::with_capacity(words.len());
    let mut at = 0;
    for slot in layout {
        match slot {
            Slot::Scalar(_) => out.push(*words.get(at)?),
            Slot::List(..) => {
                let n: usize = words.get(at)?.parse().ok()?;
                at += n;
                words.get(at)?;
            }
        }
        at += 1;
    }
    out.extend_from_slice(words.get(at..).unwrap_or_default());
    Some(out)
}

/// Binary vertices with list properties (variable length records): walks each record,
/// property by property, keeping the scalars and skipping each list by its count.
fn read_binary_lists(
    path: &Path,
    body: &[u8],
    h: &Header,
    (axes, slot): (&[usize; 3], &[Option<usize>]),
    (xyz, columns): (&mut Vec<[f64; 3]>, &mut [Column]),
    progress: &Progress,
) -> Result<()> {
    let big = h.encoding == Encoding::Big;
    // Value bytes at `at` of `ty`, little endian.
    fn value<'a>(body: &[u8], at: usize, ty: ScalarType, big: bool, tmp: &'a mut [u8; 8]) -> Option<&'a [u8]> {
        let s = ty.size();
        tmp[..s].copy_from_slice(body.get(at..at + s)?);
        if big {
            tmp[..s].reverse();
        }
        Some(&tmp[..s])
    }
    let mut tmp = [0u8; 8];
    let mut at = 0;
    for i in 0..h.count {
        progress.tick(i, h.count);
        let short = |at: usize| {
            bad(
                path,
                format!(
                    "binary vertex data truncated in vertex {i} of the {} the header declares (offset {})",
                    h.count,
                    h.body + at
                ),
            )
        };
        let mut p = [0.0; 3];
        for s in &h.layout {
            match *s {
                Slot::Scalar(k) => {
                    let ty = h.props[k].0;
                    let v = value(body, at, ty, big, &mut tmp).ok_or_else(|| short(at))?;
                    if let Some(a) = axes.iter().position(|&x| x == k) {
                        p[a] = ty.decode(v);
                    } else if let Some(c) = slot[k] {
                        columns[c].data.extend_from_slice(v);
                    }
                    at += ty.size();
                }
                Slot::List(count, item) => {
                    let n = value(body, at, count, big, &mut tmp)
                        .map(|v| count.decode(v))
                        .ok_or_else(|| short(at))?;
                    if !(0.0..=1e12).contains(&n) {
                        return Err(bad(path, format!("vertex {i}: list count {n}")));
                    }
                    #[allow(clippy::cast_possible_truncation, reason = "a whole count below 1e12")]
                    let n = n as usize;
                    at += count.size() + n * item.size();
                }
            }
        }
        if at > body.len() {
            return Err(short(at));
        }
        xyz.push(p);
    }
    Ok(())
}

/// A text coordinate rounded to the type the header declares (so ascii and binary files of
/// the same points read the same).
#[allow(
    clippy::cast_possible_truncation,
    reason = "rounding to the declared f32 is the point"
)]
pub(crate) fn as_declared(v: f64, ty: ScalarType) -> f64 {
    if ty == ScalarType::F32 {
        f64::from(v as f32)
    } else {
        v
    }
}

fn parse_float(w: &str) -> Option<f64> {
    match w {
        "nan" | "NaN" | "-nan" | "-NaN" => Some(f64::NAN),
        _ => w.parse().ok(),
    }
}

/// Parses a text value as `ty` and appends its little-endian bytes.
pub(crate) fn encode_text(w: &str, ty: ScalarType, out: &mut Vec<u8>) -> Option<()> {
    macro_rules! int {
        ($t:ty) => {{
            let v: $t = w.parse().ok().or_else(|| {
                // Integers written as floats ("255.0").
                let f: f64 = w.parse().ok()?;
                (f.fract() == 0.0 && f.abs() < 1e19).then_some(())?;
                #[allow(clippy::cast_possible_truncation, reason = "a whole number below 1e19")]
                let whole = f as i128;
                <$t>::try_from(whole).ok()
            })?;
            out.extend_from_slice(&v.to_le_bytes());
        }};
    }
    match ty {
        ScalarType::I8 => int!(i8),
        ScalarType::U8 => int!(u8),
        ScalarType::I16 => int!(i16),
        ScalarType::U16 => int!(u16),
        ScalarType::I32 => int!(i32),
        ScalarType::U32 => int!(u32),
        ScalarType::I64 => int!(i64),
        ScalarType::U64 => int!(u64),
        #[allow(clippy::cast_possible_truncation, reason = "a float property is f32")]
        ScalarType::F32 => out.extend_from_slice(&(parse_float(w)? as f32).to_le_bytes()),
        ScalarType::F64 => out.extend_from_slice(&parse_float(w)?.to_le_bytes()),
    }
    Some(())
}
