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
        let s = self.per_axis;
        [fine[0] >> s[0], fine[1] >> s[1], fine[2] >> s[2]]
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
        (0..3).map(|a| self.axis_gap2(q, a, n[a])).sum()
    }

    /// The squared gap along axis `a` from `q` to the coarse cells at `n` on that axis (a
    /// term of [`Region::gap2`]).
    fn axis_gap2(&self, q: [f64; 3], a: usize, n: u32) -> f64 {
        let lo = f64::from(self.layout.origin[a]) + f64::from(n) * self.side[a];
        let gap = (lo - q[a]).max(q[a] - (lo + self.side[a])).max(0.0);
        gap * gap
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
/// Both are indexed by the cell's position (x fastest), so a point's neighbouring cells
/// are looked up without their Morton codes. Where the reach is at most one cell per axis,
/// `border` is the mask of the 27 cells around (bit `dx + 3 dy + 9 dz`, offsets from -1)
/// that another tile owns; else any bit set marks a border cell.
pub(crate) struct Borders {
    owner: Vec<u32>,
    border: Vec<u32>,
    reach: f64,
    r: [u32; 3],
    /// The reach is at most one cell per axis (`border` holds masks).
    near: bool,
}

impl Region<'_> {
    /// Index of coarse cell `c` in [`Borders`]' tables.
    fn linear(&self, c: [u32; 3]) -> usize {
        let (nx, ny) = (self.cells[0] as usize, self.cells[1] as usize);
        c[0] as usize + nx * (c[1] as usize + ny * c[2] as usize)
    }

    /// The borders for halo radius `h`.
    pub(crate) fn borders(&self, h: f32) -> Borders {
        let (reach, r) = self.reach(h);
        let [nx, ny, nz] = self.cells;
        let total = self.cells.iter().map(|&n| n as usize).product();
        // Owner of each Morton code, then of each cell by position.
        let mut by_code = vec![0u32; 1usize << (self.layout.total_bits() - self.shift)];
        let mut t = 0usize;
        for (code, o) in by_code.iter_mut().enumerate() {
            while code as u64 >= u64::from(self.tiles[t].codes[1]) {
                t += 1;
            }
            *o = u32::try_from(t).expect("tiles fit u32");
        }
        let mut owner = vec![0u32; total];
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let c = [x, y, z];
                    owner[self.linear(c)] = by_code[self.code(c) as usize];
                }
            }
        }
        drop(by_code);
        let mut border = vec![0u32; total];
        let near = r.iter().all(|&r| r <= 1);
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let c = [x, y, z];
                    let own = owner[self.linear(c)];
                    let mut mask = 0u32;
                    for n in self.around(c, r).filter(|&n| owner[self.linear(n)] != own) {
                        mask |= if near { 1 << neighbour_bit(c, n) } else { 1 };
                    }
                    border[self.linear(c)] = mask;
                }
            }
        }
        Borders {
            owner,
            border,
            reach,
            r,
            near,
        }
    }

    /// The tile whose cells hold `p`; the other tiles whose halo holds it go to `halos`
    /// (counted generously, as [`Region::place`]).
    pub(crate) fn tiles_of(&self, b: &Borders, p: [f32; 3], halos: &mut Vec<u32>) -> u32 {
        halos.clear();
        let c = self.cell(p);
        let at = self.linear(c);
        let own = b.owner[at];
        let mask = b.border[at];
        if mask == 0 {
            return own;
        }
        // Written out, not with `[_; 3].map(..)` (left as calls in this per-point loop).
        let q = [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])];
        if b.near {
            // The cells around that another tile owns, from the mask.
            let mut gaps = [[f64::INFINITY; 3]; 3];
            for (a, row) in gaps.iter_mut().enumerate() {
                for (d, g) in (0u32..).zip(row.iter_mut()) {
                    if let Some(n) = (c[a] + d).checked_sub(1).filter(|&n| n < self.cells[a]) {
                        *g = self.axis_gap2(q, a, n);
                    }
                }
            }
            let mut bits = mask;
            while bits != 0 {
                let bit = bits.trailing_zeros();
                bits &= bits - 1;
                let d = [bit % 3, bit / 3 % 3, bit / 9];
                let n = [c[0] + d[0] - 1, c[1] + d[1] - 1, c[2] + d[2] - 1];
                let o = b.owner[self.linear(n)];
                if halos.contains(&o) {
                    continue;
                }
                let d2 = gaps[0][d[0] as usize] + gaps[1][d[1] as usize] + gaps[2][d[2] as usize];
                if d2.sqrt() <= b.reach {
                    halos.push(o);
                }
            }
            return own;
        }
        // The squared gaps along each axis to the cells in reach (as `gap2` sums them).
        let mut gaps = [[0f64; 2 * MAX_REACH + 1]; 3];
        let mut lo = [0u32; 3];
        let mut hi = [0u32; 3];
        for a in 0..3 {
            lo[a] = c[a].saturating_sub(b.r[a]);
            hi[a] = (c[a] + b.r[a]).min(self.cells[a] - 1);
            if (hi[a] - lo[a]) as usize >= gaps[a].len() {
                // A reach wider than the table: the plain test, cell by cell.
                return self.tiles_of_slow(b, p, own, halos);
            }
            for n in lo[a]..=hi[a] {
                gaps[a][(n - lo[a]) as usize] = self.axis_gap2(q, a, n);
            }
        }
        let reach2 = b.reach * b.reach;
        for x in lo[0]..=hi[0] {
            let gx = gaps[0][(x - lo[0]) as usize];
            for y in lo[1]..=hi[1] {
                let gxy = gx + gaps[1][(y - lo[1]) as usize];
                // Past the reach already (with room for the rounding of the root below).
                if gxy > reach2 * (1.0 + 1e-9) {
                    continue;
                }
                for z in lo[2]..=hi[2] {
                    let o = b.owner[self.linear([x, y, z])];
                    if o == own || halos.contains(&o) {
                        continue;
                    }
                    let d2 = gxy + gaps[2][(z - lo[2]) as usize];
                    if d2.sqrt() <= b.reach {
                        halos.push(o);
                    }
                }
            }
        }
        own
    }

    /// [`Region::tiles_of`]'s test over every cell in reach, for reaches wider than its
    /// tables.
    fn tiles_of_slow(&self, b: &Borders, p: [f32; 3], own: u32, halos: &mut Vec<u32>) -> u32 {
        let q = p.map(f64::from);
        for n in self.around(self.cell(p), b.r) {
            let o = b.owner[self.linear(n)];
            if o == own || halos.contains(&o) {
                continue;
            }
            if self.gap2(q, n).sqrt() <= b.reach {
                halos.push(o);
            }
        }
        own
    }
}

/// The bit of cell `n` (at most one cell from `c` per axis) in a [`Borders`] mask.
fn neighbour_bit(c: [u32; 3], n: [u32; 3]) -> u32 {
    let d = [0, 1, 2].map(|a| n[a] + 1 - c[a]);
    d[0] + 3 * d[1] + 9 * d[2]
}

/// Cells of reach per axis that [`Region::tiles_of`] tabulates the gaps of.
const MAX_REACH: usize = 15;

#[cfg(test)]
mod tests {
    use super::super::plan::{recentre, Plan};
    use super::*;
    use crate::generate::{generate, Scene, SplitMix};
    use crate::io::ReadOptions;
    use crate::Config;

    /// The split's one-pass placement (`tiles_of`) puts every point where a tile's own
    /// reading (`place`) takes it: the owner's cells, and the halo of exactly the tiles
    /// whose reach it lies in. Both the near masks and the wide reach are met, and points in
    /// several tiles' halos.
    #[test]
    fn the_split_places_each_point_as_the_tiles_own_reads_do() {
        let dir = std::env::temp_dir().join(format!("pcresample-region-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let input = dir.join("cloud.ply");
        let cloud = generate(Scene::City, 30_000, 5);
        crate::io::stream::write_points(&input, cloud.len(), cloud.iter().copied(), &mut |_| {}).expect("write");
        let plan = Plan::build(&input, &ReadOptions::default(), &Config::default(), 2_000).expect("plan");
        std::fs::remove_dir_all(&dir).ok();
        assert!(plan.tiles.len() > 8, "{} tiles", plan.tiles.len());
        let region = Region::new(plan.layout(), plan.level, &plan.tiles);
        // The cloud's points, and as many more spread over its box (empty cells too).
        let mut rng = SplitMix::new(11);
        let mut points: Vec<[f32; 3]> = cloud.iter().map(|p| recentre(p, plan.origin)).collect();
        for _ in 0..cloud.len() {
            #[allow(clippy::cast_possible_truncation, reason = "a point inside the box")]
            points.push([0, 1, 2].map(|a| rng.range(f64::from(plan.lo[a]), f64::from(plan.hi[a])) as f32));
        }
        let side = region.side.iter().copied().fold(f64::INFINITY, f64::min);
        #[allow(clippy::cast_possible_truncation, reason = "a radius")]
        for (h, near) in [((0.4 * side) as f32, true), ((2.5 * side) as f32, false)] {
            let borders = region.borders(h);
            assert_eq!(borders.near, near, "halo {h}");
            let halos: Vec<Halo> = (0..plan.tiles.len()).map(|t| region.halo(t, h)).collect();
            let (mut placed, mut in_halos, mut several) = (0, 0, 0);
            let mut found = Vec::new();
            for &p in &points {
                let own = region.tiles_of(&borders, p, &mut found);
                found.sort_unstable();
                let mut want = Vec::new();
                for (t, halo) in halos.iter().enumerate() {
                    match region.place(halo, p, t) {
                        Some(true) => assert_eq!(own as usize, t, "owner of {p:?}"),
                        Some(false) => want.push(t as u32),
                        None => {}
                    }
                }
                assert_eq!(found, want, "halos of {p:?} at {h}");
                placed += 1;
                in_halos += found.len();
                several += usize::from(found.len() > 1);
            }
            assert!(
                in_halos > placed / 50,
                "{in_halos} halo places of {placed} points at {h}"
            );
            assert!(several > 0, "no point in the halos of several tiles at {h}");
        }
    }
}
