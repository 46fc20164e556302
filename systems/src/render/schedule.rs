//! The frame schedule: the one place that knows the order of the systems.
//!
//! ```text
//! propagate_transforms → find the camera (or frame one) → gather_lights → build_bvh
//!   └─ per screen tile, in parallel, for each sample:
//!        generate_camera_rays → trace_rays → shade_hits → trace_shadow_rays
//! → resolve_film
//! ```

use std::time::Instant;

use glam::{DVec3, Vec3};
use hecs::World;
use rayon::prelude::*;

use crate::accel::build_bvh::{build_bvh, BvhCache};
use crate::accel::bvh::SceneBvh;
use crate::scene::components::{Mesh, WorldTransform};
use crate::accel::streams::{RayBatch, ShadowRays};
use crate::render::film::{Film, TileResult};
use crate::render::tiles::{tiles, Tile};
use crate::settings::{RenderSettings, TracePath};
use crate::stats::FrameStats;
use crate::scene::gather_lights::gather_lights;
use crate::render::generate_camera_rays::generate_camera_rays;
use crate::scene::lights::LightSet;
use crate::scene::propagate_transforms::propagate_transforms;
use crate::accel::ray::Hit;
use crate::render::resolve_film::resolve_film;
use crate::shade::analyse_scene::{analyse_scene, SceneFeatures};
use crate::shade::shade_hits::{shade_hits_with, ShadeOptions};
use crate::render::trace_rays::trace_rays;
use crate::render::trace_shadow_rays::trace_shadow_rays;
use crate::render::view::{auto_frame, find_camera, View};

/// Why a frame could not be rendered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RenderError {
    /// The entity given as the camera has no `Camera` component.
    NotACamera,
    /// Width or height is zero.
    EmptyImage,
}

impl std::fmt::Display for RenderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RenderError::NotACamera => write!(f, "the chosen camera entity has no Camera component"),
            RenderError::EmptyImage => write!(f, "the image has zero width or height"),
        }
    }
}

impl std::error::Error for RenderError {}

/// A rendered frame.
#[derive(Clone, Debug)]
pub struct FrameOutput {
    pub film: Film,
    pub stats: FrameStats,
    /// Nodes visited per pixel (primary + shadow rays, all samples), when `record_pixel_counts`.
    pub pixel_nodes: Option<Vec<u32>>,
    /// Closest hit of each pixel's first sample, row by row.
    pub first_hits: Vec<Hit>,
    /// The entity of each instance (`Hit::instance` indexes this).
    pub instance_entities: Vec<hecs::Entity>,
    pub view: View,
    /// Shadow rays of each pixel's first sample, row by row: bit 0 some reached their light, bit 1
    /// some were blocked (the f64 reference reports the same, for counting shadow mismatches).
    pub shadow_mask: Vec<u8>,
    /// What `analyse_scene` found (and so what shading skipped, when `settings.skips` allows).
    pub features: SceneFeatures,
}

/// World-space bounds of every mesh instance.
pub fn world_bounds(world: &World) -> Option<(DVec3, DVec3)> {
    let mut out: Option<(DVec3, DVec3)> = None;
    for (mesh, w) in world.query::<(&Mesh, &WorldTransform)>().iter() {
        let Some((lo, hi)) = mesh.0.bounds() else { continue };
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x } as f64,
                if i & 2 == 0 { lo.y } else { hi.y } as f64,
                if i & 4 == 0 { lo.z } else { hi.z } as f64,
            );
            let p = w.0.transform_point3(c);
            if !p.is_finite() {
                continue;
            }
            out = Some(match out {
                None => (p, p),
                Some((a, b)) => (a.min(p), b.max(p)),
            });
        }
    }
    out
}

/// Resolves the frame's camera into a [`View`]: the chosen one, the first one, or an automatic framing.
pub fn resolve_view(world: &World, settings: &RenderSettings) -> Result<View, RenderError> {
    let found = find_camera(world, settings.camera).map_err(|_| RenderError::NotACamera)?;
    let (camera, world_from_camera) = match found {
        Some(c) => c,
        None => {
            let (lo, hi) = world_bounds(world).unwrap_or((DVec3::splat(-1.0), DVec3::splat(1.0)));
            auto_frame(lo, hi, settings.width as f64 / settings.height.max(1) as f64)
        }
    };
    Ok(View::new(camera, &world_from_camera, settings.width, settings.height))
}

/// Renders one frame of `world`. `cache` keeps the BVH between frames: pass the same one each frame.
pub fn render_frame(world: &mut World, cache: &mut BvhCache, settings: &RenderSettings) -> Result<FrameOutput, RenderError> {
    if settings.width == 0 || settings.height == 0 {
        return Err(RenderError::EmptyImage);
    }
    propagate_transforms(world);
    let view = resolve_view(world, settings)?;
    let lights = gather_lights(world, view.world_origin);
    cache.preset = settings.build_preset;
    let tlas_builds = cache.counters.tlas_builds;
    build_bvh(world, view.world_origin, cache);
    let build_time = cache.last_build_time;
    let mut out = render_tiles(&cache.scene, &lights, &view, settings);
    out.features.unchanged = cache.counters.tlas_builds == tlas_builds;
    out.stats.times.bvh_build = build_time;
    Ok(out)
}

/// Traces and shades every tile against a built scene (the part of the frame that leaves the World alone).
/// Runs `analyse_scene` first and applies the exact skips `settings.skips` enables.
pub fn render_tiles(scene: &SceneBvh, lights: &LightSet, view: &View, settings: &RenderSettings) -> FrameOutput {
    let features = analyse_scene(scene, lights);
    let reaching;
    let lights = if settings.skips.unreachable_lights {
        reaching = features.reaching(lights);
        &reaching
    } else {
        lights
    };
    let needs: &[crate::shade::surface::AttributeNeeds] = if settings.skips.attributes { &features.instance_needs } else { &[] };
    let opts = ShadeOptions {
        falloff: settings.falloff,
        background: settings.background,
        texture_filter: settings.texture_filter,
        light_cull_threshold: settings.light_cull_threshold,
        needs,
    };
    let all = tiles(settings.width, settings.height, settings.tile_size);
    // One task per tile (`with_max_len(1)`): rayon splits a slice only a few levels deep unless work is
    // stolen, and a range a thread has started cannot be stolen from, so tiles of uneven cost (sky
    // beside geometry) left one thread idle at the end of a frame. Seen in `profile-rays` at two
    // threads, which split its jobs the same way: the second thread finished 3–4 ms before the first
    // in every packet pass of 16–23 ms on spheres100k shadow rays, and 1–8 ms early in the single-ray
    // passes; with one task per job both ended within 0.2 ms of each other. Here, per-tile timestamps
    // (1280×720, 3600 tiles, FlightHelmet and the three-light bunny, three frames each): split by rayon,
    // the two threads' last tiles ended 0.1–4.8 ms apart in frames of 59–83 ms; one task per tile,
    // within 0.12 ms.
    let results: Vec<TileResult> = all.par_iter().with_max_len(1).map(|t| render_tile(scene, lights, view, settings, &opts, t)).collect();
    let start = Instant::now();
    let film = resolve_film(settings.width, settings.height, settings.spp, &results);
    let mut stats = FrameStats::default();
    let mut first_hits = vec![Hit::MISS; (settings.width * settings.height) as usize];
    let mut pixel_nodes = settings.record_pixel_counts.then(|| vec![0u32; first_hits.len()]);
    let mut shadow_mask = vec![0u8; first_hits.len()];
    for r in &results {
        stats += r.stats.clone();
        let w = r.tile.width();
        for (i, h) in r.first_hits.iter().enumerate() {
            let (x, y) = (r.tile.x0 + i as u32 % w, r.tile.y0 + i as u32 / w);
            let idx = (y * settings.width + x) as usize;
            first_hits[idx] = *h;
            shadow_mask[idx] = r.shadow_mask[i];
            if let Some(p) = pixel_nodes.as_mut() {
                p[idx] = r.pixel_nodes[i];
            }
        }
    }
    stats.times.resolve = start.elapsed();
    let instance_entities = scene.instances.iter().map(|i| i.entity).collect();
    FrameOutput { film, stats, pixel_nodes, first_hits, instance_entities, shadow_mask, view: *view, features }
}

/// The pixel block camera rays are emitted in: the packet shape of the instruction set the packet path
/// would use, on both paths, so that single rays and packets trace the same rays in the same order.
pub fn camera_block(_path: TracePath) -> (u32, u32) {
    crate::accel::packet::Isa::detect().block()
}

fn render_tile(scene: &SceneBvh, lights: &LightSet, view: &View, settings: &RenderSettings, opts: &ShadeOptions, tile: &Tile) -> TileResult {
    let n = tile.pixel_count();
    let mut radiance = vec![Vec3::ZERO; n];
    let mut pixel_nodes = if settings.record_pixel_counts { vec![0u32; n] } else { Vec::new() };
    let mut stats = FrameStats::default();
    let mut batch = RayBatch::default();
    let mut hits = Vec::with_capacity(n);
    let mut shadow = ShadowRays::default();
    let mut first_hits = Vec::new();
    let mut shadow_mask = vec![0u8; n];
    let spp = settings.spp.max(1);
    for sample in 0..spp {
        let t0 = Instant::now();
        generate_camera_rays(view, tile, sample, spp, camera_block(settings.path), &mut batch);
        let t1 = Instant::now();
        let counts = settings.record_pixel_counts.then_some(&mut pixel_nodes[..]);
        trace_rays(scene, &batch, settings.path, &mut hits, counts, &mut stats.primary_counts, &mut stats.packets);
        let t2 = Instant::now();
        shadow.clear();
        shade_hits_with(scene, lights, opts, &batch, &hits, 1.0, &mut radiance, &mut shadow, &mut stats.skipped);
        let t3 = Instant::now();
        let counts = settings.record_pixel_counts.then_some(&mut pixel_nodes[..]);
        stats.shadow_occluded += trace_shadow_rays(
            scene,
            &mut shadow,
            settings.shadow_order,
            settings.path,
            &mut radiance,
            counts,
            &mut stats.shadow_counts,
            &mut stats.shadow_packets,
        );
        let t4 = Instant::now();
        stats.primary_rays += batch.rays.len() as u64;
        stats.primary_hits += hits.iter().filter(|h| h.is_hit()).count() as u64;
        stats.shadow_rays += shadow.len() as u64;
        stats.times.ray_generation += t1 - t0;
        stats.times.primary += t2 - t1;
        stats.times.shading += t3 - t2;
        stats.times.shadow += t4 - t3;
        if sample == 0 {
            // Rays come in pixel blocks (see `camera_block`): put each hit at its tile pixel.
            first_hits = vec![Hit::MISS; n];
            for (k, h) in hits.iter().enumerate() {
                first_hits[batch.pixel[k] as usize] = *h;
            }
            for (k, &visible) in shadow.visible.iter().enumerate() {
                shadow_mask[shadow.pixel[k] as usize] |= if visible { 1 } else { 2 };
            }
        }
    }
    TileResult { tile: *tile, radiance, pixel_nodes, first_hits, shadow_mask, stats }
}
