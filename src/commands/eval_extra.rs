//! `eval --extra NAME=FILE[@SECONDS]`: another tool's sample of the same scan (Open3D's
//! voxel centroids, its farthest points), read from FILE and measured beside the built-in
//! methods by `pcresample::eval::external`. SECONDS is the peer's own time for its sample,
//! shown in the seconds column (empty without it: eval did not run the peer).

use crate::args::IoArgs;
use crate::files::read_table;
use crate::usage::usage_ensure;
use anyhow::{Context, Result};
use pcresample::eval::{external, Method};
use std::path::PathBuf;
use std::str::FromStr;

/// The form of an `--extra` value, for its errors.
const FORM: &str = "expected NAME=FILE or NAME=FILE@SECONDS (e.g. open3d-voxel=voxel.ply@0.42)";

/// One `--extra`: a row's name, the file of its kept points and the peer's seconds.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Extra {
    /// The row's name (letters, digits, `-`, `_`, `.`; not a built-in method's name).
    pub(crate) name: String,
    /// The kept points, in any format the CLI reads.
    pub(crate) file: PathBuf,
    /// The peer's own seconds for the sample, when given.
    pub(crate) seconds: Option<f64>,
}

impl FromStr for Extra {
    type Err = String;

    /// `NAME=FILE[@SECONDS]`: the name ends at the first `=`; a last `@` followed by a number
    /// starts SECONDS (so a file whose name holds an `@` still reads, unless a number follows
    /// its last `@`: write `NAME=FILE@SECONDS` then, or rename it).
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (name, rest) = s.split_once('=').ok_or_else(|| FORM.to_owned())?;
        let name = name.trim();
        if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) {
            return Err(format!(
                "the name `{name}` must be letters, digits, '-', '_' or '.' ({FORM})"
            ));
        }
        if Method::ALL.iter().any(|m| m.name() == name) {
            return Err(format!(
                "`{name}` is a built-in method's row; name the peer's row apart (e.g. open3d-{name})"
            ));
        }
        let (file, seconds) = match rest.rsplit_once('@') {
            Some((file, t)) => match t.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => (file, Some(v)),
                Ok(_) => return Err(format!("the seconds `{t}` must be a number ≥ 0")),
                Err(_) => (rest, None),
            },
            None => (rest, None),
        };
        if file.is_empty() {
            return Err(format!("no FILE after `{name}=` ({FORM})"));
        }
        Ok(Self {
            name: name.to_owned(),
            file: PathBuf::from(file),
            seconds,
        })
    }
}

/// The checks that need no reading: every `--extra` row's name differs (a usage error).
pub(crate) fn check(extras: &[Extra]) -> Result<()> {
    for (i, e) in extras.iter().enumerate() {
        usage_ensure!(
            !extras[..i].iter().any(|o| o.name == e.name),
            "--extra: the name `{}` is given twice (each row needs its own name)",
            e.name
        );
    }
    Ok(())
}

/// Reads the kept points of `extra`, in the frame of the input cloud recentred on `origin`:
/// the whole file (only `--strict` applies; `--bounds` and `--columns` are the input's), at
/// least one point.
pub(crate) fn read(extra: &Extra, io: &IoArgs, origin: [f64; 3], show: bool) -> Result<Vec<[f32; 3]>> {
    let own = IoArgs {
        strict: io.strict,
        columns: None,
        format: None,
        bounds: None,
        max_depth: None,
    };
    let (table, _) = read_table(&extra.file, &own, show).with_context(|| format!("--extra {}", extra.name))?;
    Ok(external::in_frame(&table.xyz, origin))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extra_values_parse_or_say_what_is_wrong() {
        let ok = |s: &str| s.parse::<Extra>().expect(s);
        assert_eq!(
            ok("open3d-voxel=/tmp/v.ply@0.25"),
            Extra {
                name: "open3d-voxel".into(),
                file: "/tmp/v.ply".into(),
                seconds: Some(0.25)
            }
        );
        assert_eq!(
            ok("a=b=c.xyz").file,
            PathBuf::from("b=c.xyz"),
            "the name ends at the first ="
        );
        assert_eq!(ok("peer=me@home.ply").file, PathBuf::from("me@home.ply"));
        assert_eq!(ok("peer=x.ply").seconds, None);
        for (bad, says) in [
            ("voxel.ply", "expected NAME=FILE"),
            ("=v.ply", "the name ``"),
            ("my peer=v.ply", "must be letters"),
            ("fps=v.ply", "built-in"),
            ("peer=", "no FILE"),
            ("peer=@3", "no FILE"),
            ("peer=v.ply@-1", "≥ 0"),
            ("peer=v.ply@inf", "≥ 0"),
        ] {
            let err = bad.parse::<Extra>().expect_err(bad);
            assert!(err.contains(says), "{bad}: {err}");
        }
    }
}
