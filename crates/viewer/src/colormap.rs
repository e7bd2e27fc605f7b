//! Perceptual colour maps as 256-entry lookup tables, built on the CPU from key colours by
//! linear interpolation in sRGB. The same table feeds the point shader (a storage buffer),
//! the legend and the tests, so a colour the tests look for is exactly the one drawn.

/// Entries per table.
pub const LUT_SIZE: usize = 256;

/// Which colour map scores go through.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ColorMap {
    /// Turbo (rainbow-like, high contrast), from eleven key colours.
    #[default]
    Turbo,
    /// Viridis (perceptually uniform, colour-blind safe), from nine key colours.
    Viridis,
}

impl ColorMap {
    /// Every map with its name.
    pub const ALL: [(ColorMap, &'static str); 2] = [(ColorMap::Turbo, "turbo"), (ColorMap::Viridis, "viridis")];

    fn keys(self) -> &'static [u32] {
        match self {
            // Turbo sampled at 0, 0.1, ..., 1 (dark blue to dark red).
            ColorMap::Turbo => &[
                0x30123b, 0x4145ab, 0x4675ed, 0x39a2fc, 0x1bcfd4, 0x24eca6, 0x61fc6c, 0xa4fc3b, 0xeecf3a, 0xfe922a,
                0x7a0403,
            ],
            // Viridis sampled at 0, 0.125, ..., 1 (dark purple to yellow).
            ColorMap::Viridis => &[
                0x440154, 0x472d7b, 0x3b528b, 0x2c728e, 0x21918c, 0x28ae80, 0x5ec962, 0xaddc30, 0xfde725,
            ],
        }
    }

    /// The 256 colours, sRGB in 0..=1.
    pub fn lut(self) -> Vec<[f32; 4]> {
        let keys = self.keys();
        let rgb = |c: u32| {
            [
                f32::from(((c >> 16) & 0xff) as u8) / 255.0,
                f32::from(((c >> 8) & 0xff) as u8) / 255.0,
                f32::from((c & 0xff) as u8) / 255.0,
            ]
        };
        let segments = (keys.len() - 1) as f32;
        (0..LUT_SIZE)
            .map(|i| {
                let t = i as f32 / (LUT_SIZE - 1) as f32 * segments;
                #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss, reason = "0..=segments")]
                let k = (t.floor() as usize).min(keys.len() - 2);
                let f = t - k as f32;
                let (a, b) = (rgb(keys[k]), rgb(keys[k + 1]));
                [
                    a[0] + (b[0] - a[0]) * f,
                    a[1] + (b[1] - a[1]) * f,
                    a[2] + (b[2] - a[2]) * f,
                    1.0,
                ]
            })
            .collect()
    }

    /// The colour at `t` in 0..=1 (nearest table entry), as 8-bit sRGB.
    pub fn rgb8(self, t: f32) -> [u8; 3] {
        let lut = self.lut();
        let c = lut[lut_index(t)];
        [to_u8(c[0]), to_u8(c[1]), to_u8(c[2])]
    }
}

/// The table entry the shader picks for `t` (clamped to 0..=1).
pub fn lut_index(t: f32) -> usize {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "0..=255 by the clamp"
    )]
    let i = (t * (LUT_SIZE - 1) as f32 + 0.5) as usize;
    i.min(LUT_SIZE - 1)
}

/// A 0..=1 channel to 8 bits.
pub fn to_u8(c: f32) -> u8 {
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "0..=255 by the clamp"
    )]
    let v = (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_start_and_end_at_their_key_colours() {
        assert_eq!(ColorMap::Turbo.rgb8(0.0), [0x30, 0x12, 0x3b]);
        assert_eq!(ColorMap::Turbo.rgb8(1.0), [0x7a, 0x04, 0x03]);
        assert_eq!(ColorMap::Viridis.rgb8(0.0), [0x44, 0x01, 0x54]);
        assert_eq!(ColorMap::Viridis.rgb8(1.0), [0xfd, 0xe7, 0x25]);
        assert_eq!(ColorMap::Viridis.lut().len(), LUT_SIZE);
    }

    #[test]
    fn viridis_brightens_monotonically() {
        let lut = ColorMap::Viridis.lut();
        let luma = |c: &[f32; 4]| 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2];
        assert!(lut.windows(2).all(|w| luma(&w[1]) >= luma(&w[0]) - 1e-6));
    }

    #[test]
    fn index_clamps_and_rounds() {
        assert_eq!(lut_index(-1.0), 0);
        assert_eq!(lut_index(f32::NAN), 0);
        assert_eq!(lut_index(2.0), 255);
        assert_eq!(lut_index(0.5), 128);
    }
}
