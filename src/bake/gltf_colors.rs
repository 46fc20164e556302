//! A copy of the source glTF whose baked primitives carry the per-vertex bake as the application
//! attribute `_BAKED_LIGHT` (linear float RGB, values may exceed 1; glTF 2.0 §3.7.2.1: application
//! attributes start with an underscore), and also as `COLOR_0` when asked (viewers multiply `COLOR_0`
//! into the base colour, so it replaces any vertex colours of the file). The file is edited as JSON,
//! so everything else in it is kept.
//!
//! Which primitive an entity came from: its [`SourcePrimitive`] component when it has one; otherwise by
//! name, following the importer's conventions: the entity's (or its parent's) `Name` is the glTF node
//! name, which must be unique in the file, and `MeshData::name` is the glTF mesh name, suffixed `/p`
//! for primitive `p` when the mesh has several. Entities that cannot be matched are listed in the
//! report and left out. A mesh used by several nodes is duplicated for each baked node (each instance
//! has its own light). The colours live in one new embedded buffer (base64 data URI), and the buffers
//! and images the source reads from files are embedded too, so the copy needs no other file. From a
//! `.glb` the copy is a `.gltf` whose first buffer embeds the source's BIN chunk. The scene must be
//! loaded with [`crate::import::LoadOptions::keep_duplicate_vertices`], so that each baked primitive
//! has one colour per vertex the file stores; a primitive whose count differs is skipped.

use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};

use glam::Vec3;
use serde_json::{json, Value};

use crate::output::atomic;
use super::*;

/// The attribute the per-vertex bake is written as.
pub const BAKED_LIGHT: &str = "_BAKED_LIGHT";

/// What [`write_vertex_colors_gltf`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct VertexGltfReport {
    /// Names of the entities whose colours were written.
    pub written: Vec<String>,
    /// Entities left out, with the reason.
    pub skipped: Vec<(String, String)>,
    /// Buffers and images not embedded (their URIs rewritten to resolve from the output's folder
    /// instead), with the reason.
    pub not_embedded: Vec<(String, String)>,
}

/// Writes a copy of `source` (a `.gltf` or `.glb`; the copy is glTF JSON either way) to `out` with the vertex-baked entities of `bake` as
/// `_BAKED_LIGHT` (and `COLOR_0` with `color_0`; see the module doc). Written to a temporary name,
/// then renamed.
pub fn write_vertex_colors_gltf(source: &Path, bake: &BakeOutput, out: &Path, color_0: bool) -> Result<VertexGltfReport, BakeError> {
    let out_dir = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (bytes, report) = vertex_colors_gltf(source, bake, &out_dir, color_0)?;
    atomic::write(out, &bytes).map_err(|source| BakeError::Io { path: out.to_path_buf(), source })?;
    Ok(report)
}

/// (primitive index, colours, entity name) of one baked primitive.
type PrimitiveColors<'a> = (usize, &'a [Vec3], &'a str);

/// The edited glTF JSON, for a file that will live in `out_dir`.
pub(crate) fn vertex_colors_gltf(source: &Path, bake: &BakeOutput, out_dir: &Path, color_0: bool) -> Result<(Vec<u8>, VertexGltfReport), BakeError> {
    let fail = |message: String| BakeError::Gltf { path: source.to_path_buf(), message };
    let bytes = std::fs::read(source).map_err(|e| BakeError::Io { path: source.to_path_buf(), source: e })?;
    // A binary glTF (split by the gltf crate, as the importer does) has its JSON edited the same way;
    // its BIN chunk becomes an embedded buffer, so the copy is a self-contained `.gltf`.
    let glb = if bytes.starts_with(b"glTF") { Some(gltf::Glb::from_slice(&bytes).map_err(|e| fail(e.to_string()))?) } else { None };
    let json_bytes = glb.as_ref().map_or(&bytes[..], |g| &g.json[..]);
    let mut doc: Value = serde_json::from_slice(json_bytes).map_err(|e| BakeError::Json { path: source.to_path_buf(), source: e })?;
    if !doc.is_object() {
        return Err(fail("not a glTF JSON object".into()));
    }
    if let Some(glb) = &glb {
        embed_glb_buffer(&mut doc, glb.bin.as_deref()).map_err(fail)?;
    }
    let mut report = VertexGltfReport::default();

    // Resolve every vertex-baked entity to (node, primitive).
    let mut by_node: HashMap<usize, Vec<PrimitiveColors>> = HashMap::new();
    for e in &bake.entities {
        let Baked::Vertex(colors) = &e.result else { continue };
        match resolve(&doc, e) {
            Ok((node, primitive)) => match check(&doc, node, primitive, colors.len()) {
                Ok(()) => by_node.entry(node).or_default().push((primitive, colors, &e.name)),
                Err(why) => report.skipped.push((e.name.clone(), why)),
            },
            Err(why) => report.skipped.push((e.name.clone(), why)),
        }
    }
    let mut nodes: Vec<usize> = by_node.keys().copied().collect();
    nodes.sort_unstable();

    let mut blob: Vec<u8> = Vec::new();
    let buffer_index = doc.get("buffers").and_then(Value::as_array).map_or(0, Vec::len);
    // Nodes using each mesh, counted once (a count per node would make the edit quadratic in the
    // instances); a node given its own copy no longer uses the original.
    let mut users: HashMap<u64, usize> = HashMap::new();
    for n in doc["nodes"].as_array().into_iter().flatten() {
        if let Some(mesh) = n["mesh"].as_u64() {
            *users.entry(mesh).or_default() += 1;
        }
    }
    for node in nodes {
        let mesh = doc["nodes"][node]["mesh"].as_u64().unwrap_or(0) as usize;
        let shared = users.get_mut(&(mesh as u64)).filter(|u| **u > 1);
        let target_mesh = if let Some(users) = shared {
            *users -= 1;
            let copy = doc["meshes"][mesh].clone();
            let meshes = doc["meshes"].as_array_mut().expect("checked: meshes is an array");
            meshes.push(copy);
            let index = meshes.len() - 1;
            doc["nodes"][node]["mesh"] = json!(index);
            index
        } else {
            mesh
        };
        for &(primitive, colors, name) in &by_node[&node] {
            while !blob.len().is_multiple_of(4) {
                blob.push(0);
            }
            let offset = blob.len();
            for c in colors {
                for v in c.to_array() {
                    blob.extend_from_slice(&(if v.is_finite() { v } else { 0.0 }).to_le_bytes());
                }
            }
            let view = push(&mut doc, "bufferViews", json!({
                "buffer": buffer_index, "byteOffset": offset, "byteLength": colors.len() * 12
            }));
            let accessor = push(&mut doc, "accessors", json!({
                "bufferView": view, "componentType": 5126, "count": colors.len(), "type": "VEC3",
                "name": format!("raylit baked light: {name}")
            }));
            let attributes = &mut doc["meshes"][target_mesh]["primitives"][primitive]["attributes"];
            attributes[BAKED_LIGHT] = json!(accessor);
            if color_0 {
                attributes["COLOR_0"] = json!(accessor);
            }
            report.written.push(name.to_string());
        }
    }
    if !blob.is_empty() {
        let uri = format!("data:application/octet-stream;base64,{}", base64(&blob));
        push(&mut doc, "buffers", json!({ "byteLength": blob.len(), "uri": uri, "name": "raylit baked vertex colours" }));
    }
    embed_uris(&mut doc, source, out_dir, &mut report);
    let out = serde_json::to_vec_pretty(&doc).map_err(|e| BakeError::Json { path: source.to_path_buf(), source: e })?;
    Ok((out, report))
}

/// Appends `value` to the top-level array `key` (created if missing) and returns its index.
fn push(doc: &mut Value, key: &str, value: Value) -> usize {
    if !doc[key].is_array() {
        doc[key] = json!([]);
    }
    let a = doc[key].as_array_mut().expect("just made an array");
    a.push(value);
    a.len() - 1
}

fn resolve(doc: &Value, e: &BakedEntity) -> Result<(usize, usize), String> {
    if let Some(s) = e.source {
        return Ok((s.node, s.primitive));
    }
    let Some(node_name) = &e.node_name else {
        return Err("no SourcePrimitive component and no node Name to match".into());
    };
    let nodes = doc["nodes"].as_array().ok_or("the file has no nodes")?;
    let matches: Vec<usize> = (0..nodes.len()).filter(|&i| nodes[i]["name"].as_str() == Some(node_name)).collect();
    let node = match matches[..] {
        [one] => one,
        [] => return Err(format!("no node named '{node_name}'")),
        _ => return Err(format!("{} nodes are named '{node_name}'", matches.len())),
    };
    let mesh = nodes[node]["mesh"].as_u64().ok_or(format!("node '{node_name}' has no mesh"))? as usize;
    let primitives = doc["meshes"][mesh]["primitives"].as_array().map_or(0, Vec::len);
    if primitives == 1 {
        return Ok((node, 0));
    }
    let p = e.mesh_name.rsplit_once('/').and_then(|(_, p)| p.parse::<usize>().ok());
    p.map(|p| (node, p)).ok_or(format!("mesh of node '{node_name}' has {primitives} primitives and '{}' names none", e.mesh_name))
}

fn check(doc: &Value, node: usize, primitive: usize, vertices: usize) -> Result<(), String> {
    let mesh = doc["nodes"][node]["mesh"].as_u64().ok_or(format!("node {node} has no mesh"))? as usize;
    let prim = &doc["meshes"][mesh]["primitives"][primitive];
    let position = prim["attributes"]["POSITION"].as_u64().ok_or(format!("node {node} has no primitive {primitive} with POSITION"))?;
    let count = doc["accessors"][position as usize]["count"].as_u64().unwrap_or(0) as usize;
    if count != vertices {
        return Err(format!("primitive has {count} vertices in the file but {vertices} were baked"));
    }
    Ok(())
}

/// Gives a binary glTF's first buffer (the one without a URI, §4.4.3.3) its BIN chunk as a data URI.
fn embed_glb_buffer(doc: &mut Value, bin: Option<&[u8]>) -> Result<(), String> {
    let Some(buffer) = doc.get_mut("buffers").and_then(|b| b.get_mut(0)) else { return Ok(()) };
    if buffer.get("uri").is_some() {
        return Ok(());
    }
    let length = buffer["byteLength"].as_u64().unwrap_or(0) as usize;
    let bin = bin.ok_or("its first buffer has no URI and the file has no BIN chunk")?;
    let data = bin.get(..length).ok_or_else(|| format!("buffer 0 is {length} bytes, the BIN chunk {}", bin.len()))?;
    buffer["uri"] = json!(format!("data:application/octet-stream;base64,{}", base64(data)));
    Ok(())
}

/// Makes the copy self-contained: every buffer and image the source names by a file URI is embedded
/// as a base64 `data:` URI, read under the importer's file-access policy for the source's folder
/// (the same rule the scene was loaded under, without `--allow-path` folders). A URI that policy
/// refuses, or that names a file that cannot be read, is rewritten to resolve from `out_dir` instead
/// and listed in the report; nothing the policy refuses is read.
fn embed_uris(doc: &mut Value, source: &Path, out_dir: &Path, report: &mut VertexGltfReport) {
    let src_dir = source.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let policy = crate::import::files::FilePolicy::new(Some(src_dir), &[]);
    let budget = crate::budget::MemoryBudget::new(crate::budget::default_limit());
    let file = source.display().to_string();
    let canonical = (src_dir.canonicalize(), out_dir.canonicalize());
    for key in ["buffers", "images"] {
        let Some(list) = doc.get_mut(key).and_then(Value::as_array_mut) else { continue };
        for (i, item) in list.iter_mut().enumerate() {
            let Some(uri) = item["uri"].as_str().map(str::to_string) else { continue };
            if uri.starts_with("data:") {
                continue;
            }
            let what = format!("{} {i}", &key[..key.len() - 1]);
            match policy.read(&uri, &file, &what, &budget) {
                Ok(bytes) => {
                    let mime = item["mimeType"].as_str().map(str::to_string).unwrap_or_else(|| mime_of(&uri, key));
                    item["uri"] = json!(format!("data:{mime};base64,{}", base64(&bytes)));
                }
                Err(e) => {
                    report.not_embedded.push((what, e.to_string()));
                    if let (Ok(src_dir), Ok(out_dir)) = &canonical {
                        if src_dir != out_dir && !uri.contains("://") && !Path::new(&uri).is_absolute() {
                            let target = src_dir.join(&uri);
                            let rebased = relative_path(out_dir, &target).unwrap_or(target);
                            item["uri"] = json!(rebased.to_string_lossy().replace('\\', "/"));
                        }
                    }
                }
            }
        }
    }
}

/// The media type of a file URI, from its extension (buffers are octet streams).
fn mime_of(uri: &str, key: &str) -> String {
    let lower = uri.to_ascii_lowercase();
    let image = [(".png", "image/png"), (".jpg", "image/jpeg"), (".jpeg", "image/jpeg"), (".webp", "image/webp"), (".ktx2", "image/ktx2")];
    match image.iter().find(|(ext, _)| key == "images" && lower.ends_with(ext)) {
        Some((_, mime)) => mime.to_string(),
        None => "application/octet-stream".to_string(),
    }
}

/// `target` relative to the folder `from` (both absolute), or `None` when they share no root.
fn relative_path(from: &Path, target: &Path) -> Option<PathBuf> {
    let a: Vec<Component> = from.components().collect();
    let b: Vec<Component> = target.components().collect();
    if a.first() != b.first() {
        return None;
    }
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c.as_os_str());
    }
    Some(out)
}

/// Standard base64 with padding (RFC 4648 §4).
fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16 | (*c.get(1).unwrap_or(&0) as u32) << 8 | *c.get(2).unwrap_or(&0) as u32;
        s.push(T[(n >> 18) as usize & 63] as char);
        s.push(T[(n >> 12) as usize & 63] as char);
        s.push(if c.len() > 1 { T[(n >> 6) as usize & 63] as char } else { '=' });
        s.push(if c.len() > 2 { T[n as usize & 63] as char } else { '=' });
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (i, o) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("foobar", "Zm9vYmFy")] {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn relative_paths() {
        assert_eq!(relative_path(Path::new("/a/b/out"), Path::new("/a/b/scene.bin")), Some(PathBuf::from("../scene.bin")));
        assert_eq!(relative_path(Path::new("/a"), Path::new("/a/x/y.png")), Some(PathBuf::from("x/y.png")));
    }
}

#[cfg(test)]
mod glb_tests {
    use super::*;

    fn glb(json: &[u8], bin: Option<&[u8]>) -> Vec<u8> {
        let pad = |d: &[u8], with: u8| {
            let mut d = d.to_vec();
            while !d.len().is_multiple_of(4) {
                d.push(with);
            }
            d
        };
        let (json, bin) = (pad(json, b' '), bin.map(|b| pad(b, 0)));
        let mut out = b"glTF".to_vec();
        out.extend(2u32.to_le_bytes());
        let total = 12 + 8 + json.len() + bin.as_ref().map_or(0, |b| 8 + b.len());
        out.extend((total as u32).to_le_bytes());
        out.extend((json.len() as u32).to_le_bytes());
        out.extend(0x4E4F_534Au32.to_le_bytes());
        out.extend(&json);
        if let Some(b) = bin {
            out.extend((b.len() as u32).to_le_bytes());
            out.extend(0x004E_4942u32.to_le_bytes());
            out.extend(&b);
        }
        out
    }

    #[test]
    fn a_glb_buffer_is_embedded_from_its_bin_chunk() {
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":3}]}"#;
        let bytes = glb(json, Some(b"abc"));
        let split = gltf::Glb::from_slice(&bytes).unwrap();
        let mut doc: Value = serde_json::from_slice(&split.json).unwrap();
        embed_glb_buffer(&mut doc, split.bin.as_deref()).unwrap();
        assert_eq!(doc["buffers"][0]["uri"], format!("data:application/octet-stream;base64,{}", base64(b"abc")));
    }

    #[test]
    fn a_broken_glb_is_an_error_naming_the_file() {
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":8}]}"#;
        let good = glb(json, Some(b"abc"));
        let mut v1 = good.clone();
        v1[4] = 1;
        let mut long = good.clone();
        long[8..12].copy_from_slice(&(good.len() as u32 + 1).to_le_bytes());
        let mut cut = good.clone();
        cut[12..16].copy_from_slice(&1000u32.to_le_bytes());
        let dir = std::env::temp_dir().join(format!("raylit-glb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let empty = BakeOutput { kind: BakeKind::Irradiance, bounce: None, denoised: false, environment: None, directional: false, shadow_mask_lights: None, entities: Vec::new(), pages: Vec::new(), warnings: Vec::new(), stats: BakeStats::default(), probes: None };
        // Short header, version 1, a length past the end, a chunk past the end, a buffer longer than
        // the BIN chunk.
        for (k, bytes) in [&good[..10], &v1[..], &long[..], &cut[..], &good[..]].into_iter().enumerate() {
            let path = dir.join(format!("broken{k}.glb"));
            std::fs::write(&path, bytes).unwrap();
            match vertex_colors_gltf(&path, &empty, &dir, false) {
                Err(BakeError::Gltf { path: p, .. }) => assert_eq!(p, path),
                other => panic!("case {k}: {other:?}"),
            }
        }
        // The buffer is longer than the BIN chunk; no BIN chunk at all.
        let split = gltf::Glb::from_slice(&good).unwrap();
        let mut doc: Value = serde_json::from_slice(&split.json).unwrap();
        assert!(embed_glb_buffer(&mut doc.clone(), split.bin.as_deref()).unwrap_err().contains("buffer 0 is 8 bytes"));
        assert!(embed_glb_buffer(&mut doc, None).unwrap_err().contains("no BIN chunk"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
