//! Every image and depth tolerance of the tests, each defined once, named for the two renderers
//! (or the renderer and the closed form) it bounds, with why the bound has its size.
//!
//! Image bounds are in linear 0..1 units of the per-pixel difference (the largest |a - b| over
//! r, g, b): `mean` over the pixels, `max` at any pixel, `p99` the 99th percentile. Depth bounds
//! are in world units (the scenes are ~1 across). A test that needs a looser bound gets a new
//! constant here with its reason; none may loosen an existing one.

use volcast::compare::Tolerance;

// ------------------------------------------------------------ a GPU backend against the CPU

/// Any GPU backend (wgpu compute, fragment, OpenCL) against the f64 CPU reference, exact filter
/// (eight loads blended in f32), on the ordinary scenes (64^2 to 96^2, generic view angles):
/// what differs is only the f32 ray setup and the 4096-entry TF table (up to ~1e-4 at a TF kink
/// between two entries, hence `max`). Through geometry (tests/common/geometry.rs,
/// geometry_passes.rs) the piece boundaries also move with the f32 depths (~1e-6), which changes
/// a pixel far less. Used by agreement.rs and the geometry image checks.
pub const GPU_CPU_EXACT_TOL: Tolerance = Tolerance { mean: 2e-6, max: 1e-4, p99: 2e-5 };

/// Any GPU backend against the CPU reference, hardware filter: the texture unit's trilinear
/// weights are fixed point (8 fractional bits on lavapipe and NVIDIA), which moves each sample
/// by up to 1/512 voxel. agreement.rs. Measured on lavapipe (compute and fragment) and PoCL, the
/// phantoms and the shared volumes at 64^2: mean 2.1e-4 (bucky), max 3.3e-3 and p99 1.7e-3
/// (engine) at the worst, so the bound is 3-5x what the fixed-point weights did there.
pub const GPU_CPU_HARDWARE_TOL: Tolerance = Tolerance { mean: 1e-3, max: 1e-2, p99: 5e-3 };

/// A GPU backend against the CPU reference, exact filter, on the numerically hard cases of
/// hard_cases.rs (axis-parallel rays, rays through edges and corners, the camera on a face,
/// 1-voxel-thin volumes, extreme spacings): f32 ray setup is ill-conditioned there, so the
/// bound is 2.5x `GPU_CPU_EXACT_TOL`'s mean and p99 and 2x its max.
pub const HARD_CASES_EXACT_TOL: Tolerance = Tolerance { mean: 5e-6, max: 2e-4, p99: 5e-5 };

/// A GPU backend's multi-pass frame with each skip mode against the CPU's, exact filter, on
/// skip_safety.rs's sparse Marschner-Lobb scene (48^2): as `GPU_CPU_EXACT_TOL`, plus the f32/f64
/// flips of a sample count, a termination test or a skip length that lies within rounding of an
/// integer, which move a few rays by a pass's worth; the bound is `HARD_CASES_EXACT_TOL`'s value.
pub const SKIP_MULTIPASS_CPU_TOL: Tolerance = Tolerance { mean: 5e-6, max: 2e-4, p99: 5e-5 };

/// OpenCL against the CPU reference at the same step, exact filter (opencl_backend.rs; it also
/// bounds OpenCL against wgpu). Sample positions and counts are the same on both sides (a ray
/// whose f32 count is one higher adds a segment of ~zero length), so what is left is f32
/// rounding along the ray and the baked TF (4096 entries; at a TF kink between two entries the
/// table is off by up to ~1e-4 for samples within one entry of the kink). Measured on PoCL 3.1,
/// 64x64, all three modes: mean <= 3e-8, p99 <= 2e-7, max <= 1e-5; llvmpipe's wgpu against the
/// CPU is within the same bounds. `mean`: f32 rounding only (~30x the PoCL value); `p99`: the
/// few pixels whose samples straddle a TF kink; `max`: the TF bake error at a kink, with room.
/// A half-voxel offset or a wrong normalisation moves the mean by > 1e-3.
pub const OPENCL_CPU_EXACT_TOL: Tolerance = Tolerance { mean: 1e-6, max: 2e-4, p99: 1e-5 };

/// OpenCL against the CPU reference, hardware filter (opencl_backend.rs, and gpu_geometry.rs
/// through geometry). PoCL blends in f32 (so it matches like the exact filter), but GPU texture
/// units blend with 8-bit fractional weights: an error in s up to ~1/512 of a voxel-to-voxel
/// step per axis (sphere phantom at 32^3: ~4e-4), times the TF's slope (<= 1.8 here). Measured
/// on an H100 (NVIDIA OpenCL 3.0, driver 580): mean <= 6.4e-6, p99 <= 1.2e-4, max <= 4.9e-4
/// (mip); the bound leaves ~10x.
pub const OPENCL_CPU_HARDWARE_TOL: Tolerance = Tolerance { mean: 1e-4, max: 5e-3, p99: 1e-3 };

/// wgpu against the CPU reference through geometry, hardware filter (gpu_geometry.rs): lavapipe
/// filters with 8-bit weights, which `OPENCL_CPU_HARDWARE_TOL` cannot hold (measured on
/// lavapipe: mean 2.6e-4, p99 1.3e-3), so wgpu keeps the bound it always had (the value of
/// volcast's `CROSSCHECK_HARDWARE_TOL`).
pub const WGPU_GEOMETRY_HARDWARE_TOL: Tolerance = Tolerance { mean: 2e-3, max: 5e-2, p99: 1e-2 };

/// Any GPU backend against the CPU reference, exact filter, on rays of ~130,000 samples
/// (long_rays.rs): f32 sample positions along a ray of that length drift by ~1e-7 world units,
/// and the X-ray sum adds as many f32 terms (PoCL: 3.4e-5 mean, 6.9e-5 max), so about 1e-4 of
/// the 0..1 value; a ray cut at half its samples is off by > 1e-2.
pub const LONG_RAY_TOL: Tolerance = Tolerance { mean: 1e-4, max: 5e-4, p99: 5e-4 };

// ------------------------------------------------------------ two GPU paths, or one path twice

/// wgpu against OpenCL through geometry, exact filter (gpu_geometry.rs): each is within
/// `GPU_CPU_EXACT_TOL` of the CPU and both run the same f32 program, so they agree at least as
/// closely.
pub const GPU_PAIR_GEOMETRY_TOL: Tolerance = GPU_CPU_EXACT_TOL;

/// wgpu's compute ray caster against its fragment-shader twin, same device, same WGSL
/// functions at the same sample positions (fragment.rs): the images differ only where a
/// compiler contracts a multiply-add differently in the two stages (lavapipe gives
/// bit-identical images).
pub const FRAGMENT_COMPUTE_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-4, p99: 1e-5 };

/// One backend, each skip mode against `none`, with or without geometry (skip_safety.rs,
/// geometry_passes.rs): skipped samples have opacity exactly 0 and the pieces are the same, so
/// C and T are unchanged by them; images agree to the last bit except where a compiler reorders
/// float arithmetic between two different kernels (single-pass vs main-pass loop): a few ulps
/// of the 0..1 value.
pub const SKIP_VS_NONE_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-5, p99: 2e-6 };

/// nn-view's map built on the GPU (f32 cone march with rounding margins, crates/volcast-core/src/skip/gpu_view.rs;
/// wgpu and OpenCL) against the CPU's f64 map for the same cone (gpu_skip_build.rs): equal at
/// least at this fraction of cells. A GPU value falls one short where the CPU's march ends
/// within the margin mu (0.0042 cells at 33^3, sized for devices whose division and sqrt err by
/// a few ulp) above an integer, or where its shortened steps land in another cell. Measured on
/// lavapipe and PoCL alike (the same maps), over 3 volumes x 3 cones: 0.958 at the least (u8
/// blobs, a cone across two zero planes, whose marches often end just above an integer), all
/// cells on the phantom's octant cone, 0.990 over all 233013 cells.
pub const VIEW_MAP_GPU_CPU_EQUAL_FRACTION: f64 = 0.95;

/// The fraction of cells where the GPU's nn-view map may fall more than one short of the CPU's
/// (gpu_skip_build.rs): where the two walks part (see the next constant) the GPU's may stall
/// sooner. Measured on lavapipe and PoCL alike: 3.6e-3 at the most (bucky, octant cone, 107 of
/// 29791), none on 5 of the 9 cases. Bounded so a march that stalls systematically fails.
pub const VIEW_MAP_GPU_FAR_BELOW_CPU_FRACTION: f64 = 8e-3;

/// The fraction of cells where the GPU's nn-view map may exceed the CPU's (gpu_skip_build.rs),
/// each such map also passing the brute-force audit. Why any: the two marches are equally valid
/// but not the same walk. The GPU's steps are shortened by mu, so where the CPU's axis point
/// lands exactly on a cell face the GPU's lies a hair before it, in the neighbouring cell, whose
/// omni radius can be larger, and from there the march may go on where the CPU's stalled
/// (measured on lavapipe and PoCL alike: 3.0e-3 at the most, bucky, orthographic view, 89 cells
/// of 29791; 1.7e-3 on the phantom's orthographic view; none on 4 of the 9 cases). Bounded so a
/// systematic overshoot still fails.
pub const VIEW_MAP_GPU_ABOVE_CPU_FRACTION: f64 = 6e-3;

/// OpenCL's multi-pass frame through layers and a clip against its single-pass frame, exact
/// filter (opencl_geometry.rs): the same pieces and samples in other launches; only float
/// rounding of the two kernels differs, ~1e-6 at a pixel.
pub const OPENCL_MULTI_VS_SINGLE_GEOMETRY_TOL: Tolerance = Tolerance { mean: 1e-7, max: 1e-6, p99: 1e-6 };

/// Two CPU renders of the same values, one scaled by 1e308 (hostile_values.rs): only f64
/// rounding differs, then the f32 of the frame.
pub const RESCALE_CPU_TOL: Tolerance = Tolerance { mean: 1e-7, max: 1e-6, p99: 1e-6 };

/// Two GPU renders of the same values, one scaled by 1e308 (hostile_values.rs): f32 texels of
/// the data's halves against the plain ones, a few f32 ulps of s.
pub const RESCALE_GPU_TOL: Tolerance = Tolerance { mean: 1e-5, max: 1e-4, p99: 5e-5 };

// ------------------------------------------------------------ the CPU against closed forms

/// A CPU image against a closed form evaluated in f64 (geometry.rs): the reference's f64
/// rounding over ~100 samples (~1e-14) plus the f32 output (half an ulp, <= 6e-8); inputs that
/// come from other f32 images (C and T of a volume-only render) add a few ulps more.
pub const CPU_ANALYTIC_TOL: Tolerance = Tolerance { mean: 1e-7, max: 1e-6, p99: 5e-7 };

/// The CPU image before and after a layer moves by 2^-30 (~1e-9) world units (geometry.rs): one
/// piece boundary moves by as much, so the pixel changes by that times the TF slope and opacity
/// gradients, far below these bounds (a rule that dropped or doubled a partial piece would jump
/// by ~1e-2).
pub const LAYER_CONTINUITY_TOL: Tolerance = Tolerance { mean: 1e-8, max: 1e-6, p99: 1e-7 };

// ------------------------------------------------------------ layer depths

/// GPU peel depths against the CPU's `to_gpu` depths, in world units: f32 ray setup, f32
/// vertices and f32 edge functions against f64, i.e. ~1e-6 of the O(1) distance from the GPU
/// ray's origin; more at grazing incidence, where a crossing's depth is ill-conditioned. A
/// missed or mis-ordered surface is off by >= 1e-2. One bound for every peel: wgsl/peel.wgsl is
/// the f32 twin of opencl/peel.cl, and wgpu's raster peel (wgpu_geometry.rs) takes the exact t
/// of each fragment's own triangle plane in f32, not the interpolated depth.
pub const PEEL_DEPTH_TOL: Tolerance = Tolerance { mean: 1e-6, max: 1e-4, p99: 1e-5 };

// ------------------------------------------------------------ lighting and iso-surfaces

/// A GPU backend's lit composite against the CPU, exact filter (lighting.rs): as
/// `GPU_CPU_EXACT_TOL`, plus the gradient's f32 rounding: six f32 samples differenced over one
/// voxel divide the samples' rounding (~1e-7) by 2h (~1/30 world units at 33^3), ~1e-5 in g
/// whose size is O(10), so ~1e-6 in the normal, and the precomputed variant's storage
/// (rgba16float on wgpu: 11 bits, ~5e-4 relative in g). Measured on lavapipe and PoCL (the
/// sparse Marschner-Lobb scene and four shared volumes at 48^2): central gradients mean
/// <= 5e-7, p99 <= 9e-6, max <= 7.4e-5; wgpu's f16 precomputed gradients mean 1.2e-5, p99
/// 8.2e-5, max 1.6e-4. The bound leaves ~4x over the f16 store.
pub const LIT_GPU_CPU_EXACT_TOL: Tolerance = Tolerance { mean: 5e-5, max: 1e-3, p99: 4e-4 };

/// The same, hardware filter: the fixed-point filter moves each of the six gradient samples by
/// up to 1/512 voxel, which changes a difference over one voxel by up to ~1/256 of the local
/// slope change: the normal moves by a degree or so where the field curves (measured on
/// lavapipe, the engine lit by two lights: mean 1.4e-4, max 9e-3; PoCL's half-float gradient
/// image: max 1.2e-2 at one pixel).
pub const LIT_GPU_CPU_HARDWARE_TOL: Tolerance = Tolerance { mean: 1e-3, max: 5e-2, p99: 1e-2 };

/// An iso frame of a GPU backend against the CPU, exact filter (iso.rs, accuracy.rs): colours.
/// Away from silhouettes the hit moves by the f32 bisection's rounding (~1e-7) and the normal by
/// the gradient's f32 rounding (as `LIT_GPU_CPU_EXACT_TOL`). Measured on lavapipe (compute and
/// fragment) and PoCL (the hard cases and four shared volumes at 40^2, accuracy.rs's jittered
/// and coarse-refinement spheres): mean <= 1.2e-5, p99 <= 8.8e-5, max <= 1.9e-4 (bucky, wgpu's
/// f16 precomputed gradients, as `LIT_GPU_CPU_EXACT_TOL`'s worst case); the tangent-ray case's
/// max is 2e-6, as no ray finds a surface in one backend only. `max` bounds every pixel: ~5x the
/// f16 gradients' worst, the bound `LIT_GPU_CPU_EXACT_TOL` gives the same store. A device on
/// which a tangent ray does flip exceeds it by a whole colour step and needs its own constant
/// (such hits' depths are bounded by `compare::hit_mismatch_bound`).
pub const ISO_GPU_CPU_EXACT_TOL: Tolerance = Tolerance { mean: 1e-4, max: 1e-3, p99: 1e-3 };

/// The same, hardware filter: the fixed-point filter moves the field by up to 1/512 voxel of
/// its local change, the hit by as much over the field's slope along the ray, and the normal by
/// a few degrees where the field curves; a silhouette pixel can flip, i.e. find the surface in
/// one backend and what lies behind it in the other. Measured on lavapipe (compute and
/// fragment alike): mean 8.1e-4, p99 7.7e-3, max 0.30 (engine; bucky 0.26), each max one
/// flipped pixel; PoCL, which blends in f32, max 1.9e-5. `max` bounds such a flip by the
/// contrast of these scenes' lit surfaces against what lies behind them (0.30 at most here):
/// 0.4, where a wrong normal or a hit far off at a flip would reach the full 0..1 range.
pub const ISO_GPU_CPU_HARDWARE_TOL: Tolerance = Tolerance { mean: 3e-3, max: 0.4, p99: 3e-2 };

/// Iso hit depth against the sphere phantom's analytic chord, world units (iso.rs), at 64^3,
/// within 0.8 R of the centre: trilinear interpolation of the cone field 1 - r / 0.9
/// under-estimates it by up to h^2 / (8 r) per transverse axis (h = 1/32 of the cube, r = 0.45:
/// ~2.7e-4 of the cube for two axes, ~1.4e-4 world in radius), which the ray's incidence
/// stretches along t by up to 1 / cos = 1.67; plus refinement (1e-9 on the CPU, f32 on the
/// GPUs: ~2e-7 at t ~ 2). Measured 4.2e-4 on the CPU; a hit one bracket off is off by 4e-3.
pub const ISO_DEPTH_ANALYTIC: f64 = 1e-3;

/// An iso pixel against a closed form of its lit colour (iso.rs): the normal of the
/// reconstructed sphere (interpolation and central differences over one voxel) against the
/// radial one with the model's view bias, ~1e-3 of the cosine at 64^3 (measured 1.3e-3 on the
/// CPU at the edge of the checked disc), plus f32 output. Without the bias (a wrong `eps`) the
/// error is 1.7e-2.
pub const ISO_SHADING_ANALYTIC: f64 = 5e-3;

// ------------------------------------------------------------ the viewer's PNGs

/// `volcast view`'s screenshot against `volcast render` of the scene file the viewer saved
/// (cli.rs, view tests), in 8-bit levels: the same backend renders the same resolved scene (every
/// f64 is written in shortest round-trip form), so the PNGs are identical; any level of
/// difference means the saved file does not reproduce the viewer's state.
pub const VIEWER_SAVED_SCENE_PNG_LEVELS: i32 = 0;

/// Two viewer screenshots, before and after a skip-mode change (cli.rs, view tests): the float
/// images agree within `SKIP_VS_NONE_TOL` (max 1e-5), so only a value within 1e-5 of an 8-bit
/// rounding midpoint can round the other way: at most one level, at under 1% of the pixels.
pub const VIEWER_SKIP_CHANGE_PNG_LEVELS: i32 = 1;
/// The fraction of pixels `VIEWER_SKIP_CHANGE_PNG_LEVELS` allows to differ at all.
pub const VIEWER_SKIP_CHANGE_PNG_FRACTION: f64 = 0.01;
// ---------------------------------------------------------------- accuracy options (accuracy.rs)

/// An entry of the GPU's pre-integration table against the rule's f64 integral at the entry's
/// values (transfer::preint::segment): the build integrates through the 4096-entry baked TF by
/// the midpoint rule over 8 substeps per table step of |s_b - s_f|, in f32; at the sharp TF of
/// accuracy.rs (slopes up to 6 per unit s) that is off by up to ~1e-3.
pub const PREINT_TABLE_TOL: f64 = 2e-3;

/// A pre-integrated GPU frame against the CPU's f64 integral of the same segments: the GPUs
/// interpolate the 256^2 table bilinearly (a TF kink is smeared over one entry, 1/255 in s),
/// whose f32 entries are off by up to ~1e-3 (`PREINT_TABLE_TOL`), and rescale the last,
/// shorter segment of a ray at the entry's mean colour. Measured on lavapipe, the fragment
/// path and PoCL alike at steps 0.5 and 2, single and multi-pass, on the sharp-ramp sphere of
/// accuracy.rs: mean 1.6e-5, max 5.2e-4, p99 3.7e-4 at the worst (step 0.5); about 4x that.
/// (It was mean 2e-3, max 3e-2, p99 1e-2, set from the table's resolution before measuring.)
pub const PREINT_GPU_CPU_TOL: Tolerance = Tolerance { mean: 6e-5, max: 2e-3, p99: 1.5e-3 };

/// A GPU backend with the smallest TF table (`tf_table = 256`) against the CPU's exact TF, exact
/// filter, on hard_cases.rs's scenes (tests/common `soft_tf`): the table interpolates linearly
/// between entries 1/255 apart, and soft_tf's kink at s = 0.5 falls halfway between entries 127
/// and 128, where the line cuts the corner by at most |slope change| / (4 x 255): 2.4e-3 in red
/// (slopes 2.67 and 0.2), hence `max`; the few samples near the kink keep mean and p99 small.
pub const TF_TABLE_256_HARD_CASES_TOL: Tolerance = Tolerance { mean: 5e-5, max: 2.5e-3, p99: 1e-3 };

/// A GPU backend pre-integrating at a 4-voxel step against the CPU's f64 segments, on
/// hard_cases.rs's scenes. The GPUs look each segment up in the 256^2 table, bilinearly between
/// entries 1/255 apart in front and back value; where a segment is nearly opaque (the thin slab's
/// TF reaches 0.9 a reference length, and a 4-voxel segment of hashed values spans most of the
/// TF), neighbouring entries differ by up to ~0.2 in premultiplied colour, and a lookup between
/// them by up to a quarter of that: `max` 0.1 (5e-2 measured on the thin slab), p99 and mean
/// from the same slab (3.8e-2 and 5.5e-3 measured). PREINT_GPU_CPU_TOL holds on ordinary scenes.
pub const PREINT_HARD_CASES_TOL: Tolerance = Tolerance { mean: 1e-2, max: 0.1, p99: 5e-2 };

// ------------------------------------------------------------ bench --limit's kernel

/// The fetch-rate kernel at stage `+termination` (wgsl/limit.wgsl) against the single-pass ray
/// caster with `skip = "ert"`, per channel at any pixel: the same f32 operations in the same
/// order (common.wgsl's setup, sample points, composite and finish), so only the compiler's
/// freedom to contract a multiply-add differently in two shaders is left (a few ulps of 1).
pub const LIMIT_KERNEL_RAYCAST_MAX_DIFF: f32 = 1e-6;

// ------------------------------------------------------------ the automatic scene (not a tolerance)

/// The least fraction of pixels an automatic scene's 8-bit image shows apart from the
/// background (some channel more than one level away), on every readable fixture of
/// ../shared/data/formats and the synthetic volumes of tests/auto_scene.rs. Measured on every
/// backend (2026-12-23): at least 0.082 (the 12-bit ball, whose rim falls under Otsu's threshold;
/// the fixtures 0.1-0.65); a render that shows nothing (the window or TF placed wrong, the camera
/// pointing away, a slab seen edge-on: CT_small was 0.028 so) covers about 0.
pub const AUTO_SCENE_COVERAGE_MIN: f64 = 0.05;
/// The least mean over pixels of the largest channel of such an image (linear 0..1): what a
/// near-black image with a few stray pixels falls below. Measured: at least 0.044 (the 12-bit
/// ball).
pub const AUTO_SCENE_MEAN_MIN: f64 = 0.01;
