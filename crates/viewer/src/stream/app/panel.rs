//! The streaming app's side panel: the file, what is resident, drawn and loading, the
//! settings, and the picked point's attributes.

use super::StreamApp;
use crate::render::ColorMode;

impl StreamApp {
    pub(super) fn panel(&mut self, ui: &mut egui::Ui) {
        ui.heading("COPC stream");
        let name = self
            .file
            .path()
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        ui.label(name);
        let levels = self.tree.nodes.iter().map(|n| n.node.level).max().unwrap_or(0) + 1;
        ui.label(format!(
            "{} points in {} nodes, {levels} levels",
            fmt(self.file.points()),
            self.tree.nodes.len()
        ));
        ui.separator();
        ui.label(format!(
            "resident: {} nodes, {} points",
            self.pool.resident_nodes(),
            fmt(self.pool.resident_points())
        ));
        ui.label(format!("drawn: {} nodes, {} points", self.drawn.0, fmt(self.drawn.1)));
        ui.label(format!("loading: {} nodes", self.loader.pending()));
        ui.label(format!(
            "GPU budget: {} points ({} slots)",
            fmt(self.budget),
            self.pool.slots()
        ));
        ui.label(format!(
            "frame: {:.1} ms; while moving at most {} points",
            self.frame_ms,
            fmt(self.moving_budget.points)
        ));
        ui.separator();
        ui.add(
            egui::Slider::new(&mut self.error_px, 0.25..=16.0)
                .logarithmic(true)
                .text("error px"),
        );
        ui.add(egui::Slider::new(&mut self.style.point_size, 1.0..=8.0).text("point size"));
        ui.add(egui::Slider::new(&mut self.style.edl, 0.0..=3.0).text("EDL"));
        ui.horizontal(|ui| {
            ui.radio_value(&mut self.style.color_mode, ColorMode::Score, "score");
            ui.radio_value(&mut self.style.color_mode, ColorMode::Rgb, "rgb");
        });
        ui.checkbox(&mut self.orbit, "orbit");
        ui.separator();
        match self
            .picked
            .and_then(|(n, row)| self.resident.get(&n).map(|l| (n, l, row)))
        {
            Some((n, l, k)) => {
                let node = &self.tree.nodes[n].node;
                let row = l.rows[k] as usize;
                ui.label(format!("picked: node {}-{:?}, point {row}", node.level, node.xyz));
                let p = l.table.xyz[row];
                ui.monospace(format!("x {:.3}\ny {:.3}\nz {:.3}", p[0], p[1], p[2]));
                for c in &l.table.columns {
                    ui.monospace(format!("{} {}", c.name, c.get(row)));
                }
            }
            None => {
                ui.label("click a point to see its attributes and score");
            }
        }
        for e in self.errors.iter().rev().take(3) {
            ui.colored_label(egui::Color32::LIGHT_RED, e);
        }
    }
}

/// `n` with thousands separators.
pub(super) fn fmt(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (k, c) in s.chars().enumerate() {
        if k > 0 && (s.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
