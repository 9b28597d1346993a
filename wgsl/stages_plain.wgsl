//! stages_plain.wgsl: the multi-pass stage bodies of a scene without geometry: the per-ray
//! functions of multipass.wgsl, unchanged. Its twin for scenes with meshes or clips is
//! multipass_layers.wgsl; ray_setup / intermediate / march_pass.wgsl call whichever
//! `shaders.rs` put in front of them.
//!
//! Needs common.wgsl, skip.wgsl, multipass.wgsl in front.

// No layer sections to count.
const SECTIONS: bool = false;

fn stage_setup(id: u32) -> SetupOutcome {
    return SetupOutcome(setup_state(id), false);
}

fn stage_intermediate(id: u32, pass_index: u32) -> InterOutcome {
    return InterOutcome(intermediate_ray(id, pass_index), 0u, true, false);
}

fn stage_march(id: u32, pass_index: u32) -> MarchOutcome {
    return march_ray(id, pass_index);
}
