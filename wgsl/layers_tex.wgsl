//! layers_tex.wgsl: the layer source of a scene with meshes or clips: the peel's output, 2-D
//! array textures with one layer per slice (`GpuLayers`' slices: depth and rgba N + 1, slice N
//! the opaque surface, clip N), read by textureLoad at the ray's pixel. Composed in front of
//! march.wgsl instead of layers_none.wgsl (see `backend::wgpu::shaders`).
//!
//! Group 3 in every stage that marches (single pass: group 2 is left empty; multi-pass: group 2
//! is the ray state), so one declaration serves both. Twin: opencl/march.h's layer reads.

const GEOMETRY: bool = true;
// false: the scene has no clips, every flip list is empty and the flip test is compiled out.
override CLIPS: bool = true;

// The peel's storage textures, bound here as sampled (unfilterable) textures.
@group(3) @binding(0) var layer_depth: texture_2d_array<f32>;
@group(3) @binding(1) var layer_rgba: texture_2d_array<f32>;
@group(3) @binding(2) var layer_clip: texture_2d_array<f32>;
@group(3) @binding(3) var<uniform> layer_params: PeelParams;

fn layer_inf() -> f32 {
    return layer_params.inf;
}

fn layer_count() -> u32 {
    return layer_params.n_layers;
}

// Depth of transparent layer k (+inf past the pixel's list).
fn layer_at(pix: vec2<i32>, k: u32) -> f32 {
    if (k >= layer_params.n_layers) {
        return layer_inf();
    }
    return textureLoad(layer_depth, pix, i32(k), 0).x;
}

// Depth of clip flip k (+inf past the list, or without clips).
fn flip_at(pix: vec2<i32>, k: u32) -> f32 {
    if (!CLIPS || k >= layer_params.n_layers) {
        return layer_inf();
    }
    return textureLoad(layer_clip, pix, i32(k), 0).x;
}

// Colour and opacity of layer k (k = N: the opaque surface).
fn layer_color(pix: vec2<i32>, k: u32) -> vec4<f32> {
    return textureLoad(layer_rgba, pix, i32(k), 0);
}

// Depth of the opaque surface (+inf without one): the march ends there.
fn opaque_depth(pix: vec2<i32>) -> f32 {
    return textureLoad(layer_depth, pix, i32(layer_params.n_layers), 0).x;
}
