//! Morph targets (glTF 2.0 §3.7.2.2): `p = p_base + Σ w_i · Δp_i`, and likewise for normals (then
//! renormalised). Applied before skinning when a mesh has both.

use hecs::Entity;
use raylit_systems::glam::Vec3;

/// The morph targets of one primitive. Each attribute vector holds one delta list per target, each
/// either empty (the target does not move that attribute) or one delta per vertex.
#[derive(Clone, Debug, Default)]
pub struct MorphTargets {
    pub positions: Vec<Vec<Vec3>>,
    pub normals: Vec<Vec<Vec3>>,
    /// The node entity whose [`super::MorphWeights`] drive these targets.
    pub weights_from: Option<Entity>,
}

impl MorphTargets {
    pub fn count(&self) -> usize {
        self.positions.len()
    }
}

/// `out = base + Σ weights[i] · deltas[i]` (deltas that are empty are skipped; `out` is resized).
pub fn blend(base: &[Vec3], deltas: &[Vec<Vec3>], weights: &[f32], out: &mut Vec<Vec3>) {
    out.clear();
    out.extend_from_slice(base);
    for (delta, &w) in deltas.iter().zip(weights) {
        if w == 0.0 || delta.is_empty() {
            continue;
        }
        for (o, d) in out.iter_mut().zip(delta) {
            *o += w * *d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blending_adds_weighted_deltas() {
        let mut out = Vec::new();
        blend(
            &[Vec3::ZERO, Vec3::X],
            &[vec![Vec3::Y, Vec3::Y], vec![], vec![Vec3::Z, Vec3::Z]],
            &[0.5, 1.0, 2.0],
            &mut out,
        );
        assert_eq!(out, vec![Vec3::new(0.0, 0.5, 2.0), Vec3::new(1.0, 0.5, 2.0)]);
    }
}
