//! peel_raster.wgsl: raster depth peeling of the surfaces (docs/GEOMETRY.md "wgpu"), the
//! opt-in alternative to peel.wgsl's per-pixel ray tests (`WgpuBackend::raster_peel`). A
//! render pipeline draws every surface triangle (world-space corners pulled from a storage
//! buffer by vertex index, projected as fragment.wgsl's `project`, relative to the focus q);
//! each fragment recomputes the exact ray parameter t of its pixel's GPU ray (`setup_ray`)
//! against its own triangle's plane (never the interpolated depth), and keeps the nearest
//! candidate per pixel with atomics: pass 0 the nearest t (an order-preserving u32 of the f32),
//! pass 1 the lowest triangle index among those at exactly that t (ties by index, as the CPU).
//! A layer's candidates lie strictly after the previous layer's (t, index) and before the
//! opaque depth. Limits: coverage is the rasteriser's (pixel centres within its sub-pixel
//! snapping of an edge may differ from the watertight test: see the tests' named bound).
//!
//! Needs common.wgsl (params, setup_ray), project.wgsl and peel_params.wgsl in front. Slot
//! `2 * (k * plane + pixel)` holds the complement of slice k's t key, `+ 1` the complement of
//! its index: atomicMax of a complement is the minimum, and a cleared buffer (0) means "none".

@group(1) @binding(0) var<storage, read> corners: array<vec4<f32>>;
@group(1) @binding(1) var<storage, read_write> keys: array<atomic<u32>>;
@group(1) @binding(2) var<uniform> rp: RasterPass;

struct VsOut {
    @builtin(position) pos: vec4<f32>,
    @location(0) @interpolate(flat) tri: u32,
}

@vertex
fn vs_peel(@builtin(vertex_index) vi: u32) -> VsOut {
    // z = w / 2: the clipper's 0 <= z <= w is w >= 0, the eye plane (fragments behind the eye
    // on orthographic rays are dropped by t > t_eye below).
    return VsOut(project(corners[vi].xyz, 0.5), vi / 3u);
}

// Order-preserving u32 of an f32 (negative t occur: depths are from the GPU ray origin).
fn t_key(t: f32) -> u32 {
    let u = bitcast<u32>(t);
    return select(u | 0x80000000u, ~u, (u & 0x80000000u) != 0u);
}

@fragment
fn fs_peel(v: VsOut) {
    let px = u32(v.pos.x);
    let py = u32(v.pos.y);
    let w = params.image.x;
    let plane = w * params.image.y;
    let idx = py * w + px;
    let a = corners[3u * v.tri];
    let b = corners[3u * v.tri + 1u].xyz;
    let c = corners[3u * v.tri + 2u].xyz;
    let opaque = a.w != 0.0;
    let opaque_pass = rp.slice == rp.n_layers;
    if (opaque != opaque_pass) {
        discard;
    }
    let ray = setup_ray(px, py);
    // The plane through the triangle; its crossing with this pixel's ray.
    let n = cross(b - a.xyz, c - a.xyz);
    let denom = dot(n, ray.dir);
    if (denom == 0.0) {
        discard;
    }
    let t = dot(n, a.xyz - ray.origin) / denom;
    if (!(t > ray.t_eye)) {
        discard;
    }
    let key = t_key(t);
    if (!opaque_pass) {
        // Strictly before the opaque surface, strictly after the previous layer.
        let op = ~atomicLoad(&keys[2u * (rp.n_layers * plane + idx)]);
        if (!(key < op)) {
            discard;
        }
        if (rp.slice > 0u) {
            let s = 2u * ((rp.slice - 1u) * plane + idx);
            let pk = ~atomicLoad(&keys[s]);
            let pid = ~atomicLoad(&keys[s + 1u]);
            if (!(key > pk || (key == pk && v.tri > pid))) {
                discard;
            }
        }
    }
    let slot = 2u * (rp.slice * plane + idx);
    if (rp.stage == 0u) {
        atomicMax(&keys[slot], ~key);
    } else {
        if (~atomicLoad(&keys[slot]) != key) {
            discard;
        }
        atomicMax(&keys[slot + 1u], ~v.tri);
    }
}

// Resolve: the keys to `GpuLayers`' depth and rgba slices (the layers group of peel.wgsl).
@group(2) @binding(0) var out_depth: texture_storage_2d_array<r32float, write>;
@group(2) @binding(1) var out_rgba: texture_storage_2d_array<rgba32float, write>;
@group(2) @binding(2) var out_clip: texture_storage_2d_array<r32float, write>;
@group(2) @binding(3) var<uniform> peel_params: PeelParams;
// The opaque depth again, for the peel's clip flips (it cannot read the write-only texture).
@group(2) @binding(4) var<storage, read_write> raster_opaque: array<f32>;

@group(1) @binding(3) var<storage, read> colors: array<vec4<f32>>;

fn key_t(k: u32) -> f32 {
    return bitcast<f32>(select(~k, k & 0x7fffffffu, (k & 0x80000000u) != 0u));
}

@compute @workgroup_size(8, 8, 1)
fn resolve(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = params.image.x;
    if (gid.x >= w || gid.y >= params.image.y) {
        return;
    }
    let plane = w * params.image.y;
    let idx = gid.y * w + gid.x;
    let n = rp.n_layers;
    for (var k = 0u; k <= n; k++) {
        let s = 2u * (k * plane + idx);
        let stored = atomicLoad(&keys[s]);
        var d = peel_params.inf;
        var c = vec4<f32>(0.0);
        if (stored != 0u) {
            d = key_t(~stored);
            c = colors[~atomicLoad(&keys[s + 1u])];
            if (k == n) {
                c.w = 1.0;
            }
        }
        textureStore(out_depth, vec2<i32>(gid.xy), i32(k), vec4<f32>(d, 0.0, 0.0, 0.0));
        textureStore(out_rgba, vec2<i32>(gid.xy), i32(k), c);
        if (k == n) {
            raster_opaque[idx] = d;
        }
    }
}
