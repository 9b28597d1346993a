//! The device peel of a scene with meshes or clips (`opencl/peel.cl`, docs/GEOMETRY.md section
//! 9): the flattened geometry's upload (kept while only the camera moves), the layer buffers
//! the peel writes and every later kernel of the frame reads, the peel's launch, and the
//! readback of its layers for tests and `volcast layers`.

use super::device::{cl_err, launch};
use super::program::ClParams;
use super::OpenClBackend;
use ocl::flags::MemFlags;
use ocl::{Buffer, Event, Kernel, Program, Queue};
use std::sync::Arc;
use volcast_core::error::{Error, Result};
use volcast_core::geometry::flat::FlatGeometry;
use volcast_core::geometry::{Geometry, GpuLayers};
use volcast_core::scene::Scene;

/// A scene's flattened geometry on the device: nodes, triangles, colours, clip records and
/// planes, and the flattening itself (its counts are kernel arguments).
pub(super) type GeometryUpload = (Buffer<f32>, Buffer<f32>, Buffer<f32>, Buffer<u32>, Buffer<f32>, FlatGeometry);

/// A geometry frame's peel: the flattened geometry it read and the layers it wrote, in the
/// `GpuLayers` layout (slice-major: depth and rgba `n + 1` slices, clip `n`).
pub(super) struct PeelBuffers {
    width: u32,
    height: u32,
    pub(super) n: u32,
    /// "peel.depth", "peel.rgba" (4 floats an entry), "peel.clip".
    pub(super) depth: Buffer<f32>,
    pub(super) rgba: Buffer<f32>,
    pub(super) clip: Buffer<f32>,
    /// Multi-pass counts per layer section `k` (the layers a ray has passed): words `2 k`
    /// (intermediate) and `2 k + 1` (main), `n + 1` sections.
    pub(super) sections: Buffer<u32>,
}

impl OpenClBackend {
    /// The layers the last frame's peel found (`GpuLayers`: depths from the GPU rays' origins,
    /// the layout of `LayerImage::to_gpu`), read back from the device; None when the last frame
    /// had no geometry.
    pub fn last_layers(&self) -> Result<Option<GpuLayers>> {
        let Some(pb) = &self.peel else { return Ok(None) };
        let plane = pb.width as usize * pb.height as usize;
        let n = pb.n as usize;
        let mut depth = vec![0f32; (n + 1) * plane];
        let mut rgba = vec![0f32; 4 * (n + 1) * plane];
        let mut clip = vec![0f32; n * plane];
        pb.depth.read(&mut depth).queue(&self.queue).enq().map_err(cl_err("peel.depth readback"))?;
        pb.rgba.read(&mut rgba).queue(&self.queue).enq().map_err(cl_err("peel.rgba readback"))?;
        pb.clip.read(&mut clip).queue(&self.queue).enq().map_err(cl_err("peel.clip readback"))?;
        Ok(Some(GpuLayers {
            width: pb.width,
            height: pb.height,
            n_layers: pb.n,
            depth,
            rgba: rgba.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect(),
            clip,
        }))
    }

    /// The peel's output buffers for this image size and layer count (kept between frames).
    pub(super) fn ensure_peel(&mut self, w: u32, h: u32, n: u32) -> Result<()> {
        if matches!(&self.peel, Some(p) if p.width == w && p.height == h && p.n == n) {
            return Ok(());
        }
        self.peel = None;
        let plane = w as u64 * h as u64;
        let words = |what: &str, len: u64| -> Result<Buffer<f32>> {
            self.check_alloc(len * 4, || format!("{what} for {w}x{h} pixels and {n} layers needs {} bytes", len * 4))?;
            self.device_buffer(what, len as usize, MemFlags::new().read_write())
        };
        let nl = n as u64;
        self.peel = Some(PeelBuffers {
            width: w,
            height: h,
            n,
            depth: words("peel.depth", (nl + 1) * plane)?,
            rgba: words("peel.rgba", 4 * (nl + 1) * plane)?,
            clip: words("peel.clip", nl * plane)?,
            sections: self.device_buffer("section counts", 2 * (n as usize + 1), MemFlags::new().read_write())?,
        });
        Ok(())
    }

    /// The scene's geometry, flattened and uploaded when it changed (flattening a 6k-triangle
    /// mesh takes milliseconds; a camera move keeps the fingerprint).
    pub(super) fn ensure_geometry(&mut self, scene: &Scene) -> Result<Arc<GeometryUpload>> {
        let fingerprint = FlatGeometry::fingerprint(scene);
        if let Some((_, u)) = self.geometry_upload.as_ref().filter(|(f, _)| *f == fingerprint) {
            return Ok(u.clone());
        }
        self.geometry_upload = None;
        let flat = FlatGeometry::new(&Geometry::from_scene(scene))
            .map_err(|m| Error::Scene(format!("[[mesh]] / [[clip]] geometry on opencl: {m}")))?;
        let flat_f32 = |v: &[[f32; 4]]| v.iter().flatten().copied().collect::<Vec<f32>>();
        let u = Arc::new((
            self.upload("peel.nodes", &flat_f32(&flat.nodes))?,
            self.upload("peel.triangles", &flat_f32(&flat.tris))?,
            self.upload("peel.colors", &flat_f32(&flat.colors))?,
            self.upload("peel.clip_meta", &flat.clip_meta.iter().flatten().copied().collect::<Vec<u32>>())?,
            self.upload("peel.clip_planes", &flat_f32(&flat.clip_plane))?,
            flat,
        ));
        self.geometry_upload = Some((fingerprint, u.clone()));
        Ok(u)
    }
}

/// Launches `peel` over the frame's pixels (`gws`, in work-groups of `lws`), writing the
/// layers of `geometry` into `pb`.
pub(super) fn run_peel(
    program: &Program,
    queue: &Queue,
    params: ClParams,
    geometry: &GeometryUpload,
    pb: &PeelBuffers,
    (gws, lws): ([usize; 2], [usize; 2]),
    events: &mut Vec<Event>,
) -> Result<()> {
    let (nodes, tris, colors, meta, planes, flat) = geometry;
    let mut kb = Kernel::builder();
    kb.program(program)
        .name("peel")
        .queue(queue.clone())
        .arg(params)
        .arg(pb.n)
        .arg(u32::from(flat.any_opaque))
        .arg(flat.surface_root)
        .arg(flat.clip_count)
        .arg(nodes)
        .arg(tris)
        .arg(colors)
        .arg(meta)
        .arg(planes)
        .arg(&pb.depth)
        .arg(&pb.rgba)
        .arg(&pb.clip);
    // SAFETY: the argument types and order are peel.cl's; ocl's check cannot parse the
    // by-value struct argument.
    unsafe { kb.disable_arg_type_check() };
    let peel = kb.build().map_err(cl_err("kernel creation (peel)"))?;
    launch(&peel, gws, lws, events, "peel")
}
