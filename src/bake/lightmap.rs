//! Lightmap baking of one entity: texel tiles are rasterised over the `TEXCOORD_1` triangles, each
//! sub-sample becomes a surface point (the same barycentrics on the 3D triangle, reconstructed by the
//! renderer's `surface_point`), points inside geometry are dropped, the rest are lit, and each texel is
//! the mean of its valid points. The whole map is then completed by [`super::dilate`] and stitched
//! across its UV seams by [`super::seams`].
//!
//! Sub-sample `(i, j)` of texel `(x, y)` sits at `(x + (i + ½)/n, y + (j + ½)/n)` texels (a fixed
//! `n × n` grid; with `n = 1`, the texel centre). The lightmap is baked for the triangles' front side
//! (counter-clockwise in glTF, whatever the sign of the transform's determinant).

use std::time::Instant;

use glam::{DVec2, Vec3, Vec4};
use raylit_systems::accel::bvh::Instance;
use raylit_systems::shade::surface::{surface_point, SurfacePoint};

use super::ao::sample_seed;
use super::dilate::{dilate, fill_unresolved};
use super::leak::inside_geometry;
use super::light_points::{Context, Layers, Point};
use super::raster::{uv1_corners, UvRaster};
use super::scene::Target;
use super::*;

pub(crate) struct LightmapPlan {
    target: Target,
    raster: UvRaster,
    n: u32,
    /// Metres spanned by one texel on each mesh triangle (0 where the UV area is zero).
    texel_metres: Vec<f32>,
    leak_distance_texels: f32,
    /// The UV chart of each triangle, when the bounce light is to be filtered ([`super::denoise`]).
    charts: Option<Vec<u32>>,
    /// The map's UV seams, when they are to be stitched ([`BakeSettings::stitch_seams`]).
    seams: Option<Vec<seams::SeamEdge>>,
}

/// Unit front-face normal of an instance's triangle in render space (glTF: counter-clockwise in local
/// space; the normal matrix keeps that side under mirroring transforms).
pub(crate) fn front_normal(inst: &Instance, triangle: u32) -> Vec3 {
    let mesh = &inst.mesh;
    let [a, b, c] = mesh.triangle(triangle as usize).map(|i| mesh.positions[i as usize]);
    (inst.render_from_local_normal * (b - a).cross(c - a)).normalize_or_zero()
}

/// Render-space area of triangle `t` (m²).
fn world_area(inst: &Instance, t: usize) -> f64 {
    let [a, b, c] = inst.mesh.triangle(t).map(|i| inst.render_from_local.transform_point3(inst.local_position(i)).as_dvec3());
    (b - a).cross(c - a).length() * 0.5
}

/// UV area of triangle `t` in units of the UV square.
fn uv_area(inst: &Instance, t: usize) -> f64 {
    let [a, b, c] = inst.mesh.triangle(t).map(|i| inst.mesh.uv1[i as usize].as_dvec2());
    ((b - a).perp_dot(c - a) * 0.5).abs()
}

/// The lightmap edge for `settings.resolution` (see [`Resolution::TexelDensity`] for the formula).
pub(crate) fn resolution_for(inst: &Instance, resolution: Resolution) -> u32 {
    match resolution {
        Resolution::Fixed(n) => n,
        Resolution::TexelDensity { texels_per_metre, max } => {
            let tris = 0..inst.mesh.triangle_count();
            let area: f64 = tris.clone().map(|t| world_area(inst, t)).sum();
            let covered: f64 = tris.map(|t| uv_area(inst, t)).sum();
            if !(area > 0.0 && covered > 0.0) {
                return 1;
            }
            let n = (texels_per_metre as f64 * (area / covered.min(1.0)).sqrt()).ceil();
            if n.is_finite() { (n as u32).clamp(1, max) } else { max }
        }
    }
}

impl LightmapPlan {
    /// A map over the mesh's `TEXCOORD_1`, sized by `settings.resolution`.
    pub fn new(target: Target, inst: &Instance, settings: &BakeSettings) -> Self {
        let size = resolution_for(inst, settings.resolution);
        Self::over(target, inst, settings, uv1_corners(&inst.mesh, size), size, size)
    }

    /// A `width × height` map over the triangles `corners` places in texel coordinates (one entry per
    /// mesh triangle, as [`UvRaster::from_corners`] takes them).
    pub fn over(target: Target, inst: &Instance, settings: &BakeSettings, corners: Vec<[DVec2; 3]>, width: u32, height: u32) -> Self {
        let texel_metres = corners
            .iter()
            .enumerate()
            .map(|(t, p)| {
                let texels = ((p[1] - p[0]).perp_dot(p[2] - p[0]) * 0.5).abs();
                if texels > 0.0 && texels.is_finite() { (world_area(inst, t) / texels).sqrt() as f32 } else { 0.0 }
            })
            .collect();
        let raster = UvRaster::from_corners(&corners, width, height, settings.tile_size);
        let charts = settings.denoises().then(|| denoise::charts(&corners));
        let seams = settings.stitch_seams.then(|| seams::find(&inst.mesh, &corners));
        Self { target, raster, n: settings.supersample, texel_metres, leak_distance_texels: settings.leak_distance_texels, charts, seams }
    }

    pub fn jobs(&self, plan: usize, _settings: &BakeSettings) -> Vec<Job> {
        let per_texel = (self.n * self.n) as u64;
        (0..self.raster.bins.len())
            .filter(|&t| !self.raster.bins[t].is_empty())
            .map(|t| {
                let (x0, y0, x1, y1) = self.raster.tile_rect(t);
                Job { plan, index: t, samples: ((x1 - x0) * (y1 - y0)) as u64 * per_texel }
            })
            .collect()
    }

    pub fn run(&self, job: &Job, ctx: &Context, _settings: &BakeSettings) -> JobResult {
        let inst = &ctx.scene.instances[self.target.instance];
        let (x0, y0, x1, y1) = self.raster.tile_rect(job.index);
        let w = x1 - x0;
        let count = (w * (y1 - y0)) as usize;
        let bin = &self.raster.bins[job.index];
        let (n, width) = (self.n, self.raster.width);
        let per_texel = (n * n) as u64;
        let entity_bits = self.target.entity.to_bits().get();
        let mut states = vec![TEXEL_EMPTY; count];
        let mut stats = BakeStats::default();
        // Every sample point of the tile first, then the leak probes of all of them in one stream.
        let mut candidates: Vec<(SurfacePoint, f32)> = Vec::new();
        let mut candidate_meta: Vec<(usize, u64, u32)> = Vec::new();
        let mut consider = |local: usize, sample: u64, l: raster::Landing| {
            let s = surface_point(inst, l.triangle, l.u, l.v, front_normal(inst, l.triangle));
            let length = self.leak_distance_texels * self.texel_metres[l.triangle as usize];
            candidates.push((s, length));
            candidate_meta.push((local, sample, l.triangle));
        };
        // Texels in 4×4 blocks, so that each run of 16 sample points (a packet of shadow rays, once the
        // stream is grouped by light) covers a compact patch, as the renderer's camera rays do. Measured
        // on the bake bench: row order traced shadow rays at 0.87–1.05× the renderer's rate.
        let blocks = (y0..y1).step_by(4).flat_map(|by| (x0..x1).step_by(4).map(move |bx| (bx, by)));
        let texels = blocks.flat_map(|(bx, by)| (by..(by + 4).min(y1)).flat_map(move |y| (bx..(bx + 4).min(x1)).map(move |x| (x, y))));
        for (x, y) in texels {
            {
                let local = ((y - y0) * w + (x - x0)) as usize;
                let first_sample = (y as u64 * width as u64 + x as u64) * per_texel;
                let mut landed = false;
                for j in 0..n {
                    for i in 0..n {
                        let q = DVec2::new(x as f64 + (i as f64 + 0.5) / n as f64, y as f64 + (j as f64 + 0.5) / n as f64);
                        if let Some(l) = self.raster.locate(bin, q) {
                            consider(local, first_sample + (j * n + i) as u64, l);
                            landed = true;
                        }
                    }
                }
                if landed {
                    states[local] = TEXEL_SAMPLED;
                } else if let Some(l) = self.raster.nearest_overlapping(bin, x, y) {
                    consider(local, first_sample, l);
                    states[local] = TEXEL_CONSERVATIVE;
                }
            }
        }
        let (inside, leak_rays) = inside_geometry(ctx.scene, ctx.path, &candidates, ctx.leak_rays);
        stats.samples += candidates.len() as u64;
        stats.leak_rays += leak_rays;
        let mut points = Vec::with_capacity(candidates.len());
        let mut owner = Vec::with_capacity(candidates.len());
        let mut guides = if self.charts.is_some() { vec![denoise::Guide::NONE; count] } else { Vec::new() };
        for (((s, _), &(local, sample, triangle)), &bad) in candidates.iter().zip(&candidate_meta).zip(&inside) {
            if bad {
                stats.invalid_samples += 1;
                continue;
            }
            points.push(Point { s: *s, instance: self.target.instance as u32, seed: sample_seed(entity_bits, sample) });
            owner.push(local);
            // The filter sees a texel at its first valid sample point.
            if let Some(charts) = &self.charts {
                if guides[local].chart == u32::MAX {
                    let t = triangle as usize;
                    guides[local] = denoise::Guide { position: s.p, normal: s.ns, texel_metres: self.texel_metres[t], chart: charts[t] };
                }
            }
        }
        let mut lit = Vec::new();
        let mut bounce_lit = Vec::new();
        let mut point_layers = Layers::default();
        let with_layers = ctx.directional || ctx.shadow_mask;
        ctx.light(&points, &mut lit, self.charts.is_some().then_some(&mut bounce_lit), with_layers.then_some(&mut point_layers), &mut stats);
        let mut values = vec![Vec3::ZERO; count];
        let mut indirect = if self.charts.is_some() { vec![Vec3::ZERO; count] } else { Vec::new() };
        let sized = |l: &Vec<Vec4>| if l.is_empty() { Vec::new() } else { vec![Vec4::ZERO; count] };
        let mut layers = Layers { direction: sized(&point_layers.direction), shadow_mask: sized(&point_layers.shadow_mask) };
        let mut valid = vec![0u32; count];
        for (k, (&local, v)) in owner.iter().zip(&lit).enumerate() {
            values[local] += *v;
            if let Some(b) = bounce_lit.get(k) {
                indirect[local] += *b;
            }
            if let Some(d) = point_layers.direction.get(k) {
                layers.direction[local] += *d;
            }
            if let Some(m) = point_layers.shadow_mask.get(k) {
                layers.shadow_mask[local] += *m;
            }
            valid[local] += 1;
        }
        for i in 0..count {
            if states[i] == TEXEL_EMPTY {
                continue;
            }
            if valid[i] > 0 {
                values[i] /= valid[i] as f32;
                if let Some(b) = indirect.get_mut(i) {
                    *b /= valid[i] as f32;
                }
                for layer in [&mut layers.direction, &mut layers.shadow_mask] {
                    if let Some(t) = layer.get_mut(i) {
                        *t /= valid[i] as f32;
                    }
                }
            } else {
                // Every sample inside geometry: filled from neighbours once the whole map is known.
                states[i] = TEXEL_UNRESOLVED;
            }
        }
        JobResult { plan: job.plan, index: job.index, values, states, indirect, guides, layers, stats }
    }

    pub fn finish(self, results: Vec<JobResult>, settings: &BakeSettings) -> BakedEntity {
        let (width, height) = (self.raster.width, self.raster.height);
        let mut texels = vec![Vec3::ZERO; (width * height) as usize];
        let mut mask = vec![TEXEL_EMPTY; texels.len()];
        let mut stats = BakeStats::default();
        let filtered = self.charts.is_some();
        let mut indirect = if filtered { vec![Vec3::ZERO; texels.len()] } else { Vec::new() };
        let mut guides = if filtered { vec![denoise::Guide::NONE; texels.len()] } else { Vec::new() };
        let layer = |on: bool| if on { vec![Vec4::ZERO; texels.len()] } else { Vec::new() };
        let mut direction = layer(settings.directional);
        let mut shadow_mask = layer(settings.shadow_mask);
        for r in results {
            let (x0, y0, x1, _) = self.raster.tile_rect(r.index);
            let w = (x1 - x0) as usize;
            for (i, (v, s)) in r.values.iter().zip(&r.states).enumerate() {
                let (x, y) = (x0 as usize + i % w, y0 as usize + i / w);
                let at = y * width as usize + x;
                texels[at] = *v;
                mask[at] = *s;
                if filtered {
                    indirect[at] = r.indirect[i];
                    // A texel without a valid sample (unresolved) never got a guide: not filtered.
                    guides[at] = r.guides[i];
                }
                if let (Some(d), Some(v)) = (direction.get_mut(at), r.layers.direction.get(i)) {
                    *d = *v;
                }
                if let (Some(m), Some(v)) = (shadow_mask.get_mut(at), r.layers.shadow_mask.get(i)) {
                    *m = *v;
                }
            }
            stats += r.stats;
        }
        if filtered {
            denoise::denoise(width, height, &mut indirect, &guides);
            for (t, b) in texels.iter_mut().zip(&indirect) {
                *t += *b;
            }
        }
        let count = |m: &[u8], s: u8| m.iter().filter(|&&v| v == s).count() as u64;
        stats.conservative_texels = count(&mask, TEXEL_CONSERVATIVE);
        // The layers grow exactly as the light does: the same fill and dilation, from the same mask.
        let baked_mask = mask.clone();
        stats.filled_texels = fill_unresolved(width, height, &mut texels, &mut mask);
        stats.unresolved_texels = count(&mask, TEXEL_UNRESOLVED);
        stats.dilated_texels = dilate(width, height, &mut texels, &mut mask, settings.dilation);
        for layer in [&mut direction, &mut shadow_mask].into_iter().filter(|l| !l.is_empty()) {
            let mut m = baked_mask.clone();
            fill_unresolved(width, height, layer, &mut m);
            dilate(width, height, layer, &mut m, settings.dilation);
        }
        // Last, so that the texels the lookups along a seam read are final. The layers are stitched
        // as the light is (the directions as sums, before they are made unit vectors), so that a
        // texel the stitch brightens has the direction of the light it took.
        if let Some(seams) = &self.seams {
            let t0 = Instant::now();
            let r = seams::stitch(width, height, &mut texels, &mask, seams);
            stats.seam_samples = r.samples;
            stats.seam_step_before = r.step_before;
            stats.seam_step_after = r.step_after;
            // The least-squares solve may take a dark texel beside a bright one a little below zero.
            for t in &mut texels {
                *t = t.max(Vec3::ZERO);
            }
            for layer in [&mut direction, &mut shadow_mask].into_iter().filter(|l| !l.is_empty()) {
                stitch_layer(width, height, layer, &mask, seams);
            }
            for m in &mut shadow_mask {
                *m = m.clamp(Vec4::ZERO, Vec4::ONE);
            }
            stats.seam_seconds = t0.elapsed().as_secs_f64();
        }
        for d in &mut direction {
            *d = direction_texel(*d);
        }
        stats.texels = mask.iter().filter(|&&m| m != TEXEL_EMPTY && m != TEXEL_DILATED).count() as u64;
        let t = self.target;
        BakedEntity {
            entity: t.entity,
            name: t.name,
            node_name: t.node_name,
            mesh_name: t.mesh_name,
            source: t.source,
            result: Baked::Lightmap(Lightmap { width, height, texels, mask, direction, shadow_mask }),
            stats,
        }
    }
}

/// [`seams::stitch`] of a four-channel layer: its `xyz` and its `w` as two three-channel maps (the
/// stitch solves each channel on its own).
fn stitch_layer(width: u32, height: u32, layer: &mut [Vec4], mask: &[u8], seams: &[seams::SeamEdge]) {
    let mut xyz: Vec<Vec3> = layer.iter().map(|v| v.truncate()).collect();
    let mut w: Vec<Vec3> = layer.iter().map(|v| Vec3::new(v.w, 0.0, 0.0)).collect();
    seams::stitch(width, height, &mut xyz, mask, seams);
    seams::stitch(width, height, &mut w, mask, seams);
    for ((v, a), b) in layer.iter_mut().zip(&xyz).zip(&w) {
        *v = a.extend(b.x);
    }
}

/// A texel of [`Lightmap::direction`] from the sum of its luminance-weighted directions (`xyz`) and
/// luminances (`w`): the unit mean direction and its length, the directionality.
fn direction_texel(sum: Vec4) -> Vec4 {
    let mean = sum.truncate();
    let length = mean.length();
    if !(sum.w > 0.0 && length > 0.0 && length.is_finite()) {
        return Vec4::ZERO;
    }
    (mean / length).extend((length / sum.w).min(1.0))
}
