//! System: assemble the tiles' radiance sums into the frame's [`Film`] (average over samples), and
//! the per-pixel records the tiles kept (first hits, shadow results, node counts) into image order.
//!
//! Reads: every [`TileResult`]. Writes: the film and the [`FrameOutput`]. Runs last.

use std::time::Instant;

use crate::accel::ray::Hit;
use crate::render::film::{Film, FrameOutput, TileResult};
use crate::render::render_tiles::FramePlan;
use crate::stats::FrameStats;

pub fn resolve_film(width: u32, height: u32, spp: u32, tiles: &[TileResult]) -> Film {
    let mut film = Film::new(width, height);
    let inv = 1.0 / spp.max(1) as f32;
    for t in tiles {
        let w = t.tile.width();
        for (i, r) in t.radiance.iter().enumerate() {
            let (x, y) = (t.tile.x0 + i as u32 % w, t.tile.y0 + i as u32 / w);
            let v = *r * inv;
            // Never a NaN or infinite pixel: non-finite sums become 0 (docs/accuracy.md).
            film.pixels[(y * width + x) as usize] = if v.is_finite() { v } else { glam::Vec3::ZERO };
        }
    }
    film
}

/// The whole frame from its tiles: [`resolve_film`], the statistics summed, and the first hits,
/// shadow masks and node counts of every pixel in image order.
pub fn resolve_frame(plan: &FramePlan, results: &[TileResult]) -> FrameOutput {
    let settings = plan.settings;
    let start = Instant::now();
    let film = resolve_film(settings.width, settings.height, settings.spp, results);
    let mut stats = FrameStats::default();
    let mut first_hits = vec![Hit::MISS; (settings.width * settings.height) as usize];
    let mut pixel_nodes = settings.record_pixel_counts.then(|| vec![0u32; first_hits.len()]);
    let mut shadow_mask = vec![0u8; first_hits.len()];
    for r in results {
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
    let instance_entities = plan.scene.instances.iter().map(|i| i.entity).collect();
    FrameOutput { film, stats, pixel_nodes, first_hits, instance_entities, shadow_mask, view: *plan.view, features: plan.features.clone() }
}
