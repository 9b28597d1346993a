//! `volcast crosscheck`: each scene on several backends, every pair compared (image statistics
//! against crosscheck's tolerances, counters against their float-flip bound), GPU layer peels
//! against the CPU's, and the counters side by side.

use super::table::{Column, Table};
use super::values::Size;
use crate::backend::{self, BackendKind, BackendOptions, Frame};
use crate::compare::{counters_within_bound, diff, heat_map, sections_within_bound, CROSSCHECK_EXACT_TOL};
use crate::compare::{
    depth_diff, hit_mismatch_bound, iso_counts_within_bound, CROSSCHECK_ISO_DEPTH_HARDWARE_TOL, CROSSCHECK_ISO_DEPTH_TOL,
};
use crate::compare::{layer_count_bound, layer_diff, CROSSCHECK_HARDWARE_TOL, CROSSCHECK_LAYER_TOL};
use crate::error::Error;
use crate::scene::{Filter, Scene};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// What `crosscheck` was asked for.
pub struct CrosscheckArgs {
    pub scenes: Vec<PathBuf>,
    pub preset: Option<crate::scene::auto::Preset>,
    pub backends: Vec<BackendKind>,
    pub size: Option<Size>,
    pub save: Option<PathBuf>,
    pub cl_device: Option<String>,
}

/// Checks every scene; false when some pair is over its tolerance.
pub fn run(args: &CrosscheckArgs) -> Result<bool> {
    let opts = BackendOptions { cl_device: args.cl_device.clone() };
    let mut made: Vec<(BackendKind, Box<dyn backend::Backend>)> = Vec::new();
    for k in &args.backends {
        if !made.iter().any(|(kk, _)| kk == k) {
            made.push((*k, backend::create(*k, &opts)?));
        }
    }
    let mut ok = true;
    for path in &args.scenes {
        let sc = super::load_scene(path, args.size, args.preset)?;
        ok &= crosscheck(path, &sc, &mut made, args.save.as_deref())?;
    }
    Ok(ok)
}

/// The pair table's columns; `what` and `count` name the first and the count column.
fn pair_table(what: &str, count: &str) -> Table {
    Table::new(
        2,
        vec![
            Column::left(what, 14),
            Column::right("mean", 10),
            Column::right("max", 10),
            Column::right("p99", 10),
            Column::right(count, 8),
            Column::left("tol mean/max/p99", 22).gap(2),
            Column::left("result", 0),
        ],
    )
}

fn tol_cell(mean: f64, max: f64, p99: f64) -> String {
    format!("{mean:.0e}/{max:.0e}/{p99:.0e}")
}

/// Renders `sc` on every backend and prints the comparison tables; false when a pair fails.
fn crosscheck(
    path: &Path,
    sc: &Scene,
    backends: &mut [(BackendKind, Box<dyn backend::Backend>)],
    save: Option<&Path>,
) -> Result<bool> {
    // Every backend takes the same bisection steps (Scene::with_pinned_iso_refine).
    let sc = &sc.with_pinned_iso_refine();
    println!(
        "crosscheck {} ({}x{}, {}, step {}, filter {:?}, volume {})",
        path.display(),
        sc.width,
        sc.height,
        sc.mode.name(),
        sc.step,
        sc.filter,
        sc.volume.name
    );
    let mut frames: Vec<(BackendKind, Frame)> = Vec::new();
    let timings = Table::new(
        2,
        vec![
            Column::left("backend", 8),
            Column::right("gpu ms", 10),
            Column::right("wall ms", 10),
            Column::left("device", 0).gap(2),
        ],
    );
    timings.print_header();
    for (kind, b) in backends.iter_mut() {
        let f = b.render(sc).with_context(|| format!("{} on {}", kind.name(), path.display()))?;
        let gpu = f.gpu_time_ms.map(|t| format!("{t:.3}")).unwrap_or_else(|| "-".into());
        timings.print_row(&[kind.name().to_string(), gpu, format!("{:.1}", f.wall_time_ms), b.device_name()]);
        frames.push((*kind, f));
    }
    if let Some(dir) = save {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
    let mut all_ok = true;
    let pairs = pair_table("pair", "over");
    pairs.print_header();
    for i in 0..frames.len() {
        for j in (i + 1)..frames.len() {
            let (ka, fa) = &frames[i];
            let (kb, fb) = &frames[j];
            // The CPU reference always reconstructs exactly; a GPU image follows the scene.
            let hardware = |k: &BackendKind| *k != BackendKind::Cpu && sc.filter == Filter::Hardware;
            let tol = if hardware(ka) || hardware(kb) { CROSSCHECK_HARDWARE_TOL } else { CROSSCHECK_EXACT_TOL };
            let d = diff(fb, fa, &tol);
            let counters = counters_within_bound(&fa.counters, &fb.counters)
                .and_then(|()| sections_within_bound(&fa.layers, &fb.layers))
                .and_then(|()| match (&fa.iso, &fb.iso) {
                    (Some(a), Some(b)) => iso_counts_within_bound(a, b, fa.counters.rays, sc.iso.len()),
                    _ => Ok(()),
                });
            let pass = d.within(&tol) && counters.is_ok();
            all_ok &= pass;
            let result = match (&counters, d.within(&tol)) {
                (Ok(()), true) => "ok".to_string(),
                (Ok(()), false) => "IMAGE OVER TOLERANCE".to_string(),
                (Err(m), _) => format!("COUNTERS: {m}"),
            };
            pairs.print_row(&[
                format!("{}-{}", kb.name(), ka.name()),
                format!("{:.3e}", d.mean),
                format!("{:.3e}", d.max),
                format!("{:.3e}", d.p99),
                d.over.to_string(),
                tol_cell(tol.mean, tol.max, tol.p99),
                result,
            ]);
            if let Some(dir) = save {
                let p = dir.join(format!("{stem}.{}-{}.diff.png", kb.name(), ka.name()));
                backend::save_png_atomic(&heat_map(fb, fa, tol.max), &p)?;
            }
        }
    }
    if sc.has_geometry() {
        all_ok &= crosscheck_layers(sc, backends)?;
    }
    if sc.mode == crate::scene::Mode::Iso {
        all_ok &= crosscheck_depths(&frames, sc.filter);
    }
    print_counters(&frames);
    if let Some(dir) = save {
        for (k, f) in &frames {
            f.save_png(&dir.join(format!("{stem}.{}.png", k.name())))?;
        }
        println!("  images written to {}", dir.display());
    }
    Ok(all_ok)
}

/// Iso hit depths of every pair, per pixel (world units), and whether each pair is within
/// `CROSSCHECK_ISO_DEPTH_TOL` (hardware filter: `..._HARDWARE_TOL`) with at most `hit_mismatch_bound` pixels hit by one only.
fn crosscheck_depths(frames: &[(BackendKind, Frame)], filter: Filter) -> bool {
    let table = pair_table("iso depths", "one-hit");
    println!("  iso hit depths (world units, pixels where both rays ended on a surface):");
    table.print_header();
    let mut ok = true;
    for i in 0..frames.len() {
        for j in (i + 1)..frames.len() {
            let ((ka, fa), (kb, fb)) = (&frames[i], &frames[j]);
            let Some(d) = depth_diff(fb, fa) else { continue };
            let hardware = |k: &BackendKind| *k != BackendKind::Cpu && filter == Filter::Hardware;
            let t = if hardware(ka) || hardware(kb) { CROSSCHECK_ISO_DEPTH_HARDWARE_TOL } else { CROSSCHECK_ISO_DEPTH_TOL };
            let pass = d.within(&t, hit_mismatch_bound(d.pixels));
            ok &= pass;
            table.print_row(&[
                format!("{}-{}", kb.name(), ka.name()),
                format!("{:.3e}", d.mean),
                format!("{:.3e}", d.max),
                format!("{:.3e}", d.p99),
                d.hit_mismatch.to_string(),
                tol_cell(t.mean, t.max, t.p99),
                if pass { "ok".into() } else { "DEPTHS OVER TOLERANCE".into() },
            ]);
        }
    }
    ok
}

/// Every counter of every backend, then each backend's difference from the first.
fn print_counters(frames: &[(BackendKind, Frame)]) {
    let Some((_, first)) = frames.first() else { return };
    let names: Vec<&str> = frames.iter().map(|(k, _)| k.name()).collect();
    let mut cols = vec![Column::left("counter", 12)];
    cols.extend(names.iter().map(|n| Column::right(*n, 12)));
    cols.extend(names[1..].iter().map(|n| Column::right(format!("{n}-{}", names[0]), 12)));
    let table = Table::new(2, cols);
    let rows: Vec<Vec<String>> = first
        .counters
        .fields()
        .iter()
        .enumerate()
        .map(|(fi, (cname, _))| {
            let vals: Vec<u64> = frames.iter().map(|(_, f)| f.counters.fields()[fi].1).collect();
            let mut row = vec![cname.to_string()];
            row.extend(vals.iter().map(u64::to_string));
            row.extend(vals[1..].iter().map(|v| format!("{:+}", *v as i64 - vals[0] as i64)));
            row
        })
        .collect();
    table.print(&rows);
    // Iso frames: the deferred pass's pixels and the surfaces composited.
    if frames.iter().all(|(_, f)| f.iso.is_some()) {
        let iso: Vec<_> = frames.iter().map(|(_, f)| f.iso.unwrap_or_default()).collect();
        let rows: Vec<Vec<String>> = [
            ("shaded", iso.iter().map(|c| c.shaded).collect::<Vec<_>>()),
            ("surfaces", iso.iter().map(|c| c.surfaces).collect()),
        ]
        .into_iter()
        .map(|(name, vals)| {
            let mut row = vec![name.to_string()];
            row.extend(vals.iter().map(u64::to_string));
            row.extend(vals[1..].iter().map(|v| format!("{:+}", *v as i64 - vals[0] as i64)));
            row
        })
        .collect();
        table.print(&rows);
    }
}

/// Layer depths of every backend that peels its own layers (OpenCL, wgpu) against the CPU's exact
/// `LayerImage` (`to_gpu`: f32, from the GPU rays' origins): mean / max / p99 |depth
/// difference| in world units over the entries both have, and the pixels whose number of
/// layers, opaque surfaces or clip flips differs. Returns whether every peel is within bounds.
fn crosscheck_layers(sc: &Scene, backends: &[(BackendKind, Box<dyn backend::Backend>)]) -> Result<bool> {
    let tol = CROSSCHECK_LAYER_TOL;
    let reference =
        crate::geometry::Geometry::from_scene(sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers).to_gpu(&sc.camera);
    let table = pair_table("layers (world)", "differ");
    let mut ok = true;
    let mut header = false;
    for (kind, b) in backends {
        let Some(peel) = b.last_layers()? else { continue };
        if !header {
            table.print_header();
            header = true;
        }
        let d = layer_diff(&peel, &reference);
        let bound = layer_count_bound(d.pixels);
        ok &= d.within(&tol, bound);
        let result = match (d.within(&tol, usize::MAX), d.count_mismatch <= bound) {
            (true, true) => "ok".to_string(),
            (false, _) => "DEPTHS OVER TOLERANCE".to_string(),
            (true, false) => format!("LAYER COUNTS: {} pixels differ (bound {bound})", d.count_mismatch),
        };
        table.print_row(&[
            format!("{}-cpu", kind.name()),
            format!("{:.3e}", d.mean),
            format!("{:.3e}", d.max),
            format!("{:.3e}", d.p99),
            d.count_mismatch.to_string(),
            tol_cell(tol.mean, tol.max, tol.p99),
            result,
        ]);
    }
    Ok(ok)
}
