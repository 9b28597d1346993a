//! stages.wgsl: the per-ray bodies of the multi-pass stages (setup, intermediate, main: the
//! schedule of `GeoRay::march_passes` in backend/cpu/march.rs), one body each for plain rays and rays through
//! geometry, shared by the compute entry points (ray_setup / intermediate / march_pass.wgsl)
//! and the fragment ones (fragment.wgsl). Through geometry, the intermediate stage passes the
//! layers at the ray's position, then reads the skip structure capped at the next layer's
//! segment (the skip counter restarts at every layer, thesis 6.2.3); the main stage marches the
//! pass's window through the layers and flips (march_window). Counts per layer section.
//!
//! Needs multipass.wgsl and march.wgsl in front. A ray's layer and flip indices and its clip
//! state ride in the upper bits of `RayState::flags`, so the state stays 48 bytes
//! (layout::RayState); a plain ray leaves them 0.

// The resume pass a ray reports when it has finished (its pixel is written).
const RESUME_FINISHED: u32 = 0xffffffffu;
// Count per layer section (group 2 binding 5): geometry frames only.
const SECTIONS: bool = GEOMETRY;

struct MarchOutcome {
    taken: u32,
    // The ray reached the termination threshold in this pass.
    terminated: bool,
    finished: bool,
    // Geometry: bit k for each layer section the march processed (0 without geometry).
    sections: u32,
}

// What the setup and intermediate stage bodies report to their entry points (which count).
struct SetupOutcome {
    hit: bool,
    // Geometry: a ray that misses the box can still saturate on its layers.
    terminated: bool,
}

struct InterOutcome {
    resume: u32,
    // Geometry: the layer section the skip was read in, and whether the stage processed the
    // ray at all (a ray saturated by the layers at its position is finished uncounted).
    section: u32,
    counted: bool,
    terminated: bool,
}

fn geo_of(id: u32, st: RayState) -> GeoRay {
    return geo_resume(id, st.span, st.count, (st.flags >> LAYER_SHIFT) & 0xffu, (st.flags >> FLIP_SHIFT) & 0xffu, (st.flags & FLAG_UNKEPT) == 0u);
}

// Writes the ray's march state back into its flags (nothing to write for a plain ray).
fn geo_store(st: ptr<function, RayState>, g: GeoRay) {
    if (!GEOMETRY) {
        return;
    }
    var f = (*st).flags & 0xffu & ~FLAG_UNKEPT;
    if (!g.kept) {
        f |= FLAG_UNKEPT;
    }
    (*st).flags = f | (g.layer << LAYER_SHIFT) | (g.flip << FLIP_SHIFT);
}

fn store_accum(st: ptr<function, RayState>, acc: Accum) {
    (*st).rgb = acc.rgb;
    (*st).trans = acc.trans;
    (*st).max_s = acc.max_s;
    if (acc.done) {
        (*st).flags |= FLAG_TERMINATED;
    }
}

// The ray has nothing left to do: its layers behind the march and its surface, then the pixel.
fn finish_ray(id: u32, st: ptr<function, RayState>, g: GeoRay, acc: ptr<function, Accum>) {
    finish_layers(g, acc);
    store_accum(st, *acc);
    out_rgba[id] = vec4<f32>(finish(*acc), 1.0);
    iso_finish(id, *acc);
    (*st).flags |= FLAG_FINISHED;
}

// Setup of ray `id`: the span and segment count (cut at the opaque depth), the initial state;
// a ray that misses the box is finished at once (over its layers). A ray that hits the box
// meets its first intermediate stage even with nothing to march (it is counted there, as in
// the CPU schedule).
fn stage_setup(id: u32) -> SetupOutcome {
    let ray = ray_of(id);
    let span = setup_span(ray);
    let count = march_count(span);
    var acc = composite_init();
    let g = geo_begin(id, span, count);
    // Iso: the sample at t0 opens the first bracket (the host counts it: one per hit ray).
    if (MODE == MODE_ISO && count > 0u) {
        iso_begin(ray, g, &acc);
    }
    var st = RayState(acc.rgb, acc.trans, span, acc.max_s, 0u, 0u, g.n, 0u, 0xffffffffu);
    geo_store(&st, g);
    if (count > 0u) {
        st.flags |= FLAG_HIT;
    } else {
        finish_ray(id, &st, g, &acc);
    }
    states[id] = st;
    return SetupOutcome(count > 0u, acc.done);
}

// The intermediate stage for candidate ray `id` in pass `pass_index`: reads the skip structure
// at the ray's next segment and reports the pass in which its next possibly visible sample
// falls (>= pass_index), or RESUME_FINISHED when the skip leaves the box.
fn stage_intermediate(id: u32, pass_index: u32) -> InterOutcome {
    var st = states[id];
    var acc = state_accum(st);
    let was_done = acc.done;
    var g = geo_of(id, st);
    var out = InterOutcome(RESUME_FINISHED, 0u, false, false);
    // The layers at the ray's boundary pass first, so the skip is read (and counted) in the
    // section the ray is in; they may saturate it. (A plain candidate is never saturated:
    // eligible() culls those.)
    var stopped = false;
    if (GEOMETRY) {
        pass_to(&g, &acc, seg_boundary(g.t0, st.next));
        stopped = stops(acc);
    }
    if (stopped) {
        finish_ray(id, &st, g, &acc);
    } else {
        out.counted = true;
        out.section = g.layer;
        // Saturated rays (mode none only) skip nothing: they are marched as they are.
        if (!acc.done) {
            st.next = skip_from(ray_of(id), g, acc, st.next);
        }
        if (st.next >= g.n) {
            finish_ray(id, &st, g, &acc);
        } else {
            out.resume = st.next / skip.pass_samples;
            st.resume = out.resume;
            if (out.resume == pass_index) {
                st.main_pass = pass_index;
            }
            if (GEOMETRY) {
                store_accum(&st, acc);
            }
        }
    }
    geo_store(&st, g);
    out.terminated = acc.done && !was_done;
    states[id] = st;
    return out;
}

// The main stage for ray `id` in pass `pass_index`: its segments up to the end of this pass's
// M-segment window, at exactly the positions of single-pass rendering, composited front to
// back (march_window, without in-loop skipping).
fn stage_march(id: u32, pass_index: u32) -> MarchOutcome {
    var st = states[id];
    var acc = state_accum(st);
    let was_done = acc.done;
    var g = geo_of(id, st);
    // The section the ray is in counts, whether or not the march enters another.
    let first = select(0u, 1u << g.layer, SECTIONS);
    let end = min((pass_index + 1u) * skip.pass_samples, g.n);
    let w = march_window(ray_of(id), &g, &acc, st.next, end, false);
    st.next = w.next;
    st.resume = pass_index + 1u;
    let finished = stops(acc) || w.next >= g.n;
    if (finished) {
        finish_ray(id, &st, g, &acc);
    } else {
        store_accum(&st, acc);
    }
    geo_store(&st, g);
    states[id] = st;
    iso_flush_counts();
    return MarchOutcome(w.taken, acc.done && !was_done, finished, first | w.sections);
}
