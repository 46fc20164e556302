//! The profiler: renders the same frame with the single-ray and the packet tracer and reports, per
//! path, where the time goes and how the traversal behaves.
//!
//! What it does, for `options.repeat` rounds (the two paths alternate inside each round, so that both
//! see the same machine state; medians and spreads are over rounds):
//! 1. a whole frame per path with [`render_frame`] (fresh BVH each time): time per stage (BVH build,
//!    ray generation, primary traversal, shading, shadow traversal, output);
//! 2. traversal alone, per path, on rays prepared once (the frame's camera rays in pixel blocks and the
//!    shadow-ray streams shading emitted for them): wall time of the primary pass and of the shadow
//!    pass (in both shadow orders), giving Mrays/s per ray type, and per thread from summed tile time.
//!
//! Then, untimed: per-ray counts of nodes visited / leaves / triangle tests for both paths
//! (mean, p50/p90/p99/max), lane utilisation and fallback share of the packets, the shadow rays each
//! skip rule saved, whether both paths gave identical images, hits and shadow results, and a heat map of
//! nodes visited per pixel per path ([`ProfileReport::write_heatmaps`]).
//!
//! ```no_run
//! use raylit::profile::{profile, ProfileOptions};
//! let mut world = raylit_systems::testing::scenes::spheres_on_ground(9, 3, false);
//! let settings = raylit_systems::RenderSettings { width: 1024, height: 768, ..Default::default() };
//! let report = profile(&mut world, &settings, &ProfileOptions { repeat: 5, ..Default::default() }).unwrap();
//! println!("{report}");
//! report.write_json("profile.json".as_ref()).unwrap();
//! report.write_heatmaps("heatmaps".as_ref()).unwrap();
//! ```

pub mod accuracy;
pub mod flip;
pub mod ray_file;
pub mod rays;
pub mod refit;

use std::path::Path;
use std::time::{Duration, Instant};

use glam::DVec3;
use hecs::World;
use rayon::prelude::*;
use serde::Serialize;

use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::accel::streams::{RayBatch, ShadowRays};
use raylit_systems::render::tiles::{tiles, Tile};
use raylit_systems::stats::{PacketStats, SkipCounters, TraversalCounts64};
use raylit_systems::accel::packet::{intersect_rays, occluded_rays, Isa, Tuning};
use raylit_systems::accel::ray::{Hit, Ray};
use raylit_systems::render::render_tiles::FramePlan;
use raylit_systems::render::trace_shadow_rays::{adaptive_order, by_light_order, grouped_order};
use raylit_systems::{render_frame, BvhCache, RenderError, RenderSettings, ShadowOrder, TracePath};

use crate::output::{atomic, OutputError};
use crate::profile::ray_file::{write_rays, RaySlots};

/// How to profile.
#[derive(Clone, Debug)]
pub struct ProfileOptions {
    /// Worker threads; `None`: rayon's default (one per core).
    pub threads: Option<usize>,
    /// Rounds to take medians over (at least 1).
    pub repeat: u32,
    /// Packet instruction set; `None`: the widest this CPU has.
    pub isa: Option<Isa>,
    /// The packet tracer's trade-offs (fallback threshold, grouped leaf tests).
    pub tuning: Tuning,
}

impl Default for ProfileOptions {
    fn default() -> Self {
        Self { threads: None, repeat: 3, isa: None, tuning: Tuning::default() }
    }
}

/// The rays of one frame, prepared once so that every timed pass traces exactly the same rays.
pub struct FrameRays {
    pub cache: BvhCache,
    /// Where render space's origin lies in the world (the camera position): rays and BVH are relative
    /// to it.
    pub world_origin: DVec3,
    pub tiles: Vec<TileRays>,
    pub build_time: Duration,
    pub skipped: SkipCounters,
}

/// One tile's camera rays and the shadow rays shading emitted for their hits, with both orders.
pub struct TileRays {
    pub tile: Tile,
    pub camera: RayBatch,
    pub shadow: ShadowRays,
    pub grouped: Vec<u32>,
    pub by_light: Vec<u32>,
    pub adaptive: Vec<u32>,
    pub pixel_order: Vec<u32>,
}

impl FrameRays {
    pub fn scene(&self) -> &SceneBvh {
        &self.cache.scene
    }
    pub fn primary_rays(&self) -> usize {
        self.tiles.iter().map(|t| t.camera.rays.len()).sum()
    }
    pub fn shadow_rays(&self) -> usize {
        self.tiles.iter().map(|t| t.shadow.len()).sum()
    }

    /// The frame's camera and shadow rays as ray-file slots in world coordinates, laid out as the
    /// packet path traces them with `lanes`-wide packets: each screen block of camera rays, and the
    /// shadow rays of each tile in the default order, split into runs of `lanes` that each start a
    /// packet of slots, padded with empty slots. Another tracer given these slots (`embree_bench
    /// --rays-in`) traces raylit's rays in raylit's packets.
    pub fn ray_slots(&self, lanes: usize) -> (RaySlots, RaySlots) {
        let lanes = lanes.max(1);
        let to_world = |r: &Ray| Ray { origin: (r.origin.as_dvec3() + self.world_origin).as_vec3(), ..*r };
        let push_packets = |out: &mut Vec<Ray>, rays: &mut dyn Iterator<Item = Ray>| {
            let mut n = 0;
            for r in rays {
                out.push(to_world(&r));
                n += 1;
            }
            out.resize(out.len() + (lanes - n % lanes) % lanes, RaySlots::EMPTY);
        };
        let (mut primary, mut shadow) = (Vec::new(), Vec::new());
        for t in &self.tiles {
            let rays = &t.camera.rays;
            let starts: Vec<usize> = if t.camera.blocks.is_empty() { vec![0] } else { t.camera.blocks.iter().map(|&b| b as usize).collect() };
            for (j, &start) in starts.iter().enumerate() {
                let end = starts.get(j + 1).copied().unwrap_or(rays.len());
                for run in rays[start..end].chunks(lanes) {
                    push_packets(&mut primary, &mut run.iter().copied());
                }
            }
            for run in t.adaptive.chunks(lanes) {
                push_packets(&mut shadow, &mut run.iter().map(|&i| t.shadow.ray(i as usize)));
            }
        }
        (RaySlots { rays: primary }, RaySlots { rays: shadow })
    }

    /// Writes [`FrameRays::ray_slots`] to `PREFIX.primary.rays` and `PREFIX.shadow.rays`; returns
    /// their paths.
    pub fn write_ray_files(&self, prefix: &Path, lanes: usize) -> Result<[std::path::PathBuf; 2], OutputError> {
        let (primary, shadow) = self.ray_slots(lanes);
        let name = |kind: &str| {
            let mut p = prefix.as_os_str().to_owned();
            p.push(format!(".{kind}.rays"));
            std::path::PathBuf::from(p)
        };
        let paths = [name("primary"), name("shadow")];
        write_rays(&paths[0], &primary)?;
        write_rays(&paths[1], &shadow)?;
        Ok(paths)
    }
}

/// Prepares the frame as the renderer does (the same stages, settings and shading options) and keeps
/// sample 0's camera rays (in the packet path's pixel blocks) and the shadow rays shading emitted for
/// them, per tile.
pub fn prepare_frame(world: &mut World, settings: &RenderSettings) -> Result<FrameRays, RenderError> {
    let mut cache = BvhCache::new(settings.build_preset);
    let prepared = raylit_systems::render::prepare_frame::prepare_frame(world, &mut cache, settings, &mut |_| {})?;
    let prepared_tiles: Vec<(TileRays, SkipCounters)> = {
        let plan = FramePlan::new(&cache.scene, &prepared.scene.lights, &prepared.view, settings);
        let opts = plan.shade_options();
        let scene = &cache.scene;
        tiles(settings.width, settings.height, settings.tile_size)
            .par_iter()
            .with_max_len(1)
            .map(|tile| {
                let mut camera = RayBatch::default();
                plan.camera_rays(tile, 0, &mut camera);
                let hits: Vec<Hit> = camera.rays.iter().map(|r| scene.intersect(r, &mut TraversalCounts::default())).collect();
                let mut radiance = vec![glam::Vec3::ZERO; tile.pixel_count()];
                let mut shadow = ShadowRays::default();
                let mut skipped = SkipCounters::default();
                plan.shade(&opts, &camera, &hits, 1.0, &mut radiance, &mut shadow, &mut skipped);
                let grouped = grouped_order(&shadow);
                let by_light = by_light_order(&shadow);
                let adaptive = adaptive_order(&shadow);
                let pixel_order = (0..shadow.len() as u32).collect();
                (TileRays { tile: *tile, camera, shadow, grouped, by_light, adaptive, pixel_order }, skipped)
            })
            .collect()
    };
    let mut skipped = SkipCounters::default();
    let mut out = Vec::with_capacity(prepared_tiles.len());
    for (t, s) in prepared_tiles {
        skipped += s;
        out.push(t);
    }
    let build_time = prepared.scene.build_time;
    Ok(FrameRays { cache, world_origin: prepared.view.world_origin, tiles: out, build_time, skipped })
}

/// CPU time the calling thread has used so far (`CLOCK_THREAD_CPUTIME_ID`): unlike wall time it does
/// not grow while other processes hold the core, which is what a shared development machine needs.
/// `None` where the platform has no such clock.
pub fn thread_cpu_time() -> Option<Duration> {
    #[cfg(unix)]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: clock_gettime writes one timespec through a valid pointer.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0 {
            return Some(Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32));
        }
    }
    None
}

/// What one traversal pass over a [`FrameRays`] measured.
#[derive(Clone, Debug, Default)]
pub struct Pass {
    pub wall: Duration,
    /// Summed over tiles (thread time).
    pub thread_time: Duration,
    /// Thread CPU time summed over tiles (zero where unavailable).
    pub cpu_time: Duration,
    pub rays: u64,
    pub packets: PacketStats,
    pub totals: TraversalCounts64,
    /// Closest hits (primary pass) per tile, or visibility (shadow pass) per tile.
    pub hits: Vec<Vec<Hit>>,
    pub visible: Vec<Vec<bool>>,
    /// Per-ray counters in tile order, when asked for.
    pub counts: Vec<TraversalCounts>,
}

impl Pass {
    pub fn mrays_per_s(&self) -> f64 {
        self.rays as f64 / self.wall.as_secs_f64().max(1e-12) / 1e6
    }
    pub fn mrays_per_s_per_thread(&self) -> f64 {
        self.rays as f64 / self.thread_time.as_secs_f64().max(1e-12) / 1e6
    }
    /// Rays per second of CPU time (per thread, not counting time other processes took).
    pub fn mrays_per_cpu_s(&self) -> f64 {
        self.rays as f64 / self.cpu_time.as_secs_f64().max(1e-12) / 1e6
    }
}

type TilePass<T> = ((Duration, Duration), PacketStats, TraversalCounts64, Vec<T>, Vec<TraversalCounts>);

fn collect_pass<T>(rays: u64, wall: Duration, parts: Vec<TilePass<T>>) -> (Pass, Vec<Vec<T>>) {
    let mut pass = Pass { wall, rays, ..Default::default() };
    let mut out = Vec::with_capacity(parts.len());
    for ((t, cpu), p, c, r, counts) in parts {
        pass.thread_time += t;
        pass.cpu_time += cpu;
        pass.packets += p;
        pass.totals += c;
        pass.counts.extend(counts);
        out.push(r);
    }
    (pass, out)
}

/// Thread CPU time since `start` (a [`thread_cpu_time`] reading); zero where there is no such clock.
pub(crate) fn cpu_since(start: Option<Duration>) -> Duration {
    match (start, thread_cpu_time()) {
        (Some(a), Some(b)) => b.saturating_sub(a),
        _ => Duration::ZERO,
    }
}

/// Traces every tile's camera rays on `path` (in parallel over tiles, on the current rayon pool).
pub fn trace_primary_pass(frame: &FrameRays, path: TracePath, tuning: Tuning, count: bool) -> Pass {
    let scene = frame.scene();
    let start = Instant::now();
    let parts: Vec<_> = frame
        .tiles
        .par_iter()
        .with_max_len(1)
        .map(|t| {
            let t0 = Instant::now();
            let c0 = thread_cpu_time();
            let rays = &t.camera.rays;
            let mut hits = vec![Hit::MISS; rays.len()];
            let mut stats = PacketStats::default();
            let mut totals = TraversalCounts64::default();
            let mut counts = if count { vec![TraversalCounts::default(); rays.len()] } else { Vec::new() };
            match path.isa() {
                None => {
                    for (i, r) in rays.iter().enumerate() {
                        let mut c = TraversalCounts::default();
                        hits[i] = scene.intersect(r, &mut c);
                        totals += c;
                        if count {
                            counts[i] = c;
                        }
                    }
                }
                Some(isa) => {
                    let c = count.then_some(&mut counts[..]);
                    intersect_rays(isa, scene, rays, &t.camera.blocks, &mut hits, c, &mut stats, &mut totals, tuning);
                }
            }
            ((t0.elapsed(), cpu_since(c0)), stats, totals, hits, counts)
        })
        .collect();
    let wall = start.elapsed();
    let (mut pass, hits) = collect_pass(frame.primary_rays() as u64, wall, parts);
    pass.hits = hits;
    pass
}

/// Traces every tile's shadow-ray stream on `path` in `order`.
pub fn trace_shadow_pass(frame: &FrameRays, path: TracePath, order: ShadowOrder, tuning: Tuning, count: bool) -> Pass {
    let scene = frame.scene();
    let start = Instant::now();
    let parts: Vec<_> = frame
        .tiles
        .par_iter()
        .with_max_len(1)
        .map(|t| {
            let t0 = Instant::now();
            let c0 = thread_cpu_time();
            let rays = &t.shadow;
            let sequence = match order {
                ShadowOrder::Pixel => &t.pixel_order,
                ShadowOrder::Grouped => &t.grouped,
                ShadowOrder::ByLight => &t.by_light,
                ShadowOrder::Adaptive => &t.adaptive,
            };
            let mut visible = vec![false; rays.len()];
            let mut stats = PacketStats::default();
            let mut totals = TraversalCounts64::default();
            let mut counts = if count { vec![TraversalCounts::default(); rays.len()] } else { Vec::new() };
            match path.isa() {
                None => {
                    for &i in sequence {
                        let i = i as usize;
                        let mut c = TraversalCounts::default();
                        visible[i] = !scene.occluded(&rays.ray(i), &mut c);
                        totals += c;
                        if count {
                            counts[i] = c;
                        }
                    }
                }
                Some(isa) => {
                    let c = count.then_some(&mut counts[..]);
                    occluded_rays(isa, scene, rays, sequence, &mut visible, c, &mut stats, &mut totals, tuning);
                }
            }
            ((t0.elapsed(), cpu_since(c0)), stats, totals, visible, counts)
        })
        .collect();
    let wall = start.elapsed();
    let (mut pass, visible) = collect_pass(frame.shadow_rays() as u64, wall, parts);
    pass.visible = visible;
    pass
}

/// Median, extremes and spread ((max − min) / median) of repeated measurements.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Stat {
    pub median: f64,
    pub min: f64,
    pub max: f64,
    pub spread: f64,
}

impl Stat {
    pub fn of(values: &[f64]) -> Stat {
        if values.is_empty() {
            return Stat::default();
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let median = if v.len() % 2 == 1 { v[v.len() / 2] } else { 0.5 * (v[v.len() / 2 - 1] + v[v.len() / 2]) };
        let (min, max) = (v[0], v[v.len() - 1]);
        Stat { median, min, max, spread: if median > 0.0 { (max - min) / median } else { 0.0 } }
    }
}

/// Distribution of a per-ray count.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Dist {
    pub mean: f64,
    pub p50: u32,
    pub p90: u32,
    pub p99: u32,
    pub max: u32,
}

impl Dist {
    pub fn of(mut v: Vec<u32>) -> Dist {
        if v.is_empty() {
            return Dist::default();
        }
        v.sort_unstable();
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        let mean = v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
        Dist { mean, p50: at(0.5), p90: at(0.9), p99: at(0.99), max: v[v.len() - 1] }
    }
}

/// Per-ray traversal work.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct CountsReport {
    pub nodes: Dist,
    pub leaves: Dist,
    pub triangles: Dist,
}

impl CountsReport {
    pub(crate) fn of(counts: &[TraversalCounts]) -> Self {
        CountsReport {
            nodes: Dist::of(counts.iter().map(|c| c.nodes).collect()),
            leaves: Dist::of(counts.iter().map(|c| c.leaves).collect()),
            triangles: Dist::of(counts.iter().map(|c| c.triangles).collect()),
        }
    }
}

/// How well the packets used their lanes.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct PacketReport {
    pub packets: u64,
    pub lanes: u32,
    /// Active lanes / K, averaged over packet node visits.
    pub node_lane_utilisation: f64,
    /// Active lanes / K, averaged over packet triangle tests.
    pub triangle_lane_utilisation: f64,
    /// Share of packets that dropped to single rays for part of their traversal.
    pub fallback_share: f64,
    /// Single-ray walks started per packet (one per lane and subtree handed over).
    pub single_walks_per_packet: f64,
    /// Share of all node visits (counted per ray) made by those single-ray walks.
    pub single_node_share: f64,
}

impl PacketReport {
    pub(crate) fn of(s: &PacketStats) -> Self {
        let k = s.lanes.max(1) as f64;
        let ratio = |a: u64, b: u64| if b > 0 { a as f64 / b as f64 } else { 0.0 };
        PacketReport {
            packets: s.packets,
            lanes: s.lanes,
            node_lane_utilisation: ratio(s.node_active_lanes, s.node_visits) / k,
            triangle_lane_utilisation: ratio(s.triangle_active_lanes, s.triangle_tests) / k,
            fallback_share: ratio(s.fallbacks, s.packets),
            single_walks_per_packet: ratio(s.single_walks, s.packets),
            single_node_share: ratio(s.single_nodes, s.single_nodes + s.node_active_lanes),
        }
    }
}

impl std::fmt::Display for PacketReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} packets, lane utilisation {:.0}% per node visit, {:.0}% per triangle test, {:.1}% fell back to single rays \
             ({:.1} single-ray walks per packet, making {:.0}% of node visits)",
            self.packets,
            100.0 * self.node_lane_utilisation,
            100.0 * self.triangle_lane_utilisation,
            100.0 * self.fallback_share,
            self.single_walks_per_packet,
            100.0 * self.single_node_share
        )
    }
}

/// Whole-frame time per stage in milliseconds. Stages inside tiles are thread time summed over tiles
/// (divide by the thread count for wall time); `frame_wall` is the frame's wall-clock time.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct StagesReport {
    pub bvh_build: Stat,
    pub ray_generation: Stat,
    pub primary: Stat,
    pub shading: Stat,
    pub shadow: Stat,
    pub output: Stat,
    pub frame_wall: Stat,
}

/// Everything measured for one path.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PathReport {
    pub path: String,
    pub stages_ms: StagesReport,
    /// Primary traversal alone, wall clock, all threads (median over rounds).
    pub primary_mrays_per_s: f64,
    pub primary_mrays_per_s_stat: Stat,
    /// Primary traversal per thread (rays / summed tile time).
    pub primary_mrays_per_s_per_thread: f64,
    /// Primary traversal per second of thread CPU time: what one thread does when it has a core to
    /// itself (the number to compare with quiet-machine single-thread figures).
    pub primary_mrays_per_cpu_s: f64,
    /// Shadow traversal alone in the default order ([`ShadowOrder::default`]).
    pub shadow_mrays_per_s: f64,
    pub shadow_mrays_per_s_stat: Stat,
    pub shadow_mrays_per_s_per_thread: f64,
    pub shadow_mrays_per_cpu_s: f64,
    /// Shadow traversal per order: `pixel`, `grouped`, `by_light` and `adaptive` (median Mrays/s; the orders are
    /// computed before timing, so the grouping sort is not included).
    pub shadow_pixel_order_mrays_per_s: f64,
    pub shadow_grouped_order_mrays_per_s: f64,
    pub shadow_by_light_order_mrays_per_s: f64,
    pub shadow_adaptive_order_mrays_per_s: f64,
    pub primary_counts: CountsReport,
    pub shadow_counts: CountsReport,
    pub primary_packets: Option<PacketReport>,
    pub shadow_packets: Option<PacketReport>,
}

/// Shadow rays saved by each skip rule of shading (`SkipCounters`).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct SkipReport {
    pub facing_away: u64,
    pub out_of_range: u64,
    pub zero_contribution: u64,
    pub no_direct_term: u64,
    pub specular_skipped: u64,
    /// Lights not visited at all: they cannot reach the hit instance.
    pub not_near_instance: u64,
}

/// The scene and tracer settings a profile ran with (both profilers report them, flattened into
/// their JSON).
#[derive(Clone, Debug, Serialize)]
pub struct RunSetup {
    pub triangles: usize,
    pub instances: usize,
    pub threads: usize,
    pub repeat: u32,
    /// Packet instruction set and width.
    pub isa: String,
    pub lanes: usize,
    pub fallback_below: u32,
    /// Whether leaf blocks that few lanes reach were tested K / 4 lanes × 4 triangles at a time.
    pub grouped_leaves: bool,
    /// What the single-ray walks (the single path, and the packets' fallbacks) run on this CPU
    /// ([`raylit_systems::accel::wide_bvh::single_ray_kernels`]).
    pub single_ray_kernels: &'static str,
}

impl RunSetup {
    pub(crate) fn new(scene: &SceneBvh, isa: Isa, repeat: u32, tuning: Tuning) -> Self {
        RunSetup {
            triangles: scene.triangle_count(),
            instances: scene.instances.len(),
            threads: rayon::current_num_threads(),
            repeat: repeat.max(1),
            isa: isa.name().into(),
            lanes: isa.lanes(),
            fallback_below: tuning.fallback_below,
            grouped_leaves: tuning.grouped_leaves,
            single_ray_kernels: raylit_systems::accel::wide_bvh::single_ray_kernels(),
        }
    }
}

impl std::fmt::Display for RunSetup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} triangles in {} instances; {} thread(s), {} round(s); packets: {} (K = {}), fallback below {} lanes, grouped leaf tests {}; single rays: {}",
            self.triangles,
            self.instances,
            self.threads,
            self.repeat,
            self.isa,
            self.lanes,
            self.fallback_below,
            if self.grouped_leaves { "on" } else { "off" },
            self.single_ray_kernels
        )
    }
}

/// What [`profile`] found. [`ProfileReport::to_json`] gives it as JSON; `Display` as text.
#[derive(Clone, Debug, Serialize)]
pub struct ProfileReport {
    pub width: u32,
    pub height: u32,
    pub primary_rays: usize,
    pub shadow_rays: usize,
    #[serde(flatten)]
    pub setup: RunSetup,
    pub single: PathReport,
    pub packet: PathReport,
    /// Packet / single, traversal alone.
    pub primary_speedup: f64,
    pub shadow_speedup: f64,
    pub frame_speedup: f64,
    /// The two paths' films are identical bit for bit.
    pub images_identical: bool,
    /// Closest hits identical (instance, triangle, t, u, v bits) and shadow results identical.
    pub hits_identical: bool,
    pub shadows_identical: bool,
    pub skipped: SkipReport,
    pub memory: MemoryReport,
    #[serde(skip)]
    pub heatmaps: Vec<(String, Vec<u32>)>,
}

/// Profiles the frame `settings` describes on the single-ray and packet paths (see the module doc).
pub fn profile(world: &mut World, settings: &RenderSettings, options: &ProfileOptions) -> Result<ProfileReport, RenderError> {
    profile_frame(world, settings, options).map(|(report, _)| report)
}

/// [`profile`], also handing back the rays it traced (to write them out with
/// [`FrameRays::write_ray_files`], for instance).
pub fn profile_frame(world: &mut World, settings: &RenderSettings, options: &ProfileOptions) -> Result<(ProfileReport, FrameRays), RenderError> {
    on_threads(options.threads, || profile_here(world, settings, options))
}

/// Runs `f` on a [`crate::threads::pool`] of `threads` workers, or on the current pool when a new
/// one cannot be started.
pub(crate) fn on_threads<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> T {
    match crate::threads::pool(threads) {
        Ok(pool) => pool.install(f),
        Err(_) => f(),
    }
}

fn profile_here(world: &mut World, settings: &RenderSettings, options: &ProfileOptions) -> Result<(ProfileReport, FrameRays), RenderError> {
    let isa = options.isa.unwrap_or_else(Isa::detect).or_detected();
    let packet_path = TracePath::PacketIsa(isa);
    let paths = [TracePath::Single, packet_path];
    let tuning = options.tuning;
    let frame_rays = prepare_frame(world, settings)?;
    let default_order = ShadowOrder::default();

    #[derive(Default)]
    struct Samples {
        stages: [Vec<f64>; 7],
        primary: Vec<f64>,
        primary_thread: Vec<f64>,
        primary_cpu: Vec<f64>,
        shadow: [Vec<f64>; 4],
        shadow_thread: [Vec<f64>; 4],
        shadow_cpu: [Vec<f64>; 4],
    }
    let mut samples: [Samples; 2] = Default::default();
    let mut films = [None, None];
    let ms = |d: Duration| d.as_secs_f64() * 1e3;
    for _ in 0..options.repeat.max(1) {
        for (p, &path) in paths.iter().enumerate() {
            let s = &mut samples[p];
            let frame_settings = RenderSettings { path, record_pixel_counts: false, ..settings.clone() };
            let start = Instant::now();
            let frame = render_frame(world, &mut BvhCache::default(), &frame_settings)?;
            let wall = start.elapsed();
            let t = frame.stats.times;
            for (i, d) in [t.bvh_build, t.ray_generation, t.primary, t.shading, t.shadow, t.resolve, wall].into_iter().enumerate() {
                s.stages[i].push(ms(d));
            }
            films[p] = Some(frame.film);
            let primary = trace_primary_pass(&frame_rays, path, tuning, false);
            s.primary.push(primary.mrays_per_s());
            s.primary_thread.push(primary.mrays_per_s_per_thread());
            s.primary_cpu.push(primary.mrays_per_cpu_s());
            for (o, order) in ShadowOrder::ALL.into_iter().enumerate() {
                let shadow = trace_shadow_pass(&frame_rays, path, order, tuning, false);
                s.shadow[o].push(shadow.mrays_per_s());
                s.shadow_thread[o].push(shadow.mrays_per_s_per_thread());
                s.shadow_cpu[o].push(shadow.mrays_per_cpu_s());
            }
        }
    }

    // Untimed: per-ray counts, identity of results, heat maps.
    let counted: Vec<(Pass, Pass)> = paths
        .iter()
        .map(|&path| (trace_primary_pass(&frame_rays, path, tuning, true), trace_shadow_pass(&frame_rays, path, default_order, tuning, true)))
        .collect();
    let key = |h: &Hit| (h.instance, h.triangle, h.t.to_bits(), h.u.to_bits(), h.v.to_bits());
    let hits_identical = counted[0].0.hits.iter().flatten().map(key).eq(counted[1].0.hits.iter().flatten().map(key));
    let shadows_identical = counted[0].1.visible == counted[1].1.visible;
    let bits = |f: &Option<raylit_systems::Film>| f.as_ref().map(|f| f.pixels.iter().flat_map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>());
    let images_identical = bits(&films[0]) == bits(&films[1]);
    let mut heatmaps = Vec::new();
    for (p, &path) in paths.iter().enumerate() {
        let s = RenderSettings { path, record_pixel_counts: true, ..settings.clone() };
        let frame = render_frame(world, &mut BvhCache::default(), &s)?;
        heatmaps.push((["single", "packet"][p].to_string(), frame.pixel_nodes.unwrap_or_default()));
    }

    let order_index = ShadowOrder::ALL.iter().position(|&o| o == default_order).unwrap_or(0);
    let reports: Vec<PathReport> = (0..2)
        .map(|p| {
            let s = &samples[p];
            let st = |i: usize| Stat::of(&s.stages[i]);
            let (primary, shadow) = &counted[p];
            PathReport {
                path: if p == 0 { "single".into() } else { format!("packet ({isa})") },
                stages_ms: StagesReport {
                    bvh_build: st(0),
                    ray_generation: st(1),
                    primary: st(2),
                    shading: st(3),
                    shadow: st(4),
                    output: st(5),
                    frame_wall: st(6),
                },
                primary_mrays_per_s: Stat::of(&s.primary).median,
                primary_mrays_per_s_stat: Stat::of(&s.primary),
                primary_mrays_per_s_per_thread: Stat::of(&s.primary_thread).median,
                primary_mrays_per_cpu_s: Stat::of(&s.primary_cpu).median,
                shadow_mrays_per_s: Stat::of(&s.shadow[order_index]).median,
                shadow_mrays_per_s_stat: Stat::of(&s.shadow[order_index]),
                shadow_mrays_per_s_per_thread: Stat::of(&s.shadow_thread[order_index]).median,
                shadow_mrays_per_cpu_s: Stat::of(&s.shadow_cpu[order_index]).median,
                shadow_pixel_order_mrays_per_s: Stat::of(&s.shadow[0]).median,
                shadow_grouped_order_mrays_per_s: Stat::of(&s.shadow[1]).median,
                shadow_by_light_order_mrays_per_s: Stat::of(&s.shadow[2]).median,
                shadow_adaptive_order_mrays_per_s: Stat::of(&s.shadow[3]).median,
                primary_counts: CountsReport::of(&primary.counts),
                shadow_counts: CountsReport::of(&shadow.counts),
                primary_packets: (p == 1).then(|| PacketReport::of(&primary.packets)),
                shadow_packets: (p == 1).then(|| PacketReport::of(&shadow.packets)),
            }
        })
        .collect();
    let [single, packet]: [PathReport; 2] = reports.try_into().expect("two paths");
    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
    let k = frame_rays.skipped;
    let report = ProfileReport {
        width: settings.width,
        height: settings.height,
        primary_rays: frame_rays.primary_rays(),
        shadow_rays: frame_rays.shadow_rays(),
        setup: RunSetup::new(frame_rays.scene(), isa, options.repeat, tuning),
        primary_speedup: ratio(packet.primary_mrays_per_s, single.primary_mrays_per_s),
        shadow_speedup: ratio(packet.shadow_mrays_per_s, single.shadow_mrays_per_s),
        frame_speedup: ratio(single.stages_ms.frame_wall.median, packet.stages_ms.frame_wall.median),
        single,
        packet,
        images_identical,
        hits_identical,
        shadows_identical,
        skipped: SkipReport {
            facing_away: k.facing_away,
            out_of_range: k.out_of_range,
            zero_contribution: k.zero_contribution,
            no_direct_term: k.no_direct_term,
            specular_skipped: k.specular_skipped,
            not_near_instance: k.not_near_instance,
        },
        memory: MemoryReport::of(&frame_rays.cache.memory(), settings),
        heatmaps,
    };
    Ok((report, frame_rays))
}

/// A perceptually ordered ramp (black → blue → magenta → orange → yellow → white), `x` in `[0, 1]`.
fn heat_colour(x: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 6] =
        [[0.0, 0.0, 0.0], [0.1, 0.1, 0.6], [0.7, 0.1, 0.6], [1.0, 0.45, 0.1], [1.0, 0.9, 0.2], [1.0, 1.0, 1.0]];
    let x = x.clamp(0.0, 1.0) * (STOPS.len() - 1) as f32;
    let i = (x as usize).min(STOPS.len() - 2);
    let f = x - i as f32;
    let c = |k: usize| ((STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f) * 255.0).round() as u8;
    [c(0), c(1), c(2)]
}

impl ProfileReport {
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the report serialises")
    }

    /// Writes [`ProfileReport::to_json`] to `path` (atomically).
    pub fn write_json(&self, path: &Path) -> std::io::Result<()> {
        let json = self.to_json();
        atomic::write(path, json.as_bytes())
    }

    /// Writes `heatmap_single.png` and `heatmap_packet.png` into `dir` (created if missing): nodes
    /// visited per pixel (primary + shadow rays), on one scale for both, the maximum white. Returns
    /// the paths written.
    pub fn write_heatmaps(&self, dir: &Path) -> std::io::Result<Vec<std::path::PathBuf>> {
        std::fs::create_dir_all(dir)?;
        let max = self.heatmaps.iter().flat_map(|(_, v)| v.iter().copied()).max().unwrap_or(1).max(1);
        let mut written = Vec::new();
        for (name, counts) in &self.heatmaps {
            if counts.len() != (self.width * self.height) as usize {
                continue;
            }
            let mut img = image::RgbImage::new(self.width, self.height);
            for (i, px) in img.pixels_mut().enumerate() {
                *px = image::Rgb(heat_colour(counts[i] as f32 / max as f32));
            }
            let path = dir.join(format!("heatmap_{name}.png"));
            atomic::write_with(&path, |w| img.write_to(w, image::ImageFormat::Png).map_err(std::io::Error::other))?;
            written.push(path);
        }
        Ok(written)
    }
}

/// Memory the frame's scene holds, per distinct triangle (see [`raylit_systems::MemoryUse`]), and the
/// frame's own buffers.
#[derive(Clone, Debug, Serialize)]
pub struct MemoryReport {
    /// Distinct triangles (instances of one mesh count once).
    pub triangles: usize,
    pub mesh_data_bytes: usize,
    pub binary_tree_bytes: usize,
    pub wide_node_bytes: usize,
    pub triangle_block_bytes: usize,
    pub top_level_bytes: usize,
    /// Mesh data and every tree, per triangle.
    pub scene_bytes_per_triangle: f64,
    /// The film (one RGBA f32 per pixel) and the other per-frame buffers a render allocates, as the
    /// memory budget reckons them ([`crate::budget::FRAME_BYTES_PER_PIXEL`] per pixel).
    pub frame_buffer_bytes: u64,
    /// The process's peak resident memory when the report was made (this includes the profiler's
    /// own copies of every ray), or null where the system does not report it.
    pub peak_resident_bytes: Option<u64>,
}

impl MemoryReport {
    fn of(m: &raylit_systems::MemoryUse, settings: &RenderSettings) -> Self {
        let pixels = u64::from(settings.width) * u64::from(settings.height);
        Self {
            triangles: m.triangles,
            mesh_data_bytes: m.mesh_data,
            binary_tree_bytes: m.binary_trees,
            wide_node_bytes: m.wide_nodes,
            triangle_block_bytes: m.triangle_blocks,
            top_level_bytes: m.top_level,
            scene_bytes_per_triangle: m.per_triangle(m.total()),
            frame_buffer_bytes: pixels * crate::budget::FRAME_BYTES_PER_PIXEL,
            peak_resident_bytes: crate::budget::peak_resident_bytes(),
        }
    }
}

impl std::fmt::Display for MemoryReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let per = |b: usize| if self.triangles == 0 { 0.0 } else { b as f64 / self.triangles as f64 };
        write!(
            f,
            "memory per triangle ({} distinct): {:.1} B = mesh data {:.1} + binary trees {:.1} + wide nodes {:.1} + triangle blocks {:.1} + top level {:.1}; frame buffers {}",
            self.triangles,
            self.scene_bytes_per_triangle,
            per(self.mesh_data_bytes),
            per(self.binary_tree_bytes),
            per(self.wide_node_bytes),
            per(self.triangle_block_bytes),
            per(self.top_level_bytes),
            crate::budget::human(self.frame_buffer_bytes),
        )?;
        if let Some(peak) = self.peak_resident_bytes {
            write!(f, "; peak resident {}", crate::budget::human(peak))?;
        }
        Ok(())
    }
}

impl std::fmt::Display for ProfileReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}×{}, {} primary + {} shadow rays: {}",
            self.width, self.height, self.primary_rays, self.shadow_rays, self.setup
        )?;
        writeln!(f, "\n{:<32}{:>14}{:>14}", "", "single", "packet")?;
        let row = |f: &mut std::fmt::Formatter<'_>, name: &str, a: String, b: String| writeln!(f, "{name:<32}{a:>14}{b:>14}");
        let (s, p) = (&self.single, &self.packet);
        let stat = |x: &Stat| format!("{:.2} ±{:.0}%", x.median, 50.0 * x.spread);
        row(f, "primary Mrays/s (all threads)", stat(&s.primary_mrays_per_s_stat), stat(&p.primary_mrays_per_s_stat))?;
        row(f, "primary Mrays/s per thread", format!("{:.2}", s.primary_mrays_per_s_per_thread), format!("{:.2}", p.primary_mrays_per_s_per_thread))?;
        row(f, "primary Mrays/s per CPU second", format!("{:.2}", s.primary_mrays_per_cpu_s), format!("{:.2}", p.primary_mrays_per_cpu_s))?;
        row(f, "shadow Mrays/s (all threads)", stat(&s.shadow_mrays_per_s_stat), stat(&p.shadow_mrays_per_s_stat))?;
        row(f, "shadow Mrays/s per thread", format!("{:.2}", s.shadow_mrays_per_s_per_thread), format!("{:.2}", p.shadow_mrays_per_s_per_thread))?;
        row(f, "shadow Mrays/s per CPU second", format!("{:.2}", s.shadow_mrays_per_cpu_s), format!("{:.2}", p.shadow_mrays_per_cpu_s))?;
        row(f, "shadow Mrays/s, pixel order", format!("{:.2}", s.shadow_pixel_order_mrays_per_s), format!("{:.2}", p.shadow_pixel_order_mrays_per_s))?;
        row(f, "shadow Mrays/s, grouped order", format!("{:.2}", s.shadow_grouped_order_mrays_per_s), format!("{:.2}", p.shadow_grouped_order_mrays_per_s))?;
        row(f, "shadow Mrays/s, by-light order", format!("{:.2}", s.shadow_by_light_order_mrays_per_s), format!("{:.2}", p.shadow_by_light_order_mrays_per_s))?;
        row(f, "shadow Mrays/s, adaptive order", format!("{:.2}", s.shadow_adaptive_order_mrays_per_s), format!("{:.2}", p.shadow_adaptive_order_mrays_per_s))?;
        writeln!(f, "frame stages, ms (median; in-tile stages are thread time summed over tiles)")?;
        for (name, a, b) in [
            ("  BVH build", s.stages_ms.bvh_build, p.stages_ms.bvh_build),
            ("  ray generation", s.stages_ms.ray_generation, p.stages_ms.ray_generation),
            ("  primary traversal", s.stages_ms.primary, p.stages_ms.primary),
            ("  shading", s.stages_ms.shading, p.stages_ms.shading),
            ("  shadow traversal", s.stages_ms.shadow, p.stages_ms.shadow),
            ("  output", s.stages_ms.output, p.stages_ms.output),
            ("  whole frame (wall)", s.stages_ms.frame_wall, p.stages_ms.frame_wall),
        ] {
            row(f, name, format!("{:.1}", a.median), format!("{:.1}", b.median))?;
        }
        writeln!(f, "per ray (mean / p50 / p90 / p99 / max)")?;
        let d = |x: &Dist| format!("{:.1}/{}/{}/{}/{}", x.mean, x.p50, x.p90, x.p99, x.max);
        for (name, a, b) in [
            ("  primary nodes", &s.primary_counts.nodes, &p.primary_counts.nodes),
            ("  primary leaves", &s.primary_counts.leaves, &p.primary_counts.leaves),
            ("  primary triangle tests", &s.primary_counts.triangles, &p.primary_counts.triangles),
            ("  shadow nodes", &s.shadow_counts.nodes, &p.shadow_counts.nodes),
            ("  shadow leaves", &s.shadow_counts.leaves, &p.shadow_counts.leaves),
            ("  shadow triangle tests", &s.shadow_counts.triangles, &p.shadow_counts.triangles),
        ] {
            writeln!(f, "{name:<32}{:>22}{:>22}", d(a), d(b))?;
        }
        for (name, r) in [("primary packets", &p.primary_packets), ("shadow packets", &p.shadow_packets)] {
            if let Some(r) = r {
                writeln!(f, "{name}: {r}")?;
            }
        }
        writeln!(
            f,
            "speed-up packet/single: primary {:.2}×, shadow {:.2}×, whole frame {:.2}×",
            self.primary_speedup, self.shadow_speedup, self.frame_speedup
        )?;
        let k = &self.skipped;
        writeln!(
            f,
            "shadow rays saved by shading: facing away {}, out of range {}, zero contribution {}, no direct term {}, not near the instance {} (specular evaluations skipped: {})",
            k.facing_away, k.out_of_range, k.zero_contribution, k.no_direct_term, k.not_near_instance, k.specular_skipped
        )?;
        writeln!(f, "{}", self.memory)?;
        write!(
            f,
            "images identical: {}, hits identical: {}, shadows identical: {}",
            self.images_identical, self.hits_identical, self.shadows_identical
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profiles_a_small_scene_and_writes_its_outputs() {
        let mut world = raylit_systems::testing::scenes::spheres_on_ground(2, 1, true);
        let settings = RenderSettings { width: 40, height: 30, ..Default::default() };
        let report = profile(&mut world, &settings, &ProfileOptions { threads: Some(1), repeat: 1, ..Default::default() }).unwrap();
        assert!(report.images_identical && report.hits_identical && report.shadows_identical);
        assert_eq!(report.setup.threads, 1);
        let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
        for path in ["single", "packet"] {
            assert!(json[path]["primary_mrays_per_s"].as_f64().unwrap() > 0.0);
            assert!(json[path]["shadow_mrays_per_s"].as_f64().unwrap() > 0.0);
        }
        assert_eq!(json["images_identical"], serde_json::Value::Bool(true));
        // Memory: the distinct meshes' triangles, counted from the world; every triangle sits in a
        // four-wide leaf block of 3 vertices × 4 lanes × 3 floats (at least 36 bytes a triangle).
        let mut seen = std::collections::HashSet::new();
        let triangles: usize = world
            .query::<&raylit_systems::Mesh>()
            .iter()
            .filter(|m| seen.insert(std::sync::Arc::as_ptr(&m.0)))
            .map(|m| m.0.triangle_count())
            .sum();
        let m = &report.memory;
        assert_eq!(m.triangles, triangles);
        assert!(m.triangle_block_bytes >= 36 * triangles, "{m:?}");
        assert!(m.mesh_data_bytes > 12 * triangles, "three u32 indices a triangle, and the vertices: {m:?}");
        let sum = m.mesh_data_bytes + m.binary_tree_bytes + m.wide_node_bytes + m.triangle_block_bytes + m.top_level_bytes;
        assert!((m.scene_bytes_per_triangle - sum as f64 / triangles as f64).abs() < 1e-9);
        assert_eq!(json["memory"]["triangles"], triangles);
        let dir = std::env::temp_dir().join(format!("raylit-profile-test-{}", std::process::id()));
        let written = report.write_heatmaps(&dir).unwrap();
        assert_eq!(written.len(), 2);
        report.write_json(&dir.join("report.json")).unwrap();
        assert!(dir.join("report.json").exists());
        assert!(!format!("{report}").is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Grouped leaf tests (K / 4 lanes × 4 triangles) must find what per-triangle tests find, and do
    /// the same (lane, triangle) tests, on every instruction set, with and without single-ray fallback.
    #[test]
    fn grouped_leaf_tests_change_no_hit_and_no_count() {
        let mut world = raylit_systems::testing::scenes::spheres_on_ground(3, 2, true);
        let settings = RenderSettings { width: 96, height: 64, ..Default::default() };
        let frame = prepare_frame(&mut world, &settings).unwrap();
        let key = |p: &Pass| -> Vec<_> { p.hits.iter().flatten().map(|h| (h.instance, h.triangle, h.t.to_bits(), h.u.to_bits(), h.v.to_bits())).collect() };
        let single = trace_primary_pass(&frame, TracePath::Single, Tuning::default(), false);
        let single_shadow = trace_shadow_pass(&frame, TracePath::Single, ShadowOrder::default(), Tuning::default(), false);
        for isa in Isa::available() {
            let path = TracePath::PacketIsa(isa);
            for fallback_below in [1, raylit_systems::accel::packet::FALLBACK_LANES] {
                let on = Tuning { fallback_below, grouped_leaves: true };
                let off = Tuning { grouped_leaves: false, ..on };
                let (a, b) = (trace_primary_pass(&frame, path, on, true), trace_primary_pass(&frame, path, off, true));
                assert_eq!(key(&a), key(&single), "{isa:?}: grouped packets against single rays");
                assert_eq!(key(&b), key(&single), "{isa:?}: per-triangle packets against single rays");
                assert_eq!(a.counts, b.counts, "{isa:?}: the same tests per ray");
                let order = ShadowOrder::default();
                let (c, d) = (trace_shadow_pass(&frame, path, order, on, true), trace_shadow_pass(&frame, path, order, off, true));
                assert_eq!(c.visible, single_shadow.visible, "{isa:?}: grouped shadows");
                assert_eq!(d.visible, single_shadow.visible, "{isa:?}: per-triangle shadows");
                if isa.lanes() >= 8 {
                    // The grouped test ran: fewer SIMD tests for the same pairs.
                    assert!(a.packets.triangle_tests < b.packets.triangle_tests, "{isa:?}: {:?} {:?}", a.packets, b.packets);
                    assert!(c.packets.triangle_tests < d.packets.triangle_tests, "{isa:?}: shadows {:?} {:?}", c.packets, d.packets);
                } else {
                    assert_eq!(a.packets, b.packets, "{isa:?}: K < 8 never groups");
                }
            }
        }
    }
}
