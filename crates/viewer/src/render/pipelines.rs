//! The renderer's pipelines, bind group layouts and uniform buffers, built once
//! (`PointRenderer::new`): the point pass (points.wgsl), the eye-dome pass and the
//! composite (composite.wgsl).

use super::uniforms::{CompositeUniform, ViewUniform};
use super::{PointRenderer, COLOR_FORMAT, DEPTH_FORMAT, MAX_VIEWS, VIEW_STRIDE};
use crate::colormap::ColorMap;

fn storage_entry(binding: u32, vis: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn uniform_entry(binding: u32, vis: wgpu::ShaderStages, dynamic: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: vis,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: dynamic,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The bind group layouts of the three passes.
struct Layouts {
    view: wgpu::BindGroupLayout,
    cloud: wgpu::BindGroupLayout,
    order: wgpu::BindGroupLayout,
    composite: wgpu::BindGroupLayout,
    edl: wgpu::BindGroupLayout,
}

fn layouts(device: &wgpu::Device) -> Layouts {
    use wgpu::ShaderStages as S;
    let vf = S::VERTEX | S::FRAGMENT;
    let view_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("points.view"),
        entries: &[uniform_entry(0, vf, true), storage_entry(1, S::VERTEX)],
    });
    let cloud_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("points.cloud"),
        entries: &(0..4).map(|b| storage_entry(b, S::VERTEX)).collect::<Vec<_>>(),
    });
    let order_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("points.order"),
        entries: &[storage_entry(0, S::VERTEX)],
    });
    let tex = |binding, sample_type| wgpu::BindGroupLayoutEntry {
        binding,
        visibility: S::FRAGMENT,
        ty: wgpu::BindingType::Texture {
            sample_type,
            view_dimension: wgpu::TextureViewDimension::D2,
            multisampled: false,
        },
        count: None,
    };
    let composite_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("composite"),
        entries: &[
            uniform_entry(0, S::FRAGMENT, false),
            tex(1, wgpu::TextureSampleType::Float { filterable: false }),
        ],
    });
    let edl_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("edl"),
        entries: &[
            uniform_entry(0, S::FRAGMENT, false),
            tex(2, wgpu::TextureSampleType::Depth),
        ],
    });
    Layouts {
        view: view_layout,
        cloud: cloud_layout,
        order: order_layout,
        composite: composite_layout,
        edl: edl_layout,
    }
}

/// The point pass: one sprite per point into the colour and depth targets.
fn points_pipeline(device: &wgpu::Device, l: &Layouts, points_module: &wgpu::ShaderModule) -> wgpu::RenderPipeline {
    let (view_layout, cloud_layout, order_layout) = (&l.view, &l.cloud, &l.order);
    let points_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("points"),
        bind_group_layouts: &[Some(view_layout), Some(cloud_layout), Some(order_layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("points"),
        layout: Some(&points_pl),
        vertex: wgpu::VertexState {
            module: points_module,
            entry_point: Some("vs_main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: points_module,
            entry_point: Some("fs_main"),
            compilation_options: Default::default(),
            targets: &[Some(COLOR_FORMAT.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The composite: the colour target onto the output, in `output_format`.
fn composite_pipeline(
    device: &wgpu::Device,
    composite_layout: &wgpu::BindGroupLayout,
    composite_module: &wgpu::ShaderModule,
    output_format: wgpu::TextureFormat,
) -> wgpu::RenderPipeline {
    let composite_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("composite"),
        bind_group_layouts: &[Some(composite_layout)],
        immediate_size: 0,
    });
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("composite"),
        layout: Some(&composite_pl),
        vertex: wgpu::VertexState {
            module: composite_module,
            entry_point: Some("vs_full"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: composite_module,
            entry_point: Some("fs_composite"),
            compilation_options: Default::default(),
            targets: &[Some(output_format.into())],
        }),
        multiview_mask: None,
        cache: None,
    })
}

/// The eye-dome pass: darkens the colour target where the depth steps.
fn edl_pipeline(
    device: &wgpu::Device,
    edl_layout: &wgpu::BindGroupLayout,
    composite_module: &wgpu::ShaderModule,
) -> wgpu::RenderPipeline {
    let edl_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("edl"),
        bind_group_layouts: &[Some(edl_layout)],
        immediate_size: 0,
    });
    // Multiplies the eye-dome factor into the colour; alpha (covered or not) stays.
    let multiply = wgpu::BlendState {
        color: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::Zero,
            dst_factor: wgpu::BlendFactor::Src,
            operation: wgpu::BlendOperation::Add,
        },
        alpha: wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::Zero,
            dst_factor: wgpu::BlendFactor::One,
            operation: wgpu::BlendOperation::Add,
        },
    };
    device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("edl"),
        layout: Some(&edl_pl),
        vertex: wgpu::VertexState {
            module: composite_module,
            entry_point: Some("vs_far"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(false),
            depth_compare: Some(wgpu::CompareFunction::Greater),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: composite_module,
            entry_point: Some("fs_edl"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState {
                format: COLOR_FORMAT,
                blend: Some(multiply),
                write_mask: wgpu::ColorWrites::ALL,
            })],
        }),
        multiview_mask: None,
        cache: None,
    })
}

impl PointRenderer {
    /// Builds the pipelines; the composite writes `output_format` (egui's target format, or
    /// [`COLOR_FORMAT`] offscreen).
    pub fn new(device: &wgpu::Device, output_format: wgpu::TextureFormat) -> Self {
        let l = layouts(device);
        let points_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("points.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("points.wgsl").into()),
        });
        let composite_module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("composite.wgsl"),
            source: wgpu::ShaderSource::Wgsl(include_str!("composite.wgsl").into()),
        });
        let points = points_pipeline(device, &l, &points_module);
        let composite = composite_pipeline(device, &l.composite, &composite_module, output_format);
        let edl = edl_pipeline(device, &l.edl, &composite_module);
        let view_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("points.view"),
            size: VIEW_STRIDE * MAX_VIEWS as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let map = ColorMap::default();
        let lut = wgpu::util::DeviceExt::create_buffer_init(
            device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("points.lut"),
                contents: bytemuck::cast_slice(&map.lut()),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            },
        );
        let view_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("points.view"),
            layout: &l.view,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                        buffer: &view_buffer,
                        offset: 0,
                        size: wgpu::BufferSize::new(std::mem::size_of::<ViewUniform>() as u64),
                    }),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: lut.as_entire_binding(),
                },
            ],
        });
        let composite_buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("composite.uniform"),
            size: std::mem::size_of::<CompositeUniform>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        Self {
            points,
            composite,
            edl,
            cloud_layout: l.cloud,
            order_layout: l.order,
            composite_layout: l.composite,
            edl_layout: l.edl,
            view_buffer,
            view_group,
            lut,
            composite_buffer,
            map,
            output_format,
        }
    }
}
