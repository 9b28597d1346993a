//! WGSL composition as data: the module table (each `wgsl/*.wgsl` file, the modules it needs
//! in front of it, the override constants it declares), the stages' entry modules, and the
//! compute pipeline cache keyed by `FeatureKey`.
//!
//! WGSL has no include, so a shader is the concatenation of its module's imports in dependency
//! order (each once), then the module itself (`compose`). One import is a choice, `LAYERS`:
//! the layer source of the march, `layers_tex` for a scene with meshes or clips and
//! `layers_none` (no bindings, `GEOMETRY = false`) otherwise, so one march serves both and a
//! plain scene constant-folds to the plain loop. `tests/shaders.rs` validates every
//! composition with naga under every key, and checks each module's declared overrides.

use crate::context::Create;
use std::collections::HashMap;
use volcast_core::layout::FeatureKey;

/// One WGSL file and what it needs.
#[derive(Debug)]
pub struct Module {
    /// The name imports use; the file is `wgsl/{name}.wgsl`.
    pub name: &'static str,
    pub source: &'static str,
    /// Modules that must come in front of this one (`LAYERS`: the composition's layer source).
    pub imports: &'static [&'static str],
    /// The override constants the file declares (WebGPU refuses constants a shader lacks).
    pub overrides: &'static [&'static str],
}

/// The import that stands for the march's layer source.
pub const LAYERS: &str = "LAYERS";

macro_rules! module {
    ($name:literal, [$($import:expr),*], [$($ov:literal),*]) => {
        Module {
            name: $name,
            source: include_str!(concat!("../../../wgsl/", $name, ".wgsl")),
            imports: &[$($import),*],
            overrides: &[$($ov),*],
        }
    };
}

/// Every WGSL module. Order does not matter: `compose` orders by imports.
pub const MODULES: &[Module] = &[
    module!("abi", [], []),
    module!("common", ["abi"], ["MODE", "EXACT_FILTER", "JITTER", "PREINT"]),
    module!("skip", ["common"], ["SKIP_MODE", "OCTANT_LOOKUP"]),
    module!("layers_none", ["common"], []),
    module!("layers_tex", ["common", "peel_params"], ["CLIPS"]),
    module!("shade", ["common"], ["LIGHTS", "GRADIENT"]),
    module!("iso", ["common", "shade"], []),
    module!("iso_shade", ["iso"], []),
    module!("gradient", [], []),
    module!("preint", ["common"], []),
    module!("preint_build", [], []),
    module!("skip_build", [], []),
    module!("skip_minmax", ["skip_build"], []),
    module!("skip_classify", ["skip_build"], []),
    module!("skip_blocks", ["skip_build"], []),
    module!("skip_edt", ["skip_build"], []),
    module!("skip_pack", ["skip_build"], []),
    module!("skip_view", ["skip_build"], []),
    module!("march", ["common", "skip", "shade", "iso", "preint", LAYERS], []),
    module!("cast", ["march"], []),
    module!("pixel_order", ["common"], ["WG_X", "WG_Y", "PIXEL_ORDER"]),
    module!("raycast", ["cast", "pixel_order"], []),
    module!("multipass", ["common", "skip"], []),
    module!("stages", ["multipass", "march"], []),
    module!("finished_rays", ["multipass"], []),
    module!("ray_setup", ["stages", "finished_rays"], []),
    module!("cull", ["multipass"], []),
    module!("intermediate", ["stages", "finished_rays"], []),
    module!("march_pass", ["stages", "finished_rays"], []),
    module!("project", ["common"], []),
    module!("fragment", ["cast", "stages", "project"], ["FRAG_COUNTERS"]),
    module!("fragment_march", ["fragment"], []),
    module!("fragment_march_early", ["fragment"], []),
    module!("peel_params", ["abi"], []),
    module!("peel", ["common", "peel_params"], []),
    module!("peel_raster", ["common", "project", "peel_params"], []),
    module!("limit", ["common", "pixel_order"], ["LIMIT_STAGE"]),
    module!("limit_copy", [], []),
];

pub fn module(name: &str) -> &'static Module {
    MODULES.iter().find(|m| m.name == name).unwrap_or_else(|| panic!("no WGSL module {name:?} in shaders::MODULES"))
}

/// A composed shader: its modules in order and their concatenated source.
#[derive(Debug, Clone)]
pub struct Composition {
    pub modules: Vec<&'static Module>,
    pub source: String,
}

impl Composition {
    /// `raycast+layers_tex`: the top module and the layer source, if any (the module label).
    pub fn name(&self) -> String {
        let top = self.modules.last().map_or("", |m| m.name);
        match self.modules.iter().find(|m| m.name.starts_with("layers_")) {
            Some(l) => format!("wgsl/{top}+{}", l.name),
            None => format!("wgsl/{top}"),
        }
    }
    pub fn declares(&self, constant: &str) -> bool {
        self.modules.iter().any(|m| m.overrides.contains(&constant))
    }
    /// The key's override constants that this shader declares.
    pub fn constants(&self, key: &FeatureKey) -> Vec<(&'static str, f64)> {
        key.constants().into_iter().filter(|(name, _)| self.declares(name)).collect()
    }
}

/// `top` and everything it imports, dependencies first, each once; `geometry` picks the layer
/// source.
pub fn compose(top: &str, geometry: bool) -> Composition {
    fn visit(name: &str, geometry: bool, out: &mut Vec<&'static Module>, path: &mut Vec<&'static str>) {
        let name = if name == LAYERS {
            if geometry {
                "layers_tex"
            } else {
                "layers_none"
            }
        } else {
            name
        };
        let m = module(name);
        if out.iter().any(|o| o.name == m.name) {
            return;
        }
        assert!(!path.contains(&m.name), "WGSL import cycle: {path:?} -> {}", m.name);
        path.push(m.name);
        for i in m.imports {
            visit(i, geometry, out, path);
        }
        path.pop();
        out.push(m);
    }
    let mut modules = Vec::new();
    visit(top, geometry, &mut modules, &mut Vec::new());
    let source = modules.iter().map(|m| m.source).collect::<Vec<_>>().join("\n");
    Composition { modules, source }
}

/// A compute stage: its entry module and entry point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Single-pass ray casting, `wgsl/raycast.wgsl` (through the layers on a geometry key).
    Raycast,
    /// Multi-pass: per-ray setup, `wgsl/ray_setup.wgsl`.
    RaySetup,
    /// Multi-pass: candidate list of the pass and its indirect arguments, `wgsl/cull.wgsl`.
    Cull,
    /// Multi-pass: the thesis's intermediate pass, `wgsl/intermediate.wgsl`.
    Intermediate,
    /// Multi-pass: the thesis's main pass, `wgsl/march_pass.wgsl`.
    MarchPass,
    /// Geometry: the depth peel, `wgsl/peel.wgsl` (scenes with meshes or clips only).
    Peel,
    /// Iso: indirect arguments of the deferred shading list, `wgsl/iso_shade.wgsl`.
    IsoArgs,
    /// Iso: the deferred shading pass over the listed pixels, `wgsl/iso_shade.wgsl`.
    IsoShade,
    /// Iso, `[render] compaction = false`: the shading pass over every pixel (each shades
    /// itself if the march listed it), to measure what the compacted list saves.
    IsoShadeAll,
}

impl Stage {
    /// The stages every frame without geometry may run, validated over `FeatureKey::all()`.
    pub const ALL: [Stage; 5] = [Stage::Raycast, Stage::RaySetup, Stage::Cull, Stage::Intermediate, Stage::MarchPass];

    /// The stages that differ in a geometry frame (`FeatureKey::geometry`), validated over
    /// `FeatureKey::all_geometry()`: the peel, and the stages that march through its layers.
    pub const GEOMETRY: [Stage; 5] = [Stage::Peel, Stage::Raycast, Stage::RaySetup, Stage::Intermediate, Stage::MarchPass];

    /// The stages an iso frame adds after its march (`iso::IsoResources`), validated over
    /// `FeatureKey::all()` like `ALL`.
    pub const ISO: [Stage; 3] = [Stage::IsoArgs, Stage::IsoShade, Stage::IsoShadeAll];

    pub fn entry_point(self) -> &'static str {
        match self {
            Stage::Peel => "peel",
            Stage::Raycast => "raycast",
            Stage::RaySetup => "ray_setup",
            Stage::Cull => "cull",
            Stage::Intermediate => "intermediate",
            Stage::MarchPass => "march_pass",
            Stage::IsoArgs => "iso_args",
            Stage::IsoShade => "iso_shade",
            Stage::IsoShadeAll => "iso_shade_all",
        }
    }
    /// The module holding the entry point.
    pub fn top(self) -> &'static str {
        match self {
            Stage::Raycast => "raycast",
            Stage::RaySetup => "ray_setup",
            Stage::Cull => "cull",
            Stage::Intermediate => "intermediate",
            Stage::MarchPass => "march_pass",
            Stage::Peel => "peel",
            Stage::IsoArgs | Stage::IsoShade | Stage::IsoShadeAll => "iso_shade",
        }
    }
    pub fn file(self) -> String {
        format!("wgsl/{}.wgsl", self.top())
    }
    /// Whether the stage marches rays, and so reads the peel's layers in a geometry frame.
    pub fn marches(self) -> bool {
        matches!(self, Stage::Raycast | Stage::RaySetup | Stage::Intermediate | Stage::MarchPass)
    }
    /// Bind groups the stage's pipeline layout has without geometry: 0 frame, 1 skip, 2
    /// multi-pass state, 3 the candidate lists' indirect arguments (only the cull writes those). With
    /// geometry the marching stages read the layers in group 3 (`peel::PeelResources`' layouts;
    /// the single-pass caster leaves group 2 empty) and the peel has its own 3 groups. The iso
    /// shading pass has group 0 only, its arguments stage group 1 (`iso::IsoResources`).
    pub fn group_count(self) -> usize {
        match self {
            Stage::IsoShade | Stage::IsoShadeAll => 1,
            Stage::IsoArgs => 2,
            Stage::Raycast => 2,
            Stage::Peel => 3,
            Stage::Cull => 4,
            _ => 3,
        }
    }
    /// The stage's shader for a frame with (`geometry`) or without layers.
    pub fn composition(self, geometry: bool) -> Composition {
        compose(self.top(), geometry && self.marches())
    }
    pub fn source(self, geometry: bool) -> String {
        self.composition(geometry).source
    }
    /// The key's override constants that this stage declares.
    pub fn constants(self, key: &FeatureKey) -> Vec<(&'static str, f64)> {
        self.composition(key.geometry).constants(key)
    }
}

/// Compute pipelines built on demand and kept for the backend's lifetime.
#[derive(Default)]
pub struct PipelineCache {
    /// By top module and whether the layer source is `layers_tex`.
    modules: HashMap<(&'static str, bool), wgpu::ShaderModule>,
    pipelines: HashMap<(Stage, FeatureKey, bool), wgpu::ComputePipeline>,
}

impl PipelineCache {
    /// The pipeline for `stage` specialised on `key` (whose `geometry` picks the layer
    /// source); `filterable` picks the bind-group layout variant (filtering sampler or not),
    /// which `layout` must match.
    pub fn get(
        &mut self,
        device: &wgpu::Device,
        stage: Stage,
        key: FeatureKey,
        filterable: bool,
        layout: &wgpu::PipelineLayout,
    ) -> &wgpu::ComputePipeline {
        // Called every frame for every stage: a cached pipeline costs one lookup; the WGSL is
        // composed and compiled only on a miss.
        let pipeline_key = (stage, key, filterable);
        if !self.pipelines.contains_key(&pipeline_key) {
            let layers = key.geometry && stage.marches();
            let comp = compose(stage.top(), layers);
            let module = self.modules.entry((stage.top(), layers)).or_insert_with(|| {
                device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(&comp.name()),
                    source: wgpu::ShaderSource::Wgsl(comp.source.clone().into()),
                })
            });
            let constants = comp.constants(&key);
            let label = format!("{}.{}", stage.entry_point(), key.label());
            let pipeline = device.make_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(layout),
                module,
                entry_point: Some(stage.entry_point()),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &constants,
                    zero_initialize_workgroup_memory: true,
                },
                cache: None,
            });
            self.pipelines.insert(pipeline_key, pipeline);
        }
        &self.pipelines[&pipeline_key]
    }

    pub fn len(&self) -> usize {
        self.pipelines.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pipelines.is_empty()
    }
}
