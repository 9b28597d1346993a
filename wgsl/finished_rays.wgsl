//! finished_rays.wgsl: the count of rays finished so far this frame, which the compute
//! multi-pass stages that finish rays (ray_setup, intermediate, march_pass) add to, and the
//! host reads after each batch of passes to stop the frame once every ray is done.
//!
//! Not in multipass.wgsl because the fragment path uses binding 4 of group 2 for its own
//! counters (fragment.wgsl).

@group(2) @binding(4) var<storage, read_write> finished_rays: atomic<u32>;
