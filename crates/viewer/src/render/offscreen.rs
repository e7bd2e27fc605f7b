//! Headless rendering: the point pass and the composite into a texture, copied to a
//! mappable buffer and read back as RGBA8 rows. No window, no egui: what the tests and any
//! batch rendering use.

use super::{CloudBuffers, PointRenderer, Style, Target, ViewDraw, COLOR_FORMAT};

/// An RGBA8 image, rows top to bottom.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// 4 bytes per pixel.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }
}

/// Renders `views` of `cloud` at `size` and reads the result back. The renderer must have
/// been built for [`COLOR_FORMAT`].
pub fn render_image(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    renderer: &PointRenderer,
    target: &Target,
    cloud: &CloudBuffers,
    views: &[ViewDraw],
    style: &Style,
) -> anyhow::Result<Image> {
    anyhow::ensure!(
        renderer.output_format() == COLOR_FORMAT,
        "offscreen rendering needs a renderer built for {COLOR_FORMAT:?}, not {:?}",
        renderer.output_format()
    );
    let [w, h] = target.size;
    let out = device.create_texture(&wgpu::TextureDescriptor {
        label: Some("offscreen.out"),
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: COLOR_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    });
    let out_view = out.create_view(&Default::default());
    let row = (w * 4).div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let staging = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("offscreen.staging"),
        size: u64::from(row) * u64::from(h),
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("offscreen"),
    });
    let frame = super::Frame {
        views,
        style,
        origin: [0.0, 0.0],
    };
    renderer.draw_points(queue, &mut encoder, target, cloud, &frame);
    composite_into(&mut encoder, renderer, target, &out_view);
    encoder.copy_texture_to_buffer(
        out.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &staging,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(row),
                rows_per_image: Some(h),
            },
        },
        wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
    );
    queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.slice(..).map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device.poll(wgpu::PollType::wait_indefinitely())?;
    rx.recv()??;
    let mut rgba = Vec::with_capacity((w * h * 4) as usize);
    {
        let view = staging
            .slice(..)
            .get_mapped_range()
            .map_err(|e| anyhow::anyhow!("reading the frame back: {e:?}"))?;
        for y in 0..h as usize {
            let at = y * row as usize;
            rgba.extend_from_slice(&view[at..at + (w * 4) as usize]);
        }
    }
    staging.unmap();
    Ok(Image {
        width: w,
        height: h,
        rgba,
    })
}

/// Records the composite pass of `target` into `view` (cleared to black first): what the
/// egui callback's paint does, here for a plain texture.
pub fn composite_into(
    encoder: &mut wgpu::CommandEncoder,
    renderer: &PointRenderer,
    target: &Target,
    view: &wgpu::TextureView,
) {
    let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("offscreen.composite"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
    renderer.composite(&mut pass, target);
}
