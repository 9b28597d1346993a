//! cast.wgsl: one whole ray through the single-pass skeleton (setup, march, composite, finish),
//! shared by the compute ray caster (raycast.wgsl) and the fragment one (fragment.wgsl), so the
//! two entry points run the same source.
//!
//! Needs common.wgsl and skip.wgsl in front. With a skip structure (block, nn-*) it skips empty
//! space inside the loop, the way modern single-pass ray casters do.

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
    let n = march_count(span);
    var acc = composite_init();
    var taken = 0u;
    var i = 0u;
    // Probe the skip structure only after an invisible sample: inside visible matter the
    // next cell is almost always visible too, and a probe costs a texture load.
    var probe = true;
    loop {
        if (i >= n) {
            break;
        }
        if (SKIP_MODE >= 2u && probe) {
            let j = skip_to(ray, span, i, n);
            if (j > i) {
                i = j;
                probe = false;
                continue;
            }
        }
        let ta = span.x + f32(i) * params.box_min.w;
        let tb = min(ta + params.box_min.w, span.y);
        let s = march_sample(ray.origin + (0.5 * (ta + tb)) * ray.dir);
        taken += 1u;
        // Mode none keeps marching a saturated ray (the cost ERT saves) but composites no more.
        if (!acc.done) {
            probe = composite_sample(&acc, s, tb - ta);
        }
        if (acc.done && SKIP_MODE != 0u) {
            break;
        }
        i += 1u;
    }
    return Cast(finish(acc), n > 0u, taken, acc.done);
}
