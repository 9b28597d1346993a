//! nn-view's map built on the GPU, the host side both builders share (wgsl/skip_view.wgsl
//! dispatched by `backend::wgpu::skip_build`, and its twin `skip_view` in opencl/skip_build.cl
//! dispatched by `backend::opencl::skip_build`): the cone's parameters in f32, each rounded the
//! safe way, and the margin mu that covers the march's f32 rounding (README "Skip structures
//! built on the GPU"). Both kernels are the same march, f32 operation for f32 operation.
//!
//! Rounding. The CPU marches in f64 (distance.rs `cone_march`); a GPU value above the CPU's
//! would skip samples the CPU's map keeps, so every f32 quantity errs towards a shorter skip:
//! kappa = 2 sin(half / 2) is rounded up and widened by `KAPPA_MARGIN`, which covers the f32
//! axis's direction error (at most 2^-23) and its length error (the axis point's distance from
//! the exact one grows by at most that times t); and the march takes mu where rounding could
//! lengthen a step (skip_view.wgsl's doc). Every value the march computes is at most about
//! `M = max(cells) + 257` in size (positions, t < 255 plus a cell, radii), and a step's chain
//! has at most 15 operations, of results up to 2M; at most 3 of them are a division or a
//! length (the longest chain: rho0's length, the cell exit's division and the certified
//! step's). +, -, * are correctly rounded (2^-24 of the result) in WGSL, Vulkan and OpenCL
//! alike, and a fused a * b + c rounds once. Division and sqrt need not be: WGSL and Vulkan allow
//! 2.5 ulp for division (5 x 2^-24), sqrt "inherited from 1 / inverseSqrt" (2 ulp, then a
//! 2.5-ulp division: 9 x 2^-24) and length that of the dot product beneath it (10.5 x 2^-24),
//! OpenCL 1.2 2.5 and 3 ulp without `-cl-fp32-correctly-rounded-divide-sqrt` (not asked for);
//! `APPROX_OP_ERROR` = 2^-20 covers each. So a step errs by at most
//! (12 x 2^-24 + 3 x 2^-20) x 2M = 122 x 2^-24 x M on any conformant device, and
//! mu = 244 x 2^-24 x M, plus 2^-14 for the constants and the subnormals a device may flush, is
//! twice that (0.0042 cells at 33^3, 0.018 at 1024^3). What it costs: a cell where a march ends
//! within mu above an integer. The result is floor(t - mu), so only such a march loses a cell
//! against the CPU's, where both walk the same cells. The walks can part: a CPU axis point
//! exactly on a cell face is a hair before it on the GPU, in the neighbouring cell, whose omni
//! radius may be larger or smaller; the GPU's march is as valid from there and can go further or
//! stop sooner (tests/gpu_skip_build.rs bounds how often, and audits).
//!
//! lavapipe and PoCL round division and sqrt correctly too, so there the margin is about 8
//! times what they need: it is sized for the GPUs the maps are built on in use, whose division
//! and sqrt are approximations. The OpenCL kernel compiles with `FP_CONTRACT OFF` and no
//! fast-math option.

use crate::skip::distance::cone_octant;

/// Widening of kappa for the f32 axis (module doc).
pub const KAPPA_MARGIN: f64 = 1e-6;

/// How far a correctly rounded f32 operation (+, -, *) errs, relative to its result.
const EXACT_OP_ERROR: f64 = 1.0 / (1u64 << 24) as f64;

/// The most a division or a length may err, relative to its result, on a conformant WGSL,
/// Vulkan or OpenCL 1.2 device, where neither need be correctly rounded (module doc).
const APPROX_OP_ERROR: f64 = 1.0 / (1u64 << 20) as f64;

/// The view stage's parameters for a cone (unit axis in index space, half-angle in radians) on
/// a grid of `cells`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewStage {
    pub axis: [f32; 3],
    pub kappa: f32,
    pub mu: f32,
    /// The octant holding the whole cone, whose map raises the march's (distance.rs).
    pub octant: Option<usize>,
}

/// The smallest f32 at least `x` (x >= 0).
fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f32::from_bits(f.to_bits() + 1)
    } else {
        f
    }
}

impl ViewStage {
    pub fn new(cells: [u32; 3], axis: [f64; 3], half: f64) -> ViewStage {
        let len = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let a = axis.map(|x| x / len);
        let kappa = 2.0 * (half.min(std::f64::consts::PI) / 2.0).sin();
        let m = *cells.iter().max().unwrap_or(&1) as f64 + 257.0;
        ViewStage {
            axis: a.map(|x| x as f32),
            kappa: f32_up(kappa + KAPPA_MARGIN),
            // Twice the worst step error, (12 exact + 3 approximate operations) x 2M (module doc).
            mu: f32_up(2.0 * (12.0 * EXACT_OP_ERROR + 3.0 * APPROX_OP_ERROR) * 2.0 * m + 1.0 / 16384.0),
            octant: cone_octant(a, half),
        }
    }

    /// (cone, cone_margin) of wgpu's `SkipBuildParams` (the OpenCL kernel takes the fields as
    /// scalar arguments).
    pub fn params(&self) -> ([f32; 4], [f32; 4]) {
        let [x, y, z] = self.axis;
        ([x, y, z, self.kappa], [self.mu, self.octant.is_some() as u32 as f32, 0.0, 0.0])
    }
}
