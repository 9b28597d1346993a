//! layers_none.wgsl: the layer source of a scene without meshes or clips: no layers, no clip
//! flips, no bindings. Composed in front of march.wgsl instead of layers_tex.wgsl (see
//! `backend::wgpu::shaders`), it makes `GEOMETRY` false, so every geometry statement of the
//! one march is behind a false constant and folds away: a plain scene compiles to the plain
//! loop, with the pipeline layout it always had.

const GEOMETRY: bool = false;
const CLIPS: bool = false;

// Never read on a plain ray (every read is behind GEOMETRY); defined so the march type-checks.
fn layer_inf() -> f32 {
    return BIG;
}

fn layer_count() -> u32 {
    return 0u;
}

fn layer_at(pix: vec2<i32>, k: u32) -> f32 {
    return BIG;
}

fn flip_at(pix: vec2<i32>, k: u32) -> f32 {
    return BIG;
}

fn layer_color(pix: vec2<i32>, k: u32) -> vec4<f32> {
    return vec4<f32>(0.0);
}

fn opaque_depth(pix: vec2<i32>) -> f32 {
    return BIG;
}
