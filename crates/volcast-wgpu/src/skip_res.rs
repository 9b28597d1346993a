//! Skip structures on the GPU: the block grid and distance maps as R8Uint 3-D textures, the
//! `SkipParams` uniform, and a cache that rebuilds only what a changed volume, window, TF or
//! skip mode invalidates. With `nn_build = "gpu"` the structures are built in place by
//! `skip_build` (min/max once per volume), else uploaded from the CPU build. nn-view's GPU map
//! is built for the view's cone widened by `view_margin` and kept while the view's cone stays
//! inside that one (`skip::cone_holds`); a CPU-built one only serves its own cone.

use super::context::GpuContext;
use super::skip_build::GpuSkipBuilder;
use crate::context::Create;
use volcast_core::backend::SkipBuiltOn;
use volcast_core::error::{Error, Result};
use volcast_core::layout::SkipParams;
use volcast_core::scene::{NnBuild, Scene};
use volcast_core::skip::SkipKey;
use volcast_core::skip::{SkipData, BLOCK_SIZE};

pub struct SkipResources {
    key: Option<SkipKey>,
    pub params: wgpu::Buffer,
    /// Block grid (slot 1) then distance maps 0..8 (slots 2..10); unused slots hold `dummy`.
    views: Vec<wgpu::TextureView>,
    dummy: wgpu::TextureView,
    pub cells: [u32; 3],
    pub blocks: [u32; 3],
    /// Edge of a block in cells: BLOCK_SIZE, or MIP_BLOCK_CELLS for MIP's bounds.
    block_cells: u32,
    /// Build time of the structures now cached (None when the cache was reused): GPU time
    /// (timestamps) for a GPU build, host time for a CPU one.
    pub last_build_ms: Option<f64>,
    /// The CPU build now cached (None after a GPU build).
    pub data: Option<SkipData>,
    /// Whether the cached structures include a block grid (binding slot 1).
    has_block: bool,
    pub builder: GpuSkipBuilder,
    /// Where the cached structures were built, for `--stats`: "gpu", "gpu (CPU classification)"
    /// or "cpu" with the reason a GPU build was refused.
    pub built_on: Option<SkipBuiltOn>,
    /// nn-octant's 8 maps are one atlas texture (slot 2), octant o at z offset o x cells.
    pub atlas: bool,
    /// Whether the cached structures were built for a scene asking for the atlas (a change
    /// of `nn_octant_bind` rebuilds).
    atlas_asked: bool,
    /// nn-view: half-angle (radians) by which a GPU-built map's cone exceeds the view's
    /// (`skip::VIEW_CONE_MARGIN` unless set).
    pub view_margin: f64,
}

/// Whether `scene`'s nn-octant maps go into one atlas on `ctx`: asked for (`nn_octant_bind =
/// "atlas"`) and 8 x cells along z within the 3-D texture depth.
pub fn wants_atlas(ctx: &GpuContext, scene: &Scene) -> bool {
    let cells = volcast_core::skip::cell_dims(scene.volume.dims);
    scene.skip == volcast_core::scene::SkipMode::NnOctant
        && scene.octant_bind == volcast_core::scene::OctantBind::Atlas
        && 8 * cells[2] as u64 <= ctx.limits.max_texture_dimension_3d as u64
}

fn r8_texture(ctx: &GpuContext, label: &str, dims: [u32; 3], bytes: &[u8]) -> Result<wgpu::TextureView> {
    uint_texture(ctx, label, dims, wgpu::TextureFormat::R8Uint, bytes)
}

/// A 3-D texture of one u8 (R8Uint) or u32 (R32Uint) per texel, `bytes` x fastest.
fn uint_texture(
    ctx: &GpuContext,
    label: &str,
    dims: [u32; 3],
    format: wgpu::TextureFormat,
    bytes: &[u8],
) -> Result<wgpu::TextureView> {
    let texel = format.block_copy_size(None).unwrap_or(1);
    let max = ctx.limits.max_texture_dimension_3d;
    if dims.iter().any(|&d| d > max) {
        return Err(Error::DeviceLimit(format!("{label} {dims:?} exceeds the 3-D texture limit {max}")));
    }
    let tex = ctx.device.make_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d { width: dims[0], height: dims[1], depth_or_array_layers: dims[2] },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D3,
        format,
        usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        view_formats: &[],
    });
    ctx.queue.write_texture(
        wgpu::TexelCopyTextureInfo {
            texture: &tex,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        bytes,
        wgpu::TexelCopyBufferLayout { offset: 0, bytes_per_row: Some(dims[0] * texel), rows_per_image: Some(dims[1]) },
        wgpu::Extent3d { width: dims[0], height: dims[1], depth_or_array_layers: dims[2] },
    );
    Ok(tex.create_view(&wgpu::TextureViewDescriptor { label: Some(label), ..Default::default() }))
}

impl SkipResources {
    pub fn new(ctx: &GpuContext) -> Result<SkipResources> {
        let dummy = r8_texture(ctx, "skip.dummy", [1, 1, 1], &[0])?;
        Ok(SkipResources {
            key: None,
            params: ctx.device.make_buffer(&wgpu::BufferDescriptor {
                label: Some("skip.params"),
                size: std::mem::size_of::<SkipParams>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            views: Vec::new(),
            dummy,
            cells: [1; 3],
            blocks: [1; 3],
            block_cells: BLOCK_SIZE,
            last_build_ms: None,
            data: None,
            has_block: false,
            builder: GpuSkipBuilder::new(ctx),
            built_on: None,
            atlas: false,
            atlas_asked: false,
            view_margin: volcast_core::skip::VIEW_CONE_MARGIN,
        })
    }

    /// Builds (or reuses) the structures for `scene`; returns whether anything was rebuilt.
    pub fn ensure(&mut self, ctx: &GpuContext, scene: &Scene) -> Result<bool> {
        let key = SkipKey::of(scene);
        let atlas = wants_atlas(ctx, scene);
        if self.key.as_ref().is_some_and(|k| k.same(&key)) && self.atlas_asked == atlas {
            self.last_build_ms = None;
            return Ok(false);
        }
        self.views.clear();
        self.key = None;
        self.cells = volcast_core::skip::cell_dims(scene.volume.dims);
        self.blocks = self.cells.map(|c| c.div_ceil(BLOCK_SIZE));
        self.block_cells = BLOCK_SIZE;
        self.atlas = atlas;
        self.atlas_asked = atlas;
        // MIP's block bounds are built on the CPU (skip::BlockMax, one pass over the cells).
        if scene.nn_build == NnBuild::Gpu && scene.mode != volcast_core::scene::Mode::Mip {
            if let Some(built) = self.builder.build(ctx, scene, atlas, self.view_margin)? {
                self.has_block = built.block.is_some();
                if let Some((view, blocks)) = built.block {
                    self.blocks = blocks;
                    self.views.push(view);
                }
                self.atlas = built.atlas;
                self.views.extend(built.maps);
                self.last_build_ms = Some(built.gpu_ms.unwrap_or(built.wall_ms));
                self.built_on = Some(match &built.cpu_classified_why {
                    None => SkipBuiltOn::Gpu,
                    Some(why) => SkipBuiltOn::GpuCpuClassified { why: why.clone() },
                });
                self.data = None;
                self.key = Some(match built.cone {
                    Some(cone) => key.with_built_cone(cone),
                    None => key,
                });
                return Ok(true);
            }
        }
        let data = SkipData::build(scene);
        self.built_on = Some(match (&self.builder.fallback, scene.nn_build) {
            (Some(why), NnBuild::Gpu) if data.structure_build_ms().is_some() => SkipBuiltOn::CpuFallback { why: why.clone() },
            _ => SkipBuiltOn::Cpu,
        });
        self.has_block = data.block.is_some() || data.mip_max.is_some();
        self.cells = data.cells;
        self.blocks = data.cells.map(|c| c.div_ceil(BLOCK_SIZE));
        if let Some(bg) = &data.block {
            let bytes: Vec<u8> = bg.empty.iter().map(|&e| e as u8).collect();
            self.blocks = bg.blocks;
            self.views.push(r8_texture(ctx, "skip.blocks", bg.blocks, &bytes)?);
        }
        if let Some(bm) = &data.mip_max {
            // f32 bits in a u32 texel: skip.wgsl bitcasts them back.
            let bytes: Vec<u8> = bm.max.iter().flat_map(|m| m.to_bits().to_le_bytes()).collect();
            self.blocks = bm.blocks;
            self.block_cells = volcast_core::skip::MIP_BLOCK_CELLS;
            self.views.push(uint_texture(ctx, "skip.block_max", bm.blocks, wgpu::TextureFormat::R32Uint, &bytes)?);
        }
        if atlas && data.maps.len() == 8 {
            // z-major bytes: the 8 maps one after another are the atlas's bytes.
            let c = data.maps[0].cells;
            let bytes: Vec<u8> = data.maps.iter().flat_map(|m| m.dist.iter().copied()).collect();
            self.views.push(r8_texture(ctx, "skip.distance.atlas", [c[0], c[1], 8 * c[2]], &bytes)?);
        } else {
            self.atlas = false;
            for (i, m) in data.maps.iter().enumerate() {
                self.views.push(r8_texture(ctx, &format!("skip.distance{i}"), m.cells, &m.dist)?);
            }
        }
        self.last_build_ms = data.structure_build_ms();
        self.data = Some(data);
        self.key = Some(key);
        Ok(true)
    }

    /// Texture for binding slot `slot` (1 = blocks, 2.. = distance maps).
    pub fn view(&self, slot: usize) -> &wgpu::TextureView {
        let has_block = self.has_block;
        let idx = match (slot, has_block) {
            (1, true) => Some(0),
            (1, false) => None,
            (s, true) => Some(s - 1),
            (s, false) => Some(s - 2),
        };
        idx.and_then(|i| self.views.get(i)).unwrap_or(&self.dummy)
    }

    pub fn params(&self, scene: &Scene, passes: u32, naive: bool) -> SkipParams {
        SkipParams {
            cells: [self.cells[0], self.cells[1], self.cells[2]],
            block_cells: self.block_cells,
            blocks: [self.blocks[0], self.blocks[1], self.blocks[2]],
            pass_samples: scene.samples_per_pass,
            passes,
            rays: scene.width * scene.height,
            naive: naive as u32,
            _pad0: 0,
        }
    }
}
