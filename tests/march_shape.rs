//! The three marches have the same shape: the functions of the ray march in WGSL
//! (wgsl/march.wgsl with its layer source wgsl/layers_tex.wgsl), OpenCL (opencl/march.h) and
//! the CPU reference (crates/volcast-core/src/backend/cpu/march.rs) are the same list of names, and each calls the
//! same march functions (its stages). A function or a stage added in one language and not the
//! others fails here with the missing names, unless `HELPERS` says why that language alone
//! needs it.
//!
//! A language's helpers (functions the others do not have, such as a split forced by OpenCL C
//! 1.2) are expanded where they are called: a stage reached through a helper still counts.

use std::collections::{BTreeMap, BTreeSet};

/// The march files of each language, from the repository root.
const LANGS: [(&str, &[&str]); 3] = [
    ("WGSL", &["wgsl/march.wgsl", "wgsl/layers_tex.wgsl"]),
    ("OpenCL", &["opencl/march.h"]),
    ("CPU", &["crates/volcast-core/src/backend/cpu/march.rs"]),
];

/// Functions only one or two languages have, and why: they are expanded into their callers and
/// are not compared.
const HELPERS: &[(&str, &str, &str)] = &[
    ("WGSL", "pixel_of_id", "WGSL's multi-pass stages number rays by id; the others are handed the pixel"),
    ("WGSL", "geo_resume", "the multi-pass resume; OpenCL's is geo_load in multipass.cl, the CPU's in march_passes"),
    ("WGSL", "composite_layer", "a layer's over; the CPU's is Accum::layer in backend/cpu/mod.rs"),
    ("WGSL", "march_window_preint", "WGSL has no preprocessor: pre-integration is its own window function"),
    ("WGSL", "layer_inf", "WGSL has no infinity literal"),
    ("WGSL", "layer_count", "the layer source's count (a texture read); OpenCL and the CPU read a field"),
    ("WGSL", "layer_color", "a layer's colour from the layer texture; the CPU reads the layer list"),
    ("WGSL", "opaque_depth", "the opaque surface from the layer texture; the CPU reads the layer list"),
    ("OpenCL", "composite_layer", "a layer's over; the CPU's is Accum::layer in backend/cpu/mod.rs"),
    ("OpenCL", "layer_color", "a layer's colour from the layer buffer; the CPU reads the layer list"),
    ("OpenCL", "section_bit", "the section counter's bit (WGSL inlines it)"),
    ("OpenCL", "pass_marking", "pass_to plus the section bits, one function for OpenCL's multi-pass kernel"),
    ("OpenCL", "iso_record", "the deferred iso hit's write (WGSL's is in iso.wgsl, the CPU's in its caller)"),
    ("OpenCL", "march_piece", "march_segment's body per piece, split out because OpenCL C has no closures"),
    ("CPU", "march_passes", "the multi-pass schedule on the CPU; the GPUs' is their stage files"),
    ("CPU", "march_window_preint", "pre-integration's window on the CPU (as in WGSL)"),
];

/// March functions that are reads, not stages: each language reads the layer list where its
/// data sits (the CPU in the segment loop, the GPUs inside `pass_to` and the skip), so calls to
/// them are not compared.
const ACCESSORS: &[&str] = &["layer_at", "flip_at"];

/// The same function under another name in one language.
const ALIASES: &[(&str, &str, &str)] = &[("CPU", "new", "geo_begin")];

/// `name` as the other languages call it (`ALIASES`).
fn alias<'a>(lang: &str, name: &'a str) -> &'a str {
    ALIASES.iter().find(|(l, from, _)| *l == lang && *from == name).map_or(name, |(_, _, to)| to)
}

fn strip_comments(src: &str) -> String {
    src.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// The identifier that ends at byte `end` of `s`.
fn ident_before(s: &str, end: usize) -> Option<&str> {
    let b = s.as_bytes();
    let mut i = end;
    while i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_') {
        i -= 1;
    }
    (i < end).then(|| &s[i..end])
}

/// The body `{ ... }` that opens at byte `open`.
fn body_at(s: &str, open: usize) -> &str {
    let mut depth = 0;
    for (i, c) in s[open..].char_indices() {
        match c {
            '{' => depth += 1,
            '}' => {
                depth -= 1;
                if depth == 0 {
                    return &s[open..open + i + 1];
                }
            }
            _ => {}
        }
    }
    &s[open..]
}

/// Every function defined in `src` with its body (several bodies for a name that preprocessor
/// branches define more than once).
fn functions(lang: &str, src: &str) -> BTreeMap<String, Vec<String>> {
    let s = strip_comments(src);
    let mut out: BTreeMap<String, Vec<String>> = BTreeMap::new();
    let mut at = 0;
    for line in s.split_inclusive('\n') {
        let start = at;
        at += line.len();
        let t = line.trim_start();
        let is_def = match lang {
            "CPU" => {
                t.starts_with("fn ")
                    || t.starts_with("pub fn ")
                    || t.starts_with("pub(super) fn ")
                    || t.starts_with("pub(crate) fn ")
            }
            "WGSL" => line.starts_with("fn "),
            // A definition starts at column 0 with a type, and reaches `{` before any `;`.
            _ => {
                !line.starts_with([' ', '#', '}', '\n', '\t']) && line.contains('(') && !t.starts_with("struct ")
                    || line.starts_with("struct ") && line.contains('(')
            }
        };
        if !is_def {
            continue;
        }
        // After `fn ` where there is one (`pub(super) fn` has a parenthesis of its own).
        let from = line.find("fn ").map_or(0, |i| i + 3);
        let Some(paren) = line[from..].find('(').map(|p| p + from) else { continue };
        let Some(name) = ident_before(line, paren) else { continue };
        let rest = &s[start + paren..];
        let (Some(open), semi) = (rest.find('{'), rest.find(';')) else { continue };
        if lang == "OpenCL" && semi.is_some_and(|sc| sc < open) {
            continue;
        }
        let name = alias(lang, name);
        out.entry(name.to_string()).or_default().push(body_at(&s, start + paren + open).to_string());
    }
    out
}

/// Names called in `body` (`name(`), not through a path (`Vec::new(`) and not a definition.
fn calls(lang: &str, body: &str) -> Vec<String> {
    let mut v = Vec::new();
    for (i, _) in body.match_indices('(') {
        let mut end = i;
        while end > 0 && body.as_bytes()[end - 1] == b' ' {
            end -= 1;
        }
        let Some(name) = ident_before(body, end) else { continue };
        let before = &body[..end - name.len()];
        if before.ends_with("::") || before.ends_with("fn ") {
            continue;
        }
        let name = alias(lang, name);
        v.push(name.to_string());
    }
    v
}

struct March {
    lang: &'static str,
    funcs: BTreeMap<String, Vec<String>>,
}

impl March {
    fn load(lang: &'static str, files: &[&str]) -> March {
        let mut funcs = BTreeMap::new();
        for f in files {
            let path = format!("{}/{f}", env!("CARGO_MANIFEST_DIR"));
            let src = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
            for (k, v) in functions(lang, &src) {
                funcs.entry(k).or_insert_with(Vec::new).extend(v);
            }
        }
        March { lang, funcs }
    }
    fn helper(&self, name: &str) -> bool {
        HELPERS.iter().any(|(l, n, _)| *l == self.lang && *n == name)
    }
    /// The march's own functions: every function but the helpers.
    fn names(&self) -> BTreeSet<String> {
        self.funcs.keys().filter(|n| !self.helper(n)).cloned().collect()
    }
    /// The march functions `name` calls, through helpers.
    fn stages(&self, name: &str, seen: &mut BTreeSet<String>) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        for body in self.funcs.get(name).into_iter().flatten() {
            for c in calls(self.lang, body) {
                if c == name || !self.funcs.contains_key(&c) || ACCESSORS.contains(&c.as_str()) {
                    continue;
                }
                if self.helper(&c) {
                    if seen.insert(c.clone()) {
                        out.extend(self.stages(&c, seen));
                    }
                } else {
                    out.insert(c);
                }
            }
        }
        out
    }
}

fn marches() -> Vec<March> {
    LANGS.iter().map(|(l, f)| March::load(l, f)).collect()
}

#[test]
fn the_three_marches_define_the_same_functions() {
    let m = marches();
    let all: BTreeSet<String> = m.iter().flat_map(|x| x.names()).collect();
    let mut missing = Vec::new();
    for x in &m {
        let names = x.names();
        let lacks: Vec<&String> = all.difference(&names).collect();
        if !lacks.is_empty() {
            missing.push(format!("{} lacks {lacks:?}", x.lang));
        }
    }
    assert!(missing.is_empty(), "the marches differ: {}", missing.join("; "));
    assert!(all.len() >= 10, "too few march functions found ({all:?}): the parser lost them");
}

#[test]
fn each_march_function_has_the_same_stages_in_every_language() {
    let m = marches();
    let names = m[0].names();
    let mut differ = Vec::new();
    for n in &names {
        let stages: Vec<BTreeSet<String>> = m.iter().map(|x| x.stages(n, &mut BTreeSet::new())).collect();
        let all: BTreeSet<&String> = stages.iter().flatten().collect();
        for (x, s) in m.iter().zip(&stages) {
            let lacks: Vec<&&String> = all.iter().filter(|c| !s.contains(**c)).collect();
            if !lacks.is_empty() {
                differ.push(format!("{}'s {n} does not call {lacks:?}", x.lang));
            }
        }
    }
    assert!(differ.is_empty(), "stages differ: {}", differ.join("; "));
}

#[test]
fn every_helper_exists_in_its_language() {
    // A stale HELPERS entry would excuse a function nobody has.
    let m = marches();
    for (lang, name, _) in HELPERS {
        let x = m.iter().find(|x| x.lang == *lang).unwrap();
        assert!(x.funcs.contains_key(*name), "HELPERS names {lang}'s {name}, which it does not define");
    }
}

#[test]
fn a_stage_added_to_one_language_is_found() {
    // The parser sees a new stage: an extra call in WGSL's march_segment.
    let mut m = marches();
    let w = &mut m[0];
    let body = w.funcs.get_mut("march_segment").unwrap();
    body.push("{ finish_layers(g); }".into());
    assert!(w.stages("march_segment", &mut BTreeSet::new()).contains("finish_layers"));
    let cpu = &m[2];
    assert!(!cpu.stages("march_segment", &mut BTreeSet::new()).contains("finish_layers"));
}
