//! System: closest hits of a tile's camera rays.
//!
//! Reads: the [`SceneBvh`], the tile's [`RayBatch`]. Writes: one [`Hit`] per ray (misses included), the
//! traversal counters (per pixel when asked) and, on the packet path, the packet statistics.
//! [`TracePath::Single`] traces one ray at a time; [`TracePath::Packet`] traces each screen block of
//! the batch as one packet ([`crate::accel::packet`]); both find the same hits, bit for bit.

use crate::accel::bvh::SceneBvh;
use crate::accel::streams::RayBatch;
use crate::settings::TracePath;
use crate::stats::{PacketStats, TraversalCounts, TraversalCounts64};
use crate::accel::packet::{intersect_rays, Tuning};
use crate::accel::ray::Hit;

pub fn trace_rays(
    scene: &SceneBvh,
    batch: &RayBatch,
    path: TracePath,
    hits: &mut Vec<Hit>,
    pixel_nodes: Option<&mut [u32]>,
    totals: &mut TraversalCounts64,
    packets: &mut PacketStats,
) {
    hits.clear();
    match path.isa() {
        None => {
            let mut per_pixel = pixel_nodes;
            for (i, ray) in batch.rays.iter().enumerate() {
                let mut c = TraversalCounts::default();
                hits.push(scene.intersect(ray, &mut c));
                if let Some(p) = per_pixel.as_deref_mut() {
                    *totals += c;
                    p[batch.pixel[i] as usize] += c.nodes;
                }
            }
        }
        Some(isa) => {
            hits.resize(batch.rays.len(), Hit::MISS);
            match pixel_nodes {
                Some(p) => {
                    let mut counts = vec![TraversalCounts::default(); batch.rays.len()];
                    intersect_rays(isa, scene, &batch.rays, &batch.blocks, hits, Some(&mut counts), packets, totals, Tuning::default());
                    for (i, c) in counts.iter().enumerate() {
                        p[batch.pixel[i] as usize] += c.nodes;
                    }
                }
                None => intersect_rays(isa, scene, &batch.rays, &batch.blocks, hits, None, packets, totals, Tuning::default()),
            }
        }
    }
}
