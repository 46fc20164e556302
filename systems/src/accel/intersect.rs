//! The scalar ray/box and ray/triangle tests shared by every tracer in raylit (single rays, packets,
//! shadow streams, the baker). They are robust: the triangle test is watertight and the box test is
//! conservative, so a ray aimed exactly at a shared edge or vertex of a closed mesh cannot slip through.
//!
//! - Triangle: Woop, Benthin & Wald, "Watertight Ray/Triangle Intersection", JCGT 2(1), 2013: the
//!   ray is sheared so that it runs along +z, the 2D edge functions are evaluated in f32 and re-evaluated
//!   in f64 when one is exactly zero, and a hit whose `t` is within the test's own rounding-error bound
//!   of the origin is rejected (the bound is pbrt-v4's, Pharr, Jakob & Humphreys, 4th ed., §6.8.7).
//! - Box: the slab test with the far distance padded by `1 + 2γ(3)` (Ize, "Robust BVH Ray
//!   Traversal", JCGT 2(2), 2013), so rounding never culls a box the ray touches.
//!
//! The SIMD packet kernels (`simd`) evaluate exactly these formulas, operation for operation, so the
//! packet path finds bit-identical hits.

use glam::Vec3;

use crate::accel::ray::{gamma, Ray};

/// Smallest magnitude a direction component is given before taking its reciprocal (Embree's rule),
/// so slab distances stay finite.
pub const MIN_DIRECTION_COMPONENT: f32 = 1e-18;

/// A ray with what box tests need precomputed: its reciprocal direction. The top-level walk uses it;
/// it is [`TraversalRay`] without the watertight shear, which only the triangle tests read.
#[derive(Clone, Copy, Debug)]
pub struct BoxRay {
    pub origin: Vec3,
    pub inv_direction: Vec3,
    pub t_min: f32,
    pub t_max: f32,
}

impl BoxRay {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.direction;
        let inv_direction = Vec3::new(safe_reciprocal(d.x), safe_reciprocal(d.y), safe_reciprocal(d.z));
        Self { origin: ray.origin, inv_direction, t_min: ray.t_min, t_max: ray.t_max }
    }
}

/// A ray with what the tests need precomputed: reciprocal direction and the watertight shear.
#[derive(Clone, Copy, Debug)]
pub struct TraversalRay {
    pub origin: Vec3,
    pub direction: Vec3,
    pub inv_direction: Vec3,
    /// Axis permutation: `kz` is the dominant axis of the direction.
    pub k: [usize; 3],
    /// Shear constants `(Sx, Sy, Sz)`.
    pub shear: Vec3,
    pub t_min: f32,
    pub t_max: f32,
}

impl TraversalRay {
    /// Whether the tree walks can take the ray: finite origin and direction, and `t` limits that are
    /// numbers. A world ray is checked before it is traced ([`crate::accel::ray::Ray::is_traceable`]),
    /// but carried into an instance's space it can overflow (an instance scaled by 1e-39 sees it 1e39
    /// times larger): it then misses the instance. A NaN in a box test could enter a node's unused
    /// children and push more entries than the walk's stack holds.
    #[inline]
    pub fn is_walkable(&self) -> bool {
        self.origin.is_finite() && self.direction.is_finite() && !self.t_min.is_nan() && !self.t_max.is_nan()
    }
}

/// Reciprocal with near-zero components clamped to ±[`MIN_DIRECTION_COMPONENT`].
#[inline]
pub fn safe_reciprocal(d: f32) -> f32 {
    let d = if d.abs() < MIN_DIRECTION_COMPONENT { MIN_DIRECTION_COMPONENT.copysign(d) } else { d };
    1.0 / d
}

/// The watertight test's axis permutation for a direction: `kz` = largest |component|, `kx`, `ky`
/// the next two, swapped when `d[kz] < 0` to keep the winding.
#[inline]
pub fn shear_axes(d: Vec3) -> [usize; 3] {
    let a = d.abs();
    let kz = if a.x >= a.y && a.x >= a.z {
        0
    } else if a.y >= a.z {
        1
    } else {
        2
    };
    let mut kx = (kz + 1) % 3;
    let mut ky = (kx + 1) % 3;
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    [kx, ky, kz]
}

impl TraversalRay {
    #[inline]
    pub fn new(ray: &Ray) -> Self {
        let d = ray.direction;
        let k = shear_axes(d);
        let [kx, ky, kz] = k;
        let shear = Vec3::new(d[kx] / d[kz], d[ky] / d[kz], 1.0 / d[kz]);
        let inv_direction = BoxRay::new(ray).inv_direction;
        Self { origin: ray.origin, direction: d, inv_direction, k, shear, t_min: ray.t_min, t_max: ray.t_max }
    }
}

/// Slab test against `[lo, hi]` for `t` in `[t_min, t_max]`; returns the entry distance (clamped to
/// `t_min`) or `None`. The exit distance is padded by `1 + 2γ(3)` (Ize 2013).
///
/// For a walkable ray (finite origin, the clamped finite reciprocal of [`safe_reciprocal`], limits
/// that are numbers) no slab distance is NaN, whatever the box (bounds may be infinite), so the
/// minima and maxima are plain comparisons, one instruction each, as in the SIMD kernels: `f32::max`
/// and `f32::min` would add the NaN handling they promise (about 40 instructions per top-level node).
#[inline(always)]
pub fn intersect_box(lo: Vec3, hi: Vec3, origin: Vec3, inv_direction: Vec3, t_min: f32, t_max: f32) -> Option<f32> {
    let t0 = (lo - origin) * inv_direction;
    let t1 = (hi - origin) * inv_direction;
    let near = t0.min(t1);
    let far = t0.max(t1);
    let t_near = larger(larger(larger(near.x, near.y), near.z), t_min);
    let t_far = smaller(smaller(smaller(far.x, far.y), far.z) * BOX_FAR_PAD, t_max);
    if t_near <= t_far {
        Some(t_near)
    } else {
        None
    }
}

/// The larger of two numbers that are not NaN (`b` when they compare equal).
#[inline(always)]
fn larger(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The smaller of two numbers that are not NaN (`b` when they compare equal).
#[inline(always)]
fn smaller(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// `1 + 2γ(3)`: the Ize padding of a box's exit distance.
pub const BOX_FAR_PAD: f32 = 1.0 + 2.0 * gamma(3);

/// Where a ray meets a triangle: distance and barycentric weights of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
}

/// Watertight ray/triangle test. Returns a hit with `ray.t_min < t < t_max` (and `t` above the test's
/// own error bound), or `None`. Both faces are hit.
#[inline(always)]
pub fn intersect_triangle(ray: &TraversalRay, p0: Vec3, p1: Vec3, p2: Vec3, t_max: f32) -> Option<TriangleHit> {
    let [kx, ky, kz] = ray.k;
    let s = ray.shear;
    let a = p0 - ray.origin;
    let b = p1 - ray.origin;
    let c = p2 - ray.origin;
    // Shear and translate so the ray runs from the origin along +z.
    let ax = a[kx] - s.x * a[kz];
    let ay = a[ky] - s.y * a[kz];
    let bx = b[kx] - s.x * b[kz];
    let by = b[ky] - s.y * b[kz];
    let cx = c[kx] - s.x * c[kz];
    let cy = c[ky] - s.y * c[kz];
    let (mut e0, mut e1, mut e2) = (cx * by - cy * bx, ax * cy - ay * cx, bx * ay - by * ax);
    if e0 == 0.0 || e1 == 0.0 || e2 == 0.0 {
        // An edge function is exactly zero: recompute all three in f64, where the products are exact.
        let (ax, ay, bx, by, cx, cy) = (ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64);
        e0 = (cx * by - cy * bx) as f32;
        e1 = (ax * cy - ay * cx) as f32;
        e2 = (bx * ay - by * ax) as f32;
    }
    if (e0 < 0.0 || e1 < 0.0 || e2 < 0.0) && (e0 > 0.0 || e1 > 0.0 || e2 > 0.0) {
        return None;
    }
    let det = e0 + e1 + e2;
    if det == 0.0 {
        return None;
    }
    let az = s.z * a[kz];
    let bz = s.z * b[kz];
    let cz = s.z * c[kz];
    let t_scaled = e0 * az + e1 * bz + e2 * cz;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > ray.t_min && t < t_max) {
        return None;
    }
    // Reject hits closer to the origin than the rounding error of t itself (pbrt-v4 §6.8.7).
    let max_zt = az.abs().max(bz.abs()).max(cz.abs());
    let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
    let max_yt = ay.abs().max(by.abs()).max(cy.abs());
    let delta_z = gamma(3) * max_zt;
    let delta_x = gamma(5) * (max_xt + max_zt);
    let delta_y = gamma(5) * (max_yt + max_zt);
    let delta_e = 2.0 * (gamma(2) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
    let max_e = e0.abs().max(e1.abs()).max(e2.abs());
    let delta_t = 3.0 * (gamma(3) * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * inv_det.abs();
    if t <= delta_t {
        return None;
    }
    Some(TriangleHit { t, u: e1 * inv_det, v: e2 * inv_det })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: Vec3, d: Vec3) -> TraversalRay {
        TraversalRay::new(&Ray::new(o, d, 0.0, f32::INFINITY))
    }

    #[test]
    fn hits_the_inside_and_reports_barycentrics() {
        let r = ray(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z);
        let h = intersect_triangle(&r, Vec3::ZERO, Vec3::X, Vec3::Y, f32::INFINITY).unwrap();
        assert_eq!(h.t, 1.0);
        assert_eq!((h.u, h.v), (0.25, 0.25));
    }

    #[test]
    fn misses_outside_and_respects_t_range() {
        let r = ray(Vec3::new(0.75, 0.75, 1.0), Vec3::NEG_Z);
        assert!(intersect_triangle(&r, Vec3::ZERO, Vec3::X, Vec3::Y, f32::INFINITY).is_none());
        let r = ray(Vec3::new(0.25, 0.25, 1.0), Vec3::NEG_Z);
        assert!(intersect_triangle(&r, Vec3::ZERO, Vec3::X, Vec3::Y, 0.5).is_none());
        let r = ray(Vec3::new(0.25, 0.25, -1.0), Vec3::NEG_Z);
        assert!(intersect_triangle(&r, Vec3::ZERO, Vec3::X, Vec3::Y, f32::INFINITY).is_none());
    }

    #[test]
    fn shared_edge_is_hit_by_exactly_one_or_both_never_neither() {
        // Two triangles sharing the diagonal of a unit square; rays exactly on the diagonal.
        let (a, b, c, d) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        for i in 1..1000 {
            let s = i as f32 / 1000.0;
            let r = ray(Vec3::new(s, s, 3.0), Vec3::new(0.0, 0.0, -1.0));
            let h1 = intersect_triangle(&r, a, b, c, f32::INFINITY).is_some();
            let h2 = intersect_triangle(&r, a, c, d, f32::INFINITY).is_some();
            assert!(h1 || h2, "ray {i} leaked through the shared edge");
        }
    }

    #[test]
    fn box_test_pads_the_far_distance_and_rejects_misses() {
        let inv = Vec3::new(safe_reciprocal(1.0), safe_reciprocal(0.0), safe_reciprocal(0.0));
        assert!(intersect_box(Vec3::ZERO, Vec3::ONE, Vec3::new(-1.0, 0.5, 0.5), inv, 0.0, f32::INFINITY).is_some());
        // Origin inside the box: entry clamps to t_min.
        assert_eq!(intersect_box(Vec3::ZERO, Vec3::ONE, Vec3::splat(0.5), inv, 0.0, f32::INFINITY), Some(0.0));
        assert!(intersect_box(Vec3::ZERO, Vec3::ONE, Vec3::new(-1.0, 1.5, 0.5), inv, 0.0, f32::INFINITY).is_none());
        assert!(intersect_box(Vec3::ZERO, Vec3::ONE, Vec3::new(-1.0, 0.5, 0.5), inv, 0.0, 0.5).is_none());
    }
}
