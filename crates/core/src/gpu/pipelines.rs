//! [`Pipelines`]: every compute pipeline, built once per context inside a validation error
//! scope, so a shader the driver rejects becomes an `Error` rather than a panic.
//!
//! Layouts are derived from each entry point (`layout: None`): a module declares more
//! bindings than any one entry point uses, and the derived layout holds exactly the used
//! ones, which keeps Rust and WGSL from disagreeing about them.

use crate::error::{Error, Result};
use pcresample_shaders::Kernel;

/// The compute pipelines, one per [`Kernel`] (indexed by [`Kernel::index`]); a subgroup
/// kernel's slot is empty on a device without subgroups.
pub(crate) struct Pipelines {
    by_kernel: Vec<Option<wgpu::ComputePipeline>>,
    subgroups: bool,
}

impl Pipelines {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        // The subgroup fast paths only where the device has subgroups.
        let subgroups = device.features().contains(wgpu::Features::SUBGROUP);
        let mut by_kernel = Vec::with_capacity(Kernel::ALL.len());
        // Kernel::ALL lists each module's kernels together: one shader module per run.
        let mut module: Option<(&str, wgpu::ShaderModule)> = None;
        for &kernel in Kernel::ALL {
            if kernel.needs_subgroups() && !subgroups {
                by_kernel.push(None);
                continue;
            }
            let spec = kernel.spec();
            if module.as_ref().map(|(name, _)| *name) != Some(spec.name) {
                let built = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(spec.name),
                    source: wgpu::ShaderSource::Wgsl(spec.source.into()),
                });
                module = Some((spec.name, built));
            }
            let Some((_, built)) = module.as_ref() else {
                unreachable!("the module was just built")
            };
            by_kernel.push(Some(device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(kernel.name()),
                layout: None,
                module: built,
                entry_point: Some(kernel.name()),
                compilation_options: wgpu::PipelineCompilationOptions::default(),
                cache: None,
            })));
        }
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Validation(e.to_string()));
        }
        Ok(Self { by_kernel, subgroups })
    }

    pub(crate) fn has_subgroups(&self) -> bool {
        self.subgroups
    }

    /// The pipeline of `kernel`. Every kernel has one except the subgroup kernels on a
    /// device without subgroups; their only caller (the scan) picks them after checking
    /// [`Self::has_subgroups`], so a miss is a bug in this crate, reported as such.
    pub(crate) fn get(&self, kernel: Kernel) -> &wgpu::ComputePipeline {
        match &self.by_kernel[kernel.index()] {
            Some(p) => p,
            None => panic!("bug: {kernel:?} dispatched on a device without subgroups"),
        }
    }
}
