//! Per-frame data that lives outside the World: settings, per-tile buffers (rays, hits, the shadow-ray
//! stream), the film and the statistics.

use std::time::Duration;

use glam::{Vec2, Vec3};

use crate::build_bvh::BuildPreset;
use crate::bvh::TraversalCounts;
use crate::components::{Falloff, Filter};
use crate::ray::{Hit, Ray};

/// Which tracer the frame uses. Both find the same hits, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TracePath {
    /// One ray at a time.
    Single,
    /// Packets of K rays on the widest instruction set this CPU has ([`crate::packet::Isa::detect`]),
    /// dropping to single rays when a packet loses coherence. The default: it finds the same hits
    /// as `Single`, 2.9–6× faster on the peers' scenes (README).
    #[default]
    Packet,
    /// Packets on a chosen instruction set (the detected one if this CPU lacks it): for benchmarks
    /// and tests.
    PacketIsa(crate::packet::Isa),
}

impl TracePath {
    /// The packet instruction set this path uses, or `None` for single rays.
    pub fn isa(self) -> Option<crate::packet::Isa> {
        match self {
            TracePath::Single => None,
            TracePath::Packet => Some(crate::packet::Isa::detect()),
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

/// Everything that decides what a frame looks like and how it is computed.
#[derive(Clone, Debug)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel, on a fixed per-pixel pattern ([`sample_offset`]).
    pub spp: u32,
    /// Render through this camera entity; `None`: the first camera, or an automatic framing.
    pub camera: Option<hecs::Entity>,
    pub falloff: Falloff,
    /// Radiance of rays that hit nothing (linear RGB).
    pub background: Vec3,
    /// Edge length of the square screen tiles that are the unit of parallel work.
    pub tile_size: u32,
    pub path: TracePath,
    pub shadow_order: ShadowOrder,
    pub build_preset: BuildPreset,
    /// Record nodes visited per pixel (for the profiler's heat maps).
    pub record_pixel_counts: bool,
    /// Filter every texture lookup with this instead of each binding's own filter (`None`: as bound).
    pub texture_filter: Option<Filter>,
    /// Light culling, **changes the image**: a light whose unshadowed contribution at a surface point
    /// (largest RGB channel of `l·(r_d·(n·l) + r_s·(n·h)^ns)`, linear radiance) is below this gets no
    /// shadow ray and adds nothing there. 0 (the default): off.
    pub light_cull_threshold: f32,
    /// Work that `analyse_scene` found unnecessary is skipped (exact: never changes a pixel).
    pub skips: FeatureSkips,
}

/// Which of `analyse_scene`'s exact skips are enabled. Each leaves the image bit-identical; they
/// exist as switches only so that tests and the accuracy report can compare and time them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeatureSkips {
    /// Interpolate only the vertex attributes (UV sets, colours) an instance's material reads.
    pub attributes: bool,
    /// Leave out lights that cannot reach any instance (range or cone misses the scene bounds).
    pub unreachable_lights: bool,
}

impl FeatureSkips {
    pub const ALL: Self = Self { attributes: true, unreachable_lights: true };
    pub const NONE: Self = Self { attributes: false, unreachable_lights: false };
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
            tile_size: 16,
            path: TracePath::default(),
            shadow_order: ShadowOrder::default(),
            build_preset: BuildPreset::default(),
            record_pixel_counts: false,
            texture_filter: None,
            light_cull_threshold: 0.0,
            skips: FeatureSkips::ALL,
        }
    }
}

/// Offset inside the pixel of sample `index` of `spp`: the pixel centre for one sample, else the R2
/// low-discrepancy sequence (Roberts 2018, "The Unreasonable Effectiveness of Quasirandom Sequences":
/// `frac(0.5 + i·(1/φ₂, 1/φ₂²))`, φ₂ the plastic number). The same for every pixel, so output
/// never depends on scheduling.
pub fn sample_offset(index: u32, spp: u32) -> Vec2 {
    if spp <= 1 {
        return Vec2::splat(0.5);
    }
    const A1: f64 = 0.754_877_666_246_692_7;
    const A2: f64 = 0.569_840_290_998_053_2;
    let i = index as f64;
    Vec2::new((0.5 + i * A1).fract() as f32, (0.5 + i * A2).fract() as f32)
}

/// A screen tile: pixels `x0..x1` × `y0..y1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Tile {
    pub fn width(&self) -> u32 {
        self.x1 - self.x0
    }
    pub fn pixel_count(&self) -> usize {
        (self.width() * (self.y1 - self.y0)) as usize
    }
}

/// The tiles covering a `width` × `height` image, row by row.
pub fn tiles(width: u32, height: u32, size: u32) -> Vec<Tile> {
    let size = size.max(1);
    let mut out = Vec::new();
    for y0 in (0..height).step_by(size as usize) {
        for x0 in (0..width).step_by(size as usize) {
            out.push(Tile { x0, y0, x1: (x0 + size).min(width), y1: (y0 + size).min(height) });
        }
    }
    out
}

/// A tile's camera rays, with the tile-local pixel each belongs to.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    pub rays: Vec<Ray>,
    pub pixel: Vec<u32>,
    /// Index in `rays` where each screen block starts (the packet tracer's packets); empty: no blocks.
    pub blocks: Vec<u32>,
}

/// The shadow-ray stream of a tile, SoA: one entry per (surface point, light) pair that shading found
/// worth testing. `contribution` is what reaches the pixel if the ray is unblocked.
#[derive(Clone, Debug, Default)]
pub struct ShadowRays {
    pub origin: Vec<Vec3>,
    pub direction: Vec<Vec3>,
    pub t_max: Vec<f32>,
    pub pixel: Vec<u32>,
    pub contribution: Vec<Vec3>,
    pub light: Vec<u32>,
    /// Filled by `trace_shadow_rays`.
    pub visible: Vec<bool>,
}

impl ShadowRays {
    pub fn clear(&mut self) {
        self.origin.clear();
        self.direction.clear();
        self.t_max.clear();
        self.pixel.clear();
        self.contribution.clear();
        self.light.clear();
        self.visible.clear();
    }
    pub fn len(&self) -> usize {
        self.origin.len()
    }
    pub fn is_empty(&self) -> bool {
        self.origin.is_empty()
    }
    pub fn push(&mut self, origin: Vec3, direction: Vec3, t_max: f32, pixel: u32, contribution: Vec3, light: u32) {
        self.origin.push(origin);
        self.direction.push(direction);
        self.t_max.push(t_max);
        self.pixel.push(pixel);
        self.contribution.push(contribution);
        self.light.push(light);
    }
    pub fn ray(&self, i: usize) -> Ray {
        Ray::new(self.origin[i], self.direction[i], 0.0, self.t_max[i])
    }
}

impl crate::ray::RaySource for ShadowRays {
    #[inline]
    fn ray_count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn ray_at(&self, i: usize) -> Ray {
        self.ray(i)
    }
}

/// Shadow rays that shading did not emit, by the rule that saved them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SkipCounters {
    /// The surface faces away from the light (`n·l ≤ 0`).
    pub facing_away: u64,
    /// Beyond the light's range, outside its cone, or at the light itself.
    pub out_of_range: u64,
    /// The diffuse + specular term is exactly zero.
    pub zero_contribution: u64,
    /// The material reflects no direct light at all (no diffuse, no specular).
    pub no_direct_term: u64,
    /// Specular evaluations skipped because the material has none.
    pub specular_skipped: u64,
    /// Below [`RenderSettings::light_cull_threshold`] (not emitted, not added: changes the image).
    pub culled: u64,
}

impl std::ops::AddAssign for SkipCounters {
    fn add_assign(&mut self, o: Self) {
        self.facing_away += o.facing_away;
        self.out_of_range += o.out_of_range;
        self.zero_contribution += o.zero_contribution;
        self.no_direct_term += o.no_direct_term;
        self.specular_skipped += o.specular_skipped;
        self.culled += o.culled;
    }
}

/// Time per stage, summed over tiles (thread time, not wall time).
#[derive(Clone, Copy, Debug, Default)]
pub struct StageTimes {
    pub bvh_build: Duration,
    pub ray_generation: Duration,
    pub primary: Duration,
    pub shading: Duration,
    pub shadow: Duration,
    pub resolve: Duration,
}

impl std::ops::AddAssign for StageTimes {
    fn add_assign(&mut self, o: Self) {
        self.bvh_build += o.bvh_build;
        self.ray_generation += o.ray_generation;
        self.primary += o.primary;
        self.shading += o.shading;
        self.shadow += o.shadow;
        self.resolve += o.resolve;
    }
}

/// Counters and timings of one frame. The traversal counts (`primary_counts`, `shadow_counts`) and
/// packet statistics (`packets`, `shadow_packets`) are gathered only when the frame records per-pixel
/// counts (`RenderSettings::record_pixel_counts`): the walks that do not count skip them.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    pub primary_rays: u64,
    pub primary_hits: u64,
    pub shadow_rays: u64,
    pub shadow_occluded: u64,
    pub primary_counts: TraversalCounts64,
    pub shadow_counts: TraversalCounts64,
    pub skipped: SkipCounters,
    pub times: StageTimes,
    /// Packet statistics of the primary rays (zero on the single-ray path).
    pub packets: PacketStats,
    /// Packet statistics of the shadow rays (zero on the single-ray path).
    pub shadow_packets: PacketStats,
}

/// [`TraversalCounts`] summed over many rays.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalCounts64 {
    pub nodes: u64,
    pub leaves: u64,
    pub triangles: u64,
}

impl std::ops::AddAssign<TraversalCounts> for TraversalCounts64 {
    fn add_assign(&mut self, o: TraversalCounts) {
        self.nodes += o.nodes as u64;
        self.leaves += o.leaves as u64;
        self.triangles += o.triangles as u64;
    }
}

impl std::ops::AddAssign for TraversalCounts64 {
    fn add_assign(&mut self, o: Self) {
        self.nodes += o.nodes;
        self.leaves += o.leaves;
        self.triangles += o.triangles;
    }
}

/// Lane utilisation of the packet tracer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PacketStats {
    pub packets: u64,
    /// Node visits by a packet, and the active lanes summed over those visits.
    pub node_visits: u64,
    pub node_active_lanes: u64,
    pub triangle_tests: u64,
    pub triangle_active_lanes: u64,
    /// Packets that dropped to single rays for part of their traversal.
    pub fallbacks: u64,
    /// Single-ray walks the packets started (one per lane and subtree handed over), and the node
    /// visits those walks made.
    pub single_walks: u64,
    pub single_nodes: u64,
    pub lanes: u32,
}

impl std::ops::AddAssign for PacketStats {
    fn add_assign(&mut self, o: Self) {
        self.packets += o.packets;
        self.node_visits += o.node_visits;
        self.node_active_lanes += o.node_active_lanes;
        self.triangle_tests += o.triangle_tests;
        self.triangle_active_lanes += o.triangle_active_lanes;
        self.fallbacks += o.fallbacks;
        self.single_walks += o.single_walks;
        self.single_nodes += o.single_nodes;
        self.lanes = self.lanes.max(o.lanes);
    }
}

impl std::ops::AddAssign for FrameStats {
    fn add_assign(&mut self, o: Self) {
        self.primary_rays += o.primary_rays;
        self.primary_hits += o.primary_hits;
        self.shadow_rays += o.shadow_rays;
        self.shadow_occluded += o.shadow_occluded;
        self.primary_counts += o.primary_counts;
        self.shadow_counts += o.shadow_counts;
        self.skipped += o.skipped;
        self.times += o.times;
        self.packets += o.packets;
        self.shadow_packets += o.shadow_packets;
    }
}

/// A linear-light image (rows top to bottom).
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Self {
        Self { width, height, pixels: vec![Vec3::ZERO; (width * height) as usize] }
    }
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }
}

/// What one tile produced.
#[derive(Clone, Debug)]
pub struct TileResult {
    pub tile: Tile,
    /// Sum over samples of each tile pixel's radiance.
    pub radiance: Vec<Vec3>,
    /// Nodes visited by each pixel's rays (primary + shadow), when recorded.
    pub pixel_nodes: Vec<u32>,
    /// Closest hit of each pixel's first sample (for comparing tracers).
    pub first_hits: Vec<Hit>,
    /// Shadow rays of each pixel's first sample: bit 0 some reached their light, bit 1 some were blocked.
    pub shadow_mask: Vec<u8>,
    pub stats: FrameStats,
}
