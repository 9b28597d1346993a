//! The study's reference: each scene rendered by the CPU backend (f64) at a fine step, native
//! precision, midpoint rule, no jitter, no early termination, central-difference gradients and
//! iso surfaces refined to the CPU's tolerance; cached on disk, since it takes a while.
//!
//! The cache file is named by a SHA-256 key of everything that determines the image: every
//! field of the reference scene (the `Scene` is destructured without `..`, so a field added to
//! it fails to compile here until it is keyed), the volume's voxels, dims and spacing (its
//! content, not its file: a moved file still hits, a changed one misses), the meshes' vertices,
//! and the cache format's version with volcast's. It holds the key again, the size, the pixels
//! and iso depths, and a SHA-256 of all that, so a truncated, corrupt or foreign file is found
//! and re-rendered (with a message), never trusted. Written through `output::write_atomic`.

use crate::backend::cpu::CpuBackend;
use crate::backend::{Backend, Frame};
use crate::error::{Error, Result};
use crate::geometry::{ClipShape, Mesh};
use crate::scene::{Filter, Gradient, Integration, Jitter, Passes, Precision, Scene, SkipMode};
use crate::volume::{Volume, VoxelData};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The first bytes of a cache file; the digit is the format's version (bump it when the layout
/// or the meaning of a reference changes).
const MAGIC: &[u8; 8] = b"VCSTREF1";
/// Magic, key, width, height, flags, render time.
const HEADER: usize = 8 + 32 + 4 + 4 + 4 + 8;

/// Where references are cached unless `--cache-dir` says otherwise: `$XDG_CACHE_HOME/volcast/
/// study`, else `$HOME/.cache/volcast/study`, else `target/volcast-study-cache`.
pub fn default_cache_dir() -> PathBuf {
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(x) = env("XDG_CACHE_HOME") {
        return x.join("volcast").join("study");
    }
    if let Some(h) = env("HOME") {
        return h.join(".cache").join("volcast").join("study");
    }
    PathBuf::from("target").join("volcast-study-cache")
}

/// The reference scene of `base` (native precision): `step` voxels, every accuracy option at
/// its most accurate. Errors when the step is out of the scene's limits.
pub fn reference_scene(base: &Scene, step: f64) -> Result<Scene> {
    let mut s = base.clone();
    s.step = step;
    // The CPU is exact in f64 whatever the filter says; keyed as such.
    s.filter = Filter::Exact;
    s.precision = Precision::Native;
    s.integration = Integration::Midpoint;
    s.jitter = Jitter::default();
    // The whole integral: no ray stops before it is opaque.
    s.termination = 1.0;
    s.iso_refine = None;
    if let Some(sh) = s.shading.as_mut() {
        sh.gradient = Gradient::Central;
    }
    // Every skip mode renders the same image; ERT builds nothing on the CPU.
    s.skip = SkipMode::Ert;
    s.passes = Passes::Single;
    s.validate()?;
    Ok(s)
}

/// How a reference was obtained.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// Read from the cache.
    Cached,
    /// Rendered (no cache file yet).
    Rendered,
    /// Rendered because the cache file could not be used (the reason).
    Rerendered(String),
}

impl Source {
    /// `cached`, `rendered` or `rerendered` (the CSV's `reference` column).
    pub fn name(&self) -> &'static str {
        match self {
            Source::Cached => "cached",
            Source::Rendered => "rendered",
            Source::Rerendered(_) => "rerendered",
        }
    }
}

pub struct Reference {
    pub frame: Frame,
    pub source: Source,
    /// The cache file.
    pub path: PathBuf,
    /// How long the CPU took to render it (when it was rendered, now or for the cache).
    pub render_ms: f64,
    /// Set when the cache could not be written (the reference is still used).
    pub write_error: Option<String>,
}

/// The reference of `scene` (a `reference_scene`): from `cache_dir` when a valid file is there,
/// else rendered by the CPU backend and cached.
pub fn obtain(scene: &Scene, cache_dir: &Path) -> Result<Reference> {
    let key = key(scene);
    let path = cache_dir.join(format!("{}.ref", hex(&key)));
    let source = match std::fs::read(&path) {
        Ok(bytes) => match decode(&bytes, &key, scene.width, scene.height) {
            Ok((frame, render_ms)) => return Ok(Reference { frame, source: Source::Cached, path, render_ms, write_error: None }),
            Err(why) => Source::Rerendered(why),
        },
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Source::Rendered,
        Err(e) => Source::Rerendered(format!("cannot be read: {e}")),
    };
    let frame = CpuBackend::new().render(scene)?;
    let render_ms = frame.wall_time_ms;
    let write_error = std::fs::create_dir_all(cache_dir)
        .map_err(|e| Error::io(cache_dir, e))
        .and_then(|()| crate::output::write_atomic(&path, |w| w.write_all(&encode(&frame, &key, render_ms))))
        .err()
        .map(|e| crate::error::chain(&e));
    Ok(Reference { frame, source, path, render_ms, write_error })
}

/// The cache file's bytes: header, rgb (f32 LE), depths (iso), then SHA-256 of all before.
pub fn encode(frame: &Frame, key: &[u8; 32], render_ms: f64) -> Vec<u8> {
    let mut b = Vec::with_capacity(HEADER + frame.rgb.len() * 16 + 32);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(key);
    b.extend_from_slice(&frame.width.to_le_bytes());
    b.extend_from_slice(&frame.height.to_le_bytes());
    b.extend_from_slice(&(frame.depth.is_some() as u32).to_le_bytes());
    b.extend_from_slice(&render_ms.to_le_bytes());
    for p in &frame.rgb {
        for c in p {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    for d in frame.depth.iter().flatten() {
        b.extend_from_slice(&d.to_le_bytes());
    }
    let sum = Sha256::digest(&b);
    b.extend_from_slice(&sum);
    b
}

/// A cache file's frame and render time, or why it cannot be used.
pub fn decode(b: &[u8], key: &[u8; 32], width: u32, height: u32) -> std::result::Result<(Frame, f64), String> {
    if b.len() < HEADER + 32 || &b[..8] != MAGIC {
        return Err("not a volcast reference file of this version".into());
    }
    let (body, sum) = b.split_at(b.len() - 32);
    if Sha256::digest(body).as_slice() != sum {
        return Err("its checksum does not match (truncated or corrupt)".into());
    }
    if &body[8..40] != key {
        return Err("it holds another scene's reference".into());
    }
    let u32_at = |o: usize| u32::from_le_bytes(body[o..o + 4].try_into().unwrap_or_default());
    let (w, h, flags) = (u32_at(40), u32_at(44), u32_at(48));
    let render_ms = f64::from_le_bytes(body[52..60].try_into().unwrap_or_default());
    if (w, h) != (width, height) {
        return Err(format!("it is {w}x{h}, not {width}x{height}"));
    }
    let n = w as usize * h as usize;
    let with_depth = flags & 1 == 1;
    if body.len() != HEADER + n * 12 + if with_depth { n * 4 } else { 0 } {
        return Err("its length does not match its size".into());
    }
    let floats: Vec<f32> = body[HEADER..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    let rgb = floats[..n * 3].chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let depth = with_depth.then(|| floats[n * 3..].to_vec());
    let frame = Frame { depth, wall_time_ms: render_ms, ..Frame::image(w, h, rgb) };
    Ok((frame, render_ms))
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The cache key of a reference scene: SHA-256 of everything that determines its image.
pub fn key(scene: &Scene) -> [u8; 32] {
    let mut h = Sha256::new();
    h.update(MAGIC);
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    // No `..`: a new Scene field must be added here (keyed, or said why not) to compile.
    let Scene {
        volume,
        window,
        transfer,
        camera,
        width,
        height,
        background,
        mode,
        step,
        termination,
        filter,
        skip,
        passes,
        samples_per_pass,
        compaction,
        nn_build,
        octant_bind: _, // how wgpu reads nn-octant maps; the CPU reads its own
        tile: _,        // a GPU launch shape: the CPU has none
        meshes,
        clips,
        layers,
        peel: _, // how wgpu peels; the CPU peels by exact ray tests
        shading,
        lights,
        iso,
        integration,
        jitter,
        precision,
        iso_refine,
    } = scene;
    let text = format!(
        "{window:?}|{transfer:?}|{camera:?}|{width}x{height}|{background:?}|{mode:?}|{step:?}|{termination:?}|{filter:?}|\
         {skip:?}|{passes:?}|{samples_per_pass}|{compaction:?}|{nn_build:?}|{layers}|{shading:?}|{lights:?}|{iso:?}|\
         {integration:?}|{jitter:?}|{precision:?}|{iso_refine:?}|{} meshes|{} clips",
        meshes.len(),
        clips.len()
    );
    h.update(text.as_bytes());
    hash_volume(&mut h, volume);
    for m in meshes {
        hash_mesh(&mut h, m);
    }
    for c in clips {
        h.update(format!("{:?}", c.keep).as_bytes());
        match &c.shape {
            ClipShape::Plane(p) => h.update(format!("plane {p:?}").as_bytes()),
            ClipShape::Mesh(m) => hash_mesh(&mut h, m),
        }
    }
    h.finalize().into()
}

fn hash_volume(h: &mut Sha256, v: &Volume) {
    h.update(format!("{:?}|{:?}|{:?}|{:?}|", v.dims, v.spacing, v.stored_as, v.data.scalar_type()).as_bytes());
    match &v.data {
        VoxelData::U8(d) => h.update(d),
        VoxelData::I8(d) => h.update(bytemuck::cast_slice::<i8, u8>(d)),
        VoxelData::U16(d) => h.update(bytemuck::cast_slice::<u16, u8>(d)),
        VoxelData::I16(d) => h.update(bytemuck::cast_slice::<i16, u8>(d)),
        VoxelData::U32(d) => h.update(bytemuck::cast_slice::<u32, u8>(d)),
        VoxelData::I32(d) => h.update(bytemuck::cast_slice::<i32, u8>(d)),
        VoxelData::F32(d) => h.update(bytemuck::cast_slice::<f32, u8>(d)),
        VoxelData::F64(d) => h.update(bytemuck::cast_slice::<f64, u8>(d)),
    }
}

fn hash_mesh(h: &mut Sha256, m: &Mesh) {
    let text = format!("{:?}|{:?}|{:?}|{:?}|{:?}", m.vertices, m.triangles, m.normals, m.colors, m.opaque);
    h.update(text.as_bytes());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(depth: bool) -> Frame {
        let rgb = (0..6).map(|i| [i as f32 / 6.0, 0.5, 1.0 - i as f32 / 7.0]).collect();
        Frame { depth: depth.then(|| vec![1.5, f32::INFINITY, 2.0, 3.0, 4.0, 5.0]), ..Frame::image(3, 2, rgb) }
    }

    #[test]
    fn cache_file_round_trips_and_refuses_damage() {
        for depth in [false, true] {
            let f = frame(depth);
            let b = encode(&f, &[9; 32], 42.0);
            let (g, ms) = decode(&b, &[9; 32], 3, 2).unwrap();
            assert_eq!((g.rgb, g.depth, ms), (f.rgb.clone(), f.depth.clone(), 42.0));
            assert!(decode(&b, &[8; 32], 3, 2).unwrap_err().contains("another scene"));
            assert!(decode(&b, &[9; 32], 2, 3).unwrap_err().contains("3x2"));
            assert!(decode(&b[..b.len() - 5], &[9; 32], 3, 2).unwrap_err().contains("checksum"));
            let mut flipped = b.clone();
            flipped[HEADER + 3] ^= 1;
            assert!(decode(&flipped, &[9; 32], 3, 2).unwrap_err().contains("checksum"));
            assert!(decode(b"junk", &[9; 32], 3, 2).is_err());
        }
    }

    #[test]
    fn key_follows_what_changes_the_image() {
        let mut s = Scene::new(crate::volume::procedural::phantom("sphere", [8; 3]).unwrap());
        let k = key(&s);
        assert_eq!(k, key(&s.clone()));
        s.step = 0.25;
        assert_ne!(k, key(&s));
        let mut t = Scene::new(crate::volume::procedural::phantom("sphere", [9; 3]).unwrap());
        assert_ne!(k, key(&t));
        t.tile = crate::scene::Tile { size: [32, 4], ..t.tile };
        let kt = key(&t);
        t.tile = crate::scene::Tile::default();
        assert_eq!(kt, key(&t), "the tile changes no CPU image");
    }
}
