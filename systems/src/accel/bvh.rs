//! The two-level BVH raylit traces: one bottom-level BVH ([`Blas`]) per distinct mesh, in the mesh's
//! local space, and a top-level BVH over the frame's [`Instance`]s in render space.
//!
//! Trees are built by obvhs (PLOC, `build_bvh`) and then flattened into raylit's own layout: binary
//! nodes whose children sit at `first` and `first + 1`, and leaves whose primitives are stored
//! contiguously in BVH order (so traversal indexes them directly, with no indirection). Traversal is
//! raylit's own (obvhs's is neither watertight nor packet-capable, see `NOTES-obvhs.md`) and uses the
//! robust tests of [`crate::accel::intersect`].

use std::sync::Arc;

use glam::{Affine3A, Mat3A, Vec3};
use obvhs::bvh2::Bvh2;

use crate::stats::TraversalCounts;
use crate::scene::components::{Material, MeshData};
use crate::accel::intersect::{intersect_box, BoxRay, TraversalRay};
use crate::accel::ray::{gamma, Hit, Ray};
use crate::accel::wide_bvh::{stack_ptr, WideBvh};

/// A binary BVH node: a box, and either two children (`count == 0`, children at `first`, `first + 1`)
/// or a leaf of `count` primitives starting at `first`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct BvhNode {
    pub lo: Vec3,
    pub count: u32,
    pub hi: Vec3,
    pub first: u32,
}

impl BvhNode {
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.count > 0
    }
}

/// Flattens an obvhs tree: returns the nodes (same indices as obvhs's) and, for each primitive slot in
/// BVH order, the original primitive index.
pub fn flatten_bvh2(bvh: &Bvh2) -> (Vec<BvhNode>, Vec<u32>, usize) {
    let mut nodes = Vec::with_capacity(bvh.nodes.len());
    let mut order = Vec::with_capacity(bvh.primitive_indices.len());
    for n in &bvh.nodes {
        let (first, count) = if n.prim_count > 0 {
            let start = order.len() as u32;
            let range = n.first_index as usize..(n.first_index + n.prim_count) as usize;
            order.extend_from_slice(&bvh.primitive_indices[range]);
            (start, n.prim_count)
        } else {
            (n.first_index, 0)
        };
        nodes.push(BvhNode { lo: n.aabb.min.into(), count, hi: n.aabb.max.into(), first });
    }
    let depth = tree_depth(&nodes);
    (nodes, order, depth)
}

/// The nodes of the tree rooted at node 0 in pre-order (a parent before its children); reversed, every
/// child comes before its parent, which is the order bottom-up passes need. Empty for an empty tree.
pub fn preorder(nodes: &[BvhNode]) -> Vec<usize> {
    let mut order = Vec::with_capacity(nodes.len());
    let mut stack = if nodes.is_empty() { vec![] } else { vec![0usize] };
    while let Some(i) = stack.pop() {
        order.push(i);
        if !nodes[i].is_leaf() {
            stack.push(nodes[i].first as usize);
            stack.push(nodes[i].first as usize + 1);
        }
    }
    order
}

/// Depth of the tree rooted at node 0 (a single leaf has depth 1; an empty tree 0).
pub fn tree_depth(nodes: &[BvhNode]) -> usize {
    if nodes.is_empty() {
        return 0;
    }
    let mut max = 0;
    let mut stack = vec![(0usize, 1usize)];
    while let Some((i, d)) = stack.pop() {
        max = max.max(d);
        let n = nodes[i];
        if !n.is_leaf() {
            stack.push((n.first as usize, d + 1));
            stack.push((n.first as usize + 1, d + 1));
        }
    }
    max
}

/// Relative padding of the culling distance: once a hit at `t` is known, boxes are culled only beyond
/// `t·(1 + CULL_PAD)`. The slab entry of a box and the `t` of a triangle lying in its face are rounded
/// differently (by a few ulps); without this margin a box could be culled or not depending on the order
/// in which a tracer met equal-`t` hits, and the single-ray and packet tracers (which visit nodes in
/// different orders) could disagree on ties. With it, every tracer finds the minimum of
/// (`t`, instance, triangle) over all hits, whatever its order.
pub const CULL_PAD: f32 = 4.0 * gamma(3);

/// The box-culling distance once the best hit so far is at `t` (see [`CULL_PAD`]).
#[inline(always)]
pub fn cull_distance(t: f32) -> f32 {
    t + t.abs() * CULL_PAD
}

/// Bottom-level BVH of one mesh, in the mesh's local space less [`Blas::origin`]: the binary tree
/// obvhs built (kept for refitting and for [`crate::accel::build_bvh::sah_cost`]) and the N-wide tree
/// collapsed from it, which is the one every tracer walks ([`crate::accel::wide_bvh`]).
#[derive(Debug, Default)]
pub struct Blas {
    /// The mesh-space point that is the tree's origin: the tree holds `position − origin` for every
    /// vertex, and [`Instance::render_from_local`] maps those recentred coordinates (see
    /// [`crate::accel::build_bvh::blas_origin`] for how it is chosen and why).
    pub origin: Vec3,
    pub nodes: Vec<BvhNode>,
    /// Original triangle index of each primitive slot of the binary tree's leaves (a triangle the
    /// builder pre-split is listed once per leaf that holds a piece of it). The vertices themselves
    /// are kept only in the wide tree's blocks; a refit re-reads them from the mesh.
    pub triangle_ids: Vec<u32>,
    pub wide: WideBvh,
    /// How many different triangles the tree holds.
    pub distinct_triangles: usize,
}

impl Blas {
    /// A BLAS from a flattened binary tree (see [`flatten_bvh2`]) and the vertices of each primitive
    /// slot (`triangles[i]` is triangle `triangle_ids[i]`); collapses the wide tree.
    pub fn new(nodes: Vec<BvhNode>, vertices: &dyn Fn(u32) -> [Vec3; 3], triangle_ids: Vec<u32>) -> Blas {
        let wide = WideBvh::from_binary(&nodes, vertices, &triangle_ids);
        let mut seen = vec![false; triangle_ids.iter().max().map_or(0, |&m| m as usize + 1)];
        let distinct_triangles = triangle_ids.iter().filter(|&&id| !std::mem::replace(&mut seen[id as usize], true)).count();
        Blas { origin: Vec3::ZERO, nodes, triangle_ids, wide, distinct_triangles }
    }

    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        self.nodes.first().map(|n| (n.lo, n.hi))
    }

    /// Closest hit along `ray` (local space) among this mesh's triangles, updating `best` when a
    /// hit wins under [`Hit::is_closer_than`]. Returns whether `best` changed.
    #[inline]
    pub fn intersect_closest(&self, ray: &TraversalRay, instance: u32, best: &mut Hit, counts: &mut TraversalCounts) -> bool {
        self.wide.intersect_closest_from(self.wide.root, ray, instance, best, counts)
    }

    /// Whether any triangle blocks `ray` for `t` in `(t_min, t_max)`; stops at the first one found.
    #[inline]
    pub fn occluded(&self, ray: &TraversalRay, counts: &mut TraversalCounts) -> bool {
        self.wide.occluded_from(self.wide.root, ray, counts)
    }
}

/// Query state that carries the traversal counters (for [`SceneBvh`]'s shared top-level walk).
trait HasCounts {
    fn counts(&mut self) -> &mut TraversalCounts;
}

impl HasCounts for &mut TraversalCounts {
    fn counts(&mut self) -> &mut TraversalCounts {
        self
    }
}

impl HasCounts for (&mut Hit, &mut TraversalCounts) {
    fn counts(&mut self) -> &mut TraversalCounts {
        self.1
    }
}

/// One mesh placed in the scene for this frame.
///
/// "Local" space is the mesh's own space recentred on its tree's [`Blas::origin`]: a vertex's local
/// position is [`Instance::local_position`], not `mesh.positions[i]`, so that local coordinates stay
/// small even when the mesh stores its vertices far from the origin.
#[derive(Clone, Debug)]
pub struct Instance {
    pub entity: hecs::Entity,
    pub mesh: Arc<MeshData>,
    pub blas: Arc<Blas>,
    /// Camera-relative: render space is world space translated so the camera sits at the origin. It
    /// includes the translation by [`Blas::origin`] (composed in f64, before the conversion to f32).
    pub render_from_local: Affine3A,
    pub local_from_render: Affine3A,
    /// Inverse transpose of `render_from_local`'s linear part: maps local normals to render space.
    pub render_from_local_normal: Mat3A,
    /// Index into [`SceneBvh::materials`].
    pub material: u32,
}

impl Instance {
    /// Vertex `i` of the mesh in local space: `mesh.positions[i] − blas.origin`, the same f32
    /// subtraction the tree was built from (exact: see [`crate::accel::build_bvh::blas_origin`]).
    #[inline]
    pub fn local_position(&self, i: u32) -> Vec3 {
        self.mesh.positions[i as usize] - self.blas.origin
    }
}

/// The frame's acceleration structure: instances, their materials and the top-level BVH over them.
#[derive(Debug, Default)]
pub struct SceneBvh {
    pub instances: Vec<Instance>,
    pub materials: Vec<Material>,
    /// Some material lets shadow rays through (`Material::lets_shadow_rays_through`), found when
    /// `materials` is set: every shadow stream asks, and asking the materials each time made a
    /// bake of many instances quadratic.
    pub partial_shadows: bool,
    /// The deepest stack an instance's tree needs (`WideBvh::stack_size`), found when `instances`
    /// is set. Packet walks start with stacks this deep (and grow them for a deeper tree); finding
    /// it at each walk's start cost a pass over every instance per shadow stream.
    pub blas_stack: usize,
    pub tlas: Vec<BvhNode>,
    /// Instance index of each top-level leaf slot, in BVH order.
    pub tlas_instances: Vec<u32>,
    pub tlas_depth: usize,
}

impl SceneBvh {
    /// The closest hit of `ray` (render space) in the scene.
    pub fn intersect(&self, ray: &Ray, counts: &mut TraversalCounts) -> Hit {
        let mut best = Hit::MISS;
        if self.tlas.is_empty() || !ray.is_traceable() {
            return best;
        }
        let top = BoxRay::new(ray);
        best.t = ray.t_max;
        self.intersect_from(0, ray, &top, &mut best, counts);
        if !best.is_hit() {
            best.t = f32::INFINITY;
        }
        best
    }

    /// The top-level part of [`SceneBvh::intersect`] for the subtree under TLAS node `root` (its box is
    /// tested here): updates `best` (whose `t` starts at `ray.t_max`). `top` is `BoxRay::new(ray)`.
    pub fn intersect_from(&self, root: usize, ray: &Ray, top: &BoxRay, best: &mut Hit, counts: &mut TraversalCounts) {
        self.walk_tlas(root, top, (best, counts), |(best, _)| cull_distance(best.t), |(best, counts), id| {
            let inst = &self.instances[id as usize];
            let local = self.local_ray(inst, ray, best.t);
            inst.blas.intersect_closest(&local, id, best, counts);
            false
        });
    }

    /// Whether anything blocks `ray` in `(t_min, t_max)`.
    pub fn occluded(&self, ray: &Ray, counts: &mut TraversalCounts) -> bool {
        if self.tlas.is_empty() || !ray.is_traceable() {
            return false;
        }
        let top = BoxRay::new(ray);
        self.occluded_from(0, ray, &top, counts)
    }

    /// The top-level part of [`SceneBvh::occluded`] for the subtree under TLAS node `root`.
    pub fn occluded_from(&self, root: usize, ray: &Ray, top: &BoxRay, counts: &mut TraversalCounts) -> bool {
        self.walk_tlas(root, top, counts, |_| top.t_max, |counts, id| {
            let inst = &self.instances[id as usize];
            inst.blas.occluded(&self.local_ray(inst, ray, ray.t_max), counts)
        })
    }

    /// The top-level walk both queries share: visits every instance whose TLAS leaf box `top` enters
    /// within `t_max(state)` (re-read at each node, so a closest-hit search narrows as it goes), calling
    /// `visit(state, instance)`; stops early and returns `true` when a visit returns `true`.
    #[inline(always)]
    fn walk_tlas<S: HasCounts>(
        &self,
        root: usize,
        top: &BoxRay,
        mut state: S,
        t_max: impl Fn(&S) -> f32,
        mut visit: impl FnMut(&mut S, u32) -> bool,
    ) -> bool {
        // An uninitialised stack (see `wide_bvh::stack_ptr`): zeroing a 512-byte array per ray was
        // ~50 of the ~1760 instructions a single spheres100k shadow ray executed (callgrind).
        let mut inline = std::mem::MaybeUninit::uninit();
        let mut heap = Vec::<u32>::new();
        let stack = stack_ptr(&mut inline, &mut heap, self.tlas_depth + 1);
        // SAFETY: the walk of a binary tree of depth `tlas_depth` holds at most `tlas_depth + 1`
        // entries, and each is written before it is read.
        unsafe {
            stack.write(root as u32);
            let mut sp = 1usize;
            while sp > 0 {
                sp -= 1;
                let node = &self.tlas[stack.add(sp).read() as usize];
                state.counts().nodes += 1;
                if intersect_box(node.lo, node.hi, top.origin, top.inv_direction, top.t_min, t_max(&state)).is_none() {
                    continue;
                }
                if node.is_leaf() {
                    for slot in node.first..node.first + node.count {
                        if visit(&mut state, self.tlas_instances[slot as usize]) {
                            return true;
                        }
                    }
                } else {
                    debug_assert!(sp + 2 <= self.tlas_depth + 1);
                    stack.add(sp).write(node.first + 1);
                    stack.add(sp + 1).write(node.first);
                    sp += 2;
                }
            }
        }
        false
    }

    /// `ray` in an instance's local space (same `t` parametrisation: the direction is not renormalised).
    #[inline]
    pub fn local_ray(&self, inst: &Instance, ray: &Ray, t_max: f32) -> TraversalRay {
        let o = inst.local_from_render.transform_point3(ray.origin);
        let d = inst.local_from_render.transform_vector3(ray.direction);
        TraversalRay::new(&Ray::new(o, d, ray.t_min, t_max))
    }

    pub fn triangle_count(&self) -> usize {
        self.instances.iter().map(|i| i.blas.distinct_triangles).sum()
    }
}
