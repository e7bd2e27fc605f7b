//! Point files in and out. Readers return a [`Table`]: f64 coordinates and every other
//! per-point field as a typed [`Column`] (bytes as stored, little endian), so writers keep
//! attributes byte for byte and filters can use them as signals.
//!
//! Formats: LAS (a memory-mapped reader of the point records), LAZ and COPC (`laz.rs`,
//! `copc.rs`: the pure-Rust `laz` decoder, chunk by chunk, in parallel), PLY (ascii, binary
//! little/big endian), PCD (ascii, binary, LZF `binary_compressed`), XYZ/CSV text and raw
//! little-endian f32 triples (`.f32`).
//! Writers: binary PLY ([`ply_write`]), LAS/LAZ keeping the input's header ([`las`]),
//! text ([`text`]), `.f32`, and COPC built as a level-of-detail octree ([`copc_write`]).
//! Every writer goes through a temporary file and a rename
//! ([`atomic_write`]), so a failed run never leaves a partial or clobbered file.
//! [`ReadOptions`] can ask for part of a file (a box; COPC octree levels: [`select`]), and
//! [`scan`] reads batch by batch in bounded memory.

pub mod column;
mod copc;
mod copc_file;
pub mod copc_write;
pub mod las;
mod las_copy;
mod las_extra;
mod las_info;
mod las_write;
mod laz;
mod laz_layout;
pub mod pcd;
pub mod ply;
pub mod ply_write;
pub mod progress;
pub mod scan;
pub mod select;
pub mod staging;
pub mod stream;
pub mod text;
mod unwind;

pub use column::{Column, ScalarType};
pub use copc::Node as CopcNode;
pub use copc_file::CopcFile;
pub use progress::Progress;
pub use select::Bounds;

use crate::error::{Error, Result};
use crate::points::PointCloud;
use std::path::Path;

pub(crate) fn bad(path: &Path, why: impl std::fmt::Display) -> Error {
    Error::File {
        path: path.to_path_buf(),
        what: why.to_string(),
    }
}

/// The file formats known by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// `.ply`
    Ply,
    /// `.pcd`
    Pcd,
    /// `.las`
    Las,
    /// `.laz`
    Laz,
    /// `.xyz`, `.csv`, `.txt`
    Text,
    /// `.f32` raw triples.
    F32,
}

impl Format {
    /// The format of a path, by its extension.
    pub fn of(path: &Path) -> Result<Self> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        Ok(match ext.as_str() {
            "ply" => Self::Ply,
            "pcd" => Self::Pcd,
            "las" => Self::Las,
            "laz" => Self::Laz,
            "xyz" | "csv" | "txt" => Self::Text,
            "f32" => Self::F32,
            _ => {
                return Err(bad(
                    path,
                    "unknown extension (expected .las, .laz, .ply, .pcd, .xyz, .csv, .txt or .f32)",
                ))
            }
        })
    }
}

/// How to read.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Reject points with NaN or infinite coordinates instead of skipping them.
    pub strict: bool,
    /// Column names of a text file without a header (e.g. `x,y,z,intensity`).
    pub columns: Option<Vec<String>>,
    /// Where the reader reports how far it has come (for a progress bar).
    pub progress: Progress,
    /// Keep only the points inside this box (COPC: decode only the nodes that meet it).
    pub bounds: Option<Bounds>,
    /// COPC only: read the octree nodes down to this level (0: the root); an error for
    /// other files.
    pub max_depth: Option<u32>,
}

/// The points of a file: coordinates and attributes, in file order (less skipped points).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Coordinates as read (LAS: scaled and offset), f64.
    pub xyz: Vec<[f64; 3]>,
    /// Every other per-point field, one value per point.
    pub columns: Vec<Column>,
    /// The format read.
    pub format: Format,
    /// Points dropped because a coordinate was NaN or infinite.
    pub skipped: usize,
}

impl Table {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.xyz.len()
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.xyz.is_empty()
    }

    /// The column called `name`.
    pub fn column(&self, name: &str) -> Option<&Column> {
        self.columns.iter().find(|c| c.name == name)
    }

    /// The cloud for the pipeline (recentred f32).
    pub fn cloud(&self) -> Result<PointCloud> {
        PointCloud::from_f64(&self.xyz)
    }

    /// Colour as three channels in [0, 1]: `red`/`green`/`blue` columns (8-bit, or 16-bit
    /// LAS values, which are read as 8-bit when none exceeds 255), else a packed PCD `rgb`
    /// (F4 bits) or `rgba` (U4), red in bits 16-23.
    pub fn rgb(&self) -> Option<[Vec<f32>; 3]> {
        if let (Some(r), Some(g), Some(b)) = (self.column("red"), self.column("green"), self.column("blue")) {
            let chans = [r, g, b].map(Column::to_f32);
            let max = chans.iter().flatten().fold(0.0f32, |m, &v| m.max(v));
            let full = match r.ty {
                ScalarType::F32 | ScalarType::F64 if max <= 1.0 => 1.0,
                ScalarType::U8 | ScalarType::I8 => 255.0,
                _ if max <= 255.0 => 255.0,
                _ => 65535.0,
            };
            return Some(chans.map(|c| c.into_iter().map(|v| v / full).collect()));
        }
        let packed = self.column("rgb").or_else(|| self.column("rgba"))?;
        if packed.ty.size() != 4 {
            return None;
        }
        let chan = |shift: u32| -> Vec<f32> {
            (0..packed.len())
                .map(|i| f32::from(((packed.bits32(i) >> shift) & 0xff) as u8) / 255.0)
                .collect()
        };
        Some([chan(16), chan(8), chan(0)])
    }

    /// The signal channels of attribute `name`: `rgb` gives three ([`Table::rgb`]), any
    /// column one (its values as f32, unscaled).
    pub fn signal(&self, name: &str) -> Option<Vec<Vec<f32>>> {
        if name == "rgb" {
            return self.rgb().map(Vec::from);
        }
        self.column(name).map(|c| vec![c.to_f32()])
    }

    /// Drops the points with a non-finite coordinate (or, `strict`, fails naming the first),
    /// and checks every column's length.
    fn finish(mut self, path: &Path, strict: bool) -> Result<Self> {
        let n = self.xyz.len();
        for c in &self.columns {
            if c.len() != n {
                return Err(bad(
                    path,
                    format!("column {} has {} values for {n} points", c.name, c.len()),
                ));
            }
        }
        let bad_rows: Vec<usize> = (0..n).filter(|&i| !self.xyz[i].iter().all(|v| v.is_finite())).collect();
        if bad_rows.is_empty() {
            return Ok(self);
        }
        if strict {
            return Err(bad(
                path,
                format!(
                    "{} point(s) have NaN or infinite coordinates, the first is point {} (--strict)",
                    bad_rows.len(),
                    bad_rows[0]
                ),
            ));
        }
        let keep: Vec<u32> = (0..n)
            .filter(|i| self.xyz[*i].iter().all(|v| v.is_finite()))
            .map(|i| u32::try_from(i).unwrap_or(u32::MAX))
            .collect();
        log::warn!(
            "{}: skipped {} of {n} points with NaN or infinite coordinates",
            path.display(),
            bad_rows.len()
        );
        self.xyz = keep.iter().map(|&i| self.xyz[i as usize]).collect();
        self.columns = self.columns.iter().map(|c| c.select(&keep)).collect();
        self.skipped += bad_rows.len();
        Ok(self)
    }
}

/// Reads every point of `path` with its attributes (format by extension).
pub fn read(path: &Path, options: &ReadOptions) -> Result<Table> {
    let format = Format::of(path)?;
    let p = &options.progress;
    let partial = options.bounds.is_some() || options.max_depth.is_some();
    if options.max_depth.is_some() && !matches!(format, Format::Las | Format::Laz) {
        return Err(bad(
            path,
            "--max-depth selects levels of a COPC octree (.copc.laz), and this format has none \
             (read it whole, or choose points with --bounds)",
        ));
    }
    let table = match format {
        Format::Las | Format::Laz if partial => scan::read_las(path, options)?,
        Format::Las | Format::Laz => las::read(path, p)?,
        Format::Ply => ply::read(path, p)?,
        Format::Pcd => pcd::read(path, p)?,
        Format::Text => text::read(path, options.columns.as_deref(), p)?,
        Format::F32 => read_f32(path)?,
    };
    p.at(1, 1);
    Ok(select::retain(
        table.finish(path, options.strict)?,
        options.bounds.as_ref(),
    ))
}

/// Reads the xyz coordinates of every point of `path` (non-finite points skipped).
pub fn read_points(path: &Path) -> Result<Vec<[f64; 3]>> {
    Ok(read(path, &ReadOptions::default())?.xyz)
}

/// The bytes of a file, memory-mapped (an empty file gives an empty slice).
pub(crate) enum Bytes {
    Mapped(memmap2::Mmap),
    Empty,
}

impl std::ops::Deref for Bytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Self::Mapped(m) => m,
            Self::Empty => &[],
        }
    }
}

impl Bytes {
    /// Drops the whole pages inside `from..to` from this process's resident memory (read
    /// again from the file if touched later): a stream done with them stays bounded.
    pub(crate) fn release(&self, from: usize, to: usize) {
        #[cfg(unix)]
        if let Self::Mapped(m) = self {
            const PAGE: usize = 4096;
            let (a, b) = (from.next_multiple_of(PAGE), to.min(m.len()) / PAGE * PAGE);
            if b > a {
                // SAFETY: a read-only map of a file: dropped pages are read back from it.
                #[allow(unsafe_code, reason = "madvise(DONTNEED) on a read-only file map")]
                let _ = unsafe { m.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, a, b - a) };
            }
        }
        #[cfg(not(unix))]
        let _ = (from, to);
    }
}

pub(crate) fn map(path: &Path) -> Result<Bytes> {
    let file = std::fs::File::open(path).map_err(|e| bad(path, e))?;
    let len = file.metadata().map_err(|e| bad(path, e))?.len();
    if len == 0 {
        return Ok(Bytes::Empty);
    }
    // SAFETY: the map is read-only and lives only while one reader parses it; a file
    // truncated by another process meanwhile is outside what any reader can guard against.
    #[allow(unsafe_code, reason = "memory-mapped input, read-only")]
    let m = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| bad(path, e))?;
    Ok(Bytes::Mapped(m))
}

fn read_f32(path: &Path) -> Result<Table> {
    let bytes = map(path)?;
    if bytes.len() % 12 != 0 {
        return Err(bad(
            path,
            format!("{} bytes is not a whole number of xyz f32 triples", bytes.len()),
        ));
    }
    let xyz = bytes
        .chunks_exact(12)
        .map(|c| {
            let f = |o: usize| f64::from(f32::from_le_bytes([c[o], c[o + 1], c[o + 2], c[o + 3]]));
            [f(0), f(4), f(8)]
        })
        .collect();
    Ok(Table {
        xyz,
        columns: Vec::new(),
        format: Format::F32,
        skipped: 0,
    })
}

/// Writes `path` through `write`: into a staged temporary file beside it ([`staging`]),
/// synced, then renamed over `path`. On any error (or an interruption, through the command
/// line's signal handler) the temporary file is removed and `path` is left as it was.
pub fn atomic_write(path: &Path, write: impl FnOnce(&mut dyn std::io::Write) -> Result<()>) -> Result<()> {
    let staged = staging::Staged::new(path);
    let tmp = staged.path();
    let file = std::fs::File::create(tmp)
        .map_err(|e| bad(path, format!("cannot create the temporary file {}: {e}", tmp.display())))?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
    write(&mut w)?;
    let file = w.into_inner().map_err(|e| bad(tmp, e.error()))?;
    file.sync_all().map_err(|e| bad(tmp, e))?;
    drop(file);
    staged.commit(path).map_err(|e| bad(path, e))
}

/// Writes raw little-endian f32 triples (via a temporary file, then a rename).
pub fn write_f32(path: &Path, points: &[[f32; 3]]) -> Result<()> {
    atomic_write(path, |w| {
        for p in points {
            for c in p {
                w.write_all(&c.to_le_bytes()).map_err(|e| bad(path, e))?;
            }
        }
        Ok(())
    })
}
