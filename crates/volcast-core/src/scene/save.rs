//! A resolved scene written back as a scene file that `volcast render` resolves to the same
//! `Scene`, so it renders the same image: the viewer's Ctrl+S, `--save-scene` and `volcast info
//! VOLUME --scene`.
//!
//! The volume, meshes, clips and lights are the loaded file's own sections (their relative paths
//! rebased onto the new file's folder); every setting the viewer edits is written explicitly,
//! defaults included, so a later change of a default cannot change what the saved file renders.
//! f64 values are written in Rust's shortest round-trip form, so each parses back to the same
//! bits.

use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::scene::lighting::{IsoSection, LightSection, ShadingSection};
use crate::scene::{CameraSection, ImageSection, LightKind, RenderSection, Scene, SceneFile, TransferSection};
use std::path::{Path, PathBuf};

/// The `[camera]` section of `cam`.
pub fn camera_section(cam: &Camera) -> CameraSection {
    let (projection, fov, half_height) = match cam.projection {
        Projection::Perspective { fov_deg } => ("perspective", Some(fov_deg), None),
        Projection::Orthographic { half_height } => ("orthographic", None, Some(half_height)),
    };
    CameraSection {
        eye: cam.eye.to_array(),
        target: Some(cam.target.to_array()),
        up: Some(cam.up.to_array()),
        fov,
        projection: Some(projection.into()),
        half_height,
    }
}

/// `cam` as a TOML `[camera]` section (`--print-camera`).
pub fn camera_toml(cam: &Camera) -> String {
    #[derive(serde::Serialize)]
    struct Only {
        camera: CameraSection,
    }
    toml::to_string(&Only { camera: camera_section(cam) }).unwrap_or_default()
}

/// The scene file for `sc`, from the loaded `file` (read from `from_dir`), to be written into
/// `to_dir`.
pub fn scene_file(file: &SceneFile, from_dir: &Path, to_dir: &Path, sc: &Scene) -> SceneFile {
    let rebase = |p: &Path| rebase(p, from_dir, to_dir);
    let mut out = file.clone();
    out.volume.path = file.volume.path.as_deref().map(rebase);
    for m in &mut out.meshes {
        m.path = rebase(&m.path);
    }
    for c in &mut out.clips {
        c.path = c.path.as_deref().map(rebase);
    }
    out.transfer = Some(TransferSection { points: sc.transfer.points().to_vec() });
    out.camera = Some(camera_section(&sc.camera));
    out.image = Some(ImageSection { size: Some([sc.width, sc.height]), background: Some(sc.background) });
    out.render = Some(RenderSection {
        mode: Some(sc.mode),
        step: Some(sc.step),
        termination: Some(sc.termination),
        filter: Some(sc.filter),
        skip: Some(sc.skip),
        passes: Some(sc.passes),
        samples_per_pass: Some(sc.samples_per_pass),
        compaction: sc.compaction,
        nn_build: Some(sc.nn_build),
        nn_octant_bind: Some(sc.octant_bind),
        tile: Some(sc.tile.size),
        pixel_order: Some(sc.tile.order),
        layers: Some(sc.layers),
        peel: Some(sc.peel),
        tf_table: Some(sc.transfer.table_size()),
        integration: Some(sc.integration),
        jitter: Some(sc.jitter.on),
        jitter_seed: sc.jitter.on.then_some(sc.jitter.seed),
        precision: Some(sc.precision),
        iso_refine: sc.iso_refine,
    });
    out.shading = sc.shading.map(|s| ShadingSection {
        ambient: Some(s.ambient),
        diffuse: Some(s.diffuse),
        specular: Some(s.specular),
        shininess: Some(s.shininess),
        gradient: Some(s.gradient),
    });
    // The file's own light sections where they still resolve to the scene's lights (a
    // direction is normalised on resolving, so writing the resolved one back could move it by
    // an ulp); else the lights as resolved.
    let same = file.lights.len() == sc.lights.len()
        && file.lights.iter().zip(&sc.lights).all(|(l, r)| l.resolve("[[light]]").ok().as_ref() == Some(r));
    out.lights = if same {
        file.lights.clone()
    } else {
        sc.lights
            .iter()
            .map(|l| {
                let (direction, position) = match l.kind {
                    LightKind::Directional(d) => (Some(d.to_array()), None),
                    LightKind::Point(p) => (None, Some(p.to_array())),
                };
                LightSection { direction, position, frame: Some(l.frame), color: Some(l.color), specular: Some(l.specular) }
            })
            .collect()
    };
    out.iso =
        sc.iso.iter().map(|s| IsoSection { value: Some(s.value), color: Some(s.color), opacity: Some(s.opacity) }).collect();
    out
}

/// A path of the file in `from` as written in a file in `to`: unchanged where absolute or where
/// both files share a folder, else absolute.
fn rebase(p: &Path, from: &Path, to: &Path) -> PathBuf {
    if p.is_absolute() {
        return p.to_path_buf();
    }
    let canon = |d: &Path| std::fs::canonicalize(if d.as_os_str().is_empty() { Path::new(".") } else { d }).ok();
    if canon(from).is_some() && canon(from) == canon(to) {
        return p.to_path_buf();
    }
    let joined = from.join(p);
    std::fs::canonicalize(&joined).or_else(|_| std::path::absolute(&joined)).unwrap_or(joined)
}

/// `sc` as the text of a scene file to be written into `to_dir`, after `header`'s lines as
/// TOML comments.
pub fn scene_text(file: &SceneFile, from_dir: &Path, to_dir: &Path, sc: &Scene, header: &[String]) -> Result<String> {
    let out = scene_file(file, from_dir, to_dir, sc);
    let body = toml::to_string(&out).map_err(|e| Error::Scene(format!("writing the scene: {e}")))?;
    let comments: String = header.iter().map(|l| format!("# {l}\n")).collect();
    Ok(format!("{comments}\n{body}"))
}

/// Writes `sc` as a scene file at `path` (atomically: a failed write leaves no partial file).
pub fn write_scene(path: &Path, file: &SceneFile, from_dir: &Path, sc: &Scene, header: &[String]) -> Result<()> {
    let to_dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let text = scene_text(file, from_dir, to_dir, sc, header).map_err(|e| match e {
        Error::Scene(m) => Error::format(path, m),
        other => other,
    })?;
    crate::output::write_text(path, &text)
}
