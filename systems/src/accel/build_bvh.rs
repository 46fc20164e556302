//! System: build or update the frame's two-level BVH.
//!
//! Reads: `Mesh`, `WorldTransform`, `Material` (optional; default material otherwise).
//! Writes: the [`BvhCache`] (outside the World): one [`Blas`] per distinct `Arc<MeshData>`, built once
//! and kept while any entity holds that mesh, and the top-level tree, rebuilt only when the set of
//! instances, one of their render-space transforms or one of their meshes changed since the last frame.
//!
//! Entities marked [`DeformingMesh`] (skinned / morphed) get a BLAS of their own, keyed by entity:
//! when their `Mesh` is replaced by one with the same triangles, the BLAS is **refitted** (same tree,
//! node boxes recomputed bottom-up, [`refit_blas`]) unless its SAH cost ([`sah_cost`]) has grown past
//! [`BvhCache::refit_rebuild_ratio`] times (default [`DEFAULT_REFIT_REBUILD_RATIO`]) the cost it had when it was last built, in which case it is rebuilt.
//! Runs after `propagate_transforms`.

use std::collections::HashMap;
use std::sync::{Arc, Weak};
use std::time::{Duration, Instant};

use glam::{Affine3A, DAffine3, DVec3, Mat3A, Vec3, Vec3A};
use hecs::World;
use obvhs::aabb::Aabb;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rayon::prelude::*;

use crate::accel::bvh::{flatten_bvh2, preorder, Blas, BvhNode, Instance, SceneBvh};
use crate::scene::components::{is_degenerate_triangle, DeformingMesh, Material, Mesh, MeshData, WorldTransform};

/// obvhs build presets (quality against build time). None of them changes what a ray hits.
///
/// `Medium`, the default, is obvhs's `medium_build` with its spatial pre-splits turned on (obvhs
/// turns them on only from `slow_build`): a triangle whose box is much larger than its area is
/// referenced from several leaves with smaller boxes, so a ray passing near a long thin triangle
/// no longer enters its whole box (Embree's high-quality builder, the one the peers' figures use,
/// splits spatially too). Measured with `raylit profile`, 1 thread, 1024×768, side by side: slivers
/// packet primary 1.42 → 1.73 Mrays/s and shadow 1.22 → 1.34, whole frame 1175 → 1023 ms, build
/// 95 → 93 ms; the sphere scenes within noise either way. Also tried: obvhs leaves of at most 4
/// triangles (one block each) instead of 8: 5–15 % slower packets on all three scenes.
///
/// Every preset but `Fastest` (which builds without collapsing leaves) uses raylit's leaf sizes,
/// [`LEAF_PRIMITIVES`] and [`LEAF_TRAVERSAL_COST`], instead of obvhs's 8 and 3.0.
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
            BuildPreset::Fast => raylit_leaves(BvhBuildParams::fast_build()),
            BuildPreset::Medium => raylit_leaves(BvhBuildParams { pre_split: true, ..BvhBuildParams::medium_build() }),
            BuildPreset::Slow => raylit_leaves(BvhBuildParams::slow_build()),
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

/// Most triangles obvhs may collapse into one leaf (obvhs's presets: 8).
pub const LEAF_PRIMITIVES: u32 = 16;

/// The cost of a node step in obvhs's leaf-collapse SAH, in units of one triangle test (obvhs's
/// presets: 3.0; a leaf is merged with its sibling when `A(parent)·(n − cost) ≤ Σ A(child)·n(child)`).
///
/// raylit never tests a triangle alone (four at a time per `Triangle4` block, eight with the
/// single-ray AVX2 leaf pairs), so a node step costs more beside a triangle test than obvhs's SAH
/// assumes, and larger leaves pay: measured against obvhs's (8, 3.0) and other settings in
/// docs/design-notes.md, "Leaf size and leaf-collapse cost".
pub const LEAF_TRAVERSAL_COST: f32 = 6.0;

fn raylit_leaves(params: BvhBuildParams) -> BvhBuildParams {
    BvhBuildParams { max_prims_per_leaf: LEAF_PRIMITIVES, collapse_traversal_cost: LEAF_TRAVERSAL_COST, ..params }
}

/// Meshes with more triangles than this are built in pieces of at most this many ([`build_blas`]).
pub const BUILD_CHUNK_TRIANGLES: usize = 1 << 17;

/// Builds the bottom-level BVH of one mesh. Degenerate triangles ([`is_degenerate_triangle`]: a
/// non-finite vertex or zero area) are left out of the tree: they can never be hit, and a NaN vertex
/// makes obvhs's builder panic. `mesh.triangle_count() - blas.distinct_triangles` says how many went.
/// A mesh with no other triangle gives an empty `Blas` (its instance is then left out of the frame).
/// The mesh must pass [`MeshData::validate`] (`build_bvh` checks).
///
/// A mesh of more than [`BUILD_CHUNK_TRIANGLES`] triangles is built in pieces
/// ([`build_blas_in_chunks`]), so that the builder's working memory (about 300 bytes a triangle
/// while obvhs's PLOC builder runs) is that of one piece, not of the whole mesh.
pub fn build_blas(mesh: &MeshData, preset: BuildPreset) -> Blas {
    build_blas_in_chunks(mesh, preset, BUILD_CHUNK_TRIANGLES)
}

/// [`build_blas`] with pieces of at most `chunk` triangles: the triangles are sorted along a Morton
/// curve of their centroids, cut into equal runs of at most `chunk`, each run gets its own obvhs
/// tree, and a balanced binary tree over the runs (in curve order, so neighbouring runs are
/// neighbours in space) joins them. Within a run the tree is obvhs's; above the runs it is the
/// curve's halving, as the top levels of an LBVH (Lauterbach et al., "Fast BVH Construction on
/// GPUs", Eurographics 2009). What a ray hits does not depend on the tree (ties are broken by
/// instance and triangle, [`crate::accel::bvh::CULL_PAD`]).
pub fn build_blas_in_chunks(mesh: &MeshData, preset: BuildPreset, chunk: usize) -> Blas {
    let ids: Vec<u32> = (0..mesh.triangle_count() as u32)
        .filter(|&t| !is_degenerate_triangle(mesh.triangle(t as usize).map(|i| mesh.positions[i as usize])))
        .collect();
    if ids.is_empty() {
        return Blas::default();
    }
    let origin = blas_origin(mesh, &ids);
    let vertices = local_vertices(mesh, origin);
    let (nodes, slots) = if ids.len() <= chunk.max(1) {
        binary_tree(&ids, &vertices, preset)
    } else {
        let sorted = morton_order(ids, &vertices);
        let pieces = sorted.len().div_ceil(chunk.max(1));
        let run = sorted.len().div_ceil(pieces);
        let parts: Vec<(Vec<BvhNode>, Vec<u32>)> = sorted.chunks(run).map(|c| binary_tree(c, &vertices, preset)).collect();
        drop(sorted);
        join_trees(parts)
    };
    // The wide tree reads the vertices from the mesh (a copy in slot order would be 36 bytes a slot
    // more at the build's peak).
    Blas { origin, ..Blas::new(nodes, &vertices, slots) }
}

/// The vertices of mesh triangle `t` as a tree around `origin` holds them: mesh-space positions less
/// the origin.
fn local_vertices(mesh: &MeshData, origin: Vec3) -> impl Fn(u32) -> [Vec3; 3] + '_ {
    move |t| mesh.triangle(t as usize).map(|i| mesh.positions[i as usize] - origin)
}

/// obvhs's binary tree over the mesh triangles `ids`, flattened: its nodes and, per leaf slot, the
/// mesh triangle it holds.
fn binary_tree(ids: &[u32], vertices: &dyn Fn(u32) -> [Vec3; 3], preset: BuildPreset) -> (Vec<BvhNode>, Vec<u32>) {
    let tris: Vec<Triangle> = ids
        .iter()
        .map(|&t| {
            let [a, b, c] = vertices(t).map(Vec3A::from);
            Triangle { v0: a, v1: b, v2: c }
        })
        .collect();
    let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(&tris, preset.params(), &mut Duration::default());
    // What is no longer needed goes before the next allocation: the builder's input (48 bytes a
    // triangle) and its tree (about 70).
    drop(tris);
    let (nodes, order, _) = flatten_bvh2(&bvh);
    drop(bvh);
    let slots = order.iter().map(|&i| ids[i as usize]).collect();
    (nodes, slots)
}

/// `ids` sorted along a 30-bit Morton curve of the triangles' centroids in the cube over their bounds
/// (ties by triangle index, so the order is deterministic).
fn morton_order(ids: Vec<u32>, vertices: &dyn Fn(u32) -> [Vec3; 3]) -> Vec<u32> {
    let centroid = |t: u32| {
        let [a, b, c] = vertices(t);
        (a + b + c) / 3.0
    };
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &t in &ids {
        let c = centroid(t);
        lo = lo.min(c);
        hi = hi.max(c);
    }
    // One scale for the three axes (the largest extent), so that the curve's first cuts halve the
    // longest side: per-axis scaling would also cut a flat scene across its thin axis first, where
    // the two halves' boxes overlap almost entirely.
    let scale = 1023.0 / (hi - lo).max_element().max(f32::MIN_POSITIVE);
    let spread = |v: u32| {
        // The 10 bits of `v` at every third bit (Karras, "Maximizing Parallelism in the Construction
        // of BVHs, Octrees, and k-d Trees", HPG 2012).
        let mut x = v & 0x3ff;
        x = (x | (x << 16)) & 0x0300_00ff;
        x = (x | (x << 8)) & 0x0300_f00f;
        x = (x | (x << 4)) & 0x030c_30c3;
        (x | (x << 2)) & 0x0924_9249
    };
    let mut keyed: Vec<(u32, u32)> = ids
        .into_iter()
        .map(|t| {
            let q = ((centroid(t) - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(1023.0));
            ((spread(q.x as u32) << 2) | (spread(q.y as u32) << 1) | spread(q.z as u32), t)
        })
        .collect();
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, t)| t).collect()
}

/// One binary tree over `parts` (each a flattened tree and its leaf slots, in Morton order): a
/// balanced binary tree over the parts' roots, each part's root taking the place of a top leaf and its
/// other nodes appended with their indices shifted (children stay side by side, at `first` and
/// `first + 1`).
fn join_trees(parts: Vec<(Vec<BvhNode>, Vec<u32>)>) -> (Vec<BvhNode>, Vec<u32>) {
    let bounds: Vec<(Vec3, Vec3)> = parts.iter().map(|(n, _)| (n[0].lo, n[0].hi)).collect();
    let mut parts: Vec<Option<(Vec<BvhNode>, Vec<u32>)>> = parts.into_iter().map(Some).collect();
    let mut nodes = vec![BvhNode::default()];
    let mut slots = Vec::new();
    // (node to fill, the parts below it); a stack as deep as log₂ of the number of parts.
    let mut stack = vec![(0usize, 0..bounds.len())];
    while let Some((at, range)) = stack.pop() {
        if range.len() == 1 {
            let (part, part_slots) = parts[range.start].take().expect("each part is placed once");
            let (base, slot_base) = (nodes.len() as u32, slots.len() as u32);
            // Part node k ≥ 1 goes to base + k − 1; the root (k = 0, never a child) goes to `at`.
            let shift = |n: BvhNode| if n.is_leaf() { BvhNode { first: n.first + slot_base, ..n } } else { BvhNode { first: base + n.first - 1, ..n } };
            nodes[at] = shift(part[0]);
            nodes.extend(part[1..].iter().map(|&n| shift(n)));
            slots.extend(part_slots);
            continue;
        }
        let (lo, hi) = bounds[range.clone()].iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(l, h), b| (l.min(b.0), h.max(b.1)));
        let first = nodes.len();
        nodes.extend([BvhNode::default(); 2]);
        nodes[at] = BvhNode { lo, count: 0, hi, first: first as u32 };
        let mid = range.start + range.len() / 2;
        stack.push((first + 1, mid..range.end));
        stack.push((first, range.start..mid));
    }
    (nodes, slots)
}

/// The mesh-space point a mesh's tree is built around ([`Blas::origin`]): per axis, the centre of the
/// bounds of the `triangles` (mesh triangle indices) when every vertex coordinate `x` on that axis lies
/// in `[c/2, 2c]` (or `[2c, c/2]` for a negative centre), else 0.
///
/// Why: a mesh whose vertices are stored far from the origin (1e5 m, say, with an identity node
/// transform) would otherwise be traced with local coordinates of that size, although render space
/// is camera-relative: the rays' local origins, the hit points and their error bounds
/// ([`crate::shade::surface::surface_point`]) would all carry an absolute error of ~1e-7·1e5 m, which
/// moved shadow edges by pixels. Recentring makes local coordinates as small as the mesh itself on
/// every path that reads an [`Instance`] (single rays, packets, shadow streams, the baker), and the
/// large offset goes into `render_from_local`, composed in f64 with the camera's position.
///
/// The bounds condition is Sterbenz's lemma: for f32 `x` and `c` with `c/2 ≤ x ≤ 2c`, `x − c` is exact,
/// so the recentred mesh is the stored mesh exactly and the shapes traced do not change. Where it fails
/// the mesh spans at least a third of its distance from the origin on that axis, so its coordinates
/// are at most three times larger than recentring would make them and nothing is gained.
///
/// The origin lives in the tree, not in [`MeshData`]: meshes are made in many places (the importer,
/// the deformers, test geometry), the tree is built in one, and every consumer of local coordinates
/// already reads the instance's tree. A tree refitted to a deformed mesh gets a new origin
/// ([`refit_blas`]), so skinned meshes that move far from their rest pose stay recentred too.
pub fn blas_origin(mesh: &MeshData, triangles: &[u32]) -> Vec3 {
    let mut lo = Vec3::splat(f32::INFINITY);
    let mut hi = Vec3::splat(f32::NEG_INFINITY);
    for &t in triangles {
        for i in mesh.triangle(t as usize) {
            let p = mesh.positions[i as usize];
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    let mut origin = Vec3::ZERO;
    for axis in 0..3 {
        let (l, h) = (lo[axis], hi[axis]);
        if !(l.is_finite() && h.is_finite()) {
            continue;
        }
        let c = ((l as f64 + h as f64) * 0.5) as f32;
        let exact = if c > 0.0 { l >= 0.5 * c && h <= 2.0 * c } else { c < 0.0 && h <= 0.5 * c && l >= 2.0 * c };
        if exact {
            origin[axis] = c;
        }
    }
    origin
}

/// Counters a caller can check to see that unchanged work was skipped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BuildCounters {
    pub blas_builds: u64,
    pub tlas_builds: u64,
    /// BLAS of deforming entities updated by refitting (tree kept, boxes recomputed).
    pub blas_refits: u64,
    /// BLAS of deforming entities rebuilt because refitting had degraded them (also in `blas_builds`).
    pub blas_degraded_rebuilds: u64,
    pub frames: u64,
    /// Instances left out because their transform is singular or not finite, or their box is not
    /// finite (a deformed mesh gone to NaN or infinity).
    pub skipped_instances: u64,
    /// Instances left out this frame because their mesh fails [`MeshData::validate`] or has no
    /// triangle that can be hit.
    pub invalid_meshes: u64,
    /// Degenerate triangles left out of the bottom-level trees built so far (see [`build_blas`]).
    pub dropped_triangles: u64,
}

/// The BVH state kept between frames.
pub struct BvhCache {
    pub preset: BuildPreset,
    /// A deforming entity's refitted tree is rebuilt once its SAH cost exceeds this multiple of its
    /// cost at the last build (0: rebuild every frame; infinity: refit forever). Set from
    /// `RenderSettings::refit_rebuild_ratio` each frame.
    pub refit_rebuild_ratio: f32,
    blas: HashMap<usize, (Weak<MeshData>, Arc<Blas>)>,
    /// BLAS of each [`DeformingMesh`] entity, kept across mesh replacements.
    deforming: HashMap<hecs::Entity, DeformingBlas>,
    /// What the current top-level tree was built from: (entity, mesh, render_from_local) per instance.
    key: Vec<(hecs::Entity, usize, [f32; 12])>,
    pub scene: SceneBvh,
    pub counters: BuildCounters,
    /// Time spent building in the last frame.
    pub last_build_time: Duration,
}

impl Default for BvhCache {
    fn default() -> Self {
        Self {
            preset: BuildPreset::default(),
            refit_rebuild_ratio: DEFAULT_REFIT_REBUILD_RATIO,
            blas: HashMap::new(),
            deforming: HashMap::new(),
            key: Vec::new(),
            scene: SceneBvh::default(),
            counters: BuildCounters::default(),
            last_build_time: Duration::ZERO,
        }
    }
}

/// Heap bytes held by the scene the last frame traced: every distinct mesh and tree counted once
/// (instances share them), from the arrays' capacities. Meshes that deform are counted as the
/// frame's posed copy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MemoryUse {
    /// Distinct triangles: the sum over distinct meshes.
    pub triangles: usize,
    /// Vertex attributes and indices of the distinct meshes.
    pub mesh_data: usize,
    /// The binary trees (nodes and leaf triangle ids) kept for refits and the reference walk.
    pub binary_trees: usize,
    /// The wide trees' nodes and lane triangle ids.
    pub wide_nodes: usize,
    /// The wide trees' leaf blocks: the triangles' vertices, four triangles to a block.
    pub triangle_blocks: usize,
    /// The top level: instances, materials, the top-level tree.
    pub top_level: usize,
}

impl MemoryUse {
    pub fn total(&self) -> usize {
        self.mesh_data + self.trees()
    }

    /// Everything the acceleration structures hold (binary, wide, blocks, top level).
    pub fn trees(&self) -> usize {
        self.binary_trees + self.wide_nodes + self.triangle_blocks + self.top_level
    }

    /// `bytes` per distinct triangle (0 without triangles).
    pub fn per_triangle(&self, bytes: usize) -> f64 {
        if self.triangles == 0 { 0.0 } else { bytes as f64 / self.triangles as f64 }
    }
}

impl BvhCache {
    pub fn new(preset: BuildPreset) -> Self {
        Self { preset, ..Default::default() }
    }

    /// What the scene of the last frame holds in memory (see [`MemoryUse`]).
    pub fn memory(&self) -> MemoryUse {
        use crate::scene::components::vec_heap_bytes as bytes;
        let scene = &self.scene;
        let mut use_ = MemoryUse {
            top_level: bytes(&scene.instances) + bytes(&scene.materials) + bytes(&scene.tlas) + bytes(&scene.tlas_instances),
            ..MemoryUse::default()
        };
        let (mut meshes, mut trees) = (std::collections::HashSet::new(), std::collections::HashSet::new());
        for instance in &scene.instances {
            if meshes.insert(Arc::as_ptr(&instance.mesh)) {
                use_.triangles += instance.mesh.triangle_count();
                use_.mesh_data += instance.mesh.heap_bytes();
            }
            if trees.insert(Arc::as_ptr(&instance.blas)) {
                let b = &instance.blas;
                use_.binary_trees += bytes(&b.nodes) + bytes(&b.triangle_ids);
                use_.wide_nodes += bytes(&b.wide.nodes) + bytes(&b.wide.ids);
                use_.triangle_blocks += bytes(&b.wide.blocks);
            }
        }
        use_
    }

    /// SAH cost of a deforming entity's BLAS now and when it was last built (see [`sah_cost`]).
    pub fn deforming_blas_cost(&self, entity: hecs::Entity) -> Option<(f32, f32)> {
        self.deforming.get(&entity).map(|d| (sah_cost(&d.blas), d.built_cost))
    }
}

/// The BLAS of a [`DeformingMesh`] entity and what it was last built or refitted from.
struct DeformingBlas {
    mesh: Arc<MeshData>,
    blas: Arc<Blas>,
    /// [`sah_cost`] right after the last full build.
    built_cost: f32,
}

/// The default [`BvhCache::refit_rebuild_ratio`]: refitting is abandoned for a full rebuild once the
/// SAH cost exceeds this multiple of the cost the tree had when it was last built. Measured with `tests/animation/refit_quality.rs` (a tree built on the
/// first frame and only refitted, against a fresh build of every pose, 24 fps): the worst refit/fresh
/// ratio is 1.12 over CesiumMan's walk and 1.05 / 1.22 / 1.23 over Fox's Survey / Walk / Run, while a
/// rebuild costs 5× (CesiumMan, 4.7k triangles) to 30× (Fox, 576) a refit. The rule compares with the
/// cost at the last build because the fresh cost of the current pose is exactly what is not computed;
/// pose alone moves that cost (CesiumMan's fresh cost varies by 1.4× over the walk), so 1.5 leaves
/// room for it and rebuilds only when a tree has clearly degraded (CesiumMan: once in 24 frames).
pub const DEFAULT_REFIT_REBUILD_RATIO: f32 = 1.5;

/// Surface-area-heuristic cost of a tree, relative to its root box (so trees of differently sized
/// meshes compare): `Σ_inner A(n)/A(root) · 1 + Σ_leaf A(n)/A(root) · count(n)` (one unit per node
/// visit and per triangle test). 0 for an empty tree or a root box of zero area.
pub fn sah_cost(blas: &Blas) -> f32 {
    let Some(root) = blas.nodes.first() else { return 0.0 };
    let area = |lo: glam::Vec3, hi: glam::Vec3| {
        let d = (hi - lo).max(glam::Vec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    };
    let root_area = area(root.lo, root.hi);
    if !(root_area > 0.0) {
        return 0.0;
    }
    let cost: f64 = blas
        .nodes
        .iter()
        .map(|n| area(n.lo, n.hi) as f64 * if n.is_leaf() { n.count as f64 } else { 1.0 })
        .sum();
    (cost / root_area as f64) as f32
}

/// The BLAS of `mesh` with `old`'s tree: `mesh` must have the triangles (same indices) `old` was built
/// from, only its positions may differ. Triangles are re-read in BVH order (recentred on a new
/// [`blas_origin`]) and every node box is recomputed from its children, leaves first (reverse pre-order
/// visits children before parents).
pub fn refit_blas(old: &Blas, mesh: &MeshData) -> Blas {
    let origin = blas_origin(mesh, &old.triangle_ids);
    let vertices = local_vertices(mesh, origin);
    let triangles: Vec<[Vec3; 3]> = old.triangle_ids.iter().map(|&id| vertices(id)).collect();
    let mut nodes = old.nodes.clone();
    for i in preorder(&nodes).into_iter().rev() {
        let n = nodes[i];
        let (lo, hi) = if n.is_leaf() {
            triangles[n.first as usize..(n.first + n.count) as usize].iter().flatten().fold(
                (glam::Vec3::splat(f32::INFINITY), glam::Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), p| (lo.min(*p), hi.max(*p)),
            )
        } else {
            let (a, b) = (nodes[n.first as usize], nodes[n.first as usize + 1]);
            (a.lo.min(b.lo), a.hi.max(b.hi))
        };
        nodes[i].lo = lo;
        nodes[i].hi = hi;
    }
    Blas { origin, ..Blas::new(nodes, &vertices, old.triangle_ids.clone()) }
}

/// Brings a deforming entity's BLAS up to date with `mesh`: kept (same mesh), refitted (same
/// triangles) or built. Returns the entry and what was done.
fn update_deforming(old: Option<&DeformingBlas>, mesh: &Arc<MeshData>, preset: BuildPreset, ratio: f32) -> (DeformingBlas, Update) {
    match old {
        Some(d) if Arc::ptr_eq(&d.mesh, mesh) => {
            (DeformingBlas { mesh: mesh.clone(), blas: d.blas.clone(), built_cost: d.built_cost }, Update::Kept)
        }
        Some(d) if d.mesh.indices == mesh.indices && d.mesh.positions.len() == mesh.positions.len() => {
            let refitted = refit_blas(&d.blas, mesh);
            let cost = sah_cost(&refitted);
            if d.built_cost > 0.0 && cost > ratio * d.built_cost {
                let blas = build_blas(mesh, preset);
                let built_cost = sah_cost(&blas);
                (DeformingBlas { mesh: mesh.clone(), blas: Arc::new(blas), built_cost }, Update::DegradedRebuild)
            } else {
                (DeformingBlas { mesh: mesh.clone(), blas: Arc::new(refitted), built_cost: d.built_cost }, Update::Refit)
            }
        }
        _ => {
            let blas = build_blas(mesh, preset);
            let built_cost = sah_cost(&blas);
            (DeformingBlas { mesh: mesh.clone(), blas: Arc::new(blas), built_cost }, Update::Built)
        }
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Update {
    Kept,
    Refit,
    DegradedRebuild,
    Built,
}

/// `render_from_local` and its inverse and normal matrix, or `None` when singular / not finite.
/// `world_from_mesh` is the entity's transform; local space is mesh space less `blas_origin`.
fn instance_matrices(world_from_mesh: &DAffine3, world_origin: DVec3, blas_origin: Vec3) -> Option<(Affine3A, Affine3A, Mat3A)> {
    let mut render_from_local = *world_from_mesh;
    render_from_local.translation = world_from_mesh.transform_point3(blas_origin.as_dvec3()) - world_origin;
    let det = render_from_local.matrix3.determinant();
    if !det.is_finite() || det == 0.0 || !render_from_local.translation.is_finite() {
        return None;
    }
    let local_from_render = render_from_local.inverse();
    let normal = render_from_local.matrix3.inverse().transpose();
    let f = |a: DAffine3| Affine3A::from_mat3_translation(a.matrix3.as_mat3(), a.translation.as_vec3());
    let (render_from_local, local_from_render, normal) = (f(render_from_local), f(local_from_render), Mat3A::from(normal.as_mat3()));
    // Finite in f64, the inverse of a tiny scale can still overflow f32.
    (render_from_local.is_finite() && local_from_render.is_finite() && normal.is_finite()).then_some((render_from_local, local_from_render, normal))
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
    let mut deforming = Vec::new();
    for (entity, mesh, world_from_local, material, deforms) in
        world.query::<(hecs::Entity, &Mesh, &WorldTransform, Option<&Material>, Option<&DeformingMesh>)>().iter()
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
        if instance_matrices(&world_from_local.0, world_origin, Vec3::ZERO).is_none() {
            skipped += 1;
            continue;
        }
        if deforms.is_some() {
            deforming.push((entity, mesh.0.clone()));
        }
        instances.push((entity, mesh.0.clone(), world_from_local.0, materials.len() as u32));
        materials.push(material.unwrap_or(&default_material).clone());
    }

    // Bottom level: build what is missing (in parallel), forget meshes nobody holds any more.
    cache.blas.retain(|_, (weak, _)| weak.strong_count() > 0);
    let mut missing: Vec<Arc<MeshData>> = Vec::new();
    let deforming_entities: std::collections::HashSet<hecs::Entity> = deforming.iter().map(|(e, _)| *e).collect();
    for (entity, mesh, ..) in &instances {
        let ptr = Arc::as_ptr(mesh) as usize;
        if deforming_entities.contains(entity) {
            continue;
        }
        if !cache.blas.contains_key(&ptr) && !missing.iter().any(|m| Arc::ptr_eq(m, mesh)) {
            missing.push(mesh.clone());
        }
    }
    let (preset, ratio) = (cache.preset, cache.refit_rebuild_ratio);
    let built: Vec<(Arc<MeshData>, Blas)> = missing.into_par_iter().map(|m| {
        let b = build_blas(&m, preset);
        (m, b)
    }).collect();
    cache.counters.blas_builds += built.len() as u64;
    for (m, b) in &built {
        cache.counters.dropped_triangles += (m.triangle_count() - b.distinct_triangles) as u64;
    }
    for (m, b) in built {
        cache.blas.insert(Arc::as_ptr(&m) as usize, (Arc::downgrade(&m), Arc::new(b)));
    }
    // Deforming entities: their own BLAS, refitted when their mesh was replaced.
    let previous = std::mem::take(&mut cache.deforming);
    let updated: Vec<(hecs::Entity, DeformingBlas, Update)> = deforming
        .into_par_iter()
        .map(|(entity, mesh)| {
            let (d, how) = update_deforming(previous.get(&entity), &mesh, preset, ratio);
            (entity, d, how)
        })
        .collect();
    for (entity, d, how) in updated {
        match how {
            Update::Kept => {}
            Update::Refit => cache.counters.blas_refits += 1,
            Update::DegradedRebuild => {
                cache.counters.blas_builds += 1;
                cache.counters.blas_degraded_rebuilds += 1;
            }
            Update::Built => cache.counters.blas_builds += 1,
        }
        cache.deforming.insert(entity, d);
    }

    // Instances whose mesh has nothing that can be hit are left out (their material slot stays); the
    // others get their matrices, now that their tree's origin is known.
    let blas_of = |entity: &hecs::Entity, mesh: &Arc<MeshData>| match cache.deforming.get(entity) {
        Some(d) => d.blas.clone(),
        None => cache.blas[&(Arc::as_ptr(mesh) as usize)].1.clone(),
    };
    let mut placed = Vec::with_capacity(instances.len());
    for (entity, mesh, world_from_mesh, material) in instances {
        let blas = blas_of(&entity, &mesh);
        if blas.nodes.is_empty() {
            invalid += 1;
            continue;
        }
        let Some((render_from_local, local_from_render, normal)) = instance_matrices(&world_from_mesh, world_origin, blas.origin)
        else {
            skipped += 1;
            continue;
        };
        let instance = Instance { entity, mesh, blas, render_from_local, local_from_render, render_from_local_normal: normal, material };
        // A box that is not finite (a deformed mesh whose vertices went to NaN or infinity, a
        // transform that overflows f32) would make the top-level builder panic: such an instance
        // is left out of the frame, as an instance with a non-finite transform is.
        let bounds = instance_bounds(&instance);
        if !(bounds.min.is_finite() && bounds.max.is_finite()) {
            skipped += 1;
            continue;
        }
        key.push((entity, Arc::as_ptr(&instance.mesh) as usize, render_from_local.to_cols_array()));
        placed.push(instance);
    }
    cache.counters.skipped_instances = skipped;
    cache.counters.invalid_meshes = invalid;
    cache.scene.partial_shadows = materials.iter().any(Material::lets_shadow_rays_through);
    cache.scene.materials = materials;
    if key == cache.key && !cache.scene.tlas.is_empty() {
        cache.last_build_time = start.elapsed();
        return;
    }
    // Top level: rebuilt from the instances' render-space boxes.
    let instances = placed;
    let boxes: Vec<Aabb> = instances.iter().map(instance_bounds).collect();
    let (tlas, order, depth) = if boxes.is_empty() {
        (Vec::new(), Vec::new(), 0)
    } else {
        let bvh = obvhs::bvh2::builder::build_bvh2(&boxes, BvhBuildParams::medium_build(), &mut Duration::default());
        flatten_bvh2(&bvh)
    };
    cache.scene.blas_stack = instances.iter().map(|i| i.blas.wide.stack_size()).max().unwrap_or(0);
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
    let pad = (b.max - b.min).max_element().max(b.max.abs().max_element()) * crate::accel::ray::gamma(4);
    Aabb::new(b.min - Vec3A::splat(pad), b.max + Vec3A::splat(pad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// A tree built in pieces holds every triangle once per leaf slot, each node's box holds its
    /// children's, and rays hit exactly what they hit in the tree built whole.
    #[test]
    fn a_tree_built_in_pieces_hits_what_the_whole_tree_hits() {
        use crate::accel::intersect::TraversalRay;
        use crate::accel::ray::{Hit, Ray};
        use crate::stats::TraversalCounts;
        let mesh = crate::testing::scenes::triangle_soup(12_000, 0.08, 7);
        let whole = build_blas_in_chunks(&mesh, BuildPreset::Medium, usize::MAX);
        let pieces = build_blas_in_chunks(&mesh, BuildPreset::Medium, 1000);
        assert!(pieces.nodes.len() > whole.nodes.len() / 2);
        let sorted = |ids: &[u32]| {
            let mut v = ids.to_vec();
            v.sort_unstable();
            v.dedup();
            v
        };
        assert_eq!(sorted(&pieces.triangle_ids), sorted(&whole.triangle_ids));
        assert_eq!(pieces.distinct_triangles, whole.distinct_triangles);
        // Every node reached from the root, its children inside its box, every slot in one leaf.
        let mut slots = vec![0u32; pieces.triangle_ids.len()];
        let order = preorder(&pieces.nodes);
        assert_eq!(order.len(), pieces.nodes.len(), "no node is left unreachable");
        for &i in &order {
            let n = pieces.nodes[i];
            if n.is_leaf() {
                for s in n.first..n.first + n.count {
                    slots[s as usize] += 1;
                }
            } else {
                for c in [n.first, n.first + 1] {
                    let c = pieces.nodes[c as usize];
                    assert!(c.lo.cmpge(n.lo).all() && c.hi.cmple(n.hi).all(), "child box outside its parent");
                }
            }
        }
        assert!(slots.iter().all(|&k| k == 1));
        let mut rng = crate::testing::rng::Rng(3);
        let mut hits = 0;
        for _ in 0..4000 {
            let o = rng.vec(-1.5, 1.5);
            let d = (rng.vec(-1.0, 1.0) - o).normalize();
            let ray = TraversalRay::new(&Ray::new(o - whole.origin, d, 0.0, f32::INFINITY));
            let (mut a, mut b) = (Hit::MISS, Hit::MISS);
            let mut counts = TraversalCounts::default();
            whole.intersect_closest(&ray, 0, &mut a, &mut counts);
            pieces.intersect_closest(&ray, 0, &mut b, &mut counts);
            assert_eq!((a.t.to_bits(), a.triangle), (b.t.to_bits(), b.triangle));
            assert_eq!(whole.occluded(&ray, &mut counts), pieces.occluded(&ray, &mut counts));
            hits += a.is_hit() as u32;
        }
        assert!(hits > 1000, "{hits} hits");
    }

    /// A strip of `n` quads along x (2n triangles).
    fn strip(n: usize, bend: f32) -> MeshData {
        let mut positions = Vec::new();
        for i in 0..=n {
            let x = i as f32;
            let y = bend * x * x;
            positions.extend([Vec3::new(x, y, 0.0), Vec3::new(x, y, 1.0)]);
        }
        let mut indices = Vec::new();
        for i in 0..n as u32 {
            let a = 2 * i;
            indices.extend([a, a + 2, a + 1, a + 1, a + 2, a + 3]);
        }
        MeshData { positions, indices, ..Default::default() }
    }

    #[test]
    fn a_refitted_tree_bounds_its_new_triangles_exactly() {
        let rest = strip(64, 0.0);
        let blas = build_blas(&rest, BuildPreset::Medium);
        let bent = strip(64, 0.05);
        let refit = refit_blas(&blas, &bent);
        assert_eq!(refit.nodes.len(), blas.nodes.len());
        assert_eq!(refit.triangle_ids, blas.triangle_ids);
        let (lo, hi) = bent.bounds().unwrap();
        assert_eq!(refit.bounds(), Some((lo, hi)));
        for n in &refit.nodes {
            if n.is_leaf() {
                for &id in &refit.triangle_ids[n.first as usize..(n.first + n.count) as usize] {
                    for p in bent.triangle(id as usize).map(|i| bent.positions[i as usize]) {
                        assert!(p.cmpge(n.lo).all() && p.cmple(n.hi).all());
                    }
                }
            } else {
                for c in [n.first as usize, n.first as usize + 1] {
                    assert!(refit.nodes[c].lo.cmpge(n.lo).all() && refit.nodes[c].hi.cmple(n.hi).all());
                }
            }
        }
        // Refitting to the same positions gives back the built tree and its cost.
        let same = refit_blas(&blas, &rest);
        assert_eq!(same.nodes, blas.nodes);
        assert_eq!(sah_cost(&same), sah_cost(&blas));
    }

    #[test]
    fn deforming_entities_are_refitted_and_rebuilt_when_degraded() {
        let mut world = World::new();
        let e = world.spawn((Mesh(Arc::new(strip(32, 0.0))), WorldTransform::default(), DeformingMesh));
        let mut cache = BvhCache::default();
        build_bvh(&world, DVec3::ZERO, &mut cache);
        assert_eq!((cache.counters.blas_builds, cache.counters.blas_refits), (1, 0));
        // Same mesh: nothing to do.
        build_bvh(&world, DVec3::ZERO, &mut cache);
        assert_eq!((cache.counters.blas_builds, cache.counters.blas_refits, cache.counters.tlas_builds), (1, 0, 1));
        // A slightly bent copy: refit.
        world.get::<&mut Mesh>(e).unwrap().0 = Arc::new(strip(32, 0.001));
        build_bvh(&world, DVec3::ZERO, &mut cache);
        assert_eq!((cache.counters.blas_builds, cache.counters.blas_refits), (1, 1));
        // Folded back on itself (vertices shuffled along x): the refitted tree's cost explodes → rebuild.
        let mut folded = strip(32, 0.0);
        for (i, p) in folded.positions.iter_mut().enumerate() {
            p.x = ((i / 2) * 17 % 33) as f32;
        }
        world.get::<&mut Mesh>(e).unwrap().0 = Arc::new(folded);
        build_bvh(&world, DVec3::ZERO, &mut cache);
        assert_eq!(cache.counters.blas_degraded_rebuilds, 1, "{:?}", cache.counters);
        let (now, built) = cache.deforming_blas_cost(e).unwrap();
        assert_eq!(now, built);
    }
}
