//! XYZ / CSV / TXT point text: one point per line, values separated by commas, semicolons,
//! tabs or spaces (detected from the first data line). Lines starting with `#` or `//` are
//! comments, except that a first such line (or a first line that is not all numbers) naming
//! the columns is the header. Without a header the columns are `x,y,z` then `c3, c4, ...`,
//! unless the caller gives names. The coordinates are the columns named x, y, z (any case);
//! every other column becomes an f64 attribute (integers written as such stay exact), but a
//! column whose first value is not a number (a label) is skipped with a warning naming it.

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

fn number(w: &str) -> Option<f64> {
    match w {
        "nan" | "NaN" | "-nan" => Some(f64::NAN),
        _ => w.parse().ok(),
    }
}

fn detect(line: &str) -> Option<char> {
    [',', ';', '\t'].into_iter().find(|&c| line.contains(c))
}

/// What the first data line fixes: the separator, the column names, where x, y and z are
/// and which columns hold text (skipped).
struct Layout {
    sep: Option<char>,
    names: Vec<String>,
    axes: [usize; 3],
    text_cols: Vec<usize>,
}

impl Layout {
    /// The output columns: every one but x, y, z and the text ones, as f64.
    fn columns(&self) -> Vec<Column> {
        self.names
            .iter()
            .enumerate()
            .filter(|(k, _)| !self.axes.contains(k) && !self.text_cols.contains(k))
            .map(|(_, name)| Column::with_capacity(name, ScalarType::F64, 0))
            .collect()
    }
}

/// Reads a text point file; `names` overrides (or supplies) the column names.
pub fn read(path: &Path, names: Option<&[String]>, progress: &Progress) -> Result<Table> {
    let data = map(path)?;
    let text =
        std::str::from_utf8(&data).map_err(|e| bad(path, format!("not UTF-8 text at offset {}", e.valid_up_to())))?;
    let mut header: Option<Vec<String>> = names.map(<[String]>::to_vec);
    let mut layout: Option<Layout> = None;
    let mut cols: Vec<Column> = Vec::new();
    let mut xyz = Vec::new();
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
        if layout.is_none() {
            let Some(l) = start(path, line, comment, line_no, &mut header)? else {
                continue;
            };
            cols = l.columns();
            layout = Some(l);
        } else if comment {
            continue;
        }
        if let Some(l) = &layout {
            xyz.push(read_row(path, line, line_no, l, &mut cols)?);
        }
    }
    Ok(Table {
        xyz,
        columns: cols,
        format: Format::Text,
        skipped: 0,
    })
}

/// The layout fixed by `line` when it is the first data line; None when it is a comment or
/// a header (whose names, when none are known yet, go into `header`).
fn start(
    path: &Path,
    line: &str,
    comment: bool,
    line_no: usize,
    header: &mut Option<Vec<String>>,
) -> Result<Option<Layout>> {
    let body = line.trim_start_matches(['#', '/']).trim();
    let s = detect(body);
    let words = split(body, s);
    let numeric = words.iter().all(|w| number(w).is_some());
    let n = words.len();
    let names = header.clone().unwrap_or_else(|| {
        let mut v: Vec<String> = ["x", "y", "z"].iter().map(|s| (*s).to_owned()).collect();
        v.extend((3..n).map(|k| format!("c{k}")));
        v
    });
    let at = |axis: &str| names.iter().position(|c| c.eq_ignore_ascii_case(axis));
    // A data line: all numbers, or numbers at least in x, y and z (text columns
    // are skipped below).
    let xyz_numeric = n == names.len()
        && ["x", "y", "z"]
            .iter()
            .all(|a| at(a).is_some_and(|k| number(words[k]).is_some()));
    if comment || !(numeric || xyz_numeric) {
        if header.is_none() && words.len() >= 3 && words.iter().all(|w| number(w).is_none()) {
            *header = Some(words.iter().map(|w| w.to_string()).collect());
        }
        return Ok(None);
    }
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
    let mut axes = [0usize; 3];
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        axes[a] = at(axis).ok_or_else(|| bad(path, format!("no `{axis}` column among {}", names.join(","))))?;
    }
    // A column whose first value is not a number holds text (a label, a name): skipped.
    let text_cols: Vec<usize> = (0..n)
        .filter(|&k| !axes.contains(&k) && number(words[k]).is_none())
        .collect();
    if !text_cols.is_empty() {
        let which: Vec<String> = text_cols
            .iter()
            .map(|&k| format!("{} (`{}`)", names[k], words[k]))
            .collect();
        log::warn!(
            "{}: skipped non-numeric column(s) {} (first values on line {line_no})",
            path.display(),
            which.join(", ")
        );
    }
    Ok(Some(Layout {
        sep: s,
        names,
        axes,
        text_cols,
    }))
}

/// One data line: its x, y, z, with every other numeric value appended to its column.
fn read_row(path: &Path, line: &str, line_no: usize, l: &Layout, cols: &mut [Column]) -> Result<[f64; 3]> {
    let words = split(line, l.sep);
    let names = &l.names;
    if words.len() != names.len() {
        return Err(bad(
            path,
            format!("line {line_no}: {} values, expected {}", words.len(), names.len()),
        ));
    }
    let mut p = [0.0; 3];
    let mut c = 0;
    for (k, w) in words.iter().enumerate() {
        if l.text_cols.contains(&k) {
            continue;
        }
        let v: f64 = number(w).ok_or_else(|| {
            bad(
                path,
                format!("line {line_no}: cannot read {} `{w}` as a number", names[k]),
            )
        })?;
        if let Some(a) = l.axes.iter().position(|&x| x == k) {
            p[a] = v;
        } else {
            cols[c].data.extend_from_slice(&v.to_le_bytes());
            c += 1;
        }
    }
    Ok(p)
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
            line.clear();
            let p = table.xyz[i as usize];
            for (a, v) in p.into_iter().enumerate() {
                if a > 0 {
                    line.push(sep);
                }
                shortest(&mut line, v);
            }
            for c in &all {
                let v = c.col.get(c.row(k, keep));
                line.push(sep);
                match c.col.ty {
                    #[allow(clippy::cast_possible_truncation, reason = "an f32 column's value is an f32")]
                    ScalarType::F32 => shortest(&mut line, v as f32),
                    _ => shortest(&mut line, v),
                }
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
        }
        Ok(())
    })
}

/// Appends `v` in its shortest exact form: the fewest digits that read back as the same
/// value (Rust's `Display`), in plain or exponent notation, whichever is shorter (plain on a
/// tie), e.g. `0.25`, `636001.76`, `7.397476e-10`, `1e300`.
fn shortest<T: std::fmt::Display + std::fmt::LowerExp>(line: &mut String, v: T) {
    use std::fmt::Write as _;
    let start = line.len();
    let _ = write!(line, "{v}");
    // Exponent notation is shorter only past a run of zeros (leading or trailing).
    let plain = &line[start..];
    if plain.len() > 3 && (plain.ends_with("00") || plain.contains(".00")) {
        let mut exp = String::new();
        let _ = write!(exp, "{v:e}");
        if exp.len() < line.len() - start {
            line.truncate(start);
            line.push_str(&exp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::shortest;

    fn text<T: std::fmt::Display + std::fmt::LowerExp>(v: T) -> String {
        let mut s = String::new();
        shortest(&mut s, v);
        s
    }

    #[test]
    fn floats_print_shortest_and_exact() {
        assert_eq!(text(7.397476e-10_f64), "7.397476e-10");
        assert_eq!(text(1e300_f64), "1e300");
        assert_eq!(text(-2.5e-7_f64), "-2.5e-7");
        assert_eq!(text(1_000_000.0_f64), "1e6");
        assert_eq!(text(100.0_f64), "100");
        assert_eq!(text(636_001.76_f64), "636001.76");
        assert_eq!(text(0.001_f64), "1e-3");
        assert_eq!(text(0.0123_f64), "0.0123");
        assert_eq!(text(0.005_f64), "5e-3");
        assert_eq!(text(0.05_f64), "0.05");
        assert_eq!(text(0.25_f32), "0.25");
        assert_eq!(text(1.0e-8_f32), "1e-8");
        assert_eq!(text(0.0_f64), "0");
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..10_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = f64::from_bits(state);
            if v.is_finite() {
                assert_eq!(text(v).parse::<f64>().ok(), Some(v), "{v:e}");
                assert!(text(v).len() <= format!("{v}").len().min(format!("{v:e}").len()));
            }
        }
    }
}
