//! The bounding box: `bbox_points` then `bbox_partials` (bbox.wgsl) until one box is left.

use super::head;
use crate::error::Result;
use crate::gpu::buffers::{Slice, STORAGE};
use crate::gpu::context::GpuContext;
use crate::gpu::dispatch::{grid, Batch};
use crate::gpu::readback::read_f32;
use pcresample_shaders::bind::bbox;
use pcresample_shaders::consts::TILE;
use pcresample_shaders::layout::ReduceParams;
use pcresample_shaders::Kernel;

/// Reduces the box on the GPU and reads back (min, max).
pub(super) fn gpu_bbox(ctx: &GpuContext, inputs: &[Slice], n: u64) -> Result<([f32; 3], [f32; 3])> {
    let cap = ctx.max_binding();
    let g0 = grid(n, u64::from(TILE));
    let groups = u64::from(g0.0) * u64::from(g0.1);
    let size = groups * 32;
    let a = head(&ctx.pool.get(&ctx.device, "bbox.partials.a", size, STORAGE, cap), size);
    let b = head(&ctx.pool.get(&ctx.device, "bbox.partials.b", size, STORAGE, cap), size);
    let mut batch = Batch::new(ctx);
    batch.dispatch(
        Kernel::BboxPoints,
        &ReduceParams {
            n: u32::try_from(n).expect("fits"),
            groups_x: g0.0,
            ..Default::default()
        },
        vec![
            (bbox::XS, inputs[0].clone()),
            (bbox::YS, inputs[1].clone()),
            (bbox::ZS, inputs[2].clone()),
            (bbox::PARTIALS_OUT, a.clone()),
        ],
        g0,
    );
    let (mut src, mut dst) = (a, b);
    let mut m = groups;
    while m > 1 {
        let g = grid(m, u64::from(TILE));
        batch.dispatch(
            Kernel::BboxPartials,
            &ReduceParams {
                n: u32::try_from(m).expect("fits"),
                groups_x: g.0,
                ..Default::default()
            },
            vec![(bbox::PARTIALS_IN, src.clone()), (bbox::PARTIALS_OUT, dst.clone())],
            g,
        );
        std::mem::swap(&mut src, &mut dst);
        m = u64::from(g.0) * u64::from(g.1);
    }
    batch.submit();
    let v = read_f32(ctx, head(&src.buffer, 32))?;
    Ok(([v[0], v[1], v[2]], [v[4], v[5], v[6]]))
}
