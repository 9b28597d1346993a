//! multipass.h: per-ray state and work lists shared by the multi-pass kernels of multipass.cl
//! (ray_setup, cull, intermediate, march_pass): the thesis's main/intermediate passes, with
//! per-ray resume passes standing in for the depth-bounds test. (The structs are here, ahead of
//! raycast.cl, for its layout probe; what turns a state into a ray is multipass.cl's.)
//!
//! Twin of wgsl/multipass.wgsl; needs common.h and skip.h in front. Structs are twins of
//! layout::{RayState, PassFrame} (checked by tests/opencl_backend.rs::opencl_layout_matches_rust).
//! Limits: OpenCL C 1.2 atomics are the 32-bit global ones (atomic_inc / atomic_add), so the
//! per-pass counts are u32, as on the wgpu path.

// Twin of layout::RayState (48 bytes). rgb is three floats, not a float3: an OpenCL float3
// takes 16 bytes and would push trans out of the Rust layout.
struct RayState {
    float rgb[3];
    // Composite: transparency T; X-ray: optical depth.
    float trans;
    float2 span;
    float max_s;
    // bit 0 hit, bit 1 terminated, bit 2 finished (pixel written); with geometry also the
    // march state of multipass.cl (FLAG_NOT_KEPT, LAYER_SHIFT, FLIP_SHIFT).
    uint flags;
    // Next sample index along the ray, and the ray's sample count.
    uint next;
    uint count;
    // First pass in which the ray is processed again.
    uint resume;
    // The pass whose main stage takes this ray (set by the intermediate stage).
    uint main_pass;
};

// Twin of layout::PassFrame: the pass index (written by the host at the start of each pass),
// the two work lists' lengths, and the rays that terminated this frame.
struct PassFrame {
    uint pass_index;
    uint list_len;
    uint main_len;
    uint terminated;
};

#define FLAG_HIT 1u
#define FLAG_TERMINATED 2u
#define FLAG_FINISHED 4u
#define NO_RAY 0xffffffffu

// The ray of ray id (its row-major pixel index, as every multi-pass kernel numbers rays).
struct Ray ray_of(const struct Params* params, uint id) {
    return setup_ray(params, id % params->image.x, id / params->image.x);
}

struct Accum state_accum(const struct RayState* st) {
    struct Accum acc;
    acc.rgb = (float3)(st->rgb[0], st->rgb[1], st->rgb[2]);
    acc.trans = st->trans;
    acc.max_s = st->max_s;
    acc.done = (st->flags & FLAG_TERMINATED) != 0u;
    return acc;
}

// Whether a ray is a candidate of pass `pass_index`: not finished, its resume pass has come,
// and (except in mode none, the no-culling baseline) not saturated.
bool eligible(const struct RayState* st, uint pass_index) {
    if ((st->flags & FLAG_FINISHED) != 0u || st->resume > pass_index) {
        return false;
    }
    return SKIP_MODE == 0 || (st->flags & FLAG_TERMINATED) == 0u;
}
