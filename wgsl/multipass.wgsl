//! multipass.wgsl: per-ray state and work lists shared by the multi-pass stages (ray_setup,
//! cull, intermediate, march_pass): the thesis's main/intermediate passes, with per-ray resume
//! passes standing in for the depth-bounds test.
//!
//! The schedule has no single-thread control stages: each pass reads its index from its own
//! slot of `pass_ctl` (a dynamic offset), keeps its two list lengths in its own words of
//! `pass_counts`, and the appends themselves grow the indirect arguments of its lists
//! (`list_args`, `main_args`), all zeroed once per frame, so a compacted pass is three
//! dispatches (cull, intermediate, main) and a naive one two (multipass.rs).
//!
//! Needs common.wgsl and skip.wgsl in front; the per-ray bodies of the stages are in
//! stages.wgsl. Its structs (RayState, PassFrame) and flags are in abi.wgsl.

// Threads per workgroup of every 1-D multi-pass stage (layout::LINEAR_WORKGROUP).
const LINEAR_WG: u32 = 64u;

@group(2) @binding(0) var<storage, read_write> states: array<RayState>;
// Two lists of ray ids: [0, rays) the pass's candidates, [rays, 2 rays) its main-stage rays.
@group(2) @binding(1) var<storage, read_write> lists: array<u32>;
@group(2) @binding(2) var<storage, read_write> frame: PassFrame;
// Per pass, PASS_WORDS words: rays taken by the intermediate stage, rays taken by the main
// stage, samples (read back as layout::PassCounts), then the lengths of the pass's candidate
// and main lists (the slots handed out by the appends).
@group(2) @binding(3) var<storage, read_write> pass_counts: array<atomic<u32>>;
const PASS_WORDS: u32 = 5u;
// The pass this dispatch runs: x of the pass's 256-byte slot (a dynamic offset per pass,
// written once when the buffers are made; multipass.rs).
@group(2) @binding(6) var<uniform> pass_ctl: vec4<u32>;
// The indirect arguments of every pass's main list, 4 words a pass (x, y, z groups, unused),
// grown by the intermediate stage's appends (grow_args). The main stage, dispatched from this
// buffer, binds a stand-in here: a dispatch may not read a buffer as INDIRECT that it also
// binds as writable storage. The candidate lists' arguments are the cull's (cull.wgsl).
@group(2) @binding(7) var<storage, read_write> main_args: array<atomic<u32>>;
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
    return SKIP_MODE == SKIP_NONE || (flags & FLAG_TERMINATED) == 0u;
}

// The indirect arguments that cover list slot `slot` (x groups, folded into y past the
// per-dimension limit as linear_id unfolds it): every append that opens a workgroup raises
// its list's arguments to these by atomicMax, so once the stage is done they are exactly
// ceil(len / LINEAR_WG) groups folded as linear_groups (multipass.rs) folds them, and an
// empty list's stay at the frame's zeros: no groups.
fn args_for_slot(slot: u32) -> vec2<u32> {
    let g = slot / LINEAR_WG + 1u;
    return vec2<u32>(min(g, 65535u), (g + 65534u) / 65535u);
}

// Appends ray `id` to pass `pass_index`'s main list (after the candidates, at [rays, 2 rays)).
fn append_main(id: u32, pass_index: u32) {
    let slot = atomicAdd(&pass_counts[PASS_WORDS * pass_index + 4u], 1u);
    lists[skip.rays + slot] = id;
    if (slot % LINEAR_WG == 0u) {
        let a = args_for_slot(slot);
        atomicMax(&main_args[4u * pass_index], a.x);
        atomicMax(&main_args[4u * pass_index + 1u], a.y);
        atomicMax(&main_args[4u * pass_index + 2u], 1u);
    }
}
