//! The glTF copy of an atlas bake: one self-contained GLB (geometry, lightmap UVs and the pages'
//! previews in its binary chunk) that any glTF viewer opens to show the baked light.
//!
//! Each atlas-baked instance becomes a node with world-space vertices (the layout's vertices: mesh
//! vertices duplicated along chart seams), `NORMAL`, `TEXCOORD_1` (page coordinates) and, where the mesh
//! has them, `TEXCOORD_0`. Its material shows the baked light alone: the page's sRGB
//! preview as `emissiveTexture` over `TEXCOORD_1`, base colour black, no metal, full roughness, so that a
//! viewer's own lights add almost nothing. `extras.raylit_lightmap` on each node names its page, the
//! page's EXR file and its rectangle.

use serde_json::{json, Value};

use crate::pose::{document, glb, vec3_bytes, view, Parts};

use super::{AtlasPlacement, Baked, BakeOutput};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;

/// The GLB bytes; `page_png[k]` is page `k`'s preview and `page_exr[k]` its EXR file name.
pub(crate) fn atlas_glb(output: &BakeOutput, page_png: &[Vec<u8>], page_exr: &[String]) -> Vec<u8> {
    let (mut bin, mut views, mut accessors) = (Vec::new(), Vec::new(), Vec::new());
    let (mut nodes, mut meshes) = (Vec::new(), Vec::new());
    let mut images = Vec::new();
    for png in page_png {
        let v = view(&mut bin, &mut views, png, 0);
        views[v].as_object_mut().expect("a view is an object").remove("target");
        images.push(json!({"bufferView": v, "mimeType": "image/png"}));
    }
    let textures: Vec<Value> = (0..page_png.len()).map(|k| json!({"source": k, "sampler": 0})).collect();
    let materials: Vec<Value> = (0..page_png.len())
        .map(|k| {
            json!({
                "name": format!("lightmap page {k}"),
                "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
                "emissiveTexture": {"index": k, "texCoord": 1},
                "emissiveFactor": [1.0, 1.0, 1.0],
            })
        })
        .collect();
    for e in &output.entities {
        let Baked::Atlas(p) = &e.result else { continue };
        let mut attributes = vertex_attributes(p, &mut bin, &mut views, &mut accessors);
        let uv1 = p.page_uvs();
        attributes["TEXCOORD_1"] = json!(push_vec2(&uv1, &mut bin, &mut views, &mut accessors));
        let index_bytes: Vec<u8> = p.layout.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let v = view(&mut bin, &mut views, &index_bytes, ELEMENT_ARRAY_BUFFER);
        accessors.push(json!({"bufferView": v, "componentType": 5125, "count": p.layout.indices.len(), "type": "SCALAR"}));
        let primitive = json!({"attributes": attributes, "indices": accessors.len() - 1, "material": p.page});
        meshes.push(json!({"name": e.mesh_name, "primitives": [primitive]}));
        let mut node = json!({
            "name": e.name,
            "mesh": meshes.len() - 1,
            "extras": {"raylit_lightmap": {
                "page": p.page,
                "file": page_exr.get(p.page as usize),
                "rect_min": p.rect_min.to_array(),
                "rect_max": p.rect_max.to_array(),
            }},
        });
        if let Some(s) = e.source {
            node["extras"]["source_node"] = json!(s.node);
            node["extras"]["source_primitive"] = json!(s.primitive);
        }
        nodes.push(node);
    }
    let mut doc = document("bake", Parts { nodes, meshes, materials, accessors, views }, &mut bin);
    doc["images"] = json!(images);
    doc["textures"] = json!(textures);
    // Linear filtering, clamped: a lightmap's padding is dilated, its page edge is not a repeat.
    doc["samplers"] = json!([{"magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071}]);
    glb(&doc, &bin)
}

/// `POSITION`, `NORMAL` and `TEXCOORD_0` of the layout's vertices, in world space.
fn vertex_attributes(p: &AtlasPlacement, bin: &mut Vec<u8>, views: &mut Vec<Value>, accessors: &mut Vec<Value>) -> Value {
    let m = &p.mesh;
    let w = &p.world_from_local;
    let positions: Vec<_> = p.layout.source.iter().map(|&i| w.transform_point3(m.positions[i as usize].as_dvec3()).as_vec3()).collect();
    let (lo, hi) = positions.iter().fold((glam::Vec3::splat(f32::INFINITY), glam::Vec3::splat(f32::NEG_INFINITY)), |(a, b), q| (a.min(*q), b.max(*q)));
    let v = view(bin, views, &vec3_bytes(&positions), ARRAY_BUFFER);
    let (lo, hi) = if positions.is_empty() { (glam::Vec3::ZERO, glam::Vec3::ZERO) } else { (lo, hi) };
    accessors.push(json!({"bufferView": v, "componentType": 5126, "count": positions.len(), "type": "VEC3",
        "min": lo.to_array(), "max": hi.to_array()}));
    let mut attributes = json!({"POSITION": accessors.len() - 1});
    if m.normals.len() == m.positions.len() {
        let normal_matrix = w.matrix3.inverse().transpose();
        let normals: Vec<_> =
            p.layout.source.iter().map(|&i| (normal_matrix * m.normals[i as usize].as_dvec3()).normalize_or_zero().as_vec3()).collect();
        let v = view(bin, views, &vec3_bytes(&normals), ARRAY_BUFFER);
        accessors.push(json!({"bufferView": v, "componentType": 5126, "count": normals.len(), "type": "VEC3"}));
        attributes["NORMAL"] = json!(accessors.len() - 1);
    }
    if m.uv0.len() == m.positions.len() {
        let uv0: Vec<_> = p.layout.source.iter().map(|&i| m.uv0[i as usize]).collect();
        attributes["TEXCOORD_0"] = json!(push_vec2(&uv0, bin, views, accessors));
    }
    attributes
}

fn push_vec2(v: &[glam::Vec2], bin: &mut Vec<u8>, views: &mut Vec<Value>, accessors: &mut Vec<Value>) -> usize {
    let bytes: Vec<u8> = v.iter().flat_map(|p| p.to_array()).flat_map(f32::to_le_bytes).collect();
    let view = view(bin, views, &bytes, ARRAY_BUFFER);
    accessors.push(json!({"bufferView": view, "componentType": 5126, "count": v.len(), "type": "VEC2"}));
    accessors.len() - 1
}
