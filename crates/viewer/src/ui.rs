//! The panels: pipeline parameters, view and colour settings, file open/export, progress
//! and per-stage timings, the score histogram (egui_plot) with the top-M threshold, the
//! colour legend, the help window, and PNG saving.

use crate::app::ViewerApp;
use crate::colormap::ColorMap;
use crate::compute::{sample_size, Source};
use crate::render::ColorMode;
use crate::settings::{ViewMode, FILTERS, SAMPLERS};
use anyhow::Context as _;
use pcresample_core::sample::SamplerKind;
use std::path::Path;

/// The keyboard and mouse shortcuts, as the help window lists them.
pub const SHORTCUTS: [(&str, &str); 15] = [
    ("drag", "orbit"),
    ("shift + drag, right or middle drag", "pan"),
    ("scroll", "zoom"),
    ("double-click, F", "fit to view"),
    ("Y", "up axis: z / y"),
    ("arrow keys", "orbit"),
    ("1 2 3 4", "view: all, resampled, highlight, side by side"),
    (
        "C",
        "cycle colour: score, sampled, band, rgb (when the file has colour)",
    ),
    ("M", "colour map: turbo / viridis"),
    ("L", "log / linear score scale"),
    ("E", "eye-dome lighting on / off"),
    ("D", "level of detail on / off"),
    ("+ / -", "point size"),
    ("P", "save a PNG screenshot"),
    ("H, F1", "this help"),
];

/// The left panel.
pub(crate) fn side_panel(app: &mut ViewerApp, ui: &mut egui::Ui) {
    egui::Panel::left("controls").default_size(300.0).show(ui, |ui| {
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.heading("pcresample");
            ui.label(egui::RichText::new(format!("GPU: {}", app.adapter)).small());
            errors(app, ui);
            ui.separator();
            file_section(app, ui);
            ui.separator();
            pipeline_section(app, ui);
            ui.separator();
            progress_section(app, ui);
            ui.separator();
            view_section(app, ui);
            ui.separator();
            histogram(app, ui);
            ui.separator();
            if ui.button("Help (H)").clicked() {
                app.show_help = !app.show_help;
            }
        });
    });
}

fn errors(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let mut dismiss = None;
    for (k, e) in app.errors.iter().enumerate() {
        ui.horizontal_wrapped(|ui| {
            ui.colored_label(egui::Color32::from_rgb(255, 110, 90), format!("⚠ {e}"));
            if ui.small_button("dismiss").clicked() {
                dismiss = Some(k);
            }
        });
    }
    if let Some(k) = dismiss {
        app.errors.remove(k);
    }
}

fn file_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let name = app
        .scene
        .as_ref()
        .map_or("nothing loaded", |s| s.name.as_str())
        .to_owned();
    ui.label(format!("Cloud: {name}"));
    if let Some(s) = &app.scene {
        ui.label(format!("{} points, read in {:.2} s", s.cloud.len(), s.seconds));
    }
    ui.horizontal(|ui| {
        ui.add(
            egui::TextEdit::singleline(&mut app.open_path)
                .hint_text("file path (or drop a file)")
                .desired_width(180.0),
        );
        if ui.button("Open").clicked() && !app.open_path.trim().is_empty() {
            app.open(Source::File(app.open_path.trim().into()));
        }
    });
    ui.horizontal(|ui| {
        ui.add(
            egui::DragValue::new(&mut app.demo_points)
                .range(1000..=20_000_000)
                .speed(10_000)
                .prefix("demo N "),
        );
        if ui.button("Demo city").clicked() {
            app.open(Source::Demo(app.demo_points));
        }
    });
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut app.export_path).desired_width(180.0));
        if ui.button("Export PLY").clicked() {
            app.export();
        }
    });
    ui.horizontal(|ui| {
        ui.add(egui::TextEdit::singleline(&mut app.shot_path).desired_width(180.0));
        if ui.button("Save PNG").clicked() {
            app.screenshot();
        }
    });
}

fn pipeline_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let p = &mut app.pipeline;
    ui.label("Graph");
    ui.horizontal(|ui| {
        ui.radio_value(&mut p.knn, true, "kNN");
        ui.radio_value(&mut p.knn, false, "radius");
    });
    if p.knn {
        ui.horizontal(|ui| {
            ui.checkbox(&mut p.k_auto, "k auto")
                .on_hover_text("k from the cloud: 24 where curvature dominates, 30 where noise does");
            if !p.k_auto {
                ui.add(egui::Slider::new(&mut p.k, 1..=pcresample_core::graph::MAX_K).text("k"));
            }
        });
    } else {
        ui.add(
            egui::Slider::new(&mut p.radius, 0.001..=100.0)
                .logarithmic(true)
                .text("radius τ"),
        );
        ui.add(egui::Slider::new(&mut p.radius_cap, 1..=pcresample_core::graph::MAX_RADIUS_CAP).text("cap"));
    }
    ui.horizontal(|ui| {
        ui.checkbox(&mut p.sigma_auto, "σ auto");
        if !p.sigma_auto {
            ui.add(
                egui::Slider::new(&mut p.sigma, 0.001..=100.0)
                    .logarithmic(true)
                    .text("σ"),
            );
        }
    });
    egui::ComboBox::from_label("filter")
        .selected_text(FILTERS[p.filter].0)
        .show_ui(ui, |ui| {
            for (k, (name, _)) in FILTERS.iter().enumerate() {
                ui.selectable_value(&mut p.filter, k, *name);
            }
        });
    let before = p.sampler;
    egui::ComboBox::from_label("sampler")
        .selected_text(SAMPLERS[p.sampler].0)
        .show_ui(ui, |ui| {
            for (k, (name, _)) in SAMPLERS.iter().enumerate() {
                ui.selectable_value(&mut p.sampler, k, *name);
            }
        });
    if p.sampler != before {
        // Each sampler starts from its own floor (blue-noise: 0.5, stratified: 0.6).
        p.floor = SAMPLERS[p.sampler].1.map_or(0.0, SamplerKind::default_floor);
    }
    if SAMPLERS[p.sampler].1.is_none() {
        ui.add(egui::Slider::new(&mut p.bank_share, 0.0..=1.0).text("share of filter (rest: low-pass)"));
    }
    ui.add(
        egui::Slider::new(&mut p.ratio, 0.001..=0.5)
            .logarithmic(true)
            .custom_formatter(|v, _| format!("{:.1}%", v * 100.0))
            .text("ratio M/N"),
    );
    ui.add(egui::Slider::new(&mut p.floor, 0.0..=1.0).text("uniform floor"));
    ui.horizontal(|ui| {
        ui.add(egui::DragValue::new(&mut p.seed).prefix("seed "));
        if ui.small_button("new").clicked() {
            p.seed = p.seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
        }
    });
    if let Some(s) = &app.scene {
        ui.label(format!("M = {}", sample_size(s.cloud.len(), app.pipeline.ratio)));
    }
    weights_section(app, ui);
}

/// Attribute weights: how much colour and intensity contrasts count against geometry.
fn weights_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    let (has_rgb, has_intensity) = app.scene.as_ref().map_or((false, false), |s| {
        (s.signals.rgb.is_some(), s.signals.intensity.is_some())
    });
    let bank = SAMPLERS[app.pipeline.sampler].1.is_none();
    let w = &mut app.pipeline.weights;
    let why = if bank {
        "a filter bank scores geometry alone"
    } else {
        "the loaded cloud has no such attribute"
    };
    ui.add_enabled_ui(has_rgb && !bank, |ui| {
        ui.add(egui::Slider::new(&mut w.rgb, 0.0..=4.0).text("rgb weight"))
    })
    .response
    .on_hover_text("colour contrasts count in the score (0: geometry alone)")
    .on_disabled_hover_text(why);
    if has_intensity {
        ui.add_enabled_ui(!bank, |ui| {
            ui.add(egui::Slider::new(&mut w.intensity, 0.0..=4.0).text("intensity weight"))
        })
        .response
        .on_hover_text("intensity (divided by its maximum) counts in the score")
        .on_disabled_hover_text(why);
    }
}

fn progress_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    for (what, job) in [("load", &app.loading), ("recompute", &app.computing)] {
        if let Some(job) = job {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label(format!(
                    "{what}: {} ({:.1} s)",
                    job.stage,
                    job.started.elapsed().as_secs_f32()
                ));
            });
            if let Some(p) = &job.progress {
                let f = p.fraction();
                ui.add(egui::ProgressBar::new(f).show_percentage());
            }
        }
    }
    if let Some(c) = &app.computed {
        let total: f64 = c.stages.iter().map(|s| s.1).sum();
        egui::Grid::new("timings").num_columns(2).show(ui, |ui| {
            for (name, s) in &c.stages {
                ui.label(*name);
                ui.label(format!("{:.3} s", s));
                ui.end_row();
            }
            ui.label("total");
            ui.label(format!("{total:.3} s"));
            ui.end_row();
        });
        ui.label(format!(
            "graph {}, σ = {:.4}, {} points sampled",
            c.graph,
            c.sigma,
            c.sample.indices.len()
        ));
    }
    ui.label(format!(
        "frame {:.1} ms, {} points drawn per view",
        app.frame_ms, app.drawn
    ));
}

fn view_section(app: &mut ViewerApp, ui: &mut egui::Ui) {
    ui.horizontal_wrapped(|ui| {
        for (mode, name) in ViewMode::ALL {
            ui.selectable_value(&mut app.view, mode, name);
        }
    });
    ui.horizontal_wrapped(|ui| {
        let modes = [
            (ColorMode::Score, "score"),
            (ColorMode::Sampled, "sampled"),
            (ColorMode::Band, "band"),
            (ColorMode::Rgb, "rgb"),
        ];
        let has_rgb = app.scene.as_ref().is_some_and(|s| s.rgb.is_some());
        let rgb_name = app.scene.as_ref().map_or("rgb", |s| s.rgb_from);
        for (mode, name) in modes {
            let name = if mode == ColorMode::Rgb { rgb_name } else { name };
            let enabled = mode != ColorMode::Rgb || has_rgb;
            ui.add_enabled_ui(enabled, |ui| ui.selectable_value(&mut app.style.color_mode, mode, name))
                .response
                .on_disabled_hover_text(
                    "the loaded cloud has no colour or intensity (no red/green/blue, packed rgb or intensity field; the demo scene has none)",
                );
        }
    });
    ui.horizontal(|ui| {
        for (map, name) in ColorMap::ALL {
            ui.selectable_value(&mut app.map, map, name);
        }
        let (log, robust) = (app.log_scale, app.robust_range);
        ui.checkbox(&mut app.log_scale, "log");
        ui.checkbox(&mut app.robust_range, "1–99%");
        if (log, robust) != (app.log_scale, app.robust_range) {
            app.refresh_range();
        }
    });
    ui.add(egui::Slider::new(&mut app.style.point_size, 1.0..=16.0).text("point size"));
    ui.horizontal(|ui| {
        ui.checkbox(&mut app.style.round, "round");
        let mut edl = app.style.edl > 0.0;
        ui.checkbox(&mut edl, "eye-dome lighting");
        app.style.edl = if edl { app.style.edl.max(0.1) } else { 0.0 };
    });
    if app.style.edl > 0.0 {
        ui.add(egui::Slider::new(&mut app.style.edl, 0.1..=5.0).text("EDL strength"));
    }
    ui.horizontal(|ui| {
        ui.checkbox(&mut app.lod.enabled, "level of detail");
        ui.checkbox(&mut app.lod.adaptive, "adaptive");
    });
    if app.lod.enabled {
        ui.add(
            egui::Slider::new(&mut app.lod.budget, crate::lod::MIN_BUDGET..=crate::compute::LOD_MAX)
                .logarithmic(true)
                .text("moving budget"),
        );
    }
    ui.horizontal(|ui| {
        if ui.button("Fit to view (F)").clicked() {
            app.fit();
        }
        if ui.checkbox(&mut app.y_up, "y up (Y)").changed() {
            app.fit();
        }
    });
}

fn histogram(app: &ViewerApp, ui: &mut egui::Ui) {
    use egui_plot::{Bar, BarChart, Plot, VLine};
    if app.histogram.is_empty() {
        ui.label("score histogram: after the first recompute");
        return;
    }
    let x = |s: f64| if app.log_scale { s.max(1e-30).log10() } else { s };
    let n = app.histogram.len().max(1) as f64;
    let width = (x(f64::from(app.range.1)) - x(f64::from(app.range.0))) / n;
    let bars: Vec<Bar> = app
        .histogram
        .iter()
        .map(|&(c, k)| Bar::new(x(c), k as f64).width(width))
        .collect();
    ui.label(if app.log_scale { "scores (log10)" } else { "scores" });
    Plot::new("histogram")
        .height(130.0)
        .allow_scroll(false)
        .allow_drag(false)
        .show(ui, |plot| {
            plot.bar_chart(BarChart::new("points", bars).color(egui::Color32::from_rgb(90, 160, 230)));
            if let Some(t) = app.threshold {
                plot.vline(VLine::new("top-M threshold", x(f64::from(t))).color(egui::Color32::from_rgb(255, 120, 40)));
            }
        });
    if let Some(t) = app.threshold {
        ui.label(format!("orange: the M-th largest score, {t:.3e}"));
    }
}

/// The colour legend over the view's bottom-left corner.
pub(crate) fn legend(app: &ViewerApp, ui: &mut egui::Ui, rect: egui::Rect) {
    if app.computed.is_none() {
        return;
    }
    let swatches: &[([u8; 3], &str)] = match app.style.color_mode {
        ColorMode::Score | ColorMode::Rgb => &[],
        ColorMode::Sampled => &[([255, 115, 13], "in the sample"), ([140, 145, 158], "not sampled")],
        ColorMode::Band => &[
            ([230, 77, 26], "band 1 (the filter)"),
            ([38, 140, 242], "band 2 (low-pass)"),
            ([115, 115, 122], "no band"),
        ],
    };
    if !swatches.is_empty() {
        let font = egui::FontId::proportional(12.0);
        for (k, (c, name)) in swatches.iter().enumerate() {
            let at = rect.left_bottom() + egui::vec2(12.0, -20.0 - 18.0 * (swatches.len() - 1 - k) as f32);
            let sq = egui::Rect::from_min_size(at, egui::vec2(12.0, 12.0));
            ui.painter()
                .rect_filled(sq, 2.0, egui::Color32::from_rgb(c[0], c[1], c[2]));
            ui.painter().text(
                at + egui::vec2(18.0, 6.0),
                egui::Align2::LEFT_CENTER,
                *name,
                font.clone(),
                egui::Color32::WHITE,
            );
        }
        return;
    }
    if app.style.color_mode != ColorMode::Score {
        return;
    }
    let (w, h) = (200.0, 14.0);
    let at = rect.left_bottom() + egui::vec2(12.0, -40.0);
    let painter = ui.painter();
    let steps = 64;
    for i in 0..steps {
        let t = i as f32 / (steps - 1) as f32;
        let [r, g, b] = app.map.rgb8(t);
        let x0 = at.x + w * i as f32 / steps as f32;
        let cell = egui::Rect::from_min_size(egui::pos2(x0, at.y), egui::vec2(w / steps as f32 + 0.5, h));
        painter.rect_filled(cell, 0.0, egui::Color32::from_rgb(r, g, b));
    }
    let font = egui::FontId::proportional(12.0);
    let white = egui::Color32::WHITE;
    let (lo, hi) = app.range;
    painter.text(
        at + egui::vec2(0.0, h + 2.0),
        egui::Align2::LEFT_TOP,
        format!("{lo:.3e}"),
        font.clone(),
        white,
    );
    painter.text(
        at + egui::vec2(w, h + 2.0),
        egui::Align2::RIGHT_TOP,
        format!("{hi:.3e}"),
        font.clone(),
        white,
    );
    let scale = if app.log_scale { "log" } else { "linear" };
    painter.text(
        at + egui::vec2(0.0, -2.0),
        egui::Align2::LEFT_BOTTOM,
        format!("score ({scale})"),
        font,
        white,
    );
}

/// The help window.
pub(crate) fn help(app: &mut ViewerApp, ctx: &egui::Context) {
    let mut open = app.show_help;
    egui::Window::new("Help")
        .open(&mut open)
        .resizable(false)
        .show(ctx, |ui| {
            egui::Grid::new("keys").num_columns(2).striped(true).show(ui, |ui| {
                for (k, what) in SHORTCUTS {
                    ui.label(egui::RichText::new(k).monospace());
                    ui.label(what);
                    ui.end_row();
                }
            });
            ui.label("Drop a .ply, .pcd, .las/.laz or .f32 file on the window to open it.");
        });
    app.show_help = open;
}

/// Saves a frame as an RGB PNG (to a temporary file, then renamed).
pub fn save_png(path: &Path, image: &egui::ColorImage) -> anyhow::Result<()> {
    let [w, h] = image.size;
    let mut rgb = Vec::with_capacity(w * h * 3);
    for p in &image.pixels {
        rgb.extend_from_slice(&[p.r(), p.g(), p.b()]);
    }
    let tmp = path.with_extension("png.partial");
    let file = std::fs::File::create(&tmp).with_context(|| tmp.display().to_string())?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), u32::try_from(w)?, u32::try_from(h)?);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_compression(png::Compression::High);
    let mut writer = enc.write_header().with_context(|| path.display().to_string())?;
    writer
        .write_image_data(&rgb)
        .with_context(|| path.display().to_string())?;
    writer.finish().with_context(|| path.display().to_string())?;
    std::fs::rename(&tmp, path).with_context(|| path.display().to_string())?;
    Ok(())
}
