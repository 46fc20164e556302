//! The packet traversal of the two-level BVH, written once over a [`Backend`] and instantiated per
//! instruction set in [`super`] (Embree's split of algorithm and instantiation).
//!
//! A packet walks the tree together: each node's box is tested against all active lanes at once, and
//! the lanes whose test passes form the mask the node's subtree is traversed with; a leaf's triangles
//! are tested across those lanes (or, when few lanes reach it, a group of K / 4 lanes against 4
//! triangles at a time). When fewer than `fallback_below` lanes remain active at a node, the
//! packet hands them to the single-ray traversal for that subtree ("hybrid" traversal, as Embree's
//! `bvh_intersector_hybrid`). Lanes whose rays cannot be fed to the kernels (see
//! [`simd::prepare_rays`]) are traced by the single-ray code from the start.
//!
//! The bottom levels are the N-wide trees of [`crate::accel::wide_bvh`]: each of a node's children is tested
//! against all the lanes, and the single-ray fallback starts at any node of the same tree.
//!
//! Order of visits: the top level pops left before right, like [`SceneBvh::intersect`]; a bottom-level
//! node's children are visited nearest first for the packet's first lane (closest hit) or in slot
//! order (occlusion). The result never depends on that order (see [`crate::accel::bvh::CULL_PAD`]): packet
//! hits equal single-ray hits.

use crate::accel::bvh::{cull_distance, SceneBvh};
use crate::accel::wide_bvh::{NodeRef, WideBvh, WideNode, N};
use crate::stats::{PacketStats, TraversalCounts, TraversalCounts64};
use crate::accel::intersect::BoxRay;
use crate::accel::ray::Hit;

use super::simd::{
    self, intersect_box_lanes, Backend, PreparedRays, TriangleHitLanes,
};
use super::{HitPacket, Mask, RayPacket};

/// Iterates over the set bits of a mask, lowest first.
#[inline(always)]
pub fn lanes(mut mask: Mask) -> impl Iterator<Item = usize> {
    std::iter::from_fn(move || {
        if mask == 0 {
            return None;
        }
        let i = mask.trailing_zeros() as usize;
        mask &= mask - 1;
        Some(i)
    })
}

/// A packet's set-up for box tests: origins, reciprocal directions, the box-test form, its lanes.
type BoxSetup<F> = ([F; 3], [F; 3], simd::BoxRays<F>, Mask);

/// Scratch space and counters of one thread's packet tracing (reused across packets).
///
/// The counters are kept only by the counting instances of the walks (`COUNT = true`); the others
/// leave them at zero and spend nothing on them. Measured (callgrind, `profile-rays` on raylit's
/// dumped slivers shadow rays, AVX2, K = 8): keeping `stats` and `totals` in every walk cost 6.5 % of
/// the packet instructions of a timed pass (3.65 → 3.41 ·10⁹; the counting pass is unchanged).
pub struct Traversal<const K: usize> {
    pub stats: PacketStats,
    /// Node visits, leaves and triangle tests summed over all lanes (single-ray fallbacks included).
    pub totals: TraversalCounts64,
    /// Per-lane counters of the current packet (filled when counting is on).
    pub lane_counts: [TraversalCounts; K],
    /// The fallback threshold and whether leaves are tested in groups.
    pub tuning: super::Tuning,
    fell_back: bool,
    tlas_stack: Vec<(u32, Mask)>,
    blas_stack: Vec<(NodeRef, Mask)>,
    blas_t_near: Vec<[f32; K]>,
    triangle_hits: TriangleHitLanes<K>,
}

impl<const K: usize> Traversal<K> {
    pub fn new(scene: &SceneBvh, tuning: super::Tuning) -> Self {
        // At least the root's entry: the stacks grow when a tree needs more.
        let blas_stack = scene.blas_stack.max(2);
        Self {
            stats: PacketStats { lanes: K as u32, ..Default::default() },
            totals: TraversalCounts64::default(),
            lane_counts: [TraversalCounts::default(); K],
            tuning,
            fell_back: false,
            tlas_stack: Vec::with_capacity(2 * scene.tlas_depth + 2),
            blas_stack: vec![(NodeRef::default(), 0); blas_stack],
            blas_t_near: vec![[0.0; K]; blas_stack],
            triangle_hits: TriangleHitLanes::default(),
        }
    }

    #[inline(always)]
    fn count_nodes<const COUNT: bool>(&mut self, mask: Mask) {
        if !COUNT {
            return;
        }
        self.stats.node_visits += 1;
        self.stats.node_active_lanes += mask.count_ones() as u64;
        self.totals.nodes += mask.count_ones() as u64;
        for i in lanes(mask) {
            self.lane_counts[i].nodes += 1;
        }
    }

    #[inline(always)]
    fn count_leaf<const COUNT: bool>(&mut self, mask: Mask) {
        if !COUNT {
            return;
        }
        self.totals.leaves += mask.count_ones() as u64;
        for i in lanes(mask) {
            self.lane_counts[i].leaves += 1;
        }
    }

    #[inline(always)]
    fn count_triangle<const COUNT: bool>(&mut self, mask: Mask) {
        if !COUNT {
            return;
        }
        self.stats.triangle_tests += 1;
        self.stats.triangle_active_lanes += mask.count_ones() as u64;
        self.totals.triangles += mask.count_ones() as u64;
        for i in lanes(mask) {
            self.lane_counts[i].triangles += 1;
        }
    }

    /// One grouped triangle test ([`simd::intersect_block_grouped`]) of the (lane, triangle) pairs in
    /// `pairs` (per-lane counts are added by the caller, who knows the lanes).
    #[inline(always)]
    fn count_triangle_pairs<const COUNT: bool>(&mut self, pairs: Mask) {
        if !COUNT {
            return;
        }
        self.stats.triangle_tests += 1;
        self.stats.triangle_active_lanes += pairs.count_ones() as u64;
        self.totals.triangles += pairs.count_ones() as u64;
    }

    /// Counters of lane `i`'s single-ray work.
    #[inline(always)]
    fn add_single<const COUNT: bool>(&mut self, i: usize, c: TraversalCounts) {
        if !COUNT {
            return;
        }
        self.totals += c;
        self.stats.single_walks += 1;
        self.stats.single_nodes += c.nodes as u64;
        self.lane_counts[i] += c;
    }

    #[inline(always)]
    fn below_threshold(&self, mask: Mask) -> bool {
        mask.count_ones() < self.tuning.fallback_below
    }
}

/// The best hit of each lane so far, with the two limits derived from it.
struct Closest<const K: usize> {
    hits: HitPacket<K>,
    /// `t.next_up()`: a triangle is accepted when its `t` is below (ties go to the tie rule).
    t_limit: [f32; K],
    /// [`cull_distance`]`(t)`: boxes entered beyond it are culled.
    t_cull: [f32; K],
}

impl<const K: usize> Closest<K> {
    /// Every lane a miss: lanes of `traced` with the ray's `t_max` as their limit (what
    /// `set(i, Hit { t: t_max[i], ..Hit::MISS })` gives), the others at `t = ∞`.
    #[inline(always)]
    fn new(t_max: &[f32; K], traced: Mask) -> Self {
        debug_assert_eq!((Hit::MISS.t.next_up(), cull_distance(Hit::MISS.t)), (f32::INFINITY, f32::INFINITY));
        let mut s = Self { hits: HitPacket::default(), t_limit: [f32::INFINITY; K], t_cull: [f32::INFINITY; K] };
        for i in lanes(traced) {
            let t = t_max[i];
            s.hits.t[i] = t;
            s.t_limit[i] = t.next_up();
            s.t_cull[i] = cull_distance(t);
        }
        s
    }

    #[inline(always)]
    fn get(&self, i: usize) -> Hit {
        self.hits.get(i)
    }

    #[inline(always)]
    fn set(&mut self, i: usize, h: Hit) {
        self.hits.set(i, h);
        self.t_limit[i] = h.t.next_up();
        self.t_cull[i] = cull_distance(h.t);
    }
}

#[inline(always)]
unsafe fn load3<B: Backend<K>, const K: usize>(a: &[f32; K], b: &[f32; K], c: &[f32; K]) -> [B::F; 3] {
    [B::load(a), B::load(b), B::load(c)]
}

/// How a packet's lanes are traced, decided once for both queries: untraceable lanes in neither mask
/// (they miss), lanes whose set-up values are not finite traced one at a time (`single`), the rest by
/// the packet kernels with the top level's box-test values (`prepared`, `None` when no lane is left).
struct LaneSplit<B: Backend<K>, const K: usize> {
    /// Every lane the packet kernels start with (before set-up dropped any to `single`).
    packet: Mask,
    single: Mask,
    prepared: Option<BoxSetup<B::F>>,
}

#[inline(always)]
unsafe fn split_lanes<B: Backend<K>, const K: usize>(scene: &SceneBvh, rays: &RayPacket<K>, mask: Mask) -> LaneSplit<B, K> {
    let mut split = LaneSplit { packet: 0, single: 0, prepared: None };
    if scene.tlas.is_empty() || mask == 0 {
        return split;
    }
    let origin = load3::<B, K>(&rays.ox, &rays.oy, &rays.oz);
    let direction = load3::<B, K>(&rays.dx, &rays.dy, &rays.dz);
    let t_min = B::load(&rays.t_min);
    // Ray::is_traceable excludes a NaN t_max, so no lane is left for the single-ray code here.
    let packet = simd::traceable_lanes::<B, K>(origin, direction, t_min, B::load(&rays.t_max), mask);
    split.packet = packet;
    if packet != 0 {
        let (top, good) = simd::prepare_box_rays::<B, K>(origin, direction, t_min, packet);
        split.single = packet & !good;
        if good != 0 {
            split.prepared = Some((origin, direction, top, good));
        }
    }
    split
}

/// Closest hits of the lanes of `mask`: writes those lanes of `out` (misses as [`Hit::MISS`]) and leaves
/// the others untouched. Identical, lane by lane, to [`SceneBvh::intersect`].
#[inline(always)]
pub unsafe fn intersect_packet<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    rays: &RayPacket<K>,
    out: &mut HitPacket<K>,
    tr: &mut Traversal<K>,
    mask: Mask,
) {
    tr.fell_back = false;
    if COUNT {
        tr.stats.packets += 1;
        tr.lane_counts = [TraversalCounts::default(); K];
    }
    let split = split_lanes::<B, K>(scene, rays, mask);
    let mut best = Closest::<K>::new(&rays.t_max, split.packet | split.single);
    let single = split.single;
    if let Some((origin, direction, top, packet)) = split.prepared {
        tlas_closest::<B, K, COUNT>(scene, rays, origin, direction, &top, &mut best, tr, packet);
    }
    for i in lanes(single) {
        let mut c = TraversalCounts::default();
        let h = scene.intersect(&rays.ray(i), &mut c);
        best.set(i, h);
        tr.add_single::<COUNT>(i, c);
    }
    for i in lanes(mask) {
        let mut h = best.get(i);
        if !h.is_hit() {
            h = Hit::MISS;
        }
        out.set(i, h);
    }
    if COUNT && tr.fell_back {
        tr.stats.fallbacks += 1;
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn tlas_closest<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    rays: &RayPacket<K>,
    origin: [B::F; 3],
    direction: [B::F; 3],
    top: &simd::BoxRays<B::F>,
    best: &mut Closest<K>,
    tr: &mut Traversal<K>,
    mask: Mask,
) {
    let mut stack = std::mem::take(&mut tr.tlas_stack);
    stack.clear();
    stack.push((0, mask));
    while let Some((node, m)) = stack.pop() {
        if tr.below_threshold(m) {
            tr.fell_back = true;
            for i in lanes(m) {
                let ray = rays.ray(i);
                let mut h = best.get(i);
                let mut c = TraversalCounts::default();
                scene.intersect_from(node as usize, &ray, &BoxRay::new(&ray), &mut h, &mut c);
                best.set(i, h);
                tr.add_single::<COUNT>(i, c);
            }
            continue;
        }
        tr.count_nodes::<COUNT>(m);
        let n = &scene.tlas[node as usize];
        let (hit, _) = intersect_box_lanes::<B, K>(top, n.lo, n.hi, B::load(&best.t_cull), m);
        if hit == 0 {
            continue;
        }
        if !n.is_leaf() {
            stack.push((n.first + 1, hit));
            stack.push((n.first, hit));
            continue;
        }
        for slot in n.first..n.first + n.count {
            let id = scene.tlas_instances[slot as usize];
            let inst = &scene.instances[id as usize];
            let lo = simd::transform_lanes::<B, K>(&inst.local_from_render, origin, true);
            let ld = simd::transform_lanes::<B, K>(&inst.local_from_render, direction, false);
            let (local, good) = simd::prepare_rays::<B, K>(lo, ld, top.t_min, hit);
            let mut single = hit & !good;
            let mut packet = hit & good;
            if packet != 0 && tr.below_threshold(packet) {
                single |= packet;
                packet = 0;
                tr.fell_back = true;
            }
            for i in lanes(single) {
                let ray = rays.ray(i);
                let mut h = best.get(i);
                let lray = scene.local_ray(inst, &ray, h.t);
                let mut c = TraversalCounts::default();
                inst.blas.intersect_closest(&lray, id, &mut h, &mut c);
                best.set(i, h);
                tr.add_single::<COUNT>(i, c);
            }
            if packet != 0 {
                blas_closest::<B, K, COUNT>(scene, inst, id, rays, &local, best, tr, packet);
            }
        }
    }
    tr.tlas_stack = stack;
}

/// The children of a wide node that some lane of `m` enters before `t_max`: up to N (child, lanes,
/// entry distances), in slot order; returns how many. Starts loading each of them: on spheres1m
/// (1M triangles, 48 MB of nodes and blocks) this made packets 7–8% faster, primary and shadow; the
/// same prefetch in the single-ray walk measured within noise, so that walk does without.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn enter_children<B: Backend<K>, const K: usize>(
    wide: &WideBvh,
    boxes: &simd::BoxRays<B::F>,
    planes: Option<([usize; 3], [usize; 3])>,
    node: &WideNode,
    t_max: B::F,
    m: Mask,
    out: &mut [(NodeRef, Mask, B::F); N],
) -> usize {
    let mut n = 0;
    for c in 0..N {
        if !node.is_used(c) {
            continue;
        }
        let (hit, t) = child_box::<B, K>(boxes, planes, node, c, t_max, m);
        if hit != 0 {
            wide.prefetch(node.child[c]);
            out[n] = (node.child[c], hit, t);
            n += 1;
        }
    }
    n
}

/// The lanes of `m` that enter child `c`'s box before `t_max`, and their entry distances. With the
/// lanes' direction signs known (`planes`, [`WideNode::plane_offsets`]) each plane is loaded in the
/// order the rays meet it: [`intersect_box_lanes`]'s result without its selects.
#[inline(always)]
unsafe fn child_box<B: Backend<K>, const K: usize>(
    boxes: &simd::BoxRays<B::F>,
    planes: Option<([usize; 3], [usize; 3])>,
    node: &WideNode,
    c: usize,
    t_max: B::F,
    m: Mask,
) -> (Mask, B::F) {
    match planes {
        Some((near, far)) => {
            let near = [B::splat(node.row(near[0])[c]), B::splat(node.row(near[1])[c]), B::splat(node.row(near[2])[c])];
            let far = [B::splat(node.row(far[0])[c]), B::splat(node.row(far[1])[c]), B::splat(node.row(far[2])[c])];
            simd::slab_ordered::<B, K>(boxes, near, far, t_max, m)
        }
        None => {
            let (lo, hi) = node.bounds(c);
            intersect_box_lanes::<B, K>(boxes, lo, hi, t_max, m)
        }
    }
}

/// Sorts the first `n` entered children nearest first for the first lane of `m` (the lanes of a packet
/// are neighbouring rays); children that lane misses go after the ones it enters, in slot order.
/// Measured against slot order (1T, primary packets): spheres1m 6.99 → 8.28 Mrays/s, spheres100k
/// 12.01 → 13.68, but slivers 2.08 → 1.92 (its needle boxes overlap, so order saves few visits: 81.5 →
/// 73.2 nodes per ray, and the key costs more than that). Sorting indices instead of entries: no gain.
/// Ordering by direction sign alone (children sorted by centre along their widest axis when the tree
/// is collapsed, visited backwards where the first lane runs towards −axis): spheres1m 8.33 → 7.30,
/// spheres100k 13.89 → 12.93, slivers 1.90 → 1.95 (noise).
#[inline(always)]
unsafe fn order_children<B: Backend<K>, const K: usize>(kids: &mut [(NodeRef, Mask, B::F); N], n: usize, m: Mask) {
    let first = m.trailing_zeros();
    let mut key = [f32::INFINITY; N];
    let mut tmp = [0f32; K];
    for (j, &(_, hit, t)) in kids[..n].iter().enumerate() {
        if hit >> first & 1 != 0 {
            B::store(&mut tmp, t);
            key[j] = tmp[first as usize];
        }
    }
    for j in 1..n {
        let mut i = j;
        while i > 0 && key[i - 1] > key[i] {
            key.swap(i - 1, i);
            kids.swap(i - 1, i);
            i -= 1;
        }
    }
}

/// Tests the K lanes of `m` against the triangles of a leaf, block by block, below the per-lane
/// limits `t_max`, in one of two ways per block:
/// - each triangle against all the lanes at once (one test per triangle);
/// - when the lanes are few (fewer groups of K / 4 lanes than the block has triangles) and share their
///   shear axes, each group of K / 4 lanes against the block's 4 triangles at once
///   ([`simd::intersect_block_grouped`]: one test per group).
///
/// Both give each (lane, triangle) pair the same operations, so which one runs never changes a hit.
/// Measured side by side (`raylit profile --no-grouped-leaves`, 1 thread, AVX-512, packet Mrays/s
/// primary / shadow): spheres1m 7.76 → 8.01 / 6.43 → 6.92 (and 8.04 → 8.09 / 6.65 → 6.98), slivers
/// 1.82 → 1.91 / 1.32 → 1.44 (1.89 → 1.88 / 1.34 → 1.38), spheres100k within noise (13.1–13.3 /
/// 12.3–12.6 either way). The first version built the lane permutation in scalar code and was 4–7 %
/// slower than per-triangle tests: the lane compress of [`Backend::group_index`] is what made it pay.
/// Triangle-lane utilisation goes from 31 % to 66 % on spheres1m, so the triangle tests were not most
/// of the time there.
/// - `ANY` (occlusion): a lane stops at its first hit; returns the lanes hit.
/// - otherwise (closest hit): `best` = (the lanes' best hits, instance) is updated under
///   [`Hit::is_closer_than`], and the limits narrow as hits are found; returns 0. Within a grouped
///   test each lane's limit is the one it had before the block, and its hits are taken in triangle
///   order, which ends in the same best hit as narrowing after each triangle.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn leaf_triangles<B: Backend<K>, const K: usize, const COUNT: bool, const ANY: bool>(
    wide: &WideBvh,
    leaf: NodeRef,
    rays: &simd::TriangleRays<B, K>,
    t_max: &[f32; K],
    tr: &mut Traversal<K>,
    best: Option<(&mut Closest<K>, u32)>,
    mut m: Mask,
) -> Mask {
    let mut blocked = 0;
    let mut best = best;
    let mut limit = B::load(t_max);
    let per_group = K / 4;
    let uniform = match rays.axes {
        simd::Axes::Uniform(k) if K >= 8 && K.is_multiple_of(4) && tr.tuning.grouped_leaves => Some(k),
        _ => None,
    };
    for (b, valid) in leaf.blocks() {
        let block = &wide.blocks[b];
        let n = m.count_ones() as usize;
        let groups = n.div_ceil(per_group.max(1));
        if let Some(k) = uniform.filter(|_| groups < valid.count_ones() as usize) {
            let repeated = (valid * 0x1111_1111) & if K >= 32 { u32::MAX } else { (1 << K) - 1 };
            for g in 0..groups {
                let rays_here = (n - g * per_group).min(per_group);
                let pairs = repeated & ((1u32 << (4 * rays_here)) - 1);
                tr.count_triangle_pairs::<COUNT>(pairs);
                let out = if ANY { None } else { Some(&mut tr.triangle_hits) };
                let hit = simd::intersect_block_grouped::<B, K>(rays, k, block, limit, B::group_index(m, g), out, pairs);
                if COUNT {
                    for j in 0..rays_here {
                        tr.lane_counts[nth_lane(m, g * per_group + j)].triangles += valid.count_ones();
                    }
                }
                if hit == 0 {
                    continue;
                }
                // A pair's lane is looked up only when it hits (hits are rare beside tests): listing
                // each group's lanes up front measured 4–8 % slower in two side-by-side pairs on
                // spheres1m and slivers (on a noisy machine).
                for i in lanes(hit) {
                    let lane = nth_lane(m, g * per_group + i / 4);
                    if ANY {
                        blocked |= 1 << lane;
                    } else if let Some((best, instance)) = best.as_mut() {
                        let id = wide.ids[b * crate::accel::wide_bvh::M + i % 4];
                        let (t, u, v) = (tr.triangle_hits.t[i], tr.triangle_hits.u[i], tr.triangle_hits.v[i]);
                        if Hit::is_closer_than(t, *instance, id, &best.hits.get(lane)) {
                            best.set(lane, Hit { t, instance: *instance, triangle: id, u, v });
                        }
                    }
                }
            }
            if ANY {
                m &= !blocked;
                if m == 0 {
                    return blocked;
                }
            } else if let Some((best, _)) = best.as_ref() {
                limit = B::load(&best.t_limit);
            }
            continue;
        }
        for lane in lanes(valid) {
            tr.count_triangle::<COUNT>(m);
            let out = if ANY { None } else { Some(&mut tr.triangle_hits) };
            let hit = simd::intersect_block_triangle_lanes::<B, K>(rays, block, lane, limit, out, m);
            if hit == 0 {
                continue;
            }
            if ANY {
                blocked |= hit;
                m &= !hit;
                if m == 0 {
                    return blocked;
                }
            } else if let Some((best, instance)) = best.as_mut() {
                let id = wide.ids[b * crate::accel::wide_bvh::M + lane];
                for i in lanes(hit) {
                    let (t, u, v) = (tr.triangle_hits.t[i], tr.triangle_hits.u[i], tr.triangle_hits.v[i]);
                    if Hit::is_closer_than(t, *instance, id, &best.hits.get(i)) {
                        best.set(i, Hit { t, instance: *instance, triangle: id, u, v });
                    }
                }
                limit = B::load(&best.t_limit);
            }
        }
    }
    blocked
}

/// The lane of the `n`-th set bit of `mask` (counting from 0).
#[inline(always)]
fn nth_lane(mut mask: Mask, n: usize) -> usize {
    for _ in 0..n {
        mask &= mask - 1;
    }
    mask.trailing_zeros() as usize
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn blas_closest<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    inst: &crate::accel::bvh::Instance,
    instance: u32,
    rays: &RayPacket<K>,
    local: &PreparedRays<B, K>,
    best: &mut Closest<K>,
    tr: &mut Traversal<K>,
    mask: Mask,
) {
    let wide: &WideBvh = &inst.blas.wide;
    if wide.is_empty() {
        return;
    }
    let planes = local.boxes.signs.map(WideNode::plane_offsets);
    let mut sp = 0usize;
    let mut node = wide.root;
    let mut m = mask;
    let mut t_cull = B::load(&best.t_cull);
    let mut kids = [(NodeRef::default(), 0, B::splat(0.0)); N];
    'outer: loop {
        if tr.below_threshold(m) {
            tr.fell_back = true;
            for i in lanes(m) {
                let ray = rays.ray(i);
                let mut h = best.get(i);
                let lray = scene.local_ray(inst, &ray, h.t);
                let mut c = TraversalCounts::default();
                wide.intersect_closest_from(node, &lray, instance, &mut h, &mut c);
                best.set(i, h);
                tr.add_single::<COUNT>(i, c);
            }
            t_cull = B::load(&best.t_cull);
        } else {
            tr.count_nodes::<COUNT>(m);
            if node.is_leaf() {
                tr.count_leaf::<COUNT>(m);
                let t_limit = best.t_limit;
                leaf_triangles::<B, K, COUNT, false>(wide, node, &local.triangles, &t_limit, tr, Some((best, instance)), m);
                t_cull = B::load(&best.t_cull);
            } else {
                let n = enter_children::<B, K>(wide, &local.boxes, planes, &wide.nodes[node.index as usize], t_cull, m, &mut kids);
                if n > 0 {
                    order_children::<B, K>(&mut kids, n, m);
                    for j in (1..n).rev() {
                        if sp == tr.blas_stack.len() {
                            tr.blas_stack.push((NodeRef::default(), 0));
                            tr.blas_t_near.push([0.0; K]);
                        }
                        tr.blas_stack[sp] = (kids[j].0, kids[j].1);
                        B::store(&mut tr.blas_t_near[sp], kids[j].2);
                        sp += 1;
                    }
                    node = kids[0].0;
                    m = kids[0].1;
                    continue;
                }
            }
        }
        // Pop the next subtree that some lane still enters before its best hit.
        while sp > 0 {
            sp -= 1;
            let (n, mm) = tr.blas_stack[sp];
            let alive = mm & B::bits(B::le(B::load(&tr.blas_t_near[sp]), t_cull));
            if alive != 0 {
                node = n;
                m = alive;
                continue 'outer;
            }
        }
        return;
    }
}

/// Occlusion of the lanes of `mask`: returns the lanes that something blocks (a subset of `mask`).
/// Any-hit: a lane stops at the first blocker it finds. Identical, lane by lane, to
/// [`SceneBvh::occluded`].
///
/// Tried and dropped: testing each packet first against the triangle that last blocked a shadow ray
/// of the stream (an occluder cache): +1.5 % on slivers, +3 % on the sphere scenes, within noise.
#[inline(always)]
pub unsafe fn occluded_packet<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    rays: &RayPacket<K>,
    tr: &mut Traversal<K>,
    mask: Mask,
) -> Mask {
    tr.fell_back = false;
    if COUNT {
        tr.stats.packets += 1;
        tr.lane_counts = [TraversalCounts::default(); K];
    }
    let mut occluded = 0;
    let split = split_lanes::<B, K>(scene, rays, mask);
    let single = split.single;
    if let Some((origin, direction, top, packet)) = split.prepared {
        occluded |= tlas_occluded::<B, K, COUNT>(scene, rays, origin, direction, &top, tr, packet);
    }
    for i in lanes(single) {
        let mut c = TraversalCounts::default();
        if scene.occluded(&rays.ray(i), &mut c) {
            occluded |= 1 << i;
        }
        tr.add_single::<COUNT>(i, c);
    }
    if COUNT && tr.fell_back {
        tr.stats.fallbacks += 1;
    }
    occluded
}

#[inline(always)]
unsafe fn tlas_occluded<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    rays: &RayPacket<K>,
    origin: [B::F; 3],
    direction: [B::F; 3],
    top: &simd::BoxRays<B::F>,
    tr: &mut Traversal<K>,
    mask: Mask,
) -> Mask {
    let t_max = B::load(&rays.t_max);
    let mut alive = mask;
    let mut stack = std::mem::take(&mut tr.tlas_stack);
    stack.clear();
    stack.push((0, mask));
    while let Some((node, m)) = stack.pop() {
        let m = m & alive;
        if m == 0 {
            continue;
        }
        if tr.below_threshold(m) {
            tr.fell_back = true;
            for i in lanes(m) {
                let ray = rays.ray(i);
                let mut c = TraversalCounts::default();
                if scene.occluded_from(node as usize, &ray, &BoxRay::new(&ray), &mut c) {
                    alive &= !(1 << i);
                }
                tr.add_single::<COUNT>(i, c);
            }
            continue;
        }
        tr.count_nodes::<COUNT>(m);
        let n = &scene.tlas[node as usize];
        let (hit, _) = intersect_box_lanes::<B, K>(top, n.lo, n.hi, t_max, m);
        if hit == 0 {
            continue;
        }
        if !n.is_leaf() {
            stack.push((n.first + 1, hit));
            stack.push((n.first, hit));
            continue;
        }
        for slot in n.first..n.first + n.count {
            let hit = hit & alive;
            if hit == 0 {
                break;
            }
            let inst = &scene.instances[scene.tlas_instances[slot as usize] as usize];
            let lo = simd::transform_lanes::<B, K>(&inst.local_from_render, origin, true);
            let ld = simd::transform_lanes::<B, K>(&inst.local_from_render, direction, false);
            let (local, good) = simd::prepare_rays::<B, K>(lo, ld, top.t_min, hit);
            let mut single = hit & !good;
            let mut packet = hit & good;
            if packet != 0 && tr.below_threshold(packet) {
                single |= packet;
                packet = 0;
                tr.fell_back = true;
            }
            for i in lanes(single) {
                let ray = rays.ray(i);
                let lray = scene.local_ray(inst, &ray, ray.t_max);
                let mut c = TraversalCounts::default();
                if inst.blas.occluded(&lray, &mut c) {
                    alive &= !(1 << i);
                }
                tr.add_single::<COUNT>(i, c);
            }
            if packet != 0 {
                alive &= !blas_occluded::<B, K, COUNT>(scene, inst, rays, &local, t_max, tr, packet);
            }
        }
        if alive == 0 {
            break;
        }
    }
    tr.tlas_stack = stack;
    mask & !alive
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn blas_occluded<B: Backend<K>, const K: usize, const COUNT: bool>(
    scene: &SceneBvh,
    inst: &crate::accel::bvh::Instance,
    rays: &RayPacket<K>,
    local: &PreparedRays<B, K>,
    t_max: B::F,
    tr: &mut Traversal<K>,
    mask: Mask,
) -> Mask {
    let wide: &WideBvh = &inst.blas.wide;
    if wide.is_empty() {
        return 0;
    }
    let mut t_max_lanes = [0f32; K];
    B::store(&mut t_max_lanes, t_max);
    let planes = local.boxes.signs.map(WideNode::plane_offsets);
    let mut alive = mask;
    let mut sp = 1usize;
    tr.blas_stack[0] = (wide.root, mask);
    while sp > 0 {
        sp -= 1;
        let (node, m) = tr.blas_stack[sp];
        let m = m & alive;
        if m == 0 {
            continue;
        }
        if tr.below_threshold(m) {
            tr.fell_back = true;
            for i in lanes(m) {
                let ray = rays.ray(i);
                let lray = scene.local_ray(inst, &ray, ray.t_max);
                let mut c = TraversalCounts::default();
                if wide.occluded_from(node, &lray, &mut c) {
                    alive &= !(1 << i);
                }
                tr.add_single::<COUNT>(i, c);
            }
            if alive == 0 {
                break;
            }
            continue;
        }
        tr.count_nodes::<COUNT>(m);
        if node.is_leaf() {
            tr.count_leaf::<COUNT>(m);
            alive &= !leaf_triangles::<B, K, COUNT, true>(wide, node, &local.triangles, &t_max_lanes, tr, None, m);
            if alive == 0 {
                break;
            }
        } else {
            // Slot order (the children are pushed last slot first, straight onto the stack: no entry
            // distances are kept): sorting the children nearest (or farthest) first for the packet's
            // first lane measured 14% slower on slivers and no faster on the sphere scenes (1T, AVX-512).
            // Also tried: when few lanes reach the node, K / 4 lanes × 4 child boxes per test (as the
            // grouped leaf test does, entry distances not needed here): 8–30 % slower on all three
            // peers' scenes, the per-child lane masks costing more than the box tests saved.
            let wn = &wide.nodes[node.index as usize];
            if sp + N > tr.blas_stack.len() {
                tr.blas_stack.resize(sp + N, (NodeRef::default(), 0));
            }
            for c in (0..N).rev() {
                if !wn.is_used(c) {
                    continue;
                }
                let (hit, _) = child_box::<B, K>(&local.boxes, planes, wn, c, t_max, m);
                if hit != 0 {
                    wide.prefetch(wn.child[c]);
                    tr.blas_stack[sp] = (wn.child[c], hit);
                    sp += 1;
                }
            }
        }
    }
    mask & !alive
}
