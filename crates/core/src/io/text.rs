//! XYZ / CSV / TXT point text: one point per line, values separated by commas, semicolons,
//! tabs or spaces (detected from the first data line). Lines starting with `#` or `//` are
//! comments, except that a first such line (or a first line that is not all numbers) naming
//! the columns is the header. Without a header the columns are `x,y,z` then `c3, c4, ...`,
//! unless the caller gives names. The coordinates are the columns named x, y, z (any case);
//! every other column becomes an f64 attribute (integers written as such stay exact).

use super::progress::Progress;
use super::{atomic_write, bad, map, Column, Format, ScalarType, Table};
use crate::error::Result;
use std::path::Path;

fn split(line: &str, sep: Option<char>) -> Vec<&str> {
    match sep {
        Some(c) => line.split(c).map(str::trim).collect(),
        None => line.split_whitespace().collect(),
    }
}

fn detect(line: &str) -> Option<char> {
    [',', ';', '\t'].into_iter().find(|&c| line.contains(c))
}

/// Reads a text point file; `names` overrides (or supplies) the column names.
pub fn read(path: &Path, names: Option<&[String]>, progress: &Progress) -> Result<Table> {
    let data = map(path)?;
    let text =
        std::str::from_utf8(&data).map_err(|e| bad(path, format!("not UTF-8 text at offset {}", e.valid_up_to())))?;
    let mut header: Option<Vec<String>> = names.map(<[String]>::to_vec);
    let mut sep = None;
    let mut cols: Vec<Column> = Vec::new();
    let mut xyz = Vec::new();
    let mut axes = [0usize; 3];
    let mut started = false;
    for (no, raw) in text.lines().enumerate() {
        if no.is_multiple_of(4096) {
            // Bytes done of the file (a line's start within the text).
            progress.at(raw.as_ptr() as usize - text.as_ptr() as usize, text.len());
        }
        let line_no = no + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        let comment = line.starts_with('#') || line.starts_with("//");
        if !started {
            let body = line.trim_start_matches(['#', '/']).trim();
            let s = detect(body);
            let words = split(body, s);
            let numeric = words.iter().all(|w| w.parse::<f64>().is_ok());
            if !numeric || comment {
                if header.is_none() && !numeric && words.len() >= 3 {
                    header = Some(words.iter().map(|w| w.to_string()).collect());
                }
                continue;
            }
            sep = s;
            let n = words.len();
            let names = header.clone().unwrap_or_else(|| {
                let mut v: Vec<String> = ["x", "y", "z"].iter().map(|s| (*s).to_owned()).collect();
                v.extend((3..n).map(|k| format!("c{k}")));
                v
            });
            if names.len() != n {
                return Err(bad(
                    path,
                    format!(
                        "line {line_no}: {n} values, but {} column names ({})",
                        names.len(),
                        names.join(",")
                    ),
                ));
            }
            for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                axes[a] = names
                    .iter()
                    .position(|c| c.eq_ignore_ascii_case(axis))
                    .ok_or_else(|| bad(path, format!("no `{axis}` column among {}", names.join(","))))?;
            }
            cols = names
                .iter()
                .enumerate()
                .filter(|(k, _)| !axes.contains(k))
                .map(|(_, name)| Column::with_capacity(name, ScalarType::F64, 0))
                .collect();
            header = Some(names);
            started = true;
        } else if comment {
            continue;
        }
        let words = split(line, sep);
        let names = header.as_deref().unwrap_or_default();
        if words.len() != names.len() {
            return Err(bad(
                path,
                format!("line {line_no}: {} values, expected {}", words.len(), names.len()),
            ));
        }
        let mut p = [0.0; 3];
        let mut c = 0;
        for (k, w) in words.iter().enumerate() {
            let v: f64 = match *w {
                "nan" | "NaN" | "-nan" => f64::NAN,
                _ => w.parse().map_err(|_| {
                    bad(
                        path,
                        format!("line {line_no}: cannot read {} `{w}` as a number", names[k]),
                    )
                })?,
            };
            if let Some(a) = axes.iter().position(|&x| x == k) {
                p[a] = v;
            } else {
                cols[c].data.extend_from_slice(&v.to_le_bytes());
                c += 1;
            }
        }
        xyz.push(p);
    }
    Ok(Table {
        xyz,
        columns: cols,
        format: Format::Text,
        skipped: 0,
    })
}

/// Writes the points `keep` of `table` with its columns and the `extra` ones as text: a
/// header line naming the columns, then one line per point, separated by `sep` (`,` for
/// CSV, ` ` for XYZ). Floats are written in their shortest exact form, so reading the file
/// back gives the same values.
pub fn write(path: &Path, table: &Table, keep: &[u32], extra: &[Column], sep: char) -> Result<()> {
    let all = super::ply_write::output_columns(table, keep, extra);
    atomic_write(path, |w| {
        let io = |e: std::io::Error| bad(path, e);
        let mut names = vec!["x".to_owned(), "y".to_owned(), "z".to_owned()];
        names.extend(all.iter().map(|c| c.name.clone()));
        let s = sep.to_string();
        writeln!(w, "{}", names.join(&s)).map_err(io)?;
        let mut line = String::new();
        for (k, &i) in keep.iter().enumerate() {
            use std::fmt::Write as _;
            line.clear();
            let p = table.xyz[i as usize];
            let _ = write!(line, "{}{sep}{}{sep}{}", p[0], p[1], p[2]);
            for c in &all {
                let v = c.col.get(c.row(k, keep));
                match c.col.ty {
                    #[allow(clippy::cast_possible_truncation, reason = "an f32 column's value is an f32")]
                    ScalarType::F32 => write!(line, "{sep}{}", v as f32),
                    _ => write!(line, "{sep}{v}"),
                }
                .ok();
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
        }
        Ok(())
    })
}
