//! Build times of the CPU skip structures (omni distance by transform and by k-d tree, the
//! eight exact octant maps, the view map marched on them) on the Marschner-Lobb phantom at
//! 256^3, alpha 0 below s = 0.6. A measurement, not a check (it was an ignored test of
//! tests/skip_structures.rs); the one claim it makes on the way, that the two omni builds give
//! the same map, tests/skip_structures.rs checks on its own volumes.
//!
//! `cargo bench --bench skip_build_times` (a release build) for the 256^3 numbers; under
//! `cargo test` it is a smoke run at 32^3.

use volcast::skip::classify::classify;
use volcast::skip::distance::DistanceMap;
use volcast::transfer::TransferFunction;
use volcast::volume::Window;

fn main() {
    let n = if std::env::args().any(|a| a == "--bench") { 256 } else { 32 };
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [n; 3]).expect("phantom");
    let tf = TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [0.6, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]])
        .expect("transfer function");
    let vis = classify(&vol, Window { lo: 0.0, hi: 1.0 }, &tf);
    let axis = {
        let v = [0.3, -0.4, 0.85f64];
        let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|x| x / l)
    };
    let omni = DistanceMap::omni(&vis);
    let exact = DistanceMap::octants_exact(&vis);
    let view = DistanceMap::view_from(&omni, Some(&exact), axis, 0.1);
    let omni_kd = DistanceMap::omni_kd(&vis);
    assert_eq!(omni.dist, omni_kd.dist, "the two omni builds differ");
    eprintln!(
        "skip structures, marschner-lobb {n}^3, alpha 0 below s = 0.6 ({:.0}% of cells visible), {} build:",
        100.0 * vis.visible_count() as f64 / vis.cell_count() as f64,
        if cfg!(debug_assertions) { "debug" } else { "release" },
    );
    eprintln!("  omni (transform)          {:9.1} ms", omni.build_ms);
    eprintln!("  omni (k-d tree)           {:9.1} ms", omni_kd.build_ms);
    eprintln!("  octants exact (all 8)     {:9.1} ms", exact[0].build_ms);
    eprintln!("  view, march + octant      {:9.1} ms", view.build_ms);
}
