//! cast.wgsl: one whole ray through the single-pass skeleton (setup, march, composite, finish),
//! shared by the compute ray caster (raycast.wgsl) and the fragment one (fragment.wgsl), so the
//! two entry points run the same source. The same function serves plain scenes and scenes
//! with geometry: the layer source composed in front of march.wgsl decides (GEOMETRY).
//!
//! Needs march.wgsl (and what it needs) in front. With a skip structure (block, nn-*) it skips
//! empty space inside the loop, the way modern single-pass ray casters do.

struct Cast {
    rgb: vec3<f32>,
    // The ray's segment inside the box has positive length.
    hit: bool,
    // Samples evaluated.
    taken: u32,
    // Reached the termination threshold.
    done: bool,
}

fn cast_ray(px: u32, py: u32) -> Cast {
    let ray = setup_ray(px, py);
    let span = setup_span(ray);
    let count = march_count(span);
    var acc = composite_init();
    var g = geo_begin(py * params.image.x + px, span, count);
    var taken = 0u;
    if (MODE == MODE_ISO && count > 0u) {
        iso_begin(ray, g, &acc);
        taken = 1u;
    }
    let w = march_window(ray, &g, &acc, 0u, g.n, true);
    // A ray that misses the box (g.n = 0) still meets its layers and surface here.
    finish_layers(g, &acc);
    iso_finish(py * params.image.x + px, acc);
    iso_flush_counts();
    return Cast(finish(acc), count > 0u, taken + w.taken, acc.done);
}
