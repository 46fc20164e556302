//! glTF mesh primitives → [`MeshData`] triangle lists, one shared `Arc` per (mesh, primitive).
//!
//! Normals: each is normalised; if any normal of a primitive is zero-length or non-finite, the whole
//! normal set of that primitive is dropped with a warning, so the renderer uses flat (geometric)
//! normals for it. Triangles with a non-finite vertex or zero area are removed and counted.
//! Vertices stored twice are merged, and normals equal at a triangle's three corners are kept once
//! per triangle ([`super::weld`]), which changes no rendered value.

use std::sync::Arc;

use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::{Mode, Semantic};
use raylit_systems::glam::{Vec2, Vec3, Vec4};
use raylit_systems::MeshData;

use super::accessors::{buffer_bytes, check};
use crate::budget::try_collect;
use super::quantization::read_attribute;
use super::{ImportError, Importer};

const COLOR: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Vec3),
    (DataType::U8, Dimensions::Vec3),
    (DataType::U16, Dimensions::Vec3),
    (DataType::F32, Dimensions::Vec4),
    (DataType::U8, Dimensions::Vec4),
    (DataType::U16, Dimensions::Vec4),
];
const INDEX: &[(DataType, Dimensions)] =
    &[(DataType::U8, Dimensions::Scalar), (DataType::U16, Dimensions::Scalar), (DataType::U32, Dimensions::Scalar)];

/// The display name of a glTF mesh: its name, or "mesh N".
pub(crate) fn mesh_name(mesh: &gltf::Mesh<'_>) -> String {
    mesh.name().map_or_else(|| format!("mesh {}", mesh.index()), str::to_string)
}

impl Importer<'_> {
    /// The geometry of one primitive, imported once and shared by every node that uses the mesh.
    /// `None`: the primitive is skipped (non-triangle mode or no positions; a warning says why).
    pub(crate) fn primitive(
        &mut self,
        mesh: &gltf::Mesh<'_>,
        primitive: &gltf::Primitive<'_>,
    ) -> Result<Option<Arc<MeshData>>, ImportError> {
        let key = (mesh.index(), primitive.index());
        if let Some(cached) = self.mesh_cache.get(&key) {
            return Ok(cached.clone());
        }
        let imported = self.import_primitive(mesh, primitive)?.map(Arc::new);
        if let Some(data) = &imported {
            self.report.primitives += 1;
            self.report.triangles += data.triangle_count();
        }
        self.mesh_cache.insert(key, imported.clone());
        Ok(imported)
    }

    fn import_primitive(
        &mut self,
        mesh: &gltf::Mesh<'_>,
        primitive: &gltf::Primitive<'_>,
    ) -> Result<Option<MeshData>, ImportError> {
        let name = mesh_name(mesh);
        let p = primitive.index();
        let mode = primitive.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            self.report.skipped_primitives += 1;
            self.warn(format!("mesh '{name}' primitive {p}: mode {mode:?} is not triangles; skipped"));
            return Ok(None);
        }
        let buffers = self.buffers;
        let file = self.file;
        let invalid = |attribute: &str, problem: String| ImportError::InvalidAccessor {
            file: file.to_string(),
            context: format!("mesh '{name}' primitive {p} {attribute}"),
            problem,
        };
        let Some(position_accessor) = primitive.get(&Semantic::Positions) else {
            self.report.skipped_primitives += 1;
            self.warn(format!("mesh '{name}' primitive {p}: no POSITION attribute; skipped"));
            return Ok(None);
        };
        let formats = self.formats;
        let reader = primitive.reader(|b| buffer_bytes(buffers, b));
        let missing = |attribute: &str| invalid(attribute, "buffer data missing".to_string());
        let file_vertices = position_accessor.count();
        let vertex_count = u32::try_from(file_vertices)
            .map_err(|_| invalid("POSITION", format!("{file_vertices} vertices is more than 2^32")))?;
        // The triangle list in the file's numbering of the vertices.
        let mut indices: Vec<u32> = {
            let vertex_indices: Vec<u32> = match primitive.indices() {
                Some(accessor) => {
                    check(&accessor, INDEX, buffers).map_err(|e| invalid("indices", e))?;
                    let read = reader.read_indices().ok_or_else(|| missing("indices"))?.into_u32();
                    try_collect(read, accessor.count()).map_err(|e| invalid("indices", e.to_string()))?
                }
                None => try_collect(0..vertex_count, file_vertices).map_err(|e| invalid("indices", e.to_string()))?,
            };
            match mode {
                Mode::TriangleStrip => strip_to_list(&vertex_indices),
                Mode::TriangleFan => fan_to_list(&vertex_indices),
                _ => vertex_indices,
            }
        };
        // Tangents are read (or generated) only for a normal map, the one thing that uses them.
        let normal_map_uv = primitive.material().normal_texture().map(|n| n.tex_coord());
        // The compact forms (`weld`, face normals) are used except where the file's vertices matter
        // beyond the triangles: skins, morph targets, derived tangents, a caller that asked to keep
        // them. An index out of range is left for `validate` to report.
        let compact = !self.keep_duplicate_vertices
            && primitive.morph_targets().len() == 0
            && primitive.get(&Semantic::Joints(0)).is_none()
            && primitive.get(&Semantic::Weights(0)).is_none()
            && normal_map_uv.is_none()
            && indices.iter().all(|&i| i < vertex_count);

        let mut normals = Vec::new();
        let mut face_normals = Vec::new();
        if let Some(accessor) = primitive.get(&Semantic::Normals) {
            let raw: Vec<Vec3> = read_attribute(&accessor, &formats.normal, buffers, None)
                .map_err(|e| invalid("NORMAL", e))?
                .into_iter()
                .map(Vec3::from)
                .collect();
            // Normalised in place: collecting into an `Option<Vec<_>>` cannot size the vector up
            // front, and its doubling left up to half of it unused.
            let mut unit = raw;
            if unit.iter().all(|n| n.try_normalize().is_some()) {
                unit.iter_mut().for_each(|n| *n = n.normalize());
                // Face normals take 12 bytes a triangle against 12 a vertex: only fewer when the
                // vertices outnumber the triangles (a soup has three per triangle).
                let fewer = compact && unit.len() == file_vertices && indices.len() / 3 < file_vertices;
                match fewer.then(|| super::weld::face_normals(&unit, &indices)).flatten() {
                    Some(faces) => face_normals = faces,
                    None => normals = unit,
                }
            } else {
                self.warn(format!("mesh '{name}' primitive {p}: zero-length or non-finite NORMAL; normals dropped (flat shading)"));
            }
        }

        // Vertex normals are part of what makes two vertices the same; face normals are not. Indices
        // that use each vertex twice or more on average share the vertices already: the search
        // would cost time and find little (a soup's indices use each vertex once).
        let shared_already = indices.len() >= 2 * file_vertices;
        let weld = (compact && !shared_already)
            .then(|| {
                let mut attributes = vec![position_accessor.clone()];
                if !normals.is_empty() {
                    attributes.extend(primitive.get(&Semantic::Normals));
                }
                attributes.extend(
                    [Semantic::TexCoords(0), Semantic::TexCoords(1), Semantic::Colors(0)].iter().filter_map(|s| primitive.get(s)),
                );
                super::weld::plan(&attributes, buffers, file_vertices)
            })
            .flatten();
        let weld_ref = weld.as_ref();
        if let Some(w) = weld_ref {
            self.report.welded_vertices += file_vertices - w.kept.len();
            if !normals.is_empty() {
                normals = w.select(normals).map_err(|e| invalid("NORMAL", e.to_string()))?;
            }
        }

        let positions: Vec<Vec3> = read_attribute(&position_accessor, &formats.position, buffers, weld_ref)
            .map_err(|e| invalid("POSITION", e))?
            .into_iter()
            .map(Vec3::from)
            .collect();

        let mut uv = [Vec::new(), Vec::new()];
        for (set, uvs) in uv.iter_mut().enumerate() {
            if let Some(accessor) = primitive.get(&Semantic::TexCoords(set as u32)) {
                let attribute = format!("TEXCOORD_{set}");
                let read = read_attribute(&accessor, &formats.tex_coord, buffers, weld_ref).map_err(|e| invalid(&attribute, e))?;
                *uvs = read.into_iter().map(Vec2::from).collect();
            }
        }
        let [uv0, uv1] = uv;

        let mut colors = Vec::new();
        if let Some(accessor) = primitive.get(&Semantic::Colors(0)) {
            check(&accessor, COLOR, buffers).map_err(|e| invalid("COLOR_0", e))?;
            let all = reader.read_colors(0).ok_or_else(|| missing("COLOR_0"))?.into_rgba_f32().map(Vec4::from);
            colors = match weld_ref {
                Some(w) => w.select(all),
                None => try_collect(all, file_vertices),
            }
            .map_err(|e| invalid("COLOR_0", e.to_string()))?;
            self.feature("vertex colors");
        }
        if !uv1.is_empty() {
            self.feature("TEXCOORD_1");
        }
        if position_accessor.sparse().is_some() {
            self.feature("sparse accessors");
        }
        if primitive.morph_targets().len() > 0 {
            self.feature("morph targets");
        }

        let primitive_name = if mesh.primitives().len() > 1 { format!("{name}/{p}") } else { name.clone() };
        let mut tangents = Vec::new();
        if let (Some(accessor), Some(_)) = (primitive.get(&Semantic::Tangents), normal_map_uv) {
            let raw: Vec<Vec4> = read_attribute(&accessor, &formats.tangent, buffers, None)
                .map_err(|e| invalid("TANGENT", e))?
                .into_iter()
                .map(Vec4::from)
                .collect();
            if raw.iter().all(|t| t.is_finite() && t.truncate().length_squared() > 0.0) {
                tangents = raw;
            } else {
                self.warn(format!("mesh '{name}' primitive {p}: zero-length or non-finite TANGENT; MikkTSpace tangents used"));
            }
        }
        if let Some(w) = weld {
            match (primitive.indices(), mode) {
                // The file's own order, 0..n: the map is the index list.
                (None, Mode::Triangles) => indices = w.remap,
                _ => w.remap_indices(&mut indices),
            }
        }
        let mut data = MeshData { name: primitive_name, positions, normals, face_normals, uv0, uv1, colors, tangents, indices };
        if let (Some(set), true) = (normal_map_uv, data.tangents.is_empty()) {
            if super::tangents::generate_tangents(&mut data, set.min(1)) {
                self.feature("generated tangents");
            } else {
                self.warn(format!(
                    "mesh '{name}' primitive {p}: its normal map needs NORMAL and TEXCOORD_{set} to derive tangents; the normal map is not applied"
                ));
            }
        }
        data.validate().map_err(|source| ImportError::InvalidMesh {
            file: self.file.to_string(),
            mesh: name.clone(),
            primitive: p,
            source,
        })?;
        self.report.dropped_triangles += data.drop_degenerate_triangles();
        data.shrink_to_fit();
        Ok(Some(data))
    }
}

/// TRIANGLE_STRIP → triangle list with the glTF spec's winding: triangle i is
/// `(v[i], v[i + 1 + i % 2], v[i + 2 - i % 2])`, so every other triangle is flipped back to the
/// orientation of the first.
pub(crate) fn strip_to_list(strip: &[u32]) -> Vec<u32> {
    let triangles = strip.len().saturating_sub(2);
    let mut list = Vec::with_capacity(3 * triangles);
    for i in 0..triangles {
        let odd = i % 2;
        list.extend_from_slice(&[strip[i], strip[i + 1 + odd], strip[i + 2 - odd]]);
    }
    list
}

/// TRIANGLE_FAN → triangle list, per the glTF spec: triangle i is `(v[i + 1], v[i + 2], v[0])`.
pub(crate) fn fan_to_list(fan: &[u32]) -> Vec<u32> {
    let triangles = fan.len().saturating_sub(2);
    let mut list = Vec::with_capacity(3 * triangles);
    for i in 0..triangles {
        list.extend_from_slice(&[fan[i + 1], fan[i + 2], fan[0]]);
    }
    list
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strip_alternates_winding() {
        assert_eq!(strip_to_list(&[0, 1, 2, 3, 4]), vec![0, 1, 2, 1, 3, 2, 2, 3, 4]);
        // A quad as a strip: both triangles wind the same way around the quad (0 1 3 2 in a Z).
        let positions = [Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)];
        let list = strip_to_list(&[0, 1, 2, 3]);
        for tri in list.chunks_exact(3) {
            let [a, b, c] = [tri[0], tri[1], tri[2]].map(|i| positions[i as usize]);
            assert!((b - a).cross(c - a).z > 0.0, "triangle {tri:?} is flipped");
        }
    }

    #[test]
    fn fan_shares_the_first_vertex() {
        assert_eq!(fan_to_list(&[0, 1, 2, 3]), vec![1, 2, 0, 2, 3, 0]);
    }

    #[test]
    fn short_strips_and_fans_are_empty() {
        assert!(strip_to_list(&[0, 1]).is_empty());
        assert!(fan_to_list(&[]).is_empty());
    }
}
