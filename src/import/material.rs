//! glTF materials → raylit [`Material`]s (metallic-roughness, kept as such and mapped to Phong per
//! texel by `raylit_systems::shade::metallic_roughness`), and their textures (colour textures decoded
//! from sRGB to linear, data textures — metallic-roughness, normal, occlusion — read as stored).

use std::sync::Arc;

use gltf::texture::{MagFilter, MinFilter, WrappingMode};
use raylit_systems::glam::{Vec3, Vec4};
use raylit_systems::shade::metallic_roughness::phong_terms;
use raylit_systems::{AlphaMode, Filter, Material, MetallicRoughness, NormalTexture, OcclusionTexture, Texture, TextureBinding, Wrap};

use super::accessors::buffer_bytes;
use super::{ImportError, Importer};
use crate::output::srgb;

pub use raylit_systems::shade::metallic_roughness::MAX_SHININESS;

/// The raylit [`Material`] of a glTF metallic-roughness material with no textures: base colour
/// `base`, `metallicFactor`, `roughnessFactor` and emitted radiance `emissive` (emissiveFactor ×
/// KHR_materials_emissive_strength). The metallic-roughness inputs are kept
/// ([`Material::metallic_roughness`]) and mapped per texel when shading; the Phong fields hold the
/// same mapping at these factors. The caller attaches textures.
pub fn phong_from_metallic_roughness(base: Vec3, metallic: f32, roughness: f32, emissive: Vec3) -> Material {
    let clamp01 = |x: f32| if x.is_finite() { x.clamp(0.0, 1.0) } else { 1.0 };
    let (metallic, roughness) = (clamp01(metallic), clamp01(roughness));
    let f0 = Vec3::splat(MetallicRoughness::DIELECTRIC_F0);
    let p = phong_terms(base, metallic, roughness, f0);
    Material {
        diffuse: p.diffuse,
        specular: p.specular,
        specular_tinted: Vec3::ZERO,
        shininess: p.shininess,
        ambient: p.ambient,
        emissive,
        metallic_roughness: Some(MetallicRoughness { base_color: base, metallic, roughness, texture: None, dielectric_f0: f0 }),
        ..Material::default()
    }
}

/// The dielectric reflectance at normal incidence from KHR_materials_ior and KHR_materials_specular:
/// `F0 = min(((ior − 1)/(ior + 1))² · specularColorFactor, 1) · specularFactor` (the specular
/// extension's definition), 0.04 with neither. An ior below 1 or not finite reads as 1.5. Their
/// textures (`specularTexture`, `specularColorTexture`) are not read.
pub fn dielectric_f0(ior: Option<f32>, specular: Option<(f32, [f32; 3])>) -> Vec3 {
    let ior = ior.filter(|i| i.is_finite() && *i >= 1.0).unwrap_or(1.5);
    let base = ((ior - 1.0) / (ior + 1.0)).powi(2);
    let (strength, color) = specular.unwrap_or((1.0, [1.0; 3]));
    let strength = if strength.is_finite() { strength.clamp(0.0, 1.0) } else { 1.0 };
    let color = Vec3::from(color);
    let color = if color.is_finite() { color.max(Vec3::ZERO) } else { Vec3::ONE };
    (base * color).min(Vec3::ONE) * strength
}

/// How a texture's stored values are read.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum ColorSpace {
    /// Colour (base colour, emissive): sRGB-encoded RGB, linear alpha.
    Srgb,
    /// Data (metallic-roughness, normal, occlusion): linear as stored.
    Linear,
}

/// A `KHR_texture_transform` as read from a texture reference.
struct UvTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

/// Reads `KHR_texture_transform` from a texture reference's extension JSON (normal and occlusion
/// references, which the `gltf` crate does not parse it on).
fn uv_transform_json(value: Option<&gltf::json::Value>) -> Option<UvTransform> {
    let v = value?;
    let pair = |key: &str, default: [f32; 2]| -> [f32; 2] {
        match v.get(key).and_then(|a| a.as_array()) {
            Some(a) if a.len() == 2 => [a[0].as_f64().unwrap_or(default[0] as f64) as f32, a[1].as_f64().unwrap_or(default[1] as f64) as f32],
            _ => default,
        }
    };
    Some(UvTransform {
        offset: pair("offset", [0.0, 0.0]),
        rotation: v.get("rotation").and_then(|r| r.as_f64()).unwrap_or(0.0) as f32,
        scale: pair("scale", [1.0, 1.0]),
        tex_coord: v.get("texCoord").and_then(|t| t.as_u64()).map(|t| t as u32),
    })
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
        let [r, g, b, alpha] = pbr.base_color_factor();
        let strength = material.emissive_strength().unwrap_or(1.0);
        if material.emissive_strength().is_some() {
            self.feature("KHR_materials_emissive_strength");
        }
        let emissive = Vec3::from(material.emissive_factor()) * strength;
        let mut out =
            phong_from_metallic_roughness(Vec3::new(r, g, b), pbr.metallic_factor(), pbr.roughness_factor(), emissive);
        if let Some(info) = pbr.base_color_texture() {
            out.base_color_texture = Some(self.texture_info_binding(&info, ColorSpace::Srgb)?);
        }
        if let Some(info) = material.emissive_texture() {
            out.emissive_texture = Some(self.texture_info_binding(&info, ColorSpace::Srgb)?);
        }
        if let Some(info) = pbr.metallic_roughness_texture() {
            let binding = self.texture_info_binding(&info, ColorSpace::Linear)?;
            if let Some(mr) = out.metallic_roughness.as_mut() {
                mr.texture = Some(binding);
            }
        }
        let f0 = dielectric_f0(super::extensions::ior(material), super::extensions::specular(material));
        if f0 != Vec3::splat(MetallicRoughness::DIELECTRIC_F0) {
            if let Some(mr) = out.metallic_roughness.as_mut() {
                mr.dielectric_f0 = f0;
                let p = phong_terms(mr.base_color, mr.metallic, mr.roughness, f0);
                (out.diffuse, out.specular, out.shininess, out.ambient) = (p.diffuse, p.specular, p.shininess, p.ambient);
            }
        }
        out.alpha = if alpha.is_finite() { alpha.clamp(0.0, 1.0) } else { 1.0 };
        out.alpha_mode = match material.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => {
                let cutoff = material.alpha_cutoff().unwrap_or(0.5);
                AlphaMode::Mask { cutoff: if cutoff.is_finite() { cutoff.max(0.0) } else { 0.5 } }
            }
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        };
        if out.alpha_mode != AlphaMode::Opaque {
            self.feature("alpha");
        }
        out.double_sided = material.double_sided();
        if super::extensions::is_unlit(material) {
            // KHR_materials_unlit: the base colour is shown as it is.
            out.unlit = true;
            out.diffuse = Vec3::new(r, g, b);
            self.feature("KHR_materials_unlit");
        }
        if let Some(normal) = material.normal_texture() {
            let transform = uv_transform_json(normal.extension_value("KHR_texture_transform"));
            let binding = self.texture_binding(&normal.texture(), normal.tex_coord(), transform, ColorSpace::Linear)?;
            out.normal_texture = Some(NormalTexture { binding, scale: normal.scale() });
            self.feature("normal maps");
        }
        if let Some(occlusion) = material.occlusion_texture() {
            let transform = uv_transform_json(occlusion.extension_value("KHR_texture_transform"));
            let binding = self.texture_binding(&occlusion.texture(), occlusion.tex_coord(), transform, ColorSpace::Linear)?;
            let strength = occlusion.strength();
            let strength = if strength.is_finite() { strength.clamp(0.0, 1.0) } else { 1.0 };
            out.occlusion_texture = Some(OcclusionTexture { binding, strength });
            self.feature("occlusion maps");
        }
        Ok(out)
    }

    /// The binding of a `textureInfo` reference (base colour, emissive, metallic-roughness).
    fn texture_info_binding(&mut self, info: &gltf::texture::Info<'_>, space: ColorSpace) -> Result<TextureBinding, ImportError> {
        let transform = info.texture_transform().map(|t| UvTransform {
            offset: t.offset(),
            rotation: t.rotation(),
            scale: t.scale(),
            tex_coord: t.tex_coord(),
        });
        self.texture_binding(&info.texture(), info.tex_coord(), transform, space)
    }

    /// A texture as a material uses it: decoded image (shared by image index and colour space),
    /// sampler modes, UV set and `KHR_texture_transform`.
    fn texture_binding(
        &mut self,
        texture: &gltf::Texture<'_>,
        tex_coord: u32,
        transform: Option<UvTransform>,
        space: ColorSpace,
    ) -> Result<TextureBinding, ImportError> {
        let image = self.texture_image(texture)?;
        let mut binding = TextureBinding::new(self.decoded_texture(&image, space)?);
        binding.uv_set = tex_coord;
        let sampler = texture.sampler();
        binding.wrap_s = wrap(sampler.wrap_s());
        binding.wrap_t = wrap(sampler.wrap_t());
        binding.mag_filter = match sampler.mag_filter() {
            Some(MagFilter::Nearest) => Filter::Nearest,
            _ => Filter::Bilinear,
        };
        // A sampler that names no minification filter gets trilinear filtering (what glTF viewers
        // use); NEAREST and LINEAR read level 0 only, as glTF (after OpenGL) defines them.
        (binding.min_filter, binding.mip_filter) = match sampler.min_filter() {
            None | Some(MinFilter::LinearMipmapLinear) => (Filter::Bilinear, Some(Filter::Bilinear)),
            Some(MinFilter::Nearest) => (Filter::Nearest, None),
            Some(MinFilter::Linear) => (Filter::Bilinear, None),
            Some(MinFilter::NearestMipmapNearest) => (Filter::Nearest, Some(Filter::Nearest)),
            Some(MinFilter::LinearMipmapNearest) => (Filter::Bilinear, Some(Filter::Nearest)),
            Some(MinFilter::NearestMipmapLinear) => (Filter::Nearest, Some(Filter::Bilinear)),
        };
        if let Some(transform) = transform {
            self.feature("KHR_texture_transform");
            binding.uv_transform = texture_transform_matrix(transform.offset, transform.rotation, transform.scale);
            if let Some(set) = transform.tex_coord {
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

    /// Decodes image `image` read as `space`, once per image and colour space.
    fn decoded_texture(&mut self, image: &gltf::Image<'_>, space: ColorSpace) -> Result<Arc<Texture>, ImportError> {
        let index = image.index();
        if let Some(cached) = self.texture_cache.get(&(index, space)) {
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
            gltf::image::Source::Uri { uri, .. } => self.files.read(uri, self.file, &format!("image {index}"), &self.budget)?,
        };
        // The size is read from the header and checked against the budget before decoding: kept,
        // 16 bytes per texel (linear RGBA f32) and a third of that for the mip pyramid, 22 in all;
        // while decoding, at most 16 more for the decoder's image and 16 for its conversion.
        let reader = || image::ImageReader::new(std::io::Cursor::new(&encoded)).with_guessed_format();
        let (width, height) = reader().map_err(|e| image_error(Box::new(e)))?.into_dimensions().map_err(|e| image_error(Box::new(e)))?;
        let texels = u64::from(width) * u64::from(height);
        let over = |detail| ImportError::OverBudget { file: self.file.to_string(), what: format!("image {index} ({width}×{height})"), detail };
        self.budget.check(texels.saturating_mul(TEXEL_PEAK_BYTES)).map_err(over)?;
        let mut decoder = reader().map_err(|e| image_error(Box::new(e)))?;
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(self.budget.left());
        decoder.limits(limits);
        let decoded = decoder.decode().map_err(|e| image_error(Box::new(e)))?;
        self.budget.charge(texels * TEXEL_KEPT_BYTES).map_err(over)?;
        let texture = Arc::new(match space {
            ColorSpace::Srgb => decode_srgb(&decoded),
            ColorSpace::Linear => decode_linear(&decoded),
        });
        self.report.textures += 1;
        self.feature("textures");
        self.texture_cache.insert((index, space), texture.clone());
        Ok(texture)
    }
}

/// Bytes a decoded texture keeps per texel of its image (level 0 and the mip pyramid), and the most
/// it takes per texel while being decoded; what the memory budget is charged and checked with.
pub const TEXEL_KEPT_BYTES: u64 = 22;
pub const TEXEL_PEAK_BYTES: u64 = 16 + 16 + TEXEL_KEPT_BYTES;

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
    Texture::new(width, height, texels)
}

/// A data image → RGBA texels as stored (8-bit values / 255, 16-bit / 65535, floats as they are).
fn decode_linear(decoded: &image::DynamicImage) -> Texture {
    let rgba = decoded.to_rgba32f();
    let texels = rgba.pixels().map(|p| Vec4::from(p.0)).collect();
    Texture::new(decoded.width(), decoded.height(), texels)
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
    fn ior_and_specular_set_the_dielectric_reflectance() {
        assert!((dielectric_f0(None, None) - Vec3::splat(0.04)).abs().max_element() < 1e-7);
        // ior 2: ((2 − 1)/(2 + 1))² = 1/9.
        assert!((dielectric_f0(Some(2.0), None) - Vec3::splat(1.0 / 9.0)).abs().max_element() < 1e-7);
        // Strength 0.5 and a red tint halve it and tint it; a tint that would exceed 1 is capped.
        let f = dielectric_f0(Some(1.5), Some((0.5, [1.0, 0.5, 0.0])));
        assert!((f - Vec3::new(0.02, 0.01, 0.0)).abs().max_element() < 1e-7);
        assert_eq!(dielectric_f0(Some(1.5), Some((1.0, [100.0, 1.0, 1.0]))).x, 1.0);
        assert!((dielectric_f0(Some(0.5), None) - Vec3::splat(0.04)).abs().max_element() < 1e-7);
    }

    #[test]
    fn factors_are_kept_and_mapped() {
        let base = Vec3::new(0.8, 0.4, 0.2);
        let m = phong_from_metallic_roughness(base, 0.25, 0.5, Vec3::ONE);
        let mr = m.metallic_roughness.as_ref().expect("metallic-roughness form");
        assert_eq!((mr.base_color, mr.metallic, mr.roughness), (base, 0.25, 0.5));
        let p = phong_terms(base, 0.25, 0.5, Vec3::splat(0.04));
        assert_eq!((m.diffuse, m.specular, m.shininess, m.ambient), (p.diffuse, p.specular, p.shininess, p.ambient));
        assert_eq!(m.emissive, Vec3::ONE);
        // Out-of-range factors are clamped before they are kept.
        let m = phong_from_metallic_roughness(base, 2.0, -1.0, Vec3::ZERO);
        let mr = m.metallic_roughness.unwrap();
        assert_eq!((mr.metallic, mr.roughness), (1.0, 0.0));
    }

    #[test]
    fn mirror_roughness_stays_finite() {
        let m = phong_from_metallic_roughness(Vec3::ONE, 1.0, 0.0, Vec3::ZERO);
        assert_eq!(m.shininess, MAX_SHININESS);
        let m = phong_from_metallic_roughness(Vec3::ONE, f32::NAN, f32::NAN, Vec3::ZERO);
        assert!(m.shininess.is_finite() && m.diffuse.is_finite());
    }
}
