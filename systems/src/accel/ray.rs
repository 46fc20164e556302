//! Rays and hits, and the floating-point error constants the robust tests are built on.

use glam::Vec3;

/// Unit roundoff of f32 (half an ulp of 1.0): 2⁻²⁴.
pub const F32_UNIT_ROUNDOFF: f32 = f32::EPSILON * 0.5;

/// γ(n) = n·u / (1 − n·u), the bound on the relative error of n chained f32 operations
/// (Higham, *Accuracy and Stability of Numerical Algorithms*, §3.1; used the same way in pbrt-v4 §6.8).
#[inline]
pub const fn gamma(n: i32) -> f32 {
    let nu = n as f32 * F32_UNIT_ROUNDOFF;
    nu / (1.0 - nu)
}

/// A ray `origin + t·direction` for `t` in `[t_min, t_max]`. `direction` need not be unit length;
/// `t` is measured in units of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    pub direction: Vec3,
    pub t_min: f32,
    pub t_max: f32,
}

impl Ray {
    pub fn new(origin: Vec3, direction: Vec3, t_min: f32, t_max: f32) -> Self {
        Self { origin, direction, t_min, t_max }
    }

    /// A ray the tracers can use: finite origin and direction, a direction whose largest component is
    /// at least `f32::MIN_POSITIVE` (a zero or subnormal-only direction would make the watertight
    /// shear `1/d[kz]` infinite, and the test NaN), and a non-empty, non-NaN `t` range. Anything else
    /// misses without touching the BVH (zero nodes visited; tested in `tests/stress/degenerate.rs`).
    #[inline]
    pub fn is_traceable(&self) -> bool {
        self.origin.is_finite()
            && self.direction.is_finite()
            && self.direction.abs().max_element() >= f32::MIN_POSITIVE
            && !(self.t_min > self.t_max)
            && !self.t_min.is_nan()
            && !self.t_max.is_nan()
    }
}

/// Rays addressed by index, for the occlusion tracers: a shading stream ([`crate::accel::streams::ShadowRays`],
/// whose rays start at `t = 0`) or a plain slice (a ray file, a test's rays).
pub trait RaySource: Sync {
    fn ray_count(&self) -> usize;
    fn ray_at(&self, i: usize) -> Ray;
}

impl RaySource for [Ray] {
    #[inline]
    fn ray_count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn ray_at(&self, i: usize) -> Ray {
        self[i]
    }
}

/// The closest hit of a ray: which triangle of which instance, where along the ray and where on the
/// triangle. `instance == Hit::NONE` means a miss.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    /// Index into the frame's instance list.
    pub instance: u32,
    /// Triangle index in the instance's mesh (the original index, not BVH order).
    pub triangle: u32,
    /// Barycentric weights of vertices 1 and 2 (vertex 0 gets `1 − u − v`).
    pub u: f32,
    pub v: f32,
}

impl Hit {
    pub const NONE: u32 = u32::MAX;
    pub const MISS: Hit = Hit { t: f32::INFINITY, instance: Hit::NONE, triangle: Hit::NONE, u: 0.0, v: 0.0 };

    #[inline]
    pub fn is_hit(&self) -> bool {
        self.instance != Hit::NONE
    }

    /// The tie-breaking rule every tracer shares, so that the order in which a tracer meets
    /// triangles never changes the result: nearer `t` wins; at equal `t` the lower
    /// (instance, triangle) pair wins.
    #[inline]
    pub fn is_closer_than(t: f32, instance: u32, triangle: u32, best: &Hit) -> bool {
        t < best.t || (t == best.t && (instance, triangle) < (best.instance, best.triangle))
    }
}
