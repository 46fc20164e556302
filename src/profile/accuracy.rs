//! Run time against error: renders one scene under a grid of settings that trade time for accuracy,
//! times them so that their ranking can be trusted, and measures two errors for each.
//!
//! The grid (each row one setting changed from `base_settings`, see [`variants`]):
//! - samples per pixel (`spp`), on the f32 path, and the f64 reference at the same counts;
//! - BVH build preset, shadow-ray order, trace path and packet width, each `analyse_scene` skip:
//!   these **cannot change the image**; the report checks each is bit-identical to the base render
//!   and lists violations;
//! - shadow-ray spawning: the error-bound offset (the default) against a fixed epsilon and against
//!   none (`RenderSettings::shadow_offset`), and the shadow-terminator fix off;
//! - light culling by contribution threshold (`RenderSettings::light_cull_threshold`);
//! - texture filtering at full resolution, nearest or bilinear, instead of mip-mapped lookups
//!   (`RenderSettings::texture_filter`).
//!
//! **Two errors** per row, each with the same statistics ([`ErrorStats`]):
//! - *numerical*: against the f64 reference rendered with the row's own samples and sampling choices
//!   (samples per pixel, texture filtering, terminator fix), so that only what the f32 path does
//!   differently shows: rounding, ray offsets, light culling. The reference rows have none.
//! - *total*: against a converged image, the f64 reference at [`AccuracyOptions::converged_spp`]
//!   samples per pixel with full-resolution bilinear textures: what a viewer sees, sampling included.
//!
//! **Timing** ([`TimingOptions`]): each timed sample renders whole frames (`render_frame`, BVH built
//! from scratch) back to back until it lasts at least `min_sample`, and counts the time per frame.
//! Settings are interleaved: pass after pass, one sample of every setting in turn, so that a change
//! in machine load hits all of them alike. Passes go on until every row's spread (half the
//! interquartile range over the median) is within `target_spread`, or the time budget is spent (after
//! `min_passes`). A row whose median differs from the base setting's by less than the two spreads
//! together is marked as within noise, and rows are ranked by median time with such rows sharing a rank.
//!
//! Statistics: RMSE over pixels and channels (linear radiance); relative MSE `mean((x − r)² / (r² +
//! 0.01))` (the 0.01 keeps dark pixels from dominating, as in Rousselle, Knaus & Zwicker 2011);
//! maximum absolute error; the share of pixels whose sRGB 8-bit codes differ by ≥ 1 and ≥ 8 in some
//! channel; mean LDR FLIP ([`crate::profile::flip`]) of the 8-bit images; shadow mismatches, pixels
//! whose first sample (always the pixel centre) has a different set of blocked and unblocked shadow
//! rays than the reference's.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use image::{Rgb, RgbImage};
use raylit_systems::glam::DVec3;
use raylit_systems::hecs::World;
use raylit_systems::reference::{render_reference, ReferenceError, ReferenceFrame, ReferenceOptions};
use raylit_systems::*;

use crate::output::{atomic, srgb};
use crate::profile::flip::{flip_ldr, DEFAULT_PPD};

/// Every trace path the report times: single rays, packets on the detected instruction set, and
/// packets on each instruction set this CPU runs (the match below stops compiling when a variant is
/// added, so the list cannot silently fall behind the enum).
pub fn trace_paths() -> Vec<TracePath> {
    let mut paths = Vec::new();
    for p in [TracePath::Single, TracePath::Packet, TracePath::PacketIsa(raylit_systems::accel::packet::Isa::Scalar)] {
        match p {
            TracePath::Single | TracePath::Packet => paths.push(p),
            TracePath::PacketIsa(_) => paths.extend(raylit_systems::accel::packet::Isa::available().into_iter().map(TracePath::PacketIsa)),
        }
    }
    paths
}

/// How carefully the report times (see the module doc).
#[derive(Clone, Debug)]
pub struct TimingOptions {
    /// A timed sample renders frames until it lasts at least this long.
    pub min_sample: Duration,
    /// Passes (one sample of every setting each) before the spread may stop the timing.
    pub min_passes: usize,
    /// Passes at most.
    pub max_passes: usize,
    /// Stop once every row's spread (half the interquartile range over the median) is at most this.
    pub target_spread: f64,
    /// Stop after this much timing, spread or not (once `min_passes` are done).
    pub budget: Duration,
}

impl Default for TimingOptions {
    fn default() -> Self {
        Self { min_sample: Duration::from_millis(100), min_passes: 5, max_passes: 40, target_spread: 0.02, budget: Duration::from_secs(120) }
    }
}

/// What the report varies and measures.
#[derive(Clone, Debug)]
pub struct AccuracyOptions {
    /// Samples-per-pixel levels, rendered by both the fast path and the reference.
    pub spp: Vec<u32>,
    /// Samples per pixel of the converged image (the total error's reference).
    pub converged_spp: u32,
    /// Light-culling thresholds (linear radiance), each a row.
    pub cull_thresholds: Vec<f32>,
    /// Fixed shadow epsilons (relative, see `ShadowOffset::Fixed`), each a row.
    pub shadow_epsilons: Vec<f32>,
    pub timing: TimingOptions,
    pub reference: ReferenceOptions,
}

impl Default for AccuracyOptions {
    fn default() -> Self {
        Self {
            spp: vec![1, 4, 16],
            converged_spp: 64,
            cull_thresholds: vec![1e-3, 1e-2, 5e-2],
            shadow_epsilons: vec![1e-5, 1e-3, 1e-2],
            timing: TimingOptions::default(),
            reference: ReferenceOptions::default(),
        }
    }
}

/// One setting of the grid: a name, its group, whether it can change the image, its settings.
#[derive(Clone, Debug)]
pub struct Variant {
    pub name: String,
    pub group: &'static str,
    /// The setting cannot change the image (checked against the base render).
    pub exact: bool,
    pub settings: RenderSettings,
}

/// The grid of settings the report measures, each one change from `base` (the first is `base`
/// itself, named "default"). Reference rows are added by [`accuracy_report`].
pub fn variants(base: &RenderSettings, options: &AccuracyOptions) -> Vec<Variant> {
    let mut v = vec![Variant { name: "default".into(), group: "default", exact: true, settings: base.clone() }];
    let mut push = |name: String, group: &'static str, exact: bool, settings: RenderSettings| v.push(Variant { name, group, exact, settings });
    for &spp in &options.spp {
        if spp != base.spp {
            push(format!("spp {spp}"), "spp", false, RenderSettings { spp, ..base.clone() });
        }
    }
    for preset in BuildPreset::ALL {
        if preset != base.build_preset {
            push(format!("build preset {}", preset.name()), "build preset", true, RenderSettings { build_preset: preset, ..base.clone() });
        }
    }
    for order in ShadowOrder::ALL {
        if order != base.shadow_order {
            push(format!("shadow order {order:?}"), "shadow order", true, RenderSettings { shadow_order: order, ..base.clone() });
        }
    }
    for path in trace_paths() {
        if path != base.path {
            push(format!("trace path {path:?}"), "trace path", true, RenderSettings { path, ..base.clone() });
        }
    }
    if base.skips == FeatureSkips::ALL {
        push("skips none".into(), "skips", true, RenderSettings { skips: FeatureSkips::NONE, ..base.clone() });
        for name in FeatureSkips::NAMES {
            push(format!("skip {name} off"), "skips", true, RenderSettings { skips: FeatureSkips::all_but(name), ..base.clone() });
        }
    }
    for &epsilon in &options.shadow_epsilons {
        let shadow_offset = ShadowOffset::Fixed(epsilon);
        push(format!("shadow epsilon {epsilon:e}"), "shadow offset", false, RenderSettings { shadow_offset, ..base.clone() });
    }
    push("shadow offset none".into(), "shadow offset", false, RenderSettings { shadow_offset: ShadowOffset::None, ..base.clone() });
    push("terminator fix off".into(), "shadow offset", false, RenderSettings { shadow_terminator: !base.shadow_terminator, ..base.clone() });
    for &threshold in &options.cull_thresholds {
        push(format!("light cull {threshold:e}"), "light cull", false, RenderSettings { light_cull_threshold: threshold, ..base.clone() });
    }
    for filter in [Filter::Nearest, Filter::Bilinear] {
        push(format!("texture full-res {filter:?}"), "texture filter", false, RenderSettings { texture_filter: Some(filter), ..base.clone() });
    }
    v
}

/// Error of one image against a reference (see the module doc).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ErrorStats {
    pub rmse: f64,
    pub rel_mse: f64,
    pub max_error: f64,
    pub share_off1: f64,
    pub share_off8: f64,
    pub mean_flip: f64,
    pub shadow_mismatch: usize,
}

/// The time a setting takes per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Timing {
    /// Median over the samples of the time per frame.
    pub median: Duration,
    /// Half the interquartile range over the median (0.02: ±2 %); 0 with one sample.
    pub spread: f64,
    /// Timed samples.
    pub samples: usize,
    /// Frames per sample.
    pub frames_per_sample: u32,
}

/// One setting of the grid, measured.
#[derive(Clone, Debug)]
pub struct AccuracyRow {
    pub setting: String,
    pub group: &'static str,
    /// The setting cannot change the image (checked: `diff_vs_base` must be 0).
    pub exact: bool,
    /// A row of the f64 reference (timed once, not interleaved).
    pub reference: bool,
    pub timing: Timing,
    /// Speed-up against the base setting (its median over this row's).
    pub speedup: f64,
    /// The difference from the base setting's time is within the two spreads.
    pub within_noise: bool,
    /// One more than the number of rows faster than this one by more than their two spreads (so 1
    /// for the fastest, and rows within noise of each other share a rank).
    pub rank: usize,
    pub numerical: ErrorStats,
    pub total: ErrorStats,
    /// Pixels not bit-identical to the base render (`None` for reference rows).
    pub diff_vs_base: Option<usize>,
    /// Per-pixel FLIP of the total error (row by row).
    pub flip_map: Vec<f64>,
}

/// The measured grid for one scene.
#[derive(Clone, Debug)]
pub struct AccuracyReport {
    pub rows: Vec<AccuracyRow>,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the converged image, and the time it took.
    pub converged_spp: u32,
    pub converged_time: Duration,
    /// Passes of interleaved timing, and whether every spread reached the target.
    pub passes: usize,
    pub converged_timing: bool,
    /// Settings that should not change the image but did.
    pub violations: Vec<String>,
}

/// Why no report could be made.
#[derive(Debug, thiserror::Error)]
pub enum AccuracyError {
    #[error("render failed: {0}")]
    Render(#[from] RenderError),
    #[error("reference failed: {0}")]
    Reference(#[from] ReferenceError),
}

fn to_srgb(pixels: &[DVec3]) -> Vec<[u8; 3]> {
    pixels.iter().map(|p| [srgb::encode8(p.x), srgb::encode8(p.y), srgb::encode8(p.z)]).collect()
}

/// An image to measure against: its linear pixels, their 8-bit sRGB codes and the shadow masks.
struct Target {
    pixels: Vec<DVec3>,
    srgb: Vec<[u8; 3]>,
    shadow_mask: Vec<u8>,
    width: usize,
    height: usize,
}

impl Target {
    fn of(frame: &ReferenceFrame) -> Self {
        Self {
            srgb: to_srgb(&frame.film.pixels),
            pixels: frame.film.pixels.clone(),
            shadow_mask: frame.shadow_mask.clone(),
            width: frame.film.width as usize,
            height: frame.film.height as usize,
        }
    }

    /// The statistics of `pixels` against this target, and the per-pixel FLIP.
    fn measure(&self, pixels: &[DVec3], shadow_mask: &[u8]) -> (ErrorStats, Vec<f64>) {
        let n = pixels.len();
        let (mut sq, mut rel, mut max) = (0.0, 0.0, 0f64);
        for (p, r) in pixels.iter().zip(&self.pixels) {
            let e = *p - *r;
            sq += e.length_squared();
            rel += (e * e / (*r * *r + DVec3::splat(0.01))).element_sum();
            max = max.max(e.abs().max_element());
        }
        let srgb = to_srgb(pixels);
        let codes: Vec<u8> = srgb.iter().zip(&self.srgb).map(|(a, b)| (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap()).collect();
        let flip = flip_ldr(&self.srgb, &srgb, self.width, self.height, DEFAULT_PPD);
        let stats = ErrorStats {
            rmse: (sq / (3 * n) as f64).sqrt(),
            rel_mse: rel / (3 * n) as f64,
            max_error: max,
            share_off1: codes.iter().filter(|&&c| c >= 1).count() as f64 / n as f64,
            share_off8: codes.iter().filter(|&&c| c >= 8).count() as f64 / n as f64,
            mean_flip: flip.iter().sum::<f64>() / n as f64,
            shadow_mismatch: shadow_mask.iter().zip(&self.shadow_mask).filter(|(a, b)| a != b).count(),
        };
        (stats, flip)
    }
}

/// Median and spread (half the interquartile range over the median) of `samples`.
pub fn median_and_spread(samples: &[f64]) -> (f64, f64) {
    let mut v = samples.to_vec();
    v.sort_by(f64::total_cmp);
    let q = |f: f64| {
        let x = f * (v.len() - 1) as f64;
        let (i, t) = (x.floor() as usize, x - x.floor());
        if i + 1 < v.len() {
            v[i] * (1.0 - t) + v[i + 1] * t
        } else {
            v[i]
        }
    };
    let median = q(0.5);
    let spread = if median > 0.0 { 0.5 * (q(0.75) - q(0.25)) / median } else { 0.0 };
    (median, spread)
}

/// The key of a reference render: what in the settings changes the reference's image.
fn reference_key(s: &RenderSettings) -> (u32, Option<Filter>, bool) {
    (s.spp.max(1), s.texture_filter, s.shadow_terminator)
}

/// Renders `world` under every setting of the grid (see the module doc), times and measures each.
pub fn accuracy_report(world: &mut World, base_settings: &RenderSettings, options: &AccuracyOptions) -> Result<AccuracyReport, AccuracyError> {
    let grid = variants(base_settings, options);
    let render = |world: &mut World, s: &RenderSettings| render_frame(world, &mut BvhCache::default(), s);

    // The images, from one render each (every setting is deterministic).
    let mut films = Vec::with_capacity(grid.len());
    let mut per_frame = Vec::with_capacity(grid.len());
    for v in &grid {
        let start = Instant::now();
        films.push(render(world, &v.settings)?);
        per_frame.push(start.elapsed());
    }
    let base = &films[0];
    let mut violations = Vec::new();
    let diffs: Vec<usize> = films.iter().map(|f| f.film.pixels.iter().zip(&base.film.pixels).filter(|(a, b)| a != b).count()).collect();
    for (v, &d) in grid.iter().zip(&diffs) {
        if v.exact && d != 0 {
            violations.push(format!("{}: {d} pixels differ from the base render", v.name));
        }
    }

    // Interleaved timing.
    let t = &options.timing;
    let repeats = repeats_for(&per_frame, t);
    let timed = interleave(&repeats, t, |i| render(world, &grid[i].settings).map(drop))?;
    let (samples, passes, converged_timing) = (timed.samples, timed.passes, timed.converged);
    let frames = repeats;

    // The references: one per distinct sampling of the grid, and the converged image.
    let mut references: HashMap<(u32, Option<Filter>, bool), (Target, Duration)> = HashMap::new();
    for v in &grid {
        let key = reference_key(&v.settings);
        if let std::collections::hash_map::Entry::Vacant(e) = references.entry(key) {
            let start = Instant::now();
            let frame = render_reference(world, &v.settings, &options.reference)?;
            e.insert((Target::of(&frame), start.elapsed()));
        }
    }
    let converged_settings = RenderSettings { spp: options.converged_spp.max(1), texture_filter: Some(Filter::Bilinear), ..base_settings.clone() };
    let start = Instant::now();
    let converged = Target::of(&render_reference(world, &converged_settings, &options.reference)?);
    let converged_time = start.elapsed();

    let mut rows = Vec::new();
    for (i, v) in grid.iter().enumerate() {
        let (median, spread) = median_and_spread(&samples[i]);
        let px: Vec<DVec3> = films[i].film.pixels.iter().map(|p| p.as_dvec3()).collect();
        let (numerical, _) = references[&reference_key(&v.settings)].0.measure(&px, &films[i].shadow_mask);
        let (total, flip_map) = converged.measure(&px, &films[i].shadow_mask);
        rows.push(AccuracyRow {
            setting: v.name.clone(),
            group: v.group,
            exact: v.exact,
            reference: false,
            timing: Timing { median: Duration::from_secs_f64(median), spread, samples: samples[i].len(), frames_per_sample: frames[i] },
            speedup: 1.0,
            within_noise: false,
            rank: 0,
            numerical,
            total,
            diff_vs_base: Some(diffs[i]),
            flip_map,
        });
    }
    // The reference at each spp of the grid, timed once (it is the oracle, not a setting to choose).
    let mut spps: Vec<u32> = grid.iter().filter(|v| v.group == "spp" || v.group == "default").map(|v| v.settings.spp.max(1)).collect();
    spps.sort();
    spps.dedup();
    for spp in spps {
        let key = (spp, base_settings.texture_filter, base_settings.shadow_terminator);
        let Some((target, time)) = references.get(&key) else { continue };
        let (total, flip_map) = converged.measure(&target.pixels, &target.shadow_mask);
        rows.push(AccuracyRow {
            setting: format!("f64 reference spp {spp}"),
            group: "reference",
            exact: false,
            reference: true,
            timing: Timing { median: *time, spread: 0.0, samples: 1, frames_per_sample: 1 },
            speedup: 1.0,
            within_noise: false,
            rank: 0,
            numerical: ErrorStats::default(),
            total,
            diff_vs_base: None,
            flip_map,
        });
    }
    rank_rows(&mut rows);
    Ok(AccuracyReport {
        rows,
        width: base_settings.width,
        height: base_settings.height,
        converged_spp: converged_settings.spp,
        converged_time,
        passes,
        converged_timing,
        violations,
    })
}

/// Speed-ups against row 0 (the base setting), the within-noise marks and the ranks.
fn rank_rows(rows: &mut [AccuracyRow]) {
    let times: Vec<(f64, f64)> = rows.iter().map(|r| (r.timing.median.as_secs_f64(), r.timing.spread)).collect();
    let ranks = ranks(&times);
    for (i, r) in rows.iter_mut().enumerate() {
        r.speedup = speedup(times[0].0, times[i].0);
        r.within_noise = !r.reference && within_noise(times[0], times[i]);
        r.rank = ranks[i];
    }
}

/// The base time over `t`.
pub(crate) fn speedup(base: f64, t: f64) -> f64 {
    base / t.max(1e-12)
}

/// Whether two (median, spread) timings differ by no more than their two spreads together.
pub(crate) fn within_noise((base_t, base_spread): (f64, f64), (t, spread): (f64, f64)) -> bool {
    (t / base_t - 1.0).abs() <= spread + base_spread
}

/// Each (median, spread) timing's rank: one more than the number of timings faster than it by more
/// than their two spreads. Timings within noise of each other share ranks, without chains of
/// near-ties linking timings that differ by much more than the noise.
pub(crate) fn ranks(times: &[(f64, f64)]) -> Vec<usize> {
    times.iter().map(|&(t, s)| 1 + times.iter().filter(|&&(u, su)| u < t && t / u - 1.0 > s + su).count()).collect()
}

/// How many times each setting runs per timed sample so that a sample lasts at least
/// `timing.min_sample`, from one untimed run of each (`once`).
pub(crate) fn repeats_for(once: &[Duration], timing: &TimingOptions) -> Vec<u32> {
    once.iter().map(|d| (timing.min_sample.as_secs_f64() / d.as_secs_f64().max(1e-9)).ceil().clamp(1.0, 1e6) as u32).collect()
}

/// Samples of interleaved timing: per setting, seconds per run.
pub(crate) struct Interleaved {
    pub samples: Vec<Vec<f64>>,
    pub passes: usize,
    /// Every spread reached `target_spread` (rather than the budget or `max_passes` ending it).
    pub converged: bool,
}

/// Times `run(i)` for every setting `i`, interleaved: pass after pass, one sample of each setting
/// in turn (`repeats[i]` runs per sample), until every spread is within `timing.target_spread`
/// (after `min_passes`), the budget is spent or `max_passes` are done (see the module doc).
pub(crate) fn interleave<E>(repeats: &[u32], timing: &TimingOptions, mut run: impl FnMut(usize) -> Result<(), E>) -> Result<Interleaved, E> {
    let mut samples: Vec<Vec<f64>> = vec![Vec::new(); repeats.len()];
    let start = Instant::now();
    let (mut passes, mut converged) = (0, false);
    while passes < timing.max_passes.max(1) {
        for (i, &n) in repeats.iter().enumerate() {
            let t = Instant::now();
            for _ in 0..n {
                run(i)?;
            }
            samples[i].push(t.elapsed().as_secs_f64() / n as f64);
        }
        passes += 1;
        if passes >= timing.min_passes {
            converged = samples.iter().all(|s| median_and_spread(s).1 <= timing.target_spread);
            if converged || start.elapsed() >= timing.budget {
                break;
            }
        }
    }
    Ok(Interleaved { samples, passes, converged })
}

/// Which error an error budget is on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// Mean FLIP of the total error at most this.
    MaxFlip(f64),
    /// RMSE of the total error at most this.
    MaxRmse(f64),
}

impl AccuracyReport {
    /// Whether every setting that cannot change the image left it bit-identical.
    pub fn exact_settings_ok(&self) -> bool {
        self.violations.is_empty()
    }

    /// Rows on the Pareto front of (time, total FLIP): no other row is both faster and more accurate.
    pub fn pareto_front(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.rows.len()).collect();
        order.sort_by(|&a, &b| self.rows[a].timing.median.cmp(&self.rows[b].timing.median).then(self.rows[a].total.mean_flip.total_cmp(&self.rows[b].total.mean_flip)));
        let mut front = Vec::new();
        let mut best = f64::INFINITY;
        for i in order {
            if self.rows[i].total.mean_flip < best {
                best = self.rows[i].total.mean_flip;
                front.push(i);
            }
        }
        front
    }

    /// The fastest fast-path setting whose total error is within every budget given; `None` when
    /// none is.
    pub fn recommend(&self, budgets: &[Budget]) -> Option<&AccuracyRow> {
        self.rows
            .iter()
            .filter(|r| !r.reference)
            .filter(|r| {
                budgets.iter().all(|b| match *b {
                    Budget::MaxFlip(x) => r.total.mean_flip <= x,
                    Budget::MaxRmse(x) => r.total.rmse <= x,
                })
            })
            .min_by(|a, b| a.timing.median.cmp(&b.timing.median))
    }

    /// The rows as a text table: rank, time per frame with its spread (`~` marks a time within noise
    /// of the default's), speed-up, the numerical error (RMSE, shadow mismatches) and the total error
    /// (RMSE, shares off by ≥ 1 and ≥ 8 codes, mean FLIP); `*` marks the Pareto front.
    pub fn write_table_to(&self, f: &mut impl Write) -> std::io::Result<()> {
        writeln!(
            f,
            "{}×{}; timing: {} interleaved passes, {}; total error against the f64 reference at {} spp ({:.1} s)",
            self.width,
            self.height,
            self.passes,
            if self.converged_timing { "every spread within the target" } else { "stopped by the budget before every spread reached the target" },
            self.converged_spp,
            self.converged_time.as_secs_f64()
        )?;
        writeln!(
            f,
            "{:>4}  {:<30} {:>10} {:>7} {:>7}  {:>10} {:>6}  {:>10} {:>8} {:>8} {:>7}",
            "rank", "setting", "ms/frame", "spread", "speedup", "num RMSE", "shadow", "total RMSE", ">=1 code", ">=8 code", "FLIP"
        )?;
        let front = self.pareto_front();
        for (i, r) in self.rows.iter().enumerate() {
            writeln!(
                f,
                "{:>4}  {:<30} {:>9.2}{} {:>6.1}% {:>7.2}  {:>10.3e} {:>6}  {:>10.3e} {:>7.2}% {:>7.2}% {:>7.4}{}",
                r.rank,
                r.setting,
                r.timing.median.as_secs_f64() * 1e3,
                if r.within_noise && i > 0 { "~" } else { " " },
                100.0 * r.timing.spread,
                r.speedup,
                r.numerical.rmse,
                r.numerical.shadow_mismatch,
                r.total.rmse,
                100.0 * r.total.share_off1,
                100.0 * r.total.share_off8,
                r.total.mean_flip,
                if front.contains(&i) { " *" } else { "" }
            )?;
        }
        Ok(())
    }

    /// Writes [`AccuracyReport::write_csv_to`] to `path` (atomically).
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        atomic::write_with(path, |w| self.write_csv_to(w))
    }

    /// The rows as CSV, a header line first (`num_` columns: numerical error, `total_`: total).
    pub fn write_csv_to(&self, f: &mut impl Write) -> std::io::Result<()> {
        let front = self.pareto_front();
        let stats = ["rmse", "rel_mse", "max_error", "share_off1", "share_off8", "mean_flip", "shadow_mismatch"];
        let header: Vec<String> = ["num", "total"].iter().flat_map(|k| stats.iter().map(move |s| format!("{k}_{s}"))).collect();
        writeln!(f, "setting,group,exact,reference,time_s,spread,samples,frames_per_sample,speedup,within_noise,rank,{},diff_vs_base,pareto", header.join(","))?;
        let cells = |e: &ErrorStats| {
            format!("{:.4e},{:.4e},{:.4e},{:.5},{:.5},{:.5},{}", e.rmse, e.rel_mse, e.max_error, e.share_off1, e.share_off8, e.mean_flip, e.shadow_mismatch)
        };
        for (i, r) in self.rows.iter().enumerate() {
            writeln!(
                f,
                "{},{},{},{},{:.6},{:.4},{},{},{:.3},{},{},{},{},{},{}",
                r.setting,
                r.group,
                r.exact,
                r.reference,
                r.timing.median.as_secs_f64(),
                r.timing.spread,
                r.timing.samples,
                r.timing.frames_per_sample,
                r.speedup,
                r.within_noise,
                r.rank,
                cells(&r.numerical),
                cells(&r.total),
                r.diff_vs_base.map_or("".into(), |d| d.to_string()),
                front.contains(&i)
            )?;
        }
        f.flush()
    }

    /// The total-error FLIP map of row `i` as an image: black 0, through red and yellow, white 1.
    pub fn flip_image(&self, i: usize) -> RgbImage {
        let map = &self.rows[i].flip_map;
        RgbImage::from_fn(self.width, self.height, |x, y| {
            let v = map[(y * self.width + x) as usize].clamp(0.0, 1.0);
            let channel = |lo: f64| (((v - lo) * 3.0).clamp(0.0, 1.0) * 255.0).round() as u8;
            Rgb([channel(0.0), channel(1.0 / 3.0), channel(2.0 / 3.0)])
        })
    }

    /// A file name for row `i`'s FLIP map: its position and setting, with characters outside
    /// `[A-Za-z0-9.-]` replaced by `_`.
    pub fn flip_file_name(&self, i: usize) -> String {
        let name: String = self.rows[i].setting.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
        format!("{i:02}-{name}.png")
    }

    /// The plot: time per frame (log, x) against the total error's mean FLIP (log, y), one marker per
    /// row coloured by group (filled: can change the image; hollow: exact settings, which must sit on
    /// the default's error), the Pareto front as a line, axes with ticks and labels, and a legend. SVG.
    pub fn plot_svg(&self) -> String {
        use plotters::prelude::IntoDrawingArea;
        let mut svg = String::new();
        {
            let root = plotters::prelude::SVGBackend::with_string(&mut svg, (1000, 680)).into_drawing_area();
            // Drawing into a String cannot fail for want of a file; a failure leaves a partial plot.
            let _ = self.draw_plot(&root);
            let _ = root.present();
        }
        svg
    }

    fn draw_plot(&self, root: &plotters::drawing::DrawingArea<plotters::prelude::SVGBackend<'_>, plotters::coord::Shift>) -> Result<(), Box<dyn std::error::Error>> {
        use plotters::prelude::*;
        root.fill(&WHITE)?;
        let times: Vec<f64> = self.rows.iter().map(|r| r.timing.median.as_secs_f64().max(1e-6)).collect();
        // FLIP 0 (an image equal to the converged one) sits on the floor of the log axis.
        let floor = 1e-6;
        let flips: Vec<f64> = self.rows.iter().map(|r| r.total.mean_flip.max(floor)).collect();
        let span = |v: &[f64]| {
            let lo = v.iter().cloned().fold(f64::INFINITY, f64::min).log10().floor();
            let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max).log10().ceil().max(lo + 1.0);
            (10f64.powf(lo), 10f64.powf(hi))
        };
        let ((x0, x1), (y0, y1)) = (span(&times), span(&flips));
        let caption = format!("raylit accuracy, {}×{}: time against total error (converged: f64, {} spp)", self.width, self.height, self.converged_spp);
        let mut chart = ChartBuilder::on(root)
            .caption(caption, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(48)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("time per frame, s (median; log scale)")
            .y_desc("mean FLIP against the converged image (log scale)")
            .x_label_formatter(&|x| format!("{x:.0e}"))
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .draw()?;
        let front = self.pareto_front();
        let line: Vec<(f64, f64)> = front.iter().map(|&i| (times[i], flips[i])).collect();
        chart
            .draw_series(LineSeries::new(line, RED.stroke_width(2)))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        let mut groups: Vec<&'static str> = Vec::new();
        for r in &self.rows {
            if !groups.contains(&r.group) {
                groups.push(r.group);
            }
        }
        for (k, g) in groups.into_iter().enumerate() {
            let colour = Palette99::pick(k).to_rgba();
            let markers: Vec<Circle<(f64, f64), i32>> = self
                .rows
                .iter()
                .enumerate()
                .filter(|(_, r)| r.group == g)
                .map(|(i, r)| Circle::new((times[i], flips[i]), 5, if r.exact { colour.stroke_width(2) } else { colour.filled() }))
                .collect();
            chart.draw_series(markers)?.label(g).legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        }
        chart.configure_series_labels().position(SeriesLabelPosition::UpperRight).border_style(BLACK).background_style(WHITE.mix(0.85)).draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use raylit_systems::glam::{Quat, Vec3, Vec4};

    use super::*;

    fn scene() -> World {
        let mut world = World::new();
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for j in 0..=4u32 {
            for i in 0..=4u32 {
                positions.push(Vec3::new(i as f32 - 2.0, 0.0, j as f32 - 2.0));
            }
        }
        for j in 0..4 {
            for i in 0..4 {
                let a = j * 5 + i;
                indices.extend([a, a + 5, a + 1, a + 1, a + 5, a + 6]);
            }
        }
        let uv0 = positions.iter().map(|p| raylit_systems::glam::Vec2::new(p.x * 0.25 + 0.5, p.z * 0.25 + 0.5)).collect();
        let floor = MeshData { positions, uv0, indices, ..Default::default() };
        let texels = (0..64).map(|i| if (i % 8 + i / 8) % 2 == 0 { Vec4::ONE } else { Vec4::new(0.2, 0.3, 0.9, 1.0) }).collect();
        let mut m = Material::phong(Vec3::splat(0.8), Vec3::splat(0.3), 16.0);
        m.base_color_texture = Some(TextureBinding::new(Arc::new(Texture::new(8, 8, texels))));
        // Tilted, so that hit points are not exactly on the plane in f32 (where shadow rays with no
        // offset show their acne).
        let tilt = Transform { rotation: Quat::from_euler(raylit_systems::glam::EulerRot::XYZ, 0.21, 0.4, 0.13), ..Transform::IDENTITY };
        world.spawn((tilt, Mesh(Arc::new(floor)), m));
        world.spawn((Transform::from_translation(Vec3::new(0.5, 2.0, 0.5)), PointLight { color: Vec3::ONE, intensity: 3.0, range: None }));
        world.spawn((Transform::from_translation(Vec3::new(-1.5, 0.5, -1.0)), PointLight { color: Vec3::ONE, intensity: 0.05, range: None }));
        let rot = Quat::from_rotation_x(-0.9);
        world.spawn((Transform { translation: Vec3::new(0.0, 3.0, 2.5), rotation: rot, scale: Vec3::ONE }, Camera::default()));
        world
    }

    fn quick() -> AccuracyOptions {
        let timing = TimingOptions { min_sample: Duration::ZERO, min_passes: 2, max_passes: 2, target_spread: 0.0, budget: Duration::ZERO };
        AccuracyOptions { spp: vec![1, 4], converged_spp: 16, cull_thresholds: vec![0.2], shadow_epsilons: vec![1e-3], timing, ..Default::default() }
    }

    #[test]
    fn exact_settings_show_zero_difference_and_inexact_ones_are_measured() {
        let mut world = scene();
        let base = RenderSettings { width: 48, height: 32, ..Default::default() };
        let report = accuracy_report(&mut world, &base, &quick()).unwrap();
        assert!(report.exact_settings_ok(), "{:?}", report.violations);
        assert_eq!(report.passes, 2);
        for r in &report.rows {
            if r.exact {
                assert_eq!(r.diff_vs_base, Some(0), "{}", r.setting);
                // An exact setting has the default's errors.
                assert_eq!(r.total, report.rows[0].total, "{}", r.setting);
            }
            assert!(r.total.rmse.is_finite() && r.total.mean_flip >= 0.0 && r.total.mean_flip <= 1.0, "{}", r.setting);
            assert!(r.rank >= 1 && r.rank <= report.rows.len());
            if !r.reference {
                assert_eq!(r.timing.samples, 2, "{}", r.setting);
            }
        }
        let row = |name: &str| report.rows.iter().find(|r| r.setting == name).unwrap_or_else(|| panic!("no row {name}"));
        // Numerical error isolates what the f32 path does: at equal samples it is rounding only,
        // while the total error carries the 1-sample aliasing.
        assert!(row("default").numerical.rmse < 1e-5, "{}", row("default").numerical.rmse);
        assert!(row("default").total.rmse > 100.0 * row("default").numerical.rmse);
        assert!(row("spp 4").total.rmse < row("default").total.rmse, "more samples, less aliasing error");
        // The reference rows have no numerical error, and more samples bring it nearer convergence.
        assert!(row("f64 reference spp 4").total.rmse < row("f64 reference spp 1").total.rmse);
        // The dim light contributes < 0.2 everywhere, so culling at 0.2 changes the image and its
        // numerical error shows it.
        assert!(row("light cull 2e-1").diff_vs_base.unwrap() > 0);
        assert!(row("light cull 2e-1").numerical.rmse > 10.0 * row("default").numerical.rmse);
        assert!(row("texture full-res Nearest").diff_vs_base.unwrap() > 0);
        // Without an offset, shadow rays re-hit their own surface: shadow acne the reference lacks.
        assert!(row("shadow offset none").numerical.shadow_mismatch > 0);
        assert_eq!(row("default").numerical.shadow_mismatch, 0);
        assert!(!report.pareto_front().is_empty());
        // A budget every row meets recommends the fastest; one no row meets, none.
        let fastest = report.rows.iter().filter(|r| !r.reference).min_by_key(|r| r.timing.median).unwrap();
        assert_eq!(report.recommend(&[Budget::MaxFlip(1.0)]).unwrap().setting, fastest.setting);
        assert!(report.recommend(&[Budget::MaxRmse(-1.0)]).is_none());
        let tight = report.recommend(&[Budget::MaxFlip(row("spp 4").total.mean_flip)]).unwrap();
        assert!(tight.total.mean_flip <= row("spp 4").total.mean_flip);

        let mut csv = Vec::new();
        report.write_csv_to(&mut csv).unwrap();
        let csv = String::from_utf8(csv).unwrap();
        assert_eq!(csv.lines().count(), report.rows.len() + 1);
        let columns = csv.lines().next().unwrap().split(',').count();
        assert!(csv.lines().all(|l| l.split(',').count() == columns));
        let svg = report.plot_svg();
        for text in ["<svg", "time per frame", "mean FLIP", "Pareto front", "spp", "build preset"] {
            assert!(svg.contains(text), "the plot lacks {text:?}");
        }
        assert_eq!(report.flip_image(0).dimensions(), (48, 32));
    }

    #[test]
    fn spread_is_half_the_interquartile_range_over_the_median() {
        let (m, s) = median_and_spread(&[1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(m, 3.0);
        assert!((s - 0.5 * (4.0 - 2.0) / 3.0).abs() < 1e-12);
        assert_eq!(median_and_spread(&[7.0]), (7.0, 0.0));
    }

    #[test]
    fn rows_within_noise_share_a_rank() {
        let row = |ms: u64, spread: f64| AccuracyRow {
            setting: format!("{ms}"),
            group: "g",
            exact: false,
            reference: false,
            timing: Timing { median: Duration::from_millis(ms), spread, samples: 5, frames_per_sample: 1 },
            speedup: 0.0,
            within_noise: false,
            rank: 0,
            numerical: ErrorStats::default(),
            total: ErrorStats::default(),
            diff_vs_base: Some(0),
            flip_map: Vec::new(),
        };
        let mut rows = vec![row(100, 0.01), row(101, 0.01), row(150, 0.01), row(50, 0.01)];
        rank_rows(&mut rows);
        let ranks: Vec<usize> = rows.iter().map(|r| r.rank).collect();
        assert_eq!(ranks, vec![2, 2, 4, 1]);
        assert!(rows[1].within_noise && !rows[2].within_noise);
        assert!((rows[3].speedup - 2.0).abs() < 1e-12);
    }
}
