//! Lights a batch of surface points exactly as the renderer shades a hit, minus the view-dependent
//! specular term: `light_point` (the renderer's per-light loop) pushes one shadow ray per light into
//! a [`ShadowRays`] stream, ambient-occlusion rays join the same stream, and `trace_shadow_rays` (the
//! renderer's shadow tracer, grouped by light / octant / Morton order of the origins) adds every
//! unblocked contribution in stream order.
//!
//! Per point, with the reflectances `r` of the module doc of [`super`]:
//! `out = l_a · r_a + k_e` (`l_a = 0` unless [`BakeSettings::ambient`]; or `k_e` plus `samples` AO rays of `l_a · r_a / samples` each), then
//! `+= l_j · r_d · (n·l_j)` for every light whose shadow ray is unblocked. For
//! [`BakeKind::Irradiance`], `r_d = r_a = 1` and `k_e = 0`.

use glam::{Vec3, Vec4};
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::stats::{PacketStats, SkipCounters, TraversalCounts64};
use raylit_systems::scene::lights::LightSet;
use raylit_systems::shade::material::{reflectances, shading_normal, Reflectances};
use raylit_systems::shade::shade_hits::{light_point, ShadeOptions};
use raylit_systems::shade::surface::{offset_ray_origin, SurfacePoint};
use raylit_systems::render::trace_shadow_rays::trace_shadow_rays;
use raylit_systems::{Falloff, ShadowOrder, TracePath};

use super::ao::{cosine_hemisphere, uniform2};
use super::bounce::BounceLight;
use super::scene::Prepared;
use super::{AmbientOcclusion, BakeKind, BakeSettings, BakeStats};

/// Reflectances of the irradiance bake: unit diffuse and ambient, nothing else.
const UNIT: Reflectances =
    Reflectances { diffuse: Vec3::ONE, specular: Vec3::ZERO, shininess: 0.0, ambient: Vec3::ONE, emitted: Vec3::ZERO };

/// What every job reads.
pub(crate) struct Context<'a> {
    pub scene: &'a SceneBvh,
    pub lights: &'a LightSet,
    pub falloff: Falloff,
    pub path: TracePath,
    pub shadow_order: ShadowOrder,
    pub kind: BakeKind,
    pub ao: Option<AmbientOcclusion>,
    pub leak_rays: u32,
    pub shadow_terminator: bool,
    /// The ambient light added to every point (zero unless [`BakeSettings::ambient`]).
    pub ambient: Vec3,
    pub bounce: Option<BounceLight>,
    /// What a bounce path that leaves the scene sees instead of the bounce's sky colour.
    pub environment: Option<&'a super::Environment>,
    /// Whether [`Layers`] are kept: directions ([`BakeSettings::directional`]) and light
    /// visibilities ([`BakeSettings::shadow_mask`]).
    pub directional: bool,
    pub shadow_mask: bool,
}

impl<'a> Context<'a> {
    pub fn new(p: &'a Prepared<'_>, s: &'a BakeSettings) -> Self {
        Self {
            scene: p.scene(),
            lights: &p.lights,
            falloff: s.falloff,
            path: s.path,
            shadow_order: s.shadow_order,
            kind: s.kind,
            ao: s.ambient_occlusion,
            leak_rays: s.leak_rays,
            shadow_terminator: s.shadow_terminator,
            ambient: if s.ambient { p.lights.ambient } else { Vec3::ZERO },
            bounce: s.bounce_light(),
            environment: s.environment.as_deref(),
            directional: s.directional,
            shadow_mask: s.shadow_mask,
        }
    }
}

/// A surface point to light: the point, the instance it lies on, and its hash seed.
pub(crate) struct Point {
    pub s: SurfacePoint,
    pub instance: u32,
    pub seed: u32,
}

/// What a lightmap keeps per point besides its light: the luminance-weighted sum of the directions
/// the light arrives from (`xyz`) and of the luminances (`w`), for directional lightmaps; and the
/// visibility of the shadow mask's lights, one per channel. Each is empty when not asked for.
#[derive(Default)]
pub(crate) struct Layers {
    pub direction: Vec<Vec4>,
    pub shadow_mask: Vec<Vec4>,
}

/// `v`'s luminance (Rec. 709) times direction `d`, with the luminance in `w`: one term of
/// [`Layers::direction`].
pub(crate) fn directed(d: Vec3, v: Vec3) -> Vec4 {
    let lum = crate::output::exposure::luminance(v) as f32;
    (d * lum).extend(lum)
}

impl Context<'_> {
    /// Lights `points` into `out` (one value each). With bounce light, `indirect`, when given, gets
    /// the bounce part (one value each) and `out` only the rest; else `out` gets both. `layers`, when
    /// given, gets the [`Layers`] the context keeps (one value each).
    pub fn light(&self, points: &[Point], out: &mut Vec<Vec3>, indirect: Option<&mut Vec<Vec3>>, layers: Option<&mut Layers>, stats: &mut BakeStats) {
        out.clear();
        out.resize(points.len(), Vec3::ZERO);
        let mut shadow = ShadowRays::default();
        let mut skipped = SkipCounters::default();
        let ao_light = self.lights.lights.len() as u32;
        let opts = ShadeOptions { shadow_terminator: self.shadow_terminator, ..ShadeOptions::new(self.falloff, Vec3::ZERO) };
        // What a unit of bounce light is worth at each point, and the point as the paths start it.
        let mut bounce_weight = Vec::new();
        let mut bounce_from = Vec::new();
        for (i, p) in points.iter().enumerate() {
            // A radiance bake shows the normal map; an irradiance bake stores the light arriving at
            // the interpolated normal (an engine applies its normal map when it reads the map).
            let mut s = p.s;
            let (r, direct) = match self.kind {
                BakeKind::Irradiance => (UNIT, true),
                BakeKind::Radiance => {
                    let inst = &self.scene.instances[p.instance as usize];
                    let material = &self.scene.materials[inst.material as usize];
                    s.ns = shading_normal(material, &p.s, None);
                    let r = reflectances(material, &s);
                    (r, r.diffuse.max_element() > 0.0)
                }
            };
            let p = Point { s, ..*p };
            let ambient = self.ambient * r.ambient;
            match self.ao {
                None => out[i] = ambient + r.emitted,
                Some(ao) => {
                    out[i] = r.emitted;
                    if ambient.max_element() > 0.0 {
                        let share = ambient / ao.samples as f32;
                        for k in 0..ao.samples {
                            let (u1, u2) = uniform2(p.seed, k);
                            let d = cosine_hemisphere(p.s.ng, u1, u2);
                            shadow.push(offset_ray_origin(&p.s, d), d, ao.max_distance, i as u32, share, ao_light);
                        }
                    }
                }
            }
            if direct {
                // No eye: the bake is view-independent (no specular).
                light_point(self.lights, None, &opts, &p.s, &r, None, 1.0, i as u32, &mut shadow, &mut skipped);
            }
            if self.bounce.is_some() {
                bounce_weight.push(if direct { r.diffuse } else { Vec3::ZERO });
                bounce_from.push((p.s, p.seed));
            }
        }
        let mut layers = layers;
        if let Some(l) = layers.as_deref_mut() {
            let n = if self.directional { points.len() } else { 0 };
            l.direction.clear();
            l.direction.resize(n, Vec4::ZERO);
            // Channels of lights the mask holds start visible; the others stay 0.
            let lit = Vec4::from_array(std::array::from_fn(|k| if k < self.lights.lights.len() { 1.0 } else { 0.0 }));
            l.shadow_mask.clear();
            l.shadow_mask.resize(if self.shadow_mask { points.len() } else { 0 }, lit);
        }
        if let Some(bounce) = &self.bounce {
            let direction = layers.as_deref_mut().map(|l| &mut l.direction[..]).filter(|d| !d.is_empty());
            match indirect {
                Some(indirect) => {
                    indirect.clear();
                    indirect.resize(points.len(), Vec3::ZERO);
                    self.bounce(bounce, &bounce_from, &bounce_weight, indirect, direction, stats);
                }
                None => self.bounce(bounce, &bounce_from, &bounce_weight, out, direction, stats),
            }
        }
        // What each mask light's ray carries before tracing: a ray through surfaces that let light
        // through (`render::alpha`) comes back visible with part of it.
        let carried: Vec<Vec3> = if self.shadow_mask { shadow.contribution.clone() } else { Vec::new() };
        let occluded = self.trace_shadow(&mut shadow, out, stats);
        if let Some(l) = layers {
            for (i, (&light, &point)) in shadow.light.iter().zip(&shadow.pixel).enumerate() {
                let (light, point) = (light as usize, point as usize);
                if light >= self.lights.lights.len() {
                    continue; // an ambient-occlusion ray
                }
                if shadow.visible[i] && !l.direction.is_empty() {
                    l.direction[point] += directed(shadow.direction[i], shadow.contribution[i]);
                }
                if light < super::SHADOW_MASK_LIGHTS && !l.shadow_mask.is_empty() {
                    let before = carried[i].max_element();
                    let through = if shadow.visible[i] { (shadow.contribution[i].max_element() / before).clamp(0.0, 1.0) } else { 0.0 };
                    l.shadow_mask[point][light] = through;
                }
            }
        }
        let ao_rays = shadow.light.iter().filter(|&&l| l == ao_light).count() as u64;
        let ao_blocked = shadow.light.iter().zip(&shadow.visible).filter(|(&l, &v)| l == ao_light && !v).count() as u64;
        stats.ao_rays += ao_rays;
        stats.shadow_rays += shadow.len() as u64 - ao_rays;
        stats.shadow_occluded += occluded - ao_blocked;
    }

    /// `trace_shadow_rays` over `shadow` into `out` (each unblocked ray adds its contribution to its
    /// point), its thread time counted in `stats.shadow_seconds`. Returns the blocked rays.
    pub(crate) fn trace_shadow(&self, shadow: &mut ShadowRays, out: &mut [Vec3], stats: &mut BakeStats) -> u64 {
        let (mut counts, mut packets) = (TraversalCounts64::default(), PacketStats::default());
        let start = std::time::Instant::now();
        let occluded = trace_shadow_rays(self.scene, shadow, self.shadow_order, self.path, out, None, &mut counts, &mut packets);
        stats.shadow_seconds += start.elapsed().as_secs_f64();
        occluded
    }
}
