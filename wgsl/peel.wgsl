//! peel.wgsl: depth peeling on the wgpu device as a compute pass (docs/GEOMETRY.md sections 2
//! to 4 and "wgpu"): per pixel, the k nearest transparent crossings, the nearest opaque one and
//! the clip flips of the GPU ray (setup_ray), found by the watertight ray/triangle test in f32
//! over the flattened hierarchies of src/geometry (geometry::flat). Twin of opencl/peel.cl,
//! line for line; its output is `GpuLayers`' slice-major layout, depths from the GPU ray origin.
//!
//! Needs common.wgsl (params, setup_ray, setup_span) and peel_params.wgsl in front. Built only
//! for scenes with meshes or clips (Stage::Peel). Limits as peel.cl: PEEL_MAX_LAYERS layers and
//! flips a pixel, PEEL_STACK pending nodes, MAX_CLIPS clips, CLIP_EVENTS_MAX clip crossings
//! walked per ray.
//! WGSL has no infinity literal: +inf comes from the host in `peel_params.inf`.

const PEEL_MAX_LAYERS: u32 = 16u;
const PEEL_STACK: u32 = 64u;
const MAX_CLIPS: u32 = 16u;
const CLIP_EVENTS_MAX: u32 = 1024u;
const PEEL_NONE: u32 = 0xffffffffu;


@group(1) @binding(0) var<storage, read> nodes: array<vec4<f32>>;
@group(1) @binding(1) var<storage, read> tris: array<vec4<f32>>;
@group(1) @binding(2) var<storage, read> colors: array<vec4<f32>>;
@group(1) @binding(3) var<storage, read> clip_meta: array<vec4<u32>>;
@group(1) @binding(4) var<storage, read> clip_plane: array<vec4<f32>>;
// The layers, in storage textures (2-D arrays, one layer per slice): depth and rgba N + 1
// slices (N the opaque surface), clip N slices. Write-only here; the ray caster reads them
// as sampled textures (layers_tex.wgsl).
@group(2) @binding(0) var out_depth: texture_storage_2d_array<r32float, write>;
@group(2) @binding(1) var out_rgba: texture_storage_2d_array<rgba32float, write>;
@group(2) @binding(2) var out_clip: texture_storage_2d_array<r32float, write>;
@group(2) @binding(3) var<uniform> peel_params: PeelParams;
// The raster peel's opaque depth per pixel, which its resolve writes and the flips here read
// (a write-only texture cannot be read back in WebGPU's core).
@group(2) @binding(4) var<storage, read_write> raster_opaque: array<f32>;

fn put_depth(px: vec2<u32>, k: u32, t: f32) {
    textureStore(out_depth, vec2<i32>(px), i32(k), vec4<f32>(t, 0.0, 0.0, 0.0));
}

fn put_clip(px: vec2<u32>, k: u32, t: f32) {
    textureStore(out_clip, vec2<i32>(px), i32(k), vec4<f32>(t, 0.0, 0.0, 0.0));
}

// A ray prepared for the watertight test: origin, direction, dominant axis kz and the shear.
struct PeelRay {
    o: vec3<f32>,
    d: vec3<f32>,
    kz: u32,
    sx: f32,
    sy: f32,
    sz: f32,
}

// (v[kx], v[ky], v[kz]) with kx = kz + 1, ky = kx + 1 (mod 3), as bvh.rs.
fn peel_perm(v: vec3<f32>, kz: u32) -> vec3<f32> {
    if (kz == 0u) {
        return vec3<f32>(v.y, v.z, v.x);
    }
    if (kz == 1u) {
        return vec3<f32>(v.z, v.x, v.y);
    }
    return v;
}

fn peel_ray(o: vec3<f32>, d: vec3<f32>) -> PeelRay {
    let a = abs(d);
    var kz = 2u;
    if (a.x >= a.y && a.x >= a.z) {
        kz = 0u;
    } else if (a.y >= a.z) {
        kz = 1u;
    }
    let p = peel_perm(d, kz);
    return PeelRay(o, d, kz, p.x / p.z, p.y / p.z, 1.0 / p.z);
}

// On an edge function of zero: the edge is the triangle's iff the step (1, eps) of the ray in
// the sheared plane moves inside (bvh.rs, `owns`).
fn peel_owns(sign: f32, gx0: f32, gy0: f32) -> bool {
    let gx = gx0 * sign;
    let gy = gy0 * sign;
    return gx > 0.0 || (gx == 0.0 && gy > 0.0);
}

fn peel_inside(e: f32, sign: f32, gx: f32, gy: f32) -> bool {
    return e > 0.0 || (e == 0.0 && peel_owns(sign, gx, gy));
}

fn is_finite(x: f32) -> bool {
    // False for +-inf and NaN.
    return abs(x) < peel_params.inf;
}

struct Crossing {
    hit: bool,
    t: f32,
}

// The ray parameter of the crossing with triangle (a, b, c) (bvh.rs `intersect`).
fn peel_intersect(r: PeelRay, a0: vec3<f32>, b0: vec3<f32>, c0: vec3<f32>) -> Crossing {
    let a = peel_perm(a0 - r.o, r.kz);
    let b = peel_perm(b0 - r.o, r.kz);
    let c = peel_perm(c0 - r.o, r.kz);
    let ax = a.x - r.sx * a.z;
    let ay = a.y - r.sy * a.z;
    let bx = b.x - r.sx * b.z;
    let by = b.y - r.sy * b.z;
    let cx = c.x - r.sx * c.z;
    let cy = c.y - r.sy * c.z;
    // `q.x * p.y - q.y * p.x` for edge p->q: a shared edge gives exactly the negated value.
    var u = cx * by - cy * bx;
    var v = ax * cy - ay * cx;
    var w = bx * ay - by * ax;
    var det = u + v + w;
    if (det == 0.0 || !is_finite(det)) {
        return Crossing(false, 0.0);
    }
    let sign = select(1.0, -1.0, det < 0.0);
    if (det < 0.0) {
        u = -u;
        v = -v;
        w = -w;
        det = -det;
    }
    if (!(peel_inside(u, sign, cy - by, bx - cx) && peel_inside(v, sign, ay - cy, cx - ax)
          && peel_inside(w, sign, by - ay, ax - bx))) {
        return Crossing(false, 0.0);
    }
    let t = (u * (r.sz * a.z) + v * (r.sz * b.z) + w * (r.sz * c.z)) / det;
    return Crossing(is_finite(t), t);
}

// Slab test of the box (lo, hi): (t0, t1), or t0 > t1 for a miss. A zero direction component
// is a containment test (no 0 * inf).
fn peel_slab(r: PeelRay, lo: vec3<f32>, hi: vec3<f32>) -> vec2<f32> {
    var t0 = -peel_params.inf;
    var t1 = peel_params.inf;
    for (var k = 0u; k < 3u; k++) {
        let o = r.o[k];
        let d = r.d[k];
        if (d == 0.0) {
            if (o < lo[k] || o > hi[k]) {
                return vec2<f32>(1.0, 0.0);
            }
        } else {
            let ta = (lo[k] - o) / d;
            let tb = (hi[k] - o) / d;
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
        }
    }
    return vec2<f32>(t0, t1);
}

// (t, id) before (t2, id2): by depth, ties by triangle index (meshes in scene order).
fn peel_before(t: f32, id: u32, t2: f32, id2: u32) -> bool {
    return t < t2 || (t == t2 && id < id2);
}

// One clip mesh's scan along the ray (peel.cl `peel_clip_scan`).
struct ClipScan {
    t_next: f32,
    n_next: u32,
    n_after: u32,
}

// The nearest crossing with t > t_lo (+inf if none), how many lie exactly there, and with
// `all` how many lie beyond t_lo (odd = inside just after t_lo; needs every box on the ray).
fn peel_clip_scan(r: PeelRay, root: u32, t_lo: f32, all: bool) -> ClipScan {
    var s = ClipScan(peel_params.inf, 0u, 0u);
    if (root == PEEL_NONE) {
        return s;
    }
    var stack: array<u32, PEEL_STACK>;
    var sp = 0u;
    var node = root;
    loop {
        let lo = nodes[2u * node];
        let hi = nodes[2u * node + 1u];
        let b = peel_slab(r, lo.xyz, hi.xyz);
        let visit = b.x <= b.y && b.y > t_lo && (all || b.x <= s.t_next);
        var descended = false;
        if (visit) {
            let start = bitcast<u32>(lo.w);
            let cnt = bitcast<u32>(hi.w) & 0xffu;
            if (cnt == 0u) {
                if (sp < PEEL_STACK) {
                    stack[sp] = start + 1u;
                    sp += 1u;
                }
                node = start;
                descended = true;
            } else {
                for (var k = start; k < start + cnt; k++) {
                    let x = peel_intersect(r, tris[3u * k].xyz, tris[3u * k + 1u].xyz, tris[3u * k + 2u].xyz);
                    if (!x.hit || !(x.t > t_lo)) {
                        continue;
                    }
                    s.n_after += 1u;
                    if (x.t < s.t_next) {
                        s.t_next = x.t;
                        s.n_next = 1u;
                    } else if (x.t == s.t_next) {
                        s.n_next += 1u;
                    }
                }
            }
        }
        if (!descended) {
            if (sp == 0u) {
                break;
            }
            sp -= 1u;
            node = stack[sp];
        }
    }
    return s;
}

@compute @workgroup_size(8, 8, 1)
fn peel(@builtin(global_invocation_id) gid: vec3<u32>) {
    let w = params.image.x;
    let h = params.image.y;
    if (gid.x >= w || gid.y >= h) {
        return;
    }
    let inf = peel_params.inf;
    let plane = w * h;
    let idx = gid.y * w + gid.x;
    let n = min(peel_params.n_layers, PEEL_MAX_LAYERS);
    let ray = setup_ray(gid.x, gid.y);
    let r = peel_ray(ray.origin, ray.dir);
    // Model t > 0 (in front of the eye) is t > t_eye on the GPU ray.
    let t_min = ray.t_eye;

    // ---- surfaces: the n nearest transparent crossings (sorted) and the nearest opaque one.
    var lt: array<f32, PEEL_MAX_LAYERS>;
    var lid: array<u32, PEEL_MAX_LAYERS>;
    var count = 0u;
    var t_op = inf;
    var op_id = PEEL_NONE;
    let any_opaque = peel_params.any_opaque != 0u;
    // inf.y = 1: the raster peel (peel_raster.wgsl) wrote the surfaces; only the flips here.
    let raster = peel_params.raster_wrote != 0.0;
    if (raster) {
        t_op = raster_opaque[idx];
    }
    if (!raster && peel_params.surface_root != PEEL_NONE && n > 0u) {
        var stack: array<u32, PEEL_STACK>;
        var sp = 0u;
        var node = peel_params.surface_root;
        loop {
            let lo = nodes[2u * node];
            let hi = nodes[2u * node + 1u];
            // Subtrees beyond the nearest opaque crossing (and, without opaque triangles, beyond
            // the n-th layer once there are n) cannot change the result.
            var bound = t_op;
            if (!any_opaque && count == n) {
                bound = lt[n - 1u];
            }
            let b = peel_slab(r, lo.xyz, hi.xyz);
            let visit = b.x <= b.y && b.y > t_min && b.x <= bound;
            var descended = false;
            if (visit) {
                let start = bitcast<u32>(lo.w);
                let node_meta = bitcast<u32>(hi.w);
                let cnt = node_meta & 0xffu;
                if (cnt == 0u) {
                    let axis = node_meta >> 8u;
                    let da = r.d[axis];
                    let near = select(start, start + 1u, da < 0.0);
                    let far = select(start + 1u, start, da < 0.0);
                    if (sp < PEEL_STACK) {
                        stack[sp] = far;
                        sp += 1u;
                    }
                    node = near;
                    descended = true;
                } else {
                    for (var k = start; k < start + cnt; k++) {
                        let ta = tris[3u * k];
                        let tb = tris[3u * k + 1u];
                        let tc = tris[3u * k + 2u];
                        let x = peel_intersect(r, ta.xyz, tb.xyz, tc.xyz);
                        if (!x.hit || !(x.t > t_min)) {
                            continue;
                        }
                        let t = x.t;
                        let id = bitcast<u32>(ta.w);
                        if (bitcast<u32>(tb.w) != 0u) {
                            if (peel_before(t, id, t_op, op_id)) {
                                t_op = t;
                                op_id = id;
                            }
                            continue;
                        }
                        // Transparent: keep it if among the n first (the final cut at t_op keeps
                        // a prefix of this list, so dropping it later is exact).
                        if (t >= t_op || (count == n && !peel_before(t, id, lt[n - 1u], lid[n - 1u]))) {
                            continue;
                        }
                        var j = min(count, n - 1u);
                        loop {
                            if (j == 0u || !peel_before(t, id, lt[j - 1u], lid[j - 1u])) {
                                break;
                            }
                            lt[j] = lt[j - 1u];
                            lid[j] = lid[j - 1u];
                            j -= 1u;
                        }
                        lt[j] = t;
                        lid[j] = id;
                        if (count < n) {
                            count += 1u;
                        }
                    }
                }
            }
            if (!descended) {
                if (sp == 0u) {
                    break;
                }
                sp -= 1u;
                node = stack[sp];
            }
        }
    }
    for (var k = 0u; k < n && !raster; k++) {
        let real = k < count && lt[k] < t_op;
        put_depth(gid.xy, k, select(inf, lt[k], real));
        var c = vec4<f32>(0.0);
        if (real) {
            c = colors[lid[k]];
        }
        textureStore(out_rgba, vec2<i32>(gid.xy), i32(k), c);
    }
    if (!raster) {
        put_depth(gid.xy, n, t_op);
        var oc = vec4<f32>(0.0);
        if (op_id != PEEL_NONE) {
            oc = vec4<f32>(colors[op_id].xyz, 1.0);
        }
        textureStore(out_rgba, vec2<i32>(gid.xy), i32(n), oc);
    }

    // ---- clip flips inside the span (t0, min(t1, t_op)), combined over the clips (clip.rs).
    var nf = 0u;
    let span = setup_span(ray);
    let end = min(span.y, t_op);
    if (peel_params.n_clips > 0u && span.y > span.x && end > span.x) {
        let t0 = span.x;
        let nc = min(peel_params.n_clips, MAX_CLIPS);
        var t_next: array<f32, MAX_CLIPS>;
        var n_next: array<u32, MAX_CLIPS>;
        // Bit c set: clip c keeps the volume just after the current depth.
        var kept = 0u;
        let all_kept = (1u << nc) - 1u;
        for (var c = 0u; c < nc; c++) {
            let m = clip_meta[c];
            var inside: bool;
            if (m.x == 0u) {
                let pl = clip_plane[c];
                let f0 = dot(pl.xyz, r.o) + pl.w;
                let fd = dot(pl.xyz, r.d);
                t_next[c] = inf;
                n_next[c] = 0u;
                if (fd == 0.0) {
                    inside = f0 <= 0.0;
                } else {
                    let tp = -f0 / fd;
                    // Before the crossing the ray is inside iff it runs towards the outside.
                    inside = select((fd < 0.0), (fd > 0.0), (tp > t0));
                    if (tp > t0) {
                        t_next[c] = tp;
                        n_next[c] = 1u;
                    }
                }
            } else {
                let s = peel_clip_scan(r, m.z, t0, true);
                t_next[c] = s.t_next;
                n_next[c] = s.n_next;
                inside = (s.n_after & 1u) == 1u;
            }
            if (inside == (m.y == 1u)) {
                kept |= 1u << c;
            }
        }
        var cur = kept == all_kept;
        if (!cur) {
            put_clip(gid.xy, 0u, -inf);
            nf = 1u;
        }
        for (var e = 0u; e < CLIP_EVENTS_MAX && nf < n; e++) {
            var t = inf;
            for (var c = 0u; c < nc; c++) {
                t = min(t, t_next[c]);
            }
            if (!(t < end)) {
                break;
            }
            // Every clip's crossings at t apply together (coincident flips cancel).
            for (var c = 0u; c < nc; c++) {
                if (t_next[c] != t) {
                    continue;
                }
                if ((n_next[c] & 1u) == 1u) {
                    kept ^= 1u << c;
                }
                if (clip_meta[c].x == 0u) {
                    t_next[c] = inf;
                } else {
                    let s = peel_clip_scan(r, clip_meta[c].z, t, false);
                    t_next[c] = s.t_next;
                    n_next[c] = s.n_next;
                }
            }
            let now = kept == all_kept;
            if (now != cur) {
                put_clip(gid.xy, nf, t);
                nf += 1u;
                cur = now;
            }
        }
    }
    for (var k = nf; k < n; k++) {
        put_clip(gid.xy, k, inf);
    }
}
