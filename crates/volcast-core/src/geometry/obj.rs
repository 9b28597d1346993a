//! OBJ loading with tobj: every object of the file in one `Mesh`, polygons fanned into
//! triangles, colours from the materials' `Kd` and `d` (dissolve) unless the caller gives one.
//!
//! A material library that is missing or broken is not an error by itself: it only matters for
//! faces that need its colour, and then the error says which object lacks one and why. Points
//! and lines (faces of one or two vertices) are ignored; they bound no area.

use super::Mesh;
use crate::error::{Error, Result};
use glam::DVec3;
use std::path::Path;

/// Loads `path`. With `color`, every triangle gets it; without, each object's material must
/// give `Kd` (opacity `d`, default 1). `opaque` overrides the default class (opaque iff the
/// opacity is 1).
pub fn load_obj(path: &Path, color: Option<[f64; 4]>, opaque: Option<bool>) -> Result<Mesh> {
    if !path.is_file() {
        return Err(Error::io(path, std::io::Error::new(std::io::ErrorKind::NotFound, "mesh file not found")));
    }
    let opts = tobj::LoadOptions { triangulate: true, single_index: false, ignore_points: true, ignore_lines: true };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| Error::format(path, format!("cannot parse OBJ: {e}")))?;
    let source = path.display().to_string();
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    let mut colors = Vec::new();
    let mut normals: Option<Vec<[DVec3; 3]>> = Some(Vec::new());
    for model in &models {
        let m = &model.mesh;
        let base = vertices.len() as u64;
        if m.positions.len() % 3 != 0 || m.indices.len() % 3 != 0 {
            return Err(Error::format(path, format!("object {:?}: malformed position or index arrays", model.name)));
        }
        let nv = (m.positions.len() / 3) as u64;
        if base + nv > u32::MAX as u64 {
            return Err(Error::format(path, "more than 2^32 vertices"));
        }
        vertices.extend(m.positions.chunks_exact(3).map(|p| DVec3::new(p[0], p[1], p[2])));
        if m.indices.is_empty() {
            continue;
        }
        let rgba = match color {
            Some(c) => c,
            None => material_color(path, &model.name, m.material_id, &materials)?,
        };
        for tri in m.indices.chunks_exact(3) {
            if let Some(&i) = tri.iter().find(|&&i| i as u64 >= nv) {
                return Err(Error::format(path, format!("object {:?}: face index {} past its {nv} vertices", model.name, i + 1)));
            }
            triangles.push([0, 1, 2].map(|k| (base + tri[k] as u64) as u32));
            colors.push(rgba);
        }
        // Normals only when every face of every object has them.
        let has_normals = m.normal_indices.len() == m.indices.len() && !m.normals.is_empty();
        match (&mut normals, has_normals) {
            (Some(ns), true) => {
                let nn = m.normals.len() / 3;
                for tri in m.normal_indices.chunks_exact(3) {
                    if tri.iter().any(|&i| i as usize >= nn) {
                        return Err(Error::format(path, format!("object {:?}: normal index past its {nn} normals", model.name)));
                    }
                    ns.push([0, 1, 2].map(|k| {
                        let i = tri[k] as usize * 3;
                        DVec3::new(m.normals[i], m.normals[i + 1], m.normals[i + 2]).normalize_or_zero()
                    }));
                }
            }
            _ => normals = None,
        }
    }
    if triangles.is_empty() {
        return Err(Error::format(path, "the OBJ has no triangles (no faces of three or more vertices)"));
    }
    let opaque = colors.iter().map(|c| opaque.unwrap_or(c[3] == 1.0)).collect();
    let mesh = Mesh { source, vertices, triangles, normals, colors, opaque };
    mesh.validate()?;
    Ok(mesh)
}

/// The `mtllib` names the OBJ gives, for messages (tobj's error does not name them).
fn mtllibs(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let names: Vec<&str> = text.lines().filter_map(|l| l.trim_start().strip_prefix("mtllib ")).map(str::trim).collect();
    if names.is_empty() {
        "no mtllib line".into()
    } else {
        names.join(", ")
    }
}

/// The colour of an object from its material: `Kd`, with `d` (default 1) as opacity.
fn material_color(
    path: &Path,
    object: &str,
    id: Option<usize>,
    materials: &std::result::Result<Vec<tobj::Material>, tobj::LoadError>,
) -> Result<[f64; 4]> {
    let why = match (id, materials) {
        (_, Err(e)) => format!("its material library could not be loaded ({}: {e})", mtllibs(path)),
        (None, Ok(_)) => "it has no usemtl, or names a material the library lacks".to_string(),
        (Some(i), Ok(mats)) => match mats.get(i) {
            Some(m) => match m.diffuse {
                Some(kd) => {
                    let c = [kd[0], kd[1], kd[2], m.dissolve.unwrap_or(1.0)];
                    if c.iter().any(|v| !(0.0..=1.0).contains(v)) {
                        return Err(Error::format(path, format!("material {:?}: Kd and d {c:?} must lie in [0, 1]", m.name)));
                    }
                    return Ok(c);
                }
                None => format!("its material {:?} has no Kd", m.name),
            },
            None => "its material id is out of range".to_string(),
        },
    };
    Err(Error::format(path, format!("object {object:?} has no colour: {why}; give the mesh color = [r, g, b, a]")))
}
