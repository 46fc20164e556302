//! Light probes: the light arriving at points in space, as L2 spherical harmonics (9 RGB
//! coefficients per probe), for an engine to light dynamic objects with.
//!
//! A probe at `p` stores the projection of its incoming radiance `L(ω)` onto the real SH basis
//! `Y_lm` ([`sh_basis`]): `c_lm = ∫ L(ω) · Y_lm(ω) dω`. Two parts make up `L`:
//!
//! - the lights (point, spot, directional: delta directions): each light `j` whose shadow ray from `p`
//!   is unblocked adds `l_j · Y_lm(ω_j)`, with `l_j` what the light delivers at `p`
//!   ([`raylit_systems::scene::lights::Light::incident`]: falloff, range window and cone included) and
//!   `ω_j` the direction toward it. This part is exact (no sampling).
//! - everything else, by Monte Carlo over `samples` directions of a spherical Fibonacci set rotated
//!   per probe ([`sphere_directions`]), each of weight `4π / samples`: a ray that leaves the scene sees
//!   the sky ([`BounceLight::sky`] or the [`super::Environment`] map, zero without bounce light), a ray that meets a surface sees its
//!   outgoing diffuse light, exactly what a [`super::BakeKind::Radiance`] bake would store there:
//!   emission `k_e` plus `r_d` times its direct light (the renderer's shading and shadow rays), plus,
//!   with [`BounceLight::bounces`] `= B > 1`, the light of `B − 1` further bounces (one path per
//!   sample, the path tracer of `bounce`). A single-sided surface met from behind is black.
//!
//! Units. raylit's rendered value is π times the physical radiance of a Lambertian surface
//! (`bounce`'s module doc), and a light's `l_j` is an irradiance at normal incidence. The probes
//! store physical radiance: a surface or sky seen with rendered value `v` contributes `v / π`. Then
//! the standard irradiance formula (Ramamoorthi & Hanrahan 2001), [`ProbeOutput::irradiance`],
//! `E(n) = Σ_lm Â_l · c_lm · Y_lm(n)` with `Â_0 = π, Â_1 = 2π/3, Â_2 = π/4`, gives the value an
//! irradiance lightmap would hold on a surface of normal `n` at the probe (a plane open to a sky `c`
//! receives `E = c`, a surface facing a point light `l · (n·ω)`, the latter up to the L2 truncation
//! of the clamped cosine), and a diffuse surface of albedo `r_d` there renders as `r_d · E`.
//!
//! Validity: the fraction of sample rays that do not meet a single-sided surface from behind. A probe
//! inside closed geometry sees only back faces (validity 0); engines drop such probes or move them.
//!
//! Determinism: a probe's directions depend only on its index and the sample count, its paths hash
//! the probe and the sample, and each probe's sums run in sample order, so results do not depend on
//! the thread count or on how probes are grouped into jobs.

use std::io::Write;
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use glam::{DVec3, Quat, Vec3};
use hecs::World;
use rayon::prelude::*;
use raylit_systems::accel::ray::Ray;
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::render::alpha::is_back_face;
use raylit_systems::shade::shade_hits::SHADOW_RAY_SHORTENING;
use raylit_systems::shade::surface::surface_point;
use raylit_systems::BvhCache;

use super::ao::hash32;
use super::bounce::{closest_hits, BounceLight};
use super::light_points::{Context, Point};
use super::scene::Prepared;
use super::{check_settings, on, BakeError, BakeKind, BakeSettings, BakeStats};
use crate::output::atomic::Staged;

/// Most probes one bake may place (2²⁰).
pub const MAX_PROBES: usize = 1 << 20;
/// Most sample directions per probe.
pub const MAX_PROBE_SAMPLES: u32 = 65_536;

/// File names [`write_probes`] writes.
pub const PROBES_JSON: &str = "probes.json";
pub const PROBES_BIN: &str = "probes.bin";

/// Light probes to bake ([`bake_probes`], or [`super::BakeSettings::probes`] alongside a bake).
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeSettings {
    pub placement: ProbePlacement,
    /// Sample directions per probe for everything but the lights (`1..=65536`). They are a
    /// low-discrepancy set: for smooth light the error falls faster than the `1/√samples` of random
    /// directions.
    pub samples: u32,
}

impl ProbeSettings {
    /// How many probes the placement asks for.
    pub fn count(&self) -> u64 {
        match &self.placement {
            ProbePlacement::Grid { counts, .. } => counts.iter().map(|&c| c as u64).product(),
            ProbePlacement::Points(p) => p.len() as u64,
        }
    }

    /// Sample rays the probes trace besides their light rays: [`ProbeSettings::count`] × `samples`
    /// (what [`super::BakeProgress`] counts for them).
    pub fn sample_rays(&self) -> u64 {
        self.count() * self.samples as u64
    }
}

impl Default for ProbeSettings {
    fn default() -> Self {
        Self { placement: ProbePlacement::Grid { counts: [4, 4, 4], bounds: None }, samples: 256 }
    }
}

/// Where the probes are, in world space (metres).
#[derive(Clone, Debug, PartialEq)]
pub enum ProbePlacement {
    /// `counts[0] × counts[1] × counts[2]` probes at the centres of the cells of a regular grid over
    /// `bounds` (min, max corners; `None`: the bounds of the scene's meshes). Cell centres keep the
    /// probes half a cell inside the box, off the walls and floors that bound a scene. Probe
    /// `x + nx·(y + ny·z)` is at `min + (x + ½, y + ½, z + ½) · (max − min) / counts`.
    Grid { counts: [u32; 3], bounds: Option<(Vec3, Vec3)> },
    /// One probe at each point, in order.
    Points(Vec<Vec3>),
}

/// One baked probe.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    /// World space, metres.
    pub position: Vec3,
    /// `c_lm`, linear RGB, in [`sh_basis`] order (see the module doc for the units).
    pub sh: [Vec3; 9],
    /// Fraction of the sample rays that did not meet a single-sided surface from behind (1: open
    /// space; 0: inside closed geometry).
    pub validity: f32,
}

/// Baked probes.
#[derive(Clone, Debug, PartialEq)]
pub struct ProbeOutput {
    pub probes: Vec<Probe>,
    /// Sample directions per probe.
    pub samples: u32,
    /// The bounce light in the sampled part (`None`: one bounce, black sky), and the environment map
    /// that replaced its sky colour, if any.
    pub bounce: Option<BounceLight>,
    pub environment: Option<std::sync::Arc<super::Environment>>,
    /// `samples`: sample rays; `shadow_rays`: rays from the probes toward the lights; the bounce
    /// counters as in a bake (the hit points' shadow rays and paths); `seconds`: wall time.
    pub stats: BakeStats,
}

/// `(l, m)` of the 9 coefficients, in storage order.
pub const SH_ORDER: [(i32, i32); 9] = [(0, 0), (1, -1), (1, 0), (1, 1), (2, -2), (2, -1), (2, 0), (2, 1), (2, 2)];

/// The 9 real, orthonormal SH basis functions of degree ≤ 2 at the unit direction `d = (x, y, z)`
/// (world axes, no swap), in [`SH_ORDER`]: Ramamoorthi & Hanrahan, "An Efficient Representation for
/// Irradiance Environment Maps" (SIGGRAPH 2001), eq. 3; the same constants as Sloan, "Stupid
/// Spherical Harmonics (SH) Tricks" (GDC 2008), whose sign convention (no Condon–Shortley phase)
/// this follows: `Y00 = 1/(2√π)`; `Y1−1, Y10, Y11 = √(3/4π) · (y, z, x)`;
/// `Y2−2, Y2−1, Y21 = √(15/4π) · (xy, yz, xz)`; `Y20 = √(5/16π) · (3z² − 1)`;
/// `Y22 = √(15/16π) · (x² − y²)`.
pub fn sh_basis(d: Vec3) -> [f32; 9] {
    const C0: f32 = 0.282_094_8; // 1/(2√π)
    const C1: f32 = 0.488_602_5; // √(3/4π)
    const C2: f32 = 1.092_548_4; // √(15/4π)
    const C20: f32 = 0.315_391_57; // √(5/16π)
    const C22: f32 = 0.546_274_2; // √(15/16π)
    let (x, y, z) = (d.x, d.y, d.z);
    [C0, C1 * y, C1 * z, C1 * x, C2 * x * y, C2 * y * z, C20 * (3.0 * z * z - 1.0), C2 * x * z, C22 * (x * x - y * y)]
}

/// Ramamoorthi & Hanrahan's `Â_l` for each coefficient: the clamped cosine's SH convolution
/// (`π`, `2π/3`, `π/4` for `l = 0, 1, 2`).
pub const COSINE_LOBE: [f32; 9] = {
    use std::f32::consts::PI;
    [PI, 2.0 * PI / 3.0, 2.0 * PI / 3.0, 2.0 * PI / 3.0, PI / 4.0, PI / 4.0, PI / 4.0, PI / 4.0, PI / 4.0]
};

impl Probe {
    /// Irradiance arriving at a surface of unit normal `n` at the probe: `Σ Â_l c_lm Y_lm(n)` (see
    /// the module doc: the value an irradiance lightmap holds there, on the same scale).
    pub fn irradiance(&self, n: Vec3) -> Vec3 {
        let y = sh_basis(n);
        (0..9).fold(Vec3::ZERO, |e, k| e + self.sh[k] * (COSINE_LOBE[k] * y[k]))
    }
}

impl ProbeOutput {
    /// [`Probe::irradiance`] of probe `probe`.
    pub fn irradiance(&self, probe: usize, n: Vec3) -> Vec3 {
        self.probes[probe].irradiance(n)
    }
}

/// Checks `p` as [`bake_probes`] does before any work (a front end can call it before loading a scene).
pub fn check_probe_settings(p: &ProbeSettings) -> Result<(), BakeError> {
    let bad = |m: String| Err(BakeError::InvalidSettings(m));
    if p.samples == 0 || p.samples > MAX_PROBE_SAMPLES {
        return bad(format!("probe samples must be 1..={MAX_PROBE_SAMPLES}"));
    }
    match &p.placement {
        ProbePlacement::Grid { counts, bounds } => {
            if counts.contains(&0) {
                return bad("probe grid counts must be at least 1".into());
            }
            if counts.iter().map(|&c| c as u64).product::<u64>() > MAX_PROBES as u64 {
                return bad(format!("a probe grid may hold at most {MAX_PROBES} probes"));
            }
            if let Some((lo, hi)) = bounds {
                if !(lo.is_finite() && hi.is_finite() && lo.cmple(*hi).all()) {
                    return bad("probe grid bounds must be finite with min ≤ max".into());
                }
            }
        }
        ProbePlacement::Points(points) => {
            if points.is_empty() || points.len() > MAX_PROBES {
                return bad(format!("probe points: 1..={MAX_PROBES} points"));
            }
            if let Some(i) = points.iter().position(|p| !p.is_finite()) {
                return bad(format!("probe point {i} is not finite"));
            }
        }
    }
    Ok(())
}

/// Bakes light probes in `world` (only read), with `settings`' bounce light, falloff, threads, trace
/// path and build preset (its lightmap settings are not used, nor its `probes`). The result does
/// not depend on the number of threads.
pub fn bake_probes(world: &World, settings: &BakeSettings, probes: &ProbeSettings) -> Result<ProbeOutput, BakeError> {
    check_settings(settings)?;
    check_probe_settings(probes)?;
    let pool = settings.pool()?;
    let pool = pool.as_ref();
    let mut cache = BvhCache::new(settings.build_preset);
    let prepared = on(pool, || super::scene::prepare(world, settings, &mut cache))?;
    bake_prepared(&prepared, settings, probes, pool, &mut |_| ControlFlow::Continue(()))
}

/// The probes' world positions.
fn positions(prepared: &Prepared, placement: &ProbePlacement) -> Result<Vec<Vec3>, BakeError> {
    match placement {
        ProbePlacement::Points(p) => Ok(p.clone()),
        ProbePlacement::Grid { counts, bounds } => {
            let (lo, hi) = match bounds {
                Some(b) => (b.0.as_dvec3(), b.1.as_dvec3()),
                None => prepared.bounds.ok_or_else(|| {
                    BakeError::InvalidSettings("a probe grid over the scene's bounds needs a scene with meshes".into())
                })?,
            };
            let n = DVec3::new(counts[0] as f64, counts[1] as f64, counts[2] as f64);
            let mut out = Vec::with_capacity(counts.iter().product::<u32>() as usize);
            for z in 0..counts[2] {
                for y in 0..counts[1] {
                    for x in 0..counts[0] {
                        let cell = (DVec3::new(x as f64, y as f64, z as f64) + 0.5) / n;
                        out.push((lo + (hi - lo) * cell).as_vec3());
                    }
                }
            }
            Ok(out)
        }
    }
}

/// Bakes the probes of `probes` in a prepared scene, in `pool` (or the caller's), batch by batch:
/// after each batch `progress` gets the sample rays it traced (see [`ProbeSettings::sample_rays`]),
/// and a `Break` stops the bake with [`BakeError::Cancelled`] (its count: the probes' sample rays
/// traced so far).
pub(crate) fn bake_prepared(
    prepared: &Prepared,
    settings: &BakeSettings,
    probes: &ProbeSettings,
    pool: Option<&rayon::ThreadPool>,
    progress: &mut dyn FnMut(u64) -> ControlFlow<()>,
) -> Result<ProbeOutput, BakeError> {
    let start = std::time::Instant::now();
    let world_positions = positions(prepared, &probes.placement)?;
    let bounce = settings.bounce_light();
    // What a sample ray sees at a surface: the radiance bake's value there (no ambient, no AO: the
    // ambient is added at the probe), and B − 1 further bounces as one path per sample.
    let ctx = Context {
        kind: BakeKind::Radiance,
        ao: None,
        ambient: Vec3::ZERO,
        bounce: bounce.filter(|b| b.bounces > 1).map(|b| BounceLight { bounces: b.bounces - 1, samples: 1, sky: b.sky }),
        ..Context::new(prepared, settings)
    };
    let sky = bounce.map_or(Vec3::ZERO, |b| b.sky);
    let environment = bounce.and(settings.environment.as_ref());
    let ambient = if settings.ambient { prepared.lights.ambient } else { Vec3::ZERO };
    let directions = sphere_directions(probes.samples);
    // Probes per job: about 16k sample rays each (a function of the sample count only).
    let per_job = (16_384 / probes.samples as usize).max(1);
    let chunks: Vec<(usize, &[Vec3])> = world_positions.chunks(per_job).enumerate().collect();
    let threads = pool.map_or_else(rayon::current_num_threads, |p| p.current_num_threads());
    let mut out = Vec::with_capacity(world_positions.len());
    let mut stats = BakeStats::default();
    let mut traced = 0u64;
    for batch in chunks.chunks((threads * 4).max(4)) {
        let jobs: Vec<(Vec<Probe>, BakeStats)> = on(pool, || {
            batch
                .par_iter()
                .with_max_len(1)
                .map(|&(j, chunk)| {
                    let first = (j * per_job) as u32;
                    bake_chunk(&ctx, prepared.origin, first, chunk, &directions, (environment.map(|e| &**e), sky), ambient)
                })
                .collect()
        });
        for (p, s) in jobs {
            out.extend(p);
            stats += s;
        }
        let rays: u64 = batch.iter().map(|(_, c)| c.len() as u64 * probes.samples as u64).sum();
        traced += rays;
        if progress(rays).is_break() {
            return Err(BakeError::Cancelled { samples_traced: traced });
        }
    }
    stats.seconds = start.elapsed().as_secs_f64();
    Ok(ProbeOutput { probes: out, samples: probes.samples, bounce, environment: environment.cloned(), stats })
}

/// `n` unit directions evenly over the sphere: the spherical Fibonacci set (González, "Measurement
/// of Areas on a Sphere Using Fibonacci and Latitude–Longitude Lattices", Math. Geosci. 42, 2010):
/// `z_i = 1 − (2i + 1)/n`, `φ_i = 2π · frac(i/Φ)`, `Φ` the golden ratio; each direction stands for
/// an equal area `4π/n`.
pub(crate) fn sphere_directions(n: u32) -> Vec<Vec3> {
    const INV_GOLDEN: f64 = 0.618_033_988_749_894_8;
    (0..n)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / n as f64;
            let r = (1.0 - z * z).max(0.0).sqrt();
            let phi = std::f64::consts::TAU * (i as f64 * INV_GOLDEN).fract();
            Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32).normalize()
        })
        .collect()
}

/// A rotation drawn uniformly from the probe's seed (Shoemake, "Uniform Random Rotations",
/// Graphics Gems III, 1992), so that neighbouring probes do not share directions.
fn probe_rotation(seed: u32) -> Quat {
    let unit = |h: u32| (h >> 8) as f32 * (1.0 / 16_777_216.0);
    let a = hash32(seed ^ 0x5eed_0001);
    let b = hash32(a ^ 0x9e37_79b9);
    let c = hash32(b ^ 0x85eb_ca6b);
    let (u1, u2, u3) = (unit(a), unit(b) * std::f32::consts::TAU, unit(c) * std::f32::consts::TAU);
    let (s1, s2) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quat::from_xyzw(s1 * u2.sin(), s1 * u2.cos(), s2 * u3.sin(), s2 * u3.cos()).normalize()
}

/// Bakes probes `first..first + chunk.len()` at the world positions `chunk`.
fn bake_chunk(
    ctx: &Context,
    origin: DVec3,
    first: u32,
    chunk: &[Vec3],
    directions: &[Vec3],
    (environment, sky): (Option<&super::Environment>, Vec3),
    ambient: Vec3,
) -> (Vec<Probe>, BakeStats) {
    let t0 = std::time::Instant::now();
    let mut stats = BakeStats::default();
    let n = directions.len();
    let render: Vec<Vec3> = chunk.iter().map(|p| (p.as_dvec3() - origin).as_vec3()).collect();
    let seeds: Vec<u32> = (0..chunk.len() as u32).map(|i| hash32((first + i) ^ 0x9b0b_e5ed)).collect();

    // The sampled part: one ray per probe and direction, probe-major.
    let mut rays = Vec::with_capacity(chunk.len() * n);
    for (p, &seed) in render.iter().zip(&seeds) {
        let q = probe_rotation(seed);
        rays.extend(directions.iter().map(|&d| Ray::new(*p, q * d, 0.0, f32::INFINITY)));
    }
    stats.samples += rays.len() as u64;
    let hits = closest_hits(ctx.scene, ctx.path, &rays);
    let mut seen = vec![Vec3::ZERO; rays.len()];
    let mut back = vec![0u32; chunk.len()];
    let mut points = Vec::new();
    let mut point_ray = Vec::new();
    for (i, (ray, hit)) in rays.iter().zip(&hits).enumerate() {
        if !hit.is_hit() {
            seen[i] = super::environment::sky_seen(environment, sky, ray.direction);
            continue;
        }
        let inst = &ctx.scene.instances[hit.instance as usize];
        let material = &ctx.scene.materials[inst.material as usize];
        if !material.double_sided && is_back_face(ctx.scene, ray, hit) {
            back[i / n] += 1;
            continue;
        }
        let s = surface_point(inst, hit.triangle, hit.u, hit.v, -ray.direction);
        points.push(Point { s, instance: hit.instance, seed: hash32(seeds[i / n] ^ hash32(i as u32 % n as u32)) });
        point_ray.push(i);
    }
    let mut lit = Vec::new();
    ctx.light(&points, &mut lit, None, None, &mut stats);
    for (&i, v) in point_ray.iter().zip(&lit) {
        seen[i] = *v;
    }

    // The lights: one shadow ray per probe and light, each its own "pixel" of `delivered`.
    let mut shadow = ShadowRays::default();
    let mut toward = Vec::new();
    for (k, p) in render.iter().enumerate() {
        for (j, light) in ctx.lights.lights.iter().enumerate() {
            let Some(inc) = light.incident(*p, ctx.falloff) else { continue };
            if !(inc.radiance.max_element() > 0.0) || !inc.radiance.is_finite() {
                continue;
            }
            let t_max = if inc.distance.is_finite() { inc.distance * (1.0 - SHADOW_RAY_SHORTENING) } else { f32::INFINITY };
            shadow.push(*p, inc.to_light, t_max, shadow.len() as u32, inc.radiance, j as u32);
            toward.push((k, inc.to_light));
        }
    }
    let mut delivered = vec![Vec3::ZERO; shadow.len()];
    let occluded = ctx.trace_shadow(&mut shadow, &mut delivered, &mut stats);
    stats.shadow_rays += shadow.len() as u64;
    stats.shadow_occluded += occluded;

    // Each direction's share of the sphere, 4π/n, times 1/π from rendered value to radiance.
    let weight = 4.0 / n as f32;
    let mut probes: Vec<Probe> = chunk
        .iter()
        .enumerate()
        .map(|(k, &position)| {
            let mut sh = [Vec3::ZERO; 9];
            // A uniform ambient `l_a` (rendered value) adds `l_a / π · ∫Y00` to c_00 only.
            sh[0] = ambient * (2.0 * std::f32::consts::PI.sqrt() / std::f32::consts::PI);
            for (ray, v) in rays[k * n..(k + 1) * n].iter().zip(&seen[k * n..(k + 1) * n]) {
                let y = sh_basis(ray.direction);
                for (c, y) in sh.iter_mut().zip(y) {
                    *c += *v * (y * weight);
                }
            }
            Probe { position, sh, validity: 1.0 - back[k] as f32 / n as f32 }
        })
        .collect();
    for ((k, d), l) in toward.iter().zip(&delivered) {
        let y = sh_basis(*d);
        for (c, y) in probes[*k].sh.iter_mut().zip(y) {
            *c += *l * y;
        }
    }
    stats.seconds = t0.elapsed().as_secs_f64();
    (probes, stats)
}

/// What `probes.json` holds (see [`write_probes`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ProbesJson {
    pub version: u32,
    pub count: usize,
    /// Sample directions per probe.
    pub samples: u32,
    /// The bounce light setting of the bake (absent: one bounce, black sky). Its `samples` are the
    /// lightmaps' paths per point; the probes trace one path per sample direction.
    pub bounce: Option<super::ManifestBounce>,
    pub basis: &'static str,
    /// `[l, m]` of the 9 coefficients in storage order.
    pub order: Vec<[i32; 2]>,
    /// The basis functions in storage order, of the unit direction `(x, y, z)` in world axes.
    pub functions: [&'static str; 9],
    pub units: &'static str,
    pub irradiance: &'static str,
    /// File name (relative to this file) of the coefficients, and their layout.
    pub binary: &'static str,
    pub layout: &'static str,
    /// World-space positions (metres), in probe order.
    pub positions: Vec<[f32; 3]>,
    /// Per probe: the fraction of sample rays that did not meet a single-sided surface from behind.
    pub validity: Vec<f32>,
}

/// The probes' entry in the bake manifest: the two files.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ManifestProbes {
    pub file: String,
    pub binary: String,
    pub count: usize,
}

fn probes_json(out: &ProbeOutput) -> ProbesJson {
    ProbesJson {
        version: 1,
        count: out.probes.len(),
        samples: out.samples,
        bounce: out.bounce.map(|b| super::ManifestBounce::of(b, out.environment.as_deref())),
        basis: "real spherical harmonics, l <= 2, orthonormal over the sphere (Ramamoorthi & Hanrahan 2001, eq. 3; Sloan, Stupid SH Tricks, 2008), no Condon-Shortley phase",
        order: SH_ORDER.iter().map(|&(l, m)| [l, m]).collect(),
        functions: [
            "0.282095",
            "0.488603 * y",
            "0.488603 * z",
            "0.488603 * x",
            "1.092548 * x * y",
            "1.092548 * y * z",
            "0.315392 * (3 * z * z - 1)",
            "1.092548 * x * z",
            "0.546274 * (x * x - y * y)",
        ],
        units: "c_lm = integral of L(w) Y_lm(w) over the sphere, L the incoming radiance, linear RGB; a light adds (what it delivers at the probe, as in the bake) * Y_lm(toward it); a surface or sky of rendered value v adds v / pi",
        irradiance: "E(n) = sum of A_l * c_lm * Y_lm(n), A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4: the value an irradiance lightmap holds on a surface of normal n at the probe; a diffuse surface of albedo r renders as r * E",
        binary: PROBES_BIN,
        layout: "little-endian f32, 27 per probe, probe-major: coefficient k (order above), then R, G, B: value (probe * 9 + k) * 3 + channel",
        positions: out.probes.iter().map(|p| p.position.to_array()).collect(),
        validity: out.probes.iter().map(|p| p.validity).collect(),
    }
}

/// `probes.bin`'s bytes (layout in [`ProbesJson::layout`]).
pub fn probes_bin(out: &ProbeOutput) -> Vec<u8> {
    out.probes.iter().flat_map(|p| p.sh.iter().flat_map(|c| c.to_array())).flat_map(f32::to_le_bytes).collect()
}

/// Writes `probes.json` and `probes.bin` under temporary names in `staged` (renamed by its commit).
pub(crate) fn stage_probes(out: &ProbeOutput, dir: &Path, staged: &mut Staged) -> Result<ManifestProbes, BakeError> {
    let json_path = dir.join(PROBES_JSON);
    let json = serde_json::to_vec_pretty(&probes_json(out)).map_err(|source| BakeError::Json { path: json_path.clone(), source })?;
    let bin_path = dir.join(PROBES_BIN);
    let bytes = probes_bin(out);
    staged.write(&bin_path, |w| w.write_all(&bytes)).map_err(|source| BakeError::Io { path: bin_path.clone(), source })?;
    staged.write(&json_path, |w| w.write_all(&json)).map_err(|source| BakeError::Io { path: json_path.clone(), source })?;
    Ok(ManifestProbes { file: PROBES_JSON.into(), binary: PROBES_BIN.into(), count: out.probes.len() })
}

/// Writes `probes.json` and `probes.bin` into `dir` (created if missing), each under a temporary
/// name renamed once both are written, so a failure leaves neither behind. Returns the files written.
pub fn write_probes(out: &ProbeOutput, dir: &Path) -> Result<Vec<PathBuf>, BakeError> {
    std::fs::create_dir_all(dir).map_err(|source| BakeError::Io { path: dir.to_path_buf(), source })?;
    let mut staged = Staged::new();
    stage_probes(out, dir, &mut staged)?;
    staged.commit().map_err(|e| BakeError::Io { path: e.path, source: e.source })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∫ Y_a Y_b dω = δ_ab over the Fibonacci set: the basis is orthonormal and the set integrates
    /// degree-4 polynomials closely.
    #[test]
    fn basis_is_orthonormal_over_the_sphere() {
        let n = 4096;
        let dirs = sphere_directions(n);
        let mut gram = [[0.0f64; 9]; 9];
        for d in &dirs {
            let y = sh_basis(*d);
            for a in 0..9 {
                for b in 0..9 {
                    gram[a][b] += (y[a] * y[b]) as f64 * 4.0 * std::f64::consts::PI / n as f64;
                }
            }
        }
        for (a, row) in gram.iter().enumerate() {
            for (b, g) in row.iter().enumerate() {
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((g - want).abs() < 2e-3, "<Y{a}, Y{b}> = {g}");
            }
        }
    }

    /// A delta light of value l from ω, projected and convolved, gives l·max(n·ω, 0) up to the L2
    /// truncation of the clamped cosine: `E(t) = l·(1/4 + t/2 + 5/16·(3t² − 1)/2)` at `t = n·ω`, at
    /// most `3l/32` (at `t = 0`) from the clamped cosine.
    #[test]
    fn irradiance_of_a_delta_light_is_the_clamped_cosine_up_to_l2_truncation() {
        let w = Vec3::new(0.3, 0.8, -0.52).normalize();
        let y = sh_basis(w);
        let probe = Probe { position: Vec3::ZERO, sh: y.map(Vec3::splat), validity: 1.0 };
        for n in sphere_directions(64) {
            let e = probe.irradiance(n).x;
            assert!((e - n.dot(w).max(0.0)).abs() < 0.1, "{n}: {e} vs {}", n.dot(w).max(0.0));
        }
        // Along the light, exactly Σ Â_l (2l+1)/(4π) = 1/4 + 1/2 + 5/16.
        assert!((probe.irradiance(w).x - (0.25 + 0.5 + 0.3125)).abs() < 1e-5);
    }

    #[test]
    fn rotations_are_unit_and_differ_per_probe() {
        let (a, b) = (probe_rotation(1), probe_rotation(2));
        assert!((a.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        assert!((a * Vec3::Z - b * Vec3::Z).length() > 1e-3);
    }

    #[test]
    fn settings_are_checked() {
        let ok = ProbeSettings::default();
        assert!(check_probe_settings(&ok).is_ok());
        let bad = [
            ProbeSettings { samples: 0, ..ok.clone() },
            ProbeSettings { samples: MAX_PROBE_SAMPLES + 1, ..ok.clone() },
            ProbeSettings { placement: ProbePlacement::Grid { counts: [2, 0, 2], bounds: None }, ..ok.clone() },
            ProbeSettings { placement: ProbePlacement::Grid { counts: [1024, 1024, 2], bounds: None }, ..ok.clone() },
            ProbeSettings { placement: ProbePlacement::Grid { counts: [2; 3], bounds: Some((Vec3::ONE, Vec3::ZERO)) }, ..ok.clone() },
            ProbeSettings { placement: ProbePlacement::Points(vec![]), ..ok.clone() },
            ProbeSettings { placement: ProbePlacement::Points(vec![Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)]), ..ok.clone() },
        ];
        for s in bad {
            assert!(matches!(check_probe_settings(&s), Err(BakeError::InvalidSettings(_))), "{s:?}");
        }
    }
}
