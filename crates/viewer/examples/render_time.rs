//! Times the offscreen renderer alone (no egui, no window): `cargo run --release -p
//! pcresample-viewer --example render_time -- N WxH [size] [edl] [stride]`.

use glam::Vec3;
use pcresample_core::generate::{generate, Scene};
use pcresample_viewer::camera::OrbitCamera;
use pcresample_viewer::render::offscreen::{composite_into, render_image};
use pcresample_viewer::render::{
    CloudBuffers, Frame, PointRenderer, Selection, Style, ViewDraw, COLOR_FORMAT, FLAG_GRAPH,
};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map_or(Ok(1_000_000), |s| s.parse())?;
    let (w, h) = args
        .get(2)
        .and_then(|s| s.split_once('x'))
        .map_or((1280, 800), |(a, b)| {
            (a.parse().unwrap_or(1280), b.parse().unwrap_or(800))
        });
    let size: f32 = args.get(3).map_or(Ok(2.0), |s| s.parse())?;
    let edl: f32 = args.get(4).map_or(Ok(1.0), |s| s.parse())?;
    let ctx = pcresample_core::GpuContext::new_headless()?;
    let cloud = pcresample_core::PointCloud::from_f64(&generate(Scene::City, n, 1))?;
    let pts = cloud.positions();
    let (mut lo, mut hi) = (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN));
    for p in pts {
        lo = lo.min(Vec3::from(*p));
        hi = hi.max(Vec3::from(*p));
    }
    let renderer = PointRenderer::new(&ctx.device, COLOR_FORMAT);
    let cloud = CloudBuffers::new(&renderer, &ctx.device, pts, None);
    let target = renderer.target(&ctx.device, [w, h]);
    let mut cam = OrbitCamera::default();
    cam.fit(lo, hi, w as f32 / h as f32);
    let view = ViewDraw {
        rect: [0.0, 0.0, w as f32, h as f32],
        view_proj: cam.view_proj(w as f32 / h as f32),
        selection: Selection::All,
        highlight: false,
        sample_bit: FLAG_GRAPH,
    };
    let style = Style {
        point_size: size,
        edl,
        near_far: cam.near_far(),
        ..Style::default()
    };
    let stride: u32 = args.get(5).map_or(Ok(1000), |s| s.parse())?;
    for sel in [Selection::All, Selection::Stride(stride)] {
        let v = ViewDraw { selection: sel, ..view };
        render_image(&ctx.device, &ctx.queue, &renderer, &target, &cloud, &[v], &style)?;
        let t = Instant::now();
        let k = 5;
        for _ in 0..k {
            render_image(&ctx.device, &ctx.queue, &renderer, &target, &cloud, &[v], &style)?;
        }
        println!(
            "{n} points {w}x{h} size {size} edl {edl} {sel:?}: {:.1} ms per frame",
            t.elapsed().as_secs_f64() * 1000.0 / k as f64
        );
    }
    // The passes alone: points only, composite only (no readback).
    let out = ctx.device.create_texture(&wgpu::TextureDescriptor {
        label: None,
        size: wgpu::Extent3d {
            width: w,
            height: h,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format: COLOR_FORMAT,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
        view_formats: &[],
    });
    let out_view = out.create_view(&Default::default());
    for (name, points, composite) in [
        ("points pass", true, false),
        ("composite pass", false, true),
        ("empty submit", false, false),
    ] {
        let t = Instant::now();
        let k = 5;
        for _ in 0..k {
            let mut enc = ctx.device.create_command_encoder(&Default::default());
            if points {
                let views = [view];
                let frame = Frame {
                    views: &views,
                    style: &style,
                    origin: [0.0, 0.0],
                };
                renderer.draw_points(&ctx.queue, &mut enc, &target, &cloud, &frame);
            }
            if composite {
                composite_into(&mut enc, &renderer, &target, &out_view);
            }
            ctx.queue.submit([enc.finish()]);
            ctx.device.poll(wgpu::PollType::wait_indefinitely())?;
        }
        println!("{name}: {:.1} ms", t.elapsed().as_secs_f64() * 1000.0 / k as f64);
    }
    Ok(())
}
