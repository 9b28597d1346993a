//! WGSL sources of the stages, assembled from `wgsl/*.wgsl` (common code first), and the
//! pipeline cache keyed by `FeatureKey`.
//!
//! WGSL has no include: each stage file is compiled with `common.wgsl` in front of it. The
//! same assembled text is what `tests/shaders.rs` validates with naga for every permutation.

use crate::layout::FeatureKey;
use std::collections::HashMap;

pub const COMMON_WGSL: &str = include_str!("../../../wgsl/common.wgsl");
pub const SKIP_WGSL: &str = include_str!("../../../wgsl/skip.wgsl");
pub const MULTIPASS_WGSL: &str = include_str!("../../../wgsl/multipass.wgsl");
pub const CAST_WGSL: &str = include_str!("../../../wgsl/cast.wgsl");
pub const FRAGMENT_WGSL: &str = include_str!("../../../wgsl/fragment.wgsl");
pub const RAYCAST_WGSL: &str = include_str!("../../../wgsl/raycast.wgsl");
pub const RAY_SETUP_WGSL: &str = include_str!("../../../wgsl/ray_setup.wgsl");
pub const CULL_WGSL: &str = include_str!("../../../wgsl/cull.wgsl");
pub const INTERMEDIATE_WGSL: &str = include_str!("../../../wgsl/intermediate.wgsl");
pub const MARCH_PASS_WGSL: &str = include_str!("../../../wgsl/march_pass.wgsl");
pub const PASS_CONTROL_WGSL: &str = include_str!("../../../wgsl/pass_control.wgsl");
pub const PEEL_WGSL: &str = include_str!("../../../wgsl/peel.wgsl");
pub const LAYERS_WGSL: &str = include_str!("../../../wgsl/layers.wgsl");
pub const LAYER_MARCH_WGSL: &str = include_str!("../../../wgsl/layer_march.wgsl");
pub const STAGES_PLAIN_WGSL: &str = include_str!("../../../wgsl/stages_plain.wgsl");
pub const MULTIPASS_LAYERS_WGSL: &str = include_str!("../../../wgsl/multipass_layers.wgsl");

/// layer_march.wgsl with its bindings moved from group 2 (the single-pass layout) to group 3
/// (the multi-pass stages', whose group 2 is the ray state).
fn layer_march_group3() -> String {
    LAYER_MARCH_WGSL.replace("@group(2)", "@group(3)")
}

/// A compute stage: its WGSL file and entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Single-pass ray casting, `wgsl/raycast.wgsl`.
    Raycast,
    /// Multi-pass: per-ray setup, `wgsl/ray_setup.wgsl`.
    RaySetup,
    /// Multi-pass: start of a pass, `wgsl/pass_control.wgsl`.
    BeginPass,
    /// Multi-pass: candidate list of the pass, `wgsl/cull.wgsl`.
    Cull,
    /// Multi-pass: indirect arguments of the candidate list, `wgsl/pass_control.wgsl`.
    ListArgs,
    /// Multi-pass: the thesis's intermediate pass, `wgsl/intermediate.wgsl`.
    Intermediate,
    /// Multi-pass: indirect arguments of the main list, `wgsl/pass_control.wgsl`.
    MainArgs,
    /// Multi-pass: the thesis's main pass, `wgsl/march_pass.wgsl`.
    MarchPass,
    /// Geometry: the depth peel, `wgsl/peel.wgsl` (scenes with meshes or clips only).
    Peel,
    /// Geometry: single-pass ray casting through the layers, `wgsl/layers.wgsl`.
    RaycastLayers,
    /// Geometry, multi-pass: `ray_setup.wgsl` over the bodies of `multipass_layers.wgsl`.
    RaySetupLayers,
    /// Geometry, multi-pass: `intermediate.wgsl` over `multipass_layers.wgsl`.
    IntermediateLayers,
    /// Geometry, multi-pass: `march_pass.wgsl` over `multipass_layers.wgsl`.
    MarchPassLayers,
}

impl Stage {
    pub const ALL: [Stage; 8] = [
        Stage::Raycast,
        Stage::RaySetup,
        Stage::BeginPass,
        Stage::Cull,
        Stage::ListArgs,
        Stage::Intermediate,
        Stage::MainArgs,
        Stage::MarchPass,
    ];

    /// The stages of a geometry frame (`FeatureKey::geometry`), validated over
    /// `FeatureKey::all_geometry()`; the stages of `ALL` never see a geometry key.
    pub const GEOMETRY: [Stage; 5] =
        [Stage::Peel, Stage::RaycastLayers, Stage::RaySetupLayers, Stage::IntermediateLayers, Stage::MarchPassLayers];

    pub fn entry_point(self) -> &'static str {
        match self {
            Stage::Peel => "peel_main",
            Stage::RaycastLayers => "raycast_layers",
            Stage::Raycast => "raycast",
            Stage::RaySetup | Stage::RaySetupLayers => "ray_setup",
            Stage::BeginPass => "begin_pass",
            Stage::Cull => "cull",
            Stage::ListArgs => "list_args",
            Stage::Intermediate | Stage::IntermediateLayers => "intermediate",
            Stage::MainArgs => "main_args",
            Stage::MarchPass | Stage::MarchPassLayers => "march_pass",
        }
    }
    /// The stage file and, for the geometry variants of the multi-pass stages, the body file
    /// in front of it: the shader module's name (one module per distinct source).
    pub fn module_name(self) -> &'static str {
        match self {
            Stage::RaySetupLayers => "wgsl/ray_setup.wgsl+multipass_layers.wgsl",
            Stage::IntermediateLayers => "wgsl/intermediate.wgsl+multipass_layers.wgsl",
            Stage::MarchPassLayers => "wgsl/march_pass.wgsl+multipass_layers.wgsl",
            s => s.file(),
        }
    }
    pub fn file(self) -> &'static str {
        match self {
            Stage::Raycast => "wgsl/raycast.wgsl",
            Stage::RaySetup | Stage::RaySetupLayers => "wgsl/ray_setup.wgsl",
            Stage::BeginPass | Stage::ListArgs | Stage::MainArgs => "wgsl/pass_control.wgsl",
            Stage::Cull => "wgsl/cull.wgsl",
            Stage::Intermediate | Stage::IntermediateLayers => "wgsl/intermediate.wgsl",
            Stage::MarchPass | Stage::MarchPassLayers => "wgsl/march_pass.wgsl",
            Stage::Peel => "wgsl/peel.wgsl",
            Stage::RaycastLayers => "wgsl/layers.wgsl",
        }
    }
    /// Bind groups the stage's pipeline layout has: 0 frame, 1 skip, 2 multi-pass state,
    /// 3 indirect arguments (only the control stages write those). The geometry stages have
    /// their own layouts (`peel::PeelResources`): 3 groups for the peel and the single-pass
    /// caster, 4 for the multi-pass geometry stages (group 3: the peel's layers).
    pub fn group_count(self) -> usize {
        match self {
            Stage::Raycast => 2,
            Stage::Peel | Stage::RaycastLayers => 3,
            Stage::BeginPass | Stage::ListArgs | Stage::MainArgs => 4,
            Stage::RaySetupLayers | Stage::IntermediateLayers | Stage::MarchPassLayers => 4,
            _ => 3,
        }
    }
    /// The full source of the stage: shared files in dependency order, then the stage file.
    pub fn source(self) -> String {
        let body = match self {
            Stage::Raycast => RAYCAST_WGSL,
            Stage::RaySetup | Stage::RaySetupLayers => RAY_SETUP_WGSL,
            Stage::BeginPass | Stage::ListArgs | Stage::MainArgs => PASS_CONTROL_WGSL,
            Stage::Cull => CULL_WGSL,
            Stage::Intermediate | Stage::IntermediateLayers => INTERMEDIATE_WGSL,
            Stage::MarchPass | Stage::MarchPassLayers => MARCH_PASS_WGSL,
            Stage::Peel => return format!("{COMMON_WGSL}\n{PEEL_WGSL}"),
            Stage::RaycastLayers => {
                return format!("{COMMON_WGSL}\n{SKIP_WGSL}\n{CAST_WGSL}\n{RAYCAST_WGSL}\n{LAYER_MARCH_WGSL}\n{LAYERS_WGSL}")
            }
        };
        match self {
            Stage::Raycast => format!("{COMMON_WGSL}\n{SKIP_WGSL}\n{CAST_WGSL}\n{body}"),
            Stage::RaySetupLayers | Stage::IntermediateLayers | Stage::MarchPassLayers => format!(
                "{COMMON_WGSL}\n{SKIP_WGSL}\n{MULTIPASS_WGSL}\n{}\n{MULTIPASS_LAYERS_WGSL}\n{body}",
                layer_march_group3()
            ),
            _ => format!("{COMMON_WGSL}\n{SKIP_WGSL}\n{MULTIPASS_WGSL}\n{STAGES_PLAIN_WGSL}\n{body}"),
        }
    }
    /// The key's override constants that this stage declares (WebGPU refuses unknown ones).
    pub fn constants(self, key: &FeatureKey) -> Vec<(&'static str, f64)> {
        let src = self.source();
        key.constants().into_iter().filter(|(name, _)| src.contains(&format!("override {name}:"))).collect()
    }
}

/// Compute pipelines built on demand and kept for the backend's lifetime.
#[derive(Default)]
pub struct PipelineCache {
    modules: HashMap<&'static str, wgpu::ShaderModule>,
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
        let module = self.modules.entry(stage.module_name()).or_insert_with(|| {
            device.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(stage.module_name()),
                source: wgpu::ShaderSource::Wgsl(stage.source().into()),
            })
        });
        self.pipelines.entry((stage, key, filterable)).or_insert_with(|| {
            let constants = stage.constants(&key);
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
