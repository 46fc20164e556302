//! Bounce light: the diffuse light that reaches a sample point off other surfaces, by path tracing
//! with next-event estimation toward the lights.
//!
//! From each sample point `x`, `samples` paths leave in cosine-distributed directions about its
//! shading normal. At every surface `y` a path meets, it collects `y`'s emitted light and, through the
//! renderer's own per-light shading and shadow rays ([`light_point`]), the direct light `y` reflects;
//! then, for each further bounce, it continues from `y` in a new cosine direction, its weight
//! multiplied by `y`'s diffuse reflectance `r_d`. A path that leaves the scene collects the sky (a
//! colour, or an [`super::Environment`] map looked up along the path's direction). So,
//! per RGB channel, with `B` the number of bounces:
//!
//! `E_bounce(x) = (1/N) · Σ_paths Σ_{b=1..B} (Π_{c<b} r_d(y_c)) · (k_e(y_b) + r_d(y_b)·E_direct(y_b))`,
//! plus the sky where a path escapes.
//!
//! Units. raylit's diffuse term is `l·r_d·(n·l)` with no `1/π` (the classic lighting model), so a
//! rendered value is π times the physical radiance of a Lambertian surface of albedo `r_d`. Read that
//! way, the cosine-weighted estimate of irradiance, `π · mean(L)`, is the plain mean of the rendered
//! values the paths see, which is what is summed above; the sky is given as such a value (a plane
//! open to a sky of value `c` receives `E = c`). Energy is conserved for `r_d ≤ 1`: a closed room of
//! albedo `ρ` and emission `k_e` receives `k_e·(1 + ρ + … + ρ^(B−1))` (the furnace test in
//! `tests/bake/bounce.rs`).
//!
//! The ambient term (when [`super::BakeSettings::ambient`] adds it) is added at the sample point only,
//! never bounced: it stands for indirect light already.
//!
//! Rules at a surface: a single-sided surface met from behind (a path inside an object, or through a
//! back face) is black and ends the path, as in engines' own bakers; a direction below the
//! geometric surface at the start of a segment (possible where the shading normal leans away) carries
//! nothing. Paths are deterministic: a point's first directions are a low-discrepancy sequence
//! rotated by the point's seed ([`r2`]), later ones hash the point's seed, the path and the bounce, so
//! results do not depend on threads or batches. Rays are traced in waves, the same bounce of every path
//! at once and path `k` of all points before path `k + 1`, so that neighbouring rays of a packet leave
//! neighbouring points in the same direction.

use glam::{Vec3, Vec4};
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::accel::packet::{intersect_rays, Tuning};
use raylit_systems::accel::ray::{Hit, Ray};
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::render::alpha::is_back_face;
use raylit_systems::shade::material::{reflectances, shading_normal, Reflectances};
use raylit_systems::shade::shade_hits::{light_point, ShadeOptions};
use raylit_systems::shade::surface::{offset_ray_origin, surface_point, SurfacePoint};
use raylit_systems::stats::{PacketStats, SkipCounters, TraversalCounts, TraversalCounts64};
use raylit_systems::TracePath;

use super::ao::{cosine_hemisphere, hash32, uniform2};
use super::environment::sky_seen;
use super::light_points::{directed, Context};
use super::BakeStats;

/// Paths traced together (one wave per bounce): enough for long coherent packet streams, few enough
/// that a wave's rays, hits and shadow rays stay in the tens of megabytes.
pub const PATHS_PER_WAVE: usize = 1 << 16;

/// Bounce light ([`super::BakeSettings::bounce`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BounceLight {
    /// Surfaces a path may reflect off after leaving the sample point (1: one bounce).
    pub bounces: u32,
    /// Paths per sample point; the noise falls as `1/√samples`.
    pub samples: u32,
    /// What a path that leaves the scene sees, linear RGB, on the scale of a rendered value (see the
    /// module doc): a plane open to the whole sky receives this as irradiance.
    pub sky: Vec3,
}

impl Default for BounceLight {
    fn default() -> Self {
        Self { bounces: 1, samples: 64, sky: Vec3::ZERO }
    }
}

/// One path in flight: where it is, what a unit of light there is worth at its sample point, and
/// which point and path it is.
struct PathVertex {
    s: SurfacePoint,
    weight: Vec3,
    point: u32,
    /// The path's own hash seed (for the directions after the first), and its first direction's
    /// numbers ([`r2`]).
    seed: u32,
    first: (f32, f32),
    /// The direction the path left its sample point in (zero before the first segment).
    leaving: Vec3,
}

/// The first direction of path `k` at a point with hash seed `seed`, as two numbers in [0, 1): point
/// `k` of the R2 sequence (Roberts, "The Unreasonable Effectiveness of Quasirandom Sequences", 2018:
/// `frac(k·(1/g, 1/g²))`, `g` the plastic number, the real root of `x³ = x + 1`), shifted by a
/// per-point hash offset (a Cranley–Patterson rotation) so that neighbouring points do not share
/// directions. The paths of one point so cover the hemisphere evenly, and the noise of the first
/// bounce falls faster than with independent random directions (`docs/baking.md` has the measurement).
fn r2(seed: u32, k: u32) -> (f32, f32) {
    const G: f64 = 1.324_717_957_244_746;
    let (offset1, offset2) = uniform2(seed, u32::MAX);
    let unit = |x: f64| (x.fract() as f32).min(1.0 - f32::EPSILON / 2.0);
    (unit(offset1 as f64 + k as f64 / G), unit(offset2 as f64 + k as f64 / (G * G)))
}

/// Closest hits of `rays`, on the packet or the single-ray path (the same hits either way).
pub(crate) fn closest_hits(scene: &SceneBvh, path: TracePath, rays: &[Ray]) -> Vec<Hit> {
    let mut hits = vec![Hit::MISS; rays.len()];
    match path.isa() {
        Some(isa) => {
            let (mut stats, mut totals) = (PacketStats::default(), TraversalCounts64::default());
            intersect_rays(isa, scene, rays, &[], &mut hits, None, &mut stats, &mut totals, Tuning::default());
        }
        None => {
            let mut counts = TraversalCounts::default();
            for (h, r) in hits.iter_mut().zip(rays) {
                *h = scene.intersect(r, &mut counts);
            }
        }
    }
    hits
}

/// Where one wave of paths puts its light: the points' values (and, for directional lightmaps, their
/// direction sums), and the shadow rays of the direct light the paths' surfaces reflect, with the
/// direction each ray's path left its point in (`leaving`, kept only with `direction`).
struct Wave<'a> {
    out: &'a mut [Vec3],
    direction: Option<&'a mut [Vec4]>,
    shadow: &'a mut ShadowRays,
    leaving: &'a mut Vec<Vec3>,
}

impl Wave<'_> {
    /// Light `v` reaching point `point` along a path that left it in direction `leaving`.
    fn add(&mut self, point: u32, leaving: Vec3, v: Vec3) {
        self.out[point as usize] += v;
        if let Some(d) = self.direction.as_deref_mut() {
            d[point as usize] += directed(leaving, v);
        }
    }
}

impl Context<'_> {
    /// Adds the bounce light of every sample point to `out`. `weight[i]` is what a unit of arriving
    /// light is worth at point `i` (1 for irradiance, `r_d` for radiance; zero skips the point).
    /// The paths run [`PATHS_PER_WAVE`] at a time (whole path indices `k` for every point), each group
    /// with its own shadow-ray stream, so memory stays bounded whatever the path count. `direction`,
    /// when given, gets each path's light times the direction it left its point in
    /// ([`super::light_points::Layers::direction`]).
    pub(crate) fn bounce(
        &self,
        bounce: &BounceLight,
        points: &[(SurfacePoint, u32)],
        weight: &[Vec3],
        out: &mut [Vec3],
        mut direction: Option<&mut [Vec4]>,
        stats: &mut BakeStats,
    ) {
        let live = weight.iter().filter(|w| w.max_element() > 0.0).count().max(1);
        let per_group = (PATHS_PER_WAVE / live).clamp(1, bounce.samples as usize) as u32;
        let mut shadow = ShadowRays::default();
        let mut skipped = SkipCounters::default();
        let mut leaving = Vec::new();
        for k0 in (0..bounce.samples).step_by(per_group as usize) {
            let k1 = (k0 + per_group).min(bounce.samples);
            shadow.clear();
            leaving.clear();
            let mut wave = Wave { out, direction: direction.as_deref_mut(), shadow: &mut shadow, leaving: &mut leaving };
            stats.bounce_rays += self.bounce_paths(bounce, k0..k1, points, weight, &mut wave, &mut skipped);
            let occluded = self.trace_shadow(&mut shadow, out, stats);
            if let Some(direction) = direction.as_deref_mut() {
                for (i, d) in leaving.iter().enumerate() {
                    if shadow.visible[i] {
                        direction[shadow.pixel[i] as usize] += directed(*d, shadow.contribution[i]);
                    }
                }
            }
            stats.bounce_shadow_rays += shadow.len() as u64;
            stats.bounce_shadow_occluded += occluded;
        }
    }

    /// Paths `ks` of every point: emitted light and sky into the wave's `out`, the reflected direct
    /// light as shadow rays for point `i` as pixel `i`. Returns the bounce rays traced.
    fn bounce_paths(
        &self,
        bounce: &BounceLight,
        ks: std::ops::Range<u32>,
        points: &[(SurfacePoint, u32)],
        weight: &[Vec3],
        wave: &mut Wave,
        skipped: &mut SkipCounters,
    ) -> u64 {
        let share = 1.0 / bounce.samples as f32;
        let mut paths = Vec::with_capacity(points.len() * ks.len());
        for k in ks {
            for (i, &(s, seed)) in points.iter().enumerate() {
                if weight[i].max_element() > 0.0 {
                    let path_seed = hash32(seed ^ hash32(k ^ 0xb01c_e5ed));
                    let first = r2(seed, k);
                    paths.push(PathVertex { s, weight: weight[i] * share, point: i as u32, seed: path_seed, first, leaving: Vec3::ZERO });
                }
            }
        }
        let opts = ShadeOptions { shadow_terminator: self.shadow_terminator, ..ShadeOptions::new(self.falloff, Vec3::ZERO) };
        let mut traced = 0u64;
        for b in 0..bounce.bounces {
            // A direction below the geometric surface carries nothing: its ray is left untraced.
            let rays: Vec<Ray> = paths
                .iter()
                .map(|p| {
                    let (u1, u2) = if b == 0 { p.first } else { uniform2(p.seed, b) };
                    let d = cosine_hemisphere(p.s.ns, u1, u2);
                    let t_max = if d.dot(p.s.ng) > 0.0 { f32::INFINITY } else { -1.0 };
                    Ray::new(offset_ray_origin(&p.s, d), d, 0.0, t_max)
                })
                .collect();
            traced += rays.iter().filter(|r| r.t_max > 0.0).count() as u64;
            let hits = closest_hits(self.scene, self.path, &rays);
            let mut next = Vec::with_capacity(if b + 1 < bounce.bounces { paths.len() } else { 0 });
            for ((p, ray), hit) in paths.iter().zip(&rays).zip(&hits) {
                if !(ray.t_max > 0.0) {
                    continue;
                }
                let leaving = if b == 0 { ray.direction } else { p.leaving };
                if !hit.is_hit() {
                    wave.add(p.point, leaving, p.weight * sky_seen(self.environment, bounce.sky, ray.direction));
                    continue;
                }
                let inst = &self.scene.instances[hit.instance as usize];
                let material = &self.scene.materials[inst.material as usize];
                if !material.double_sided && is_back_face(self.scene, ray, hit) {
                    continue;
                }
                let mut s = surface_point(inst, hit.triangle, hit.u, hit.v, -ray.direction);
                s.ns = shading_normal(material, &s, None);
                let r = reflectances(material, &s);
                wave.add(p.point, leaving, p.weight * r.emitted);
                if r.diffuse.max_element() > 0.0 {
                    let lit = Reflectances { diffuse: r.diffuse * p.weight, ..r };
                    light_point(self.lights, None, &opts, &s, &lit, None, 1.0, p.point, wave.shadow, skipped);
                    if wave.direction.is_some() {
                        wave.leaving.resize(wave.shadow.len(), leaving);
                    }
                    let weight = p.weight * r.diffuse;
                    if b + 1 < bounce.bounces && weight.max_element() > 0.0 {
                        next.push(PathVertex { s, weight, point: p.point, seed: p.seed, first: p.first, leaving });
                    }
                }
            }
            paths = next;
        }
        traced
    }
}
