//! Embedded and clip geometry (docs/GEOMETRY.md): OBJ loading and its errors, the scene format,
//! transforms, layer depths against analytic surfaces, the edge and tangent rules, and the CPU
//! reference's compositing through layers against closed forms.
//!
//! Over 700 lines: one test binary for every CPU-side geometry claim (each test is short and
//! stands alone; splitting by topic would add a link of wgpu and friends per file to CI's build).

use crate::common;
use common::tolerance::{CPU_ANALYTIC_TOL, LAYER_CONTINUITY_TOL};
use common::*;
use glam::DVec3;
use std::path::{Path, PathBuf};
use volcast::backend::cpu::setup_span;
use volcast::backend::Frame;
use volcast::camera::{Camera, Projection};
use volcast::compare::{diff, Tolerance};
use volcast::geometry::{self, shapes, Clip, Geometry, Keep, LayerImage, Mesh, Transform};
use volcast::scene::Mode;
use volcast::transfer::TransferFunction;
use volcast::volume::{Volume, VoxelData};
use volcast::Scene;

/// Layer depths against exact sphere intersections: f64 rounding only.
const DEPTH_EPS: f64 = 1e-12;
/// Where a closed form is bounded rather than exact (clip by a tessellated sphere): f32 output.
const BOUND_EPS: f64 = 1e-6;

const MEDIUM_RGB: [f64; 3] = [0.8, 0.5, 0.2];
const BG: [f64; 3] = [0.1, 0.2, 0.3];

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// A 16^3 volume of s = 1 everywhere, TF opacity `a` (per dref = 1/16), seen orthographically
/// along -z from z = 2 (ray parameter t = 2 - z, span [1.5, 2.5]), no early termination.
/// With size 16 and half height 0.5 every ray origin is a multiple of 1/32: depths of
/// axis-aligned geometry at dyadic z are exact.
fn uniform_scene(a: f64, size: u32) -> Scene {
    let mut sc = scene(uniform_u8([16; 3], 255), ortho_from([0.0, 0.0, 2.0], 0.5), size);
    sc.transfer = TransferFunction::constant([MEDIUM_RGB[0], MEDIUM_RGB[1], MEDIUM_RGB[2], a]);
    sc.termination = 1.0;
    sc.background = BG;
    sc
}

/// The rectangle z = const covering [-1, 1]^2.
fn plane_at(z: f64, rgba: [f64; 4]) -> Mesh {
    shapes::rectangle(DVec3::new(-1.0, -1.0, z), DVec3::new(2.0, 0.0, 0.0), DVec3::new(0.0, 2.0, 0.0), rgba).unwrap()
}

fn layers_of(sc: &Scene) -> LayerImage {
    Geometry::from_scene(sc).layer_image(&sc.camera, sc.width, sc.height, sc.layers)
}

fn frame_of(w: u32, h: u32, rgb: Vec<[f64; 3]>) -> Frame {
    Frame::image(w, h, rgb.into_iter().map(|p| p.map(|c| c as f32)).collect())
}

fn assert_within(what: &str, got: &Frame, want: &Frame, tol: Tolerance) {
    let d = diff(got, want, &tol);
    assert!(d.within(&tol), "{what}: mean {:.3e} max {:.3e} p99 {:.3e} over tolerance {tol:?}", d.mean, d.max, d.p99);
}

/// Pixels in row-major order with their rays.
fn rays(cam: &Camera, w: u32, h: u32) -> Vec<(u32, u32, DVec3, DVec3)> {
    (0..h)
        .flat_map(|py| (0..w).map(move |px| (px, py)))
        .map(|(px, py)| {
            let (o, d) = cam.ray(px, py, w, h);
            (px, py, o, d)
        })
        .collect()
}

/// A uniform medium front to back, in closed form: over the kept length of each stretch
/// between layers, `alpha = 1 - (1 - a)^(L / dref)`; layers `C += T a rgb`; the opaque surface
/// `C += T rgb`, `T = 0`; then the background. `kept(p, q)` is the kept length in [p, q].
fn analytic(
    span: Option<(f64, f64)>,
    a: f64,
    dref: f64,
    kept: &dyn Fn(f64, f64) -> f64,
    layers: &[(f64, [f64; 4])],
    opaque: Option<(f64, [f64; 3])>,
) -> [f64; 3] {
    let t_end = opaque.map_or(f64::INFINITY, |o| o.0);
    let (mut c, mut tr) = (DVec3::ZERO, 1.0);
    let mut cur = span.map(|s| s.0);
    let mut medium = |c: &mut DVec3, tr: &mut f64, upto: f64| {
        if let (Some((_, t1)), Some(p)) = (span, cur) {
            let q = upto.min(t1).min(t_end);
            if q > p {
                let alpha = 1.0 - (1.0 - a).powf(kept(p, q) / dref);
                *c += *tr * alpha * v3(MEDIUM_RGB);
                *tr *= 1.0 - alpha;
                cur = Some(q);
            }
        }
    };
    for &(t, rgba) in layers.iter().filter(|l| l.0 < t_end) {
        medium(&mut c, &mut tr, t);
        c += tr * rgba[3] * DVec3::new(rgba[0], rgba[1], rgba[2]);
        tr *= 1.0 - rgba[3];
    }
    medium(&mut c, &mut tr, f64::INFINITY);
    if let Some((_, rgb)) = opaque {
        c += tr * v3(rgb);
        tr = 0.0;
    }
    (c + tr * v3(BG)).to_array()
}

fn whole(p: f64, q: f64) -> f64 {
    q - p
}

/// Entry and exit of the ray in the sphere of radius r about the origin.
fn sphere_hits(o: DVec3, d: DVec3, r: f64) -> Option<(f64, f64)> {
    let b = o.dot(d);
    let disc = b * b - (o.dot(o) - r * r);
    (disc >= 0.0).then(|| (-b - disc.sqrt(), -b + disc.sqrt()))
}

/// The smallest distance from the origin to a triangle's plane: the mesh (vertices on the unit
/// sphere, convex) lies between the spheres of this radius and of radius 1.
fn inscribed_radius(m: &Mesh) -> f64 {
    (0..m.triangles.len())
        .map(|i| {
            let [a, b, c] = m.corners(i);
            (b - a).cross(c - a).normalize().dot(a).abs()
        })
        .fold(f64::INFINITY, f64::min)
}

fn box_geometry(meshes: &[Mesh], clips: &[Clip]) -> Geometry {
    Geometry::new(meshes, clips, (DVec3::splat(-0.5), DVec3::splat(0.5)))
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const TETRA_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n";

// ---------------------------------------------------------------------------------------------
// OBJ loading

#[test]
fn shared_meshes_load_with_the_manifest_triangle_counts() {
    let Some(dir) = shared_meshes() else { return };
    let text = std::fs::read_to_string(dir.join("MANIFEST.json")).unwrap();
    let manifest: serde_json::Value = serde_json::from_str(&text).unwrap();
    let entries = manifest.as_array().expect("MANIFEST.json is a list");
    assert!(entries.len() >= 5, "expected the shared meshes, found {}", entries.len());
    for e in entries {
        let file = e["file"].as_str().unwrap();
        let m =
            geometry::load_obj(&dir.join(file), Some([1.0, 1.0, 1.0, 0.5]), None).unwrap_or_else(|err| panic!("{file}: {err}"));
        assert_eq!(m.triangles.len() as u64, e["triangles_after_fan"].as_u64().unwrap(), "{file}: triangles");
        // The manifest's `closed` matches edges by vertex index; `open_edges` by position, so a
        // mesh closed by index is closed here too (tube.obj, open by index at its texture
        // seam, is closed by position).
        if e["closed"].as_bool().unwrap() {
            assert_eq!(m.open_edges(), 0, "{file}: the manifest says closed");
        }
        if file == "teapot.obj" {
            assert!(m.open_edges() > 0, "the teapot has open rims");
        }
        let (lo, hi) = m.bounds();
        for k in 0..3 {
            let (want_lo, want_hi) = (e["bbox_min"][k].as_f64().unwrap(), e["bbox_max"][k].as_f64().unwrap());
            // The manifest rounds to six decimals.
            assert!((lo[k] - want_lo).abs() < 1e-6 && (hi[k] - want_hi).abs() < 1e-6, "{file}: bounds {lo:?}..{hi:?}");
        }
        assert!(m.opaque.iter().all(|o| !o), "{file}: a = 0.5 makes every triangle transparent");
    }
}

#[test]
fn materials_give_kd_and_dissolve_and_files_with_normals_keep_them() {
    let Some(dir) = shared_meshes() else { return };
    let sphere = geometry::load_obj(&dir.join("sphere_ico4.obj"), None, None).unwrap();
    assert!(sphere.colors.iter().all(|c| *c == [0.8, 0.8, 0.8, 1.0]), "ico4.mtl: Kd 0.8, d 1");
    assert!(sphere.opaque.iter().all(|&o| o), "d = 1 is opaque by default");
    let normals = sphere.normals.as_ref().expect("sphere_ico4.obj gives a normal for every face");
    assert!(normals.iter().flatten().all(|n| (n.length() - 1.0).abs() < 1e-9));
    let see_through = geometry::load_obj(&dir.join("sphere_ico4.obj"), None, Some(false)).unwrap();
    assert!(see_through.opaque.iter().all(|&o| !o), "opaque = false overrides a = 1");
    let cube = geometry::load_obj(&dir.join("cube.obj"), None, None).unwrap();
    let red = cube.colors.iter().filter(|c| **c == [1.0, 0.0, 0.0, 1.0]).count();
    assert_eq!(red, 2, "cube.obj: one red face of two triangles (usemtl red)");
    let teapot = geometry::load_obj(&dir.join("teapot.obj"), Some([0.1, 0.2, 0.3, 0.4]), None).unwrap();
    assert!(teapot.normals.is_none(), "teapot.obj has no normals");
}

#[test]
fn missing_material_library_is_an_error_only_without_a_color() {
    let Some(dir) = shared_meshes() else { return };
    let e = volcast::error::chain(
        &geometry::load_obj(&dir.join("tube.obj"), None, None).expect_err("tube.obj's fat_pipe.mtl is missing"),
    );
    assert!(e.contains("tube.obj") && e.contains("fat_pipe.mtl") && e.contains("color"), "{e}");
    assert!(geometry::load_obj(&dir.join("tube.obj"), Some([1.0, 0.0, 0.0, 0.5]), None).is_ok());
    let e =
        volcast::error::chain(&geometry::load_obj(&dir.join("teapot.obj"), None, None).expect_err("teapot.obj has no material"));
    assert!(e.contains("teapot.obj") && e.contains("no colour"), "{e}");
}

#[test]
fn missing_obj_file_is_an_error_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let e = volcast::error::chain(&geometry::load_obj(&d.path().join("nope.obj"), Some([1.0; 4]), None).unwrap_err());
    assert!(e.contains("nope.obj") && e.contains("not found"), "{e}");
}

#[test]
fn broken_obj_is_an_error_with_the_parser_message() {
    let d = tempfile::tempdir().unwrap();
    for (name, text, why) in [
        ("letters.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "face"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "face"),
        ("vertex.obj", "v 0 zero 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "position"),
    ] {
        let p = write(d.path(), name, text);
        let e = volcast::error::chain(&geometry::load_obj(&p, Some([1.0; 4]), None).expect_err(name));
        assert!(e.contains(name) && e.contains("cannot parse OBJ") && e.to_lowercase().contains(why), "{name}: {e}");
    }
}

#[test]
fn obj_without_triangles_is_an_error() {
    let d = tempfile::tempdir().unwrap();
    for (name, text) in [
        ("empty.obj", ""),
        ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
        ("lines.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nl 1 2\nf 1 2\n"),
        ("binary.obj", "\u{1}\u{2}garbage\n"),
    ] {
        let p = write(d.path(), name, text);
        let e = volcast::error::chain(&geometry::load_obj(&p, Some([1.0; 4]), None).expect_err(name));
        assert!(e.contains(name) && e.contains("no triangles"), "{name}: {e}");
    }
}

#[test]
fn non_finite_vertices_are_errors() {
    let d = tempfile::tempdir().unwrap();
    for (name, v) in [("nan.obj", "nan 0 0"), ("inf.obj", "0 1e999 0")] {
        let p = write(d.path(), name, &format!("v {v}\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
        let e = volcast::error::chain(&geometry::load_obj(&p, Some([1.0; 4]), None).expect_err(name));
        assert!(e.contains(name) && e.contains("not finite"), "{name}: {e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Transforms and the scene file

#[test]
fn transform_scales_then_rotates_then_translates() {
    let t = Transform { scale: v3([2.0, 1.0, 1.0]), rotate_deg: v3([0.0, 0.0, 90.0]), translate: v3([0.0, 0.0, 1.0]) };
    // (1, 1, 0) -> scale (2, 1, 0) -> 90 degrees about z (-1, 2, 0) -> translate (-1, 2, 1).
    assert!((t.point(v3([1.0, 1.0, 0.0])) - v3([-1.0, 2.0, 1.0])).length() < 1e-12);
    // Rotations go x first, then y: (0, 1, 0) -> about x (0, 0, 1) -> about y (1, 0, 0).
    // (y first would give (0, 0, 1).)
    let r = Transform { rotate_deg: v3([90.0, 90.0, 0.0]), ..Transform::IDENTITY };
    assert!((r.point(v3([0.0, 1.0, 0.0])) - v3([1.0, 0.0, 0.0])).length() < 1e-12);
    // A mesh moves the same way, and its normals by the inverse transpose.
    let mut m = Mesh::new("tri", vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]], [1.0; 4], None).unwrap();
    m.normals = Some(vec![[DVec3::new(1.0, 1.0, 0.0).normalize(); 3]]);
    let s = Transform { scale: v3([2.0, 1.0, 1.0]), ..Transform::IDENTITY };
    let m = m.transformed(&s).unwrap();
    assert_eq!(m.vertices[1], v3([2.0, 0.0, 0.0]));
    let n = m.normals.unwrap()[0][0];
    assert!((n - DVec3::new(0.5, 1.0, 0.0).normalize()).length() < 1e-12, "normal {n:?}");
}

#[test]
fn degenerate_transform_is_an_error() {
    let m = Mesh::new("tri", vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]], [1.0; 4], None).unwrap();
    let flat = Transform { scale: v3([1.0, 0.0, 1.0]), ..Transform::IDENTITY };
    let e = volcast::error::chain(&m.clone().transformed(&flat).unwrap_err());
    assert!(e.contains("tri") && e.contains("degenerate"), "{e}");
    let nan = Transform { translate: v3([f64::NAN, 0.0, 0.0]), ..Transform::IDENTITY };
    assert!(m.transformed(&nan).is_err());
}

const SCENE_HEAD: &str = "[volume]\nphantom = \"sphere\"\nsize = 8\n";

#[test]
fn scene_file_places_meshes_and_clips() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("m")).unwrap();
    write(&d.path().join("m"), "tetra.obj", TETRA_OBJ);
    let p = write(
        d.path(),
        "s.toml",
        &format!(
            r#"{SCENE_HEAD}
[render]
layers = 6
[[mesh]]
path = "m/tetra.obj"
color = [0.2, 0.4, 0.6, 0.5]
transform = {{ scale = 0.5, rotate = [0, 0, 90], translate = [0.1, 0, 0] }}
[[mesh]]
path = "m/tetra.obj"
color = [1, 1, 1, 0.5]
opaque = true
transform = {{ scale = [1, 2, 3] }}
[[clip]]
plane = [0, 0, 1, -0.25]
keep = "inside"
[[clip]]
path = "m/tetra.obj"
keep = "outside"
transform = {{ translate = [-0.5, -0.5, -0.5] }}
"#
        ),
    );
    let s = Scene::from_file(&p).unwrap();
    assert_eq!(s.layers, 6);
    assert_eq!(s.meshes.len(), 2);
    // Vertex (1, 0, 0): scale 0.5 -> (0.5, 0, 0), 90 about z -> (0, 0.5, 0), + (0.1, 0, 0).
    assert!(s.meshes[0].vertices.iter().any(|v| (*v - v3([0.1, 0.5, 0.0])).length() < 1e-12), "{:?}", s.meshes[0].vertices);
    assert!(s.meshes[0].opaque.iter().all(|o| !o));
    assert!(s.meshes[1].opaque.iter().all(|&o| o), "opaque = true with a < 1");
    assert!(s.meshes[1].vertices.contains(&v3([0.0, 0.0, 3.0])), "{:?}", s.meshes[1].vertices);
    assert_eq!(s.clips.len(), 2);
    assert_eq!(s.clips[1].keep, Keep::Outside);
    let g = Geometry::from_scene(&s);
    assert!(!g.keeps_point(v3([0.0, 0.0, 0.3])), "above the plane z = 0.25");
    assert!(!g.keeps_point(v3([-0.4, -0.4, -0.4])), "inside the moved tetrahedron, kept outside");
    assert!(g.keeps_point(v3([0.2, 0.2, 0.2])));
    // The defaults: four layers, no geometry.
    let p = write(d.path(), "plain.toml", SCENE_HEAD);
    let s = Scene::from_file(&p).unwrap();
    assert_eq!((s.layers, s.meshes.len(), s.clips.len()), (4, 0, 0));
}

#[test]
fn scene_file_geometry_mistakes_are_errors_naming_the_file() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "tetra.obj", TETRA_OBJ);
    write(d.path(), "open.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
    let cases: &[(&str, &str)] = &[
        ("[[mesh]]\npath = \"tetra.obj\"\ncolour = [1, 1, 1, 1]\n", "unknown field"),
        ("[[mesh]]\npath = \"tetra.obj\"\ntransform = { shear = 1 }\n", "unknown field"),
        ("[[mesh]]\npath = \"missing.obj\"\n", "missing.obj"),
        ("[[mesh]]\npath = \"tetra.obj\"\n", "no colour"),
        ("[[mesh]]\npath = \"tetra.obj\"\ncolor = [1, 1, 1, 2]\n", "[0, 1]"),
        ("[[mesh]]\npath = \"tetra.obj\"\ncolor = [1, 1, 1, 1]\ntransform = { scale = 0 }\n", "[[mesh]] 1"),
        ("[render]\nmode = \"mip\"\n[[mesh]]\npath = \"tetra.obj\"\ncolor = [1, 1, 1, 1]\n", "composite"),
        ("[render]\nlayers = 0\n", "layers"),
        ("[render]\nlayers = 17\n", "layers"),
        ("[[clip]]\nplane = [0, 0, 1, 0]\n", "keep"),
        ("[[clip]]\nplane = [0, 0, 1, 0]\nkeep = \"above\"\n", "unknown variant"),
        ("[[clip]]\nkeep = \"inside\"\n", "[[clip]] 1"),
        ("[[clip]]\npath = \"tetra.obj\"\nplane = [0, 0, 1, 0]\nkeep = \"inside\"\n", "not both"),
        ("[[clip]]\nplane = [0, 0, 0, 1]\nkeep = \"inside\"\n", "[[clip]] 1"),
        ("[[clip]]\nplane = [0, 0, 1, 0]\nkeep = \"inside\"\ntransform = { scale = 2 }\n", "mesh clips"),
        ("[[clip]]\npath = \"open.obj\"\nkeep = \"inside\"\n", "closed"),
    ];
    for (i, (body, want)) in cases.iter().enumerate() {
        let p = write(d.path(), "bad.toml", &format!("{SCENE_HEAD}{body}"));
        let e = match Scene::from_file(&p) {
            Ok(_) => panic!("case {i} must be refused:\n{body}"),
            Err(e) => volcast::error::chain(&e),
        };
        assert!(e.contains("bad.toml"), "case {i}: the error must name the scene: {e}");
        assert!(e.contains(want), "case {i}: expected {want:?} in: {e}");
    }
}

// ---------------------------------------------------------------------------------------------
// Layers: depths, edges, tangents

#[test]
fn icosphere_layer_depths_lie_between_the_inscribed_and_circumscribed_spheres() {
    let m = shapes::icosphere(3, [0.5, 0.5, 0.5, 0.5]).unwrap();
    let h = inscribed_radius(&m);
    assert!(h > 0.99 && h < 1.0, "inscribed radius {h}");
    let g = box_geometry(&[m], &[]);
    let cam = look_from([1.7, 1.1, 2.3], 40.0);
    let mut inner = 0;
    for (px, py, o, d) in rays(&cam, 64, 64) {
        let p = g.pixel(o, d, 16);
        let t: Vec<f64> = p.layers.iter().map(|l| l.t).collect();
        match (sphere_hits(o, d, 1.0), sphere_hits(o, d, h)) {
            (None, _) => assert!(t.is_empty(), "pixel ({px}, {py}) misses the sphere: {t:?}"),
            (Some(outer), Some(inside)) => {
                inner += 1;
                assert_eq!(t.len(), 2, "pixel ({px}, {py}): {t:?}");
                assert!(
                    outer.0 - DEPTH_EPS <= t[0] && t[0] <= inside.0 + DEPTH_EPS,
                    "entry {} not in [{}, {}]",
                    t[0],
                    outer.0,
                    inside.0
                );
                assert!(
                    inside.1 - DEPTH_EPS <= t[1] && t[1] <= outer.1 + DEPTH_EPS,
                    "exit {} not in [{}, {}]",
                    t[1],
                    inside.1,
                    outer.1
                );
            }
            (Some(_), None) => assert!(t.is_empty() || t.len() == 2, "pixel ({px}, {py}) grazes: {t:?}"),
        }
    }
    assert!(inner > 1000, "the view must cover the sphere ({inner} pixels)");
}

#[test]
fn camera_inside_a_closed_mesh_sees_one_layer_per_pixel() {
    let m = shapes::icosphere(2, [0.9, 0.3, 0.1, 0.4]).unwrap();
    let h = inscribed_radius(&m);
    let cam = Camera {
        eye: v3([0.1, -0.2, 0.05]),
        target: v3([0.3, 0.4, -0.2]),
        up: DVec3::Z,
        projection: Projection::Perspective { fov_deg: 100.0 },
    };
    let g = box_geometry(std::slice::from_ref(&m), &[]);
    for (px, py, o, d) in rays(&cam, 32, 32) {
        let p = g.pixel(o, d, 16);
        assert_eq!(p.layers.len(), 1, "pixel ({px}, {py}): {:?}", p.layers);
        let (_, lo) = sphere_hits(o, d, h).unwrap();
        let (_, hi) = sphere_hits(o, d, 1.0).unwrap();
        let t = p.layers[0].t;
        assert!(t > 0.0 && lo - DEPTH_EPS <= t && t <= hi + DEPTH_EPS, "pixel ({px}, {py}): t {t} not in [{lo}, {hi}]");
    }
    // Rendered over an empty volume, every pixel is that one layer over the background.
    let mut sc = scene(hashed_u8([8; 3]), cam, 32);
    sc.transfer = TransferFunction::constant([1.0, 1.0, 1.0, 0.0]);
    sc.meshes = vec![m];
    let f = cpu(&sc);
    let want = frame_of(32, 32, vec![(0.4 * v3([0.9, 0.3, 0.1]) + 0.6 * v3(BG)).to_array(); 32 * 32]);
    assert_within("inside the sphere", &f, &want, CPU_ANALYTIC_TOL);
}

/// Crossings of the ray with a mesh, as layers (the mesh transparent, no layer limit).
fn crossings(g: &Geometry, o: DVec3, d: DVec3) -> Vec<f64> {
    g.pixel(o, d, 16).layers.iter().map(|l| l.t).collect()
}

#[test]
fn rays_through_edges_and_vertices_of_a_box_cross_it_exactly_twice() {
    let cube = shapes::cuboid(DVec3::splat(-0.5), DVec3::splat(0.5), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let g = box_geometry(&[cube], &[]);
    // Axis-aligned rays on a 1/8 lattice: through face interiors, the faces' diagonals (shared
    // edges), the cube's edges and vertices (silhouette) and outside.
    for i in -6..=6 {
        for j in -6..=6 {
            let (x, y) = (i as f64 / 8.0, j as f64 / 8.0);
            for (o, d) in [(v3([x, y, 2.0]), -DVec3::Z), (v3([2.0, x, y]), -DVec3::X), (v3([y, -2.0, x]), DVec3::Y)] {
                let t = crossings(&g, o, d);
                if x.abs() < 0.5 && y.abs() < 0.5 {
                    assert_eq!(t, vec![1.5, 2.5], "ray {o:?} {d:?}");
                } else if x.abs() > 0.5 || y.abs() > 0.5 {
                    assert!(t.is_empty(), "ray {o:?} {d:?}: {t:?}");
                } else {
                    assert!(t.len().is_multiple_of(2), "silhouette ray {o:?} {d:?}: {t:?}");
                }
            }
        }
    }
    // Oblique rays aimed exactly at vertices and edge midpoints from many directions: the
    // crossing count of a closed mesh is even whatever rounding does near the edges.
    let mut aims = vec![];
    for k in 0..8u32 {
        let c = |b: u32| if k & b == 0 { -0.5 } else { 0.5 };
        aims.push(v3([c(1), c(2), c(4)]));
        aims.push(v3([0.0, c(2), c(4)]));
        aims.push(v3([c(1), 0.0, c(4)]));
    }
    for (n, aim) in aims.iter().enumerate() {
        for k in 0..40 {
            let a = (n * 40 + k) as f64;
            let dir = v3([(a * 0.7).sin(), (a * 1.3).cos(), (a * 0.37).sin() + 0.1]).normalize();
            let t = crossings(&g, *aim - 3.0 * dir, dir);
            assert!(t.len().is_multiple_of(2), "ray at {aim:?} along {dir:?}: {t:?}");
        }
    }
}

#[test]
fn an_edge_inside_a_flat_mesh_counts_once() {
    // Two triangles sharing the diagonal from (-1, -1) to (1, 1).
    let quad = plane_at(0.0, [1.0, 1.0, 1.0, 0.5]);
    let g = box_geometry(&[quad], &[]);
    for k in -7..=7 {
        let s = k as f64 / 8.0;
        // Exactly on the diagonal, axis-aligned (exact zeros) ...
        assert_eq!(crossings(&g, v3([s, s, 1.0]), -DVec3::Z).len(), 1, "axis ray at ({s}, {s})");
        // ... and oblique, aimed at the diagonal (zeros within rounding).
        for j in 0..25 {
            let a = (k * 25 + j) as f64;
            let dir = v3([(a * 0.9).sin() * 0.8, (a * 0.4).cos() * 0.8, -1.0]).normalize();
            let aim = v3([s, s, 0.0]);
            let n = crossings(&g, aim - 2.0 * dir, dir).len();
            assert_eq!(n, 1, "oblique ray at {aim:?} along {dir:?}");
        }
    }
}

#[test]
fn ray_tangent_to_a_mesh_crosses_it_zero_or_two_times() {
    let cube = shapes::cuboid(DVec3::splat(-0.5), DVec3::splat(0.5), [1.0, 1.0, 1.0, 0.5]).unwrap();
    let g = box_geometry(&[cube], &[]);
    // Rays in the plane of the top face: the face itself is edge-on (never hit), the side
    // faces are met on their top edge, both or neither.
    for k in -4..=4 {
        let z = k as f64 / 8.0;
        let t = crossings(&g, v3([-2.0, 0.5, z]), DVec3::X);
        assert!(t.is_empty() || t == vec![1.5, 2.5], "tangent ray at z = {z}: {t:?}");
    }
    // Rays touching the icosphere at a vertex, along a tangent direction.
    let m = shapes::icosphere(2, [1.0, 1.0, 1.0, 0.5]).unwrap();
    let g = box_geometry(std::slice::from_ref(&m), &[]);
    for (i, v) in m.vertices.iter().enumerate() {
        let w = v.cross(v3([0.3, (i as f64).sin(), 0.7])).normalize();
        let t = crossings(&g, *v - 2.0 * w, w);
        assert!(t.len().is_multiple_of(2), "tangent at vertex {i}: {t:?}");
        assert!(t.iter().all(|t| (t - 2.0).abs() < 0.2), "tangent at vertex {i} meets only near it: {t:?}");
    }
}

#[test]
fn layers_beyond_the_limit_are_dropped_and_counted() {
    let mut sc = uniform_scene(0.0, 16);
    let colors = [
        [1.0, 0.0, 0.0, 0.3],
        [0.0, 1.0, 0.0, 0.3],
        [0.0, 0.0, 1.0, 0.3],
        [1.0, 1.0, 0.0, 0.3],
        [0.0, 1.0, 1.0, 0.3],
        [1.0, 0.0, 1.0, 0.3],
    ];
    sc.meshes = colors.iter().enumerate().map(|(i, c)| plane_at(1.9 - 0.1 * i as f64, *c)).collect();
    sc.layers = 4;
    let li = layers_of(&sc);
    assert_eq!(li.dropped_layers, 2 * 16 * 16);
    assert_eq!(li.depth.len(), 5 * 16 * 16);
    let p = li.pixel(3, 5);
    assert_eq!(p.layers.iter().map(|l| l.rgba).collect::<Vec<_>>(), colors[..4].to_vec());
    // Only the first four composite.
    let layers: Vec<(f64, [f64; 4])> = p.layers.iter().map(|l| (l.t, l.rgba)).collect();
    let want = analytic(None, 0.0, 1.0 / 16.0, &whole, &layers, None);
    assert_within("four of six layers", &cpu(&sc), &frame_of(16, 16, vec![want; 256]), CPU_ANALYTIC_TOL);
}

#[test]
fn gpu_layers_are_measured_from_the_gpu_ray_origin() {
    let m = shapes::icosphere(2, [1.0, 1.0, 1.0, 0.5]).unwrap();
    for cam in [look_from([3e3, 2e3, 1e4], 0.01), ortho_from([3e3, 2e3, 1e4], 0.8), look_from([1.2, 0.9, 1.5], 50.0)] {
        let g = box_geometry(std::slice::from_ref(&m), &[]);
        let li = g.layer_image(&cam, 24, 24, 4);
        let gl = li.to_gpu(&cam);
        let plane = 24 * 24;
        let (q, dist) = cam.gpu_frame(DVec3::ZERO);
        let b = cam.basis();
        let (tx, ty) = cam.half_extents(24, 24);
        let mut checked = 0;
        for (px, py, o, d) in rays(&cam, 24, 24) {
            let i = (py * 24 + px) as usize;
            let x = (2.0 * (px as f64 + 0.5) / 24.0 - 1.0) * tx;
            let y = (1.0 - 2.0 * (py as f64 + 0.5) / 24.0) * ty;
            let lateral = x * b.r + y * b.u;
            // The GPU ray of common.wgsl's setup_ray.
            let (go, gd) = match cam.projection {
                Projection::Perspective { .. } => (q + dist * lateral, (b.f + lateral).normalize()),
                Projection::Orthographic { .. } => (q + lateral, b.f),
            };
            for k in 0..4 {
                let t = li.depth[k * plane + i];
                if t.is_finite() {
                    let p_gpu = go + gl.depth[k * plane + i] as f64 * gd;
                    let err = (p_gpu - (o + t * d)).length();
                    assert!(err < 1e-5, "camera {:?}: layer {k} of ({px}, {py}) is {err} off", cam.eye);
                    checked += 1;
                }
            }
        }
        assert!(checked > 100);
    }
}

// ---------------------------------------------------------------------------------------------
// Compositing through layers (CPU reference)

#[test]
fn transparent_layer_in_front_of_an_empty_volume_gives_exactly_bg_times_one_minus_a_plus_a_rgb() {
    let mut sc = scene(hashed_u8([12, 10, 9]), ortho_from([0.4, 0.3, 2.0], 0.8), 24);
    sc.transfer = TransferFunction::constant([0.5, 0.5, 0.5, 0.0]);
    let (a, rgb) = (0.25, [0.9, 0.3, 0.6]);
    sc.meshes =
        vec![shapes::rectangle(v3([-5.0, -5.0, 1.0]), v3([10.0, 0.0, 0.0]), v3([0.0, 10.0, 0.0]), [rgb[0], rgb[1], rgb[2], a])
            .unwrap()];
    let f = cpu(&sc);
    let want: [f32; 3] = [0, 1, 2].map(|c| (a * rgb[c] + (1.0 - a) * BG[c]) as f32);
    assert!(f.rgb.iter().all(|p| *p == want), "every pixel must be exactly {want:?}: {:?}", f.rgb[0]);
    assert!(f.counters.hits > 0 && f.counters.samples > 0, "the rays cross the (empty) volume");
}

#[test]
fn geometry_outside_every_ray_span_changes_no_pixel() {
    let mut sc = scene(hashed_u8([17, 13, 11]), look_from([1.1, 0.7, 1.4], 45.0), 40);
    sc.termination = 0.95;
    let plain = cpu(&sc);
    // A surface behind the camera and a clip that keeps everything: no segment is cut.
    sc.meshes = vec![plane_at(5.0, [1.0, 0.0, 0.0, 1.0])];
    sc.clips = vec![Clip::plane([0.0, 0.0, 1.0, -10.0], Keep::Inside).unwrap()];
    let with = cpu(&sc);
    assert!(plain.rgb == with.rgb, "the image must be bit-identical");
    assert_eq!(plain.counters, with.counters);
}

/// dt = 1/32 for the 16^3 scene at step 0.5; the span starts at t0 = 1.5 (z = 0.5).
const DT: f64 = 1.0 / 32.0;

#[test]
fn zero_alpha_layer_on_a_segment_boundary_changes_no_pixel() {
    let mut sc = uniform_scene(0.1, 16);
    sc.volume = std::sync::Arc::new(hashed_u8([16; 3]));
    sc.transfer = soft_tf();
    let plain = cpu(&sc);
    sc.meshes = vec![plane_at(0.5 - 5.0 * DT, [1.0, 1.0, 1.0, 0.0])];
    let li = layers_of(&sc);
    assert!(li.depth[..256].iter().all(|&t| t == 1.5 + 5.0 * DT), "the layer must sit exactly on b_5");
    let with = cpu(&sc);
    assert!(plain.rgb == with.rgb, "samples stay where they were: bit-identical");
    assert_eq!(plain.counters.samples, with.counters.samples);
}

#[test]
fn layer_on_a_sample_position_splits_its_segment_continuously() {
    let mut sc = uniform_scene(0.1, 16);
    sc.volume = std::sync::Arc::new(hashed_u8([16; 3]));
    sc.transfer = soft_tf();
    let rgba = [0.2, 0.9, 0.4, 0.5];
    let eps = 2f64.powi(-30);
    for z in [0.5 - 5.5 * DT, 0.5 - 5.0 * DT] {
        let at = |dz: f64| {
            let mut s = sc.clone();
            s.meshes = vec![plane_at(z + dz, rgba)];
            cpu(&s)
        };
        let exact = at(0.0);
        for dz in [-eps, eps] {
            assert_within(&format!("layer at z = {z} moved by {dz:e}"), &at(dz), &exact, LAYER_CONTINUITY_TOL);
        }
    }
    // On the midpoint the segment becomes two samples: one more per ray than on a boundary.
    sc.meshes = vec![plane_at(0.5 - 5.5 * DT, rgba)];
    let mid = cpu(&sc);
    sc.meshes = vec![plane_at(0.5 - 5.0 * DT, rgba)];
    let edge = cpu(&sc);
    assert_eq!(mid.counters.samples, edge.counters.samples + mid.counters.hits);
}

#[test]
fn layers_on_boundaries_and_sample_positions_match_the_closed_form() {
    let a = 0.1;
    let rgba = [0.2, 0.9, 0.4, 0.5];
    for k in [0.0, 5.0, 5.5, 31.5, 32.0] {
        let mut sc = uniform_scene(a, 16);
        sc.meshes = vec![plane_at(0.5 - k * DT, rgba)];
        let want: Vec<[f64; 3]> = rays(&sc.camera, 16, 16)
            .iter()
            .map(|&(_, _, o, d)| {
                analytic(
                    setup_span(o, d, DVec3::splat(-0.5), DVec3::splat(0.5)),
                    a,
                    1.0 / 16.0,
                    &whole,
                    &[(1.5 + k * DT, rgba)],
                    None,
                )
            })
            .collect();
        assert_within(&format!("layer at b_{k}"), &cpu(&sc), &frame_of(16, 16, want), CPU_ANALYTIC_TOL);
    }
}

/// A 16^3 u8 volume of 16 k + 8 in slice k: trilinear reconstruction of a linear function is
/// exact, so `s(z) = 256 (z + 0.5) / 255` between the first and last slice centres (clamped
/// outside). With the TF `s * (1, 0.5, 0.25, 0.4)` every sample's position shows in the image.
fn ramp_scene() -> (Scene, impl Fn(f64) -> [f64; 4]) {
    let data = (0..16 * 16 * 16).map(|i| (16 * (i / 256) + 8) as u8).collect();
    let vol = Volume::new(Path::new("ramp"), [16; 3], [1.0; 3], VoxelData::U8(data)).unwrap();
    let mut sc = uniform_scene(0.0, 16);
    sc.volume = std::sync::Arc::new(vol);
    sc.transfer = TransferFunction::new(vec![[0.0, 0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.5, 0.25, 0.4]]).unwrap();
    let tf = |z: f64| {
        let s = (256.0 * (z.clamp(-0.5 + DT, 0.5 - DT) + 0.5) / 255.0).clamp(0.0, 1.0);
        [s, 0.5 * s, 0.25 * s, 0.4 * s]
    };
    (sc, tf)
}

#[test]
fn pieces_are_sampled_at_their_own_midpoints_on_a_ramp() {
    // The rule of docs/GEOMETRY.md section 5, written out for a ray along -z (t = 2 - z,
    // span [1.5, 2.5], 32 segments): cut each segment at the layer and at the clip flip,
    // sample every kept piece at its midpoint over its own length.
    let rgba = [0.3, 0.8, 0.6, 0.45];
    let dref = 1.0 / 16.0;
    for (layer_k, clip_z) in [(5.0, None), (5.5, None), (5.25, Some(0.1)), (7.001, Some(-0.2037)), (0.0, Some(0.5 - 9.5 * DT))] {
        let (mut sc, tf) = ramp_scene();
        sc.meshes = vec![plane_at(0.5 - layer_k * DT, rgba)];
        // Keep z <= clip_z.
        sc.clips = clip_z.map(|z| Clip::plane([0.0, 0.0, 1.0, -z], Keep::Inside).unwrap()).into_iter().collect();
        let t_layer = 1.5 + layer_k * DT;
        let t_flip = clip_z.map_or(f64::NEG_INFINITY, |z| 2.0 - z);
        let (mut c, mut tr, mut done_layer) = (DVec3::ZERO, 1.0, false);
        for i in 0..32 {
            let (ta, tb) = (1.5 + i as f64 * DT, 1.5 + (i + 1) as f64 * DT);
            let mut cuts = vec![ta, tb];
            cuts.extend([t_layer, t_flip].into_iter().filter(|&t| t > ta && t < tb));
            cuts.sort_by(f64::total_cmp);
            for w in cuts.windows(2) {
                if !done_layer && t_layer <= w[0] {
                    c += tr * rgba[3] * DVec3::new(rgba[0], rgba[1], rgba[2]);
                    tr *= 1.0 - rgba[3];
                    done_layer = true;
                }
                let mid = 0.5 * (w[0] + w[1]);
                if w[1] > w[0] && mid >= t_flip {
                    let s = tf(2.0 - mid);
                    let alpha = 1.0 - (1.0 - s[3]).powf((w[1] - w[0]) / dref);
                    c += tr * alpha * DVec3::new(s[0], s[1], s[2]);
                    tr *= 1.0 - alpha;
                }
            }
        }
        let want = (c + tr * v3(BG)).to_array();
        let what = format!("layer at b_{layer_k}, clip at {clip_z:?}");
        assert_within(&what, &cpu(&sc), &frame_of(16, 16, vec![want; 256]), CPU_ANALYTIC_TOL);
    }
}

#[test]
fn transparent_sphere_around_volume_matches_analytic() {
    let mut sc = scene(hashed_u8([16, 14, 12]), look_from([1.1, 0.8, 1.3], 45.0), 48);
    sc.termination = 1.0;
    // The volume alone over black and over white gives its colour C and transparency T.
    sc.background = [0.0; 3];
    let c_v = cpu(&sc);
    sc.background = [1.0; 3];
    let c_t = cpu(&sc);
    sc.background = BG;
    let s = [0.2, 0.6, 0.9, 0.3];
    sc.meshes = vec![shapes::icosphere(3, s).unwrap()];
    let li = layers_of(&sc);
    let (lo, hi) = sc.volume.world_box();
    let mut around = 0;
    let want: Vec<[f64; 3]> = rays(&sc.camera, 48, 48)
        .iter()
        .map(|&(px, py, o, d)| {
            let p = li.pixel(px, py);
            let i = (py * 48 + px) as usize;
            let (cv, tv) = ([0, 1, 2].map(|k| c_v.rgb[i][k] as f64), [0, 1, 2].map(|k| (c_t.rgb[i][k] - c_v.rgb[i][k]) as f64));
            let over = |inner: [f64; 3]| [0, 1, 2].map(|k| s[3] * s[k] + (1.0 - s[3]) * inner[k]);
            let vol = |behind: [f64; 3]| [0, 1, 2].map(|k| cv[k] + tv[k] * behind[k]);
            match p.layers.len() {
                0 => vol(BG),
                2 => {
                    if let Some((t0, t1)) = setup_span(o, d, v3(lo), v3(hi)) {
                        assert!(p.layers[0].t < t0 && p.layers[1].t > t1, "the sphere contains the box");
                        around += 1;
                    }
                    over(vol(over(BG)))
                }
                n => panic!("pixel ({px}, {py}): {n} layers"),
            }
        })
        .collect();
    assert!(around > 500, "rays through sphere and box: {around}");
    assert_within("sphere around the volume", &cpu(&sc), &frame_of(48, 48, want), CPU_ANALYTIC_TOL);
}

#[test]
fn sphere_cutting_through_the_volume_matches_analytic() {
    let a = 0.08;
    let mut sc = uniform_scene(a, 48);
    sc.camera = look_from([1.1, 0.8, 1.3], 45.0);
    let s = [0.9, 0.2, 0.7, 0.35];
    let place = Transform { scale: DVec3::splat(0.4), translate: v3([0.3, 0.1, 0.0]), ..Transform::IDENTITY };
    sc.meshes = vec![shapes::icosphere(3, s).unwrap().transformed(&place).unwrap()];
    let li = layers_of(&sc);
    let mut inside = 0;
    let want: Vec<[f64; 3]> = rays(&sc.camera, 48, 48)
        .iter()
        .map(|&(px, py, o, d)| {
            let span = setup_span(o, d, DVec3::splat(-0.5), DVec3::splat(0.5));
            let layers: Vec<(f64, [f64; 4])> = li.pixel(px, py).layers.iter().map(|l| (l.t, l.rgba)).collect();
            if let Some((t0, t1)) = span {
                inside += layers.iter().filter(|l| l.0 > t0 && l.0 < t1).count();
            }
            analytic(span, a, 1.0 / 16.0, &whole, &layers, None)
        })
        .collect();
    assert!(inside > 500, "layers inside the volume: {inside}");
    assert_within("sphere through the volume", &cpu(&sc), &frame_of(48, 48, want), CPU_ANALYTIC_TOL);
}

#[test]
fn two_intersecting_meshes_interleave_where_object_sorting_fails() {
    // Box A spans z in [-0.2, 0.4], box B z in [-0.4, 0.2]: straight down, a ray meets A, B,
    // A, B. Sorting the objects (A's centre is nearer) would composite A, A, B, B.
    let (ra, rb) = ([1.0, 0.0, 0.0, 0.5], [0.0, 0.0, 1.0, 0.5]);
    let a = shapes::cuboid(v3([-0.3, -0.3, -0.2]), v3([0.3, 0.3, 0.4]), ra).unwrap();
    let b = shapes::cuboid(v3([-0.25, -0.25, -0.4]), v3([0.35, 0.35, 0.2]), rb).unwrap();
    let mut sc = uniform_scene(0.0, 16);
    sc.meshes = vec![a, b];
    let li = layers_of(&sc);
    let f = cpu(&sc);
    let mut both = 0;
    for (px, py, o, _) in rays(&sc.camera, 16, 16) {
        let (x, y) = (o.x, o.y);
        let inside = |lo: f64, hi: f64| x > lo && x < hi && y > lo && y < hi;
        if !(inside(-0.3, 0.3) && inside(-0.25, 0.35)) {
            continue;
        }
        both += 1;
        let p = li.pixel(px, py);
        let order: Vec<[f64; 4]> = p.layers.iter().map(|l| l.rgba).collect();
        assert_eq!(order, vec![ra, rb, ra, rb], "pixel ({px}, {py}) must interleave");
        let layers: Vec<(f64, [f64; 4])> = p.layers.iter().map(|l| (l.t, l.rgba)).collect();
        let want = analytic(None, 0.0, 1.0, &whole, &layers, None);
        let sorted = analytic(None, 0.0, 1.0, &whole, &[(1.0, ra), (2.0, ra), (3.0, rb), (4.0, rb)], None);
        let got = f.pixel(px, py).map(|c| c as f64);
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() <= CPU_ANALYTIC_TOL.max, "pixel ({px}, {py}): {got:?} vs {want:?}");
        }
        assert!((got[0] - sorted[0]).abs() > 0.1, "object order would differ visibly: {got:?} vs {sorted:?}");
    }
    assert!(both >= 36, "pixels in both boxes: {both}");
}

#[test]
fn opaque_quad_ends_the_ray() {
    let a = 0.1;
    let mut sc = uniform_scene(a, 16);
    let q = [0.1, 0.9, 0.3];
    sc.meshes = vec![plane_at(0.0, [q[0], q[1], q[2], 1.0])];
    let f = cpu(&sc);
    let want: Vec<[f64; 3]> = rays(&sc.camera, 16, 16)
        .iter()
        .map(|&(_, _, o, d)| {
            analytic(setup_span(o, d, DVec3::splat(-0.5), DVec3::splat(0.5)), a, 1.0 / 16.0, &whole, &[], Some((2.0, q)))
        })
        .collect();
    assert_within("opaque quad at z = 0", &f, &frame_of(16, 16, want), CPU_ANALYTIC_TOL);
    // The quad sits on b_16 of 32 segments: exactly the first 16 are sampled, and every ray
    // stops there (an opaque surface is a termination).
    assert_eq!(f.counters.samples, 16 * f.counters.hits);
    assert_eq!(f.counters.terminated, f.counters.rays);
}

#[test]
fn clip_plane_through_a_uniform_box_gives_one_minus_exp_sigma_chord() {
    let a = 0.1;
    let dref = 1.0 / 16.0;
    // Inside: 0.3 x + 0.2 y + z - 0.1 <= 0, i.e. z <= zc(x, y) = 0.1 - 0.3 x - 0.2 y.
    let plane = [0.3, 0.2, 1.0, -0.1];
    for keep in [Keep::Inside, Keep::Outside] {
        for mode in [Mode::Composite, Mode::Xray, Mode::Mip] {
            let mut sc = uniform_scene(a, 32);
            sc.mode = mode;
            sc.clips = vec![Clip::plane(plane, keep).unwrap()];
            let want: Vec<[f64; 3]> = rays(&sc.camera, 32, 32)
                .iter()
                .map(|&(_, _, o, _)| {
                    let zc = 0.1 - 0.3 * o.x - 0.2 * o.y;
                    let below = (zc + 0.5).clamp(0.0, 1.0);
                    let l = if keep == Keep::Inside { below } else { 1.0 - below };
                    let m = v3(MEDIUM_RGB);
                    let px = match mode {
                        Mode::Composite => {
                            let tr = (1.0 - a).powf(l / dref);
                            (1.0 - tr) * m + tr * v3(BG)
                        }
                        // D = sigma L; pixel = exp(-D) bg + (1 - exp(-D)) rgb.
                        Mode::Xray => {
                            let tr = (-(-(1.0 - a).ln() * l / dref)).exp();
                            tr * v3(BG) + (1.0 - tr) * m
                        }
                        Mode::Mip if l > 0.0 => a * m + (1.0 - a) * v3(BG),
                        Mode::Mip => v3(BG),
                        Mode::Iso => unreachable!("the loop covers composite, xray and mip"),
                    };
                    px.to_array()
                })
                .collect();
            assert_within(
                &format!("plane clip, keep {keep:?}, {}", mode.name()),
                &cpu(&sc),
                &frame_of(32, 32, want),
                CPU_ANALYTIC_TOL,
            );
        }
    }
}

#[test]
fn clip_sphere_keeps_a_chord_between_the_inscribed_and_circumscribed_spheres() {
    let a = 0.15;
    let dref = 1.0 / 16.0;
    let r = 0.45;
    let sphere = shapes::icosphere(3, [1.0; 4]).unwrap();
    let h = inscribed_radius(&sphere) * r;
    let sphere = sphere.transformed(&Transform { scale: DVec3::splat(r), ..Transform::IDENTITY }).unwrap();
    let mut sc = uniform_scene(a, 32);
    sc.clips = vec![Clip::mesh(sphere, Keep::Inside).unwrap()];
    let li = layers_of(&sc);
    let f = cpu(&sc);
    let pixel = |l: f64| {
        let tr = (1.0 - a).powf(l / dref);
        ((1.0 - tr) * v3(MEDIUM_RGB) + tr * v3(BG)).to_array()
    };
    let chord = |o: DVec3, d: DVec3, r: f64| sphere_hits(o, d, r).map_or(0.0, |(p, q)| q - p);
    let mut cut = 0;
    for (px, py, o, d) in rays(&sc.camera, 32, 32) {
        let got = f.pixel(px, py).map(|c| c as f64);
        let (lo, hi) = (pixel(chord(o, d, h)), pixel(chord(o, d, r)));
        for k in 0..3 {
            let (a, b) = (lo[k].min(hi[k]), lo[k].max(hi[k]));
            assert!(
                got[k] >= a - BOUND_EPS && got[k] <= b + BOUND_EPS,
                "pixel ({px}, {py}) channel {k}: {} not in [{a}, {b}]",
                got[k]
            );
        }
        // Exactly: the kept chord between the stored flips (-inf: not kept from the start).
        let flips = li.pixel(px, py).clip;
        if chord(o, d, h) > 0.0 {
            assert_eq!(flips.len(), 3, "pixel ({px}, {py}): {flips:?}");
            assert_eq!(flips[0], f64::NEG_INFINITY);
            let want = pixel(flips[2] - flips[1]);
            assert!((0..3).all(|k| (got[k] - want[k]).abs() <= CPU_ANALYTIC_TOL.max), "pixel ({px}, {py}): {got:?} vs {want:?}");
            cut += 1;
        }
    }
    assert!(cut > 300, "rays through the clip sphere: {cut}");
}

#[test]
fn teapot_layers_cover_its_silhouette_and_report_their_time() {
    let Some(dir) = shared_meshes() else { return };
    // The teapot (x -3..3.43, y 0..3.15, z -2..2) scaled into the unit box.
    let place = Transform { scale: DVec3::splat(0.15), translate: v3([-0.03, -0.24, 0.0]), ..Transform::IDENTITY };
    let teapot =
        geometry::load_obj(&dir.join("teapot.obj"), Some([0.8, 0.7, 0.2, 0.4]), None).unwrap().transformed(&place).unwrap();
    let g = box_geometry(&[teapot], &[]);
    let cam = look_from([1.1, 0.8, 1.3], 45.0);
    let start = std::time::Instant::now();
    let li = g.layer_image(&cam, 256, 256, 4);
    let ms = start.elapsed().as_secs_f64() * 1e3;
    eprintln!("teapot (6320 triangles) 256x256 layer image: {ms:.1} ms on {} threads", rayon::current_num_threads());
    let covered = (0..256 * 256).filter(|&i| li.depth[i].is_finite()).count();
    assert!(covered > 256 * 256 / 10, "the teapot covers {covered} pixels");
    // An open mesh may be crossed an odd number of times; the layers come in depth order.
    for i in 0..256 * 256 {
        for k in 1..4 {
            assert!(li.depth[k * 65536 + i] >= li.depth[(k - 1) * 65536 + i]);
        }
    }
}

#[test]
fn fragment_path_refuses_geometry_until_it_renders_it() {
    // OpenCL and wgpu's compute path render geometry, single- and multi-pass
    // (tests/geometry_passes.rs); the fragment path refuses it, single- and multi-pass.
    let mut sc = uniform_scene(0.1, 8);
    sc.clips = vec![Clip::plane([0.0, 0.0, 1.0, 0.0], Keep::Inside).unwrap()];
    for passes in [volcast::scene::Passes::Single, volcast::scene::Passes::Multi] {
        sc.passes = passes;
        let e = backend(volcast::backend::BackendKind::Fragment)
            .render(&sc)
            .expect_err("geometry must not be dropped silently")
            .to_string();
        assert!(e.contains("geometry") && e.contains("fragment"), "{passes:?}: {e}");
    }
}
