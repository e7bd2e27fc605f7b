//! CPU mirror of grid_hash.wgsl (and of the radix sort's result): Morton codes of the fine
//! cells, the points sorted by code (ties by index), and the cell directory.

use super::memory::filled;
use crate::graph::GridLayout;
use rayon::prelude::*;

/// Spreads the low 10 bits of x to every third bit. Mirror of `part1by2`.
pub fn part1by2(v: u32) -> u32 {
    let mut x = v & 0x0000_03ff;
    x = (x ^ (x << 16)) & 0xff00_00ff;
    x = (x ^ (x << 8)) & 0x0300_f00f;
    x = (x ^ (x << 4)) & 0x030c_30c3;
    x = (x ^ (x << 2)) & 0x0924_9249;
    x
}

/// Spreads the low 16 bits of x to every second bit. Mirror of `part1by1`.
pub fn part1by1(v: u32) -> u32 {
    let mut x = v & 0x0000_ffff;
    x = (x | (x << 8)) & 0x00ff_00ff;
    x = (x | (x << 4)) & 0x0f0f_0f0f;
    x = (x | (x << 2)) & 0x3333_3333;
    x = (x | (x << 1)) & 0x5555_5555;
    x
}

/// Morton code of fine cell `c`. Mirror of `morton`.
pub fn morton(c: [u32; 3], bits: [u32; 3], order: [u32; 3]) -> u32 {
    let b1 = bits[order[0] as usize];
    let b2 = bits[order[1] as usize];
    let m1 = (1u32 << b1) - 1;
    let mut code = part1by2(c[0] & m1) | (part1by2(c[1] & m1) << 1) | (part1by2(c[2] & m1) << 2);
    let s2 = 3 * b1;
    let p = c[order[1] as usize] >> b1;
    let q = c[order[2] as usize] >> b1;
    let d2 = b2 - b1;
    if s2 < 32 && d2 > 0 {
        let m2 = (1u32 << d2) - 1;
        code |= (part1by1(p & m2) | (part1by1(q & m2) << 1)) << s2;
    }
    let s3 = s2 + 2 * d2;
    if s3 < 32 {
        code |= (q >> d2) << s3;
    }
    code
}

/// Low code bits that vary inside one level-l cell. Mirror of `level_shift`.
pub fn level_shift(l: u32, bits: [u32; 3]) -> u32 {
    bits.iter().map(|&b| l.min(b)).sum()
}

/// Position in fine-cell units. Mirror of `grid_coord`.
#[inline]
pub fn grid_coord(p: [f32; 3], layout: &GridLayout) -> [f32; 3] {
    // Written out, not `[0, 1, 2].map(..)`: a per-point helper of hot loops, where the
    // array map was left as a call.
    let g = |a: usize| (p[a] - layout.origin[a]) * layout.inv_h0;
    [g(0), g(1), g(2)]
}

/// Fine cell of a grid coordinate, clamped into the grid. Mirror of `fine_cell`.
#[inline]
pub fn fine_cell(g: [f32; 3], bits: [u32; 3]) -> [u32; 3] {
    let cell = |a: usize| {
        let top = ((1u32 << bits[a]) - 1) as f32;
        // Truncating a value clamped to 0..=top is its floor (NaN clamps to NaN, then 0).
        #[allow(clippy::cast_possible_truncation, reason = "clamped to 0..2^24 first")]
        let c = g[a].clamp(0.0, top) as u32;
        c
    };
    // Written out (see `grid_coord`).
    [cell(0), cell(1), cell(2)]
}

/// Code of point `p`: the Morton code of its fine cell.
#[inline]
pub fn cell_key(p: [f32; 3], layout: &GridLayout) -> u32 {
    morton(fine_cell(grid_coord(p, layout), layout.bits), layout.bits, layout.order)
}

/// Code of every point, in input order. Mirror of `cell_keys`.
pub fn cell_keys(points: &[[f32; 3]], layout: &GridLayout) -> Vec<u32> {
    points.par_iter().map(|&p| cell_key(p, layout)).collect()
}

/// Directory entry p: the first sorted index whose code prefix is >= p.
/// Mirror of `build_directory`.
pub fn build_directory(codes: &[u32], layout: &GridLayout) -> Vec<u32> {
    let shift = layout.dir_shift();
    let entries = (1usize << layout.dir_bits) + 1;
    let n = u32::try_from(codes.len()).expect("point count fits u32");
    // One pass over the sorted codes: each prefix up to a code's is first reached there.
    let mut dir = filled(entries, n);
    let mut p = 0usize;
    for (i, &c) in (0u32..).zip(codes) {
        let prefix = (c >> shift) as usize;
        while p <= prefix && p < entries - 1 {
            dir[p] = i;
            p += 1;
        }
    }
    dir
}

/// Points sorted into cell order, with everything the search needs.
#[derive(Debug, Clone)]
pub struct SortedGrid {
    /// The grid.
    pub layout: GridLayout,
    /// Sorted coordinates.
    pub xs: Vec<f32>,
    /// Sorted coordinates.
    pub ys: Vec<f32>,
    /// Sorted coordinates.
    pub zs: Vec<f32>,
    /// Sorted codes.
    pub codes: Vec<u32>,
    /// Sorted position -> input index.
    pub perm: Vec<u32>,
    /// Cell directory.
    pub dir: Vec<u32>,
}

impl SortedGrid {
    /// Sorts `points` by cell code, ties by index (what the stable GPU radix sort gives).
    pub fn build(points: &[[f32; 3]], layout: GridLayout) -> Self {
        // (code, index) pairs straight from the points (the codes of `cell_keys`), so the
        // peak is the pairs and their two halves, not a codes array besides.
        // Every array here is fresh (a tiled run builds a grid per tile and pass): backed
        // by huge pages where the system allows, it costs a few hundred page faults, not
        // tens of thousands.
        const RUN: usize = 1 << 14;
        let n = points.len();
        let mut pairs = filled(n, 0u64);
        pairs
            .par_chunks_mut(RUN)
            .zip(points.par_chunks(RUN))
            .enumerate()
            .for_each(|(c, (keys, points))| {
                for (j, (key, &p)) in keys.iter_mut().zip(points).enumerate() {
                    let i = u32::try_from(c * RUN + j).expect("point count fits u32");
                    *key = (u64::from(cell_key(p, &layout)) << 32) | u64::from(i);
                }
            });
        super::radix::sort_by_code(&mut pairs, layout.total_bits());
        // The keys' halves and the sorted coordinates in one pass.
        let (mut codes, mut perm) = (filled(n, 0u32), filled(n, 0u32));
        let (mut xs, mut ys, mut zs) = (filled(n, 0f32), filled(n, 0f32), filled(n, 0f32));
        pairs
            .par_chunks(RUN)
            .zip(codes.par_chunks_mut(RUN))
            .zip(perm.par_chunks_mut(RUN))
            .zip(
                xs.par_chunks_mut(RUN)
                    .zip(ys.par_chunks_mut(RUN))
                    .zip(zs.par_chunks_mut(RUN)),
            )
            .for_each(|(((keys, codes), perm), ((xs, ys), zs))| {
                for (j, &key) in keys.iter().enumerate() {
                    #[allow(clippy::cast_possible_truncation, reason = "the halves of a key")]
                    let (code, i) = ((key >> 32) as u32, key as u32);
                    let p = points[i as usize];
                    (codes[j], perm[j], xs[j], ys[j], zs[j]) = (code, i, p[0], p[1], p[2]);
                }
            });
        drop(pairs);
        Self::of_sorted(layout, [xs, ys, zs], codes, perm)
    }

    /// The grid of the sorted arrays, its directory built.
    fn of_sorted(layout: GridLayout, [xs, ys, zs]: [Vec<f32>; 3], codes: Vec<u32>, perm: Vec<u32>) -> Self {
        let dir = build_directory(&codes, &layout);
        Self {
            layout,
            xs,
            ys,
            zs,
            codes,
            perm,
            dir,
        }
    }

    /// The grid [`Self::build`] makes of `points`, from the order (`perm`: sorted position
    /// -> index) of an earlier build of the same points: the keys and their sort skipped,
    /// every code computed and checked. `None` when `perm` is not that order (other
    /// points, a damaged file).
    pub fn with_order(points: &[[f32; 3]], layout: GridLayout, perm: Vec<u32>) -> Option<Self> {
        const RUN: usize = 1 << 14;
        let n = points.len();
        if perm.len() != n {
            return None;
        }
        let mut codes = filled(n, 0u32);
        let (mut xs, mut ys, mut zs) = (filled(n, 0f32), filled(n, 0f32), filled(n, 0f32));
        // Indices past the points count here (the gather reads a point's copy instead).
        let past = perm
            .par_chunks(RUN)
            .zip(
                xs.par_chunks_mut(RUN)
                    .zip(ys.par_chunks_mut(RUN))
                    .zip(zs.par_chunks_mut(RUN)),
            )
            .map(|(perm, ((xs, ys), zs))| {
                let mut past = 0usize;
                for (j, &i) in perm.iter().enumerate() {
                    let i = i as usize;
                    past += usize::from(i >= n);
                    let p = points[i.min(n - 1)];
                    (xs[j], ys[j], zs[j]) = (p[0], p[1], p[2]);
                }
                past
            })
            .sum::<usize>();
        if past > 0 {
            return None;
        }
        // The codes apart from the gather, in sorted order: a loop the compiler vectorises
        // (as `build`'s keys; computed on each gathered point, it takes several times as long).
        codes
            .par_chunks_mut(RUN)
            .zip(xs.par_chunks(RUN).zip(ys.par_chunks(RUN)).zip(zs.par_chunks(RUN)))
            .for_each(|(codes, ((xs, ys), zs))| {
                for (j, c) in codes.iter_mut().enumerate() {
                    *c = cell_key([xs[j], ys[j], zs[j]], &layout);
                }
            });
        // The sort's order: codes ascending, ties by ascending index. (No index can then
        // come twice: both copies would have its code, so they would be one tie.)
        let sorted = (1..n)
            .into_par_iter()
            .with_min_len(RUN)
            .all(|s| (codes[s - 1], perm[s - 1]) < (codes[s], perm[s]));
        if !sorted {
            return None;
        }
        Some(Self::of_sorted(layout, [xs, ys, zs], codes, perm))
    }

    /// The order alone (sorted position -> input index), the rest freed.
    pub fn into_order(self) -> Vec<u32> {
        self.perm
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.codes.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.codes.is_empty()
    }

    /// Sorted point `i`.
    #[inline]
    pub fn point(&self, i: usize) -> [f32; 3] {
        [self.xs[i], self.ys[i], self.zs[i]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A kept order gives the sorted grid again, bit for bit; an order that is not the
    /// points' is refused.
    #[test]
    fn a_kept_order_gives_the_built_grid_and_a_wrong_one_is_refused() {
        // Copies of points too, so that some codes tie.
        let mut points = crate::generate::box_points(30_000, 5, 0.2);
        points.extend_from_within(..500);
        let layout = GridLayout::new([0.0; 3], [1.0, 1.0, 0.2], points.len());
        let built = SortedGrid::build(&points, layout);
        let again = SortedGrid::with_order(&points, layout, built.perm.clone()).expect("the order");
        assert_eq!(
            (&again.codes, &again.perm, &again.dir),
            (&built.codes, &built.perm, &built.dir)
        );
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            (bits(&again.xs), bits(&again.ys), bits(&again.zs)),
            (bits(&built.xs), bits(&built.ys), bits(&built.zs))
        );
        let wrong = |change: &dyn Fn(&mut Vec<u32>)| {
            let mut perm = built.perm.clone();
            change(&mut perm);
            SortedGrid::with_order(&points, layout, perm).is_none()
        };
        let n = points.len();
        assert!(wrong(&|p| p.swap(0, n - 1)), "far entries swapped");
        // A tie (a point and its copy share a code) swapped: indices must ascend.
        let tie = (1..n).find(|&s| built.codes[s] == built.codes[s - 1]).expect("a tie");
        assert!(wrong(&|p| p.swap(tie - 1, tie)), "a tie swapped");
        assert!(wrong(&|p| p[tie] = p[tie - 1]), "an index twice");
        assert!(wrong(&|p| p[n - 1] = n as u32), "an index past the points");
        assert!(wrong(&|p| p.truncate(n - 1)), "one short");
        assert!(SortedGrid::with_order(&points[1..], layout, built.perm.clone()).is_none());
    }
}
