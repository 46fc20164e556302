//! The importer on the sample assets in `assets/`: every value checked here is read from the JSON of
//! the file named in the test.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use raylit::import::{load_gltf, load_gltf_slice, ImportError, LoadOptions, LoadedScene, DEFAULT_LIGHT_NAME};
use raylit::info::describe;
use raylit_systems::glam::{Vec3, Vec4};
use raylit_systems::{
    AmbientLight, Camera, DirectionalLight, Material, Mesh, Name, Parent, PointLight, Projection, Transform,
};

fn asset(relative: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets").join(relative)
}

fn load(relative: &str) -> LoadedScene {
    load_with(relative, None)
}

fn load_with(relative: &str, scene: Option<usize>) -> LoadedScene {
    match load_gltf(&asset(relative), &LoadOptions { scene, ..Default::default() }) {
        Ok(scene) => scene,
        Err(e) => panic!("{relative} failed to load: {e}"),
    }
}

/// The entity of the node named `name`.
fn node(scene: &LoadedScene, name: &str) -> hecs::Entity {
    let mut query = scene.world.query::<(hecs::Entity, &Name)>();
    let found: Vec<hecs::Entity> = query.iter().filter(|(_, n)| n.0 == name).map(|(e, _)| e).collect();
    assert_eq!(found.len(), 1, "expected one node named {name:?}");
    found[0]
}

/// (mesh, material) of the primitive entities under the node named `name`.
fn primitives_of(scene: &LoadedScene, name: &str) -> Vec<(Arc<raylit_systems::MeshData>, Material)> {
    let parent = node(scene, name);
    let mut query = scene.world.query::<(&Parent, &Mesh, &Material)>();
    query.iter().filter(|(p, _, _)| p.0 == parent).map(|(_, m, mat)| (m.0.clone(), mat.clone())).collect()
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-5 * (1.0 + b.abs())
}

const ALL_ASSETS: &[&str] = &[
    "Cameras/Cameras.gltf",
    "LightsPunctualLamp/LightsPunctualLamp.gltf",
    "NegativeScaleTest/NegativeScaleTest.glb",
    "TextureTransformTest/TextureTransformTest.gltf",
    "EmissiveStrengthTest/EmissiveStrengthTest.glb",
    "VertexColorTest/VertexColorTest.glb",
    "MeshPrimitiveModes/MeshPrimitiveModes.gltf",
    "SimpleSparseAccessor/SimpleSparseAccessor.gltf",
    "MultipleScenes/MultipleScenes.gltf",
    "TriangleWithoutIndices/TriangleWithoutIndices.gltf",
    "BoxTextured/BoxTextured.gltf",
    "AssetGenerator_Compatibility/Compatibility_00.gltf",
    "AssetGenerator_Compatibility/Compatibility_01.gltf",
    "AssetGenerator_Compatibility/Compatibility_02.gltf",
    "AssetGenerator_Compatibility/Compatibility_03.gltf",
    "Suzanne/Suzanne.gltf",
];

#[test]
fn every_listed_asset_loads_with_geometry_and_one_ambient_light() {
    for relative in ALL_ASSETS {
        let scene = load(relative);
        assert!(scene.report.triangles > 0, "{relative}: no triangles");
        assert!(scene.report.bounds.is_some(), "{relative}: no bounds");
        let ambient: Vec<Vec3> = scene.world.query::<&AmbientLight>().iter().map(|a| a.0).collect();
        assert_eq!(ambient, vec![Vec3::splat(0.03)], "{relative}");
        let text = describe(&scene, relative);
        assert!(text.contains("triangles:") && text.contains(relative), "{relative}: {text}");
        // Every mesh entity is a child of a node entity and has an identity transform.
        for (transform, parent, _) in scene.world.query::<(&Transform, &Parent, &Mesh)>().iter() {
            assert_eq!(*transform, Transform::IDENTITY);
            assert!(scene.world.contains(parent.0));
        }
    }
}

#[test]
fn cameras_perspective_and_orthographic_come_through() {
    let scene = load("Cameras/Cameras.gltf");
    assert_eq!(scene.cameras.len(), 2);
    let kinds: Vec<(&str, usize, usize)> = scene.report.cameras.iter().map(|c| (c.kind, c.camera, c.node)).collect();
    assert_eq!(kinds, vec![("perspective", 0, 1), ("orthographic", 1, 2)]);

    let (entity, name) = &scene.cameras[0];
    assert_eq!(name, "");
    let camera = *scene.world.get::<&Camera>(*entity).expect("camera component");
    assert_eq!(camera.projection, Projection::Perspective { yfov: 0.7, aspect_ratio: Some(1.0) });
    assert_eq!((camera.znear, camera.zfar), (0.01, Some(100.0)));
    let transform = *scene.world.get::<&Transform>(*entity).expect("transform");
    assert_eq!(transform.translation, Vec3::new(0.5, 0.5, 3.0));

    let camera = *scene.world.get::<&Camera>(scene.cameras[1].0).expect("camera component");
    assert_eq!(camera.projection, Projection::Orthographic { xmag: 1.0, ymag: 1.0 });
    assert_eq!((camera.znear, camera.zfar), (0.01, Some(100.0)));

    // The file has no lights: raylit's default light is added and reported.
    assert!(scene.report.default_light_added);
    let mut lights = scene.world.query::<(&DirectionalLight, &Name, &Transform)>();
    let lights: Vec<_> = lights.iter().map(|(l, n, t)| (*l, n.0.clone(), *t)).collect();
    assert_eq!(lights.len(), 1);
    assert_eq!(lights[0].1, DEFAULT_LIGHT_NAME);
    assert_eq!(lights[0].0.illuminance, raylit::import::DEFAULT_LIGHT_ILLUMINANCE);
    let forward = lights[0].2.rotation * Vec3::NEG_Z;
    assert!((forward - Vec3::new(-0.3, -1.0, -0.5).normalize()).length() < 1e-5);
    assert!(describe(&scene, "Cameras.gltf").contains("no lights in file: default light added"));
}

#[test]
#[allow(clippy::excessive_precision, reason = "literals are copied from the file's JSON")]
fn lamp_has_five_point_lights_with_the_files_colours_and_intensities() {
    let scene = load("LightsPunctualLamp/LightsPunctualLamp.gltf");
    assert_eq!(scene.report.lights.point, 5);
    assert_eq!((scene.report.lights.spot, scene.report.lights.directional), (0, 0));
    assert!(!scene.report.default_light_added);
    // node name → (light colour, intensity) via the node's KHR_lights_punctual.light index.
    let expected = [
        ("Point_Orientation", Vec3::new(1.0, 0.631_874_98, 0.239_099_76), 15.0),
        ("Point.002_Orientation", Vec3::ONE, 1.5),
        ("Point.001_Orientation", Vec3::new(0.212_230_8, 0.590_619_03, 0.558_340_55), 80.0),
        ("Point.003_Orientation", Vec3::new(0.212_230_8, 0.590_619_03, 0.558_340_55), 80.0),
        ("Point.004_Orientation", Vec3::new(1.0, 0.627_836_5, 0.501_240_4), 180.0),
    ];
    for (name, color, intensity) in expected {
        let entity = node(&scene, name);
        let light = *scene.world.get::<&PointLight>(entity).expect("point light");
        assert!((light.color - color).abs().max_element() < 1e-6, "{name}: {:?}", light.color);
        assert_eq!(light.intensity, intensity, "{name}");
        assert_eq!(light.range, None);
    }
    // The light nodes use matrices: a rotation of -90° about X and a translation.
    let transform = *scene.world.get::<&Transform>(node(&scene, "Point_Orientation")).expect("transform");
    assert!((transform.translation - Vec3::new(0.046_223_555, 0.907_797_34, 0.006_696_629)).length() < 1e-6);
    assert!((transform.scale - Vec3::ONE).abs().max_element() < 1e-5);
    assert!(scene.report.warnings.iter().all(|w| !w.contains("shear")), "{:?}", scene.report.warnings);
    assert!(scene.report.features.contains("KHR_lights_punctual"));
    assert!(describe(&scene, "lamp").contains("5 point, 0 spot, 0 directional"));
}

#[test]
fn negative_scale_is_kept_and_reported() {
    let scene = load("NegativeScaleTest/NegativeScaleTest.glb");
    assert!(scene.report.features.contains("negative scale"));
    let front = *scene.world.get::<&Transform>(node(&scene, "NegativeScaleFront")).expect("transform");
    assert_eq!(front.scale, Vec3::new(-1.0, -1.0, -1.000_000_1));
    let minus = *scene.world.get::<&Transform>(node(&scene, "ShinyMinus1")).expect("transform");
    assert_eq!(minus.scale, Vec3::splat(-1.0));
}

#[test]
#[allow(clippy::excessive_precision, clippy::approx_constant, reason = "literals are copied from the file's JSON")]
fn texture_transforms_match_the_file() {
    let scene = load("TextureTransformTest/TextureTransformTest.gltf");
    let uv_transform = |name: &str| {
        let prims = primitives_of(&scene, name);
        assert_eq!(prims.len(), 1, "{name}");
        let binding = prims[0].1.base_color_texture.clone().expect("base colour texture");
        (binding.uv_transform, binding.texture)
    };
    let (r, s) = (0.39269908169872414_f64 as f32, 1.5f32); // "rotation" of material "Rotation" (π/8)
    let (sin, cos) = r.sin_cos();
    let (sin3, cos3) = 0.3f32.sin_cos();
    let cases: [(&str, [[f32; 3]; 2]); 6] = [
        ("Offset U", [[1.0, 0.0, 0.5], [0.0, 1.0, 0.0]]),
        ("Offset V", [[1.0, 0.0, 0.0], [0.0, 1.0, 0.5]]),
        ("Offset UV", [[1.0, 0.0, 0.5], [0.0, 1.0, 0.5]]),
        ("Rotation", [[cos, sin, 0.0], [-sin, cos, 0.0]]),
        ("Scale", [[s, 0.0, 0.0], [0.0, s, 0.0]]),
        ("All", [[cos3 * s, sin3 * s, -0.2], [-sin3 * s, cos3 * s, -0.1]]),
    ];
    for (name, expected) in cases {
        let (got, _) = uv_transform(name);
        for row in 0..2 {
            for col in 0..3 {
                assert!(close(got[row][col], expected[row][col]), "{name}: {got:?} != {expected:?}");
            }
        }
    }
    // Offset U/V/UV all sample texture 0: one decoded texture, shared.
    assert!(Arc::ptr_eq(&uv_transform("Offset U").1, &uv_transform("Offset UV").1));
    // "Rotation - Correct", "Scale - Correct" and "All - Correct" all instance mesh 6: one MeshData.
    let a = primitives_of(&scene, "Rotation - Correct");
    let b = primitives_of(&scene, "Scale - Correct");
    assert!(Arc::ptr_eq(&a[0].0, &b[0].0), "the same glTF mesh must share its MeshData");
    // Hierarchy: "Rotation - Correct" is a child of "Rotation".
    let parent = scene.world.get::<&Parent>(node(&scene, "Rotation - Correct")).expect("parent").0;
    assert_eq!(parent, node(&scene, "Rotation"));
    assert!(scene.world.get::<&Parent>(node(&scene, "Rotation")).is_err(), "a root has no Parent");
    assert_eq!(scene.node_entities.len(), 12);
    assert!(scene.node_entities.iter().all(Option::is_some));
    assert!(scene.report.features.contains("KHR_texture_transform"));
    assert_eq!(scene.report.meshes, 9);
    assert_eq!(scene.report.mesh_instances, 12);
}

#[test]
fn emissive_is_factor_times_strength() {
    let scene = load("EmissiveStrengthTest/EmissiveStrengthTest.glb");
    let factor = Vec3::new(0.1, 0.5, 0.9);
    for (name, strength) in [("Cube1", 1.0), ("Cube2", 2.0), ("Cube4", 4.0), ("Cube8", 8.0), ("Cube16", 16.0)] {
        let prims = primitives_of(&scene, name);
        assert!(!prims.is_empty(), "{name}");
        for (_, material) in prims {
            assert!(
                (material.emissive - factor * strength).abs().max_element() < 1e-5,
                "{name}: {:?}",
                material.emissive
            );
        }
    }
    for (_, material) in primitives_of(&scene, "MeterGrid") {
        assert_eq!(material.emissive, Vec3::ZERO);
    }
    assert!(scene.report.features.contains("KHR_materials_emissive_strength"));
}

#[test]
fn vertex_colours_are_imported() {
    let scene = load("VertexColorTest/VertexColorTest.glb");
    let prims = primitives_of(&scene, "VertexColorTest");
    assert_eq!(prims.len(), 1);
    let (mesh, material) = &prims[0];
    assert_eq!(mesh.colors.len(), mesh.positions.len());
    assert!(material.use_vertex_colors);
    assert!(mesh.colors.iter().all(|c| c.is_finite() && c.min_element() >= 0.0 && c.max_element() <= 1.0));
    let distinct: std::collections::HashSet<[u32; 4]> =
        mesh.colors.iter().map(|c| c.to_array().map(f32::to_bits)).collect();
    assert!(distinct.len() > 1, "vertex colours should vary");
    assert!(primitives_of(&scene, "Labels")[0].0.colors.is_empty());
    assert!(scene.report.features.contains("vertex colors"));
    assert!(scene.report.features.contains("textures"));
}

#[test]
fn primitive_modes_triangles_strip_fan_imported_others_skipped() {
    let scene = load("MeshPrimitiveModes/MeshPrimitiveModes.gltf");
    let r = &scene.report;
    assert_eq!(r.primitives, 3);
    assert_eq!(r.skipped_primitives, 4);
    for mode in ["Points", "Lines", "LineLoop", "LineStrip"] {
        assert!(
            r.warnings.iter().any(|w| w.contains(&format!("mode {mode} "))),
            "no warning for {mode}: {:?}",
            r.warnings
        );
    }
    let count = |name: &str| {
        let mut query = scene.world.query::<&Mesh>();
        let counts: Vec<usize> = query.iter().filter(|m| m.0.name == name).map(|m| m.0.triangle_count()).collect();
        counts
    };
    // 18, 6 and 8 indices.
    assert_eq!(count("mesh with TRIANGLES"), vec![6]);
    assert_eq!(count("mesh with GL_TRIANGLE_STRIP"), vec![4]);
    assert_eq!(count("mesh with GL_TRIANGLE_FAN"), vec![6]);
    assert_eq!(r.scene_triangles, 16);
    assert_eq!(r.dropped_triangles, 0);
}

#[test]
fn sparse_accessor_substitutes_positions() {
    let scene = load("SimpleSparseAccessor/SimpleSparseAccessor.gltf");
    let mut query = scene.world.query::<&Mesh>();
    let meshes: Vec<Arc<raylit_systems::MeshData>> = query.iter().map(|m| m.0.clone()).collect();
    assert_eq!(meshes.len(), 1);
    let p = &meshes[0].positions;
    assert_eq!(p.len(), 14);
    // Sparse indices 8, 10, 12 get the values (1, 2, 0), (3, 3, 0), (5, 4, 0).
    assert_eq!(p[8], Vec3::new(1.0, 2.0, 0.0));
    assert_eq!(p[10], Vec3::new(3.0, 3.0, 0.0));
    assert_eq!(p[12], Vec3::new(5.0, 4.0, 0.0));
    // Elsewhere the base data: a 7 × 2 grid.
    assert_eq!(p[9], Vec3::new(2.0, 1.0, 0.0));
    assert_eq!(p[13], Vec3::new(6.0, 1.0, 0.0));
    assert_eq!(meshes[0].triangle_count(), 12);
    assert!(scene.report.features.contains("sparse accessors"));
}

#[test]
fn multiple_scenes_default_and_explicit() {
    // "scene": 1 is the default: the square (2 triangles); scene 0 is the triangle.
    let default = load("MultipleScenes/MultipleScenes.gltf");
    assert_eq!(default.report.scene_triangles, 2);
    assert_eq!(default.node_entities[0], None);
    assert!(default.node_entities[1].is_some());
    let first = load_with("MultipleScenes/MultipleScenes.gltf", Some(0));
    assert_eq!(first.report.scene_triangles, 1);
    assert!(first.node_entities[0].is_some());
    assert_eq!(first.node_entities[1], None);
    let second = load_with("MultipleScenes/MultipleScenes.gltf", Some(1));
    assert_eq!(second.report.scene_triangles, 2);
    match load_gltf(&asset("MultipleScenes/MultipleScenes.gltf"), &LoadOptions { scene: Some(2), ..Default::default() }) {
        Err(e @ ImportError::NoScene { .. }) => assert!(e.to_string().contains("MultipleScenes.gltf")),
        other => panic!("expected NoScene, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn triangle_without_indices_gets_generated_indices_and_the_default_material() {
    let scene = load("TriangleWithoutIndices/TriangleWithoutIndices.gltf");
    assert_eq!(scene.report.triangles, 1);
    let mut query = scene.world.query::<(&Mesh, &Material)>();
    let (mesh, material) = query.iter().next().expect("one mesh");
    assert_eq!(mesh.0.indices, vec![0, 1, 2]);
    let default = Material::default();
    assert_eq!(material.diffuse, default.diffuse);
    assert_eq!(material.specular, default.specular);
    assert_eq!(material.shininess, default.shininess);
    assert_eq!(scene.report.materials, 1);
}

#[test]
fn box_textured_decodes_its_texture_to_linear() {
    let scene = load("BoxTextured/BoxTextured.gltf");
    assert_eq!(scene.report.textures, 1);
    let mut query = scene.world.query::<&Material>();
    let material = query.iter().next().expect("material");
    let binding = material.base_color_texture.as_ref().expect("texture");
    let texture = &binding.texture;
    assert_eq!(texture.texels.len(), (texture.width * texture.height) as usize);
    assert!(texture.width > 0 && texture.height > 0);
    assert!(texture.texels.iter().all(|t| t.is_finite() && t.min_element() >= 0.0 && t.max_element() <= 1.0));
    assert_eq!(binding.uv_set, 0);
    assert_eq!(binding.uv_transform, raylit_systems::TextureBinding::IDENTITY_UV_TRANSFORM);
    // BoxTextured: metallicFactor 0, baseColorFactor 1, roughnessFactor 1 (default): the mapping's
    // white rough dielectric, diffuse 0.96 + 0.04 = 1, no specular lobe.
    let mr = material.metallic_roughness.as_ref().expect("metallic-roughness inputs kept");
    assert_eq!((mr.base_color, mr.metallic, mr.roughness), (Vec3::ONE, 0.0, 1.0));
    assert!(mr.texture.is_none());
    assert!((material.diffuse - Vec3::ONE).abs().max_element() < 1e-6);
    assert_eq!(material.specular, Vec3::ZERO);
    let _ = Vec4::ZERO;
}

#[test]
fn compatibility_04_and_05_are_rejected() {
    let err = |name: &str| match load_gltf(
        &asset(&format!("AssetGenerator_Compatibility/{name}")),
        &LoadOptions::default(),
    ) {
        Ok(_) => panic!("{name} must be rejected"),
        Err(e) => e,
    };
    let e04 = err("Compatibility_04.gltf");
    assert!(matches!(e04, ImportError::UnsupportedVersion { ref version, .. } if version == "2.1"), "{e04}");
    assert!(e04.to_string().contains("Compatibility_04.gltf"));
    let e05 = err("Compatibility_05.gltf");
    assert!(
        matches!(e05, ImportError::UnsupportedExtension { ref extension, .. } if extension == "FAKE_materials_quantumRendering"),
        "{e05}"
    );
    assert!(e05.to_string().contains("Compatibility_05.gltf"));
}

#[test]
fn suzanne_triangle_count_and_bounds() {
    let scene = load("Suzanne/Suzanne.gltf");
    assert_eq!(scene.report.scene_triangles, 3936);
    let (lo, hi) = scene.report.bounds.expect("bounds");
    assert!(lo.cmplt(hi).all());
    assert!(hi.x - lo.x > 1.0 && hi.x - lo.x < 10.0, "{lo} {hi}");
    // The base colour (sRGB) and the metallic-roughness texture (linear).
    assert_eq!(scene.report.textures, 2);
}

#[test]
fn slice_loading_embedded_glb_and_external_refs() {
    let bytes = std::fs::read(asset("EmissiveStrengthTest/EmissiveStrengthTest.glb")).expect("read");
    let scene = load_gltf_slice(&bytes, None, "embedded.glb", &LoadOptions::default()).expect("GLB from memory");
    assert_eq!(scene.report.triangles, load("EmissiveStrengthTest/EmissiveStrengthTest.glb").report.triangles);
    // A .gltf with an external .bin cannot load from memory without a base directory...
    let bytes = std::fs::read(asset("Cameras/Cameras.gltf")).expect("read");
    let err = load_gltf_slice(&bytes, None, "cameras-in-memory.gltf", &LoadOptions::default()).err().expect("error");
    assert!(err.to_string().contains("cameras-in-memory.gltf"), "{err}");
    // ...and can with one.
    let dir = asset("Cameras");
    assert!(load_gltf_slice(&bytes, Some(&dir), "cameras", &LoadOptions::default()).is_ok());
}

#[test]
fn import_error_can_cross_threads() {
    fn assert_send_sync<T: Send + Sync + std::error::Error + 'static>() {}
    assert_send_sync::<ImportError>();
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let err = load_gltf(Path::new("/nonexistent/nothing-here.gltf"), &LoadOptions::default()).err().expect("error");
    assert!(matches!(err, ImportError::Io { .. }));
    assert!(err.to_string().contains("nothing-here.gltf"));
}
