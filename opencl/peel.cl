//! peel.cl: depth peeling on the device (docs/GEOMETRY.md sections 2 to 4, and its "OpenCL"
//! section): per pixel, the k nearest transparent crossings, the nearest opaque one and the
//! clip flips of the GPU ray (setup_ray), found by the watertight ray/triangle test in f32 over
//! the flattened hierarchies of src/geometry (geometry::flat). Depths are parameters of the GPU
//! ray, i.e. measured from its origin, as `GpuLayers` stores them; the output has its
//! slice-major layout. Compiled only with -D GEOMETRY=1 (scenes with meshes or clips).
//!
//! Limits: PEEL_MAX_LAYERS layers and flips per pixel ([render] layers <= 16), PEEL_STACK
//! pending nodes (median splits keep the tree <= 33 deep), MAX_CLIPS clips (a u32 of states),
//! CLIP_EVENTS_MAX clip crossings walked per ray inside the volume (past it the flips stop).
//! Unlike bvh.rs the edge functions are plain f32 (no exact expansion): the test stays
//! watertight (a shared edge's value is exactly negated in its two triangles, and a zero is
//! decided by the same step rule), only which of two triangles owns a ray within f32 rounding
//! of their edge may differ from the f64 reference.

#if GEOMETRY

#define PEEL_MAX_LAYERS 16
#define PEEL_STACK 64
#define MAX_CLIPS 16
#define CLIP_EVENTS_MAX 1024
#define PEEL_NONE 0xffffffffu

// A ray prepared for the watertight test: origin, axis permutation (kz the dominant axis,
// kx = kz + 1, ky = kx + 1 mod 3, as bvh.rs) and shear.
struct PeelRay {
    float3 o;
    float3 d;
    int kz;
    float sx, sy, sz;
};

// (v[kx], v[ky], v[kz]) without dynamic vector indexing.
float3 peel_perm(float3 v, int kz) {
    if (kz == 0) {
        return (float3)(v.y, v.z, v.x);
    }
    if (kz == 1) {
        return (float3)(v.z, v.x, v.y);
    }
    return v;
}

struct PeelRay peel_ray(float3 o, float3 d) {
    struct PeelRay r;
    float3 a = fabs(d);
    r.kz = (a.x >= a.y && a.x >= a.z) ? 0 : (a.y >= a.z ? 1 : 2);
    float3 p = peel_perm(d, r.kz);
    r.o = o;
    r.d = d;
    r.sx = p.x / p.z;
    r.sy = p.y / p.z;
    r.sz = 1.0f / p.z;
    return r;
}

// On an edge function of zero: the edge is the triangle's iff the step (1, eps) of the ray in
// the sheared plane moves inside (bvh.rs, `owns`).
bool peel_owns(float sign, float gx, float gy) {
    gx *= sign;
    gy *= sign;
    return gx > 0.0f || (gx == 0.0f && gy > 0.0f);
}

bool peel_inside(float e, float sign, float gx, float gy) {
    return e > 0.0f || (e == 0.0f && peel_owns(sign, gx, gy));
}

// The ray parameter of the crossing with triangle (a, b, c), or false (bvh.rs `intersect`).
bool peel_intersect(const struct PeelRay* r, float3 a, float3 b, float3 c, float* t_out) {
    a = peel_perm(a - r->o, r->kz);
    b = peel_perm(b - r->o, r->kz);
    c = peel_perm(c - r->o, r->kz);
    float ax = a.x - r->sx * a.z, ay = a.y - r->sy * a.z;
    float bx = b.x - r->sx * b.z, by = b.y - r->sy * b.z;
    float cx = c.x - r->sx * c.z, cy = c.y - r->sy * c.z;
    // `q.x * p.y - q.y * p.x` for edge p->q: a shared edge gives exactly the negated value.
    float u = cx * by - cy * bx;
    float v = ax * cy - ay * cx;
    float w = bx * ay - by * ax;
    float det = u + v + w;
    if (det == 0.0f || !isfinite(det)) {
        return false;
    }
    float sign = det < 0.0f ? -1.0f : 1.0f;
    if (det < 0.0f) {
        u = -u;
        v = -v;
        w = -w;
        det = -det;
    }
    if (!(peel_inside(u, sign, cy - by, bx - cx) && peel_inside(v, sign, ay - cy, cx - ax)
          && peel_inside(w, sign, by - ay, ax - bx))) {
        return false;
    }
    float t = (u * (r->sz * a.z) + v * (r->sz * b.z) + w * (r->sz * c.z)) / det;
    *t_out = t;
    return isfinite(t);
}

// One axis of the slab test; a zero direction component is a containment test (no 0 * inf).
bool peel_slab_axis(float o, float d, float lo, float hi, float* t0, float* t1) {
    if (d == 0.0f) {
        return !(o < lo || o > hi);
    }
    float ta = (lo - o) / d;
    float tb = (hi - o) / d;
    *t0 = fmax(*t0, fmin(ta, tb));
    *t1 = fmin(*t1, fmax(ta, tb));
    return true;
}

bool peel_slab(const struct PeelRay* r, float4 lo, float4 hi, float* t0, float* t1) {
    *t0 = -INFINITY;
    *t1 = INFINITY;
    if (!peel_slab_axis(r->o.x, r->d.x, lo.x, hi.x, t0, t1) || !peel_slab_axis(r->o.y, r->d.y, lo.y, hi.y, t0, t1)
        || !peel_slab_axis(r->o.z, r->d.z, lo.z, hi.z, t0, t1)) {
        return false;
    }
    return *t0 <= *t1;
}

// (t, id) before (t2, id2): by depth, ties by triangle index (meshes in scene order).
bool peel_before(float t, uint id, float t2, uint id2) {
    return t < t2 || (t == t2 && id < id2);
}

// The surfaces: the n nearest transparent crossings with t > t_min, sorted, and the nearest
// opaque one. Subtrees entered beyond the nearest opaque crossing (and, without opaque
// triangles, beyond the n-th transparent one once there are n) cannot change the result.
void peel_surfaces(const struct PeelRay* r, __global const float4* nodes, __global const float4* tris, uint root,
                   uint n, bool any_opaque, float t_min, float* lt, uint* lid, uint* count, float* t_op, uint* op_id) {
    *count = 0u;
    *t_op = INFINITY;
    *op_id = PEEL_NONE;
    if (root == PEEL_NONE) {
        return;
    }
    uint stack[PEEL_STACK];
    uint sp = 0u;
    uint node = root;
    while (true) {
        float4 lo = nodes[2u * node];
        float4 hi = nodes[2u * node + 1u];
        float bound = *t_op;
        if (!any_opaque && *count == n) {
            bound = lt[n - 1u];
        }
        float b0, b1;
        bool visit = peel_slab(r, lo, hi, &b0, &b1) && b1 > t_min && b0 <= bound;
        if (visit) {
            uint start = as_uint(lo.w);
            uint meta = as_uint(hi.w);
            uint cnt = meta & 0xffu;
            if (cnt == 0u) {
                uint axis = meta >> 8;
                float da = axis == 0u ? r->d.x : (axis == 1u ? r->d.y : r->d.z);
                uint near = da < 0.0f ? start + 1u : start;
                uint far = da < 0.0f ? start : start + 1u;
                if (sp < PEEL_STACK) {
                    stack[sp++] = far;
                }
                node = near;
                continue;
            }
            for (uint k = start; k < start + cnt; k++) {
                float4 a = tris[3u * k];
                float4 b = tris[3u * k + 1u];
                float4 c = tris[3u * k + 2u];
                float t;
                if (!peel_intersect(r, a.xyz, b.xyz, c.xyz, &t) || !(t > t_min)) {
                    continue;
                }
                uint id = as_uint(a.w);
                if (as_uint(b.w) != 0u) {
                    if (peel_before(t, id, *t_op, *op_id)) {
                        *t_op = t;
                        *op_id = id;
                    }
                    continue;
                }
                // Transparent: keep it if it is among the n first (the final cut at t_op
                // keeps a prefix of this list, so dropping it later is exact).
                if (t >= *t_op || (*count == n && !peel_before(t, id, lt[n - 1u], lid[n - 1u]))) {
                    continue;
                }
                uint j = *count < n ? *count : n - 1u;
                while (j > 0u && peel_before(t, id, lt[j - 1u], lid[j - 1u])) {
                    lt[j] = lt[j - 1u];
                    lid[j] = lid[j - 1u];
                    j--;
                }
                lt[j] = t;
                lid[j] = id;
                if (*count < n) {
                    *count += 1u;
                }
            }
        }
        if (sp == 0u) {
            return;
        }
        node = stack[--sp];
    }
}

// One clip mesh along the ray: the nearest crossing with t > t_lo (*t_next, +inf if none) and
// how many crossings lie exactly there (*n_next); with `all`, also how many lie beyond t_lo
// (*n_after: odd = inside just after t_lo), which needs every box along the ray.
void peel_clip_scan(const struct PeelRay* r, __global const float4* nodes, __global const float4* tris, uint root,
                    float t_lo, bool all, float* t_next, uint* n_next, uint* n_after) {
    *t_next = INFINITY;
    *n_next = 0u;
    *n_after = 0u;
    if (root == PEEL_NONE) {
        return;
    }
    uint stack[PEEL_STACK];
    uint sp = 0u;
    uint node = root;
    while (true) {
        float4 lo = nodes[2u * node];
        float4 hi = nodes[2u * node + 1u];
        float b0, b1;
        bool visit = peel_slab(r, lo, hi, &b0, &b1) && b1 > t_lo && (all || b0 <= *t_next);
        if (visit) {
            uint start = as_uint(lo.w);
            uint cnt = as_uint(hi.w) & 0xffu;
            if (cnt == 0u) {
                if (sp < PEEL_STACK) {
                    stack[sp++] = start + 1u;
                }
                node = start;
                continue;
            }
            for (uint k = start; k < start + cnt; k++) {
                float t;
                if (!peel_intersect(r, tris[3u * k].xyz, tris[3u * k + 1u].xyz, tris[3u * k + 2u].xyz, &t) || !(t > t_lo)) {
                    continue;
                }
                *n_after += 1u;
                if (t < *t_next) {
                    *t_next = t;
                    *n_next = 1u;
                } else if (t == *t_next) {
                    *n_next += 1u;
                }
            }
        }
        if (sp == 0u) {
            return;
        }
        node = stack[--sp];
    }
}

__kernel void peel(
    struct Params params,
    uint n_layers,
    uint any_opaque,
    uint surface_root,
    uint n_clips,
    __global const float4* nodes,
    __global const float4* tris,
    __global const float4* colors,
    __global const uint4* clip_meta,
    __global const float4* clip_plane,
    __global float* out_depth,
    __global float4* out_rgba,
    __global float* out_clip
) {
    uint gx = (uint)get_global_id(0);
    uint gy = (uint)get_global_id(1);
    uint w = params.image.x;
    uint h = params.image.y;
    if (gx >= w || gy >= h) {
        return;
    }
    const struct Params* p = &params;
    size_t plane = (size_t)w * (size_t)h;
    size_t idx = (size_t)gy * (size_t)w + (size_t)gx;
    uint n = min(n_layers, (uint)PEEL_MAX_LAYERS);
    struct Ray ray = setup_ray(p, gx, gy);
    struct PeelRay r = peel_ray(ray.origin, ray.dir);
    // Model t > 0 (in front of the eye) is t > t_eye on the GPU ray.
    float lt[PEEL_MAX_LAYERS];
    uint lid[PEEL_MAX_LAYERS];
    uint count;
    float t_op;
    uint op_id;
    peel_surfaces(&r, nodes, tris, surface_root, n, any_opaque != 0u, ray.t_eye, lt, lid, &count, &t_op, &op_id);
    for (uint k = 0u; k < n; k++) {
        bool real = k < count && lt[k] < t_op;
        out_depth[k * plane + idx] = real ? lt[k] : INFINITY;
        out_rgba[k * plane + idx] = real ? colors[lid[k]] : (float4)(0.0f);
    }
    out_depth[n * plane + idx] = t_op;
    out_rgba[n * plane + idx] = op_id == PEEL_NONE ? (float4)(0.0f) : (float4)(colors[op_id].xyz, 1.0f);

    // Clip flips inside the span (t0, min(t1, t_op)), combined over the clips (clip.rs).
    uint nf = 0u;
    float2 span = setup_span(p, ray);
    float end = fmin(span.y, t_op);
    if (n_clips > 0u && span.y > span.x && end > span.x) {
        float t0 = span.x;
        uint nc = min(n_clips, (uint)MAX_CLIPS);
        float t_next[MAX_CLIPS];
        uint n_next[MAX_CLIPS];
        // Bit c set: clip c keeps the volume just after the current depth.
        uint kept = 0u;
        uint all_kept = nc == 32u ? 0xffffffffu : ((1u << nc) - 1u);
        for (uint c = 0u; c < nc; c++) {
            uint4 m = clip_meta[c];
            bool inside;
            if (m.x == 0u) {
                float4 pl = clip_plane[c];
                float f0 = dot(pl.xyz, r.o) + pl.w;
                float fd = dot(pl.xyz, r.d);
                t_next[c] = INFINITY;
                n_next[c] = 0u;
                if (fd == 0.0f) {
                    inside = f0 <= 0.0f;
                } else {
                    float tp = -f0 / fd;
                    // Before the crossing the ray is inside iff it runs towards the outside.
                    inside = tp > t0 ? fd > 0.0f : fd < 0.0f;
                    if (tp > t0) {
                        t_next[c] = tp;
                        n_next[c] = 1u;
                    }
                }
            } else {
                uint after;
                peel_clip_scan(&r, nodes, tris, m.z, t0, true, &t_next[c], &n_next[c], &after);
                inside = (after & 1u) == 1u;
            }
            if (inside == (m.y == 1u)) {
                kept |= 1u << c;
            }
        }
        bool cur = kept == all_kept;
        if (!cur) {
            out_clip[idx] = -INFINITY;
            nf = 1u;
        }
        for (uint e = 0u; e < CLIP_EVENTS_MAX && nf < n; e++) {
            float t = INFINITY;
            for (uint c = 0u; c < nc; c++) {
                t = fmin(t, t_next[c]);
            }
            if (!(t < end)) {
                break;
            }
            // Every clip's crossings at t apply together (coincident flips cancel).
            for (uint c = 0u; c < nc; c++) {
                if (t_next[c] != t) {
                    continue;
                }
                if ((n_next[c] & 1u) == 1u) {
                    kept ^= 1u << c;
                }
                if (clip_meta[c].x == 0u) {
                    t_next[c] = INFINITY;
                } else {
                    uint after;
                    peel_clip_scan(&r, nodes, tris, clip_meta[c].z, t, false, &t_next[c], &n_next[c], &after);
                }
            }
            bool now = kept == all_kept;
            if (now != cur) {
                out_clip[nf * plane + idx] = t;
                nf++;
                cur = now;
            }
        }
    }
    for (uint k = nf; k < n; k++) {
        out_clip[k * plane + idx] = INFINITY;
    }
}

#endif
