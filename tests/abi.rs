//! The generated GPU interface is the checked-in one: `wgsl/abi.wgsl` and `opencl/abi.h` are
//! what `volcast::abi::emit` writes from the Rust structs and enums, and every shared struct
//! lays out in the shaders where Rust has it.
//!
//! `VOLCAST_BLESS=1 cargo test --test suite abi::` rewrites the files after a change to `crates/volcast-core/src/abi/`.

use volcast::abi::emit;

/// Compares `path` with `text`; under VOLCAST_BLESS=1 writes it instead.
fn check_generated(path: &str, text: &str) {
    let full = format!("{}/{path}", env!("CARGO_MANIFEST_DIR"));
    if std::env::var("VOLCAST_BLESS").as_deref() == Ok("1") {
        std::fs::write(&full, text).unwrap_or_else(|e| panic!("writing {full}: {e}"));
        return;
    }
    let on_disk = std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("reading {full}: {e}"));
    if on_disk != text {
        let line = on_disk
            .lines()
            .zip(text.lines())
            .position(|(a, b)| a != b)
            .map_or_else(|| on_disk.lines().count().min(text.lines().count()) + 1, |i| i + 1);
        panic!(
            "{path} differs from what crates/volcast-core/src/abi/ generates (first at line {line}): rerun with \
             VOLCAST_BLESS=1 cargo test --test suite abi::, and commit both"
        );
    }
}

#[test]
fn checked_in_wgsl_abi_is_the_generated_one() {
    check_generated(emit::WGSL_PATH, &emit::wgsl());
}

#[test]
fn checked_in_opencl_abi_is_the_generated_one() {
    check_generated(emit::OPENCL_PATH, &emit::opencl());
}

#[test]
fn every_shared_struct_lays_out_at_the_rust_offsets() {
    for d in volcast::abi::STRUCTS {
        emit::check_layout(d).unwrap();
    }
}

#[test]
fn a_struct_with_implicit_padding_is_refused() {
    // A u32 then a vec3: the shaders align the vec3 at 16, Rust's [f32; 3] sits at 4.
    use volcast::abi::{Field, StructDef, Ty};
    const FIELDS: &[Field] = &[
        Field { name: "a", doc: "", ty: Ty::U32, offset: 0, atomic: false },
        Field { name: "v", doc: "", ty: Ty::Vec3F, offset: 4, atomic: false },
    ];
    let d = StructDef { rust: "Bad", gpu: "Bad", doc: "", size: 16, fields: FIELDS };
    let e = emit::check_layout(&d).unwrap_err();
    assert!(e.contains("Bad.v") && e.contains("byte 16") && e.contains("Rust at 4"), "{e}");
}

#[test]
fn constants_are_named_once_with_distinct_values_per_group() {
    let mut names = std::collections::HashSet::new();
    for g in volcast::abi::constants() {
        let mut values = std::collections::HashSet::new();
        for c in &g.items {
            assert!(names.insert(c.name.clone()), "{} named twice", c.name);
            assert!(values.insert(c.value) || g.doc.starts_with("Bits"), "{}: value {} twice in {}", c.name, c.value, g.doc);
        }
    }
    for must in ["MODE_ISO", "SKIP_NN_OCTANT", "GRADIENT_PRECOMPUTED", "OCTANT_ATLAS", "ORDER_MORTON", "FLAG_FINISHED"] {
        assert!(names.contains(must), "no constant {must}");
    }
}
