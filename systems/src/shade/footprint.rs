//! Texture footprints of camera rays, by ray cones: Akenine-Möller et al., "Texture Level of Detail
//! Strategies for Real-Time Ray Tracing", Ray Tracing Gems (2019), ch. 20.
//!
//! Each camera sample is the axis of a cone as wide as its share of a pixel: at distance `t` it is
//! `W(t) = width + spread·t` across (a pinhole camera: `width = 0`, `spread = α`, the pixel's angle
//! `atan(2·tan(yfov/2)/height)`, eq. 30; an orthographic camera: `width` = the pixel's size,
//! `spread = 0`). With `spp` samples per pixel each sample covers `1/spp` of its pixel, so both shrink
//! by `√spp`: more samples read finer levels, and the average converges to the supersampled image.
//!
//! Where the cone meets a surface whose geometric normal makes `cos θ = |n·d|` with the ray, its
//! footprint is `W(t)/cos θ` wide (eq. 34), in world units; a triangle maps world area to UV area by
//! the ratio of their areas, so the footprint is `W(t)/cos θ · √(uv area / world area)` in the units
//! of each UV set ([`uv_footprint`]), and `crate::shade::texture` turns that into texels and a mip
//! level. The footprint is isotropic: at grazing angles it is as wide as the footprint is long, which
//! blurs more than an anisotropic filter would (the price of one lookup per level).

use glam::{Vec2, Vec3};

use crate::accel::bvh::Instance;
use crate::scene::components::{Camera, Projection};

/// The cone around a camera sample's ray (see the module doc); `t` is the distance along the ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayCone {
    /// Width at the ray's origin.
    pub width: f32,
    /// Growth of the width per unit distance.
    pub spread: f32,
}

impl RayCone {
    /// The cone of each of `spp` samples per pixel of an image `height` pixels high through
    /// `camera` (the View's parametrisation: the image height spans `yfov`, or `2·ymag`).
    pub fn of_camera(camera: &Camera, height: u32, spp: u32) -> Self {
        let share = (spp.max(1) as f32).sqrt();
        let h = height.max(1) as f32;
        match camera.projection {
            Projection::Perspective { yfov, .. } => Self { width: 0.0, spread: (2.0 * (0.5 * yfov).tan() / h).atan() / share },
            Projection::Orthographic { ymag, .. } => Self { width: 2.0 * ymag.abs() / h / share, spread: 0.0 },
        }
    }

    /// The cone's width at distance `t`.
    #[inline]
    pub fn width_at(&self, t: f32) -> f32 {
        self.width + self.spread * t
    }

    /// The footprint's width on a surface hit at distance `t` by a ray of unit direction `d`, whose
    /// unit geometric normal is `ng` (world units; `f32::MAX` at a grazing angle).
    #[inline]
    pub fn surface_width(&self, t: f32, d: Vec3, ng: Vec3) -> f32 {
        let w = self.width_at(t) / ng.dot(d).abs();
        if w.is_finite() {
            w
        } else {
            f32::MAX
        }
    }
}

/// The width `surface_width` (world units, on the surface) in the units of each UV set of
/// `instance`'s triangle `triangle`: `surface_width · √(uv area / world area)`, with the world area
/// of the transformed triangle. 0 for a UV set the mesh lacks or a triangle whose world area is 0
/// (the texture is then read at full resolution).
pub fn uv_footprint(inst: &Instance, triangle: u32, surface_width: f32) -> [f32; 2] {
    let mesh = &*inst.mesh;
    let idx = mesh.triangle(triangle as usize).map(|i| i as usize);
    let [p0, p1, p2] = idx.map(|i| inst.local_position(i as u32));
    let m = inst.render_from_local.matrix3;
    // The world area is `scaled / k²` (see `scaled_cross`): its square root is `√scaled / k`, which
    // stays finite for triangles of any size.
    let (cross, k) = crate::shade::surface::scaled_cross(Vec3::from(m * glam::Vec3A::from(p1 - p0)), Vec3::from(m * glam::Vec3A::from(p2 - p0)));
    let scaled_area = cross.length();
    let per_set = |uv: &Vec<Vec2>| -> f32 {
        if uv.is_empty() || !(scaled_area > 0.0) {
            return 0.0;
        }
        let [a, b, c] = idx.map(|i| uv[i]);
        let uv_area = (b - a).perp_dot(c - a).abs();
        let f = surface_width * k * (uv_area / scaled_area).sqrt();
        if f.is_finite() {
            f
        } else {
            f32::MAX
        }
    };
    [per_set(&mesh.uv0), per_set(&mesh.uv1)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pinhole_cone_is_a_pixel_wide_at_every_distance() {
        let camera = Camera { projection: Projection::Perspective { yfov: 1.0, aspect_ratio: None }, znear: 0.1, zfar: None };
        let cone = RayCone::of_camera(&camera, 100, 1);
        for t in [0.5f32, 3.0, 40.0] {
            // The image plane at distance t is 2·t·tan(yfov/2) high over 100 pixels.
            let pixel = 2.0 * t * 0.5f32.tan() / 100.0;
            assert!((cone.width_at(t) - pixel).abs() < 1e-4 * pixel, "{t}");
        }
        // Four samples per pixel: each covers a quarter of it, half as wide.
        let quarter = RayCone::of_camera(&camera, 100, 4);
        assert!((quarter.width_at(3.0) - 0.5 * cone.width_at(3.0)).abs() < 1e-7);
    }

    #[test]
    fn an_orthographic_cone_is_a_pixel_wide_and_does_not_grow() {
        let camera = Camera { projection: Projection::Orthographic { xmag: 4.0, ymag: 2.0 }, znear: 0.0, zfar: None };
        let cone = RayCone::of_camera(&camera, 40, 1);
        assert_eq!(cone.width_at(0.0), 0.1);
        assert_eq!(cone.width_at(100.0), 0.1);
    }

    #[test]
    fn tilting_the_surface_widens_the_footprint_by_one_over_cos() {
        let cone = RayCone { width: 0.0, spread: 0.125 };
        let d = Vec3::NEG_Z;
        assert_eq!(cone.surface_width(10.0, d, Vec3::Z), 1.25);
        let tilted = Vec3::new(0.6, 0.0, 0.8);
        assert!((cone.surface_width(10.0, d, tilted) - 1.25 / 0.8).abs() < 1e-6);
        assert_eq!(cone.surface_width(10.0, d, Vec3::X), f32::MAX);
    }
}
