//! Lighting baker: the renderer's diffuse lighting (same lights, same shadow rays, same BVH) stored in
//! lightmaps over the `TEXCOORD_1` UV set ([`MeshData::uv1`]), in atlas pages over generated or repacked
//! lightmap UVs ([`AtlasSettings`]), or as per-vertex colours, for a game
//! engine to upload.
//!
//! ```text
//! bake(&World) ─▶ world transforms (computed, the World is only read) ─▶ scratch World
//!   ─▶ gather_lights + build_bvh (systems, through the caller's BvhCache)
//!   ─▶ per entity: validate UVs (validate) ─▶ lightmap or per-vertex plan
//!      (with an atlas: unwrap or repack and pack every instance (atlas) ─▶ a lightmap plan per rectangle)
//!   ─▶ texel tiles / vertex chunks in parallel, batch by batch (progress + cancel between batches):
//!        rasterise UV triangles (raster) ─▶ surface points ─▶ leak test (leak)
//!        ─▶ light the points (light_points: emit_light_rays + AO rays ─▶ trace_shadow_rays;
//!           with bounce light, paths in waves (bounce), escaping ones seeing the sky or a map
//!           (environment) ─▶ their shadow rays ─▶ trace_shadow_rays; per point, the layers of
//!           directional lightmaps and shadow masks from the same rays)
//!   ─▶ fill leaked texels from neighbours, dilate (dilate) ─▶ stitch UV seams (seams) ─▶ (atlas: copy into the pages)
//!   ─▶ (optional) light probes at grid or given points, L2 SH (probes) ─▶ BakeOutput
//!   ─▶ (optional) EXR / PNG / manifest / glTF with _BAKED_LIGHT (output, gltf_colors), atlas GLB (atlas_glb),
//!      probes.json + probes.bin (probes)
//! ```
//!
//! What a texel holds, per RGB channel, with `V_j` the visibility of light `j` (the renderer's shadow
//! ray), `l_j` what light `j` delivers ([`raylit_systems::scene::lights`]), `n` the shading normal, `A` the
//! ambient-occlusion factor (1 without AO) and `r_d, r_a, k_e` the material terms of
//! [`raylit_systems::Material`] evaluated at the point (textures, vertex colours):
//!
//! - [`BakeKind::Irradiance`]: `E = Σ_j V_j · l_j · max(n·l_j, 0) + A · l_a` — light arriving, no albedo.
//! - [`BakeKind::Radiance`]: `L = Σ_j V_j · l_j · r_d · max(n·l_j, 0) + A · l_a · r_a + k_e` — exactly
//!   the renderer's diffuse + ambient + emitted terms (its view-dependent specular term is not baked).
//!
//! averaged over the texel's valid sub-samples. Note `L ≠ r_d · E` when `r_a ≠ r_d`. With
//! [`BakeSettings::bounce`], `E` gains the bounce irradiance of [`BounceLight`] and `L` gains `r_d` times it.
//!
//! An engine embeds it like this (a scene built in code, no files):
//!
//! ```
//! use std::ops::ControlFlow;
//! use std::sync::Arc;
//! use raylit::bake::{bake, Baked, BakeSettings, Resolution};
//! use raylit_systems::glam::{Vec2, Vec3};
//! use raylit_systems::*;
//!
//! let mut world = hecs::World::new();
//! let floor = MeshData {
//!     name: "floor".into(),
//!     positions: vec![Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 1.0)],
//!     uv1: vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)],
//!     indices: vec![0, 2, 1, 0, 3, 2],
//!     ..Default::default()
//! };
//! let floor = world.spawn((Transform::IDENTITY, Mesh(Arc::new(floor)), Material::phong(Vec3::splat(0.8), Vec3::ZERO, 1.0)));
//! world.spawn((Transform::from_translation(Vec3::new(0.0, 2.0, 0.0)), PointLight { color: Vec3::ONE, intensity: 4.0, range: None }));
//!
//! let settings = BakeSettings { resolution: Resolution::Fixed(16), ..Default::default() };
//! let out = bake(&world, &settings, &mut |_| ControlFlow::Continue(())).unwrap();
//! let baked = &out.entities[0];
//! assert_eq!(baked.entity, floor);
//! let Baked::Lightmap(map) = &baked.result else { unreachable!() };
//! // What an engine uploads: a linear RGB f32 texture, `map.width × map.height`, rows top to bottom
//! // (row 0 is v = 0, glTF's UV origin), and the coverage mask.
//! println!("{}: {}×{} texels, {} shadow rays", baked.name, map.width, map.height, baked.stats.shadow_rays);
//! assert!(map.texels.iter().all(|t| t.x > 0.0));
//! ```

mod ao;
mod atlas;
mod atlas_glb;
mod bounce;
mod denoise;
mod dilate;
mod environment;
mod gltf_colors;
mod leak;
mod light_points;
mod lightmap;
mod output;
mod probes;
mod raster;
mod scene;
mod seams;
mod validate;
mod vertex;

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Instant;

use glam::{Vec3, Vec4};
use hecs::{Entity, World};
use rayon::prelude::*;
use raylit_systems::{BuildPreset, BvhCache, Falloff, MeshError, ShadowOrder, TracePath};

use crate::import::SourcePrimitive;

pub use atlas::{AtlasLayout, AtlasPlacement, AtlasSettings, Unwrap};
pub use bounce::BounceLight;
pub use environment::{Environment, MAX_ENVIRONMENT_TEXELS};
pub use gltf_colors::{write_vertex_colors_gltf, VertexGltfReport, BAKED_LIGHT};
pub use output::{bake_to_dir, bake_to_dir_with_progress, write_bake, BakeSummary, Manifest, ManifestBounce, ManifestEntry, ManifestEnvironment, ManifestPage, ManifestShadowMask, WriteOptions};
pub use probes::{
    bake_probes, check_probe_settings, probes_bin, sh_basis, write_probes, ManifestProbes, Probe, ProbeOutput, ProbePlacement, ProbeSettings, ProbesJson,
    COSINE_LOBE, MAX_PROBES, MAX_PROBE_SAMPLES, PROBES_BIN, PROBES_JSON, SH_ORDER,
};
pub use validate::{validate_lightmap_uvs, UvProblem, UvReport};

/// How large each entity's lightmap is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Resolution {
    /// `N × N` texels for every entity.
    Fixed(u32),
    /// `N = ceil(texels_per_metre · sqrt(A / f))`, clamped to `1..=max`, where `A` is the instance's
    /// world-space surface area (m², transform applied) and `f` the fraction of the UV square its
    /// lightmap triangles cover, so that one texel spans about `1 / texels_per_metre` metres.
    TexelDensity { texels_per_metre: f32, max: u32 },
}

/// What the baked value means (formulas in the [module doc](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BakeKind {
    /// Light arriving at the surface (no albedo, no emission).
    #[default]
    Irradiance,
    /// Light leaving the surface toward any viewer: diffuse + ambient + emitted.
    Radiance,
}

/// Ambient occlusion: `A` = fraction of `samples` cosine-distributed hemisphere rays (around the
/// geometric normal) that travel `max_distance` metres unblocked; `A` scales the ambient term.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AmbientOcclusion {
    pub samples: u32,
    /// Metres.
    pub max_distance: f32,
}

/// Lightmap or per-vertex baking.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BakeMode {
    /// Lightmaps; an entity whose lightmap UVs are missing or invalid fails the bake
    /// ([`BakeError::InvalidLightmapUvs`]).
    #[default]
    Lightmap,
    /// Lightmaps where the UVs allow it; per-vertex colours (with a [`BakeWarning::FellBackToVertex`])
    /// for entities whose lightmap UVs are missing or invalid.
    LightmapOrVertex,
    /// Per-vertex colours for every entity (UVs are not looked at).
    Vertex,
}

/// Everything that decides what a bake produces.
#[derive(Clone, Debug)]
pub struct BakeSettings {
    pub resolution: Resolution,
    /// `n`: each texel is sampled on a fixed `n × n` grid of sub-sample points (`n ≥ 1`).
    pub supersample: u32,
    /// Texels the baked area is extended by after baking (Chebyshev rings; valid texels never change).
    pub dilation: u32,
    pub kind: BakeKind,
    pub ambient_occlusion: Option<AmbientOcclusion>,
    /// Pack every lightmap into shared atlas pages, over UVs generated where a mesh has no usable
    /// `TEXCOORD_1` ([`AtlasSettings`]); `resolution` is then not used. `None`: one map per entity over
    /// its `TEXCOORD_1`.
    pub atlas: Option<AtlasSettings>,
    /// Worker threads for the bake's parallel work; `None`: the calling thread's rayon pool (the global
    /// one unless the caller installed another). The result does not depend on it.
    pub threads: Option<usize>,
    /// Filter the bounce light of lightmaps in texel space, guided by position and normal and never
    /// across UV charts (an edge-avoiding à-trous filter; direct light is not filtered). Off by
    /// default; without bounce light it does nothing.
    pub denoise: bool,
    /// Bounce light: diffuse light off other surfaces, emissive surfaces and the sky, path traced
    /// ([`BounceLight`]). `None` (the default): direct light only.
    pub bounce: Option<BounceLight>,
    /// With bounce light: what paths that leave the scene see, instead of the constant
    /// [`BounceLight::sky`] ([`Environment`], an equirectangular map). `None`: the sky colour.
    pub environment: Option<std::sync::Arc<Environment>>,
    /// Add the scene's ambient light (`l_a`, scaled by ambient occlusion when that is on) to the baked
    /// values. Off by default: an engine adds its own ambient at run time.
    pub ambient: bool,
    /// Directional lightmaps: each lightmap also gets [`Lightmap::direction`], the dominant direction
    /// the light arrives from and how directional it is, so that an engine can relight
    /// normal-mapped surfaces ([`DIRECTION_ENCODING`]). Off by default; lightmaps only.
    pub directional: bool,
    /// Shadow mask for mixed lighting: each lightmap also gets [`Lightmap::shadow_mask`], the
    /// visibility of the first [`SHADOW_MASK_LIGHTS`] lights ([`BakeOutput::shadow_mask_lights`]), one
    /// per RGBA channel. Off by default; lightmaps only.
    pub shadow_mask: bool,
    /// Entities to bake; `None`: every entity with a [`raylit_systems::Mesh`]. The whole scene still
    /// casts shadows.
    pub entities: Option<Vec<Entity>>,
    pub mode: BakeMode,
    pub falloff: Falloff,
    /// Tangent-plane rays per sample point used to detect points inside geometry (0: no detection).
    /// Default 4 (±tangent, ±bitangent); they cost about as much as four shadow rays (NOTES-bake.md).
    pub leak_rays: u32,
    /// Length of those rays, in texels of the sampled triangle (converted to metres per triangle).
    pub leak_distance_texels: f32,
    /// Edge of the square texel tiles that are the unit of parallel work.
    pub tile_size: u32,
    pub build_preset: BuildPreset,
    /// How shadow rays are traced: SIMD packets by default (the result does not depend on it).
    pub path: TracePath,
    /// Order the shadow-ray streams are traced in (the result does not depend on it).
    pub shadow_order: ShadowOrder,
    /// The shadow-terminator fix for the lights' shadow rays, as `RenderSettings::shadow_terminator`
    /// (default on): smooth-shaded meshes do not shadow themselves where their normals face the light.
    pub shadow_terminator: bool,
    /// Light probes baked with the same scene and lights ([`ProbeSettings`]; written as
    /// `probes.json` + `probes.bin` by [`write_bake`]). `None` (the default): no probes.
    pub probes: Option<ProbeSettings>,
    /// Stitch lightmaps across their UV seams (default on): where one edge of a smooth surface appears
    /// at two places of a map, the texels along both are adjusted (the least-squares seam erasure of
    /// Liu et al., "Seamless", 2017; docs/baking.md) so that bilinear lookups on either side agree and
    /// no line shows. Off: the texels are as baked.
    pub stitch_seams: bool,
}

impl Default for BakeSettings {
    fn default() -> Self {
        Self {
            resolution: Resolution::Fixed(256),
            supersample: 1,
            dilation: 2,
            kind: BakeKind::Irradiance,
            ambient_occlusion: None,
            atlas: None,
            ambient: false,
            directional: false,
            shadow_mask: false,
            threads: None,
            denoise: false,
            bounce: None,
            environment: None,
            entities: None,
            mode: BakeMode::Lightmap,
            falloff: Falloff::InverseSquare,
            leak_rays: 4,
            leak_distance_texels: 1.0,
            tile_size: 32,
            build_preset: BuildPreset::default(),
            path: TracePath::Packet,
            shadow_order: ShadowOrder::default(),
            shadow_terminator: true,
            probes: None,
            stitch_seams: true,
        }
    }
}

impl BakeSettings {
    /// The bounce light these settings ask for: `bounce`, unless it has no bounces.
    pub fn bounce_light(&self) -> Option<BounceLight> {
        self.bounce.filter(|b| b.bounces > 0)
    }

    /// Whether lightmaps' bounce light is filtered: `denoise` with bounce light.
    pub fn denoises(&self) -> bool {
        self.denoise && self.bounce_light().is_some()
    }

    /// The thread pool of [`BakeSettings::threads`] (`None`: the caller's).
    pub(crate) fn pool(&self) -> Result<Option<rayon::ThreadPool>, BakeError> {
        let start = |n: usize| crate::threads::pool(Some(n)).map_err(|e| BakeError::InvalidSettings(format!("could not start {n} threads: {e}")));
        self.threads.map(start).transpose()
    }
}

/// Lights a shadow mask holds, one per RGBA channel ([`BakeSettings::shadow_mask`]).
pub const SHADOW_MASK_LIGHTS: usize = 4;

/// How [`Lightmap::direction`] is to be read (also written into the bake manifest).
pub const DIRECTION_ENCODING: &str = "RGB: the unit world-space direction toward which the baked light's luminance-weighted mean \
incoming direction points (0 where no light arrives); A: directionality d in [0, 1], the length of that mean (1: all light from one \
direction). For a surface normal n' (normal-mapped) instead of the mesh normal n: E' = E * (1 + d * dot(n', dir)) / (1 + d * dot(n, dir))";

/// Largest lightmap edge accepted (2¹⁴ texels).
pub const MAX_RESOLUTION: u32 = 16384;
/// Most bounces [`BounceLight::bounces`] may ask for.
pub const MAX_BOUNCES: u32 = 16;

/// Where a bake stands; passed to the progress callback before any work and after every batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeProgress {
    /// Sample points (texel sub-samples or vertices) lit so far, and in all; with light probes, their
    /// sample rays too ([`ProbeSettings::sample_rays`]), counted after the lightmaps'.
    pub samples_done: u64,
    pub samples_total: u64,
    /// Entities being baked, and of them those whose every sample is lit (entities are baked in
    /// [`BakeOutput::entities`] order, each before the next).
    pub entities: usize,
    pub entities_done: usize,
    /// Wall time since the bake started (scene preparation and unwrapping included), and the time
    /// the remaining samples should take at the rate of those done so far (`None` before any).
    pub elapsed_seconds: f64,
    pub eta_seconds: Option<f64>,
}

/// A lightmap: linear RGB, `width × height`, rows top to bottom (row `y` covers `v ∈ [y/h, (y+1)/h]`,
/// glTF's UV origin at the top-left), and a per-texel state ([`Lightmap::mask`], `TEXEL_*`).
#[derive(Clone, Debug, PartialEq)]
pub struct Lightmap {
    pub width: u32,
    pub height: u32,
    pub texels: Vec<Vec3>,
    pub mask: Vec<u8>,
    /// With [`BakeSettings::directional`] (else empty), per texel: `xyz` the unit render-space
    /// direction the light mostly arrives from, `w` its directionality ([`DIRECTION_ENCODING`]): the
    /// length of the mean incoming direction, each light's (and each bounce path's) direction weighted
    /// by the luminance it adds to the texel.
    pub direction: Vec<Vec4>,
    /// With [`BakeSettings::shadow_mask`] (else empty), per texel: channel `k` is the fraction of the
    /// texel's sample points that light `k` of [`BakeOutput::shadow_mask_lights`] reaches unblocked
    /// (a point facing away from the light, or out of its range, counts as unblocked: an engine's own
    /// lighting gives it nothing); channels without a light are 0.
    pub shadow_mask: Vec<Vec4>,
}

/// No UV triangle touches the texel (value 0).
pub const TEXEL_EMPTY: u8 = 0;
/// Lit from the sub-samples that fall inside UV triangles and are not inside geometry.
pub const TEXEL_SAMPLED: u8 = 1;
/// A triangle edge crosses the texel but no sub-sample falls inside a triangle: lit at the nearest point
/// of the nearest overlapping triangle (conservative coverage).
pub const TEXEL_CONSERVATIVE: u8 = 2;
/// Covered, but every sample point lies inside geometry: value averaged from valid neighbours.
pub const TEXEL_FILLED: u8 = 3;
/// Outside every triangle, filled by dilation.
pub const TEXEL_DILATED: u8 = 4;
/// Covered, every sample inside geometry, and no valid texel to take a value from (value 0).
pub const TEXEL_UNRESOLVED: u8 = 5;

impl Lightmap {
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.texels[(y * self.width + x) as usize]
    }
    pub fn state(&self, x: u32, y: u32) -> u8 {
        self.mask[(y * self.width + x) as usize]
    }
    /// Whether an engine should trust the texel (sampled, conservative, filled or dilated).
    pub fn is_valid(state: u8) -> bool {
        matches!(state, TEXEL_SAMPLED | TEXEL_CONSERVATIVE | TEXEL_FILLED | TEXEL_DILATED)
    }
}

/// The baked light of one entity.
#[derive(Clone, Debug, PartialEq)]
pub enum Baked {
    Lightmap(Lightmap),
    /// One linear RGB value per vertex of the mesh (`MeshData::positions` order); 0 for vertices no
    /// triangle uses.
    Vertex(Vec<Vec3>),
    /// A rectangle of an atlas page ([`BakeOutput::pages`]) and the lightmap UVs that address it.
    Atlas(AtlasPlacement),
}

/// Counters of a bake (per entity, or summed).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct BakeStats {
    /// Covered texels (sampled + conservative + filled + unresolved); vertices in vertex mode.
    pub texels: u64,
    /// Sample points considered, and how many of them were inside geometry.
    pub samples: u64,
    pub invalid_samples: u64,
    /// Rays toward lights from the sample points (the renderer's shadow rays).
    pub shadow_rays: u64,
    pub shadow_occluded: u64,
    pub ao_rays: u64,
    pub leak_rays: u64,
    pub conservative_texels: u64,
    pub filled_texels: u64,
    pub unresolved_texels: u64,
    pub dilated_texels: u64,
    /// Thread time spent on this entity's samples (summed over threads; wall time in [`BakeOutput`]).
    pub seconds: f64,
    /// Of which in `trace_shadow_rays` (light and AO rays), thread time.
    pub shadow_seconds: f64,
    /// Bounce light ([`BakeSettings::bounce`]): the paths' rays between surfaces, and the shadow rays
    /// toward the lights from the surfaces the paths met (not counted in `shadow_rays`), of which
    /// blocked.
    pub bounce_rays: u64,
    pub bounce_shadow_rays: u64,
    pub bounce_shadow_occluded: u64,
    /// Seam stitching ([`BakeSettings::stitch_seams`]): sample points along the UV seams (each a pair of
    /// bilinear lookups, one per side), and the largest difference of a pair (largest over RGB, in
    /// the baked units) before and after stitching (summed stats: the largest of any entity).
    pub seam_samples: u64,
    pub seam_step_before: f32,
    pub seam_step_after: f32,
    /// Wall time of the stitching.
    pub seam_seconds: f64,
}

impl std::ops::AddAssign for BakeStats {
    fn add_assign(&mut self, o: Self) {
        self.texels += o.texels;
        self.samples += o.samples;
        self.invalid_samples += o.invalid_samples;
        self.shadow_rays += o.shadow_rays;
        self.shadow_occluded += o.shadow_occluded;
        self.ao_rays += o.ao_rays;
        self.leak_rays += o.leak_rays;
        self.conservative_texels += o.conservative_texels;
        self.filled_texels += o.filled_texels;
        self.unresolved_texels += o.unresolved_texels;
        self.dilated_texels += o.dilated_texels;
        self.seconds += o.seconds;
        self.shadow_seconds += o.shadow_seconds;
        self.bounce_rays += o.bounce_rays;
        self.bounce_shadow_rays += o.bounce_shadow_rays;
        self.bounce_shadow_occluded += o.bounce_shadow_occluded;
        self.seam_samples += o.seam_samples;
        self.seam_step_before = self.seam_step_before.max(o.seam_step_before);
        self.seam_step_after = self.seam_step_after.max(o.seam_step_after);
        self.seam_seconds += o.seam_seconds;
    }
}

/// One baked entity.
#[derive(Clone, Debug, PartialEq)]
pub struct BakedEntity {
    pub entity: Entity,
    /// For reports and file names: the entity's `Name`, else its parent's, else the mesh name, else
    /// `entity<id>`.
    pub name: String,
    /// `Name` of the entity or, failing that, of its parent (the glTF node, for imported scenes).
    pub node_name: Option<String>,
    pub mesh_name: String,
    pub source: Option<SourcePrimitive>,
    pub result: Baked,
    pub stats: BakeStats,
}

/// Something the caller should know that did not stop the bake.
#[derive(Clone, Debug, PartialEq)]
pub enum BakeWarning {
    /// The entity's lightmap UVs are unusable; it was baked per vertex instead.
    FellBackToVertex(UvReport),
    /// Problems that do not stop lightmap baking (zero-area UV triangles get no texels).
    Uvs(UvReport),
    /// An entity to bake is not in the BVH (singular or non-finite transform, or no triangles).
    NotTraceable { entity: Entity, name: String },
    /// An entity to bake into the atlas has no triangle with area: nothing to map, left out.
    NoSurface { name: String },
    /// Covered texels whose every sample lies inside geometry and that had no valid neighbour.
    UnresolvedTexels { name: String, count: u64 },
}

impl std::fmt::Display for BakeWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BakeWarning::FellBackToVertex(r) => write!(f, "{r}; baked per vertex instead"),
            BakeWarning::Uvs(r) => write!(f, "{r}"),
            BakeWarning::NotTraceable { name, .. } => write!(f, "'{name}' cannot be traced (singular transform or no triangles); skipped"),
            BakeWarning::NoSurface { name } => write!(f, "'{name}' has no triangle with area: nothing to bake; skipped"),
            BakeWarning::UnresolvedTexels { name, count } => {
                write!(f, "'{name}': {count} texels lie entirely inside geometry with no valid neighbour (left 0)")
            }
        }
    }
}

/// A finished bake.
#[derive(Clone, Debug)]
pub struct BakeOutput {
    pub kind: BakeKind,
    /// The bounce light the values include (`None`: direct light only), and whether it was denoised
    /// ([`BakeSettings::bounce`], [`BakeSettings::denoise`]).
    pub bounce: Option<BounceLight>,
    pub denoised: bool,
    /// The environment map the bounce light saw, if one replaced the sky colour.
    pub environment: Option<std::sync::Arc<Environment>>,
    /// Whether lightmaps carry [`Lightmap::direction`].
    pub directional: bool,
    /// With [`BakeSettings::shadow_mask`]: the lights of the shadow mask's channels, in channel order
    /// (at most [`SHADOW_MASK_LIGHTS`]); `None` without a shadow mask.
    pub shadow_mask_lights: Option<Vec<MaskLight>>,
    pub entities: Vec<BakedEntity>,
    /// Atlas pages (with [`BakeSettings::atlas`]; empty otherwise), in the layout of a [`Lightmap`].
    pub pages: Vec<Lightmap>,
    pub warnings: Vec<BakeWarning>,
    /// Summed over entities, with `seconds` the wall time of the whole bake.
    pub stats: BakeStats,
    /// The light probes of [`BakeSettings::probes`] (`None` without).
    pub probes: Option<ProbeOutput>,
}

/// A light of the shadow mask ([`BakeOutput::shadow_mask_lights`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MaskLight {
    /// The light's entity, and its `Name` (or its parent's: the glTF node) if it has one.
    #[serde(serialize_with = "entity_bits")]
    pub entity: Entity,
    pub name: Option<String>,
}

fn entity_bits<S: serde::Serializer>(e: &Entity, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u64(e.to_bits().get())
}

/// Why a bake failed.
#[derive(Debug, thiserror::Error)]
pub enum BakeError {
    /// The progress callback asked to stop; nothing was written.
    #[error("bake cancelled after {samples_traced} samples")]
    Cancelled { samples_traced: u64 },
    /// A setting is out of range.
    #[error("invalid bake settings: {0}")]
    InvalidSettings(String),
    /// An entity named in `BakeSettings::entities` does not exist or has no mesh.
    #[error("entity {0:?} does not exist or has no Mesh")]
    NotAMesh(Entity),
    /// A mesh breaks the tracer's invariants.
    #[error("mesh '{name}': {source}")]
    InvalidMesh { name: String, source: MeshError },
    /// Lightmap UVs are missing or invalid and the mode does not allow per-vertex fallback.
    #[error("invalid lightmap UVs: {}", .0.iter().map(|r| r.to_string()).collect::<Vec<_>>().join("; "))]
    InvalidLightmapUvs(Vec<UvReport>),
    /// Lightmap UVs could not be generated or packed.
    #[error("lightmap atlas: {0}")]
    Unwrap(String),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    /// An image could not be encoded.
    #[error("{path}: {source}")]
    Image { path: PathBuf, source: image::ImageError },
    /// The manifest or a glTF file could not be (de)serialised.
    #[error("{path}: {source}")]
    Json { path: PathBuf, source: serde_json::Error },
    /// The source glTF cannot take the baked vertex colours.
    #[error("{path}: {message}")]
    Gltf { path: PathBuf, message: String },
    /// An environment map could not be read or is not usable.
    #[error("{path}: environment map: {message}")]
    Environment { path: PathBuf, message: String },
    /// A file the bake would write is one the scene was loaded from (a texture, a buffer, the glTF).
    #[error("{path}: the bake would overwrite this input of the scene; write the bake into another folder")]
    OverwritesInput { path: PathBuf },
}

/// Bakes `world` with a fresh BVH cache. See [`bake_with_cache`].
pub fn bake(
    world: &World,
    settings: &BakeSettings,
    progress: &mut dyn FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<BakeOutput, BakeError> {
    let mut cache = BvhCache::new(settings.build_preset);
    bake_with_cache(world, settings, &mut cache, progress)
}

/// Bakes `world` (only read). `cache` keeps bottom-level BVHs between calls, so baking one subset of
/// entities after another (or after rendering the same meshes) rebuilds nothing that is unchanged.
///
/// `progress` is called once before any sample is lit and after every batch of tiles; returning
/// `ControlFlow::Break(())` stops the bake at once (no sample is lit after the call that cancels; a
/// batch holds about `4 × threads` tiles) with [`BakeError::Cancelled`]. Results do not depend on the
/// number of threads or the batch size.
///
/// World transforms are those `propagate_transforms` would compute: from `Transform` / `Parent` where
/// an entity has a `Transform`, its `WorldTransform` where it has only that.
pub fn bake_with_cache(
    world: &World,
    settings: &BakeSettings,
    cache: &mut BvhCache,
    progress: &mut dyn FnMut(BakeProgress) -> ControlFlow<()>,
) -> Result<BakeOutput, BakeError> {
    let start = Instant::now();
    check_settings(settings)?;
    let pool = settings.pool()?;
    let pool = pool.as_ref();
    let prepared = on(pool, || scene::prepare(world, settings, cache))?;
    let mut warnings = prepared.warnings.clone();
    let (plans, atlas) = on(pool, || plan(&prepared, settings, &mut warnings))?;
    let jobs: Vec<Job> = plans.iter().enumerate().flat_map(|(i, p)| p.jobs(i, settings)).collect();
    let samples_total: u64 = jobs.iter().map(|j| j.samples).sum::<u64>() + settings.probes.as_ref().map_or(0, ProbeSettings::sample_rays);
    // The index one past each plan's last job (jobs are in plan order), for `entities_done`.
    let mut plan_end = vec![0usize; plans.len()];
    for (i, job) in jobs.iter().enumerate() {
        plan_end[job.plan] = i + 1;
    }
    let mut report = BakeProgress {
        samples_done: 0,
        samples_total,
        entities: plans.len(),
        entities_done: plan_end.iter().filter(|&&end| end == 0).count(),
        elapsed_seconds: start.elapsed().as_secs_f64(),
        eta_seconds: None,
    };
    if progress(report).is_break() {
        return Err(BakeError::Cancelled { samples_traced: 0 });
    }
    let lighting_start = Instant::now();

    let ctx = light_points::Context::new(&prepared, settings);
    let threads = pool.map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
    let batch = (threads * 4).max(4);
    let mut results: Vec<JobResult> = Vec::with_capacity(jobs.len());
    for chunk in jobs.chunks(batch) {
        let done: Vec<JobResult> = on(pool, || chunk.par_iter().with_max_len(1).map(|job| plans[job.plan].run(job, &ctx, settings)).collect());
        report.samples_done += chunk.iter().map(|j| j.samples).sum::<u64>();
        results.extend(done);
        report.entities_done = plan_end.iter().filter(|&&end| end <= results.len()).count();
        report.elapsed_seconds = start.elapsed().as_secs_f64();
        let lit = lighting_start.elapsed().as_secs_f64();
        report.eta_seconds = (report.samples_done > 0)
            .then(|| lit * (report.samples_total - report.samples_done.min(report.samples_total)) as f64 / report.samples_done as f64);
        if progress(report).is_break() {
            return Err(BakeError::Cancelled { samples_traced: report.samples_done });
        }
    }

    let mut per_plan: Vec<Vec<JobResult>> = plans.iter().map(|_| Vec::new()).collect();
    for r in results {
        per_plan[r.plan].push(r);
    }
    let mut entities = Vec::with_capacity(plans.len());
    let mut total = BakeStats::default();
    let mut pages = Vec::new();
    let mut slots = Vec::new();
    if let Some(a) = atlas {
        let texels = (a.width * a.height) as usize;
        let layer = |on: bool| if on { vec![Vec4::ZERO; texels] } else { Vec::new() };
        let blank = Lightmap {
            width: a.width,
            height: a.height,
            texels: vec![Vec3::ZERO; texels],
            mask: vec![TEXEL_EMPTY; texels],
            direction: layer(settings.directional),
            shadow_mask: layer(settings.shadow_mask),
        };
        pages = vec![blank; a.pages as usize];
        slots = a.slots.into_iter().map(Some).collect();
    }
    // Completing each map (fill, denoise, dilate, stitch) is independent of the others.
    let finished: Vec<BakedEntity> = on(pool, || plans.into_par_iter().zip(per_plan).with_max_len(1).map(|(plan, results)| plan.finish(results, settings)).collect());
    for (i, mut baked) in finished.into_iter().enumerate() {
        if baked.stats.unresolved_texels > 0 {
            warnings.push(BakeWarning::UnresolvedTexels { name: baked.name.clone(), count: baked.stats.unresolved_texels });
        }
        if let (Some(slot), Baked::Lightmap(map)) = (slots.get_mut(i).and_then(Option::take), &baked.result) {
            atlas::blit(&mut pages[slot.placement.page as usize], map, slot.x0, slot.y0);
            baked.result = Baked::Atlas(slot.placement);
        }
        total += baked.stats;
        entities.push(baked);
    }
    // The probes reuse the prepared scene and its BVH, and report their sample rays as samples.
    let probes = match &settings.probes {
        Some(p) => {
            let mut on_batch = |rays: u64| {
                report.samples_done += rays;
                report.elapsed_seconds = start.elapsed().as_secs_f64();
                let lit = lighting_start.elapsed().as_secs_f64();
                report.eta_seconds = Some(lit * (report.samples_total - report.samples_done.min(report.samples_total)) as f64 / report.samples_done.max(1) as f64);
                progress(report)
            };
            match probes::bake_prepared(&prepared, settings, p, pool, &mut on_batch) {
                Err(BakeError::Cancelled { .. }) => return Err(BakeError::Cancelled { samples_traced: report.samples_done }),
                r => Some(r?),
            }
        }
        None => None,
    };
    total.seconds = start.elapsed().as_secs_f64();
    // Filters and layers apply to lightmaps: a bake whose every entity went per vertex has neither.
    let any_map = entities.iter().any(|e| !matches!(e.result, Baked::Vertex(_)));
    let denoised = settings.denoises() && any_map;
    let shadow_mask_lights = (settings.shadow_mask && any_map).then(|| scene::mask_lights(world, &prepared.lights));
    Ok(BakeOutput {
        kind: settings.kind,
        bounce: settings.bounce_light(),
        denoised,
        environment: settings.bounce_light().and(settings.environment.clone()),
        directional: settings.directional && any_map,
        shadow_mask_lights,
        entities,
        pages,
        warnings,
        stats: total,
        probes,
    })
}

/// Checks `s` as [`bake`] does before any work (a front end can call it before loading a scene).
pub fn check_settings(s: &BakeSettings) -> Result<(), BakeError> {
    let bad = |m: &str| Err(BakeError::InvalidSettings(m.to_string()));
    match s.resolution {
        Resolution::Fixed(n) if n == 0 || n > MAX_RESOLUTION => {
            return bad(&format!("resolution must be 1..={MAX_RESOLUTION}"))
        }
        Resolution::TexelDensity { texels_per_metre, max } => {
            if !(texels_per_metre > 0.0 && texels_per_metre.is_finite()) {
                return bad("texel density must be a positive number");
            }
            if max == 0 || max > MAX_RESOLUTION {
                return bad(&format!("maximum resolution must be 1..={MAX_RESOLUTION}"));
            }
        }
        _ => {}
    }
    if let Some(a) = &s.atlas {
        if a.page_size < 16 || a.page_size > MAX_RESOLUTION {
            return bad(&format!("atlas page size must be 16..={MAX_RESOLUTION}"));
        }
        if a.padding > 64 || 2 * a.padding >= a.page_size {
            return bad("atlas padding must be at most 64 texels and less than half the page");
        }
        if a.texels_per_metre.is_some_and(|d| !(d > 0.0 && d.is_finite())) {
            return bad("atlas texel density must be a positive number");
        }
    }
    if s.supersample == 0 || s.supersample > 16 {
        return bad("supersample must be 1..=16");
    }
    if s.tile_size == 0 || s.tile_size > 256 {
        return bad("tile size must be 1..=256");
    }
    if s.leak_rays > 64 {
        return bad("leak_rays must be at most 64");
    }
    if !(s.leak_distance_texels >= 0.0 && s.leak_distance_texels.is_finite()) {
        return bad("leak distance must be a non-negative number");
    }
    if s.threads.is_some_and(|n| n == 0 || n > 4096) {
        return bad("threads must be 1..=4096");
    }
    if let Some(b) = s.bounce {
        if b.bounces > MAX_BOUNCES {
            return bad(&format!("bounces must be at most {MAX_BOUNCES}"));
        }
        if b.samples == 0 || b.samples > 65_536 {
            return bad("bounce samples must be 1..=65536");
        }
        if !(b.sky.is_finite() && b.sky.min_element() >= 0.0) {
            return bad("the sky must be a non-negative colour");
        }
    }
    if let Some(p) = &s.probes {
        check_probe_settings(p)?;
    }
    if let Some(ao) = s.ambient_occlusion {
        if ao.samples == 0 || ao.samples > 4096 {
            return bad("ambient-occlusion samples must be 1..=4096");
        }
        if !(ao.max_distance > 0.0) {
            return bad("ambient-occlusion distance must be positive (may be infinite)");
        }
    }
    Ok(())
}

/// What to do for one entity.
enum Plan {
    Lightmap(lightmap::LightmapPlan),
    Vertex(vertex::VertexPlan),
}

/// A unit of parallel work: one texel tile or one chunk of vertices of one plan.
/// Runs `f` in `pool` ([`BakeSettings::threads`]), or where the caller is.
fn on<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(p) => p.install(f),
        None => f(),
    }
}

pub(crate) struct Job {
    plan: usize,
    /// Tile index or vertex-chunk index within the plan.
    index: usize,
    /// Sample points the job lights (an upper bound for tiles: covered texels × n²).
    samples: u64,
}

pub(crate) struct JobResult {
    plan: usize,
    index: usize,
    values: Vec<Vec3>,
    states: Vec<u8>,
    /// With [`BakeSettings::denoise`] and bounce light (lightmaps only): the bounce part of each
    /// texel, kept out of `values` until it is filtered, and the filter's guides; else empty.
    indirect: Vec<Vec3>,
    guides: Vec<denoise::Guide>,
    /// Lightmaps only, each empty unless asked for: per texel the mean of its points'
    /// [`light_points::Layers`].
    layers: light_points::Layers,
    stats: BakeStats,
}

impl Plan {
    fn jobs(&self, plan: usize, settings: &BakeSettings) -> Vec<Job> {
        match self {
            Plan::Lightmap(p) => p.jobs(plan, settings),
            Plan::Vertex(p) => p.jobs(plan),
        }
    }

    fn run(&self, job: &Job, ctx: &light_points::Context, settings: &BakeSettings) -> JobResult {
        let t0 = Instant::now();
        let mut r = match self {
            Plan::Lightmap(p) => p.run(job, ctx, settings),
            Plan::Vertex(p) => p.run(job, ctx),
        };
        r.stats.seconds = t0.elapsed().as_secs_f64();
        r
    }

    fn finish(self, results: Vec<JobResult>, settings: &BakeSettings) -> BakedEntity {
        match self {
            Plan::Lightmap(p) => p.finish(results, settings),
            Plan::Vertex(p) => p.finish(results),
        }
    }
}

/// Chooses lightmap or vertex baking per target, validating UVs; with an atlas, unwraps and packs.
fn plan(
    prepared: &scene::Prepared,
    settings: &BakeSettings,
    warnings: &mut Vec<BakeWarning>,
) -> Result<(Vec<Plan>, Option<atlas::Planned>), BakeError> {
    if let (Some(a), false) = (&settings.atlas, settings.mode == BakeMode::Vertex) {
        let mut planned = atlas::plan(prepared, &prepared.targets, settings, a, warnings)?;
        let plans = std::mem::take(&mut planned.plans).into_iter().map(Plan::Lightmap).collect();
        return Ok((plans, Some(planned)));
    }
    let mut plans = Vec::new();
    let mut invalid = Vec::new();
    for target in &prepared.targets {
        let inst = &prepared.scene().instances[target.instance];
        if settings.mode == BakeMode::Vertex {
            plans.push(Plan::Vertex(vertex::VertexPlan::new(target.clone(), inst)));
            continue;
        }
        let report = validate_lightmap_uvs(&inst.mesh, &target.name);
        if report.is_fatal() {
            if settings.mode == BakeMode::LightmapOrVertex {
                warnings.push(BakeWarning::FellBackToVertex(report));
                plans.push(Plan::Vertex(vertex::VertexPlan::new(target.clone(), inst)));
            } else {
                invalid.push(report);
            }
            continue;
        }
        if !report.problems.is_empty() {
            warnings.push(BakeWarning::Uvs(report));
        }
        plans.push(Plan::Lightmap(lightmap::LightmapPlan::new(target.clone(), inst, settings)));
    }
    if !invalid.is_empty() {
        return Err(BakeError::InvalidLightmapUvs(invalid));
    }
    Ok((plans, None))
}
