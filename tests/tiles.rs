//! Tile dispatch: every workgroup shape and pixel order of the single-pass compute ray caster
//! renders exactly the default's image and counts (each pixel's ray is the same computation;
//! only which invocation runs it changes), on an image whose sides no tile divides; the WGSL
//! of every tile validates; scene files set and check the tile.

mod common;
use common::*;
use volcast::backend::wgpu::shaders::Stage;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::layout::FeatureKey;
use volcast::scene::{PixelOrder, SkipMode, Tile};

#[test]
fn every_tile_shape_and_order_renders_the_default_image_exactly() {
    let mut b = WgpuBackend::new().unwrap();
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [24, 24, 24]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 45);
    sc.height = 37;
    for skip in [SkipMode::Ert, SkipMode::NnOmni] {
        sc.skip = skip;
        sc.tile = Tile::default();
        let reference = b.render_with(&sc, Readback::Full).unwrap();
        for size in Tile::SHAPES {
            for order in PixelOrder::ALL {
                sc.tile = Tile { size, order };
                let f = b.render_with(&sc, Readback::Full).unwrap();
                let what = format!("{} {}", skip.name(), sc.tile.label());
                // Bit-identical: the same ray per pixel, whichever invocation casts it.
                assert!(f.rgb == reference.rgb, "{what}: image differs");
                assert_eq!(f.counters, reference.counters, "{what}: counters");
            }
        }
    }
}

#[test]
fn every_tile_shape_and_order_validates_with_naga() {
    let src = Stage::Raycast.source(false);
    let module = naga::front::wgsl::parse_str(&src).unwrap();
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::all())
        .validate(&module)
        .unwrap();
    for size in Tile::SHAPES {
        for order in PixelOrder::ALL {
            let key = FeatureKey { tile: Tile { size, order }, ..FeatureKey::all()[0] };
            let mut constants = naga::back::PipelineConstants::default();
            for (name, value) in Stage::Raycast.constants(&key) {
                constants.insert(name.to_string(), value);
            }
            let (m, i) = naga::back::pipeline_constants::process_overrides(
                &module,
                &info,
                Some((naga::ShaderStage::Compute, "raycast")),
                &constants,
            )
            .unwrap_or_else(|e| panic!("{}: {e}", key.label()));
            let ep = m.entry_points.iter().find(|e| e.name == "raycast").unwrap();
            assert_eq!(ep.workgroup_size, [size[0], size[1], 1], "{}: @workgroup_size must follow the key", key.label());
            naga::back::spv::write_vec(&m, &i, &naga::back::spv::Options::default(), None).unwrap();
        }
    }
}

#[test]
fn scene_file_sets_the_tile_and_rejects_bad_ones() {
    let dir = tempfile::tempdir().unwrap();
    let write = |body: &str| {
        let p = dir.path().join("s.toml");
        std::fs::write(&p, format!("[volume]\nphantom = \"sphere\"\nsize = 8\n[render]\n{body}\n")).unwrap();
        volcast::Scene::from_file(&p)
    };
    let sc = write("tile = [32, 4]\npixel_order = \"morton\"").unwrap();
    assert_eq!(sc.tile, Tile { size: [32, 4], order: PixelOrder::Morton });
    assert_eq!(write("").unwrap().tile, Tile::default());
    let err = write("tile = [12, 8]").unwrap_err().to_string();
    assert!(err.contains("tile 12x8") && err.contains("powers of two"), "{err}");
    let err = write("pixel_order = \"hilbert\"").unwrap_err().to_string();
    assert!(err.contains("hilbert"), "{err}");
    assert_eq!(Tile::parse("16x8-linear"), Some(Tile { size: [16, 8], order: PixelOrder::Linear }));
    assert_eq!(Tile::parse("16x8"), Some(Tile { size: [16, 8], order: PixelOrder::Tile }));
    assert_eq!(Tile::parse("16x8-hilbert"), None);
}
