//! Clip geometry (thesis chapter 6, section 3): planes and closed meshes that remove the volume
//! on one side, expressed per ray as the parameters where the kept state flips.
//!
//! A plane `[a, b, c, d]` has inside `a x + b y + c z + d <= 0`. A closed mesh has inside where
//! a ray to infinity crosses it an odd number of times: along a pixel's ray the state at
//! `t = 0+` is the parity of all hits with `t > 0`, and every hit flips it (watertight hits,
//! bvh.rs, so the parity is exact even through edges and vertices). Several clips keep the
//! intersection of what each keeps. Clips remove volume samples only, never geometry layers.

use super::bvh::{Bvh, Hit, Ray};
use super::Mesh;
use crate::error::{Error, Result};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Which side of a clip the volume is kept on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Keep {
    Inside,
    Outside,
}

#[derive(Debug, Clone)]
pub enum ClipShape {
    /// `[a, b, c, d]`: the plane `a x + b y + c z + d = 0`, inside where `<= 0`.
    Plane([f64; 4]),
    /// A closed mesh (every edge bounds an even number of triangles).
    Mesh(Mesh),
}

#[derive(Debug, Clone)]
pub struct Clip {
    pub shape: ClipShape,
    pub keep: Keep,
}

impl Clip {
    pub fn plane(abcd: [f64; 4], keep: Keep) -> Result<Clip> {
        let c = Clip { shape: ClipShape::Plane(abcd), keep };
        c.validate()?;
        Ok(c)
    }

    /// A clip by a closed mesh; an open one is refused (its inside is undefined).
    pub fn mesh(mesh: Mesh, keep: Keep) -> Result<Clip> {
        let c = Clip { shape: ClipShape::Mesh(mesh), keep };
        c.validate()?;
        Ok(c)
    }

    pub fn validate(&self) -> Result<()> {
        match &self.shape {
            ClipShape::Plane(p) => {
                if !p.iter().all(|v| v.is_finite()) || p[..3].iter().all(|&v| v == 0.0) {
                    return Err(Error::Scene(format!("clip plane {p:?} needs finite [a, b, c, d] with (a, b, c) != 0")));
                }
            }
            ClipShape::Mesh(m) => {
                m.validate()?;
                let open = m.open_edges();
                if open > 0 {
                    return Err(Error::format(
                        &m.source,
                        format!("a clip mesh must be closed, but {open} edges bound an odd number of triangles"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A clip ready for rays: the plane, or the mesh's hierarchy.
#[derive(Debug, Clone)]
pub(crate) enum Prepared {
    Plane { n: DVec3, d: f64, keep: Keep },
    Mesh { bvh: Bvh, keep: Keep },
}

impl Prepared {
    pub fn new(c: &Clip) -> Prepared {
        match &c.shape {
            ClipShape::Plane(p) => Prepared::Plane { n: DVec3::new(p[0], p[1], p[2]), d: p[3], keep: c.keep },
            ClipShape::Mesh(m) => {
                let tris: Vec<_> = (0..m.triangles.len()).map(|i| m.corners(i)).collect();
                Prepared::Mesh { bvh: Bvh::new(&tris), keep: c.keep }
            }
        }
    }

    /// Along `o + t d`, t > 0: whether the volume is kept just after `t = 0`, and the
    /// parameters (ascending) where that flips. `scratch` is reused between rays.
    pub fn runs(&self, o: DVec3, d: DVec3, flips: &mut Vec<f64>, scratch: &mut Vec<Hit>) -> bool {
        flips.clear();
        match *self {
            Prepared::Plane { n, d: off, keep } => {
                let (f0, fd) = (n.dot(o) + off, n.dot(d));
                let start_inside = if fd == 0.0 {
                    f0 <= 0.0
                } else {
                    let t = -f0 / fd;
                    if t > 0.0 {
                        flips.push(t);
                        f0 <= 0.0
                    } else {
                        // Crossing at or behind the origin: the side the ray runs into.
                        fd < 0.0
                    }
                };
                start_inside == (keep == Keep::Inside)
            }
            Prepared::Mesh { ref bvh, keep } => {
                bvh.all_hits(&Ray::new(o, d), 0.0, scratch);
                flips.extend(scratch.iter().map(|h| h.t));
                let start_inside = scratch.len() % 2 == 1;
                start_inside == (keep == Keep::Inside)
            }
        }
    }

    /// Whether the volume at point `p` is kept (a mesh: parity of a ray along +x).
    pub fn keeps_point(&self, p: DVec3, scratch: &mut Vec<Hit>) -> bool {
        match *self {
            Prepared::Plane { n, d, keep } => (n.dot(p) + d <= 0.0) == (keep == Keep::Inside),
            Prepared::Mesh { ref bvh, keep } => {
                bvh.all_hits(&Ray::new(p, DVec3::X), 0.0, scratch);
                (scratch.len() % 2 == 1) == (keep == Keep::Inside)
            }
        }
    }
}

/// Buffers `combined_runs` reuses from ray to ray.
#[derive(Debug, Default)]
pub(crate) struct RunScratch {
    flips: Vec<f64>,
    hits: Vec<Hit>,
    events: Vec<(f64, usize)>,
    state: Vec<bool>,
}

/// Intersects the kept sets of `clips` along `o + t d` and returns, for `t` in `(t0, t1)`,
/// whether the volume is kept at `t0+` and the flips of the combined state inside the range.
pub(crate) fn combined_runs(
    clips: &[Prepared],
    o: DVec3,
    d: DVec3,
    (t0, t1): (f64, f64),
    s: &mut RunScratch,
    out: &mut Vec<f64>,
) -> bool {
    // (t, clip) events of every clip; each clip's state starts from its own start value.
    let RunScratch { flips, hits, events, state } = s;
    events.clear();
    state.clear();
    for (i, c) in clips.iter().enumerate() {
        state.push(c.runs(o, d, flips, hits));
        events.extend(flips.iter().map(|&t| (t, i)));
    }
    events.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut kept_count = state.iter().filter(|&&k| k).count();
    let all = clips.len();
    let mut ev = events.iter().peekable();
    // Advance to t0: events at or before it set the starting state.
    while let Some(&&(t, i)) = ev.peek() {
        if t > t0 {
            break;
        }
        flip(state, &mut kept_count, i);
        ev.next();
    }
    let start = kept_count == all;
    out.clear();
    let mut cur = start;
    // Events at one t are applied together, so coincident flips of two clips cancel cleanly.
    while let Some(&&(t, _)) = ev.peek() {
        if t >= t1 {
            break;
        }
        while let Some(&&(t2, i)) = ev.peek() {
            if t2 != t {
                break;
            }
            flip(state, &mut kept_count, i);
            ev.next();
        }
        let now = kept_count == all;
        if now != cur {
            out.push(t);
            cur = now;
        }
    }
    start
}

fn flip(state: &mut [bool], kept: &mut usize, i: usize) {
    state[i] = !state[i];
    if state[i] {
        *kept += 1;
    } else {
        *kept -= 1;
    }
}
