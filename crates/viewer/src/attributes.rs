//! The loaded file's attributes in the viewer: its colour packed for the renderer (RGBA8,
//! what `points.wgsl` unpacks) and the export of the resampled cloud through core's PLY
//! writer, which keeps every input attribute of the chosen points byte for byte and adds
//! the sample's columns (score, weight, multiplicity, index, and band for a filter bank).

use crate::compute::{Computed, LoadedCloud};
use pcresample_core::io::{ply_write, Table};
use std::path::Path;

/// Packs three channels in [0, 1] as RGBA8 (red in the low byte, opaque), one per point.
pub fn pack_rgb(channels: &[Vec<f32>; 3]) -> Vec<u32> {
    let [r, g, b] = channels;
    let byte = |v: f32| -> u32 {
        #[allow(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "clamped to 0..=255"
        )]
        let q = (v.clamp(0.0, 1.0) * 255.0).round() as u32;
        q
    };
    r.iter()
        .zip(g)
        .zip(b)
        .map(|((&r, &g), &b)| byte(r) | (byte(g) << 8) | (byte(b) << 16) | (0xff << 24))
        .collect()
}

/// The table's colour packed for the renderer, when it has one.
pub fn table_rgb(table: &Table) -> Option<Vec<u32>> {
    table.rgb().map(|c| pack_rgb(&c))
}

/// Writes the resampled cloud to `path` (binary PLY, via a temporary file and a rename):
/// the input's coordinates and attributes of the chosen points, then the sample's columns.
pub fn export(path: &Path, scene: &LoadedCloud, c: &Computed) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("export: no file name given".to_owned());
    }
    let mut extra = ply_write::sample_columns(&c.sample, &c.scores);
    if let Some(bands) = &c.bands {
        extra.push(ply_write::u8_column("band", bands));
    }
    ply_write::write(path, &scene.table, &c.sample.indices, &extra).map_err(|e| format!("export: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_red_in_the_low_byte_and_clamps() {
        let c = [vec![1.0, 0.0, 2.0], vec![0.0, 0.5, -1.0], vec![0.0, 1.0, 0.0]];
        assert_eq!(pack_rgb(&c), vec![0xff00_00ff, 0xffff_8000, 0xff00_00ff]);
    }
}
