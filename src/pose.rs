//! The scene as raylit renders it at one time, written as a static glTF binary (GLB): what a person
//! opens in any viewer to check an animation against raylit, and what another tool can compare with.
//!
//! [`pose_world`] samples the clip at `t`, propagates transforms and deforms skins and morph targets
//! (the same systems a rendered frame runs). [`posed_glb`] then writes every mesh instance as its own
//! node with world-space vertices (positions, normals) and an identity transform, named as the
//! source node was, with `extras.source_node` / `extras.source_primitive` naming the glTF node and
//! primitive it came from; cameras and lights become nodes at their world transforms
//! (`KHR_lights_punctual`). Materials keep their factors (base colour and alpha, metallic, roughness,
//! emission, alpha mode, double-sidedness, unlit); textures and texture coordinates are not carried,
//! so a textured asset appears in its factors' colours.

use std::collections::HashMap;

use hecs::World;
use raylit_systems::glam::{DAffine3, DMat3, DVec3, Vec3};
use raylit_systems::scene::propagate_transforms::propagate_transforms;
use raylit_systems::*;
use serde_json::{json, Value};

use crate::animation::{animate, deform_meshes, AnimationSet};
use crate::import::SourcePrimitive;

/// Samples `clip` at `t` seconds (nothing when `None`), propagates transforms and deforms meshes:
/// `world` is then as a frame at `t` renders it.
pub fn pose_world(world: &mut World, animations: &AnimationSet, clip: Option<usize>, t: f32) {
    if let Some(clip) = clip.and_then(|c| animations.clips.get(c)) {
        animate(world, clip, t);
    }
    propagate_transforms(world);
    deform_meshes(world);
}

/// World-space bounds of each mesh instance of a posed world: (name, min, max), in a stable order
/// (by source node and primitive, then name).
pub fn instance_bounds(world: &World) -> Vec<(String, Option<SourcePrimitive>, DVec3, DVec3)> {
    let mut out = Vec::new();
    for (mesh, w, name, source) in world.query::<(&Mesh, &WorldTransform, Option<&Name>, Option<&SourcePrimitive>)>().iter() {
        let mut bounds: Option<(DVec3, DVec3)> = None;
        for p in &mesh.0.positions {
            let q = w.0.transform_point3(p.as_dvec3());
            if q.is_finite() {
                bounds = Some(bounds.map_or((q, q), |(lo, hi)| (lo.min(q), hi.max(q))));
            }
        }
        if let Some((lo, hi)) = bounds {
            let name = name.map(|n| n.0.clone()).unwrap_or_else(|| mesh.0.name.clone());
            out.push((name, source.copied(), lo, hi));
        }
    }
    out.sort_by(|a, b| (a.1.map(|s| (s.node, s.primitive)), &a.0).cmp(&(b.1.map(|s| (s.node, s.primitive)), &b.0)));
    out
}

/// Appends `bytes` to `bin` (4-byte aligned) as a buffer view; returns its index.
pub(crate) fn view(bin: &mut Vec<u8>, views: &mut Vec<Value>, bytes: &[u8], target: u32) -> usize {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len(), "target": target}));
    bin.extend_from_slice(bytes);
    views.len() - 1
}

pub(crate) fn vec3_bytes(v: &[Vec3]) -> Vec<u8> {
    v.iter().flat_map(|p| p.to_array()).flat_map(f32::to_le_bytes).collect()
}

/// The glTF material of `m`: its factors (see the module doc).
fn material_json(m: &Material) -> Value {
    let (base, metallic, roughness) = match &m.metallic_roughness {
        Some(mr) => (mr.base_color, mr.metallic, mr.roughness),
        None => (m.diffuse, 0.0, 1.0),
    };
    let mut out = json!({
        "pbrMetallicRoughness": {
            "baseColorFactor": [base.x, base.y, base.z, m.alpha],
            "metallicFactor": metallic,
            "roughnessFactor": roughness,
        },
        "doubleSided": m.double_sided,
    });
    let peak = m.emissive.max_element();
    if peak > 0.0 {
        let (factor, strength) = if peak > 1.0 { (m.emissive / peak, peak) } else { (m.emissive, 1.0) };
        out["emissiveFactor"] = json!([factor.x, factor.y, factor.z]);
        if strength > 1.0 {
            out["extensions"]["KHR_materials_emissive_strength"] = json!({"emissiveStrength": strength});
        }
    }
    match m.alpha_mode {
        AlphaMode::Opaque => {}
        AlphaMode::Mask { cutoff } => {
            out["alphaMode"] = json!("MASK");
            out["alphaCutoff"] = json!(cutoff);
        }
        AlphaMode::Blend => out["alphaMode"] = json!("BLEND"),
    }
    if m.unlit {
        out["extensions"]["KHR_materials_unlit"] = json!({});
    }
    out
}

/// A node at `world_from_local`'s translation and rotation (scale dropped: cameras and lights have
/// none in glTF).
fn placed_node(name: Option<&Name>, w: &DAffine3) -> Value {
    let (_, rotation, translation) = w.to_scale_rotation_translation();
    let rotation = rotation.normalize();
    let mut node = json!({
        "translation": [translation.x, translation.y, translation.z],
        "rotation": [rotation.x, rotation.y, rotation.z, rotation.w],
    });
    if let Some(n) = name {
        node["name"] = json!(n.0);
    }
    node
}

/// The posed world as a GLB file (see the module doc). Run [`pose_world`] first.
pub fn posed_glb(world: &World) -> Vec<u8> {
    let (mut bin, mut views, mut accessors) = (Vec::new(), Vec::new(), Vec::new());
    let (mut nodes, mut meshes, mut materials) = (Vec::new(), Vec::new(), Vec::new());
    let mut used_extensions: Vec<&str> = Vec::new();
    let mut material_index: HashMap<String, usize> = HashMap::new();
    let default_material = Material::default();
    type Row<'a> = (&'a Mesh, &'a WorldTransform, Option<&'a Material>, Option<&'a Name>, Option<&'a SourcePrimitive>);
    let mut query = world.query::<Row>();
    let mut rows: Vec<Row> = query.iter().collect();
    rows.sort_by_key(|r| r.4.map(|s| (s.node, s.primitive)));
    for (mesh, w, material, name, source) in rows {
        let m = &mesh.0;
        if m.indices.is_empty() {
            continue;
        }
        let positions: Vec<Vec3> = m.positions.iter().map(|p| w.0.transform_point3(p.as_dvec3()).as_vec3()).collect();
        let normal_matrix: DMat3 = w.0.matrix3.inverse().transpose();
        let normals: Vec<Vec3> =
            m.normals.iter().map(|n| (normal_matrix * n.as_dvec3()).normalize_or_zero().as_vec3()).collect();
        let (lo, hi) = positions.iter().fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(a, b), p| (a.min(*p), b.max(*p)));
        let pos_view = view(&mut bin, &mut views, &vec3_bytes(&positions), 34962);
        accessors.push(json!({"bufferView": pos_view, "componentType": 5126, "count": positions.len(), "type": "VEC3",
            "min": [lo.x, lo.y, lo.z], "max": [hi.x, hi.y, hi.z]}));
        let mut attributes = json!({"POSITION": accessors.len() - 1});
        if normals.len() == positions.len() {
            let v = view(&mut bin, &mut views, &vec3_bytes(&normals), 34962);
            accessors.push(json!({"bufferView": v, "componentType": 5126, "count": normals.len(), "type": "VEC3"}));
            attributes["NORMAL"] = json!(accessors.len() - 1);
        }
        let index_bytes: Vec<u8> = m.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let v = view(&mut bin, &mut views, &index_bytes, 34963);
        accessors.push(json!({"bufferView": v, "componentType": 5125, "count": m.indices.len(), "type": "SCALAR"}));
        let indices = accessors.len() - 1;
        let mat = material_json(material.unwrap_or(&default_material));
        for ext in ["KHR_materials_emissive_strength", "KHR_materials_unlit"] {
            if mat["extensions"].get(ext).is_some() && !used_extensions.contains(&ext) {
                used_extensions.push(ext);
            }
        }
        let key = mat.to_string();
        let next = materials.len();
        let mat_index = *material_index.entry(key).or_insert_with(|| {
            materials.push(mat);
            next
        });
        meshes.push(json!({"name": m.name, "primitives": [{"attributes": attributes, "indices": indices, "material": mat_index}]}));
        let mut node = json!({"mesh": meshes.len() - 1});
        if let Some(n) = name {
            node["name"] = json!(n.0);
        }
        if let Some(s) = source {
            node["extras"] = json!({"source_node": s.node, "source_primitive": s.primitive});
        }
        nodes.push(node);
    }
    let mut cameras = Vec::new();
    for (camera, w, name) in world.query::<(&Camera, &WorldTransform, Option<&Name>)>().iter() {
        let mut c = match camera.projection {
            Projection::Perspective { yfov, aspect_ratio } => {
                let mut p = json!({"yfov": yfov, "znear": camera.znear});
                if let Some(a) = aspect_ratio {
                    p["aspectRatio"] = json!(a);
                }
                if let Some(f) = camera.zfar {
                    p["zfar"] = json!(f);
                }
                json!({"type": "perspective", "perspective": p})
            }
            Projection::Orthographic { xmag, ymag } => json!({"type": "orthographic", "orthographic": {
                "xmag": xmag, "ymag": ymag, "znear": camera.znear, "zfar": camera.zfar.unwrap_or(f32::MAX)}}),
        };
        if let Some(n) = name {
            c["name"] = json!(n.0);
        }
        cameras.push(c);
        let mut node = placed_node(name, &w.0);
        node["camera"] = json!(cameras.len() - 1);
        nodes.push(node);
    }
    let mut lights = Vec::new();
    let rgb = |c: Vec3| json!([c.x, c.y, c.z]);
    let with_range = |mut l: Value, range: Option<f32>| {
        if let Some(r) = range {
            l["range"] = json!(r);
        }
        l
    };
    for (e, w, name) in world.query::<(hecs::Entity, &WorldTransform, Option<&Name>)>().iter() {
        let light = if let Ok(p) = world.get::<&PointLight>(e) {
            with_range(json!({"type": "point", "color": rgb(p.color), "intensity": p.intensity}), p.range)
        } else if let Ok(s) = world.get::<&SpotLight>(e) {
            with_range(
                json!({"type": "spot", "color": rgb(s.color), "intensity": s.intensity,
                    "spot": {"innerConeAngle": s.inner_cone_angle, "outerConeAngle": s.outer_cone_angle}}),
                s.range,
            )
        } else if let Ok(d) = world.get::<&DirectionalLight>(e) {
            json!({"type": "directional", "color": rgb(d.color), "intensity": d.illuminance})
        } else {
            continue;
        };
        lights.push(light);
        let mut node = placed_node(name, &w.0);
        node["extensions"] = json!({"KHR_lights_punctual": {"light": lights.len() - 1}});
        nodes.push(node);
    }
    let mut doc = document("pose", Parts { nodes, meshes, materials, accessors, views }, &mut bin);
    if !cameras.is_empty() {
        doc["cameras"] = json!(cameras);
    }
    if !lights.is_empty() {
        doc["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
        used_extensions.push("KHR_lights_punctual");
    }
    if !used_extensions.is_empty() {
        doc["extensionsUsed"] = json!(used_extensions);
    }
    glb(&doc, &bin)
}

/// The arrays of a one-buffer glTF document being written.
pub(crate) struct Parts {
    pub nodes: Vec<Value>,
    pub meshes: Vec<Value>,
    pub materials: Vec<Value>,
    pub accessors: Vec<Value>,
    pub views: Vec<Value>,
}

/// A glTF document of one scene holding every node of `parts`, over the binary chunk `bin` (padded
/// here to 4 bytes); `what` ends the generator string.
pub(crate) fn document(what: &str, parts: Parts, bin: &mut Vec<u8>) -> Value {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": format!("raylit {} {what}", env!("CARGO_PKG_VERSION"))},
        "scene": 0,
        "scenes": [{"nodes": (0..parts.nodes.len()).collect::<Vec<_>>()}],
        "nodes": parts.nodes,
        "meshes": parts.meshes,
        "materials": parts.materials,
        "accessors": parts.accessors,
    });
    if !bin.is_empty() {
        doc["bufferViews"] = json!(parts.views);
        doc["buffers"] = json!([{"byteLength": bin.len()}]);
    }
    doc
}

/// A GLB container: header, JSON chunk (space-padded), BIN chunk (glTF 2.0 §4.4).
pub(crate) fn glb(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).expect("a Value always serialises");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + if bin.is_empty() { 0 } else { 8 + bin.len() };
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(bin);
    }
    out
}
