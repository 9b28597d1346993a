//! `volcast info`: a volume's dims, type, spacing, extent, value range, the window in force, the
//! mean normalised value, the fraction of non-zero voxels and a log-scaled histogram of `s`;
//! then its format's own facts (orientation, series UID, frames, rescale). A DICOM directory's
//! series are listed first.

use super::table::{Column, Table};
use crate::scene::Scene;
use crate::volume::{self, Volume, Window};
use anyhow::Result;
use std::path::Path;

/// Describes `path`: a volume file or directory in any format `volume::open` reads (`frame`
/// and `series` as a scene's `[volume]` gives them), or a scene file's volume under the
/// scene's window. A DICOM directory of several series is listed without loading one unless
/// `series` picks it.
pub fn run(path: &Path, bins: usize, frame: Option<u64>, series: Option<String>) -> Result<()> {
    let (vol, window) = if path.extension().is_some_and(|e| e == "toml") {
        if frame.is_some() || series.is_some() {
            anyhow::bail!("--frame and --series are for volume files; a scene file gives them in [volume]");
        }
        let sc = Scene::from_file(path)?;
        ((*sc.volume).clone(), sc.window)
    } else {
        if path.is_dir() && volume::Format::detect(path) == Some(volume::Format::Dicom) {
            let list = volume::dicom::list_series(path)?;
            println!("series in {}:", path.display());
            for s in &list {
                let desc = if s.description.is_empty() { String::new() } else { format!(", {:?}", s.description) };
                println!("  {} ({} files, {}{desc})", s.uid, s.files, s.modality);
            }
            if list.len() > 1 && series.is_none() {
                println!("pick one with --series UID (in a scene: [volume] series = \"UID\")");
                return Ok(());
            }
        }
        let opts = volume::LoadOptions { frame, series, ..Default::default() };
        let v = volume::open(path, &opts)?;
        let w = v.natural_window;
        (v, w)
    };
    print!("{}", describe(&vol, window, bins.clamp(1, 256)));
    Ok(())
}

/// The description `info` prints.
pub fn describe(vol: &Volume, window: Window, bins: usize) -> String {
    let [nx, ny, nz] = vol.dims;
    let e = vol.extent();
    let total = vol.voxel_count() as f64;
    let sum: f64 = (0..vol.voxel_count()).map(|i| window.normalize(vol.data.get(i))).sum();
    let nonzero = (0..vol.voxel_count()).filter(|&i| window.normalize(vol.data.get(i)) > 0.0).count();
    let facts = [
        ("volume:", vol.name.clone()),
        ("dims:", format!("{nx} x {ny} x {nz} ({} voxels)", vol.voxel_count())),
        ("type:", vol.data.scalar_type().name().to_string()),
        ("spacing:", format!("{} x {} x {}", vol.spacing[0], vol.spacing[1], vol.spacing[2])),
        ("extent:", format!("{} x {} x {} (world box longest side 1)", e[0], e[1], e[2])),
        ("range:", format!("{} .. {}", vol.range[0], vol.range[1])),
        ("window:", format!("{} .. {} (s = clamp((v - lo) / (hi - lo), 0, 1))", window.lo, window.hi)),
        ("mean s:", format!("{:.4}", sum / total)),
        ("s > 0:", format!("{:.2} % of voxels", 100.0 * nonzero as f64 / total)),
    ];
    let mut rows: Vec<Vec<String>> = facts.into_iter().map(|(k, v)| vec![k.to_string(), v]).collect();
    rows.extend(vol.facts.iter().map(|(k, v)| vec![format!("{k}:"), v.clone()]));
    let mut out = Table::new(0, vec![Column::left("", 9), Column::left("", 0)]).render(&rows);
    out += &format!("histogram of s ({bins} bins, log-scaled bars):\n");
    let h = vol.histogram(window, bins);
    let peak = h.iter().copied().max().unwrap_or(1).max(1) as f64;
    let rows: Vec<Vec<String>> = h
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let (lo, hi) = (i as f64 / bins as f64, (i + 1) as f64 / bins as f64);
            let bar = if c == 0 { 0 } else { (((c as f64).ln_1p() / peak.ln_1p()) * 40.0).round() as usize };
            vec![format!("[{lo:.3}, {hi:.3})"), format!("{:.2}", 100.0 * c as f64 / total), "%".into(), "#".repeat(bar)]
        })
        .collect();
    let cols = vec![Column::left("", 0), Column::right("", 6), Column::left("", 0), Column::left("", 0)];
    out += &Table::new(2, cols).render(&rows);
    out
}

/// `volcast info VOLUME --scene`: the automatic scene as the TOML file `--save-scene` writes
/// (paths as given, relative to the current folder).
pub fn print_scene(path: &Path, opts: &crate::scene::input::InputOptions) -> Result<()> {
    let loaded = crate::scene::input::load(path, opts)?;
    if !loaded.is_volume() {
        anyhow::bail!("{}: --scene prints the automatic scene of a volume; this is a scene file already", path.display());
    }
    let here = Path::new(".");
    let header = loaded.header(path, "volcast info --scene");
    print!("{}", crate::scene::save::scene_text(&loaded.file, &loaded.dir, here, &loaded.scene, &header)?);
    Ok(())
}
