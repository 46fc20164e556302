//! Sample points inside geometry or behind a wall (the source of light and shadow leaks): short rays
//! from the point along its tangent plane; a point is invalid when one of them hits a back face
//! (a triangle whose front side, by glTF winding, faces away from the point), as a point under a wall
//! standing on the floor does.

use raylit_systems::bvh::{SceneBvh, TraversalCounts};
use raylit_systems::ray::Ray;
use raylit_systems::surface::{offset_ray_origin, SurfacePoint};

use super::ao::tangent_frame;
use super::lightmap::front_normal;

/// Whether one of `rays` tangent-plane rays of `length` metres from `s` hits a back face first, and how
/// many rays were traced (it stops at the first back face).
pub(crate) fn inside_geometry(scene: &SceneBvh, s: &SurfacePoint, rays: u32, length: f32) -> (bool, u64) {
    if rays == 0 || !(length > 0.0) {
        return (false, 0);
    }
    let (t, b) = tangent_frame(s.ng);
    // Leave on the front side of the surface: a tangent direction would pick a side by rounding.
    let origin = offset_ray_origin(s, s.ng);
    let mut counts = TraversalCounts::default();
    for k in 0..rays {
        let phi = std::f32::consts::TAU * k as f32 / rays as f32;
        let d = t * phi.cos() + b * phi.sin();
        let hit = scene.intersect(&Ray::new(origin, d, 0.0, length), &mut counts);
        if hit.is_hit() {
            let inst = &scene.instances[hit.instance as usize];
            if front_normal(inst, hit.triangle).dot(d) > 0.0 {
                return (true, k as u64 + 1);
            }
        }
    }
    (false, rays as u64)
}
