//! Shader permutations and shared layouts: every stage under every feature key parses,
//! validates, specialises and compiles to SPIR-V with naga; the `#[repr(C)]` twins in
//! layout.rs match the WGSL structs member by member; the device builds one pipeline per key.

mod common;
use std::mem::{offset_of, size_of};
use volcast::backend::wgpu::shaders::Stage;
use volcast::backend::wgpu::WgpuBackend;
use volcast::backend::Backend;
use volcast::layout::{FeatureKey, RaycastParams, WgCounters};

fn parse(stage: Stage) -> (naga::Module, naga::valid::ModuleInfo) {
    let module = naga::front::wgsl::parse_str(&stage.source())
        .unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&stage.source())));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&stage.source())));
    (module, info)
}

#[test]
fn every_stage_permutation_validates_with_naga() {
    for stage in Stage::ALL {
        let (module, info) = parse(stage);
        for key in FeatureKey::all() {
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

#[test]
fn raycast_params_layout_matches_wgsl() {
    let (module, _) = parse(Stage::Raycast);
    let (members, span) = wgsl_struct(&module, "Params");
    let rust = [
        ("focus", offset_of!(RaycastParams, focus)),
        ("right", offset_of!(RaycastParams, right)),
        ("up", offset_of!(RaycastParams, up)),
        ("forward", offset_of!(RaycastParams, forward)),
        ("box_min", offset_of!(RaycastParams, box_min)),
        ("box_max", offset_of!(RaycastParams, box_max)),
        ("background", offset_of!(RaycastParams, background)),
        ("norm", offset_of!(RaycastParams, norm)),
        ("dims", offset_of!(RaycastParams, dims)),
        ("image", offset_of!(RaycastParams, image)),
    ];
    let rust: Vec<(String, u32)> = rust.iter().map(|(n, o)| (n.to_string(), *o as u32)).collect();
    assert_eq!(members, rust);
    assert_eq!(span as usize, size_of::<RaycastParams>());
}

#[test]
fn wg_counters_layout_matches_wgsl() {
    let (module, _) = parse(Stage::Raycast);
    let (members, span) = wgsl_struct(&module, "WgCounters");
    let rust: Vec<(String, u32)> = [
        ("rays", offset_of!(WgCounters, rays)),
        ("hits", offset_of!(WgCounters, hits)),
        ("samples", offset_of!(WgCounters, samples)),
        ("terminated", offset_of!(WgCounters, terminated)),
    ]
    .iter()
    .map(|(n, o)| (n.to_string(), *o as u32))
    .collect();
    assert_eq!(members, rust);
    assert_eq!(span as usize, size_of::<WgCounters>());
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
            for passes in [volcast::scene::Passes::Single, volcast::scene::Passes::Multi] {
                sc.passes = passes;
                b.render(&sc).unwrap();
                assert_eq!(b.last_key, Some(*key));
            }
        }
        if round == 0 {
            // One single-pass pipeline and seven multi-pass stages per key.
            after_first = b.pipeline_count();
            assert_eq!(after_first, keys.len() * 8);
        } else {
            assert_eq!(b.pipeline_count(), after_first, "the second round must reuse every pipeline");
        }
    }
}

/// Checks a WGSL struct of `stage` against Rust (name, offset) pairs and size.
fn check_layout(stage: Stage, wgsl_name: &str, rust: &[(&str, usize)], size: usize) {
    let (module, _) = parse(stage);
    let (members, span) = wgsl_struct(&module, wgsl_name);
    let rust: Vec<(String, u32)> = rust.iter().map(|(n, o)| (n.to_string(), *o as u32)).collect();
    assert_eq!(members, rust, "{wgsl_name}");
    assert_eq!(span as usize, size, "{wgsl_name} size");
}

#[test]
fn multipass_layouts_match_wgsl() {
    use volcast::layout::{DispatchArgs, PassFrame, RayState, SkipParams};
    check_layout(
        Stage::Intermediate,
        "SkipParams",
        &[("cells", offset_of!(SkipParams, cells)), ("blocks", offset_of!(SkipParams, blocks)), ("misc", offset_of!(SkipParams, misc))],
        size_of::<SkipParams>(),
    );
    check_layout(
        Stage::MarchPass,
        "RayState",
        &[
            ("rgb", offset_of!(RayState, rgb)),
            ("trans", offset_of!(RayState, trans)),
            ("span", offset_of!(RayState, span)),
            ("max_s", offset_of!(RayState, max_s)),
            ("flags", offset_of!(RayState, flags)),
            ("next", offset_of!(RayState, next)),
            ("count", offset_of!(RayState, count)),
            ("resume", offset_of!(RayState, resume)),
            ("main_pass", offset_of!(RayState, main_pass)),
        ],
        size_of::<RayState>(),
    );
    check_layout(
        Stage::Cull,
        "PassFrame",
        &[
            ("pass_index", offset_of!(PassFrame, pass_index)),
            ("list_len", offset_of!(PassFrame, list_len)),
            ("main_len", offset_of!(PassFrame, main_len)),
            ("terminated", offset_of!(PassFrame, terminated)),
        ],
        size_of::<PassFrame>(),
    );
    check_layout(
        Stage::ListArgs,
        "DispatchArgs",
        &[("list_args", offset_of!(DispatchArgs, list_args)), ("main_args", offset_of!(DispatchArgs, main_args))],
        size_of::<DispatchArgs>(),
    );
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
        assert_eq!(src.contains("/*EARLY_DEPTH_TEST*/"), !early, "the marker must be replaced exactly when forced");
        let (module, info) = parse_source("wgsl/fragment.wgsl", &src);
        for stage in FragStage::ALL {
            let entries = [(naga::ShaderStage::Vertex, Some(stage.vertex_entry())), (naga::ShaderStage::Fragment, stage.fragment_entry())];
            for key in FeatureKey::all() {
                let mut constants = naga::back::PipelineConstants::default();
                for (name, value) in fragment::constants(&key) {
                    constants.insert(name.to_string(), value);
                }
                for (shader_stage, entry) in entries {
                    let Some(entry) = entry else { continue };
                    let (m, i) = naga::back::pipeline_constants::process_overrides(&module, &info, Some((shader_stage, entry)), &constants)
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
fn frag_pass_layout_matches_wgsl() {
    use volcast::layout::FragPass;
    let (module, _) = parse_source("wgsl/fragment.wgsl", &volcast::backend::wgpu::fragment::source(false));
    let (members, span) = wgsl_struct(&module, "FragPass");
    let rust: Vec<(String, u32)> = [
        ("index", offset_of!(FragPass, index)),
        ("passes", offset_of!(FragPass, passes)),
        ("margin", offset_of!(FragPass, margin)),
        ("pad", offset_of!(FragPass, pad)),
    ]
    .iter()
    .map(|(n, o)| (n.to_string(), *o as u32))
    .collect();
    assert_eq!(members, rust);
    assert_eq!(span as usize, size_of::<FragPass>());
    let src = volcast::backend::wgpu::fragment::source(false);
    assert!(src.contains(&format!("const COUNTER_SLOTS: u32 = {}u;", volcast::layout::FRAG_COUNTER_SLOTS)));
}
