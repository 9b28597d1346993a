//! pass_control.wgsl: single-thread stages between the multi-pass dispatches: start a pass
//! (reset the lists), and turn a list's length into indirect dispatch arguments.
//!
//! Needs multipass.wgsl in front.

// Twin of layout::DispatchArgs; bound only in these stages (see PassFrame).
struct DispatchArgs {
    list_args: vec4<u32>,
    main_args: vec4<u32>,
}
@group(3) @binding(0) var<storage, read_write> args: DispatchArgs;

fn groups_for(len: u32) -> vec4<u32> {
    let g = (len + LINEAR_WG - 1u) / LINEAR_WG;
    // Fold into y beyond the per-dimension limit, as linear_id unfolds it.
    let x = min(g, 65535u);
    let y = (g + x - 1u) / max(x, 1u);
    return vec4<u32>(x, select(y, 0u, g == 0u), 1u, 0u);
}

@compute @workgroup_size(1, 1, 1)
fn begin_pass() {
    frame.pass_index += 1u;
    atomicStore(&frame.list_len, 0u);
    atomicStore(&frame.main_len, 0u);
}

@compute @workgroup_size(1, 1, 1)
fn list_args() {
    args.list_args = groups_for(atomicLoad(&frame.list_len));
}

@compute @workgroup_size(1, 1, 1)
fn main_args() {
    args.main_args = groups_for(atomicLoad(&frame.main_len));
}
