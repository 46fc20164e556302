//! System: shade a tile's hits with the Phong lighting model, emitting one shadow ray per light that
//! can contribute.
//!
//! Reads: the [`SceneBvh`] (instances, materials), the [`LightSet`], the tile's rays and hits.
//! Writes: ambient + emitted light (and the background for misses) straight into the tile's radiance,
//! and the shadow-ray stream: for light `j`, the term `l·(r_d·(n·l) + r_s·(n·h)^ns)` that reaches the
//! pixel if the ray to the light is unblocked. Runs after `trace_rays`, before `trace_shadow_rays`.
//!
//! Per RGB channel, with `n` the shading normal, `l` the unit direction to the light, `v` the unit
//! direction to the eye and `h = normalize(l + v)`:
//! `I = Σ_lights visible·[n·l > 0]·(l_s·r_s·max(n·h, 0)^ns + l_d·r_d·(n·l)) + l_a·r_a + k_e`,
//! with `l_d = l_s` given by [`crate::scene::lights`] and the material terms by [`crate::scene::components::Material`]'s doc.

use glam::Vec3;

use crate::accel::bvh::{Instance, SceneBvh};
use crate::scene::components::{Falloff, Filter, Material};
use crate::accel::streams::{RayBatch, ShadowRays};
use crate::settings::{RenderSettings, ShadowOffset};
use crate::stats::SkipCounters;
use crate::scene::lights::{Incident, Light, LightSet};
use crate::accel::ray::Hit;
use crate::shade::material::{reflectances_filtered, shading_normal, Reflectances};
use crate::shade::power::power;
use crate::shade::analyse_scene::InstanceLights;
use crate::shade::footprint::{uv_footprint, RayCone};
use crate::shade::light_lanes::{light_lanes, lights_in_lanes, LitPoints, ReflectanceLanes};
use crate::shade::surface::{lane3, set_lane3, shadow_ray_origin, surface_points, AttributeNeeds, HitLanes, PointLanes, SurfacePoint, LANES};

/// Shadow rays toward point and spot lights stop this fraction short of the light.
pub const SHADOW_RAY_SHORTENING: f32 = 1e-4;

/// Most shadow rays [`shade_hits`] reserves room for at once (about 3 MiB of stream).
const SHADOW_RESERVE_LIMIT: usize = 1 << 16;

/// The direct term `l·(r_d·(n·l) + r_s·max(n·h,0)^ns)` for one light, or `None` when `n·l ≤ 0`; the
/// power is [`power`] (correctly rounded in all but rare cases, and the same on every platform).
#[inline]
pub fn direct_term(r: &Reflectances, n: Vec3, to_light: Vec3, to_eye: Vec3, l: Vec3, has_specular: bool) -> Option<Vec3> {
    let n_dot_l = n.dot(to_light);
    if !(n_dot_l > 0.0) {
        return None;
    }
    let mut term = r.diffuse * n_dot_l;
    if has_specular {
        let h = (to_light + to_eye).normalize_or_zero();
        term += r.specular * power(n.dot(h).max(0.0), r.shininess);
    }
    Some(l * term)
}

/// The options of [`shade_hits`] and [`light_point`] beyond the lights and the scene.
#[derive(Clone, Copy, Debug)]
pub struct ShadeOptions<'a> {
    pub falloff: Falloff,
    /// Radiance of rays that hit nothing.
    pub background: Vec3,
    /// Reads every texture at full resolution with this filter (no mip-mapping).
    pub texture_filter: Option<Filter>,
    /// The cone of each camera sample, for texture footprints (`crate::shade::footprint`); `None`
    /// reads textures at full resolution.
    pub cone: Option<RayCone>,
    /// See `RenderSettings::light_cull_threshold` (0: off).
    pub light_cull_threshold: f32,
    /// Per instance, the attributes to interpolate; empty: all of them.
    pub needs: &'a [AttributeNeeds],
    /// See `RenderSettings::shadow_terminator`.
    pub shadow_terminator: bool,
    /// See `RenderSettings::shadow_offset`.
    pub shadow_offset: ShadowOffset,
    /// Per instance, the lights that can reach it (`FeatureSkips::instance_lights`); `None`: all.
    pub instance_lights: Option<&'a InstanceLights>,
    /// `FeatureSkips::specular` and `FeatureSkips::direct_light`.
    pub skip_specular: bool,
    pub skip_no_direct: bool,
}

impl<'a> ShadeOptions<'a> {
    /// Options with every choice at its default: no filter override, no light culling, every
    /// attribute interpolated, the shadow-terminator fix on.
    pub fn new(falloff: Falloff, background: Vec3) -> Self {
        Self {
            falloff,
            background,
            texture_filter: None,
            cone: None,
            light_cull_threshold: 0.0,
            needs: &[],
            shadow_terminator: true,
            shadow_offset: ShadowOffset::ErrorBound,
            instance_lights: None,
            skip_specular: true,
            skip_no_direct: true,
        }
    }

    /// The options a frame rendered with `settings` shades with; `needs` per instance (empty: all);
    /// no ray cone (the frame's view sets it, see `FramePlan::shade_options`).
    pub fn from_settings(settings: &RenderSettings, needs: &'a [AttributeNeeds]) -> Self {
        Self {
            falloff: settings.falloff,
            background: settings.background,
            texture_filter: settings.texture_filter,
            cone: None,
            light_cull_threshold: settings.light_cull_threshold,
            needs,
            shadow_terminator: settings.shadow_terminator,
            shadow_offset: settings.shadow_offset,
            instance_lights: None,
            skip_specular: settings.skips.specular,
            skip_no_direct: settings.skips.direct_light,
        }
    }
}

/// Shades every hit of the batch; `weight` is the sample's share of its pixel, multiplied by each
/// ray's own weight (`RayBatch::weight`).
///
/// The hits go in runs of up to [`LANES`] consecutive hits on one instance: their surface points in
/// SIMD lanes (`surface_points`), then each hit's textures, reflectances and ambient light, then the
/// run's lights in lanes (`light_lanes`) or, with more than `MAX_LANE_LIGHTS` lights or another shadow
/// offset, [`light_point`] hit by hit. Either way the result is the same bits as shading one hit at a
/// time with `surface_point_needs` and `light_point`, shadow rays in the same order, and every ray's
/// radiance added in ray order. A run on an instance whose reflectances are uniform and whose
/// lights go in lanes (no texture, vertex colour or normal map) is gathered and given its ambient
/// and emitted light in one pass over its rays.
///
/// Robustness (audited): every value written is finite or left out. A hit on a degenerate surface
/// gets the normals `surface_point` documents; a light exactly at the shaded point delivers nothing
/// (`Light::incident`); a light lying in the surface's plane has `n·l = 0` and is skipped as facing
/// away; a light inside closed geometry is blocked by the shadow rays; a camera inside geometry sees
/// back faces, shaded with normals turned toward it. Contributions that overflow (a light nearly on
/// the surface under inverse-square falloff) or are NaN (a NaN material value) are dropped and counted
/// as `zero_contribution`; non-finite ambient/emitted sums become 0 in `resolve_film`.
#[allow(clippy::too_many_arguments)]
pub fn shade_hits(
    scene: &SceneBvh,
    lights: &LightSet,
    opts: &ShadeOptions,
    batch: &RayBatch,
    hits: &[Hit],
    weight: f32,
    radiance: &mut [Vec3],
    shadow: &mut ShadowRays,
    skipped: &mut SkipCounters,
) {
    let background = opts.background;
    // At most one shadow ray per hit and light: reserve for that (up to `SHADOW_RESERVE_LIMIT`) rather
    // than let the seven columns grow by doubling.
    shadow.reserve(hits.len().saturating_mul(lights.lights.len()).min(SHADOW_RESERVE_LIMIT));
    // Each ray's weight, `None` for a ray of weight 0 (not shaded).
    let ray_weight = |i: usize| match batch.weight.get(i).copied() {
        Some(0.0) => None,
        Some(w) => Some(weight * w),
        None => Some(weight),
    };
    let mut points = [SurfacePoint::default(); LANES];
    let mut point_lanes = PointLanes::default();
    let mut lane_hits = HitLanes::default();
    let mut ns = [[0.0f32; LANES]; 3];
    let (mut weights, mut pixels, mut reflectances) = ([0.0f32; LANES], [0u32; LANES], ReflectanceLanes::default());
    // The uniform reflectances of the last material a plan evaluated them for, and the plan of the
    // last instance a run was on (runs on one instance follow each other).
    let mut uniform = None;
    let mut plan: Option<Plan> = None;
    let mut i = 0;
    while i < hits.len() {
        // Misses before the next run's first hit.
        let hit = &hits[i];
        let Some(w) = ray_weight(i) else {
            i += 1;
            continue;
        };
        if !hit.is_hit() {
            radiance[batch.pixel[i] as usize] += background * w;
            i += 1;
            continue;
        }
        let instance = hit.instance;
        let plan = match plan {
            Some(ref p) if p.instance == instance => p,
            _ => plan.insert(Plan::new(scene, lights, opts, instance, &mut uniform)),
        };
        lane_hits.clear();
        if let Some(ambient) = plan.lanes_only {
            // Nothing of a point is read but its lanes: each ray's background or ambient and emitted
            // light as the run is gathered, then the surface points and lights in lanes.
            while i < hits.len() && lane_hits.n < LANES {
                let (hit, pixel) = (&hits[i], batch.pixel[i]);
                if let Some(w) = ray_weight(i) {
                    if !hit.is_hit() {
                        radiance[pixel as usize] += background * w;
                    } else if hit.instance != instance {
                        break;
                    } else {
                        (weights[lane_hits.n], pixels[lane_hits.n]) = (w, pixel);
                        lane_hits.push(hit.triangle, hit.u, hit.v, batch.rays[i].direction);
                        radiance[pixel as usize] += ambient * w;
                    }
                }
                i += 1;
            }
            surface_points(plan.inst, &lane_hits, plan.needs, plan.lift, &mut [], &mut point_lanes);
        } else {
            // The run's hits, their surface points whole, then the run's rays in order.
            let start = i;
            while i < hits.len() && lane_hits.n < LANES {
                let hit = &hits[i];
                if hit.is_hit() && ray_weight(i).is_some() {
                    if hit.instance != instance {
                        break;
                    }
                    lane_hits.push(hit.triangle, hit.u, hit.v, batch.rays[i].direction);
                }
                i += 1;
            }
            surface_points(plan.inst, &lane_hits, plan.needs, plan.lift, &mut points, &mut point_lanes);
            let mut lane = 0;
            for (j, hit) in hits.iter().enumerate().take(i).skip(start) {
                let pixel = batch.pixel[j];
                let Some(weight) = ray_weight(j) else { continue };
                if !hit.is_hit() {
                    radiance[pixel as usize] += background * weight;
                    continue;
                }
                let k = lane;
                lane += 1;
                let s = &mut points[k];
                if let (Some(cone), true) = (opts.cone, plan.textured) {
                    s.uv_footprint = uv_footprint(plan.inst, hit.triangle, cone.surface_width(hit.t, batch.rays[j].direction, s.ng));
                }
                s.ns = shading_normal(plan.material, s, opts.texture_filter);
                let r = plan.fixed.unwrap_or_else(|| reflectances_filtered(plan.material, s, opts.texture_filter));
                radiance[pixel as usize] += (lights.ambient * r.ambient + r.emitted) * weight;
                if !plan.lit {
                    skipped.no_direct_term += lights.lights.len() as u64;
                    continue;
                }
                if plan.in_lanes {
                    (weights[k], pixels[k]) = (weight, pixel);
                    if plan.fixed.is_none() {
                        reflectances.set(k, &r);
                    }
                    if plan.normal_mapped {
                        set_lane3(&mut ns, k, s.ns);
                    }
                    continue;
                }
                light_point(lights, plan.only, opts, s, &r, plan.eye.then(|| lane3(&point_lanes.toward, k)), weight, pixel, shadow, skipped);
            }
            debug_assert_eq!(lane, lane_hits.n);
        }
        if plan.in_lanes {
            let lit = LitPoints {
                n: lane_hits.n,
                points: &point_lanes,
                ns: plan.normal_mapped.then_some(&ns),
                fixed: plan.fixed,
                reflectances: &reflectances,
                specular: plan.eye,
                weight: &weights,
                pixel: &pixels,
            };
            light_lanes(lights, plan.only, opts, &lit, shadow, skipped);
        }
    }
}

/// How the hits on one instance are shaded, decided once for a run of hits on it and kept for the
/// runs on the same instance that follow.
struct Plan<'a> {
    instance: u32,
    inst: &'a Instance,
    material: &'a Material,
    needs: AttributeNeeds,
    /// The points send shadow rays with the shadow-terminator fix, so `surface_points` lifts them.
    lift: bool,
    /// The material reads textures (so its hits need footprints).
    textured: bool,
    /// The reflectances, when they are the same at every point of the instance (no texture, no
    /// vertex colour): evaluated once instead of per hit.
    fixed: Option<Reflectances>,
    /// The hits get direct light (the material reflects some, or the skip is off).
    lit: bool,
    /// Direct light needs the direction to the eye (specular).
    eye: bool,
    /// The material's normal map changes the shading normals.
    normal_mapped: bool,
    /// The run's lights are visited in lanes (`light_lanes`).
    in_lanes: bool,
    /// When the hits need nothing of their surface points but the lanes (no textures, vertex
    /// colours or normal maps, lights in lanes), every hit's ambient and emitted light
    /// (`ambient·r_a + k_e` of the uniform reflectances), before its weight. Otherwise the points
    /// are computed whole (`SurfacePoint`).
    lanes_only: Option<Vec3>,
    /// The lights that can reach the instance (`None`: all).
    only: Option<&'a [u32]>,
}

impl<'a> Plan<'a> {
    /// The plan for hits on `instance`. `cache` holds the uniform reflectances of one material
    /// (index, value), reused when this instance's material is that one.
    fn new(scene: &'a SceneBvh, lights: &LightSet, opts: &ShadeOptions<'a>, instance: u32, cache: &mut Option<(u32, Reflectances)>) -> Self {
        let inst = &scene.instances[instance as usize];
        let material = &scene.materials[inst.material as usize];
        let textured = material.has_textures();
        let needs = opts.needs.get(instance as usize).copied().unwrap_or(AttributeNeeds::ALL);
        let lift = opts.shadow_terminator && material.reflects_direct_light() && !lights.lights.is_empty();
        let uniform = !textured && (!material.use_vertex_colors || !needs.color || inst.mesh.colors.is_empty());
        let lit = material.reflects_direct_light() || !opts.skip_no_direct;
        let only = opts.instance_lights.map(|l| l.of(instance as usize));
        let in_lanes = lit && lights_in_lanes(opts, only.map_or(lights.lights.len(), <[u32]>::len));
        let normal_mapped = material.normal_texture.is_some();
        // Uniform reflectances read nothing of the point but its colour, which is 1 where they are
        // uniform (no vertex colours, or none needed).
        let fixed = uniform.then(|| match *cache {
            Some((m, r)) if m == inst.material => r,
            _ => {
                let plain = SurfacePoint { color: glam::Vec4::ONE, ..Default::default() };
                let r = reflectances_filtered(material, &plain, opts.texture_filter);
                *cache = Some((inst.material, r));
                r
            }
        });
        let lanes_only = fixed.filter(|_| in_lanes && !normal_mapped).map(|r| lights.ambient * r.ambient + r.emitted);
        Plan {
            instance,
            inst,
            material,
            needs,
            lift,
            textured,
            fixed,
            lit,
            eye: material.has_specular() || !opts.skip_specular,
            normal_mapped,
            in_lanes,
            lanes_only,
            only,
        }
    }
}

/// The shadow ray from surface point `s` toward `light`, which delivers `inc` there: origin, unit
/// direction and `t_max`. The ray starts at `p`, or with the shadow-terminator fix (`terminator`) at
/// `p_shadow`, offset past its error bound ([`shadow_ray_origin`]); it runs toward the light and stops
/// [`SHADOW_RAY_SHORTENING`] short of a point or spot light (`t_max` infinite for directional lights).
/// Where the fix lifted the point, the direction and distance to a point or spot light are taken from
/// the lifted point, so the ray still ends at the light (the lift can be a few per cent of a facet);
/// the error-bound offset is too small to re-aim for (below the rounding of the direction). `offset`
/// other than the default error bound replaces that last step (see [`ShadowOffset`]).
#[inline]
pub fn shadow_ray_segment(s: &SurfacePoint, light: &Light, inc: &Incident, terminator: bool, offset: ShadowOffset) -> (Vec3, Vec3, f32) {
    let (mut to_light, mut distance) = (inc.to_light, inc.distance);
    if terminator && s.p_shadow != s.p {
        if let Some(at) = light.position() {
            let v = at - s.p_shadow;
            let d = v.length();
            if d > 0.0 && d.is_finite() {
                (to_light, distance) = (v / d, d);
            }
        }
    }
    let origin = match offset {
        ShadowOffset::ErrorBound => shadow_ray_origin(s, to_light, terminator),
        ShadowOffset::Fixed(epsilon) => {
            let p = if terminator { s.p_shadow } else { s.p };
            let side = if to_light.dot(s.ng) < 0.0 { -s.ng } else { s.ng };
            p + side * (epsilon * p.abs().max_element().max(1.0))
        }
        ShadowOffset::None => {
            if terminator {
                s.p_shadow
            } else {
                s.p
            }
        }
    };
    let t_max = if distance.is_finite() { distance * (1.0 - SHADOW_RAY_SHORTENING) } else { f32::INFINITY };
    (origin, to_light, t_max)
}

/// The per-light half of shading one surface point, shared by [`shade_hits`] and the lightmap baker
/// so that both see the same lights through the same shadow rays: for each light that reaches `s`
/// and faces it, pushes a shadow ray carrying `weight · direct_term` (see [`direct_term`]) for
/// `pixel`, unless the term is below `opts.light_cull_threshold`. `only`, when given, lists the
/// lights to visit (indices into `lights`, in order; the others cannot reach the point). `to_eye` is
/// the unit direction to the eye for view-dependent shading (specular included), `None` for
/// view-independent lighting (no specular: what a bake stores).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn light_point(
    lights: &LightSet,
    only: Option<&[u32]>,
    opts: &ShadeOptions,
    s: &SurfacePoint,
    r: &Reflectances,
    to_eye: Option<Vec3>,
    weight: f32,
    pixel: u32,
    shadow: &mut ShadowRays,
    skipped: &mut SkipCounters,
) {
    let has_specular = to_eye.is_some();
    let to_eye = to_eye.unwrap_or(Vec3::ZERO);
    let (falloff, cull_threshold) = (opts.falloff, opts.light_cull_threshold);
    let visit = |j: usize, light: &Light, shadow: &mut ShadowRays, skipped: &mut SkipCounters| {
        let Some(inc) = light.incident(s.p, falloff) else {
            skipped.out_of_range += 1;
            return;
        };
        let Some(term) = direct_term(r, s.ns, inc.to_light, to_eye, inc.radiance, has_specular) else {
            skipped.facing_away += 1;
            return;
        };
        if !has_specular {
            skipped.specular_skipped += 1;
        }
        // Light culling (off at 0): lights whose unshadowed term is below the threshold get no shadow ray.
        if term.max_element() < cull_threshold {
            skipped.culled += 1;
            return;
        }
        let contribution = term * weight;
        if !(contribution.max_element() > 0.0) || !contribution.is_finite() {
            skipped.zero_contribution += 1;
            return;
        }
        let (origin, direction, t_max) = shadow_ray_segment(s, light, &inc, opts.shadow_terminator, opts.shadow_offset);
        shadow.push(origin, direction, t_max, pixel, contribution, j as u32);
    };
    match only {
        Some(list) => {
            skipped.not_near_instance += (lights.lights.len() - list.len()) as u64;
            for &j in list {
                visit(j as usize, &lights.lights[j as usize], shadow, skipped);
            }
        }
        None => {
            for (j, light) in lights.lights.iter().enumerate() {
                visit(j, light, shadow, skipped);
            }
        }
    }
}
