//! [`Kernels`]: one shader stage made on the device from its registry entry
//! ([`ShaderStage`]): the bind group layout built from the stage's binding table, one compute
//! pipeline per entry point, and the bind group checked against the same table.

use super::context::GpuContext;
use super::shaders::{Access, ShaderStage};
use crate::error::Result;

use wgpu::BufferUsages as U;

/// Usage of the stages' storage buffers: bound as storage, written by the queue (uploads),
/// copied from (readback).
pub(crate) const STORAGE: U = U::STORAGE.union(U::COPY_DST).union(U::COPY_SRC);

/// The layouts and one compute pipeline per entry point of one shader stage.
pub(crate) struct Kernels {
    stage: &'static ShaderStage,
    layout: wgpu::BindGroupLayout,
    _pipeline_layout: wgpu::PipelineLayout,
    pipelines: Vec<(&'static str, wgpu::ComputePipeline)>,
}

/// A stage's bind group and the buffers in it, by their WGSL names in binding order.
pub(crate) struct Bound {
    pub(crate) group: wgpu::BindGroup,
    /// Read back by the stage tests (intermediate buffers); the bind group keeps them alive.
    #[cfg_attr(not(test), allow(dead_code))]
    buffers: Vec<(&'static str, wgpu::Buffer)>,
}

impl Bound {
    /// The buffer bound under the WGSL name `name`.
    #[cfg(test)]
    pub(crate) fn buffer(&self, name: &str) -> &wgpu::Buffer {
        &self
            .buffers
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("no binding {name}"))
            .1
    }
}

impl Kernels {
    pub(crate) fn new(ctx: &GpuContext, stage: &'static ShaderStage) -> Result<Self> {
        ctx.scoped(&format!("building the {} shaders", stage.name), || {
            let entries: Vec<wgpu::BindGroupLayoutEntry> = stage
                .bindings
                .iter()
                .map(|b| wgpu::BindGroupLayoutEntry {
                    binding: b.binding,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: wgpu::BindingType::Buffer {
                        ty: match b.access {
                            Access::Uniform => wgpu::BufferBindingType::Uniform,
                            Access::Read => wgpu::BufferBindingType::Storage { read_only: true },
                            Access::ReadWrite => {
                                wgpu::BufferBindingType::Storage { read_only: false }
                            }
                        },
                        has_dynamic_offset: false,
                        min_binding_size: None,
                    },
                    count: None,
                })
                .collect();
            let layout = ctx.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(stage.name),
                entries: &entries,
            });
            let pipeline_layout = ctx.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(stage.name),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let module = ctx.create_shader_module(stage.name, &stage.compose());
            let pipelines = stage
                .entry_points
                .iter()
                .map(|&ep| {
                    let p = ctx.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(ep),
                        layout: Some(&pipeline_layout),
                        module: &module,
                        entry_point: Some(ep),
                        compilation_options: Default::default(),
                        cache: None,
                    });
                    (ep, p)
                })
                .collect();
            Self {
                stage,
                layout,
                _pipeline_layout: pipeline_layout,
                pipelines,
            }
        })
    }

    /// The pipeline of entry point `name` (one of [`super::shaders::entry`]'s constants).
    pub(crate) fn get(&self, name: &str) -> &wgpu::ComputePipeline {
        // Entry point names are the registry's constants; a miss is a programming error caught
        // by every GPU test.
        &self
            .pipelines
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("{}: no entry point {name}", self.stage.name))
            .1
    }

    /// Sets entry point `name` and dispatches `groups` workgroups.
    pub(crate) fn dispatch(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        name: &str,
        groups: (u32, u32),
    ) {
        pass.set_pipeline(self.get(name));
        pass.dispatch_workgroups(groups.0, groups.1, 1);
    }

    /// The stage's bind group from `buffers`, one per binding of its table, in binding order
    /// and named as in the shader. A different list is a programming error caught by every GPU
    /// test.
    pub(crate) fn bind(&self, ctx: &GpuContext, buffers: &[(&str, &wgpu::Buffer)]) -> Bound {
        let table = self.stage.bindings;
        let names: Vec<&str> = buffers.iter().map(|(n, _)| *n).collect();
        let want: Vec<&str> = table.iter().map(|b| b.name).collect();
        assert_eq!(names, want, "{}: bind group entries", self.stage.name);
        let entries: Vec<wgpu::BindGroupEntry> = table
            .iter()
            .zip(buffers)
            .map(|(b, (_, buf))| wgpu::BindGroupEntry {
                binding: b.binding,
                resource: buf.as_entire_binding(),
            })
            .collect();
        let group = ctx.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.stage.name),
            layout: &self.layout,
            entries: &entries,
        });
        Bound {
            group,
            buffers: table
                .iter()
                .zip(buffers)
                .map(|(b, (_, buf))| (b.name, (*buf).clone()))
                .collect(),
        }
    }
}
