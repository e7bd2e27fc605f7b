//! The error type of every fallible call in pcresample-core.

/// What can go wrong building or running a pipeline.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// No GPU adapter (not even a software one) is available.
    #[error(
        "no GPU adapter found{0}. Install a Vulkan driver: on Debian or Ubuntu \
         `apt-get install mesa-vulkan-drivers` provides the lavapipe software adapter; \
         or use the CPU path (--device cpu)"
    )]
    NoAdapter(String),
    /// The adapter refused a device or a request.
    #[error("GPU device: {0}")]
    Device(String),
    /// A shader or pipeline failed validation.
    #[error("shader or pipeline validation: {0}")]
    Validation(String),
    /// Input coordinates contain NaN or infinity.
    #[error("{count} point(s) have NaN or infinite coordinates (the first at index {first})")]
    NonFinite {
        /// How many points are not finite.
        count: usize,
        /// Index of the first such point.
        first: usize,
    },
    /// A parameter is out of range or malformed.
    #[error("invalid {what} `{value}`: {why}")]
    InvalidParameter {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: String,
        /// What is wrong with it.
        why: String,
    },
    /// The problem does not fit the device or the index types.
    #[error("too large: {0}")]
    TooLarge(String),
    /// Mapping a GPU buffer for reading failed.
    #[error("GPU readback failed: {0}")]
    Readback(String),
    /// A file that cannot be read or written as asked: its path and what is wrong (with the
    /// offset or line where that applies).
    #[error("{}: {what}", path.display())]
    File {
        /// The file.
        path: std::path::PathBuf,
        /// What is wrong, and where.
        what: String,
    },
    /// The caller cancelled the run ([`crate::io::Progress::cancel`]).
    #[error("cancelled")]
    Cancelled,
    /// An I/O error.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// Result with [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

pub(crate) fn invalid(what: &'static str, value: impl ToString, why: impl ToString) -> Error {
    Error::InvalidParameter {
        what,
        value: value.to_string(),
        why: why.to_string(),
    }
}
