//! Per-vertex baking: one sample point per vertex, lit like a texel sample.
//!
//! The point is the vertex itself, reconstructed by `surface_point` on the first triangle that uses it
//! (so position, rounding bound and offset rules are the renderer's). Its shading normal is the mesh's
//! vertex normal when it has normals, else the area-weighted mean of the front normals of the triangles
//! around it. There is no supersampling and no leak test (a vertex has no footprint to move inside).

use glam::Vec3;
use raylit_systems::accel::bvh::Instance;
use raylit_systems::shade::surface::surface_point;

use super::ao::sample_seed;
use super::light_points::{Context, Point};
use super::scene::Target;
use super::*;

/// Vertices per job.
const CHUNK: usize = 1024;

pub(crate) struct VertexPlan {
    target: Target,
    /// Per vertex: (triangle, corner) of its first use, or `None` when no triangle uses it.
    first_use: Vec<Option<(u32, u8)>>,
    /// Area-weighted sum of the front normals of the triangles around each vertex (render space).
    normal_sum: Vec<Vec3>,
}

impl VertexPlan {
    pub fn new(target: Target, inst: &Instance) -> Self {
        let mesh = &inst.mesh;
        let mut first_use = vec![None; mesh.positions.len()];
        let mut normal_sum = vec![Vec3::ZERO; mesh.positions.len()];
        for t in 0..mesh.triangle_count() {
            let idx = mesh.triangle(t);
            let [a, b, c] = idx.map(|i| mesh.positions[i as usize]);
            // |cross| is twice the area: the sum is area-weighted.
            let n = inst.render_from_local_normal * (b - a).cross(c - a);
            for (corner, &i) in idx.iter().enumerate() {
                first_use[i as usize].get_or_insert((t as u32, corner as u8));
                normal_sum[i as usize] += n;
            }
        }
        Self { target, first_use, normal_sum }
    }

    pub fn jobs(&self, plan: usize) -> Vec<Job> {
        let n = self.first_use.len();
        (0..n.div_ceil(CHUNK))
            .map(|index| Job { plan, index, samples: (CHUNK.min(n - index * CHUNK)) as u64 })
            .collect()
    }

    pub fn run(&self, job: &Job, ctx: &Context) -> JobResult {
        let inst = &ctx.scene.instances[self.target.instance];
        let range = job.index * CHUNK..((job.index + 1) * CHUNK).min(self.first_use.len());
        let entity_bits = self.target.entity.to_bits().get();
        let mut stats = BakeStats::default();
        let mut points = Vec::with_capacity(range.len());
        let mut owner = Vec::with_capacity(range.len());
        for v in range.clone() {
            let Some((t, corner)) = self.first_use[v] else { continue };
            let (u, w) = match corner {
                0 => (0.0, 0.0),
                1 => (1.0, 0.0),
                _ => (0.0, 1.0),
            };
            let around = self.normal_sum[v].normalize_or_zero();
            let toward = if around == Vec3::ZERO { super::lightmap::front_normal(inst, t) } else { around };
            let mut s = surface_point(inst, t, u, w, toward);
            if inst.mesh.normals.is_empty() && around != Vec3::ZERO {
                s.ns = if around.dot(s.ng) < 0.0 { -around } else { around };
            }
            stats.samples += 1;
            points.push(Point { s, instance: self.target.instance as u32, seed: sample_seed(entity_bits, v as u64) });
            owner.push(v - range.start);
        }
        stats.texels = points.len() as u64;
        let mut lit = Vec::new();
        ctx.light(&points, &mut lit, None, None, &mut stats);
        let mut values = vec![Vec3::ZERO; range.len()];
        for (&i, v) in owner.iter().zip(&lit) {
            values[i] = *v;
        }
        JobResult { plan: job.plan, index: job.index, values, states: Vec::new(), indirect: Vec::new(), guides: Vec::new(), layers: Default::default(), stats }
    }

    pub fn finish(self, results: Vec<JobResult>) -> BakedEntity {
        let mut colors = vec![Vec3::ZERO; self.first_use.len()];
        let mut stats = BakeStats::default();
        for r in results {
            colors[r.index * CHUNK..r.index * CHUNK + r.values.len()].copy_from_slice(&r.values);
            stats += r.stats;
        }
        let t = self.target;
        BakedEntity {
            entity: t.entity,
            name: t.name,
            node_name: t.node_name,
            mesh_name: t.mesh_name,
            source: t.source,
            result: Baked::Vertex(colors),
            stats,
        }
    }
}
