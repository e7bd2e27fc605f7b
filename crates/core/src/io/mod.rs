//! Reading coordinates from files: LAS/LAZ (the `las` crate with its pure-Rust `laz`
//! decoder), PLY vertices (ascii and binary, float or double xyz), PCD (ascii, binary,
//! binary_compressed) and raw little-endian f32 triples (`.f32`, what `pcresample generate`
//! writes). Enough for the graph stage and its
//! benchmarks; attributes and the other formats come with the I/O issue.

pub mod pcd;
pub mod ply;

use crate::error::{Error, Result};
use std::path::Path;

fn bad(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::Io(std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!("{}: {why}", path.display()),
    ))
}

/// Reads the xyz coordinates of every point of `path` (format by extension).
pub fn read_points(path: &Path) -> Result<Vec<[f64; 3]>> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "las" | "laz" => read_las(path),
        "ply" => ply::read_vertices(path),
        "pcd" => pcd::read_points(path),
        "f32" => read_f32(path),
        _ => Err(bad(path, "unknown extension (expected .las, .laz, .ply, .pcd or .f32)")),
    }
}

fn read_las(path: &Path) -> Result<Vec<[f64; 3]>> {
    let mut reader = las::Reader::from_path(path).map_err(|e| bad(path, e))?;
    let declared = reader.header().number_of_points();
    let mut out = Vec::with_capacity(usize::try_from(declared).unwrap_or(0));
    for (i, p) in reader.points().enumerate() {
        let p = p.map_err(|e| bad(path, format!("point {i}: {e}")))?;
        out.push([p.x, p.y, p.z]);
    }
    if out.len() as u64 != declared {
        return Err(bad(
            path,
            format!("header declares {declared} points, the file holds {}", out.len()),
        ));
    }
    Ok(out)
}

fn read_f32(path: &Path) -> Result<Vec<[f64; 3]>> {
    let bytes = std::fs::read(path).map_err(|e| bad(path, e))?;
    if bytes.len() % 12 != 0 {
        return Err(bad(
            path,
            format!("{} bytes is not a whole number of xyz f32 triples", bytes.len()),
        ));
    }
    Ok(bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |o: usize| f64::from(f32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]));
            [f(0), f(4), f(8)]
        })
        .collect())
}

/// Writes raw little-endian f32 triples (via a temporary file, then a rename).
pub fn write_f32(path: &Path, points: &[[f32; 3]]) -> Result<()> {
    let mut bytes = Vec::with_capacity(points.len() * 12);
    for p in points {
        for c in p {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    let tmp = path.with_extension("f32.partial");
    std::fs::write(&tmp, &bytes).map_err(|e| bad(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| bad(path, e))?;
    Ok(())
}
