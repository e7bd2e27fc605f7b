//! [`Batch`]: the work of one submit. Dispatches, clears and copies are recorded in order
//! with their uniform parameters packed into one pooled buffer (256-byte slots), then
//! encoded into one command encoder and submitted once. Problems bigger than 65,535
//! workgroups are dispatched as 2D grids; kernels rebuild the linear index from
//! `groups_x` and bounds-check against `n`.

use super::buffers::Slice;
use super::context::GpuContext;
use pcresample_shaders::consts::{MAX_GROUPS_PER_DIM, WORKGROUP_SIZE};
use pcresample_shaders::layout::Params;
use pcresample_shaders::Kernel;

const PARAM_SLOT: usize = 256;

/// Workgroup grid (x, y) for `items` items of `per_group` each.
pub(crate) fn grid(items: u64, per_group: u64) -> (u32, u32) {
    let groups = items.div_ceil(per_group.max(1)).max(1);
    let x = groups.min(u64::from(MAX_GROUPS_PER_DIM));
    let y = groups.div_ceil(x);
    (
        u32::try_from(x).expect("x fits"),
        u32::try_from(y).expect("grid too large for one dispatch"),
    )
}

/// Grid for one invocation per item.
pub(crate) fn grid_per_item(items: u64) -> (u32, u32) {
    grid(items, u64::from(WORKGROUP_SIZE))
}

enum Op {
    Dispatch {
        entry: Kernel,
        params: usize,
        bindings: Vec<(u32, Slice)>,
        groups: (u32, u32),
    },
    Clear(Slice),
    Copy {
        src: Slice,
        dst: Slice,
    },
}

/// Recorded GPU work for one submit.
pub(crate) struct Batch<'a> {
    ctx: &'a GpuContext,
    params: Vec<u8>,
    ops: Vec<Op>,
}

impl<'a> Batch<'a> {
    pub(crate) fn new(ctx: &'a GpuContext) -> Self {
        Self {
            ctx,
            params: Vec::new(),
            ops: Vec::new(),
        }
    }

    /// Records a dispatch of `entry` over `groups` with uniform `params` at binding 0 and
    /// the storage `bindings`.
    pub(crate) fn dispatch<P: Params>(
        &mut self,
        entry: Kernel,
        params: &P,
        bindings: Vec<(u32, Slice)>,
        groups: (u32, u32),
    ) {
        debug_assert_eq!(P::WGSL, entry.params(), "{entry}: the params of another kernel");
        debug_assert!(
            bindings
                .iter()
                .all(|(b, _)| entry.bindings().iter().any(|&(_, s)| s == *b)),
            "{entry}: a binding slot its module does not declare"
        );
        let at = self.params.len();
        self.params.extend_from_slice(bytemuck::bytes_of(params));
        self.params.resize(at + PARAM_SLOT, 0);
        self.ops.push(Op::Dispatch {
            entry,
            params: at,
            bindings,
            groups,
        });
    }

    /// Records zero-filling a range.
    pub(crate) fn clear(&mut self, slice: Slice) {
        self.ops.push(Op::Clear(slice));
    }

    /// Records a copy (sizes equal).
    pub(crate) fn copy(&mut self, src: Slice, dst: Slice) {
        self.ops.push(Op::Copy { src, dst });
    }

    /// Encodes and submits everything recorded.
    pub(crate) fn submit(self) {
        drop(self.submit_held());
    }

    /// Like [`Self::submit`], but returns every buffer the work uses: while the caller holds
    /// them (until its readback has waited for the device), the pool cannot hand them to
    /// another thread's work, which could overwrite them while this work still runs.
    pub(crate) fn submit_held(self) -> Vec<std::sync::Arc<wgpu::Buffer>> {
        let ctx = self.ctx;
        let device = &ctx.device;
        let uniforms = (!self.params.is_empty()).then(|| {
            let buf = ctx.pool.get(
                device,
                "dispatch.params",
                self.params.len() as u64,
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                u64::MAX,
            );
            ctx.queue.write_buffer(&buf, 0, &self.params);
            buf
        });
        let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("pcresample.batch"),
        });
        let mut held: Vec<std::sync::Arc<wgpu::Buffer>> = uniforms.iter().cloned().collect();
        for op in &self.ops {
            match op {
                Op::Dispatch { bindings, .. } => held.extend(bindings.iter().map(|(_, s)| s.buffer.clone())),
                Op::Clear(s) => held.push(s.buffer.clone()),
                Op::Copy { src, dst } => held.extend([src.buffer.clone(), dst.buffer.clone()]),
            }
        }
        // A running GPU timer gets this batch's first-begin and last-end timestamps.
        let dispatches = self.ops.iter().filter(|op| matches!(op, Op::Dispatch { .. })).count();
        let timing = if dispatches > 0 && ctx.timer.lock().expect("timer lock").is_some() {
            Some(device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("pcresample.timer"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }))
        } else {
            None
        };
        let mut seen = 0;
        for op in self.ops {
            match op {
                Op::Dispatch {
                    entry,
                    params,
                    bindings,
                    groups,
                } => {
                    let pipeline = ctx.pipelines.get(entry);
                    let uniform = uniforms.as_ref().expect("params recorded");
                    let group = bind_group(device, pipeline, entry, (uniform, params), &bindings);
                    seen += 1;
                    let writes = timing.as_ref().and_then(|qs| {
                        let begin = (seen == 1).then_some(0);
                        let end = (seen == dispatches).then_some(1);
                        (begin.is_some() || end.is_some()).then_some(wgpu::ComputePassTimestampWrites {
                            query_set: qs,
                            beginning_of_pass_write_index: begin,
                            end_of_pass_write_index: end,
                        })
                    });
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some(entry.name()),
                        timestamp_writes: writes,
                    });
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &group, &[]);
                    pass.dispatch_workgroups(groups.0, groups.1, 1);
                }
                Op::Clear(s) => encoder.clear_buffer(&s.buffer, s.offset, Some(s.size)),
                Op::Copy { src, dst } => {
                    encoder.copy_buffer_to_buffer(
                        &src.buffer,
                        src.offset,
                        &dst.buffer,
                        dst.offset,
                        src.size.min(dst.size),
                    );
                }
            }
        }
        if let Some(qs) = &timing {
            let resolved = std::sync::Arc::new(device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("pcresample.timer.resolved"),
                size: 256,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }));
            encoder.resolve_query_set(qs, 0..2, &resolved, 0);
            if let Some(list) = ctx.timer.lock().expect("timer lock").as_mut() {
                list.push(resolved);
            }
        }
        ctx.queue.submit([encoder.finish()]);
        held
    }
}

/// Runs `entry` over `rows` rows again and again until a pass leaves no row unfinished:
/// the kernels that charge a loop budget count their unfinished rows in the first u32 of
/// `state` (cleared whole before the first pass, only that counter before the others).
/// Returns the number of passes.
pub(crate) fn run_until_done<P: Params>(
    ctx: &GpuContext,
    entry: Kernel,
    params: &P,
    bindings: &[(u32, Slice)],
    state: &Slice,
    rows: u32,
) -> crate::error::Result<u32> {
    let mut passes = 0;
    loop {
        let mut batch = Batch::new(ctx);
        batch.clear(if passes == 0 {
            state.clone()
        } else {
            Slice::head(&state.buffer, 4)
        });
        batch.dispatch(entry, params, bindings.to_vec(), grid_per_item(u64::from(rows)));
        batch.submit();
        passes += 1;
        if super::readback::read_u32(ctx, Slice::head(&state.buffer, 4))?[0] == 0 {
            return Ok(passes);
        }
    }
}

/// The bind group of one dispatch of `pipeline`: binding 0 is its params slot in the
/// batch's uniform buffer (`uniform`: the buffer and the slot's offset), then `bindings`.
fn bind_group(
    device: &wgpu::Device,
    pipeline: &wgpu::ComputePipeline,
    entry: Kernel,
    uniform: (&wgpu::Buffer, usize),
    bindings: &[(u32, Slice)],
) -> wgpu::BindGroup {
    let layout = pipeline.get_bind_group_layout(0);
    let mut entries = vec![wgpu::BindGroupEntry {
        binding: 0,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: uniform.0,
            offset: uniform.1 as u64,
            size: wgpu::BufferSize::new(PARAM_SLOT as u64),
        }),
    }];
    entries.extend(bindings.iter().map(|(b, s)| wgpu::BindGroupEntry {
        binding: *b,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: &s.buffer,
            offset: s.offset,
            size: wgpu::BufferSize::new(s.size),
        }),
    }));
    device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some(entry.name()),
        layout: &layout,
        entries: &entries,
    })
}
