//! Near-neighbour distance maps of the thesis's section 3.1: omnidirectional, directional per
//! octant, and per view, all in cell units of index space, conservative for skipping.
//!
//! Limits: values are u8 (255 = at least 255) in cell units of index space, so an anisotropic
//! spacing must be handled by the caller's step conversion. The thesis's k-d tree methods
//! ([`DistanceMap::omni_kd`], [`DistanceMap::octants`]) are kept as it describes them, and are
//! slow where visible cells are far: a nearest-point search over a surface of points from a
//! query d cells away visits every tree leaf within about d of it sideways (the split cells
//! reach into the empty space), so its cost grows like d^2. [`DistanceMap::omni`] and
//! [`DistanceMap::octants_exact`] compute the same or tighter values with separable exact
//! distance transforms in time linear in the cells. The view map is a cone march, rebuilt per
//! view, and only as tight as its cone is narrow.
//!
//! Box distances from point distances: the box distance between cells with index offset k is
//! `sqrt(sum max(|k_i| - 1, 0)^2)`, which is the smallest centre distance from `c` to a cell of
//! `v + {-1, 0, 1}^3`. So the nearest point of the 26-dilated visible set is the nearest visible
//! box, and nearest-point searches are exact. The dilated points lying between `c` and `v` on
//! every axis achieve it, so clipping the dilation to any box holding both loses nothing. And
//! only the dilated set's boundary (points with a 6-neighbour in the box but not in the set)
//! need be in a k-d tree: from an interior point, the neighbour one step towards the query is in
//! the set and strictly nearer. The same decomposition per axis (`max(|k| - 1, 0)^2` is the
//! least of `(k - d)^2` over `d` in {-1, 0, 1}) turns the separable transforms into a 1-D min
//! filter followed by the usual lower envelope of parabolas.
//!
//! Which points count as reached: the omni map and the cone march keep mod.rs's wording (no point
//! of a visible cell's closed box). The octant maps, as the thesis defines them (visible cells on
//! the octant's side of c, c's own layers included), keep it for every point that can have
//! non-zero opacity, i.e. one in no invisible cell's closed box: a ray of an octant with a zero
//! component can run along the face c shares with a visible cell behind it, but a sample on
//! that face is a mix of the face's voxels, inside c's own range. Values are exact floors with
//! no margin: a sampler that snaps positions (fixed-point texture coordinates) should skip a
//! hair less than `D`.

use super::transform::{squared_transform, INF};
use super::Visibility;
use kiddo::{KdTree, SquaredEuclidean};
use rayon::prelude::*;
use std::time::Instant;

/// A per-cell distance map, x fastest like [`Visibility`].
#[derive(Debug, Clone)]
pub struct DistanceMap {
    pub cells: [u32; 3],
    pub dist: Vec<u8>,
    /// Wall time of the build, ms (for the octant maps: of all eight together).
    pub build_ms: f64,
}

type Tree = KdTree<f32, 3>;

impl DistanceMap {
    #[inline]
    pub fn at(&self, c: [u32; 3]) -> u8 {
        self.dist[lin(self.cells.map(|n| n as usize), c.map(|x| x as usize))]
    }

    /// Omnidirectional map, exact: `floor` of the box distance to the nearest visible cell
    /// (0 for visible cells and their 26 neighbours), clamped to 255; 255 everywhere when no
    /// cell is visible. A separable exact distance transform (module doc).
    pub fn omni(vis: &Visibility) -> DistanceMap {
        let t0 = Instant::now();
        let n = vis.cells.map(|c| c as usize);
        let d2 = squared_transform(&vis.visible, n, false);
        let dist = d2.par_iter().map(|&d| sq_to_u8(d)).collect();
        DistanceMap { cells: vis.cells, dist, build_ms: ms(t0) }
    }

    /// The same values as [`DistanceMap::omni`], computed as the thesis does: nearest-neighbour
    /// queries in a (kiddo) k-d tree, here of the dilated visible set's boundary points, which
    /// makes them exact (module doc). Slow where visible cells are far away.
    pub fn omni_kd(vis: &Visibility) -> DistanceMap {
        let t0 = Instant::now();
        let n = vis.cells.map(|c| c as usize);
        let dist = if !vis.visible.iter().any(|&v| v) { vec![255u8; vis.visible.len()] } else { omni_kd_dist(&vis.visible, n) };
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
    /// `omni <= value <= exact octant-restricted distance` ([`DistanceMap::octants_exact`]):
    /// safe for every ray of the octant. Where those two bounds agree the query is skipped.
    /// Slow where visible cells are far away (module doc); prefer `octants_exact`.
    pub fn octants(vis: &Visibility) -> [DistanceMap; 8] {
        let t0 = Instant::now();
        let any = vis.visible.iter().any(|&v| v);
        let omni = DistanceMap::omni(vis);
        let maps: Vec<Vec<u8>> = (0..8)
            .into_par_iter()
            .map(|o| if any { octant_sweep(vis, o, &omni.dist) } else { vec![255u8; vis.visible.len()] })
            .collect();
        eight(vis.cells, maps, ms(t0))
    }

    /// The eight directional maps at their tightest safe value: `floor` of the exact
    /// octant-restricted box distance, the least over visible cells v with
    /// `(v_i - c_i) * s_i >= 0` on every axis (`s_i = -1` where the octant's bit is set), clamped
    /// to 255. At least [`DistanceMap::octants`]' values everywhere. One-sided separable
    /// transforms, linear in the cells.
    pub fn octants_exact(vis: &Visibility) -> [DistanceMap; 8] {
        let t0 = Instant::now();
        let maps: Vec<Vec<u8>> = (0..8).into_par_iter().map(|o| octant_exact_dist(vis, o)).collect();
        eight(vis.cells, maps, ms(t0))
    }

    /// One map of [`DistanceMap::octants_exact`].
    pub fn octant_exact(vis: &Visibility, octant: usize) -> DistanceMap {
        assert!(octant < 8, "octant {octant} is not in 0..8");
        let t0 = Instant::now();
        let dist = octant_exact_dist(vis, octant);
        DistanceMap { cells: vis.cells, dist, build_ms: ms(t0) }
    }

    /// View-dependent map for rays whose directions make an angle of at most `half_angle`
    /// (radians) with `axis` (index space; normalised here): [`DistanceMap::view_from`] with
    /// the omni map and, when the cone lies in one octant, that octant's exact map, both built
    /// here; `build_ms` includes them.
    pub fn view(vis: &Visibility, axis: [f64; 3], half_angle: f64) -> DistanceMap {
        let t0 = Instant::now();
        let omni = DistanceMap::omni(vis);
        let mut m = match cone_octant(axis, half_angle) {
            Some(o) => {
                let oct = DistanceMap::octant_exact(vis, o);
                let mut m = DistanceMap::view_from(&omni, None, axis, half_angle);
                raise_to(&mut m, &oct);
                m
            }
            None => DistanceMap::view_from(&omni, None, axis, half_angle),
        };
        m.build_ms = ms(t0);
        m
    }

    /// View-dependent map from maps the caller keeps across views (`build_ms` excludes them):
    /// an omni map and optionally the eight octant maps (either kind).
    ///
    /// `D(c)` is a safe lower bound of the distance any ray of the cone travels from a point of
    /// box `c` before it touches a visible cell (with octant maps: before it reaches a point
    /// that can be opaque, module doc), and at least `omni(c)`. Boundary cells' boxes include
    /// the half-voxel shell outside the cells, where samples clamp onto them. It comes from a
    /// cone march: every ray point at parameter t lies within `r0 + 2 sin(half_angle / 2) t` of
    /// the axis point `centre(c) + t axis` (r0: the box's half-diagonal); around the cell u
    /// holding that axis point, every point nearer than `omni(u)` to box u is free, and so is
    /// everything outside the sampled region. The march advances t as far as that ball stays
    /// free, hopping at least a cell per step, up to 255. When the whole cone lies in one octant (each axis component of `axis` exceeds
    /// `sin(half_angle)` in size) and octant maps are given, `D` is raised to that octant's
    /// value, which holds for every ray of the octant.
    ///
    /// It is not the exact minimum box distance over cells a cone ray can reach (that costs a
    /// cone search per cell): the march falls short of the first hit by about the cone's
    /// cross-section radius there, and more where the cone grazes a surface.
    pub fn view_from(omni: &DistanceMap, octants: Option<&[DistanceMap; 8]>, axis: [f64; 3], half_angle: f64) -> DistanceMap {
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
        let mut m = DistanceMap { cells: omni.cells, dist, build_ms: 0.0 };
        if let (Some(maps), Some(o)) = (octants, cone_octant(a, half_angle)) {
            raise_to(&mut m, &maps[o]);
        }
        m.build_ms = ms(t0);
        m
    }
}

/// The octant holding every direction within `half_angle` of `axis`, if one does: a component
/// whose size is at most sin(half_angle) lets the cone cross that axis's zero plane (a zero
/// component with a zero angle stays on it, which both sides allow).
pub fn cone_octant(axis: [f64; 3], half_angle: f64) -> Option<usize> {
    let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
    let limit = half_angle.min(std::f64::consts::FRAC_PI_2).sin() + 1e-12;
    let fits = axis.iter().all(|&x| (x / len).abs() > limit || (x == 0.0 && half_angle == 0.0));
    fits.then(|| super::octant_of(axis))
}

fn raise_to(m: &mut DistanceMap, floor: &DistanceMap) {
    assert_eq!(m.cells, floor.cells);
    m.dist.par_iter_mut().zip(&floor.dist).for_each(|(d, &f)| *d = (*d).max(f));
}

fn octant_exact_dist(vis: &Visibility, o: usize) -> Vec<u8> {
    let n = vis.cells.map(|c| c as usize);
    let local = to_local(&vis.visible, n, o);
    let d2 = squared_transform(&local, n, true);
    let local: Vec<u8> = d2.par_iter().map(|&d| sq_to_u8(d)).collect();
    from_local(&local, n, o)
}

fn eight(cells: [u32; 3], maps: Vec<Vec<u8>>, build_ms: f64) -> [DistanceMap; 8] {
    let mut it = maps.into_iter();
    std::array::from_fn(|_| DistanceMap { cells, dist: it.next().unwrap(), build_ms })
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
fn sq_to_u8(d2: u32) -> u8 {
    if d2 == INF {
        255
    } else {
        d2_to_u8(d2 as u64)
    }
}

#[inline]
fn int_d2(a: [u32; 3], b: [u32; 3]) -> u64 {
    (0..3).map(|i| (a[i] as i64 - b[i] as i64).pow(2) as u64).sum()
}

/// Local coordinates of octant `o`: its target corner at the origin (`a_i = c_i` on axes the
/// rays descend, `n_i - 1 - c_i` on the others), so a cell's octant region is `[0, a]`. The map
/// is its own inverse.
#[inline]
fn flip(n: [usize; 3], o: usize, a: [usize; 3]) -> [usize; 3] {
    std::array::from_fn(|i| if o >> i & 1 == 1 { a[i] } else { n[i] - 1 - a[i] })
}

fn to_local<T: Copy + Default + Send + Sync>(global: &[T], n: [usize; 3], o: usize) -> Vec<T> {
    let layer = n[0] * n[1];
    let mut out = vec![T::default(); global.len()];
    out.par_chunks_mut(layer).enumerate().for_each(|(k, out)| {
        for (r, v) in out.iter_mut().enumerate() {
            *v = global[lin(n, flip(n, o, [r % n[0], r / n[0], k]))];
        }
    });
    out
}

fn from_local<T: Copy + Default + Send + Sync>(local: &[T], n: [usize; 3], o: usize) -> Vec<T> {
    to_local(local, n, o)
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

    /// Squared distance from `q` to the nearest point.
    fn nearest_d2(&self, q: [u32; 3]) -> u64 {
        let item = self.tree.nearest_one::<SquaredEuclidean>(&q.map(|x| x as f32)).item;
        int_d2(q, self.pts[item as usize])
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

fn omni_kd_dist(visible: &[bool], n: [usize; 3]) -> Vec<u8> {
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
                (w(i) && has_outside_neighbour(a, n, i, n, |j, _| w(j))).then(|| (scramble(i), a.map(|x| x as u32)))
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
    dist.par_chunks_mut(n[0]).enumerate().for_each(|(row, out)| {
        let (j, k) = ((row % n[1]) as u32, (row / n[1]) as u32);
        for (i, o) in out.iter_mut().enumerate() {
            if !w(row * n[0] + i) {
                *o = d2_to_u8(tree.nearest_d2([i as u32, j, k]));
            }
        }
    });
    dist
}

/// One octant's sub-box sweep ([`DistanceMap::octants`]), in global cell order, worked in the
/// octant's local coordinates ([`flip`]) where the sub-box is `[0, e)`.
fn octant_sweep(vis: &Visibility, o: usize, omni: &[u8]) -> Vec<u8> {
    let n = vis.cells.map(|c| c as usize);
    let total = vis.visible.len();
    let local_vis = to_local(&vis.visible, n, o);
    // The answer lies between these two; where their floors agree no query is needed.
    let lower = to_local(omni, n, o);
    let upper: Vec<u8> = squared_transform(&local_vis, n, true).par_iter().map(|&d| sq_to_u8(d)).collect();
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
        let query = |&(i, a): &(usize, [usize; 3])| -> u8 {
            if in_w(i, a, e) {
                0
            } else if lower[i] == upper[i] {
                lower[i]
            } else if tree.is_empty() {
                255
            } else {
                d2_to_u8(tree.nearest_d2(a.map(|x| x as u32)))
            }
        };
        if shell.len() >= 4096 {
            let d: Vec<u8> = shell.par_iter().map(query).collect();
            for (&(i, _), d) in shell.iter().zip(d) {
                local[i] = d;
            }
        } else {
            for s in &shell {
                local[s.0] = query(s);
            }
        }
        ep = e;
    }
    from_local(&local, n, o)
}

/// Half-voxel shell between the outermost voxel centres and the volume's faces: samples there
/// read the texture clamped to the cells' extent `[0, n]`.
const SHELL: f64 = 0.5;

/// The cone march of [`DistanceMap::view_from`] for cell c.
///
/// The renderer's samples fill `[-0.5, n + 0.5]` per axis (the cells plus the shell) and one in
/// the shell takes the value at its clamp onto `[0, n]`; so a boundary cell's rays start
/// anywhere in its box widened over the shell, and a shell point counts as reached when its
/// clamp does. Clamping onto the cells' extent is a projection onto a convex set, which moves no
/// point farther from any box inside it, so "within omni(u) of box u" covers shell points too.
fn cone_march(omni: &[u8], n: [usize; 3], c: [usize; 3], a: [f64; 3], kappa: f64) -> u8 {
    let own = omni[lin(n, c)];
    if own == 0 {
        return 0;
    }
    // Keeps every inequality strict: a point at exactly omni(u) from box u may be visible.
    const EPS: f64 = 1e-9;
    let nf = n.map(|x| x as f64);
    let lo: [f64; 3] = std::array::from_fn(|i| if c[i] == 0 { -SHELL } else { c[i] as f64 });
    let hi: [f64; 3] = std::array::from_fn(|i| if c[i] + 1 == n[i] { nf[i] + SHELL } else { c[i] as f64 + 1.0 });
    let m: [f64; 3] = std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]));
    let rho0 = 0.5 * (0..3).map(|i| (hi[i] - lo[i]).powi(2)).sum::<f64>().sqrt() + 1e-12;
    // Distance from x to the box [b0, b1]^3 (per axis bounds).
    let box_dist = |x: [f64; 3], b0: [f64; 3], b1: [f64; 3]| -> f64 {
        (0..3)
            .map(|i| {
                let d = if x[i] < b0[i] {
                    b0[i] - x[i]
                } else if x[i] > b1[i] {
                    x[i] - b1[i]
                } else {
                    0.0
                };
                d * d
            })
            .sum::<f64>()
            .sqrt()
    };
    let mut t = 0.0f64;
    // Each step inside the cells hops at least to the next cell; the bound only guards against
    // float stalls.
    for _ in 0..4096 {
        if t >= 255.0 {
            break;
        }
        let x = [m[0] + t * a[0], m[1] + t * a[1], m[2] + t * a[2]];
        // The cell holding the axis point's clamp (ties go the way the axis runs).
        let u: [usize; 3] = std::array::from_fn(|i| {
            let xc = x[i].clamp(0.0, nf[i]);
            let f = if a[i] >= 0.0 { xc.floor() } else { xc.ceil() - 1.0 };
            (f.max(0.0) as usize).min(n[i] - 1)
        });
        let r = omni[lin(n, u)] as f64 - EPS;
        let ball = rho0 + kappa * t;
        let inside = (0..3).all(|i| x[i] >= 0.0 && x[i] <= nf[i]);
        // How far the ball stays within omni(u) of box u.
        let via_cell = if inside {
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
            // Inside u the ball only grows by kappa per unit t; past its exit the axis point
            // also leaves u at unit speed.
            if ball >= r {
                t
            } else if rho0 + kappa * t_exit <= r {
                (r - rho0 + t_exit) / (1.0 + kappa)
            } else {
                (r - rho0) / kappa
            }
        } else {
            let e = box_dist(x, [0.0; 3], nf);
            (r - e - rho0 + t) / (1.0 + kappa)
        };
        // How far the ball stays out of the sampled region altogether.
        let out = box_dist(x, [-SHELL; 3], nf.map(|v| v + SHELL));
        let via_outside = (out - EPS - rho0 + t) / (1.0 + kappa);
        let t_new = via_cell.max(via_outside);
        if t_new <= t + 1e-12 {
            break;
        }
        t = t_new;
    }
    let marched = (t.min(255.0) - EPS).floor().max(0.0) as u8;
    marched.max(own)
}
