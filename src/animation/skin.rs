//! Linear blend skinning (glTF 2.0 §3.7.3 "Skins").
//!
//! Each joint's matrix is `world_from_bind = world_from_joint · joint_from_bind`, where
//! `joint_from_bind` is the skin's inverse bind matrix (identity when the skin has none). A vertex
//! with influences `(j_i, w_i)` (up to four per `JOINTS_n`/`WEIGHTS_n` set, weights normalised to sum
//! to one) lands at `Σ w_i · world_from_bind[j_i] · p`: the joints alone place it, the skinned mesh
//! node's own transform is ignored. Normals are transformed by the cofactor matrix of the blended
//! matrix (the inverse transpose up to a positive scale for a positive determinant) and renormalised.

use std::sync::Arc;

use hecs::{Entity, World};
use raylit_systems::glam::{Affine3A, DAffine3, Mat3A, Vec3, Vec3A};
use raylit_systems::WorldTransform;

/// A glTF skin: its joints' entities and inverse bind matrices.
#[derive(Clone, Debug)]
pub struct Skin {
    /// glTF skin index.
    pub index: usize,
    pub joints: Vec<Entity>,
    /// `joint_from_bind` per joint (the inverse bind matrix; identity when absent).
    pub joint_from_bind: Vec<DAffine3>,
}

impl Skin {
    /// `world_from_bind` per joint, from the joints' current `WorldTransform` (identity where a joint
    /// has none), composed in f64.
    pub fn joint_matrices(&self, world: &World) -> Vec<DAffine3> {
        self.joints
            .iter()
            .zip(&self.joint_from_bind)
            .map(|(&joint, joint_from_bind)| {
                let world_from_joint = world
                    .get::<&WorldTransform>(joint)
                    .map(|w| w.0)
                    .unwrap_or(DAffine3::IDENTITY);
                world_from_joint * *joint_from_bind
            })
            .collect()
    }
}

/// A primitive's per-vertex joint influences for one skin.
#[derive(Clone, Debug)]
pub struct SkinBinding {
    pub skin: Arc<Skin>,
    /// Influences per vertex: 4 per `JOINTS_n`/`WEIGHTS_n` set (4 or 8).
    pub influences: usize,
    /// `influences` joint indices per vertex (indices into `skin.joints`, checked at load).
    pub joints: Vec<u16>,
    /// `influences` weights per vertex, normalised to sum to one (see [`normalise_weights`]).
    pub weights: Vec<f32>,
}

/// Normalises each vertex's `influences` weights to sum to one. Negative or non-finite weights count
/// as zero; a vertex whose weights sum to zero follows its first joint alone. Returns how many
/// vertices needed that fallback.
pub fn normalise_weights(weights: &mut [f32], influences: usize) -> usize {
    let mut fallbacks = 0;
    for w in weights.chunks_exact_mut(influences) {
        for x in w.iter_mut() {
            if !(x.is_finite() && *x > 0.0) {
                *x = 0.0;
            }
        }
        let sum: f32 = w.iter().sum();
        if sum > 0.0 {
            w.iter_mut().for_each(|x| *x /= sum);
        } else {
            w.fill(0.0);
            w[0] = 1.0;
            fallbacks += 1;
        }
    }
    fallbacks
}

/// Skins `positions` (and `normals`, when not empty) with `world_from_bind` per joint into the
/// output slices (same lengths). A vertex whose result is not finite keeps its input position.
pub fn skin_vertices(
    binding: &SkinBinding,
    world_from_bind: &[Affine3A],
    positions: &[Vec3],
    normals: &[Vec3],
    out_positions: &mut [Vec3],
    out_normals: &mut [Vec3],
) {
    let k = binding.influences;
    for v in 0..positions.len() {
        let joints = &binding.joints[v * k..(v + 1) * k];
        let weights = &binding.weights[v * k..(v + 1) * k];
        let mut m = Mat3A::ZERO;
        let mut t = Vec3A::ZERO;
        for (&j, &w) in joints.iter().zip(weights) {
            if w == 0.0 {
                continue;
            }
            let a = &world_from_bind[j as usize];
            m += a.matrix3 * w;
            t += a.translation * w;
        }
        let p = m * Vec3A::from(positions[v]) + t;
        out_positions[v] = if p.is_finite() { p.into() } else { positions[v] };
        if !normals.is_empty() {
            // Cofactor matrix: columns y×z, z×x, x×y of m.
            let cof = Mat3A::from_cols(
                m.y_axis.cross(m.z_axis),
                m.z_axis.cross(m.x_axis),
                m.x_axis.cross(m.y_axis),
            );
            let n = (cof * Vec3A::from(normals[v]))
                .try_normalize()
                .unwrap_or(Vec3A::from(normals[v]));
            out_normals[v] = n.into();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_normalised_and_empty_ones_follow_the_first_joint() {
        let mut w = vec![2.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(normalise_weights(&mut w, 4), 1);
        assert_eq!(&w[..4], &[0.5, 0.5, 0.0, 0.0]);
        assert_eq!(&w[4..], &[1.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn a_vertex_between_two_joints_blends_their_matrices() {
        let skin = Arc::new(Skin {
            index: 0,
            joints: vec![],
            joint_from_bind: vec![],
        });
        let binding = SkinBinding {
            skin,
            influences: 4,
            joints: vec![0, 1, 0, 0],
            weights: vec![0.5, 0.5, 0.0, 0.0],
        };
        let mats = [Affine3A::IDENTITY, Affine3A::from_translation(Vec3::new(2.0, 0.0, 0.0))];
        let (mut p, mut n) = ([Vec3::ZERO], [Vec3::ZERO]);
        skin_vertices(&binding, &mats, &[Vec3::Y], &[Vec3::Z], &mut p, &mut n);
        assert_eq!(p[0], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(n[0], Vec3::Z);
    }
}
