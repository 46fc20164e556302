//! Run time against error: renders one scene under a grid of settings that trade time for accuracy and
//! measures each against the f64 reference renderer (`raylit_systems::reference`).
//!
//! The grid (each row one setting changed from `base_settings`):
//! - samples per pixel, fast f32 path and f64 reference (`spp`);
//! - BVH build preset, shadow-ray order, trace path, `analyse_scene` skips: **cannot change the image**;
//!   the report checks each is bit-identical to the base render and lists violations;
//! - light culling by contribution threshold (`RenderSettings::light_cull_threshold`);
//! - texture filtering at full resolution, nearest or bilinear, instead of mip-mapped lookups
//!   (`RenderSettings::texture_filter`).
//!
//! Errors are against the ground truth, the f64 reference at `AccuracyOptions::reference_spp`, in
//! linear radiance: RMSE over pixels and channels; relative MSE `mean((x − r)² / (r² + 0.01))`
//! (the 0.01 keeps dark pixels from dominating, as in Rousselle, Knaus & Zwicker 2011); maximum
//! absolute error; the share of pixels whose sRGB 8-bit codes differ by ≥ 1 and ≥ 8 in some channel;
//! mean LDR FLIP ([`crate::profile::flip`]) of the 8-bit images; and shadow mismatches, pixels whose first
//! sample (always the pixel centre) has a different set of blocked/unblocked shadow rays.
//! Time is the median wall time of `repeats` full `render_frame` calls (BVH built from scratch each
//! time); the reference is timed once per setting. Speed-up is the ground truth's time over the row's.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use image::{Rgb, RgbImage};
use raylit_systems::glam::DVec3;
use raylit_systems::hecs::World;
use raylit_systems::reference::{render_reference, ReferenceError, ReferenceFilm, ReferenceOptions};
use raylit_systems::*;

use crate::profile::flip::{flip_ldr, DEFAULT_PPD};
use crate::output::{atomic, srgb};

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

/// What the report varies and how carefully it times.
#[derive(Clone, Debug)]
pub struct AccuracyOptions {
    /// Timed runs per setting (the median is reported).
    pub repeats: usize,
    /// Samples-per-pixel levels, rendered by both the fast path and the reference.
    pub spp: Vec<u32>,
    /// Samples per pixel of the ground truth.
    pub reference_spp: u32,
    /// Light-culling thresholds (linear radiance), each a row.
    pub cull_thresholds: Vec<f32>,
    pub reference: ReferenceOptions,
}

impl Default for AccuracyOptions {
    fn default() -> Self {
        Self { repeats: 5, spp: vec![1, 4, 16], reference_spp: 16, cull_thresholds: vec![1e-3, 1e-2, 5e-2], reference: ReferenceOptions::default() }
    }
}

/// One setting of the grid, measured.
#[derive(Clone, Debug)]
pub struct AccuracyRow {
    pub setting: String,
    pub group: &'static str,
    /// The setting cannot change the image (checked: `diff_vs_base` must be 0).
    pub exact: bool,
    pub time: Duration,
    pub speedup: f64,
    pub rmse: f64,
    pub rel_mse: f64,
    pub max_error: f64,
    pub share_off1: f64,
    pub share_off8: f64,
    pub mean_flip: f64,
    pub shadow_mismatch: usize,
    /// Pixels not bit-identical to the base fast render (`None` for reference rows).
    pub diff_vs_base: Option<usize>,
}

/// The measured grid for one scene.
#[derive(Clone, Debug)]
pub struct AccuracyReport {
    pub rows: Vec<AccuracyRow>,
    pub width: u32,
    pub height: u32,
    /// Time of the ground truth.
    pub reference_time: Duration,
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

fn median(mut v: Vec<Duration>) -> Duration {
    v.sort();
    v[v.len() / 2]
}

fn to_srgb(pixels: &[DVec3]) -> Vec<[u8; 3]> {
    pixels.iter().map(|p| [srgb::encode8(p.x), srgb::encode8(p.y), srgb::encode8(p.z)]).collect()
}

struct Truth {
    film: ReferenceFilm,
    srgb: Vec<[u8; 3]>,
    shadow_mask: Vec<u8>,
}

#[allow(clippy::too_many_arguments)]
fn measure(setting: String, group: &'static str, exact: bool, time: Duration, pixels: &[DVec3], shadow_mask: &[u8], truth: &Truth, diff_vs_base: Option<usize>, reference_time: Duration) -> AccuracyRow {
    let n = pixels.len();
    let (mut sq, mut rel, mut max) = (0.0, 0.0, 0f64);
    for (p, r) in pixels.iter().zip(&truth.film.pixels) {
        let e = *p - *r;
        sq += e.length_squared();
        rel += (e * e / (*r * *r + DVec3::splat(0.01))).element_sum();
        max = max.max(e.abs().max_element());
    }
    let srgb = to_srgb(pixels);
    let codes: Vec<u8> = srgb.iter().zip(&truth.srgb).map(|(a, b)| (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap()).collect();
    let flip = flip_ldr(&truth.srgb, &srgb, truth.film.width as usize, truth.film.height as usize, DEFAULT_PPD);
    AccuracyRow {
        setting,
        group,
        exact,
        time,
        speedup: reference_time.as_secs_f64() / time.as_secs_f64().max(1e-9),
        rmse: (sq / (3 * n) as f64).sqrt(),
        rel_mse: rel / (3 * n) as f64,
        max_error: max,
        share_off1: codes.iter().filter(|&&c| c >= 1).count() as f64 / n as f64,
        share_off8: codes.iter().filter(|&&c| c >= 8).count() as f64 / n as f64,
        mean_flip: flip.iter().sum::<f64>() / n as f64,
        shadow_mismatch: shadow_mask.iter().zip(&truth.shadow_mask).filter(|(a, b)| a != b).count(),
        diff_vs_base,
    }
}

/// Renders `world` under every setting of the grid (see the module doc) and measures each.
pub fn accuracy_report(world: &mut World, base_settings: &RenderSettings, options: &AccuracyOptions) -> Result<AccuracyReport, AccuracyError> {
    let t0 = Instant::now();
    let truth_settings = RenderSettings { spp: options.reference_spp, ..base_settings.clone() };
    let truth = render_reference(world, &truth_settings, &options.reference)?;
    let reference_time = t0.elapsed();
    let truth = Truth { srgb: to_srgb(&truth.film.pixels), film: truth.film, shadow_mask: truth.shadow_mask };

    let repeats = options.repeats.max(1);
    let timed = |world: &mut World, settings: &RenderSettings| -> Result<(Duration, FrameOutput), AccuracyError> {
        let mut times = Vec::with_capacity(repeats);
        let mut last = None;
        for _ in 0..repeats {
            let mut cache = BvhCache::default();
            let start = Instant::now();
            let out = render_frame(world, &mut cache, settings)?;
            times.push(start.elapsed());
            last = Some(out);
        }
        Ok((median(times), last.unwrap()))
    };
    let (_, base) = timed(world, base_settings)?;
    let mut rows = Vec::new();
    let mut violations = Vec::new();

    for &spp in &options.spp {
        let s = RenderSettings { spp, ..base_settings.clone() };
        let (t, out) = timed(world, &s)?;
        let px: Vec<DVec3> = out.film.pixels.iter().map(|p| p.as_dvec3()).collect();
        let diff = (spp == base_settings.spp).then(|| diff_pixels(&out.film, &base.film));
        rows.push(measure(format!("f32 spp={spp}"), "spp", false, t, &px, &out.shadow_mask, &truth, diff, reference_time));
        let start = Instant::now();
        let r = render_reference(world, &s, &options.reference)?;
        let t = start.elapsed();
        rows.push(measure(format!("f64 reference spp={spp}"), "reference", false, t, &r.film.pixels, &r.shadow_mask, &truth, None, reference_time));
    }

    let mut variants: Vec<(String, &'static str, bool, RenderSettings)> = Vec::new();
    for preset in BuildPreset::ALL {
        variants.push((format!("build preset {}", preset.name()), "build preset", true, RenderSettings { build_preset: preset, ..base_settings.clone() }));
    }
    for order in ShadowOrder::ALL {
        variants.push((format!("shadow order {order:?}"), "shadow order", true, RenderSettings { shadow_order: order, ..base_settings.clone() }));
    }
    for path in trace_paths() {
        variants.push((format!("trace path {path:?}"), "trace path", true, RenderSettings { path, ..base_settings.clone() }));
    }
    for (name, skips) in [
        ("skips none", FeatureSkips::NONE),
        ("skips attributes only", FeatureSkips { attributes: true, unreachable_lights: false }),
        ("skips lights only", FeatureSkips { attributes: false, unreachable_lights: true }),
        ("skips all", FeatureSkips::ALL),
    ] {
        variants.push((name.to_string(), "skips", true, RenderSettings { skips, ..base_settings.clone() }));
    }
    for &threshold in &options.cull_thresholds {
        variants.push((format!("light cull {threshold:e}"), "light cull", false, RenderSettings { light_cull_threshold: threshold, ..base_settings.clone() }));
    }
    for filter in [Filter::Nearest, Filter::Bilinear] {
        variants.push((format!("texture filter {filter:?}"), "texture filter", false, RenderSettings { texture_filter: Some(filter), ..base_settings.clone() }));
    }
    for (name, group, exact, s) in variants {
        let (t, out) = timed(world, &s)?;
        let diff = diff_pixels(&out.film, &base.film);
        if exact && diff != 0 {
            violations.push(format!("{name}: {diff} pixels differ from the base render"));
        }
        let px: Vec<DVec3> = out.film.pixels.iter().map(|p| p.as_dvec3()).collect();
        rows.push(measure(name, group, exact, t, &px, &out.shadow_mask, &truth, Some(diff), reference_time));
    }
    Ok(AccuracyReport { rows, width: base_settings.width, height: base_settings.height, reference_time, violations })
}

fn diff_pixels(a: &Film, b: &Film) -> usize {
    a.pixels.iter().zip(&b.pixels).filter(|(x, y)| x != y).count()
}

impl AccuracyReport {
    /// Whether every setting that cannot change the image left it bit-identical.
    pub fn exact_settings_ok(&self) -> bool {
        self.violations.is_empty()
    }

    /// Rows on the Pareto front of (time, RMSE): no other row is both faster and more accurate.
    pub fn pareto_front(&self) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.rows.len()).collect();
        order.sort_by(|&a, &b| self.rows[a].time.cmp(&self.rows[b].time).then(self.rows[a].rmse.total_cmp(&self.rows[b].rmse)));
        let mut front = Vec::new();
        let mut best = f64::INFINITY;
        for i in order {
            if self.rows[i].rmse < best {
                best = self.rows[i].rmse;
                front.push(i);
            }
        }
        front
    }

    /// Writes [`AccuracyReport::write_csv_to`] to `path` (atomically).
    pub fn write_csv(&self, path: &Path) -> std::io::Result<()> {
        atomic::write_with(path, |w| self.write_csv_to(w))
    }

    /// The rows as CSV, a header line first.
    pub fn write_csv_to(&self, f: &mut impl Write) -> std::io::Result<()> {
        let front = self.pareto_front();
        writeln!(f, "setting,group,exact,time_s,speedup_vs_reference,rmse,rel_mse,max_error,share_off1,share_off8,mean_flip,shadow_mismatch,diff_vs_base,pareto")?;
        for (i, r) in self.rows.iter().enumerate() {
            writeln!(
                f,
                "{},{},{},{:.6},{:.2},{:.4e},{:.4e},{:.4e},{:.5},{:.5},{:.5},{},{},{}",
                r.setting,
                r.group,
                r.exact,
                r.time.as_secs_f64(),
                r.speedup,
                r.rmse,
                r.rel_mse,
                r.max_error,
                r.share_off1,
                r.share_off8,
                r.mean_flip,
                r.shadow_mismatch,
                r.diff_vs_base.map_or("".into(), |d| d.to_string()),
                front.contains(&i)
            )?;
        }
        f.flush()
    }

    /// Writes [`AccuracyReport::plot`] to `path` (atomically; the format from its extension).
    pub fn write_plot(&self, path: &Path) -> image::ImageResult<()> {
        let format = image::ImageFormat::from_path(path)?;
        let img = self.plot();
        atomic::write_with(path, |w| img.write_to(w, format))
    }

    /// A plot of RMSE (log, y) against time (log, x): one dot per row, coloured by group, the Pareto
    /// front joined by a red line, light grey lines at every power of ten. RMSE 0 sits on the floor
    /// (1e-10). No text: the CSV names the points.
    pub fn plot(&self) -> RgbImage {
        let (w, h, m) = (800u32, 560u32, 50i64);
        let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
        let xs: Vec<f64> = self.rows.iter().map(|r| r.time.as_secs_f64().max(1e-6).log10()).collect();
        let ys: Vec<f64> = self.rows.iter().map(|r| r.rmse.max(1e-10).log10()).collect();
        let (x0, x1) = (xs.iter().cloned().fold(f64::INFINITY, f64::min).floor(), xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil());
        let (y0, y1) = (ys.iter().cloned().fold(f64::INFINITY, f64::min).floor(), ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max).ceil());
        let (x1, y1) = (x1.max(x0 + 1.0), y1.max(y0 + 1.0));
        let px = |x: f64| m + ((x - x0) / (x1 - x0) * (w as i64 - 2 * m) as f64) as i64;
        let py = |y: f64| h as i64 - m - ((y - y0) / (y1 - y0) * (h as i64 - 2 * m) as f64) as i64;
        let put = |img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]| {
            if x >= 0 && y >= 0 && x < w as i64 && y < h as i64 {
                img.put_pixel(x as u32, y as u32, Rgb(c));
            }
        };
        let grey = [215, 215, 215];
        for d in x0 as i64..=x1 as i64 {
            let x = px(d as f64);
            for y in m..=h as i64 - m {
                put(&mut img, x, y, grey);
            }
        }
        for d in y0 as i64..=y1 as i64 {
            let y = py(d as f64);
            for x in m..=w as i64 - m {
                put(&mut img, x, y, grey);
            }
        }
        for x in m..=w as i64 - m {
            put(&mut img, x, h as i64 - m, [0, 0, 0]);
        }
        for y in m..=h as i64 - m {
            put(&mut img, m, y, [0, 0, 0]);
        }
        let front = self.pareto_front();
        for pair in front.windows(2) {
            let (a, b) = ((px(xs[pair[0]]), py(ys[pair[0]])), (px(xs[pair[1]]), py(ys[pair[1]])));
            let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).max(1);
            for s in 0..=steps {
                let t = s as f64 / steps as f64;
                put(&mut img, a.0 + ((b.0 - a.0) as f64 * t) as i64, a.1 + ((b.1 - a.1) as f64 * t) as i64, [220, 30, 30]);
            }
        }
        let colour = |g: &str| match g {
            "spp" => [30, 90, 220],
            "reference" => [0, 0, 0],
            "build preset" => [30, 160, 60],
            "shadow order" => [120, 60, 180],
            "trace path" => [0, 170, 170],
            "skips" => [200, 140, 0],
            "light cull" => [230, 60, 160],
            _ => [120, 120, 120],
        };
        for (i, r) in self.rows.iter().enumerate() {
            let (cx, cy) = (px(xs[i]), py(ys[i]));
            let ring = front.contains(&i);
            for dy in -4..=4i64 {
                for dx in -4..=4i64 {
                    if dx.abs() <= 2 && dy.abs() <= 2 {
                        put(&mut img, cx + dx, cy + dy, colour(r.group));
                    } else if ring && (dx.abs() == 4 || dy.abs() == 4) {
                        put(&mut img, cx + dx, cy + dy, [220, 30, 30]);
                    }
                }
            }
        }
        img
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
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(floor)), m));
        world.spawn((Transform::from_translation(Vec3::new(0.5, 2.0, 0.5)), PointLight { color: Vec3::ONE, intensity: 3.0, range: None }));
        world.spawn((Transform::from_translation(Vec3::new(-1.5, 0.5, -1.0)), PointLight { color: Vec3::ONE, intensity: 0.05, range: None }));
        let rot = Quat::from_rotation_x(-0.9);
        world.spawn((Transform { translation: Vec3::new(0.0, 3.0, 2.5), rotation: rot, scale: Vec3::ONE }, Camera::default()));
        world
    }

    #[test]
    fn exact_settings_show_zero_difference_and_inexact_ones_are_measured() {
        let mut world = scene();
        let base = RenderSettings { width: 48, height: 32, ..Default::default() };
        let options = AccuracyOptions { repeats: 1, spp: vec![1, 4], reference_spp: 4, cull_thresholds: vec![0.2], ..Default::default() };
        let report = accuracy_report(&mut world, &base, &options).unwrap();
        assert!(report.exact_settings_ok(), "{:?}", report.violations);
        for r in &report.rows {
            if r.exact {
                assert_eq!(r.diff_vs_base, Some(0), "{}", r.setting);
            }
            assert!(r.rmse.is_finite() && r.mean_flip >= 0.0 && r.mean_flip <= 1.0, "{}", r.setting);
        }
        let row = |name: &str| report.rows.iter().find(|r| r.setting == name).unwrap();
        // The f64 reference at the ground truth's spp is the ground truth.
        assert_eq!(row("f64 reference spp=4").rmse, 0.0);
        // The dim light contributes < 0.2 everywhere, so culling at 0.2 changes the image.
        assert!(row("light cull 2e-1").diff_vs_base.unwrap() > 0);
        assert!(row("texture filter Nearest").diff_vs_base.unwrap() > 0);
        assert!(row("f32 spp=1").rmse > row("f32 spp=4").rmse, "more samples, less aliasing error");
        assert!(!report.pareto_front().is_empty());
        let dir = std::env::temp_dir().join("raylit-accuracy-test");
        std::fs::create_dir_all(&dir).unwrap();
        report.write_csv(&dir.join("a.csv")).unwrap();
        report.write_plot(&dir.join("a.png")).unwrap();
        let csv = std::fs::read_to_string(dir.join("a.csv")).unwrap();
        assert_eq!(csv.lines().count(), report.rows.len() + 1);
    }
}
