//! The counter-based generator, mirrored from common.wgsl: PCG hash (Jarzynski and Olano,
//! JCGT 2020) keyed by the seed and a stream number, so GPU and CPU draw identical randoms.
//! The samplers and the filters' random probes both draw from it.

/// PCG hash. Mirror of `pcg_hash`.
pub fn pcg_hash(v: u32) -> u32 {
    let state = v.wrapping_mul(747_796_405).wrapping_add(2_891_336_453);
    let word = ((state >> ((state >> 28) + 4)) ^ state).wrapping_mul(277_803_737);
    (word >> 22) ^ word
}

/// Generator key of `stream` for `seed` (computed on the host for every dispatch).
pub fn stream_key(seed: u64, stream: u32) -> (u32, u32) {
    #[allow(clippy::cast_possible_truncation, reason = "splitting the seed into words")]
    let (lo, hi) = (seed as u32, (seed >> 32) as u32);
    let k0 = pcg_hash(lo ^ pcg_hash(stream.wrapping_add(0x9e37_79b9)));
    let k1 = pcg_hash(hi ^ pcg_hash(k0 ^ stream));
    (k0, k1)
}

/// 32 random bits for counter i. Mirror of `random_u32`.
pub fn random_u32(key: (u32, u32), i: u32) -> u32 {
    pcg_hash(pcg_hash(i ^ key.0) ^ key.1)
}

/// Uniform in (0, 1), an odd multiple of 2^-24. Mirror of `unit_open`.
pub fn unit_open(bits: u32) -> f32 {
    #[allow(clippy::cast_precision_loss, reason = "24-bit integer, exact in f32")]
    let v = (((bits >> 9) << 1) | 1) as f32;
    v * 5.960_464_5e-8
}
