//! The lane backends of the packet tracer and the kernels written once over them: the slab test of
//! one box against K rays ([`intersect_box_lanes`]) and the watertight triangle test of one triangle
//! against K rays ([`intersect_triangle_lanes`]), with its forms for leaf blocks (one block triangle
//! against K rays, K / 4 rays against a block's 4 triangles, one ray against 4 triangles, and one ray
//! against two blocks' 8 triangles on 8-lane backends ([`PairBackend`])).
//!
//! | backend | K | built on | chosen when |
//! |---|---|---|---|
//! | [`scalar::Scalar`] | any | plain `[f32; K]` loops | always built: the oracle in tests, the fallback on other CPUs |
//! | [`sse::Sse`] | 4 | SSE2 (`x86_64` baseline) | x86-64 without AVX2 |
//! | [`avx2::Avx2`] | 8 | AVX + AVX2 | detected at run time |
//! | [`avx512::Avx512`] | 16 | AVX-512F | detected at run time |
//! | [`neon::Neon`] | 4 | NEON (`aarch64` baseline) | every aarch64 CPU |
//!
//! **Why run-time dispatch.** A release binary of raylit must run on any x86-64 CPU, so it cannot be
//! compiled with `-C target-cpu=native` or `target-feature=+avx2`. Instead the AVX2 and AVX-512 entry
//! points are `#[target_feature(enable = ...)]` functions, chosen once per process with
//! `is_x86_feature_detected!` ([`super::Isa::detect`]). Every backend method and every kernel here is
//! `#[inline(always)]`, so that the whole traversal is inlined into that entry point and compiled with
//! its instruction set (an intrinsic that is not inlined would be a function call per operation).
//!
//! **Exactness.** The kernels perform exactly the f32 operations of [`crate::accel::intersect`], in the same
//! order: no FMA, true IEEE division (never `rcp`), the f64 re-evaluation of the edge functions done per
//! lane in scalar code. `min`/`max` follow the x86 rule (`a < b ? a : b`), which equals `f32::min`/`max`
//! for non-NaN inputs; the traversal only feeds lanes whose rays are finite, which keeps NaN out of the
//! box test, and in the triangle test a NaN always ends in a NaN `t` that both versions reject.

use glam::Vec3;

use crate::accel::intersect::BOX_FAR_PAD;
use crate::accel::ray::gamma;

pub mod scalar;
#[cfg(target_arch = "x86_64")]
pub mod sse;
#[cfg(target_arch = "x86_64")]
pub mod avx2;
#[cfg(target_arch = "x86_64")]
pub mod avx512;
#[cfg(target_arch = "aarch64")]
pub mod neon;

/// K lanes of f32 arithmetic. All methods are `unsafe` because the x86 backends may only run on CPUs
/// that have their instruction set (checked once by [`super::Isa::detect`]); they have no other
/// precondition. `M` is a lane mask in the backend's own form; [`Backend::bits`] turns it into the
/// packet's bitmask (bit `i` = lane `i`).
pub trait Backend<const K: usize>: Copy + Default + 'static {
    type F: Copy;
    type M: Copy;
    /// Instruction set, as reported by benchmarks and the profiler.
    const NAME: &'static str;

    unsafe fn splat(x: f32) -> Self::F;
    unsafe fn load(a: &[f32; K]) -> Self::F;
    unsafe fn store(a: &mut [f32; K], v: Self::F);
    unsafe fn add(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn sub(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn mul(a: Self::F, b: Self::F) -> Self::F;
    /// IEEE division, correctly rounded.
    unsafe fn div(a: Self::F, b: Self::F) -> Self::F;
    /// IEEE square root, correctly rounded.
    unsafe fn sqrt(a: Self::F) -> Self::F;
    /// `a < b ? a : b` per lane.
    unsafe fn min(a: Self::F, b: Self::F) -> Self::F;
    /// `a > b ? a : b` per lane.
    unsafe fn max(a: Self::F, b: Self::F) -> Self::F;
    unsafe fn abs(a: Self::F) -> Self::F;
    /// `mag`'s magnitude with `sign`'s sign bit (`f32::copysign`).
    unsafe fn copysign(mag: Self::F, sign: Self::F) -> Self::F;
    /// Ordered comparisons (false when either side is NaN).
    unsafe fn lt(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn le(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn gt(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn eq(a: Self::F, b: Self::F) -> Self::M;
    unsafe fn or(a: Self::M, b: Self::M) -> Self::M;
    unsafe fn and(a: Self::M, b: Self::M) -> Self::M;
    unsafe fn bits(m: Self::M) -> u32;
    unsafe fn from_bits(bits: u32) -> Self::M;
    /// `m ? a : b` per lane.
    unsafe fn select(m: Self::M, a: Self::F, b: Self::F) -> Self::F;
    /// A lane permutation in the backend's own form ([`Backend::permute`]).
    type I: Copy;
    /// The permutation of group `g` of [`intersect_block_grouped`]: lane `4·j + i` (`i < 4`) reads the
    /// lane of the `(K/4·g + j)`-th set bit of `active` (lane 0 past the last one).
    unsafe fn group_index(active: u32, g: usize) -> Self::I;
    /// Lane `i` of the result is lane `from[i]` of `v`.
    unsafe fn permute(v: Self::F, from: Self::I) -> Self::F;
    /// The four values of `a` repeated across the lanes: lane `i` gets `a[i % 4]`.
    unsafe fn repeat4(a: &[f32; 4]) -> Self::F;

    /// Lane `i` gets `x`, `y` and `z` of `base[index[i]]`: K vectors in structure-of-arrays form.
    ///
    /// # Safety
    /// Every `base + index[i]` must point into one allocation of `[f32; 3]`s.
    #[inline(always)]
    unsafe fn gather3(base: *const [f32; 3], index: &[usize; K]) -> [Self::F; 3] {
        let v = index.map(|i| *base.add(i));
        [Self::load(&v.map(|p| p[0])), Self::load(&v.map(|p| p[1])), Self::load(&v.map(|p| p[2]))]
    }

    /// [`cross_scale`] per lane.
    #[inline(always)]
    unsafe fn cross_scale(m: Self::F) -> Self::F {
        let mut a = [0.0; K];
        Self::store(&mut a, m);
        Self::load(&a.map(cross_scale))
    }

    /// Writes the K vectors `v` (by axis) as K consecutive `[x, y, z]` at `out`.
    ///
    /// # Safety
    /// `out` must be valid for writes of K `[f32; 3]`s.
    #[inline(always)]
    unsafe fn store_interleaved(v: &[Self::F; 3], out: *mut [f32; 3]) {
        let mut a = [[0.0; K]; 3];
        for (a, v) in a.iter_mut().zip(v) {
            Self::store(a, *v);
        }
        let [x, y, z] = a;
        for (i, ((x, y), z)) in x.into_iter().zip(y).zip(z).enumerate() {
            out.add(i).write([x, y, z]);
        }
    }

    /// [`nudge`] per lane.
    #[inline(always)]
    unsafe fn nudge(x: Self::F, direction: Self::F) -> Self::F {
        let (mut a, mut d) = ([0.0; K], [0.0; K]);
        Self::store(&mut a, x);
        Self::store(&mut d, direction);
        for (a, d) in a.iter_mut().zip(d) {
            *a = nudge(*a, d);
        }
        Self::load(&a)
    }
}

/// `x` one step toward the sign of `direction`: `x.next_up()` where `direction > 0`, `x.next_down()`
/// where `direction < 0`, `x` itself where `direction` is zero or NaN (the last step of pbrt-v4's
/// `OffsetRayOrigin`, §6.8.6).
#[inline(always)]
pub fn nudge(x: f32, direction: f32) -> f32 {
    if direction > 0.0 {
        x.next_up()
    } else if direction < 0.0 {
        x.next_down()
    } else {
        x
    }
}

/// The power of two `k` that `crate::shade::surface::scaled_cross` scales two edges by, for the
/// largest magnitude `m` of their coordinates: it brings a normal `m` into [1, 2), except that the
/// largest finite values are scaled by 2⁻¹²⁶ (into [2, 4)) and subnormal ones by 2¹²⁷; 1 for zero,
/// infinite or NaN `m`.
#[inline(always)]
pub fn cross_scale(m: f32) -> f32 {
    let exponent = (m.to_bits() >> 23) & 0xff;
    if exponent == 0xff || m == 0.0 {
        1.0
    } else {
        f32::from_bits(254u32.saturating_sub(exponent).max(1) << 23)
    }
}

/// [`Backend::permute`] through memory, for 4-lane backends without a variable permute (a group is
/// one ray there: the permutation is a broadcast of one lane).
#[inline(always)]
pub unsafe fn permute_through_memory<B: Backend<4>>(v: B::F, from: [u32; 4]) -> B::F {
    let mut a = [0f32; 4];
    B::store(&mut a, v);
    B::load(&[a[from[0] as usize & 3], a[from[1] as usize & 3], a[from[2] as usize & 3], a[from[3] as usize & 3]])
}

/// [`Backend::group_index`] in plain code, for backends without a lane compress.
#[inline(always)]
pub fn group_lanes<const K: usize>(active: u32, g: usize) -> [u32; K] {
    let per = K / 4;
    let mut bits = active;
    for _ in 0..per * g {
        bits &= bits.wrapping_sub(1);
    }
    let mut from = [0u32; K];
    for j in 0..per {
        if bits == 0 {
            break;
        }
        let lane = bits.trailing_zeros();
        bits &= bits - 1;
        from[4 * j..4 * j + 4].fill(lane);
    }
    from
}

/// Asks for the `lines` 64-byte cache lines from `p` on to be loaded into cache (a hint; no-op where
/// the target has no stable prefetch instruction). Used on the children a traversal is about to visit:
/// large trees are bound by the latency of node loads.
#[inline(always)]
pub fn prefetch<T>(p: *const T, lines: usize) {
    #[cfg(target_arch = "x86_64")]
    for l in 0..lines {
        // SAFETY: a prefetch never faults, whatever the address.
        unsafe { std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((p as *const i8).wrapping_add(64 * l)) }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, lines);
}

/// The lanes selected by `mask` get `new`, the others keep what `dst` holds.
#[inline(always)]
pub unsafe fn store_masked<B: Backend<K>, const K: usize>(dst: &mut [f32; K], new: B::F, mask: u32) {
    let old = B::load(dst);
    B::store(dst, B::select(B::from_bits(mask), new, old));
}

/// The per-lane ray data the box test reads, held in registers for a whole traversal.
#[derive(Clone, Copy)]
pub struct BoxRays<F> {
    pub ox: F,
    pub oy: F,
    pub oz: F,
    pub ix: F,
    pub iy: F,
    pub iz: F,
    pub t_min: F,
    /// Per axis, whether the direction is negative, when that is the same in every lane the box test
    /// is given (`None` when the lanes differ on some axis, or a lane's values are not finite).
    pub signs: Option<[bool; 3]>,
}

/// Slab test of the box `[lo, hi]` against the lanes in `mask`, with the far distance capped per lane by
/// `t_max`: [`crate::accel::intersect::intersect_box`], operation for operation. Returns the lanes that hit
/// (a subset of `mask`) and every lane's entry distance (meaningful in the hit lanes only).
#[inline(always)]
pub unsafe fn intersect_box_lanes<B: Backend<K>, const K: usize>(
    r: &BoxRays<B::F>,
    lo: Vec3,
    hi: Vec3,
    t_max: B::F,
    mask: u32,
) -> (u32, B::F) {
    let lo = [B::splat(lo.x), B::splat(lo.y), B::splat(lo.z)];
    let hi = [B::splat(hi.x), B::splat(hi.y), B::splat(hi.z)];
    slab::<B, K>(r, lo, hi, t_max, mask)
}

/// The slab test with one box per lane (`lo[axis]`, `hi[axis]`): one ray against the N children of a
/// [`crate::accel::wide_bvh::WideNode`] when `r` holds that ray in every lane, K rays against one box when the
/// box is splatted ([`intersect_box_lanes`]). Same operations as [`crate::accel::intersect::intersect_box`],
/// except that when every lane's direction has the same sign on each axis (`r.signs`) the near and far
/// planes are chosen once instead of by a `min` and a `max` per axis (Williams et al., "An efficient
/// and robust ray–box intersection algorithm", JGT 2005). That gives the same hits and entry distances:
/// with `inv > 0`, `lo ≤ hi` gives `(lo − o)·inv ≤ (hi − o)·inv` because IEEE rounding is monotonic,
/// so `min` and `max` return those two (mirrored for `inv < 0`; a reciprocal is never zero, and with
/// finite rays no NaN arises). Only a zero's sign may differ, and entry distances are only ever
/// compared. Measured side by side (1 thread, peers' scenes): single rays 3–9 % faster, packets 1–3 %.
#[inline(always)]
pub unsafe fn slab<B: Backend<K>, const K: usize>(
    r: &BoxRays<B::F>,
    lo: [B::F; 3],
    hi: [B::F; 3],
    t_max: B::F,
    mask: u32,
) -> (u32, B::F) {
    let (near, far) = match r.signs {
        Some([nx, ny, nz]) => {
            let (near_x, far_x) = if nx { (hi[0], lo[0]) } else { (lo[0], hi[0]) };
            let (near_y, far_y) = if ny { (hi[1], lo[1]) } else { (lo[1], hi[1]) };
            let (near_z, far_z) = if nz { (hi[2], lo[2]) } else { (lo[2], hi[2]) };
            return slab_ordered::<B, K>(r, [near_x, near_y, near_z], [far_x, far_y, far_z], t_max, mask);
        }
        None => {
            let t0x = B::mul(B::sub(lo[0], r.ox), r.ix);
            let t0y = B::mul(B::sub(lo[1], r.oy), r.iy);
            let t0z = B::mul(B::sub(lo[2], r.oz), r.iz);
            let t1x = B::mul(B::sub(hi[0], r.ox), r.ix);
            let t1y = B::mul(B::sub(hi[1], r.oy), r.iy);
            let t1z = B::mul(B::sub(hi[2], r.oz), r.iz);
            ((B::min(t0x, t1x), B::min(t0y, t1y), B::min(t0z, t1z)), (B::max(t0x, t1x), B::max(t0y, t1y), B::max(t0z, t1z)))
        }
    };
    let t_near = B::max(B::max(B::max(near.0, near.1), near.2), r.t_min);
    let t_far = B::min(B::mul(B::min(B::min(far.0, far.1), far.2), B::splat(BOX_FAR_PAD)), t_max);
    (B::bits(B::le(t_near, t_far)) & mask, t_near)
}

/// [`slab`] when every lane's direction has the signs `r.signs`, given each axis's planes already in
/// the order the ray meets them (`near[axis]` = the `hi` plane where the direction is negative, else
/// `lo`): the same operations as `slab`'s signed branch, so the same hits and entry distances. Callers
/// that can pick the planes by address (a node's `lo` or `hi` row) save the selects and branches.
#[inline(always)]
pub unsafe fn slab_ordered<B: Backend<K>, const K: usize>(r: &BoxRays<B::F>, near: [B::F; 3], far: [B::F; 3], t_max: B::F, mask: u32) -> (u32, B::F) {
    let (nx, ny, nz) = (B::mul(B::sub(near[0], r.ox), r.ix), B::mul(B::sub(near[1], r.oy), r.iy), B::mul(B::sub(near[2], r.oz), r.iz));
    let (fx, fy, fz) = (B::mul(B::sub(far[0], r.ox), r.ix), B::mul(B::sub(far[1], r.oy), r.iy), B::mul(B::sub(far[2], r.oz), r.iz));
    let t_near = B::max(B::max(B::max(nx, ny), nz), r.t_min);
    let t_far = B::min(B::mul(B::min(B::min(fx, fy), fz), B::splat(BOX_FAR_PAD)), t_max);
    (B::bits(B::le(t_near, t_far)) & mask, t_near)
}

/// The per-lane ray data the triangle test reads: the origin permuted by each lane's shear axes
/// (`okx = origin[kx]`, ...), the shear constants, `t_min`, and the axis choice itself.
#[derive(Clone, Copy)]
pub struct TriangleRays<B: Backend<K>, const K: usize> {
    pub okx: B::F,
    pub oky: B::F,
    pub okz: B::F,
    pub sx: B::F,
    pub sy: B::F,
    pub sz: B::F,
    pub t_min: B::F,
    pub axes: Axes<B, K>,
}

/// Which vertex coordinate each lane reads as its sheared x, y and z.
#[derive(Clone, Copy)]
pub enum Axes<B: Backend<K>, const K: usize> {
    /// Every lane has the same permutation `[kx, ky, kz]` (the common case for coherent rays).
    Uniform([usize; 3]),
    /// Lane masks `(axis == 0, axis == 1)` for kx, ky and kz.
    PerLane([(B::M, B::M); 3]),
}

impl<B: Backend<K>, const K: usize> Axes<B, K> {
    /// The coordinates `(p[kx], p[ky], p[kz])` of a vertex, per lane.
    #[inline(always)]
    unsafe fn permute(&self, p: Vec3) -> (B::F, B::F, B::F) {
        match self {
            Axes::Uniform([kx, ky, kz]) => (B::splat(p[*kx]), B::splat(p[*ky]), B::splat(p[*kz])),
            Axes::PerLane(m) => {
                let (x, y, z) = (B::splat(p.x), B::splat(p.y), B::splat(p.z));
                (pick::<B, K>(m[0], x, y, z), pick::<B, K>(m[1], x, y, z), pick::<B, K>(m[2], x, y, z))
            }
        }
    }

    /// [`Axes::permute`] of vertex `j` of triangle `t` of a block, read straight from the block (one
    /// broadcast load per coordinate, no detour through a `Vec3`).
    #[inline(always)]
    unsafe fn permute_block(&self, block: &crate::accel::wide_bvh::Triangle4, j: usize, t: usize) -> (B::F, B::F, B::F) {
        let v = &block.v[j];
        match self {
            Axes::Uniform([kx, ky, kz]) => (B::splat(v[*kx][t]), B::splat(v[*ky][t]), B::splat(v[*kz][t])),
            Axes::PerLane(m) => {
                let (x, y, z) = (B::splat(v[0][t]), B::splat(v[1][t]), B::splat(v[2][t]));
                (pick::<B, K>(m[0], x, y, z), pick::<B, K>(m[1], x, y, z), pick::<B, K>(m[2], x, y, z))
            }
        }
    }
}

/// `x`, `y` or `z` per lane, by the masks `(axis == 0, axis == 1)`.
///
/// No closures anywhere in the kernels: a closure is a function of its own, compiled without the
/// `#[target_feature]`s of the entry point it ends up in, so the intrinsics inlined into it would
/// become calls (measured: this made packet primary rays 2.6× slower than single rays).
#[inline(always)]
unsafe fn pick<B: Backend<K>, const K: usize>((is0, is1): (B::M, B::M), x: B::F, y: B::F, z: B::F) -> B::F {
    B::select(is0, x, B::select(is1, y, z))
}

#[inline(always)]
unsafe fn clamped_reciprocal<B: Backend<K>, const K: usize>(d: B::F) -> B::F {
    let min_d = B::splat(crate::accel::intersect::MIN_DIRECTION_COMPONENT);
    B::div(B::splat(1.0), B::select(B::lt(B::abs(d), min_d), B::copysign(min_d, d), d))
}

/// All-ones where `v` is finite (`v - v` is NaN for ±inf and NaN).
#[inline(always)]
unsafe fn is_finite<B: Backend<K>, const K: usize>(v: B::F) -> B::M {
    B::eq(B::sub(v, v), B::splat(0.0))
}

/// Per-lane results of [`intersect_triangle_lanes`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct TriangleHitLanes<const K: usize> {
    pub t: [f32; K],
    pub u: [f32; K],
    pub v: [f32; K],
}

impl<const K: usize> Default for TriangleHitLanes<K> {
    fn default() -> Self {
        Self { t: [0.0; K], u: [0.0; K], v: [0.0; K] }
    }
}

/// Watertight test of the triangle `(p0, p1, p2)` against the lanes in `mask`, each with its own upper
/// limit `t_max`: [`crate::accel::intersect::intersect_triangle`], operation for operation. Returns the lanes
/// that hit; only those lanes of `out` are written.
#[inline(always)]
pub unsafe fn intersect_triangle_lanes<B: Backend<K>, const K: usize>(
    r: &TriangleRays<B, K>,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
    t_max: B::F,
    out: &mut TriangleHitLanes<K>,
    mask: u32,
) -> u32 {
    // p[kx], p[ky], p[kz] per lane, by the lane's axes.
    let (p0, p1, p2) = (r.axes.permute(p0), r.axes.permute(p1), r.axes.permute(p2));
    watertight::<B, K>(r, p0, p1, p2, t_max, Some(out), mask)
}

/// [`intersect_triangle_lanes`] for triangle `t` of a leaf block, writing hits to `out` when given
/// (occlusion passes `None`).
#[inline(always)]
pub unsafe fn intersect_block_triangle_lanes<B: Backend<K>, const K: usize>(
    r: &TriangleRays<B, K>,
    block: &crate::accel::wide_bvh::Triangle4,
    t: usize,
    t_max: B::F,
    out: Option<&mut TriangleHitLanes<K>>,
    mask: u32,
) -> u32 {
    let (p0, p1, p2) = (r.axes.permute_block(block, 0, t), r.axes.permute_block(block, 1, t), r.axes.permute_block(block, 2, t));
    watertight::<B, K>(r, p0, p1, p2, t_max, out, mask)
}

/// One ray (the same in every lane of `r`, whose axes are [`Axes::Uniform`] `k`) against the M = 4
/// triangles of a [`crate::accel::wide_bvh::Triangle4`] block, one per lane: the same test, operation for
/// operation, so each lane's hit equals [`crate::accel::intersect::intersect_triangle`]'s for that triangle.
/// Hits are written to `out` when given (occlusion passes `None`).
#[inline(always)]
pub unsafe fn intersect_triangle4<B: Backend<4>>(
    r: &TriangleRays<B, 4>,
    k: [usize; 3],
    block: &crate::accel::wide_bvh::Triangle4,
    t_max: B::F,
    out: Option<&mut TriangleHitLanes<4>>,
    mask: u32,
) -> u32 {
    let p0 = block_vertex::<B>(block, 0, k);
    let p1 = block_vertex::<B>(block, 1, k);
    let p2 = block_vertex::<B>(block, 2, k);
    watertight::<B, 4>(r, p0, p1, p2, t_max, out, mask)
}

/// 8-lane backends that can fill their lanes from two 4-float halves in one step (two leaf blocks side
/// by side for [`intersect_triangle8`]).
pub trait PairBackend: Backend<8> {
    /// Lanes 0–3 from `lo`, lanes 4–7 from `hi`.
    unsafe fn load_pair(lo: &[f32; 4], hi: &[f32; 4]) -> Self::F;
}

/// One ray's [`TriangleRays`] in every lane: what [`intersect_triangle4`] and [`intersect_triangle8`]
/// read.
#[inline(always)]
pub unsafe fn single_ray_lanes<B: Backend<K>, const K: usize>(ray: &crate::accel::intersect::TraversalRay) -> TriangleRays<B, K> {
    let (o, s) = (ray.origin, ray.shear);
    let [kx, ky, kz] = ray.k;
    TriangleRays {
        okx: B::splat(o[kx]),
        oky: B::splat(o[ky]),
        okz: B::splat(o[kz]),
        sx: B::splat(s.x),
        sy: B::splat(s.y),
        sz: B::splat(s.z),
        t_min: B::splat(ray.t_min),
        axes: Axes::Uniform(ray.k),
    }
}

/// One ray (the same in every lane of `r`, axes [`Axes::Uniform`] `k`) against the 8 triangles of two
/// leaf blocks: lanes 0–3 are `a`'s triangles, lanes 4–7 `b`'s. Each lane gets the operations of
/// [`intersect_triangle4`] for its triangle, so the hits equal those of two 4-lane tests, bit for bit.
#[inline(always)]
pub unsafe fn intersect_triangle8<W: PairBackend>(
    r: &TriangleRays<W, 8>,
    k: [usize; 3],
    a: &crate::accel::wide_bvh::Triangle4,
    b: &crate::accel::wide_bvh::Triangle4,
    t_max: W::F,
    out: Option<&mut TriangleHitLanes<8>>,
    mask: u32,
) -> u32 {
    let (p0, p1, p2) = (pair_vertex::<W>(a, b, 0, k), pair_vertex::<W>(a, b, 1, k), pair_vertex::<W>(a, b, 2, k));
    watertight::<W, 8>(r, p0, p1, p2, t_max, out, mask)
}

/// Vertex `j` of the triangles of blocks `a` (lanes 0–3) and `b` (lanes 4–7), permuted by `k` (no
/// closure: see [`pick`]).
#[inline(always)]
unsafe fn pair_vertex<W: PairBackend>(a: &crate::accel::wide_bvh::Triangle4, b: &crate::accel::wide_bvh::Triangle4, j: usize, [kx, ky, kz]: [usize; 3]) -> (W::F, W::F, W::F) {
    (W::load_pair(&a.v[j][kx], &b.v[j][kx]), W::load_pair(&a.v[j][ky], &b.v[j][ky]), W::load_pair(&a.v[j][kz], &b.v[j][kz]))
}

/// Up to K / 4 rays against the M = 4 triangles of a leaf block in one test, for leaves that few lanes
/// reach: lane `4·j + i` pairs the ray of lane `from[4·j + i]` (the same for `i = 0..4`) with
/// triangle `i` of the block ([`Backend::group_index`] makes `from`). `r` holds the packet's rays with
/// [`Axes::Uniform`] `k`; `t_max` is per packet lane (permuted here like the rays). Each pair gets the
/// operations of [`intersect_triangle_lanes`] for its ray and triangle, so its hit is bit-identical to
/// that test's. Returns the pair lanes of `mask` that hit; writes those lanes of `out` when given. K
/// must be a multiple of 4.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub unsafe fn intersect_block_grouped<B: Backend<K>, const K: usize>(
    r: &TriangleRays<B, K>,
    k: [usize; 3],
    block: &crate::accel::wide_bvh::Triangle4,
    t_max: B::F,
    from: B::I,
    out: Option<&mut TriangleHitLanes<K>>,
    mask: u32,
) -> u32 {
    let g = TriangleRays::<B, K> {
        okx: B::permute(r.okx, from),
        oky: B::permute(r.oky, from),
        okz: B::permute(r.okz, from),
        sx: B::permute(r.sx, from),
        sy: B::permute(r.sy, from),
        sz: B::permute(r.sz, from),
        t_min: B::permute(r.t_min, from),
        axes: Axes::Uniform(k),
    };
    let (p0, p1, p2) = (repeat_vertex::<B, K>(block, 0, k), repeat_vertex::<B, K>(block, 1, k), repeat_vertex::<B, K>(block, 2, k));
    watertight::<B, K>(&g, p0, p1, p2, B::permute(t_max, from), out, mask)
}

/// Vertex `j` of the four triangles of a block, permuted by `k`, repeated in each group of four lanes.
#[inline(always)]
unsafe fn repeat_vertex<B: Backend<K>, const K: usize>(block: &crate::accel::wide_bvh::Triangle4, j: usize, [kx, ky, kz]: [usize; 3]) -> (B::F, B::F, B::F) {
    (B::repeat4(&block.v[j][kx]), B::repeat4(&block.v[j][ky]), B::repeat4(&block.v[j][kz]))
}

/// Vertex `j` of the four triangles of a block, permuted by `k` (no closure: see [`pick`]).
#[inline(always)]
unsafe fn block_vertex<B: Backend<4>>(block: &crate::accel::wide_bvh::Triangle4, j: usize, [kx, ky, kz]: [usize; 3]) -> (B::F, B::F, B::F) {
    (B::load(&block.v[j][kx]), B::load(&block.v[j][ky]), B::load(&block.v[j][kz]))
}

/// The watertight test on vertices already permuted by the lanes' axes (`(p[kx], p[ky], p[kz])`).
#[inline(always)]
unsafe fn watertight<B: Backend<K>, const K: usize>(
    r: &TriangleRays<B, K>,
    (p0x, p0y, p0z): (B::F, B::F, B::F),
    (p1x, p1y, p1z): (B::F, B::F, B::F),
    (p2x, p2y, p2z): (B::F, B::F, B::F),
    t_max: B::F,
    out: Option<&mut TriangleHitLanes<K>>,
    mask: u32,
) -> u32 {
    // a = p0 - origin, per permuted coordinate: the same values as a[kx], ... in the scalar test.
    let (akx, aky, akz) = (B::sub(p0x, r.okx), B::sub(p0y, r.oky), B::sub(p0z, r.okz));
    let (bkx, bky, bkz) = (B::sub(p1x, r.okx), B::sub(p1y, r.oky), B::sub(p1z, r.okz));
    let (ckx, cky, ckz) = (B::sub(p2x, r.okx), B::sub(p2y, r.oky), B::sub(p2z, r.okz));
    let ax = B::sub(akx, B::mul(r.sx, akz));
    let ay = B::sub(aky, B::mul(r.sy, akz));
    let bx = B::sub(bkx, B::mul(r.sx, bkz));
    let by = B::sub(bky, B::mul(r.sy, bkz));
    let cx = B::sub(ckx, B::mul(r.sx, ckz));
    let cy = B::sub(cky, B::mul(r.sy, ckz));
    let mut e0 = B::sub(B::mul(cx, by), B::mul(cy, bx));
    let mut e1 = B::sub(B::mul(ax, cy), B::mul(ay, cx));
    let mut e2 = B::sub(B::mul(bx, ay), B::mul(by, ax));
    let zero = B::splat(0.0);
    let exact_zero = B::bits(B::or(B::or(B::eq(e0, zero), B::eq(e1, zero)), B::eq(e2, zero))) & mask;
    if exact_zero != 0 {
        // An edge function is exactly zero in some lane: redo those lanes in f64, like the scalar test.
        let mut v = [[0f32; K]; 9];
        for (dst, src) in v.iter_mut().zip([ax, ay, bx, by, cx, cy, e0, e1, e2]) {
            B::store(dst, src);
        }
        let mut bits = exact_zero;
        while bits != 0 {
            let i = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let [ax, ay, bx, by, cx, cy] = [v[0][i], v[1][i], v[2][i], v[3][i], v[4][i], v[5][i]].map(|x| x as f64);
            v[6][i] = (cx * by - cy * bx) as f32;
            v[7][i] = (ax * cy - ay * cx) as f32;
            v[8][i] = (bx * ay - by * ax) as f32;
        }
        e0 = B::load(&v[6]);
        e1 = B::load(&v[7]);
        e2 = B::load(&v[8]);
    }
    let neg = B::or(B::or(B::lt(e0, zero), B::lt(e1, zero)), B::lt(e2, zero));
    let pos = B::or(B::or(B::gt(e0, zero), B::gt(e1, zero)), B::gt(e2, zero));
    let det = B::add(B::add(e0, e1), e2);
    let mut hit = mask & !B::bits(B::and(neg, pos)) & !B::bits(B::eq(det, zero));
    if hit == 0 {
        return 0;
    }
    let az = B::mul(r.sz, akz);
    let bz = B::mul(r.sz, bkz);
    let cz = B::mul(r.sz, ckz);
    let t_scaled = B::add(B::add(B::mul(e0, az), B::mul(e1, bz)), B::mul(e2, cz));
    let inv_det = B::div(B::splat(1.0), det);
    let t = B::mul(t_scaled, inv_det);
    hit &= B::bits(B::and(B::gt(t, r.t_min), B::lt(t, t_max)));
    if hit == 0 {
        return 0;
    }
    // The error bound of t (pbrt-v4 §6.8.7), as in the scalar test.
    let max_zt = B::max(B::max(B::abs(az), B::abs(bz)), B::abs(cz));
    let max_xt = B::max(B::max(B::abs(ax), B::abs(bx)), B::abs(cx));
    let max_yt = B::max(B::max(B::abs(ay), B::abs(by)), B::abs(cy));
    let delta_z = B::mul(B::splat(gamma(3)), max_zt);
    let delta_x = B::mul(B::splat(gamma(5)), B::add(max_xt, max_zt));
    let delta_y = B::mul(B::splat(gamma(5)), B::add(max_yt, max_zt));
    let delta_e = B::mul(
        B::splat(2.0),
        B::add(B::add(B::mul(B::mul(B::splat(gamma(2)), max_xt), max_yt), B::mul(delta_y, max_xt)), B::mul(delta_x, max_yt)),
    );
    let max_e = B::max(B::max(B::abs(e0), B::abs(e1)), B::abs(e2));
    let sum = B::add(
        B::add(B::mul(B::mul(B::splat(gamma(3)), max_e), max_zt), B::mul(delta_e, max_zt)),
        B::mul(delta_z, max_e),
    );
    let delta_t = B::mul(B::mul(B::splat(3.0), sum), B::abs(inv_det));
    hit &= !B::bits(B::le(t, delta_t));
    if hit == 0 {
        return 0;
    }
    if let Some(out) = out {
        store_masked::<B, K>(&mut out.t, t, hit);
        store_masked::<B, K>(&mut out.u, B::mul(e1, inv_det), hit);
        store_masked::<B, K>(&mut out.v, B::mul(e2, inv_det), hit);
    }
    hit
}

/// Everything the kernels need about K rays: [`BoxRays`] and [`TriangleRays`].
#[derive(Clone, Copy)]
pub struct PreparedRays<B: Backend<K>, const K: usize> {
    pub boxes: BoxRays<B::F>,
    pub triangles: TriangleRays<B, K>,
}

/// [`crate::accel::intersect::TraversalRay::new`] for K rays at once, with the same operations: shear axes,
/// shear constants and clamped reciprocals. Returns the prepared rays and the lanes of `mask` whose
/// precomputed values are all finite (origin, reciprocals, shear; `t_min` not NaN). Only those may be
/// given to the kernels; the caller traces the others with the single-ray code. The axis choice is
/// [`Axes::Uniform`] when every lane of that finite subset has the same one.
#[inline(always)]
pub unsafe fn prepare_rays<B: Backend<K>, const K: usize>(
    origin: [B::F; 3],
    direction: [B::F; 3],
    t_min: B::F,
    mask: u32,
) -> (PreparedRays<B, K>, u32) {
    let [ox, oy, oz] = origin;
    let [dx, dy, dz] = direction;
    let (ax, ay, az) = (B::abs(dx), B::abs(dy), B::abs(dz));
    let full = if K >= 32 { u32::MAX } else { (1u32 << K) - 1 };
    // kz: x when |x| >= |y| and |x| >= |z|, else y when |y| >= |z|, else z (intersect::shear_axes).
    let z0 = B::bits(B::and(B::le(ay, ax), B::le(az, ax)));
    let z1 = !z0 & B::bits(B::le(az, ay)) & full;
    let z2 = !z0 & !z1 & full;
    let (m_z0, m_z1) = (B::from_bits(z0), B::from_bits(z1));
    let dkz = B::select(m_z0, dx, B::select(m_z1, dy, dz));
    let n = B::bits(B::lt(dkz, B::splat(0.0)));
    // kx = kz+1, ky = kz+2 (mod 3), swapped when d[kz] < 0.
    let x0 = (z1 & n) | (z2 & !n);
    let x1 = (z0 & !n) | (z2 & n);
    let y0 = (z1 & !n) | (z2 & n);
    let y1 = (z0 & n) | (z2 & !n);
    let kx = (B::from_bits(x0), B::from_bits(x1));
    let ky = (B::from_bits(y0), B::from_bits(y1));
    let dkx = pick::<B, K>(kx, dx, dy, dz);
    let dky = pick::<B, K>(ky, dx, dy, dz);
    let one = B::splat(1.0);
    let sx = B::div(dkx, dkz);
    let sy = B::div(dky, dkz);
    let sz = B::div(one, dkz);
    let okx = pick::<B, K>(kx, ox, oy, oz);
    let oky = pick::<B, K>(ky, ox, oy, oz);
    let okz = B::select(m_z0, ox, B::select(m_z1, oy, oz));
    let (boxes, box_good) = prepare_box_rays::<B, K>(origin, direction, t_min, mask);
    let finite = is_finite::<B, K>;
    let good = box_good & B::bits(B::and(B::and(finite(sx), finite(sy)), finite(sz)));
    let uniform = |bits: u32| bits & good == 0 || bits & good == good; // integers only: no SIMD inside
    let axes = if good != 0 && uniform(z0) && uniform(z1) && uniform(n) {
        let lane = good.trailing_zeros();
        let (iz0, iz1, ineg) = (z0 >> lane & 1 != 0, z1 >> lane & 1 != 0, n >> lane & 1 != 0);
        let kz = if iz0 { 0 } else if iz1 { 1 } else { 2 };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if ineg {
            std::mem::swap(&mut kx, &mut ky);
        }
        Axes::Uniform([kx, ky, kz])
    } else {
        Axes::PerLane([kx, ky, (m_z0, m_z1)])
    };
    let mut boxes = boxes;
    if good != box_good {
        boxes.signs = box_signs::<B, K>(&boxes, good);
    }
    let prepared = PreparedRays { boxes, triangles: TriangleRays { okx, oky, okz, sx, sy, sz, t_min, axes } };
    (prepared, good)
}

/// The box-test half of [`prepare_rays`] (clamped reciprocals; what the top level needs): the rays and
/// the lanes of `mask` whose origin and reciprocals are finite and whose `t_min` is not NaN.
#[inline(always)]
pub unsafe fn prepare_box_rays<B: Backend<K>, const K: usize>(
    [ox, oy, oz]: [B::F; 3],
    [dx, dy, dz]: [B::F; 3],
    t_min: B::F,
    mask: u32,
) -> (BoxRays<B::F>, u32) {
    let (ix, iy, iz) = (clamped_reciprocal::<B, K>(dx), clamped_reciprocal::<B, K>(dy), clamped_reciprocal::<B, K>(dz));
    let finite = is_finite::<B, K>;
    let mut ok = B::and(B::and(finite(ox), finite(oy)), finite(oz));
    ok = B::and(ok, B::and(B::and(finite(ix), finite(iy)), finite(iz)));
    ok = B::and(ok, B::eq(t_min, t_min));
    let good = B::bits(ok) & mask;
    let mut boxes = BoxRays { ox, oy, oz, ix, iy, iz, t_min, signs: None };
    boxes.signs = box_signs::<B, K>(&boxes, good);
    (boxes, good)
}

/// [`BoxRays::signs`] for the lanes `good`.
#[inline(always)]
unsafe fn box_signs<B: Backend<K>, const K: usize>(r: &BoxRays<B::F>, good: u32) -> Option<[bool; 3]> {
    let zero = B::splat(0.0);
    let neg = [B::bits(B::lt(r.ix, zero)), B::bits(B::lt(r.iy, zero)), B::bits(B::lt(r.iz, zero))];
    let uniform = |bits: u32| bits & good == 0 || bits & good == good; // integers only: no SIMD inside
    (good != 0 && neg.iter().all(|&b| uniform(b))).then(|| neg.map(|b| b & good != 0))
}

/// The lanes of `mask` whose rays [`crate::accel::ray::Ray::is_traceable`] accepts, tested across the lanes:
/// finite origin and direction, a direction component of at least `f32::MIN_POSITIVE` in magnitude, and
/// `t_min ≤ t_max` with neither NaN.
#[inline(always)]
pub unsafe fn traceable_lanes<B: Backend<K>, const K: usize>(
    [ox, oy, oz]: [B::F; 3],
    [dx, dy, dz]: [B::F; 3],
    t_min: B::F,
    t_max: B::F,
    mask: u32,
) -> u32 {
    let finite = is_finite::<B, K>;
    let mut ok = B::and(B::and(finite(ox), finite(oy)), finite(oz));
    ok = B::and(ok, B::and(B::and(finite(dx), finite(dy)), finite(dz)));
    // Finite components, so the x86 max rule equals f32::max here.
    let largest = B::max(B::max(B::abs(dx), B::abs(dy)), B::abs(dz));
    ok = B::and(ok, B::le(B::splat(f32::MIN_POSITIVE), largest));
    ok = B::and(ok, B::and(B::eq(t_min, t_min), B::eq(t_max, t_max)));
    B::bits(ok) & !B::bits(B::gt(t_min, t_max)) & mask
}

/// `local_from_render` applied to K points (`translate`) or directions, as glam's
/// `Affine3A::transform_point3` / `transform_vector3` compute it: `((X·x + Y·y) + Z·z) + T` per
/// coordinate, so that lane `i` equals [`crate::accel::bvh::SceneBvh::local_ray`] bit for bit.
#[inline(always)]
pub unsafe fn transform_lanes<B: Backend<K>, const K: usize>(m: &glam::Affine3A, v: [B::F; 3], translate: bool) -> [B::F; 3] {
    let (xa, ya, za, t) = (m.matrix3.x_axis, m.matrix3.y_axis, m.matrix3.z_axis, m.translation);
    let mut out = v;
    for c in 0..3 {
        let s = B::add(B::add(B::mul(B::splat(xa[c]), v[0]), B::mul(B::splat(ya[c]), v[1])), B::mul(B::splat(za[c]), v[2]));
        out[c] = if translate { B::add(s, B::splat(t[c])) } else { s };
    }
    out
}

#[cfg(test)]
mod tests {
    //! Every backend against the scalar twin and against the scalar tests of `crate::accel::intersect`, on
    //! random packets with partly active masks; inactive lanes must come back untouched.
    use super::scalar::Scalar;
    use super::*;
    use crate::accel::intersect::{intersect_box, intersect_triangle, TraversalRay};
    use crate::accel::ray::Ray;
    use crate::testing::rng::Rng;

    const SENTINEL: f32 = -12345.0;

    fn random_ray(rng: &mut Rng) -> Ray {
        let o = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
        let mut d = rng.unit();
        // Some axis-aligned and near-axis directions, which exercise the clamped reciprocals.
        match rng.next_u64() % 8 {
            0 => d.x = 0.0,
            1 => d = Vec3::new(0.0, 0.0, -1.0),
            2 => d.y = 1e-20,
            _ => {}
        }
        Ray::new(o, d, rng.range(0.0, 0.1), if rng.f32() < 0.5 { f32::INFINITY } else { rng.range(0.5, 6.0) })
    }

    /// [`traceable_lanes`] against [`Ray::is_traceable`] on rays with NaN, infinite, zero and tiny
    /// components and reversed or NaN ranges.
    #[inline(always)]
    unsafe fn check_traceable<B: Backend<K>, const K: usize>(rng: &mut Rng) {
        let (mut yes, mut no) = (0, 0);
        let odd = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 0.0, -0.0, 1e-39, f32::MIN_POSITIVE, -f32::MIN_POSITIVE, f32::MAX, 1.0];
        for _ in 0..200 {
            let rays: Vec<Ray> = (0..K)
                .map(|_| {
                    let mut v = [rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(0.0, 1.0), rng.range(0.0, 9.0)];
                    if rng.f32() < 0.3 {
                        v[3..6].fill(if rng.f32() < 0.5 { 0.0 } else { 1e-39 });
                    }
                    for _ in 0..(rng.next_u64() % 3) {
                        let i = (rng.next_u64() % 8) as usize;
                        v[i] = odd[(rng.next_u64() % odd.len() as u64) as usize];
                    }
                    Ray::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]), v[6], v[7])
                })
                .collect();
            let arr = |f: &dyn Fn(&Ray) -> f32| -> [f32; K] { std::array::from_fn(|i| f(&rays[i])) };
            let mask = (rng.next_u64() as u32) & if K == 32 { u32::MAX } else { (1 << K) - 1 };
            let got = traceable_lanes::<B, K>(
                [B::load(&arr(&|r| r.origin.x)), B::load(&arr(&|r| r.origin.y)), B::load(&arr(&|r| r.origin.z))],
                [B::load(&arr(&|r| r.direction.x)), B::load(&arr(&|r| r.direction.y)), B::load(&arr(&|r| r.direction.z))],
                B::load(&arr(&|r| r.t_min)),
                B::load(&arr(&|r| r.t_max)),
                mask,
            );
            let want = (0..K).filter(|&i| mask >> i & 1 != 0 && rays[i].is_traceable()).fold(0u32, |m, i| m | 1 << i);
            assert_eq!(got, want, "{rays:?}");
            yes += want.count_ones();
            no += (mask & !want).count_ones();
        }
        assert!(yes >= 10 * K as u32 && no >= 10 * K as u32, "both kinds of lane: {yes} traceable, {no} not");
    }

    #[inline(always)]
    unsafe fn check<B: Backend<K>, const K: usize>(seed: u64) {
        let mut rng = Rng(seed);
        check_traceable::<B, K>(&mut rng);
        for round in 0..400 {
            let mut rays: Vec<Ray> = (0..K).map(|_| random_ray(&mut rng)).collect();
            // Every other round, all directions in the first ray's octant (zero components given its
            // sign too): the box test then picks its planes by sign instead of by min and max.
            let same_octant = round % 2 == 0;
            if same_octant {
                let s = rays[0].direction;
                for r in &mut rays {
                    let mut d = r.direction;
                    if round % 4 == 0 {
                        // z the largest component too: one shear permutation for every lane.
                        d = Vec3::new(d.x * 0.5, d.y * 0.5, 1.0);
                    }
                    r.direction = Vec3::new(d.x.abs().copysign(s.x), d.y.abs().copysign(s.y), d.z.abs().copysign(s.z));
                }
            }
            let tr: Vec<TraversalRay> = rays.iter().map(TraversalRay::new).collect();
            let mask = (rng.next_u64() as u32) & if K == 32 { u32::MAX } else { (1 << K) - 1 };
            let arr = |f: &dyn Fn(&Ray) -> f32| -> [f32; K] { std::array::from_fn(|i| f(&rays[i])) };
            let (ox, oy, oz) = (arr(&|r| r.origin.x), arr(&|r| r.origin.y), arr(&|r| r.origin.z));
            let (dx, dy, dz) = (arr(&|r| r.direction.x), arr(&|r| r.direction.y), arr(&|r| r.direction.z));
            let t_min = arr(&|r| r.t_min);
            let t_max = arr(&|r| r.t_max);
            let (p, good) = prepare_rays::<B, K>(
                [B::load(&ox), B::load(&oy), B::load(&oz)],
                [B::load(&dx), B::load(&dy), B::load(&dz)],
                B::load(&t_min),
                mask,
            );
            let (ps, good_s) = prepare_rays::<Scalar, K>([ox, oy, oz], [dx, dy, dz], t_min, mask);
            assert_eq!(good, good_s);
            assert_eq!(good, mask, "all random rays are finite");
            assert_eq!(p.boxes.signs, ps.boxes.signs);
            if same_octant && mask != 0 {
                assert!(p.boxes.signs.is_some(), "one octant: planes chosen by sign");
            }
            // The precomputation equals TraversalRay::new lane by lane.
            let mut tmp = [0f32; K];
            for (v, pick) in [
                (p.boxes.ix, 0usize),
                (p.boxes.iy, 1),
                (p.boxes.iz, 2),
                (p.triangles.sx, 3),
                (p.triangles.sy, 4),
                (p.triangles.sz, 5),
            ] {
                B::store(&mut tmp, v);
                for i in 0..K {
                    let want = [tr[i].inv_direction.x, tr[i].inv_direction.y, tr[i].inv_direction.z, tr[i].shear.x, tr[i].shear.y, tr[i].shear.z][pick];
                    assert_eq!(tmp[i].to_bits(), want.to_bits(), "lane {i} value {pick}");
                }
            }
            // Boxes.
            for _ in 0..8 {
                let a = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
                let b = a + Vec3::new(rng.range(0.0, 2.0), rng.range(0.0, 2.0), rng.range(0.0, 2.0)) * (round % 3) as f32;
                let (lo, hi) = (a.min(b), a.max(b));
                let (hit, t_near) = intersect_box_lanes::<B, K>(&p.boxes, lo, hi, B::load(&t_max), mask);
                let (hit_s, t_near_s) = intersect_box_lanes::<Scalar, K>(&ps.boxes, lo, hi, t_max, mask);
                assert_eq!(hit, hit_s);
                B::store(&mut tmp, t_near);
                for i in 0..K {
                    let want = intersect_box(lo, hi, tr[i].origin, tr[i].inv_direction, tr[i].t_min, tr[i].t_max);
                    assert_eq!(hit >> i & 1 != 0, mask >> i & 1 != 0 && want.is_some(), "box lane {i}");
                    if let Some(t) = want.filter(|_| mask >> i & 1 != 0) {
                        assert_eq!(tmp[i], t, "box entry lane {i}");
                        assert_eq!(tmp[i], t_near_s[i]);
                    }
                }
            }
            // Triangles, including ones through each ray's own origin region and shared vertices.
            for _ in 0..16 {
                let c = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
                let tri = [c + rng.unit() * 1.5, c + rng.unit() * 1.5, c + rng.unit() * 1.5];
                let mut out = TriangleHitLanes::<K> { t: [SENTINEL; K], u: [SENTINEL; K], v: [SENTINEL; K] };
                let mut out_s = out;
                let hit = intersect_triangle_lanes::<B, K>(&p.triangles, tri[0], tri[1], tri[2], B::load(&t_max), &mut out, mask);
                let hit_s = intersect_triangle_lanes::<Scalar, K>(&ps.triangles, tri[0], tri[1], tri[2], t_max, &mut out_s, mask);
                assert_eq!(hit, hit_s);
                // The same triangle read from a leaf block (lane 2 of 4), with and without hits written.
                let mut block = crate::accel::wide_bvh::Triangle4::default();
                for (j, v) in tri.iter().enumerate() {
                    for axis in 0..3 {
                        block.v[j][axis] = [rng.f32(), rng.f32(), v[axis], rng.f32()];
                    }
                }
                let mut out_b = TriangleHitLanes::<K> { t: [SENTINEL; K], u: [SENTINEL; K], v: [SENTINEL; K] };
                assert_eq!(hit, intersect_block_triangle_lanes::<B, K>(&p.triangles, &block, 2, B::load(&t_max), Some(&mut out_b), mask));
                assert_eq!(out_b, out);
                assert_eq!(hit, intersect_block_triangle_lanes::<B, K>(&p.triangles, &block, 2, B::load(&t_max), None, mask));
                assert_eq!(hit & !mask, 0);
                for (i, r) in tr.iter().enumerate() {
                    let want = intersect_triangle(r, tri[0], tri[1], tri[2], r.t_max);
                    let active = mask >> i & 1 != 0;
                    match want.filter(|_| active) {
                        Some(h) => {
                            assert!(hit >> i & 1 != 0, "lane {i} missed");
                            assert_eq!((out.t[i].to_bits(), out.u[i].to_bits(), out.v[i].to_bits()), (h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                        }
                        None => {
                            assert_eq!(hit >> i & 1, 0, "lane {i} hit");
                            // Untouched: lanes that did not hit keep what was there.
                            assert_eq!((out.t[i], out.u[i], out.v[i]), (SENTINEL, SENTINEL, SENTINEL), "lane {i} written");
                        }
                    }
                }
                assert_eq!(out, out_s);
            }
            if round % 4 == 0 && K.is_multiple_of(4) && mask != 0 {
                check_grouped::<B, K>(&mut rng, &p.triangles, &ps.triangles, &tr, t_max, mask);
            }
        }
    }

    /// [`intersect_block_grouped`] for every group of a random subset of lanes against a random block:
    /// each (lane, triangle) pair as [`intersect_triangle`] finds it, bit for bit; other lanes untouched.
    #[inline(always)]
    unsafe fn check_grouped<B: Backend<K>, const K: usize>(
        rng: &mut Rng,
        p: &TriangleRays<B, K>,
        ps: &TriangleRays<Scalar, K>,
        tr: &[TraversalRay],
        t_max: [f32; K],
        mask: u32,
    ) {
        let Axes::Uniform(k) = p.axes else { panic!("one octant with z largest: uniform axes") };
        let per = K / 4;
        for _ in 0..8 {
            let mut block = crate::accel::wide_bvh::Triangle4::default();
            let c = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
            let tris: [[Vec3; 3]; 4] = std::array::from_fn(|_| std::array::from_fn(|_| c + rng.unit() * 2.0));
            for (lane, tri) in tris.iter().enumerate() {
                for (j, v) in tri.iter().enumerate() {
                    for axis in 0..3 {
                        block.v[j][axis][lane] = v[axis];
                    }
                }
            }
            let valid = 1 + (rng.next_u64() % 15) as u32;
            let active = mask & rng.next_u64() as u32;
            let lanes: Vec<usize> = (0..K).filter(|&i| active >> i & 1 != 0).collect();
            for g in 0..lanes.len().div_ceil(per) {
                let here = &lanes[g * per..lanes.len().min(g * per + per)];
                let pairs = (0..here.len()).fold(0u32, |m, j| m | valid << (4 * j));
                let mut out = TriangleHitLanes::<K> { t: [SENTINEL; K], u: [SENTINEL; K], v: [SENTINEL; K] };
                let mut out_s = out;
                let hit = intersect_block_grouped::<B, K>(p, k, &block, B::load(&t_max), B::group_index(active, g), Some(&mut out), pairs);
                let hit_s = intersect_block_grouped::<Scalar, K>(ps, k, &block, t_max, Scalar::group_index(active, g), Some(&mut out_s), pairs);
                assert_eq!((hit, out), (hit_s, out_s), "backend against the scalar twin");
                for i in 0..K {
                    let want = (pairs >> i & 1 != 0).then(|| {
                        let (lane, t) = (here[i / 4], &tris[i % 4]);
                        intersect_triangle(&tr[lane], t[0], t[1], t[2], tr[lane].t_max)
                    });
                    match want.flatten() {
                        Some(h) => {
                            assert!(hit >> i & 1 != 0, "pair {i} missed");
                            assert_eq!((out.t[i].to_bits(), out.u[i].to_bits(), out.v[i].to_bits()), (h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                        }
                        None => {
                            assert_eq!(hit >> i & 1, 0, "pair {i} hit");
                            assert_eq!((out.t[i], out.u[i], out.v[i]), (SENTINEL, SENTINEL, SENTINEL), "pair {i} written");
                        }
                    }
                }
            }
        }
    }

    /// [`intersect_triangle8`] on one ray and two random blocks, random lane masks and limits: each
    /// lane as [`intersect_triangle`] finds its triangle, bit for bit, equal to two
    /// [`intersect_triangle4`] tests; lanes that miss untouched. Some vertices sit on the ray's own
    /// axis line, so axis-aligned rays meet exactly-zero edge functions (the f64 path).
    #[inline(always)]
    unsafe fn check_pairs<W: PairBackend>(seed: u64) {
        let mut rng = Rng(seed);
        let (mut hits, mut exact) = (0, 0);
        for _ in 0..3000 {
            let ray = random_ray(&mut rng);
            let tr = TraversalRay::new(&ray);
            let mut blocks = [crate::accel::wide_bvh::Triangle4::default(); 2];
            let mut tris = [[Vec3::ZERO; 3]; 8];
            let c = ray.origin + ray.direction * rng.range(0.0, 4.0);
            for (i, tri) in tris.iter_mut().enumerate() {
                for (j, v) in tri.iter_mut().enumerate() {
                    *v = c + rng.unit() * rng.range(0.05, 1.5);
                    if (i + j) % 5 == 0 {
                        (v.x, v.y) = (ray.origin.x, ray.origin.y);
                    }
                    for axis in 0..3 {
                        blocks[i / 4].v[j][axis][i % 4] = v[axis];
                    }
                }
            }
            let mask = (rng.next_u64() & 0xff) as u32;
            let t_max = if rng.f32() < 0.3 { rng.range(0.0, 3.0) } else { tr.t_max };
            let r8 = single_ray_lanes::<W, 8>(&tr);
            let mut out = TriangleHitLanes::<8> { t: [SENTINEL; 8], u: [SENTINEL; 8], v: [SENTINEL; 8] };
            let hit = intersect_triangle8::<W>(&r8, tr.k, &blocks[0], &blocks[1], W::splat(t_max), Some(&mut out), mask);
            assert_eq!(hit, intersect_triangle8::<W>(&r8, tr.k, &blocks[0], &blocks[1], W::splat(t_max), None, mask));
            let r4 = single_ray_lanes::<Scalar, 4>(&tr);
            let mut halves = 0;
            for (h, block) in blocks.iter().enumerate() {
                let mut out4 = TriangleHitLanes::<4> { t: [SENTINEL; 4], u: [SENTINEL; 4], v: [SENTINEL; 4] };
                halves |= intersect_triangle4::<Scalar>(&r4, tr.k, block, [t_max; 4], Some(&mut out4), mask >> (4 * h) & 0xf) << (4 * h);
                assert_eq!((out4.t, out4.u, out4.v), (out.t[4 * h..4 * h + 4].try_into().unwrap(), out.u[4 * h..4 * h + 4].try_into().unwrap(), out.v[4 * h..4 * h + 4].try_into().unwrap()));
            }
            assert_eq!(hit, halves, "two 4-lane tests");
            for (i, tri) in tris.iter().enumerate() {
                let want = intersect_triangle(&tr, tri[0], tri[1], tri[2], t_max).filter(|_| mask >> i & 1 != 0);
                exact += (tri.iter().any(|v| (v.x, v.y) == (ray.origin.x, ray.origin.y)) && tr.k[2] == 2) as u32;
                match want {
                    Some(h) => {
                        hits += 1;
                        assert!(hit >> i & 1 != 0, "lane {i} missed");
                        assert_eq!((out.t[i].to_bits(), out.u[i].to_bits(), out.v[i].to_bits()), (h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                    }
                    None => {
                        assert_eq!(hit >> i & 1, 0, "lane {i} hit");
                        assert_eq!((out.t[i], out.u[i], out.v[i]), (SENTINEL, SENTINEL, SENTINEL), "lane {i} written");
                    }
                }
            }
        }
        assert!(hits > 1000 && exact > 100, "hits {hits}, vertices on the ray's axis line {exact}");
    }

    #[test]
    fn leaf_pairs_match_two_block_tests() {
        unsafe { check_pairs::<Scalar>(10) };
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx,avx2")]
            unsafe fn run() {
                check_pairs::<super::avx2::Avx2>(10)
            }
            if crate::accel::packet::Isa::Avx2.is_available() {
                unsafe { run() }
            } else {
                eprintln!("AVX2 not available: skipped");
            }
        }
    }

    /// `Backend::nudge` against [`nudge`] lane by lane, on zeros, subnormals, the largest finite
    /// values, infinities, NaNs (their payloads kept) and random bit patterns, toward both signs,
    /// zero, −0 and NaN.
    #[inline(always)]
    unsafe fn check_nudge<B: Backend<8>>() {
        let mut rng = Rng(11);
        let odd = [0.0, -0.0, 1e-45, -1e-45, 1e-39, -1e-39, f32::MIN_POSITIVE, f32::MAX, f32::MIN, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, -f32::NAN, 1.0, -1.0];
        let directions = [1.0, -1.0, 0.0, -0.0, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e-45, -3.5];
        let mut moved = 0;
        for round in 0..20_000 {
            let x: [f32; 8] = std::array::from_fn(|i| match (round + i) % 3 {
                0 => odd[rng.below(odd.len())],
                _ => f32::from_bits(rng.next_u64() as u32),
            });
            let d: [f32; 8] = std::array::from_fn(|_| directions[rng.below(directions.len())]);
            let mut got = [0.0; 8];
            B::store(&mut got, B::nudge(B::load(&x), B::load(&d)));
            for i in 0..8 {
                let want = nudge(x[i], d[i]);
                assert_eq!(got[i].to_bits(), want.to_bits(), "nudge({:e} = {:#x}, {:e})", x[i], x[i].to_bits(), d[i]);
                moved += usize::from(want.to_bits() != x[i].to_bits());
            }
        }
        assert!(moved > 50_000, "{moved}");
    }

    #[test]
    fn nudge_in_lanes_is_next_up_and_next_down() {
        unsafe { check_nudge::<Scalar>() };
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx,avx2")]
            unsafe fn run() {
                check_nudge::<super::avx2::Avx2>()
            }
            if crate::accel::packet::Isa::Avx2.is_available() {
                unsafe { run() }
            } else {
                eprintln!("AVX2 not available: skipped");
            }
        }
    }

    #[test]
    fn scalar_twin_matches_the_scalar_tests_at_every_width() {
        unsafe {
            check::<Scalar, 1>(1);
            check::<Scalar, 4>(2);
            check::<Scalar, 8>(3);
            check::<Scalar, 16>(4);
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn sse2_matches_the_scalar_twin() {
        unsafe { check::<super::sse::Sse, 4>(5) }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_matches_the_scalar_twin() {
        #[target_feature(enable = "avx,avx2")]
        unsafe fn run() {
            check::<super::avx2::Avx2, 8>(6)
        }
        if crate::accel::packet::Isa::Avx2.is_available() {
            unsafe { run() }
        } else {
            eprintln!("AVX2 not available: skipped");
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx512_matches_the_scalar_twin() {
        #[target_feature(enable = "avx512f")]
        unsafe fn run() {
            check::<super::avx512::Avx512, 16>(7)
        }
        if crate::accel::packet::Isa::Avx512.is_available() {
            unsafe { run() }
        } else {
            eprintln!("AVX-512 not available: skipped");
        }
    }

    #[cfg(target_arch = "aarch64")]
    #[test]
    fn neon_matches_the_scalar_twin() {
        unsafe { check::<super::neon::Neon, 4>(8) }
    }

    #[test]
    fn transform_lanes_equals_local_ray() {
        let m = glam::Affine3A::from_scale_rotation_translation(
            Vec3::new(0.3, 2.0, 1.7),
            glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
            Vec3::new(5.0, -3.0, 0.25),
        )
        .inverse();
        let mut rng = Rng(9);
        let o: [[f32; 8]; 3] = std::array::from_fn(|_| std::array::from_fn(|_| rng.range(-10.0, 10.0)));
        let lo = unsafe { transform_lanes::<Scalar, 8>(&m, o, true) };
        let ld = unsafe { transform_lanes::<Scalar, 8>(&m, o, false) };
        for i in 0..8 {
            let v = Vec3::new(o[0][i], o[1][i], o[2][i]);
            let p = m.transform_point3(v);
            let d = m.transform_vector3(v);
            assert_eq!([lo[0][i], lo[1][i], lo[2][i]].map(f32::to_bits), p.to_array().map(f32::to_bits));
            assert_eq!([ld[0][i], ld[1][i], ld[2][i]].map(f32::to_bits), d.to_array().map(f32::to_bits));
        }
    }
}
