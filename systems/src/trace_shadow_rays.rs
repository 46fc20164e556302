//! System: which of a tile's shadow rays reach their light, and the light they deliver.
//!
//! Reads: the [`SceneBvh`], the tile's [`ShadowRays`]. Writes: `ShadowRays::visible` and, for each
//! unblocked ray, its contribution added to the tile's radiance, always in stream order (so the order
//! in which rays were traced never changes a pixel). Occlusion queries stop at the first blocker.

use glam::Vec3;

use crate::bvh::{SceneBvh, TraversalCounts};
use crate::frame::{PacketStats, ShadowOrder, ShadowRays, TracePath, TraversalCounts64};
use crate::packet::{occluded_rays, FALLBACK_LANES};

/// Traces the tile's shadow rays in `order` (one at a time, or in packets of K consecutive rays of
/// that order on the packet path) and accumulates the light of the unblocked ones. Returns how many
/// were blocked.
#[allow(clippy::too_many_arguments)]
pub fn trace_shadow_rays(
    scene: &SceneBvh,
    rays: &mut ShadowRays,
    order: ShadowOrder,
    path: TracePath,
    radiance: &mut [Vec3],
    mut pixel_nodes: Option<&mut [u32]>,
    totals: &mut TraversalCounts64,
    packets: &mut PacketStats,
) -> u64 {
    let n = rays.len();
    rays.visible.clear();
    rays.visible.resize(n, false);
    let sequence: Vec<u32> = match order {
        ShadowOrder::Pixel => (0..n as u32).collect(),
        ShadowOrder::Grouped => grouped_order(rays),
    };
    match path.isa() {
        None => {
            for &i in &sequence {
                let i = i as usize;
                let mut c = TraversalCounts::default();
                rays.visible[i] = !scene.occluded(&rays.ray(i), &mut c);
                *totals += c;
                if let Some(p) = pixel_nodes.as_deref_mut() {
                    p[rays.pixel[i] as usize] += c.nodes;
                }
            }
        }
        Some(isa) => {
            let mut visible = std::mem::take(&mut rays.visible);
            match pixel_nodes {
                Some(p) => {
                    let mut counts = vec![TraversalCounts::default(); n];
                    occluded_rays(isa, scene, rays, &sequence, &mut visible, Some(&mut counts), packets, totals, FALLBACK_LANES);
                    for (i, c) in counts.iter().enumerate() {
                        p[rays.pixel[i] as usize] += c.nodes;
                    }
                }
                None => occluded_rays(isa, scene, rays, &sequence, &mut visible, None, packets, totals, FALLBACK_LANES),
            }
            rays.visible = visible;
        }
    }
    let mut occluded = 0;
    for i in 0..n {
        if rays.visible[i] {
            radiance[rays.pixel[i] as usize] += rays.contribution[i];
        } else {
            occluded += 1;
        }
    }
    occluded
}

/// Stream order grouped for coherence: by light, then by direction octant, then by the Morton code of
/// the origin within the tile's bounds. Ties keep emission order, so the order is deterministic.
pub fn grouped_order(rays: &ShadowRays) -> Vec<u32> {
    let n = rays.len();
    if n == 0 {
        return Vec::new();
    }
    let (mut lo, mut hi) = (rays.origin[0], rays.origin[0]);
    for &o in &rays.origin {
        lo = lo.min(o);
        hi = hi.max(o);
    }
    let scale = (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE)).recip() * 1023.0;
    let mut keys: Vec<(u64, u32)> = (0..n)
        .map(|i| {
            let d = rays.direction[i];
            let octant = (d.x < 0.0) as u64 | ((d.y < 0.0) as u64) << 1 | ((d.z < 0.0) as u64) << 2;
            let q = ((rays.origin[i] - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
            let morton = morton3(q.x as u32) | morton3(q.y as u32) << 1 | morton3(q.z as u32) << 2;
            ((rays.light[i] as u64) << 35 | octant << 32 | morton as u64, i as u32)
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// Spreads the low 10 bits of `v` to every third bit.
fn morton3(v: u32) -> u32 {
    let mut x = v & 0x3ff;
    x = (x | (x << 16)) & 0x030000ff;
    x = (x | (x << 8)) & 0x0300f00f;
    x = (x | (x << 4)) & 0x030c30c3;
    x = (x | (x << 2)) & 0x09249249;
    x
}
