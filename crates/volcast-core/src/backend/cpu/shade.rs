//! The reference's lighting and iso-surface rules (model sections 8 and 9, docs/LIGHTING.md) in
//! f64: the gradient (central differences of the reconstructed field, or the precomputed
//! per-voxel variant interpolated), the viewer-facing normal, Blinn-Phong over the scene's
//! lights, and the bisection of an iso bracket. Twins: `wgsl/shade.wgsl`, `opencl/shade.h`
//! (same function names).

use super::Context;
use crate::scene::lighting::ISO_TOLERANCE;
use crate::scene::{Gradient, Shading, WorldLight};
use glam::DVec3;

/// What a lit frame needs, fixed per frame.
pub(super) struct Lighting {
    pub shading: Shading,
    pub lights: Vec<WorldLight>,
    /// Central differences' half-widths `h = scale * spacing` (world units), per axis.
    pub h: DVec3,
    /// The normal's view bias `eps = 1e-3 / dref`.
    pub eps: f64,
}

impl Lighting {
    pub fn of(scene: &crate::scene::Scene) -> Option<Lighting> {
        let shading = scene.shading_in_force()?;
        let vol = &scene.volume;
        let h = DVec3::from_array(vol.spacing) * vol.world_scale();
        Some(Lighting { shading, lights: scene.world_lights(), h, eps: 1e-3 / vol.reference_length() })
    }
}

impl Context<'_> {
    /// g(x), the gradient of normalised s in world units, by the scene's variant.
    pub(super) fn gradient(&self, lit: &Lighting, x: DVec3) -> DVec3 {
        match lit.shading.gradient {
            Gradient::Central => self.gradient_central(lit.h, x),
            Gradient::Precomputed => self.gradient_precomputed(lit.h, x),
        }
    }

    /// Model section 8: `g_a(x) = (s(x + h_a e_a) - s(x - h_a e_a)) / (2 h_a)`, s reconstructed
    /// with clamp to edge (so outside the box the field is the face's).
    pub(super) fn gradient_central(&self, h: DVec3, x: DVec3) -> DVec3 {
        let axis = |a: usize| {
            let mut e = DVec3::ZERO;
            e[a] = h[a];
            (self.march_sample(x + e) - self.march_sample(x - e)) / (2.0 * h[a])
        };
        DVec3::new(axis(0), axis(1), axis(2))
    }

    /// Normalised s of voxel (i, j, k) (no interpolation).
    fn voxel_s(&self, i: u32, j: u32, k: u32) -> f64 {
        self.scene.window.normalize(self.scene.volume.at(i, j, k))
    }

    /// The precomputed variant's value at a voxel centre, in s per index step along each axis:
    /// `(s[i+1] - s[i-1]) / (i+1 - (i-1))` with neighbour indices clamped to the grid (a
    /// distance of 1 at a border, 0 on a one-voxel axis, whose gradient is 0).
    pub fn voxel_gradient_index(&self, c: [u32; 3]) -> DVec3 {
        let n = self.scene.volume.dims;
        let mut g = DVec3::ZERO;
        for a in 0..3 {
            let lo = c[a].saturating_sub(1);
            let hi = (c[a] + 1).min(n[a] - 1);
            if hi == lo {
                continue;
            }
            let (mut p, mut q) = (c, c);
            p[a] = hi;
            q[a] = lo;
            g[a] = (self.voxel_s(p[0], p[1], p[2]) - self.voxel_s(q[0], q[1], q[2])) / (hi - lo) as f64;
        }
        g
    }

    /// The precomputed variant at x: the per-voxel gradients interpolated trilinearly like the
    /// values (section 2, clamp to edge), then divided by the world size of an index step.
    pub(super) fn gradient_precomputed(&self, h: DVec3, x: DVec3) -> DVec3 {
        let (i0, i1, f) = self.cell_of(x);
        let g = |a: usize, b: usize, c: usize| {
            let pick = |s: usize, ax: usize| if s == 0 { i0[ax] } else { i1[ax] };
            self.voxel_gradient_index([pick(a, 0), pick(b, 1), pick(c, 2)])
        };
        let lerp = |a: DVec3, b: DVec3, t: f64| a + (b - a) * t;
        let x00 = lerp(g(0, 0, 0), g(1, 0, 0), f[0]);
        let x10 = lerp(g(0, 1, 0), g(1, 1, 0), f[0]);
        let x01 = lerp(g(0, 0, 1), g(1, 0, 1), f[0]);
        let x11 = lerp(g(0, 1, 1), g(1, 1, 1), f[0]);
        lerp(lerp(x00, x10, f[1]), lerp(x01, x11, f[1]), f[2]) / h
    }

    /// Lit colour of a sample or surface point of colour `rgb` at `x` on a ray of direction `d`
    /// (model section 8): `rgb (ka + kd sum c max(n.l, 0)) + ks sum w c spec`, not clamped.
    pub(super) fn shade(&self, lit: &Lighting, rgb: DVec3, x: DVec3, d: DVec3) -> DVec3 {
        let v = -d;
        let n = shade_normal(self.gradient(lit, x), v, lit.eps);
        blinn_phong(&lit.shading, &lit.lights, rgb, x, n, v)
    }

    /// Bisection of an iso bracket `[lo, hi]` whose ends lie on opposite sides of `value`
    /// (`side_lo`: `s(lo) >= value`) until it is at most ISO_TOLERANCE wide; the hit is the
    /// final bracket's midpoint. Only the sides of the points tried decide, so a bracket whose
    /// end the march skipped to (its side known, its value not) refines exactly as unskipped.
    pub(super) fn iso_refine(&self, o: DVec3, d: DVec3, mut lo: f64, mut hi: f64, side_lo: bool, value: f64) -> f64 {
        // `[render] iso_refine = n`: n steps, as the GPUs take them; else to the tolerance.
        let mut steps = self.scene.iso_refine.unwrap_or(u32::MAX);
        while hi - lo > ISO_TOLERANCE && steps > 0 {
            steps -= 1;
            let m = 0.5 * (lo + hi);
            if m <= lo || m >= hi {
                break;
            }
            if (self.march_sample(o + d * m) >= value) == side_lo {
                lo = m;
            } else {
                hi = m;
            }
        }
        0.5 * (lo + hi)
    }
}

/// The viewer-facing normal: `m = -g`, flipped to face `v`, then `normalize(m + eps v)`; it is
/// `v` where the field is flat and never degenerate (`|m + eps v| >= eps`).
pub fn shade_normal(g: DVec3, v: DVec3, eps: f64) -> DVec3 {
    let mut m = -g;
    if m.dot(v) < 0.0 {
        m = -m;
    }
    (m + eps * v).normalize()
}

/// Blinn-Phong of the thesis's Cg listing over `lights` at `x` with normal `n` and view vector
/// `v`; a light's specular term is 0 where `n . l <= 0`, and a point light at `x` lights nothing.
pub fn blinn_phong(sh: &Shading, lights: &[WorldLight], rgb: DVec3, x: DVec3, n: DVec3, v: DVec3) -> DVec3 {
    let mut diffuse = DVec3::ZERO;
    let mut specular = DVec3::ZERO;
    for light in lights {
        let Some((l, c, w)) = light.at(x) else { continue };
        let nl = n.dot(l);
        if nl > 0.0 {
            diffuse += c * nl;
            // l + v is never zero here: n . l > 0 while n . v > 0.
            let hv = (l + v).normalize();
            specular += w * c * n.dot(hv).max(0.0).powf(sh.shininess);
        }
    }
    rgb * (DVec3::splat(sh.ambient) + sh.diffuse * diffuse) + sh.specular * specular
}
