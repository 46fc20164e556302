//! Lightmap atlases: every baked instance gets a rectangle on a shared page, over lightmap UVs that
//! are generated where a mesh has none (or always, with [`Unwrap::Always`]) and repacked from its
//! `TEXCOORD_1` charts otherwise.
//!
//! ```text
//! targets grouped by mesh ─▶ uvunwrap: charts, flattening, packing (one layout per mesh,
//!   one rectangle per instance, sized by the instance's world scale) ─▶ per instance a lightmap plan
//!   over its rectangle (plus `dilation` texels of margin), baked like any other ─▶ blitted into its page
//! ```
//!
//! The unwrapper (the `uvunwrap` crate, without its `direct-solver` feature) gives the same UVs for any
//! thread count and CPU, so an atlas bake is as deterministic as a bake over the file's own UVs.

use std::collections::HashMap;
use std::sync::Arc;

use glam::{DAffine3, DVec2, DVec3, Vec2};
use raylit_systems::accel::bvh::Instance;
use raylit_systems::MeshData;

use super::lightmap::LightmapPlan;
use super::scene::{Prepared, Target};
use super::validate::validate_lightmap_uvs;
use super::{BakeError, BakeSettings, BakeWarning, Lightmap, TEXEL_DILATED, TEXEL_EMPTY, TEXEL_UNRESOLVED};

/// Which meshes get generated lightmap UVs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unwrap {
    /// Meshes whose `TEXCOORD_1` is missing or unusable (out of [0, 1], overlapping); the charts of a
    /// usable `TEXCOORD_1` are repacked into the pages (moved, rotated and scaled to a common texel
    /// density, never cut).
    #[default]
    WhereMissing,
    /// Every mesh, ignoring any `TEXCOORD_1`.
    Always,
}

/// Packing of every baked instance into shared pages ([`super::BakeSettings::atlas`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AtlasSettings {
    /// Page edge in texels (pages are square, except that a single page is cropped to its content).
    pub page_size: u32,
    /// Empty texels around each chart (charts are at least twice this apart), which dilation fills.
    pub padding: u32,
    /// `None`: the highest density at which everything fits one page. `Some(d)`: `d` texels per metre
    /// on as many pages as needed.
    pub texels_per_metre: Option<f32>,
    pub unwrap: Unwrap,
}

impl Default for AtlasSettings {
    fn default() -> Self {
        Self { page_size: 1024, padding: 2, texels_per_metre: None, unwrap: Unwrap::default() }
    }
}

/// Lightmap UVs of one mesh, shared by its instances: the mesh's triangles (same order) over new
/// vertices, each a copy of mesh vertex `source[i]` with lightmap coordinate `uv[i]` in `[0, 1]` of an
/// instance's rectangle. Vertices are duplicated along chart seams, so `source` may repeat.
#[derive(Clone, Debug, PartialEq)]
pub struct AtlasLayout {
    pub source: Vec<u32>,
    pub uv: Vec<Vec2>,
    pub indices: Vec<u32>,
    /// The UVs were generated (the mesh had no usable `TEXCOORD_1`, or [`Unwrap::Always`]); otherwise
    /// they are the mesh's `TEXCOORD_1` charts, repacked.
    pub generated: bool,
}

/// Where one instance lives in the atlas.
#[derive(Clone, Debug)]
pub struct AtlasPlacement {
    /// Index into [`super::BakeOutput::pages`].
    pub page: u32,
    /// The instance's rectangle in page coordinates (`[0, 1]²`, v down as in glTF): its lightmap
    /// coordinate of layout vertex `i` is `rect_min + layout.uv[i] · (rect_max − rect_min)`
    /// (an engine's per-instance "uv rect").
    pub rect_min: Vec2,
    pub rect_max: Vec2,
    pub layout: Arc<AtlasLayout>,
    /// The mesh and its world transform as baked (what the glTF copy of the bake draws).
    pub mesh: Arc<MeshData>,
    pub world_from_local: DAffine3,
}

/// Equal when on the same place of the same page with equal layouts, over the same mesh (the same
/// `Arc`) at the same transform.
impl PartialEq for AtlasPlacement {
    fn eq(&self, o: &Self) -> bool {
        (self.page, self.rect_min, self.rect_max, &self.layout, self.world_from_local)
            == (o.page, o.rect_min, o.rect_max, &o.layout, o.world_from_local)
            && Arc::ptr_eq(&self.mesh, &o.mesh)
    }
}

impl AtlasPlacement {
    /// Page coordinates of every layout vertex.
    pub fn page_uvs(&self) -> Vec<Vec2> {
        let size = self.rect_max - self.rect_min;
        self.layout.uv.iter().map(|&uv| self.rect_min + uv * size).collect()
    }
}

/// One instance's share of an atlas bake: where its rectangle (with margin) starts on its page.
pub(crate) struct Slot {
    pub placement: AtlasPlacement,
    pub x0: u32,
    pub y0: u32,
}

/// The atlas of a bake: page size and count, and per lightmap plan its slot.
pub(crate) struct Planned {
    pub width: u32,
    pub height: u32,
    pub pages: u32,
    pub plans: Vec<LightmapPlan>,
    pub slots: Vec<Slot>,
}

/// Largest ratio of instance sizes in one atlas (see [`plan`]).
const MAX_SCALE_RATIO: f32 = 1e4;

/// Render-space over local area of an instance, as a length ratio (1 for an unscaled mesh).
fn world_scale(inst: &Instance) -> f32 {
    let mesh = &inst.mesh;
    let (mut local, mut world) = (0.0f64, 0.0f64);
    for t in 0..mesh.triangle_count() {
        let [a, b, c] = mesh.triangle(t).map(|i| inst.local_position(i).as_dvec3());
        local += (b - a).cross(c - a).length();
        let [a, b, c] = [a, b, c].map(|p| inst.render_from_local.transform_point3(p.as_vec3()).as_dvec3());
        world += (b - a).cross(c - a).length();
    }
    let s = (world / local).sqrt() as f32;
    if s.is_finite() && s > 0.0 { s } else { 1.0 }
}

/// Unwraps and packs the meshes of `targets` and plans one lightmap per target over its rectangle.
pub(crate) fn plan(
    prepared: &Prepared,
    targets: &[Target],
    settings: &BakeSettings,
    atlas: &AtlasSettings,
    warnings: &mut Vec<BakeWarning>,
) -> Result<Planned, BakeError> {
    let scene = prepared.scene();
    // Meshes in first-use order, each with the targets drawing it; a mesh without surface (see
    // `unit_positions`) is left out with a warning.
    let mut order: Vec<(Arc<MeshData>, Vec<usize>)> = Vec::new();
    let mut index: HashMap<*const MeshData, usize> = HashMap::new();
    let mut unit: HashMap<*const MeshData, Option<UnitMesh>> = HashMap::new();
    for (k, t) in targets.iter().enumerate() {
        let mesh = &scene.instances[t.instance].mesh;
        if unit.entry(Arc::as_ptr(mesh)).or_insert_with(|| unit_positions(mesh)).is_none() {
            warnings.push(BakeWarning::NoSurface { name: t.name.clone() });
            continue;
        }
        let slot = *index.entry(Arc::as_ptr(mesh)).or_insert_with(|| {
            order.push((mesh.clone(), Vec::new()));
            order.len() - 1
        });
        order[slot].1.push(k);
    }
    struct Input {
        positions: Vec<[f32; 3]>,
        uvs: Option<Vec<[f32; 2]>>,
        scales: Vec<f32>,
    }
    let mut inputs = Vec::with_capacity(order.len());
    for (mesh, users) in &order {
        let (positions, extent) = unit.remove(&Arc::as_ptr(mesh)).flatten().expect("meshes in `order` have a surface");
        let name = &targets[users[0]].name;
        let keep = atlas.unwrap == Unwrap::WhereMissing && {
            let report = validate_lightmap_uvs(mesh, name);
            if !report.is_fatal() && !report.problems.is_empty() {
                warnings.push(BakeWarning::Uvs(report.clone()));
            }
            !report.is_fatal()
        };
        inputs.push(Input {
            positions,
            uvs: keep.then(|| mesh.uv1.iter().map(|u| u.to_array()).collect()),
            scales: users.iter().map(|&k| (world_scale(&scene.instances[targets[k].instance]) as f64 * extent) as f32).collect(),
        });
    }
    // Scales relative to the largest (areas near 1 even in a scene of 1e30 m; the density is scaled to
    // match). An instance far smaller than the largest would get a chart of no texel at all, which
    // the packer cannot place: each is given at least 1/MAX_SCALE_RATIO of the largest.
    let largest = inputs.iter().flat_map(|i| i.scales.iter().copied()).fold(0.0f32, f32::max);
    for s in inputs.iter_mut().flat_map(|i| i.scales.iter_mut()) {
        *s = (*s / largest).max(1.0 / MAX_SCALE_RATIO);
    }
    let meshes: Vec<uvunwrap::MeshInput> = order
        .iter()
        .zip(&inputs)
        .map(|((mesh, _), input)| uvunwrap::MeshInput {
            instance_scales: &input.scales,
            existing_uvs: input.uvs.as_deref(),
            ..uvunwrap::MeshInput::new(&input.positions, &mesh.indices)
        })
        .collect();
    let density = match atlas.texels_per_metre {
        None => uvunwrap::Density::Auto { page_size: atlas.page_size },
        Some(d) => uvunwrap::Density::Fixed { texels_per_unit: d * largest, page_size: Some(atlas.page_size) },
    };
    let options = uvunwrap::Options { density, padding: atlas.padding, ..Default::default() };
    if meshes.is_empty() {
        return Ok(Planned { width: 0, height: 0, pages: 0, plans: Vec::new(), slots: Vec::new() });
    }
    // The unwrapper's errors are reported; a panic inside it (a case its checks miss) is too, rather
    // than ending the caller's process.
    let result = crate::import::catch_quietly(|| uvunwrap::generate(&meshes, &options))
        .map_err(|p| BakeError::Unwrap(format!("the UV unwrapper failed: {p}")))?
        .map_err(|e| BakeError::Unwrap(e.to_string()))?;
    let (width, height) = (result.width, result.height);
    let mut plans = Vec::with_capacity(targets.len());
    let mut slots = Vec::with_capacity(targets.len());
    let mut per_target: Vec<Option<(LightmapPlan, Slot)>> = (0..targets.len()).map(|_| None).collect();
    for (((mesh, users), input), out) in order.iter().zip(&inputs).zip(&result.meshes) {
        let layout = Arc::new(AtlasLayout {
            source: out.vertices.iter().map(|v| v.xref).collect(),
            uv: out.vertices.iter().map(|v| Vec2::from(v.uv)).collect(),
            indices: out.indices.clone(),
            generated: input.uvs.is_none(),
        });
        for (&k, rect) in users.iter().zip(&out.instances) {
            let target = &targets[k];
            let inst = &scene.instances[target.instance];
            let (min, max) = (DVec2::from(rect.min.map(f64::from)), DVec2::from(rect.max.map(f64::from)));
            let page = DVec2::new(width as f64, height as f64);
            // The rectangle in texels, widened by the dilation so that it can grow past chart edges.
            let margin = settings.dilation as f64;
            let lo = ((min * page).floor() - margin).max(DVec2::ZERO);
            let hi = ((max * page).ceil() + margin).min(page);
            let (x0, y0) = (lo.x as u32, lo.y as u32);
            let (w, h) = ((hi.x - lo.x).max(1.0) as u32, (hi.y - lo.y).max(1.0) as u32);
            let corners: Vec<[DVec2; 3]> = layout
                .indices
                .chunks_exact(3)
                .map(|tri| [0, 1, 2].map(|c| (min + layout.uv[tri[c] as usize].as_dvec2() * (max - min)) * page - lo))
                .collect();
            let plan = LightmapPlan::over(target.clone(), inst, settings, corners, w, h);
            let placement = AtlasPlacement {
                page: rect.page,
                rect_min: min.as_vec2(),
                rect_max: max.as_vec2(),
                layout: layout.clone(),
                mesh: mesh.clone(),
                world_from_local: world_from_local(inst, prepared.origin),
            };
            per_target[k] = Some((plan, Slot { placement, x0, y0 }));
        }
    }
    for (plan, slot) in per_target.into_iter().flatten() {
        plans.push(plan);
        slots.push(slot);
    }
    Ok(Planned { width, height, pages: result.page_count, plans, slots })
}

/// Positions scaled into a unit box, and the scale (see [`unit_positions`]).
type UnitMesh = (Vec<[f32; 3]>, f64);

/// The mesh's positions centred on its triangles' bounds and divided by their largest side, and that
/// side (the unwrapper then works on numbers near 1 whatever the scene's scale, and each instance's
/// scale carries the size); `None` when the unwrapper would give no triangle a chart (see the body).
fn unit_positions(mesh: &MeshData) -> Option<UnitMesh> {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &i in &mesh.indices {
        let p = mesh.positions[i as usize].as_dvec3();
        if p.is_finite() {
            (lo, hi) = (lo.min(p), hi.max(p));
        }
    }
    let extent = (hi - lo).max_element();
    if !(extent > 0.0 && extent.is_finite()) {
        return None;
    }
    let centre = (lo + hi) * 0.5;
    let positions: Vec<[f32; 3]> = mesh
        .positions
        .iter()
        .map(|p| {
            let q = ((p.as_dvec3() - centre) / extent).as_vec3();
            if q.is_finite() { q.to_array() } else { [0.0; 3] }
        })
        .collect();
    // The unwrapper gives no chart to a triangle whose corners share a position or whose altitude is
    // at most 1e-6 of the diagonal of all the positions it is given (thinner cannot be told apart in
    // f32 UVs); a mesh of only such triangles has nothing to map (and its packer then fails). The
    // same test here, with a factor of 2 of margin.
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in &positions {
        let p = glam::Vec3::from(*p).as_dvec3();
        (lo, hi) = (lo.min(p), hi.max(p));
    }
    let min_altitude = 2e-6 * (hi - lo).length();
    let surface = mesh.indices.chunks_exact(3).any(|t| {
        let [a, b, c] = [0, 1, 2].map(|k| positions[t[k] as usize]);
        if a == b || b == c || a == c {
            return false;
        }
        let [a, b, c] = [a, b, c].map(|p| glam::Vec3::from(p).as_dvec3());
        let longest = (b - a).length().max((c - b).length()).max((a - c).length());
        (b - a).cross(c - a).length() / longest > min_altitude
    });
    surface.then_some((positions, extent))
}

/// World from mesh coordinates of an instance: render space is world space less `origin`, and the
/// instance's transform takes coordinates relative to its tree's origin.
fn world_from_local(inst: &Instance, origin: DVec3) -> DAffine3 {
    let m = inst.render_from_local;
    let render_from_blas = DAffine3::from_mat3_translation(glam::Mat3::from(m.matrix3).as_dmat3(), glam::Vec3::from(m.translation).as_dvec3());
    DAffine3::from_translation(origin) * render_from_blas * DAffine3::from_translation(-inst.blas.origin.as_dvec3())
}

/// Copies a baked rectangle into its page: texels the page has not baked take the rectangle's, and a
/// baked texel of the rectangle replaces one the page only dilated (rectangles may meet in their margins).
pub(crate) fn blit(page: &mut Lightmap, map: &Lightmap, x0: u32, y0: u32) {
    for y in 0..map.height {
        for x in 0..map.width {
            let (px, py) = (x0 + x, y0 + y);
            if px >= page.width || py >= page.height {
                continue;
            }
            let (src, dst) = ((y * map.width + x) as usize, (py * page.width + px) as usize);
            let s = map.mask[src];
            let d = page.mask[dst];
            let baked = |m: u8| m != TEXEL_EMPTY && m != TEXEL_DILATED && m != TEXEL_UNRESOLVED;
            if s == TEXEL_EMPTY || (baked(d) && !baked(s)) || (d == TEXEL_DILATED && s == TEXEL_DILATED) {
                continue;
            }
            page.texels[dst] = map.texels[src];
            page.mask[dst] = s;
            for (to, from) in [(&mut page.direction, &map.direction), (&mut page.shadow_mask, &map.shadow_mask)] {
                if let (Some(t), Some(f)) = (to.get_mut(dst), from.get(src)) {
                    *t = *f;
                }
            }
        }
    }
}
