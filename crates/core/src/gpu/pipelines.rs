//! [`Pipelines`]: every compute pipeline, built once per context inside a validation error
//! scope, so a shader the driver rejects becomes an `Error` rather than a panic.
//!
//! Layouts are derived from each entry point (`layout: None`): a module declares more
//! bindings than any one entry point uses, and the derived layout holds exactly the used
//! ones, which keeps Rust and WGSL from disagreeing about them.

use crate::error::{Error, Result};
use pcresample_shaders::{ALL, SUBGROUP_MODULES};
use std::collections::HashMap;

/// The compute pipelines, by entry-point name.
pub(crate) struct Pipelines {
    by_name: HashMap<&'static str, wgpu::ComputePipeline>,
    subgroups: bool,
}

impl Pipelines {
    pub(crate) fn new(device: &wgpu::Device) -> Result<Self> {
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let mut by_name = HashMap::new();
        // The subgroup fast paths only where the device has subgroups.
        let subgroups = device.features().contains(wgpu::Features::SUBGROUP);
        let optional = SUBGROUP_MODULES.iter().filter(|_| subgroups);
        for spec in ALL.iter().chain(optional) {
            let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(spec.name),
                source: wgpu::ShaderSource::Wgsl(spec.source.into()),
            });
            for &entry in spec.entry_points {
                let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: None,
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: wgpu::PipelineCompilationOptions::default(),
                    cache: None,
                });
                by_name.insert(entry, pipeline);
            }
        }
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Validation(e.to_string()));
        }
        Ok(Self { by_name, subgroups })
    }

    pub(crate) fn has_subgroups(&self) -> bool {
        self.subgroups
    }

    pub(crate) fn get(&self, entry: &str) -> &wgpu::ComputePipeline {
        self.by_name
            .get(entry)
            .unwrap_or_else(|| panic!("no pipeline for entry point {entry}"))
    }
}
