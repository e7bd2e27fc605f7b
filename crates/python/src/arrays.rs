//! numpy arrays in and out. Coordinates come as C-contiguous, aligned (N, 3) float32 or
//! float64 arrays (the package's Python layer converts anything else, copying only then);
//! they are read in place, and the core's cloud is their one recentred copy.

use crate::errors::{input, parameter};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pcresample_core as core;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

/// Borrowed coordinates, readable from the worker thread.
#[derive(Clone, Copy)]
pub(crate) enum Xyz<'a> {
    F32(&'a [[f32; 3]]),
    F64(&'a [[f64; 3]]),
}

impl Xyz<'_> {
    /// Points.
    pub(crate) fn len(self) -> usize {
        match self {
            Self::F32(p) => p.len(),
            Self::F64(p) => p.len(),
        }
    }

    /// The core's cloud (NaN or infinite rows rejected with the first row's index).
    pub(crate) fn cloud(self) -> core::Result<core::PointCloud> {
        match self {
            Self::F32(p) => core::PointCloud::from_f32(p),
            Self::F64(p) => core::PointCloud::from_f64(p),
        }
    }
}

/// The coordinates of `xyz` in place. The borrow lives as long as the array object, which
/// the caller holds for the whole call; the core only reads it.
pub(crate) fn xyz_of<'a>(xyz: &'a Bound<'_, PyAny>) -> PyResult<Xyz<'a>> {
    if let Ok(a) = xyz.cast::<PyArray2<f32>>() {
        return Ok(Xyz::F32(rows(xyz.py(), a)?));
    }
    if let Ok(a) = xyz.cast::<PyArray2<f64>>() {
        return Ok(Xyz::F64(rows(xyz.py(), a)?));
    }
    Err(PyTypeError::new_err(
        "xyz must be an (N, 3) float32 or float64 numpy array (pcresample's functions convert other arrays)",
    ))
}

fn rows<'a, T: numpy::Element + bytemuck::Pod>(
    py: Python<'_>,
    a: &'a Bound<'_, PyArray2<T>>,
) -> PyResult<&'a [[T; 3]]> {
    let shape = a.shape();
    if shape[1] != 3 {
        return Err(parameter(py, format!("xyz has shape {shape:?}: expected (N, 3)")));
    }
    if !a.is_c_contiguous() {
        return Err(parameter(
            py,
            "xyz must be C-contiguous here (pcresample's functions make it so)",
        ));
    }
    // SAFETY: the array is C-contiguous, and nothing writes to it while the core reads it: the
    // package's functions hold the array and return only after the worker thread has ended
    // (a caller mutating the array from another Python thread meanwhile races, as with any
    // extension that releases the GIL).
    let flat: &'a [T] = unsafe { a.as_slice() }.map_err(|e| parameter(py, format!("xyz: {e}")))?;
    bytemuck::try_cast_slice(flat).map_err(|e| parameter(py, format!("xyz must be an aligned array: {e}")))
}

/// Point indices as int64 (numpy's index type).
pub(crate) fn indices<'py>(py: Python<'py>, v: &[u32]) -> Bound<'py, PyArray1<i64>> {
    v.iter().map(|&i| i64::from(i)).collect::<Vec<i64>>().into_pyarray(py)
}

/// Indices given by the caller, each checked against `n` points.
pub(crate) fn u32_indices(py: Python<'_>, v: &[i64], n: usize) -> PyResult<Vec<u32>> {
    v.iter()
        .enumerate()
        .map(|(at, &i)| {
            usize::try_from(i)
                .ok()
                .filter(|&i| i < n)
                .and_then(|i| u32::try_from(i).ok())
                .ok_or_else(|| {
                    input(
                        py,
                        format!("index {i} (at position {at}) is not a point of {n}"),
                        Some(at),
                    )
                })
        })
        .collect()
}
