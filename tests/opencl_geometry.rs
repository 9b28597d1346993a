//! What only the OpenCL half of embedded geometry has (docs/GEOMETRY.md, "OpenCL"): a plain
//! program built without GEOMETRY, holding no geometry kernel, and multi-pass geometry (naive
//! and compacted dispatch) against single pass. The claims OpenCL shares with wgpu (its peel
//! against the CPU's exact layers, images through layers and clips, plain scenes bit-identical,
//! the refusals): tests/gpu_geometry.rs. Skip modes and per-section counts against the CPU:
//! tests/geometry_passes.rs.
//!
//! Needs an OpenCL platform (PoCL is enough). Images are small (<= 48x48) so the suite stays
//! fast on a 2-core CPU device.

use crate::common;
use common::geometry::*;
use common::tolerance::OPENCL_MULTI_VS_SINGLE_GEOMETRY_TOL;
use common::*;
use volcast::backend::opencl::{build_options, geometry_build_options, program_source, OpenClBackend};
use volcast::backend::Backend;
use volcast::compare::diff;
use volcast::geometry::{shapes, Clip, Keep};
use volcast::layout::FeatureKey;
use volcast::scene::{Filter, Passes, SkipMode};

fn opencl() -> OpenClBackend {
    OpenClBackend::new(None).unwrap_or_else(|e| panic!("these tests need an OpenCL device: {e}"))
}

/// A scene without geometry is built from options without GEOMETRY, into a program that holds
/// `raycast` and no geometry kernel; with geometry the program holds `peel` and `raycast`,
/// the same single-pass kernel compiled with its layer arguments (one name in WGSL and OpenCL). (That its frames are bit-identical around a geometry frame:
/// tests/gpu_geometry.rs.)
#[test]
fn the_plain_program_is_built_without_geometry_and_holds_no_geometry_kernel() {
    let mut cl = opencl();
    let mut sc = volume_scene(48);
    sc.filter = Filter::Exact;
    sc.skip = SkipMode::Ert;
    cl.render(&sc).unwrap();
    assert!(cl.last_layers().unwrap().is_none(), "no geometry, no peel");
    // Its program is built from options without GEOMETRY and holds no geometry kernel.
    let key = FeatureKey::of(&sc).untiled();
    assert!(!build_options(&key).contains("GEOMETRY"));
    let plain = cl.build_source(&program_source(), &build_options(&key), "plain").unwrap();
    let names = |p: &ocl::Program| match p.info(ocl::enums::ProgramInfo::KernelNames) {
        Ok(ocl::enums::ProgramInfoResult::KernelNames(n)) => n,
        other => panic!("kernel names: {other:?}"),
    };
    let plain_names = names(&plain);
    assert!(plain_names.contains("raycast") && !plain_names.contains("peel"), "{plain_names}");
    let geo = cl.build_source(&program_source(), &geometry_build_options(&key), "geometry").unwrap();
    assert!(names(&geo).contains("peel") && names(&geo).contains("raycast"));
}

/// Multi-pass through geometry runs the single-pass rays' decisions, spread over passes: the
/// same image (skipped samples are invisible, so only float rounding could differ), the same
/// rays, hits and terminations, and without skipping the same samples. An opaque quad inside
/// the volume ends most rays (finished through their surface in a main or an intermediate
/// stage), a transparent one in front of it and a clip plane cut segments mid-pass. Naive
/// dispatch (every ray checks itself) and compaction (work lists) differ only in launches:
/// images and every count agree bit for bit.
#[test]
fn multi_pass_geometry_renders_the_single_pass_image_naive_or_compacted() {
    let mut sc = volume_scene(40);
    sc.filter = Filter::Exact;
    sc.samples_per_pass = 6;
    let quad = |z: f64, c: [f64; 4]| shapes::rectangle(v3([-0.7, -0.7, z]), v3([1.4, 0.0, 0.0]), v3([0.0, 1.4, 0.0]), c).unwrap();
    sc.meshes = vec![quad(-0.1, [0.1, 0.9, 0.3, 1.0]), quad(0.2, [0.9, 0.5, 0.1, 0.25])];
    sc.clips = vec![Clip::plane([1.0, 0.4, 0.0, -0.2], Keep::Inside).unwrap()];
    sc.layers = 4;
    let tol = OPENCL_MULTI_VS_SINGLE_GEOMETRY_TOL;
    let mut cl = opencl();
    for skip in [SkipMode::None, SkipMode::Ert, SkipMode::NnOmni] {
        sc.skip = skip;
        sc.passes = Passes::Single;
        let single = cl.render(&sc).unwrap();
        assert!(single.layers.is_empty(), "{}: a single-pass frame has no section counts", skip.name());
        sc.passes = Passes::Multi;
        sc.compaction = Some(true);
        let compacted = cl.render(&sc).unwrap();
        sc.compaction = Some(false);
        let naive = cl.render(&sc).unwrap();
        let what = format!("multi-pass {}", skip.name());
        assert_finite(&compacted, &what);
        let d = diff(&compacted, &single, &tol);
        assert!(d.within(&tol), "{what} vs single pass: {d:?}");
        let (m, s) = (&compacted.counters, &single.counters);
        assert_eq!((m.rays, m.hits, m.terminated), (s.rays, s.hits, s.terminated), "{what}: rays, hits, terminated");
        assert!(s.terminated > 0, "{what}: the opaque quad terminates rays");
        if skip != SkipMode::NnOmni {
            assert_eq!(m.samples, s.samples, "{what}: without a skip structure the same pieces are sampled");
        }
        assert_eq!(compacted.layers.len(), sc.layers as usize + 1, "{what}: one entry per section");
        assert!(compacted.layers[1].main > 0, "{what}: rays are marched behind the transparent quad");
        assert_eq!(naive.rgb, compacted.rgb, "{what}: naive vs compacted image");
        assert_eq!(naive.counters, compacted.counters, "{what}: naive vs compacted counters");
        assert_eq!(naive.passes, compacted.passes, "{what}: naive vs compacted passes");
        assert_eq!(naive.layers, compacted.layers, "{what}: naive vs compacted sections");
    }
}
