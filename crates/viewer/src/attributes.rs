//! The loaded file's attributes in the viewer: its colour (or, without one, its intensity as
//! grey) packed for the renderer (RGBA8, what `points.wgsl` unpacks), its colour and intensity as filter signals with the side
//! panel's weights (scored on the viewer's engine, GPU or CPU, as the CLI's `--attributes`
//! does), and the export of the resampled cloud through core's PLY writer, which keeps
//! every input attribute of the chosen points byte for byte and adds the sample's columns
//! (score, weight, multiplicity, index, and band for a filter bank).

use crate::compute::{Computed, LoadedCloud};
use pcresample_core::filter::{Attribute, Signals};
use pcresample_core::io::{ply_write, Table};
use std::path::Path;

/// The attribute signals a file offers the filter.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AttrSignals {
    /// Colour, three channels in [0, 1].
    pub rgb: Option<[Vec<f32>; 3]>,
    /// Intensity divided by its largest magnitude (so one weight range suits every file).
    pub intensity: Option<Vec<f32>>,
}

impl AttrSignals {
    /// The signals of `table`: its colour and its `intensity` column.
    pub fn of(table: &Table) -> Self {
        let intensity = table.column("intensity").map(|c| {
            let v = c.to_f32();
            let max = v.iter().fold(0.0f32, |m, x| m.max(x.abs()));
            if max > 0.0 && max.is_finite() {
                v.into_iter().map(|x| x / max).collect()
            } else {
                v
            }
        });
        Self {
            rgb: table.rgb(),
            intensity,
        }
    }

    /// The signals with the weights (an absent attribute or a zero weight adds nothing).
    pub fn with(&self, w: Weights) -> Signals<'_> {
        let mut attributes = Vec::new();
        if let Some(rgb) = self.rgb.as_ref().filter(|_| w.rgb != 0.0) {
            attributes.extend(rgb.iter().map(|values| Attribute { values, weight: w.rgb }));
        }
        if let Some(values) = self.intensity.as_ref().filter(|_| w.intensity != 0.0) {
            attributes.push(Attribute {
                values,
                weight: w.intensity,
            });
        }
        Signals { attributes, c: None }
    }
}

/// The side panel's attribute weights.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Weights {
    /// Weight of each colour channel.
    pub rgb: f32,
    /// Weight of the normalised intensity.
    pub intensity: f32,
}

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

/// The table's colour packed for the renderer and what it shows: `"rgb"` (the file's
/// colour) or, for a file with intensity but no colour, `"intensity"` as grey (stretched
/// from its 1st to its 99th percentile).
pub fn table_rgb(table: &Table) -> Option<(Vec<u32>, &'static str)> {
    if let Some(c) = table.rgb() {
        return Some((pack_rgb(&c), "rgb"));
    }
    let v = table.column("intensity")?.to_f32();
    let mut sorted: Vec<f32> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if sorted.is_empty() {
        return None;
    }
    sorted.sort_unstable_by(f32::total_cmp);
    let at = |q: usize| sorted[(sorted.len() - 1) * q / 100];
    let (lo, hi) = (at(1), at(99));
    let span = if hi > lo { hi - lo } else { 1.0 };
    let grey: Vec<f32> = v.iter().map(|x| (x - lo) / span).collect();
    Some((pack_rgb(&[grey.clone(), grey.clone(), grey]), "intensity"))
}

/// Writes the resampled cloud to `path` (binary PLY, via a temporary file and a rename):
/// the input's coordinates and attributes of the chosen points, then the sample's columns.
pub fn export(path: &Path, scene: &LoadedCloud, c: &Computed) -> Result<(), String> {
    if path.as_os_str().is_empty() {
        return Err("export: no file name given".to_owned());
    }
    let mut extra = c.sample.columns(&c.scores);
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

    #[test]
    fn intensity_without_colour_is_drawn_as_stretched_grey() {
        use pcresample_core::io::{Column, Format, ScalarType};
        let mut col = Column::with_capacity("intensity", ScalarType::U16, 101);
        for i in 0..=100u16 {
            col.data.extend_from_slice(&(i * 10).to_le_bytes());
        }
        let table = Table {
            xyz: vec![[0.0; 3]; 101],
            columns: vec![col],
            format: Format::Las,
            skipped: 0,
        };
        let (rgb, from) = table_rgb(&table).expect("intensity gives grey");
        assert_eq!(from, "intensity");
        assert_eq!(rgb[0], 0xff00_0000, "below the 1st percentile: black");
        assert_eq!(rgb[100], 0xffff_ffff, "above the 99th: white");
        assert_eq!(rgb[50] & 0xff, (rgb[50] >> 8) & 0xff, "grey");
        let none = Table {
            columns: Vec::new(),
            ..table
        };
        assert!(table_rgb(&none).is_none());
    }
}
