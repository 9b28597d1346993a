//! Exact squared distance transforms of a cell grid in three separable passes (a min filter,
//! then the lower envelope of parabolas per line, Felzenszwalb and Huttenlocher), which the
//! omnidirectional and octant maps of `distance.rs` are built from in time linear in the cells.
//! Split from distance.rs; the box-distance convention is that file's header.

use rayon::prelude::*;

/// No visible cell within reach (squared distances saturate below it).
pub(super) const INF: u32 = u32::MAX;

/// Squared box distance to the nearest visible cell (INF when none): over all of them, or with
/// `one_sided` over those at or below the cell on every axis. Three separable passes.
pub(super) fn squared_transform(visible: &[bool], n: [usize; 3], one_sided: bool) -> Vec<u32> {
    let mut a: Vec<u32> = visible.par_iter().map(|&v| if v { 0 } else { INF }).collect();
    for axis in 0..3 {
        transform_axis(&mut a, n, axis, one_sided);
    }
    a
}

/// A raw pointer that rayon tasks may share; each task writes only its own line.
struct SharedMut(*mut u32);
unsafe impl Sync for SharedMut {}
unsafe impl Send for SharedMut {}
impl SharedMut {
    #[inline]
    fn get(&self) -> *mut u32 {
        self.0
    }
}

fn transform_axis(a: &mut [u32], n: [usize; 3], axis: usize, one_sided: bool) {
    let len = n[axis];
    let stride = [1, n[0], n[0] * n[1]][axis];
    let lines = a.len() / len;
    let start = move |l: usize| match axis {
        0 => l * n[0],
        1 => l % n[0] + n[0] * n[1] * (l / n[0]),
        _ => l,
    };
    let ptr = SharedMut(a.as_mut_ptr());
    let ptr = &ptr;
    (0..lines).into_par_iter().for_each_init(
        || (LineScratch::default(), vec![0u32; len], vec![0u32; len]),
        |(scratch, line, out), l| {
            let s0 = start(l);
            // SAFETY: line l holds the indices s0 + c * stride, c < len; distinct lines of one
            // axis share none, and `a` outlives the parallel loop.
            unsafe {
                for (c, x) in line.iter_mut().enumerate() {
                    *x = *ptr.get().add(s0 + c * stride);
                }
            }
            line_transform(line, out, one_sided, scratch);
            unsafe {
                for (c, x) in out.iter().enumerate() {
                    *ptr.get().add(s0 + c * stride) = *x;
                }
            }
        },
    );
}

#[derive(Default)]
struct LineScratch {
    g: Vec<u32>,
    v: Vec<usize>,
    z: Vec<f64>,
}

/// One line: `out[c] = min_v max(|c - v| - 1, 0)^2 + f[v]`, over all v or, `one_sided`, over
/// v <= c. As a min filter over {v - 1, v, v + 1} (or {v, v + 1}: the cells a one-sided query
/// at or above reaches) followed by the lower envelope of parabolas `(c - u)^2 + g[u]`
/// (Felzenszwalb and Huttenlocher), which for the one-sided case is queried as it is built:
/// every parabola in it then has u <= c.
fn line_transform(f: &[u32], out: &mut [u32], one_sided: bool, sc: &mut LineScratch) {
    let n = f.len();
    let g = &mut sc.g;
    g.clear();
    for u in 0..n {
        let mut m = f[u];
        if u > 0 {
            m = m.min(f[u - 1]);
        }
        if !one_sided && u + 1 < n {
            m = m.min(f[u + 1]);
        }
        g.push(m);
    }
    let (v, z) = (&mut sc.v, &mut sc.z);
    v.clear();
    z.clear();
    let key = |u: usize| g[u] as f64 + (u * u) as f64;
    // Integer inputs below 2^53: a true intersection at an integer comes out exact, and one
    // that is not lies at least 1/(2n) from every integer, so the segment chosen at each
    // integer c is one of the minimal parabolas.
    let push = |q: usize, v: &mut Vec<usize>, z: &mut Vec<f64>| loop {
        match v.last() {
            None => {
                v.push(q);
                z.push(f64::NEG_INFINITY);
                return;
            }
            Some(&p) => {
                let s = (key(q) - key(p)) / (2.0 * (q as f64 - p as f64));
                if s <= *z.last().unwrap() {
                    v.pop();
                    z.pop();
                } else {
                    v.push(q);
                    z.push(s);
                    return;
                }
            }
        }
    };
    let eval = |c: usize, u: usize| -> u32 {
        let d = c.abs_diff(u) as u64;
        (d * d + g[u] as u64).min(INF as u64 - 1) as u32
    };
    if !one_sided {
        for (q, &gq) in g.iter().enumerate() {
            if gq != INF {
                push(q, v, z);
            }
        }
        if v.is_empty() {
            out.fill(INF);
            return;
        }
        let mut k = 0;
        for (c, o) in out.iter_mut().enumerate() {
            while k + 1 < v.len() && z[k + 1] <= c as f64 {
                k += 1;
            }
            *o = eval(c, v[k]);
        }
    } else {
        let mut k = 0;
        for (c, o) in out.iter_mut().enumerate() {
            if g[c] != INF {
                push(c, v, z);
            }
            if v.is_empty() {
                *o = INF;
                continue;
            }
            k = k.min(v.len() - 1);
            while k > 0 && z[k] > c as f64 {
                k -= 1;
            }
            while k + 1 < v.len() && z[k + 1] <= c as f64 {
                k += 1;
            }
            *o = eval(c, v[k]);
        }
    }
}
