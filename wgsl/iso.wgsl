//! iso.wgsl: the iso-surface hit records shared by the marching stages (which write them) and
//! the deferred shading stage (iso_shade.wgsl, which lights them): per pixel the hit that ends
//! the ray with the front-to-back state before it, and the compacted list of those pixels
//! (docs/LIGHTING.md section 4). The brackets themselves are tested in march.wgsl.
//!
//! Needs common.wgsl and shade.wgsl in front. Every use is behind `MODE == MODE_ISO`.

// Twin of backend::wgpu::iso::IsoHit (32 bytes): the ray of this pixel ended on surface k at t,
// with C = rgb and T = trans in front of it.
struct IsoHit {
    rgb: vec3<f32>,
    trans: f32,
    t: f32,
    k: u32,
    // 1 once the pixel is listed (the fragment path's full-screen shading pass reads it; the
    // buffer is cleared before each of its iso frames).
    listed: u32,
    pad: u32,
}

// Twin of backend::wgpu::iso::IsoListHeader followed by the pixel ids: `len` pixels to shade,
// `surfaces` composited this frame.
struct IsoList {
    len: atomic<u32>,
    surfaces: atomic<u32>,
    pad0: u32,
    pad1: u32,
    ids: array<u32>,
}

@group(0) @binding(8) var<storage, read_write> iso_hits: array<IsoHit>;
@group(0) @binding(9) var<storage, read_write> iso_list: IsoList;

// Surfaces this invocation composited (added to iso_list.surfaces once, at its end).
var<private> iso_found: u32 = 0u;

// Adds this invocation's surfaces to the frame's count.
fn iso_flush_counts() {
    if (MODE == MODE_ISO && iso_found > 0u) {
        atomicAdd(&iso_list.surfaces, iso_found);
        iso_found = 0u;
    }
}

// A finished ray of pixel id: in iso mode a saturated ray ended on a surface (nothing else
// saturates it), whose hit the march recorded; the pixel goes on the shading pass's list, which
// overwrites whatever was written for it.
fn iso_finish(id: u32, acc: Accum) {
    if (MODE == MODE_ISO && acc.done) {
        iso_list.ids[atomicAdd(&iso_list.len, 1u)] = id;
        iso_hits[id].listed = 1u;
    }
}

// The deferred shading of listed pixel id: the gradient at its hit, lit, composited over the
// state in front of it and the background: C + T a rgb' + T (1 - a) bg.
fn iso_shade_pixel(id: u32) -> vec3<f32> {
    let h = iso_hits[id];
    let ray = setup_ray(id % params.image.x, id / params.image.x);
    let iso = shade_params.iso[h.k];
    let a = iso.opacity;
    let rgb = shade(iso.color, ray.origin + h.t * ray.dir, ray.dir);
    return h.rgb + h.trans * a * rgb + h.trans * (1.0 - a) * params.background;
}
