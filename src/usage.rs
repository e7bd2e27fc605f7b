//! Usage errors: a malformed, out-of-range or contradictory argument. They exit with code 2
//! (clap's own code for the errors it catches), runtime failures with 1, so scripts can tell
//! "you called it wrong" from "it failed". Raised before any work wherever the check does not
//! need the input (a count larger than the file's points is known only after reading it).

use std::fmt;

/// A usage error (exit code 2).
#[derive(Debug)]
pub(crate) struct Usage(pub(crate) String);

impl fmt::Display for Usage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// Returns early with a [`Usage`] error: `usage_bail!("--x must be ...")`.
macro_rules! usage_bail {
    ($($arg:tt)*) => {
        return Err(anyhow::Error::new($crate::usage::Usage(format!($($arg)*))))
    };
}

/// `usage_ensure!(cond, "...")`: a [`Usage`] error unless `cond`.
macro_rules! usage_ensure {
    ($cond:expr, $($arg:tt)*) => {
        if !$cond {
            $crate::usage::usage_bail!($($arg)*);
        }
    };
}

pub(crate) use {usage_bail, usage_ensure};

/// Whether `e` (or an error it wraps) is a usage error.
pub(crate) fn is_usage(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<Usage>().is_some())
}
