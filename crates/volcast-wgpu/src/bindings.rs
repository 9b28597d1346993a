//! Bind group layout entries, spelled one way for every stage: the binding types the ray caster,
//! the multi-pass state, the skip and table builds and the limit benchmark bind, and entries
//! visible to compute or to given stages. Each layout's WGSL side is its stage's file (the
//! group and binding numbers there); these say only what kind of resource sits at each.

use std::num::NonZeroU64;
use wgpu::{BindGroupLayoutEntry, BindingType, ShaderStages, TextureFormat, TextureViewDimension};

/// A uniform buffer at a fixed offset.
pub fn uniform() -> BindingType {
    BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: false, min_binding_size: None }
}

/// A uniform buffer bound at a dynamic offset (one slot of a per-pass or per-section array),
/// `min_size` bytes at least.
pub fn uniform_dynamic(min_size: Option<NonZeroU64>) -> BindingType {
    BindingType::Buffer { ty: wgpu::BufferBindingType::Uniform, has_dynamic_offset: true, min_binding_size: min_size }
}

/// A storage buffer.
pub fn storage(read_only: bool) -> BindingType {
    BindingType::Buffer { ty: wgpu::BufferBindingType::Storage { read_only }, has_dynamic_offset: false, min_binding_size: None }
}

/// A float texture of `dim`, sampled through a filtering sampler only where `filterable`
/// (r32float volumes are not, on devices without float32-filterable).
pub fn float_texture(dim: TextureViewDimension, filterable: bool) -> BindingType {
    BindingType::Texture { sample_type: wgpu::TextureSampleType::Float { filterable }, view_dimension: dim, multisampled: false }
}

/// A sampler, filtering where the texture it samples is filterable.
pub fn sampler(filtering: bool) -> BindingType {
    BindingType::Sampler(if filtering { wgpu::SamplerBindingType::Filtering } else { wgpu::SamplerBindingType::NonFiltering })
}

/// An unsigned-integer texture of `dim` (the skip maps), read by textureLoad.
pub fn uint_texture(dim: TextureViewDimension) -> BindingType {
    BindingType::Texture { sample_type: wgpu::TextureSampleType::Uint, view_dimension: dim, multisampled: false }
}

/// A write-only storage texture (a table or texture a build stage fills).
pub fn storage_texture_write(format: TextureFormat, dim: TextureViewDimension) -> BindingType {
    BindingType::StorageTexture { access: wgpu::StorageTextureAccess::WriteOnly, format, view_dimension: dim }
}

/// `ty` at `binding`, visible to `stages`.
pub fn visible(binding: u32, stages: ShaderStages, ty: BindingType) -> BindGroupLayoutEntry {
    BindGroupLayoutEntry { binding, visibility: stages, ty, count: None }
}

/// `ty` at `binding`, visible to compute.
pub fn compute(binding: u32, ty: BindingType) -> BindGroupLayoutEntry {
    visible(binding, ShaderStages::COMPUTE, ty)
}
