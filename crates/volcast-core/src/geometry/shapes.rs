//! Meshes built in code: an icosphere, a box and a rectangle, for tests and demos. Vertices
//! are shared between triangles (closed shapes are closed by index and by position).

use super::Mesh;
use crate::error::Result;
use glam::DVec3;
use std::collections::HashMap;

/// The unit sphere's icosahedron subdivided `levels` times (20 * 4^levels triangles), every
/// vertex on the sphere, triangles wound counter-clockwise seen from outside.
pub fn icosphere(levels: u32, color: [f64; 4]) -> Result<Mesh> {
    let p = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<DVec3> = [
        [-1.0, p, 0.0],
        [1.0, p, 0.0],
        [-1.0, -p, 0.0],
        [1.0, -p, 0.0],
        [0.0, -1.0, p],
        [0.0, 1.0, p],
        [0.0, -1.0, -p],
        [0.0, 1.0, -p],
        [p, 0.0, -1.0],
        [p, 0.0, 1.0],
        [-p, 0.0, -1.0],
        [-p, 0.0, 1.0],
    ]
    .iter()
    .map(|a| DVec3::from_array(*a).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut m = |a: u32, b: u32, v: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        f = f
            .iter()
            .flat_map(|&[a, b, c]| {
                let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    Mesh::new(format!("icosphere({levels})"), v, f, color, None)
}

/// The closed box `[lo, hi]`, two triangles a face, wound outwards.
pub fn cuboid(lo: DVec3, hi: DVec3, color: [f64; 4]) -> Result<Mesh> {
    let c = |i: u32| {
        DVec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let v = (0..8).map(c).collect();
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    let f = quads.iter().flat_map(|&[a, b, c, d]| [[a, b, c], [a, c, d]]).collect();
    Mesh::new("box", v, f, color, None)
}

/// The rectangle `corner + [0, 1] u + [0, 1] v`, two triangles.
pub fn rectangle(corner: DVec3, u: DVec3, v: DVec3, color: [f64; 4]) -> Result<Mesh> {
    let verts = vec![corner, corner + u, corner + u + v, corner + v];
    Mesh::new("rectangle", verts, vec![[0, 1, 2], [0, 2, 3]], color, None)
}
