//! System: analyse the frame's scene once, to find the work shading can skip without changing a pixel.
//!
//! Reads: the built [`SceneBvh`] (instances, their meshes and materials) and the frame's [`LightSet`].
//! Writes: the returned [`SceneFeatures`] (outside the World). Runs after `build_bvh` and
//! `gather_lights`, before the tiles.
//!
//! What is found, and what shading does with it:
//! - per instance, which vertex attributes its material reads ([`AttributeNeeds`]): a UV set only when
//!   a bound texture uses it, colours only when the material multiplies them in and the mesh has them.
//!   `surface_point_needs` skips the others (they read as "absent", the value that would not be used).
//! - per light, whether it can reach any instance: a point or spot light whose range ends before the
//!   scene's bounding box, or a spot whose outer cone misses the box's bounding sphere, delivers zero
//!   everywhere, so it is left out of the frame's light list. The tests are conservative (a relative
//!   margin of 1e-3 on the range, 1e-3 rad on the cone), so only lights that deliver exact zeros go.
//! - per instance, the lights whose range and cone can reach its bounds ([`InstanceLights`], by the
//!   same conservative test), built once the frame's light list is final: shading a point visits
//!   those only, so a point in a large scene lit by many ranged lights tests the few near it.
//! - scene-wide flags for the report: textures, UV sets, vertex colours and specular in use, and
//!   whether the top-level tree was kept from the last frame (nothing moved).
//!
//! Texture sampling and the specular term are already skipped per material by `shade_hits` (a
//! material without textures samples nothing, one without specular never forms `h`), so no scene-wide
//! switch is needed for them; the flags say how often that happens.

use glam::Vec3;

use crate::accel::bvh::SceneBvh;
use crate::scene::lights::{Light, LightSet};
use crate::shade::surface::AttributeNeeds;

/// What the frame's scene uses.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneFeatures {
    /// Some material has a texture.
    pub textures: bool,
    /// Some instance reads `TEXCOORD_0` / `TEXCOORD_1`.
    pub uv_sets: [bool; 2],
    /// Some instance multiplies in vertex colours.
    pub vertex_colors: bool,
    /// Some material has a specular term.
    pub specular: bool,
    /// Some instance's material lets camera rays through (alpha MASK or BLEND, or single-sided):
    /// tiles then judge each hit (`render::alpha`); otherwise that pass is skipped.
    pub see_through: bool,
    /// Per instance (the frame's instance order).
    pub instance_needs: Vec<AttributeNeeds>,
    /// Per light of the frame's [`LightSet`]: whether it can reach any instance.
    pub reaching_lights: Vec<bool>,
    /// Render-space bounds of all instances (the top-level root box), if any.
    pub bounds: Option<(Vec3, Vec3)>,
    /// The top-level tree was not rebuilt this frame: no instance moved, appeared or went (set by
    /// `render_frame`; `false` when unknown).
    pub unchanged: bool,
}

impl SceneFeatures {
    /// The frame's lights without those that cannot reach anything.
    pub fn reaching(&self, lights: &LightSet) -> LightSet {
        LightSet {
            lights: lights.lights.iter().zip(&self.reaching_lights).filter(|(_, r)| **r).map(|(l, _)| *l).collect(),
            sources: lights.sources.iter().zip(&self.reaching_lights).filter(|(_, r)| **r).map(|(e, _)| *e).collect(),
            ambient: lights.ambient,
        }
    }
}

/// Per instance, the indices (into the frame's [`LightSet`]) of the lights that can reach its
/// render-space bounds, in light order; one flat list with offsets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InstanceLights {
    offsets: Vec<u32>,
    lights: Vec<u32>,
}

impl InstanceLights {
    /// The lights that can reach instance `i`.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.lights[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// The lists of `scene`'s instances for `lights`: [`light_reaches`] on each instance's bounds
    /// (its bottom-level root box through its transform).
    pub fn new(scene: &SceneBvh, lights: &LightSet) -> Self {
        let mut out = Self { offsets: Vec::with_capacity(scene.instances.len() + 1), lights: Vec::new() };
        out.offsets.push(0);
        for inst in &scene.instances {
            if let Some(root) = inst.blas.nodes.first() {
                let (lo, hi) = transformed_box(&inst.render_from_local, root.lo, root.hi);
                for (j, l) in lights.lights.iter().enumerate() {
                    if light_reaches(l, lo, hi) {
                        out.lights.push(j as u32);
                    }
                }
            }
            out.offsets.push(out.lights.len() as u32);
        }
        out
    }
}

/// The box around `[lo, hi]` mapped by `m`, padded by a relative 1e-5 for the rounding of the map
/// (light_reaches adds its own margin).
fn transformed_box(m: &glam::Affine3A, lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let (mut a, mut b) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
    for k in 0..8 {
        let c = Vec3::new(if k & 1 == 0 { lo.x } else { hi.x }, if k & 2 == 0 { lo.y } else { hi.y }, if k & 4 == 0 { lo.z } else { hi.z });
        let p = m.transform_point3(c);
        a = a.min(p);
        b = b.max(p);
    }
    let pad = (b - a).max(a.abs().max(b.abs())) * 1e-5;
    (a - pad, b + pad)
}

/// Whether `light` can deliver anything inside the box `[lo, hi]` (conservative: `true` when unsure).
pub fn light_reaches(light: &Light, lo: Vec3, hi: Vec3) -> bool {
    let scale = (hi - lo).max_element().max(lo.abs().max(hi.abs()).max_element());
    let margin = |r: f32| r * 1e-3 + scale * 1e-5;
    match *light {
        Light::Directional { .. } => true,
        Light::Point { position, range, .. } => match range {
            None => true,
            Some(r) => position.clamp(lo, hi).distance(position) < r + margin(r),
        },
        Light::Spot { position, range, direction, angle_scale, angle_offset, .. } => {
            if let Some(r) = range {
                if position.clamp(lo, hi).distance(position) >= r + margin(r) {
                    return false;
                }
            }
            let centre = 0.5 * (lo + hi);
            let radius = 0.5 * (hi - lo).length();
            let to_centre = centre - position;
            let dist = to_centre.length();
            if !(dist > radius * (1.0 + 1e-3)) || !(angle_scale > 0.0) {
                return true;
            }
            // The cone factor is zero where cos θ ≤ cos(outer) = -offset / scale.
            let outer = (-angle_offset / angle_scale).clamp(-1.0, 1.0).acos();
            let axis_angle = (to_centre / dist).dot(direction).clamp(-1.0, 1.0).acos();
            let half = (radius / dist).clamp(0.0, 1.0).asin();
            axis_angle - half < outer + 1e-3
        }
    }
}

pub fn analyse_scene(scene: &SceneBvh, lights: &LightSet) -> SceneFeatures {
    let mut f = SceneFeatures::default();
    for inst in &scene.instances {
        let m = &scene.materials[inst.material as usize];
        let mesh = &*inst.mesh;
        let mut needs = AttributeNeeds { uv: [false, false], color: false, tangent: false };
        for b in m.textures() {
            f.textures = true;
            needs.uv[(b.uv_set as usize).min(1)] = true;
        }
        needs.uv[0] &= !mesh.uv0.is_empty();
        needs.uv[1] &= !mesh.uv1.is_empty();
        needs.color = m.use_vertex_colors && !mesh.colors.is_empty();
        needs.tangent = m.normal_texture.is_some() && !mesh.tangents.is_empty();
        f.uv_sets[0] |= needs.uv[0];
        f.uv_sets[1] |= needs.uv[1];
        f.vertex_colors |= needs.color;
        f.specular |= m.has_specular();
        f.see_through |= m.lets_camera_rays_through();
        f.instance_needs.push(needs);
    }
    f.bounds = scene.tlas.first().map(|n| (n.lo, n.hi));
    f.reaching_lights = lights
        .lights
        .iter()
        .map(|l| match f.bounds {
            Some((lo, hi)) => light_reaches(l, lo, hi),
            None => false,
        })
        .collect();
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranged_and_aimed_lights_are_judged_conservatively() {
        let (lo, hi) = (Vec3::splat(-1.0), Vec3::splat(1.0));
        let point = |x: f32, range| Light::Point { position: Vec3::new(x, 0.0, 0.0), intensity: Vec3::ONE, range };
        assert!(light_reaches(&point(10.0, None), lo, hi));
        assert!(!light_reaches(&point(10.0, Some(8.0)), lo, hi));
        assert!(light_reaches(&point(10.0, Some(9.0)), lo, hi), "exactly at range stays (margin)");
        assert!(light_reaches(&point(0.0, Some(0.1)), lo, hi), "inside the box");
        let (s, o) = crate::scene::lights::spot_cone_constants(0.1, 0.2);
        let spot = |d: Vec3| Light::Spot { position: Vec3::new(10.0, 0.0, 0.0), intensity: Vec3::ONE, range: None, direction: d, angle_scale: s, angle_offset: o };
        assert!(light_reaches(&spot(Vec3::NEG_X), lo, hi));
        assert!(!light_reaches(&spot(Vec3::X), lo, hi));
        assert!(!light_reaches(&spot(Vec3::Y), lo, hi));
    }
}
