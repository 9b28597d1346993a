//! skip_build.cl: the GPU build of the skip structures on OpenCL (`nn_build = "gpu"`,
//! crates/volcast-opencl/src/skip_build.rs), twin of wgsl/skip_{minmax,classify,blocks,edt,pack,view}.wgsl
//! kernel for kernel: the same integer algorithms, so the maps equal the CPU's `nn_build =
//! "fast"` value for value (the exactness argument is backend/wgpu/skip_build.rs's module doc),
//! and nn-view's cone march in f32, the WGSL's operation for operation (crates/volcast-core/src/skip/gpu_view.rs
//! sizes its margins). A program of its own (no `-D` options; it needs none of common.h; no
//! fast-math options either, and contraction off below, so no float step is fused or relaxed).
//! Cells are x fastest, as in src/skip. Differences from the WGSL that change no value: keys are
//! ushort (OpenCL has 16-bit storage), each stage takes scalar arguments instead of a params
//! uniform, and the block, pack and view stages store bytes straight into the buffers
//! opencl/skip.h reads (no padded rows).

// Contraction to fma would round the view march differently from the WGSL and from the margins
// crates/volcast-core/src/skip/gpu_view.rs sizes (clang's OpenCL default allows it).
#pragma OPENCL FP_CONTRACT OFF

// 255^2: every squared distance at or above it stores 255, so the transforms saturate there.
#define CAP 65025u
// A threshold-table entry for a min key that no max key makes visible.
#define NEVER 0xffffffffu
// Longest line a transform pass can hold (the stack lives in private memory).
#define MAX_LINE 1024u

// The min and max key over cell (i, j, k)'s eight corner voxels (indices clamped to the grid,
// so a one-voxel axis has one cell using voxel 0), of a z slab of keys whose first voxel slice
// is z0: the one body of skip_minmax (ushort keys) and skip_minmax32 (uint keys), which differ
// only in the keys' type and how the pair is stored. Declares the cell's i, j, k and its mn,
// mx; leaves the kernel for threads past the grid (cells x, cells y, layers k0..).
#define CELL_MIN_MAX(keys)                                                                          \
    uint i = get_global_id(0);                                                                      \
    uint j = get_global_id(1);                                                                      \
    uint k = get_global_id(2) + k0;                                                                 \
    if (i >= cx || j >= cy || k >= cz) {                                                            \
        return;                                                                                     \
    }                                                                                               \
    uint i1 = min(i + 1u, dx - 1u);                                                                 \
    uint j1 = min(j + 1u, dy - 1u);                                                                 \
    uint k1 = min(k + 1u, dz - 1u);                                                                 \
    uint mn = 0xffffffffu;                                                                          \
    uint mx = 0u;                                                                                   \
    for (uint n = 0u; n < 8u; n++) {                                                                \
        uint x = (n & 1u) ? i1 : i;                                                                 \
        uint y = (n & 2u) ? j1 : j;                                                                 \
        uint z = ((n & 4u) ? k1 : k) - z0;                                                          \
        uint v = (uint)keys[x + dx * (y + dy * z)];                                                 \
        mn = min(mn, v);                                                                            \
        mx = max(mx, v);                                                                            \
    }

// Per cell, the min and max 16-bit key, packed min | max << 16. Global size: cells x, cells y,
// layers.
__kernel void skip_minmax(__global const ushort* keys, __global uint* minmax, uint cx, uint cy, uint cz, uint dx,
                          uint dy, uint dz, uint z0, uint k0) {
    CELL_MIN_MAX(keys)
    minmax[i + cx * (j + cy * k)] = mn | (mx << 16u);
}

// skip_minmax for 32-bit keys (u32, i32, f32 volumes): full keys, two words a cell (min, max).
__kernel void skip_minmax32(__global const uint* keys, __global uint* minmax, uint cx, uint cy, uint cz, uint dx,
                            uint dy, uint dz, uint z0, uint k0) {
    CELL_MIN_MAX(keys)
    uint c = i + cx * (j + cy * k);
    minmax[2u * c] = mn;
    minmax[2u * c + 1u] = mx;
}

// skip_classify for 32-bit keys: `steps` holds (start, threshold) pairs of H's steps
// (skip::gpu_build::threshold_steps), starts increasing from the volume's min key; a cell takes
// the last step starting at or below its min key (binary search) and is visible iff its max
// key reaches that threshold.
__kernel void skip_classify_steps(__global const uint* minmax, __global const uint* steps, __global uint* vis,
                                  uint total, uint nsteps) {
    uint c = get_global_id(0);
    if (c >= total) {
        return;
    }
    uint a = minmax[2u * c];
    uint b = minmax[2u * c + 1u];
    uint lo = 0u;
    uint hi = nsteps;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) / 2u;
        if (steps[2u * mid] <= a) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    uint t = steps[2u * lo + 1u];
    vis[c] = (t != NEVER && b >= t) ? 0u : CAP;
}

// Per cell, visible (0) iff its max key reaches the threshold of its min key, else CAP: the
// distance transforms' input. The table is the CPU's own rule tabulated per TF
// (skip::gpu_build::threshold_table), so the answer is the CPU's bit for bit.
__kernel void skip_classify(__global const uint* minmax, __global const uint* threshold, __global uint* vis, uint total,
                            uint tmin, uint tlen) {
    uint c = get_global_id(0);
    if (c >= total) {
        return;
    }
    uint mm = minmax[c];
    uint a = mm & 0xffffu;
    uint b = mm >> 16u;
    uint t = threshold[min(a - tmin, tlen - 1u)];
    vis[c] = (t != NEVER && b >= t) ? 0u : CAP;
}

// The empty-block grid of crates/volcast-core/src/skip/block.rs: a block of 8^3 cells (fewer at the far faces) is
// empty (1) iff none of its cells is visible. Global size: blocks per axis.
__kernel void skip_blocks(__global const uint* vis, __global uchar* block_empty, uint cx, uint cy, uint cz, uint bx,
                          uint by, uint bz) {
    uint3 id = (uint3)(get_global_id(0), get_global_id(1), get_global_id(2));
    if (id.x >= bx || id.y >= by || id.z >= bz) {
        return;
    }
    uint3 lo = id * 8u;
    uint3 hi = min(lo + 8u, (uint3)(cx, cy, cz));
    uchar empty = 1;
    for (uint z = lo.z; z < hi.z && empty == 1; z++) {
        for (uint y = lo.y; y < hi.y; y++) {
            uint row = cx * (y + cy * z);
            for (uint x = lo.x; x < hi.x; x++) {
                if (vis[row + x] == 0u) {
                    empty = 0;
                }
            }
        }
    }
    block_empty[id.x + bx * (id.y + by * id.z)] = empty;
}

// One line of a transform pass (twin of skip_edt.wgsl's private variables).
struct Line {
    __global const uint* src;
    uint base;
    uint stride;
    uint n;
    bool back;
    bool one_sided;
};

// Index of the line's t-th cell (in the line's own order).
uint at(const struct Line* l, uint t) {
    uint g = l->back ? l->n - 1u - t : t;
    return l->base + g * l->stride;
}

// The min filter: the reach of a box distance of one cell ({v - 1, v} one-sided).
uint g_of(const struct Line* l, uint u) {
    uint m = l->src[at(l, u)];
    if (u > 0u) {
        m = min(m, l->src[at(l, u - 1u)]);
    }
    if (!l->one_sided && u + 1u < l->n) {
        m = min(m, l->src[at(l, u + 1u)]);
    }
    return m;
}

int key_of(uint u, uint g) {
    return (int)(g + u * u);
}

// ceil(num / den) for den > 0 (C's `/` truncates towards zero).
int ceil_div(int num, int den) {
    if (num > 0) {
        return (num + den - 1) / den;
    }
    return num / den;
}

uint vertex(uint e) {
    return e & 0x7ffu;
}

int start_of(uint e) {
    return (int)(e >> 11u);
}

// Pushes parabola q onto the envelope of `len` entries (vertex in bits 0..10, first cell it
// wins in bits 11..); returns the new length. Integers only: a breakpoint is the ceiling of
// its exact rational value, the first integer cell where the later parabola is no worse.
uint push(const struct Line* l, uint* stack, uint q, uint len) {
    int kq = key_of(q, g_of(l, q));
    for (;;) {
        if (len == 0u) {
            stack[0] = q;
            return 1u;
        }
        uint top = stack[len - 1u];
        uint p = vertex(top);
        int s = ceil_div(kq - key_of(p, g_of(l, p)), 2 * ((int)q - (int)p));
        int z = clamp(s, 0, (int)l->n);
        if (z <= start_of(top)) {
            len -= 1u;
        } else {
            stack[len] = q | ((uint)z << 11u);
            return len + 1u;
        }
    }
}

uint value_at(const struct Line* l, uint c, uint e) {
    uint u = vertex(e);
    uint d = max(c, u) - min(c, u);
    return min(d * d + g_of(l, u), CAP);
}

// One separable pass of the exact squared box-distance transform of crates/volcast-core/src/skip/transform.rs,
// one work-item per line along `axis`: the min filter, then the lower envelope of the parabolas
// `(c - u)^2 + g[u]` (Felzenszwalb and Huttenlocher), saturating at CAP. `back` runs the line
// backwards (the octant maps' local coordinates), `one_sided` is the octant transform. Global
// size: the line's two other axes, in increasing axis order.
__kernel void skip_edt(__global const uint* src, __global uint* dst, uint cx, uint cy, uint cz, uint axis, uint back,
                       uint one_sided) {
    uint a = get_global_id(0);
    uint b = get_global_id(1);
    struct Line l;
    l.src = src;
    if (axis == 0u) {
        if (a >= cy || b >= cz) {
            return;
        }
        l.base = cx * (a + cy * b);
        l.stride = 1u;
        l.n = cx;
    } else if (axis == 1u) {
        if (a >= cx || b >= cz) {
            return;
        }
        l.base = a + cx * cy * b;
        l.stride = cx;
        l.n = cy;
    } else {
        if (a >= cx || b >= cy) {
            return;
        }
        l.base = a + cx * b;
        l.stride = cx * cy;
        l.n = cz;
    }
    l.back = back != 0u;
    l.one_sided = one_sided != 0u;
    uint stack[MAX_LINE];
    if (!l.one_sided) {
        uint len = 0u;
        for (uint q = 0u; q < l.n; q++) {
            len = push(&l, stack, q, len);
        }
        uint k = 0u;
        for (uint c = 0u; c < l.n; c++) {
            while (k + 1u < len && start_of(stack[k + 1u]) <= (int)c) {
                k++;
            }
            dst[at(&l, c)] = value_at(&l, c, stack[k]);
        }
    } else {
        // Queried as built: every parabola on the envelope then has u <= c.
        uint len = 0u;
        uint k = 0u;
        for (uint c = 0u; c < l.n; c++) {
            len = push(&l, stack, c, len);
            k = min(k, len - 1u);
            while (k > 0u && start_of(stack[k]) > (int)c) {
                k--;
            }
            while (k + 1u < len && start_of(stack[k + 1u]) <= (int)c) {
                k++;
            }
            dst[at(&l, c)] = value_at(&l, c, stack[k]);
        }
    }
}

// floor(sqrt(d2)) clamped to 255 (distance.rs's `d2_to_u8`): the float root, then corrected
// in integers, so the device's sqrt rounding changes nothing.
uint d2_to_u8(uint d2) {
    if (d2 >= CAP) {
        return 255u;
    }
    uint r = (uint)sqrt((float)d2);
    while (r * r > d2) {
        r--;
    }
    while ((r + 1u) * (r + 1u) <= d2) {
        r++;
    }
    return r;
}

// Squared distances to the map's bytes, at `offset` in the buffer of all maps (nn-octant's
// eight one after another, in skip::octant_of order, as opencl/skip.h reads them).
__kernel void skip_pack(__global const uint* d2, __global uchar* dist, ulong offset, uint total) {
    uint c = get_global_id(0);
    if (c >= total) {
        return;
    }
    dist[offset + (ulong)c] = (uchar)d2_to_u8(d2[c]);
}

// Half-voxel shell between the outermost voxel centres and the volume's faces (distance.rs).
#define SHELL 0.5f
// The CPU's guard against float stalls.
#define MARCH_STEPS 4096u
// Stands for "no bound" (as in the WGSL, which may assume no infinities).
#define FAR 1.0e9f

// |(x, y, z)| as WGSL's `length`: sqrt((x x + y y) + z z), written out (a builtin may scale).
float len3(float x, float y, float z) {
    return sqrt(x * x + y * y + z * z);
}

// Distance from x to the box [b0, b1] (b0 <= b1 per axis).
float box_dist(const float* x, const float* b0, const float* b1) {
    float d[3];
    for (int i = 0; i < 3; i++) {
        d[i] = fmax(fmax(b0[i] - x[i], x[i] - b1[i]), 0.0f);
    }
    return len3(d[0], d[1], d[2]);
}

// The cone march of crates/volcast-core/src/skip/distance.rs (`cone_march`) from cell c over the omni map's squared
// distances, twin of skip_view.wgsl's `cone_march` step for step (the margin mu wherever a
// rounding could lengthen a step; that file's doc says where).
uint cone_march(__global const uint* omni, const uint* n, const uint* c, const float* a, float kappa, float mu, uint own) {
    float nf[3];
    float lo[3];
    float hi[3];
    float m[3];
    float zero[3];
    float shell_lo[3];
    float shell_hi[3];
    for (int i = 0; i < 3; i++) {
        nf[i] = (float)n[i];
        float cf = (float)c[i];
        // The cell's box, widened over the shell on the volume's faces.
        lo[i] = c[i] == 0u ? -SHELL : cf;
        hi[i] = c[i] + 1u == n[i] ? nf[i] + SHELL : cf + 1.0f;
        m[i] = 0.5f * (lo[i] + hi[i]);
        zero[i] = 0.0f;
        shell_lo[i] = -SHELL;
        shell_hi[i] = nf[i] + SHELL;
    }
    float rho0 = 0.5f * len3(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) + mu;
    float t = 0.0f;
    for (uint s = 0u; s < MARCH_STEPS; s++) {
        if (t >= 255.0f) {
            break;
        }
        float x[3];
        uint u[3];
        bool inside = true;
        for (int i = 0; i < 3; i++) {
            x[i] = m[i] + t * a[i];
            // The cell holding the axis point's clamp (ties go the way the axis runs).
            float xc = clamp(x[i], 0.0f, nf[i]);
            float f = a[i] >= 0.0f ? floor(xc) : ceil(xc) - 1.0f;
            u[i] = min((uint)fmax(f, 0.0f), n[i] - 1u);
            inside = inside && x[i] >= 0.0f && x[i] <= nf[i];
        }
        float r = (float)d2_to_u8(omni[u[0] + n[0] * (u[1] + n[1] * u[2])]) - mu;
        float ball = rho0 + kappa * t;
        float via_cell;
        if (inside) {
            float dt_exit = FAR;
            for (int i = 0; i < 3; i++) {
                if (a[i] > 0.0f) {
                    dt_exit = fmin(dt_exit, ((float)u[i] + 1.0f - x[i]) / a[i]);
                } else if (a[i] < 0.0f) {
                    dt_exit = fmin(dt_exit, ((float)u[i] - x[i]) / a[i]);
                }
            }
            float t_exit = t + fmax(dt_exit, 0.0f) - mu;
            if (ball >= r) {
                via_cell = t;
            } else if (rho0 + kappa * t_exit <= r) {
                via_cell = (r - rho0 + t_exit) / (1.0f + kappa);
            } else if (kappa > 0.0f) {
                via_cell = (r - rho0) / kappa;
            } else {
                via_cell = FAR;
            }
        } else {
            float e = box_dist(x, zero, nf);
            via_cell = (r - e - rho0 + t) / (1.0f + kappa);
        }
        // How far the ball stays out of the sampled region altogether.
        float out = box_dist(x, shell_lo, shell_hi) - mu;
        float via_outside = (out - rho0 + t) / (1.0f + kappa);
        float t_new = fmax(via_cell, via_outside);
        if (t_new <= t) {
            break;
        }
        t = t_new;
    }
    uint marched = (uint)fmax(floor(fmin(t, 255.0f) - mu), 0.0f);
    return max(marched, own);
}

// nn-view's map, one work-item per cell (twin of skip_view.wgsl): the cone march over the omni
// map's squared distances, raised to the cone's octant map when `raise` (the cone lies in one
// octant), stored as the map's bytes. The cone is (ax, ay, az) with kappa, mu its margin, all
// rounded by crates/volcast-core/src/skip/gpu_view.rs's `ViewStage`.
__kernel void skip_view(__global const uint* omni, __global const uint* octant, __global uchar* dist, uint cx, uint cy,
                        uint cz, uint total, float ax, float ay, float az, float kappa, float mu, uint raise) {
    uint i = get_global_id(0);
    if (i >= total) {
        return;
    }
    uint n[3] = {cx, cy, cz};
    uint c[3] = {i % cx, (i / cx) % cy, i / (cx * cy)};
    float a[3] = {ax, ay, az};
    uint own = d2_to_u8(omni[i]);
    uint d = 0u;
    if (own > 0u) {
        d = cone_march(omni, n, c, a, kappa, mu, own);
    }
    if (raise != 0u) {
        d = max(d, d2_to_u8(octant[i]));
    }
    dist[i] = (uchar)d;
}
