//! The core's errors as the package's exceptions (defined in `pcresample/_errors.py`):
//! `InputError` (a `ValueError`, with the row), `ParameterError` (a `ValueError`),
//! `FileError` (an `OSError`, with the path), `DeviceError` (a `RuntimeError`), all
//! subclasses of `pcresample.Error`. The message is the core's, as the command line
//! prints it.

use pcresample_core::Error;
use pyo3::call::PyCallArgs;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;

/// The exception of `e`.
pub(crate) fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::NonFinite { first, .. } => input(py, message, Some(first)),
        Error::InvalidParameter { .. } => parameter(py, message),
        Error::File { path, .. } => raise(py, "FileError", (message, path.display().to_string())),
        Error::Io(_) => raise(py, "FileError", (message, py.None())),
        Error::NoAdapter(_) | Error::Device(_) | Error::Validation(_) | Error::Readback(_) => {
            raise(py, "DeviceError", (message,))
        }
        Error::Cancelled => PyKeyboardInterrupt::new_err(message),
        _ => raise(py, "Error", (message,)),
    }
}

/// `InputError(message, row)`.
pub(crate) fn input(py: Python<'_>, message: impl Into<String>, row: Option<usize>) -> PyErr {
    raise(py, "InputError", (message.into(), row))
}

/// `ParameterError(message)`.
pub(crate) fn parameter(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "ParameterError", (message.into(),))
}

fn raise<'py, A: PyCallArgs<'py>>(py: Python<'py>, class: &str, args: A) -> PyErr {
    let made = py
        .import("pcresample._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1(args));
    match made {
        Ok(exception) => PyErr::from_value(exception),
        Err(e) => PyRuntimeError::new_err(format!("pcresample: cannot raise {class}: {e}")),
    }
}
