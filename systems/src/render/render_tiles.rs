//! Stage: render the tiles of a prepared frame. Each tile, for each sample, runs the per-tile systems
//! in order:
//!
//! ```text
//! generate_camera_rays  reads the View                  writes the tile's RayBatch (screen blocks)
//! trace_rays            reads the BVH, the RayBatch     writes one Hit per ray
//! shade_hits            reads hits, materials, lights   writes ambient + emitted radiance and the
//!                                                       shadow-ray stream
//! trace_shadow_rays     reads the BVH, shadow rays      adds each unblocked ray's light to radiance
//! ```
//!
//! A [`FramePlan`] is what every tile of one frame shares: the scene, the lights that can reach it,
//! the view and the shading options, decided once by `analyse_scene` and the settings. The renderer,
//! the sequence renderer and the profiler all trace through one, so an option reaches all of them.

use std::borrow::Cow;
use std::time::Instant;

use glam::Vec3;
use rayon::prelude::*;

use crate::accel::bvh::SceneBvh;
use crate::accel::ray::Hit;
use crate::accel::streams::{RayBatch, ShadowRays};
use crate::render::alpha::{camera_pass, CameraPass, MAX_CAMERA_LAYERS};
use crate::render::film::TileResult;
use crate::render::generate_camera_rays::generate_camera_rays;
use crate::render::tiles::{tiles, Tile};
use crate::render::trace_rays::trace_rays;
use crate::render::trace_shadow_rays::trace_shadow_rays;
use crate::render::view::View;
use crate::scene::lights::LightSet;
use crate::settings::RenderSettings;
use crate::shade::analyse_scene::{analyse_scene, InstanceLights, SceneFeatures};
use crate::shade::footprint::RayCone;
use crate::shade::shade_hits::{shade_hits, ShadeOptions};
use crate::shade::surface::AttributeNeeds;
use crate::stats::{FrameStats, SkipCounters};

/// The pixel block camera rays are emitted in: the packet shape of the instruction set the packet path
/// would use, on both paths, so that single rays and packets trace the same rays in the same order.
pub fn camera_block() -> (u32, u32) {
    crate::accel::packet::Isa::detect().block()
}

/// What every tile of a frame shares. Built once per frame by [`FramePlan::new`].
pub struct FramePlan<'a> {
    pub scene: &'a SceneBvh,
    /// The frame's lights, less those `analyse_scene` found unable to reach the scene when
    /// `settings.skips.unreachable_lights`.
    pub lights: Cow<'a, LightSet>,
    pub view: &'a View,
    pub settings: &'a RenderSettings,
    /// What `analyse_scene` found.
    pub features: SceneFeatures,
    /// Per instance, the lights that can reach it (with `settings.skips.instance_lights`).
    pub instance_lights: Option<InstanceLights>,
}

impl<'a> FramePlan<'a> {
    /// Runs `analyse_scene` and applies the exact skips `settings.skips` enables (the frame's light
    /// list, then the instances' light lists over it).
    pub fn new(scene: &'a SceneBvh, lights: &'a LightSet, view: &'a View, settings: &'a RenderSettings) -> Self {
        let features = analyse_scene(scene, lights);
        let lights = if settings.skips.unreachable_lights { Cow::Owned(features.reaching(lights)) } else { Cow::Borrowed(lights) };
        let instance_lights = settings.skips.instance_lights.then(|| InstanceLights::new(scene, &lights));
        Self { scene, lights, view, settings, features, instance_lights }
    }

    /// The shading options of this frame (the one place they are derived from the settings), with
    /// the ray cone of the view's camera samples for texture footprints.
    pub fn shade_options(&self) -> ShadeOptions<'_> {
        let needs: &[AttributeNeeds] = if self.settings.skips.attributes { &self.features.instance_needs } else { &[] };
        let mut opts = ShadeOptions::from_settings(self.settings, needs);
        opts.cone = Some(RayCone::of_camera(&self.view.camera, self.view.height, self.settings.spp));
        opts.instance_lights = self.instance_lights.as_ref();
        opts
    }

    /// `generate_camera_rays` for one tile and sample, in the frame's pixel blocks.
    pub fn camera_rays(&self, tile: &Tile, sample: u32, batch: &mut RayBatch) {
        generate_camera_rays(self.view, tile, sample, self.settings.spp.max(1), camera_block(), batch);
    }

    /// `shade_hits` for one tile's traced camera rays: ambient and emitted light into `radiance`, the
    /// shadow rays into `shadow`; `weight` is the sample's share of its pixel.
    #[allow(clippy::too_many_arguments)]
    pub fn shade(&self, opts: &ShadeOptions, batch: &RayBatch, hits: &[Hit], weight: f32, radiance: &mut [Vec3], shadow: &mut ShadowRays, skipped: &mut SkipCounters) {
        shade_hits(self.scene, &self.lights, opts, batch, hits, weight, radiance, shadow, skipped);
    }

    /// Renders every tile, one rayon task per tile.
    pub fn render_tiles(&self) -> Vec<TileResult> {
        let opts = self.shade_options();
        let all = tiles(self.settings.width, self.settings.height, self.settings.tile_size);
        // One task per tile (`with_max_len(1)`): see docs/design-notes.md, "One rayon task per tile
        // and per job".
        all.par_iter().with_max_len(1).map(|t| self.render_tile(&opts, t)).collect()
    }

    /// Renders one tile: every sample through the four per-tile systems.
    pub fn render_tile(&self, opts: &ShadeOptions, tile: &Tile) -> TileResult {
        let settings = self.settings;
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
        let see_through = self.features.see_through;
        let mut next = RayBatch::default();
        for sample in 0..spp {
            let t0 = Instant::now();
            self.camera_rays(tile, sample, &mut batch);
            // Layer 0 is every camera ray; later layers are the rays that went on through a
            // surface (`render::alpha`), only in scenes with such surfaces.
            for layer in 0..MAX_CAMERA_LAYERS {
                let t1 = Instant::now();
                let counts = settings.record_pixel_counts.then_some(&mut pixel_nodes[..]);
                trace_rays(self.scene, &batch, settings.path, &mut hits, counts, &mut stats.primary_counts, &mut stats.packets);
                if see_through {
                    split_layers(self.scene, &mut batch, &mut hits, layer + 1 == MAX_CAMERA_LAYERS, &mut next);
                }
                let t2 = Instant::now();
                shadow.clear();
                self.shade(opts, &batch, &hits, 1.0, &mut radiance, &mut shadow, &mut stats.skipped);
                let t3 = Instant::now();
                let counts = settings.record_pixel_counts.then_some(&mut pixel_nodes[..]);
                stats.shadow_occluded += trace_shadow_rays(
                    self.scene,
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
                if layer == 0 {
                    stats.times.ray_generation += t1 - t0;
                }
                stats.times.primary += t2 - t1;
                stats.times.shading += t3 - t2;
                stats.times.shadow += t4 - t3;
                if sample == 0 && layer == 0 {
                    // Rays come in pixel blocks (see `camera_block`): put each hit at its tile pixel.
                    first_hits = vec![Hit::MISS; n];
                    for (k, h) in hits.iter().enumerate() {
                        first_hits[batch.pixel[k] as usize] = *h;
                    }
                    for (k, &visible) in shadow.visible.iter().enumerate() {
                        shadow_mask[shadow.pixel[k] as usize] |= if visible { 1 } else { 2 };
                    }
                }
                if next.rays.is_empty() {
                    break;
                }
                std::mem::swap(&mut batch, &mut next);
                next.rays.clear();
            }
        }
        TileResult { tile: *tile, radiance, pixel_nodes, first_hits, shadow_mask, stats }
    }
}

/// Judges each hit of `batch` by `camera_pass` and sets the rays' weights: a surface rays pass
/// through gets weight 0 (not shaded), a blended one its coverage's share; the rays that go on are
/// put in `next` (from the hit on, with the rest of their weight). On the `last` layer nothing goes
/// on: a ray that would pass through sees nothing (the background), a blended surface takes the
/// whole remaining weight.
pub fn split_layers(scene: &SceneBvh, batch: &mut RayBatch, hits: &mut [Hit], last: bool, next: &mut RayBatch) {
    next.rays.clear();
    next.pixel.clear();
    next.blocks.clear();
    next.weight.clear();
    batch.weight.resize(batch.rays.len(), 1.0);
    for (i, hit) in hits.iter_mut().enumerate() {
        if !hit.is_hit() {
            continue;
        }
        let w = batch.weight[i];
        let ray = batch.rays[i];
        let (here, on) = match camera_pass(scene, &ray, hit) {
            CameraPass::Solid => continue,
            CameraPass::Through if last => {
                *hit = Hit::MISS;
                continue;
            }
            CameraPass::Through => (0.0, w),
            CameraPass::Blend(_) if last => continue,
            CameraPass::Blend(c) => (w * c, w * (1.0 - c)),
        };
        batch.weight[i] = here;
        if on > 0.0 {
            let mut r = ray;
            r.t_min = hit.t;
            next.rays.push(r);
            next.pixel.push(batch.pixel[i]);
            next.weight.push(on);
        }
    }
}
