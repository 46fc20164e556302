//! System: which of a tile's shadow rays reach their light, and the light they deliver.
//!
//! Reads: the [`SceneBvh`], the tile's [`ShadowRays`]. Writes: `ShadowRays::visible` and, for each
//! unblocked ray, its contribution added to the tile's radiance, always in stream order (so the order
//! in which rays were traced never changes a pixel). Occlusion queries stop at the first blocker;
//! where the scene has surfaces that let light through, a blocked ray is then followed through
//! them (`render::alpha::shadow_transmittance`) and carries what they pass.

use glam::Vec3;

use crate::accel::bvh::SceneBvh;
use crate::accel::streams::ShadowRays;
use crate::settings::{ShadowOrder, TracePath};
use crate::stats::{PacketStats, TraversalCounts, TraversalCounts64};
use crate::accel::packet::{occluded_rays, Tuning};
use crate::render::alpha::{scene_has_partial_shadows, shadow_transmittance};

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
        ShadowOrder::ByLight => by_light_order(rays),
        ShadowOrder::Adaptive => adaptive_order(rays),
    };
    match path.isa() {
        None => {
            for &i in &sequence {
                let i = i as usize;
                let mut c = TraversalCounts::default();
                rays.visible[i] = !scene.occluded(&rays.ray(i), &mut c);
                if let Some(p) = pixel_nodes.as_deref_mut() {
                    *totals += c;
                    p[rays.pixel[i] as usize] += c.nodes;
                }
            }
        }
        Some(isa) => {
            let mut visible = std::mem::take(&mut rays.visible);
            match pixel_nodes {
                Some(p) => {
                    let mut counts = vec![TraversalCounts::default(); n];
                    occluded_rays(isa, scene, rays, &sequence, &mut visible, Some(&mut counts), packets, totals, Tuning::default());
                    for (i, c) in counts.iter().enumerate() {
                        p[rays.pixel[i] as usize] += c.nodes;
                    }
                }
                None => occluded_rays(isa, scene, rays, &sequence, &mut visible, None, packets, totals, Tuning::default()),
            }
            rays.visible = visible;
        }
    }
    // Rays something blocked are looked at again where some surface lets light through
    // (`render::alpha`): the blocker may be a hole or a tinted pane. Scenes of opaque surfaces skip
    // this.
    if scene_has_partial_shadows(scene) {
        let mut counts = TraversalCounts::default();
        for i in 0..n {
            if !rays.visible[i] {
                let t = shadow_transmittance(scene, &rays.ray(i), &mut counts);
                if t > 0.0 {
                    rays.visible[i] = true;
                    rays.contribution[i] *= t;
                }
            }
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
    let keys: Vec<u64> = (0..n)
        .map(|i| {
            let d = rays.direction[i];
            let octant = (d.x < 0.0) as u64 | ((d.y < 0.0) as u64) << 1 | ((d.z < 0.0) as u64) << 2;
            let q = ((rays.origin[i] - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
            let morton = morton3(q.x as u32) | morton3(q.y as u32) << 1 | morton3(q.z as u32) << 2;
            (rays.light[i] as u64) << 35 | octant << 32 | morton as u64
        })
        .collect();
    radix_order(&keys)
}

/// The permutation that sorts `keys` ascending, ties in index order (a stable LSD radix sort over the
/// bytes the keys use: linear in the stream length). A comparison sort of (key, index) pairs gave the
/// same order at about 38 ns per ray, as much as tracing the ray on coherent scenes.
fn radix_order(keys: &[u64]) -> Vec<u32> {
    let max = keys.iter().copied().max().unwrap_or(0);
    let bytes = (64 - max.leading_zeros()).div_ceil(8);
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    let mut next = vec![0u32; keys.len()];
    for pass in 0..bytes {
        let shift = 8 * pass;
        let mut start = [0u32; 257];
        for &i in &order {
            start[((keys[i as usize] >> shift) & 0xff) as usize + 1] += 1;
        }
        for b in 0..256 {
            start[b + 1] += start[b];
        }
        for &i in &order {
            let b = ((keys[i as usize] >> shift) & 0xff) as usize;
            next[start[b] as usize] = i;
            start[b] += 1;
        }
        std::mem::swap(&mut order, &mut next);
    }
    order
}

/// Runs of this many consecutive rays are what [`adaptive_order`] measures (a packet's worth).
const COHERENCE_RUN: usize = 16;

/// Mean origin spread of a run, as a share of the tile's origin spread, above which [`adaptive_order`]
/// re-sorts by origin. Measured per tile at 1024×768 (p10 / p50 / p90): spheres100k 0.20 / 0.20 / 0.35,
/// spheres1m 0.20 / 0.23 / 0.39, the default scene 0.20 / 0.20 / 0.20, slivers 0.20 / 0.79 / 0.90 (a
/// run is one 4×4 pixel block, a quarter of a 16-pixel tile, hence the 0.2 floor). Shadow-stage thread
/// time, by-light against Morton-grouped order: spheres100k 43 vs 58 ms, slivers 800 vs 440 ms.
const INCOHERENT_SPREAD: f32 = 0.5;

/// [`by_light_order`] when consecutive rays of each light start close together, else [`grouped_order`].
/// "Close": the mean bounding-box diagonal of runs of [`COHERENCE_RUN`] consecutive origins is below
/// [`INCOHERENT_SPREAD`] of the whole stream's.
pub fn adaptive_order(rays: &ShadowRays) -> Vec<u32> {
    let order = by_light_order(rays);
    if order.len() < 2 * COHERENCE_RUN {
        return order;
    }
    let (mut lo, mut hi) = (rays.origin[0], rays.origin[0]);
    for &o in &rays.origin {
        lo = lo.min(o);
        hi = hi.max(o);
    }
    let whole = (hi - lo).length();
    if !(whole > 0.0) || !whole.is_finite() {
        return order;
    }
    let (mut sum, mut runs) = (0.0f32, 0u32);
    for run in order.chunks(COHERENCE_RUN) {
        let first = rays.origin[run[0] as usize];
        let (mut a, mut b) = (first, first);
        for &i in run {
            a = a.min(rays.origin[i as usize]);
            b = b.max(rays.origin[i as usize]);
        }
        sum += (b - a).length();
        runs += 1;
    }
    if sum / runs as f32 > INCOHERENT_SPREAD * whole {
        grouped_order(rays)
    } else {
        order
    }
}

/// Stream order grouped by light, keeping emission (pixel) order within each light: a counting pass,
/// linear in the stream length.
pub fn by_light_order(rays: &ShadowRays) -> Vec<u32> {
    let lights = rays.light.iter().copied().max().map_or(0, |m| m as usize + 1);
    let mut start = vec![0u32; lights + 1];
    for &l in &rays.light {
        start[l as usize + 1] += 1;
    }
    for i in 0..lights {
        start[i + 1] += start[i];
    }
    let mut order = vec![0u32; rays.len()];
    for (i, &l) in rays.light.iter().enumerate() {
        order[start[l as usize] as usize] = i as u32;
        start[l as usize] += 1;
    }
    order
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radix_order_equals_a_stable_comparison_sort() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let keys: Vec<u64> = (0..5000)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                // Few distinct keys, so ties are common.
                ((x % 97) << 33) | ((x >> 40) % 3)
            })
            .collect();
        let mut expected: Vec<(u64, u32)> = keys.iter().enumerate().map(|(i, &k)| (k, i as u32)).collect();
        expected.sort_unstable();
        let expected: Vec<u32> = expected.into_iter().map(|(_, i)| i).collect();
        assert_eq!(radix_order(&keys), expected);
        assert_eq!(radix_order(&[]), Vec::<u32>::new());
        assert_eq!(radix_order(&[0, 0, 0]), vec![0, 1, 2]);
    }
}
