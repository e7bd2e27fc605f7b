//! The elimination's radius queries: the remaining points near a pool point, bucket by
//! bucket, eight at a time where the CPU has AVX2.

use super::{Buckets, BUCKET};

impl Buckets {
    /// Calls `each(slot, squared distance)` for every remaining point within `radius2` of
    /// the point at `from` (itself included; nothing once `from` was removed), in bucket
    /// order; distances in f32, widened. `bound(r)` (a squared distance) narrows the search
    /// in a bucket whose points' radii are at most r: it is no smaller than the squared
    /// distance at which any of them still counts, as the caller decides, and never more
    /// than [`Buckets::set_radii`]'s `reach` allows. Only the buckets of `from`'s list are
    /// scanned, in the order a walk down the tree meets them.
    pub(in super::super) fn within(
        &self,
        from: usize,
        radius2: f64,
        bound: impl Fn(f32) -> f32,
        each: &mut impl FnMut(usize, f64),
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: the CPU has AVX2 (checked when the buckets were built).
            unsafe { self.within_avx2(from, radius2, bound, each) };
            return;
        }
        self.within_plain(from, radius2, bound, each);
    }

    /// [`Buckets::within`] one point at a time, where AVX2 is missing (and the tests'
    /// reference).
    pub(super) fn within_plain(
        &self,
        from: usize,
        radius2: f64,
        bound: impl Fn(f32) -> f32,
        each: &mut impl FnMut(usize, f64),
    ) {
        self.scan(from, radius2, bound, |j, q, near| self.bucket_plain(j, q, near, each));
    }

    /// One bucket's remaining points (positions `j`) within `near` of `q`, one at a time.
    #[inline(always)]
    fn bucket_plain(&self, j: std::ops::Range<usize>, q: [f32; 3], near: f32, each: &mut impl FnMut(usize, f64)) {
        let [x, y, z] = &self.live;
        for j in j {
            let (dx, dy, dz) = (x[j] - q[0], y[j] - q[1], z[j] - q[2]);
            let d2 = dx * dx + dy * dy + dz * dz;
            if d2 <= near {
                each(self.live_slot[j] as usize, f64::from(d2));
            }
        }
    }

    /// [`Buckets::within`] eight points at a time: a bucket's squared distances and their
    /// tests in AVX2 registers, then `each` for the points that pass, in order. The same
    /// operations in the same order as [`Buckets::within_plain`] (no fused multiply-adds),
    /// so the same bits, with a branch a bucket half instead of one a point (the 4M job's
    /// blocks' pass took 0.75-0.92 times as long, the 16M job's 0.72-0.84).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn within_avx2(&self, from: usize, radius2: f64, bound: impl Fn(f32) -> f32, each: &mut impl FnMut(usize, f64)) {
        use std::arch::x86_64::{
            _mm256_add_ps, _mm256_cmp_ps, _mm256_loadu_ps, _mm256_movemask_ps, _mm256_mul_ps, _mm256_set1_ps,
            _mm256_storeu_ps, _mm256_sub_ps, _CMP_LE_OQ,
        };
        let [x, y, z] = &self.live;
        self.scan(from, radius2, bound, |j, q, near| {
            let (start, len) = (j.start, j.len());
            // A bucket holds at most BUCKET points; the loads read BUCKET from its start,
            // which the arrays' last buckets may not have: those go one at a time.
            debug_assert!(len <= BUCKET);
            if start + BUCKET > x.len() {
                self.bucket_plain(j, q, near, each);
                return;
            }
            let (qx, qy, qz) = (_mm256_set1_ps(q[0]), _mm256_set1_ps(q[1]), _mm256_set1_ps(q[2]));
            let limit = _mm256_set1_ps(near);
            let mut d2 = [0f32; BUCKET];
            let mut pass = 0u32;
            for half in 0..len.div_ceil(8) {
                let at = start + 8 * half;
                // SAFETY: at + 8 <= start + BUCKET <= the arrays' length (checked above).
                let (px, py, pz) = unsafe {
                    (
                        _mm256_loadu_ps(x.as_ptr().add(at)),
                        _mm256_loadu_ps(y.as_ptr().add(at)),
                        _mm256_loadu_ps(z.as_ptr().add(at)),
                    )
                };
                let (dx, dy, dz) = (_mm256_sub_ps(px, qx), _mm256_sub_ps(py, qy), _mm256_sub_ps(pz, qz));
                let v = _mm256_add_ps(
                    _mm256_add_ps(_mm256_mul_ps(dx, dx), _mm256_mul_ps(dy, dy)),
                    _mm256_mul_ps(dz, dz),
                );
                #[allow(clippy::cast_sign_loss, reason = "the mask's 8 bits")]
                let bits = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(v, limit)) as u32;
                pass |= bits << (8 * half);
                // SAFETY: 8 * half + 8 <= BUCKET.
                unsafe { _mm256_storeu_ps(d2.as_mut_ptr().add(8 * half), v) };
            }
            // Only the bucket's remaining points (the lanes past them hold others).
            pass &= (1u32 << len) - 1;
            while pass != 0 {
                let t = pass.trailing_zeros() as usize;
                each(self.live_slot[start + t] as usize, f64::from(d2[t]));
                pass &= pass - 1;
            }
        });
    }

    /// The buckets of `from`'s list whose boxes lie within reach, in order: `bucket(the
    /// positions of its remaining points, from's point, the squared distance they must be
    /// within)`.
    #[inline(always)]
    fn scan(
        &self,
        from: usize,
        radius2: f64,
        bound: impl Fn(f32) -> f32,
        mut bucket: impl FnMut(std::ops::Range<usize>, [f32; 3], f32),
    ) {
        #[allow(clippy::cast_possible_truncation, reason = "compared in f32, as the distances")]
        let r2 = radius2 as f32;
        let Some(q) = self.point(from) else {
            return;
        };
        let b = self.bucket_of[from] as usize;
        for &at in &self.near[self.near_offsets[b] as usize..self.near_offsets[b + 1] as usize] {
            let node = &self.nodes[at as usize];
            let near = r2.min(bound(node.max_radius));
            if node.gap(q) > near {
                continue;
            }
            bucket(node.start as usize..node.live_end as usize, q, near);
        }
    }
}
