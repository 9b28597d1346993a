//! skip_edt.wgsl: one separable pass of the exact squared box-distance transform of
//! crates/volcast-core/src/skip/transform.rs, one invocation per line of cells along `pass_info.x`: the min filter
//! over {v - 1, v, v + 1} (one-sided: {v - 1, v} in the line's own order), then the lower
//! envelope of the parabolas `(c - u)^2 + g[u]` (Felzenszwalb and Huttenlocher). The octant
//! maps run a line backwards where the CPU flips the axis into the octant's local coordinates.
//!
//! Integers only: an intersection is kept as the ceiling of its exact rational value, the
//! first integer cell where the later parabola is no worse, which is all that integer queries
//! can tell apart; values saturate at CAP (255^2), where the CPU's maps store 255 anyway, so
//! every key fits an i32. The minimum at each cell is unique whatever the envelope's ties, so
//! the result is the CPU's value for value.

// Longest line a pass can hold (the stack lives in private memory).
const MAX_LINE: u32 = 1024u;

// Stack of the envelope: parabola vertex u (bits 0..10) and the first cell it wins (bits 11..).
var<private> stack: array<u32, 1024>;

var<private> line_base: u32;
var<private> line_stride: u32;
var<private> line_n: u32;
var<private> line_back: bool;
var<private> one_sided: bool;

// Index of the line's t-th cell (in the line's own order).
fn at(t: u32) -> u32 {
    let g = select(t, line_n - 1u - t, line_back);
    return line_base + g * line_stride;
}

// The min filter: the reach of a box distance of one cell.
fn g_of(u: u32) -> u32 {
    var m = src[at(u)];
    if u > 0u {
        m = min(m, src[at(u - 1u)]);
    }
    if !one_sided && u + 1u < line_n {
        m = min(m, src[at(u + 1u)]);
    }
    return m;
}

fn key(u: u32, g: u32) -> i32 {
    return i32(g + u * u);
}

// ceil(num / den) for den > 0 (WGSL's `/` truncates towards zero).
fn ceil_div(num: i32, den: i32) -> i32 {
    if num > 0 {
        return (num + den - 1) / den;
    }
    return num / den;
}

fn vertex(e: u32) -> u32 {
    return e & 0x7ffu;
}

fn start(e: u32) -> i32 {
    return i32(e >> 11u);
}

// Pushes parabola q onto the envelope of `len` entries; returns the new length.
fn push(q: u32, len_in: u32) -> u32 {
    var len = len_in;
    let kq = key(q, g_of(q));
    loop {
        if len == 0u {
            stack[0] = q;
            return 1u;
        }
        let top = stack[len - 1u];
        let p = vertex(top);
        let s = ceil_div(kq - key(p, g_of(p)), 2 * (i32(q) - i32(p)));
        let z = clamp(s, 0, i32(line_n));
        if z <= start(top) {
            len -= 1u;
        } else {
            stack[len] = q | (u32(z) << 11u);
            return len + 1u;
        }
    }
    return len;
}

fn value(c: u32, e: u32) -> u32 {
    let u = vertex(e);
    let d = max(c, u) - min(c, u);
    return min(d * d + g_of(u), CAP);
}

@compute @workgroup_size(16, 16)
fn skip_edt(@builtin(global_invocation_id) id: vec3<u32>) {
    let n = bp.cells.xyz;
    let axis = bp.pass_info.x;
    // The line's two other coordinates, in increasing axis order.
    var base: u32;
    switch axis {
        case 0u: {
            if id.x >= n.y || id.y >= n.z {
                return;
            }
            base = n.x * (id.x + n.y * id.y);
            line_stride = 1u;
        }
        case 1u: {
            if id.x >= n.x || id.y >= n.z {
                return;
            }
            base = id.x + n.x * n.y * id.y;
            line_stride = n.x;
        }
        default: {
            if id.x >= n.x || id.y >= n.y {
                return;
            }
            base = id.x + n.x * id.y;
            line_stride = n.x * n.y;
        }
    }
    line_base = base;
    line_n = n[axis];
    line_back = bp.pass_info.y != 0u;
    one_sided = bp.pass_info.z != 0u;
    if !one_sided {
        var len = 0u;
        for (var q = 0u; q < line_n; q++) {
            len = push(q, len);
        }
        var k = 0u;
        for (var c = 0u; c < line_n; c++) {
            while k + 1u < len && start(stack[k + 1u]) <= i32(c) {
                k++;
            }
            dst[at(c)] = value(c, stack[k]);
        }
    } else {
        // Queried as built: every parabola on the envelope then has u <= c.
        var len = 0u;
        var k = 0u;
        for (var c = 0u; c < line_n; c++) {
            len = push(c, len);
            k = min(k, len - 1u);
            while k > 0u && start(stack[k]) > i32(c) {
                k--;
            }
            while k + 1u < len && start(stack[k + 1u]) <= i32(c) {
                k++;
            }
            dst[at(c)] = value(c, stack[k]);
        }
    }
}
