//! Shader permutations and shared layouts: every stage under every feature key parses,
//! validates, specialises and compiles to SPIR-V with naga; the composition mechanism puts
//! every import before its user once, picks the layer source, and each module's declared
//! overrides are the ones naga finds; the `#[repr(C)]` twins in layout.rs match the WGSL
//! structs member by member; the device builds one pipeline per key.

use crate::common;
use std::mem::{offset_of, size_of};
use volcast::backend::wgpu::shaders::{compose, Composition, Stage, MODULES};
use volcast::backend::wgpu::WgpuBackend;
use volcast::backend::Backend;
use volcast::layout::FeatureKey;

fn parse(stage: Stage) -> (naga::Module, naga::valid::ModuleInfo) {
    parse_source(&stage.file(), &stage.source(false))
}

#[test]
fn every_stage_permutation_validates_with_naga() {
    for stage in Stage::ALL.into_iter().chain(Stage::ISO) {
        let (module, info) = parse(stage);
        for key in FeatureKey::all() {
            assert!(!key.geometry);
            let mut constants = naga::back::PipelineConstants::default();
            for (name, value) in stage.constants(&key) {
                constants.insert(name.to_string(), value);
            }
            let (m, i) = naga::back::pipeline_constants::process_overrides(
                &module,
                &info,
                Some((naga::ShaderStage::Compute, stage.entry_point())),
                &constants,
            )
            .unwrap_or_else(|e| panic!("{} {}: overrides: {e}", stage.file(), key.label()));
            let words = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None)
                .unwrap_or_else(|e| panic!("{} {}: SPIR-V: {e}", stage.file(), key.label()));
            assert!(words.len() > 100);
        }
    }
}

/// Member names and byte offsets of WGSL struct `name`, with its size.
fn wgsl_struct(module: &naga::Module, name: &str) -> (Vec<(String, u32)>, u32) {
    for (_, ty) in module.types.iter() {
        if ty.name.as_deref() == Some(name) {
            if let naga::TypeInner::Struct { members, span } = &ty.inner {
                return (members.iter().map(|m| (m.name.clone().unwrap_or_default(), m.offset)).collect(), *span);
            }
        }
    }
    panic!("struct {name} not found in WGSL");
}

/// Every struct of `volcast::abi`, as naga lays out the generated wgsl/abi.wgsl, has the Rust
/// struct's members at the Rust offsets, and its size.
#[test]
fn every_abi_struct_matches_naga_layout() {
    let (module, _) = parse_source("wgsl/abi.wgsl", volcast::backend::wgpu::shaders::module("abi").source);
    for d in volcast::abi::STRUCTS {
        let (members, span) = wgsl_struct(&module, d.gpu);
        let rust: Vec<(String, u32)> = d.fields.iter().map(|f| (f.name.to_string(), f.offset as u32)).collect();
        assert_eq!(members, rust, "{}", d.rust);
        assert_eq!(span as usize, d.size, "{} size", d.rust);
    }
}

/// The stages see the generated structs: the composed single-pass caster holds `Params` and
/// `WgCounters` as abi.wgsl declares them.
#[test]
fn stages_compose_the_generated_structs() {
    let (module, _) = parse(Stage::Raycast);
    for name in ["Params", "WgCounters", "ShadeParams"] {
        let d = volcast::abi::STRUCTS.iter().find(|d| d.gpu == name).unwrap();
        let (members, span) = wgsl_struct(&module, name);
        assert_eq!(members.len(), d.fields.len(), "{name}");
        assert_eq!(span as usize, d.size, "{name}");
    }
}

#[test]
fn each_feature_key_compiles_one_cached_pipeline() {
    let mut b = WgpuBackend::new().expect("wgpu adapter");
    let mut sc = common::scene(common::hashed_u8([4, 4, 4]), common::look_from([1.0, 1.0, 1.5], 40.0), 8);
    let keys = FeatureKey::all();
    let mut after_first = 0;
    for round in 0..2 {
        for key in &keys {
            sc.mode = key.mode;
            sc.filter = key.filter;
            sc.skip = key.skip;
            // The view's rays all point to -x, -y, -z, so `frame` binds one octant map.
            sc.octant_bind = match key.octant {
                volcast::layout::OctantLookup::Switch => volcast::scene::OctantBind::Ray,
                volcast::layout::OctantLookup::Bound => volcast::scene::OctantBind::Frame,
                volcast::layout::OctantLookup::Atlas => volcast::scene::OctantBind::Atlas,
            };
            light_like(&mut sc, key);
            for passes in [volcast::scene::Passes::Single, volcast::scene::Passes::Multi] {
                sc.passes = passes;
                b.render(&sc).unwrap();
                assert_eq!(b.last_key, Some(*key));
            }
        }
        if round == 0 {
            // One single-pass pipeline and the multi-pass stages (setup, cull, intermediate,
            // main) per key, and an iso key's two shading stages (the same for single and
            // multi-pass).
            after_first = b.pipeline_count();
            let iso = keys.iter().filter(|k| k.mode == volcast::scene::Mode::Iso).count();
            assert_eq!(after_first, keys.len() * Stage::ALL.len() + iso * 2);
        } else {
            assert_eq!(b.pipeline_count(), after_first, "the second round must reuse every pipeline");
        }
    }
}

/// Gives `sc` the lighting and iso-surfaces `key` was made for (its `FeatureKey::of` is `key`).
fn light_like(sc: &mut volcast::scene::Scene, key: &FeatureKey) {
    use volcast::scene::lighting::{IsoSurface, Light};
    use volcast::scene::{Mode, Shading};
    let lit = key.lights > 0 && key.mode == Mode::Composite;
    sc.shading = (lit || key.mode == Mode::Iso).then(|| Shading { gradient: key.gradient, ..Shading::default() });
    sc.lights = if key.lights > 1 { vec![Light::headlight(); key.lights as usize] } else { Vec::new() };
    sc.iso = if key.mode == Mode::Iso { vec![IsoSurface { value: 0.5, color: [1.0; 3], opacity: 1.0 }] } else { Vec::new() };
    // The accuracy options the key compiles in (docs/ACCURACY.md).
    sc.jitter = volcast::scene::Jitter { on: key.jitter, seed: 1 };
    sc.integration = if key.preint { volcast::scene::Integration::Preintegrated } else { volcast::scene::Integration::Midpoint };
}

#[test]
fn iso_layouts_match_wgsl() {
    use volcast::backend::wgpu::iso::{IsoHit, IsoListHeader};
    let hit = [
        ("rgb", offset_of!(IsoHit, rgb)),
        ("trans", offset_of!(IsoHit, trans)),
        ("t", offset_of!(IsoHit, t)),
        ("k", offset_of!(IsoHit, k)),
        ("listed", offset_of!(IsoHit, listed)),
        ("pad", offset_of!(IsoHit, pad)),
    ];
    check_layout(Stage::IsoShade, "IsoHit", &hit, size_of::<IsoHit>());
    // The list's header, then the ids (a runtime array: the struct's span is the header's).
    let (module, _) = parse(Stage::IsoShade);
    let (members, _) = wgsl_struct(&module, "IsoList");
    let header: Vec<(String, u32)> = [
        ("len", offset_of!(IsoListHeader, len)),
        ("surfaces", offset_of!(IsoListHeader, surfaces)),
        ("pad0", offset_of!(IsoListHeader, pad)),
        ("pad1", offset_of!(IsoListHeader, pad) + 4),
        ("ids", size_of::<IsoListHeader>()),
    ]
    .iter()
    .map(|(n, o)| (n.to_string(), *o as u32))
    .collect();
    assert_eq!(members, header);
}

/// Checks a WGSL struct of `stage` against Rust (name, offset) pairs and size.
fn check_layout(stage: Stage, wgsl_name: &str, rust: &[(&str, usize)], size: usize) {
    let (module, _) = parse(stage);
    let (members, span) = wgsl_struct(&module, wgsl_name);
    let rust: Vec<(String, u32)> = rust.iter().map(|(n, o)| (n.to_string(), *o as u32)).collect();
    assert_eq!(members, rust, "{wgsl_name}");
    assert_eq!(span as usize, size, "{wgsl_name} size");
}

fn parse_source(name: &str, src: &str) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = naga::front::wgsl::parse_str(src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
    (module, info)
}

/// The raster path: every vertex and fragment entry point, under every feature key, with and
/// without the forced early depth test, specialises and compiles to SPIR-V.
#[test]
fn every_fragment_stage_permutation_validates_with_naga() {
    use volcast::backend::wgpu::fragment::{self, FragStage};
    for early in [false, true] {
        let src = fragment::source(early);
        let (module, info) = parse_source("wgsl/fragment.wgsl", &src);
        // The forced early depth test comes from the entry module composed in, not a patch.
        let main = module.entry_points.iter().find(|e| e.name == "fs_march").expect("fs_march");
        assert_eq!(main.early_depth_test.is_some(), early, "fs_march forces the early depth test exactly when asked");
        for stage in FragStage::ALL {
            let entries =
                [(naga::ShaderStage::Vertex, Some(stage.vertex_entry())), (naga::ShaderStage::Fragment, stage.fragment_entry())];
            for key in FeatureKey::all() {
                let mut constants = naga::back::PipelineConstants::default();
                for (name, value) in fragment::constants(&key) {
                    constants.insert(name.to_string(), value);
                }
                for (shader_stage, entry) in entries {
                    let Some(entry) = entry else { continue };
                    let (m, i) = naga::back::pipeline_constants::process_overrides(
                        &module,
                        &info,
                        Some((shader_stage, entry)),
                        &constants,
                    )
                    .unwrap_or_else(|e| panic!("{entry} {}: overrides: {e}", key.label()));
                    let words = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None)
                        .unwrap_or_else(|e| panic!("{entry} {}: SPIR-V: {e}", key.label()));
                    assert!(words.len() > 100);
                }
            }
        }
    }
}

#[test]
fn frag_counter_slots_match_rust() {
    let src = volcast::backend::wgpu::fragment::source(false);
    assert!(src.contains(&format!("const COUNTER_SLOTS: u32 = {}u;", volcast::layout::FRAG_COUNTER_SLOTS)));
}

/// Every composition the backends build: the stages with and without layers, the fragment
/// path with and without the forced early depth test, the raster peel.
fn all_compositions() -> Vec<(String, Composition)> {
    let mut v = Vec::new();
    for stage in Stage::ALL.iter().chain(&Stage::GEOMETRY).chain(&Stage::ISO) {
        for geometry in [false, true] {
            v.push((format!("{} geometry={geometry}", stage.entry_point()), stage.composition(geometry)));
        }
    }
    for early in [false, true] {
        v.push((format!("fragment early={early}"), volcast::backend::wgpu::fragment::composition(early)));
    }
    v.push(("peel_raster".into(), compose("peel_raster", false)));
    v.push(("gradient".into(), compose("gradient", false)));
    v.push(("preint_build".into(), compose("preint_build", false)));
    for stage in ["skip_minmax", "skip_classify", "skip_blocks", "skip_edt", "skip_pack", "skip_view", "limit", "limit_copy"] {
        v.push((stage.into(), compose(stage, false)));
    }
    v
}

/// `bench --limit`'s kernels: the fetch-rate kernel under every stage and both fetches (and a
/// non-default tile), and the copy kernel, validate and compile to SPIR-V.
#[test]
fn limit_kernels_validate_for_every_stage_and_fetch() {
    use volcast::backend::wgpu::limit::{Fetch, Stage as LimitStage};
    let c = compose("limit", false);
    let (module, info) = parse_source("wgsl/limit.wgsl", &c.source);
    for stage in LimitStage::ALL {
        for fetch in Fetch::ALL {
            let mut constants = naga::back::PipelineConstants::default();
            constants.insert("LIMIT_STAGE".into(), stage as u32 as f64);
            constants.insert("EXACT_FILTER".into(), if fetch == Fetch::Loads { 1.0 } else { 0.0 });
            constants.insert("WG_X".into(), 32.0);
            constants.insert("WG_Y".into(), 4.0);
            let what = format!("limit {} {}", stage.name(), fetch.name());
            let (m, i) = naga::back::pipeline_constants::process_overrides(
                &module,
                &info,
                Some((naga::ShaderStage::Compute, "fetch_limit")),
                &constants,
            )
            .unwrap_or_else(|e| panic!("{what}: {e}"));
            let ep = m.entry_points.iter().find(|e| e.name == "fetch_limit").expect("entry point");
            assert_eq!(ep.workgroup_size, [32, 4, 1], "{what}: the tile sets the workgroup");
            naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None)
                .unwrap_or_else(|e| panic!("{what}: SPIR-V: {e}"));
        }
    }
    let c = compose("limit_copy", false);
    let (module, info) = parse_source("wgsl/limit_copy.wgsl", &c.source);
    let words = naga::back::spv::write_vec(&module, &info, &naga::back::spv::Options::default(), None).expect("SPIR-V");
    assert!(words.len() > 50);
}

#[test]
fn composition_puts_every_import_in_front_of_its_user_once() {
    for (what, c) in all_compositions() {
        let names: Vec<&str> = c.modules.iter().map(|m| m.name).collect();
        for (k, m) in c.modules.iter().enumerate() {
            assert_eq!(names.iter().filter(|n| **n == m.name).count(), 1, "{what}: {} twice in {names:?}", m.name);
            for import in m.imports {
                let import = if *import == volcast::backend::wgpu::shaders::LAYERS {
                    names.iter().copied().find(|n| n.starts_with("layers_")).expect("a layer source")
                } else {
                    import
                };
                let at = names.iter().position(|n| *n == import).unwrap_or_else(|| panic!("{what}: {import} missing"));
                assert!(at < k, "{what}: {import} must come before {} in {names:?}", m.name);
            }
        }
        assert!(names.iter().filter(|n| n.starts_with("layers_")).count() <= 1, "{what}: one layer source at most");
    }
    // Every module is used by some composition.
    let used: Vec<&str> =
        all_compositions().iter().flat_map(|(_, c)| c.modules.iter().map(|m| m.name).collect::<Vec<_>>()).collect();
    for m in MODULES {
        assert!(used.contains(&m.name), "module {} is in the table but no stage uses it", m.name);
    }
}

#[test]
fn only_the_marching_stages_of_a_geometry_frame_read_the_layers() {
    for stage in Stage::ALL {
        for geometry in [false, true] {
            let names: Vec<&str> = stage.composition(geometry).modules.iter().map(|m| m.name).collect();
            let tex = names.contains(&"layers_tex");
            assert_eq!(tex, geometry && stage.marches(), "{} geometry={geometry}: {names:?}", stage.entry_point());
            // A plain composition binds nothing in group 3 but the cull's list arguments.
            if !tex {
                let (module, _) = parse_source(&stage.file(), &stage.source(geometry));
                let in_group3 =
                    module.global_variables.iter().filter(|(_, g)| g.binding.as_ref().is_some_and(|b| b.group == 3)).count();
                let control = matches!(stage, Stage::Cull);
                assert_eq!(in_group3, usize::from(control), "{} geometry={geometry}", stage.entry_point());
            }
        }
    }
}

#[test]
fn each_module_declares_exactly_the_overrides_naga_finds() {
    for (what, c) in all_compositions() {
        let (module, _) = parse_source(&what, &c.source);
        let mut found: Vec<String> = module.overrides.iter().filter_map(|(_, o)| o.name.clone()).collect();
        let mut declared: Vec<String> = c.modules.iter().flat_map(|m| m.overrides.iter().map(|o| o.to_string())).collect();
        found.sort();
        declared.sort();
        assert_eq!(found, declared, "{what}: the module table's overrides must be the shader's");
    }
}

#[test]
fn peel_raster_composes_the_generated_peel_structs() {
    use volcast::layout::{PeelParams, RasterPass};
    let (module, _) = parse_source("wgsl/peel_raster.wgsl", &compose("peel_raster", false).source);
    // The one declaration of each reaches the raster resolve.
    for (name, size) in [("RasterPass", size_of::<RasterPass>()), ("PeelParams", size_of::<PeelParams>())] {
        let (_, span) = wgsl_struct(&module, name);
        assert_eq!(span as usize, size, "{name}");
    }
}

#[test]
fn gradient_build_validates_and_its_params_match_wgsl() {
    use volcast::backend::wgpu::gradient::GradientParams;
    let c = compose("gradient", false);
    let (module, _) = parse_source("wgsl/gradient.wgsl", &c.source);
    let (members, span) = wgsl_struct(&module, "GradientParams");
    let rust: Vec<(String, u32)> = [("dims", offset_of!(GradientParams, dims)), ("norm", offset_of!(GradientParams, norm))]
        .iter()
        .map(|(n, o)| (n.to_string(), *o as u32))
        .collect();
    assert_eq!(members, rust);
    assert_eq!(span as usize, size_of::<GradientParams>());
}

#[test]
fn preint_build_validates_and_its_params_match_wgsl() {
    use volcast::backend::wgpu::preint::PreintParams;
    let c = compose("preint_build", false);
    let (module, _) = parse_source("wgsl/preint_build.wgsl", &c.source);
    let (members, span) = wgsl_struct(&module, "PreintParams");
    let rust: Vec<(String, u32)> = [("info", offset_of!(PreintParams, info)), ("side", offset_of!(PreintParams, side))]
        .iter()
        .map(|(n, o)| (n.to_string(), *o as u32))
        .collect();
    assert_eq!(members, rust);
    assert_eq!(span as usize, size_of::<PreintParams>());
}

#[test]
fn skip_build_stages_validate_and_their_params_match_wgsl() {
    use volcast::backend::wgpu::skip_build::{SkipBuildParams, CAP, MAX_LINE};
    for stage in ["skip_minmax", "skip_classify", "skip_blocks", "skip_edt", "skip_pack", "skip_view"] {
        let c = compose(stage, false);
        let (module, info) = parse_source(&format!("wgsl/{stage}.wgsl"), &c.source);
        let words = naga::back::spv::write_vec(&module, &info, &naga::back::spv::Options::default(), None)
            .unwrap_or_else(|e| panic!("{stage}: SPIR-V: {e}"));
        assert!(words.len() > 100, "{stage}");
        let (members, span) = wgsl_struct(&module, "SkipBuildParams");
        let rust: Vec<(String, u32)> = [
            ("cells", offset_of!(SkipBuildParams, cells)),
            ("dims", offset_of!(SkipBuildParams, dims)),
            ("pass_info", offset_of!(SkipBuildParams, pass_info)),
            ("extra", offset_of!(SkipBuildParams, extra)),
            ("pack", offset_of!(SkipBuildParams, pack)),
            ("cone", offset_of!(SkipBuildParams, cone)),
            ("cone_margin", offset_of!(SkipBuildParams, cone_margin)),
        ]
        .iter()
        .map(|(n, o)| (n.to_string(), *o as u32))
        .collect();
        assert_eq!(members, rust, "{stage}");
        assert_eq!(span as usize, size_of::<SkipBuildParams>(), "{stage}");
    }
    // The Rust twins of the shaders' constants.
    assert!(compose("skip_edt", false).source.contains(&format!("const MAX_LINE: u32 = {MAX_LINE}u;")));
    assert!(compose("skip_edt", false).source.contains(&format!("var<private> stack: array<u32, {MAX_LINE}>;")));
    assert!(compose("skip_pack", false).source.contains(&format!("const CAP: u32 = {CAP}u;")));
}
