//! Faults the gltf crate panics on instead of reporting, each written as a `.gltf` file (with its
//! `.bin` beside it) into a temporary folder and loaded: the importer's pre-validation must name the
//! element by its JSON path and the index it holds, and no crash may show through.
//!
//! Before the pre-validation these were caught only by `catch_unwind` ("the glTF reader crashed on
//! malformed input: index out of bounds" or "called `Option::unwrap()` on a `None` value"), or
//! reported by the crate's validation without the index ("Index out of bounds").

use std::path::PathBuf;

use raylit::import::{load_animations, load_gltf, LoadOptions};
use serde_json::{json, Value};

/// Three positions (bytes 0..36), three u16 indices (36..42, padded to 44), two key times (44..52)
/// and two translations (52..76).
fn bin() -> Vec<u8> {
    let mut bin = Vec::new();
    let floats = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    floats.iter().for_each(|f| bin.extend_from_slice(&f.to_le_bytes()));
    [0u16, 1, 2, 0].iter().for_each(|i| bin.extend_from_slice(&i.to_le_bytes()));
    let keys = [0.0f32, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0];
    keys.iter().for_each(|f| bin.extend_from_slice(&f.to_le_bytes()));
    bin
}

/// A triangle (mesh 0 on node 0), a perspective camera (node 1) and a translation animation of node 0:
/// 4 accessors, 4 bufferViews, 1 buffer, 2 nodes.
fn scene() -> Value {
    json!({
        "asset": {"version": "2.0"},
        "buffers": [{"uri": "tri.bin", "byteLength": 76}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 6},
            {"buffer": 0, "byteOffset": 44, "byteLength": 8},
            {"buffer": 0, "byteOffset": 52, "byteLength": 24}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0], "max": [1]},
            {"bufferView": 3, "componentType": 5126, "count": 2, "type": "VEC3"}
        ],
        "meshes": [{"name": "Tri", "primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.1}}],
        "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0, 3]}],
        "animations": [{
            "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
            "samplers": [{"input": 2, "output": 3}]
        }],
        "scenes": [{"nodes": [0, 1]}],
        "scene": 0
    })
}

/// Writes [`scene`] changed by `edit` as `NAME.gltf` into a fresh folder and loads it with its
/// animations; returns the file's path and the error message (`None`: it loaded).
fn load(name: &str, edit: impl FnOnce(&mut Value)) -> (String, Option<String>) {
    let dir = std::env::temp_dir().join(format!("raylit-prevalidate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tri.bin"), bin()).unwrap();
    let mut doc = scene();
    edit(&mut doc);
    let path: PathBuf = dir.join(format!("{name}.gltf"));
    std::fs::write(&path, serde_json::to_vec_pretty(&doc).unwrap()).unwrap();
    let message = match load_gltf(&path, &LoadOptions::default()) {
        Err(e) => Some(e.to_string()),
        Ok(mut scene) => load_animations(&mut scene).err().map(|e| e.to_string()),
    };
    let _ = std::fs::remove_dir_all(&dir);
    (path.display().to_string(), message)
}

/// `edit` must make the file fail with exactly "PATH: `expected`", with no crash in it.
fn rejects(name: &str, edit: impl FnOnce(&mut Value), expected: &str) {
    let (path, message) = load(name, edit);
    let message = message.unwrap_or_else(|| panic!("{name}: loaded, expected {expected:?}"));
    for crash in ["crashed", "panic", "unwrap", "index out of bounds"] {
        assert!(!message.contains(crash), "{name}: {message}");
    }
    assert_eq!(message, format!("{path}: {expected}"), "{name}");
}

/// A primitive's `material` 0 with a base colour texture `texture`, and `images` / `textures` arrays.
fn textured(doc: &mut Value, images: Value, textures: Value) {
    doc["images"] = images;
    doc["textures"] = textures;
    doc["materials"] = json!([{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]);
    doc["meshes"][0]["primitives"][0]["material"] = json!(0);
}

#[test]
fn the_scene_the_faults_are_put_in_loads_and_animates() {
    let dir = std::env::temp_dir().join(format!("raylit-prevalidate-{}-well_formed", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tri.bin"), bin()).unwrap();
    std::fs::write(dir.join("scene.gltf"), serde_json::to_vec(&scene()).unwrap()).unwrap();
    let mut loaded = load_gltf(&dir.join("scene.gltf"), &LoadOptions::default()).expect("loads");
    let animations = load_animations(&mut loaded).expect("animations load");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!((loaded.report.triangles, loaded.report.cameras.len(), animations.clips.len()), (1, 1, 1));
}

/// (1) The crate's validation indexes `accessors[POSITION]` itself (an "index out of bounds" panic);
/// the other attributes, indices and morph targets it reports without the index.
#[test]
fn primitive_accessor_out_of_range_names_the_attribute_and_the_accessor() {
    rejects(
        "position",
        |d| d["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(17),
        "meshes[0].primitives[0].attributes.POSITION: accessor 17 does not exist (the file has 4 accessors)",
    );
    rejects(
        "normal",
        |d| d["meshes"][0]["primitives"][0]["attributes"]["NORMAL"] = json!(17),
        "meshes[0].primitives[0].attributes.NORMAL: accessor 17 does not exist (the file has 4 accessors)",
    );
    rejects(
        "indices",
        |d| d["meshes"][0]["primitives"][0]["indices"] = json!(5),
        "meshes[0].primitives[0].indices: accessor 5 does not exist (the file has 4 accessors)",
    );
    rejects(
        "morph_target",
        |d| d["meshes"][0]["primitives"][0]["targets"] = json!([{"POSITION": 0}, {"NORMAL": 4}]),
        "meshes[0].primitives[0].targets[1].NORMAL: accessor 4 does not exist (the file has 4 accessors)",
    );
}

/// (2) The crate percent-decodes a relative URI with `urlencoding::decode(uri).unwrap()`, which panics
/// when the bytes are not UTF-8. raylit never hands it a relative URI (only `data:` URIs, which that
/// branch does not see): its file policy decodes URIs itself and refuses this one, naming it.
#[test]
fn uri_that_percent_decodes_to_non_utf8_is_refused_by_name() {
    rejects(
        "buffer_uri",
        |d| d["buffers"][0]["uri"] = json!("%ff%fe"),
        "buffer 0: URI '%ff%fe' is not read: it does not decode to UTF-8",
    );
    rejects(
        "image_uri",
        |d| textured(d, json!([{"uri": "%ff%fe.png"}]), json!([{"source": 0}])),
        "image 0: URI '%ff%fe.png' is not read: it does not decode to UTF-8",
    );
}

/// (3) The crate unwraps the projection object that `type` names; its validation only asks for one
/// of the two objects.
#[test]
fn camera_type_without_its_projection_object_names_the_camera() {
    let orthographic = json!({"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10});
    rejects(
        "perspective_with_orthographic",
        |d| d["cameras"][0] = json!({"type": "perspective", "orthographic": orthographic}),
        "cameras[0]: type is \"perspective\" but the camera has no \"perspective\" object",
    );
    rejects(
        "orthographic_with_perspective",
        |d| d["cameras"][0] = json!({"type": "orthographic", "perspective": {"yfov": 0.8, "znear": 0.1}}),
        "cameras[0]: type is \"orthographic\" but the camera has no \"orthographic\" object",
    );
    rejects(
        "perspective_with_neither",
        |d| d["cameras"][0] = json!({"type": "perspective"}),
        "cameras[0]: type is \"perspective\" but the camera has no \"perspective\" object",
    );
}

/// (4) The crate's validation skips channel targets altogether (target node and path are unwrapped
/// when the animation is read); channel samplers and sampler accessors it reports without the index.
#[test]
fn animation_reference_out_of_range_names_the_channel_or_sampler() {
    fn channel(d: &mut Value) -> &mut Value {
        &mut d["animations"][0]["channels"][0]
    }
    rejects(
        "target_node",
        |d| channel(d)["target"]["node"] = json!(9),
        "animations[0].channels[0].target.node: node 9 does not exist (the file has 2 nodes)",
    );
    rejects(
        "target_path",
        |d| channel(d)["target"]["path"] = json!("colour"),
        "animations[0].channels[0].target.path: not a glTF animation path (translation, rotation, scale or weights)",
    );
    rejects(
        "channel_sampler",
        |d| channel(d)["sampler"] = json!(3),
        "animations[0].channels[0].sampler: sampler 3 does not exist (the animation has 1 sampler)",
    );
    rejects(
        "sampler_input",
        |d| d["animations"][0]["samplers"][0]["input"] = json!(17),
        "animations[0].samplers[0].input: accessor 17 does not exist (the file has 4 accessors)",
    );
    rejects(
        "sampler_output",
        |d| d["animations"][0]["samplers"][0]["output"] = json!(4),
        "animations[0].samplers[0].output: accessor 4 does not exist (the file has 4 accessors)",
    );
}

/// An image with a bufferView but no mimeType, or with neither a uri nor a bufferView: the crate
/// unwraps the missing field when the image's source is read, and its validation checks neither.
#[test]
fn image_without_a_source_or_mime_type_names_the_image() {
    rejects(
        "image_without_mime_type",
        |d| textured(d, json!([{"bufferView": 0}]), json!([{"source": 0}])),
        "images[0]: a bufferView image without a mimeType (the glTF spec requires one)",
    );
    rejects(
        "image_without_data",
        |d| textured(d, json!([{"name": "empty"}]), json!([{"source": 0}])),
        "images[0]: neither a uri nor a bufferView: the image has no data",
    );
}

/// The other indices the crate follows with `unwrap` (its validation reports them, without the index).
#[test]
fn every_other_index_out_of_range_names_the_element_and_the_index() {
    type Edit = Box<dyn FnOnce(&mut Value)>;
    let skinned = |skin: Value| -> Edit {
        Box::new(move |d| {
            d["skins"] = json!([skin]);
            d["nodes"][0]["skin"] = json!(0);
        })
    };
    let cases: Vec<(&str, Edit, &str)> = vec![
        ("node_child", Box::new(|d| d["nodes"][0]["children"] = json!([1, 2])), "nodes[0].children[1]: node 2 does not exist (the file has 2 nodes)"),
        ("node_mesh", Box::new(|d| d["nodes"][0]["mesh"] = json!(1)), "nodes[0].mesh: mesh 1 does not exist (the file has 1 mesh)"),
        ("node_camera", Box::new(|d| d["nodes"][1]["camera"] = json!(3)), "nodes[1].camera: camera 3 does not exist (the file has 1 camera)"),
        ("node_skin", Box::new(|d| d["nodes"][0]["skin"] = json!(0)), "nodes[0].skin: skin 0 does not exist (the file has no skins)"),
        (
            "node_light",
            Box::new(|d| {
                d["extensionsUsed"] = json!(["KHR_lights_punctual"]);
                d["extensions"] = json!({"KHR_lights_punctual": {"lights": [{"type": "point"}]}});
                d["nodes"][1]["extensions"] = json!({"KHR_lights_punctual": {"light": 1}});
            }),
            "nodes[1].extensions.KHR_lights_punctual.light: KHR_lights_punctual light 1 does not exist (the file has 1 KHR_lights_punctual light)",
        ),
        ("skin_joint", skinned(json!({"joints": [1, 7]})), "skins[0].joints[1]: node 7 does not exist (the file has 2 nodes)"),
        ("skin_skeleton", skinned(json!({"joints": [1], "skeleton": 2})), "skins[0].skeleton: node 2 does not exist (the file has 2 nodes)"),
        (
            "skin_matrices",
            skinned(json!({"joints": [1], "inverseBindMatrices": 8})),
            "skins[0].inverseBindMatrices: accessor 8 does not exist (the file has 4 accessors)",
        ),
        ("primitive_material", Box::new(|d| d["meshes"][0]["primitives"][0]["material"] = json!(2)), "meshes[0].primitives[0].material: material 2 does not exist (the file has no materials)"),
        (
            "material_texture",
            Box::new(|d| {
                textured(d, json!([{"uri": "t.png"}]), json!([{"source": 0}]));
                d["materials"][0]["normalTexture"] = json!({"index": 6});
            }),
            "materials[0].normalTexture.index: texture 6 does not exist (the file has 1 texture)",
        ),
        (
            "specular_texture",
            Box::new(|d| {
                d["extensionsUsed"] = json!(["KHR_materials_specular"]);
                d["materials"] = json!([{"extensions": {"KHR_materials_specular": {"specularColorTexture": {"index": 0}}}}]);
            }),
            "materials[0].extensions.KHR_materials_specular.specularColorTexture.index: texture 0 does not exist (the file has no textures)",
        ),
        ("texture_source", Box::new(|d| textured(d, json!([]), json!([{"source": 4}]))), "textures[0].source: image 4 does not exist (the file has no images)"),
        (
            "texture_sampler",
            Box::new(|d| textured(d, json!([{"uri": "t.png"}]), json!([{"source": 0, "sampler": 1}]))),
            "textures[0].sampler: sampler 1 does not exist (the file has no samplers)",
        ),
        (
            "image_view",
            Box::new(|d| textured(d, json!([{"bufferView": 4, "mimeType": "image/png"}]), json!([{"source": 0}]))),
            "images[0].bufferView: bufferView 4 does not exist (the file has 4 bufferViews)",
        ),
        ("accessor_view", Box::new(|d| d["accessors"][1]["bufferView"] = json!(9)), "accessors[1].bufferView: bufferView 9 does not exist (the file has 4 bufferViews)"),
        (
            "sparse_indices_view",
            Box::new(|d| d["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 5, "componentType": 5123}, "values": {"bufferView": 0}})),
            "accessors[0].sparse.indices.bufferView: bufferView 5 does not exist (the file has 4 bufferViews)",
        ),
        (
            "sparse_values_view",
            Box::new(|d| d["accessors"][0]["sparse"] = json!({"count": 1, "indices": {"bufferView": 1, "componentType": 5123}, "values": {"bufferView": 6}})),
            "accessors[0].sparse.values.bufferView: bufferView 6 does not exist (the file has 4 bufferViews)",
        ),
        ("view_buffer", Box::new(|d| d["bufferViews"][1]["buffer"] = json!(1)), "bufferViews[1].buffer: buffer 1 does not exist (the file has 1 buffer)"),
        ("scene_node", Box::new(|d| d["scenes"][0]["nodes"] = json!([0, 5])), "scenes[0].nodes[1]: node 5 does not exist (the file has 2 nodes)"),
        ("default_scene", Box::new(|d| d["scene"] = json!(1)), "scene: scene 1 does not exist (the file has 1 scene)"),
    ];
    for (name, edit, expected) in cases {
        rejects(name, edit, expected);
    }
}

/// An application-specific attribute (`_NAME`, glTF 2.0 §3.7.2.1: "Application-specific attribute
/// semantics MUST start with an underscore") is valid: the file loads and the attribute is ignored,
/// as a baked `_BAKED_LIGHT` copy must.
#[test]
fn an_application_specific_attribute_is_valid_and_ignored() {
    let (_, message) = load("app_attribute", |doc| {
        doc["meshes"][0]["primitives"][0]["attributes"]["_BAKED_LIGHT"] = json!(0);
    });
    assert_eq!(message, None);
    // A name without the underscore that glTF does not define stays an error.
    let (_, message) = load("bad_attribute", |doc| {
        doc["meshes"][0]["primitives"][0]["attributes"]["BAKED_LIGHT"] = json!(0);
    });
    assert!(message.is_some_and(|m| m.contains("BAKED_LIGHT") || m.contains("semantic")), "an unknown attribute is refused");
}
