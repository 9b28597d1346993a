//! The command line's building blocks, without a GPU: the atomic writer (`volcast::output`), the
//! table printer, the `--size` and `--tile` parsers, the enum options' names, and the charts
//! (rendered, written and decoded again).

use std::path::Path;
use volcast::cli::table::{Column, Table};
use volcast::cli::values::{names, parse_tile, Size};
use volcast::output::{write_atomic, write_png, write_text};
use volcast::plot::{series_colour, BarChart, Series, MAX_DIM, MIN_DIM};

/// The names in `dir`, sorted: a temporary file left behind shows up here.
fn entries(dir: &Path) -> Vec<String> {
    let names = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned());
    let mut v: Vec<String> = names.collect();
    v.sort();
    v
}

fn failing(w: &mut dyn std::io::Write) -> std::io::Result<()> {
    w.write_all(b"half a file")?;
    w.flush()?;
    Err(std::io::Error::other("disk full"))
}

#[test]
fn atomic_write_replaces_the_target_and_leaves_no_temporary_file() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("out.csv");
    write_text(&p, "one\n").unwrap();
    write_text(&p, "two\n").unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "two\n");
    assert_eq!(entries(d.path()), ["out.csv"]);
}

#[test]
fn failed_write_leaves_neither_the_target_nor_a_temporary_file() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("out.csv");
    let e = volcast::error::chain(&write_atomic(&p, failing).unwrap_err());
    assert!(!p.exists());
    assert_eq!(entries(d.path()), Vec::<String>::new());
    // The error names the user's file and the cause, never the temporary file.
    assert!(e.contains(&p.display().to_string()) && e.contains("disk full"), "{e}");
    assert!(!e.contains("partial"), "{e}");
}

#[test]
fn failed_write_keeps_the_existing_file() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("stats.json");
    write_text(&p, "{\"good\": true}\n").unwrap();
    assert!(write_atomic(&p, failing).is_err());
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "{\"good\": true}\n");
    assert_eq!(entries(d.path()), ["stats.json"]);
}

#[test]
fn panicking_writer_removes_its_temporary_file() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("out.png");
    let r = std::panic::catch_unwind(|| {
        write_atomic(&p, |w| -> std::io::Result<()> {
            w.write_all(b"x")?;
            panic!("boom")
        })
    });
    assert!(r.is_err());
    assert_eq!(entries(d.path()), Vec::<String>::new());
}

#[test]
fn failed_rename_and_missing_directory_name_the_target() {
    let d = tempfile::tempdir().unwrap();
    // A directory where the file should go: the write succeeds, the rename cannot.
    let p = d.path().join("out.png");
    std::fs::create_dir(&p).unwrap();
    let e = volcast::error::chain(&write_text(&p, "x").unwrap_err());
    assert!(e.contains(&p.display().to_string()) && !e.contains("partial"), "{e}");
    assert_eq!(entries(d.path()), ["out.png"]);
    let missing = d.path().join("no/such/dir/out.png");
    let e = volcast::error::chain(&write_text(&missing, "x").unwrap_err());
    assert!(e.contains("no/such/dir/out.png") && !e.contains("partial"), "{e}");
}

#[test]
fn png_writer_round_trips_rgb_and_rgba() {
    let d = tempfile::tempdir().unwrap();
    let rgba = image::RgbaImage::from_fn(5, 3, |x, y| image::Rgba([x as u8 * 50, y as u8 * 80, 7, 255 - x as u8]));
    write_png(&d.path().join("a.png"), &rgba).unwrap();
    assert_eq!(image::open(d.path().join("a.png")).unwrap().to_rgba8(), rgba);
    let rgb = image::RgbImage::from_fn(4, 6, |x, y| image::Rgb([x as u8, y as u8, 200]));
    write_png(&d.path().join("b.png"), &rgb).unwrap();
    assert_eq!(image::open(d.path().join("b.png")).unwrap().to_rgb8(), rgb);
    assert_eq!(entries(d.path()), ["a.png", "b.png"]);
}

#[test]
fn table_aligns_cells_under_their_headers() {
    let t = Table::new(2, vec![Column::left("name", 6), Column::right("n", 4), Column::left("note", 0).gap(2)]);
    assert_eq!(t.header(), "  name      n  note");
    assert_eq!(t.line(&["ab", "7", "ok"]), "  ab        7  ok");
    // A wide cell widens its own row only, as format! does; a short row stops early.
    assert_eq!(t.line(&["abcdefgh", "12345", "x"]), "  abcdefgh 12345  x");
    assert_eq!(t.line(&["ab"]), "  ab    ");
    assert_eq!(t.line(&["a", "1", "b", "extra"]), "  a         1  b extra");
    let rows = vec![vec!["x".to_string(), "1".into(), String::new()], vec!["y".into(), "22".into(), "z".into()]];
    assert_eq!(t.render(&rows), "  name      n  note\n  x         1  \n  y        22  z\n");
    // Without headers (a key-value list) there is no header line.
    let kv = Table::new(0, vec![Column::left("", 9), Column::left("", 0)]);
    assert_eq!(kv.render(&[vec!["dims:", "2 x 3"]]), "dims:     2 x 3\n");
}

#[test]
fn size_parses_width_by_height_and_explains_bad_values() {
    assert_eq!("512x384".parse::<Size>(), Ok(Size { width: 512, height: 384 }));
    assert_eq!("16X8".parse::<Size>(), Ok(Size { width: 16, height: 8 }));
    assert_eq!(" 3 x 4".parse::<Size>(), Ok(Size { width: 3, height: 4 }));
    assert_eq!(Size { width: 24, height: 12 }.to_string(), "24x12");
    for (bad, why) in [
        ("512", "expected WIDTHxHEIGHT"),
        ("", "expected WIDTHxHEIGHT"),
        ("0x5", "width and height must be > 0"),
        ("5x0", "width and height must be > 0"),
        ("ax5", "bad width"),
        ("-1x5", "bad width"),
        ("5x", "bad height"),
        ("5x99999999999", "bad height"),
        ("5x5x5", "bad height"),
    ] {
        let e = bad.parse::<Size>().unwrap_err();
        assert!(e.contains(why) && e.contains(&format!("{bad:?}")), "{bad:?}: {e}");
    }
    let mut sc = volcast::Scene::new(volcast::volume::procedural::phantom("sphere", [8, 8, 8]).unwrap());
    Size { width: 30, height: 20 }.apply(&mut sc);
    assert_eq!((sc.width, sc.height), (30, 20));
}

#[test]
fn tile_parser_checks_shape_and_order() {
    let t = parse_tile("32x4-morton").unwrap();
    assert_eq!((t.size, t.order), ([32, 4], volcast::scene::PixelOrder::Morton));
    assert_eq!(parse_tile("16x8").unwrap().order, volcast::scene::PixelOrder::Tile);
    assert!(parse_tile("12x8").unwrap_err().contains("powers of two"));
    let e = parse_tile("8x8-hilbert").unwrap_err();
    assert!(e.contains("expected WxH") && e.contains("linear, tile, morton"), "{e}");
}

/// The names clap accepts are the names the program prints (`name()`), in the same order.
#[test]
fn enum_options_take_the_names_the_program_prints() {
    use volcast::scene::{Mode, Passes, PixelOrder, SkipMode};
    assert_eq!(names::<SkipMode>(), SkipMode::ALL.map(|m| m.name().to_string()));
    assert_eq!(names::<PixelOrder>(), PixelOrder::ALL.map(|m| m.name().to_string()));
    assert_eq!(names::<Mode>(), Mode::ALL.map(|m| m.name().to_string()));
    assert_eq!(names::<Passes>(), ["single", "multi"]);
    assert_eq!(names::<volcast::bench::Path>(), ["compute", "fragment"]);
    let kinds = names::<volcast::backend::BackendKind>();
    assert_eq!(kinds, ["cpu", "wgpu", "fragment", "opencl"]);
    for m in SkipMode::ALL {
        assert_eq!(<SkipMode as clap::ValueEnum>::from_str(m.name(), false), Ok(m));
    }
}

fn chart(categories: &[&str], values: &[f64], log_y: bool) -> BarChart {
    BarChart {
        title: "Frame time".into(),
        x_label: "skip mode".into(),
        y_label: "GPU ms".into(),
        categories: categories.iter().map(|c| c.to_string()).collect(),
        series: vec![Series { name: "compute".into(), values: values.to_vec(), whiskers: None }],
        log_y,
    }
}

/// Per category (the image split into equal vertical strips), the longest vertical run of
/// `colour`: the bar's height in pixels (a legend swatch is far shorter).
fn bar_heights(img: &image::RgbImage, colour: [u8; 3], n: u32) -> Vec<u32> {
    let (w, h) = img.dimensions();
    (0..n)
        .map(|i| {
            (i * w / n..(i + 1) * w / n)
                .map(|x| {
                    let (mut best, mut run) = (0, 0);
                    for y in 0..h {
                        run = if img.get_pixel(x, y).0 == colour { run + 1 } else { 0 };
                        best = best.max(run);
                    }
                    best
                })
                .max()
                .unwrap_or(0)
        })
        .collect()
}

#[test]
fn chart_png_has_its_size_text_and_bars_of_the_right_heights() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("chart.png");
    chart(&["none", "ert"], &[1.0, 4.0], false).save(&p, 900, 500).unwrap();
    assert_eq!(entries(d.path()), ["chart.png"]);
    let img = image::open(&p).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (900, 500));
    let dark = img.pixels().filter(|px| px.0.iter().all(|&c| c < 100)).count();
    assert!(dark > 200, "no text: {dark} dark pixels");
    let c = series_colour(0);
    let h = bar_heights(&img, [c.0, c.1, c.2], 2);
    assert!(h[0] > 40, "{h:?}");
    // A linear axis from 0: the bar of 4 is four times the bar of 1 (to a pixel of rounding).
    let ratio = h[1] as f64 / h[0] as f64;
    assert!((3.9..=4.1).contains(&ratio), "{h:?}");
}

#[test]
fn log_chart_spaces_decades_equally_and_skips_non_positive_values() {
    let img = chart(&["a", "b", "c"], &[10.0, 100.0, 1000.0], true).render(900, 500).unwrap();
    let c = series_colour(0);
    let h = bar_heights(&img, [c.0, c.1, c.2], 3);
    assert!(h[0] > 10 && (h[1] - h[0]).abs_diff(h[2] - h[1]) <= 2, "{h:?}");
    // 0 and -1 have no place on a log axis: only the third bar is drawn.
    let img = chart(&["a", "b", "c"], &[0.0, -1.0, 50.0], true).render(900, 500).unwrap();
    let h = bar_heights(&img, [c.0, c.1, c.2], 3);
    assert!(h[0] < 30 && h[1] < 30 && h[2] > 100, "{h:?}");
}

#[test]
fn degenerate_charts_render_at_the_asked_size() {
    let (nan, inf) = (f64::NAN, f64::INFINITY);
    let long = "an extremely long label that is much wider than any image could be ".repeat(10);
    let mut charts = vec![
        chart(&[], &[1.0], false),
        chart(&["a", "b"], &[nan, nan], false),
        chart(&["a", "b"], &[inf, -inf], true),
        chart(&["a", "b"], &[f64::MAX, f64::MIN_POSITIVE], true),
        chart(&["a", "b"], &[f64::MAX, -f64::MAX], false),
        chart(&["a", "b"], &[0.0, 0.0], false),
        chart(&[long.as_str(), "b\u{2603}"], &[1.0, 2.0, 3.0], false),
        chart(&["x"; 40], &[1.0; 40], true),
    ];
    charts[0].series.clear();
    (charts[5].title, charts[5].y_label) = (long.clone(), long.clone());
    for c in &charts {
        for (w, h) in [(0, 0), (1, 1), (MIN_DIM - 1, 500), (MIN_DIM, MIN_DIM), (800, 500), (2500, 300)] {
            let img = c.render(w, h).unwrap_or_else(|e| panic!("{w}x{h}: {e}"));
            assert_eq!(img.dimensions(), (w, h));
            if w < MIN_DIM || h < MIN_DIM {
                assert!(img.pixels().all(|p| p.0 == [255; 3]));
            }
        }
    }
    assert_eq!(charts[1].render(u32::MAX, 2).unwrap().width(), MAX_DIM);
    // No drawable value: the chart says so rather than drawing an empty axis.
    let img = charts[1].render(400, 300).unwrap();
    let centre = (120..280).flat_map(|x| (120..180).map(move |y| (x, y)));
    assert!(centre.filter(|&(x, y)| img.get_pixel(x, y)[0] < 128).count() > 30);
}

#[test]
fn value_axis_ticks_are_1_2_5_and_cover_the_range() {
    use volcast::plot::{log_ticks, nice_ticks};
    let cases = [(0.0, 7.3, 5), (0.0, 1.0, 4), (-3.2, 12.9, 6), (0.0, 4.2e-4, 5), (0.0, 98765.0, 8), (5.0, 5.0, 4)];
    for &(lo, hi, n) in cases.iter().chain(&[(0.0, 1e300, 3)]) {
        let t = nice_ticks(lo, hi, n);
        assert!(t.len() >= 2 && t.len() <= 2 * n + 2 && t[0] <= lo && *t.last().unwrap() >= hi, "{t:?}");
        let step = t[1] - t[0];
        let mant = step / 10f64.powf(step.log10().floor());
        assert!([1.0, 2.0, 5.0].iter().any(|m| (mant - m).abs() < 1e-6), "step {step}");
        assert!(t.windows(2).all(|p| ((p[1] - p[0]) - step).abs() <= step * 1e-6));
    }
    assert_eq!(log_ticks(2.8, 15.0, 8), vec![1.0, 2.0, 5.0, 10.0, 20.0]);
    let d = log_ticks(0.03, 4200.0, 4);
    assert!(d.len() <= 5 && d[0] <= 0.03 && *d.last().unwrap() >= 4200.0, "{d:?}");
    assert!(d.iter().all(|t| (t.log10() - t.log10().round()).abs() < 1e-9));
    assert!(log_ticks(1e-300, 1e300, 4).len() <= 5);
}

/// Every enum's name (`name()`, derived by strum) is the one it had when each was a hand-written
/// table, and the one clap parses on the command line where the enum is a `ValueEnum`: the
/// CLI, the scene file's messages, the CSVs and `--stats` keep their words.
#[test]
fn enum_names_are_the_words_the_cli_parses() {
    use clap::ValueEnum;
    macro_rules! names_are {
        (clap $t:ty: $($v:ident = $n:literal),*) => {
            $(
                assert_eq!(<$t>::$v.name(), $n);
                assert_eq!(<$t>::$v.to_possible_value().expect("not skipped").get_name(), $n);
            )*
        };
        ($t:ty: $($v:ident = $n:literal),*) => {
            $( assert_eq!(<$t>::$v.name(), $n); )*
        };
    }
    use volcast::scene::{Gradient, Integration, Mode, NnBuild, OctantBind, PixelOrder, Precision, SkipMode};
    names_are!(clap Mode: Composite = "composite", Mip = "mip", Xray = "xray", Iso = "iso");
    names_are!(clap SkipMode: None = "none", Ert = "ert", Block = "block", NnOmni = "nn-omni", NnOctant = "nn-octant", NnView = "nn-view");
    names_are!(clap NnBuild: Fast = "fast", Thesis = "thesis", Gpu = "gpu");
    names_are!(clap OctantBind: Atlas = "atlas", Frame = "frame", Ray = "ray");
    names_are!(clap PixelOrder: Linear = "linear", Tile = "tile", Morton = "morton");
    names_are!(clap Gradient: Central = "central", Precomputed = "precomputed");
    names_are!(clap Integration: Midpoint = "midpoint", Preintegrated = "preintegrated");
    names_are!(clap volcast::scene::auto::Preset: CtBone = "ct-bone", CtSoftTissue = "ct-soft-tissue", MrDefault = "mr-default", Mip = "mip", Iso = "iso");
    names_are!(clap volcast::backend::BackendKind: Cpu = "cpu", Wgpu = "wgpu", Fragment = "fragment", Opencl = "opencl");
    names_are!(clap Precision: Native = "native", U8 = "u8", U16 = "u16", F16 = "f16", F32 = "f32");
    names_are!(volcast::volume::ScalarType: U8 = "u8", I8 = "i8", U16 = "u16", I16 = "i16", U32 = "u32", I32 = "i32", F32 = "f32", F64 = "f64");
    names_are!(volcast::bench::Path: Compute = "compute", Fragment = "fragment");
    names_are!(volcast::study::run::Clock: Gpu = "gpu", Wall = "wall");
}
