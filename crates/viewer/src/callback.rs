//! The renderer inside egui: a paint callback whose `prepare` records the point pass into
//! the renderer's own target and whose `paint` composites that target into egui's render
//! pass. The GPU state (renderer, target, cloud buffers) lives in egui-wgpu's callback
//! resources; a callback carries only per-frame values.

use crate::colormap::ColorMap;
use crate::render::{CloudBuffers, Frame, PointRenderer, Style, Target, ViewDraw};
use eframe::egui_wgpu::{self, CallbackResources, CallbackTrait, ScreenDescriptor};

/// What the viewer keeps on the GPU.
pub struct GpuState {
    /// Pipelines and uniforms.
    pub renderer: PointRenderer,
    /// The point pass's target (rebuilt when the view's size changes).
    pub target: Option<Target>,
    /// The current cloud.
    pub cloud: Option<CloudBuffers>,
}

/// One frame of the point view.
pub struct PointsCallback {
    /// The views (one, or two side by side), in target pixels.
    pub views: Vec<ViewDraw>,
    /// Point size, colours, lighting.
    pub style: Style,
    /// Colour map.
    pub map: ColorMap,
    /// Size of the view in pixels.
    pub size_px: [u32; 2],
    /// Its top-left corner in the window, pixels.
    pub origin_px: [f32; 2],
}

impl PointsCallback {
    /// This frame's views, style and composite origin.
    fn frame(&self) -> Frame<'_> {
        Frame {
            views: &self.views,
            style: &self.style,
            origin: self.origin_px,
        }
    }
}

impl CallbackTrait for PointsCallback {
    fn prepare(
        &self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        _screen: &ScreenDescriptor,
        encoder: &mut wgpu::CommandEncoder,
        resources: &mut CallbackResources,
    ) -> Vec<wgpu::CommandBuffer> {
        let Some(state) = resources.get_mut::<GpuState>() else {
            return Vec::new();
        };
        state.renderer.set_color_map(queue, self.map);
        if state.target.as_ref().map(|t| t.size) != Some(self.size_px) {
            state.target = Some(state.renderer.target(device, self.size_px));
        }
        if let (Some(target), Some(cloud)) = (&state.target, &state.cloud) {
            state.renderer.draw_points(queue, encoder, target, cloud, &self.frame());
        }
        Vec::new()
    }

    fn paint(
        &self,
        _info: egui::PaintCallbackInfo,
        pass: &mut wgpu::RenderPass<'static>,
        resources: &CallbackResources,
    ) {
        if let Some(state) = resources.get::<GpuState>() {
            if let (Some(target), Some(_)) = (&state.target, &state.cloud) {
                state.renderer.composite(pass, target);
            }
        }
    }
}

/// Installs the GPU state in eframe's renderer (call once at start).
pub fn install(rs: &egui_wgpu::RenderState) {
    let renderer = PointRenderer::new(&rs.device, rs.target_format);
    rs.renderer.write().callback_resources.insert(GpuState {
        renderer,
        target: None,
        cloud: None,
    });
}
