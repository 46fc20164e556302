//! The components a raylit scene is made of. Pure data: no behaviour beyond small constructors.
//!
//! Conventions, for every component here:
//! - Lengths are in metres (glTF's unit), angles in radians.
//! - Colours are **linear** RGB (not sRGB), one `f32` per channel.
//! - Cameras, spot lights and directional lights look down their local **-Z** axis, +Y up (glTF).

use std::sync::Arc;

use glam::{DAffine3, DVec3, Quat, Vec2, Vec3, Vec4};

/// Local transform of an entity relative to its [`Parent`] (or to the world when it has none).
/// Applied as scale, then rotation, then translation (glTF's TRS order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Metres.
    pub translation: Vec3,
    /// Unit quaternion.
    pub rotation: Quat,
    /// Unitless; negative values mirror.
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    pub const IDENTITY: Self = Self { translation: Vec3::ZERO, rotation: Quat::IDENTITY, scale: Vec3::ONE };

    pub fn from_translation(translation: Vec3) -> Self {
        Self { translation, ..Self::IDENTITY }
    }

    /// `parent_from_local` in f64 (the precision world transforms are composed in).
    pub fn parent_from_local(&self) -> DAffine3 {
        DAffine3::from_scale_rotation_translation(
            self.scale.as_dvec3(),
            self.rotation.as_dquat().normalize(),
            self.translation.as_dvec3(),
        )
    }
}

/// The hierarchy: this entity's [`Transform`] is relative to the parent entity's world transform.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Parent(pub hecs::Entity);

/// Computed by `propagate_transforms`: `world_from_local`, in f64 so that a scene far from the origin can be
/// rebased on the camera before it is converted to f32 (camera-relative rendering). Do not write it by hand
/// unless the entity has no [`Transform`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTransform(pub DAffine3);

impl Default for WorldTransform {
    fn default() -> Self {
        Self(DAffine3::IDENTITY)
    }
}

impl WorldTransform {
    pub fn translation(&self) -> DVec3 {
        self.0.translation
    }
    /// The local -Z axis in world space (not normalised when scaled).
    pub fn forward(&self) -> DVec3 {
        -self.0.matrix3.z_axis
    }
}

/// Triangle geometry, shared between instances through an [`Arc`]: one bottom-level BVH is built per
/// distinct `Arc<MeshData>` and reused by every entity that holds a clone of it.
#[derive(Clone, Debug)]
pub struct Mesh(pub Arc<MeshData>);

/// Marks an entity whose [`Mesh`] is replaced from frame to frame by a deformed copy with the same
/// triangles (skinning, morph targets): `build_bvh` keeps a BLAS for the entity itself (not per
/// `Arc<MeshData>`) and refits it when the mesh changes, instead of building a new one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeformingMesh;

/// Vertex attributes and triangles of one mesh in its local space. Attribute vectors are either empty
/// (attribute absent) or have one entry per position.
#[derive(Clone, Debug, Default)]
pub struct MeshData {
    pub name: String,
    /// Metres, local space.
    pub positions: Vec<Vec3>,
    /// Unit vectors, local space; empty: `face_normals`, or without those flat (geometric) normals.
    pub normals: Vec<Vec3>,
    /// One unit normal per triangle (local space), used at all three of its corners: the compact
    /// form of normals that are the same at every corner of each triangle, as a flat-shaded
    /// triangle soup stores them. Empty when `normals` holds the normals or there are none.
    /// [`MeshData::corner_normals`] reads either form.
    pub face_normals: Vec<Vec3>,
    /// `TEXCOORD_0`: texture coordinates for material textures.
    pub uv0: Vec<Vec2>,
    /// `TEXCOORD_1`: the lightmap UV set used by the baker.
    pub uv1: Vec<Vec2>,
    /// `COLOR_0`: linear RGBA vertex colours, multiplied into the base colour.
    pub colors: Vec<Vec4>,
    /// `TANGENT`: local-space unit tangent (xyz) along increasing `u` of the normal map's UV set, and
    /// the bitangent sign (w = ±1: `bitangent = w · normal × tangent`). Read only by normal maps.
    pub tangents: Vec<Vec4>,
    /// Three indices per triangle, each `< positions.len()` (checked by [`MeshData::validate`]).
    pub indices: Vec<u32>,
}

/// Bytes of heap a `Vec` holds (its capacity, not its length).
pub fn vec_heap_bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

/// Why a mesh cannot be traced.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum MeshError {
    IndexCountNotMultipleOfThree(usize),
    IndexOutOfRange { index: u32, vertex_count: usize },
    AttributeLength { attribute: &'static str, len: usize, vertex_count: usize },
    /// Face normals that are not one per triangle, or given together with vertex normals.
    FaceNormals { len: usize, triangles: usize },
}

impl std::fmt::Display for MeshError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshError::IndexCountNotMultipleOfThree(n) => write!(f, "{n} indices is not a whole number of triangles"),
            MeshError::IndexOutOfRange { index, vertex_count } => {
                write!(f, "index {index} is out of range for {vertex_count} vertices")
            }
            MeshError::AttributeLength { attribute, len, vertex_count } => {
                write!(f, "{attribute} has {len} entries for {vertex_count} vertices")
            }
            MeshError::FaceNormals { len, triangles } => {
                write!(f, "{len} face normals for {triangles} triangles (or with vertex normals too)")
            }
        }
    }
}

impl std::error::Error for MeshError {}

impl MeshData {
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Gives back what the arrays reserved beyond their lengths.
    pub fn shrink_to_fit(&mut self) {
        self.positions.shrink_to_fit();
        self.normals.shrink_to_fit();
        self.face_normals.shrink_to_fit();
        self.uv0.shrink_to_fit();
        self.uv1.shrink_to_fit();
        self.colors.shrink_to_fit();
        self.tangents.shrink_to_fit();
        self.indices.shrink_to_fit();
    }

    /// Bytes of heap the mesh's arrays hold (their capacities).
    pub fn heap_bytes(&self) -> usize {
        use self::vec_heap_bytes as bytes;
        bytes(&self.positions) + bytes(&self.normals) + bytes(&self.face_normals) + bytes(&self.uv0) + bytes(&self.uv1) + bytes(&self.colors) + bytes(&self.tangents) + bytes(&self.indices)
    }

    /// The three vertex indices of triangle `t`.
    #[inline]
    pub fn triangle(&self, t: usize) -> [u32; 3] {
        [self.indices[3 * t], self.indices[3 * t + 1], self.indices[3 * t + 2]]
    }

    /// The normals at the three corners of triangle `t` (vertex or face normals), or `None` when the
    /// mesh has neither (flat shading from the geometry).
    #[inline]
    pub fn corner_normals(&self, t: usize) -> Option<[Vec3; 3]> {
        if !self.face_normals.is_empty() {
            let n = self.face_normals[t];
            Some([n, n, n])
        } else if !self.normals.is_empty() {
            Some(self.triangle(t).map(|i| self.normals[i as usize]))
        } else {
            None
        }
    }

    /// Whether the mesh has normals of its own, per vertex or per face.
    pub fn has_normals(&self) -> bool {
        !self.normals.is_empty() || !self.face_normals.is_empty()
    }

    /// Checks the invariants the tracer relies on (index range, attribute lengths).
    pub fn validate(&self) -> Result<(), MeshError> {
        let n = self.positions.len();
        if !self.indices.len().is_multiple_of(3) {
            return Err(MeshError::IndexCountNotMultipleOfThree(self.indices.len()));
        }
        if let Some(&index) = self.indices.iter().find(|&&i| i as usize >= n) {
            return Err(MeshError::IndexOutOfRange { index, vertex_count: n });
        }
        for (attribute, len) in [
            ("normals", self.normals.len()),
            ("uv0", self.uv0.len()),
            ("uv1", self.uv1.len()),
            ("colors", self.colors.len()),
            ("tangents", self.tangents.len()),
        ] {
            if len != 0 && len != n {
                return Err(MeshError::AttributeLength { attribute, len, vertex_count: n });
            }
        }
        let faces = self.face_normals.len();
        if faces != 0 && (faces != self.triangle_count() || !self.normals.is_empty()) {
            return Err(MeshError::FaceNormals { len: faces, triangles: self.triangle_count() });
        }
        Ok(())
    }

    /// Removes triangles with a non-finite vertex or zero area (they can never be hit, and obvhs's
    /// builder panics on NaN). Returns how many were removed. Indices out of range are left for
    /// [`MeshData::validate`] to report (they are never dereferenced here).
    pub fn drop_degenerate_triangles(&mut self) -> usize {
        let before = self.triangle_count();
        // Compacted in place: a triangle that stays moves down to the next free place (with its face
        // normal), so nothing is allocated and nothing moves when no triangle goes.
        let faces = self.face_normals.len() == before;
        let mut kept = 0;
        for t in 0..before {
            let tri = [self.indices[3 * t], self.indices[3 * t + 1], self.indices[3 * t + 2]];
            let out_of_range = tri.iter().any(|&i| i as usize >= self.positions.len());
            if out_of_range || !is_degenerate_triangle(tri.map(|i| self.positions[i as usize])) {
                if kept != t {
                    self.indices.copy_within(3 * t..3 * t + 3, 3 * kept);
                    if faces {
                        self.face_normals[kept] = self.face_normals[t];
                    }
                }
                kept += 1;
            }
        }
        self.indices.truncate(3 * kept);
        if faces {
            self.face_normals.truncate(kept);
        }
        before - self.triangle_count()
    }

    /// Local-space bounds of the referenced vertices, or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.indices.iter().map(|&i| self.positions[i as usize]);
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}

/// Whether a triangle can never be hit: a non-finite vertex, or zero area. The area test is exact:
/// in f64, differences and products of f32 coordinates are exact (for coordinates within ~2^±60 of each
/// other), so collinear vertices give exactly zero and any other triangle does not; f32 arithmetic
/// would let rounding call some collinear triangles non-degenerate.
pub fn is_degenerate_triangle([a, b, c]: [Vec3; 3]) -> bool {
    if !(a.is_finite() && b.is_finite() && c.is_finite()) {
        return true;
    }
    let (a, b, c) = (a.as_dvec3(), b.as_dvec3(), c.as_dvec3());
    (b - a).cross(c - a) == DVec3::ZERO
}

/// How a texture coordinate outside [0, 1] is mapped (glTF sampler wrap modes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Wrap {
    #[default]
    Repeat,
    MirroredRepeat,
    ClampToEdge,
}

/// Texture filtering within one level of a texture (glTF sampler `magFilter`, and the texel part of
/// `minFilter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Filter {
    Nearest,
    #[default]
    Bilinear,
}

/// One level of a texture's mip pyramid.
#[derive(Clone, Debug, PartialEq)]
pub struct MipLevel {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec4>,
}

/// A decoded texture: linear RGBA, rows top to bottom (glTF's UV origin is the top-left corner), and
/// its mip pyramid (built by [`Texture::new`], see `crate::shade::texture`).
#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec4>,
    /// Levels 1, 2, … down to 1×1 (level 0 is `texels`); empty when `texels` does not hold
    /// `width × height` texels (such a texture reads as white).
    pub(crate) mips: Vec<MipLevel>,
}

/// A texture as a material uses it: which UV set, how it wraps and filters, and the
/// `KHR_texture_transform` applied to the UVs (`uv' = uv_transform * (u, v, 1)`).
///
/// Filtering follows the glTF sampler: where the lookup's footprint (see `crate::shade::footprint`)
/// is at most one texel the texture is magnified and `mag_filter` applies at level 0; where it is
/// larger, `min_filter` applies within the mip level(s) `mip_filter` picks (`None`: level 0 only, as
/// glTF's `NEAREST`/`LINEAR` minification filters ask; `Some(Nearest)`: the nearest level;
/// `Some(Bilinear)`: the two nearest, blended, i.e. trilinear filtering).
#[derive(Clone, Debug)]
pub struct TextureBinding {
    pub texture: Arc<Texture>,
    pub uv_set: u32,
    pub wrap_s: Wrap,
    pub wrap_t: Wrap,
    pub mag_filter: Filter,
    pub min_filter: Filter,
    pub mip_filter: Option<Filter>,
    /// Rows of a 2×3 affine matrix: `[a, b, tx], [c, d, ty]`.
    pub uv_transform: [[f32; 3]; 2],
}

impl TextureBinding {
    pub const IDENTITY_UV_TRANSFORM: [[f32; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

    /// A binding of UV set 0 with repeat wrapping, bilinear magnification and trilinear
    /// minification (what glTF viewers use for a sampler that names no filters).
    pub fn new(texture: Arc<Texture>) -> Self {
        Self {
            texture,
            uv_set: 0,
            wrap_s: Wrap::Repeat,
            wrap_t: Wrap::Repeat,
            mag_filter: Filter::Bilinear,
            min_filter: Filter::Bilinear,
            mip_filter: Some(Filter::Bilinear),
            uv_transform: Self::IDENTITY_UV_TRANSFORM,
        }
    }
}

/// The reflectances of a surface, in one of two forms.
///
/// **Phong form** (`metallic_roughness: None`): with `t` = base-colour texture × vertex colour (1 where
/// absent) and `e` = emissive texture (1 where absent), the terms of the lighting model are
///
/// - `r_d = diffuse · t`
/// - `r_s = specular + specular_tinted · t`
/// - `r_a = ambient · t`
/// - `k_e = emissive · e`
///
/// `specular_tinted` exists so that a specular colour can follow the texture.
///
/// **Metallic-roughness form** (`metallic_roughness: Some`, what glTF materials import to): `r_d`,
/// `r_s`, `ns` and `r_a` come per texel from the base colour, metallic and roughness at the point,
/// through the one mapping `shade::metallic_roughness::phong_terms` documents; the Phong fields
/// then hold that mapping at the material's factors (used by reports and conservative skips).
///
/// In both forms the occlusion texture scales `r_a`, the normal texture perturbs the shading normal,
/// and an unlit material (`unlit`) reflects nothing and emits `diffuse · t` (KHR_materials_unlit).
#[derive(Clone, Debug)]
pub struct Material {
    pub diffuse: Vec3,
    pub specular: Vec3,
    pub specular_tinted: Vec3,
    /// Phong exponent `ns` (≥ 0).
    pub shininess: f32,
    pub ambient: Vec3,
    /// Emitted radiance added as is (linear RGB; glTF's emissiveFactor × emissiveStrength).
    pub emissive: Vec3,
    pub base_color_texture: Option<TextureBinding>,
    pub emissive_texture: Option<TextureBinding>,
    /// Multiply the base colour by the mesh's `COLOR_0` when it has one.
    pub use_vertex_colors: bool,
    /// glTF metallic-roughness inputs, mapped to Phong per texel; `None`: the Phong fields as they are.
    pub metallic_roughness: Option<MetallicRoughness>,
    /// Tangent-space normal map (linear RGB, glTF's +X right, +Y up convention).
    pub normal_texture: Option<NormalTexture>,
    /// Ambient occlusion in the red channel (linear).
    pub occlusion_texture: Option<OcclusionTexture>,
    /// KHR_materials_unlit: no lighting; the surface shows `diffuse · t` as emitted light.
    pub unlit: bool,
    /// Base-colour alpha factor; the coverage at a point is this × the base-colour texture's alpha ×
    /// the vertex colour's alpha (when vertex colours are used). Read only when `alpha_mode` is not
    /// [`AlphaMode::Opaque`].
    pub alpha: f32,
    pub alpha_mode: AlphaMode,
    /// `false`: camera rays pass through the back faces (glTF `doubleSided: false`); shadow rays are
    /// blocked by both faces either way.
    pub double_sided: bool,
}

/// How a surface's coverage (alpha) is used (glTF `alphaMode`).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum AlphaMode {
    /// Alpha is ignored: the surface is solid.
    #[default]
    Opaque,
    /// Solid where coverage ≥ `cutoff`, absent elsewhere, for camera, shadow and bake rays alike.
    Mask { cutoff: f32 },
    /// Camera rays composite the surface by its coverage over what lies behind; shadow rays are
    /// attenuated by `1 − coverage` (see `render::alpha`).
    Blend,
}

/// A glTF `pbrMetallicRoughness` material before its mapping to Phong.
#[derive(Clone, Debug)]
pub struct MetallicRoughness {
    /// Linear RGB base colour factor (multiplied by the base-colour texture and vertex colour).
    pub base_color: Vec3,
    /// `metallicFactor` in [0, 1], multiplied by the texture's blue channel.
    pub metallic: f32,
    /// `roughnessFactor` in [0, 1], multiplied by the texture's green channel.
    pub roughness: f32,
    /// glTF `metallicRoughnessTexture` (linear; B = metalness, G = roughness).
    pub texture: Option<TextureBinding>,
    /// Reflectance at normal incidence of the dielectric part: 0.04 (ior 1.5) unless
    /// KHR_materials_ior / KHR_materials_specular say otherwise.
    pub dielectric_f0: Vec3,
}

impl MetallicRoughness {
    /// The default dielectric reflectance, `((ior − 1) / (ior + 1))²` at ior 1.5.
    pub const DIELECTRIC_F0: f32 = 0.04;
}

/// A normal map as a material uses it: tangent-space normals `n = (2·rgb − 1)` with x and y scaled
/// by `scale` (glTF `normalTexture.scale`).
#[derive(Clone, Debug)]
pub struct NormalTexture {
    pub binding: TextureBinding,
    pub scale: f32,
}

/// An occlusion map: `r_a` is multiplied by `1 + strength · (occlusion − 1)` (glTF
/// `occlusionTexture.strength`, in [0, 1]).
#[derive(Clone, Debug)]
pub struct OcclusionTexture {
    pub binding: TextureBinding,
    pub strength: f32,
}

impl Default for Material {
    /// A grey, slightly glossy dielectric (what glTF's default material maps to).
    fn default() -> Self {
        Self {
            diffuse: Vec3::splat(1.0),
            specular: Vec3::splat(0.04),
            specular_tinted: Vec3::ZERO,
            shininess: 0.0,
            ambient: Vec3::splat(1.0),
            emissive: Vec3::ZERO,
            base_color_texture: None,
            emissive_texture: None,
            use_vertex_colors: true,
            metallic_roughness: None,
            normal_texture: None,
            occlusion_texture: None,
            unlit: false,
            alpha: 1.0,
            alpha_mode: AlphaMode::Opaque,
            double_sided: true,
        }
    }
}

impl Material {
    /// A plain Phong material with no textures.
    pub fn phong(diffuse: Vec3, specular: Vec3, shininess: f32) -> Self {
        Self { diffuse, specular, shininess, ambient: diffuse, ..Self::default() }
    }

    /// Whether the specular term can be non-zero anywhere on the surface (conservative: a
    /// metallic-roughness texture can make any texel glossy).
    pub fn has_specular(&self) -> bool {
        if self.unlit {
            return false;
        }
        if self.metallic_roughness.as_ref().is_some_and(|mr| mr.texture.is_some()) {
            return true;
        }
        self.specular.max_element() > 0.0 || self.specular_tinted.max_element() > 0.0
    }

    /// Whether any direct (diffuse or specular) light can reach the eye from this surface.
    pub fn reflects_direct_light(&self) -> bool {
        !self.unlit && (self.has_specular() || self.diffuse.max_element() > 0.0)
    }

    /// Whether camera rays can pass through the surface (alpha or back-face culling).
    pub fn lets_camera_rays_through(&self) -> bool {
        self.alpha_mode != AlphaMode::Opaque || !self.double_sided
    }

    /// Whether shadow rays can pass through the surface, wholly or in part.
    pub fn lets_shadow_rays_through(&self) -> bool {
        self.alpha_mode != AlphaMode::Opaque
    }

    /// Whether the material samples any texture.
    pub fn has_textures(&self) -> bool {
        self.textures().next().is_some()
    }

    /// Every texture the material samples.
    pub fn textures(&self) -> impl Iterator<Item = &TextureBinding> {
        [
            self.base_color_texture.as_ref(),
            self.emissive_texture.as_ref(),
            self.metallic_roughness.as_ref().and_then(|mr| mr.texture.as_ref()),
            self.normal_texture.as_ref().map(|n| &n.binding),
            self.occlusion_texture.as_ref().map(|o| &o.binding),
        ]
        .into_iter()
        .flatten()
    }
}

/// How a light's intensity falls off with distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Falloff {
    /// KHR_lights_punctual: inverse square, multiplied by the spec's smooth `range` window
    /// `clamp(1 − (d/range)⁴, 0, 1)²` when the light has a range.
    #[default]
    InverseSquare,
    /// The lecture model: intensity independent of distance (`range` still cuts the light off).
    None,
}

/// An omnidirectional point light at the entity's world position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Linear RGB, multiplied by `intensity`.
    pub color: Vec3,
    /// Candela (lm/sr): with inverse-square falloff, the irradiance at distance d facing the light is
    /// `intensity / d²` lux.
    pub intensity: f32,
    /// Metres beyond which the light contributes nothing; `None`: unbounded.
    pub range: Option<f32>,
}

/// A spot light at the entity's position, pointing down its local -Z axis. Inside `inner_cone_angle`
/// it is a point light; between the cones it fades with the KHR_lights_punctual smooth falloff.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    pub color: Vec3,
    /// Candela, as [`PointLight::intensity`].
    pub intensity: f32,
    pub range: Option<f32>,
    /// Radians, `0 ≤ inner < outer ≤ π/2`.
    pub inner_cone_angle: f32,
    pub outer_cone_angle: f32,
}

/// A light at infinity shining down the entity's local -Z axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    pub color: Vec3,
    /// Lux (lm/m²): the irradiance on a surface facing the light.
    pub illuminance: f32,
}

/// Scene ambient light `l_a` (linear RGB); several entities' values add up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmbientLight(pub Vec3);

/// The projection of a [`Camera`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Vertical field of view in radians; `aspect_ratio` (width / height) of `None` follows the image.
    Perspective { yfov: f32, aspect_ratio: Option<f32> },
    /// Half extents of the view volume in metres (glTF's xmag, ymag).
    Orthographic { xmag: f32, ymag: f32 },
}

/// A camera at the entity's world transform, looking down local -Z with +Y up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub projection: Projection,
    /// Metres: nothing nearer than this is seen.
    pub znear: f32,
    /// Metres; `None`: infinite.
    pub zfar: Option<f32>,
}

impl Camera {
    /// Why this camera can show nothing sensible, or `None`: a field of view outside (0, π), a zero
    /// or non-finite orthographic extent, a negative or non-finite near plane, or a far plane not
    /// beyond the near one. (glTF 2.0 requires yfov, xmag, ymag and znear to be non-zero and zfar
    /// greater than znear; a yfov of π or more has no image plane.)
    pub fn problem(&self) -> Option<String> {
        match self.projection {
            Projection::Perspective { yfov, aspect_ratio } => {
                if !(yfov > 0.0 && yfov < std::f32::consts::PI) {
                    return Some(format!("yfov {yfov} rad is not between 0 and π"));
                }
                if let Some(a) = aspect_ratio.filter(|a| !(a.is_finite() && *a > 0.0)) {
                    return Some(format!("aspect ratio {a} is not a positive number"));
                }
            }
            Projection::Orthographic { xmag, ymag } => {
                if !(xmag.is_finite() && xmag != 0.0 && ymag.is_finite() && ymag != 0.0) {
                    return Some(format!("orthographic extent xmag {xmag}, ymag {ymag} is zero or not finite"));
                }
            }
        }
        if !(self.znear >= 0.0 && self.znear.is_finite()) {
            return Some(format!("znear {} is negative or not finite", self.znear));
        }
        match self.zfar {
            Some(far) if !(far > self.znear) => Some(format!("zfar {far} is not beyond znear {}: nothing lies between them", self.znear)),
            _ => None,
        }
    }
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            projection: Projection::Perspective { yfov: 45f32.to_radians(), aspect_ratio: None },
            znear: 1e-3,
            zfar: None,
        }
    }
}

/// A human-readable name (glTF node name), used in reports and bake manifests.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Name(pub String);

#[cfg(test)]
mod tests {
    use super::*;

    fn perspective(yfov: f32) -> Camera {
        Camera { projection: Projection::Perspective { yfov, aspect_ratio: None }, ..Camera::default() }
    }

    #[test]
    fn a_camera_that_can_show_nothing_says_why() {
        assert_eq!(Camera::default().problem(), None);
        assert_eq!(perspective(3.1).problem(), None, "just under π is wide but has an image plane");
        for yfov in [0.0, -0.5, std::f32::consts::PI, 4.0, f32::INFINITY, f32::NAN] {
            assert!(perspective(yfov).problem().is_some_and(|w| w.contains("yfov")), "yfov {yfov}");
        }
        let ortho = |xmag, ymag| Camera { projection: Projection::Orthographic { xmag, ymag }, znear: 0.0, zfar: Some(10.0) };
        assert_eq!(ortho(-2.0, 1.0).problem(), None, "a negative extent mirrors the image, which glTF allows");
        assert!(ortho(0.0, 1.0).problem().is_some_and(|w| w.contains("xmag 0")));
        assert!(ortho(1.0, f32::NAN).problem().is_some());
        let planes = |znear, zfar| Camera { znear, zfar, ..Camera::default() };
        assert_eq!(planes(0.0, None).problem(), None);
        assert!(planes(1.0, Some(1.0)).problem().is_some_and(|w| w.contains("zfar 1 is not beyond znear 1")));
        assert!(planes(0.1, Some(f32::NAN)).problem().is_some());
        assert!(planes(-0.1, None).problem().is_some_and(|w| w.contains("znear")));
        let squashed = Camera { projection: Projection::Perspective { yfov: 1.0, aspect_ratio: Some(0.0) }, ..Camera::default() };
        assert!(squashed.problem().is_some_and(|w| w.contains("aspect ratio")));
    }
}
