//! glTF metallic-roughness materials → Phong [`Material`]s, and their textures (decoded to linear RGBA).

use std::sync::Arc;

use gltf::texture::{MagFilter, WrappingMode};
use raylit_systems::glam::{Vec3, Vec4};
use raylit_systems::{Filter, Material, Texture, TextureBinding, Wrap};

use super::accessors::buffer_bytes;
use super::{ImportError, Importer};
use crate::output::srgb;

/// Largest Phong exponent produced (a mirror-like glTF roughness of 0 would otherwise give ~2·10⁶).
pub const MAX_SHININESS: f32 = 1e4;

/// Maps glTF metallic-roughness onto raylit's Phong [`Material`]. This is the one place the mapping
/// is defined; with `base` = baseColorFactor.rgb, `m` = metallicFactor, `r` = roughnessFactor (both
/// clamped to [0, 1]):
///
/// - `diffuse = base · (1 − m)` — the renderer multiplies it by the base-colour texture and vertex
///   colour `t`, so `r_d = base · t · (1 − m)`.
/// - `ambient = diffuse` — ambient light is reflected like diffuse light.
/// - `specular = 0.04 · (1 − m)` (grey) and `specular_tinted = base · m`, so that
///   `r_s = specular + specular_tinted · t = mix(0.04, base · t, m)`: the Fresnel reflectance at normal
///   incidence of a dielectric (4 %) blended towards the base colour for metals.
/// - `shininess = 2 / α² − 2` with `α = r²` (the Blinn-Phong exponent whose lobe matches a
///   Beckmann/GGX lobe of roughness α), with `α ≥ 1e-3` so it stays finite, capped at
///   [`MAX_SHININESS`] and ≥ 0 (r = 1 gives 0).
/// - `emissive = emissiveFactor × KHR_materials_emissive_strength` (1 when absent).
///
/// Textures (`base_color_texture`, `emissive_texture`) are attached by the caller; the metallic-roughness
/// texture, normal and occlusion maps are not used.
pub fn phong_from_metallic_roughness(base: Vec3, metallic: f32, roughness: f32, emissive: Vec3) -> Material {
    let metallic = if metallic.is_finite() { metallic.clamp(0.0, 1.0) } else { 1.0 };
    let roughness = if roughness.is_finite() { roughness.clamp(0.0, 1.0) } else { 1.0 };
    let diffuse = base * (1.0 - metallic);
    let alpha = (roughness * roughness).max(1e-3);
    let shininess = (2.0 / (alpha * alpha) - 2.0).clamp(0.0, MAX_SHININESS);
    Material {
        diffuse,
        specular: Vec3::splat(0.04 * (1.0 - metallic)),
        specular_tinted: base * metallic,
        shininess,
        ambient: diffuse,
        emissive,
        base_color_texture: None,
        emissive_texture: None,
        use_vertex_colors: true,
    }
}

/// The `KHR_texture_transform` matrix `T · R · S` as the rows of a 2×3 affine map, with
/// `T = [[1, 0, ox], [0, 1, oy]]`, `R = [[cos θ, sin θ], [−sin θ, cos θ]]` (the spec's matrix: a
/// positive θ turns the UVs counter-clockwise as seen in UV space, where v points down), and
/// `S = diag(sx, sy)`.
pub fn texture_transform_matrix(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> [[f32; 3]; 2] {
    let (sin, cos) = rotation.sin_cos();
    [[cos * scale[0], sin * scale[1], offset[0]], [-sin * scale[0], cos * scale[1], offset[1]]]
}

impl Importer<'_> {
    /// The Phong material for a glTF material (`None`: the glTF default material), cached by index.
    ///
    /// The default material is [`Material::default()`]: white diffuse, 4 % grey specular, shininess 0 —
    /// [`phong_from_metallic_roughness`] with base 1, roughness 1 and metallic 0. (glTF's default
    /// metallicFactor is 1, which would make an untextured file with no material render with black
    /// diffuse; raylit keeps it visible instead.)
    pub(crate) fn material(&mut self, material: Option<gltf::Material<'_>>) -> Result<Material, ImportError> {
        let index = material.as_ref().and_then(|m| m.index());
        if let Some(cached) = self.material_cache.get(&index) {
            return Ok(cached.clone());
        }
        let imported = match material.filter(|m| m.index().is_some()) {
            None => Material::default(),
            Some(material) => self.import_material(&material)?,
        };
        self.report.materials += 1;
        self.material_cache.insert(index, imported.clone());
        Ok(imported)
    }

    fn import_material(&mut self, material: &gltf::Material<'_>) -> Result<Material, ImportError> {
        let pbr = material.pbr_metallic_roughness();
        let [r, g, b, _alpha] = pbr.base_color_factor();
        let strength = material.emissive_strength().unwrap_or(1.0);
        if material.emissive_strength().is_some() {
            self.feature("KHR_materials_emissive_strength");
        }
        let emissive = Vec3::from(material.emissive_factor()) * strength;
        let mut phong =
            phong_from_metallic_roughness(Vec3::new(r, g, b), pbr.metallic_factor(), pbr.roughness_factor(), emissive);
        if let Some(info) = pbr.base_color_texture() {
            phong.base_color_texture = Some(self.texture_binding(&info)?);
        }
        if let Some(info) = material.emissive_texture() {
            phong.emissive_texture = Some(self.texture_binding(&info)?);
        }
        Ok(phong)
    }

    /// A colour texture as a material uses it: decoded image (sRGB → linear, shared by image index),
    /// sampler modes, UV set and `KHR_texture_transform`.
    fn texture_binding(&mut self, info: &gltf::texture::Info<'_>) -> Result<TextureBinding, ImportError> {
        let texture = info.texture();
        let image = self.texture_image(&texture)?;
        let mut binding = TextureBinding::new(self.srgb_texture(&image)?);
        binding.uv_set = info.tex_coord();
        let sampler = texture.sampler();
        binding.wrap_s = wrap(sampler.wrap_s());
        binding.wrap_t = wrap(sampler.wrap_t());
        binding.filter = match sampler.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Bilinear,
        };
        if let Some(transform) = info.texture_transform() {
            self.feature("KHR_texture_transform");
            binding.uv_transform =
                texture_transform_matrix(transform.offset(), transform.rotation(), transform.scale());
            if let Some(set) = transform.tex_coord() {
                binding.uv_set = set;
            }
        }
        if binding.uv_set > 1 {
            self.warn(format!(
                "texture {} uses TEXCOORD_{}; raylit reads sets 0 and 1",
                texture.index(),
                binding.uv_set
            ));
        }
        Ok(binding)
    }

    /// Decodes image `image` as an sRGB colour texture, once per image.
    fn srgb_texture(&mut self, image: &gltf::Image<'_>) -> Result<Arc<Texture>, ImportError> {
        let index = image.index();
        if let Some(cached) = self.texture_cache.get(&index) {
            return Ok(cached.clone());
        }
        let image_error = |source: Box<dyn std::error::Error + Send + Sync>| ImportError::Image {
            file: self.file.to_string(),
            image: index,
            source,
        };
        let encoded: Vec<u8> = match image.source() {
            gltf::image::Source::View { view, .. } => {
                let bytes = buffer_bytes(self.buffers, view.buffer())
                    .and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?))
                    .ok_or_else(|| image_error(format!("bufferView {} is out of its buffer", view.index()).into()))?;
                bytes.to_vec()
            }
            gltf::image::Source::Uri { uri, .. } => {
                gltf::buffer::Data::from_source(gltf::buffer::Source::Uri(uri), self.base_dir)
                    .map_err(|e| image_error(Box::new(e)))?
                    .0
            }
        };
        let decoded = image::load_from_memory(&encoded).map_err(|e| image_error(Box::new(e)))?;
        let texture = Arc::new(decode_srgb(&decoded));
        self.report.textures += 1;
        self.feature("textures");
        self.texture_cache.insert(index, texture.clone());
        Ok(texture)
    }
}

fn wrap(mode: WrappingMode) -> Wrap {
    match mode {
        WrappingMode::ClampToEdge => Wrap::ClampToEdge,
        WrappingMode::MirroredRepeat => Wrap::MirroredRepeat,
        WrappingMode::Repeat => Wrap::Repeat,
    }
}

/// An sRGB-encoded image → linear RGBA texels, top row first (the order `image` decodes in). Alpha is
/// linear already. 8-bit images go through a 256-entry table.
fn decode_srgb(decoded: &image::DynamicImage) -> Texture {
    let (width, height) = (decoded.width(), decoded.height());
    let eight_bit = decoded.color().bytes_per_pixel() == decoded.color().channel_count();
    let texels = if eight_bit {
        let table: Vec<f32> = (0..=255u8).map(srgb::decode8::<f32>).collect();
        let rgba = decoded.to_rgba8();
        rgba.pixels()
            .map(|p| {
                let [r, g, b, a] = p.0;
                Vec4::new(table[r as usize], table[g as usize], table[b as usize], f32::from(a) / 255.0)
            })
            .collect()
    } else {
        let rgba = decoded.to_rgba32f();
        rgba.pixels()
            .map(|p| {
                let [r, g, b, a] = p.0;
                Vec4::new(srgb::decode(r), srgb::decode(g), srgb::decode(b), a)
            })
            .collect()
    };
    Texture { width, height, texels }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_transform_identity_and_offset() {
        assert_eq!(texture_transform_matrix([0.0, 0.0], 0.0, [1.0, 1.0]), TextureBinding::IDENTITY_UV_TRANSFORM);
        let m = texture_transform_matrix([0.5, -0.25], 0.0, [2.0, 3.0]);
        assert_eq!(m, [[2.0, 0.0, 0.5], [0.0, 3.0, -0.25]]);
    }

    #[test]
    fn texture_transform_rotation_follows_the_spec() {
        // Spec: R = [[cos, sin], [-sin, cos]]; θ = 90° maps u = (1, 0) to (0, -1).
        let m = texture_transform_matrix([0.0, 0.0], std::f32::consts::FRAC_PI_2, [1.0, 1.0]);
        let apply = |u: f32, v: f32| (m[0][0] * u + m[0][1] * v + m[0][2], m[1][0] * u + m[1][1] * v + m[1][2]);
        let (u, v) = apply(1.0, 0.0);
        assert!(u.abs() < 1e-6 && (v + 1.0).abs() < 1e-6);
        // Scale is applied before rotation, offset last.
        let m = texture_transform_matrix([1.0, 2.0], std::f32::consts::FRAC_PI_2, [2.0, 1.0]);
        let (u, v) = (m[0][0] + m[0][2], m[1][0] + m[1][2]);
        assert!((u - 1.0).abs() < 1e-6 && (v - 0.0).abs() < 1e-6, "got ({u}, {v})");
    }

    #[test]
    fn dielectric_and_metal_mapping() {
        let base = Vec3::new(0.8, 0.4, 0.2);
        let dielectric = phong_from_metallic_roughness(base, 0.0, 1.0, Vec3::ZERO);
        assert_eq!(dielectric.diffuse, base);
        assert_eq!(dielectric.ambient, base);
        assert_eq!(dielectric.specular, Vec3::splat(0.04));
        assert_eq!(dielectric.specular_tinted, Vec3::ZERO);
        assert_eq!(dielectric.shininess, 0.0);

        let metal = phong_from_metallic_roughness(base, 1.0, 0.5, Vec3::ONE);
        assert_eq!(metal.diffuse, Vec3::ZERO);
        assert_eq!(metal.specular, Vec3::ZERO);
        assert_eq!(metal.specular_tinted, base);
        // α = 0.25, 2/α² − 2 = 30.
        assert!((metal.shininess - 30.0).abs() < 1e-3);
        assert_eq!(metal.emissive, Vec3::ONE);

        let half = phong_from_metallic_roughness(base, 0.5, 1.0, Vec3::ZERO);
        let r_s = half.specular + half.specular_tinted; // t = 1
        assert!((r_s - (Vec3::splat(0.04) * 0.5 + base * 0.5)).abs().max_element() < 1e-6);
    }

    #[test]
    fn mirror_roughness_stays_finite() {
        let m = phong_from_metallic_roughness(Vec3::ONE, 1.0, 0.0, Vec3::ZERO);
        assert_eq!(m.shininess, MAX_SHININESS);
        let m = phong_from_metallic_roughness(Vec3::ONE, f32::NAN, f32::NAN, Vec3::ZERO);
        assert!(m.shininess.is_finite() && m.diffuse.is_finite());
    }
}
