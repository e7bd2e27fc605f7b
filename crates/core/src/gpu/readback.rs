//! Reading GPU buffers back: copies into one pooled staging buffer, one submit, one map.

use super::buffers::Slice;
use super::context::GpuContext;
use crate::error::{Error, Result};

/// Largest staging buffer (bigger reads take several round trips).
const STAGING_MAX: u64 = 256 << 20;

/// Reads every slice (sizes multiples of 4): one copy-and-map round trip per 256 MiB.
pub fn read_slices(ctx: &GpuContext, slices: &[Slice]) -> Result<Vec<Vec<u8>>> {
    let mut out: Vec<Vec<u8>> = slices
        .iter()
        .map(|s| Vec::with_capacity(usize::try_from(s.size).expect("fits")))
        .collect();
    // Pieces of at most STAGING_MAX bytes, grouped into rounds that fill the staging buffer.
    let mut pieces: Vec<(usize, Slice)> = Vec::new();
    for (k, s) in slices.iter().enumerate() {
        let mut at = 0;
        while at < s.size {
            let len = (s.size - at).min(STAGING_MAX);
            pieces.push((k, Slice::range(&s.buffer, s.offset + at, len)));
            at += len;
        }
    }
    let mut round: Vec<(usize, Slice)> = Vec::new();
    let mut bytes = 0;
    for piece in pieces {
        if bytes + piece.1.size > STAGING_MAX && !round.is_empty() {
            read_round(ctx, &round, &mut out)?;
            round.clear();
            bytes = 0;
        }
        bytes += piece.1.size;
        round.push(piece);
    }
    if !round.is_empty() {
        read_round(ctx, &round, &mut out)?;
    }
    Ok(out)
}

fn read_round(ctx: &GpuContext, pieces: &[(usize, Slice)], out: &mut [Vec<u8>]) -> Result<()> {
    let total: u64 = pieces.iter().map(|p| p.1.size).sum();
    let staging = ctx.pool.get(
        &ctx.device,
        "readback.staging",
        total,
        wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        STAGING_MAX,
    );
    let mut encoder = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
        label: Some("readback"),
    });
    let mut at = 0;
    for (_, s) in pieces {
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
    {
        let view = staging
            .get_mapped_range(0..total)
            .map_err(|e| Error::Readback(format!("{e:?}")))?;
        let mut at = 0usize;
        for (k, s) in pieces {
            let len = usize::try_from(s.size).expect("fits");
            out[*k].extend_from_slice(&view[at..at + len]);
            at += len;
        }
    }
    staging.unmap();
    Ok(())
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
