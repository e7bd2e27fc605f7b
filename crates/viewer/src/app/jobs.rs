//! The app's background jobs: loading a source and recomputing the pipeline on it, polled
//! every frame, and their results handed to the renderer (core's GPU buffers bound, or the
//! CPU path's uploaded).

use super::{Job, ViewerApp};
use crate::callback::GpuState;
use crate::compute::{self, Computed, Message, Source};
use crate::render::{CloudBuffers, ColorMode, OrderSlot};
use crate::stats;
use pcresample_core::Engine;
use std::time::Instant;

impl ViewerApp {
    fn job_id(&mut self) -> u64 {
        self.next_job += 1;
        self.next_job
    }

    /// Starts loading `source` in the background.
    pub(crate) fn open(&mut self, source: Source) {
        let id = self.job_id();
        let progress = pcresample_core::io::Progress::watched();
        self.loading = Some(Job {
            id,
            stage: "loading",
            started: Instant::now(),
            progress: matches!(source, Source::File(_)).then(|| progress.clone()),
        });
        compute::spawn_load(source, progress, id, self.tx.clone(), self.ui.clone());
    }

    fn start_compute(&mut self) {
        let (Some(engine), Some(scene)) = (self.engine.clone(), self.scene.as_ref()) else {
            return;
        };
        let (cloud, attrs) = (scene.cloud.clone(), scene.signals.clone());
        let reference = scene.reference.clone();
        let params = self.pipeline.params();
        if let Err(e) = params.graph.validate() {
            self.submitted = Some(params);
            self.errors.push(e.to_string());
            return;
        }
        let id = self.job_id();
        self.computing = Some(Job {
            id,
            stage: "starting",
            started: Instant::now(),
            progress: None,
        });
        self.submitted = Some(params);
        compute::spawn_compute(
            engine,
            cloud,
            reference,
            attrs,
            params,
            id,
            self.tx.clone(),
            self.ui.clone(),
        );
    }

    fn with_gpu<R>(
        frame: &eframe::Frame,
        f: impl FnOnce(&wgpu::Device, &wgpu::Queue, &mut GpuState) -> R,
    ) -> Option<R> {
        let rs = frame.wgpu_render_state()?;
        let mut r = rs.renderer.write();
        let state = r.callback_resources.get_mut::<GpuState>()?;
        Some(f(&rs.device, &rs.queue, state))
    }

    pub(super) fn poll_jobs(&mut self, frame: &eframe::Frame) {
        while let Ok(msg) = self.rx.try_recv() {
            match msg {
                Message::Stage(id, stage) => {
                    for job in [&mut self.loading, &mut self.computing].into_iter().flatten() {
                        if job.id == id {
                            job.stage = stage;
                        }
                    }
                }
                Message::Loaded(id, r) if self.loading.as_ref().is_some_and(|j| j.id == id) => {
                    self.loading = None;
                    match r {
                        Ok(scene) if !self.fits_gpu(scene.cloud.len(), frame) => {
                            self.errors.push(format!(
                                "{}: {} points need {} MiB of positions, more than this GPU's largest storage binding",
                                scene.name,
                                scene.cloud.len(),
                                (scene.cloud.len() * 12) >> 20
                            ));
                        }
                        Ok(scene) => {
                            let positions = scene.cloud.positions();
                            Self::with_gpu(frame, |device, _, state| {
                                state.cloud = Some(CloudBuffers::new(
                                    &state.renderer,
                                    device,
                                    positions,
                                    scene.rgb.as_deref(),
                                ));
                            });
                            if scene.rgb.is_none() && self.style.color_mode == ColorMode::Rgb {
                                log::warn!("{} has no colour: showing scores", scene.name);
                                self.style.color_mode = ColorMode::Score;
                            }
                            let (lo, hi) = self.model_bounds(scene.bounds);
                            self.camera.fit(lo, hi, self.aspect);
                            self.computed = None;
                            self.histogram.clear();
                            self.threshold = None;
                            self.scene = Some(scene);
                            self.computing = None;
                            self.start_compute();
                        }
                        Err(e) => self.errors.push(e),
                    }
                }
                Message::Computed(id, r) if self.computing.as_ref().is_some_and(|j| j.id == id) => match r {
                    Ok(mut c) => {
                        c.shown_after = self
                            .computing
                            .as_ref()
                            .map_or(0.0, |j| j.started.elapsed().as_secs_f64());
                        self.install(frame, c);
                    }
                    Err(e) => {
                        self.computing = None;
                        self.errors.push(format!("recompute: {e}"));
                    }
                },
                Message::Extras(id, r) if self.computing.as_ref().is_some_and(|j| j.id == id) => {
                    self.computing = None;
                    match r {
                        Ok(e) => self.install_extras(frame, e),
                        Err(e) => self.errors.push(format!("recompute: {e}")),
                    }
                }
                _ => {} // a stale job's result
            }
        }
        // Parameters changed since the last submission: recompute once the current job ends.
        if self.scene.is_some()
            && self.computing.is_none()
            && self.loading.is_none()
            && self.submitted != Some(self.pipeline.params())
        {
            self.start_compute();
        }
    }

    /// True when `n` points' positions fit one storage binding of the render device.
    fn fits_gpu(&self, n: usize, frame: &eframe::Frame) -> bool {
        frame.wgpu_render_state().is_none_or(|rs| {
            let l = rs.device.limits();
            (n as u64) * 12 <= l.max_storage_buffer_binding_size.min(l.max_buffer_size)
        })
    }

    /// Hands a recompute's scores, flags and orders to the renderer: core's GPU buffers
    /// bound as they are and the flags set on the GPU when the recompute ran on this
    /// device, else uploaded once.
    fn install(&mut self, frame: &eframe::Frame, c: Computed) {
        let engine = self.engine.clone();
        let m = u32::try_from(c.sample.indices.len()).unwrap_or(u32::MAX);
        Self::with_gpu(frame, |device, queue, state| {
            let Some(cloud) = state.cloud.as_mut() else { return };
            match (&c.gpu, engine.as_ref().and_then(Engine::gpu)) {
                (Some(g), Some(ctx)) => {
                    if let Err(e) = cloud.show_from_gpu(&state.renderer, ctx, g, m) {
                        log::error!("sample flags: {e}");
                    }
                }
                _ => {
                    let flags = stats::flags(c.scores.len(), &c.sample.indices, &c.uniform, c.bands.as_deref());
                    cloud.set_scores(&state.renderer, device, queue, &c.scores);
                    cloud.set_flags(queue, &flags);
                    cloud.set_order(&state.renderer, device, queue, OrderSlot::Graph, &c.sample.indices);
                    cloud.set_order(&state.renderer, device, queue, OrderSlot::Uniform, &c.uniform);
                    cloud.set_order(&state.renderer, device, queue, OrderSlot::Lod, &c.lod);
                }
            }
        });
        self.threshold = stats::top_threshold(&c.scores, c.sample.indices.len());
        self.computed = Some(c);
        self.refresh_range();
    }

    /// Hands the uniform sample and the LOD order to the renderer once they arrive (bound
    /// from the GPU, or uploaded, as [`Self::install`]).
    fn install_extras(&mut self, frame: &eframe::Frame, e: compute::Extras) {
        let Some(c) = self.computed.as_mut() else { return };
        c.uniform = e.uniform;
        c.lod = e.lod;
        c.figures = e.figures;
        c.stages.extend(e.stages);
        let engine = self.engine.clone();
        let len = |v: &[u32]| u32::try_from(v.len()).unwrap_or(u32::MAX);
        Self::with_gpu(frame, |device, queue, state| {
            let Some(cloud) = state.cloud.as_mut() else { return };
            match (&e.gpu, engine.as_ref().and_then(Engine::gpu), c.gpu.is_some()) {
                (Some([uniform, lod]), Some(ctx), true) => {
                    let shown = cloud.show_extras_from_gpu(
                        &state.renderer,
                        ctx,
                        (uniform, len(&c.uniform)),
                        (lod, len(&c.lod)),
                    );
                    if let Err(e) = shown {
                        log::error!("sample flags: {e}");
                    }
                }
                _ => {
                    let flags = stats::flags(c.scores.len(), &c.sample.indices, &c.uniform, c.bands.as_deref());
                    cloud.set_flags(queue, &flags);
                    cloud.set_order(&state.renderer, device, queue, OrderSlot::Uniform, &c.uniform);
                    cloud.set_order(&state.renderer, device, queue, OrderSlot::Lod, &c.lod);
                }
            }
        });
    }
}
