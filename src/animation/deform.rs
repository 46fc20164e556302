//! System: deform skinned and morphed meshes from their rest pose.
//!
//! Reads: [`Deformation`] (rest mesh, morph targets, skin binding), the driving node's
//! [`MorphWeights`], the joints' `WorldTransform`. Writes: the entity's `Mesh` (a new `Arc<MeshData>`
//! with the same triangles, so `build_bvh` refits the entity's BLAS). An entity whose inputs (weights
//! and joint matrices) are bit-identical to the previous frame's keeps its `Mesh` untouched.
//! Runs after `propagate_transforms`, before `build_bvh`.

use std::collections::HashMap;
use std::sync::Arc;

use hecs::{Entity, World};
use raylit_systems::glam::{Affine3A, DAffine3, Vec3};
use raylit_systems::{Mesh, MeshData};
use rayon::prelude::*;

use super::morph::{blend, MorphTargets};
use super::skin::SkinBinding;
use super::MorphWeights;

/// The rest pose of a deformable primitive. The entity also carries the `DeformingMesh` marker and,
/// when skinned, no `Parent` (the joints place the vertices in world space).
#[derive(Clone, Debug)]
pub struct Deformation {
    /// The mesh as imported (bind pose, no morph applied).
    pub base: Arc<MeshData>,
    pub morph: Option<Arc<MorphTargets>>,
    pub skin: Option<Arc<SkinBinding>>,
    /// The inputs the entity's current `Mesh` was computed from (morph weights, then joint matrices).
    last_inputs: Option<Vec<f64>>,
}

impl Deformation {
    pub fn new(base: Arc<MeshData>, morph: Option<MorphTargets>, skin: Option<SkinBinding>) -> Self {
        Self {
            base,
            morph: morph.map(Arc::new),
            skin: skin.map(Arc::new),
            last_inputs: None,
        }
    }
}

/// What [`deform_meshes`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DeformStats {
    /// Entities given a new deformed mesh.
    pub deformed: usize,
    /// Entities whose inputs had not changed (mesh kept).
    pub unchanged: usize,
    /// Vertices computed.
    pub vertices: usize,
}

struct Job {
    entity: Entity,
    base: Arc<MeshData>,
    morph: Option<(Arc<MorphTargets>, Vec<f32>)>,
    skin: Option<(Arc<SkinBinding>, Vec<Affine3A>)>,
    inputs: Vec<f64>,
}

pub fn deform_meshes(world: &mut World) -> DeformStats {
    let mut stats = DeformStats::default();
    let mut jobs = Vec::new();
    {
        let mut matrices_by_skin: HashMap<usize, Vec<DAffine3>> = HashMap::new();
        for (entity, d) in world.query::<(Entity, &Deformation)>().iter() {
            let mut inputs = Vec::new();
            let morph = d.morph.as_ref().map(|m| {
                let n = m.count();
                let mut weights = m
                    .weights_from
                    .and_then(|e| world.get::<&MorphWeights>(e).ok().map(|w| w.0.clone()))
                    .unwrap_or_default();
                weights.resize(n, 0.0);
                inputs.extend(weights.iter().map(|&w| w as f64));
                (m.clone(), weights)
            });
            let skin = d.skin.as_ref().map(|b| {
                let key = Arc::as_ptr(&b.skin) as usize;
                let matrices = matrices_by_skin
                    .entry(key)
                    .or_insert_with(|| b.skin.joint_matrices(world));
                for m in matrices.iter() {
                    inputs.extend_from_slice(&m.to_cols_array());
                }
                let f32s = matrices
                    .iter()
                    .map(|m| Affine3A::from_mat3_translation(m.matrix3.as_mat3(), m.translation.as_vec3()))
                    .collect();
                (b.clone(), f32s)
            });
            if d.last_inputs.as_ref().is_some_and(|last| bits_equal(last, &inputs)) {
                stats.unchanged += 1;
                continue;
            }
            jobs.push(Job {
                entity,
                base: d.base.clone(),
                morph,
                skin,
                inputs,
            });
        }
    }
    let results: Vec<(Entity, MeshData, Vec<f64>)> = jobs
        .into_par_iter()
        .map(|job| (job.entity, deform(&job), job.inputs))
        .collect();
    for (entity, mesh, inputs) in results {
        stats.deformed += 1;
        stats.vertices += mesh.positions.len();
        if let Ok(mut slot) = world.get::<&mut Mesh>(entity) {
            slot.0 = Arc::new(mesh);
        }
        if let Ok(mut d) = world.get::<&mut Deformation>(entity) {
            d.last_inputs = Some(inputs);
        }
    }
    stats
}

/// Bit equality (so that NaN inputs never compare equal to themselves by accident and `-0.0` differs
/// from `0.0`; either way the result is recomputed, never wrongly reused).
fn bits_equal(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The deformed copy of a job's rest mesh: morph first, then skin (glTF order).
fn deform(job: &Job) -> MeshData {
    let base = &*job.base;
    let mut positions = base.positions.clone();
    let mut normals = base.normals.clone();
    if let Some((targets, weights)) = &job.morph {
        blend(&base.positions, &targets.positions, weights, &mut positions);
        if !normals.is_empty() {
            blend(&base.normals, &targets.normals, weights, &mut normals);
            for (n, rest) in normals.iter_mut().zip(&base.normals) {
                *n = n.try_normalize().unwrap_or(*rest);
            }
        }
        for (p, rest) in positions.iter_mut().zip(&base.positions) {
            if !p.is_finite() {
                *p = *rest;
            }
        }
    }
    if let Some((binding, matrices)) = &job.skin {
        let (morphed_p, morphed_n) = (positions.clone(), normals.clone());
        skin_into(binding, matrices, &morphed_p, &morphed_n, &mut positions, &mut normals);
    }
    MeshData {
        name: base.name.clone(),
        positions,
        normals,
        // Deformed triangles have new face normals: without vertex normals they are shaded flat from
        // the geometry (skinned and morphed primitives are imported with vertex normals).
        face_normals: Vec::new(),
        uv0: base.uv0.clone(),
        uv1: base.uv1.clone(),
        colors: base.colors.clone(),
        // Tangents are not skinned: the normal map re-orthogonalises them against the deformed
        // normal, which holds while a joint turns the surface by well under 90°.
        tangents: base.tangents.clone(),
        indices: base.indices.clone(),
    }
}

fn skin_into(
    binding: &SkinBinding,
    matrices: &[Affine3A],
    positions: &[Vec3],
    normals: &[Vec3],
    out_p: &mut [Vec3],
    out_n: &mut [Vec3],
) {
    super::skin::skin_vertices(binding, matrices, positions, normals, out_p, out_n);
}
