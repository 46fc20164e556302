//! System: collect the frame's lights into a [`LightSet`] in render space.
//!
//! Reads: `PointLight`, `SpotLight`, `DirectionalLight`, `AmbientLight`, `WorldTransform`.
//! Writes: the returned `LightSet` (outside the World). Runs after `propagate_transforms`.
//! Lights with zero or non-finite intensity are left out.

use glam::DVec3;
use hecs::World;

use crate::scene::components::{AmbientLight, DirectionalLight, PointLight, SpotLight, WorldTransform};
use crate::scene::lights::{spot_cone_constants, Light, LightSet};

pub fn gather_lights(world: &World, world_origin: DVec3) -> LightSet {
    let mut set = LightSet::default();
    let position = |w: &WorldTransform| (w.translation() - world_origin).as_vec3();
    let direction = |w: &WorldTransform| w.forward().normalize_or_zero().as_vec3();
    let usable = |v: glam::Vec3| v.is_finite() && v.max_element() > 0.0;
    for (e, l, w) in world.query::<(hecs::Entity, &PointLight, &WorldTransform)>().iter() {
        let intensity = l.color * l.intensity;
        if usable(intensity) {
            set.lights.push(Light::Point { position: position(w), intensity, range: l.range });
            set.sources.push(e);
        }
    }
    for (e, l, w) in world.query::<(hecs::Entity, &SpotLight, &WorldTransform)>().iter() {
        let intensity = l.color * l.intensity;
        let dir = direction(w);
        if usable(intensity) && dir != glam::Vec3::ZERO {
            let (angle_scale, angle_offset) = spot_cone_constants(l.inner_cone_angle, l.outer_cone_angle);
            set.lights.push(Light::Spot { position: position(w), intensity, range: l.range, direction: dir, angle_scale, angle_offset });
            set.sources.push(e);
        }
    }
    for (e, l, w) in world.query::<(hecs::Entity, &DirectionalLight, &WorldTransform)>().iter() {
        let illuminance = l.color * l.illuminance;
        let dir = direction(w);
        if usable(illuminance) && dir != glam::Vec3::ZERO {
            set.lights.push(Light::Directional { to_light: -dir, illuminance });
            set.sources.push(e);
        }
    }
    for a in world.query::<&AmbientLight>().iter() {
        if a.0.is_finite() {
            set.ambient += a.0;
        }
    }
    set
}
