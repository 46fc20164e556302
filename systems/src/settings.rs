//! What decides how a frame looks and how it is computed: [`RenderSettings`] and the choices inside it.

use glam::Vec3;

use crate::accel::build_bvh::BuildPreset;
use crate::scene::components::{Falloff, Filter};

/// Which tracer the frame uses. Both find the same hits, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TracePath {
    /// One ray at a time.
    Single,
    /// Packets of K rays on the widest instruction set this CPU has ([`crate::accel::packet::Isa::detect`]),
    /// dropping to single rays when a packet loses coherence. The default: it finds the same hits
    /// as `Single`, 2.9–6× faster on the peers' scenes (README).
    #[default]
    Packet,
    /// Packets on a chosen instruction set (the detected one if this CPU lacks it): for benchmarks
    /// and tests.
    PacketIsa(crate::accel::packet::Isa),
}

impl TracePath {
    /// The packet instruction set this path uses, or `None` for single rays.
    pub fn isa(self) -> Option<crate::accel::packet::Isa> {
        match self {
            TracePath::Single => None,
            TracePath::Packet => Some(crate::accel::packet::Isa::detect()),
            TracePath::PacketIsa(isa) => Some(isa.or_detected()),
        }
    }
}

/// Order in which a tile's shadow rays are traced (the image does not depend on it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ShadowOrder {
    /// In the order shading emitted them (pixel order: the lights of one pixel interleaved).
    Pixel,
    /// Grouped by light, then direction octant, then origin (Morton order), by a radix sort.
    Grouped,
    /// Grouped by light only, pixel order within each light: one counting pass.
    ByLight,
    /// Per tile: `ByLight` when consecutive rays start close together (camera-coherent hits), else
    /// `Grouped` (see `trace_shadow_rays::adaptive_order`).
    #[default]
    Adaptive,
}

impl ShadowOrder {
    pub const ALL: [ShadowOrder; 4] = [ShadowOrder::Pixel, ShadowOrder::Grouped, ShadowOrder::ByLight, ShadowOrder::Adaptive];
}

/// Where a shadow ray starts relative to the surface point it leaves (the acne/leak trade-off; see
/// docs/accuracy.md).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum ShadowOffset {
    /// Past the point's rounding-error bound along the geometric normal, rounded away from the
    /// surface (pbrt-v4 §6.8.6): the ray cannot re-hit the surface it leaves, and starts no further
    /// off it than the point's own uncertainty.
    #[default]
    ErrorBound,
    /// A fixed shadow epsilon along the geometric normal: `epsilon · max(1, max |pᵢ|)` (relative to
    /// the coordinates' size beyond 1). Too small gives self-shadowing "acne", too large lets light
    /// leak under contact points and through thin walls.
    Fixed(f32),
    /// No offset: the ray starts at the hit point itself and may hit its own surface (acne).
    None,
}

/// Everything that decides what a frame looks like and how it is computed.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel, on a fixed per-pixel pattern ([`crate::render::tiles::sample_offset`]).
    pub spp: u32,
    /// Render through this camera entity; `None`: the first camera, or an automatic framing.
    pub camera: Option<hecs::Entity>,
    pub falloff: Falloff,
    /// Radiance of rays that hit nothing (linear RGB).
    pub background: Vec3,
    /// Edge length of the square screen tiles that are the unit of parallel work (default 32: each
    /// tile runs the tracing and shading kernels once per sample, so larger tiles fetch their code
    /// into the instruction cache fewer times; measured against 16 in docs/design-notes.md, "Tile
    /// scheduling").
    pub tile_size: u32,
    pub path: TracePath,
    pub shadow_order: ShadowOrder,
    pub build_preset: BuildPreset,
    /// Record nodes visited per pixel (for the profiler's heat maps).
    pub record_pixel_counts: bool,
    /// Read every texture at full resolution with this filter instead of each binding's sampler over the
    /// mip levels of the lookup's footprint (`None`: as bound; see `crate::shade::texture`).
    pub texture_filter: Option<Filter>,
    /// Light culling, **changes the image**: a light whose unshadowed contribution at a surface point
    /// (largest RGB channel of `l·(r_d·(n·l) + r_s·(n·h)^ns)`, linear radiance) is below this gets no
    /// shadow ray and adds nothing there. 0 (the default): off.
    pub light_cull_threshold: f32,
    /// Work that `analyse_scene` found unnecessary is skipped (exact: never changes a pixel).
    pub skips: FeatureSkips,
    /// The shadow-terminator fix (default on), **changes the image** of smooth-shaded meshes: shadow
    /// rays toward lights start from the hit point lifted onto the smooth surface the vertex normals
    /// describe, not from the flat triangle, so a coarse sphere whose shading normals face the light
    /// is not shadowed by its own facets (the saw-tooth terminator). Hanika, "Hacking the Shadow
    /// Terminator", Ray Tracing Gems II (2021), ch. 4; see `shade::surface::terminator_offset`. No
    /// effect on meshes without vertex normals or where they equal the face normals. Off: shadow rays
    /// start at the flat hit point, as in renderers without the fix (POV-Ray).
    pub shadow_terminator: bool,
    /// How shadow rays leave the surface (default: past the error bound); other choices **change
    /// the image** and exist for the accuracy report.
    pub shadow_offset: ShadowOffset,
    /// Animated sequences: a deforming mesh's refitted BVH is rebuilt once its SAH cost exceeds this
    /// multiple of its cost at the last build (0: rebuild every frame; `f32::INFINITY`: refit
    /// forever). Trades tree quality (trace time) against build time per frame; never changes the
    /// image. Default [`crate::accel::build_bvh::DEFAULT_REFIT_REBUILD_RATIO`].
    pub refit_rebuild_ratio: f32,
}

/// Which of `analyse_scene`'s exact skips are enabled. Each leaves the image bit-identical; they
/// exist as switches only so that tests and the accuracy report can compare and time them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureSkips {
    /// Interpolate only the vertex attributes (UV sets, colours) an instance's material reads.
    pub attributes: bool,
    /// Leave out lights that cannot reach any instance (range or cone misses the scene bounds).
    pub unreachable_lights: bool,
    /// Per instance, visit only the lights whose range and cone can reach its bounds (many ranged
    /// lights in a large scene: each point tests the few near it, not all).
    pub instance_lights: bool,
    /// Skip the specular term of materials that have none.
    pub specular: bool,
    /// Skip the lights of materials that reflect no direct light (unlit, emissive-only).
    pub direct_light: bool,
}

impl FeatureSkips {
    pub const ALL: Self = Self { attributes: true, unreachable_lights: true, instance_lights: true, specular: true, direct_light: true };
    pub const NONE: Self = Self { attributes: false, unreachable_lights: false, instance_lights: false, specular: false, direct_light: false };

    /// The skips' field names, for reports and [`FeatureSkips::all_but`].
    pub const NAMES: [&'static str; 5] = ["attributes", "unreachable_lights", "instance_lights", "specular", "direct_light"];

    /// [`FeatureSkips::ALL`] with the skip named `name` (one of [`FeatureSkips::NAMES`]) off.
    pub fn all_but(name: &str) -> Self {
        let mut s = Self::ALL;
        match name {
            "attributes" => s.attributes = false,
            "unreachable_lights" => s.unreachable_lights = false,
            "instance_lights" => s.instance_lights = false,
            "specular" => s.specular = false,
            "direct_light" => s.direct_light = false,
            _ => {}
        }
        s
    }
}

impl Default for FeatureSkips {
    fn default() -> Self {
        Self::ALL
    }
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            spp: 1,
            camera: None,
            falloff: Falloff::InverseSquare,
            background: Vec3::ZERO,
            tile_size: 32,
            path: TracePath::default(),
            shadow_order: ShadowOrder::default(),
            build_preset: BuildPreset::default(),
            record_pixel_counts: false,
            texture_filter: None,
            light_cull_threshold: 0.0,
            skips: FeatureSkips::ALL,
            shadow_terminator: true,
            shadow_offset: ShadowOffset::ErrorBound,
            refit_rebuild_ratio: crate::accel::build_bvh::DEFAULT_REFIT_REBUILD_RATIO,
        }
    }
}
