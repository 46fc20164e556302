//! Sample points inside geometry or behind a wall (the source of light and shadow leaks): short rays
//! from the point along its tangent plane; a point is invalid when one of them hits a back face
//! (a triangle whose front side, by glTF winding, faces away from the point), as a point under a wall
//! standing on the floor does.
//!
//! The probes of a whole tile are traced together: probe `k` of every sample point, then probe `k + 1`,
//! so that neighbouring lanes of a packet are neighbouring points with the same direction. (Tracing them
//! one point at a time, stopping at the first back face, made the probes most of a default bake's time.)

use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::accel::ray::Ray;
use raylit_systems::shade::surface::{offset_ray_origin, SurfacePoint};
use raylit_systems::TracePath;

use super::ao::tangent_frame;
use super::bounce::closest_hits;
use super::lightmap::front_normal;

/// The `k`-th of `rays` tangent-plane probe rays of `length` metres from `s`.
fn probe(s: &SurfacePoint, k: u32, rays: u32, length: f32) -> Ray {
    let (t, b) = tangent_frame(s.ng);
    // Leave on the front side of the surface: a tangent direction would pick a side by rounding.
    let origin = offset_ray_origin(s, s.ng);
    let phi = std::f32::consts::TAU * k as f32 / rays as f32;
    Ray::new(origin, t * phi.cos() + b * phi.sin(), 0.0, length)
}

/// For each `(point, length)`, whether one of its `rays` probes hits a back face first. Returns the
/// verdicts and the number of probe rays traced.
pub(crate) fn inside_geometry(scene: &SceneBvh, path: TracePath, points: &[(SurfacePoint, f32)], rays: u32) -> (Vec<bool>, u64) {
    let mut inside = vec![false; points.len()];
    if rays == 0 || points.is_empty() {
        return (inside, 0);
    }
    let live: Vec<usize> = (0..points.len()).filter(|&i| points[i].1 > 0.0).collect();
    let mut probes = Vec::with_capacity(live.len() * rays as usize);
    for k in 0..rays {
        probes.extend(live.iter().map(|&i| probe(&points[i].0, k, rays, points[i].1)));
    }
    let hits = closest_hits(scene, path, &probes);
    for (j, (hit, ray)) in hits.iter().zip(&probes).enumerate() {
        if hit.is_hit() {
            let inst = &scene.instances[hit.instance as usize];
            if front_normal(inst, hit.triangle).dot(ray.direction) > 0.0 {
                inside[live[j % live.len()]] = true;
            }
        }
    }
    (inside, probes.len() as u64)
}
