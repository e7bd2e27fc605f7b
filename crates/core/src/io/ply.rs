//! PLY vertices: ascii, binary_little_endian and binary_big_endian; the `vertex` element's
//! x, y, z of any scalar type; other vertex properties skipped; elements after `vertex`
//! (faces, range grids) ignored. Tolerates the Stanford scans' stray `bye` header lines.

use super::bad;
use crate::error::Result;
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

fn scalar_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "char" | "uchar" | "int8" | "uint8" => 1,
        "short" | "ushort" | "int16" | "uint16" => 2,
        "int" | "uint" | "float" | "int32" | "uint32" | "float32" => 4,
        "double" | "float64" => 8,
        _ => return None,
    })
}

/// Reads the vertex coordinates of a PLY file.
pub fn read_vertices(path: &Path) -> Result<Vec<[f64; 3]>> {
    let data = std::fs::read(path).map_err(|e| bad(path, e))?;
    let end = data
        .windows(11)
        .position(|w| w == b"end_header\n" || w == b"end_header\r")
        .ok_or_else(|| bad(path, "no end_header line"))?;
    let header = String::from_utf8_lossy(&data[..end]);
    let mut lines = header.lines();
    if lines.next().map(str::trim) != Some("ply") {
        return Err(bad(path, "not a PLY file (no `ply` magic)"));
    }
    let mut body = end + 11;
    if data.get(body) == Some(&b'\n') {
        body += 1;
    }
    let mut encoding = None;
    let mut count = None;
    let mut props: Vec<(String, String)> = Vec::new();
    let mut in_vertex = false;
    let mut vertex_first = true;
    for (no, line) in header.lines().enumerate() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["format", f, _] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    _ => return Err(bad(path, format!("header line {}: unknown format {f}", no + 1))),
                })
            }
            ["element", "vertex", n] => {
                count = Some(
                    n.parse::<usize>()
                        .map_err(|_| bad(path, format!("header line {}: bad vertex count", no + 1)))?,
                );
                in_vertex = true;
            }
            ["element", ..] => {
                if count.is_none() {
                    vertex_first = false;
                }
                in_vertex = false;
            }
            ["property", "list", ..] if in_vertex => return Err(bad(path, "list property in the vertex element")),
            ["property", ty, name] if in_vertex => {
                if scalar_size(ty).is_none() {
                    return Err(bad(path, format!("header line {}: unknown property type {ty}", no + 1)));
                }
                props.push(((*ty).to_owned(), (*name).to_owned()));
            }
            _ => {}
        }
    }
    let encoding = encoding.ok_or_else(|| bad(path, "no format line"))?;
    let n = count.ok_or_else(|| bad(path, "no vertex element"))?;
    if !vertex_first {
        return Err(bad(path, "the vertex element is not the first element"));
    }
    let index = |name: &str| {
        props
            .iter()
            .position(|(_, p)| p == name)
            .ok_or_else(|| bad(path, format!("no vertex property {name}")))
    };
    let axes = [index("x")?, index("y")?, index("z")?];
    let mut out = Vec::with_capacity(n);
    if encoding == Encoding::Ascii {
        let text = String::from_utf8_lossy(&data[body..]);
        let mut rows = text.lines().filter(|l| !l.trim().is_empty());
        for i in 0..n {
            let line = rows
                .next()
                .ok_or_else(|| bad(path, format!("file ends after {i} of {n} vertices")))?;
            let v: Vec<&str> = line.split_whitespace().collect();
            let get = |a: usize| -> Result<f64> {
                v.get(axes[a])
                    .and_then(|s| s.parse().ok())
                    .ok_or_else(|| bad(path, format!("vertex {i}: cannot read coordinate {a}")))
            };
            out.push([get(0)?, get(1)?, get(2)?]);
        }
        return Ok(out);
    }
    let sizes: Vec<usize> = props.iter().map(|(t, _)| scalar_size(t).unwrap_or(0)).collect();
    let stride: usize = sizes.iter().sum();
    let offs: Vec<usize> = sizes
        .iter()
        .scan(0, |o, s| {
            let at = *o;
            *o += s;
            Some(at)
        })
        .collect();
    let need = stride * n;
    if data.len() < body + need {
        return Err(bad(
            path,
            format!(
                "binary vertex data truncated: needs {need} bytes at offset {body}, has {}",
                data.len() - body
            ),
        ));
    }
    for i in 0..n {
        let rec = &data[body + i * stride..body + (i + 1) * stride];
        let mut p = [0.0; 3];
        for (a, &k) in axes.iter().enumerate() {
            p[a] = decode(
                &rec[offs[k]..offs[k] + sizes[k]],
                &props[k].0,
                encoding == Encoding::Big,
            );
        }
        out.push(p);
    }
    Ok(out)
}

fn decode(b: &[u8], ty: &str, big: bool) -> f64 {
    let mut a = [0u8; 8];
    a[..b.len()].copy_from_slice(b);
    if big {
        a[..b.len()].reverse();
    }
    match ty {
        "char" | "int8" => f64::from(a[0] as i8),
        "uchar" | "uint8" => f64::from(a[0]),
        "short" | "int16" => f64::from(i16::from_le_bytes([a[0], a[1]])),
        "ushort" | "uint16" => f64::from(u16::from_le_bytes([a[0], a[1]])),
        "int" | "int32" => f64::from(i32::from_le_bytes([a[0], a[1], a[2], a[3]])),
        "uint" | "uint32" => f64::from(u32::from_le_bytes([a[0], a[1], a[2], a[3]])),
        "float" | "float32" => f64::from(f32::from_le_bytes([a[0], a[1], a[2], a[3]])),
        _ => f64::from_le_bytes(a),
    }
}

/// Writes the chosen points as binary little-endian PLY: x, y, z exactly as read (double,
/// from `world`, the input's coordinates), then score, weight (1 / (M π_i)), multiplicity
/// and index (the point's index in the input). Written to a temporary file, then renamed:
/// a failed write never leaves a partial file.
pub fn write_sample(path: &Path, world: &[[f64; 3]], sample: &crate::sample::Sample, scores: &[f32]) -> Result<()> {
    use std::io::Write as _;
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by pcresample\nelement vertex {}\n\
         property double x\nproperty double y\nproperty double z\nproperty float score\n\
         property float weight\nproperty uint multiplicity\nproperty uint index\nend_header\n",
        sample.indices.len()
    );
    let mut bytes = header.into_bytes();
    for (k, &i) in sample.indices.iter().enumerate() {
        for c in world[i as usize] {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&scores[i as usize].to_le_bytes());
        bytes.extend_from_slice(&sample.weight[k].to_le_bytes());
        bytes.extend_from_slice(&sample.multiplicity[k].to_le_bytes());
        bytes.extend_from_slice(&i.to_le_bytes());
    }
    let tmp = path.with_extension("ply.partial");
    let mut f = std::fs::File::create(&tmp).map_err(|e| bad(&tmp, e))?;
    f.write_all(&bytes).map_err(|e| bad(&tmp, e))?;
    f.sync_all().map_err(|e| bad(&tmp, e))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(|e| bad(path, e))?;
    Ok(())
}
