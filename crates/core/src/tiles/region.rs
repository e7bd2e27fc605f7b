//! Which tile a point belongs to, and whether it lies in a tile's halo: the grid's coarse
//! cells at the plan's level, each owned by the tile whose code range holds it.

use super::plan::TileSpec;
use crate::graph::cpu::grid_hash::{cell_key, fine_cell, grid_coord, level_shift, morton};
use crate::graph::GridLayout;

/// Most code bits of the coarse cells the tiles are cut from (a 2^20-entry histogram).
const COARSE_BITS: u32 = 20;

/// The finest level whose cells take at most [`COARSE_BITS`] bits of code.
pub(crate) fn coarse_level(layout: &GridLayout) -> u32 {
    (0..=layout.max_level())
        .find(|&l| layout.total_bits() - level_shift(l, layout.bits) <= COARSE_BITS)
        .unwrap_or(layout.max_level())
}

/// The tiles' cells on the whole cloud's grid.
pub(crate) struct Region<'a> {
    layout: GridLayout,
    tiles: &'a [TileSpec],
    /// Code bits below a coarse cell.
    shift: u32,
    /// Fine cells per coarse cell, per axis, as a shift.
    per_axis: [u32; 3],
    /// Coarse cells per axis.
    cells: [u32; 3],
    /// Side of a coarse cell per axis (recentred units).
    side: [f64; 3],
    /// Allowance for f32 rounding of the cell a point falls in.
    slack: f64,
}

impl<'a> Region<'a> {
    pub(crate) fn new(layout: GridLayout, level: u32, tiles: &'a [TileSpec]) -> Self {
        let per_axis = layout.bits.map(|b| level.min(b));
        Self {
            layout,
            tiles,
            shift: level_shift(level, layout.bits),
            per_axis,
            cells: [0, 1, 2].map(|a| 1u32 << (layout.bits[a] - per_axis[a])),
            side: per_axis.map(|s| f64::from(layout.h0) * f64::from(1u32 << s)),
            slack: 4.0 * f64::from(layout.coverage_eps) + 1e-3 * f64::from(layout.h0),
        }
    }

    /// Coarse cell coordinates of `p`.
    fn cell(&self, p: [f32; 3]) -> [u32; 3] {
        let fine = fine_cell(grid_coord(p, &self.layout), self.layout.bits);
        [0, 1, 2].map(|a| fine[a] >> self.per_axis[a])
    }

    /// The halo radius `h` with the rounding allowance, and the cells it spans per axis.
    fn reach(&self, h: f32) -> (f64, [u32; 3]) {
        let reach = f64::from(h) + self.slack;
        let r = [0, 1, 2].map(|a| {
            #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "a cell count")]
            let cells = (reach / self.side[a]).ceil().min(f64::from(self.cells[a])) as u32;
            cells
        });
        (reach, r)
    }

    /// The squared distance from `q` to coarse cell `n`'s box (0 inside).
    fn gap2(&self, q: [f64; 3], n: [u32; 3]) -> f64 {
        (0..3)
            .map(|a| {
                let lo = f64::from(self.layout.origin[a]) + f64::from(n[a]) * self.side[a];
                let gap = (lo - q[a]).max(q[a] - (lo + self.side[a])).max(0.0);
                gap * gap
            })
            .sum()
    }

    /// Code of the coarse cell at `c`.
    fn code(&self, c: [u32; 3]) -> u32 {
        let fine = [0, 1, 2].map(|a| c[a] << self.per_axis[a]);
        morton(fine, self.layout.bits, self.layout.order) >> self.shift
    }

    /// The cells within `reach` cells (per axis) of `c`.
    fn around(&self, c: [u32; 3], reach: [u32; 3]) -> impl Iterator<Item = [u32; 3]> {
        let lo = [0, 1, 2].map(|a| c[a].saturating_sub(reach[a]));
        let hi = [0, 1, 2].map(|a| (c[a] + reach[a]).min(self.cells[a] - 1));
        (lo[0]..=hi[0]).flat_map(move |x| (lo[1]..=hi[1]).flat_map(move |y| (lo[2]..=hi[2]).map(move |z| [x, y, z])))
    }

    /// The halo of tile `t` at radius `h`: the other tiles' coarse cells that a point
    /// within `h` of one of `t`'s cells may lie in.
    pub(crate) fn halo(&self, t: usize, h: f32) -> Halo {
        let (reach, r) = self.reach(h);
        let total = 1usize << (self.layout.total_bits() - self.shift);
        let mut marked = vec![false; total];
        let [s, e] = self.tiles[t].codes;
        for x in 0..self.cells[0] {
            for y in 0..self.cells[1] {
                for z in 0..self.cells[2] {
                    let c = [x, y, z];
                    let code = self.code(c);
                    if !(s..e).contains(&code) {
                        continue;
                    }
                    for n in self.around(c, r) {
                        let nc = self.code(n);
                        if !(s..e).contains(&nc) {
                            marked[nc as usize] = true;
                        }
                    }
                }
            }
        }
        Halo { marked, reach, r }
    }

    /// Whether `p` lies in tile `t`'s cells (`Some(true)`), within the halo's radius of them
    /// (`Some(false)`; counted generously: a point a rounding error farther may be taken
    /// too), or neither (`None`).
    pub(crate) fn place(&self, halo: &Halo, p: [f32; 3], t: usize) -> Option<bool> {
        let code = cell_key(p, &self.layout) >> self.shift;
        let [s, e] = self.tiles[t].codes;
        if (s..e).contains(&code) {
            return Some(true);
        }
        if !halo.marked[code as usize] {
            return None;
        }
        let q = p.map(f64::from);
        for n in self.around(self.cell(p), halo.r) {
            if !(s..e).contains(&self.code(n)) {
                continue;
            }
            let d2 = self.gap2(q, n);
            if d2.sqrt() <= halo.reach {
                return Some(false);
            }
        }
        None
    }
}

/// A tile's halo: the coarse cells to test, and the radius.
pub(crate) struct Halo {
    marked: Vec<bool>,
    reach: f64,
    r: [u32; 3],
}

/// Every tile's cells and borders at once, for sorting the points into the tiles' buckets
/// in one pass: each coarse cell's owner, and whether another tile owns a cell within the
/// halo's reach of it (only a point in such a border cell can lie in another tile's halo).
pub(crate) struct Borders {
    owner: Vec<u32>,
    border: Vec<bool>,
    reach: f64,
    r: [u32; 3],
}

impl Region<'_> {
    /// The borders for halo radius `h`.
    pub(crate) fn borders(&self, h: f32) -> Borders {
        let (reach, r) = self.reach(h);
        let total = 1usize << (self.layout.total_bits() - self.shift);
        let mut owner = vec![0u32; total];
        let mut t = 0usize;
        for (code, o) in owner.iter_mut().enumerate() {
            while code as u64 >= u64::from(self.tiles[t].codes[1]) {
                t += 1;
            }
            *o = u32::try_from(t).expect("tiles fit u32");
        }
        let mut border = vec![false; total];
        for x in 0..self.cells[0] {
            for y in 0..self.cells[1] {
                for z in 0..self.cells[2] {
                    let c = [x, y, z];
                    let own = owner[self.code(c) as usize];
                    if self.around(c, r).any(|n| owner[self.code(n) as usize] != own) {
                        border[self.code(c) as usize] = true;
                    }
                }
            }
        }
        Borders {
            owner,
            border,
            reach,
            r,
        }
    }

    /// The tile whose cells hold `p`; the other tiles whose halo holds it go to `halos`
    /// (counted generously, as [`Region::place`]).
    pub(crate) fn tiles_of(&self, b: &Borders, p: [f32; 3], halos: &mut Vec<u32>) -> u32 {
        halos.clear();
        let own = b.owner[(cell_key(p, &self.layout) >> self.shift) as usize];
        let c = self.cell(p);
        if !b.border[self.code(c) as usize] {
            return own;
        }
        let q = p.map(f64::from);
        for n in self.around(c, b.r) {
            let o = b.owner[self.code(n) as usize];
            if o == own || halos.contains(&o) {
                continue;
            }
            let d2 = self.gap2(q, n);
            if d2.sqrt() <= b.reach {
                halos.push(o);
            }
        }
        own
    }
}
