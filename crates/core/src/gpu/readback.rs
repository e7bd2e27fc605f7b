//! Reading GPU buffers back: copies into one pooled staging buffer, one submit, one map.

use super::buffers::Slice;
use super::context::GpuContext;
use crate::error::{Error, Result};

/// Reads every slice (sizes multiples of 4) with one copy-and-map round trip.
pub fn read_slices(ctx: &GpuContext, slices: &[Slice]) -> Result<Vec<Vec<u8>>> {
    let total: u64 = slices.iter().map(|s| s.size).sum();
    if total == 0 {
        return Ok(slices.iter().map(|_| Vec::new()).collect());
    }
    let staging = ctx.pool.get(
        &ctx.device,
        "readback.staging",
        total,
        wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        u64::MAX,
    );
    let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("readback"),
    });
    let mut at = 0;
    for s in slices {
        encoder.copy_buffer_to_buffer(&s.buffer, s.offset, &staging, at, s.size);
        at += s.size;
    }
    ctx.queue.submit([encoder.finish()]);
    let (tx, rx) = std::sync::mpsc::channel();
    staging.map_async(wgpu::MapMode::Read, 0..total, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|e| Error::Readback(e.to_string()))?
        .map_err(|e| Error::Readback(e.to_string()))?;
    let out = {
        let view = staging
            .get_mapped_range(0..total)
            .map_err(|e| Error::Readback(format!("{e:?}")))?;
        let mut out = Vec::with_capacity(slices.len());
        let mut at = 0usize;
        for s in slices {
            let len = usize::try_from(s.size).expect("fits");
            out.push(view[at..at + len].to_vec());
            at += len;
        }
        out
    };
    staging.unmap();
    Ok(out)
}

/// Reads one slice as u32.
pub fn read_u32(ctx: &GpuContext, slice: Slice) -> Result<Vec<u32>> {
    let bytes = read_slices(ctx, &[slice])?.pop().unwrap_or_default();
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}

/// Reads one slice as f32.
pub fn read_f32(ctx: &GpuContext, slice: Slice) -> Result<Vec<f32>> {
    let bytes = read_slices(ctx, &[slice])?.pop().unwrap_or_default();
    Ok(bytemuck::pod_collect_to_vec(&bytes))
}
