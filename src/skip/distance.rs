//! Near-neighbour distance maps of the thesis's section 3.1: omnidirectional (k-d tree, exact),
//! directional per octant (the sub-cube sweep, exact over each sub-cube), and per view (a cone
//! march over the omnidirectional map, a safe lower bound).
//!
//! Limits: values are u8 (255 = at least 255) in cell units of index space, so an anisotropic
//! spacing must be handled by the caller's step conversion. The octant maps cost eight k-d tree
//! sweeps; the view map is rebuilt per view and is only as tight as its cone is narrow.
//!
//! Exactness of box distances through a k-d tree of points: the box distance between cells with
//! index offset k is `sqrt(sum max(|k_i| - 1, 0)^2)`, which is the smallest centre distance from
//! `c` to a cell of `v + {-1, 0, 1}^3`. So the nearest point of the 26-dilated visible set is the
//! nearest visible box, and plain nearest-point queries are exact. The dilated points lying
//! between `c` and `v` on every axis achieve it, so clipping the dilation to any box holding both
//! loses nothing. And only the dilated set's boundary (points with a 6-neighbour in the box but
//! not in the set) need be in the tree: from an interior point, the neighbour one step towards
//! the query is in the set and strictly nearer.

use super::Visibility;
use kiddo::{KdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::time::Instant;

/// A per-cell distance map, x fastest like [`Visibility`].
#[derive(Debug, Clone)]
pub struct DistanceMap {
    pub cells: [u32; 3],
    pub dist: Vec<u8>,
    /// Wall time of the build, ms (for [`DistanceMap::octants`]: of all eight together).
    pub build_ms: f64,
}

type Tree = KdTree<f32, 3>;

/// sqrt(3) / 2 plus a hair: the radius of a unit cell about its centre.
const HALF_DIAGONAL: f64 = 0.866_025_403_784_438_7 + 1e-12;

impl DistanceMap {
    #[inline]
    pub fn at(&self, c: [u32; 3]) -> u8 {
        self.dist[lin(self.cells.map(|n| n as usize), c.map(|x| x as usize))]
    }

    /// Omnidirectional map, exact: `floor` of the box distance to the nearest visible cell
    /// (0 for visible cells and their 26 neighbours), clamped to 255; 255 everywhere when no
    /// cell is visible. Tree: boundary points of the dilated visible set (module doc).
    pub fn omni(vis: &Visibility) -> DistanceMap {
        let t0 = Instant::now();
        let n = vis.cells.map(|c| c as usize);
        let dist = if !vis.visible.iter().any(|&v| v) {
            vec![255u8; vis.visible.len()]
        } else {
            omni_dist(&vis.visible, n)
        };
        DistanceMap { cells: vis.cells, dist, build_ms: ms(t0) }
    }

    /// The eight directional maps, indexed as [`super::octant_of`], built as the thesis's
    /// section 3.1 describes: for each octant's target corner, grow a sub-box from that corner
    /// (each axis's extent `ceil(t * n_i / max(n))` at step t, so every cell enters exactly
    /// once), add the newly covered visible cells to a k-d tree, and give every newly covered
    /// cell its distance to the nearest visible cell in the sub-box.
    ///
    /// A cell's octant region (the cells between it and the target corner) lies in the sub-box
    /// it entered with, and the sub-box's answer is exact (module doc), so for every cell
    /// `omni <= value <= exact octant-restricted distance`: safe for every ray of the octant.
    pub fn octants(vis: &Visibility) -> [DistanceMap; 8] {
        let t0 = Instant::now();
        let any = vis.visible.iter().any(|&v| v);
        let maps: Vec<Vec<u8>> = (0..8)
            .into_par_iter()
            .map(|o| if any { octant_dist(vis, o) } else { vec![255u8; vis.visible.len()] })
            .collect();
        let build_ms = ms(t0);
        let mut it = maps.into_iter();
        std::array::from_fn(|_| DistanceMap { cells: vis.cells, dist: it.next().unwrap(), build_ms })
    }

    /// View-dependent map for rays whose directions make an angle of at most `half_angle`
    /// (radians) with `axis` (index space; normalised here). Builds the omni map first;
    /// `build_ms` includes it. See [`DistanceMap::view_from_omni`].
    pub fn view(vis: &Visibility, axis: [f64; 3], half_angle: f64) -> DistanceMap {
        let t0 = Instant::now();
        let omni = DistanceMap::omni(vis);
        let mut m = DistanceMap::view_from_omni(&omni, axis, half_angle);
        m.build_ms = ms(t0);
        m
    }

    /// View-dependent map from an omni map (reuse it across views; `build_ms` excludes it).
    ///
    /// `D(c)` is a safe lower bound of the distance any ray of the cone travels from a point of
    /// box `c` before it touches a visible cell, and at least `omni(c)`. It comes from a cone
    /// march: every ray point at parameter t lies within `sqrt(3)/2 + 2 sin(half_angle / 2) t`
    /// of the axis point `centre(c) + t axis`; around the cell u holding that axis point, every
    /// point nearer than `omni(u)` to box u is free, and outside the grid everything is. The
    /// march advances t as far as that ball stays free, hopping at least a cell per step, up to
    /// 255. It is not the exact minimum box distance over cells a cone ray can reach (which
    /// costs a cone search per cell): it is short of the true first hit by about the cone's
    /// cross-section radius there, and when the cone grazes a surface.
    pub fn view_from_omni(omni: &DistanceMap, axis: [f64; 3], half_angle: f64) -> DistanceMap {
        let t0 = Instant::now();
        let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        assert!(len > 0.0 && len.is_finite(), "view axis {axis:?} must be a non-zero direction");
        assert!(half_angle.is_finite() && half_angle >= 0.0, "half_angle {half_angle} must be >= 0");
        let a = axis.map(|x| x / len);
        // |d - axis| <= 2 sin(angle / 2) for unit d within `angle` of the axis.
        let kappa = 2.0 * (half_angle.min(std::f64::consts::PI) / 2.0).sin();
        let n = omni.cells.map(|c| c as usize);
        let layer = n[0] * n[1];
        let mut dist = vec![0u8; omni.dist.len()];
        dist.par_chunks_mut(layer).enumerate().for_each(|(k, out)| {
            for j in 0..n[1] {
                for i in 0..n[0] {
                    out[i + n[0] * j] = cone_march(&omni.dist, n, [i, j, k], a, kappa);
                }
            }
        });
        DistanceMap { cells: omni.cells, dist, build_ms: ms(t0) }
    }
}

fn ms(t0: Instant) -> f64 {
    t0.elapsed().as_secs_f64() * 1e3
}

#[inline]
fn lin(n: [usize; 3], a: [usize; 3]) -> usize {
    a[0] + n[0] * (a[1] + n[1] * a[2])
}

/// `floor(sqrt(d2))` clamped to 255.
#[inline]
fn d2_to_u8(d2: u64) -> u8 {
    if d2 >= 255 * 255 {
        return 255;
    }
    let mut r = (d2 as f64).sqrt() as u64;
    while r * r > d2 {
        r -= 1;
    }
    while (r + 1) * (r + 1) <= d2 {
        r += 1;
    }
    r as u8
}

#[inline]
fn int_d2(a: [u32; 3], b: [u32; 3]) -> u64 {
    (0..3).map(|i| (a[i] as i64 - b[i] as i64).pow(2) as u64).sum()
}

/// A k-d tree of grid points whose items index their integer coordinates, so distances come out
/// exact whatever f32 does inside the tree.
struct PointTree {
    tree: Tree,
    pts: Vec<[u32; 3]>,
}

impl PointTree {
    fn new() -> Self {
        PointTree { tree: Tree::new(), pts: Vec::new() }
    }

    fn add(&mut self, a: [u32; 3]) {
        self.tree.add(&a.map(|x| x as f32), self.pts.len() as u64);
        self.pts.push(a);
    }

    fn is_empty(&self) -> bool {
        self.pts.is_empty()
    }

    /// Squared distance to, and position of, the point of the set nearest to `q`. `hint` is
    /// any point of the set the tree stands for (inserted or not): a neighbouring query's answer
    /// is within one cell of optimal, and a search bounded by it stays near the answer. An
    /// unbounded nearest-one search from a query far from every point wanders: the split cells
    /// around a surface of points reach far into the empty space, so they all look close.
    fn nearest(&self, q: [u32; 3], hint: Option<[u32; 3]>) -> (u64, [u32; 3]) {
        let qf = q.map(|x| x as f32);
        let item = match hint {
            Some(h) => {
                // Squared distances of grid points below 2^24 are exact in f32; inclusive, so
                // the hint's own distance is found.
                let r2 = int_d2(q, h) as f32;
                let found = self.tree.nearest_n_within::<SquaredEuclidean>(&qf, r2, std::num::NonZero::<usize>::MIN, false);
                match found.first() {
                    Some(nn) => nn.item,
                    None => self.tree.nearest_one::<SquaredEuclidean>(&qf).item,
                }
            }
            None => self.tree.nearest_one::<SquaredEuclidean>(&qf).item,
        };
        let p = self.pts[item as usize];
        (int_d2(q, p), p)
    }
}

/// A cheap bijective scramble, to insert points into the (incrementally built) tree in an order
/// that keeps it balanced; spatially coherent insertion order deepens it.
#[inline]
fn scramble(i: usize) -> u64 {
    let mut x = i as u64 ^ 0x9e37_79b9_7f4a_7c15;
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^ (x >> 31)
}

/// Dilation masks of a visibility grid: bit `S` (S = sx | sy << 1 | sz << 2) of cell u says some
/// visible cell lies in `u + [-1, 1]` on the axes not in S and `u + [-1, 0]` on those in S,
/// within the grid. Bit 0 is the plain 26-dilation; the others give a box's top faces, where the
/// box ends and the cells above must not count.
fn dilation_masks(vis: &[bool], n: [usize; 3]) -> Vec<u8> {
    let m0: Vec<u8> = vis.par_iter().map(|&v| v as u8).collect();
    let m1 = dilation_pass(&m0, n, 0, 1);
    let m2 = dilation_pass(&m1, n, 1, 2);
    dilation_pass(&m2, n, 2, 4)
}

/// One axis of [`dilation_masks`]: `full | clipped << shift`.
fn dilation_pass(src: &[u8], n: [usize; 3], axis: usize, shift: u32) -> Vec<u8> {
    let stride = [1, n[0], n[0] * n[1]][axis];
    let layer = n[0] * n[1];
    let mut out = vec![0u8; src.len()];
    out.par_chunks_mut(layer).enumerate().for_each(|(k, out)| {
        for (r, o) in out.iter_mut().enumerate() {
            let idx = k * layer + r;
            let x = [r % n[0], r / n[0], k][axis];
            let here = src[idx];
            let below = if x > 0 { src[idx - stride] } else { 0 };
            let above = if x + 1 < n[axis] { src[idx + stride] } else { 0 };
            let clipped = below | here;
            *o = (clipped | above) | (clipped << shift);
        }
    });
    out
}

fn omni_dist(visible: &[bool], n: [usize; 3]) -> Vec<u8> {
    let masks = dilation_masks(visible, n);
    let w = |i: usize| masks[i] & 1 != 0;
    let layer = n[0] * n[1];
    let mut pts: Vec<(u64, [u32; 3])> = (0..n[2])
        .into_par_iter()
        .flat_map_iter(|k| {
            let w = &w;
            (0..layer).filter_map(move |r| {
                let a = [r % n[0], r / n[0], k];
                let i = r + k * layer;
                (w(i) && has_outside_neighbour(a, n, i, n, |j, _| w(j)))
                    .then(|| (scramble(i), a.map(|x| x as u32)))
            })
        })
        .collect();
    let mut dist = vec![0u8; visible.len()];
    if pts.is_empty() {
        // Every cell is in the dilated set: all at box distance 0.
        return dist;
    }
    pts.par_sort_unstable_by_key(|p| p.0);
    let mut tree = PointTree::new();
    for &(_, p) in &pts {
        tree.add(p);
    }
    // Row by row, so each query is bounded by its neighbour's answer.
    dist.par_chunks_mut(n[0]).enumerate().for_each(|(row, out)| {
        let (j, k) = ((row % n[1]) as u32, (row / n[1]) as u32);
        let mut hint = None;
        for (i, o) in out.iter_mut().enumerate() {
            let q = [i as u32, j, k];
            if w(row * n[0] + i) {
                hint = Some(q);
            } else {
                let (d2, p) = tree.nearest(q, hint);
                *o = d2_to_u8(d2);
                hint = Some(p);
            }
        }
    });
    dist
}

/// True when a 6-neighbour of `a` inside the box `[0, e)` (e <= n) is not in the set.
#[inline]
fn has_outside_neighbour(
    a: [usize; 3],
    e: [usize; 3],
    i: usize,
    n: [usize; 3],
    in_set: impl Fn(usize, [usize; 3]) -> bool,
) -> bool {
    let stride = [1, n[0], n[0] * n[1]];
    for ax in 0..3 {
        if a[ax] > 0 {
            let mut b = a;
            b[ax] -= 1;
            if !in_set(i - stride[ax], b) {
                return true;
            }
        }
        if a[ax] + 1 < e[ax] {
            let mut b = a;
            b[ax] += 1;
            if !in_set(i + stride[ax], b) {
                return true;
            }
        }
    }
    false
}

/// Calls `f` for every cell of the box `[lo, hi)`.
#[inline]
fn for_box(lo: [usize; 3], hi: [usize; 3], mut f: impl FnMut([usize; 3])) {
    for z in lo[2]..hi[2] {
        for y in lo[1]..hi[1] {
            for x in lo[0]..hi[0] {
                f([x, y, z]);
            }
        }
    }
}

/// One octant's map, in global cell order. Works in local coordinates where the octant's target
/// corner is the origin (`a_i = c_i` on axes the rays descend, `n_i - 1 - c_i` on the others), so
/// a cell's octant region is `[0, a]` and the sub-box is `[0, e)`.
fn octant_dist(vis: &Visibility, o: usize) -> Vec<u8> {
    let n = vis.cells.map(|c| c as usize);
    let layer = n[0] * n[1];
    let total = vis.visible.len();
    let flip = |a: [usize; 3]| -> [usize; 3] {
        std::array::from_fn(|i| if o >> i & 1 == 1 { a[i] } else { n[i] - 1 - a[i] })
    };
    let mut local_vis = vec![false; total];
    local_vis.par_chunks_mut(layer).enumerate().for_each(|(k, out)| {
        for (r, v) in out.iter_mut().enumerate() {
            *v = vis.visible[lin(n, flip([r % n[0], r / n[0], k]))];
        }
    });
    let masks = dilation_masks(&local_vis, n);
    drop(local_vis);
    // Membership in the sub-box's clipped dilation: cells on the box's top face on an axis must
    // not count visible cells beyond it.
    let in_w = |i: usize, a: [usize; 3], e: [usize; 3]| -> bool {
        let s = (a[0] + 1 == e[0]) as u32 | ((a[1] + 1 == e[1]) as u32) << 1 | ((a[2] + 1 == e[2]) as u32) << 2;
        masks[i] >> s & 1 != 0
    };
    let mut inserted = vec![false; total];
    let mut local = vec![255u8; total];
    let mut tree = PointTree::new();
    let steps = *n.iter().max().unwrap();
    let mut ep = [0usize; 3];
    let mut shell: Vec<(usize, [usize; 3])> = Vec::new();
    let mut batch: Vec<(u64, [u32; 3])> = Vec::new();
    for t in 1..=steps {
        let e: [usize; 3] = std::array::from_fn(|i| (t * n[i]).div_ceil(steps));
        shell.clear();
        let mut push = |a: [usize; 3]| shell.push((lin(n, a), a));
        for_box([ep[0], 0, 0], e, &mut push);
        for_box([0, ep[1], 0], [ep[0], e[1], e[2]], &mut push);
        for_box([0, 0, ep[2]], [ep[0], ep[1], e[2]], &mut push);
        // Points that may have joined the dilated set's boundary: the new cells, and the old
        // box's top faces on grown axes (their neighbours above are new, and they are no longer
        // clipped). Deeper old cells keep their status.
        batch.clear();
        let mut consider = |i: usize, a: [usize; 3], inserted: &mut Vec<bool>| {
            if !inserted[i] && in_w(i, a, e) && has_outside_neighbour(a, e, i, n, |j, b| in_w(j, b, e)) {
                inserted[i] = true;
                batch.push((scramble(i), a.map(|x| x as u32)));
            }
        };
        for &(i, a) in &shell {
            consider(i, a, &mut inserted);
        }
        for ax in 0..3 {
            if e[ax] > ep[ax] && ep[ax] > 0 {
                let mut lo = [0; 3];
                let mut hi = ep;
                lo[ax] = ep[ax] - 1;
                hi[ax] = ep[ax];
                for_box(lo, hi, |a| consider(lin(n, a), a, &mut inserted));
            }
        }
        batch.sort_unstable_by_key(|p| p.0);
        for &(_, p) in &batch {
            tree.add(p);
        }
        // In runs along the shell's rows, each query bounded by the previous one's answer (or
        // by the previous cell itself when that is in the dilated set).
        let run = |cells: &[(usize, [usize; 3])], out: &mut [u8]| {
            let mut hint = None;
            for (&(i, a), o) in cells.iter().zip(out.iter_mut()) {
                let q = a.map(|x| x as u32);
                if in_w(i, a, e) {
                    *o = 0;
                    hint = Some(q);
                } else if tree.is_empty() {
                    *o = 255;
                } else {
                    let (d2, p) = tree.nearest(q, hint);
                    *o = d2_to_u8(d2);
                    hint = Some(p);
                }
            }
        };
        let mut d = vec![0u8; shell.len()];
        const RUN: usize = 1024;
        if shell.len() > RUN {
            d.par_chunks_mut(RUN).zip(shell.par_chunks(RUN)).for_each(|(o, c)| run(c, o));
        } else {
            run(&shell, &mut d);
        }
        for (&(i, _), d) in shell.iter().zip(d) {
            local[i] = d;
        }
        ep = e;
    }
    let mut out = vec![0u8; total];
    out.par_chunks_mut(layer).enumerate().for_each(|(k, out)| {
        for (r, d) in out.iter_mut().enumerate() {
            *d = local[lin(n, flip([r % n[0], r / n[0], k]))];
        }
    });
    out
}

/// The cone march of [`DistanceMap::view_from_omni`] for cell c.
fn cone_march(omni: &[u8], n: [usize; 3], c: [usize; 3], a: [f64; 3], kappa: f64) -> u8 {
    let own = omni[lin(n, c)];
    if own == 0 {
        return 0;
    }
    // Keeps every inequality strict: a point at exactly omni(u) from box u may be visible.
    const EPS: f64 = 1e-9;
    let m = [c[0] as f64 + 0.5, c[1] as f64 + 0.5, c[2] as f64 + 0.5];
    let nf = n.map(|x| x as f64);
    let mut t = 0.0f64;
    // Each step hops at least to the next cell, so this bound only guards against float stalls.
    for _ in 0..4096 {
        if t >= 255.0 {
            break;
        }
        let x = [m[0] + t * a[0], m[1] + t * a[1], m[2] + t * a[2]];
        let inside = (0..3).all(|i| x[i] >= 0.0 && x[i] <= nf[i]);
        let t_new = if inside {
            // The cell the axis point is entering (ties go the way the axis runs).
            let u: [usize; 3] = std::array::from_fn(|i| {
                let f = if a[i] >= 0.0 { x[i].floor() } else { x[i].ceil() - 1.0 };
                (f.max(0.0) as usize).min(n[i] - 1)
            });
            let r = omni[lin(n, u)] as f64 - EPS;
            if HALF_DIAGONAL + kappa * t >= r {
                break;
            }
            let mut dt_exit = f64::INFINITY;
            for i in 0..3 {
                let d = if a[i] > 0.0 {
                    (u[i] as f64 + 1.0 - x[i]) / a[i]
                } else if a[i] < 0.0 {
                    (u[i] as f64 - x[i]) / a[i]
                } else {
                    f64::INFINITY
                };
                dt_exit = dt_exit.min(d);
            }
            let t_exit = t + dt_exit.max(0.0);
            // Inside u the ball only grows by kappa per unit t; past its exit the axis point also
            // leaves u at unit speed.
            if HALF_DIAGONAL + kappa * t_exit <= r {
                (r - HALF_DIAGONAL + t_exit) / (1.0 + kappa)
            } else {
                t = (r - HALF_DIAGONAL) / kappa;
                break;
            }
        } else {
            // Outside the grid: free up to the grid box, and the axis point moves at unit speed.
            let mut d2 = 0.0;
            for i in 0..3 {
                let d = if x[i] < 0.0 { -x[i] } else if x[i] > nf[i] { x[i] - nf[i] } else { 0.0 };
                d2 += d * d;
            }
            (d2.sqrt() - EPS - HALF_DIAGONAL + t) / (1.0 + kappa)
        };
        if t_new <= t + 1e-12 {
            break;
        }
        t = t_new;
    }
    let marched = (t.min(255.0) - EPS).floor().max(0.0) as u8;
    marched.max(own)
}

