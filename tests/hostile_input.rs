//! Hostile and extreme input through the binary, as a careless or hostile user would give it: a
//! corpus generated from rules (scene keys and values, NRRD headers, raw volumes, OBJ meshes,
//! command lines, output paths), each input run through `volcast render` (the CPU backend, and
//! the GPU backends where its class reaches them) and `volcast info`. Every bad input must end
//! in exit status 1 with a message that names the file (or flag) and the problem, never a panic,
//! never a leftover file, within `RUN_BOUND`; the valid extremes (`-o /dev/null`, an output
//! through a symbolic link) must work and leave the link and the device as they were.
//!
//! Longer than 700 lines would be one rule per line; the rules are grouped by input class.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longest a bad input may take to be refused: every check runs before the work (a hang or a
/// render of a refused scene would take far longer on these machines).
const RUN_BOUND: Duration = Duration::from_secs(30);

/// A valid scene over a small phantom, into which the rules splice their bad keys.
const BASE_SCENE: &str = r#"[volume]
phantom = "sphere"
size = 16

[transfer]
points = [[0.0, 0, 0, 0, 0], [0.5, 0.8, 0.5, 0.3, 0.2], [1.0, 1, 1, 1, 0.8]]

[camera]
eye = [1.1, 0.8, 1.3]

[image]
size = [16, 16]

[render]
step = 0.5
"#;

/// One input: files to write into a fresh directory (a name ending in '/' is a directory to
/// make), the arguments (`{dir}` stands for that directory), the backends it runs on, and what
/// stderr must say (each, case-insensitively).
struct Case {
    name: String,
    files: Vec<(String, Vec<u8>)>,
    args: Vec<String>,
    backends: &'static [&'static str],
    expect: Vec<String>,
}

const CPU: &[&str] = &["cpu"];
const ALL: &[&str] = &["cpu", "wgpu", "opencl"];

fn case(name: &str, files: Vec<(&str, Vec<u8>)>, args: &[&str], backends: &'static [&'static str], expect: &[&str]) -> Case {
    Case {
        name: name.into(),
        files: files.into_iter().map(|(n, b)| (n.to_string(), b)).collect(),
        args: args.iter().map(|s| s.to_string()).collect(),
        backends,
        expect: expect.iter().map(|s| s.to_string()).collect(),
    }
}

/// The base scene with `key = value` set in `[section]` (replacing the key if it is there).
fn scene_with(section: &str, key: &str, value: &str) -> String {
    let mut out = String::new();
    let mut in_section = false;
    let mut done = false;
    for line in BASE_SCENE.lines() {
        if line.starts_with('[') {
            if in_section && !done {
                out.push_str(&format!("{key} = {value}\n"));
                done = true;
            }
            in_section = line.trim() == format!("[{section}]");
        }
        if in_section && line.split('=').next().is_some_and(|k| k.trim() == key) {
            out.push_str(&format!("{key} = {value}\n"));
            done = true;
            continue;
        }
        out.push_str(line);
        out.push('\n');
    }
    if !done {
        if !in_section {
            out.push_str(&format!("\n[{section}]\n"));
        }
        out.push_str(&format!("{key} = {value}\n"));
    }
    out
}

/// A scene case: `s.toml` with `[section] key = value`, rendered.
fn scene_case(section: &str, key: &str, value: &str, backends: &'static [&'static str], expect: &[&str]) -> Case {
    let text = scene_with(section, key, value);
    let mut exp = vec!["s.toml"];
    exp.extend_from_slice(expect);
    case(
        &format!("scene [{section}] {key} = {value}"),
        vec![("s.toml", text.into_bytes())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        backends,
        &exp,
    )
}

fn scene_cases() -> Vec<Case> {
    let mut v = Vec::new();
    let image = |val: &str, b, e: &[&str]| scene_case("image", "size", val, b, e);
    v.push(image("[0, 16]", ALL, &["zero"]));
    v.push(image("[4294967295, 1]", ALL, &["size"]));
    v.push(image("[100000, 100000]", ALL, &["size"]));
    v.push(image("[32769, 1]", ALL, &["32768"]));
    v.push(image("[8193, 8193]", CPU, &["pixels"]));
    v.push(image("[-1, 16]", CPU, &["size"]));
    v.push(image("\"big\"", CPU, &["size"]));
    v.push(image("[16]", CPU, &["size"]));
    for (val, e) in [("0", "step"), ("-1", "step"), ("1e-9", "step"), ("nan", "step"), ("inf", "step"), ("\"fine\"", "step")] {
        v.push(scene_case("render", "step", val, CPU, &[e]));
    }
    for val in ["0", "2", "-0.5", "nan"] {
        v.push(scene_case("render", "termination", val, CPU, &["termination"]));
    }
    for val in ["0", "5000", "-3"] {
        v.push(scene_case("render", "samples_per_pass", val, CPU, &["samples_per_pass"]));
    }
    for val in ["[65536, 65536]", "[3, 4]", "[2048, 1]", "[0, 8]", "[4294967295, 4294967295]"] {
        v.push(scene_case("render", "tile", val, ALL, &["tile"]));
    }
    for val in ["0", "17", "1000"] {
        v.push(scene_case("render", "layers", val, CPU, &["layers"]));
    }
    for (key, val) in [
        ("mode", "\"volume\""),
        ("skip", "\"fast\""),
        ("passes", "\"triple\""),
        ("filter", "\"cubic\""),
        ("pixel_order", "\"spiral\""),
        ("peel", "\"magic\""),
        ("nn_build", "\"slow\""),
    ] {
        v.push(scene_case("render", key, val, CPU, &[key]));
    }
    v.push(scene_case("render", "unknown_key", "1", CPU, &["unknown_key"]));
    for val in ["[2, 0, 0]", "[-1, 0, 0]", "[nan, 0, 0]", "[0, 0]"] {
        v.push(scene_case("image", "background", val, CPU, &["background"]));
    }
    // Camera: magnitudes that cannot be represented, degenerate frames.
    for (key, val, e) in [
        ("eye", "[1e20, 0, 0]", "farther"),
        ("eye", "[1e39, 0, 0]", "farther"),
        ("eye", "[1e300, 1, 1]", "farther"),
        ("eye", "[0, 0, 0]", "coincide"),
        ("eye", "[nan, 0, 1]", "finite"),
        ("eye", "[inf, 0, 1]", "finite"),
        ("target", "[1e12, 0, 0]", "farther"),
        ("up", "[0, 0, 0]", "up"),
        ("up", "[1.1, 0.8, 1.3]", "parallel"),
        ("fov", "0", "fov"),
        ("fov", "180", "fov"),
        ("fov", "-5", "fov"),
        ("fov", "nan", "fov"),
        ("projection", "\"fisheye\"", "projection"),
    ] {
        v.push(scene_case("camera", key, val, if e == "farther" { ALL } else { CPU }, &[e]));
    }
    // Transfer functions.
    for val in
        ["[]", "[[0.5, 1, 1, 1, 2]]", "[[0, 0, 0]]", "[[nan, 0, 0, 0, 0]]", "[[1e300, 0, 0, 0, 0]]", "[[0.5, -1, 0, 0, 0.5]]"]
    {
        v.push(scene_case("transfer", "points", val, CPU, &["point"]));
    }
    // Volumes: phantom sizes allocated before they were checked, spacings, windows.
    for val in ["100000", "[4000000000, 4000000000, 4000000000]", "0", "[0, 16, 16]", "-4"] {
        v.push(scene_case("volume", "size", val, CPU, &["size"]));
    }
    v.push(scene_case("volume", "phantom", "\"teapot\"", CPU, &["phantom"]));
    for val in ["[1, 1, 1e-9]", "[1e300, 1, 1]", "[1e-300, 1, 1]"] {
        v.push(scene_case("volume", "spacing", val, ALL, &["spacing"]));
    }
    for val in ["[0, 0, 0]", "[-1, 1, 1]", "[nan, 1, 1]", "[1, 1]"] {
        v.push(scene_case("volume", "spacing", val, CPU, &["spacing"]));
    }
    for val in ["[5, 5]", "[1, 0]", "[nan, 1]", "[0, inf]", "[1]"] {
        v.push(scene_case("volume", "window", val, CPU, &["window"]));
    }
    let missing =
        scene_with("volume", "path", "\"missing.nhdr\"").replace("phantom = \"sphere\"\n", "").replace("size = 16\n", "");
    v.push(case(
        "scene: volume file missing",
        vec![("s.toml", missing.into_bytes())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["missing.nhdr"],
    ));
    v.push(scene_case("volume", "path", "\"v.nhdr\"", CPU, &["path", "phantom"]));
    v.push(case(
        "scene: not TOML",
        vec![("s.toml", b"[volume\nphantom = ".to_vec())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["s.toml"],
    ));
    v.push(case(
        "scene: binary",
        vec![("s.toml", vec![0xff, 0xfe, 0, 1, 2])],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["s.toml"],
    ));
    v.push(case(
        "scene: empty",
        vec![("s.toml", Vec::new())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["s.toml", "volume"],
    ));
    v
}

/// A NRRD header (attached data of `data`) as a scene's volume, rendered; and `info` on it.
fn nrrd_cases() -> Vec<Case> {
    let good = |sizes: &str, extra: &str| {
        format!("NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: {sizes}\nencoding: raw\n{extra}data file: v.raw\n")
    };
    let mut headers: Vec<(&str, String, Vec<u8>, &str)> = vec![
        ("no magic", "NRDD0004\ntype: uchar\n".into(), vec![0; 8], "nrrd"),
        ("empty header", String::new(), vec![0; 8], "v.nhdr"),
        ("dimension 2", good("4 4", "").replace("dimension: 3", "dimension: 2"), vec![0; 16], "dimension"),
        ("dimension 9", good("4 4 4", "").replace("dimension: 3", "dimension: 9"), vec![0; 64], "dimension"),
        ("sizes zero", good("0 4 4", ""), vec![0; 0], "size"),
        ("sizes too few", good("4 4", ""), vec![0; 16], "sizes"),
        ("sizes text", good("a b c", ""), vec![0; 8], "sizes"),
        ("sizes huge", good("100000 100000 100000", ""), vec![0; 64], "100000"),
        ("sizes overflow", good("4294967295 4294967295 4294967295", ""), vec![0; 64], "too"),
        ("sizes negative", good("-4 4 4", ""), vec![0; 64], "sizes"),
        ("type unknown", good("4 4 4", "").replace("unsigned char", "quaternion"), vec![0; 64], "type"),
        ("encoding unknown", good("4 4 4", "").replace("encoding: raw", "encoding: zip64"), vec![0; 64], "encoding"),
        ("data short", good("4 4 4", ""), vec![0; 10], "v.raw"),
        ("data missing", good("4 4 4", "").replace("v.raw", "nothere.raw"), vec![], "nothere.raw"),
        ("gzip truncated", good("4 4 4", "").replace("encoding: raw", "encoding: gzip"), vec![0x1f, 0x8b, 8, 0, 0, 0], "v.raw"),
        ("gzip garbage", good("4 4 4", "").replace("encoding: raw", "encoding: gzip"), vec![7; 40], "v.raw"),
        ("spacings negative", good("4 4 4", "spacings: -1 1 1\n"), vec![0; 64], "spacing"),
        ("spacings zero", good("4 4 4", "spacings: 0 1 1\n"), vec![0; 64], "spacing"),
        ("spacings nan", good("4 4 4", "spacings: nan 1 1\n"), vec![0; 64], "spacing"),
        ("spacings text", good("4 4 4", "spacings: a b c\n"), vec![0; 64], "spacing"),
        ("endian unknown", good("4 4 4", "endian: middle\n").replace("unsigned char", "short"), vec![0; 128], "endian"),
        ("byte skip past end", good("4 4 4", "byte skip: 1000\n"), vec![0; 64], "v.raw"),
        ("line skip past end", good("4 4 4", "line skip: 1000\n"), vec![0; 64], "v.raw"),
        (
            "ascii bad value",
            good("2 2 2", "").replace("encoding: raw", "encoding: ascii").replace("unsigned char", "float"),
            b"1 2 3 x 5 6 7 8".to_vec(),
            "v.raw",
        ),
        (
            "ascii too few",
            good("2 2 2", "").replace("encoding: raw", "encoding: ascii").replace("unsigned char", "float"),
            b"1 2 3".to_vec(),
            "v.raw",
        ),
        (
            "ascii overflow f32",
            good("2 2 2", "").replace("encoding: raw", "encoding: ascii").replace("unsigned char", "float"),
            b"1 2 3 1e39 5 6 7 8".to_vec(),
            "inf",
        ),
        (
            "ascii inf",
            good("2 2 2", "").replace("encoding: raw", "encoding: ascii").replace("unsigned char", "float"),
            b"1 2 3 inf 5 6 7 8".to_vec(),
            "inf",
        ),
        (
            "ascii nan",
            good("2 2 2", "").replace("encoding: raw", "encoding: ascii").replace("unsigned char", "float"),
            b"1 2 nan 4 5 6 7 8".to_vec(),
            "nan",
        ),
        ("no data file", "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n".into(), vec![], "v.nhdr"),
        ("field without colon", good("4 4 4", "what is this\n"), vec![0; 64], "v.nhdr"),
        ("binary header", "NRRD0004\n\u{0}\u{1}\u{2}".into(), vec![], "v.nhdr"),
    ];
    // A gzip bomb: a small stream that inflates far past the header's 64 bytes.
    {
        use std::io::Write;
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
        e.write_all(&vec![0u8; 50_000_000]).unwrap();
        let bomb = e.finish().unwrap();
        headers.push(("gzip bomb", good("4 4 4", "").replace("encoding: raw", "encoding: gzip"), bomb, "v.raw"));
    }
    let mut v = Vec::new();
    for (name, header, data, expect) in headers {
        let scene = scene_with("volume", "path", "\"v.nhdr\"").replace("phantom = \"sphere\"\n", "").replace("size = 16\n", "");
        let files = vec![("v.nhdr", header.into_bytes()), ("v.raw", data), ("s.toml", scene.into_bytes())];
        v.push(case(
            &format!("nrrd: {name} (render)"),
            files.clone(),
            &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
            CPU,
            &[expect],
        ));
        v.push(case(&format!("nrrd: {name} (info)"), files, &["info", "{dir}/v.nhdr"], CPU, &[expect]));
    }
    v
}

fn raw_cases() -> Vec<Case> {
    let scene = |extra: &str| {
        format!("[volume]\npath = \"v.raw\"\n{extra}\n[image]\nsize = [16, 16]\n[camera]\neye = [1.1, 0.8, 1.3]\n").into_bytes()
    };
    let mut v = Vec::new();
    for (name, extra, data, expect) in [
        ("dims mismatch", "dims = [4, 4, 4]\ntype = \"u8\"", vec![0u8; 10], "v.raw"),
        ("dims missing", "type = \"u8\"", vec![0u8; 64], "dims"),
        ("dims zero", "dims = [0, 4, 4]\ntype = \"u8\"", vec![0u8; 64], "dims"),
        ("dims huge", "dims = [100000, 100000, 100000]\ntype = \"u8\"", vec![0u8; 64], "100000"),
        ("dims overflow", "dims = [4294967295, 4294967295, 4294967295]\ntype = \"u8\"", vec![0u8; 64], "dims"),
        ("type unknown", "dims = [4, 4, 4]\ntype = \"u128\"", vec![0u8; 64], "type"),
        ("endian unknown", "dims = [4, 4, 4]\ntype = \"u16\"\nendian = \"middle\"", vec![0u8; 128], "endian"),
        ("header past end", "dims = [4, 4, 4]\ntype = \"u8\"\nheader_bytes = 100000", vec![0u8; 64], "v.raw"),
        (
            "f32 inf voxel",
            "dims = [2, 2, 2]\ntype = \"f32\"",
            [1.0f32, 2.0, f32::INFINITY, 4.0, 5.0, 6.0, 7.0, 8.0].iter().flat_map(|f| f.to_le_bytes()).collect(),
            "inf",
        ),
        (
            "f32 nan voxel",
            "dims = [2, 2, 2]\ntype = \"f32\"",
            [1.0f32, f32::NAN, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0].iter().flat_map(|f| f.to_le_bytes()).collect(),
            "nan",
        ),
        (
            "nan replacement out of range",
            "dims = [2, 2, 2]\ntype = \"f32\"\nnan = 1e300",
            [1.0f32, f32::NAN, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0].iter().flat_map(|f| f.to_le_bytes()).collect(),
            "nan",
        ),
        ("missing file", "dims = [4, 4, 4]\ntype = \"u8\"", vec![], "v.raw"),
    ] {
        let mut files = vec![("s.toml", scene(extra))];
        if name != "missing file" {
            files.push(("v.raw", data));
        }
        v.push(case(&format!("raw: {name}"), files, &["render", "{dir}/s.toml", "-o", "{dir}/out.png"], CPU, &[expect]));
    }
    v
}

fn obj_cases() -> Vec<Case> {
    let mut v = Vec::new();
    let tri = "v 0 0 0\nv 0.3 0 0\nv 0 0.3 0\n";
    for (name, obj, extra, expect) in [
        ("index zero", format!("{tri}f 0 1 2\n"), "", "m.obj"),
        ("index past end", format!("{tri}f 1 2 9\n"), "", "m.obj"),
        ("negative past start", format!("{tri}f -1 -2 -9\n"), "", "m.obj"),
        ("no faces", tri.to_string(), "", "m.obj"),
        ("empty", String::new(), "", "m.obj"),
        ("nan vertex", "v nan 0 0\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n".to_string(), "", "m.obj"),
        ("inf vertex", "v inf 0 0\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n".to_string(), "", "m.obj"),
        ("garbage vertex", "v a b c\nv 0.3 0 0\nv 0 0.3 0\nf 1 2 3\n".to_string(), "", "m.obj"),
        ("binary", "\u{0}\u{1}\u{2}\u{3}".to_string(), "", "m.obj"),
        ("mtl missing", format!("mtllib nothere.mtl\nusemtl red\n{tri}f 1 2 3\n"), "no_color", "nothere.mtl"),
        ("scaled 1e14", format!("{tri}f 1 2 3\n"), "transform = { scale = 1e14 }", "m.obj"),
        ("scaled zero", format!("{tri}f 1 2 3\n"), "transform = { scale = 0 }", "scale"),
        ("translated far", format!("{tri}f 1 2 3\n"), "transform = { translate = [1e6, 0, 0] }", "m.obj"),
        ("color out of range", format!("{tri}f 1 2 3\n"), "color_bad", "color"),
    ] {
        let color = match extra {
            "no_color" => String::new(),
            "color_bad" => "color = [2, 0, 0, 0.5]\n".into(),
            _ => "color = [0.2, 0.5, 1.0, 0.3]\n".into(),
        };
        let transform = if extra.starts_with("transform") { format!("{extra}\n") } else { String::new() };
        let scene = format!("{BASE_SCENE}\n[[mesh]]\npath = \"m.obj\"\n{color}{transform}");
        let backends: &'static [&'static str] = if name.contains("scaled 1e14") || name.contains("far") { ALL } else { CPU };
        v.push(case(
            &format!("obj: {name}"),
            vec![("m.obj", obj.into_bytes()), ("s.toml", scene.into_bytes())],
            &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
            backends,
            &[expect],
        ));
    }
    v.push(case(
        "obj: missing file",
        vec![("s.toml", format!("{BASE_SCENE}\n[[mesh]]\npath = \"gone.obj\"\n").into_bytes())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["gone.obj"],
    ));
    v.push(case(
        "clip: no keep",
        vec![("s.toml", format!("{BASE_SCENE}\n[[clip]]\nplane = [0, 0, 1, 0]\n").into_bytes())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["keep"],
    ));
    v.push(case(
        "clip: zero plane",
        vec![("s.toml", format!("{BASE_SCENE}\n[[clip]]\nplane = [0, 0, 0, 1]\nkeep = \"inside\"\n").into_bytes())],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png"],
        CPU,
        &["plane"],
    ));
    v
}

fn cli_cases() -> Vec<Case> {
    let s = || vec![("s.toml", BASE_SCENE.as_bytes().to_vec())];
    let mut v = Vec::new();
    for size in ["0x0", "0x16", "32769x1", "abc", "16x", "16x16x16", "4294967296x1"] {
        v.push(case(
            &format!("cli: --size {size}"),
            s(),
            &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--size", size],
            CPU,
            &["size"],
        ));
    }
    v.push(case("cli: --size=-5x5", s(), &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--size=-5x5"], CPU, &["size"]));
    v.push(case(
        "cli: --size 100000x100000",
        s(),
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--size", "100000x100000"],
        ALL,
        &["size"],
    ));
    v.push(case(
        "cli: unknown backend",
        s(),
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--backend", "vulkan"],
        CPU,
        &["vulkan"],
    ));
    v.push(case("cli: missing scene", vec![], &["render", "{dir}/nothere.toml", "-o", "{dir}/out.png"], CPU, &["nothere.toml"]));
    v.push(case("cli: scene is a directory", vec![("d/", vec![])], &["render", "{dir}/d", "-o", "{dir}/out.png"], CPU, &["d"]));
    v.push(case(
        "cli: output is a directory",
        vec![("s.toml", BASE_SCENE.into()), ("od/", vec![])],
        &["render", "{dir}/s.toml", "-o", "{dir}/od"],
        CPU,
        &["od", "directory"],
    ));
    v.push(case("cli: output dir missing", s(), &["render", "{dir}/s.toml", "-o", "{dir}/nodir/out.png"], CPU, &["nodir"]));
    v.push(case(
        "cli: stats same as output",
        s(),
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--stats", "{dir}/out.png"],
        CPU,
        &["out.png", "same file"],
    ));
    v.push(case(
        "cli: stats same via ./",
        s(),
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--stats", "{dir}/./out.png"],
        CPU,
        &["same file"],
    ));
    v.push(case(
        "cli: stats dir missing",
        s(),
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--stats", "{dir}/nodir/s.json"],
        CPU,
        &["nodir"],
    ));
    v.push(case(
        "cli: stats is a directory",
        vec![("s.toml", BASE_SCENE.into()), ("sd/", vec![])],
        &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--stats", "{dir}/sd"],
        CPU,
        &["sd", "directory"],
    ));
    v.push(case("cli: unknown command", vec![], &["paint", "{dir}/s.toml"], CPU, &["paint"]));
    v.push(case("cli: unknown flag", s(), &["render", "{dir}/s.toml", "-o", "{dir}/out.png", "--colour"], CPU, &["--colour"]));
    v.push(case("cli: counts bad skip", s(), &["counts", "{dir}/s.toml", "--skip", "none,fast"], CPU, &["fast"]));
    v.push(case("cli: bench bad tile", s(), &["bench", "{dir}/s.toml", "--tile", "3x3", "--frames", "1"], CPU, &["tile"]));
    v.push(case("cli: counts csv dir missing", s(), &["counts", "{dir}/s.toml", "--csv", "{dir}/nodir/c.csv"], CPU, &["nodir"]));
    v.push(case("cli: info missing", vec![], &["info", "{dir}/nothere.nhdr"], CPU, &["nothere.nhdr"]));
    v.push(case(
        "cli: demo output dir missing",
        vec![],
        &["demo", "-o", "{dir}/nodir/demo.png", "--backend", "cpu"],
        CPU,
        &["nodir"],
    ));
    v
}

struct Outcome {
    code: Option<i32>,
    stderr: String,
    elapsed: Duration,
}

fn run(dir: &Path, args: &[String], backend: Option<&str>) -> Outcome {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_volcast"));
    let d = dir.display().to_string();
    cmd.args(args.iter().map(|a| a.replace("{dir}", &d)));
    if let Some(b) = backend {
        cmd.args(["--backend", b]);
    }
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    let start = Instant::now();
    let mut child = cmd.spawn().expect("spawn volcast");
    let mut stderr = child.stderr.take().expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut s);
        s
    });
    let code = loop {
        if let Some(st) = child.try_wait().expect("wait") {
            break st.code();
        }
        if start.elapsed() > RUN_BOUND {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    Outcome { code, stderr: reader.join().unwrap_or_default(), elapsed: start.elapsed() }
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(files_in(&p));
        }
        out.push(p);
    }
    out.sort();
    out
}

/// Runs every case on each of its backends; returns the failures.
fn check(cases: &[Case]) -> Vec<String> {
    let mut failures = Vec::new();
    for c in cases {
        for &backend in c.backends {
            let dir = tempfile::tempdir().unwrap();
            for (name, bytes) in &c.files {
                // A name ending in '/' is a directory to make, anything else a file to write.
                let p = dir.path().join(name);
                if name.ends_with('/') {
                    std::fs::create_dir_all(&p).unwrap();
                } else {
                    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
                    std::fs::write(&p, bytes).unwrap();
                }
            }
            let before = files_in(dir.path());
            // `render` takes a backend; the other commands run as given.
            let b = (c.args[0] == "render").then_some(backend);
            if b.is_none() && backend != "cpu" {
                continue;
            }
            let o = run(dir.path(), &c.args, b);
            let what = format!("{} [{backend}]", c.name);
            let low = o.stderr.to_lowercase();
            let after = files_in(dir.path());
            if o.code.is_none() {
                failures.push(format!("{what}: still running after {RUN_BOUND:?} (killed)"));
            } else if o.code != Some(1) {
                failures.push(format!("{what}: exit {:?}, not 1; stderr: {}", o.code, o.stderr.trim()));
            } else if low.contains("panicked") || low.contains("rust_backtrace") {
                failures.push(format!("{what}: panicked: {}", o.stderr.trim()));
            } else if let Some(e) = c.expect.iter().find(|e| !low.contains(&e.to_lowercase())) {
                failures.push(format!("{what}: the message does not say {e:?}: {}", o.stderr.trim()));
            } else if after != before {
                let extra: Vec<_> = after.iter().filter(|p| !before.contains(p)).collect();
                failures.push(format!("{what}: left files behind: {extra:?}"));
            } else if o.elapsed > RUN_BOUND {
                failures.push(format!("{what}: took {:?}", o.elapsed));
            }
        }
    }
    failures
}

fn assert_all_refused(cases: Vec<Case>, class: &str, at_least: usize) {
    assert!(cases.len() >= at_least, "{class}: the corpus has {} inputs, fewer than {at_least}", cases.len());
    let failures = check(&cases);
    assert!(failures.is_empty(), "{class}: {} of {} inputs mishandled:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

#[test]
fn bad_scenes_are_refused_with_a_message_naming_the_file_and_the_problem() {
    assert_all_refused(scene_cases(), "scene", 80);
}

#[test]
fn bad_nrrd_volumes_are_refused_by_render_and_info() {
    assert_all_refused(nrrd_cases(), "nrrd", 60);
}

#[test]
fn bad_raw_volumes_are_refused() {
    assert_all_refused(raw_cases(), "raw", 12);
}

#[test]
fn bad_meshes_and_clips_are_refused() {
    assert_all_refused(obj_cases(), "obj", 16);
}

#[test]
fn bad_command_lines_and_output_paths_are_refused_before_rendering() {
    assert_all_refused(cli_cases(), "cli", 25);
}

/// The valid extremes of output paths: `-o /dev/null` renders and leaves /dev/null a device; an
/// output through a symbolic link writes the file it points to and leaves the link.
#[test]
fn outputs_through_links_and_devices_are_written_without_replacing_them() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("s.toml"), BASE_SCENE).unwrap();
    let args = |o: &str| vec!["render".to_string(), "{dir}/s.toml".into(), "-o".into(), o.to_string()];
    let o = run(dir.path(), &args("/dev/null"), Some("cpu"));
    assert_eq!(o.code, Some(0), "-o /dev/null: {}", o.stderr);
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device(), "/dev/null was replaced");
        let target = dir.path().join("real.png");
        std::fs::write(&target, b"old").unwrap();
        std::os::unix::fs::symlink(&target, dir.path().join("link.png")).unwrap();
        let o = run(dir.path(), &args("{dir}/link.png"), Some("cpu"));
        assert_eq!(o.code, Some(0), "-o link.png: {}", o.stderr);
        let link = std::fs::symlink_metadata(dir.path().join("link.png")).unwrap();
        assert!(link.file_type().is_symlink(), "the link was replaced by a file");
        let png = image::open(&target).expect("the link's target holds the PNG");
        assert_eq!((png.width(), png.height()), (16, 16));
        // Nothing else appeared (no temporary file left).
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().flatten().map(|e| e.file_name()).collect();
        assert_eq!(names.len(), 3, "{names:?}");
    }
}

/// A wgpu run with XDG_RUNTIME_DIR unset (as under cron, sudo or CI) prints no WSI warning:
/// Mesa's Vulkan WSI layer said `error: XDG_RUNTIME_DIR is invalid or not set` on every run,
/// successful ones too, and users read it as a failure.
#[test]
fn wgpu_runs_print_no_wsi_warning_without_xdg_runtime_dir() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo.png");
    let o = Command::new(env!("CARGO_BIN_EXE_volcast"))
        .args(["demo", "--backend", "wgpu", "--size", "16x16", "-o"])
        .arg(&out)
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "demo failed: {err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "stderr carries the WSI warning: {err}");
    assert!(!err.to_lowercase().contains("error"), "stderr reads as a failure: {err}");
    assert!(out.exists());
}
