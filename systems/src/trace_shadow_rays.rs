//! System: which of a tile's shadow rays reach their light, and the light they deliver.
//!
//! Reads: the [`SceneBvh`], the tile's [`ShadowRays`]. Writes: `ShadowRays::visible` and, for each
//! unblocked ray, its contribution added to the tile's radiance, always in stream order (so the order
//! in which rays were traced never changes a pixel). Occlusion queries stop at the first blocker.

use glam::Vec3;

use crate::bvh::{SceneBvh, TraversalCounts};
use crate::frame::{ShadowOrder, ShadowRays, TraversalCounts64};

pub fn trace_shadow_rays(
    scene: &SceneBvh,
    rays: &mut ShadowRays,
    order: ShadowOrder,
    radiance: &mut [Vec3],
    mut pixel_nodes: Option<&mut [u32]>,
    totals: &mut TraversalCounts64,
) -> u64 {
    let n = rays.len();
    rays.visible.clear();
    rays.visible.resize(n, false);
    let sequence: Vec<u32> = match order {
        ShadowOrder::Pixel => (0..n as u32).collect(),
        ShadowOrder::Grouped => grouped_order(rays),
    };
    for &i in &sequence {
        let i = i as usize;
        let mut c = TraversalCounts::default();
        rays.visible[i] = !scene.occluded(&rays.ray(i), &mut c);
        *totals += c;
        if let Some(p) = pixel_nodes.as_deref_mut() {
            p[rays.pixel[i] as usize] += c.nodes;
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
