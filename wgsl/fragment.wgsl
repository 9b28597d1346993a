//! fragment.wgsl: the same ray casting on wgpu's raster pipeline, as the thesis ran it: the
//! volume's box is rasterised as proxy geometry and each fragment casts its pixel's ray.
//!
//! Needs cast.wgsl, stages.wgsl and project.wgsl in front: sampling, TF, compositing and the
//! per-ray stage bodies are the compute path's own functions, called from fragment entry
//! points here (one source, two entry points). The main stage's entry point is composed in
//! from fragment_march.wgsl or fragment_march_early.wgsl.
//!
//! Single pass: `fs_raycast` writes the colour target. Multi-pass (the thesis's structure):
//! `fs_setup` over a full-screen triangle, then per pass `fs_intermediate` and `fs_march` over
//! the box. The depth buffer holds each ray's resume pass as a depth range and stands in for
//! the depth-bounds test wgpu lacks:
//!   stored depth = resume_depth(r) = (r + 1) / (P + 2) for a ray due in pass r, 1.0 once retired;
//!   the box of pass p is drawn at pass_depth(p) = (p + 1.5) / (P + 2), with compare
//!   GreaterEqual, so a fragment passes iff its ray's resume pass r <= p (half a step of margin
//!   on each side, far beyond f32 rounding of the perspective divide).
//! - intermediate: compare Always and writes frag_depth (so, as in the thesis's early-z method,
//!   its fragments cannot be culled by the depth test); it returns at once (discard, no depth
//!   write) for rays that are not candidates, reading the resume pass from the state buffer.
//! - main: compare GreaterEqual, no depth write, `@early_depth_test(force)` where the adapter
//!   has it, so rays not due cost no invocation. The shader checks `main_pass` as well, so the
//!   image does not depend on whether the test really runs early.
//! - none / ert / block / nn-*: the modes differ only in the resume pass the intermediate writes
//!   (ert: a saturated ray finishes and is retired to depth 1; block and nn-*: the skip
//!   structure's distance moves the resume pass ahead; none: only rays leaving the box retire).

// false compiles the counters out (`--no-fragment-counters`), to time the path without them.
override FRAG_COUNTERS: bool = true;

@group(2) @binding(4) var<storage, read_write> frag_counters: array<atomic<u32>>;
@group(2) @binding(5) var<uniform> frag_pass: FragPass;

// Counters are spread over slots by pixel and summed on the host: one address per counter
// would serialise every fragment's atomic. Twin: layout::FRAG_COUNTER_SLOTS.
const COUNTER_SLOTS: u32 = 64u;
// Counter rows: single pass uses C_* 0..4; multi-pass rows 0, 1 for setup, then 6 per pass.
const C_RAYS: u32 = 0u;
const C_HITS: u32 = 1u;
const C_SAMPLES: u32 = 2u;
const C_TERMINATED: u32 = 3u;
const C_INVOCATIONS: u32 = 4u;
// Per pass p, rows 2 + 6 p + ...:
const P_INTERMEDIATE: u32 = 0u;
const P_MAIN: u32 = 1u;
const P_SAMPLES: u32 = 2u;
const P_TERMINATED: u32 = 3u;
const P_INTERMEDIATE_INVOCATIONS: u32 = 4u;
const P_MAIN_INVOCATIONS: u32 = 5u;


fn slot_of(px: u32, py: u32) -> u32 {
    return (px + 7u * py) % COUNTER_SLOTS;
}

fn bump(row: u32, slot: u32, v: u32) {
    if (FRAG_COUNTERS && v > 0u) {
        atomicAdd(&frag_counters[row * COUNTER_SLOTS + slot], v);
    }
}

fn pass_row(p: u32, c: u32) -> u32 {
    return 2u + 6u * p + c;
}

fn pass_depth(p: u32) -> f32 {
    return (f32(p) + 1.5) / (f32(frag_pass.passes) + 2.0);
}

fn resume_depth(r: u32) -> f32 {
    if (r == RESUME_FINISHED) {
        return 1.0;
    }
    return (f32(r) + 1.0) / (f32(frag_pass.passes) + 2.0);
}

// ---- vertex stage --------------------------------------------------------------------------

// Corners of the box as bits (x, y, z) = (1, 2, 4); 12 triangles wound counter-clockwise seen
// from outside.
const BOX_CORNERS = array<u32, 36>(
    0u, 4u, 6u, 0u, 6u, 2u,
    1u, 3u, 7u, 1u, 7u, 5u,
    0u, 1u, 5u, 0u, 5u, 4u,
    2u, 6u, 7u, 2u, 7u, 3u,
    0u, 2u, 3u, 0u, 3u, 1u,
    4u, 5u, 7u, 4u, 7u, 6u,
);

@vertex
fn vs_box(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let c = BOX_CORNERS[vi];
    let m = vec3<f32>(frag_pass.margin);
    let lo = params.box_min - m;
    let hi = params.box_max + m;
    let p = vec3<f32>(
        select(lo.x, hi.x, (c & 1u) != 0u),
        select(lo.y, hi.y, (c & 2u) != 0u),
        select(lo.z, hi.z, (c & 4u) != 0u),
    );
    return project(p, pass_depth(frag_pass.index));
}

@vertex
fn vs_fullscreen(@builtin(vertex_index) vi: u32) -> @builtin(position) vec4<f32> {
    let x = f32((vi & 1u) * 4u) - 1.0;
    let y = f32((vi & 2u) * 2u) - 1.0;
    return vec4<f32>(x, y, 0.5, 1.0);
}

// ---- fragment stage: single pass -----------------------------------------------------------

@fragment
fn fs_raycast(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let px = u32(pos.x);
    let py = u32(pos.y);
    let slot = slot_of(px, py);
    bump(C_INVOCATIONS, slot, 1u);
    let c = cast_ray(px, py);
    bump(C_HITS, slot, select(0u, 1u, c.hit));
    bump(C_SAMPLES, slot, c.taken);
    bump(C_TERMINATED, slot, select(0u, 1u, c.done));
    return vec4<f32>(c.rgb, 1.0);
}

// ---- fragment stage: multi-pass ------------------------------------------------------------

@fragment
fn fs_setup(@builtin(position) pos: vec4<f32>) -> @builtin(frag_depth) f32 {
    let px = u32(pos.x);
    let py = u32(pos.y);
    let slot = slot_of(px, py);
    bump(C_RAYS, slot, 1u);
    let hit = stage_setup(py * params.image.x + px).hit;
    bump(C_HITS, slot, select(0u, 1u, hit));
    return select(1.0, resume_depth(0u), hit);
}

@fragment
fn fs_intermediate(@builtin(position) pos: vec4<f32>) -> @builtin(frag_depth) f32 {
    let px = u32(pos.x);
    let py = u32(pos.y);
    let slot = slot_of(px, py);
    let p = frag_pass.index;
    bump(pass_row(p, P_INTERMEDIATE_INVOCATIONS), slot, 1u);
    let id = py * params.image.x + px;
    let flags = states[id].flags;
    if ((flags & FLAG_FINISHED) != 0u) {
        // Finished in an earlier main pass, whose depth test cannot write: retire it now.
        if ((flags & FLAG_RETIRED) == 0u) {
            states[id].flags = flags | FLAG_RETIRED;
            return 1.0;
        }
        discard;
    }
    if (!eligible(states[id], p)) {
        discard;
    }
    bump(pass_row(p, P_INTERMEDIATE), slot, 1u);
    let r = stage_intermediate(id, p).resume;
    if (r == RESUME_FINISHED) {
        states[id].flags |= FLAG_RETIRED;
    }
    return resume_depth(r);
}

// Iso: the deferred shading as a final full-screen pass: each listed pixel (its ray ended on a
// surface) is lit at its hit; the others keep what the march wrote (discard). Multi-pass
// frames read their image from out_rgba, single pass from the colour target: both get it.
@fragment
fn fs_iso_shade(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let id = u32(pos.y) * params.image.x + u32(pos.x);
    if (iso_hits[id].listed == 0u) {
        discard;
    }
    let rgb = iso_shade_pixel(id);
    if (frag_pass.passes > 0u) {
        out_rgba[id] = vec4<f32>(rgb, 1.0);
    }
    return vec4<f32>(rgb, 1.0);
}

// The main stage's body; its entry point `fs_march` is fragment_march.wgsl's or
// fragment_march_early.wgsl's (the one that forces the early depth test).
fn march_fragment(pos: vec4<f32>) {
    let px = u32(pos.x);
    let py = u32(pos.y);
    let slot = slot_of(px, py);
    let p = frag_pass.index;
    bump(pass_row(p, P_MAIN_INVOCATIONS), slot, 1u);
    let id = py * params.image.x + px;
    if (states[id].main_pass != p || (states[id].flags & FLAG_FINISHED) != 0u) {
        return;
    }
    let o = stage_march(id, p);
    bump(pass_row(p, P_MAIN), slot, 1u);
    bump(pass_row(p, P_SAMPLES), slot, o.taken);
    bump(pass_row(p, P_TERMINATED), slot, select(0u, 1u, o.terminated));
}
