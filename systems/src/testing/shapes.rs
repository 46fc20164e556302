//! Geometry as code: the meshes tests, benchmarks, examples and the baker build scenes from.
//! Every shape is wound counter-clockwise seen from outside, with unit vertex normals.

use glam::{Vec2, Vec3};

use crate::scene::components::MeshData;

/// A `size.x` × `size.y` rectangle in the XZ plane centred on the origin, facing +Y, split into
/// `nx` × `nz` cells (two triangles each), with UVs over [0, 1]² in both UV sets.
pub fn grid_plane(size: Vec2, nx: u32, nz: u32) -> MeshData {
    let (nx, nz) = (nx.max(1), nz.max(1));
    let mut m = MeshData { name: "plane".into(), ..Default::default() };
    for j in 0..=nz {
        for i in 0..=nx {
            let (u, v) = (i as f32 / nx as f32, j as f32 / nz as f32);
            m.positions.push(Vec3::new((u - 0.5) * size.x, 0.0, (v - 0.5) * size.y));
            m.normals.push(Vec3::Y);
            m.uv0.push(Vec2::new(u, v));
            m.uv1.push(Vec2::new(u, v));
        }
    }
    let row = nx + 1;
    for j in 0..nz {
        for i in 0..nx {
            let a = j * row + i;
            let (b, c, d) = (a + 1, a + row + 1, a + row);
            // Counter-clockwise seen from +Y.
            m.indices.extend_from_slice(&[a, d, c, a, c, b]);
        }
    }
    m
}

/// An axis-aligned box from `lo` to `hi`, each face a grid of `n` × `n` cells sharing its edge vertices
/// with neighbouring faces only by position (faces have their own vertices so normals stay flat).
pub fn cuboid(lo: Vec3, hi: Vec3, n: u32) -> MeshData {
    let n = n.max(1);
    let mut m = MeshData { name: "box".into(), ..Default::default() };
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = m.positions.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    let (s, t) = (i as f32 / n as f32, j as f32 / n as f32);
                    let mut p = Vec3::ZERO;
                    p[axis] = if sign > 0.0 { hi[axis] } else { lo[axis] };
                    // Exact at both ends of each edge, so neighbouring faces meet without cracks.
                    p[ua] = if i == n { hi[ua] } else { lo[ua] + (hi[ua] - lo[ua]) * s };
                    p[va] = if j == n { hi[va] } else { lo[va] + (hi[va] - lo[va]) * t };
                    let mut normal = Vec3::ZERO;
                    normal[axis] = sign;
                    m.positions.push(p);
                    m.normals.push(normal);
                    m.uv0.push(Vec2::new(s, t));
                }
            }
            let row = n + 1;
            for j in 0..n {
                for i in 0..n {
                    let a = base + j * row + i;
                    let (b, c, d) = (a + 1, a + row + 1, a + row);
                    if sign > 0.0 {
                        m.indices.extend_from_slice(&[a, b, c, a, c, d]);
                    } else {
                        m.indices.extend_from_slice(&[a, c, b, a, d, c]);
                    }
                }
            }
        }
    }
    m
}

/// A unit-radius icosphere centred on the origin: an icosahedron subdivided `subdivisions` times,
/// vertices projected onto the sphere (shared between faces: a closed mesh).
pub fn icosphere(subdivisions: u32) -> MeshData {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0), (1.0, t, 0.0), (-1.0, -t, 0.0), (1.0, -t, 0.0),
        (0.0, -1.0, t), (0.0, 1.0, t), (0.0, -1.0, -t), (0.0, 1.0, -t),
        (t, 0.0, -1.0), (t, 0.0, 1.0), (-t, 0.0, -1.0), (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut mid = std::collections::HashMap::new();
        let mut next = Vec::with_capacity(faces.len() * 4);
        let mut midpoint = |a: u32, b: u32, positions: &mut Vec<Vec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                positions.push(((positions[a as usize] + positions[b as usize]) * 0.5).normalize());
                positions.len() as u32 - 1
            })
        };
        for [a, b, c] in faces {
            let ab = midpoint(a, b, &mut positions);
            let bc = midpoint(b, c, &mut positions);
            let ca = midpoint(c, a, &mut positions);
            next.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    MeshData {
        name: "icosphere".into(),
        normals: positions.clone(),
        positions,
        indices: faces.into_iter().flatten().collect(),
        ..Default::default()
    }
}

/// `mesh` with every position mapped by `f` (normals are kept: use for translations and uniform scales).
pub fn mapped(mut mesh: MeshData, f: impl Fn(Vec3) -> Vec3) -> MeshData {
    for p in &mut mesh.positions {
        *p = f(*p);
    }
    mesh
}

/// `mesh` with its winding reversed and normals flipped (an inward-facing shell).
pub fn inverted(mut mesh: MeshData) -> MeshData {
    for t in mesh.indices.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    for n in &mut mesh.normals {
        *n = -*n;
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_valid_and_sized() {
        let p = grid_plane(Vec2::ONE, 4, 3);
        assert_eq!(p.triangle_count(), 24);
        p.validate().unwrap();
        let b = cuboid(Vec3::ZERO, Vec3::ONE, 2);
        assert_eq!(b.triangle_count(), 6 * 8);
        b.validate().unwrap();
        let s = icosphere(2);
        assert_eq!(s.triangle_count(), 20 * 16);
        s.validate().unwrap();
        assert!(s.positions.iter().all(|p| (p.length() - 1.0).abs() < 1e-6));
    }

    #[test]
    fn faces_point_outward() {
        for m in [cuboid(Vec3::splat(-1.0), Vec3::ONE, 2), icosphere(1)] {
            for t in 0..m.triangle_count() {
                let [a, b, c] = m.triangle(t).map(|i| m.positions[i as usize]);
                let n = (b - a).cross(c - a);
                assert!(n.dot((a + b + c) / 3.0) > 0.0, "{} triangle {t} faces inward", m.name);
            }
        }
        let p = grid_plane(Vec2::ONE, 1, 1);
        let [a, b, c] = p.triangle(0).map(|i| p.positions[i as usize]);
        assert!((b - a).cross(c - a).y > 0.0);
    }
}
