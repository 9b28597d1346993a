//! The statistics of one rendered frame as JSON: what `volcast render --stats` writes and what
//! the Python module's `render` returns as a dict, from one function so both have the same keys.

use crate::backend::{Backend, Frame, SkipBuiltOn};
use crate::scene::Scene;

fn byte_map<S: ToString>(v: Vec<(S, u64)>) -> serde_json::Value {
    serde_json::Value::Object(v.into_iter().map(|(k, b)| (k.to_string(), b.into())).collect())
}

/// The frame's backend, adapter, scene facts, times, counters and skip structures (README,
/// `render --stats`): `f` is a frame `b` rendered of `sc`.
pub fn frame_stats(sc: &Scene, b: &dyn Backend, f: &Frame) -> serde_json::Value {
    // 32-bit keys (u32, i32, f32 volumes whose classification ran on the device) take wider
    // min/max buffers.
    let wide = crate::skip::gpu_build::KeyKind::of(&sc.volume.data).is_some_and(|k| k.wide())
        && b.skip_built_on() == Some(SkipBuiltOn::Gpu);
    serde_json::json!({
        "backend": b.name(),
        "adapter": b.device_name(),
        "volume": sc.volume.name,
        "mode": sc.mode.name(),
        "width": f.width,
        "height": f.height,
        "step": sc.step,
        "gpu_time_ms": f.gpu_time_ms,
        "wall_time_ms": f.wall_time_ms,
        // Device buffers, textures and pipelines this frame created (Frame::resources_created):
        // 0 for every frame after a backend's first of a scene that changes nothing it holds.
        "resources_created": f.resources_created,
        "rays": f.counters.rays,
        "hits": f.counters.hits,
        "samples": f.counters.samples,
        "terminated": f.counters.terminated,
        // Multi-pass: rays processed by the intermediate and main pass, and samples, per pass.
        "passes": f.passes,
        // Multi-pass with geometry: intermediate and main rays per layer section.
        "layers": f.layers,
        // The fragment backend only: invocations per stage and passes run (README).
        "fragment": f.fragment,
        // Iso mode: surfaces composited and pixels the deferred shading pass shaded.
        "iso": f.iso,
        "lit": sc.is_lit(),
        "lights": sc.world_lights().len(),
        "gradient": sc.shading_in_force().map(|s| s.gradient.name()),
        // Accuracy options (docs/ACCURACY.md) and the volume's memory on the GPU.
        "integration": sc.integration.name(),
        "jitter": sc.jitter.on.then_some(sc.jitter.seed),
        "precision": sc.precision.name(),
        "bytes_per_voxel": crate::volume::precision::bytes_per_voxel(sc.precision, &sc.volume),
        "volume_bytes": crate::volume::precision::bytes_per_voxel(sc.precision, &sc.volume) as u64 * sc.volume.voxel_count() as u64,
        // The skip structures: build time of this frame's build (GPU timestamps when built on
        // the GPU), and the bytes of the renderer's structures and of the GPU build's buffers.
        "skip": sc.skip.name(),
        "nn_build": sc.nn_build.name(),
        // nn-octant: how its maps were read (atlas, bound: the frame's octant map, switch).
        "octant_lookup": b.last_feature_key().filter(|k| k.skip == crate::scene::SkipMode::NnOctant).map(|k| format!("{:?}", k.octant).to_lowercase()),
        "skip_build_ms": f.skip_build_ms,
        "skip_built_on": b.skip_built_on(),
        "skip_structure_bytes": byte_map(crate::skip::structure_bytes(sc.volume.dims, sc.skip)),
        "skip_gpu_build_bytes": b
            .skip_built_on()
            .is_some_and(|w| w.on_gpu())
            .then(|| b.skip_gpu_build_bytes(sc.volume.dims, sc.skip, wide).map(byte_map))
            .flatten(),
    })
}
