//! Iso-surfaces and lit composite on the wgpu compute backend against the float64 CPU
//! reference (docs/LIGHTING.md): images within f32 rounding under the exact filter, the
//! counts (surfaces, shaded pixels) equal, and every skip mode, single and multi-pass,
//! rendering the `none` image bit for bit (the iso skipping rule of section 3).

use crate::common;
use common::{look_from, scene};
use volcast::backend::cpu::CpuBackend;
use volcast::backend::wgpu::fragment::FragmentBackend;
use volcast::backend::wgpu::WgpuBackend;
use volcast::backend::{Backend, Frame};
use volcast::scene::lighting::{IsoSurface, Light, LightFrame, LightKind};
use volcast::scene::{Filter, Mode, Passes, Scene, Shading, SkipMode};
use volcast::volume::procedural;

fn mean_max(a: &Frame, b: &Frame) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max = 0.0f64;
    for (p, q) in a.rgb.iter().zip(&b.rgb) {
        for c in 0..3 {
            let d = (p[c] as f64 - q[c] as f64).abs();
            sum += d;
            max = max.max(d);
        }
    }
    (sum / (3 * a.rgb.len()) as f64, max)
}

fn lights() -> Vec<Light> {
    vec![
        Light { kind: LightKind::Directional(glam::DVec3::new(-1.0, 1.0, 1.0)), ..Light::headlight() },
        Light {
            kind: LightKind::Point(glam::DVec3::new(0.0, 0.0, 0.0)),
            frame: LightFrame::World,
            color: [0.3, 0.4, 1.0],
            specular: 0.5,
        },
    ]
}

/// Two surfaces of the Marschner-Lobb phantom, the outer one transparent (lit where found),
/// the inner one opaque (shaded by the deferred pass).
fn iso_scene() -> Scene {
    let mut sc = scene(procedural::phantom("marschner-lobb", [40, 40, 40]).unwrap(), look_from([1.2, 0.8, 1.7], 40.0), 48);
    sc.mode = Mode::Iso;
    sc.filter = Filter::Exact;
    sc.shading = Some(Shading { specular: 0.5, ..Shading::default() });
    sc.lights = lights();
    sc.iso = vec![
        IsoSurface { value: 0.35, color: [0.9, 0.6, 0.3], opacity: 0.5 },
        IsoSurface { value: 0.6, color: [0.7, 0.8, 0.9], opacity: 1.0 },
    ];
    sc
}

#[test]
fn iso_matches_the_cpu_and_every_skip_mode_renders_none() {
    let mut gpu = WgpuBackend::new().expect("wgpu adapter");
    let mut sc = iso_scene();
    let cpu = CpuBackend::new().render(&sc).unwrap();
    let cpu_iso = cpu.iso.expect("cpu iso counts");
    assert!(cpu_iso.shaded > 0 && cpu_iso.surfaces > cpu_iso.shaded, "{cpu_iso:?}");
    let mut reference: Option<Frame> = None;
    for passes in [Passes::Single, Passes::Multi] {
        for skip in SkipMode::ALL {
            sc.passes = passes;
            sc.skip = skip;
            sc.samples_per_pass = 16;
            let f = gpu.render(&sc).unwrap();
            let what = format!("{passes:?} {}", skip.name());
            let (mean, max) = mean_max(&f, &cpu);
            eprintln!("{what}: mean {mean:e} max {max:e}, {:?}", f.iso);
            assert!(mean < 1e-4 && max < 2e-2, "{what}: mean {mean:e} max {max:e} against the cpu");
            assert_eq!(f.iso, Some(cpu_iso), "{what}: iso counts");
            assert_eq!(f.counters.hits, cpu.counters.hits, "{what}");
            match &reference {
                None => reference = Some(f),
                Some(r) => assert!(r.rgb == f.rgb, "{what}: not the single-pass none image bit for bit"),
            }
        }
    }
    // The fragment path: the same hit stage, shaded by its full-screen pass.
    let mut frag = FragmentBackend::new().expect("wgpu adapter");
    for passes in [Passes::Single, Passes::Multi] {
        sc.passes = passes;
        sc.skip = SkipMode::Block;
        let f = frag.render(&sc).unwrap();
        assert!(reference.as_ref().is_some_and(|r| r.rgb == f.rgb), "fragment {passes:?}: not the compute image");
        assert_eq!(f.iso, Some(cpu_iso), "fragment {passes:?}: iso counts");
    }
}

#[test]
fn lit_composite_matches_the_cpu_single_and_multi_pass() {
    let mut gpu = WgpuBackend::new().expect("wgpu adapter");
    let mut sc = scene(procedural::phantom("marschner-lobb", [40, 40, 40]).unwrap(), look_from([1.2, 0.8, 1.7], 40.0), 48);
    sc.filter = Filter::Exact;
    sc.shading = Some(Shading::default());
    sc.lights = lights();
    let cpu = CpuBackend::new().render(&sc).unwrap();
    for passes in [Passes::Single, Passes::Multi] {
        sc.passes = passes;
        let f = gpu.render(&sc).unwrap();
        let (mean, max) = mean_max(&f, &cpu);
        eprintln!("lit {passes:?}: mean {mean:e} max {max:e}");
        assert!(mean < 1e-4 && max < 1e-2, "{passes:?}: mean {mean:e} max {max:e}");
        assert_eq!(f.counters.samples, cpu.counters.samples, "{passes:?}");
    }
}

/// Gradient storage error (the `rgba16float` choice of wgsl/gradient.wgsl, measured against
/// `rgba8snorm`): the per-voxel gradients of the engine in f64, rounded to each format, and the
/// mean angle of the normal they give where the field is not flat. Prints the numbers; asserts
/// only that half floats are the better choice. Skipped without the shared data.
#[test]
fn gradient_format_error_rgba16float_against_rgba8snorm() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/volumes/engine_256x256x128_uint8.nhdr");
    if !path.exists() {
        eprintln!("skipping: {} not found", path.display());
        return;
    }
    let vol = volcast::volume::load(&path).unwrap();
    let w = vol.natural_window;
    let n = vol.dims;
    let s = |i: u32, j: u32, k: u32| w.normalize(vol.at(i, j, k));
    let f16 = |x: f64| {
        if x == 0.0 {
            return 0.0;
        }
        let e = x.abs().log2().floor().max(-14.0);
        let q = (e - 10.0).exp2();
        (x / q).round() * q
    };
    let snorm8 = |x: f64| (x.clamp(-1.0, 1.0) * 127.0).round() / 127.0;
    let angle = |a: glam::DVec3, b: glam::DVec3| {
        if b.length() == 0.0 {
            return std::f64::consts::FRAC_PI_2;
        }
        a.normalize().dot(b.normalize()).clamp(-1.0, 1.0).acos()
    };
    // [all non-flat voxels, voxels on strong edges (|g| >= 0.05 per index step)]
    let (mut count, mut a16, mut a8, mut zero8) = ([0u64; 2], [0.0; 2], [0.0; 2], 0u64);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let c = [i, j, k];
                let mut g = glam::DVec3::ZERO;
                for a in 0..3 {
                    let lo = c[a].saturating_sub(1);
                    let hi = (c[a] + 1).min(n[a] - 1);
                    let (mut p, mut q) = (c, c);
                    p[a] = hi;
                    q[a] = lo;
                    g[a] = (s(p[0], p[1], p[2]) - s(q[0], q[1], q[2])) / (hi - lo) as f64;
                }
                if g.length() < 1e-3 {
                    continue;
                }
                let g8 = glam::DVec3::new(snorm8(g.x), snorm8(g.y), snorm8(g.z));
                let e16 = angle(g, glam::DVec3::new(f16(g.x), f16(g.y), f16(g.z)));
                let e8 = angle(g, g8);
                zero8 += u64::from(g8 == glam::DVec3::ZERO);
                for (b, on) in [true, g.length() >= 0.05].into_iter().enumerate() {
                    if on {
                        count[b] += 1;
                        a16[b] += e16;
                        a8[b] += e8;
                    }
                }
            }
        }
    }
    for (b, what) in ["non-flat (|g| >= 1e-3)", "strong-edge (|g| >= 0.05)"].into_iter().enumerate() {
        let (e16, e8) = ((a16[b] / count[b] as f64).to_degrees(), (a8[b] / count[b] as f64).to_degrees());
        eprintln!("engine, {} {what} voxels: mean normal error rgba16float {e16:.4} deg, rgba8snorm {e8:.4} deg", count[b]);
        assert!(e16 < e8);
    }
    eprintln!("rgba8snorm rounds {zero8} non-flat gradients to 0");
}
