//! Iso-surfaces and lit composite on the wgpu compute backend against the float64 CPU
//! reference (docs/LIGHTING.md): images within f32 rounding under the exact filter, the
//! counts (surfaces, shaded pixels) equal, and every skip mode, single and multi-pass,
//! rendering the `none` image bit for bit (the iso skipping rule of section 3).

mod common;
use common::{look_from, scene};
use volcast::backend::cpu::CpuBackend;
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
