//! The ray streams the tracers consume, SoA: a tile's camera rays with their pixels, and the
//! shadow-ray stream that shading emits.

use glam::Vec3;

use crate::accel::ray::{Ray, RaySource};

/// A tile's camera rays, with the tile-local pixel each belongs to.
#[derive(Clone, Debug, Default)]
pub struct RayBatch {
    pub rays: Vec<Ray>,
    pub pixel: Vec<u32>,
    /// Index in `rays` where each screen block starts (the packet tracer's packets); empty: no blocks.
    pub blocks: Vec<u32>,
    /// Each ray's share of its sample, when not all 1 (rays that go on through blended surfaces);
    /// empty: every ray has weight 1. A ray of weight 0 adds nothing and is not shaded.
    pub weight: Vec<f32>,
}

/// The shadow-ray stream of a tile, SoA: one entry per (surface point, light) pair that shading found
/// worth testing. `contribution` is what reaches the pixel if the ray is unblocked.
#[derive(Clone, Debug, Default)]
pub struct ShadowRays {
    pub origin: Vec<Vec3>,
    pub direction: Vec<Vec3>,
    pub t_max: Vec<f32>,
    pub pixel: Vec<u32>,
    pub contribution: Vec<Vec3>,
    pub light: Vec<u32>,
    /// Filled by `trace_shadow_rays`.
    pub visible: Vec<bool>,
}

impl ShadowRays {
    pub fn clear(&mut self) {
        self.origin.clear();
        self.direction.clear();
        self.t_max.clear();
        self.pixel.clear();
        self.contribution.clear();
        self.light.clear();
        self.visible.clear();
    }
    /// Room for `n` more rays in every column, `visible` included.
    pub fn reserve(&mut self, n: usize) {
        self.origin.reserve(n);
        self.direction.reserve(n);
        self.t_max.reserve(n);
        self.pixel.reserve(n);
        self.contribution.reserve(n);
        self.light.reserve(n);
        self.visible.reserve(n);
    }
    pub fn len(&self) -> usize {
        self.origin.len()
    }
    pub fn is_empty(&self) -> bool {
        self.origin.is_empty()
    }
    pub fn push(&mut self, origin: Vec3, direction: Vec3, t_max: f32, pixel: u32, contribution: Vec3, light: u32) {
        self.origin.push(origin);
        self.direction.push(direction);
        self.t_max.push(t_max);
        self.pixel.push(pixel);
        self.contribution.push(contribution);
        self.light.push(light);
    }
    /// Appends `n` rays, ray `i` given by `ray(i)` as `push` takes it: one capacity check per column
    /// instead of one per column and ray.
    #[inline(always)]
    pub fn extend_with(&mut self, n: usize, mut ray: impl FnMut(usize) -> (Vec3, Vec3, f32, u32, Vec3, u32)) {
        self.reserve(n);
        let (origin, direction, t_max) = (&mut self.origin.spare_capacity_mut()[..n], &mut self.direction.spare_capacity_mut()[..n], &mut self.t_max.spare_capacity_mut()[..n]);
        let (pixel, contribution, light) = (&mut self.pixel.spare_capacity_mut()[..n], &mut self.contribution.spare_capacity_mut()[..n], &mut self.light.spare_capacity_mut()[..n]);
        for i in 0..n {
            let r = ray(i);
            origin[i].write(r.0);
            direction[i].write(r.1);
            t_max[i].write(r.2);
            pixel[i].write(r.3);
            contribution[i].write(r.4);
            light[i].write(r.5);
        }
        // SAFETY: every column has room for `n` more (reserved above), and the first `n` of each
        // column's spare capacity were written.
        unsafe { self.commit(n) }
    }
    /// Room for `n` more rays, as each column's first free entry, for a writer that fills whole
    /// columns at once (in SIMD); [`ShadowRays::commit`] then appends what it wrote.
    pub fn spare(&mut self, n: usize) -> SpareColumns {
        self.reserve(n);
        SpareColumns {
            origin: self.origin.spare_capacity_mut().as_mut_ptr() as *mut [f32; 3],
            direction: self.direction.spare_capacity_mut().as_mut_ptr() as *mut [f32; 3],
            t_max: self.t_max.spare_capacity_mut().as_mut_ptr() as *mut f32,
            pixel: self.pixel.spare_capacity_mut().as_mut_ptr() as *mut u32,
            contribution: self.contribution.spare_capacity_mut().as_mut_ptr() as *mut [f32; 3],
            light: self.light.spare_capacity_mut().as_mut_ptr() as *mut u32,
        }
    }
    /// Appends the first `n` entries of each column's spare capacity.
    ///
    /// # Safety
    /// Every column has room for `n` more (the last [`ShadowRays::spare`] or `reserve` asked for at
    /// least `n`, and nothing changed the columns since), and the first `n` entries of every column's
    /// spare capacity were written.
    pub unsafe fn commit(&mut self, n: usize) {
        let len = self.len() + n;
        self.origin.set_len(len);
        self.direction.set_len(len);
        self.t_max.set_len(len);
        self.pixel.set_len(len);
        self.contribution.set_len(len);
        self.light.set_len(len);
    }
    pub fn ray(&self, i: usize) -> Ray {
        Ray::new(self.origin[i], self.direction[i], 0.0, self.t_max[i])
    }
}

/// Pointers to the free entries of a [`ShadowRays`]' columns ([`ShadowRays::spare`]); a `Vec3` is
/// written as its `[x, y, z]`.
pub struct SpareColumns {
    pub origin: *mut [f32; 3],
    pub direction: *mut [f32; 3],
    pub t_max: *mut f32,
    pub pixel: *mut u32,
    pub contribution: *mut [f32; 3],
    pub light: *mut u32,
}

impl RaySource for ShadowRays {
    #[inline]
    fn ray_count(&self) -> usize {
        self.len()
    }
    #[inline]
    fn ray_at(&self, i: usize) -> Ray {
        self.ray(i)
    }
}

