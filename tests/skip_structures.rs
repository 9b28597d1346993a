//! Skip structures (src/skip) against brute force on small deterministic volumes: every claim a
//! renderer relies on to skip safely, plus the build times on a 128^3 phantom (printed).
//!
//! Limits: the volumes are small (a few thousand cells) so brute force stays quick in debug;
//! safety of the view and octant maps is checked by fine ray marching, which samples rays and
//! sample positions, not all of them.
//!
//! Over 700 lines: every map (blocks, omni, octants, view; fast and thesis builds) against its
//! brute-force definition, with the brute-force references beside the tests that use them.

use std::path::Path;
use volcast::skip::block::BlockGrid;
use volcast::skip::classify::{classify, OpacityBound, Visibility};
use volcast::skip::distance::DistanceMap;
use volcast::skip::{cell_dims, BLOCK_SIZE};
use volcast::transfer::{TransferFunction, TF_TABLE_SIZE};
use volcast::volume::{Volume, VoxelData, Window};

/// The tests run one at a time: they are parallel inside, and the printed build times should not
/// share the two cores with a neighbouring test.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn u8_volume(dims: [u32; 3], seed: u64) -> Volume {
    let mut rng = Rng(seed);
    let n = dims.iter().product::<u32>() as usize;
    let data = (0..n).map(|_| (rng.next_u64() >> 56) as u8).collect();
    Volume::new(Path::new("hash"), dims, [1.0; 3], VoxelData::U8(data)).unwrap()
}

/// A few Gaussian blobs in [0, 1]: larger empty regions than the hash volume.
fn blob_volume(dims: [u32; 3], seed: u64) -> Volume {
    let mut rng = Rng(seed);
    let blobs: Vec<([f64; 3], f64)> = (0..4)
        .map(|_| {
            let c = [0, 1, 2].map(|i| rng.f64() * dims[i] as f64);
            (c, 1.5 + 2.5 * rng.f64())
        })
        .collect();
    let mut data = Vec::new();
    for k in 0..dims[2] {
        for j in 0..dims[1] {
            for i in 0..dims[0] {
                let p = [i as f64, j as f64, k as f64];
                let v = blobs
                    .iter()
                    .map(|(c, r)| {
                        let d2: f64 = (0..3).map(|a| (p[a] - c[a]).powi(2)).sum();
                        (-d2 / (r * r)).exp()
                    })
                    .fold(0.0, f64::max);
                data.push(v as f32);
            }
        }
    }
    Volume::new(Path::new("blobs"), dims, [1.0; 3], VoxelData::F32(data)).unwrap()
}

/// Alpha 0 up to `t`, then a ramp to 1 at s = 1.
fn threshold_tf(t: f64) -> TransferFunction {
    TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [t, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0, 1.0]]).unwrap()
}

const U8_WINDOW: Window = Window { lo: 0.0, hi: 255.0 };
const UNIT_WINDOW: Window = Window { lo: 0.0, hi: 1.0 };

/// The hash volume with ~20% of its cells visible.
fn sparse_case(seed: u64) -> Visibility {
    let vol = u8_volume([10, 12, 9], seed);
    let vis = classify(&vol, U8_WINDOW, &threshold_tf(0.972));
    let frac = vis.visible_count() as f64 / vis.cell_count() as f64;
    assert!((0.08..0.35).contains(&frac), "visible fraction {frac}");
    vis
}

fn blob_case(seed: u64) -> Visibility {
    let vol = blob_volume([22, 18, 15], seed);
    let vis = classify(&vol, UNIT_WINDOW, &threshold_tf(0.6));
    assert!(vis.visible_count() > 0);
    vis
}

fn cases() -> Vec<(String, Visibility)> {
    let mut v: Vec<(String, Visibility)> = (1..=3).map(|s| (format!("hash seed {s}"), sparse_case(s))).collect();
    v.extend((1..=3).map(|s| (format!("blobs seed {s}"), blob_case(s))));
    v
}

fn coords(vis: &Visibility) -> impl Iterator<Item = [u32; 3]> {
    let [nx, ny, nz] = vis.cells;
    (0..nz).flat_map(move |k| (0..ny).flat_map(move |j| (0..nx).map(move |i| [i, j, k])))
}

fn box_d2(c: [u32; 3], v: [u32; 3]) -> u64 {
    (0..3)
        .map(|i| {
            let k = (c[i] as i64 - v[i] as i64).unsigned_abs();
            k.saturating_sub(1).pow(2)
        })
        .sum()
}

fn floor_sqrt_u8(d2: Option<u64>) -> u8 {
    match d2 {
        None => 255,
        Some(d2) => {
            let mut r = (d2 as f64).sqrt() as u64;
            while r * r > d2 {
                r -= 1;
            }
            while (r + 1) * (r + 1) <= d2 {
                r += 1;
            }
            r.min(255) as u8
        }
    }
}

/// Brute-force floor(min box distance) over visible cells passing `keep(c, v)`.
fn brute(vis: &Visibility, keep: impl Fn([u32; 3], [u32; 3]) -> bool) -> Vec<u8> {
    let visible: Vec<[u32; 3]> = coords(vis).filter(|&v| vis.is_visible(v)).collect();
    coords(vis).map(|c| floor_sqrt_u8(visible.iter().filter(|&&v| keep(c, v)).map(|&v| box_d2(c, v)).min())).collect()
}

fn in_octant(o: usize, c: [u32; 3], v: [u32; 3]) -> bool {
    (0..3).all(|i| {
        let d = v[i] as i64 - c[i] as i64;
        if o >> i & 1 == 1 {
            d <= 0
        } else {
            d >= 0
        }
    })
}

#[test]
fn omni_equals_brute_force_box_distance() {
    let _serial = serial();
    for (name, vis) in cases() {
        let want = brute(&vis, |_, _| true);
        for (how, omni) in [("transform", DistanceMap::omni(&vis)), ("k-d tree", DistanceMap::omni_kd(&vis))] {
            for (c, (&got, &want)) in coords(&vis).zip(omni.dist.iter().zip(&want)) {
                assert_eq!(got, want, "{name}, {how}: cell {c:?}");
            }
        }
        assert!(want.iter().any(|&d| d >= 2), "{name}: distances too small to test anything");
    }
}

#[test]
fn octant_maps_never_exceed_exact_octant_distance() {
    let _serial = serial();
    for (name, vis) in cases() {
        let maps = DistanceMap::octants(&vis);
        let mut strictly_above_omni = 0;
        let omni = DistanceMap::omni(&vis);
        for (o, map) in maps.iter().enumerate() {
            let exact = brute(&vis, |c, v| in_octant(o, c, v));
            for (i, c) in coords(&vis).enumerate() {
                assert!(map.dist[i] <= exact[i], "{name}: octant {o} cell {c:?}: {} > exact {}", map.dist[i], exact[i]);
                strictly_above_omni += (map.dist[i] > omni.dist[i]) as usize;
            }
        }
        assert!(strictly_above_omni > 0, "{name}: octant maps never beat omni");
    }
}

#[test]
fn octant_maps_are_at_least_omni() {
    let _serial = serial();
    for (name, vis) in cases() {
        let omni = DistanceMap::omni(&vis);
        for (o, map) in DistanceMap::octants(&vis).iter().enumerate() {
            assert_eq!(map.cells, vis.cells);
            for (i, c) in coords(&vis).enumerate() {
                assert!(map.dist[i] >= omni.dist[i], "{name}: octant {o} cell {c:?}");
            }
        }
    }
}

#[test]
fn exact_octant_maps_equal_brute_force_and_bound_the_sweep() {
    let _serial = serial();
    for (name, vis) in cases() {
        let exact_maps = DistanceMap::octants_exact(&vis);
        let sweep = DistanceMap::octants(&vis);
        for o in 0..8 {
            let exact = brute(&vis, |c, v| in_octant(o, c, v));
            assert_eq!(exact_maps[o].dist, exact, "{name}: octant {o}");
            for (i, c) in coords(&vis).enumerate() {
                assert!(sweep[o].dist[i] <= exact_maps[o].dist[i], "{name}: octant {o} cell {c:?}");
            }
        }
    }
}

#[test]
fn octant_maps_of_a_single_visible_cell_see_only_their_side() {
    let _serial = serial();
    // One visible cell at the -x end: a cell at the +x end sees it from octants whose x runs
    // negative, and from the others not at all (their sub-box stops short of it).
    let cells = [9u32, 7, 5];
    let n = cells.iter().product::<u32>() as usize;
    let mut visible = vec![false; n];
    let idx = |c: [u32; 3]| (c[0] + cells[0] * (c[1] + cells[1] * c[2])) as usize;
    visible[idx([0, 3, 2])] = true;
    let vis = Visibility { cells, visible, lo: vec![0.0; n], hi: vec![0.0; n] };
    let maps = DistanceMap::octants(&vis);
    let c = [8, 3, 2];
    for (o, map) in maps.iter().enumerate() {
        let expect = if o & 1 == 1 { 7 } else { 255 };
        assert_eq!(map.at(c), expect, "octant {o}");
    }
    assert_eq!(DistanceMap::omni(&vis).at(c), 7);
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / l)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// A direction within `half_angle` of `axis`; a quarter of them on the cone's rim.
fn direction_in_cone(rng: &mut Rng, axis: [f64; 3], half_angle: f64) -> [f64; 3] {
    let helper = if axis[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let b1 = normalize(cross(axis, helper));
    let b2 = cross(axis, b1);
    let theta = if rng.next_u64().is_multiple_of(4) { half_angle } else { half_angle * rng.f64().sqrt() };
    let phi = std::f64::consts::TAU * rng.f64();
    let (st, ct) = theta.sin_cos();
    std::array::from_fn(|i| ct * axis[i] + st * (phi.cos() * b1[i] + phi.sin() * b2[i]))
}

/// Which points a ray must not reach before its skip distance runs out.
#[derive(Clone, Copy, PartialEq)]
enum Reach {
    /// Any point of a visible cell's closed box (mod.rs's wording; omni maps and the cone march
    /// keep to it).
    VisibleBox,
    /// A point that can have non-zero opacity: one in no invisible cell's closed box. A sample on
    /// a face shared with an invisible cell takes its value from the face's voxels, inside that
    /// cell's range. Octant maps (either kind) keep to this.
    Opaque,
}

/// Whether point q (index space) is one `reach` forbids.
fn forbidden(vis: &Visibility, q: [f64; 3], reach: Reach) -> bool {
    let n = vis.cells;
    if (0..3).any(|i| q[i] < 0.0 || q[i] > n[i] as f64) {
        return false;
    }
    // Per axis the cells whose closed extent holds q: one, or two on a shared face.
    let cand = |i: usize| -> ([u32; 2], usize) {
        let f = q[i].floor() as u32;
        let mut v = [0; 2];
        let mut k = 0;
        if f < n[i] {
            v[k] = f;
            k += 1;
        }
        if q[i] == f as f64 && f >= 1 {
            v[k] = f - 1;
            k += 1;
        }
        (v, k)
    };
    let (xs, nx) = cand(0);
    let (ys, ny) = cand(1);
    let (zs, nz) = cand(2);
    let mut any = false;
    let mut all = true;
    for &x in &xs[..nx] {
        for &y in &ys[..ny] {
            for &z in &zs[..nz] {
                let v = vis.is_visible([x, y, z]);
                any |= v;
                all &= v;
            }
        }
    }
    match reach {
        Reach::VisibleBox => any,
        Reach::Opaque => all,
    }
}

/// Marches rays from random points of each cell (corners and faces included, and for boundary
/// cells the half-voxel shell outside them, which samples clamp onto) in random directions from
/// `dir`, finely up to the map's value, and fails on the first forbidden sample position.
fn check_rays(
    vis: &Visibility,
    map: &DistanceMap,
    reach: Reach,
    rng: &mut Rng,
    rays_per_cell: usize,
    mut dir: impl FnMut(&mut Rng) -> [f64; 3],
    what: &str,
) -> usize {
    let n = vis.cells.map(|x| x as f64);
    let mut checked = 0;
    for c in coords(vis) {
        let d = map.at(c) as f64;
        if d == 0.0 {
            continue;
        }
        for _ in 0..rays_per_cell {
            let p: [f64; 3] = std::array::from_fn(|i| {
                let lo = if c[i] == 0 { -0.5 } else { c[i] as f64 };
                let hi = if c[i] + 1 == vis.cells[i] { n[i] + 0.5 } else { c[i] as f64 + 1.0 };
                let u = match rng.next_u64() % 6 {
                    0 => 0.0,
                    1 => 1.0,
                    _ => rng.f64(),
                };
                lo + u * (hi - lo)
            });
            let dir = dir(rng);
            let steps = (d / 0.01).ceil() as usize;
            for s in 0..steps {
                let t = (s as f64 * 0.01).min(d - 1e-6);
                let q: [f64; 3] = std::array::from_fn(|i| p[i] + t * dir[i]);
                // Out of the (convex) sampled region for good: nothing left to reach.
                if (0..3).any(|i| q[i] < -0.5 || q[i] > n[i] + 0.5) {
                    break;
                }
                let sample = std::array::from_fn(|i| q[i].clamp(0.0, n[i]));
                assert!(
                    !forbidden(vis, sample, reach),
                    "{what}: ray from {p:?} dir {dir:?} reaches a visible cell at t = {t} < D = {d} (sample at {sample:?})"
                );
            }
            checked += 1;
        }
    }
    checked
}

#[test]
fn view_map_is_safe_for_rays_in_its_cone() {
    let _serial = serial();
    let mut rng = Rng(77);
    let axes = [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        normalize([1.0, 1.0, 1.0]),
        normalize([0.3, -0.8, 0.2]),
        normalize([-0.5, 0.1, -0.9]),
    ];
    for (name, vis) in cases() {
        let omni = DistanceMap::omni(&vis);
        let octants = DistanceMap::octants_exact(&vis);
        for axis in axes {
            for half_angle in [0.0, 0.05, 0.3, 0.9, 1.5] {
                let march = DistanceMap::view_from(&omni, None, axis, half_angle);
                let view = DistanceMap::view_from(&omni, Some(&octants), axis, half_angle);
                assert!(march.dist.iter().zip(&view.dist).all(|(m, v)| m <= v));
                let what = format!("{name}: axis {axis:?} half angle {half_angle}");
                let cone = |rng: &mut Rng| direction_in_cone(rng, axis, half_angle);
                let n = check_rays(&vis, &march, Reach::VisibleBox, &mut rng, 1, cone, &format!("{what}, march"));
                check_rays(&vis, &view, Reach::Opaque, &mut rng, 1, cone, &format!("{what}, with octant map"));
                assert!(n > 0, "{what}: nothing checked");
            }
        }
    }
}

/// A random unit direction with the octant's signs (zero components included now and then).
fn direction_in_octant(rng: &mut Rng, o: usize) -> [f64; 3] {
    let d: [f64; 3] = std::array::from_fn(|i| {
        let x = if rng.next_u64().is_multiple_of(8) { 0.0 } else { rng.f64() };
        if o >> i & 1 == 1 {
            -x
        } else {
            x
        }
    });
    let l = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if l == 0.0 {
        let k = rng.next_u64() as usize % 3;
        let mut e = [0.0; 3];
        e[k] = if o >> k & 1 == 1 { -1.0 } else { 1.0 };
        return e;
    }
    d.map(|x| x / l)
}

#[test]
fn octant_maps_are_safe_for_rays_in_their_octant() {
    let _serial = serial();
    let mut rng = Rng(5);
    for (name, vis) in cases() {
        let exact = DistanceMap::octants_exact(&vis);
        for (o, map) in exact.iter().enumerate() {
            // The sweep's values are at most these, so checking these checks both.
            let n =
                check_rays(&vis, map, Reach::Opaque, &mut rng, 2, |r| direction_in_octant(r, o), &format!("{name}: octant {o}"));
            assert!(n > 0);
        }
    }
}

#[test]
fn a_sample_on_a_shared_face_lies_in_both_cells_ranges() {
    let _serial = serial();
    let vol = u8_volume([6, 5, 7], 8);
    let vis = classify(&vol, U8_WINDOW, &threshold_tf(0.9));
    let mut rng = Rng(9);
    for c in coords(&vis) {
        if c[0] == 0 {
            continue;
        }
        let below = [c[0] - 1, c[1], c[2]];
        for _ in 0..8 {
            let (fy, fz) = (rng.f64(), rng.f64());
            let s = U8_WINDOW.normalize(trilinear(&vol, c, [0.0, fy, fz]));
            assert_eq!(s, U8_WINDOW.normalize(trilinear(&vol, below, [1.0, fy, fz])));
            for cell in [c, below] {
                let i = vis.index(cell);
                assert!(vis.lo[i] as f64 <= s && s <= vis.hi[i] as f64);
            }
        }
    }
}

#[test]
fn view_map_is_at_least_omni_and_narrow_cones_skip_further() {
    let _serial = serial();
    let axis = normalize([0.2, 0.3, 1.0]);
    for (name, vis) in cases() {
        let omni = DistanceMap::omni(&vis);
        let octants = DistanceMap::octants_exact(&vis);
        let march = DistanceMap::view_from(&omni, None, axis, 0.05);
        let view = DistanceMap::view_from(&omni, Some(&octants), axis, 0.05);
        // view() builds what it needs itself: the omni map and the one octant map it uses.
        assert_eq!(DistanceMap::view(&vis, axis, 0.05).dist, view.dist);
        for (i, c) in coords(&vis).enumerate() {
            assert!(march.dist[i] >= omni.dist[i], "{name}: cell {c:?}");
            assert!(view.dist[i] >= octants[volcast::skip::octant_of(axis)].dist[i], "{name}: cell {c:?}");
        }
        let sum = |m: &DistanceMap| m.dist.iter().map(|&d| d as u64).sum::<u64>();
        assert!(sum(&march) > sum(&omni), "{name}: march {} vs omni {}", sum(&march), sum(&omni));
        // A cone that crosses an axis plane gets no octant map.
        let wide = DistanceMap::view_from(&omni, Some(&octants), axis, 0.5);
        assert_eq!(wide.dist, DistanceMap::view_from(&omni, None, axis, 0.5).dist, "{name}");
    }
}

#[test]
fn block_is_empty_iff_no_visible_cell() {
    let _serial = serial();
    let (mut empties, mut busy) = (0, 0);
    for (dims, t) in [([20u32, 17, 10], 0.985), ([9, 9, 9], 0.99), ([30, 8, 17], 0.995), ([27, 19, 12], 0.999)] {
        let vol = u8_volume(dims, 5);
        let vis = classify(&vol, U8_WINDOW, &threshold_tf(t));
        let grid = BlockGrid::build(&vis);
        let bs = BLOCK_SIZE;
        assert_eq!(grid.blocks, vis.cells.map(|c| c.div_ceil(bs)));
        for bz in 0..grid.blocks[2] {
            for by in 0..grid.blocks[1] {
                for bx in 0..grid.blocks[0] {
                    let b = [bx, by, bz];
                    let any = coords(&vis).any(|c| (0..3).all(|i| c[i] / bs == b[i]) && vis.is_visible(c));
                    assert_eq!(grid.is_empty(b), !any, "dims {dims:?} block {b:?}");
                    empties += !any as usize;
                    busy += any as usize;
                }
            }
        }
        assert_eq!(grid.empty_count(), grid.empty.iter().filter(|&&e| e).count());
    }
    assert!(empties > 0 && busy > 0, "{empties} empty and {busy} busy blocks: want some of each");
}

fn trilinear(vol: &Volume, c: [u32; 3], f: [f64; 3]) -> f64 {
    let mut v = 0.0;
    for corner in 0..8u32 {
        let mut w = 1.0;
        let mut p = [0u32; 3];
        for i in 0..3 {
            let bit = corner >> i & 1;
            p[i] = (c[i] + bit).min(vol.dims[i] - 1);
            w *= if bit == 1 { f[i] } else { 1.0 - f[i] };
        }
        v += w * vol.at(p[0], p[1], p[2]);
    }
    v
}

/// The GPU shaders' lookup: linear interpolation between baked entries.
fn baked_alpha(table: &[[f32; 4]], s: f64) -> f64 {
    let n = TF_TABLE_SIZE;
    let x = s * (n - 1) as f64;
    let i0 = (x.floor() as usize).min(n - 2);
    let f = x - i0 as f64;
    table[i0][3] as f64 * (1.0 - f) + table[i0 + 1][3] as f64 * f
}

#[test]
fn classification_is_conservative_against_dense_sampling() {
    let _serial = serial();
    let step = (TF_TABLE_SIZE - 1) as f64;
    let tfs = [
        threshold_tf(0.8),
        // A ramp starting between two table entries: the table leaks opacity below it.
        threshold_tf(3000.5 / step),
        // A spike narrower than a table step, and an opaque band with a transparent gap.
        TransferFunction::new(vec![
            [0.3 - 0.1 / step, 0.0, 0.0, 0.0, 0.0],
            [0.3, 1.0, 1.0, 1.0, 0.8],
            [0.3 + 0.1 / step, 0.0, 0.0, 0.0, 0.0],
            [0.6, 0.0, 0.0, 0.0, 0.0],
            [0.6, 1.0, 1.0, 1.0, 0.5],
            [0.7, 1.0, 1.0, 1.0, 0.5],
            [0.7, 0.0, 0.0, 0.0, 0.0],
        ])
        .unwrap(),
    ];
    let vols = [
        (u8_volume([9, 8, 7], 11), U8_WINDOW),
        (blob_volume([12, 10, 9], 4), UNIT_WINDOW),
        // A window narrower than the data: s clamps at both ends.
        (u8_volume([7, 9, 6], 12), Window { lo: 60.0, hi: 200.0 }),
    ];
    let mut rng = Rng(3);
    for (ti, tf) in tfs.iter().enumerate() {
        let table = tf.bake();
        let mut invisible = 0;
        for (vi, (vol, window)) in vols.iter().enumerate() {
            let vis = classify(vol, *window, tf);
            assert_eq!(vis.cells, cell_dims(vol.dims));
            for c in coords(&vis) {
                let i = vis.index(c);
                for n in 0..72 {
                    let f: [f64; 3] =
                        if n < 8 { [0, 1, 2].map(|a| (n >> a & 1) as f64) } else { std::array::from_fn(|_| rng.f64()) };
                    let s = window.normalize(trilinear(vol, c, f));
                    assert!(
                        vis.lo[i] as f64 <= s && s <= vis.hi[i] as f64,
                        "tf {ti} vol {vi} cell {c:?}: s {s} outside [{}, {}]",
                        vis.lo[i],
                        vis.hi[i]
                    );
                    if !vis.visible[i] {
                        assert_eq!(tf.eval(s)[3], 0.0, "tf {ti} vol {vi} cell {c:?}: exact alpha at s {s}");
                        assert_eq!(baked_alpha(&table, s), 0.0, "tf {ti} vol {vi} cell {c:?}: baked alpha at s {s}");
                    }
                }
                invisible += !vis.visible[i] as usize;
            }
        }
        assert!(invisible > 0, "tf {ti}: no invisible cell to test");
    }
}

fn one_cell_volume(values: [f32; 8]) -> Volume {
    Volume::new(Path::new("cell"), [2, 2, 2], [1.0; 3], VoxelData::F32(values.to_vec())).unwrap()
}

#[test]
fn spike_tf_narrower_than_a_table_bin_is_still_visible() {
    let _serial = serial();
    let step = (TF_TABLE_SIZE - 1) as f64;
    let c = 1234.5 / step;
    let w = 0.2 / step;
    let tf =
        TransferFunction::new(vec![[c - w, 0.0, 0.0, 0.0, 0.0], [c, 1.0, 1.0, 1.0, 1.0], [c + w, 0.0, 0.0, 0.0, 0.0]]).unwrap();
    // The table never sees it: both neighbouring entries are transparent.
    let table = tf.bake();
    assert!(table.iter().all(|e| e[3] == 0.0));
    let straddles = one_cell_volume([c as f32 - 0.01, c as f32 + 0.01, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]);
    assert!(classify(&straddles, UNIT_WINDOW, &tf).visible[0]);
    // Inside the same bin but clear of the spike: invisible.
    let lo = 1234.05 / step;
    let beside = one_cell_volume([lo as f32; 8]);
    assert!(!classify(&beside, UNIT_WINDOW, &tf).visible[0]);
    let b = OpacityBound::new(&tf);
    assert!(b.can_be_visible(c, c));
    assert!(!b.can_be_visible(0.0, 1234.0 / step));
}

#[test]
fn table_leak_below_a_ramp_between_entries_is_visible() {
    let _serial = serial();
    let step = (TF_TABLE_SIZE - 1) as f64;
    let s0 = 2000.5 / step;
    let tf = threshold_tf(s0);
    // Exact alpha is 0 here, the table interpolation is not.
    let s = 2000.2 / step;
    assert_eq!(tf.eval(s)[3], 0.0);
    assert!(baked_alpha(&tf.bake(), s) > 0.0);
    assert!(classify(&one_cell_volume([s as f32; 8]), UNIT_WINDOW, &tf).visible[0]);
    assert!(!classify(&one_cell_volume([0.2; 8]), UNIT_WINDOW, &tf).visible[0]);
}

#[test]
fn no_visible_cells_gives_max_distance() {
    let _serial = serial();
    let vol = u8_volume([11, 6, 8], 9);
    let tf = TransferFunction::new(vec![[0.0, 1.0, 1.0, 1.0, 0.0], [1.0, 1.0, 0.0, 0.0, 0.0]]).unwrap();
    let vis = classify(&vol, U8_WINDOW, &tf);
    assert_eq!(vis.visible_count(), 0);
    assert!(DistanceMap::omni(&vis).dist.iter().all(|&d| d == 255));
    for m in DistanceMap::octants(&vis) {
        assert!(m.dist.iter().all(|&d| d == 255));
    }
    assert!(DistanceMap::view(&vis, [0.0, 1.0, 0.0], 0.2).dist.iter().all(|&d| d == 255));
    assert!(BlockGrid::build(&vis).empty.iter().all(|&e| e));
}

#[test]
fn one_voxel_thin_volume_has_one_cell_layer() {
    let _serial = serial();
    for dims in [[7u32, 1, 6], [1, 9, 1], [1, 1, 1], [5, 4, 1]] {
        let vol = u8_volume(dims, 21);
        let vis = classify(&vol, U8_WINDOW, &threshold_tf(0.7));
        let cells = dims.map(|d| (d - 1).max(1));
        assert_eq!(vis.cells, cells);
        assert_eq!(vis.visible.len(), cells.iter().product::<u32>() as usize);
        for c in coords(&vis) {
            // Corners clamp to the grid: a thin axis only ever reads voxel 0.
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for corner in 0..8u32 {
                let p: [u32; 3] = std::array::from_fn(|i| (c[i] + (corner >> i & 1)).min(dims[i] - 1));
                let s = U8_WINDOW.normalize(vol.at(p[0], p[1], p[2]));
                lo = lo.min(s);
                hi = hi.max(s);
            }
            let i = vis.index(c);
            assert!(vis.lo[i] as f64 <= lo && vis.lo[i] as f64 > lo - 1e-6, "{dims:?} {c:?}");
            assert!(vis.hi[i] as f64 >= hi && (vis.hi[i] as f64) < hi + 1e-6, "{dims:?} {c:?}");
        }
        let omni = DistanceMap::omni(&vis);
        assert_eq!(omni.dist, brute(&vis, |_, _| true), "{dims:?}");
        let omni_d = omni.dist.clone();
        for (o, m) in DistanceMap::octants(&vis).iter().enumerate() {
            let exact = brute(&vis, |c, v| in_octant(o, c, v));
            for i in 0..m.dist.len() {
                assert!(omni_d[i] <= m.dist[i] && m.dist[i] <= exact[i], "{dims:?} octant {o} cell {i}");
            }
        }
        let view = DistanceMap::view(&vis, [0.0, 0.0, 1.0], 0.1);
        assert_eq!(view.dist.len(), omni.dist.len());
        assert_eq!(BlockGrid::build(&vis).blocks, cells.map(|c| c.div_ceil(BLOCK_SIZE)));
    }
}

#[test]
fn build_times_on_marschner_lobb_128() {
    let _serial = serial();
    let vol = volcast::volume::procedural::phantom("marschner-lobb", [128; 3]).unwrap();
    let tf = threshold_tf(0.5);
    let t = std::time::Instant::now();
    let vis = classify(&vol, UNIT_WINDOW, &tf);
    let classify_ms = t.elapsed().as_secs_f64() * 1e3;
    let blocks = BlockGrid::build(&vis);
    let omni = DistanceMap::omni(&vis);
    let omni_kd = DistanceMap::omni_kd(&vis);
    assert_eq!(omni.dist, omni_kd.dist);
    let exact = DistanceMap::octants_exact(&vis);
    let octants = DistanceMap::octants(&vis);
    let axis = normalize([0.3, -0.4, 0.85]);
    let march = DistanceMap::view_from(&omni, None, axis, 0.1);
    let view = DistanceMap::view_from(&omni, Some(&exact), axis, 0.1);
    let view_all = DistanceMap::view(&vis, axis, 0.1);
    assert_eq!(view_all.dist, view.dist);
    let mean = |m: &DistanceMap| m.dist.iter().map(|&d| d as f64).sum::<f64>() / m.dist.len() as f64;
    let o = volcast::skip::octant_of(axis);
    eprintln!(
        "skip structures, marschner-lobb 128^3, alpha 0 below s = 0.5 ({} of {} cells visible, {} of {} blocks empty), {} build:",
        vis.visible_count(),
        vis.cell_count(),
        blocks.empty_count(),
        blocks.empty.len(),
        if cfg!(debug_assertions) { "debug" } else { "release" },
    );
    eprintln!("  classify                  {classify_ms:9.1} ms");
    eprintln!("  blocks                    {:9.1} ms", blocks.build_ms);
    eprintln!("  omni (transform)          {:9.1} ms  mean distance {:.2}", omni.build_ms, mean(&omni));
    eprintln!("  omni (k-d tree)           {:9.1} ms", omni_kd.build_ms);
    eprintln!("  octants exact (all 8)     {:9.1} ms  mean distance {:.2} (octant {o})", exact[o].build_ms, mean(&exact[o]));
    eprintln!("  octants sweep (all 8)     {:9.1} ms  mean distance {:.2} (octant {o})", octants[o].build_ms, mean(&octants[o]));
    eprintln!("  view, march on omni       {:9.1} ms  mean distance {:.2} (half angle 0.1)", march.build_ms, mean(&march));
    eprintln!("  view, march + octant      {:9.1} ms  mean distance {:.2}", view.build_ms, mean(&view));
    eprintln!("  view() from scratch       {:9.1} ms  (omni + one exact octant + march)", view_all.build_ms);
    for (i, c) in coords(&vis).enumerate().step_by(97) {
        assert!(omni.dist[i] <= octants[o].dist[i] && octants[o].dist[i] <= exact[o].dist[i], "cell {c:?}");
        assert!(omni.dist[i] <= view.dist[i], "cell {c:?}");
    }
}
