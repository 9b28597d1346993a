//! WGSL sources of the stages, assembled from `wgsl/*.wgsl` (common code first), and the
//! pipeline cache keyed by `FeatureKey`.
//!
//! WGSL has no include: each stage file is compiled with `common.wgsl` in front of it. The
//! same assembled text is what `tests/shaders.rs` validates with naga for every permutation.

use crate::layout::FeatureKey;
use std::collections::HashMap;

pub const COMMON_WGSL: &str = include_str!("../../../wgsl/common.wgsl");
pub const RAYCAST_WGSL: &str = include_str!("../../../wgsl/raycast.wgsl");

/// A compute stage: its WGSL file and entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Single-pass ray casting, `wgsl/raycast.wgsl`.
    Raycast,
}

impl Stage {
    pub const ALL: [Stage; 1] = [Stage::Raycast];

    pub fn entry_point(self) -> &'static str {
        match self {
            Stage::Raycast => "raycast",
        }
    }
    pub fn file(self) -> &'static str {
        match self {
            Stage::Raycast => "wgsl/raycast.wgsl",
        }
    }
    /// The full source of the stage: common code, then the stage file.
    pub fn source(self) -> String {
        let body = match self {
            Stage::Raycast => RAYCAST_WGSL,
        };
        format!("{COMMON_WGSL}\n{body}")
    }
}

/// Compute pipelines built on demand and kept for the backend's lifetime.
#[derive(Default)]
pub struct PipelineCache {
    modules: HashMap<Stage, wgpu::ShaderModule>,
    pipelines: HashMap<(Stage, FeatureKey, bool), wgpu::ComputePipeline>,
}

impl PipelineCache {
    /// The pipeline for `stage` specialised on `key`; `filterable` picks the bind-group layout
    /// variant (filtering sampler or not), which `layout` must match.
    pub fn get(
        &mut self,
        device: &wgpu::Device,
        stage: Stage,
        key: FeatureKey,
        filterable: bool,
        layout: &wgpu::PipelineLayout,
    ) -> &wgpu::ComputePipeline {
        let module = self.modules.entry(stage).or_insert_with(|| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(stage.file()),
                source: wgpu::ShaderSource::Wgsl(stage.source().into()),
            })
        });
        self.pipelines.entry((stage, key, filterable)).or_insert_with(|| {
            let constants = key.constants();
            let label = format!("{}.{}", stage.entry_point(), key.label());
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(layout),
                module,
                entry_point: Some(stage.entry_point()),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    zero_initialize_workgroup_memory: true,
                },
                cache: None,
            })
        })
    }

    pub fn len(&self) -> usize {
        self.pipelines.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pipelines.is_empty()
    }
}
