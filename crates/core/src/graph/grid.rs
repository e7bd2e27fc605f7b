//! [`GridLayout`]: the hierarchical grid both the GPU kernels and the CPU mirror search.
//!
//! The finest cells are cubes of side h0 laid from the bounding-box minimum, with a
//! power-of-two count per axis and at most 32 bits of Morton code in all (24 per axis, so
//! cell indices stay exact in f32). Level l merges 2^l fine cells per axis; the points of
//! any level-l cell are one contiguous run of the code-sorted points, so the search can
//! pick the level that suits the local density: dense clusters and sparse strips of one
//! scan are both served without tuning a cell size.

/// Most bits of the Morton code.
pub const MAX_TOTAL_BITS: u32 = 32;
/// Most bits per axis (f32 represents every cell index exactly).
pub const MAX_AXIS_BITS: u32 = 24;
/// Most bits of the directory (2^24 + 1 entries: 64 MiB).
pub const MAX_DIR_BITS: u32 = 24;

/// Grid geometry derived from the bounding box and the point count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridLayout {
    /// Lower corner of the grid (the bounding-box minimum).
    pub origin: [f32; 3],
    /// Side of a finest cell.
    pub h0: f32,
    /// 1 / h0 (kernels multiply, never divide).
    pub inv_h0: f32,
    /// Code bits per axis.
    pub bits: [u32; 3],
    /// Axes ordered by increasing bit count (ties by axis).
    pub order: [u32; 3],
    /// Directory bits: the directory has 2^dir_bits + 1 entries.
    pub dir_bits: u32,
    /// Distance allowance for f32 rounding in coverage tests.
    pub coverage_eps: f32,
}

impl GridLayout {
    /// Chooses the finest grid that fits 32 code bits over the box `lo..hi` of `n` points.
    pub fn new(lo: [f32; 3], hi: [f32; 3], n: usize) -> Self {
        let extent = [0, 1, 2].map(|a| (hi[a] - lo[a]).max(0.0));
        let e_max = extent.iter().copied().fold(0.0f32, f32::max);
        // A cell side must be a normal float whose inverse is finite: a box of subnormal
        // extent (all points within ~1e-38 of each other) is treated as a single point's box.
        let usable = |h: f32| h.is_normal() && (1.0 / h).is_finite();
        let (h0, bits) = if e_max > 0.0 && e_max.is_finite() && usable(e_max) {
            (0..=MAX_AXIS_BITS)
                .rev()
                .find_map(|b| {
                    // Slightly larger than e_max / 2^b so the largest point stays inside.
                    let h = e_max / (1u64 << b) as f32 * (1.0 + 1e-6);
                    let bits = extent.map(|e| axis_bits(e, h));
                    (usable(h) && bits.iter().sum::<u32>() <= MAX_TOTAL_BITS).then_some((h, bits))
                })
                .unwrap_or((e_max, [0; 3]))
        } else {
            (1.0, [0; 3])
        };
        let mut order = [0u32, 1, 2];
        order.sort_by_key(|&a| (bits[a as usize], a));
        let total: u32 = bits.iter().sum();
        let dir_bits = dir_bits(total, n);
        Self {
            origin: lo,
            h0,
            inv_h0: 1.0 / h0,
            bits,
            order,
            dir_bits,
            coverage_eps: e_max.max(h0) * 4e-6,
        }
    }

    /// The same grid for `n` of its points (a tile of the cloud): only the directory is
    /// sized anew, so every point keeps its code and the points their order.
    #[must_use]
    pub fn with_points(mut self, n: usize) -> Self {
        self.dir_bits = dir_bits(self.total_bits(), n);
        self
    }

    /// Total code bits.
    pub fn total_bits(&self) -> u32 {
        self.bits.iter().sum()
    }

    /// Code bits below the directory prefix.
    pub fn dir_shift(&self) -> u32 {
        self.total_bits() - self.dir_bits
    }

    /// The level whose single cell covers the whole grid.
    pub fn max_level(&self) -> u32 {
        self.bits.iter().copied().max().unwrap_or(0)
    }

    /// Finest level whose cells are at least `width` wide (capped at `max_level`).
    pub fn level_at_least(&self, width: f32) -> u32 {
        (0..self.max_level())
            .find(|&l| self.h0 * (1u64 << l) as f32 >= width)
            .unwrap_or(self.max_level())
    }
}

/// Directory bits for `n` points under `total` code bits: about one entry per two points
/// (2 bytes a point), so each prefix's run is a few points, found by a short binary search.
fn dir_bits(total: u32, n: usize) -> u32 {
    let n_bits = usize::BITS - n.max(1).leading_zeros();
    (n_bits.saturating_sub(1))
        .min(total)
        .min(MAX_DIR_BITS)
        .max(total.min(8))
}

/// Smallest b with 2^b * h > e (0 for a flat axis).
fn axis_bits(e: f32, h: f32) -> u32 {
    let cells = e / h;
    let mut b = 0;
    while b < 31 && ((1u64 << b) as f32) <= cells {
        b += 1;
    }
    b
}
