//! Reading part of a file: the points inside an axis-aligned box ([`Bounds`]) and, for COPC
//! files, the octree nodes down to a depth. The box filters any format's points after they
//! are decoded (LAS and LAZ batch by batch, so only the kept points are held); a COPC file
//! decodes only the chunks of the nodes whose cube meets the box (`copc.rs`).

use super::{Column, Table};

/// An axis-aligned box, bounds included: `min[a] <= p[a] <= max[a]` on every axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Smallest x, y, z kept.
    pub min: [f64; 3],
    /// Largest x, y, z kept.
    pub max: [f64; 3],
}

impl Bounds {
    /// Parses `minx,miny,minz,maxx,maxy,maxz` (the `--bounds` syntax; finite values).
    pub fn parse(s: &str) -> Result<Self, String> {
        let v: Vec<f64> = s
            .split(',')
            .map(|w| w.trim().parse::<f64>().map_err(|_| format!("`{w}` is not a number")))
            .collect::<Result<_, _>>()?;
        let [a, b, c, d, e, f] = <[f64; 6]>::try_from(v.as_slice())
            .map_err(|_| format!("{} values, expected 6: minx,miny,minz,maxx,maxy,maxz", v.len()))?;
        let bounds = Self {
            min: [a, b, c],
            max: [d, e, f],
        };
        let ordered =
            |k: usize| bounds.min[k].is_finite() && bounds.max[k].is_finite() && bounds.min[k] <= bounds.max[k];
        if !(0..3).all(ordered) {
            return Err(format!("each minimum must be finite and at most its maximum: {s}"));
        }
        Ok(bounds)
    }

    /// Whether `p` lies inside (bounds included).
    pub fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|k| self.min[k] <= p[k] && p[k] <= self.max[k])
    }

    /// Whether the box `lo..hi` meets this one (touching counts).
    pub fn meets(&self, lo: &[f64; 3], hi: &[f64; 3]) -> bool {
        (0..3).all(|k| lo[k] <= self.max[k] && self.min[k] <= hi[k])
    }
}

/// Keeps the points of `table` inside `bounds` (all of them when `None`).
pub(crate) fn retain(table: Table, bounds: Option<&Bounds>) -> Table {
    let Some(b) = bounds else {
        return table;
    };
    if table.xyz.iter().all(|p| b.contains(p)) {
        return table;
    }
    let keep: Vec<u32> = (0..table.xyz.len())
        .filter(|&i| b.contains(&table.xyz[i]))
        .map(|i| u32::try_from(i).unwrap_or(u32::MAX))
        .collect();
    Table {
        xyz: keep.iter().map(|&i| table.xyz[i as usize]).collect(),
        columns: table.columns.iter().map(|c| c.select(&keep)).collect(),
        ..table
    }
}

/// Appends the points of `part` to `into` (same columns, in the same order: batches of one
/// file); the first batch is taken as it is.
pub(crate) fn append(into: &mut Option<Table>, part: Table) {
    match into {
        None => *into = Some(part),
        Some(t) => {
            t.xyz.extend_from_slice(&part.xyz);
            t.skipped += part.skipped;
            for (c, p) in t.columns.iter_mut().zip(part.columns) {
                debug_assert_eq!((&c.name, c.ty), (&p.name, p.ty));
                c.data.extend_from_slice(&p.data);
            }
        }
    }
}

/// An empty column of each of `part`'s (the shape of a file none of whose points was kept).
pub(crate) fn empty_like(part: Table) -> Table {
    Table {
        xyz: Vec::new(),
        columns: part
            .columns
            .iter()
            .map(|c| Column::with_capacity(&c.name, c.ty, 0))
            .collect(),
        skipped: 0,
        ..part
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_parse_contain_and_meet() {
        let b = Bounds::parse("0,0,0, 1,2,3").expect("six numbers");
        assert!(b.contains(&[1.0, 2.0, 3.0]) && b.contains(&[0.0, 0.0, 0.0]));
        assert!(!b.contains(&[1.0, 2.0, 3.5]));
        assert!(b.meets(&[1.0, -5.0, -5.0], &[4.0, 0.0, 0.0]));
        assert!(!b.meets(&[1.5, 0.0, 0.0], &[4.0, 1.0, 1.0]));
        for bad in ["1,2,3", "0,0,0,1,1,x", "2,0,0,1,1,1", "nan,0,0,1,1,1"] {
            assert!(Bounds::parse(bad).is_err(), "{bad}");
        }
    }
}
