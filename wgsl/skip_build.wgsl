//! skip_build.wgsl: what every stage of the GPU skip-structure build shares (src/skip on the
//! GPU, backend/wgpu/skip_build.rs): the per-dispatch parameters and the one bind group of
//! storage buffers the stages read and write. Cells are x fastest, as in src/skip.
//!
//! Stands alone (its own bindings, not the frame's groups).

// Twin of backend::wgpu::skip_build::SkipBuildParams.
struct SkipBuildParams {
    // xyz: cells per axis; w: cells in all.
    cells: vec4<u32>,
    // xyz: voxels per axis; w: the first voxel slice of the key slab (skip_minmax).
    dims: vec4<u32>,
    // x: the line axis (skip_edt); y: 1 when the line runs backwards (octant local
    // coordinates); z: 1 for the one-sided transform; w: the first cell layer of the slab.
    pass_info: vec4<u32>,
    // x: the smallest key of the threshold table; y: the table's length (32-bit keys: its
    // steps); z: words per padded row of the packed output; w: 1 for 32-bit keys (skip_minmax,
    // skip_classify).
    extra: vec4<u32>,
    // xyz: the grid the pack stage packs (cells or blocks); w: 1 to pack raw values (blocks),
    // 0 to turn squared distances into floor(sqrt) bytes.
    pack: vec4<u32>,
    // skip_view: xyz the cone's unit axis (index space), w its kappa = 2 sin(half-angle / 2)
    // rounded up (crates/volcast-core/src/skip/gpu_view.rs).
    cone: vec4<f32>,
    // skip_view: x the rounding margin mu in cells; y 1 when `vis` holds the cone's octant map
    // (squared distances) to raise to; zw unused.
    cone_margin: vec4<f32>,
}

@group(0) @binding(0) var<uniform> bp: SkipBuildParams;
// Voxel keys of one z slab (order-preserving integers of the raw values).
@group(0) @binding(1) var<storage, read_write> keys: array<u32>;
// Per cell: min key | max key << 16 (32-bit keys: two words, min then max).
@group(0) @binding(2) var<storage, read_write> minmax: array<u32>;
// Per key - table min: the smallest max key that makes a cell with that min visible (32-bit
// keys: (start, threshold) pairs of its steps).
@group(0) @binding(3) var<storage, read_write> threshold: array<u32>;
// Per cell: 0 where visible, CAP elsewhere (the distance transforms' input). skip_view binds
// the cone's octant map (squared distances) here instead.
@group(0) @binding(4) var<storage, read_write> vis: array<u32>;
@group(0) @binding(5) var<storage, read_write> src: array<u32>;
@group(0) @binding(6) var<storage, read_write> dst: array<u32>;
// Bytes packed four to a word, rows padded to 256 bytes (copied into R8Uint textures).
@group(0) @binding(7) var<storage, read_write> packed: array<u32>;

// 255^2: every squared distance at or above it stores 255, so the transforms saturate there
// (a saturated input can only give a saturated output: docs in skip_build.rs).
const CAP: u32 = 65025u;
// A table entry for a min key that no max key makes visible.
const NEVER: u32 = 0xffffffffu;

// The linear index of a 2-D dispatch folded past the per-dimension workgroup limit.
fn folded_index(gid: vec3<u32>, groups: vec3<u32>, size: u32) -> u32 {
    return gid.x + gid.y * groups.x * size;
}

// floor(sqrt(d2)) clamped to 255 (distance.rs's `d2_to_u8`), exact: the f32 root is corrected
// in integers.
fn d2_to_u8(d2: u32) -> u32 {
    if d2 >= CAP {
        return 255u;
    }
    var r = u32(sqrt(f32(d2)));
    while r * r > d2 {
        r--;
    }
    while (r + 1u) * (r + 1u) <= d2 {
        r++;
    }
    return r;
}
