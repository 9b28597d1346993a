//! The `volcast` binary as a user runs it: demo, render with stats, info, help, and clear
//! errors (exit status 1, a message naming the file, no panic, no half-written output).

use crate::common;
// `volcast view`: --script, the watched file, and the window under Xvfb (tests/view/).
#[path = "view/mod.rs"]
mod view;
use std::process::{Command, Output};

fn volcast(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_volcast")).args(args).output().expect("run volcast")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// One 8-bit level: PNG quantisation of two renders that agree to 1e-4 differs by at most it.
const PNG_LEVEL_TOL: i32 = 1;

#[test]
fn demo_renders_the_same_picture_on_cpu_and_wgpu() {
    let d = tempfile::tempdir().unwrap();
    let mut imgs = Vec::new();
    for backend in ["cpu", "wgpu"] {
        let out = d.path().join(format!("demo-{backend}.png"));
        let o = volcast(&["demo", "-o", out.to_str().unwrap(), "--size", "48x40", "--backend", backend]);
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        let img = image::open(&out).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (48, 40));
        imgs.push(img);
    }
    let worst = imgs[0]
        .pixels()
        .zip(imgs[1].pixels())
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] as i32 - b[c] as i32).abs()))
        .max()
        .unwrap();
    assert!(worst <= PNG_LEVEL_TOL, "cpu and wgpu demo differ by {worst} levels");
    // Not a blank image: the phantom shows.
    assert!(imgs[0].pixels().any(|p| p[0] > 100));
}

#[test]
fn a_missing_volume_is_named_once_with_its_scene_and_no_output_written() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, "[volume]\npath = \"gone.nhdr\"\n").unwrap();
    let out = d.path().join("o.png");
    let o = volcast(&["render", scene.to_str().unwrap(), "-o", out.to_str().unwrap(), "--backend", "cpu"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let line = err.lines().find(|l| l.starts_with("volcast: error:")).unwrap_or_else(|| panic!("no error line: {err}"));
    assert!(line.contains("s.toml") && line.contains("gone.nhdr"), "{line}");
    // Each cause said once: the library's messages already carry their sources.
    assert_eq!(line.matches("volume file not found").count(), 1, "{line}");
    assert_eq!(line.matches("gone.nhdr").count(), 1, "{line}");
    assert!(!out.exists(), "no PNG for a failed render");
}

#[test]
fn render_writes_png_and_stats() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("s.toml");
    std::fs::write(&scene, "[volume]\nphantom = \"sphere\"\nsize = 16\n[image]\nsize = [20, 10]\n").unwrap();
    let out = d.path().join("o.png");
    let stats = d.path().join("o.json");
    let o = volcast(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
        "--size",
        "24x12",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(image::open(&out).unwrap().to_rgba8().dimensions(), (24, 12));
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(j["backend"], "wgpu");
    assert_eq!(j["rays"], 24 * 12);
    assert!(j["samples"].as_u64().unwrap() > 0);
    assert!(j["adapter"].as_str().unwrap().len() > 3);
}

#[test]
fn bad_scene_is_a_clear_error_and_leaves_no_output() {
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("broken.toml");
    std::fs::write(&scene, "[volume]\nphantom = \"sphere\"\n[render]\nmode = \"glow\"\n").unwrap();
    let out = d.path().join("o.png");
    let o = volcast(&["render", scene.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("broken.toml") && e.contains("glow"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!out.exists());
    let o = volcast(&["render", "/nonexistent/scene.toml", "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent/scene.toml"));
}

/// `--size` is parsed by clap for every command: a bad value names the option and what is
/// wrong with it, exits 1 before anything runs, and writes nothing.
#[test]
fn bad_size_is_a_clear_error_and_leaves_no_output() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let out = d.path().join("o.png");
    let (s, o) = (scene.to_str().unwrap(), out.to_str().unwrap());
    for (args, why) in [
        (vec!["render", s, "-o", o, "--size", "0x5"], "width and height must be > 0"),
        (vec!["render", s, "-o", o, "--size", "64"], "expected WIDTHxHEIGHT"),
        (vec!["demo", "-o", o, "--size", "12xq"], "bad height"),
        (vec!["counts", s, "--size", "x12"], "bad width"),
        (vec!["bench", s, "--size=-3x3"], "bad width"),
    ] {
        let r = volcast(&args);
        assert_eq!(r.status.code(), Some(1), "{args:?}");
        let e = stderr(&r);
        assert!(e.contains("--size") && e.contains(why) && !e.contains("panicked"), "{args:?}: {e}");
        assert!(!out.exists(), "{args:?}");
    }
}

/// The enum options' allowed values come from clap, in short and long help alike.
#[test]
fn help_lists_the_allowed_values() {
    let short = String::from_utf8_lossy(&volcast(&["counts", "-h"]).stdout).into_owned();
    assert!(short.contains("[possible values: none, ert, block, nn-omni, nn-octant, nn-view]"), "{short}");
    let long = String::from_utf8_lossy(&volcast(&["bench", "--help"]).stdout).into_owned();
    for v in ["- nn-view:", "- fragment:", "[possible values: composite, mip, xray, iso]", "[possible values: single, multi]"] {
        assert!(long.contains(v), "bench --help must list {v}: {long}");
    }
}

#[test]
fn info_describes_a_shared_volume() {
    let Some(dir) = common::shared_volumes() else { return };
    let o = volcast(&["info", dir.join("headsq_quarter_64x64x93_int16.nhdr").to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(s.contains("64 x 64 x 93"), "{s}");
    assert!(s.contains("i16"), "{s}");
    assert!(s.contains("3.2 x 3.2 x 1.5"), "{s}");
    assert!(s.contains("0 .. 3926"), "{s}");
}

#[test]
fn help_teaches_the_commands() {
    let o = volcast(&["--help"]);
    let s = String::from_utf8_lossy(&o.stdout);
    for cmd in ["render", "demo", "info"] {
        assert!(s.contains(cmd), "--help must list {cmd}: {s}");
    }
    let o = volcast(&["render", "--help"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("--stats"));
}

fn small_scene(dir: &std::path::Path) -> std::path::PathBuf {
    let scene = dir.join("s.toml");
    std::fs::write(
        &scene,
        "[volume]\nphantom = \"marschner-lobb\"\nsize = 20\n[transfer]\npoints = [[0.0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0], [1.0, 1, 0.8, 0.6, 0.6]]\n[image]\nsize = [24, 20]\n",
    )
    .unwrap();
    scene
}

/// `volcast compare` on lavapipe: every mode agrees (exit 0), the CSV has a compute and a
/// fragment row per mode with equal counts, and the chart is a PNG.
#[test]
fn compare_writes_agreeing_rows_csv_and_chart() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let (csv, plot) = (d.path().join("c.csv"), d.path().join("c.png"));
    let o = volcast(&[
        "compare",
        scene.to_str().unwrap(),
        "--skip",
        "none,ert,nn-omni",
        "--passes",
        "multi,single",
        "--frames",
        "1",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 3 * 2 * 2, "{text}");
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for pair in rows.chunks(2) {
        assert_eq!((pair[0][col("path")], pair[1][col("path")]), ("compute", "fragment"));
        for c in ["rays", "hits", "samples", "terminated", "intermediate_rays", "main_rays"] {
            assert_eq!(pair[0][col(c)], pair[1][col(c)], "{c} differs: {pair:?}");
        }
        assert!(pair[1][col("gpu_ms_median")].parse::<f64>().unwrap() > 0.0);
    }
    assert!(image::open(&plot).unwrap().width() > 500);
}

/// `volcast bench --tiles`: one row per tile shape and pixel order, the same samples in each
/// (a tile changes which invocation casts a ray, never the ray).
#[test]
fn bench_tiles_sweeps_every_shape_and_order() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let csv = d.path().join("b.csv");
    let o = volcast(&[
        "bench",
        scene.to_str().unwrap(),
        "--tiles",
        "--skip",
        "ert",
        "--frames",
        "2",
        "--warmup",
        "0",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 7 * 3, "{text}");
    let col = text.lines().next().unwrap().split(',').position(|h| h == "samples_per_frame").expect("samples column");
    let samples: std::collections::HashSet<&str> = rows.iter().map(|r| r[col]).collect();
    assert_eq!(samples.len(), 1, "samples differ between tiles: {samples:?}");
}

/// `bench --limit`: the roofline table (every format through the texture and as eight loads,
/// the three stages back to the ray caster's loop), the copy bandwidth, its CSV, and the
/// configurations' fraction of the limit.
#[test]
fn bench_limit_reports_every_format_stage_and_the_copy() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let lcsv = d.path().join("l.csv");
    let bcsv = d.path().join("b.csv");
    let o = volcast(&[
        "bench",
        scene.to_str().unwrap(),
        "--limit",
        "--limit-copy-mib",
        "4",
        "--skip",
        "none,ert",
        "--frames",
        "2",
        "--warmup",
        "0",
        "--limit-csv",
        lcsv.to_str().unwrap(),
        "--csv",
        bcsv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&lcsv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let col = |h: &str| header.iter().position(|x| *x == h).unwrap_or_else(|| panic!("no column {h}: {text}"));
    // 4 formats x 2 fetches at stage fetch, 3 later stages, the copy (a device that cannot
    // filter r32float says so on stderr and has one row fewer).
    let unfilterable = stderr(&o).contains("cannot be filtered");
    assert_eq!(rows.len(), 12 - unfilterable as usize, "{text}");
    for f in ["R8Unorm", "R16Float", "R32Float"] {
        assert!(rows.iter().any(|r| r[col("format")] == f && r[col("fetch")] == "8 loads"), "{f} missing: {text}");
    }
    for st in ["fetch", "+tf", "+composite", "+termination", "copy"] {
        assert!(rows.iter().any(|r| r[col("stage")] == st), "stage {st} missing: {text}");
    }
    // Stage fetch takes every sample of `none`; the bench's none row says how many.
    let b = std::fs::read_to_string(&bcsv).unwrap();
    let bh: Vec<&str> = b.lines().next().unwrap().split(',').collect();
    let bcol = |h: &str| bh.iter().position(|x| *x == h).unwrap();
    let none = b.lines().skip(1).map(|l| l.split(',').collect::<Vec<_>>()).find(|r| r[bcol("skip")] == "none").unwrap();
    let fetch_rows: Vec<&Vec<&str>> = rows.iter().filter(|r| r[col("stage")] == "fetch").collect();
    assert!(fetch_rows.iter().all(|r| r[col("samples_per_frame")] == none[bcol("samples_per_frame")]), "{text}\n{b}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("fetch limit on") && out.contains("copy bandwidth: 4 MiB"), "{out}");
    assert!(out.contains("of limit"), "{out}");
}

#[test]
fn bench_writes_peer_spec_with_the_protocol_camera_path() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let peer = d.path().join("peer");
    let o = volcast(&[
        "bench",
        scene.to_str().unwrap(),
        "--frames",
        "3",
        "--warmup",
        "1",
        "--mode",
        "mip",
        "--peer-spec",
        peer.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let spec: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(peer.join("s.peer.json")).unwrap()).unwrap();
    assert_eq!(spec["mode"], "mip");
    assert_eq!(spec["frames"].as_array().unwrap().len(), 3);
    assert_eq!(spec["image"], serde_json::json!([24, 20]));
    assert_eq!(image::open(peer.join("s.reference.png")).unwrap().width(), 24);
}

#[test]
fn bench_and_compare_reject_bad_arguments_clearly() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let s = scene.to_str().unwrap();
    for (args, needle) in [
        (vec!["bench", s, "--tile", "12x8"], "powers of two"),
        (vec!["bench", s, "--tile", "8x8-hilbert"], "expected WxH"),
        (vec!["bench", s, "--paths", "raster"], "unknown path"),
        (vec!["bench", s, "--mode", "dvr"], "unknown mode"),
        (vec!["compare", s, "--skip", "fast"], "unknown skip mode"),
        (vec!["compare", s, "--passes", "double"], "unknown pass structure"),
    ] {
        let o = volcast(&args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
    }
}

/// `volcast counts` of a scene with geometry prints the per-layer-section tables and writes a
/// CSV row per section, whose intermediate counts add up to the per-pass total (every
/// intermediate visit lies in exactly one section).
#[test]
fn counts_of_a_geometry_scene_prints_per_layer_tables_and_csv_rows() {
    let d = tempfile::tempdir().unwrap();
    // A closed cube around the middle of the volume: two layers per covered pixel.
    let obj = d.path().join("cube.obj");
    std::fs::write(
        &obj,
        "v -0.25 -0.25 -0.25\nv 0.25 -0.25 -0.25\nv 0.25 0.25 -0.25\nv -0.25 0.25 -0.25\n\
         v -0.25 -0.25 0.25\nv 0.25 -0.25 0.25\nv 0.25 0.25 0.25\nv -0.25 0.25 0.25\n\
         f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
    )
    .unwrap();
    let scene = d.path().join("g.toml");
    std::fs::write(
        &scene,
        "[volume]\nphantom = \"marschner-lobb\"\nsize = 17\n[image]\nsize = [24, 24]\n\
         [transfer]\npoints = [[0.0, 0, 0, 0, 0], [0.5, 0, 0, 0, 0], [1.0, 1, 1, 1, 0.6]]\n\
         [[mesh]]\npath = \"cube.obj\"\ncolor = [0.2, 0.6, 1.0, 0.3]\n",
    )
    .unwrap();
    let csv = d.path().join("c.csv");
    let o = volcast(&[
        "counts",
        scene.to_str().unwrap(),
        "--backend",
        "cpu",
        "--skip",
        "ert,nn-omni",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("g: rays processed in the main pass, per layer section"), "{text}");
    assert!(text.contains("g: rays processed in the intermediate pass, per layer section"), "{text}");
    assert!(text.contains("layer 0") && text.contains("layer 2"), "{text}");
    let rows = std::fs::read_to_string(&csv).unwrap();
    for skip in ["ert", "nn-omni"] {
        let field = |pass: &str, col: usize| -> u64 {
            let line = rows
                .lines()
                .find(|l| l.starts_with(&format!("g,{skip},{pass},")))
                .unwrap_or_else(|| panic!("no {skip} {pass} row in\n{rows}"));
            line.split(',').nth(col).unwrap().parse().unwrap()
        };
        let total = field("total", 3);
        let sections: u64 = (0..=4).map(|k| field(&format!("layer{k}"), 3)).sum();
        assert_eq!(sections, total, "{skip}: intermediate per section against the total");
        assert!(field("layer1", 4) > 0, "{skip}: the cube's inside did main-pass work");
    }
}

/// `volcast study` on the small scene, axes step and filter, into `dir`: (status, stderr, CSV rows
/// as maps from column to value).
fn study(scene: &std::path::Path, dir: &std::path::Path) -> (Output, Vec<std::collections::HashMap<String, String>>) {
    let csv = dir.join("study.csv");
    let plot = dir.join("study.png");
    let cache = dir.join("cache");
    let o = volcast(&[
        "study",
        scene.to_str().unwrap(),
        "--axes",
        "step,filter",
        "--size",
        "32x32",
        "--frames",
        "2",
        "--warmup",
        "0",
        "--reference-step",
        "0.1",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
        "--cache-dir",
        cache.to_str().unwrap(),
    ]);
    if !o.status.success() {
        return (o, Vec::new());
    }
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    assert_eq!(header.join(","), volcast::cli::study::CSV_HEADER);
    // No cell of these rows holds a comma (the device name is quoted but has none on lavapipe
    // either way, so split on the commas outside quotes).
    let split = |l: &str| {
        let (mut cells, mut cur, mut quoted) = (Vec::new(), String::new(), false);
        for c in l.chars() {
            match c {
                '"' => quoted = !quoted,
                ',' if !quoted => cells.push(std::mem::take(&mut cur)),
                _ => cur.push(c),
            }
        }
        cells.push(cur);
        cells
    };
    let rows = lines.map(|l| header.iter().cloned().zip(split(l)).collect()).collect();
    assert!(image::open(&plot).is_ok(), "the chart is a PNG");
    (o, rows)
}

#[test]
fn study_sweeps_two_axes_reuses_its_reference_and_marks_the_front() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let (o, rows) = study(&scene, d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("reference rendered"), "{}", stderr(&o));
    // The default, four other steps, the exact filter, and the step x filter grid's four new rows.
    assert_eq!(rows.len(), 1 + 4 + 1 + 4, "{rows:?}");
    assert_eq!(rows.iter().filter(|r| r["default"] == "true").count(), 1);
    assert!(rows.iter().all(|r| r["scene"] == "s" && r["reference"] == "rendered" && r["width"] == "32"));
    let steps: std::collections::BTreeSet<&str> = rows.iter().map(|r| r["step"].as_str()).collect();
    assert_eq!(steps, ["0.125", "0.25", "0.5", "1", "2"].into_iter().collect());
    let ms = |r: &std::collections::HashMap<String, String>| r["ms_median"].parse::<f64>().unwrap();
    let fastest = rows.iter().min_by(|a, b| ms(a).total_cmp(&ms(b))).unwrap();
    assert_eq!(fastest["pareto"], "true", "the fastest row is on the front: {fastest:?}");
    // Error grows with the step: the finest step is closer to the reference than the coarsest.
    let rmse = |step: &str, filter: &str| {
        rows.iter().find(|r| r["step"] == step && r["filter"] == filter).unwrap()["rmse"].parse::<f64>().unwrap()
    };
    assert!(rmse("0.125", "exact") < rmse("2", "exact"), "{rows:?}");

    // The second run finds the reference in the cache.
    let (o, rows) = study(&scene, d.path());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("reference cache hit"), "{}", stderr(&o));
    assert!(rows.iter().all(|r| r["reference"] == "cached"), "{rows:?}");

    // A damaged cache file is found, re-rendered and replaced; never trusted, never a panic.
    let cache = d.path().join("cache");
    let file = std::fs::read_dir(&cache).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|x| x == "ref"));
    let file = file.expect("a cache file");
    let mut bytes = std::fs::read(&file).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    std::fs::write(&file, &bytes).unwrap();
    let (o, rows) = study(&scene, d.path());
    let e = stderr(&o);
    assert!(o.status.success() && e.contains("checksum") && e.contains("re-rendered") && !e.contains("panicked"), "{e}");
    assert!(rows.iter().all(|r| r["reference"] == "rerendered"), "{rows:?}");
    let (o, _) = study(&scene, d.path());
    assert!(stderr(&o).contains("reference cache hit"), "the replaced file is used: {}", stderr(&o));
}

#[test]
fn study_errors_name_the_bad_axis_and_the_bad_scene() {
    let d = tempfile::tempdir().unwrap();
    let scene = small_scene(d.path());
    let o = volcast(&["study", scene.to_str().unwrap(), "--axes", "step,glow"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("unknown axis \"glow\"") && e.contains("step, filter, precision, integration") && e.contains("tf_table"),
        "{e}"
    );
    let o = volcast(&["study", "/nonexistent/scene.toml", "--cache-dir", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/nonexistent/scene.toml") && !stderr(&o).contains("panicked"), "{}", stderr(&o));
    let o = volcast(&["study", scene.to_str().unwrap(), "--backend", "cpu", "--cache-dir", d.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("times a GPU backend"), "{}", stderr(&o));
}
