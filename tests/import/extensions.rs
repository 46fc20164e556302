//! glTF extensions on small files built here: what happens to extensions raylit does not
//! implement, `KHR_animation_pointer` among them, and to the material extensions it reads.


use raylit::import::{load_animations, load_gltf_slice, AnimationError, ImportError, LoadOptions, LoadedScene};
use raylit::info::describe;

use crate::glb::glb;

fn load(bytes: &[u8], name: &str) -> Result<LoadedScene, ImportError> {
    load_gltf_slice(bytes, None, name, &LoadOptions::default())
}

fn loads(bytes: &[u8], name: &str) -> LoadedScene {
    load(bytes, name).unwrap_or_else(|e| panic!("{name} failed to load: {e}"))
}

// ---------------------------------------------------------------------------------------------------
// Extensions raylit does not implement

/// A one-triangle GLB (positions only) with `root_extra` (extension lists, animations, materials)
/// added to the root.
fn triangle_glb(root_extra: &str) -> Vec<u8> {
    let bin: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|c| c.to_le_bytes()).collect();
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},{root_extra}"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
        "buffers":[{{"byteLength":36}}],"bufferViews":[{{"buffer":0,"byteLength":36}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}]}}"#
    );
    glb(&json, &bin)
}

#[test]
fn used_extensions_raylit_does_not_implement_are_reported_once_and_listed_by_info() {
    let bytes = triangle_glb(
        r#""extensionsUsed":["KHR_materials_clearcoat","KHR_lights_punctual","EXT_mesh_gpu_instancing","KHR_materials_clearcoat"],"#,
    );
    let scene = loads(&bytes, "used.glb");
    assert_eq!(scene.report.unimplemented_extensions, ["KHR_materials_clearcoat", "EXT_mesh_gpu_instancing"]);
    let warnings: Vec<String> = scene.report.extension_warnings().collect();
    assert_eq!(warnings.len(), 2, "{warnings:?}");
    assert!(warnings[0].contains("KHR_materials_clearcoat"), "{warnings:?}");
    let text = describe(&scene, "used.glb");
    assert!(
        text.contains(
            "extensions used: KHR_materials_clearcoat, KHR_lights_punctual, EXT_mesh_gpu_instancing, KHR_materials_clearcoat \
             (not implemented: KHR_materials_clearcoat, EXT_mesh_gpu_instancing)"
        ),
        "{text}"
    );
    assert!(scene.report.warnings.is_empty(), "listed once, under extensions: {:?}", scene.report.warnings);
}

#[test]
fn a_required_extension_raylit_does_not_implement_is_an_error_naming_it() {
    let bytes = triangle_glb(r#""extensionsUsed":["KHR_draco_mesh_compression"],"extensionsRequired":["KHR_draco_mesh_compression"],"#);
    let e = load(&bytes, "draco.glb").err().expect("draco is required");
    assert!(matches!(e, ImportError::UnsupportedExtension { ref extension, .. } if extension == "KHR_draco_mesh_compression"), "{e}");
    assert!(e.to_string().contains("draco.glb"), "{e}");
    // Required extensions that raylit implements load, although the gltf crate refuses those it does
    // not know itself.
    let bytes = triangle_glb(
        r#""extensionsUsed":["KHR_materials_specular"],
           "extensionsRequired":["KHR_materials_specular"],"#,
    );
    assert!(loads(&bytes, "implemented.glb").report.unimplemented_extensions.is_empty());
}

#[test]
fn animation_pointer_files_describe_but_do_not_render() {
    // A pointer channel on a material's base colour beside a translation channel. Their sampler is
    // never read (its input is the position accessor, which the animation list warns about):
    // `load_animations` refuses the file before it reads any channel.
    let bytes = triangle_glb(
        r#""extensionsUsed":["KHR_animation_pointer"],
           "animations":[{"name":"a","samplers":[{"input":0,"output":0}],"channels":[
             {"sampler":0,"target":{"path":"pointer","extensions":{"KHR_animation_pointer":{"pointer":"/materials/0/pbrMetallicRoughness/baseColorFactor"}}}},
             {"sampler":0,"target":{"node":0,"path":"translation"}}]}],"#,
    );
    let mut scene = loads(&bytes, "pointer.glb");
    assert_eq!(scene.report.animation_pointer_channels, 1);
    assert_eq!(scene.report.unimplemented_extensions, ["KHR_animation_pointer"]);
    assert!(describe(&scene, "pointer.glb").contains("KHR_animation_pointer channel(s) not imported"));
    match load_animations(&mut scene) {
        Err(e @ AnimationError::AnimationPointer { channels: 1, .. }) => {
            assert!(e.to_string().contains("pointer.glb") && e.to_string().contains("KHR_animation_pointer"), "{e}");
        }
        other => panic!("expected AnimationPointer, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn material_extensions_are_reported_as_features() {
    let bytes = triangle_glb(
        r#""extensionsUsed":["KHR_materials_unlit","KHR_materials_specular","KHR_materials_ior"],
           "materials":[{"extensions":{"KHR_materials_unlit":{}}},
                        {"extensions":{"KHR_materials_specular":{"specularFactor":0.5},"KHR_materials_ior":{"ior":1.33}}}],"#,
    );
    let scene = loads(&bytes, "materials.glb");
    for feature in ["KHR_materials_unlit", "KHR_materials_specular", "KHR_materials_ior"] {
        assert!(scene.report.features.contains(feature), "{feature}: {:?}", scene.report.features);
    }
    assert!(scene.report.unimplemented_extensions.is_empty());
}
