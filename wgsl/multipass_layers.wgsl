//! multipass_layers.wgsl: the multi-pass stage bodies of a scene with meshes or clips (the
//! schedule of `GeoRay::multi` in backend/cpu.rs): the intermediate stage passes the layers at
//! the ray's position, then reads the skip structure, capped at the next layer's segment (the
//! skip counter restarts at every layer, thesis 6.2.3); the main stage marches the pass's
//! window through the layers and flips inside it. Counts per layer section.
//!
//! Needs common.wgsl, skip.wgsl, multipass.wgsl and layer_march.wgsl (bindings in group 3) in
//! front. A ray's layer and flip indices and its clip state ride in the upper bits of
//! `RayState::flags`, so the state stays 48 bytes (layout::RayState).

// Count per layer section (group 2 binding 5).
const SECTIONS: bool = true;

// Bit 4 (bit 3 is the fragment path's FLAG_RETIRED): the clip state does not keep the volume.
const FLAG_UNKEPT: u32 = 16u;
// Bits 8..15: layers passed (the ray's section); bits 16..23: flips applied.
const LAYER_SHIFT: u32 = 8u;
const FLIP_SHIFT: u32 = 16u;

fn geo_of(id: u32, st: RayState) -> GeoRay {
    return geo_resume(id, st.span, st.count, (st.flags >> LAYER_SHIFT) & 0xffu, (st.flags >> FLIP_SHIFT) & 0xffu, (st.flags & FLAG_UNKEPT) == 0u);
}

// Writes the ray's march state back into its flags.
fn geo_store(st: ptr<function, RayState>, g: GeoRay) {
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
fn geo_finish_ray(id: u32, st: ptr<function, RayState>, g: GeoRay, acc: ptr<function, Accum>) {
    geo_finish(g, acc);
    store_accum(st, *acc);
    out_rgba[id] = vec4<f32>(finish(*acc), 1.0);
    (*st).flags |= FLAG_FINISHED;
}

// Setup: the span and segment count (cut at the opaque depth); a ray that misses the box is
// finished at once, over its layers. A ray that hits the box meets its first intermediate stage
// even with nothing to march (it is counted there, as in the CPU schedule).
fn stage_setup(id: u32) -> SetupOutcome {
    let ray = ray_of(id);
    let span = setup_span(ray);
    let count = march_count(span);
    var acc = composite_init();
    let g = geo_begin(id, span, count);
    var st = RayState(acc.rgb, acc.trans, span, acc.max_s, 0u, 0u, g.n, 0u, 0xffffffffu);
    geo_store(&st, g);
    if (count > 0u) {
        st.flags |= FLAG_HIT;
    } else {
        geo_finish_ray(id, &st, g, &acc);
    }
    states[id] = st;
    return SetupOutcome(count > 0u, acc.done);
}

fn stage_intermediate(id: u32, pass_index: u32) -> InterOutcome {
    var st = states[id];
    let ray = ray_of(id);
    var acc = state_accum(st);
    let was_done = acc.done;
    var g = geo_of(id, st);
    var out = InterOutcome(RESUME_FINISHED, 0u, false, false);
    // The layers at the ray's boundary pass first, so the skip is read (and counted) in the
    // section the ray is in.
    geo_pass_to(&g, &acc, seg_boundary(g.t0, st.next));
    if (geo_stops(acc)) {
        geo_finish_ray(id, &st, g, &acc);
    } else {
        out.counted = true;
        out.section = g.layer;
        st.next = geo_skip_from(ray, g, acc, st.next);
        if (st.next >= g.n) {
            geo_finish_ray(id, &st, g, &acc);
        } else {
            out.resume = st.next / skip.blocks.w;
            st.resume = out.resume;
            if (out.resume == pass_index) {
                st.main_pass = pass_index;
            }
            store_accum(&st, acc);
        }
    }
    geo_store(&st, g);
    out.terminated = acc.done && !was_done;
    states[id] = st;
    return out;
}

fn stage_march(id: u32, pass_index: u32) -> MarchOutcome {
    var st = states[id];
    let ray = ray_of(id);
    var acc = state_accum(st);
    let was_done = acc.done;
    var g = geo_of(id, st);
    var sections = 1u << g.layer;
    let end = min((pass_index + 1u) * skip.blocks.w, g.n);
    var i = st.next;
    var taken = 0u;
    loop {
        if (i >= end) {
            break;
        }
        taken += geo_march_segment(ray, &g, &acc, i, false, &sections).taken;
        i += 1u;
        if (geo_stops(acc)) {
            break;
        }
    }
    st.next = i;
    st.resume = pass_index + 1u;
    let finished = geo_stops(acc) || i >= g.n;
    if (finished) {
        geo_finish_ray(id, &st, g, &acc);
    } else {
        store_accum(&st, acc);
    }
    geo_store(&st, g);
    states[id] = st;
    return MarchOutcome(taken, acc.done && !was_done, finished, sections);
}
