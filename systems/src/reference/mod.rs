//! The f64 reference renderer: the oracle the fast path is measured against.
//!
//! Reads the World directly (`Transform`/`WorldTransform`, `Mesh`, `Material`, the light components,
//! `Camera`) and renders it with the same lighting model as [`crate::shade::shade_hits`] (see that module's
//! doc for the formula and [`crate::scene::lights`] for the light units), but with none of the fast path's
//! machinery: not its BVH, no f32, no error bounds. Everything is f64:
//!
//! - Geometry: every vertex is transformed by the f64 `world_from_local` and rebased on the camera
//!   (camera-relative, like the fast path, so both see the same numbers up to rounding).
//! - Rays: one at a time, through the reference's own f64 BVH over every triangle of every instance
//!   (`reference/bvh.rs`: binned SAH, padded boxes, a conservative slab test). The closest hit is the least by
//!   `t`, equal `t` settled by the smallest (instance, triangle), so it is bit for bit what a loop over
//!   every triangle finds ([`ReferenceOptions::brute_force`] renders by that loop, to check it).
//! - Ray/triangle: its own test, independent of [`crate::accel::intersect`]: the three signed volumes
//!   `d·(pᵢ×pⱼ)` of the ray with each edge (pᵢ relative to the ray origin; the Plücker form). A
//!   shared edge gives exactly negated values in its two triangles (the products commute and
//!   `a − b = −(b − a)` in IEEE arithmetic), so the test is watertight; a value of exactly zero counts
//!   as inside. The point is `w·p₀ + u·p₁ + v·p₂` from the normalised volumes, `t` its projection on `d`.
//! - Shadow rays: start exactly at the hit point, ignore the triangle they leave and anything nearer
//!   than `1e-9·max(1, |p|)` (relative to the camera, f64 rounding of `t` is ~1e-16·|p|), and stop
//!   [`SHADOW_RAY_SHORTENING`] short of the light, as the fast path does (an occluder that close to the
//!   light is part of the model, not an error). With [`RenderSettings::shadow_terminator`] they start
//!   at the hit point lifted by the fast path's formula evaluated in f64 (Hanika 2021, see
//!   [`crate::shade::surface::terminator_offset`]), aim at a point or spot light from there, and, once
//!   lifted off their triangle, no longer ignore it.
//!
//! Instances, triangles, lights and cameras are skipped by the same rules as the fast path (singular or
//! non-finite transforms, meshes that fail [`MeshData::validate`], non-finite or zero-area triangles,
//! zero or non-finite light intensities), and non-finite pixels become 0 as in
//! [`crate::render::resolve_film`]. Cost is about `pixels × spp × (1 + lights) × log(triangles)` node and
//! triangle tests, plus the tree's build, `O(triangles · log(triangles))`, once per frame.

mod bvh;

use std::sync::Arc;

use glam::{DAffine3, DMat3, DVec2, DVec3, DVec4, Vec2, Vec3};
use hecs::{Entity, World};
use rayon::prelude::*;

use crate::scene::components::*;
use crate::render::tiles::sample_offset;
use crate::settings::RenderSettings;
use crate::render::prepare_frame::{frame_camera, update_transforms};
use crate::render::schedule::RenderError;
use crate::shade::metallic_roughness::phong_terms;
use crate::shade::shade_hits::SHADOW_RAY_SHORTENING;
use crate::shade::footprint::RayCone;
use crate::shade::texture::{select_levels, wrap_index};
use crate::render::alpha::{MAX_CAMERA_LAYERS, MAX_SHADOW_LAYERS};
use crate::render::view::camera_axes;

/// A linear-light f64 image (rows top to bottom).
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceFilm {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<DVec3>,
}

/// The closest hit of a pixel's first sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReferenceHit {
    /// The instance's entity, `None` for a miss.
    pub entity: Option<Entity>,
    /// Triangle index in the instance's mesh.
    pub triangle: u32,
    pub t: f64,
}

/// What [`render_reference`] returns.
#[derive(Clone, Debug)]
pub struct ReferenceFrame {
    pub film: ReferenceFilm,
    pub first_hits: Vec<ReferenceHit>,
    /// Whether each pixel's first sample saw an unblocked and a blocked light (bit 0: some light lit,
    /// bit 1: some light that would contribute was blocked).
    pub shadow_mask: Vec<u8>,
    /// Ray/triangle tests performed.
    pub triangle_tests: u64,
}

/// How the reference renderer traces.
#[derive(Clone, Copy, Debug, Default)]
pub struct ReferenceOptions {
    /// Test every ray against every triangle instead of going through the reference's BVH: the same
    /// frame bit for bit, at a cost of `pixels × spp × triangles × (1 + lights)` triangle tests. For
    /// checking the BVH on small scenes.
    pub brute_force: bool,
}

/// Why the reference could not render a frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ReferenceError {
    /// Camera choice or image size, as for the fast path.
    Render(RenderError),
}

impl std::fmt::Display for ReferenceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReferenceError::Render(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ReferenceError {}

impl From<RenderError> for ReferenceError {
    fn from(e: RenderError) -> Self {
        ReferenceError::Render(e)
    }
}

struct RefInstance {
    entity: Entity,
    mesh: Arc<MeshData>,
    material: Material,
    /// Camera-relative vertices of the whole mesh.
    positions: Vec<DVec3>,
    /// The linear part of `render_from_local` (local vectors to render space).
    linear: DMat3,
    /// Inverse transpose of the linear part (local normals to render space).
    normal_matrix: DMat3,
    /// Triangles that can be hit (finite, non-zero area), by original index.
    triangles: Vec<u32>,
}

#[derive(Clone, Copy)]
enum RefLight {
    Point { position: DVec3, intensity: DVec3, range: Option<f64> },
    Spot { position: DVec3, intensity: DVec3, range: Option<f64>, direction: DVec3, scale: f64, offset: f64 },
    Directional { to_light: DVec3, illuminance: DVec3 },
}

struct RefScene {
    instances: Vec<RefInstance>,
    /// Some material lets shadow rays through.
    partial_shadows: bool,
    lights: Vec<RefLight>,
    ambient: DVec3,
    /// The tree over `instances`; `None`: every ray is tested against every triangle.
    bvh: Option<bvh::RefBvh>,
}

#[derive(Clone, Copy)]
struct RefRay {
    o: DVec3,
    d: DVec3,
    t_min: f64,
    t_max: f64,
}

#[derive(Clone, Copy, Debug)]
struct Found {
    t: f64,
    instance: usize,
    triangle: u32,
    /// Barycentric weights of vertices 0, 1, 2.
    w: [f64; 3],
}

impl Found {
    /// The order of hits: nearer first, equal `t` by the smaller (instance, triangle). A total order on
    /// the hits of one ray, so the closest hit does not depend on the order triangles are tested in.
    fn before(&self, other: &Found) -> bool {
        self.t < other.t || (self.t == other.t && (self.instance, self.triangle) < (other.instance, other.triangle))
    }

    /// Whether this hit of `r` replaces `best`: it lies in `(r.t_min, r.t_max)` and comes before it.
    #[inline]
    fn offered_to(&self, r: &RefRay, best: Option<&Found>) -> bool {
        self.t > r.t_min && self.t < r.t_max && best.is_none_or(|b| self.before(b))
    }
}

/// The scene relative to `origin`, with its BVH unless `brute_force`.
fn gather(world: &World, origin: DVec3, brute_force: bool) -> RefScene {
    let default_material = Material::default();
    let mut instances = Vec::new();
    for (entity, mesh, w, material) in world.query::<(Entity, &Mesh, &WorldTransform, Option<&Material>)>().iter() {
        let m = &mesh.0;
        if m.triangle_count() == 0 || m.validate().is_err() {
            continue;
        }
        let mut render_from_local: DAffine3 = w.0;
        render_from_local.translation -= origin;
        let det = render_from_local.matrix3.determinant();
        if !det.is_finite() || det == 0.0 || !render_from_local.translation.is_finite() {
            continue;
        }
        let positions: Vec<DVec3> = m.positions.iter().map(|p| render_from_local.transform_point3(p.as_dvec3())).collect();
        let mut triangles = Vec::new();
        for t in 0..m.triangle_count() {
            let [a, b, c] = m.triangle(t).map(|i| positions[i as usize]);
            if !(a.is_finite() && b.is_finite() && c.is_finite()) || (b - a).cross(c - a) == DVec3::ZERO {
                continue;
            }
            triangles.push(t as u32);
        }
        if triangles.is_empty() {
            continue;
        }
        instances.push(RefInstance {
            entity,
            mesh: m.clone(),
            material: material.unwrap_or(&default_material).clone(),
            positions,
            linear: render_from_local.matrix3,
            normal_matrix: render_from_local.matrix3.inverse().transpose(),
            triangles,
        });
    }
    let usable = |v: DVec3| v.is_finite() && v.max_element() > 0.0;
    let mut lights = Vec::new();
    let pos = |w: &WorldTransform| w.translation() - origin;
    let dir = |w: &WorldTransform| w.forward().normalize_or_zero();
    for (l, w) in world.query::<(&PointLight, &WorldTransform)>().iter() {
        let intensity = l.color.as_dvec3() * l.intensity as f64;
        if usable(intensity) {
            lights.push(RefLight::Point { position: pos(w), intensity, range: l.range.map(|r| r as f64) });
        }
    }
    for (l, w) in world.query::<(&SpotLight, &WorldTransform)>().iter() {
        let intensity = l.color.as_dvec3() * l.intensity as f64;
        let direction = dir(w);
        if usable(intensity) && direction != DVec3::ZERO {
            // KHR_lights_punctual's cone constants (the same formula as `lights::spot_cone_constants`).
            let (inner, outer) = (l.inner_cone_angle as f64, l.outer_cone_angle as f64);
            let scale = 1.0 / (inner.cos() - outer.cos()).max(0.001);
            lights.push(RefLight::Spot {
                position: pos(w),
                intensity,
                range: l.range.map(|r| r as f64),
                direction,
                scale,
                offset: -outer.cos() * scale,
            });
        }
    }
    for (l, w) in world.query::<(&DirectionalLight, &WorldTransform)>().iter() {
        let illuminance = l.color.as_dvec3() * l.illuminance as f64;
        let direction = dir(w);
        if usable(illuminance) && direction != DVec3::ZERO {
            lights.push(RefLight::Directional { to_light: -direction, illuminance });
        }
    }
    let mut ambient = DVec3::ZERO;
    for a in world.query::<&AmbientLight>().iter() {
        if a.0.is_finite() {
            ambient += a.0.as_dvec3();
        }
    }
    let partial_shadows = instances.iter().any(|i| i.material.lets_shadow_rays_through());
    let bvh = (!brute_force).then(|| bvh::RefBvh::build(&instances));
    RefScene { instances, partial_shadows, lights, ambient, bvh }
}

/// The reference ray/triangle test (see the module doc). `a, b, c` are the vertices relative to the
/// ray origin. Returns `t` and the barycentric weights of `a, b, c`.
#[inline]
pub fn intersect_triangle_f64(d: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<(f64, [f64; 3])> {
    // Written out so that the shared-edge antisymmetry does not depend on a library's evaluation order.
    let vol = |p: DVec3, q: DVec3| {
        let x = p.y * q.z - p.z * q.y;
        let y = p.z * q.x - p.x * q.z;
        let z = p.x * q.y - p.y * q.x;
        d.x * x + d.y * y + d.z * z
    };
    let e0 = vol(b, c);
    let e1 = vol(c, a);
    let e2 = vol(a, b);
    let inside = (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) || (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0);
    let det = e0 + e1 + e2;
    if !inside || det == 0.0 || !det.is_finite() {
        return None;
    }
    let w = [e0 / det, e1 / det, e2 / det];
    let p = w[0] * a + w[1] * b + w[2] * c;
    let t = p.dot(d) / d.dot(d);
    t.is_finite().then_some((t, w))
}

/// Whether `r` can hit anything: a finite origin and direction (the triangle test's arithmetic means
/// nothing otherwise; both traversals miss such a ray alike).
fn traceable(r: &RefRay) -> bool {
    r.o.is_finite() && r.d.is_finite()
}

impl RefScene {
    /// Closest hit in `(t_min, t_max)`, skipping triangle `skip` = (instance, triangle): the least hit by
    /// [`Found::before`], through the BVH (or by brute force without one).
    fn closest(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> Option<Found> {
        match &self.bvh {
            Some(b) if traceable(r) => b.closest(r, skip, tests),
            Some(_) => None,
            None => self.closest_brute(r, skip, tests),
        }
    }

    /// [`Self::closest`] by testing every triangle of every instance: the oracle of the BVH.
    fn closest_brute(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> Option<Found> {
        if !traceable(r) {
            return None;
        }
        let mut best: Option<Found> = None;
        for (ii, inst) in self.instances.iter().enumerate() {
            for &t in &inst.triangles {
                if skip == Some((ii, t)) {
                    continue;
                }
                *tests += 1;
                let [a, b, c] = inst.mesh.triangle(t as usize).map(|i| inst.positions[i as usize] - r.o);
                let Some((th, w)) = intersect_triangle_f64(r.d, a, b, c) else { continue };
                let f = Found { t: th, instance: ii, triangle: t, w };
                if f.offered_to(r, best.as_ref()) {
                    best = Some(f);
                }
            }
        }
        best
    }

    /// The coverage of the surface at `f` (`shade::material::coverage`, in f64).
    fn coverage(&self, f: &Found, filter: Option<Filter>) -> f64 {
        let inst = &self.instances[f.instance];
        let (mesh, m) = (&*inst.mesh, &inst.material);
        let [i0, i1, i2] = mesh.triangle(f.triangle as usize).map(|i| i as usize);
        let [w0, w1, w2] = f.w;
        let mut a = m.alpha as f64;
        if let Some(b) = &m.base_color_texture {
            let interp = |v: &Vec<Vec2>| if v.is_empty() { DVec2::ZERO } else { w0 * v[i0].as_dvec2() + w1 * v[i1].as_dvec2() + w2 * v[i2].as_dvec2() };
            a *= sample_texture_f64(b, [interp(&mesh.uv0), interp(&mesh.uv1)], [0.0; 2], filter).w;
        }
        if m.use_vertex_colors && !mesh.colors.is_empty() {
            a *= w0 * mesh.colors[i0].w as f64 + w1 * mesh.colors[i1].w as f64 + w2 * mesh.colors[i2].w as f64;
        }
        a
    }

    /// What the surface at `f` lets through (`render::alpha`): `None` when it blocks wholly, else
    /// its coverage (0: a hole). `camera`: single-sided back faces pass too.
    fn pass(&self, r: &RefRay, f: &Found, camera: bool, filter: Option<Filter>) -> Option<f64> {
        let inst = &self.instances[f.instance];
        let m = &inst.material;
        if camera && !m.double_sided {
            let [a, b, c] = inst.mesh.triangle(f.triangle as usize).map(|i| inst.positions[i as usize]);
            // Render-space positions: the winding normal is the front face's for det > 0 and the
            // back's for det < 0.
            let det = inst.linear.determinant();
            if (b - a).cross(c - a).dot(r.d) * det.signum() > 0.0 {
                return Some(0.0);
            }
        }
        match m.alpha_mode {
            AlphaMode::Opaque => None,
            AlphaMode::Mask { cutoff } => (self.coverage(f, filter) < cutoff as f64).then_some(0.0),
            AlphaMode::Blend => {
                let c = self.coverage(f, filter);
                (c < 1.0).then(|| if c.is_finite() { c.max(0.0) } else { 1.0 })
            }
        }
    }

    /// The share of light that passes along shadow ray `r` (see `render::alpha::shadow_transmittance`).
    fn transmittance(&self, r: &RefRay, skip: Option<(usize, u32)>, filter: Option<Filter>, tests: &mut u64) -> f64 {
        if !self.occluded(r, skip, tests) {
            return 1.0;
        }
        if !self.partial_shadows {
            return 0.0;
        }
        let (mut ray, mut t) = (*r, 1.0);
        for _ in 0..MAX_SHADOW_LAYERS {
            let Some(f) = self.closest(&ray, skip, tests) else { return t };
            match self.pass(&ray, &f, false, filter) {
                None => return 0.0,
                Some(c) => t *= 1.0 - c,
            }
            if !(t > 0.0) {
                return 0.0;
            }
            ray.t_min = f.t;
        }
        0.0
    }

    /// Whether anything other than `skip` is hit in `(t_min, t_max)` (any hit), through the BVH (or by
    /// brute force without one).
    fn occluded(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> bool {
        match &self.bvh {
            Some(b) => traceable(r) && b.occluded(r, skip, tests),
            None => self.occluded_brute(r, skip, tests),
        }
    }

    /// [`Self::occluded`] by testing every triangle of every instance: the oracle of the BVH.
    fn occluded_brute(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> bool {
        if !traceable(r) {
            return false;
        }
        for (ii, inst) in self.instances.iter().enumerate() {
            for &t in &inst.triangles {
                if skip == Some((ii, t)) {
                    continue;
                }
                *tests += 1;
                let [a, b, c] = inst.mesh.triangle(t as usize).map(|i| inst.positions[i as usize] - r.o);
                if let Some((th, _)) = intersect_triangle_f64(r.d, a, b, c) {
                    if th > r.t_min && th < r.t_max {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// The reference's geometry alone, for settling rays on which two fast tracers disagree: every instance
/// and triangle [`render_reference`] would trace, in f64, placed by the World's `WorldTransform`s (run
/// [`propagate_transforms`] first) and not rebased on a camera.
pub struct ReferenceGeometry(RefScene);

impl ReferenceGeometry {
    /// Gathers the World's geometry and builds the reference's BVH over it.
    pub fn new(world: &World) -> Self {
        Self(gather(world, DVec3::ZERO, false))
    }

    /// `t` of the closest hit of `origin + t·direction` with `t` in `(t_min, t_max)` (in units of
    /// `direction`), through the reference's BVH (the same answer as a loop over every triangle);
    /// `None` for a miss.
    pub fn closest_t(&self, origin: DVec3, direction: DVec3, t_min: f64, t_max: f64) -> Option<f64> {
        self.0.closest(&RefRay { o: origin, d: direction, t_min, t_max }, None, &mut 0).map(|f| f.t)
    }
}

/// glTF texture lookup in f64 (the reference's own): the binding's sampler over the mip levels of a
/// lookup `uv_footprint` wide (in UV units per set, 0: full resolution), by the fast path's rules
/// ([`crate::shade::texture`]: the same level choice, the same pyramid, which is texture data);
/// `filter`, when given, reads level 0 with that filter instead.
pub fn sample_texture_f64(b: &TextureBinding, uvs: [DVec2; 2], uv_footprint: [f64; 2], filter: Option<Filter>) -> DVec4 {
    let tex = &*b.texture;
    if tex.level_count() == 0 {
        return DVec4::ONE;
    }
    let set = (b.uv_set as usize).min(1);
    let [r0, r1] = b.uv_transform.map(|r| r.map(|x| x as f64));
    let uv = uvs[set];
    let uv = DVec2::new(r0[0] * uv.x + r0[1] * uv.y + r0[2], r1[0] * uv.x + r1[1] * uv.y + r1[2]);
    if !uv.is_finite() {
        return DVec4::ONE;
    }
    let (filter, a, c, weight) = match filter {
        Some(f) => (f, 0, 0, 0.0),
        None => {
            let det = (r0[0] * r1[1] - r0[1] * r1[0]).abs();
            let texels = uv_footprint[set] * det.sqrt() * (tex.width as f64 * tex.height as f64).sqrt();
            select_levels(texels.log2(), tex.level_count(), b)
        }
    };
    let level = |k: usize| {
        let (w, h, texels) = tex.level(k);
        let texel = |x: i64, y: i64| {
            let (x, y) = (wrap_index(x, w, b.wrap_s) as usize, wrap_index(y, h, b.wrap_t) as usize);
            texels[y * w as usize + x].as_dvec4()
        };
        let (x, y) = (uv.x * w as f64, uv.y * h as f64);
        match filter {
            Filter::Nearest => texel(x.floor() as i64, y.floor() as i64),
            Filter::Bilinear => {
                let (fx, fy) = (x - 0.5, y - 0.5);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (tx, ty) = (fx - x0, fy - y0);
                let (x0, y0) = (x0 as i64, y0 as i64);
                // Saturating, as the fast path's lookup: a UV of 1e30 turns into i64::MAX.
                let (x1, y1) = (x0.saturating_add(1), y0.saturating_add(1));
                let top = texel(x0, y0).lerp(texel(x1, y0), tx);
                let bottom = texel(x0, y1).lerp(texel(x1, y1), tx);
                top.lerp(bottom, ty)
            }
        }
    };
    let va = level(a);
    if weight > 0.0 {
        va.lerp(level(c), weight)
    } else {
        va
    }
}

impl RefLight {
    /// Where a point or spot light is; `None` for a directional light.
    fn position(&self) -> Option<DVec3> {
        match *self {
            RefLight::Point { position, .. } | RefLight::Spot { position, .. } => Some(position),
            RefLight::Directional { .. } => None,
        }
    }

    /// Unit direction to the light, distance, and `l` at `p` (see `crate::scene::lights`).
    fn incident(&self, p: DVec3, falloff: Falloff) -> Option<(DVec3, f64, DVec3)> {
        let window = |d: f64, range: Option<f64>| -> f64 {
            match (falloff, range) {
                (_, Some(r)) if d >= r => 0.0,
                (Falloff::InverseSquare, Some(r)) => {
                    let x = d / r;
                    let w = (1.0 - x * x * x * x).clamp(0.0, 1.0);
                    w * w / (d * d)
                }
                (Falloff::InverseSquare, None) => 1.0 / (d * d),
                (Falloff::None, _) => 1.0,
            }
        };
        match *self {
            RefLight::Directional { to_light, illuminance } => Some((to_light, f64::INFINITY, illuminance)),
            RefLight::Point { position, intensity, range } => {
                let v = position - p;
                let d = v.length();
                if !(d > 0.0) || !d.is_finite() {
                    return None;
                }
                let f = window(d, range);
                (f > 0.0).then(|| (v / d, d, intensity * f))
            }
            RefLight::Spot { position, intensity, range, direction, scale, offset } => {
                let v = position - p;
                let d = v.length();
                if !(d > 0.0) || !d.is_finite() {
                    return None;
                }
                let l = v / d;
                let cone = ((-l).dot(direction) * scale + offset).clamp(0.0, 1.0);
                let f = window(d, range) * cone * cone;
                (f > 0.0).then(|| (l, d, intensity * f))
            }
        }
    }
}

/// The shadow-terminator lift of the point with barycentrics `b` on a mesh triangle with vertices
/// `idx`, in f64 in the mesh's local space (Hanika, "Hacking the Shadow Terminator", Ray Tracing Gems
/// II (2021), ch. 4): `−Σ bᵢ·min(0, (p − vᵢ)·nᵢ)·nᵢ` with the unit vertex normals `nᵢ` turned to the
/// side of the render-space geometric normal `ng`, the formula `shade::surface::terminator_offset`
/// evaluates in f32 (which also drops terms below its rounding).
fn terminator_lift_f64(mesh: &MeshData, idx: [usize; 3], normals: [Vec3; 3], b: [f64; 3], normal_matrix: DMat3, ng: DVec3) -> DVec3 {
    let v = idx.map(|i| mesh.positions[i].as_dvec3());
    let p = b[0] * v[0] + b[1] * v[1] + b[2] * v[2];
    let mut front = (v[1] - v[0]).cross(v[2] - v[0]);
    if (normal_matrix * front).dot(ng) < 0.0 {
        front = -front;
    }
    let mut lift = DVec3::ZERO;
    for i in 0..3 {
        let n = normals[i].as_dvec3().normalize_or_zero();
        let n = if n.dot(front) < 0.0 { -n } else { n };
        lift -= b[i].max(0.0) * (p - v[i]).dot(n).min(0.0) * n;
    }
    lift
}

/// How camera hits read textures: `filter` overrides every binding's sampler (full resolution), the
/// cone gives footprints (as `ShadeOptions::texture_filter` and `cone` do for the fast path).
#[derive(Clone, Copy)]
struct Lookups {
    filter: Option<Filter>,
    cone: Option<RayCone>,
}

struct PixelResult {
    radiance: DVec3,
    shadow: u8,
}

fn shade(scene: &RefScene, r: &RefRay, f: &Found, settings: &RenderSettings, look: Lookups, tests: &mut u64) -> PixelResult {
    let filter = look.filter;
    let inst = &scene.instances[f.instance];
    let mesh = &*inst.mesh;
    let [i0, i1, i2] = mesh.triangle(f.triangle as usize).map(|i| i as usize);
    let [w0, w1, w2] = f.w;
    let p = w0 * inst.positions[i0] + w1 * inst.positions[i1] + w2 * inst.positions[i2];
    let to_eye = (-r.d).normalize();
    let mut ng = (inst.positions[i1] - inst.positions[i0]).cross(inst.positions[i2] - inst.positions[i0]).normalize();
    if ng.dot(to_eye) < 0.0 {
        ng = -ng;
    }
    let mut ns = ng;
    let mut turned = false;
    // Where shadow rays start: `p`, or with the shadow-terminator fix `p` lifted in local space.
    let mut p_shadow = p;
    if let Some(normals) = mesh.corner_normals(f.triangle as usize) {
        let n = w0 * normals[0].as_dvec3() + w1 * normals[1].as_dvec3() + w2 * normals[2].as_dvec3();
        let n = (inst.normal_matrix * n).normalize_or_zero();
        if n != DVec3::ZERO {
            turned = n.dot(ng) < 0.0;
            ns = if turned { -n } else { n };
        }
        if settings.shadow_terminator {
            p_shadow = p + inst.linear * terminator_lift_f64(mesh, [i0, i1, i2], normals, f.w, inst.normal_matrix, ng);
        }
    }
    let interp2 = |a: &Vec<Vec2>| {
        if a.is_empty() {
            DVec2::ZERO
        } else {
            w0 * a[i0].as_dvec2() + w1 * a[i1].as_dvec2() + w2 * a[i2].as_dvec2()
        }
    };
    let uvs = [interp2(&mesh.uv0), interp2(&mesh.uv1)];
    let m = &inst.material;
    // The texture footprint (`crate::shade::footprint`, in f64): the cone's width where the ray
    // meets the surface, over cos θ, scaled by each UV set's area ratio.
    let mut fp = [0.0f64; 2];
    if let (Some(cone), true) = (look.cone, m.has_textures()) {
        let width = (cone.width as f64 + cone.spread as f64 * f.t) / ng.dot(r.d).abs();
        let [a, b, c] = [i0, i1, i2].map(|i| inst.positions[i]);
        let world_area = (b - a).cross(c - a).length();
        for (k, set) in [&mesh.uv0, &mesh.uv1].into_iter().enumerate() {
            if !set.is_empty() && world_area > 0.0 {
                let [ta, tb, tc] = [i0, i1, i2].map(|i| set[i].as_dvec2());
                let uv_area = (tb - ta).perp_dot(tc - ta).abs();
                let w = width * (uv_area / world_area).sqrt();
                fp[k] = if w.is_finite() { w } else { f64::MAX };
            }
        }
    }
    // The normal map (`shade::material::shading_normal`, in f64).
    if let (Some(map), false) = (&m.normal_texture, mesh.tangents.is_empty()) {
        let tv = w0 * mesh.tangents[i0].as_dvec4() + w1 * mesh.tangents[i1].as_dvec4() + w2 * mesh.tangents[i2].as_dvec4();
        let sign = if mesh.tangents[i0].w < 0.0 { -1.0 } else { 1.0 };
        let mut tangent = inst.linear * tv.truncate();
        let mut sign = sign;
        if turned {
            tangent = -tangent;
            sign = -sign;
        }
        let tangent = (tangent - ns * ns.dot(tangent)).normalize_or_zero();
        if tangent != DVec3::ZERO {
            let b = sign * ns.cross(tangent);
            let texel = sample_texture_f64(&map.binding, uvs, fp, filter).truncate() * 2.0 - DVec3::ONE;
            let scale = map.scale as f64;
            let mapped = (tangent * (texel.x * scale) + b * (texel.y * scale) + ns * texel.z).normalize_or_zero();
            if mapped.dot(ng) > 0.0 && mapped.is_finite() {
                ns = mapped;
            }
        }
    }
    let mut t = DVec3::ONE;
    if let Some(b) = &m.base_color_texture {
        t *= sample_texture_f64(b, uvs, fp, filter).truncate();
    }
    if m.use_vertex_colors && !mesh.colors.is_empty() {
        t *= (w0 * mesh.colors[i0].as_dvec4() + w1 * mesh.colors[i1].as_dvec4() + w2 * mesh.colors[i2].as_dvec4()).truncate();
    }
    let mut emitted = m.emissive.as_dvec3();
    if let Some(b) = &m.emissive_texture {
        if emitted != DVec3::ZERO {
            emitted *= sample_texture_f64(b, uvs, fp, filter).truncate();
        }
    }
    if m.unlit {
        return PixelResult { radiance: m.diffuse.as_dvec3() * t + emitted, shadow: 0 };
    }
    // The metallic-roughness mapping is the material model's definition, not a numerical kernel:
    // the reference evaluates the same function (its texture lookups are its own, in f64).
    let (diffuse, specular, shininess, mut ambient) = match &m.metallic_roughness {
        None => (m.diffuse.as_dvec3() * t, m.specular.as_dvec3() + m.specular_tinted.as_dvec3() * t, m.shininess as f64, m.ambient.as_dvec3() * t),
        Some(mr) => {
            let (mut metallic, mut roughness) = (mr.metallic as f64, mr.roughness as f64);
            if let Some(b) = &mr.texture {
                let texel = sample_texture_f64(b, uvs, fp, filter);
                roughness *= texel.y;
                metallic *= texel.z;
            }
            let p = phong_terms((mr.base_color.as_dvec3() * t).as_vec3(), metallic as f32, roughness as f32, mr.dielectric_f0);
            (p.diffuse.as_dvec3(), p.specular.as_dvec3(), p.shininess as f64, p.ambient.as_dvec3())
        }
    };
    if let Some(o) = &m.occlusion_texture {
        let occ = sample_texture_f64(&o.binding, uvs, fp, filter).x;
        ambient *= 1.0 + o.strength as f64 * (occ - 1.0);
    }
    let mut radiance = scene.ambient * ambient + emitted;
    let mut shadow = 0u8;
    if !m.reflects_direct_light() {
        return PixelResult { radiance, shadow };
    }
    let t_min = 1e-9 * p.abs().max_element().max(1.0);
    // A lifted origin is off its triangle, which may then block the ray like any other.
    let skip = (p_shadow == p).then_some((f.instance, f.triangle));
    for light in &scene.lights {
        let Some((l, dist, li)) = light.incident(p, settings.falloff) else { continue };
        let n_dot_l = ns.dot(l);
        if !(n_dot_l > 0.0) {
            continue;
        }
        let mut term = diffuse * n_dot_l;
        if m.has_specular() {
            let h = (l + to_eye).normalize_or_zero();
            term += specular * ns.dot(h).max(0.0).powf(shininess);
        }
        let c = li * term;
        if !(c.max_element() > 0.0) || !c.is_finite() {
            continue;
        }
        // From a lifted point the ray aims at the light from there, as the fast path's does.
        let (d, dist) = match light.position() {
            Some(at) if p_shadow != p => ((at - p_shadow).normalize(), (at - p_shadow).length()),
            _ => (l, dist),
        };
        let t_max = if dist.is_finite() { dist * (1.0 - SHADOW_RAY_SHORTENING as f64) } else { f64::INFINITY };
        let sr = RefRay { o: p_shadow, d, t_min, t_max };
        let passed = scene.transmittance(&sr, skip, filter, tests);
        if passed > 0.0 {
            shadow |= 1;
            radiance += c * passed;
        } else {
            shadow |= 2;
        }
    }
    PixelResult { radiance, shadow }
}

/// The radiance along camera ray `r` whose closest hit is `found`, through the surfaces that let it
/// through (`render::alpha`: the same layer rules), and the shadow mask of its first surface (0 when
/// the ray passed through it).
fn trace_layers(scene: &RefScene, r: RefRay, found: Option<Found>, settings: &RenderSettings, look: Lookups, tests: &mut u64) -> (DVec3, u8) {
    let filter = look.filter;
    let background = settings.background.as_dvec3();
    let (mut ray, mut found, mut weight, mut radiance, mut mask) = (r, found, 1.0f64, DVec3::ZERO, 0u8);
    for layer in 0..MAX_CAMERA_LAYERS {
        let Some(f) = found else {
            radiance += weight * background;
            break;
        };
        let last = layer + 1 == MAX_CAMERA_LAYERS;
        let share = match scene.pass(&ray, &f, true, filter) {
            None => 1.0,
            Some(c) if c <= 0.0 && last => {
                radiance += weight * background;
                break;
            }
            Some(c) if c <= 0.0 => 0.0,
            Some(_) if last => 1.0,
            Some(c) => c,
        };
        if share > 0.0 {
            let pr = shade(scene, &ray, &f, settings, look, tests);
            radiance += weight * share * pr.radiance;
            if layer == 0 {
                mask = pr.shadow;
            }
        }
        weight *= 1.0 - share;
        if !(weight > 0.0) {
            break;
        }
        ray.t_min = f.t;
        found = scene.closest(&ray, None, tests);
    }
    (radiance, mask)
}

/// The primary ray of the view, in f64 (the same parametrisation as `View::ray`: unit direction,
/// `t_min = znear / cos`).
fn camera_ray(camera: &Camera, render_from_camera: DMat3, width: u32, height: u32, px: u32, py: u32, offset: Vec2) -> RefRay {
    let (w, h) = (width as f64, height as f64);
    let sx = 2.0 * (px as f64 + offset.x as f64) / w - 1.0;
    let sy = 1.0 - 2.0 * (py as f64 + offset.y as f64) / h;
    let far = camera.zfar.map_or(f64::INFINITY, |f| f as f64);
    match camera.projection {
        Projection::Perspective { yfov, .. } => {
            let tan = (0.5 * yfov as f64).tan();
            let dir = DVec3::new(sx * tan * w / h, sy * tan, -1.0);
            let len = dir.length();
            RefRay { o: DVec3::ZERO, d: render_from_camera * dir / len, t_min: camera.znear as f64 * len, t_max: far * len }
        }
        Projection::Orthographic { xmag, ymag } => RefRay {
            o: render_from_camera * DVec3::new(sx * xmag as f64, sy * ymag as f64, 0.0),
            d: render_from_camera * DVec3::NEG_Z,
            t_min: camera.znear as f64,
            t_max: far,
        },
    }
}

/// Renders `world` with the f64 reference (see the module doc). Uses `settings`' size, samples per
/// pixel (same sample positions as the fast path), camera, falloff and background; tracing options
/// (path, preset, shadow order, tiles) do not apply. `texture_filter` overrides every binding's filter
/// when set, as [`RenderSettings::texture_filter`] does for the fast path. `options.brute_force` traces
/// without the BVH (the same frame, far slower).
pub fn render_reference(world: &mut World, settings: &RenderSettings, options: &ReferenceOptions) -> Result<ReferenceFrame, ReferenceError> {
    let (width, height) = (settings.width, settings.height);
    if width == 0 || height == 0 {
        return Err(RenderError::EmptyImage.into());
    }
    if u64::from(width) * u64::from(height) > crate::render::schedule::MAX_PIXELS {
        return Err(RenderError::TooLarge.into());
    }
    update_transforms(world, &mut |_| {});
    let (camera, world_from_camera) = frame_camera(world, settings)?;
    let origin = world_from_camera.translation;
    let render_from_camera = camera_axes(world_from_camera.matrix3);
    let scene = gather(world, origin, options.brute_force);
    let spp = settings.spp.max(1);
    let look = Lookups { filter: settings.texture_filter, cone: Some(RayCone::of_camera(&camera, height, spp)) };
    // Per row: radiance, first hits, shadow masks, triangle tests.
    type Row = (Vec<DVec3>, Vec<ReferenceHit>, Vec<u8>, u64);
    let rows: Vec<Row> = (0..height)
        .into_par_iter()
        .map(|py| {
            let mut tests = 0u64;
            let mut pixels = Vec::with_capacity(width as usize);
            let mut hits = Vec::with_capacity(width as usize);
            let mut masks = Vec::with_capacity(width as usize);
            for px in 0..width {
                let mut sum = DVec3::ZERO;
                for s in 0..spp {
                    let r = camera_ray(&camera, render_from_camera, width, height, px, py, sample_offset(s, spp));
                    let valid = r.o.is_finite() && r.d.is_finite() && r.d != DVec3::ZERO && r.t_min <= r.t_max;
                    let found = if valid { scene.closest(&r, None, &mut tests) } else { None };
                    let (radiance, shadow) = trace_layers(&scene, r, found, settings, look, &mut tests);
                    sum += radiance;
                    if s == 0 {
                        hits.push(match found {
                            None => ReferenceHit { entity: None, triangle: u32::MAX, t: f64::INFINITY },
                            Some(f) => ReferenceHit { entity: Some(scene.instances[f.instance].entity), triangle: f.triangle, t: f.t },
                        });
                        masks.push(shadow);
                    }
                }
                let v = sum / spp as f64;
                pixels.push(if v.is_finite() { v } else { DVec3::ZERO });
            }
            (pixels, hits, masks, tests)
        })
        .collect();
    let mut film = ReferenceFilm { width, height, pixels: Vec::with_capacity((width * height) as usize) };
    let mut first_hits = Vec::with_capacity(film.pixels.capacity());
    let mut shadow_mask = Vec::with_capacity(film.pixels.capacity());
    let mut triangle_tests = 0;
    for (p, h, m, t) in rows {
        film.pixels.extend(p);
        first_hits.extend(h);
        shadow_mask.extend(m);
        triangle_tests += t;
    }
    Ok(ReferenceFrame { film, first_hits, shadow_mask, triangle_tests })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_test_hits_inside_with_barycentrics_and_misses_outside() {
        let o = DVec3::new(0.25, 0.25, 1.0);
        let (a, b, c) = (DVec3::ZERO - o, DVec3::X - o, DVec3::Y - o);
        let (t, w) = intersect_triangle_f64(DVec3::NEG_Z, a, b, c).unwrap();
        assert_eq!(t, 1.0);
        assert_eq!(w, [0.5, 0.25, 0.25]);
        let o = DVec3::new(0.75, 0.75, 1.0);
        assert!(intersect_triangle_f64(DVec3::NEG_Z, DVec3::ZERO - o, DVec3::X - o, DVec3::Y - o).is_none());
    }

    #[test]
    fn shared_edge_is_never_missed() {
        let (a, b, c, d) = (DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y);
        for i in 1..1000 {
            let s = i as f64 / 1000.0;
            let dir = DVec3::new(0.1, -0.3, -1.0);
            let o = DVec3::new(s, s, 0.0) - 3.0 * dir; // aimed at (s, s, 0), on the diagonal up to rounding
            let h1 = intersect_triangle_f64(dir, a - o, b - o, c - o).is_some();
            let h2 = intersect_triangle_f64(dir, a - o, c - o, d - o).is_some();
            assert!(h1 || h2, "ray {i} leaked");
        }
    }

    #[test]
    fn lit_quad_matches_the_formula() {
        // A quad at y = 0 lit from straight above by a point light with no falloff: diffuse = r_d·l.
        let mut world = World::new();
        let quad = MeshData {
            positions: vec![DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 0.0, -1.0), DVec3::new(1.0, 0.0, 1.0), DVec3::new(-1.0, 0.0, 1.0)]
                .into_iter()
                .map(|p| p.as_vec3())
                .collect(),
            indices: vec![0, 2, 1, 0, 3, 2],
            ..Default::default()
        };
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(quad)), Material::phong(glam::Vec3::splat(0.5), glam::Vec3::ZERO, 1.0)));
        world.spawn((Transform::from_translation(glam::Vec3::new(0.0, 5.0, 0.0)), PointLight { color: glam::Vec3::ONE, intensity: 2.0, range: None }));
        let q = glam::Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
        world.spawn((Transform { translation: glam::Vec3::new(0.0, 3.0, 0.0), rotation: q, scale: glam::Vec3::ONE }, Camera::default()));
        let settings = RenderSettings { width: 9, height: 9, falloff: Falloff::None, ..Default::default() };
        let f = render_reference(&mut world, &settings, &ReferenceOptions::default()).unwrap();
        let centre = f.film.pixels[4 * 9 + 4];
        assert!((centre - DVec3::splat(1.0)).abs().max_element() < 1e-12, "{centre}");
        assert_eq!(f.shadow_mask[4 * 9 + 4], 1);
    }
}
