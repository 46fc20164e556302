//! System: build or update the frame's two-level BVH.
//!
//! Reads: `Mesh`, `WorldTransform`, `Material` (optional; default material otherwise).
//! Writes: the [`BvhCache`] (outside the World): one [`Blas`] per distinct `Arc<MeshData>`, built once
//! and kept while any entity holds that mesh, and the top-level tree, rebuilt only when the set of
//! instances or one of their render-space transforms changed since the last frame.
//! Runs after `propagate_transforms`.

use std::collections::HashMap;
use std::sync::{Arc, Weak};
use std::time::{Duration, Instant};

use glam::{Affine3A, DAffine3, DVec3, Mat3A, Vec3A};
use hecs::World;
use obvhs::aabb::Aabb;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rayon::prelude::*;

use crate::bvh::{flatten_bvh2, Blas, Instance, SceneBvh};
use crate::components::{is_degenerate_triangle, Material, Mesh, MeshData, WorldTransform};

/// obvhs build presets (quality against build time). None of them changes what a ray hits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BuildPreset {
    Fastest,
    Fast,
    #[default]
    Medium,
    Slow,
}

impl BuildPreset {
    pub const ALL: [BuildPreset; 4] = [BuildPreset::Fastest, BuildPreset::Fast, BuildPreset::Medium, BuildPreset::Slow];

    pub fn params(self) -> BvhBuildParams {
        match self {
            BuildPreset::Fastest => BvhBuildParams::fastest_build(),
            BuildPreset::Fast => BvhBuildParams::fast_build(),
            BuildPreset::Medium => BvhBuildParams::medium_build(),
            BuildPreset::Slow => BvhBuildParams::slow_build(),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            BuildPreset::Fastest => "fastest",
            BuildPreset::Fast => "fast",
            BuildPreset::Medium => "medium",
            BuildPreset::Slow => "slow",
        }
    }
}

/// Builds the bottom-level BVH of one mesh. Degenerate triangles ([`is_degenerate_triangle`]: a
/// non-finite vertex or zero area) are left out of the tree: they can never be hit, and a NaN vertex
/// makes obvhs's builder panic. `mesh.triangle_count() - blas.triangles.len()` says how many went.
/// A mesh with no other triangle gives an empty `Blas` (its instance is then left out of the frame).
/// The mesh must pass [`MeshData::validate`] (`build_bvh` checks).
pub fn build_blas(mesh: &MeshData, preset: BuildPreset) -> Blas {
    let mut ids = Vec::with_capacity(mesh.triangle_count());
    let tris: Vec<Triangle> = (0..mesh.triangle_count())
        .filter_map(|t| {
            let p = mesh.triangle(t).map(|i| mesh.positions[i as usize]);
            if is_degenerate_triangle(p) {
                return None;
            }
            ids.push(t as u32);
            let [a, b, c] = p.map(Vec3A::from);
            Some(Triangle { v0: a, v1: b, v2: c })
        })
        .collect();
    if tris.is_empty() {
        return Blas::default();
    }
    let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(&tris, preset.params(), &mut Duration::default());
    let (nodes, order, depth) = flatten_bvh2(&bvh);
    let triangles = order.iter().map(|&i| {
        let t = &tris[i as usize];
        [t.v0.into(), t.v1.into(), t.v2.into()]
    });
    let triangle_ids = order.iter().map(|&i| ids[i as usize]).collect();
    Blas { nodes, triangles: triangles.collect(), triangle_ids, depth }
}

/// Counters a caller can check to see that unchanged work was skipped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BuildCounters {
    pub blas_builds: u64,
    pub tlas_builds: u64,
    pub frames: u64,
    /// Instances left out because their transform is singular or not finite.
    pub skipped_instances: u64,
    /// Instances left out this frame because their mesh fails [`MeshData::validate`] or has no
    /// triangle that can be hit.
    pub invalid_meshes: u64,
    /// Degenerate triangles left out of the bottom-level trees built so far (see [`build_blas`]).
    pub dropped_triangles: u64,
}

/// The BVH state kept between frames.
#[derive(Default)]
pub struct BvhCache {
    pub preset: BuildPreset,
    blas: HashMap<usize, (Weak<MeshData>, Arc<Blas>)>,
    /// What the current top-level tree was built from: (entity, mesh, render_from_local) per instance.
    key: Vec<(hecs::Entity, usize, [f32; 12])>,
    pub scene: SceneBvh,
    pub counters: BuildCounters,
    /// Time spent building in the last frame.
    pub last_build_time: Duration,
}

impl BvhCache {
    pub fn new(preset: BuildPreset) -> Self {
        Self { preset, ..Default::default() }
    }
}

/// `render_from_local` and its inverse and normal matrix, or `None` when singular / not finite.
fn instance_matrices(world_from_local: &DAffine3, world_origin: DVec3) -> Option<(Affine3A, Affine3A, Mat3A)> {
    let mut render_from_local = *world_from_local;
    render_from_local.translation -= world_origin;
    let det = render_from_local.matrix3.determinant();
    if !det.is_finite() || det == 0.0 || !render_from_local.translation.is_finite() {
        return None;
    }
    let local_from_render = render_from_local.inverse();
    let normal = render_from_local.matrix3.inverse().transpose();
    let f = |a: DAffine3| Affine3A::from_mat3_translation(a.matrix3.as_mat3(), a.translation.as_vec3());
    Some((f(render_from_local), f(local_from_render), Mat3A::from(normal.as_mat3())))
}

/// Builds or updates the scene BVH for a frame rendered relative to `world_origin` (the camera's
/// world position: render space = world − world_origin).
pub fn build_bvh(world: &World, world_origin: DVec3, cache: &mut BvhCache) {
    let start = Instant::now();
    cache.counters.frames += 1;
    let default_material = Material::default();
    let mut instances = Vec::new();
    let mut materials = Vec::new();
    let mut key = Vec::new();
    let mut skipped = 0;
    let mut invalid = 0;
    for (entity, mesh, world_from_local, material) in
        world.query::<(hecs::Entity, &Mesh, &WorldTransform, Option<&Material>)>().iter()
    {
        if mesh.0.triangle_count() == 0 {
            continue;
        }
        // Validated once, when its tree is first built (a cached tree means it passed).
        let cached = cache.blas.get(&(Arc::as_ptr(&mesh.0) as usize)).is_some_and(|(w, _)| w.strong_count() > 0);
        if !cached && mesh.0.validate().is_err() {
            invalid += 1;
            continue;
        }
        let Some((render_from_local, local_from_render, normal)) = instance_matrices(&world_from_local.0, world_origin)
        else {
            skipped += 1;
            continue;
        };
        let ptr = Arc::as_ptr(&mesh.0) as usize;
        key.push((entity, ptr, render_from_local.to_cols_array()));
        instances.push((entity, mesh.0.clone(), render_from_local, local_from_render, normal, materials.len() as u32));
        materials.push(material.unwrap_or(&default_material).clone());
    }
    cache.counters.skipped_instances = skipped;

    // Bottom level: build what is missing (in parallel), forget meshes nobody holds any more.
    cache.blas.retain(|_, (weak, _)| weak.strong_count() > 0);
    let mut missing: Vec<Arc<MeshData>> = Vec::new();
    for (_, mesh, ..) in &instances {
        let ptr = Arc::as_ptr(mesh) as usize;
        if !cache.blas.contains_key(&ptr) && !missing.iter().any(|m| Arc::ptr_eq(m, mesh)) {
            missing.push(mesh.clone());
        }
    }
    let preset = cache.preset;
    let built: Vec<(Arc<MeshData>, Blas)> = missing.into_par_iter().map(|m| {
        let b = build_blas(&m, preset);
        (m, b)
    }).collect();
    cache.counters.blas_builds += built.len() as u64;
    for (m, b) in &built {
        cache.counters.dropped_triangles += (m.triangle_count() - b.triangles.len()) as u64;
    }
    for (m, b) in built {
        cache.blas.insert(Arc::as_ptr(&m) as usize, (Arc::downgrade(&m), Arc::new(b)));
    }

    // Instances whose mesh has nothing that can be hit are left out (their material slot stays).
    let before = instances.len();
    instances.retain(|(_, mesh, ..)| !cache.blas[&(Arc::as_ptr(mesh) as usize)].1.nodes.is_empty());
    invalid += (before - instances.len()) as u64;
    key.retain(|(_, ptr, _)| !cache.blas[ptr].1.nodes.is_empty());
    cache.counters.invalid_meshes = invalid;
    cache.scene.materials = materials;
    if key == cache.key && !cache.scene.tlas.is_empty() {
        cache.last_build_time = start.elapsed();
        return;
    }
    // Top level: rebuilt from the instances' render-space boxes.
    let instances: Vec<Instance> = instances
        .into_iter()
        .map(|(entity, mesh, render_from_local, local_from_render, normal, material)| {
            let blas = cache.blas[&(Arc::as_ptr(&mesh) as usize)].1.clone();
            Instance {
                entity,
                mesh,
                blas,
                render_from_local,
                local_from_render,
                render_from_local_normal: normal,
                material,
            }
        })
        .collect();
    let boxes: Vec<Aabb> = instances.iter().map(instance_bounds).collect();
    let (tlas, order, depth) = if boxes.is_empty() {
        (Vec::new(), Vec::new(), 0)
    } else {
        let bvh = obvhs::bvh2::builder::build_bvh2(&boxes, BvhBuildParams::medium_build(), &mut Duration::default());
        flatten_bvh2(&bvh)
    };
    cache.scene.instances = instances;
    cache.scene.tlas = tlas;
    cache.scene.tlas_instances = order;
    cache.scene.tlas_depth = depth;
    cache.key = key;
    cache.counters.tlas_builds += 1;
    cache.last_build_time = start.elapsed();
}

/// Render-space bounds of an instance: the eight corners of its local box, transformed.
fn instance_bounds(inst: &Instance) -> Aabb {
    let (lo, hi) = inst.blas.bounds().expect("instances have triangles");
    let mut b = Aabb::empty();
    for i in 0..8 {
        let c = glam::Vec3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        );
        b.extend(Vec3A::from(inst.render_from_local.transform_point3(c)));
    }
    // Pad by the rounding of the transform so no hit near the box surface is culled.
    let pad = (b.max - b.min).max_element().max(b.max.abs().max_element()) * crate::ray::gamma(4);
    Aabb::new(b.min - Vec3A::splat(pad), b.max + Vec3A::splat(pad))
}
