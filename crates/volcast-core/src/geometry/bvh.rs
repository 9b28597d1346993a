//! A bounding-volume hierarchy over triangles and the watertight ray/triangle test (f64) that
//! every layer and clip boundary comes from.
//!
//! The test is Woop, Benthin and Wald's (JCGT 2013): the ray is sheared onto the +z axis and
//! each triangle's three edge functions are evaluated at the ray in 2-D. Each vertex is sheared
//! the same way in every triangle, and an edge function's sign is exact for those sheared
//! coordinates (the float value when it is clear of its rounding bound, else an exact
//! expansion), so the triangles around an edge or a vertex agree: no ray slips between them
//! and none is counted twice. A value of exactly zero (the ray through an edge or a vertex) is
//! decided as if the ray were moved by an infinitesimal step along the sheared frame's +x axis
//! (then +y): the edge belongs to the triangle whose inside that step enters.
//! Hence a ray through an interior edge or vertex of a surface hits it once, a ray along a
//! silhouette edge hits both sides or neither (an even count, so inside/outside parity of a
//! closed mesh is right), and a ray in a triangle's plane misses it. Docs: docs/GEOMETRY.md.
//!
//! The hierarchy splits at the median centroid of the longest axis, four triangles a leaf;
//! node boxes are padded by a relative 1e-9 so that rounding in the slab test never culls a
//! box holding a hit.

use glam::DVec3;

/// Triangles per leaf at most.
const LEAF_SIZE: usize = 4;
/// Relative padding of node boxes (the slab test's rounding is ~1e-16 relative).
const BOX_PAD: f64 = 1e-9;

/// One ray/triangle intersection: the ray parameter and the triangle's index as given to
/// `Bvh::new`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub t: f64,
    pub tri: u32,
}

/// A ray prepared for the watertight test: origin, the axis permutation and the shear.
#[derive(Debug, Clone, Copy)]
pub struct Ray {
    pub o: DVec3,
    pub d: DVec3,
    k: [usize; 3],
    shear: DVec3,
}

impl Ray {
    /// `d` need not be unit length; `t` is then in units of `|d|`. `d` must be non-zero.
    pub fn new(o: DVec3, d: DVec3) -> Ray {
        let a = d.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let kx = (kz + 1) % 3;
        let ky = (kx + 1) % 3;
        let shear = DVec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
        Ray { o, d, k: [kx, ky, kz], shear }
    }

    /// The parameter `t` at which the ray meets triangle `(a, b, c)`, or None (rules above).
    pub fn intersect(&self, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
        let [kx, ky, kz] = self.k;
        let (sx, sy, sz) = (self.shear.x, self.shear.y, self.shear.z);
        let (a, b, c) = (a - self.o, b - self.o, c - self.o);
        let (ax, ay) = (a[kx] - sx * a[kz], a[ky] - sy * a[kz]);
        let (bx, by) = (b[kx] - sx * b[kz], b[ky] - sy * b[kz]);
        let (cx, cy) = (c[kx] - sx * c[kz], c[ky] - sy * c[kz]);
        // Edge functions at the ray: U for edge b->c, V for c->a, W for a->b, each
        // `q.x * p.y - q.y * p.x` for edge p->q, so a shared edge gives exactly -value.
        let mut u = edge(cx, by, cy, bx);
        let mut v = edge(ax, cy, ay, cx);
        let mut w = edge(bx, ay, by, ax);
        let mut det = u + v + w;
        if det == 0.0 || !det.is_finite() {
            // Edge-on (the ray lies in the triangle's plane) or degenerate.
            return None;
        }
        // Orient every triangle so that its inside is where the edge functions are positive.
        let sign = if det < 0.0 { -1.0 } else { 1.0 };
        if det < 0.0 {
            (u, v, w, det) = (-u, -v, -w, -det);
        }
        // The gradient of an edge function with respect to the ray's position in the sheared
        // plane; on a zero, the edge is the triangle's iff the step (1, eps) goes inside.
        let owns = |gx: f64, gy: f64| {
            let (gx, gy) = (sign * gx, sign * gy);
            gx > 0.0 || (gx == 0.0 && gy > 0.0)
        };
        let inside = |e: f64, gx: f64, gy: f64| e > 0.0 || (e == 0.0 && owns(gx, gy));
        if !(inside(u, cy - by, bx - cx) && inside(v, ay - cy, cx - ax) && inside(w, by - ay, ax - bx)) {
            return None;
        }
        let t_scaled = u * (sz * a[kz]) + v * (sz * b[kz]) + w * (sz * c[kz]);
        let t = t_scaled / det;
        t.is_finite().then_some(t)
    }

    /// Entry and exit parameters of the ray in a box, or None. Zero direction components are
    /// slab containment tests (no 0 * inf).
    fn slab(&self, lo: &[f64; 3], hi: &[f64; 3], inv: &[f64; 3]) -> Option<(f64, f64)> {
        let mut t0 = f64::NEG_INFINITY;
        let mut t1 = f64::INFINITY;
        for a in 0..3 {
            if self.d[a] == 0.0 {
                if self.o[a] < lo[a] || self.o[a] > hi[a] {
                    return None;
                }
            } else {
                let ta = (lo[a] - self.o[a]) * inv[a];
                let tb = (hi[a] - self.o[a]) * inv[a];
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// `a * b - c * d` with its sign exact. Swapping the pairs (the same edge walked the other
/// way) negates the result exactly on both paths.
fn edge(a: f64, b: f64, c: f64, d: f64) -> f64 {
    let (p, q) = (a * b, c * d);
    let e = p - q;
    // Two products and a difference err by at most ~EPSILON (|p| + |q|); 4x is a safe margin.
    if e.abs() > 4.0 * f64::EPSILON * (p.abs() + q.abs()) || !e.is_finite() {
        return e;
    }
    // Exactly: p + ep - q - eq with ep, eq the products' rounding errors (FMA is exact), summed
    // into a non-overlapping expansion whose largest non-zero component carries the sign.
    let (ep, eq) = (a.mul_add(b, -p), c.mul_add(d, -q));
    let mut parts = [0.0f64; 4];
    let mut n = 0;
    for x in [p, -q, ep, -eq] {
        // Grow-Expansion (Shewchuk 1997): add x to the expansion parts[..n].
        let mut acc = x;
        let mut m = 0;
        for i in 0..n {
            let (s, err) = two_sum(acc, parts[i]);
            if err != 0.0 {
                parts[m] = err;
                m += 1;
            }
            acc = s;
        }
        parts[m] = acc;
        n = m + 1;
    }
    match parts[..n].iter().rev().find(|&&x| x != 0.0) {
        // The sign is exact; the magnitude only weights t, where this term is negligible.
        Some(&x) => x,
        None => 0.0,
    }
}

/// `a + b = s + err` exactly (Knuth).
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bv = s - a;
    let av = s - bv;
    (s, (a - av) + (b - bv))
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// Leaf: first triangle in `order`. Inner: index of the first child (the second follows).
    start: u32,
    /// Triangles in a leaf; 0 for an inner node.
    count: u32,
    /// Inner: the split axis (children ordered by it).
    axis: u8,
}

/// The hierarchy over a fixed set of triangles.
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    /// Triangles in leaf order, and their original indices.
    tris: Vec<[DVec3; 3]>,
    ids: Vec<u32>,
}

impl Bvh {
    pub fn new(tris: &[[DVec3; 3]]) -> Bvh {
        let mut order: Vec<u32> = (0..tris.len() as u32).collect();
        let centroids: Vec<DVec3> = tris.iter().map(|t| (t[0] + t[1] + t[2]) / 3.0).collect();
        let mut nodes = Vec::with_capacity(2 * tris.len() / LEAF_SIZE + 1);
        if !tris.is_empty() {
            nodes.push(Node { lo: [0.0; 3], hi: [0.0; 3], start: 0, count: 0, axis: 0 });
            build(&mut nodes, 0, &mut order, 0, tris, &centroids);
        }
        Bvh { tris: order.iter().map(|&i| tris[i as usize]).collect(), ids: order, nodes }
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Calls `f` for every hit with `t_min < t <= t_max`, nearer subtrees first; `f` returns
    /// the new `t_max` (subtrees entered beyond it are skipped, and so are hits beyond it).
    pub fn for_each_hit(&self, ray: &Ray, t_min: f64, mut t_max: f64, mut f: impl FnMut(Hit) -> f64) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = [1.0 / ray.d.x, 1.0 / ray.d.y, 1.0 / ray.d.z];
        // Median splits halve the triangles at every level, so the tree is at most 33 deep
        // for u32 indices and one pending sibling per level fits.
        let mut stack = [0u32; 64];
        let mut sp = 0;
        let mut node = 0u32;
        loop {
            let n = &self.nodes[node as usize];
            let visit = ray.slab(&n.lo, &n.hi, &inv).is_some_and(|(t0, t1)| t1 > t_min && t0 <= t_max);
            if visit {
                if n.count == 0 {
                    // Nearer child first: along the split axis, the first child holds the
                    // smaller centroids.
                    let (near, far) = if ray.d[n.axis as usize] < 0.0 { (n.start + 1, n.start) } else { (n.start, n.start + 1) };
                    stack[sp] = far;
                    sp += 1;
                    node = near;
                    continue;
                } else {
                    for i in n.start..n.start + n.count {
                        let [a, b, c] = self.tris[i as usize];
                        if let Some(t) = ray.intersect(a, b, c) {
                            if t > t_min && t <= t_max {
                                t_max = f(Hit { t, tri: self.ids[i as usize] });
                            }
                        }
                    }
                }
            }
            if sp == 0 {
                return;
            }
            sp -= 1;
            node = stack[sp];
        }
    }

    /// Every hit with `t > t_min`, sorted by `(t, triangle)`.
    pub fn all_hits(&self, ray: &Ray, t_min: f64, out: &mut Vec<Hit>) {
        out.clear();
        self.for_each_hit(ray, t_min, f64::INFINITY, |h| {
            out.push(h);
            f64::INFINITY
        });
        sort_hits(out);
    }
}

impl Bvh {
    /// Appends this hierarchy to flat f32 arrays for a GPU (the OpenCL peel, opencl/peel.cl)
    /// and returns its root's index in `nodes`, or None when it holds no triangle.
    ///
    /// Per node two `[f32; 4]`: `lo.xyz` with `w` = the bits of `start` (absolute: a child
    /// index in `nodes`, or a leaf's first triangle in `tris`), `hi.xyz` with `w` = the bits of
    /// `count | axis << 8`. Per triangle three `[f32; 4]`, its corners with `w` of the first =
    /// the bits of its index as given to `Bvh::new`, `w` of the second = the bits of
    /// `flag(index)`. Corners round to f32 once, so triangles sharing a vertex share its f32
    /// value and the f32 test stays watertight. Boxes are rounded outward and padded by a
    /// relative `F32_BOX_PAD`, far above the f32 slab test's rounding (~1e-7 relative).
    pub fn flatten_into(&self, nodes: &mut Vec<[f32; 4]>, tris: &mut Vec<[f32; 4]>, flag: &dyn Fn(u32) -> u32) -> Option<u32> {
        if self.nodes.is_empty() {
            return None;
        }
        let (node0, tri0) = ((nodes.len() / 2) as u32, (tris.len() / 3) as u32);
        for n in &self.nodes {
            let ext = (0..3).map(|a| (n.hi[a] - n.lo[a]).max(n.lo[a].abs()).max(n.hi[a].abs())).fold(0.0, f64::max);
            let pad = ext * F32_BOX_PAD + 1e-30;
            let lo = n.lo.map(|v| ((v - pad) as f32).next_down());
            let hi = n.hi.map(|v| ((v + pad) as f32).next_up());
            let start = if n.count == 0 { n.start + node0 } else { n.start + tri0 };
            let meta = n.count | (n.axis as u32) << 8;
            nodes.push([lo[0], lo[1], lo[2], f32::from_bits(start)]);
            nodes.push([hi[0], hi[1], hi[2], f32::from_bits(meta)]);
        }
        for (t, &id) in self.tris.iter().zip(&self.ids) {
            let v = |k: usize, w: f32| [t[k].x as f32, t[k].y as f32, t[k].z as f32, w];
            tris.push(v(0, f32::from_bits(id)));
            tris.push(v(1, f32::from_bits(flag(id))));
            tris.push(v(2, 0.0));
        }
        Some(node0)
    }
}

/// Relative padding of the f32 node boxes `flatten_into` writes.
const F32_BOX_PAD: f64 = 1e-5;

/// Sorts by depth, then triangle index, so coincident hits come in a fixed order.
pub fn sort_hits(h: &mut [Hit]) {
    h.sort_unstable_by(|a, b| a.t.total_cmp(&b.t).then(a.tri.cmp(&b.tri)));
}

fn build(nodes: &mut Vec<Node>, ni: usize, order: &mut [u32], offset: usize, tris: &[[DVec3; 3]], cen: &[DVec3]) {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    let (mut clo, mut chi) = (lo, hi);
    for &i in order.iter() {
        for v in tris[i as usize] {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        clo = clo.min(cen[i as usize]);
        chi = chi.max(cen[i as usize]);
    }
    let pad = (hi - lo).max(lo.abs().max(hi.abs())) * BOX_PAD + DVec3::splat(1e-300);
    nodes[ni].lo = (lo - pad).to_array();
    nodes[ni].hi = (hi + pad).to_array();
    let ext = chi - clo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    if order.len() <= LEAF_SIZE || ext[axis] == 0.0 {
        nodes[ni].start = offset as u32;
        nodes[ni].count = order.len() as u32;
        return;
    }
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| cen[a as usize][axis].total_cmp(&cen[b as usize][axis]));
    let first = nodes.len();
    nodes[ni].start = first as u32;
    nodes[ni].count = 0;
    nodes[ni].axis = axis as u8;
    let blank = Node { lo: [0.0; 3], hi: [0.0; 3], start: 0, count: 0, axis: 0 };
    nodes.push(blank);
    nodes.push(blank);
    let (left, right) = order.split_at_mut(mid);
    build(nodes, first, left, offset, tris, cen);
    build(nodes, first + 1, right, offset + mid, tris, cen);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Vec<[DVec3; 3]> {
        // An n x n grid of unit squares in z = 0, each cut along alternating diagonals.
        let mut t = Vec::new();
        for j in 0..n {
            for i in 0..n {
                let p = |x: usize, y: usize| DVec3::new(x as f64, y as f64, 0.0);
                let (a, b, c, d) = (p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1));
                if (i + j) % 2 == 0 {
                    t.push([a, b, c]);
                    t.push([a, c, d]);
                } else {
                    t.push([a, b, d]);
                    t.push([b, c, d]);
                }
            }
        }
        t
    }

    #[test]
    fn rays_through_shared_edges_and_vertices_hit_a_flat_grid_once() {
        let tris = grid(4);
        let bvh = Bvh::new(&tris);
        let mut hits = Vec::new();
        // Every point on a quarter-unit lattice: vertices, edge points, diagonals, interiors.
        for j in 0..=16 {
            for i in 0..=16 {
                let (x, y) = (0.25 * i as f64, 0.25 * j as f64);
                for d in [DVec3::new(0.0, 0.0, -1.0), DVec3::new(0.0, 0.0, 1.0)] {
                    let o = DVec3::new(x, y, -2.0 * d.z);
                    bvh.all_hits(&Ray::new(o, d), 0.0, &mut hits);
                    let on_border = i == 0 || j == 0 || i == 16 || j == 16;
                    if !on_border {
                        assert_eq!(hits.len(), 1, "ray at ({x}, {y}) dir {d:?}: {hits:?}");
                        assert_eq!(hits[0].t, 2.0);
                    }
                }
            }
        }
    }

    #[test]
    fn edge_sign_is_exact_where_the_products_round_equal() {
        // (1 + 2^-30)(1 - 2^-30) = 1 - 2^-60 rounds to 1: the float difference with 1 * 1 is 0.
        let (a, b) = (1.0 + 2f64.powi(-30), 1.0 - 2f64.powi(-30));
        assert_eq!(a * b - 1.0, 0.0);
        assert!(edge(a, b, 1.0, 1.0) < 0.0);
        assert!(edge(1.0, 1.0, b, a) > 0.0, "the same edge walked back");
        assert_eq!(edge(0.5, 0.25, 0.25, 0.5), 0.0);
        assert_eq!(edge(3.0, 2.0, 1.0, 1.0), 5.0, "clear values pass through");
    }

    #[test]
    fn ray_in_the_plane_of_a_triangle_misses_it() {
        let r = Ray::new(DVec3::new(-1.0, 0.25, 0.0), DVec3::X);
        assert_eq!(r.intersect(DVec3::ZERO, DVec3::X, DVec3::Y), None);
    }

    #[test]
    fn bvh_finds_what_brute_force_finds() {
        let tris = grid(9);
        let bvh = Bvh::new(&tris);
        let mut hits = Vec::new();
        for k in 0..200 {
            let f = k as f64;
            let o = DVec3::new((f * 0.37) % 9.0, (f * 0.73) % 9.0, 3.0);
            let d = DVec3::new((f * 0.11).sin() * 0.3, (f * 0.07).cos() * 0.3, -1.0);
            let r = Ray::new(o, d);
            bvh.all_hits(&r, 0.0, &mut hits);
            let mut brute: Vec<Hit> = tris
                .iter()
                .enumerate()
                .filter_map(|(i, t)| r.intersect(t[0], t[1], t[2]).filter(|&t| t > 0.0).map(|t| Hit { t, tri: i as u32 }))
                .collect();
            sort_hits(&mut brute);
            assert_eq!(hits, brute, "ray {k}");
        }
    }
}
