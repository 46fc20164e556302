//! [`light_point`](crate::shade::shade_hits::light_point) for up to [`LANES`] surface points of one run at once: each light's incident
//! term, the Phong direct term and the shadow-ray set-up computed in SIMD lanes, one light at a
//! time; then the shadow rays pushed in the order `light_point` pushes them (point by point, each
//! point's lights in order), with the same skip counts. Bit for bit `light_point` (a test compares
//! them): each operation is the scalar one, in the same order, on the same values; the specular
//! power is [`crate::shade::power`]'s, in lanes too, and the origin's last one-ulp step
//! (`next_up` / `next_down`) is `Backend::nudge`.

use crate::accel::packet::simd::Backend;
use crate::accel::streams::ShadowRays;
use crate::scene::components::Falloff;
use crate::scene::lights::{Light, LightSet};
use crate::settings::ShadowOffset;
use crate::shade::material::Reflectances;
use crate::shade::power::{PowerLanes, ScalarPower};
use crate::shade::shade_hits::{ShadeOptions, SHADOW_RAY_SHORTENING};
use crate::shade::surface::{lane3, set_lane3, store3, v3, Lanes, PointLanes, V3, LANES};
use crate::stats::SkipCounters;

/// Most lights a point visits in [`light_lanes`]; with more, `light_point` lights one point at a
/// time.
pub const MAX_LANE_LIGHTS: usize = 4;

/// Whether [`light_lanes`] lights points shaded with `opts` that visit `lights` lights: up to
/// [`MAX_LANE_LIGHTS`], with the default error-bound shadow offset.
pub fn lights_in_lanes(opts: &ShadeOptions, lights: usize) -> bool {
    lights <= MAX_LANE_LIGHTS && opts.shadow_offset == ShadowOffset::ErrorBound
}

/// Reflectances in lanes (by channel and lane).
#[derive(Clone, Copy, Debug, Default)]
pub struct ReflectanceLanes {
    pub diffuse: [[f32; LANES]; 3],
    pub specular: [[f32; LANES]; 3],
    pub shininess: [f32; LANES],
}

impl ReflectanceLanes {
    /// Lane `l` gets `r`.
    pub fn set(&mut self, l: usize, r: &Reflectances) {
        set_lane3(&mut self.diffuse, l, r.diffuse);
        set_lane3(&mut self.specular, l, r.specular);
        self.shininess[l] = r.shininess;
    }
}

/// The points [`light_lanes`] lights: lanes `0..n` of `points`, with what `light_point` takes
/// besides the surface point.
pub struct LitPoints<'a> {
    pub n: usize,
    pub points: &'a PointLanes,
    /// Shading normals, where they are not `points.ns` (a normal map changed them).
    pub ns: Option<&'a [[f32; LANES]; 3]>,
    /// The reflectances of every point, or (`None`) each lane's in `lanes`.
    pub fixed: Option<Reflectances>,
    pub reflectances: &'a ReflectanceLanes,
    /// Shading is view-dependent (specular), toward `points.toward`.
    pub specular: bool,
    pub weight: &'a [f32; LANES],
    pub pixel: &'a [u32; LANES],
}

/// One light's shadow rays for the lanes.
#[derive(Clone, Copy)]
struct LightResult {
    origin: [[f32; LANES]; 3],
    direction: [[f32; LANES]; 3],
    t_max: [f32; LANES],
    contribution: [[f32; LANES]; 3],
}

/// [`light_point`](crate::shade::shade_hits::light_point) for each of `lit`'s points, in order: the same shadow rays in the same order,
/// and the same counts in `skipped`. Only where [`lights_in_lanes`] holds for `only` (or all lights).
pub fn light_lanes(lights: &LightSet, only: Option<&[u32]>, opts: &ShadeOptions, lit: &LitPoints, shadow: &mut ShadowRays, skipped: &mut SkipCounters) {
    let visits = only.map_or(lights.lights.len(), <[u32]>::len);
    assert!(lights_in_lanes(opts, visits) && lit.n > 0 && lit.n <= LANES);
    #[cfg(target_arch = "x86_64")]
    if crate::accel::packet::simd::avx2::available() {
        // SAFETY: the CPU has AVX2 and the bit-manipulation instructions (`avx2::available`).
        return unsafe { light_lanes_avx2(lights, only, opts, lit, shadow, skipped) };
    }
    // SAFETY: the scalar backend runs anywhere.
    unsafe { light_lanes_with::<crate::accel::packet::simd::scalar::Scalar, ScalarPower>(lights, only, opts, lit, shadow, skipped) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn light_lanes_avx2(lights: &LightSet, only: Option<&[u32]>, opts: &ShadeOptions, lit: &LitPoints, shadow: &mut ShadowRays, skipped: &mut SkipCounters) {
    light_lanes_with::<crate::accel::packet::simd::avx2::Avx2, crate::shade::power::Avx2Power>(lights, only, opts, lit, shadow, skipped)
}

/// The lanes where `d` (not negative) is above 0 and finite.
#[inline(always)]
unsafe fn positive_finite<B: Backend<LANES>>(d: B::F) -> B::M {
    B::and(B::gt(d, B::splat(0.0)), B::lt(d, B::splat(f32::INFINITY)))
}

/// `clamp(x, 0, 1)` as `f32::clamp` (NaN stays NaN).
#[inline(always)]
unsafe fn clamp01<B: Backend<LANES>>(x: B::F) -> B::F {
    let x = B::select(B::lt(x, B::splat(0.0)), B::splat(0.0), x);
    B::select(B::gt(x, B::splat(1.0)), B::splat(1.0), x)
}

/// `crate::scene::lights`' distance factor, in lanes.
#[inline(always)]
unsafe fn distance_factor<B: Backend<LANES>>(d: B::F, range: Option<f32>, falloff: Falloff) -> B::F {
    let s = B::splat;
    let inside = match (falloff, range) {
        (Falloff::InverseSquare, Some(r)) => {
            // `range_window(d, r) / (d * d)`.
            let q = B::div(d, s(r));
            let w = clamp01::<B>(B::sub(s(1.0), B::mul(B::mul(q, q), B::mul(q, q))));
            B::div(B::mul(w, w), B::mul(d, d))
        }
        (Falloff::InverseSquare, None) => B::div(s(1.0), B::mul(d, d)),
        (Falloff::None, _) => s(1.0),
    };
    match range {
        Some(r) => B::select(B::le(s(r), d), s(0.0), inside),
        None => inside,
    }
}

#[inline(always)]
unsafe fn light_lanes_with<B: Backend<LANES>, P: PowerLanes>(lights: &LightSet, only: Option<&[u32]>, opts: &ShadeOptions, lit: &LitPoints, shadow: &mut ShadowRays, skipped: &mut SkipCounters) {
    type L<B> = Lanes<B>;
    let s = B::splat;
    let n = lit.n;
    let valid = (1u32 << n) - 1;
    let pts = lit.points;
    let p = L::<B>::load(&pts.p);
    let ng = L::<B>::load(&pts.ng);
    let ns = L::<B>::load(lit.ns.unwrap_or(&pts.ns));
    let zero: V3<B> = [s(0.0), s(0.0), s(0.0)];
    let (diffuse, specular): (V3<B>, V3<B>) = match &lit.fixed {
        Some(r) => (v3!(a => s(r.diffuse[a])), v3!(a => s(r.specular[a]))),
        None => (L::<B>::load(&lit.reflectances.diffuse), L::<B>::load(&lit.reflectances.specular)),
    };
    let shininess = match &lit.fixed {
        Some(r) => [r.shininess; LANES],
        None => lit.reflectances.shininess,
    };
    let has_specular = lit.specular;
    let to_eye = if has_specular { L::<B>::load(&pts.toward) } else { zero };
    let weight = B::load(lit.weight);
    let terminator = opts.shadow_terminator;
    // Where the shadow rays start (before their offset), and the lanes the fix lifted off the triangle.
    let (base, base_error) = if terminator {
        (L::<B>::load(&pts.p_shadow), L::<B>::load(&pts.p_shadow_error))
    } else {
        (p, L::<B>::load(&pts.p_error))
    };
    let lifted = if terminator { !B::bits(B::and(B::and(B::eq(base[0], p[0]), B::eq(base[1], p[1])), B::eq(base[2], p[2]))) & valid } else { 0 };
    let shortened = s(1.0 - SHADOW_RAY_SHORTENING);
    let cull = s(opts.light_cull_threshold);

    let all: [u32; MAX_LANE_LIGHTS] = [0, 1, 2, 3];
    let visit: &[u32] = match only {
        Some(list) => {
            skipped.not_near_instance += ((lights.lights.len() - list.len()) * n) as u64;
            list
        }
        None => &all[..lights.lights.len()],
    };
    // Only the lights that push a ray fill their result (a zeroed array per run cost more than the
    // rest of the set-up of a light that reaches nothing).
    let mut results = [const { std::mem::MaybeUninit::<LightResult>::uninit() }; MAX_LANE_LIGHTS];
    let mut push = [0u32; MAX_LANE_LIGHTS];
    for ((result, push), &j) in results.iter_mut().zip(&mut push).zip(visit) {
        let light = &lights.lights[j as usize];
        // `Light::incident` at `p`: direction, distance, radiance, and the lanes it reaches.
        let (to_light, distance, radiance, reaches) = match *light {
            Light::Directional { to_light, illuminance } => (v3!(a => s(to_light[a])), s(f32::INFINITY), v3!(a => s(illuminance[a])), valid),
            Light::Point { position, intensity, range } => {
                let v: V3<B> = v3!(a => B::sub(s(position[a]), p[a]));
                let d = B::sqrt(L::<B>::dot(&v, &v));
                let f = distance_factor::<B>(d, range, opts.falloff);
                let ok = B::and(positive_finite::<B>(d), B::gt(f, s(0.0)));
                (v3!(a => B::div(v[a], d)), d, v3!(a => B::mul(s(intensity[a]), f)), B::bits(ok) & valid)
            }
            Light::Spot { position, intensity, range, direction, angle_scale, angle_offset } => {
                let v: V3<B> = v3!(a => B::sub(s(position[a]), p[a]));
                let d = B::sqrt(L::<B>::dot(&v, &v));
                let l: V3<B> = v3!(a => B::div(v[a], d));
                let along = L::<B>::dot(&L::<B>::neg(&l), &v3!(a => s(direction[a])));
                let cone = clamp01::<B>(B::add(B::mul(along, s(angle_scale)), s(angle_offset)));
                let f = B::mul(B::mul(distance_factor::<B>(d, range, opts.falloff), cone), cone);
                let ok = B::and(positive_finite::<B>(d), B::gt(f, s(0.0)));
                (l, d, v3!(a => B::mul(s(intensity[a]), f)), B::bits(ok) & valid)
            }
        };
        // `direct_term`.
        let n_dot_l = L::<B>::dot(&ns, &to_light);
        let facing = reaches & B::bits(B::gt(n_dot_l, s(0.0)));
        let mut term: V3<B> = v3!(a => B::mul(diffuse[a], n_dot_l));
        if has_specular {
            let h = L::<B>::normalize_or(&v3!(a => B::add(to_light[a], to_eye[a])), &zero);
            let mut base = [0.0f32; LANES];
            B::store(&mut base, B::max(L::<B>::dot(&ns, &h), s(0.0)));
            let power = B::load(&P::power8(&base, &shininess, facing));
            term = v3!(a => B::add(term[a], B::mul(specular[a], power)));
        } else {
            skipped.specular_skipped += facing.count_ones() as u64;
        }
        let term: V3<B> = v3!(a => B::mul(radiance[a], term[a]));
        let culled = facing & B::bits(B::lt(L::<B>::max_element(&term), cull));
        let contribution: V3<B> = v3!(a => B::mul(term[a], weight));
        let kept = B::bits(B::and(B::gt(L::<B>::max_element(&contribution), s(0.0)), L::<B>::is_finite(&contribution)));
        let zero_lanes = facing & !culled & !kept;
        skipped.out_of_range += (valid & !reaches).count_ones() as u64;
        skipped.facing_away += (reaches & !facing).count_ones() as u64;
        skipped.culled += culled.count_ones() as u64;
        skipped.zero_contribution += zero_lanes.count_ones() as u64;
        *push = facing & !culled & kept;
        if *push == 0 {
            continue;
        }

        // `shadow_ray_segment` with the error-bound offset: re-aimed from the lifted point at a
        // point or spot light, then `offset_point`.
        let (mut direction, mut distance) = (to_light, distance);
        if let (true, Some(at)) = (lifted != 0, light.position()) {
            let v: V3<B> = v3!(a => B::sub(s(at[a]), base[a]));
            let d = B::sqrt(L::<B>::dot(&v, &v));
            let aim = B::and(positive_finite::<B>(d), B::from_bits(lifted));
            direction = L::<B>::select(aim, &v3!(a => B::div(v[a], d)), &direction);
            distance = B::select(aim, d, distance);
        }
        let push_off = L::<B>::dot(&L::<B>::abs(&ng), &base_error);
        let offset: V3<B> = v3!(a => B::mul(push_off, ng[a]));
        let offset = L::<B>::select(B::lt(L::<B>::dot(&direction, &ng), s(0.0)), &L::<B>::neg(&offset), &offset);
        // `offset_point`'s last step: each coordinate one ulp further in the offset's direction.
        let origin: V3<B> = v3!(a => B::nudge(B::add(base[a], offset[a]), offset[a]));
        let t_max = B::select(B::lt(B::abs(distance), s(f32::INFINITY)), B::mul(distance, shortened), s(f32::INFINITY));
        // Field by field into the uninitialised result (a whole `LightResult` built and then moved
        // in was copied through the stack).
        let r = result.as_mut_ptr();
        std::ptr::addr_of_mut!((*r).origin).write(store3::<B>(&origin));
        std::ptr::addr_of_mut!((*r).direction).write(store3::<B>(&direction));
        std::ptr::addr_of_mut!((*r).contribution).write(store3::<B>(&contribution));
        let mut t = [0.0f32; LANES];
        B::store(&mut t, t_max);
        std::ptr::addr_of_mut!((*r).t_max).write(t);
    }

    if visit.len() == 1 && push[0] == valid {
        // One light and a ray from every point: the rays are the lanes in order, each column
        // written whole (all LANES entries, of which the first `n` are kept).
        // SAFETY: the light pushes, so it wrote its result; `spare` reserved LANES entries in every
        // column, all of which are written before `commit` appends `n ≤ LANES` of them.
        let result = results[0].assume_init_ref();
        let out = shadow.spare(LANES);
        B::store_interleaved(&L::<B>::load(&result.origin), out.origin);
        B::store_interleaved(&L::<B>::load(&result.direction), out.direction);
        B::store_interleaved(&L::<B>::load(&result.contribution), out.contribution);
        for l in 0..LANES {
            out.t_max.add(l).write(result.t_max[l]);
            out.pixel.add(l).write(lit.pixel[l]);
            out.light.add(l).write(visit[0]);
        }
        shadow.commit(n);
        return;
    }
    // The rays in `light_point`'s order (point by point, each point's lights in order), appended
    // to the stream at once.
    let mut order = [(0u8, 0u8); LANES * MAX_LANE_LIGHTS];
    let mut count = 0;
    for l in 0..n {
        for (k, push) in push.iter().enumerate().take(visit.len()) {
            if push >> l & 1 != 0 {
                order[count] = (l as u8, k as u8);
                count += 1;
            }
        }
    }
    shadow.extend_with(count, |i| {
        let (l, k) = (order[i].0 as usize, order[i].1 as usize);
        // SAFETY: a light with a lane to push wrote its result, and `order` lists only such lanes.
        let result = unsafe { results[k].assume_init_ref() };
        (lane3(&result.origin, l), lane3(&result.direction, l), result.t_max[l], lit.pixel[l], lane3(&result.contribution, l), visit[k])
    });
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::shade::shade_hits::light_point;
    use crate::shade::surface::SurfacePoint;
    use crate::testing::rng::Rng;

    fn stream_bits(s: &ShadowRays) -> Vec<u32> {
        let v3 = |v: &Vec<Vec3>| v.iter().flat_map(|x| x.to_array()).map(f32::to_bits).collect::<Vec<_>>();
        [v3(&s.origin), v3(&s.direction), s.t_max.iter().map(|x| x.to_bits()).collect(), s.pixel.clone(), v3(&s.contribution), s.light.clone()].concat()
    }

    fn random_light(rng: &mut Rng, near: Vec3) -> Light {
        let position = if rng.f32() < 0.1 { near } else { near + rng.vec(-6.0, 6.0) };
        let intensity = match rng.below(8) {
            0 => Vec3::ZERO,
            1 => Vec3::splat(3e38),
            _ => rng.vec(0.0, 40.0),
        };
        let range = (rng.f32() < 0.5).then(|| rng.range(0.5, 8.0));
        match rng.below(3) {
            0 => Light::Point { position, intensity, range },
            1 => {
                let (scale, offset) = crate::scene::lights::spot_cone_constants(rng.range(0.0, 0.5), rng.range(0.5, 1.2));
                Light::Spot { position, intensity, range, direction: rng.unit(), angle_scale: scale, angle_offset: offset }
            }
            _ => Light::Directional { to_light: rng.unit(), illuminance: intensity },
        }
    }

    /// Random surface points about `centre`: lifted or not, normals anywhere, a few degenerate.
    fn random_point(rng: &mut Rng, centre: Vec3) -> SurfacePoint {
        let p = centre + rng.vec(-2.0, 2.0);
        let p_error = rng.vec(0.0, 1e-5) * p.abs().max_element().max(1.0);
        let ng = rng.unit();
        let ns = if rng.f32() < 0.2 { ng } else { (ng + rng.unit() * 0.8).normalize() };
        let lifted = rng.f32() < 0.5;
        let p_shadow = if lifted { p + ng * rng.range(0.0, 0.05) } else { p };
        SurfacePoint { p, p_error, p_shadow, p_shadow_error: if lifted { p_error * 2.0 } else { p_error }, ng, ns, ..Default::default() }
    }

    #[test]
    fn lights_in_lanes_are_light_point_bit_for_bit() {
        let mut rng = Rng(41);
        let (mut pushed, mut every_lane) = (0, 0);
        for round in 0..400 {
            let centre = if round % 3 == 0 { Vec3::new(3e4, -1e4, 2e3) } else { Vec3::ZERO };
            let n = 1 + rng.below(LANES);
            let mut points: Vec<SurfacePoint> = (0..n).map(|_| random_point(&mut rng, centre)).collect();
            // Every fourth round, one light that every point faces (so each lane sends a ray).
            let count = if round % 4 == 0 { 1 } else { 1 + rng.below(MAX_LANE_LIGHTS) };
            let mut lights = LightSet { lights: (0..count).map(|_| random_light(&mut rng, centre)).collect(), sources: Vec::new(), ambient: Vec3::ZERO };
            if round % 4 == 0 {
                let to_light = rng.unit();
                lights.lights[0] = Light::Directional { to_light, illuminance: rng.vec(0.5, 4.0) };
                for s in &mut points {
                    for n in [&mut s.ng, &mut s.ns] {
                        if n.dot(to_light) <= 0.0 {
                            *n = (*n - 2.0 * n.dot(to_light) * to_light).normalize();
                        }
                    }
                }
            }
            let mut opts = ShadeOptions::new(if rng.f32() < 0.5 { Falloff::InverseSquare } else { Falloff::None }, Vec3::ZERO);
            opts.shadow_terminator = rng.f32() < 0.7;
            opts.light_cull_threshold = if rng.f32() < 0.3 { rng.range(0.0, 2.0) } else { 0.0 };
            let only: Option<Vec<u32>> = (rng.f32() < 0.3).then(|| (0..count as u32).filter(|_| rng.f32() < 0.6).collect());
            let reflect = |rng: &mut Rng| Reflectances {
                diffuse: rng.vec(0.0, 1.0),
                specular: rng.vec(0.0, 1.0),
                shininess: if rng.f32() < 0.1 { 0.0 } else { rng.range(1.0, 200.0) },
                ambient: Vec3::ZERO,
                emitted: Vec3::ZERO,
            };
            let fixed = (rng.f32() < 0.5).then(|| reflect(&mut rng));
            let per_point: Vec<Reflectances> = (0..n).map(|_| fixed.unwrap_or_else(|| reflect(&mut rng))).collect();
            let to_eye: Option<Vec<Vec3>> = (rng.f32() < 0.7).then(|| (0..n).map(|_| rng.unit()).collect());
            let weights: Vec<f32> = (0..n).map(|_| if rng.f32() < 0.8 { 1.0 } else { rng.range(0.0, 1.0) }).collect();

            // The lanes (unused ones repeat the last point, as `surface_points` leaves them).
            let mut lanes = PointLanes::default();
            let (mut reflectances, mut weight, mut pixel) = (ReflectanceLanes::default(), [0.0; LANES], [0u32; LANES]);
            for l in 0..LANES {
                let k = l.min(n - 1);
                let s = &points[k];
                for a in 0..3 {
                    (lanes.p[a][l], lanes.p_error[a][l], lanes.p_shadow[a][l], lanes.p_shadow_error[a][l]) = (s.p[a], s.p_error[a], s.p_shadow[a], s.p_shadow_error[a]);
                    (lanes.ng[a][l], lanes.ns[a][l]) = (s.ng[a], s.ns[a]);
                }
                set_lane3(&mut lanes.toward, l, to_eye.as_ref().map_or(Vec3::ZERO, |e| e[k]));
                reflectances.set(l, &per_point[k]);
                (weight[l], pixel[l]) = (weights[k], 100 + k as u32);
            }
            let lit = LitPoints { n, points: &lanes, ns: None, fixed, reflectances: &reflectances, specular: to_eye.is_some(), weight: &weight, pixel: &pixel };
            // Each stream already holds a ray, which the new ones must follow.
            let mut earlier = ShadowRays::default();
            earlier.push(Vec3::ONE, Vec3::Z, 2.0, 7, Vec3::splat(0.5), 3);
            let (mut got, mut got_skipped) = (earlier.clone(), SkipCounters::default());
            light_lanes(&lights, only.as_deref(), &opts, &lit, &mut got, &mut got_skipped);
            let (mut baseline, mut baseline_skipped) = (earlier.clone(), SkipCounters::default());
            // SAFETY: the scalar backend runs anywhere.
            unsafe { light_lanes_with::<crate::accel::packet::simd::scalar::Scalar, ScalarPower>(&lights, only.as_deref(), &opts, &lit, &mut baseline, &mut baseline_skipped) };

            let (mut want, mut want_skipped) = (earlier.clone(), SkipCounters::default());
            for k in 0..n {
                let eye = to_eye.as_ref().map(|e| e[k]);
                light_point(&lights, only.as_deref(), &opts, &points[k], &per_point[k], eye, weights[k], 100 + k as u32, &mut want, &mut want_skipped);
            }
            assert_eq!(stream_bits(&got), stream_bits(&want), "round {round}: {lights:?}");
            assert_eq!(got_skipped, want_skipped, "round {round}");
            assert_eq!((stream_bits(&baseline), baseline_skipped), (stream_bits(&want), want_skipped), "round {round}, baseline instruction set");
            pushed += want.len() - 1;
            every_lane += usize::from(count == 1 && want.len() == n + 1);
        }
        assert!(pushed > 300 && every_lane > 40, "only {pushed} shadow rays, {every_lane} runs with one from every lane");
    }
}
