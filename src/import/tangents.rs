//! MikkTSpace tangents for meshes whose normal map has no `TANGENT` attribute to go with it, as the
//! glTF specification asks ("When tangents are not specified, client implementations SHOULD
//! calculate tangents using default MikkTSpace algorithms"). The algorithm is the `mikktspace`
//! crate's (a port of the reference implementation); this file only feeds it triangles and writes
//! its per-corner results back into an indexed mesh.

use std::collections::HashMap;

use raylit_systems::glam::{Vec2, Vec4};
use raylit_systems::MeshData;

/// The triangle list seen by `mikktspace`, collecting one tangent per triangle corner.
struct Corners<'a> {
    mesh: &'a MeshData,
    uv: &'a [Vec2],
    tangents: Vec<Vec4>,
}

impl mikktspace::Geometry for Corners<'_> {
    fn num_faces(&self) -> usize {
        self.mesh.triangle_count()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.positions[self.mesh.indices[3 * face + vert] as usize].into()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.normals[self.mesh.indices[3 * face + vert] as usize].into()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        self.uv[self.mesh.indices[3 * face + vert] as usize].into()
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        // MikkTSpace's bitangent runs along increasing v; glTF's v runs down the image while a
        // normal map's +Y is up the image, so the sign is negated (the same as running MikkTSpace
        // on (u, 1 − v)). The Khronos sample assets that ship tangents (FlightHelmet,
        // LightsPunctualLamp) agree: their signs are the negated ones at > 99.9 % of corners.
        let [x, y, z, w] = tangent;
        self.tangents[3 * face + vert] = Vec4::new(x, y, z, -w);
    }
}

/// Fills `mesh.tangents` (sign: see `set_tangent_encoded`) from its normals and UV set `uv_set` (0 or 1). A vertex whose corners get
/// different tangents (a UV seam or mirrored UVs) is split into one vertex per distinct tangent,
/// with all its other attributes copied. Returns `false`, leaving the mesh as it was, when the mesh
/// has no normals or no such UV set, or when the algorithm fails.
pub fn generate_tangents(mesh: &mut MeshData, uv_set: u32) -> bool {
    let uv = if uv_set == 0 { &mesh.uv0 } else { &mesh.uv1 };
    if mesh.normals.is_empty() || uv.is_empty() || mesh.triangle_count() == 0 {
        return false;
    }
    let mut corners = Corners { mesh, uv, tangents: vec![Vec4::ZERO; mesh.indices.len()] };
    if !mikktspace::generate_tangents(&mut corners) {
        return false;
    }
    let per_corner = corners.tangents;
    // Re-index: the first corner of each vertex keeps the vertex; a corner with another tangent
    // gets a copy of the vertex (one per distinct tangent).
    let n = mesh.positions.len();
    let mut tangents = vec![Vec4::ZERO; n];
    let mut assigned = vec![false; n];
    let mut copies: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let mut new_indices = Vec::with_capacity(mesh.indices.len());
    let mut extra: Vec<u32> = Vec::new();
    for (corner, &v) in mesh.indices.iter().enumerate() {
        let t = per_corner[corner];
        let key = (v, t.to_array().map(f32::to_bits));
        let vi = v as usize;
        if !assigned[vi] {
            assigned[vi] = true;
            tangents[vi] = t;
            copies.insert(key, v);
            new_indices.push(v);
        } else if let Some(&existing) = copies.get(&key) {
            new_indices.push(existing);
        } else {
            let index = (n + extra.len()) as u32;
            extra.push(v);
            tangents.push(t);
            copies.insert(key, index);
            new_indices.push(index);
        }
    }
    fn extend<T: Copy>(attribute: &mut Vec<T>, extra: &[u32]) {
        if !attribute.is_empty() {
            for &v in extra {
                attribute.push(attribute[v as usize]);
            }
        }
    }
    extend(&mut mesh.positions, &extra);
    extend(&mut mesh.normals, &extra);
    extend(&mut mesh.uv0, &extra);
    extend(&mut mesh.uv1, &extra);
    extend(&mut mesh.colors, &extra);
    mesh.indices = new_indices;
    mesh.tangents = tangents;
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use raylit_systems::glam::Vec3;

    /// A unit quad in the XY plane facing +Z, UVs with u along +X and v along −Y (glTF's v points down
    /// the image, so "up" in the texture is −v).
    fn quad(flip_u: bool) -> MeshData {
        let u = |x: f32| if flip_u { 1.0 - x } else { x };
        MeshData {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
            normals: vec![Vec3::Z; 4],
            uv0: vec![Vec2::new(u(0.0), 1.0), Vec2::new(u(1.0), 1.0), Vec2::new(u(1.0), 0.0), Vec2::new(u(0.0), 0.0)],
            indices: vec![0, 1, 2, 0, 2, 3],
            ..MeshData::default()
        }
    }

    #[test]
    fn a_planar_quad_gets_the_u_direction_and_a_positive_sign() {
        let mut m = quad(false);
        assert!(generate_tangents(&mut m, 0));
        assert_eq!(m.positions.len(), 4, "no seam: no vertex is split");
        for t in &m.tangents {
            assert!((t.truncate() - Vec3::X).length() < 1e-5, "{t}");
            // B = w·(N × T) = w·(Z × X) = w·Y points along −v (texture up): w = +1.
            assert_eq!(t.w, 1.0);
        }
    }

    #[test]
    fn mirrored_uvs_flip_the_tangent() {
        let mut m = quad(true);
        assert!(generate_tangents(&mut m, 0));
        for t in &m.tangents {
            assert!((t.truncate() + Vec3::X).length() < 1e-5, "{t}");
            assert_eq!(t.w, -1.0);
        }
    }

    #[test]
    fn without_normals_or_uvs_nothing_changes() {
        let mut m = quad(false);
        m.normals.clear();
        assert!(!generate_tangents(&mut m, 0));
        assert!(m.tangents.is_empty());
        let mut m = quad(false);
        assert!(!generate_tangents(&mut m, 1));
    }

    #[test]
    fn a_uv_seam_splits_the_shared_vertices() {
        // Two quads sharing the edge x = 1, the second with its u running backwards: the shared
        // vertices need two tangents each.
        let mut m = MeshData {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y, Vec3::new(2.0, 0.0, 0.0), Vec3::new(2.0, 1.0, 0.0)],
            normals: vec![Vec3::Z; 6],
            uv0: vec![Vec2::new(0.0, 1.0), Vec2::new(1.0, 1.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(0.0, 0.0)],
            indices: vec![0, 1, 2, 0, 2, 3, 1, 4, 5, 1, 5, 2],
            ..MeshData::default()
        };
        assert!(generate_tangents(&mut m, 0));
        assert_eq!(m.positions.len(), 8);
        m.validate().unwrap();
        for tri in m.indices.chunks_exact(3) {
            let x = tri.iter().map(|&i| m.positions[i as usize].x).sum::<f32>() / 3.0;
            for &i in tri {
                let expected = if x < 1.0 { 1.0 } else { -1.0 };
                assert!((m.tangents[i as usize].x - expected).abs() < 1e-5, "vertex {i}: {}", m.tangents[i as usize]);
            }
        }
    }

    /// The lamp ships TANGENTs made for its normal map: tangents generated from its positions,
    /// normals and UVs match them in direction and sign.
    #[test]
    fn generated_tangents_match_a_sample_asset_that_ships_them() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/LightsPunctualLamp/LightsPunctualLamp.gltf");
        let (doc, buffers, _) = gltf::import(path).unwrap();
        let (mut same, mut total, mut dot) = (0usize, 0usize, 0.0f64);
        for prim in doc.meshes().flat_map(|m| m.primitives().collect::<Vec<_>>()) {
            let r = prim.reader(|b| Some(&buffers[b.index()]));
            let Some(file) = r.read_tangents().map(|t| t.map(Vec4::from).collect::<Vec<_>>()) else { continue };
            let mut m = MeshData {
                positions: r.read_positions().unwrap().map(Vec3::from).collect(),
                normals: r.read_normals().unwrap().map(Vec3::from).collect(),
                uv0: r.read_tex_coords(0).unwrap().into_f32().map(Vec2::from).collect(),
                indices: r.read_indices().unwrap().into_u32().collect(),
                ..MeshData::default()
            };
            let original = m.indices.clone();
            assert!(generate_tangents(&mut m, 0));
            for (corner, &v) in original.iter().enumerate() {
                let (g, f) = (m.tangents[m.indices[corner] as usize], file[v as usize]);
                same += usize::from((g.w > 0.0) == (f.w > 0.0));
                dot += g.truncate().dot(f.truncate()) as f64;
                total += 1;
            }
        }
        assert!(total > 1000);
        assert!(same as f64 > 0.999 * total as f64, "{same} of {total} corners have the file's sign");
        assert!(dot / total as f64 > 0.99, "mean tangent agreement {}", dot / total as f64);
    }
}
