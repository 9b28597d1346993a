//! Tile dispatch: every workgroup shape and pixel order of the single-pass compute ray caster
//! renders exactly the default's image and counts (each pixel's ray is the same computation;
//! only which invocation runs it changes), on an image whose sides no tile divides; the WGSL
//! of every tile validates; scene files set and check the tile. The fetch-rate kernel of
//! `bench --limit` (wgsl/limit.wgsl) takes the ray caster's pixels and samples under every
//! tile, and its copy kernel copies every word.

use crate::common;
use common::tolerance::LIMIT_KERNEL_RAYCAST_MAX_DIFF;
use common::*;
use volcast::backend::wgpu::context::GpuContext;
use volcast::backend::wgpu::limit::{self, copy_bandwidth, copy_pattern_byte, run_limit, Fetch};
use volcast::backend::wgpu::shaders::Stage;
use volcast::backend::wgpu::{Readback, WgpuBackend};
use volcast::layout::FeatureKey;
use volcast::scene::{Filter, PixelOrder, SkipMode, Tile};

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
    let err = volcast::error::chain(&write("tile = [12, 8]").unwrap_err());
    assert!(err.contains("tile 12x8") && err.contains("powers of two"), "{err}");
    let err = volcast::error::chain(&write("pixel_order = \"hilbert\"").unwrap_err());
    assert!(err.contains("hilbert"), "{err}");
    assert_eq!(Tile::parse("16x8-linear"), Some(Tile { size: [16, 8], order: PixelOrder::Linear }));
    assert_eq!(Tile::parse("16x8"), Some(Tile { size: [16, 8], order: PixelOrder::Tile }));
    assert_eq!(Tile::parse("16x8-hilbert"), None);
}

/// The limit kernel is the ray caster with the loop's extras taken away, so what it measures is
/// the ray caster's own access pattern: at stage `fetch` it takes exactly the samples of `skip =
/// "none"`, and at stage `+termination` it renders `skip = "ert"`'s image and takes its samples,
/// under every tile shape and pixel order, both filters.
#[test]
fn fetch_limit_kernel_takes_the_ray_casters_samples_and_image() {
    let ctx = GpuContext::shared().unwrap();
    let mut b = WgpuBackend::with_context(ctx.clone()).unwrap();
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [24, 24, 24]).unwrap();
    let mut sc = scene(vol, look_from([1.1, 0.7, 1.4], 40.0), 45);
    sc.height = 37;
    for tile in
        [Tile::default(), Tile { size: [32, 4], order: PixelOrder::Morton }, Tile { size: [8, 8], order: PixelOrder::Linear }]
    {
        sc.tile = tile;
        for fetch in Fetch::ALL {
            sc.filter = if fetch == Fetch::Loads { Filter::Exact } else { Filter::Hardware };
            let what = format!("{} {}", tile.label(), fetch.name());
            sc.skip = SkipMode::None;
            let none = b.render_with(&sc, Readback::Full).unwrap();
            let r = run_limit(&ctx, &sc, fetch, limit::Stage::Fetch, &[], 0.0).unwrap();
            assert_eq!(r.samples, vec![none.counters.samples], "{what}: stage fetch against none");
            sc.skip = SkipMode::Ert;
            let ert = b.render_with(&sc, Readback::Full).unwrap();
            let r = run_limit(&ctx, &sc, fetch, limit::Stage::Terminate, &[], 0.0).unwrap();
            assert_eq!(r.samples, vec![ert.counters.samples], "{what}: stage +termination against ert");
            let worst = r
                .out
                .iter()
                .zip(&ert.rgb)
                .map(|(a, e)| (0..3).map(|c| (a[c] - e[c]).abs()).fold(0.0f32, f32::max))
                .fold(0.0f32, f32::max);
            assert!(worst <= LIMIT_KERNEL_RAYCAST_MAX_DIFF, "{what}: image differs from ert's by {worst}");
        }
    }
}

/// The copy kernel behind the bandwidth figure moves every word of its source (a pattern that
/// differs word to word), and the size is rounded down to whole 4 KiB.
#[test]
fn copy_kernel_copies_every_word() {
    let ctx = GpuContext::shared().unwrap();
    let (bw, got) = copy_bandwidth(&ctx, (1 << 20) + 5000, 1, true).unwrap();
    assert_eq!(bw.bytes, (1 << 20) + 4096);
    let got = got.unwrap();
    assert_eq!(got.len() as u64, bw.bytes);
    let bad = (0..bw.bytes).find(|&i| got[i as usize] != copy_pattern_byte(i));
    assert_eq!(bad, None, "first wrong byte");
    if ctx.timestamps {
        assert_eq!(bw.gpu_ms.len(), 1);
    }
}
