//! glTF extensions on small files built here: `KHR_mesh_quantization` against closed-form decoding
//! and float twins, `EXT_meshopt_compression` against the same mesh stored plainly (encoded here with
//! meshopt's encoder), `EXT_texture_webp` with a WebP encoded here, sampler filters, and what happens to extensions
//! raylit does not implement, `KHR_animation_pointer` among them.

use std::sync::Arc;

use raylit::import::{load_animations, load_gltf_slice, AnimationError, ImportError, LoadOptions, LoadedScene};
use raylit::info::describe;
use raylit_systems::glam::{Vec2, Vec3, Vec4};
use raylit_systems::{Filter, Material, Mesh, MeshData};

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
        r#""extensionsUsed":["KHR_mesh_quantization","EXT_meshopt_compression","KHR_materials_specular"],
           "extensionsRequired":["KHR_mesh_quantization","EXT_meshopt_compression","KHR_materials_specular"],"#,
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

// ---------------------------------------------------------------------------------------------------
// A one-primitive GLB from attribute values, with any component type.

#[derive(Clone, Copy, Debug)]
enum Component {
    F32,
    I8,
    U8,
    I16,
    U16,
}

impl Component {
    fn code(self) -> u32 {
        match self {
            Component::I8 => 5120,
            Component::U8 => 5121,
            Component::I16 => 5122,
            Component::U16 => 5123,
            Component::F32 => 5126,
        }
    }

    fn size(self) -> usize {
        match self {
            Component::I8 | Component::U8 => 1,
            Component::I16 | Component::U16 => 2,
            Component::F32 => 4,
        }
    }

    /// Writes `v` (an exact value of the type) little-endian.
    fn write(self, v: f64, out: &mut Vec<u8>) {
        match self {
            Component::F32 => out.extend_from_slice(&(v as f32).to_le_bytes()),
            Component::I8 => out.extend_from_slice(&(v as i8).to_le_bytes()),
            Component::U8 => out.push(v as u8),
            Component::I16 => out.extend_from_slice(&(v as i16).to_le_bytes()),
            Component::U16 => out.extend_from_slice(&(v as u16).to_le_bytes()),
        }
    }

    /// The glTF spec's decoding of a normalized integer `c`.
    fn normalized(self, c: f64) -> f32 {
        let c = c as f32;
        match self {
            Component::F32 => c,
            Component::I8 => (c / 127.0).max(-1.0),
            Component::U8 => c / 255.0,
            Component::I16 => (c / 32767.0).max(-1.0),
            Component::U16 => c / 65535.0,
        }
    }
}

struct Attribute {
    name: &'static str,
    component: Component,
    normalized: bool,
    values: Vec<Vec<f64>>,
}

impl Attribute {
    fn new(name: &'static str, component: Component, normalized: bool, values: &[&[f64]]) -> Attribute {
        Attribute { name, component, normalized, values: values.iter().map(|v| v.to_vec()).collect() }
    }

    /// The float twin: the same attribute stored as F32, decoded by the spec's rule.
    fn float_twin(&self) -> Attribute {
        let decode = |c: f64| if self.normalized { self.component.normalized(c) as f64 } else { c };
        Attribute {
            name: self.name,
            component: Component::F32,
            normalized: false,
            values: self.values.iter().map(|v| v.iter().map(|&c| decode(c)).collect()).collect(),
        }
    }
}

/// A GLB with one node (`node_extra` adds properties to it) holding one non-indexed triangle-list
/// primitive with `attributes`; `root_extra` adds root properties (extension lists). Each attribute
/// has a view of its own, its elements padded to 4 bytes.
fn mesh_glb(attributes: &[Attribute], root_extra: &str, node_extra: &str) -> Vec<u8> {
    let mut bin = Vec::new();
    let (mut views, mut accessors, mut names) = (Vec::new(), Vec::new(), Vec::new());
    for (i, a) in attributes.iter().enumerate() {
        let width = a.values[0].len();
        let element = a.component.size() * width;
        let stride = element.next_multiple_of(4);
        let offset = bin.len();
        for v in &a.values {
            for &c in v {
                a.component.write(c, &mut bin);
            }
            bin.resize(bin.len() + stride - element, 0);
        }
        let stride_json = if stride != element { format!(r#","byteStride":{stride}"#) } else { String::new() };
        views.push(format!(r#"{{"buffer":0,"byteOffset":{offset},"byteLength":{}{stride_json}}}"#, bin.len() - offset));
        let min_max = if a.name == "POSITION" {
            let column = |k: usize| a.values.iter().map(move |v| v[k]);
            let min: Vec<String> = (0..width).map(|k| column(k).fold(f64::INFINITY, f64::min).to_string()).collect();
            let max: Vec<String> = (0..width).map(|k| column(k).fold(f64::NEG_INFINITY, f64::max).to_string()).collect();
            format!(r#","min":[{}],"max":[{}]"#, min.join(","), max.join(","))
        } else {
            String::new()
        };
        accessors.push(format!(
            r#"{{"bufferView":{i},"componentType":{},"normalized":{},"count":{},"type":"VEC{width}"{min_max}}}"#,
            a.component.code(),
            a.normalized,
            a.values.len()
        ));
        names.push(format!(r#""{}":{i}"#, a.name));
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},{root_extra}"scene":0,"scenes":[{{"nodes":[0]}}],
        "nodes":[{{"mesh":0{node_extra}}}],"meshes":[{{"name":"m","primitives":[{{"attributes":{{{}}}}}]}}],
        "buffers":[{{"byteLength":{}}}],"bufferViews":[{}],"accessors":[{}]}}"#,
        names.join(","),
        bin.len(),
        views.join(","),
        accessors.join(",")
    );
    glb(&json, &bin)
}

// ---------------------------------------------------------------------------------------------------
// KHR_mesh_quantization

/// The mesh of the only primitive of `scene`.
fn only_mesh(scene: &LoadedScene) -> Arc<MeshData> {
    let mut query = scene.world.query::<&Mesh>();
    let meshes: Vec<Arc<MeshData>> = query.iter().map(|m| m.0.clone()).collect();
    assert_eq!(meshes.len(), 1, "one primitive");
    meshes[0].clone()
}

const QUANTIZATION: &str = r#""extensionsUsed":["KHR_mesh_quantization"],"extensionsRequired":["KHR_mesh_quantization"],"#;

#[test]
fn quantized_positions_import_to_the_positions_of_their_float_twin() {
    let cases: [(Component, bool, [[f64; 3]; 3]); 7] = [
        (Component::I8, true, [[-128.0, 0.0, 0.0], [127.0, 0.0, 0.0], [0.0, 64.0, -64.0]]),
        (Component::U8, true, [[0.0, 0.0, 0.0], [255.0, 0.0, 0.0], [0.0, 128.0, 17.0]]),
        (Component::I16, true, [[-32768.0, 0.0, 0.0], [32767.0, 0.0, 0.0], [0.0, 1000.0, -1000.0]]),
        (Component::U16, true, [[0.0, 0.0, 0.0], [65535.0, 0.0, 0.0], [0.0, 300.0, 1.0]]),
        (Component::I8, false, [[-128.0, 0.0, 0.0], [127.0, 0.0, 0.0], [0.0, 5.0, -3.0]]),
        (Component::U8, false, [[0.0, 0.0, 0.0], [255.0, 0.0, 0.0], [0.0, 9.0, 1.0]]),
        (Component::U16, false, [[0.0, 0.0, 0.0], [65535.0, 0.0, 0.0], [0.0, 300.0, 1.0]]),
    ];
    for (component, normalized, codes) in cases {
        let name = format!("{component:?}-normalized-{normalized}.glb");
        let rows: Vec<&[f64]> = codes.iter().map(|c| &c[..]).collect();
        let quantized = Attribute::new("POSITION", component, normalized, &rows);
        let twin = quantized.float_twin();
        let got = only_mesh(&loads(&mesh_glb(&[quantized], QUANTIZATION, ""), &name));
        let want = only_mesh(&loads(&mesh_glb(&[twin], "", ""), "twin.glb"));
        assert_eq!(got.positions, want.positions, "{name}");
    }
    // The closed forms at the ends of the ranges: the most negative code clamps to −1.
    let rows: &[&[f64]] = &[&[-128.0, 0.0, 0.0], &[127.0, 0.0, 0.0], &[0.0, -127.0, 64.0]];
    let scene = loads(&mesh_glb(&[Attribute::new("POSITION", Component::I8, true, rows)], QUANTIZATION, ""), "i8.glb");
    let positions = &only_mesh(&scene).positions;
    assert_eq!(positions[0], Vec3::new(-1.0, 0.0, 0.0));
    assert_eq!(positions[1], Vec3::new(1.0, 0.0, 0.0));
    assert_eq!(positions[2], Vec3::new(0.0, -1.0, 64.0 / 127.0));
}

#[test]
fn integer_positions_with_a_dequantizing_node_scale_land_where_the_float_twin_does() {
    // What exporters write: unnormalized u16 codes, the node's scale and translation undoing the
    // quantization grid (1 mm steps from (−1, 0, 2)).
    let rows: &[&[f64]] = &[&[0.0, 0.0, 0.0], &[2000.0, 0.0, 0.0], &[0.0, 1500.0, 250.0]];
    let quantized = Attribute::new("POSITION", Component::U16, false, rows);
    let node = r#","scale":[0.001,0.001,0.001],"translation":[-1,0,2]"#;
    let got = loads(&mesh_glb(&[quantized], QUANTIZATION, node), "grid.glb").report.bounds.expect("bounds");
    let metres: &[&[f64]] = &[&[-1.0, 0.0, 2.0], &[1.0, 0.0, 2.0], &[-1.0, 1.5, 2.25]];
    let want = loads(&mesh_glb(&[Attribute::new("POSITION", Component::F32, false, metres)], "", ""), "twin.glb")
        .report
        .bounds
        .expect("bounds");
    assert!((got.0 - want.0).abs().max_element() < 1e-6 && (got.1 - want.1).abs().max_element() < 1e-6, "{got:?} {want:?}");
}

#[test]
fn quantized_normals_and_texture_coordinates_match_their_float_twins() {
    let position = || Attribute::new("POSITION", Component::F32, false, &[&[0.0, 0.0, 0.0], &[1.0, 0.0, 0.0], &[0.0, 1.0, 0.0]]);
    let normals = [
        Attribute::new("NORMAL", Component::I8, true, &[&[0.0, 0.0, 127.0], &[0.0, -128.0, 0.0], &[90.0, 0.0, 90.0]]),
        Attribute::new("NORMAL", Component::I16, true, &[&[0.0, 0.0, 32767.0], &[0.0, -32768.0, 0.0], &[900.0, 0.0, 900.0]]),
    ];
    let tex_coords = [
        Attribute::new("TEXCOORD_0", Component::U16, false, &[&[0.0, 0.0], &[2.0, 0.0], &[0.0, 3.0]]),
        Attribute::new("TEXCOORD_0", Component::I8, true, &[&[-128.0, 0.0], &[127.0, 0.0], &[0.0, 64.0]]),
        Attribute::new("TEXCOORD_0", Component::U8, false, &[&[0.0, 0.0], &[255.0, 0.0], &[0.0, 7.0]]),
        Attribute::new("TEXCOORD_0", Component::I16, true, &[&[-32768.0, 0.0], &[32767.0, 0.0], &[0.0, 3.0]]),
    ];
    for normal in normals {
        let twin = normal.float_twin();
        let got = only_mesh(&loads(&mesh_glb(&[position(), normal], QUANTIZATION, ""), "normals.glb"));
        let want = only_mesh(&loads(&mesh_glb(&[position(), twin], "", ""), "twin.glb"));
        assert_eq!(got.normals, want.normals);
        assert_eq!(got.normals[1], Vec3::new(0.0, -1.0, 0.0), "the most negative code decodes to −1");
    }
    for uv in tex_coords {
        let twin = uv.float_twin();
        let got = only_mesh(&loads(&mesh_glb(&[position(), uv], QUANTIZATION, ""), "uv.glb"));
        let want = only_mesh(&loads(&mesh_glb(&[position(), twin], "", ""), "twin.glb"));
        assert_eq!(got.uv0, want.uv0);
    }
    let uv = Attribute::new("TEXCOORD_0", Component::U16, false, &[&[0.0, 0.0], &[2.0, 0.0], &[0.0, 3.0]]);
    let got = only_mesh(&loads(&mesh_glb(&[position(), uv], QUANTIZATION, ""), "uv.glb"));
    assert_eq!(got.uv0, [Vec2::ZERO, Vec2::new(2.0, 0.0), Vec2::new(0.0, 3.0)], "unnormalized codes are kept as they are");
}

#[test]
fn quantized_storage_is_an_error_without_the_extension_and_normals_must_be_normalized() {
    let rows: &[&[f64]] = &[&[0.0, 0.0, 0.0], &[127.0, 0.0, 0.0], &[0.0, 127.0, 0.0]];
    let bytes = mesh_glb(&[Attribute::new("POSITION", Component::I8, true, rows)], "", "");
    let e = load(&bytes, "core.glb").err().expect("an integer position needs KHR_mesh_quantization");
    assert!(matches!(e, ImportError::InvalidAccessor { .. }), "{e}");
    assert!(e.to_string().contains("core.glb") && e.to_string().contains("POSITION"), "{e}");

    let position = Attribute::new("POSITION", Component::F32, false, rows);
    let normal = Attribute::new("NORMAL", Component::I8, false, &[&[0.0, 0.0, 1.0], &[0.0, 0.0, 1.0], &[0.0, 0.0, 1.0]]);
    let e = load(&mesh_glb(&[position, normal], QUANTIZATION, ""), "normal.glb").err().expect("unnormalized normals");
    assert!(e.to_string().contains("normal.glb") && e.to_string().contains("not normalized"), "{e}");
}

// ---------------------------------------------------------------------------------------------------
// EXT_texture_webp

fn only_material(scene: &LoadedScene) -> Material {
    let mut query = scene.world.query::<(&Mesh, &Material)>();
    let materials: Vec<Material> = query.iter().map(|(_, m)| m.clone()).collect();
    assert_eq!(materials.len(), 1, "one primitive");
    materials[0].clone()
}

fn encoded(rgba: [u8; 4], webp: bool) -> Vec<u8> {
    let pixels: Vec<u8> = rgba.repeat(4);
    let mut out = Vec::new();
    if webp {
        image::codecs::webp::WebPEncoder::new_lossless(&mut out)
            .encode(&pixels, 2, 2, image::ExtendedColorType::Rgba8)
            .expect("webp");
    } else {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(&pixels, 2, 2, image::ExtendedColorType::Rgba8)
            .expect("png");
    }
    out
}

/// A textured triangle whose images are `images` (bytes, MIME type) and whose texture is `texture`.
fn textured_glb(images: &[(Vec<u8>, &str)], texture: &str, root_extra: &str) -> Vec<u8> {
    let mut bin = Vec::new();
    for p in [[0.0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]].iter().flatten() {
        bin.extend_from_slice(&p.to_le_bytes());
    }
    for uv in [[0.0f32, 0.0], [1.0, 0.0], [0.0, 1.0]].iter().flatten() {
        bin.extend_from_slice(&uv.to_le_bytes());
    }
    let mut views = vec![r#"{"buffer":0,"byteOffset":0,"byteLength":36}"#.to_string(), r#"{"buffer":0,"byteOffset":36,"byteLength":24}"#.to_string()];
    let mut image_json = Vec::new();
    for (bytes, mime) in images {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        image_json.push(format!(r#"{{"bufferView":{},"mimeType":"{mime}"}}"#, views.len()));
        views.push(format!(r#"{{"buffer":0,"byteOffset":{},"byteLength":{}}}"#, bin.len(), bytes.len()));
        bin.extend_from_slice(bytes);
    }
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},{root_extra}"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"material":0}}]}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}},"metallicFactor":0}}}}],
        "textures":[{texture}],"images":[{}],
        "buffers":[{{"byteLength":{}}}],"bufferViews":[{}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                     {{"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}}]}}"#,
        image_json.join(","),
        bin.len().next_multiple_of(4),
        views.join(",")
    );
    glb(&json, &bin)
}

fn first_texel(scene: &LoadedScene) -> Vec4 {
    let material = only_material(scene);
    let binding = material.base_color_texture.as_ref().expect("a base colour texture");
    assert_eq!((binding.texture.width, binding.texture.height), (2, 2));
    binding.texture.texels[0]
}

#[test]
fn webp_textures_are_decoded_and_preferred_over_the_fallback() {
    let red_webp = encoded([255, 0, 0, 255], true);
    let green_png = encoded([0, 255, 0, 255], false);
    let used = r#""extensionsUsed":["EXT_texture_webp"],"#;
    let with_fallback = textured_glb(
        &[(green_png, "image/png"), (red_webp.clone(), "image/webp")],
        r#"{"source":0,"extensions":{"EXT_texture_webp":{"source":1}}}"#,
        used,
    );
    let scene = loads(&with_fallback, "fallback.glb");
    assert_eq!(first_texel(&scene), Vec4::new(1.0, 0.0, 0.0, 1.0), "the WebP image, not the PNG");
    assert!(scene.report.features.contains("EXT_texture_webp"));
    assert!(scene.report.unimplemented_extensions.is_empty());

    let required = r#""extensionsUsed":["EXT_texture_webp"],"extensionsRequired":["EXT_texture_webp"],"#;
    let webp_only = textured_glb(&[(red_webp.clone(), "image/webp")], r#"{"extensions":{"EXT_texture_webp":{"source":0}}}"#, required);
    assert_eq!(first_texel(&loads(&webp_only, "webp-only.glb")), Vec4::new(1.0, 0.0, 0.0, 1.0));

    let missing = textured_glb(&[(red_webp, "image/webp")], r#"{"extensions":{"EXT_texture_webp":{"source":3}}}"#, required);
    let e = load(&missing, "missing.glb").err().expect("image 3 does not exist");
    assert!(matches!(e, ImportError::InvalidTexture { texture: 0, .. }), "{e}");
    assert!(e.to_string().contains("missing.glb") && e.to_string().contains("image 3"), "{e}");
}

#[test]
fn sampler_filters_import_as_the_bindings_filters() {
    use Filter::{Bilinear, Nearest};
    let png = encoded([255, 255, 255, 255], false);
    // (magFilter, minFilter) → (mag, min, mip level filter); no filters named: trilinear.
    type Filters = (Filter, Filter, Option<Filter>);
    let cases: [(Option<u32>, Option<u32>, Filters); 8] = [
        (None, None, (Bilinear, Bilinear, Some(Bilinear))),
        (Some(9728), Some(9728), (Nearest, Nearest, None)),
        (Some(9729), Some(9729), (Bilinear, Bilinear, None)),
        (None, Some(9984), (Bilinear, Nearest, Some(Nearest))),
        (None, Some(9985), (Bilinear, Bilinear, Some(Nearest))),
        (None, Some(9986), (Bilinear, Nearest, Some(Bilinear))),
        (Some(9728), Some(9987), (Nearest, Bilinear, Some(Bilinear))),
        (Some(9728), None, (Nearest, Bilinear, Some(Bilinear))),
    ];
    for (mag, min, expected) in cases {
        let field = |name: &str, v: Option<u32>| v.map(|v| format!(r#""{name}":{v}"#));
        let fields: Vec<String> = [field("magFilter", mag), field("minFilter", min)].into_iter().flatten().collect();
        let samplers = format!(r#""samplers":[{{{}}}],"#, fields.join(","));
        let file = textured_glb(&[(png.clone(), "image/png")], r#"{"source":0,"sampler":0}"#, &samplers);
        let material = only_material(&loads(&file, "sampler.glb"));
        let b = material.base_color_texture.expect("a base colour texture");
        assert_eq!((b.mag_filter, b.min_filter, b.mip_filter), expected, "magFilter {mag:?}, minFilter {min:?}");
    }
}

// ---------------------------------------------------------------------------------------------------
// EXT_meshopt_compression

/// One buffer view's data: as stored plainly, and as meshopt encoded it.
struct Stream {
    plain: Vec<u8>,
    encoded: Vec<u8>,
    stride: usize,
    count: usize,
    mode: &'static str,
    filter: &'static str,
    /// The accessor of the view (without `bufferView`).
    accessor: String,
}

fn le_bytes<T: Copy, const N: usize>(items: &[T], to_bytes: impl Fn(T) -> [u8; N]) -> Vec<u8> {
    items.iter().flat_map(|&x| to_bytes(x)).collect()
}

/// A 3 × 3 grid of vertices (8 triangles) with unit normals stored as octahedral i8 (meshopt's
/// OCTAHEDRAL filter), as three streams: positions, normals, u16 indices.
fn grid_streams() -> Vec<Stream> {
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    for y in 0..3 {
        for x in 0..3 {
            positions.push([x as f32 * 0.5, y as f32 * 0.25, (x * y) as f32 * 0.125]);
            let n = Vec3::new(x as f32 - 1.0, y as f32 - 1.0, 2.0).normalize();
            normals.push([n.x, n.y, n.z, 0.0]);
        }
    }
    let mut indices = Vec::new();
    for y in 0..2u32 {
        for x in 0..2u32 {
            let a = 3 * y + x;
            indices.extend_from_slice(&[a, a + 1, a + 4, a, a + 4, a + 3]);
        }
    }
    let filtered: Vec<[i8; 4]> = meshopt::encode_filter_oct::<i8>(&normals, 8);
    let mut unfiltered = filtered.clone();
    meshopt::decode_filter_oct(&mut unfiltered);
    let indices16: Vec<u16> = indices.iter().map(|&i| i as u16).collect();
    vec![
        Stream {
            plain: le_bytes(&positions.concat(), f32::to_le_bytes),
            // Version 0 of the attribute codec: the one EXT_meshopt_compression allows.
            encoded: meshopt::encode_vertex_buffer_level(&positions, 2, Some(0)).expect("encode positions"),
            stride: 12,
            count: 9,
            mode: "ATTRIBUTES",
            filter: "NONE",
            accessor: r#""componentType":5126,"count":9,"type":"VEC3","min":[0,0,0],"max":[1,0.5,0.5]"#.to_string(),
        },
        Stream {
            plain: le_bytes(&unfiltered.concat(), i8::to_le_bytes),
            encoded: meshopt::encode_vertex_buffer_level(&filtered, 2, Some(0)).expect("encode normals"),
            stride: 4,
            count: 9,
            mode: "ATTRIBUTES",
            filter: "OCTAHEDRAL",
            accessor: r#""componentType":5120,"normalized":true,"count":9,"type":"VEC3""#.to_string(),
        },
        Stream {
            plain: le_bytes(&indices16, u16::to_le_bytes),
            encoded: meshopt::encode_index_buffer(&indices, 9).expect("encode indices"),
            stride: 2,
            count: 24,
            mode: "TRIANGLES",
            filter: "NONE",
            accessor: r#""componentType":5123,"count":24,"type":"SCALAR""#.to_string(),
        },
    ]
}

/// The grid as a GLB, plainly (`compressed` false) or with every view compressed; `fallback` tags
/// the placeholder buffer.
fn grid_glb(streams: &[Stream], compressed: bool, fallback: bool) -> Vec<u8> {
    let (mut plain, mut encoded) = (Vec::new(), Vec::new());
    let mut views = Vec::new();
    for s in streams {
        while !plain.len().is_multiple_of(4) {
            plain.push(0);
        }
        while !encoded.len().is_multiple_of(4) {
            encoded.push(0);
        }
        let stride = if s.mode == "ATTRIBUTES" { format!(r#","byteStride":{}"#, s.stride) } else { String::new() };
        let extension = format!(
            r#","extensions":{{"EXT_meshopt_compression":{{"buffer":0,"byteOffset":{},"byteLength":{},"byteStride":{},"count":{},"mode":"{}","filter":"{}"}}}}"#,
            encoded.len(),
            s.encoded.len(),
            s.stride,
            s.count,
            s.mode,
            s.filter
        );
        let (buffer, extension) = if compressed { (1, extension.as_str()) } else { (0, "") };
        views.push(format!(
            r#"{{"buffer":{buffer},"byteOffset":{},"byteLength":{}{stride}{extension}}}"#,
            plain.len(),
            s.plain.len()
        ));
        plain.extend_from_slice(&s.plain);
        encoded.extend_from_slice(&s.encoded);
    }
    let accessors: Vec<String> =
        streams.iter().enumerate().map(|(i, s)| format!(r#"{{"bufferView":{i},{}}}"#, s.accessor)).collect();
    let tag = if fallback { r#","extensions":{"EXT_meshopt_compression":{"fallback":true}}"# } else { "" };
    let (extensions, buffers, bin) = if compressed {
        (
            r#""extensionsUsed":["EXT_meshopt_compression","KHR_mesh_quantization"],"extensionsRequired":["EXT_meshopt_compression","KHR_mesh_quantization"],"#,
            format!(r#"[{{"byteLength":{}}},{{"byteLength":{}{tag}}}]"#, encoded.len(), plain.len()),
            encoded,
        )
    } else {
        (QUANTIZATION, format!(r#"[{{"byteLength":{}}}]"#, plain.len()), plain)
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},{extensions}"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"NORMAL":1}},"indices":2}}]}}],
        "buffers":{buffers},"bufferViews":[{}],"accessors":[{}]}}"#,
        views.join(","),
        accessors.join(",")
    );
    glb(&json, &bin)
}

/// Each triangle of a list rotated so that its smallest index comes first (its winding kept).
fn rotated_to_smallest(indices: &[u32]) -> Vec<[u32; 3]> {
    indices
        .chunks_exact(3)
        .map(|t| {
            let first = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
            [t[first], t[(first + 1) % 3], t[(first + 2) % 3]]
        })
        .collect()
}

#[test]
fn meshopt_compressed_views_import_like_the_plain_file() {
    let streams = grid_streams();
    // The bitstream versions EXT_meshopt_compression allows: attributes 0 (0xa0), triangles 1 (0xe1).
    let headers: Vec<u8> = streams.iter().map(|s| s.encoded[0]).collect();
    assert_eq!(headers, [0xa0, 0xa0, 0xe1]);
    let want = only_mesh(&loads(&grid_glb(&streams, false, false), "plain.glb"));
    assert_eq!(want.triangle_count(), 8);
    for fallback in [true, false] {
        let got = only_mesh(&loads(&grid_glb(&streams, true, fallback), "meshopt.glb"));
        assert_eq!(got.positions, want.positions, "fallback tag {fallback}");
        assert_eq!(got.normals, want.normals, "fallback tag {fallback}");
        // meshopt's index encoder may rotate a triangle's vertices (winding kept) for a better code.
        assert_eq!(rotated_to_smallest(&got.indices), rotated_to_smallest(&want.indices), "fallback tag {fallback}");
    }
    // The attribute codec is lossless: the positions are the grid's.
    assert_eq!(want.positions[8], Vec3::new(1.0, 0.5, 0.5));
}

#[test]
fn corrupt_meshopt_data_is_an_error_naming_the_file_and_view() {
    let mut streams = grid_streams();
    streams[0].encoded[0] = 0; // not a meshopt attribute header
    let e = load(&grid_glb(&streams, true, true), "corrupt.glb").err().expect("corrupt data");
    assert!(matches!(e, ImportError::Meshopt { view: 0, .. }), "{e}");
    assert!(e.to_string().contains("corrupt.glb") && e.to_string().contains("malformed"), "{e}");

    let mut streams = grid_streams();
    streams[2].count = 23; // 46 bytes, but the view holds 48
    let e = load(&grid_glb(&streams, true, true), "count.glb").err().expect("bad count");
    assert!(e.to_string().contains("count.glb") && e.to_string().contains("bufferView 2"), "{e}");
}

#[test]
fn the_support_page_lists_every_implemented_extension() {
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/gltf-support.md")).expect("docs page");
    for (name, _) in raylit::import::IMPLEMENTED_EXTENSIONS {
        assert!(page.contains(&format!("| `{name}` |")), "docs/gltf-support.md does not list {name}");
    }
}
