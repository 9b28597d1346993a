//! `volcast counts`: the work of each skip mode, multi-pass, in the layout of the thesis's
//! Tables 1 and 2 (scenes as columns, skip modes as rows, each count with its percentage of
//! `block`), the samples taken, per-layer-section tables for scenes with geometry, the
//! skip-structure build times, and every count per pass as CSV.

use super::table::{Column, Table};
use super::values::Size;
use crate::backend::{Backend, LayerCounts, PassCounts};
use crate::scene::{Passes, SkipMode};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// What `counts` was asked for.
pub struct CountsArgs<'a> {
    pub scenes: &'a [PathBuf],
    pub preset: Option<crate::scene::auto::Preset>,
    pub modes: &'a [SkipMode],
    pub size: Option<Size>,
    pub samples_per_pass: u32,
    pub csv: Option<&'a Path>,
}

/// One column of the counts tables.
struct CountColumn {
    name: String,
    /// Per mode: per-pass counts.
    rows: Vec<Vec<PassCounts>>,
    /// Per mode: per-layer-section counts (scenes with meshes or clips; empty otherwise).
    sections: Vec<Vec<LayerCounts>>,
    build_ms: Vec<Option<f64>>,
    /// Per mode: iso scenes' pixels shaded by the deferred shading pass (None otherwise).
    shaded: Vec<Option<u64>>,
}

/// One table of counts: its title and the count it shows.
type CountTable<'a, T> = (&'a str, fn(&T) -> u64);

/// A table with a row-label column and one column of `width` per header.
fn grid(headers: impl IntoIterator<Item = String>, width: usize) -> Table {
    let mut cols = vec![Column::left("", 10)];
    cols.extend(headers.into_iter().map(|h| Column::right(h, width)));
    Table::new(2, cols)
}

pub fn run(args: &CountsArgs, b: &mut dyn Backend) -> Result<()> {
    let (modes, samples_per_pass) = (args.modes, args.samples_per_pass);
    let mut cols = Vec::new();
    let bar = indicatif::ProgressBar::new((args.scenes.len() * modes.len()) as u64);
    for path in args.scenes {
        let mut sc = super::load_scene(path, args.size, args.preset)?;
        sc.passes = Passes::Multi;
        sc.samples_per_pass = samples_per_pass;
        let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        let mut col = CountColumn { name, rows: Vec::new(), sections: Vec::new(), build_ms: Vec::new(), shaded: Vec::new() };
        for &m in modes {
            sc.skip = m;
            bar.set_message(format!("{} {}", col.name, m.name()));
            let f = b.render(&sc).with_context(|| format!("{} with skip {}", path.display(), m.name()))?;
            col.rows.push(f.passes.clone());
            col.sections.push(f.layers.clone());
            col.build_ms.push(f.skip_build_ms);
            col.shaded.push(f.iso.map(|c| c.shaded));
            bar.inc(1);
        }
        cols.push(col);
    }
    bar.finish_and_clear();
    println!("counts on {} (multi-pass, M = {samples_per_pass})", b.device_name());
    let block = modes.iter().position(|m| *m == SkipMode::Block);
    let tables: [CountTable<PassCounts>; 3] = [
        ("Table 1: rays processed in the intermediate pass", |p| p.intermediate),
        ("Table 2: rays processed in the main pass", |p| p.main),
        ("Table 3: samples taken", |p| p.samples),
    ];
    let table = grid(cols.iter().map(|c| c.name.clone()), 22);
    for (title, get) in tables {
        println!("\n{title}");
        let rows: Vec<Vec<String>> = modes
            .iter()
            .enumerate()
            .map(|(mi, m)| {
                let mut row = vec![m.name().to_string()];
                for c in &cols {
                    let v: u64 = c.rows[mi].iter().map(get).sum();
                    let pct = block.map(|bi| c.rows[bi].iter().map(get).sum::<u64>()).filter(|&x| x > 0);
                    row.push(match pct {
                        Some(base) if Some(mi) != block => {
                            format!("{} ({:.0}%)", group_digits(v), 100.0 * v as f64 / base as f64)
                        }
                        _ => group_digits(v),
                    });
                }
                row
            })
            .collect();
        table.print(&rows);
    }
    if cols.iter().any(|c| c.shaded.iter().any(Option::is_some)) {
        // Iso scenes: the thesis's final pass, which lights only the pixels whose ray hit.
        println!("\nTable 4: pixels shaded by the deferred shading pass (iso scenes)");
        let rows: Vec<Vec<String>> = modes
            .iter()
            .enumerate()
            .map(|(mi, m)| {
                let mut row = vec![m.name().to_string()];
                row.extend(cols.iter().map(|c| c.shaded[mi].map_or_else(|| "-".into(), group_digits)));
                row
            })
            .collect();
        table.print(&rows);
    }
    for c in cols.iter().filter(|c| c.sections.iter().any(|s| !s.is_empty())) {
        print_section_tables(c, modes);
    }
    println!("\nskip-structure build time (ms, CPU)");
    let rows: Vec<Vec<String>> = modes
        .iter()
        .enumerate()
        .map(|(mi, m)| {
            let mut row = vec![m.name().to_string()];
            row.extend(cols.iter().map(|c| c.build_ms[mi].map(|t| format!("{t:.1}")).unwrap_or_else(|| "-".into())));
            row
        })
        .collect();
    // Rows only: the scene names head the tables above.
    for r in &rows {
        table.print_row(r);
    }
    if let Some(p) = args.csv {
        crate::output::write_text(p, &csv(&cols, modes))?;
        println!("\nper-pass counts written to {}", p.display());
    }
    Ok(())
}

/// Every count per pass and in total, and per layer section for geometry scenes.
fn csv(cols: &[CountColumn], modes: &[SkipMode]) -> String {
    let mut rows = Vec::new();
    for c in cols {
        for (mi, m) in modes.iter().enumerate() {
            let row = |pass: String, cells: [String; 4]| {
                let mut r = vec![c.name.to_string(), m.name().to_string(), pass];
                r.extend(cells);
                r
            };
            let mut total = PassCounts::default();
            for (pi, pc) in c.rows[mi].iter().enumerate() {
                rows.push(row(
                    pi.to_string(),
                    [pc.intermediate.to_string(), pc.main.to_string(), pc.samples.to_string(), String::new()],
                ));
                total += pc;
            }
            let shaded = c.shaded[mi].map_or_else(String::new, |v| v.to_string());
            rows.push(row(
                "total".into(),
                [total.intermediate.to_string(), total.main.to_string(), total.samples.to_string(), shaded],
            ));
            // Geometry: one row per layer section (no samples column: a section's samples
            // are not counted apart).
            for (k, l) in c.sections[mi].iter().enumerate() {
                rows.push(row(
                    format!("layer{k}"),
                    [l.intermediate.to_string(), l.main.to_string(), String::new(), String::new()],
                ));
            }
        }
    }
    super::table::csv_text(&["scene", "skip", "pass", "intermediate", "main", "samples", "shaded"], rows)
}

/// The thesis's chapter 6 tables for one scene with geometry: rows are skip modes, columns the
/// layer sections (layer 0 from the eye to the first transparent layer) up to the last that
/// did any work, and their sum. A main count sums to more than the per-pass total where marches
/// cross layers (such a ray counts in both sections of its pass).
fn print_section_tables(c: &CountColumn, modes: &[SkipMode]) {
    let used =
        c.sections.iter().map(|s| s.iter().rposition(|l| *l != LayerCounts::default()).map_or(1, |k| k + 1)).max().unwrap_or(1);
    let tables: [CountTable<LayerCounts>; 2] = [("main pass", |l| l.main), ("intermediate pass", |l| l.intermediate)];
    let table = grid((0..used).map(|k| format!("layer {k}")).chain(["sum".to_string()]), 12);
    for (what, get) in tables {
        println!("\n{}: rays processed in the {what}, per layer section", c.name);
        let rows: Vec<Vec<String>> = modes
            .iter()
            .enumerate()
            .map(|(mi, m)| {
                let s = &c.sections[mi];
                let mut row = vec![m.name().to_string()];
                row.extend((0..used).map(|k| group_digits(s.get(k).map_or(0, get))));
                row.push(group_digits(s.iter().map(get).sum()));
                row
            })
            .collect();
        table.print(&rows);
    }
}

/// `1234567` as `1,234,567`.
pub fn group_digits(v: u64) -> String {
    let s = v.to_string();
    let mut out = String::new();
    for (i, ch) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(ch);
    }
    out
}
