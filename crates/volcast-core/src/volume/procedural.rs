//! Procedural volumes for tests and the demo: no data files needed.
//!
//! Each is sampled at voxel centres over the cube [-1, 1]^3, stored as f32 in [0, 1], and carries
//! the natural window [0, 1] so that its normalisation does not depend on the sampled extremes.

use super::{Volume, VoxelData, Window, MAX_VOXELS};
use crate::error::{Error, Result};
use std::path::Path;

/// The phantoms a scene may name in `[volume] phantom = "..."`.
pub const PHANTOMS: &[&str] = &["sphere", "marschner-lobb", "shepp-logan"];

/// Largest phantom, in voxels: 2^30 (1024^3). A phantom is sampled on one core (about a minute
/// at this size) and held as f32 (4 GiB), so a larger size is a typo, not a test volume; the
/// general `MAX_VOXELS` bounds the arithmetic too. Checked before anything is allocated.
pub const MAX_PHANTOM_VOXELS: u64 = 1 << 30;
const _: () = assert!(MAX_PHANTOM_VOXELS <= MAX_VOXELS);

/// Builds phantom `name` with `size^3` voxels.
pub fn phantom(name: &str, size: [u32; 3]) -> Result<Volume> {
    phantom_antialiased(name, size, 1)
}

/// Largest `antialias` (sub-samples per axis and voxel).
pub const MAX_ANTIALIAS: u32 = 8;

/// Phantom `name` with each voxel the mean of `sub`^3 point samples spread evenly over the
/// voxel (1: the voxel centre alone): the partial volumes a scanner records. Shepp-Logan is
/// piecewise constant: point samples put its 2-voxel skull on a staircase, which a TF band
/// between two of its intensities shows as concentric rings whatever the step or filter
/// (docs/ACCURACY.md section 6); averaged voxels make the staircase a ramp and the rings faint.
pub fn phantom_antialiased(name: &str, size: [u32; 3], sub: u32) -> Result<Volume> {
    let f: fn([f64; 3]) -> f64 = match name {
        "sphere" => sphere_field,
        "marschner-lobb" => marschner_lobb_field,
        "shepp-logan" => shepp_logan_field,
        _ => return Err(Error::Scene(format!("unknown phantom {name:?}; known phantoms: {}", PHANTOMS.join(", ")))),
    };
    if !(1..=MAX_ANTIALIAS).contains(&sub) {
        return Err(Error::Scene(format!("[volume] antialias = {sub}: give 1 to {MAX_ANTIALIAS} sub-samples per axis")));
    }
    if sub == 1 {
        return from_fn(name, size, f);
    }
    // Voxel centre c, half a voxel h = 1 / n: sub-samples at c + h (2 a + 1 - sub) / sub.
    let h = size.map(|n| 1.0 / n as f64);
    let offs = |a: u32, axis: usize| h[axis] * (2.0 * a as f64 + 1.0 - sub as f64) / sub as f64;
    let n3 = (sub * sub * sub) as f64;
    from_fn(name, size, |p| {
        let mut sum = 0.0;
        for c in 0..sub {
            for b in 0..sub {
                for a in 0..sub {
                    sum += f([p[0] + offs(a, 0), p[1] + offs(b, 1), p[2] + offs(c, 2)]).clamp(0.0, 1.0);
                }
            }
        }
        sum / n3
    })
}

/// Samples `f` at voxel centres of `[-1, 1]^3`.
pub fn from_fn(name: &str, size: [u32; 3], f: impl Fn([f64; 3]) -> f64) -> Result<Volume> {
    if size.contains(&0) {
        return Err(Error::Scene(format!("phantom {name:?}: size {size:?} has a zero axis")));
    }
    let n = size.iter().try_fold(1u64, |acc, &d| acc.checked_mul(d as u64));
    let n = match n {
        Some(n) if n <= MAX_PHANTOM_VOXELS => n as usize,
        _ => {
            let count = n.map_or("over 2^64".to_string(), |n| n.to_string());
            return Err(Error::Scene(format!(
                "phantom {name:?}: size {size:?} is too large: {count} voxels, over the limit of {MAX_PHANTOM_VOXELS} (1024^3)"
            )));
        }
    };
    let mut data = Vec::new();
    data.try_reserve_exact(n)
        .map_err(|_| Error::Scene(format!("phantom {name:?}: cannot allocate {} bytes for size {size:?}", n * 4)))?;
    let c = |i: u32, n: u32| (i as f64 + 0.5) / n as f64 * 2.0 - 1.0;
    for k in 0..size[2] {
        for j in 0..size[1] {
            for i in 0..size[0] {
                data.push(f([c(i, size[0]), c(j, size[1]), c(k, size[2])]).clamp(0.0, 1.0) as f32);
            }
        }
    }
    let mut v = Volume::new(Path::new(name), size, [1.0; 3], VoxelData::F32(data))?;
    v.name = format!("phantom:{name}");
    v.natural_window = Window { lo: 0.0, hi: 1.0 };
    Ok(v)
}

/// A radial ramp: 1 at the centre falling linearly to 0 at radius 0.9.
fn sphere_field(p: [f64; 3]) -> f64 {
    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    1.0 - r / 0.9
}

/// Marschner and Lobb's test signal (1994), f_M = 6, alpha = 0.25, in [0, 1].
fn marschner_lobb_field(p: [f64; 3]) -> f64 {
    use std::f64::consts::PI;
    const FM: f64 = 6.0;
    const ALPHA: f64 = 0.25;
    let r = (p[0] * p[0] + p[1] * p[1]).sqrt();
    let rho_r = (2.0 * PI * FM * (PI * r / 2.0).cos()).cos();
    (1.0 - (PI * p[2] / 2.0).sin() + ALPHA * (1.0 + rho_r)) / (2.0 * (1.0 + ALPHA))
}

/// One ellipsoid of the phantom: added intensity, semi-axes, centre, rotation about z (deg).
struct Ellipsoid {
    value: f64,
    axes: [f64; 3],
    centre: [f64; 3],
    phi_deg: f64,
}

/// The 3-D Shepp-Logan head phantom with the contrast-enhanced ("modified") intensities, so that
/// the inner structures are visible in [0, 1].
const SHEPP_LOGAN: [Ellipsoid; 10] = [
    Ellipsoid { value: 1.0, axes: [0.69, 0.92, 0.81], centre: [0.0, 0.0, 0.0], phi_deg: 0.0 },
    Ellipsoid { value: -0.8, axes: [0.6624, 0.874, 0.78], centre: [0.0, -0.0184, 0.0], phi_deg: 0.0 },
    Ellipsoid { value: -0.2, axes: [0.11, 0.31, 0.22], centre: [0.22, 0.0, 0.0], phi_deg: -18.0 },
    Ellipsoid { value: -0.2, axes: [0.16, 0.41, 0.28], centre: [-0.22, 0.0, 0.0], phi_deg: 18.0 },
    Ellipsoid { value: 0.1, axes: [0.21, 0.25, 0.41], centre: [0.0, 0.35, -0.15], phi_deg: 0.0 },
    Ellipsoid { value: 0.1, axes: [0.046, 0.046, 0.05], centre: [0.0, 0.1, 0.25], phi_deg: 0.0 },
    Ellipsoid { value: 0.1, axes: [0.046, 0.046, 0.05], centre: [0.0, -0.1, 0.25], phi_deg: 0.0 },
    Ellipsoid { value: 0.1, axes: [0.046, 0.023, 0.05], centre: [-0.08, -0.605, 0.0], phi_deg: 0.0 },
    Ellipsoid { value: 0.1, axes: [0.023, 0.023, 0.02], centre: [0.0, -0.606, 0.0], phi_deg: 0.0 },
    Ellipsoid { value: 0.1, axes: [0.023, 0.046, 0.02], centre: [0.06, -0.605, 0.0], phi_deg: 0.0 },
];

fn shepp_logan_field(p: [f64; 3]) -> f64 {
    SHEPP_LOGAN
        .iter()
        .filter(|e| {
            let (s, c) = e.phi_deg.to_radians().sin_cos();
            let d = [p[0] - e.centre[0], p[1] - e.centre[1], p[2] - e.centre[2]];
            let x = c * d[0] + s * d[1];
            let y = -s * d[0] + c * d[1];
            let z = d[2];
            (x / e.axes[0]).powi(2) + (y / e.axes[1]).powi(2) + (z / e.axes[2]).powi(2) <= 1.0
        })
        .map(|e| e.value)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn antialiased_phantom_averages_its_voxel_and_keeps_constant_regions() {
        // A constant region stays exact; a voxel straddling the sphere's edge holds a value
        // between its neighbours; sub = 1 is the point-sampled phantom.
        let point = phantom("shepp-logan", [32, 32, 32]).unwrap();
        let smooth = phantom_antialiased("shepp-logan", [32, 32, 32], 4).unwrap();
        assert_eq!(phantom_antialiased("shepp-logan", [32, 32, 32], 1).unwrap().data, point.data);
        let (VoxelData::F32(p), VoxelData::F32(s)) = (&point.data, &smooth.data) else { panic!("f32 phantoms") };
        let centre = 16 + 32 * (16 + 32 * 16);
        assert!((s[centre] - 0.2).abs() < 1e-6, "brain intensity at the centre: {}", s[centre]);
        let mixed = s.iter().filter(|v| **v > 0.21 && **v < 0.99 && ((**v * 10.0).round() - **v * 10.0).abs() > 0.05).count();
        let mixed_point =
            p.iter().filter(|v| **v > 0.21 && **v < 0.99 && ((**v * 10.0).round() - **v * 10.0).abs() > 0.05).count();
        assert!(mixed > 100 && mixed_point == 0, "partial volumes: {mixed} averaged, {mixed_point} point-sampled");
        assert!(phantom_antialiased("sphere", [4, 4, 4], 0).is_err());
        assert!(phantom_antialiased("sphere", [4, 4, 4], MAX_ANTIALIAS + 1).is_err());
    }

    #[test]
    fn marschner_lobb_stays_in_unit_range_and_peaks_near_one() {
        let v = phantom("marschner-lobb", [41, 41, 41]).unwrap();
        assert!(v.range[0] >= 0.0 && v.range[1] <= 1.0);
        // The analytic maximum is 1 at z = -1, r = 0; the sampled grid gets within 5 %.
        assert!(v.range[1] > 0.95, "max {}", v.range[1]);
    }

    #[test]
    fn shepp_logan_centre_is_brain_intensity() {
        // At the origin the outer (1.0) and inner (-0.8) ellipsoids overlap: 0.2.
        assert!((shepp_logan_field([0.0, 0.0, 0.0]) - 0.2).abs() < 1e-12);
        assert_eq!(shepp_logan_field([0.99, 0.99, 0.99]), 0.0);
    }

    #[test]
    fn unknown_phantom_is_a_clear_error() {
        let e = phantom("teapot", [4, 4, 4]).unwrap_err().to_string();
        assert!(e.contains("teapot") && e.contains("sphere"), "{e}");
    }
}
