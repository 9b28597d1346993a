//! The GPU interface, written once: the `#[repr(C)]` structs shared with the shaders and the
//! named constants the shaders test features by, from which `wgsl/abi.wgsl` and `opencl/abi.h`
//! are generated (`emit`).
//!
//! Each struct is declared through `abi_struct!`, which defines the Rust struct and a
//! description of it (`StructDef`: its fields, their ABI types and their Rust offsets), so the
//! generated files cannot drift from the Rust side. Named fields take the place of spare vector
//! lanes: a `[f32; 3]` followed by a 4-byte scalar is one 16-byte slot. WGSL declares the two
//! as they are (a `vec3` then a scalar packs into 16 bytes); OpenCL, whose `float3` is 16 bytes,
//! declares the slot as a `float4` under the vector's name and reaches the scalar through a
//! generated accessor (`PARAMS_DT(params)` is `params->box_min.w`).
//!
//! `tests/abi.rs` fails when a checked-in file differs from what `emit` writes
//! (`VOLCAST_BLESS=1 cargo test --test suite abi::` rewrites them), `tests/shaders.rs` checks every
//! struct's offsets against naga and `tests/opencl_backend.rs` against the OpenCL compiler.

pub mod emit;

use crate::scene::{Gradient, Mode, PixelOrder, SkipMode, MAX_ISO, MAX_LIGHTS};

/// A member's type as the shaders see it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    F32,
    U32,
    I32,
    Vec2F,
    Vec3F,
    Vec4F,
    Vec2U,
    Vec3U,
    Vec4U,
    /// A nested struct.
    Struct(&'static StructDef),
    /// A fixed-size array of structs.
    Array(&'static StructDef, usize),
}

/// One member of a shared struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    pub name: &'static str,
    /// The `///` comment, one line per doc line.
    pub doc: &'static str,
    pub ty: Ty,
    /// Its byte offset in the Rust struct (`offset_of!`): what every shader must agree with.
    pub offset: usize,
    /// WGSL declares it `atomic<u32>` (the shader updates it atomically; the host sees a u32).
    pub atomic: bool,
}

/// One shared struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StructDef {
    /// The Rust name.
    pub rust: &'static str,
    /// The name in WGSL and OpenCL.
    pub gpu: &'static str,
    pub doc: &'static str,
    pub size: usize,
    pub fields: &'static [Field],
}

/// A struct declared through `abi_struct!`.
pub trait AbiStruct {
    const DEF: StructDef;
}

/// A Rust type with a shader twin.
pub trait AbiType {
    const TY: Ty;
}

macro_rules! abi_scalar {
    ($($t:ty => $v:ident),* $(,)?) => { $(impl AbiType for $t { const TY: Ty = Ty::$v; })* };
}
abi_scalar!(f32 => F32, u32 => U32, i32 => I32, [f32; 2] => Vec2F, [f32; 3] => Vec3F, [f32; 4] => Vec4F,
    [u32; 2] => Vec2U, [u32; 3] => Vec3U, [u32; 4] => Vec4U);

/// Marks a field: `@atomic` (WGSL `atomic<u32>`).
macro_rules! abi_flag {
    (atomic) => {
        true
    };
}

/// The shader name of a struct: its Rust name unless `as Gpu` gives another.
macro_rules! abi_gpu_name {
    ($name:ident) => {
        stringify!($name)
    };
    ($name:ident, $gpu:ident) => {
        stringify!($gpu)
    };
}

/// Defines a `#[repr(C)]` Pod struct and its `StructDef`. `pub struct Rust as Gpu` names the
/// shader twin differently; `@atomic` before a field makes it `atomic<u32>` in WGSL.
macro_rules! abi_struct {
    (
        $(#[doc = $sdoc:literal])*
        #[derive($($derive:ident),*)]
        pub struct $name:ident $(as $gpu:ident)? {
            $(
                $(#[doc = $fdoc:literal])*
                $(@$flag:ident)?
                pub $field:ident : $ty:ty,
            )*
        }
    ) => {
        $(#[doc = $sdoc])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, bytemuck::Pod, bytemuck::Zeroable, $($derive),*)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $ty, )*
        }

        impl AbiStruct for $name {
            const DEF: StructDef = StructDef {
                rust: stringify!($name),
                gpu: abi_gpu_name!($name $(, $gpu)?),
                doc: concat!($($sdoc, "\n"),*),
                size: core::mem::size_of::<$name>(),
                fields: &[$(Field {
                    name: stringify!($field),
                    doc: concat!($($fdoc, "\n"),*),
                    ty: <$ty as AbiType>::TY,
                    offset: core::mem::offset_of!($name, $field),
                    atomic: false $(|| abi_flag!($flag))?,
                }),*],
            };
        }
        impl AbiType for $name {
            const TY: Ty = Ty::Struct(&<$name as AbiStruct>::DEF);
        }
        impl<const N: usize> AbiType for [$name; N] {
            const TY: Ty = Ty::Array(&<$name as AbiStruct>::DEF, N);
        }
    };
}

abi_struct! {
    /// Uniform parameters of one frame.
    #[derive(PartialEq)]
    pub struct RaycastParams as Params {
        /// q = eye + D f (see `Camera::gpu_frame`).
        pub focus: [f32; 3],
        /// D: the distance from the eye to q along f.
        pub focus_dist: f32,
        /// The right axis r.
        pub right: [f32; 3],
        /// Half width of the image plane at distance 1 (world units for orthographic).
        pub tan_x: f32,
        /// The up axis u.
        pub up: [f32; 3],
        /// Half height of the image plane at distance 1 (world units for orthographic).
        pub tan_y: f32,
        /// The forward axis f.
        pub forward: [f32; 3],
        /// 1 for orthographic, 0 for perspective.
        pub ortho: f32,
        /// The volume box's minimum corner.
        pub box_min: [f32; 3],
        /// The world step dt.
        pub dt: f32,
        /// The volume box's maximum corner.
        pub box_max: [f32; 3],
        /// The reference length dref.
        pub dref: f32,
        /// The background colour.
        pub background: [f32; 3],
        /// The termination threshold on 1 - T.
        pub termination: f32,
        /// s = clamp(texel * norm_scale + norm_offset, 0, 1).
        pub norm_scale: f32,
        pub norm_offset: f32,
        /// Entries of the TF table.
        pub tf_size: f32,
        pub _pad0: f32,
        /// The volume's dims.
        pub dims: [u32; 3],
        pub _pad1: u32,
        /// The image's width and height.
        pub image: [u32; 2],
        /// `[render] jitter_seed`.
        pub jitter_seed: u32,
        pub _pad2: u32,
    }
}

abi_struct! {
    /// One light of `ShadeParams`, in world space.
    #[derive(PartialEq, Default)]
    pub struct GpuLight {
        /// The unit direction towards the light, or the light's position.
        pub vector: [f32; 3],
        /// `LIGHT_POINT` when `vector` is a position, `LIGHT_DIRECTIONAL` when a direction.
        pub kind: f32,
        /// The colour c.
        pub color: [f32; 3],
        /// The specular weight w.
        pub specular: f32,
    }
}

abi_struct! {
    /// One iso-surface of `ShadeParams`.
    #[derive(PartialEq, Default)]
    pub struct GpuIso {
        pub color: [f32; 3],
        /// The opacity a_k.
        pub opacity: f32,
        /// The value v_k (normalised s).
        pub value: f32,
        pub _pad0: f32,
        pub _pad1: f32,
        pub _pad2: f32,
    }
}

abi_struct! {
    /// Lighting and iso-surface uniform of a frame (model sections 8 and 9): bound to every stage
    /// that samples the volume; an unlit composite frame fills it but compiles no code reading it.
    #[derive(PartialEq)]
    pub struct ShadeParams {
        /// Material: ambient ka, diffuse kd, specular ks, shininess.
        pub ambient: f32,
        pub diffuse: f32,
        pub specular: f32,
        pub shininess: f32,
        /// The central differences' half-widths `h = scale * spacing` per axis (world units).
        pub grad_step: [f32; 3],
        /// `eps = 1e-3 / dref` of the normal's view bias.
        pub grad_eps: f32,
        pub n_lights: u32,
        pub n_iso: u32,
        /// Bisection steps of an iso bracket.
        pub iso_refine: u32,
        pub _pad0: u32,
        pub lights: [GpuLight; MAX_LIGHTS],
        pub iso: [GpuIso; MAX_ISO],
    }
}

abi_struct! {
    /// Per-workgroup counters, summed on the host in u64 so no global atomic can overflow.
    #[derive(PartialEq, Eq, Default)]
    pub struct WgCounters {
        pub rays: u32,
        pub hits: u32,
        pub samples: u32,
        pub terminated: u32,
    }
}

abi_struct! {
    /// Skip-structure parameters.
    #[derive(PartialEq, Eq, Default)]
    pub struct SkipParams {
        /// Cells per axis.
        pub cells: [u32; 3],
        /// The block edge in cells.
        pub block_cells: u32,
        /// Blocks per axis.
        pub blocks: [u32; 3],
        /// Samples per main pass (M).
        pub pass_samples: u32,
        /// Passes of the multi-pass frame.
        pub passes: u32,
        /// Rays of the multi-pass frame.
        pub rays: u32,
        /// 1 for naive dispatch (no compaction).
        pub naive: u32,
        pub _pad0: u32,
    }
}

abi_struct! {
    /// Per-ray multi-pass state (48 bytes).
    #[derive(PartialEq, Default)]
    pub struct RayState {
        pub rgb: [f32; 3],
        /// Composite: transparency T; X-ray: optical depth.
        pub trans: f32,
        pub span: [f32; 2],
        pub max_s: f32,
        /// `FLAG_*` bits; geometry: `FLAG_UNKEPT`, the layer at `LAYER_SHIFT`, the flip at
        /// `FLIP_SHIFT` (8 bits each).
        pub flags: u32,
        /// Next sample index along the ray.
        pub next: u32,
        /// The ray's sample count.
        pub count: u32,
        /// First pass in which the ray is processed again.
        pub resume: u32,
        /// The pass whose main stage takes this ray (set by the intermediate stage).
        pub main_pass: u32,
    }
}

abi_struct! {
    /// The multi-pass frame's control block. wgpu's passes take their index from a per-pass
    /// uniform slot and use only `terminated`; the OpenCL host, which drives its passes itself,
    /// uses the other three.
    #[derive(PartialEq, Eq, Default)]
    pub struct PassFrame {
        pub pass_index: u32,
        @atomic
        pub list_len: u32,
        @atomic
        pub main_len: u32,
        /// Rays that terminated this frame.
        @atomic
        pub terminated: u32,
    }
}

abi_struct! {
    /// The geometry peel's uniform, read by the peel and by the stages that march through its
    /// layers (OpenCL passes these as kernel arguments).
    #[derive(PartialEq)]
    pub struct PeelParams {
        pub n_layers: u32,
        pub any_opaque: u32,
        /// The surface hierarchy's root node, `u32::MAX` without meshes.
        pub surface_root: u32,
        pub n_clips: u32,
        /// +inf (WGSL has no infinity literal).
        pub inf: f32,
        /// 1 when the raster peel wrote the surfaces (the compute peel then adds only the clip
        /// flips).
        pub raster_wrote: f32,
        pub _pad0: f32,
        pub _pad1: f32,
    }
}

abi_struct! {
    /// One raster peel pass's uniform (backend::wgpu::peel::raster).
    #[derive(PartialEq, Eq)]
    pub struct RasterPass {
        /// 0: the nearest t; 1: the lowest triangle index at that t.
        pub stage: u32,
        /// The slice written (`n_layers`: the opaque one).
        pub slice: u32,
        pub n_layers: u32,
        pub _pad0: u32,
    }
}

abi_struct! {
    /// Per-pass uniform of the raster path, one 256-byte slot per pass of a dynamic-offset buffer.
    #[derive(PartialEq, Default)]
    pub struct FragPass {
        /// The pass (P for the "any ray left" probe).
        pub index: u32,
        /// P, the frame's pass count.
        pub passes: u32,
        /// World-space margin the proxy box is grown by.
        pub margin: f32,
        pub _pad0: u32,
    }
}

/// Every shared struct, in declaration order (a struct after those it nests).
pub const STRUCTS: &[StructDef] = &[
    RaycastParams::DEF,
    WgCounters::DEF,
    GpuLight::DEF,
    GpuIso::DEF,
    ShadeParams::DEF,
    SkipParams::DEF,
    RayState::DEF,
    PassFrame::DEF,
    PeelParams::DEF,
    RasterPass::DEF,
    FragPass::DEF,
];

/// `RayState::flags`: the ray met the box.
pub const FLAG_HIT: u32 = 1;
/// `RayState::flags`: the ray reached the termination threshold.
pub const FLAG_TERMINATED: u32 = 2;
/// `RayState::flags`: the pixel is written.
pub const FLAG_FINISHED: u32 = 4;
/// `RayState::flags`: the fragment path retired the ray.
pub const FLAG_RETIRED: u32 = 8;
/// `RayState::flags`, geometry: the ray is in a clipped-away piece.
pub const FLAG_UNKEPT: u32 = 16;
/// `RayState::flags`, geometry: where the layer index sits (8 bits).
pub const LAYER_SHIFT: u32 = 8;
/// `RayState::flags`, geometry: where the clip flip index sits (8 bits).
pub const FLIP_SHIFT: u32 = 16;
/// `GpuLight::kind`.
pub const LIGHT_DIRECTIONAL: f32 = 0.0;
pub const LIGHT_POINT: f32 = 1.0;

/// How a probe reads nn-octant's map (`OCTANT_LOOKUP` in wgsl/skip.wgsl; re-exported by `layout`; `scene::OctantBind`
/// chooses, the backend falls back to `Switch` where the others cannot serve the frame).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, strum::IntoStaticStr)]
#[strum(serialize_all = "kebab-case")]
pub enum OctantLookup {
    /// One of the 8 maps bound in slots 0..8, picked per probe.
    #[default]
    Switch,
    /// The frame's octant map bound in slot 0 (every ray has that octant).
    Bound,
    /// The 8 maps stacked along z in one texture in slot 0.
    Atlas,
}

impl OctantLookup {
    /// The name of its shader constant (`OCTANT_SWITCH`, ...).
    pub fn name(self) -> &'static str {
        self.into()
    }
    pub fn id(self) -> u32 {
        match self {
            OctantLookup::Switch => 0,
            OctantLookup::Bound => 1,
            OctantLookup::Atlas => 2,
        }
    }
}

/// The shader id of a mode (`MODE` override, OpenCL `-D MODE`).
pub fn mode_id(m: Mode) -> u32 {
    match m {
        Mode::Composite => 0,
        Mode::Mip => 1,
        Mode::Xray => 2,
        Mode::Iso => 3,
    }
}

/// A named integer constant of the shaders.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    pub name: String,
    pub value: u32,
}

/// A group of constants with the comment the generated files put over it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConstGroup {
    pub doc: &'static str,
    pub items: Vec<Constant>,
}

fn upper(s: &str) -> String {
    s.to_uppercase().replace(['-', '+'], "_")
}

/// Every named constant: the feature ids of `layout::FeatureKey` (from the Rust enums' own ids
/// and names) and the bits of `RayState::flags`.
pub fn constants() -> Vec<ConstGroup> {
    let c = |name: String, value: u32| Constant { name, value };
    let octants = [OctantLookup::Switch, OctantLookup::Bound, OctantLookup::Atlas];
    vec![
        ConstGroup {
            doc: "Values of MODE (layout::FeatureKey::mode).",
            items: Mode::ALL.iter().map(|m| c(format!("MODE_{}", upper(m.name())), mode_id(*m))).collect(),
        },
        ConstGroup {
            doc: "Values of SKIP_MODE (scene::SkipMode::id).",
            items: SkipMode::ALL.iter().map(|m| c(format!("SKIP_{}", upper(m.name())), m.id())).collect(),
        },
        ConstGroup {
            doc: "Values of GRADIENT (scene::Gradient::id).",
            items: [Gradient::Central, Gradient::Precomputed]
                .iter()
                .map(|g| c(format!("GRADIENT_{}", upper(g.name())), g.id()))
                .collect(),
        },
        ConstGroup {
            doc: "Values of OCTANT_LOOKUP (abi::OctantLookup::id).",
            items: octants.iter().map(|o| c(format!("OCTANT_{}", upper(o.name())), o.id())).collect(),
        },
        ConstGroup {
            doc: "Values of PIXEL_ORDER (scene::PixelOrder::id).",
            items: PixelOrder::ALL.iter().map(|o| c(format!("ORDER_{}", upper(o.name())), o.id())).collect(),
        },
        ConstGroup {
            doc: "Bits of RayState.flags.",
            items: vec![
                c("FLAG_HIT".into(), FLAG_HIT),
                c("FLAG_TERMINATED".into(), FLAG_TERMINATED),
                c("FLAG_FINISHED".into(), FLAG_FINISHED),
                c("FLAG_RETIRED".into(), FLAG_RETIRED),
                c("FLAG_UNKEPT".into(), FLAG_UNKEPT),
                c("LAYER_SHIFT".into(), LAYER_SHIFT),
                c("FLIP_SHIFT".into(), FLIP_SHIFT),
            ],
        },
        ConstGroup {
            doc: "Edges of skip blocks, in cells (skip::BLOCK_SIZE, skip::MIP_BLOCK_CELLS): constants, so a \
                  block index is a shift, not a division per probe.",
            items: vec![
                c("BLOCK_CELLS".into(), crate::skip::BLOCK_SIZE),
                c("MIP_BLOCK_CELLS".into(), crate::skip::MIP_BLOCK_CELLS),
            ],
        },
        ConstGroup {
            doc: "MIP's probe period in segments (skip::MIP_PROBE_EVERY).",
            items: vec![c("MIP_PROBE_EVERY".into(), crate::skip::MIP_PROBE_EVERY as u32)],
        },
    ]
}

/// Float constants: `GpuLight::kind`'s values.
pub fn float_constants() -> Vec<(&'static str, f32)> {
    vec![("LIGHT_DIRECTIONAL", LIGHT_DIRECTIONAL), ("LIGHT_POINT", LIGHT_POINT)]
}
