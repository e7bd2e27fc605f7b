//! `read` and `write` through the core's readers and writers: every attribute as a numpy
//! array of the type the file declared, and back.

use crate::arrays::u32_indices;
use crate::detached::detached;
use crate::errors::{parameter, to_py};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use pcresample_core::io::{self, Column, Format, ScalarType, Table};
use pyo3::prelude::*;
use std::path::PathBuf;

/// What `read` returns: coordinates (N, 3) float64, the other columns by name in file
/// order, the format's name and how many non-finite points were skipped.
type Read<'py> = (Bound<'py, PyAny>, Vec<(String, Bound<'py, PyAny>)>, &'static str, usize);

/// Reads every point of `path` with its attributes.
#[pyfunction]
#[pyo3(signature = (path, strict=false, columns=None, progress=None))]
pub(crate) fn read<'py>(
    py: Python<'py>,
    path: PathBuf,
    strict: bool,
    columns: Option<Vec<String>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Read<'py>> {
    let table = detached(py, progress.as_ref(), move |watch| {
        let options = io::ReadOptions {
            strict,
            columns,
            progress: watch.clone(),
            ..io::ReadOptions::default()
        };
        io::read(&path, &options)
    })?;
    let n = table.len();
    let flat: Vec<f64> = table.xyz.iter().flatten().copied().collect();
    let xyz = flat.into_pyarray(py).reshape([n, 3])?.into_any();
    let columns = table
        .columns
        .iter()
        .map(|c| Ok((c.name.clone(), column_array(py, c))))
        .collect::<PyResult<Vec<_>>>()?;
    Ok((xyz, columns, format_name(table.format), table.skipped))
}

fn format_name(f: Format) -> &'static str {
    match f {
        Format::Ply => "ply",
        Format::Pcd => "pcd",
        Format::Las => "las",
        Format::Laz => "laz",
        Format::Text => "text",
        Format::F32 => "f32",
    }
}

/// A column as a numpy array of its declared type.
fn column_array<'py>(py: Python<'py>, c: &Column) -> Bound<'py, PyAny> {
    fn typed<'py, T: numpy::Element + bytemuck::Pod>(py: Python<'py>, bytes: &[u8]) -> Bound<'py, PyAny> {
        bytemuck::pod_collect_to_vec::<u8, T>(bytes).into_pyarray(py).into_any()
    }
    let b = &c.data;
    match c.ty {
        ScalarType::I8 => typed::<i8>(py, b),
        ScalarType::U8 => typed::<u8>(py, b),
        ScalarType::I16 => typed::<i16>(py, b),
        ScalarType::U16 => typed::<u16>(py, b),
        ScalarType::I32 => typed::<i32>(py, b),
        ScalarType::U32 => typed::<u32>(py, b),
        ScalarType::I64 => typed::<i64>(py, b),
        ScalarType::U64 => typed::<u64>(py, b),
        ScalarType::F32 => typed::<f32>(py, b),
        ScalarType::F64 => typed::<f64>(py, b),
    }
}

/// A 1-D numpy array as a column (its dtype kept).
fn array_column(py: Python<'_>, name: &str, a: &Bound<'_, PyAny>) -> PyResult<Column> {
    fn typed<T: numpy::Element + bytemuck::Pod>(name: &str, ty: ScalarType, a: &Bound<'_, PyAny>) -> Option<Column> {
        let a = a.cast::<PyArray1<T>>().ok()?;
        let values = a.to_vec().ok()?;
        let mut c = Column::with_capacity(name, ty, values.len());
        c.data.extend_from_slice(bytemuck::cast_slice(&values));
        Some(c)
    }
    typed::<i8>(name, ScalarType::I8, a)
        .or_else(|| typed::<u8>(name, ScalarType::U8, a))
        .or_else(|| typed::<i16>(name, ScalarType::I16, a))
        .or_else(|| typed::<u16>(name, ScalarType::U16, a))
        .or_else(|| typed::<i32>(name, ScalarType::I32, a))
        .or_else(|| typed::<u32>(name, ScalarType::U32, a))
        .or_else(|| typed::<i64>(name, ScalarType::I64, a))
        .or_else(|| typed::<u64>(name, ScalarType::U64, a))
        .or_else(|| typed::<f32>(name, ScalarType::F32, a))
        .or_else(|| typed::<f64>(name, ScalarType::F64, a))
        .ok_or_else(|| {
            parameter(
                py,
                format!("column `{name}` must be a 1-D numpy array of an integer or float type"),
            )
        })
}

/// Writes `xyz` (N, 3) float64 and `columns` (rows `indices`, else all) to `path`, the
/// format by extension. LAS/LAZ copy the records of `source` (every dimension byte for
/// byte), which must hold these coordinates, and add the columns it lacks as extra bytes.
#[pyfunction]
#[pyo3(signature = (path, xyz, columns, indices=None, source=None))]
pub(crate) fn write(
    py: Python<'_>,
    path: PathBuf,
    xyz: &Bound<'_, PyAny>,
    columns: Vec<(String, Bound<'_, PyAny>)>,
    indices: Option<numpy::PyReadonlyArray1<'_, i64>>,
    source: Option<PathBuf>,
) -> PyResult<()> {
    let xyz = crate::arrays::xyz_of(xyz)?;
    let n = xyz.len();
    let points: Vec<[f64; 3]> = match xyz {
        crate::arrays::Xyz::F64(p) => p.to_vec(),
        crate::arrays::Xyz::F32(p) => p.iter().map(|q| q.map(f64::from)).collect(),
    };
    let columns = columns
        .iter()
        .map(|(name, a)| {
            let c = array_column(py, name, a)?;
            if c.len() != n {
                return Err(parameter(
                    py,
                    format!("column `{name}` has {} values for {n} points", c.len()),
                ));
            }
            Ok(c)
        })
        .collect::<PyResult<Vec<Column>>>()?;
    let keep = match &indices {
        Some(i) => u32_indices(py, i.as_slice()?, n)?,
        None => (0..n).map(|i| u32::try_from(i).unwrap_or(u32::MAX)).collect(),
    };
    let format = Format::of(&path).map_err(|e| to_py(py, e))?;
    detached(py, None, move |_| {
        let table = Table {
            xyz: points,
            columns,
            format,
            skipped: 0,
        };
        match format {
            Format::Ply => io::ply_write::write(&path, &table, &keep, &[]),
            Format::Text if has_extension(&path, "csv") => io::text::write(&path, &table, &keep, &[], ','),
            Format::Text => io::text::write(&path, &table, &keep, &[], ' '),
            Format::Las | Format::Laz => write_las(&path, source.as_deref(), &table, &keep, format == Format::Laz),
            Format::Pcd | Format::F32 => Err(io_error(
                &path,
                "writing this format is not supported (write .ply, .csv, .xyz, .txt, .las or .laz)",
            )),
        }
    })
}

fn has_extension(path: &std::path::Path, ext: &str) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
}

fn io_error(path: &std::path::Path, what: &str) -> pcresample_core::Error {
    pcresample_core::Error::File {
        path: path.to_path_buf(),
        what: what.to_owned(),
    }
}

/// LAS/LAZ: the records of `source` at `keep`, with the table's columns that `source` lacks.
fn write_las(
    path: &std::path::Path,
    source: Option<&std::path::Path>,
    table: &Table,
    keep: &[u32],
    compress: bool,
) -> pcresample_core::Result<()> {
    let Some(source) = source else {
        return Err(io_error(
            path,
            "LAS/LAZ output copies the records of a LAS/LAZ file: pass source= (the file the points were read from)",
        ));
    };
    let original = io::read(source, &io::ReadOptions::default())?;
    if original.xyz != table.xyz {
        return Err(io_error(
            path,
            &format!(
                "the coordinates differ from those of the source {} (LAS/LAZ output copies its records; write moved points as .ply)",
                source.display()
            ),
        ));
    }
    let extra: Vec<Column> = table
        .columns
        .iter()
        .filter(|c| original.column(&c.name).is_none())
        .map(|c| c.select(keep))
        .collect();
    io::las::write_selected(source, path, keep, compress, &extra)
}
