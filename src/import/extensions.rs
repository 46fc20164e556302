//! The glTF extensions raylit implements ([`IMPLEMENTED_EXTENSIONS`], the one list), what happens to
//! the others, and the readers for extension data that the importer and the material mapping use.
//!
//! - An extension in `extensionsUsed` that is not in the list is reported
//!   ([`ImportReport::unimplemented_extensions`](super::ImportReport::unimplemented_extensions)):
//!   `raylit info` lists it and `render` and `bake` warn once.
//! - An extension in `extensionsRequired` that is not in the list fails the import
//!   ([`ImportError::UnsupportedExtension`]): the file says it cannot be shown correctly without it.
//! - `KHR_animation_pointer` channels are taken out of the document before the gltf crate reads it and
//!   counted; [`super::load_animations`] fails when there are any (see [`ANIMATION_POINTER`]).

use serde::Deserialize;

use super::{ImportError, Importer};

/// The glTF extensions raylit implements, each with what raylit does with it. Every other extension a
/// file uses is reported as not implemented; `docs/gltf-support.md` describes the same list.
pub const IMPLEMENTED_EXTENSIONS: &[(&str, &str)] = &[
    ("KHR_lights_punctual", "point, spot and directional lights"),
    ("KHR_materials_emissive_strength", "scales the emissive colour"),
    ("KHR_texture_transform", "offset, rotation, scale and UV set of colour textures"),
    ("KHR_mesh_quantization", "integer positions, normals and texture coordinates, decoded to f32"),
    ("EXT_meshopt_compression", "compressed buffer views, decoded when the file is loaded"),
    ("EXT_texture_webp", "WebP texture images, preferred over the fallback image"),
    // materials: read by `is_unlit` below; shown without lights (`Material::unlit`).
    ("KHR_materials_unlit", "unlit materials"),
    // materials: read by `specular` below; scales the dielectric F0 (`material::dielectric_f0`).
    ("KHR_materials_specular", "specular strength and colour"),
    // materials: read by `ior` below; sets the dielectric F0 (`material::dielectric_f0`).
    ("KHR_materials_ior", "index of refraction of dielectrics"),
];

/// Animates arbitrary properties (material factors, light colours, camera fields, …) through JSON
/// pointers. raylit animates node transforms and morph weights only, so it cannot follow these
/// channels, and the gltf crate cannot read them either (a pointer channel has no `target.node`).
///
/// A scene that uses it imports without those channels, so that `raylit info` can describe it and
/// `bake` (which bakes the rest pose and ignores every animation) can run with a warning. Rendering
/// fails, still images included: a still is the first frame of the chosen animation, and at t = 0 a
/// pointer channel may already have set a material or light to something other than its value in the
/// file, so the image would be wrong without a sign of it.
pub const ANIMATION_POINTER: &str = "KHR_animation_pointer";

/// Whether raylit implements the glTF extension `name`.
pub fn is_implemented(name: &str) -> bool {
    IMPLEMENTED_EXTENSIONS.iter().any(|(implemented, _)| *implemented == name)
}

/// The parts of a glTF file's JSON that decide whether and how the gltf crate may read it: the
/// required extensions and the animation channels' target paths. Everything else is skipped.
#[derive(Debug, Default, Deserialize)]
#[serde(rename_all = "camelCase")]
pub(crate) struct Outline {
    #[serde(default)]
    extensions_required: Vec<String>,
    #[serde(default)]
    animations: Vec<OutlineAnimation>,
}

#[derive(Debug, Default, Deserialize)]
struct OutlineAnimation {
    #[serde(default)]
    channels: Vec<OutlineChannel>,
}

#[derive(Debug, Default, Deserialize)]
struct OutlineChannel {
    #[serde(default)]
    target: OutlineTarget,
}

#[derive(Debug, Default, Deserialize)]
struct OutlineTarget {
    #[serde(default)]
    path: Option<serde_json::Value>,
}

impl Outline {
    /// Reads the outline of the glTF JSON `json`; `None` when it is not readable, in which case the
    /// gltf crate's own parse reports the problem.
    pub(crate) fn read(json: &[u8]) -> Option<Outline> {
        serde_json::from_slice(json).ok()
    }

    /// Fails on the first extension in `extensionsRequired` that raylit does not implement.
    pub(crate) fn check_required(&self, file: &str) -> Result<(), ImportError> {
        match self.extensions_required.iter().find(|name| !is_implemented(name)) {
            Some(extension) => {
                Err(ImportError::UnsupportedExtension { file: file.to_string(), extension: extension.clone() })
            }
            None => Ok(()),
        }
    }

    /// Animation channels whose target is a `KHR_animation_pointer` pointer.
    pub(crate) fn pointer_channels(&self) -> usize {
        self.animations.iter().flat_map(|a| &a.channels).filter(|c| is_pointer_target(c.target.path.as_ref())).count()
    }
}

fn is_pointer_target(path: Option<&serde_json::Value>) -> bool {
    path.and_then(serde_json::Value::as_str) == Some("pointer")
}

/// Removes the `KHR_animation_pointer` channels from the glTF JSON `root` (see [`ANIMATION_POINTER`]).
pub(crate) fn remove_pointer_channels(root: &mut serde_json::Value) {
    let Some(animations) = root.get_mut("animations").and_then(serde_json::Value::as_array_mut) else { return };
    for animation in animations {
        if let Some(channels) = animation.get_mut("channels").and_then(serde_json::Value::as_array_mut) {
            channels.retain(|channel| !is_pointer_target(channel.get("target").and_then(|t| t.get("path"))));
        }
    }
}

/// The extensions of `used` that raylit does not implement, in file order, each once.
pub(crate) fn unimplemented(used: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for name in used {
        if !is_implemented(name) && !out.contains(name) {
            out.push(name.clone());
        }
    }
    out
}

/// Whether `material` is `KHR_materials_unlit`: shaded by its base colour alone, without lights.
pub(crate) fn is_unlit(material: &gltf::Material<'_>) -> bool {
    material.unlit()
}

/// `KHR_materials_specular` of a material: `specularFactor` (the strength of the specular
/// reflection, 0..1, default 1) and `specularColorFactor` (its linear RGB tint at normal incidence,
/// default white). `None`: the material does not use the extension. Values are as the file gives them.
pub(crate) fn specular(material: &gltf::Material<'_>) -> Option<(f32, [f32; 3])> {
    material.specular().map(|s| (s.specular_factor(), s.specular_color_factor()))
}

/// `KHR_materials_ior`: the material's index of refraction (default 1.5; 0 or at least 1 by the
/// spec). `None`: the material does not use the extension. The value is as the file gives it.
pub(crate) fn ior(material: &gltf::Material<'_>) -> Option<f32> {
    material.ior()
}

impl<'a> Importer<'a> {
    /// Features for the material extensions of the file's materials, read with the functions above.
    pub(crate) fn material_extension_features(&mut self, document: &gltf::Document) {
        for material in document.materials() {
            if is_unlit(&material) {
                self.feature("KHR_materials_unlit");
            }
            if specular(&material).is_some() {
                self.feature("KHR_materials_specular");
            }
            if ior(&material).is_some() {
                self.feature("KHR_materials_ior");
            }
        }
    }

    /// The image a texture samples: its `EXT_texture_webp` source where it has one (raylit decodes
    /// WebP), else its core `source`.
    pub(crate) fn texture_image(&mut self, texture: &gltf::Texture<'_>) -> Result<gltf::Image<'a>, ImportError> {
        let (document, file) = (self.document, self.file);
        let invalid = |problem: String| ImportError::InvalidTexture {
            file: file.to_string(),
            texture: texture.index(),
            problem,
        };
        let index = match texture.extension_value("EXT_texture_webp") {
            Some(webp) => {
                let source = webp.get("source").and_then(serde_json::Value::as_u64);
                let source = source.ok_or_else(|| invalid("EXT_texture_webp has no image index in `source`".into()))?;
                usize::try_from(source).unwrap_or(usize::MAX)
            }
            None => texture.source().ok_or_else(|| invalid("no `source` image".into()))?.index(),
        };
        let image = document.images().nth(index).ok_or_else(|| {
            invalid(format!("source image {index} does not exist (the file has {} images)", document.images().len()))
        })?;
        if texture.extension_value("EXT_texture_webp").is_some() {
            self.feature("EXT_texture_webp");
        }
        Ok(image)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_list_has_each_extension_once() {
        for (i, (name, note)) in IMPLEMENTED_EXTENSIONS.iter().enumerate() {
            assert!(!note.is_empty(), "{name} has no note");
            assert!(IMPLEMENTED_EXTENSIONS[i + 1..].iter().all(|(other, _)| other != name), "{name} twice");
        }
        assert!(!is_implemented(ANIMATION_POINTER));
    }

    #[test]
    fn unimplemented_keeps_file_order_without_repeats() {
        let used = ["EXT_b", "KHR_lights_punctual", "EXT_a", "EXT_b"].map(String::from);
        assert_eq!(unimplemented(&used), ["EXT_b", "EXT_a"]);
    }

    #[test]
    fn material_extension_values_are_read_as_the_file_gives_them() {
        let json = br#"{"asset":{"version":"2.0"},"materials":[
            {"extensions":{"KHR_materials_unlit":{}}},
            {"extensions":{"KHR_materials_specular":{"specularFactor":0.5,"specularColorFactor":[1,0.5,0.25]},
                           "KHR_materials_ior":{"ior":1.33}}},
            {"extensions":{"KHR_materials_specular":{}}},
            {}]}"#;
        let gltf = gltf::Gltf::from_slice(json).expect("valid");
        let m: Vec<gltf::Material> = gltf.materials().collect();
        assert!(is_unlit(&m[0]) && !is_unlit(&m[1]));
        assert_eq!(specular(&m[1]), Some((0.5, [1.0, 0.5, 0.25])));
        assert_eq!(ior(&m[1]), Some(1.33));
        assert_eq!(specular(&m[2]), Some((1.0, [1.0, 1.0, 1.0])), "the extension's defaults");
        assert_eq!((specular(&m[3]), ior(&m[3])), (None, None));
    }

    #[test]
    fn the_outline_finds_required_extensions_and_pointer_channels() {
        let json = br#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_materials_specular","EXT_x"],
            "animations":[{"channels":[{"sampler":0,"target":{"path":"pointer"}},
                                        {"sampler":0,"target":{"node":0,"path":"rotation"}}]}]}"#;
        let outline = Outline::read(json).expect("outline");
        assert_eq!(outline.pointer_channels(), 1);
        match outline.check_required("f.gltf") {
            Err(ImportError::UnsupportedExtension { extension, .. }) => assert_eq!(extension, "EXT_x"),
            other => panic!("expected UnsupportedExtension, got {other:?}"),
        }
        let mut root: serde_json::Value = serde_json::from_slice(json).expect("json");
        remove_pointer_channels(&mut root);
        assert_eq!(root["animations"][0]["channels"].as_array().map(Vec::len), Some(1));
        assert_eq!(root["animations"][0]["channels"][0]["target"]["path"], "rotation");
    }
}
