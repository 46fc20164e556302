//! The profiler on given rays: traces the slots of a [ray file](crate::profile::ray_file) one ray at a time and
//! in SIMD packets, and compares both with each other and, when given, with another tracer's answers
//! for the same rays (the peers' Embree harness writes both files with `--dump-rays`).
//!
//! Work is split into jobs of [`JOB_SLOTS`] slots that the threads take in turn. In the default
//! [`SlotOrder::Slots`], packets are runs of K consecutive slots, as the other tracer's were, with
//! empty slots as inactive lanes; the other orders rearrange each job's rays first (untimed). The
//! single-ray path skips empty slots. Mrays/s counts the non-empty slots over the wall time of a pass that
//! only traces (rays in, answers out), as the harness measures. The BVH is built in the file's
//! coordinates (no camera-relative origin), so the rays are traced exactly as written.
//!
//! ```no_run
//! use raylit::profile::ProfileOptions;
//! use raylit::profile::rays::{profile_rays, Query, SlotOrder};
//! use raylit::profile::ray_file::{read_hits, read_rays};
//! let mut scene = raylit::scene::load_scene(Some("spheres1m.glb".as_ref()), &Default::default()).unwrap();
//! let rays = read_rays("spheres1m.shadow.rays".as_ref()).unwrap();
//! let embree = read_hits("spheres1m.shadow.hits".as_ref()).unwrap();
//! let report = profile_rays(&mut scene.world, &rays, Query::Occlusion, SlotOrder::Grouped, Some(&embree), Default::default(), &ProfileOptions::default()).unwrap();
//! println!("{report}");
//! ```

use std::time::{Duration, Instant};

use glam::{DVec3, Vec3};
use hecs::World;
use rayon::prelude::*;
use serde::Serialize;

use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::stats::{PacketStats, TraversalCounts64};
use raylit_systems::accel::packet::{intersect_rays, occluded_rays, Isa, Tuning};
use raylit_systems::render::prepare_frame::{prepare_scene, update_transforms};
use raylit_systems::accel::ray::{Hit, Ray};
use raylit_systems::reference::ReferenceGeometry;
use raylit_systems::render::trace_shadow_rays::{adaptive_order, grouped_order};
use raylit_systems::{BuildPreset, BvhCache};

use crate::profile::{cpu_since, on_threads, thread_cpu_time, CountsReport, PacketReport, ProfileOptions, RunSetup, Stat};
use crate::profile::ray_file::{RaySlots, ReferenceHits, SlotHit};

/// Slots per job: a 16 × 16 pixel block of the harness's slot order, which is also its job size.
pub const JOB_SLOTS: usize = 256;

/// The harness's tolerance on t when it compares two tracers: `|Δt| ≤ 1e-5 · max(1, t)`.
pub const T_TOLERANCE: f32 = 1e-5;

/// What the rays ask.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Query {
    /// The closest hit (camera rays).
    Closest,
    /// Any hit (shadow rays).
    Occlusion,
}

/// In what order, and so in which packets, the slots are traced. Orders are computed before timing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SlotOrder {
    /// File order: packets are the file's runs of K slots, empty slots as inactive lanes (what the
    /// other tracer's packet modes were given).
    #[default]
    Slots,
    /// Each job's non-empty slots in file order, so packets have no holes (what a stream call such as
    /// Embree's `rtcOccluded1M` is given: the active rays of one block).
    Compact,
    /// Each job's non-empty slots grouped as raylit groups a shadow-ray stream
    /// ([`grouped_order`]: direction octant, then the origin's Morton code).
    Grouped,
    /// What raylit's renderer does with each tile's shadow rays ([`adaptive_order`], the default
    /// [`raylit_systems::ShadowOrder`]): file order when consecutive origins lie close together,
    /// else `Grouped`.
    Adaptive,
}

impl SlotOrder {
    pub const ALL: [SlotOrder; 4] = [SlotOrder::Slots, SlotOrder::Compact, SlotOrder::Grouped, SlotOrder::Adaptive];
    pub fn name(self) -> &'static str {
        match self {
            SlotOrder::Slots => "slots",
            SlotOrder::Compact => "compact",
            SlotOrder::Grouped => "grouped",
            SlotOrder::Adaptive => "adaptive",
        }
    }
}

/// One job's rays in the order they are traced, and the slot each came from.
struct Job {
    rays: Vec<Ray>,
    slots: Vec<u32>,
}

fn jobs(slots: &RaySlots, order: SlotOrder) -> Vec<Job> {
    slots
        .rays
        .chunks(JOB_SLOTS)
        .enumerate()
        .map(|(j, chunk)| {
            let base = (j * JOB_SLOTS) as u32;
            let mut index: Vec<u32> = match order {
                SlotOrder::Slots => (0..chunk.len() as u32).collect(),
                _ => (0..chunk.len() as u32).filter(|&i| !RaySlots::is_empty_slot(&chunk[i as usize])).collect(),
            };
            if matches!(order, SlotOrder::Grouped | SlotOrder::Adaptive) {
                // The ray-file rays as a one-light stream, so the renderer's own orders apply.
                let mut stream = ShadowRays::default();
                for &i in &index {
                    let r = &chunk[i as usize];
                    stream.push(r.origin, r.direction, r.t_max, i, Vec3::ZERO, 0);
                }
                let sorted = if order == SlotOrder::Grouped { grouped_order(&stream) } else { adaptive_order(&stream) };
                index = sorted.into_iter().map(|k| index[k as usize]).collect();
            }
            Job { rays: index.iter().map(|&i| chunk[i as usize]).collect(), slots: index.into_iter().map(|i| base + i).collect() }
        })
        .collect()
}

/// Why [`profile_rays`] could not run.
#[derive(Debug, thiserror::Error)]
pub enum ProfileRaysError {
    /// The reference answers fewer or more slots than the ray file has.
    #[error("the reference answers {reference} slots, the ray file has {rays}")]
    SlotCount { rays: usize, reference: usize },
    /// The reference answers another query than the one asked.
    #[error("the reference holds {reference:?} answers, but {asked:?} was asked")]
    Kind { asked: Query, reference: Query },
}

/// One path's figures.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RaysPathReport {
    pub path: String,
    /// Wall clock, all threads (median over rounds).
    pub mrays_per_s: f64,
    pub mrays_per_s_stat: Stat,
    /// Rays / summed job time.
    pub mrays_per_s_per_thread: f64,
    /// Rays / summed thread CPU time.
    pub mrays_per_cpu_s: f64,
    pub counts: CountsReport,
    pub packets: Option<PacketReport>,
}

/// How raylit's answers compare with the reference's, over the non-empty slots.
#[derive(Clone, Debug, Default, Serialize)]
pub struct ReferenceReport {
    pub slots_compared: u64,
    /// Slots whose answers differ in any way below.
    pub mismatches: u64,
    /// One hits and the other misses (closest), or occluded against unoccluded (occlusion).
    pub hit_or_miss: u64,
    /// Both hit, with t further apart than [`T_TOLERANCE`].
    pub t: u64,
    /// Both hit, t within tolerance, another triangle (an edge both triangles share, as a rule).
    pub triangle: u64,
    /// Whether triangles were compared: only when the scene is one instance, whose triangle index is
    /// the file's primitive index.
    pub triangles_compared: bool,
    /// Hits (closest) or occluded slots, raylit's and the reference's.
    pub raylit_hits: u64,
    pub reference_hits: u64,
    /// The first [`LISTED_SLOTS`] slots that differ, to look at.
    pub mismatched_slots: Vec<u32>,
    /// Who is right, on the first [`ARBITRATED_SLOTS`] slots that differ.
    pub arbiter: ArbiterReport,
}

/// Slots that differ listed in the report, at most.
pub const LISTED_SLOTS: usize = 100;
/// Slots that differ settled by the f64 arbiter, at most.
pub const ARBITRATED_SLOTS: usize = 200;

/// Where raylit and the reference differ, the f64 closest hit among all triangles
/// ([`ReferenceGeometry`]: the reference renderer's scene, triangle test and BVH, in world space; the
/// same answer as a loop over every triangle), and which
/// of the two it agrees with: a hit at a t within [`T_TOLERANCE`] of the f64 closest hit (any
/// triangle, since rays through a shared edge hit both), or the same miss / occlusion.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct ArbiterReport {
    pub slots: u64,
    pub raylit_only: u64,
    pub reference_only: u64,
    /// Both within tolerance of the f64 answer (the two differ only in the triangle at an edge).
    pub both: u64,
    pub neither: u64,
}

/// What [`profile_rays`] found. JSON through `serde`, text through `Display`.
#[derive(Clone, Debug, Serialize)]
pub struct RaysReport {
    pub query: Query,
    pub order: SlotOrder,
    pub slots: usize,
    pub rays: usize,
    #[serde(flatten)]
    pub setup: RunSetup,
    pub single: RaysPathReport,
    pub packet: RaysPathReport,
    /// Packet / single Mrays/s.
    pub speedup: f64,
    /// Both paths gave the same answer on every slot (closest: instance, triangle, t, u, v bits).
    pub paths_identical: bool,
    pub reference: Option<ReferenceReport>,
}

/// Answers for every slot of a pass.
enum Answers {
    Closest(Vec<Hit>),
    Occlusion(Vec<bool>),
}

struct PassResult {
    wall: Duration,
    thread_time: Duration,
    cpu_time: Duration,
    packets: PacketStats,
    answers: Answers,
    counts: Vec<TraversalCounts>,
}

/// `trace` on every non-empty slot of `rays`, one ray at a time (`empty` for the others), with each
/// ray's counters written to `counts` when it is not empty.
fn single_rays<T: Copy>(rays: &[Ray], empty: T, counts: &mut [TraversalCounts], trace: impl Fn(&Ray, &mut TraversalCounts) -> T) -> Vec<T> {
    let mut out = vec![empty; rays.len()];
    for (i, r) in rays.iter().enumerate().filter(|(_, r)| !RaySlots::is_empty_slot(r)) {
        let mut c = TraversalCounts::default();
        out[i] = trace(r, &mut c);
        if let Some(slot) = counts.get_mut(i) {
            *slot = c;
        }
    }
    out
}

/// One pass over all jobs on `isa` (`None`: single rays), in parallel over jobs. Answers and counts
/// are scattered back to slot order after the timed part.
fn trace_pass(scene: &SceneBvh, jobs: &[Job], slot_count: usize, query: Query, isa: Option<Isa>, tuning: Tuning, count: bool) -> PassResult {
    let start = Instant::now();
    // One task per job, as the renderer's tiles (see `raylit_systems::render::schedule`): jobs of uneven cost
    // (sparse against full slots) otherwise left one thread idle for the end of the pass.
    let done: Vec<_> = jobs
        .par_iter()
        .with_max_len(1)
        .map(|job| {
            let t0 = Instant::now();
            let c0 = thread_cpu_time();
            let rays = &job.rays[..];
            let mut stats = PacketStats::default();
            let mut totals = TraversalCounts64::default();
            let mut counts = if count { vec![TraversalCounts::default(); rays.len()] } else { Vec::new() };
            let answers = match (query, isa) {
                (Query::Closest, None) => Answers::Closest(single_rays(rays, Hit::MISS, &mut counts, |r, c| scene.intersect(r, c))),
                (Query::Occlusion, None) => Answers::Occlusion(single_rays(rays, false, &mut counts, |r, c| scene.occluded(r, c))),
                (Query::Closest, Some(isa)) => {
                    let mut hits = vec![Hit::MISS; rays.len()];
                    let c = count.then_some(&mut counts[..]);
                    intersect_rays(isa, scene, rays, &[], &mut hits, c, &mut stats, &mut totals, tuning);
                    Answers::Closest(hits)
                }
                (Query::Occlusion, Some(isa)) => {
                    let mut visible = vec![true; rays.len()];
                    let order: Vec<u32> = (0..rays.len() as u32).collect();
                    let c = count.then_some(&mut counts[..]);
                    occluded_rays(isa, scene, rays, &order, &mut visible, c, &mut stats, &mut totals, tuning);
                    Answers::Occlusion(visible.into_iter().map(|v| !v).collect())
                }
            };
            (t0.elapsed(), cpu_since(c0), stats, answers, counts)
        })
        .collect();
    let wall = start.elapsed();
    let mut out = PassResult {
        wall,
        thread_time: Duration::ZERO,
        cpu_time: Duration::ZERO,
        packets: PacketStats::default(),
        answers: match query {
            Query::Closest => Answers::Closest(vec![Hit::MISS; slot_count]),
            Query::Occlusion => Answers::Occlusion(vec![false; slot_count]),
        },
        counts: if count { vec![TraversalCounts::default(); slot_count] } else { Vec::new() },
    };
    for (job, (t, cpu, stats, answers, counts)) in jobs.iter().zip(done) {
        out.thread_time += t;
        out.cpu_time += cpu;
        out.packets += stats;
        for (k, &slot) in job.slots.iter().enumerate() {
            if count {
                out.counts[slot as usize] = counts[k];
            }
            match (&mut out.answers, &answers) {
                (Answers::Closest(all), Answers::Closest(a)) => all[slot as usize] = a[k],
                (Answers::Occlusion(all), Answers::Occlusion(a)) => all[slot as usize] = a[k],
                _ => unreachable!("one query per pass"),
            }
        }
    }
    out
}

fn compare_with_reference(slots: &RaySlots, answers: &Answers, reference: &ReferenceHits, triangles_compared: bool) -> ReferenceReport {
    let mut r = ReferenceReport { triangles_compared, ..Default::default() };
    for (i, ray) in slots.rays.iter().enumerate() {
        if RaySlots::is_empty_slot(ray) {
            continue;
        }
        r.slots_compared += 1;
        let (hit_or_miss, t, triangle) = match (answers, reference) {
            (Answers::Closest(hits), ReferenceHits::Closest(reference)) => {
                let h = hits[i];
                r.raylit_hits += h.is_hit() as u64;
                match reference[i] {
                    SlotHit::Hit { t, triangle } => {
                        r.reference_hits += 1;
                        if !h.is_hit() {
                            (true, false, false)
                        } else if (h.t - t).abs() > T_TOLERANCE * t.max(1.0) {
                            (false, true, false)
                        } else {
                            (false, false, triangles_compared && h.triangle != triangle)
                        }
                    }
                    SlotHit::Miss | SlotHit::Empty => (h.is_hit(), false, false),
                }
            }
            (Answers::Occlusion(blocked), ReferenceHits::Occlusion(reference)) => {
                r.raylit_hits += blocked[i] as u64;
                r.reference_hits += (reference[i] == Some(true)) as u64;
                (reference[i] != Some(blocked[i]), false, false)
            }
            _ => unreachable!("kinds checked by profile_rays"),
        };
        r.hit_or_miss += hit_or_miss as u64;
        r.t += t as u64;
        r.triangle += triangle as u64;
        if hit_or_miss || t || triangle {
            r.mismatches += 1;
            if r.mismatched_slots.len() < LISTED_SLOTS.max(ARBITRATED_SLOTS) {
                r.mismatched_slots.push(i as u32);
            }
        }
    }
    r
}

fn arbitrate(world: &World, slots: &RaySlots, answers: &Answers, reference: &ReferenceHits, mismatched: &[u32]) -> ArbiterReport {
    if mismatched.is_empty() {
        // Nothing to settle: skip gathering the whole scene in f64 (a million triangles on spheres1m).
        return ArbiterReport::default();
    }
    let geometry = ReferenceGeometry::new(world);
    let near = |t: f32, exact: f64| ((t as f64) - exact).abs() <= T_TOLERANCE as f64 * exact.max(1.0);
    let verdicts: Vec<(bool, bool)> = mismatched
        .par_iter()
        .take(ARBITRATED_SLOTS)
        .map(|&slot| {
            let i = slot as usize;
            let r = &slots.rays[i];
            let exact = geometry.closest_t(r.origin.as_dvec3(), r.direction.as_dvec3(), r.t_min as f64, r.t_max as f64);
            match (answers, reference) {
                (Answers::Closest(hits), ReferenceHits::Closest(reference)) => {
                    let h = hits[i];
                    let raylit = match exact {
                        None => !h.is_hit(),
                        Some(e) => h.is_hit() && near(h.t, e),
                    };
                    let other = match (exact, reference[i]) {
                        (None, SlotHit::Hit { .. }) => false,
                        (None, _) => true,
                        (Some(e), SlotHit::Hit { t, .. }) => near(t, e),
                        (Some(_), _) => false,
                    };
                    (raylit, other)
                }
                (Answers::Occlusion(blocked), ReferenceHits::Occlusion(reference)) => {
                    (blocked[i] == exact.is_some(), reference[i] == Some(exact.is_some()))
                }
                _ => unreachable!("kinds checked by profile_rays"),
            }
        })
        .collect();
    let mut r = ArbiterReport { slots: verdicts.len() as u64, ..Default::default() };
    for (raylit, other) in verdicts {
        match (raylit, other) {
            (true, true) => r.both += 1,
            (true, false) => r.raylit_only += 1,
            (false, true) => r.reference_only += 1,
            (false, false) => r.neither += 1,
        }
    }
    r
}

fn answers_identical(a: &Answers, b: &Answers) -> bool {
    let key = |h: &Hit| (h.instance, h.triangle, h.t.to_bits(), h.u.to_bits(), h.v.to_bits());
    match (a, b) {
        (Answers::Closest(a), Answers::Closest(b)) => a.iter().map(key).eq(b.iter().map(key)),
        (Answers::Occlusion(a), Answers::Occlusion(b)) => a == b,
        _ => false,
    }
}

/// Profiles `query` on the slots of `rays` against the scene in `world` (see the module doc), on
/// `options.threads` threads, `options.repeat` rounds with the two paths alternating inside each.
pub fn profile_rays(
    world: &mut World,
    rays: &RaySlots,
    query: Query,
    order: SlotOrder,
    reference: Option<&ReferenceHits>,
    preset: BuildPreset,
    options: &ProfileOptions,
) -> Result<RaysReport, ProfileRaysError> {
    if let Some(r) = reference {
        if r.slots() != rays.rays.len() {
            return Err(ProfileRaysError::SlotCount { rays: rays.rays.len(), reference: r.slots() });
        }
        let kind = match r {
            ReferenceHits::Closest(_) => Query::Closest,
            ReferenceHits::Occlusion(_) => Query::Occlusion,
        };
        if kind != query {
            return Err(ProfileRaysError::Kind { asked: query, reference: kind });
        }
    }
    Ok(on_threads(options.threads, || profile_here(world, rays, query, order, reference, preset, options)))
}

fn profile_here(
    world: &mut World,
    slots: &RaySlots,
    query: Query,
    order: SlotOrder,
    reference: Option<&ReferenceHits>,
    preset: BuildPreset,
    options: &ProfileOptions,
) -> RaysReport {
    let isa = options.isa.unwrap_or_else(Isa::detect).or_detected();
    let tuning = options.tuning;
    // The frame's stages up to the BVH, in the file's coordinates (render space = world space).
    update_transforms(world, &mut |_| {});
    let mut cache = BvhCache::new(preset);
    prepare_scene(world, DVec3::ZERO, &mut cache);
    let scene = &cache.scene;
    let ray_count = slots.ray_count();
    let paths = [None, Some(isa)];
    let jobs = jobs(slots, order);
    let n = slots.rays.len();

    let mut samples: [[Vec<f64>; 3]; 2] = Default::default();
    for _ in 0..options.repeat.max(1) {
        for (p, &path) in paths.iter().enumerate() {
            let pass = trace_pass(scene, &jobs, n, query, path, tuning, false);
            let rate = |d: Duration| ray_count as f64 / d.as_secs_f64().max(1e-12) / 1e6;
            samples[p][0].push(rate(pass.wall));
            samples[p][1].push(rate(pass.thread_time));
            samples[p][2].push(rate(pass.cpu_time));
        }
    }
    let counted: Vec<PassResult> = paths.iter().map(|&path| trace_pass(scene, &jobs, n, query, path, tuning, true)).collect();
    let triangles_compared = scene.instances.len() == 1;
    let reference = reference.map(|r| {
        let mut report = compare_with_reference(slots, &counted[0].answers, r, triangles_compared);
        report.arbiter = arbitrate(world, slots, &counted[0].answers, r, &report.mismatched_slots);
        report.mismatched_slots.truncate(LISTED_SLOTS);
        report
    });
    let non_empty: Vec<bool> = slots.rays.iter().map(|r| !RaySlots::is_empty_slot(r)).collect();
    let report = |p: usize| {
        let counts: Vec<TraversalCounts> =
            counted[p].counts.iter().zip(&non_empty).filter(|(_, &n)| n).map(|(c, _)| *c).collect();
        RaysPathReport {
            path: if p == 0 { "single".into() } else { format!("packet ({isa})") },
            mrays_per_s: Stat::of(&samples[p][0]).median,
            mrays_per_s_stat: Stat::of(&samples[p][0]),
            mrays_per_s_per_thread: Stat::of(&samples[p][1]).median,
            mrays_per_cpu_s: Stat::of(&samples[p][2]).median,
            counts: CountsReport::of(&counts),
            packets: (p == 1).then(|| PacketReport::of(&counted[1].packets)),
        }
    };
    let (single, packet) = (report(0), report(1));
    RaysReport {
        query,
        order,
        slots: slots.rays.len(),
        rays: ray_count,
        setup: RunSetup::new(scene, isa, options.repeat, tuning),
        speedup: if single.mrays_per_s > 0.0 { packet.mrays_per_s / single.mrays_per_s } else { 0.0 },
        single,
        packet,
        paths_identical: answers_identical(&counted[0].answers, &counted[1].answers),
        reference,
    }
}

impl RaysReport {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the report serialises")
    }
}

impl std::fmt::Display for RaysReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let what = match self.query {
            Query::Closest => "closest hit",
            Query::Occlusion => "occlusion",
        };
        writeln!(
            f,
            "{} rays in {} slots ({what}, {} order); {}",
            self.rays,
            self.slots,
            self.order.name(),
            self.setup
        )?;
        writeln!(f, "\n{:<32}{:>22}{:>22}", "", "single", "packet")?;
        let (s, p) = (&self.single, &self.packet);
        let row = |f: &mut std::fmt::Formatter<'_>, name: &str, a: String, b: String| writeln!(f, "{name:<32}{a:>22}{b:>22}");
        let stat = |x: &Stat| format!("{:.2} ±{:.0}%", x.median, 50.0 * x.spread);
        row(f, "Mrays/s (all threads)", stat(&s.mrays_per_s_stat), stat(&p.mrays_per_s_stat))?;
        row(f, "Mrays/s per thread", format!("{:.2}", s.mrays_per_s_per_thread), format!("{:.2}", p.mrays_per_s_per_thread))?;
        row(f, "Mrays/s per CPU second", format!("{:.2}", s.mrays_per_cpu_s), format!("{:.2}", p.mrays_per_cpu_s))?;
        writeln!(f, "per ray (mean / p50 / p90 / p99 / max)")?;
        let d = |x: &crate::profile::Dist| format!("{:.1}/{}/{}/{}/{}", x.mean, x.p50, x.p90, x.p99, x.max);
        row(f, "  nodes", d(&s.counts.nodes), d(&p.counts.nodes))?;
        row(f, "  leaves", d(&s.counts.leaves), d(&p.counts.leaves))?;
        row(f, "  triangle tests", d(&s.counts.triangles), d(&p.counts.triangles))?;
        if let Some(r) = &p.packets {
            writeln!(f, "packets: {r}")?;
        }
        writeln!(f, "speed-up packet/single: {:.2}×", self.speedup)?;
        if let Some(r) = &self.reference {
            writeln!(
                f,
                "against the reference: {} of {} slots differ (hit/miss {}, t beyond 1e-5·max(1, t) {}, triangle {}{}); hits: raylit {}, reference {}",
                r.mismatches,
                r.slots_compared,
                r.hit_or_miss,
                r.t,
                r.triangle,
                if r.triangles_compared { "" } else { " (not compared: several instances)" },
                r.raylit_hits,
                r.reference_hits
            )?;
            let a = &r.arbiter;
            if a.slots > 0 {
                writeln!(
                    f,
                    "the f64 arbiter on {} of them agrees with raylit only {}, with the reference only {}, with both {}, with neither {}",
                    a.slots, a.raylit_only, a.reference_only, a.both, a.neither
                )?;
            }
        }
        write!(f, "paths identical: {}", self.paths_identical)
    }
}
