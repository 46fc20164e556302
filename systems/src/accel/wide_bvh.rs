//! The form of a bottom-level BVH that every tracer walks: an N-wide tree (N children per node, their
//! boxes side by side) whose leaves hold triangles in blocks of M = 4 (Embree's letters, and its
//! `BVH8` / `BVH4` and `Triangle4` layouts). N is 8 on x86-64 and 4 elsewhere. The tree is collapsed from
//! the binary tree obvhs builds ([`WideBvh::from_binary`]), which stays in [`crate::accel::bvh::Blas`] for
//! refitting and for the SAH cost.
//!
//! Why wide: a binary tree tests one box per step and one triangle per step, so a single ray spends
//! its time in branches and loads; here one ray tests all N child boxes, or 4 triangles, in one SIMD
//! operation. On x86-64 with AVX2 (detected at run time, [`has_leaf_pairs`]) that is one 8-lane
//! operation per node, and a leaf's blocks are tested two at a time, 8 triangles in one operation;
//! without AVX2 the 8 boxes take two SSE2 operations, one per half of the node.
//! On aarch64 the 4 boxes are one NEON operation; other targets use the scalar twin. Packets walk the
//! same tree, testing each child box against all their lanes ([`crate::accel::packet::traverse`]), and
//! drop to the single-ray walk below at any node, so both tracers share one tree.
//!
//! Why 8 on x86-64: measured against the 4-wide tree on AVX2 (docs/benchmarks.md, "Eight children per
//! node"), single rays execute fewer instructions and visit a quarter fewer nodes, and packets
//! execute as many as before.
//!
//! Exactness: the box test is [`crate::accel::intersect::intersect_box`] and the triangle test is
//! [`crate::accel::intersect::intersect_triangle`], operation for operation (see [`crate::accel::packet::simd`]), so
//! hits do not depend on which tree shape or tracer found them (ties: [`crate::accel::bvh::CULL_PAD`]).

use std::mem::MaybeUninit;

use glam::Vec3;

use crate::accel::bvh::{cull_distance, preorder, BvhNode};
use crate::stats::TraversalCounts;
use crate::accel::intersect::TraversalRay;
use crate::accel::packet::simd::{self, Backend, BoxRays, PairBackend, TriangleHitLanes, TriangleRays};
use crate::accel::packet::traverse::lanes as bits;
use crate::accel::ray::Hit;

/// Children per node: 8 on x86-64, whose single rays test them in one AVX2 operation (two SSE2 ones
/// without AVX2), 4 elsewhere (one NEON operation).
#[cfg(target_arch = "x86_64")]
pub const N: usize = 8;
#[cfg(not(target_arch = "x86_64"))]
pub const N: usize = 4;
/// Triangles per leaf block.
pub const M: usize = 4;

/// The 4-lane backend a single ray uses: part of the target's baseline instruction set.
#[cfg(target_arch = "x86_64")]
pub type Base = simd::sse::Sse;
#[cfg(target_arch = "aarch64")]
pub type Base = simd::neon::Neon;
#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
pub type Base = simd::scalar::Scalar;

/// How a single ray tests a node's boxes without AVX2: the 8 boxes of an x86-64 node in two SSE2
/// operations, the 4 of an aarch64 node in one NEON operation.
#[cfg(target_arch = "x86_64")]
type BaseNodes = Halves<simd::sse::Sse>;
#[cfg(target_arch = "aarch64")]
type BaseNodes = Whole<simd::neon::Neon>;
#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
type BaseNodes = Whole<simd::scalar::Scalar>;

/// How a single ray tests the N child boxes of a node: one N-lane operation ([`Whole`]) or, for the
/// 8 children of an x86-64 node on a 4-lane backend, two ([`Halves`]). The plane rows are chosen by
/// the ray's direction signs ([`WideNode::plane_offsets`]); each box gets the operations of
/// [`simd::slab_ordered`], whichever way it is tested.
trait NodeTest {
    type F: Copy;
    unsafe fn splat(x: f32) -> Self::F;
    /// The children `r` enters before `far_limit` (bit `c` = child `c`) and their entry distances.
    unsafe fn children(r: &BoxRays<Self::F>, node: &WideNode, planes: ([usize; 3], [usize; 3]), far_limit: f32) -> (u32, [f32; N]);
}

/// A node's N boxes in one operation of an N-lane backend.
struct Whole<NB>(std::marker::PhantomData<NB>);

impl<NB: Backend<N>> NodeTest for Whole<NB> {
    type F = NB::F;
    #[inline(always)]
    unsafe fn splat(x: f32) -> NB::F {
        NB::splat(x)
    }
    #[inline(always)]
    unsafe fn children(r: &BoxRays<NB::F>, node: &WideNode, (near, far): ([usize; 3], [usize; 3]), far_limit: f32) -> (u32, [f32; N]) {
        let near = [NB::load(node.row(near[0])), NB::load(node.row(near[1])), NB::load(node.row(near[2]))];
        let far = [NB::load(node.row(far[0])), NB::load(node.row(far[1])), NB::load(node.row(far[2]))];
        let (hit, t_near) = simd::slab_ordered::<NB, N>(r, near, far, NB::splat(far_limit), (1 << N) - 1);
        let mut t = [0.0; N];
        NB::store(&mut t, t_near);
        (hit, t)
    }
}

/// A node's 8 boxes as two halves of 4, each in one operation of a 4-lane backend. Measured against
/// the 8-lane portable backend, which the compiler turns into SSE2 code with a per-lane mask loop (AVX2
/// detection switched off, docs/benchmarks.md, "Eight children per node").
#[cfg(target_arch = "x86_64")]
struct Halves<B>(std::marker::PhantomData<B>);

#[cfg(target_arch = "x86_64")]
impl<B: Backend<4>> NodeTest for Halves<B> {
    type F = B::F;
    #[inline(always)]
    unsafe fn splat(x: f32) -> B::F {
        B::splat(x)
    }
    #[inline(always)]
    unsafe fn children(r: &BoxRays<B::F>, node: &WideNode, (near, far): ([usize; 3], [usize; 3]), far_limit: f32) -> (u32, [f32; N]) {
        let mut t = [0.0; N];
        let mut hit = 0;
        for half in 0..2 {
            let near = [half_row::<B>(node, near[0], half), half_row::<B>(node, near[1], half), half_row::<B>(node, near[2], half)];
            let far = [half_row::<B>(node, far[0], half), half_row::<B>(node, far[1], half), half_row::<B>(node, far[2], half)];
            let (h, t_near) = simd::slab_ordered::<B, 4>(r, near, far, B::splat(far_limit), 0xf);
            hit |= h << (4 * half);
            // SAFETY: `t` holds 8 floats; `4 * half` and the 4 after it are in range.
            B::store(&mut *(t.as_mut_ptr().add(4 * half) as *mut [f32; 4]), t_near);
        }
        (hit, t)
    }
}

/// Floats `4·half ..` of the row at offset `at` of `node`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn half_row<B: Backend<4>>(node: &WideNode, at: usize, half: usize) -> B::F {
    debug_assert!(half < 2 && N == 8);
    // SAFETY: a row holds N = 8 floats, so floats 4·half .. 4·half + 4 are inside it.
    B::load(&*(node.row(at).as_ptr().add(4 * half) as *const [f32; 4]))
}

/// A child of a node (or the root): an inner node (`count == 0`, `index` into [`WideBvh::nodes`]) or a
/// leaf of `count` triangles in the blocks from `index` on (slots `4·index ..`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeRef {
    pub index: u32,
    pub count: u32,
}

impl NodeRef {
    #[inline(always)]
    pub fn is_leaf(self) -> bool {
        self.count > 0
    }

    /// The blocks of a leaf, each with the mask of its filled lanes.
    #[inline(always)]
    pub fn blocks(self) -> impl Iterator<Item = (usize, u32)> {
        let first = self.index as usize;
        let count = self.count as usize;
        (0..count.div_ceil(M)).map(move |b| {
            let filled = (count - b * M).min(M);
            (first + b, (1u32 << filled) - 1)
        })
    }
}

/// N child boxes side by side (`lo[axis][child]`), and the children. An unused child has the box
/// `lo = hi = +∞`, which every ray misses (its slab entry is +∞ or its exit −∞, since reciprocal
/// directions are finite and non-zero), so traversal needs no test for it.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct WideNode {
    pub lo: [[f32; N]; 3],
    pub hi: [[f32; N]; 3],
    pub child: [NodeRef; N],
}

impl WideNode {
    const EMPTY: WideNode =
        WideNode { lo: [[f32::INFINITY; N]; 3], hi: [[f32::INFINITY; N]; 3], child: [NodeRef { index: 0, count: 0 }; N] };

    /// Child `c`'s box.
    #[inline(always)]
    pub fn bounds(&self, c: usize) -> (Vec3, Vec3) {
        (Vec3::new(self.lo[0][c], self.lo[1][c], self.lo[2][c]), Vec3::new(self.hi[0][c], self.hi[1][c], self.hi[2][c]))
    }

    /// Float offsets of the rows `lo[axis]` and `hi[axis]` in a node viewed as `[f32; 24]`: the near and
    /// far rows of each axis for a direction that is negative on the axes `neg` (`hi` first on a
    /// negative axis). Computed once per ray, they let a traversal load the planes in the order the
    /// ray meets them, with no branch or select per node.
    #[inline(always)]
    pub fn plane_offsets(neg: [bool; 3]) -> ([usize; 3], [usize; 3]) {
        const HI: usize = 3 * N;
        let row = |axis: usize, hi: bool| axis * N + if hi { HI } else { 0 };
        ([row(0, neg[0]), row(1, neg[1]), row(2, neg[2])], [row(0, !neg[0]), row(1, !neg[1]), row(2, !neg[2])])
    }

    /// The row at float offset `at` ([`WideNode::plane_offsets`]).
    #[inline(always)]
    pub fn row(&self, at: usize) -> &[f32; N] {
        debug_assert!(at.is_multiple_of(N) && at < 6 * N);
        // SAFETY: `WideNode` is `repr(C)` and starts with `lo` and `hi`, 6 rows of N floats with no
        // padding between them, and `at` is the offset of one of those rows.
        unsafe { &*((self as *const WideNode as *const f32).add(at) as *const [f32; N]) }
    }

    /// Whether slot `c` holds a child.
    #[inline(always)]
    pub fn is_used(&self, c: usize) -> bool {
        self.lo[0][c] != f32::INFINITY
    }
}

/// M triangles, structure of arrays: `v[vertex][axis][lane]`. Unused lanes repeat a used triangle (so
/// every value is finite) and are masked off by [`NodeRef::blocks`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(16))]
pub struct Triangle4 {
    pub v: [[[f32; M]; 3]; 3],
}

impl Triangle4 {
    /// Triangle `lane`'s vertex `j`.
    #[inline(always)]
    pub fn vertex(&self, j: usize, lane: usize) -> Vec3 {
        Vec3::new(self.v[j][0][lane], self.v[j][1][lane], self.v[j][2][lane])
    }
}

/// An N-wide BVH with its triangles in blocks, in one mesh's local space.
#[derive(Clone, Debug, Default)]
pub struct WideBvh {
    pub nodes: Vec<WideNode>,
    pub root: NodeRef,
    pub blocks: Vec<Triangle4>,
    /// Original triangle index of each slot (`4·block + lane`); `u32::MAX` in unused lanes.
    pub ids: Vec<u32>,
    /// Levels of inner nodes on the longest path (bounds the traversal stacks).
    pub depth: usize,
}

/// A stack entry of the single-ray walk: a subtree and the distance at which the ray enters its box.
#[derive(Clone, Copy, Default)]
struct Entry {
    node: NodeRef,
    t: f32,
}

/// One ray in every lane of the N-lane node test, the 4-lane triangle kernel, and the 8-lane pair
/// kernel (used by walks with leaf pairs; otherwise optimised away).
struct RayLanes<B: Backend<4>, W: PairBackend, T: NodeTest> {
    boxes: BoxRays<T::F>,
    /// [`WideNode::plane_offsets`] for the ray's direction signs.
    planes: ([usize; 3], [usize; 3]),
    triangles: TriangleRays<B, 4>,
    pairs: TriangleRays<W, 8>,
    k: [usize; 3],
}

impl<B: Backend<4>, W: PairBackend, T: NodeTest> RayLanes<B, W, T> {
    /// `ray` must be walkable ([`TraversalRay::is_walkable`]): its origin is finite, and so its
    /// reciprocal direction (components clamped away from 0), so the direction's signs are known and
    /// every node can load its planes in the order the ray meets them.
    #[inline(always)]
    unsafe fn new(ray: &TraversalRay) -> Self {
        let (o, inv) = (ray.origin, ray.inv_direction);
        debug_assert!(o.is_finite() && inv.is_finite());
        let signs = [inv.x < 0.0, inv.y < 0.0, inv.z < 0.0];
        Self {
            planes: WideNode::plane_offsets(signs),
            pairs: simd::single_ray_lanes::<W, 8>(ray),
            triangles: simd::single_ray_lanes::<B, 4>(ray),
            boxes: BoxRays {
                ox: T::splat(o.x),
                oy: T::splat(o.y),
                oz: T::splat(o.z),
                ix: T::splat(inv.x),
                iy: T::splat(inv.y),
                iz: T::splat(inv.z),
                t_min: T::splat(ray.t_min),
                signs: Some(signs),
            },
            k: ray.k,
        }
    }

    /// The ray against the N child boxes of `node`, boxes entered beyond `t_max` culled: the children
    /// hit (bit `c` = child `c`) and their entry distances.
    #[inline(always)]
    unsafe fn children(&self, node: &WideNode, t_max: f32) -> (u32, [f32; N]) {
        // The far limit is capped at f32::MAX so that unused children (box at +∞) miss every ray; a
        // used box is entered at a finite distance unless its entry overflows, and such a box holds
        // no hit a finite `t` could report.
        T::children(&self.boxes, node, self.planes, t_max.min(f32::MAX))
    }
}

/// Stack entries kept on the call stack; deeper trees use a heap stack.
const INLINE_STACK: usize = 96;

/// The traversal stack: `inline` when `size` entries fit, else `heap` (grown to `size`). Entries are
/// written before they are read, so neither is initialised (a cleared 1–2 KiB array per ray costs more
/// than a shallow walk's node tests).
#[inline(always)]
pub(crate) fn stack_ptr<T>(inline: &mut MaybeUninit<[T; INLINE_STACK]>, heap: &mut Vec<T>, size: usize) -> *mut T {
    if size <= INLINE_STACK {
        inline.as_mut_ptr() as *mut T
    } else {
        heap.reserve_exact(size);
        heap.as_mut_ptr()
    }
}

impl WideBvh {
    /// Starts loading what a traversal will read of `r`: its node, or its first triangle block.
    #[inline(always)]
    pub fn prefetch(&self, r: NodeRef) {
        if r.is_leaf() {
            simd::prefetch(self.blocks.as_ptr().wrapping_add(r.index as usize), 3);
        } else {
            simd::prefetch(self.nodes.as_ptr().wrapping_add(r.index as usize), std::mem::size_of::<WideNode>() / 64);
        }
    }

    /// Collapses a binary tree (children of inner node `i` at `first`, `first + 1`; leaf primitives
    /// contiguous in `ids`, in BVH order; `vertices` gives a mesh triangle's three vertices) into an N-wide one. Each inner node takes its
    /// children's children, largest surface area first, until it has N; a subtree of at most M
    /// triangles becomes one leaf block, and larger binary leaves keep their triangles (in several
    /// blocks). Triangles are laid out leaf by leaf in depth-first order.
    pub fn from_binary(nodes: &[BvhNode], vertices: &dyn Fn(u32) -> [Vec3; 3], ids: &[u32]) -> WideBvh {
        let mut w = WideBvh::default();
        if nodes.is_empty() {
            return w;
        }
        // Triangles under each binary node, children before parents.
        let mut size = vec![0u32; nodes.len()];
        for i in preorder(nodes).into_iter().rev() {
            let n = nodes[i];
            size[i] = if n.is_leaf() { n.count } else { size[n.first as usize] + size[n.first as usize + 1] };
        }
        let is_leaf = |i: usize| nodes[i].is_leaf() || size[i] as usize <= M;
        let area = |i: usize| {
            let d = (nodes[i].hi - nodes[i].lo).max(Vec3::ZERO);
            d.x * d.y + d.y * d.z + d.z * d.x
        };

        // Work list: (binary node, wide node and slot to write its reference into, depth).
        type WorkItem = (usize, Option<(usize, usize)>, usize);
        let mut work: Vec<WorkItem> = vec![(0, None, 1)];
        let mut scratch = (Vec::new(), Vec::new());
        w.nodes.reserve(nodes.len() / 3 + 1);
        w.blocks.reserve(ids.len() / M + 1);
        w.ids.reserve(ids.len() + ids.len() / 2);
        while let Some((i, parent, depth)) = work.pop() {
            let r = if is_leaf(i) {
                w.push_leaf(nodes, vertices, ids, i, &mut scratch)
            } else {
                w.depth = w.depth.max(depth);
                let mut kids = [0usize; N];
                kids[0] = nodes[i].first as usize;
                kids[1] = nodes[i].first as usize + 1;
                let mut n = 2;
                while n < N {
                    let Some(j) = (0..n).filter(|&j| !is_leaf(kids[j])).max_by(|&a, &b| area(kids[a]).total_cmp(&area(kids[b])))
                    else {
                        break;
                    };
                    let c = kids[j];
                    kids.copy_within(j + 1..n, j + 2);
                    kids[j] = nodes[c].first as usize;
                    kids[j + 1] = nodes[c].first as usize + 1;
                    n += 1;
                }
                let index = w.nodes.len();
                w.nodes.push(WideNode::EMPTY);
                for (slot, &c) in kids[..n].iter().enumerate() {
                    for axis in 0..3 {
                        w.nodes[index].lo[axis][slot] = nodes[c].lo[axis];
                        w.nodes[index].hi[axis][slot] = nodes[c].hi[axis];
                    }
                    work.push((c, Some((index, slot)), depth + 1));
                }
                NodeRef { index: index as u32, count: 0 }
            };
            match parent {
                Some((p, slot)) => w.nodes[p].child[slot] = r,
                None => w.root = r,
            }
        }
        // Leaves whose sizes are not multiples of M take more blocks than the reservation, and
        // growing doubled it: give back the unused part (a large block's shrink is a remap).
        w.nodes.shrink_to_fit();
        w.blocks.shrink_to_fit();
        w.ids.shrink_to_fit();
        w
    }

    /// Appends the triangles under binary node `i` as one leaf (`scratch`: reused buffers).
    fn push_leaf(
        &mut self,
        nodes: &[BvhNode],
        vertices: &dyn Fn(u32) -> [Vec3; 3],
        ids: &[u32],
        i: usize,
        (slots, stack): &mut (Vec<usize>, Vec<usize>),
    ) -> NodeRef {
        let first = self.blocks.len();
        slots.clear();
        stack.clear();
        stack.push(i);
        while let Some(j) = stack.pop() {
            let n = nodes[j];
            if n.is_leaf() {
                slots.extend(n.first as usize..(n.first + n.count) as usize);
            } else {
                stack.push(n.first as usize + 1);
                stack.push(n.first as usize);
            }
        }
        for chunk in slots.chunks(M) {
            let mut block = Triangle4::default();
            for lane in 0..M {
                let s = chunk[lane.min(chunk.len() - 1)];
                for (j, p) in vertices(ids[s]).iter().enumerate() {
                    for axis in 0..3 {
                        block.v[j][axis][lane] = p[axis];
                    }
                }
                self.ids.push(if lane < chunk.len() { ids[s] } else { u32::MAX });
            }
            self.blocks.push(block);
        }
        NodeRef { index: first as u32, count: slots.len() as u32 }
    }

    pub fn is_empty(&self) -> bool {
        self.blocks.is_empty()
    }

    /// Longest a traversal stack can get: N − 1 entries per level, and one in flight.
    pub fn stack_size(&self) -> usize {
        (N - 1) * self.depth + 2
    }

    /// Closest hit along `ray` (local space) among the triangles under `root`, updating `best` when a
    /// hit wins under [`Hit::is_closer_than`]. Returns whether `best` changed. `root`'s own box is not
    /// tested (the caller has: it is the instance's box, or a child box a packet entered).
    #[inline]
    pub fn intersect_closest_from(&self, root: NodeRef, ray: &TraversalRay, instance: u32, best: &mut Hit, counts: &mut TraversalCounts) -> bool {
        if !ray.is_walkable() {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if has_leaf_pairs() {
            // SAFETY: the CPU has AVX and AVX2.
            return unsafe { self.closest_avx2(root, ray, instance, best, counts) };
        }
        // SAFETY: `Base` is part of the target's baseline instruction set.
        unsafe { self.closest::<Base, simd::scalar::Scalar, BaseNodes, false>(root, ray, instance, best, counts) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn closest_avx2(&self, root: NodeRef, ray: &TraversalRay, instance: u32, best: &mut Hit, counts: &mut TraversalCounts) -> bool {
        self.closest::<simd::sse::Sse, simd::avx2::Avx2, Whole<simd::avx2::Avx2>, true>(root, ray, instance, best, counts)
    }

    #[inline(always)]
    unsafe fn closest<B: Backend<4>, W: PairBackend, T: NodeTest, const PAIRS: bool>(
        &self,
        root: NodeRef,
        ray: &TraversalRay,
        instance: u32,
        best: &mut Hit,
        counts: &mut TraversalCounts,
    ) -> bool {
        if self.is_empty() {
            return false;
        }
        let lanes = RayLanes::<B, W, T>::new(ray);
        let mut out = TriangleHitLanes::<4>::default();
        let mut out8 = TriangleHitLanes::<8>::default();
        let mut found = false;
        // What the walk compares with, kept in step with `best.t` (changed only in `take_closer`):
        // the far limit of box tests and stack pops, and the bound a triangle hit must be below.
        let (mut cull, mut limit) = (cull_distance(best.t), best.t.next_up());
        let mut inline = MaybeUninit::<[Entry; INLINE_STACK]>::uninit();
        let mut heap = Vec::new();
        let stack = stack_ptr(&mut inline, &mut heap, self.stack_size());
        let mut sp = 0usize;
        let mut cur = root;
        loop {
            counts.nodes += 1;
            if cur.is_leaf() {
                counts.leaves += 1;
                let (mut b, mut left) = (cur.index as usize, cur.count as usize);
                while PAIRS && left > M {
                    let valid = 0xf | ((1u32 << (left - M).min(M)) - 1) << M;
                    counts.triangles += left.min(2 * M) as u32;
                    let hit = simd::intersect_triangle8::<W>(&lanes.pairs, lanes.k, &self.blocks[b], &self.blocks[b + 1], W::splat(limit), Some(&mut out8), valid);
                    for lane in bits(hit) {
                        found |= self.take_closer(b * M + lane, out8.t[lane], out8.u[lane], out8.v[lane], instance, best, (&mut cull, &mut limit));
                    }
                    b += 2;
                    left -= left.min(2 * M);
                }
                while left > 0 {
                    let valid = (1u32 << left.min(M)) - 1;
                    counts.triangles += left.min(M) as u32;
                    let hit = simd::intersect_triangle4::<B>(&lanes.triangles, lanes.k, &self.blocks[b], B::splat(limit), Some(&mut out), valid);
                    for lane in bits(hit) {
                        found |= self.take_closer(b * M + lane, out.t[lane], out.u[lane], out.v[lane], instance, best, (&mut cull, &mut limit));
                    }
                    b += 1;
                    left -= left.min(M);
                }
            } else {
                let node = &self.nodes[cur.index as usize];
                let (hit, t) = lanes.children(node, cull);
                if hit != 0 {
                    if hit.count_ones() == 1 {
                        cur = node.child[hit.trailing_zeros() as usize];
                        continue;
                    }
                    // Push the children hit, farthest deepest, then take the nearest off the top.
                    let base = sp;
                    for c in bits(hit) {
                        let e = Entry { node: node.child[c], t: t[c] };
                        let mut j = sp;
                        while j > base && (*stack.add(j - 1)).t < e.t {
                            stack.add(j).write(stack.add(j - 1).read());
                            j -= 1;
                        }
                        stack.add(j).write(e);
                        sp += 1;
                    }
                    debug_assert!(sp <= self.stack_size());
                    sp -= 1;
                    cur = stack.add(sp).read().node;
                    continue;
                }
            }
            // Next subtree the ray still enters before its best hit (the entry distance does not
            // depend on the far limit, so this drops exactly the boxes a re-test would cull).
            loop {
                if sp == 0 {
                    return found;
                }
                sp -= 1;
                let e = stack.add(sp).read();
                if e.t <= cull {
                    cur = e.node;
                    break;
                }
            }
        }
    }

    /// Makes the hit at `t` on slot `slot`'s triangle the best one if it is closer (ties:
    /// [`Hit::is_closer_than`]), and then sets the walk's cull distance and hit limit from its `t`;
    /// returns whether it did.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn take_closer(&self, slot: usize, t: f32, u: f32, v: f32, instance: u32, best: &mut Hit, (cull, limit): (&mut f32, &mut f32)) -> bool {
        let id = self.ids[slot];
        let closer = Hit::is_closer_than(t, instance, id, best);
        if closer {
            *best = Hit { t, instance, triangle: id, u, v };
            (*cull, *limit) = (cull_distance(t), t.next_up());
        }
        closer
    }

    /// Whether any triangle under `root` blocks `ray` for `t` in `(t_min, t_max)`; stops at the first
    /// one found. `root`'s own box is not tested. Children are visited in slot order: nearest first
    /// measured within noise (spheres1m, slivers).
    #[inline]
    pub fn occluded_from(&self, root: NodeRef, ray: &TraversalRay, counts: &mut TraversalCounts) -> bool {
        if !ray.is_walkable() {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if has_leaf_pairs() {
            // SAFETY: the CPU has AVX and AVX2.
            return unsafe { self.occluded_avx2(root, ray, counts) };
        }
        // SAFETY: as in `intersect_closest_from`.
        unsafe { self.occluded::<Base, simd::scalar::Scalar, BaseNodes, false>(root, ray, counts) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn occluded_avx2(&self, root: NodeRef, ray: &TraversalRay, counts: &mut TraversalCounts) -> bool {
        self.occluded::<simd::sse::Sse, simd::avx2::Avx2, Whole<simd::avx2::Avx2>, true>(root, ray, counts)
    }

    #[inline(always)]
    unsafe fn occluded<B: Backend<4>, W: PairBackend, T: NodeTest, const PAIRS: bool>(&self, root: NodeRef, ray: &TraversalRay, counts: &mut TraversalCounts) -> bool {
        if self.is_empty() {
            return false;
        }
        let lanes = RayLanes::<B, W, T>::new(ray);
        let mut inline = MaybeUninit::<[NodeRef; INLINE_STACK]>::uninit();
        let mut heap = Vec::new();
        let stack = stack_ptr(&mut inline, &mut heap, self.stack_size());
        let t_max = B::splat(ray.t_max);
        let t_max8 = W::splat(ray.t_max);
        stack.write(root);
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let cur = stack.add(sp).read();
            counts.nodes += 1;
            if cur.is_leaf() {
                counts.leaves += 1;
                let (mut b, mut left) = (cur.index as usize, cur.count as usize);
                while PAIRS && left > M {
                    let valid = 0xf | ((1u32 << (left - M).min(M)) - 1) << M;
                    counts.triangles += left.min(2 * M) as u32;
                    if simd::intersect_triangle8::<W>(&lanes.pairs, lanes.k, &self.blocks[b], &self.blocks[b + 1], t_max8, None, valid) != 0 {
                        return true;
                    }
                    b += 2;
                    left -= left.min(2 * M);
                }
                while left > 0 {
                    let valid = (1u32 << left.min(M)) - 1;
                    counts.triangles += left.min(M) as u32;
                    if simd::intersect_triangle4::<B>(&lanes.triangles, lanes.k, &self.blocks[b], t_max, None, valid) != 0 {
                        return true;
                    }
                    b += 1;
                    left -= left.min(M);
                }
            } else {
                let node = &self.nodes[cur.index as usize];
                let (hit, _) = lanes.children(node, ray.t_max);
                for c in bits(hit) {
                    stack.add(sp).write(node.child[c]);
                    sp += 1;
                }
                debug_assert!(sp <= self.stack_size());
            }
        }
        false
    }
}

/// Whether the single-ray walks test leaf blocks two at a time ([`simd::intersect_triangle8`], AVX2):
/// on x86-64 CPUs with AVX2 and the bit-manipulation instructions the kernels are compiled with,
/// detected at run time (`simd::avx2::available`; the packet width chosen with `--isa` does not
/// change it). A leaf of 5–8 triangles then costs one test instead of two.
///
/// Measured with `raylit profile-rays` on raylit's own dumped rays, single-ray path, 1 thread:
/// instructions executed (callgrind, exact) fell 19 % on slivers shadow rays and 19 % on its primary
/// rays, and 0–2 % on spheres100k, whose leaves seldom hold more than 4 triangles. Wall-clock rates,
/// best of three side-by-side rounds on a noisy machine: slivers shadow 0.71 → 0.74 Mrays/s, primary
/// 0.75 → 0.82, spheres100k within noise. Compiling the same walk with AVX2 enabled but without the
/// pairs (VEX encoding alone) measured no faster than SSE2.
#[inline(always)]
pub fn has_leaf_pairs() -> bool {
    #[cfg(target_arch = "x86_64")]
    return crate::accel::packet::simd::avx2::available();
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The kernels the single-ray walks run on this CPU, as reported by the profilers.
pub fn single_ray_kernels() -> &'static str {
    if has_leaf_pairs() {
        "avx2 nodes and leaf pairs, sse2 single blocks"
    } else if cfg!(target_arch = "x86_64") {
        "sse2"
    } else if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        "scalar"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::build_bvh::{build_blas, BuildPreset};
    use crate::accel::intersect::intersect_triangle;
    use crate::accel::ray::Ray;
    use crate::testing::rng::Rng;

    /// A soup of random triangles (some tiny, some long) in a unit cube.
    fn soup(n: usize, seed: u64) -> crate::scene::components::MeshData {
        let mut rng = Rng(seed);
        let mut positions = Vec::new();
        for _ in 0..n {
            let c = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let s = if rng.f32() < 0.2 { 0.5 } else { 0.05 };
            for _ in 0..3 {
                positions.push(c + rng.unit() * s);
            }
        }
        let indices = (0..positions.len() as u32).collect();
        crate::scene::components::MeshData { positions, indices, ..Default::default() }
    }

    #[test]
    fn collapse_keeps_every_triangle_once_and_bounds_its_children() {
        for preset in BuildPreset::ALL {
            let mesh = soup(700, 3);
            let blas = build_blas(&mesh, preset);
            let w = &blas.wide;
            let split = preset.params().pre_split;
            let mut seen = vec![0u32; mesh.triangle_count()];
            let mut largest_leaf = 0;
            let mut stack = vec![(w.root, Vec3::splat(f32::NEG_INFINITY), Vec3::splat(f32::INFINITY))];
            while let Some((r, lo, hi)) = stack.pop() {
                if r.is_leaf() {
                    largest_leaf = largest_leaf.max(r.count);
                    for (b, valid) in r.blocks() {
                        for lane in bits(valid) {
                            let id = w.ids[b * M + lane];
                            seen[id as usize] += 1;
                            let p = mesh.triangle(id as usize).map(|i| mesh.positions[i as usize]);
                            for (j, &v) in p.iter().enumerate() {
                                assert_eq!(w.blocks[b].vertex(j, lane), v);
                            }
                            // With pre-splits (the slow preset) a leaf bounds only its piece of a
                            // triangle; the triangle's own box must still overlap it.
                            let (tlo, thi) = (p[0].min(p[1]).min(p[2]), p[0].max(p[1]).max(p[2]));
                            let inside = tlo.cmpge(lo).all() && thi.cmple(hi).all();
                            let overlaps = tlo.cmple(hi).all() && thi.cmpge(lo).all();
                            assert!(if split { overlaps } else { inside }, "{preset:?}: triangle {id} outside its box");
                        }
                    }
                } else {
                    let node = &w.nodes[r.index as usize];
                    for c in 0..N {
                        if node.is_used(c) {
                            let (l, h) = node.bounds(c);
                            assert!(l.cmpge(lo).all() && h.cmple(hi).all(), "{preset:?}: child box outside its parent");
                            stack.push((node.child[c], l, h));
                        }
                    }
                }
            }
            assert!(seen.iter().all(|&s| s == 1 || split && s > 1), "{preset:?}: every triangle in one leaf (pre-split: at least one)");
            assert_eq!(blas.distinct_triangles, mesh.triangle_count(), "{preset:?}: pieces of a split triangle count once");
            assert_eq!(split, blas.triangle_ids.len() > mesh.triangle_count(), "{preset:?}: this soup has triangles worth splitting");
            assert!(w.depth < crate::accel::bvh::tree_depth(&blas.nodes));
            // Leaves are as large as raylit's leaf cost lets obvhs make them (more than two blocks
            // here), and never larger (the fastest preset collapses no leaves: blocks of up to M).
            let limit = if preset == BuildPreset::Fastest { M as u32 } else { crate::accel::build_bvh::LEAF_PRIMITIVES };
            assert!(largest_leaf <= limit, "{preset:?}: a leaf of {largest_leaf} triangles");
            if preset != BuildPreset::Fastest {
                assert!(largest_leaf > 2 * M as u32, "{preset:?}: largest leaf {largest_leaf} triangles");
            }
        }
    }

    #[test]
    fn single_rays_find_the_brute_force_hits_bit_for_bit() {
        let mesh = soup(2000, 11);
        let blas = build_blas(&mesh, BuildPreset::Medium);
        let tris: Vec<[Vec3; 3]> = (0..mesh.triangle_count()).map(|t| mesh.triangle(t).map(|i| mesh.positions[i as usize])).collect();
        let mut rng = Rng(5);
        let mut hits = 0;
        for i in 0..3000 {
            let o = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
            let d = match i % 5 {
                0 => Vec3::X,
                1 => Vec3::new(0.0, -1.0, 1e-20),
                _ => rng.unit(),
            };
            let t_max = if i % 3 == 0 { rng.range(0.1, 3.0) } else { f32::INFINITY };
            let ray = TraversalRay::new(&Ray::new(o, d, 0.0, t_max));
            let mut want = Hit { t: t_max, ..Hit::MISS };
            for (id, t) in tris.iter().enumerate() {
                if let Some(h) = intersect_triangle(&ray, t[0], t[1], t[2], want.t.next_up()) {
                    if Hit::is_closer_than(h.t, 0, id as u32, &want) {
                        want = Hit { t: h.t, instance: 0, triangle: id as u32, u: h.u, v: h.v };
                    }
                }
            }
            let mut got = Hit { t: t_max, ..Hit::MISS };
            let mut counts = TraversalCounts::default();
            blas.wide.intersect_closest_from(blas.wide.root, &ray, 0, &mut got, &mut counts);
            assert_eq!(
                (got.triangle, got.t.to_bits(), got.u.to_bits(), got.v.to_bits()),
                (want.triangle, want.t.to_bits(), want.u.to_bits(), want.v.to_bits()),
                "ray {i}"
            );
            let blocked = blas.wide.occluded_from(blas.wide.root, &ray, &mut counts);
            assert_eq!(blocked, want.is_hit(), "ray {i} occlusion");
            hits += want.is_hit() as u32;
        }
        assert!(hits > 500 && hits < 2900, "a test with both hits and misses: {hits}");
    }

    /// One walk of both queries: (closest hit, its counts, occluded, its counts).
    type Walked = ((u32, u32, u32, u32), TraversalCounts, bool, TraversalCounts);

    #[inline(always)]
    unsafe fn walk<B: Backend<4>, W: PairBackend, T: NodeTest, const PAIRS: bool>(w: &WideBvh, ray: &TraversalRay) -> Walked {
        let (mut best, mut c, mut o) = (Hit { t: ray.t_max, ..Hit::MISS }, TraversalCounts::default(), TraversalCounts::default());
        w.closest::<B, W, T, PAIRS>(w.root, ray, 0, &mut best, &mut c);
        let blocked = w.occluded::<B, W, T, PAIRS>(w.root, ray, &mut o);
        ((best.triangle, best.t.to_bits(), best.u.to_bits(), best.v.to_bits()), c, blocked, o)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
    unsafe fn walk_avx2(w: &WideBvh, ray: &TraversalRay) -> Walked {
        walk::<simd::sse::Sse, simd::avx2::Avx2, Whole<simd::avx2::Avx2>, true>(w, ray)
    }

    /// A walk with leaf pairs against one without: the same answers and the same work, except that an
    /// occlusion walk which stops in the first block of a pair has tested the second block too.
    fn same_but_occlusion_tests(pairs: Walked, single: Walked, i: usize) {
        assert_eq!((pairs.0, pairs.1, pairs.2), (single.0, single.1, single.2), "ray {i}: pairs");
        let (p, s) = (pairs.3, single.3);
        assert_eq!((p.nodes, p.leaves), (s.nodes, s.leaves), "ray {i}: pairs");
        assert!(p.triangles >= s.triangles && p.triangles <= s.triangles + M as u32, "ray {i}: {p:?} against {s:?}");
    }

    /// The single-ray walks on every backend, with and without leaf pairs, find the same hits and
    /// count the same work, on a tree whose leaves often hold 5–8 triangles (so pairs are tested).
    #[test]
    fn every_single_ray_kernel_walks_the_same_way() {
        // The soup, and crossing needles 2 long and 0.002 wide (as in the peers' slivers scene).
        let mut mesh = soup(500, 2);
        let mut rng = Rng(3);
        for _ in 0..300 {
            let (a, d) = (Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)), rng.unit());
            let n = mesh.positions.len() as u32;
            mesh.positions.extend([a, a + d * 2.0, a + d.any_orthonormal_vector() * 0.002]);
            mesh.indices.extend([n, n + 1, n + 2]);
        }
        let blas = build_blas(&mesh, BuildPreset::Medium);
        let w = &blas.wide;
        let big = w.nodes.iter().flat_map(|n| n.child).filter(|c| c.count as usize > M).count();
        assert!(big > 30, "leaves of more than one block: {big}");
        let mut rng = Rng(8);
        let (mut hits, mut blocked) = (0, 0);
        for i in 0..1000 {
            let o = Vec3::new(rng.range(-2.0, 2.0), rng.range(-2.0, 2.0), rng.range(-2.0, 2.0));
            let t_max = if i % 2 == 0 { f32::INFINITY } else { rng.range(0.1, 2.0) };
            let aim = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
            let d = if i % 3 == 0 { rng.unit() } else { (aim - o).normalize() };
            let ray = TraversalRay::new(&Ray::new(o, d, 0.0, t_max));
            let want = unsafe { walk::<simd::scalar::Scalar, simd::scalar::Scalar, Whole<simd::scalar::Scalar>, false>(w, &ray) };
            assert_eq!(unsafe { walk::<Base, simd::scalar::Scalar, BaseNodes, false>(w, &ray) }, want, "ray {i}: 4-lane baseline");
            let pairs = unsafe { walk::<simd::scalar::Scalar, simd::scalar::Scalar, Whole<simd::scalar::Scalar>, true>(w, &ray) };
            same_but_occlusion_tests(pairs, want, i);
            #[cfg(target_arch = "x86_64")]
            if has_leaf_pairs() {
                assert_eq!(unsafe { walk_avx2(w, &ray) }, pairs, "ray {i}: AVX2 pairs against scalar pairs");
            }
            hits += (want.0 .0 != u32::MAX) as u32;
            blocked += want.2 as u32;
        }
        assert_eq!(hits, blocked, "a closest hit below t_max exactly when occluded");
        assert!(hits > 200 && hits < 900, "both hits and misses: {hits}");
    }
}
