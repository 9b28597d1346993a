//! What only the wgpu half of embedded geometry has (docs/GEOMETRY.md, "wgpu"): the geometry
//! stages and the raster peel's shader under naga, `PeelParams`' layout against peel.wgsl, plain
//! frames on pipelines without the geometry key, the fragment path's refusal, and the raster
//! depth peel (`peel = "raster"`) against the CPU's exact layers within its coverage bound. The
//! claims wgpu shares with OpenCL (the compute peel against the CPU's exact layers, images
//! through layers and clips, plain scenes bit-identical, the too-many-clips refusal, wgpu
//! against OpenCL): tests/gpu_geometry.rs.
//!
//! Runs on lavapipe here (XDG_RUNTIME_DIR set). Images are small (<= 48x48) so the suite stays
//! fast on a 2-core CPU device.

use crate::common;
use common::geometry::*;
use common::tolerance::{GPU_CPU_EXACT_TOL, PEEL_DEPTH_TOL};
use common::*;
use glam::DVec3;
use volcast::backend::wgpu::shaders::Stage;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::compare::layer_diff;
use volcast::geometry::{shapes, Clip, Keep, Transform};
use volcast::layout::FeatureKey;
use volcast::scene::{Filter, SkipMode};
use volcast::Scene;

fn wgpu() -> WgpuBackend {
    WgpuBackend::new().unwrap_or_else(|e| panic!("these tests need a wgpu adapter: {e}"))
}

// ---------------------------------------------------------------- the shaders

#[test]
fn geometry_stages_validate_with_naga_for_every_geometry_key() {
    for stage in Stage::GEOMETRY {
        let src = stage.source(true);
        let module =
            naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&src)));
        let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {}", stage.file(), e.emit_to_string(&src)));
        for key in FeatureKey::all_geometry() {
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
    // The plain stages never declare the geometry constant: their pipelines are unchanged.
    assert!(!Stage::Raycast.composition(false).declares("CLIPS"));
    assert!(Stage::Raycast.composition(true).declares("CLIPS"));
}

/// The peel stage composes the generated PeelParams: naga's members and offsets are those of
/// `volcast::abi::PeelParams`.
#[test]
fn peel_stage_composes_the_generated_peel_params() {
    use volcast::abi::AbiStruct;
    let module = naga::front::wgsl::parse_str(&Stage::Peel.source(true)).unwrap();
    let ty = module.types.iter().find(|(_, t)| t.name.as_deref() == Some("PeelParams")).expect("PeelParams in peel.wgsl").1;
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("PeelParams is a struct") };
    let got: Vec<(String, u32)> = members.iter().map(|m| (m.name.clone().unwrap(), m.offset)).collect();
    let d = volcast::abi::PeelParams::DEF;
    let want: Vec<(String, u32)> = d.fields.iter().map(|f| (f.name.to_string(), f.offset as u32)).collect();
    assert_eq!(got, want);
    assert_eq!(*span as usize, d.size);
}

// ---------------------------------------------------------------- what stays as it was

/// Plain frames before and after a geometry frame run on pipelines whose key has no geometry
/// (raycast.wgsl, unchanged); the geometry frame's key has it. (That the plain frames are
/// bit-identical, and a clip keeping everything too: tests/gpu_geometry.rs.)
#[test]
fn plain_frames_around_a_geometry_frame_use_pipelines_without_the_geometry_key() {
    let mut b = wgpu();
    let mut sc = volume_scene(48);
    sc.filter = Filter::Exact;
    sc.skip = SkipMode::Ert;
    b.render_with(&sc, Readback::Full).unwrap();
    assert!(b.last_layers().unwrap().is_none(), "no geometry, no peel");
    assert!(!b.last_key.unwrap().geometry);
    let mut with = sc.clone();
    with.meshes = vec![shapes::icosphere(2, [0.2, 0.6, 0.9, 0.3]).unwrap()];
    b.render_with(&with, Readback::Full).unwrap();
    assert!(b.last_key.unwrap().geometry);
    b.render_with(&sc, Readback::Full).unwrap();
    assert!(b.last_layers().unwrap().is_none());
    assert!(!b.last_key.unwrap().geometry);
}

#[test]
fn fragment_geometry_is_refused_with_a_message() {
    // (Multi-pass geometry renders: tests/geometry_passes.rs; too many clips for the compute
    // peel: tests/gpu_geometry.rs.)
    let sc = around_scene();
    let e = volcast::error::chain(&wgpu().render_fragment(&sc, Readback::Full).expect_err("the fragment path has no layers yet"));
    assert!(e.contains("fragment") && e.contains("geometry"), "{e}");
}

// ---------------------------------------------------------------- raster depth peeling

/// Pixels whose layer counts (or layer colours) may differ between the raster peel and the
/// f64 reference: the rasteriser decides coverage in fixed point (vertices snapped to its
/// sub-pixel grid, 1/256 pixel on lavapipe) with the top-left rule, the reference by the
/// watertight test with its step rule. Shared edges stay watertight in both (each pixel centre
/// covered by exactly one of the two triangles), so only pixel centres within the snapping of
/// a silhouette edge (or of a triangle edge between two colours) may differ: a few per
/// hundred silhouette pixels. Bound: 1 % of the image plus two.
fn raster_layer_count_bound(pixels: usize) -> usize {
    pixels / 100 + 2
}

fn raster_wgpu() -> WgpuBackend {
    let mut b = wgpu();
    b.raster_peel = true;
    b
}

#[test]
fn raster_peel_depths_equal_cpu_within_the_coverage_bound() {
    for (what, sc) in [
        ("icosphere around the volume", around_scene()),
        ("intersecting meshes", intersecting_scene()),
        ("inside a closed mesh", inside_scene()),
    ] {
        let mut b = raster_wgpu();
        let (_, got) = frame_on(&mut b, &sc);
        let d = layer_diff(&got, &cpu_layers(&sc));
        let pixels = (sc.width * sc.height) as usize;
        eprintln!("raster {what}: {d:?}, {:?} layers peeled", b.last_raster_layers());
        assert!(d.compared > pixels / 4, "{what}: {d:?}");
        assert!(d.within(&PEEL_DEPTH_TOL, raster_layer_count_bound(pixels)), "{what}: {d:?}");
        assert!(d.color_mismatch <= raster_layer_count_bound(pixels), "{what}: {d:?}");
    }
    // A closed sphere has two layers: the third pass peels nothing and stops the peel.
    let mut b = raster_wgpu();
    frame_on(&mut b, &around_scene());
    assert_eq!(b.last_raster_layers(), Some(2));
}

#[test]
fn raster_peel_images_match_cpu_but_for_the_coverage_bound() {
    for (what, mut sc) in [
        ("icosphere around the volume", around_scene()),
        ("sphere and plane clip with a mesh", {
            let mut sc = volume_scene(40);
            sc.clips = vec![Clip::plane([0.3, 0.2, 1.0, -0.1], Keep::Outside).unwrap()];
            sc.meshes = vec![shapes::icosphere(2, [0.3, 0.9, 0.4, 0.2])
                .unwrap()
                .transformed(&Transform { scale: DVec3::splat(0.3), ..Transform::IDENTITY })
                .unwrap()];
            sc
        }),
    ] {
        sc.filter = Filter::Exact;
        let want = cpu(&sc);
        let (got, _) = frame_on(&mut raster_wgpu(), &sc);
        let pixels = (sc.width * sc.height) as usize;
        let over = volcast::compare::pixel_diffs(&got, &want).iter().filter(|&&e| e > GPU_CPU_EXACT_TOL.max).count();
        eprintln!("raster image {what}: {over} pixels over {}", GPU_CPU_EXACT_TOL.max);
        assert!(over <= raster_layer_count_bound(pixels), "{what}: {over} pixels differ");
    }
}

#[test]
fn raster_peel_shader_validates_with_naga() {
    let src = volcast::backend::wgpu::peel::raster_source();
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("peel_raster.wgsl: {}", e.emit_to_string(&src)));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap_or_else(|e| panic!("peel_raster.wgsl: {}", e.emit_to_string(&src)));
    for (stage, entry) in [
        (naga::ShaderStage::Vertex, "vs_peel"),
        (naga::ShaderStage::Fragment, "fs_peel"),
        (naga::ShaderStage::Compute, "resolve"),
    ] {
        let (m, i) = naga::back::pipeline_constants::process_overrides(&module, &info, Some((stage, entry)), &Default::default())
            .unwrap_or_else(|e| panic!("{entry}: overrides: {e}"));
        let words = naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None)
            .unwrap_or_else(|e| panic!("{entry}: SPIR-V: {e}"));
        assert!(words.len() > 100);
    }
}

#[test]
fn raster_peel_of_rays_tangent_to_a_cube_stays_within_the_coverage_bound() {
    // The compute peel's tangent test (rows and columns exactly along the cube's faces and
    // edges): the rasteriser's top-left rule decides those pixel centres, not the step rule,
    // so whole tangent rows may differ; each such row is a silhouette edge, and a face seen
    // edge-on yields no fragment in either.
    let cube = shapes::cuboid(DVec3::splat(-0.625), DVec3::splat(0.625), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let mut sc = scene(uniform_u8([16; 3], 0), ortho_from([-2.0, 0.0, 0.0], 2.0), 16);
    sc.meshes = vec![cube];
    let (_, got) = frame_on(&mut raster_wgpu(), &sc);
    let d = layer_diff(&got, &cpu_layers(&sc));
    eprintln!("raster tangent cube: {d:?}");
    // Rows at y = +-5/8 and columns at z = +-5/8 inside the face: at most 4 * 10 pixels.
    assert!(d.count_mismatch <= 40, "{d:?}");
    assert!(d.within(&PEEL_DEPTH_TOL, 40), "{d:?}");
}

#[test]
fn scene_file_peel_raster_selects_the_raster_peel_on_wgpu() {
    let d = tempfile::tempdir().unwrap();
    // A transparent quad through the middle of the box.
    std::fs::write(d.path().join("quad.obj"), "v -0.7 -0.7 0.1\nv 0.7 -0.7 0.1\nv 0.7 0.7 0.1\nv -0.7 0.7 0.1\nf 1 2 3 4\n")
        .unwrap();
    let text = |peel: &str| {
        format!(
            "[volume]\nphantom = \"marschner-lobb\"\nsize = [12, 12, 12]\n[camera]\neye = [1.1, 0.8, 1.3]\n[image]\nsize = [24, 24]\n\
             [render]\npeel = \"{peel}\"\n[[mesh]]\npath = \"quad.obj\"\ncolor = [0.9, 0.4, 0.1, 0.3]\n"
        )
    };
    let p = d.path().join("s.toml");
    std::fs::write(&p, text("raster")).unwrap();
    let sc = Scene::from_file(&p).unwrap();
    assert_eq!(sc.peel, volcast::scene::Peel::Raster);
    let mut b = wgpu();
    let (f, got) = frame_on(&mut b, &sc);
    assert_eq!(b.last_raster_layers(), Some(1), "one quad: one layer, then a pass that peels nothing");
    let dl = layer_diff(&got, &cpu_layers(&sc));
    assert!(dl.within(&PEEL_DEPTH_TOL, raster_layer_count_bound(24 * 24)), "{dl:?}");
    assert_finite(&f, "raster scene file");
    // The default is the compute peel.
    std::fs::write(&p, text("compute")).unwrap();
    let sc = Scene::from_file(&p).unwrap();
    frame_on(&mut b, &sc);
    assert_eq!(b.last_raster_layers(), None);
    std::fs::write(&p, text("scanline")).unwrap();
    let e = volcast::error::chain(&Scene::from_file(&p).expect_err("unknown peel"));
    assert!(e.contains("s.toml") && e.contains("scanline"), "{e}");
}
