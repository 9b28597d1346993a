//! GPU backends against the float64 CPU reference: procedural volumes in every mode and both
//! filters, and volumes from ../shared/data/volumes.
//!
//! Limits: small images (64^2 to 96^2) so the CPU reference stays fast in debug builds.

use crate::common;
use common::tolerance::{GPU_CPU_EXACT_TOL, GPU_CPU_HARDWARE_TOL};
use common::*;
use volcast::backend::BackendKind;
use volcast::compare::{compare, Tolerance};
use volcast::scene::{Filter, Mode};
use volcast::volume::procedural;
use volcast::Scene;

fn tol(filter: Filter) -> Tolerance {
    match filter {
        Filter::Exact => GPU_CPU_EXACT_TOL,
        Filter::Hardware => GPU_CPU_HARDWARE_TOL,
    }
}

fn check(kind: BackendKind, sc: &Scene, name: &str) {
    let reference = cpu(sc);
    let got = render(kind, sc);
    assert_finite(&got, name);
    let c = compare(&got, &reference, tol(sc.filter), (kind.name(), "cpu"));
    eprintln!("{name} {}: {:?}", kind.name(), c.stats);
    if let Err(msg) = c.check(&format!("{}-{name}", kind.name())) {
        panic!("{msg}");
    }
}

fn phantom_scene(name: &str, mode: Mode, filter: Filter) -> Scene {
    let mut sc = scene(procedural::phantom(name, [40, 40, 40]).unwrap(), look_from([1.2, 0.8, 1.7], 40.0), 64);
    sc.mode = mode;
    sc.filter = filter;
    sc
}

fn phantoms_match_cpu_in_every_mode_and_filter(kind: BackendKind) {
    for name in ["sphere", "marschner-lobb", "shepp-logan"] {
        for mode in [Mode::Composite, Mode::Mip, Mode::Xray] {
            for filter in [Filter::Exact, Filter::Hardware] {
                let sc = phantom_scene(name, mode, filter);
                check(kind, &sc, &format!("{name}-{}-{filter:?}", mode.name()));
            }
        }
    }
}

fn counters_match_cpu_on_marschner_lobb(kind: BackendKind) {
    let mut sc = phantom_scene("marschner-lobb", Mode::Composite, Filter::Exact);
    sc.transfer = volcast::transfer::TransferFunction::linear_ramp(0.6);
    let a = cpu(&sc).counters;
    let b = render(kind, &sc).counters;
    // rays and hits are decided by the box test, which f32 changes only for rays that graze
    // an edge: none do in this view. Samples per ray are ceil(L / dt) in f32 against f64: a
    // ray whose L / dt lies within f32 rounding of an integer may take one sample more or
    // less. Terminations can flip where 1 - T crosses the threshold within rounding.
    assert_eq!(a.rays, b.rays);
    assert_eq!(a.hits, b.hits);
    let sample_bound = a.hits / 100 + 1;
    assert!(a.samples.abs_diff(b.samples) <= sample_bound, "samples cpu {} vs {} {}", a.samples, kind.name(), b.samples);
    let term_bound = a.hits / 200 + 1;
    assert!(
        a.terminated.abs_diff(b.terminated) <= term_bound,
        "terminated cpu {} vs {} {}",
        a.terminated,
        kind.name(),
        b.terminated
    );
    assert!(a.terminated > 0, "the view must exercise early termination");
}

fn shared_scene(file: &str, tf: volcast::transfer::TransferFunction, size: u32) -> Option<Scene> {
    let dir = shared_volumes()?;
    let vol = volcast::volume::nrrd::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
    let mut sc = scene(vol, look_from([1.3, -0.9, 1.5], 40.0), size);
    sc.transfer = tf;
    sc.filter = Filter::Exact;
    Some(sc)
}

fn shared_volumes_match_cpu(kind: BackendKind) {
    let cases = [
        ("bucky_32x32x32_uint8.nhdr", soft_tf()),
        ("headsq_quarter_64x64x93_int16.nhdr", soft_tf()),
        ("hydrogen_orbital_3d_64x64x64_float32.nhdr", soft_tf()),
        ("engine_256x256x128_uint8.nhdr", volcast::transfer::TransferFunction::linear_ramp(0.5)),
    ];
    for (file, tf) in cases {
        let Some(sc) = shared_scene(file, tf, 64) else { return };
        check(kind, &sc, file.split('_').next().unwrap());
        let mut hw = sc.clone();
        hw.filter = Filter::Hardware;
        check(kind, &hw, &format!("{}-hw", file.split('_').next().unwrap()));
    }
}

for_each_gpu_backend! {
    phantoms_match_cpu_in_every_mode_and_filter => phantoms_match_cpu_in_every_mode_and_filter;
    counters_match_cpu_on_marschner_lobb => counters_match_cpu_on_marschner_lobb;
    shared_volumes_match_cpu => shared_volumes_match_cpu;
}
