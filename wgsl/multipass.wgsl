//! multipass.wgsl: per-ray state and work lists shared by the multi-pass stages (ray_setup,
//! cull, intermediate, march_pass, pass_control): the thesis's main/intermediate passes, with
//! per-ray resume passes standing in for the depth-bounds test.
//!
//! Needs common.wgsl and skip.wgsl in front. Twins: layout::{RayState, PassFrame}.

// Twin of layout::RayState (48 bytes).
struct RayState {
    rgb: vec3<f32>,
    // Composite: transparency T; X-ray: optical depth.
    trans: f32,
    span: vec2<f32>,
    max_s: f32,
    // bit 0 hit, bit 1 terminated, bit 2 finished (pixel written).
    flags: u32,
    // Next sample index along the ray, and the ray's sample count.
    next: u32,
    count: u32,
    // First pass in which the ray is processed again.
    resume: u32,
    // The pass whose main stage takes this ray (set by the intermediate stage).
    main_pass: u32,
}

// Twin of layout::PassFrame: the pass index, the two work lists' lengths, and the rays that
// terminated this frame. (The indirect arguments live in their own buffer, group 3, because a
// dispatch may not read a buffer as INDIRECT that it also binds as writable storage.)
struct PassFrame {
    pass_index: u32,
    list_len: atomic<u32>,
    main_len: atomic<u32>,
    terminated: atomic<u32>,
}

const FLAG_HIT: u32 = 1u;
const FLAG_TERMINATED: u32 = 2u;
const FLAG_FINISHED: u32 = 4u;
// Threads per workgroup of every 1-D multi-pass stage (layout::LINEAR_WORKGROUP).
const LINEAR_WG: u32 = 64u;

@group(2) @binding(0) var<storage, read_write> states: array<RayState>;
// Two lists of ray ids: [0, rays) the pass's candidates, [rays, 2 rays) its main-stage rays.
@group(2) @binding(1) var<storage, read_write> lists: array<u32>;
@group(2) @binding(2) var<storage, read_write> frame: PassFrame;
// Per pass: rays taken by the intermediate stage, rays taken by the main stage, samples.
@group(2) @binding(3) var<storage, read_write> pass_counts: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> out_rgba: array<vec4<f32>>;
// Geometry: per layer section, rays taken by the intermediate stage and by the main stage
// (compute only; twin of backend::LayerCounts, read by multipass.rs).
@group(2) @binding(5) var<storage, read_write> section_counts: array<atomic<u32>>;
// Layer sections a frame can have: geometry::MAX_LAYERS + 1.
const MAX_SECTIONS: u32 = 17u;

// Flat index of this invocation in a 1-D dispatch folded into x and y (x <= 65535 groups).
fn linear_id(gid: vec3<u32>, nwg: vec3<u32>) -> u32 {
    return gid.x + gid.y * nwg.x * LINEAR_WG;
}

fn ray_of(id: u32) -> Ray {
    return setup_ray(id % params.image.x, id / params.image.x);
}

fn state_accum(st: RayState) -> Accum {
    return Accum(st.rgb, st.trans, st.max_s, (st.flags & FLAG_TERMINATED) != 0u);
}

// Whether a ray is a candidate of pass `pass_index`: not finished, its resume pass has come,
// and (except in mode none, the no-culling baseline) not saturated.
fn eligible(st: RayState, pass_index: u32) -> bool {
    return eligible_flags(st.flags, st.resume, pass_index);
}

// The same from the two words it needs, so a stage that visits every ray reads 8 bytes of its
// 48-byte state, not all of it.
fn eligible_flags(flags: u32, resume: u32, pass_index: u32) -> bool {
    if ((flags & FLAG_FINISHED) != 0u || resume > pass_index) {
        return false;
    }
    return SKIP_MODE == 0u || (flags & FLAG_TERMINATED) == 0u;
}

// Writes the pixel of a ray that has nothing left to do.
fn finish_ray(id: u32, st: ptr<function, RayState>) {
    out_rgba[id] = vec4<f32>(finish(state_accum(*st)), 1.0);
    (*st).flags |= FLAG_FINISHED;
}

// ---- per-ray bodies of the stages, shared by the compute entry points (ray_setup.wgsl,
// ---- intermediate.wgsl, march_pass.wgsl) and the fragment ones (fragment.wgsl) ------------

// The resume pass a ray reports when it has finished (its pixel is written).
const RESUME_FINISHED: u32 = 0xffffffffu;

// Setup of ray `id`: its span, sample count and initial state; a ray that misses the box is
// finished at once. Returns whether it hits the box.
fn setup_state(id: u32) -> bool {
    let ray = ray_of(id);
    let span = setup_span(ray);
    let n = march_count(span);
    let a = composite_init();
    var st = RayState(a.rgb, a.trans, span, a.max_s, 0u, 0u, n, 0u, 0xffffffffu);
    if (n > 0u) {
        st.flags = FLAG_HIT;
    } else {
        finish_ray(id, &st);
    }
    states[id] = st;
    return n > 0u;
}

// The intermediate stage for candidate ray `id` in pass `pass_index`: reads the skip structure
// at the ray's next sample and returns the pass in which its next possibly visible sample falls
// (>= pass_index), or RESUME_FINISHED when the skip leaves the box.
fn intermediate_ray(id: u32, pass_index: u32) -> u32 {
    var st = states[id];
    // Saturated rays (mode none only) skip nothing: they are marched as they are.
    var next = st.next;
    if ((st.flags & FLAG_TERMINATED) == 0u) {
        next = skip_to(ray_of(id), st.span, st.next, st.count);
    }
    st.next = next;
    var resume = RESUME_FINISHED;
    if (next >= st.count) {
        finish_ray(id, &st);
    } else {
        resume = next / skip.blocks.w;
        st.resume = resume;
        if (resume == pass_index) {
            st.main_pass = pass_index;
        }
    }
    states[id] = st;
    return resume;
}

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

// The main stage for ray `id` in pass `pass_index`: its samples up to the end of this pass's
// M-sample window, at exactly the positions of single-pass rendering, composited front to back.
fn march_ray(id: u32, pass_index: u32) -> MarchOutcome {
    var st = states[id];
    let ray = ray_of(id);
    var acc = state_accum(st);
    let was_done = acc.done;
    let end = min((pass_index + 1u) * skip.blocks.w, st.count);
    var i = st.next;
    var taken = 0u;
    let dt = params.box_min.w;
    loop {
        if (i >= end) {
            break;
        }
        let ta = st.span.x + f32(i) * dt;
        let tb = min(ta + dt, st.span.y);
        let s = march_sample(ray.origin + (0.5 * (ta + tb)) * ray.dir);
        taken += 1u;
        if (!acc.done) {
            composite_sample(&acc, s, tb - ta);
        }
        i += 1u;
        if (acc.done && SKIP_MODE != 0u) {
            break;
        }
    }
    st.rgb = acc.rgb;
    st.trans = acc.trans;
    st.max_s = acc.max_s;
    st.next = i;
    st.resume = pass_index + 1u;
    let terminated = acc.done && !was_done;
    if (terminated) {
        st.flags |= FLAG_TERMINATED;
    }
    let finished = i >= st.count || (acc.done && SKIP_MODE != 0u);
    if (finished) {
        finish_ray(id, &st);
    }
    states[id] = st;
    return MarchOutcome(taken, terminated, finished, 0u);
}
