//! `[render] tf_table`: the baked TF table's size reaches every GPU backend's lookup and the
//! skip classification. Known answers against the CPU reference (a table holding every kink of
//! the TF is exact; one too coarse for a spike is not), every skip mode's image at a coarse
//! table, the brute-force skip audit, and the scene file's errors.

use crate::common;
use common::tolerance::*;
use common::*;
use volcast::backend::cpu::audit_skips;
use volcast::backend::BackendKind;
use volcast::compare::diff;
use volcast::scene::{Filter, SkipMode};
use volcast::transfer::{TransferFunction, TF_TABLE_SIZE};
use volcast::volume::procedural;
use volcast::Scene;

/// Entry `i` of an `n`-entry table sits at s = i / (n - 1).
fn entry(i: f64, n: usize) -> f64 {
    i / (n - 1) as f64
}

/// Kinks on the entries of an `n`-entry table, with an opacity spike 12 default-table entries
/// (0.0029 in s) wide: under one step of a 256-entry table (0.0039), so that table smears it
/// over two of its steps. Its peak (0.3) keeps the slope moderate, so f32 rounding of s stays
/// inside the exact bound at a table that holds it.
fn spike_tf(n: usize) -> TransferFunction {
    let k = (n - 1) as f64 / (TF_TABLE_SIZE - 1) as f64;
    let e = |i: f64| entry((i * k).round(), n);
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [e(1598.0), 0.0, 0.0, 0.0, 0.0],
        [e(1604.0), 1.0, 0.5, 0.2, 0.3],
        [e(1610.0), 0.0, 0.0, 0.0, 0.0],
        [e(2400.0), 0.1, 0.2, 0.9, 0.0],
        [1.0, 0.9, 0.9, 0.9, 0.2],
    ])
    .unwrap()
}

/// Every kink on an entry of a 256-entry table (s = i / 255).
fn coarse_grid_tf() -> TransferFunction {
    let e = |i: f64| entry(i, 256);
    TransferFunction::new(vec![
        [0.0, 0.0, 0.0, 0.0, 0.0],
        [e(90.0), 0.0, 0.0, 0.0, 0.0],
        [e(100.0), 1.0, 0.5, 0.2, 0.6],
        [e(110.0), 0.1, 0.2, 0.9, 0.05],
        [1.0, 0.9, 0.9, 0.9, 0.3],
    ])
    .unwrap()
}

/// The sphere phantom (s falls smoothly from the centre, so every s in [0, 1] is sampled) under
/// the exact filter, whose lookups differ from the CPU's only by f32 rounding and the table.
fn sphere_scene(tf: TransferFunction) -> Scene {
    let vol = procedural::phantom("sphere", [40, 40, 40]).unwrap();
    let mut sc = scene(vol, look_from([1.3, 0.9, 1.1], 40.0), 48);
    sc.transfer = tf;
    sc.filter = Filter::Exact;
    sc
}

/// A shallow ramp along x over s in [0.385, 0.4], around the spike: each cell spans about
/// 0.0004 in s, so the cells just below the spike (s in [0.3882, 0.3902]) are transparent under
/// the exact TF and the default table and visible under a 256-entry table, whose entry 99 is
/// zero and entry 100 is not.
fn ramp_scene(tf: TransferFunction) -> Scene {
    let vol = procedural::from_fn("ramp", [40, 40, 40], |p| 0.385 + 0.0075 * (p[0] + 1.0)).unwrap();
    let mut sc = scene(vol, look_from([1.3, 0.9, 1.1], 40.0), 48);
    sc.transfer = tf;
    sc.filter = Filter::Exact;
    sc
}

fn with_table(mut sc: Scene, n: usize) -> Scene {
    sc.transfer = sc.transfer.clone().with_table_size(n).unwrap();
    sc
}

/// A table that holds every kink reproduces the TF exactly: at 256 entries for a TF on the
/// 256-grid, at the default 4096 for the spike TF. The spike TF at 256 entries must differ
/// from the CPU by more than the exact bound: if the size did not reach the GPU's lookup, the
/// default table would render it within the bound.
fn table_size_reaches_the_lookup(kind: BackendKind) {
    let coarse = with_table(sphere_scene(coarse_grid_tf()), 256);
    let d = diff(&render(kind, &coarse), &cpu(&coarse), &GPU_CPU_EXACT_TOL);
    assert!(d.within(&GPU_CPU_EXACT_TOL), "{}: 256-entry table of a 256-grid TF: {d:?}", kind.name());

    let fine = sphere_scene(spike_tf(TF_TABLE_SIZE));
    let reference = cpu(&fine);
    let d = diff(&render(kind, &fine), &reference, &GPU_CPU_EXACT_TOL);
    assert!(d.within(&GPU_CPU_EXACT_TOL), "{}: default table of the spike TF: {d:?}", kind.name());
    let smeared = with_table(fine, 256);
    let d = diff(&render(kind, &smeared), &reference, &GPU_CPU_EXACT_TOL);
    assert!(
        d.max > 100.0 * GPU_CPU_EXACT_TOL.max && d.mean > 10.0 * GPU_CPU_EXACT_TOL.mean,
        "{}: a 256-entry table cannot hold the spike, yet the image matches the exact TF: {d:?}",
        kind.name()
    );
}

/// The classification follows the table: a 256-entry table gives the spike's neighbourhood an
/// opacity the exact TF does not have, and a skip structure classified on the exact TF or on
/// the default table would skip it. Every skip mode, single and multi-pass, renders `none`.
fn coarse_table_skip_modes_render_the_none_image(kind: BackendKind) {
    assert_skip_modes_render_the_none_image(kind, &with_table(ramp_scene(spike_tf(TF_TABLE_SIZE)), 256));
}

for_each_gpu_backend! {
    table_size_reaches_the_lookup => table_size_reaches_the_lookup;
    coarse_table_skip_modes_render_the_none_image => coarse_table_skip_modes_render_the_none_image;
}

/// The brute-force audit (every sample a skip would jump over, against the baked table of the
/// scene's size) finds no visible sample skipped, at the smallest, default and largest sizes.
#[test]
fn no_skip_structure_skips_a_visible_sample_at_any_table_size() {
    for n in [256, TF_TABLE_SIZE, 16384] {
        for skip in [SkipMode::Block, SkipMode::NnOmni, SkipMode::NnOctant] {
            let mut sc = with_table(ramp_scene(spike_tf(TF_TABLE_SIZE)), n);
            sc.skip = skip;
            sc.width = 24;
            sc.height = 24;
            let a = audit_skips(&sc);
            assert!(a.skipped > 0, "{n} entries, {}: nothing skipped, so nothing was audited", skip.name());
            assert_eq!(a.visible_skipped, 0, "{n} entries, {}: {a:?}", skip.name());
        }
    }
}

/// The largest size holds a TF whose kinks lie on its entries exactly, on wgpu (lavapipe's
/// 1-D texture limit is at least 16384; a smaller limit is a clear error, checked at upload).
#[test]
fn largest_table_renders_on_wgpu() {
    let sc = with_table(sphere_scene(spike_tf(16384)), 16384);
    let d = diff(&render(BackendKind::Wgpu, &sc), &cpu(&sc), &GPU_CPU_EXACT_TOL);
    assert!(d.within(&GPU_CPU_EXACT_TOL), "{d:?}");
}

/// Sizes outside 256..=16384 are errors naming the key and the file; the key sets the size.
#[test]
fn tf_table_outside_its_range_is_an_error_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = "[volume]\nphantom = \"sphere\"\nsize = 8\n[render]\n";
    for n in ["255", "16385", "0"] {
        let path = dir.path().join(format!("t{n}.toml"));
        std::fs::write(&path, format!("{head}tf_table = {n}\n")).unwrap();
        let msg = volcast::error::chain(&Scene::from_file(&path).expect_err(n));
        assert!(msg.contains(&format!("tf_table = {n}")) && msg.contains("256 to 16384"), "{msg}");
        assert!(msg.contains(&format!("t{n}.toml")), "{msg} should name the file");
    }
    let path = dir.path().join("neg.toml");
    std::fs::write(&path, format!("{head}tf_table = -4\n")).unwrap();
    let msg = volcast::error::chain(&Scene::from_file(&path).expect_err("negative"));
    assert!(msg.contains("tf_table"), "{msg}");
    let path = dir.path().join("ok.toml");
    std::fs::write(&path, format!("{head}tf_table = 1024\n")).unwrap();
    assert_eq!(Scene::from_file(&path).unwrap().transfer.table_size(), 1024);
    let path = dir.path().join("default.toml");
    std::fs::write(&path, head).unwrap();
    assert_eq!(Scene::from_file(&path).unwrap().transfer.table_size(), TF_TABLE_SIZE);
}
