//! Ray packets: K rays traced together through the two-level BVH, one SIMD lane per ray.
//!
//! - [`RayPacket<K>`] / [`HitPacket<K>`]: structure-of-arrays rays and closest hits, with the active
//!   lanes as a bitmask ([`Mask`], bit `i` = lane `i`). Every packet function takes the mask last and
//!   leaves the inactive lanes of its outputs untouched.
//! - [`traverse`]: the algorithm (closest hit and any-hit, hybrid fallback to single rays), written once.
//! - [`simd`]: the lane backends (scalar twin, SSE2, AVX2, AVX-512, NEON) and the box/triangle kernels.
//! - This file: the instruction set chosen at run time ([`Isa`]) and the batch entry points the systems
//!   call ([`intersect_rays`], [`occluded_rays`]), one `#[target_feature]` function per backend.
//!
//! K, as in Embree, is the number of rays per packet; it equals the backend's lane count.
//!
//! ```
//! use raylit_systems::accel::packet::{Isa, RayPacket, HitPacket};
//! use raylit_systems::accel::ray::Ray;
//! use raylit_systems::glam::Vec3;
//! let rays = [Ray::new(Vec3::ZERO, Vec3::Z, 0.0, 1.0); 3];
//! let (packet, mask) = RayPacket::<4>::from_rays(&rays);
//! assert_eq!(mask, 0b0111);
//! assert_eq!(packet.ray(2), rays[2]);
//! assert!(Isa::detect().is_available());
//! ```

use std::sync::OnceLock;

use crate::accel::bvh::SceneBvh;
use crate::stats::{PacketStats, TraversalCounts, TraversalCounts64};
use crate::accel::ray::{Hit, Ray, RaySource};

pub mod simd;
pub mod traverse;

/// Active lanes of a packet: bit `i` is lane `i`.
pub type Mask = u32;

/// The mask with lanes `0..n` set.
#[inline]
pub fn first_lanes(n: usize) -> Mask {
    if n >= 32 {
        u32::MAX
    } else {
        (1u32 << n) - 1
    }
}

/// Below this many active lanes, a packet hands its remaining lanes to the single-ray traversal for the
/// rest of the subtree (Embree's hybrid traversal does the same).
///
/// 2 lanes is the fastest threshold measured on the peers' sphere and sliver scenes, and a higher
/// threshold at leaves only was slower: docs/design-notes.md, "Packet fallback threshold".
pub const FALLBACK_LANES: u32 = 2;

/// The packet tracer's two trade-offs between packet work and other work, which `raylit profile` can
/// vary to show what each saves. The default is what every caller uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tuning {
    /// Below this many active lanes a packet drops to single rays ([`FALLBACK_LANES`]; 1: never).
    pub fallback_below: u32,
    /// Whether a leaf block that few lanes reach is tested K / 4 lanes × 4 triangles at a time
    /// instead of triangle by triangle against all lanes (see [`traverse`]'s notes for what it saves).
    pub grouped_leaves: bool,
}

impl Default for Tuning {
    fn default() -> Self {
        Self { fallback_below: FALLBACK_LANES, grouped_leaves: true }
    }
}

/// K rays, structure of arrays. Lanes outside the mask that goes with a packet hold arbitrary values.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct RayPacket<const K: usize> {
    pub ox: [f32; K],
    pub oy: [f32; K],
    pub oz: [f32; K],
    pub dx: [f32; K],
    pub dy: [f32; K],
    pub dz: [f32; K],
    pub t_min: [f32; K],
    pub t_max: [f32; K],
}

impl<const K: usize> Default for RayPacket<K> {
    fn default() -> Self {
        let z = [0.0; K];
        Self { ox: z, oy: z, oz: z, dx: z, dy: z, dz: z, t_min: z, t_max: z }
    }
}

impl<const K: usize> RayPacket<K> {
    /// A packet of up to K rays (lane `i` = `rays[i]`) and the mask of the lanes filled.
    pub fn from_rays(rays: &[Ray]) -> (Self, Mask) {
        debug_assert!(rays.len() <= K);
        let mut p = Self::default();
        for (i, r) in rays.iter().enumerate() {
            p.set(i, r);
        }
        (p, first_lanes(rays.len()))
    }

    #[inline]
    pub fn set(&mut self, i: usize, r: &Ray) {
        self.ox[i] = r.origin.x;
        self.oy[i] = r.origin.y;
        self.oz[i] = r.origin.z;
        self.dx[i] = r.direction.x;
        self.dy[i] = r.direction.y;
        self.dz[i] = r.direction.z;
        self.t_min[i] = r.t_min;
        self.t_max[i] = r.t_max;
    }

    #[inline]
    pub fn ray(&self, i: usize) -> Ray {
        Ray::new(
            glam::Vec3::new(self.ox[i], self.oy[i], self.oz[i]),
            glam::Vec3::new(self.dx[i], self.dy[i], self.dz[i]),
            self.t_min[i],
            self.t_max[i],
        )
    }
}

/// K closest hits, structure of arrays (the fields of [`Hit`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct HitPacket<const K: usize> {
    pub t: [f32; K],
    pub instance: [u32; K],
    pub triangle: [u32; K],
    pub u: [f32; K],
    pub v: [f32; K],
}

impl<const K: usize> Default for HitPacket<K> {
    fn default() -> Self {
        let m = Hit::MISS;
        Self { t: [m.t; K], instance: [m.instance; K], triangle: [m.triangle; K], u: [m.u; K], v: [m.v; K] }
    }
}

impl<const K: usize> HitPacket<K> {
    #[inline]
    pub fn get(&self, i: usize) -> Hit {
        Hit { t: self.t[i], instance: self.instance[i], triangle: self.triangle[i], u: self.u[i], v: self.v[i] }
    }

    #[inline]
    pub fn set(&mut self, i: usize, h: Hit) {
        self.t[i] = h.t;
        self.instance[i] = h.instance;
        self.triangle[i] = h.triangle;
        self.u[i] = h.u;
        self.v[i] = h.v;
    }
}

/// The instruction set the packet tracer runs on, and with it the packet width K.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Isa {
    /// The scalar twin, K = 8 (any CPU).
    Scalar,
    /// x86-64 SSE2, K = 4.
    Sse2,
    /// x86-64 AVX2, K = 8.
    Avx2,
    /// x86-64 AVX-512F, K = 16.
    Avx512,
    /// aarch64 NEON, K = 4.
    Neon,
}

impl Isa {
    pub const ALL: [Isa; 5] = [Isa::Scalar, Isa::Sse2, Isa::Avx2, Isa::Avx512, Isa::Neon];

    /// The widest instruction set this CPU has (detected once per process).
    pub fn detect() -> Isa {
        static BEST: OnceLock<Isa> = OnceLock::new();
        *BEST.get_or_init(|| {
            for isa in [Isa::Avx512, Isa::Avx2, Isa::Sse2, Isa::Neon] {
                if isa.is_available() {
                    return isa;
                }
            }
            Isa::Scalar
        })
    }

    /// Whether this CPU can run `self`.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => simd::avx2::available(),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => simd::avx512::available(),
            #[cfg(target_arch = "aarch64")]
            Isa::Neon => true,
            #[allow(unreachable_patterns)]
            _ => false,
        }
    }

    /// Every instruction set this CPU can run, narrowest first.
    pub fn available() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.is_available()).collect()
    }

    /// K: rays per packet.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Scalar | Isa::Avx2 => 8,
            Isa::Sse2 | Isa::Neon => 4,
            Isa::Avx512 => 16,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Scalar => "scalar",
            Isa::Sse2 => "sse2",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512f",
            Isa::Neon => "neon",
        }
    }

    /// The screen block one camera packet covers (width, height): 2×2, 4×2 or 4×4 pixels.
    pub fn block(self) -> (u32, u32) {
        match self.lanes() {
            4 => (2, 2),
            8 => (4, 2),
            _ => (4, 4),
        }
    }

    /// `self` if this CPU has it, else the detected one (so a forced choice can never fault).
    pub fn or_detected(self) -> Isa {
        if self.is_available() {
            self
        } else {
            Isa::detect()
        }
    }
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (K = {})", self.name(), self.lanes())
    }
}

/// Where per-ray counters go: `counts[i]` for ray `i`, or nowhere.
pub type RayCounts<'a> = Option<&'a mut [TraversalCounts]>;

/// Generic batch loops, instantiated per backend below.
mod batch {
    use super::*;
    use crate::accel::packet::simd::Backend;
    use crate::accel::packet::traverse::{intersect_packet, occluded_packet, Traversal};

    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub unsafe fn intersect<B: Backend<K>, const K: usize, const COUNT: bool>(
        scene: &SceneBvh,
        rays: &[Ray],
        groups: &[u32],
        hits: &mut [Hit],
        counts: &mut [TraversalCounts],
        stats: &mut PacketStats,
        totals: &mut TraversalCounts64,
        tuning: Tuning,
    ) {
        let mut tr = Traversal::<K>::new(scene, tuning);
        let mut out = HitPacket::<K>::default();
        // Plain loops, no closures: a closure's body is a function of its own, compiled without the
        // entry point's target features, and the SIMD intrinsics inlined into it would become calls.
        for (start, end) in packet_ranges::<K>(rays.len(), groups) {
            let (packet, mask) = RayPacket::<K>::from_rays(&rays[start..end]);
            intersect_packet::<B, K, COUNT>(scene, &packet, &mut out, &mut tr, mask);
            for i in 0..end - start {
                hits[start + i] = out.get(i);
                if COUNT {
                    counts[start + i] = tr.lane_counts[i];
                }
            }
        }
        *stats += tr.stats;
        *totals += tr.totals;
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub unsafe fn occluded<B: Backend<K>, const K: usize, const COUNT: bool, S: RaySource + ?Sized>(
        scene: &SceneBvh,
        rays: &S,
        order: &[u32],
        visible: &mut [bool],
        counts: &mut [TraversalCounts],
        stats: &mut PacketStats,
        totals: &mut TraversalCounts64,
        tuning: Tuning,
    ) {
        let mut tr = Traversal::<K>::new(scene, tuning);
        for chunk in order.chunks(K) {
            let mut packet = RayPacket::<K>::default();
            for (lane, &i) in chunk.iter().enumerate() {
                packet.set(lane, &rays.ray_at(i as usize));
            }
            let blocked = occluded_packet::<B, K, COUNT>(scene, &packet, &mut tr, first_lanes(chunk.len()));
            for (lane, &i) in chunk.iter().enumerate() {
                visible[i as usize] = blocked >> lane & 1 == 0;
                if COUNT {
                    counts[i as usize] = tr.lane_counts[lane];
                }
            }
        }
        *stats += tr.stats;
        *totals += tr.totals;
    }

    /// The packets of a batch: each group `groups[j]..groups[j+1]` (the last ends at `n`) split into
    /// runs of at most K; with no groups, runs of K.
    pub fn packet_ranges<const K: usize>(n: usize, groups: &[u32]) -> Vec<(usize, usize)> {
        let mut out = Vec::with_capacity(n / K + groups.len() + 1);
        if groups.is_empty() {
            for s in (0..n).step_by(K) {
                out.push((s, (s + K).min(n)));
            }
            return out;
        }
        for (j, &g) in groups.iter().enumerate() {
            let end = groups.get(j + 1).map_or(n, |&e| e as usize);
            let mut s = g as usize;
            while s < end {
                let e = (s + K).min(end);
                out.push((s, e));
                s = e;
            }
        }
        out
    }
}

/// Declares the `#[target_feature]` entry points of one backend: the whole traversal is inlined into
/// them and compiled for that instruction set (see [`simd`] for why this is done at run time).
macro_rules! entry_points {
    ($name:ident, $backend:ty, $k:expr, $($feature:tt)*) => {
        mod $name {
            use super::*;
            $($feature)*
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn intersect(scene: &SceneBvh, rays: &[Ray], groups: &[u32], hits: &mut [Hit], counts: RayCounts, stats: &mut PacketStats, totals: &mut TraversalCounts64, tuning: Tuning) {
                match counts {
                    Some(c) => batch::intersect::<$backend, $k, true>(scene, rays, groups, hits, c, stats, totals, tuning),
                    None => batch::intersect::<$backend, $k, false>(scene, rays, groups, hits, &mut [], stats, totals, tuning),
                }
            }
            $($feature)*
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn occluded<S: RaySource + ?Sized>(scene: &SceneBvh, rays: &S, order: &[u32], visible: &mut [bool], counts: RayCounts, stats: &mut PacketStats, totals: &mut TraversalCounts64, tuning: Tuning) {
                match counts {
                    Some(c) => batch::occluded::<$backend, $k, true, S>(scene, rays, order, visible, c, stats, totals, tuning),
                    None => batch::occluded::<$backend, $k, false, S>(scene, rays, order, visible, &mut [], stats, totals, tuning),
                }
            }
        }
    };
}

entry_points!(scalar_entry, simd::scalar::Scalar, 8,);
#[cfg(target_arch = "x86_64")]
entry_points!(sse2_entry, simd::sse::Sse, 4,);
#[cfg(target_arch = "x86_64")]
entry_points!(avx2_entry, simd::avx2::Avx2, 8, #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]);
#[cfg(target_arch = "x86_64")]
entry_points!(avx512_entry, simd::avx512::Avx512, 16, #[target_feature(enable = "avx512f,bmi1,bmi2,lzcnt,popcnt")]);
#[cfg(target_arch = "aarch64")]
entry_points!(neon_entry, simd::neon::Neon, 4,);

/// Closest hits of `rays` with packets of `isa`'s width: the rays of each group
/// `groups[j]..groups[j+1]` (a screen block; the last group ends at `rays.len()`) form one packet, or
/// several when a group is wider than K; with no groups, every K consecutive rays do. Writes
/// `hits[i]` for every ray; when `counts` is given (a counting pass), also `counts[i]`, and adds to
/// `stats` and `totals`, which are left untouched otherwise. Hits equal [`SceneBvh::intersect`]'s.
#[allow(clippy::too_many_arguments)]
pub fn intersect_rays(
    isa: Isa,
    scene: &SceneBvh,
    rays: &[Ray],
    groups: &[u32],
    hits: &mut [Hit],
    counts: RayCounts,
    stats: &mut PacketStats,
    totals: &mut TraversalCounts64,
    tuning: Tuning,
) {
    assert_eq!(hits.len(), rays.len());
    if let Some(c) = &counts {
        assert_eq!(c.len(), rays.len());
    }
    // SAFETY: `or_detected` only returns instruction sets this CPU has.
    unsafe {
        match isa.or_detected() {
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => sse2_entry::intersect(scene, rays, groups, hits, counts, stats, totals, tuning),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => avx2_entry::intersect(scene, rays, groups, hits, counts, stats, totals, tuning),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => avx512_entry::intersect(scene, rays, groups, hits, counts, stats, totals, tuning),
            #[cfg(target_arch = "aarch64")]
            Isa::Neon => neon_entry::intersect(scene, rays, groups, hits, counts, stats, totals, tuning),
            _ => scalar_entry::intersect(scene, rays, groups, hits, counts, stats, totals, tuning),
        }
    }
}

/// Occlusion of the rays `order[..]` (a shadow-ray stream or any [`RaySource`]) in packets of K
/// consecutive entries of `order`: writes `visible[i]` for each `i` in `order`; when `counts` is
/// given, also `counts[i]`, and adds to `stats` and `totals` (as [`intersect_rays`]). Results equal
/// [`SceneBvh::occluded`]'s.
#[allow(clippy::too_many_arguments)]
pub fn occluded_rays<S: RaySource + ?Sized>(
    isa: Isa,
    scene: &SceneBvh,
    rays: &S,
    order: &[u32],
    visible: &mut [bool],
    counts: RayCounts,
    stats: &mut PacketStats,
    totals: &mut TraversalCounts64,
    tuning: Tuning,
) {
    assert!(visible.len() >= rays.ray_count());
    // SAFETY: as in `intersect_rays`.
    unsafe {
        match isa.or_detected() {
            #[cfg(target_arch = "x86_64")]
            Isa::Sse2 => sse2_entry::occluded(scene, rays, order, visible, counts, stats, totals, tuning),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => avx2_entry::occluded(scene, rays, order, visible, counts, stats, totals, tuning),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => avx512_entry::occluded(scene, rays, order, visible, counts, stats, totals, tuning),
            #[cfg(target_arch = "aarch64")]
            Isa::Neon => neon_entry::occluded(scene, rays, order, visible, counts, stats, totals, tuning),
            _ => scalar_entry::occluded(scene, rays, order, visible, counts, stats, totals, tuning),
        }
    }
}
