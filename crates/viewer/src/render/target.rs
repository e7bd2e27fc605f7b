//! The point pass's own colour and depth textures, sampled by the composite pass; rebuilt
//! only when the size changes.

use super::{COLOR_FORMAT, DEPTH_FORMAT};

/// Colour + depth of one size, and the composite's and the eye-dome pass's bind groups.
pub struct Target {
    /// Width, height in pixels.
    pub size: [u32; 2],
    pub(crate) color_view: wgpu::TextureView,
    pub(crate) depth_view: wgpu::TextureView,
    pub(crate) composite_group: wgpu::BindGroup,
    pub(crate) edl_group: wgpu::BindGroup,
}

impl Target {
    pub(crate) fn new(
        device: &wgpu::Device,
        size: [u32; 2],
        [layout, edl_layout]: [&wgpu::BindGroupLayout; 2],
        uniform: &wgpu::Buffer,
    ) -> Self {
        let size = [size[0].max(1), size[1].max(1)];
        let texture = |label, format| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: size[0],
                    height: size[1],
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
                view_formats: &[],
            })
        };
        let color_view = texture("points.color", COLOR_FORMAT).create_view(&Default::default());
        let depth_view = texture("points.depth", DEPTH_FORMAT).create_view(&Default::default());
        let composite_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("composite"),
            layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&color_view),
                },
            ],
        });
        let edl_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("edl"),
            layout: edl_layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::TextureView(&depth_view),
                },
            ],
        });
        Self {
            size,
            color_view,
            depth_view,
            composite_group,
            edl_group,
        }
    }
}
