//! Pre-validation: the rules of the glTF spec that the gltf crate assumes hold, checked on the parsed
//! JSON before the crate's own validation and its accessors see the document.
//!
//! The crate follows an index into another array with `unwrap` (`document.accessors().nth(i).unwrap()`)
//! and trusts a few other rules the same way; where a file breaks one of them it panics, and its own
//! validation does not check them all first (it even indexes `accessors[POSITION]` itself while
//! validating). What is checked here, each fault reported as [`ImportError::InvalidElement`] with the
//! element's JSON path (`meshes[2].primitives[0].attributes.NORMAL`):
//!
//! - every index into another top-level array: scene, scene and child nodes, node camera / mesh /
//!   skin / light, primitive attributes / indices / material / morph targets, accessor and sparse
//!   buffer views, view buffers, image buffer views, texture source and sampler, material textures
//!   (core and `KHR_materials_specular`), skin joints / skeleton / inverseBindMatrices, animation
//!   sampler input and output, channel sampler and target node;
//! - a camera's `type` names the projection object it has;
//! - an image has a `uri` or a `bufferView`, and a `mimeType` with the latter;
//! - an animation channel's target path is one the crate knows.
//!
//! The crate's validation still runs afterwards (it reports what it does check with its own paths),
//! and the import still runs under `catch_unwind` as the last resort.

use gltf::json::camera::Type as CameraType;
use gltf::json::texture::Info;
use gltf::json::validation::Checked;
use gltf::json::{Index, Root};

use super::ImportError;

/// Fails with [`ImportError::InvalidElement`] on the first element of `root` that breaks one of the
/// rules in the module docs; `file` names the file in the message.
pub(crate) fn check(root: &Root, file: &str) -> Result<(), ImportError> {
    let c = Checker { root, file };
    c.buffers_and_accessors()?;
    c.images_and_textures()?;
    c.materials()?;
    c.meshes()?;
    c.cameras()?;
    c.skins()?;
    c.nodes_and_scenes()?;
    c.animations()
}

/// The names of what an index points at, for messages.
#[derive(Clone, Copy)]
struct Kind {
    one: &'static str,
    many: &'static str,
}

const ACCESSOR: Kind = Kind { one: "accessor", many: "accessors" };
const BUFFER: Kind = Kind { one: "buffer", many: "buffers" };
const BUFFER_VIEW: Kind = Kind { one: "bufferView", many: "bufferViews" };
const CAMERA: Kind = Kind { one: "camera", many: "cameras" };
const IMAGE: Kind = Kind { one: "image", many: "images" };
const LIGHT: Kind = Kind { one: "KHR_lights_punctual light", many: "KHR_lights_punctual lights" };
const MATERIAL: Kind = Kind { one: "material", many: "materials" };
const MESH: Kind = Kind { one: "mesh", many: "meshes" };
const NODE: Kind = Kind { one: "node", many: "nodes" };
const SAMPLER: Kind = Kind { one: "sampler", many: "samplers" };
const SCENE: Kind = Kind { one: "scene", many: "scenes" };
const SKIN: Kind = Kind { one: "skin", many: "skins" };
const TEXTURE: Kind = Kind { one: "texture", many: "textures" };

/// "5 accessors", "1 accessor", "no accessors".
fn count(n: usize, kind: Kind) -> String {
    match n {
        0 => format!("no {}", kind.many),
        1 => format!("1 {}", kind.one),
        n => format!("{n} {}", kind.many),
    }
}

struct Checker<'a> {
    root: &'a Root,
    file: &'a str,
}

impl Checker<'_> {
    fn invalid(&self, element: String, problem: String) -> ImportError {
        ImportError::InvalidElement { file: self.file.to_string(), element, problem }
    }

    /// `index`, found at `element`, names one of the file's `len` `kind`s.
    fn index<T>(&self, element: impl FnOnce() -> String, index: Index<T>, len: usize, kind: Kind) -> Result<(), ImportError> {
        self.index_in(element, index, len, kind, "the file")
    }

    /// As [`Self::index`], for an array that belongs to `owner` ("the animation") rather than the file.
    fn index_in<T>(
        &self,
        element: impl FnOnce() -> String,
        index: Index<T>,
        len: usize,
        kind: Kind,
        owner: &str,
    ) -> Result<(), ImportError> {
        let i = index.value();
        if i < len {
            return Ok(());
        }
        Err(self.invalid(element(), format!("{} {i} does not exist ({owner} has {})", kind.one, count(len, kind))))
    }

    fn texture_info(&self, element: impl FnOnce() -> String, info: Option<&Info>) -> Result<(), ImportError> {
        match info {
            Some(info) => self.index(|| format!("{}.index", element()), info.index, self.root.textures.len(), TEXTURE),
            None => Ok(()),
        }
    }

    fn buffers_and_accessors(&self) -> Result<(), ImportError> {
        let root = self.root;
        for (v, view) in root.buffer_views.iter().enumerate() {
            self.index(|| format!("bufferViews[{v}].buffer"), view.buffer, root.buffers.len(), BUFFER)?;
        }
        let views = root.buffer_views.len();
        for (a, accessor) in root.accessors.iter().enumerate() {
            if let Some(view) = accessor.buffer_view {
                self.index(|| format!("accessors[{a}].bufferView"), view, views, BUFFER_VIEW)?;
            }
            if let Some(sparse) = &accessor.sparse {
                self.index(|| format!("accessors[{a}].sparse.indices.bufferView"), sparse.indices.buffer_view, views, BUFFER_VIEW)?;
                self.index(|| format!("accessors[{a}].sparse.values.bufferView"), sparse.values.buffer_view, views, BUFFER_VIEW)?;
            }
        }
        Ok(())
    }

    fn images_and_textures(&self) -> Result<(), ImportError> {
        let root = self.root;
        for (i, image) in root.images.iter().enumerate() {
            match (&image.uri, image.buffer_view) {
                (_, Some(view)) => {
                    self.index(|| format!("images[{i}].bufferView"), view, root.buffer_views.len(), BUFFER_VIEW)?;
                    if image.mime_type.is_none() {
                        return Err(self.invalid(format!("images[{i}]"), "a bufferView image without a mimeType (the glTF spec requires one)".into()));
                    }
                }
                (Some(_), None) => {}
                (None, None) => {
                    return Err(self.invalid(format!("images[{i}]"), "neither a uri nor a bufferView: the image has no data".into()));
                }
            }
        }
        for (t, texture) in root.textures.iter().enumerate() {
            // `allow_empty_texture`: a texture without `source` holds u32::MAX; the importer reports it.
            if texture.source.value() != u32::MAX as usize {
                self.index(|| format!("textures[{t}].source"), texture.source, root.images.len(), IMAGE)?;
            }
            if let Some(sampler) = texture.sampler {
                self.index(|| format!("textures[{t}].sampler"), sampler, root.samplers.len(), SAMPLER)?;
            }
        }
        Ok(())
    }

    fn materials(&self) -> Result<(), ImportError> {
        let textures = self.root.textures.len();
        for (m, material) in self.root.materials.iter().enumerate() {
            let at = |what: &str| format!("materials[{m}].{what}");
            let pbr = &material.pbr_metallic_roughness;
            self.texture_info(|| at("pbrMetallicRoughness.baseColorTexture"), pbr.base_color_texture.as_ref())?;
            self.texture_info(|| at("pbrMetallicRoughness.metallicRoughnessTexture"), pbr.metallic_roughness_texture.as_ref())?;
            self.texture_info(|| at("emissiveTexture"), material.emissive_texture.as_ref())?;
            if let Some(normal) = &material.normal_texture {
                self.index(|| at("normalTexture.index"), normal.index, textures, TEXTURE)?;
            }
            if let Some(occlusion) = &material.occlusion_texture {
                self.index(|| at("occlusionTexture.index"), occlusion.index, textures, TEXTURE)?;
            }
            if let Some(specular) = material.extensions.as_ref().and_then(|e| e.specular.as_ref()) {
                let ext = |what: &str| at(&format!("extensions.KHR_materials_specular.{what}"));
                self.texture_info(|| ext("specularTexture"), specular.specular_texture.as_ref())?;
                self.texture_info(|| ext("specularColorTexture"), specular.specular_color_texture.as_ref())?;
            }
        }
        Ok(())
    }

    fn meshes(&self) -> Result<(), ImportError> {
        let root = self.root;
        let accessors = root.accessors.len();
        for (m, mesh) in root.meshes.iter().enumerate() {
            for (p, primitive) in mesh.primitives.iter().enumerate() {
                let at = |what: &str| format!("meshes[{m}].primitives[{p}].{what}");
                for (semantic, &accessor) in &primitive.attributes {
                    self.index(|| at(&format!("attributes.{}", semantic.to_string())), accessor, accessors, ACCESSOR)?;
                }
                if let Some(indices) = primitive.indices {
                    self.index(|| at("indices"), indices, accessors, ACCESSOR)?;
                }
                if let Some(material) = primitive.material {
                    self.index(|| at("material"), material, root.materials.len(), MATERIAL)?;
                }
                for (t, target) in primitive.targets.iter().flatten().enumerate() {
                    for (name, accessor) in [("POSITION", target.positions), ("NORMAL", target.normals), ("TANGENT", target.tangents)] {
                        if let Some(accessor) = accessor {
                            self.index(|| at(&format!("targets[{t}].{name}")), accessor, accessors, ACCESSOR)?;
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// The crate reads the projection object that `type` names with `unwrap`.
    fn cameras(&self) -> Result<(), ImportError> {
        for (c, camera) in self.root.cameras.iter().enumerate() {
            let (name, present) = match &camera.type_ {
                Checked::Valid(CameraType::Perspective) => ("perspective", camera.perspective.is_some()),
                Checked::Valid(CameraType::Orthographic) => ("orthographic", camera.orthographic.is_some()),
                // An unknown type is reported by the crate's validation.
                Checked::Invalid => continue,
            };
            if !present {
                return Err(self.invalid(format!("cameras[{c}]"), format!("type is \"{name}\" but the camera has no \"{name}\" object")));
            }
        }
        Ok(())
    }

    fn skins(&self) -> Result<(), ImportError> {
        let root = self.root;
        for (s, skin) in root.skins.iter().enumerate() {
            for (j, &joint) in skin.joints.iter().enumerate() {
                self.index(|| format!("skins[{s}].joints[{j}]"), joint, root.nodes.len(), NODE)?;
            }
            if let Some(skeleton) = skin.skeleton {
                self.index(|| format!("skins[{s}].skeleton"), skeleton, root.nodes.len(), NODE)?;
            }
            if let Some(matrices) = skin.inverse_bind_matrices {
                self.index(|| format!("skins[{s}].inverseBindMatrices"), matrices, root.accessors.len(), ACCESSOR)?;
            }
        }
        Ok(())
    }

    fn nodes_and_scenes(&self) -> Result<(), ImportError> {
        let root = self.root;
        let nodes = root.nodes.len();
        let lights = root.extensions.as_ref().and_then(|e| e.khr_lights_punctual.as_ref()).map_or(0, |l| l.lights.len());
        for (n, node) in root.nodes.iter().enumerate() {
            let at = |what: &str| format!("nodes[{n}].{what}");
            for (c, &child) in node.children.iter().flatten().enumerate() {
                self.index(|| at(&format!("children[{c}]")), child, nodes, NODE)?;
            }
            if let Some(camera) = node.camera {
                self.index(|| at("camera"), camera, root.cameras.len(), CAMERA)?;
            }
            if let Some(mesh) = node.mesh {
                self.index(|| at("mesh"), mesh, root.meshes.len(), MESH)?;
            }
            if let Some(skin) = node.skin {
                self.index(|| at("skin"), skin, root.skins.len(), SKIN)?;
            }
            if let Some(light) = node.extensions.as_ref().and_then(|e| e.khr_lights_punctual.as_ref()) {
                self.index(|| at("extensions.KHR_lights_punctual.light"), light.light, lights, LIGHT)?;
            }
        }
        for (s, scene) in root.scenes.iter().enumerate() {
            for (i, &node) in scene.nodes.iter().enumerate() {
                self.index(|| format!("scenes[{s}].nodes[{i}]"), node, nodes, NODE)?;
            }
        }
        if let Some(scene) = root.scene {
            self.index(|| "scene".to_string(), scene, root.scenes.len(), SCENE)?;
        }
        Ok(())
    }

    /// The crate's validation checks neither channel targets nor their paths.
    fn animations(&self) -> Result<(), ImportError> {
        let root = self.root;
        for (a, animation) in root.animations.iter().enumerate() {
            for (s, sampler) in animation.samplers.iter().enumerate() {
                let at = |what: &str| format!("animations[{a}].samplers[{s}].{what}");
                self.index(|| at("input"), sampler.input, root.accessors.len(), ACCESSOR)?;
                self.index(|| at("output"), sampler.output, root.accessors.len(), ACCESSOR)?;
            }
            for (c, channel) in animation.channels.iter().enumerate() {
                let at = |what: &str| format!("animations[{a}].channels[{c}].{what}");
                self.index_in(|| at("sampler"), channel.sampler, animation.samplers.len(), SAMPLER, "the animation")?;
                self.index(|| at("target.node"), channel.target.node, root.nodes.len(), NODE)?;
                if matches!(channel.target.path, Checked::Invalid) {
                    return Err(self.invalid(
                        at("target.path"),
                        "not a glTF animation path (translation, rotation, scale or weights)".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_read_as_english() {
        assert_eq!(count(0, ACCESSOR), "no accessors");
        assert_eq!(count(1, MESH), "1 mesh");
        assert_eq!(count(5, MESH), "5 meshes");
    }

    #[test]
    fn a_file_without_faults_passes() {
        let json = br#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":4}],
            "bufferViews":[{"buffer":0,"byteLength":4}],"images":[{"bufferView":0,"mimeType":"image/png"}],
            "textures":[{"source":0},{}],"materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":1}}}],
            "cameras":[{"type":"orthographic","orthographic":{"xmag":1,"ymag":1,"znear":0,"zfar":1}}],
            "nodes":[{"camera":0,"children":[1]},{}],"scenes":[{"nodes":[0]}],"scene":0}"#;
        let root: Root = gltf::json::deserialize::from_slice(json).expect("parses");
        check(&root, "ok.gltf").expect("no faults");
    }
}
