//! System: closest hits of a tile's camera rays.
//!
//! Reads: the [`SceneBvh`], the tile's [`RayBatch`]. Writes: one [`Hit`] per ray (misses included) and
//! the traversal counters (per pixel when asked).

use crate::bvh::{SceneBvh, TraversalCounts};
use crate::frame::{RayBatch, TracePath, TraversalCounts64};
use crate::ray::Hit;

pub fn trace_rays(
    scene: &SceneBvh,
    batch: &RayBatch,
    path: TracePath,
    hits: &mut Vec<Hit>,
    pixel_nodes: Option<&mut [u32]>,
    totals: &mut TraversalCounts64,
) {
    hits.clear();
    match path {
        TracePath::Single => {
            let mut per_pixel = pixel_nodes;
            for (i, ray) in batch.rays.iter().enumerate() {
                let mut c = TraversalCounts::default();
                hits.push(scene.intersect(ray, &mut c));
                *totals += c;
                if let Some(p) = per_pixel.as_deref_mut() {
                    p[batch.pixel[i] as usize] += c.nodes;
                }
            }
        }
    }
}
