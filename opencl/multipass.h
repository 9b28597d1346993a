//! multipass.h: per-ray state and work lists shared by the multi-pass kernels of multipass.cl
//! (ray_setup, cull, intermediate, march_pass): the thesis's main/intermediate passes, with
//! per-ray resume passes standing in for the depth-bounds test. (The structs are here, ahead of
//! raycast.cl, for its layout probe; what turns a state into a ray is multipass.cl's.)
//!
//! Twin of wgsl/multipass.wgsl; needs common.h and skip.h in front. Structs are twins of
//! layout::{RayState, PassFrame} (checked by tests/opencl_backend.rs::opencl_layout_matches_rust).
//! Limits: OpenCL C 1.2 atomics are the 32-bit global ones (atomic_inc / atomic_add), so the
//! per-pass counts are u32, as on the wgpu path.

#define NO_RAY 0xffffffffu

// The ray of ray id (its row-major pixel index, as every multi-pass kernel numbers rays).
struct Ray ray_of(const struct Params* params, uint id) {
    return setup_ray(params, id % params->image.x, id / params->image.x);
}

struct Accum state_accum(const struct RayState* st) {
    struct Accum acc;
    acc.rgb = st->rgb.xyz;
    acc.trans = RAY_STATE_TRANS(st);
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
    return SKIP_MODE == SKIP_NONE || (st->flags & FLAG_TERMINATED) == 0u;
}
