//! Refit against rebuild over an animated sequence: what `RenderSettings::refit_rebuild_ratio` trades.
//!
//! A skinned or morphed mesh's bottom-level tree is refitted each frame (same tree, boxes recomputed)
//! until its SAH cost has grown past the ratio times its cost at the last build; then it is rebuilt.
//! A low ratio rebuilds often (build time per frame up, trees close to fresh), a high one refits
//! on (build time down, trees degrade and tracing slows). The choice never changes the image: the
//! report checks every frame of every row is bit-identical to the default ratio's.
//!
//! Each row is one ratio. A timed sample renders the whole sequence (frames `0..frames` at `fps`
//! of the clip, a fresh [`BvhCache`] so the first frame builds), and counts the time per frame;
//! rows are timed interleaved as in [`crate::profile::accuracy`]. Untimed, per row: the trees'
//! quality, the SAH cost of each deforming mesh's tree over the cost of a fresh build of the same
//! pose (mean and worst over frames and meshes: 1 is a fresh tree), and how many rebuilds and refits
//! the ratio made.

use std::io::Write;
use std::time::{Duration, Instant};

use raylit_systems::accel::build_bvh::{build_blas, sah_cost};
use raylit_systems::hecs::World;
use raylit_systems::*;

use crate::animation::{render_animated_frame, AnimationSet};
use crate::profile::accuracy::{interleave, median_and_spread, ranks, repeats_for, speedup, within_noise, Timing, TimingOptions};

/// What the refit report varies.
#[derive(Clone, Debug)]
pub struct RefitOptions {
    /// Ratios to compare (each a row; the default ratio is added first when missing).
    pub ratios: Vec<f32>,
    /// Frames of the sequence, from frame 0.
    pub frames: u32,
    pub fps: f64,
    pub timing: TimingOptions,
}

impl Default for RefitOptions {
    fn default() -> Self {
        Self { ratios: vec![0.0, 1.1, 1.25, 1.5, 2.0, 4.0, f32::INFINITY], frames: 48, fps: 24.0, timing: TimingOptions::default() }
    }
}

/// One ratio, measured over the sequence.
#[derive(Clone, Debug)]
pub struct RefitRow {
    pub ratio: f32,
    /// The whole frame (animation, skinning, BVH, tracing, shading), per frame.
    pub timing: Timing,
    /// Median BVH update time per frame (build, refit or reuse).
    pub bvh: Duration,
    pub speedup: f64,
    pub within_noise: bool,
    pub rank: usize,
    /// Rebuilds of deforming meshes' trees that refitting had degraded past the ratio.
    pub rebuilds: u64,
    pub refits: u64,
    /// SAH cost of the trees used over a fresh build's, mean and worst over frames and meshes.
    pub sah_mean: f64,
    pub sah_worst: f64,
    /// Pixels, over all frames, not bit-identical to the default ratio's frames.
    pub diff_vs_default: usize,
}

/// The measured ratios for one sequence.
#[derive(Clone, Debug)]
pub struct RefitReport {
    pub rows: Vec<RefitRow>,
    pub frames: u32,
    pub fps: f64,
    /// Deforming (skinned or morphed) mesh entities, and their triangles.
    pub deforming_meshes: usize,
    pub deforming_triangles: usize,
    pub width: u32,
    pub height: u32,
    pub passes: usize,
    pub converged_timing: bool,
}

/// Why no refit report could be made.
#[derive(Debug, thiserror::Error)]
pub enum RefitError {
    #[error("render failed: {0}")]
    Render(#[from] RenderError),
    #[error("the scene has no skinned or morphed mesh, so there is nothing to refit (node animation moves whole instances: their trees are kept, never refitted)")]
    NothingDeforms,
    #[error("the sequence needs at least 2 frames and a positive --fps")]
    TooShort,
}

/// Renders `frames` frames of `clip` under each ratio of `options` (see the module doc).
pub fn refit_report(
    world: &mut World,
    animations: &AnimationSet,
    clip: Option<usize>,
    settings: &RenderSettings,
    options: &RefitOptions,
) -> Result<RefitReport, RefitError> {
    if options.frames < 2 || !(options.fps > 0.0 && options.fps.is_finite()) {
        return Err(RefitError::TooShort);
    }
    let mut ratios = vec![DEFAULT_REFIT_REBUILD_RATIO];
    ratios.extend(options.ratios.iter().copied().filter(|&r| r != DEFAULT_REFIT_REBUILD_RATIO));
    let with_ratio = |r: f32| RenderSettings { refit_rebuild_ratio: r, ..settings.clone() };
    let times: Vec<f32> = (0..options.frames).map(|f| (f as f64 / options.fps) as f32).collect();

    // Untimed: images, counters and tree quality per ratio, and one run's time for the repeat counts.
    let mut once = Vec::new();
    let mut images: Vec<Vec<Vec<glam::Vec3>>> = Vec::new();
    let mut rows = Vec::new();
    let (mut deforming_meshes, mut deforming_triangles) = (0, 0);
    for &ratio in &ratios {
        let s = with_ratio(ratio);
        let mut cache = BvhCache::default();
        let (mut quality, mut frames) = (Vec::new(), Vec::new());
        let start = Instant::now();
        for &t in &times {
            let (out, _) = render_animated_frame(world, animations, clip, t, &mut cache, &s)?;
            frames.push(out.film.pixels);
        }
        once.push(start.elapsed());
        // Quality, replayed (the fresh builds must stay out of the time above).
        let mut cache = BvhCache::default();
        for &t in &times {
            render_animated_frame(world, animations, clip, t, &mut cache, &s)?;
            let meshes: Vec<(hecs::Entity, std::sync::Arc<MeshData>)> =
                world.query::<(hecs::Entity, &Mesh, &DeformingMesh)>().iter().map(|(e, m, _)| (e, m.0.clone())).collect();
            deforming_meshes = meshes.len();
            deforming_triangles = meshes.iter().map(|(_, m)| m.triangle_count()).sum();
            for (e, mesh) in meshes {
                let Some((now, _)) = cache.deforming_blas_cost(e) else { continue };
                let fresh = sah_cost(&build_blas(&mesh, s.build_preset));
                if fresh > 0.0 {
                    quality.push(now as f64 / fresh as f64);
                }
            }
        }
        if deforming_meshes == 0 {
            return Err(RefitError::NothingDeforms);
        }
        let c = cache.counters;
        rows.push(RefitRow {
            ratio,
            timing: Timing { median: Duration::ZERO, spread: 0.0, samples: 0, frames_per_sample: options.frames },
            bvh: Duration::ZERO,
            speedup: 1.0,
            within_noise: false,
            rank: 0,
            rebuilds: c.blas_degraded_rebuilds,
            refits: c.blas_refits,
            sah_mean: quality.iter().sum::<f64>() / quality.len().max(1) as f64,
            sah_worst: quality.iter().copied().fold(0.0, f64::max),
            diff_vs_default: 0,
        });
        images.push(frames);
    }
    for (row, frames) in rows.iter_mut().zip(&images) {
        row.diff_vs_default =
            frames.iter().zip(&images[0]).map(|(a, b)| a.iter().zip(b).filter(|(p, q)| p != q).count()).sum();
    }

    // Timed, interleaved: one run renders the whole sequence with a fresh cache.
    let repeats = repeats_for(&once, &options.timing);
    let mut bvh: Vec<Vec<f64>> = vec![Vec::new(); ratios.len()];
    let timed = interleave(&repeats, &options.timing, |i| -> Result<(), RenderError> {
        let s = with_ratio(ratios[i]);
        let mut cache = BvhCache::default();
        let mut build = Duration::ZERO;
        for &t in &times {
            let (_, stats) = render_animated_frame(world, animations, clip, t, &mut cache, &s)?;
            build += stats.times.bvh;
        }
        bvh[i].push(build.as_secs_f64() / times.len() as f64);
        Ok(())
    })?;
    let per_frame: Vec<(f64, f64)> = timed
        .samples
        .iter()
        .map(|s| {
            let (m, spread) = median_and_spread(s);
            (m / times.len() as f64, spread)
        })
        .collect();
    let rank = ranks(&per_frame);
    for (i, row) in rows.iter_mut().enumerate() {
        let (median, spread) = per_frame[i];
        row.timing = Timing { median: Duration::from_secs_f64(median), spread, samples: timed.samples[i].len(), frames_per_sample: repeats[i] * options.frames };
        row.bvh = Duration::from_secs_f64(median_and_spread(&bvh[i]).0);
        row.speedup = speedup(per_frame[0].0, median);
        row.within_noise = within_noise(per_frame[0], per_frame[i]);
        row.rank = rank[i];
    }
    Ok(RefitReport {
        rows,
        frames: options.frames,
        fps: options.fps,
        deforming_meshes,
        deforming_triangles,
        width: settings.width,
        height: settings.height,
        passes: timed.passes,
        converged_timing: timed.converged,
    })
}

impl RefitReport {
    /// Ratios that changed some pixel (none should: the tree never changes the image).
    pub fn violations(&self) -> Vec<String> {
        self.rows
            .iter()
            .filter(|r| r.diff_vs_default != 0)
            .map(|r| format!("refit ratio {}: {} pixels differ from the default ratio's frames", r.ratio, r.diff_vs_default))
            .collect()
    }

    /// The rows as a text table (`~`: time within noise of the default ratio's).
    pub fn write_table_to(&self, f: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            f,
            "{} frames at {} fps, {}×{}; {} deforming mesh(es), {} triangles; timing: {} interleaved passes, {}",
            self.frames,
            self.fps,
            self.width,
            self.height,
            self.deforming_meshes,
            self.deforming_triangles,
            self.passes,
            if self.converged_timing { "every spread within the target" } else { "stopped by the budget before every spread reached the target" }
        )?;
        writeln!(
            f,
            "{:>4}  {:<18} {:>10} {:>7} {:>7} {:>9} {:>8} {:>6} {:>8} {:>9} {:>6}",
            "rank", "refit ratio", "ms/frame", "spread", "speedup", "bvh ms", "rebuilds", "refits", "SAH mean", "SAH worst", "diff"
        )?;
        for (i, r) in self.rows.iter().enumerate() {
            let name = match r.ratio {
                x if x == DEFAULT_REFIT_REBUILD_RATIO => format!("{x} (default)"),
                0.0 => "0 (always rebuild)".into(),
                x if x.is_infinite() => "inf (never rebuild)".into(),
                x => x.to_string(),
            };
            writeln!(
                f,
                "{:>4}  {:<18} {:>9.2}{} {:>6.1}% {:>7.2} {:>9.3} {:>8} {:>6} {:>8.3} {:>9.3} {:>6}",
                r.rank,
                name,
                r.timing.median.as_secs_f64() * 1e3,
                if r.within_noise && i > 0 { "~" } else { " " },
                100.0 * r.timing.spread,
                r.speedup,
                r.bvh.as_secs_f64() * 1e3,
                r.rebuilds,
                r.refits,
                r.sah_mean,
                r.sah_worst,
                r.diff_vs_default
            )?;
        }
        Ok(())
    }

    /// The rows as CSV, a header line first.
    pub fn write_csv_to(&self, f: &mut impl Write) -> std::io::Result<()> {
        writeln!(f, "refit_ratio,time_s,spread,samples,frames,speedup,within_noise,rank,bvh_s,rebuilds,refits,sah_mean,sah_worst,diff_vs_default")?;
        for r in &self.rows {
            writeln!(
                f,
                "{},{:.6},{:.4},{},{},{:.3},{},{},{:.6},{},{},{:.4},{:.4},{}",
                r.ratio,
                r.timing.median.as_secs_f64(),
                r.timing.spread,
                r.timing.samples,
                r.timing.frames_per_sample,
                r.speedup,
                r.within_noise,
                r.rank,
                r.bvh.as_secs_f64(),
                r.rebuilds,
                r.refits,
                r.sah_mean,
                r.sah_worst,
                r.diff_vs_default
            )?;
        }
        f.flush()
    }
}
