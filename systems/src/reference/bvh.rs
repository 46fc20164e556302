//! The reference renderer's own acceleration structure: one f64 bounding volume hierarchy over every
//! triangle of every instance (the camera-relative `RefInstance::positions`), independent of the fast
//! path's trees.
//!
//! - Build: binned SAH (Wald 2007, "On fast Construction of SAH-based Bounding Volume Hierarchies"):
//!   [`BINS`] bins per axis over the centroid bounds of a node's triangles, the split of least
//!   `A_left·N_left + A_right·N_right` (surface areas, triangle counts), a leaf when that costs more than
//!   testing the node's triangles (at most [`MAX_LEAF`] per leaf). The build works from an explicit task
//!   list, and below depth [`SAH_DEPTH`] it splits at the object median, which halves the count: no leaf
//!   is deeper than [`MAX_DEPTH`], whatever the input, so traversal's fixed stack cannot overflow.
//!   Triangles whose centroids coincide (where no bin separates them) are split at the median too.
//! - Traversal: explicit stack, the child the ray enters first visited first. Leaves run the reference's
//!   own triangle test, [`intersect_triangle_f64`], on the same f64 vertices as a loop over every
//!   triangle would, with the same tie rule ([`Found::before`]), so the closest hit is the brute-force
//!   one bit for bit, whatever the order nodes are visited in (see [`RefBvh::closest`]).
//! - Conservative boxes: see [`SlabRay`].

use glam::DVec3;

use super::{intersect_triangle_f64, Found, RefInstance, RefRay};

/// Centroid bins per axis of the SAH split search.
const BINS: usize = 16;
/// The most triangles a leaf holds.
const MAX_LEAF: usize = 4;
/// The cost of visiting a node, in triangle tests (the SAH's traversal constant).
const TRAVERSAL_COST: f64 = 1.0;
/// Depth from which the build splits at the object median instead of by the SAH.
const SAH_DEPTH: usize = 64;
/// Bound on the depth of any node: [`SAH_DEPTH`] levels, then at most 62 halvings from any count below
/// 2⁶⁴ down to [`MAX_LEAF`]. The traversal stack holds at most one entry per level.
const MAX_DEPTH: usize = 128;
/// Box padding, relative to the largest coordinate of the geometry or of the ray origin (camera-relative).
pub(super) const PAD: f64 = 1e-8;

/// `γₙ = n·u / (1 − n·u)` (u = 2⁻⁵³), the bound on the relative error of `n` chained f64 roundings
/// (Higham; pbrt-v4 `gamma`).
const fn gamma(n: u32) -> f64 {
    let nu = n as f64 * (f64::EPSILON * 0.5);
    nu / (1.0 - nu)
}

/// How far each slab distance is widened: the relative rounding of `(lo − o)·(1/d)` is at most γ₃, and
/// widening by 2γ₃ also covers the rounding of the widening itself (pbrt-v4 scales `t_max` by
/// `1 + 2γ₃` for the same reason; Ize 2013, "Robust BVH Ray Traversal").
const SLAB_WIDEN: f64 = 2.0 * gamma(3);

#[derive(Clone, Copy, Debug)]
struct Node {
    /// The padded box of the node's triangles.
    lo: DVec3,
    hi: DVec3,
    /// A leaf's first triangle in [`RefBvh::tris`], or an inner node's first child (the second is
    /// `first + 1`).
    first: usize,
    /// Triangles of a leaf; 0 for an inner node.
    count: usize,
}

/// A triangle's vertices (copied from `RefInstance::positions`, the same f64 values) and its
/// `(instance, triangle)` key.
#[derive(Clone, Copy, Debug)]
struct Tri {
    v: [DVec3; 3],
    instance: usize,
    triangle: u32,
}

/// The reference's f64 BVH (see the module doc). An empty scene gives an empty tree that every ray misses.
pub(super) struct RefBvh {
    /// Root first; empty when there is no triangle.
    nodes: Vec<Node>,
    /// Triangles in leaf order.
    tris: Vec<Tri>,
}

/// Per-triangle build input: box and centroid.
struct Prims {
    lo: Vec<DVec3>,
    hi: Vec<DVec3>,
    c: Vec<DVec3>,
}

/// Half the surface area of a box of extent `e` (the SAH only compares areas).
fn half_area(e: DVec3) -> f64 {
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// The best binned split of `refs`: (axis, last bin of the left side, bin scale, cost `A_l·N_l + A_r·N_r`),
/// `None` when no axis separates the centroids or every cost is non-finite.
fn sah_split(refs: &[usize], p: &Prims, clo: DVec3, chi: DVec3) -> Option<(usize, usize, f64, f64)> {
    let mut best: Option<(usize, usize, f64, f64)> = None;
    for axis in 0..3 {
        let extent = chi[axis] - clo[axis];
        let scale = BINS as f64 / extent;
        if !(extent > 0.0) || !scale.is_finite() {
            continue;
        }
        let mut count = [0usize; BINS];
        let mut blo = [DVec3::INFINITY; BINS];
        let mut bhi = [DVec3::NEG_INFINITY; BINS];
        for &i in refs {
            let b = bin_of(p.c[i][axis], clo[axis], scale);
            count[b] += 1;
            blo[b] = blo[b].min(p.lo[i]);
            bhi[b] = bhi[b].max(p.hi[i]);
        }
        // Right side of the split after bin k: bins k+1.. (area and count).
        let mut right = [(0.0f64, 0usize); BINS];
        let (mut lo, mut hi, mut n) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0usize);
        for k in (1..BINS).rev() {
            lo = lo.min(blo[k]);
            hi = hi.max(bhi[k]);
            n += count[k];
            right[k - 1] = (if n > 0 { half_area(hi - lo) } else { 0.0 }, n);
        }
        let (mut lo, mut hi, mut n) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0usize);
        for k in 0..BINS - 1 {
            lo = lo.min(blo[k]);
            hi = hi.max(bhi[k]);
            n += count[k];
            let (ar, nr) = right[k];
            if n == 0 || nr == 0 {
                continue;
            }
            let cost = half_area(hi - lo) * n as f64 + ar * nr as f64;
            if cost.is_finite() && best.is_none_or(|b| cost < b.3) {
                best = Some((axis, k, scale, cost));
            }
        }
    }
    best
}

/// The bin of centroid coordinate `c` (float-to-int casts saturate, so rounding at the top edge lands
/// in the last bin).
#[inline]
fn bin_of(c: f64, clo: f64, scale: f64) -> usize {
    (((c - clo) * scale) as usize).min(BINS - 1)
}

/// Moves the `refs` for which `left` holds to the front; returns how many they are.
fn partition(refs: &mut [usize], left: impl Fn(usize) -> bool) -> usize {
    let (mut i, mut j) = (0, refs.len());
    while i < j {
        if left(refs[i]) {
            i += 1;
        } else {
            j -= 1;
            refs.swap(i, j);
        }
    }
    i
}

/// Splits `refs` (at least 2) at the median centroid along the axis of largest centroid extent.
fn median_split(refs: &mut [usize], p: &Prims, clo: DVec3, chi: DVec3) -> usize {
    let e = chi - clo;
    let axis = if e.x >= e.y && e.x >= e.z { 0 } else if e.y >= e.z { 1 } else { 2 };
    let mid = refs.len() / 2;
    refs.select_nth_unstable_by(mid, |&a, &b| p.c[a][axis].total_cmp(&p.c[b][axis]));
    mid
}

/// Where to split the node holding `refs` (reordering them): `None` for a leaf, else the left count.
fn choose_split(refs: &mut [usize], p: &Prims, lo: DVec3, hi: DVec3, clo: DVec3, chi: DVec3, depth: usize) -> Option<usize> {
    let n = refs.len();
    if n <= 1 {
        return None;
    }
    if depth < SAH_DEPTH {
        if let Some((axis, last, scale, cost)) = sah_split(refs, p, clo, chi) {
            let area = half_area(hi - lo);
            // Both costs in units of `area` (no division: a flat or point-like node has area 0).
            if n <= MAX_LEAF && area * n as f64 <= TRAVERSAL_COST * area + cost {
                return None;
            }
            let mid = partition(refs, |i| bin_of(p.c[i][axis], clo[axis], scale) <= last);
            if mid > 0 && mid < n {
                return Some(mid);
            }
        }
    }
    if n <= MAX_LEAF {
        return None;
    }
    Some(median_split(refs, p, clo, chi))
}

impl RefBvh {
    /// Builds the tree over the hittable triangles of `instances` (`RefInstance::triangles`).
    pub(super) fn build(instances: &[RefInstance]) -> Self {
        let mut tris = Vec::new();
        let mut largest = 0.0f64;
        for (ii, inst) in instances.iter().enumerate() {
            for &t in &inst.triangles {
                let v = inst.mesh.triangle(t as usize).map(|i| inst.positions[i as usize]);
                largest = largest.max(v[0].abs().max(v[1].abs()).max(v[2].abs()).max_element());
                tris.push(Tri { v, instance: ii, triangle: t });
            }
        }
        if tris.is_empty() {
            return Self { nodes: Vec::new(), tris };
        }
        // Far beyond the rounding of any box or triangle computation, and never zero (see `SlabRay`).
        let pad = PAD * largest + f64::MIN_POSITIVE;
        let p = Prims {
            lo: tris.iter().map(|t| t.v[0].min(t.v[1]).min(t.v[2])).collect(),
            hi: tris.iter().map(|t| t.v[0].max(t.v[1]).max(t.v[2])).collect(),
            c: tris.iter().map(|t| {
                let (lo, hi) = (t.v[0].min(t.v[1]).min(t.v[2]), t.v[0].max(t.v[1]).max(t.v[2]));
                // Halves first: `lo + hi` could overflow.
                lo * 0.5 + hi * 0.5
            }).collect(),
        };
        let mut refs: Vec<usize> = (0..tris.len()).collect();
        let empty = Node { lo: DVec3::ZERO, hi: DVec3::ZERO, first: 0, count: 0 };
        let mut nodes = vec![empty];
        // (node, first ref, end ref, depth)
        let mut tasks = vec![(0usize, 0usize, tris.len(), 0usize)];
        while let Some((ni, start, end, depth)) = tasks.pop() {
            let range = &mut refs[start..end];
            let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            let (mut clo, mut chi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
            for &i in range.iter() {
                lo = lo.min(p.lo[i]);
                hi = hi.max(p.hi[i]);
                clo = clo.min(p.c[i]);
                chi = chi.max(p.c[i]);
            }
            nodes[ni].lo = lo - pad;
            nodes[ni].hi = hi + pad;
            match choose_split(range, &p, lo, hi, clo, chi, depth) {
                None => {
                    nodes[ni].first = start;
                    nodes[ni].count = end - start;
                }
                Some(mid) => {
                    let c = nodes.len();
                    nodes.push(empty);
                    nodes.push(empty);
                    nodes[ni].first = c;
                    nodes[ni].count = 0;
                    tasks.push((c + 1, start + mid, end, depth + 1));
                    tasks.push((c, start, start + mid, depth + 1));
                }
            }
        }
        let tris = refs.iter().map(|&i| tris[i]).collect();
        Self { nodes, tris }
    }

    /// The closest hit in `(r.t_min, r.t_max)` other than triangle `skip` = (instance, triangle): the
    /// least by [`Found::before`] (nearest `t`, then smallest (instance, triangle)) among the triangles
    /// [`intersect_triangle_f64`] hits, as [`super::RefScene::closest_brute`] finds it.
    ///
    /// Order-independent: a node is skipped only when its box test fails with `t_max` = the best `t`
    /// so far, inclusive, and the box test is conservative ([`SlabRay`]), so no triangle that hits at a
    /// `t` up to that bound is ever skipped; among the triangles tested, the least one under a total
    /// order wins whatever the order they come in.
    pub(super) fn closest(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> Option<Found> {
        let root = self.nodes.first()?;
        let s = SlabRay::new(r);
        let mut best: Option<Found> = None;
        let mut limit = r.t_max;
        s.enter(root, r.t_min, limit)?;
        let mut stack = [(0usize, 0.0f64); MAX_DEPTH];
        let mut sp = 0;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                for tri in &self.tris[n.first..n.first + n.count] {
                    if skip == Some((tri.instance, tri.triangle)) {
                        continue;
                    }
                    *tests += 1;
                    let [a, b, c] = tri.v.map(|v| v - r.o);
                    let Some((t, w)) = intersect_triangle_f64(r.d, a, b, c) else { continue };
                    let f = Found { t, instance: tri.instance, triangle: tri.triangle, w };
                    if f.offered_to(r, best.as_ref()) {
                        best = Some(f);
                        limit = t;
                    }
                }
            } else {
                let (a, b) = (n.first, n.first + 1);
                match (s.enter(&self.nodes[a], r.t_min, limit), s.enter(&self.nodes[b], r.t_min, limit)) {
                    (Some(ta), Some(tb)) => {
                        let (near, far, t_far) = if ta <= tb { (a, b, tb) } else { (b, a, ta) };
                        stack[sp] = (far, t_far);
                        sp += 1;
                        node = near;
                        continue;
                    }
                    (Some(_), None) => {
                        node = a;
                        continue;
                    }
                    (None, Some(_)) => {
                        node = b;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop the next node whose entry is still within the best `t` (inclusive: a triangle at the
            // same `t` with a smaller key must still be found).
            loop {
                if sp == 0 {
                    return best;
                }
                sp -= 1;
                let (next, t_enter) = stack[sp];
                if t_enter <= limit {
                    node = next;
                    break;
                }
            }
        }
    }

    /// Whether any triangle other than `skip` is hit in `(r.t_min, r.t_max)` (any hit, first found).
    pub(super) fn occluded(&self, r: &RefRay, skip: Option<(usize, u32)>, tests: &mut u64) -> bool {
        let Some(root) = self.nodes.first() else { return false };
        let s = SlabRay::new(r);
        if s.enter(root, r.t_min, r.t_max).is_none() {
            return false;
        }
        let mut stack = [0usize; MAX_DEPTH];
        let mut sp = 0;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
            if n.count > 0 {
                for tri in &self.tris[n.first..n.first + n.count] {
                    if skip == Some((tri.instance, tri.triangle)) {
                        continue;
                    }
                    *tests += 1;
                    let [a, b, c] = tri.v.map(|v| v - r.o);
                    if let Some((t, _)) = intersect_triangle_f64(r.d, a, b, c) {
                        if t > r.t_min && t < r.t_max {
                            return true;
                        }
                    }
                }
            } else {
                let (a, b) = (n.first, n.first + 1);
                match (s.enter(&self.nodes[a], r.t_min, r.t_max).is_some(), s.enter(&self.nodes[b], r.t_min, r.t_max).is_some()) {
                    (true, true) => {
                        stack[sp] = b;
                        sp += 1;
                        node = a;
                        continue;
                    }
                    (true, false) => {
                        node = a;
                        continue;
                    }
                    (false, true) => {
                        node = b;
                        continue;
                    }
                    (false, false) => {}
                }
            }
            if sp == 0 {
                return false;
            }
            sp -= 1;
            node = stack[sp];
        }
    }

    /// Depth of the deepest node (the root has depth 0).
    #[cfg(test)]
    fn depth(&self) -> usize {
        let mut deepest = 0;
        let mut stack = vec![(0usize, 0usize)];
        while let Some((n, d)) = stack.pop() {
            if n >= self.nodes.len() {
                continue;
            }
            deepest = deepest.max(d);
            if self.nodes[n].count == 0 {
                stack.push((self.nodes[n].first, d + 1));
                stack.push((self.nodes[n].first + 1, d + 1));
            }
        }
        deepest
    }
}

/// A ray prepared for box tests, conservative in f64: a box is missed only if the ray's line, over
/// `[t_min, t_max]`, stays farther than about the box's padding from everything in it.
///
/// How that is guaranteed:
/// - Every node box is its triangles' exact f64 box (min/max are exact) grown by
///   `PAD·max|coordinate| + MIN_POSITIVE` on every side, and the ray tests the box grown once more by
///   `PAD·max|origin coordinate|` (folded into `o_lo = o + q`, `o_hi = o − q`, so it costs nothing per
///   node). The rounding of the triangle test is relative to the coordinates relative to the ray
///   origin, `|p| ≤ max|coordinate| + max|origin|`: its hit point `Σwᵢ·pᵢ` lies in the triangle's box
///   up to a few ulps of `|p|`, and its signed volumes are off by a few ulps of `|d|·|p|²`, which moves
///   the edge it decides on by about `u·|p|²/ℓ` for an edge of projected length ℓ. The padding,
///   1e-8·|p|, covers that for every triangle larger than ~1e-7·|p| as seen along the ray. Only a ray
///   coplanar with a triangle to within rounding (all three volumes rounding noise, its `t` and
///   barycentrics too) can be accepted by the test farther away.
/// - The slab distances `(lo − o)·(1/d)` are three roundings (reciprocal, difference, product) from the
///   exact ones; the entry is lowered and the exit raised by `2γ₃` of their magnitude (pbrt-v4,
///   Ize 2013), so rounding cannot make an entry look later or an exit earlier than it is.
/// - `d` with a zero component gives infinite `1/d`: the slab distances are `±∞`, which reads right
///   (inside the slab: no constraint; outside: never inside). `0·∞ = NaN` happens only when such a ray
///   lies exactly in a face plane of the grown box; `f64::min`/`max` then keep the infinite distance
///   and the box counts as missed, correctly, since that plane is a whole padding away from the
///   triangles.
struct SlabRay {
    o_lo: DVec3,
    o_hi: DVec3,
    inv: DVec3,
}

impl SlabRay {
    fn new(r: &RefRay) -> Self {
        let q = PAD * r.o.abs().max_element();
        Self { o_lo: r.o + q, o_hi: r.o - q, inv: r.d.recip() }
    }

    /// The (lowered) entry distance into `n`'s box over `[t_min, t_max]`, `None` when the ray misses it.
    #[inline]
    fn enter(&self, n: &Node, t_min: f64, t_max: f64) -> Option<f64> {
        let t0 = (n.lo - self.o_lo) * self.inv;
        let t1 = (n.hi - self.o_hi) * self.inv;
        let near = t0.x.min(t1.x).max(t0.y.min(t1.y)).max(t0.z.min(t1.z));
        let far = t0.x.max(t1.x).min(t0.y.max(t1.y)).min(t0.z.max(t1.z));
        // Capped at MAX so that ±∞ stays ±∞ (∞ − ∞ would be NaN).
        let near = near - (SLAB_WIDEN * near.abs()).min(f64::MAX);
        let far = far + (SLAB_WIDEN * far.abs()).min(f64::MAX);
        let (t_near, t_far) = (t_min.max(near), t_max.min(far));
        (t_near <= t_far).then_some(t_near)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{gather, RefScene};
    use crate::scene::components::*;
    use crate::testing::rng::Rng;
    use crate::testing::scenes::triangle_soup;
    use crate::testing::shapes::{cuboid, grid_plane, icosphere};
    use glam::{Quat, Vec2, Vec3};
    use hecs::World;
    use std::sync::Arc;

    fn scene(world: &mut World) -> RefScene {
        crate::scene::propagate_transforms::propagate_transforms(world);
        gather(world, DVec3::ZERO, false)
    }

    fn spawn(world: &mut World, mesh: MeshData, t: Transform) {
        world.spawn((t, Mesh(Arc::new(mesh)), Material::default()));
    }

    /// Closest hits and occlusion of `r` with and without the tree, compared bit for bit.
    fn agree(s: &RefScene, r: &RefRay, skip: Option<(usize, u32)>) -> bool {
        let (mut a, mut b) = (0, 0);
        let fast = s.closest(r, skip, &mut a);
        let slow = s.closest_brute(r, skip, &mut b);
        let same = match (fast, slow) {
            (None, None) => true,
            (Some(x), Some(y)) => x.t.to_bits() == y.t.to_bits() && x.instance == y.instance && x.triangle == y.triangle && x.w.map(f64::to_bits) == y.w.map(f64::to_bits),
            _ => false,
        };
        same && s.occluded(r, skip, &mut a) == s.occluded_brute(r, skip, &mut b)
    }

    fn dv(v: Vec3) -> DVec3 {
        v.as_dvec3()
    }

    /// Rays of every kind at `s`: random, through vertices, along and across shared edges (aimed at
    /// points on them), from hit points with the hit triangle skipped, with random `t` windows.
    fn check_scene(s: &RefScene, rays: usize, seed: u64) -> usize {
        let mut rng = Rng(seed);
        let mut hits = 0;
        let mut failures = Vec::new();
        let tris: Vec<(usize, u32)> = s.instances.iter().enumerate().flat_map(|(i, inst)| inst.triangles.iter().map(move |&t| (i, t))).collect();
        let vertex = |(i, t): (usize, u32), k: usize| s.instances[i].positions[s.instances[i].mesh.triangle(t as usize)[k] as usize];
        for n in 0..rays {
            let o = dv(rng.vec(-3.0, 3.0));
            let pick = tris[rng.below(tris.len())];
            let (a, b, c) = (vertex(pick, 0), vertex(pick, 1), vertex(pick, 2));
            let target = match n % 5 {
                0 => dv(rng.vec(-1.5, 1.5)),
                1 => a,
                // A point of an edge: every edge of a closed mesh is shared.
                2 => a + (b - a) * rng.f32() as f64,
                3 => b * 0.5 + c * 0.5,
                _ => a * (1.0 / 3.0) + b * (1.0 / 3.0) + c * (1.0 / 3.0),
            };
            let d = target - o;
            if d == DVec3::ZERO {
                continue;
            }
            let d = if n % 7 == 0 { d } else { d.normalize() };
            let (t_min, t_max) = match n % 4 {
                0 => (0.0, f64::INFINITY),
                1 => (rng.f32() as f64 * 0.5, 0.5 + rng.f32() as f64 * 3.0),
                2 => (-1.0, f64::INFINITY),
                _ => (1e-9, 1.0),
            };
            let r = RefRay { o, d, t_min, t_max };
            if !agree(s, &r, None) {
                failures.push(n);
            }
            // A shadow-like ray leaving the hit point, its triangle skipped.
            if let Some(f) = s.closest_brute(&r, None, &mut 0) {
                hits += 1;
                let inst = &s.instances[f.instance];
                let [i0, i1, i2] = inst.mesh.triangle(f.triangle as usize).map(|i| inst.positions[i as usize]);
                let p = r.o + r.d * f.t;
                let q = f.w[0] * i0 + f.w[1] * i1 + f.w[2] * i2;
                let out = dv(rng.unit());
                for o in [p, q] {
                    let sr = RefRay { o, d: out, t_min: 1e-9, t_max: 10.0 };
                    if !agree(s, &sr, Some((f.instance, f.triangle))) || !agree(s, &sr, None) {
                        failures.push(n);
                    }
                }
            }
        }
        assert!(failures.is_empty(), "{} rays disagree, first {:?}", failures.len(), &failures[..failures.len().min(10)]);
        hits
    }

    #[test]
    fn closest_and_occluded_match_brute_force_on_soups() {
        let mut world = World::new();
        spawn(&mut world, triangle_soup(3000, 0.3, 5), Transform::IDENTITY);
        spawn(&mut world, triangle_soup(500, 0.05, 6), Transform { translation: Vec3::new(0.3, -0.2, 0.1), rotation: Quat::from_rotation_y(0.7), scale: Vec3::splat(1.3) });
        let s = scene(&mut world);
        let hits = check_scene(&s, 6000, 11);
        assert!(hits > 1000, "{hits} hits");
    }

    #[test]
    fn closest_and_occluded_match_brute_force_on_meshes_with_shared_edges() {
        let mut world = World::new();
        spawn(&mut world, icosphere(3), Transform::from_translation(Vec3::new(0.0, 0.5, 0.0)));
        spawn(&mut world, grid_plane(Vec2::new(4.0, 4.0), 16, 16), Transform::IDENTITY);
        spawn(&mut world, cuboid(Vec3::new(-1.5, 0.0, -1.5), Vec3::new(-0.5, 1.0, -0.5), 4), Transform::IDENTITY);
        // The same sphere twice in the same place: equal `t` everywhere, settled by the instance index.
        spawn(&mut world, icosphere(1), Transform { translation: Vec3::new(1.2, 0.4, 1.0), rotation: Quat::IDENTITY, scale: Vec3::splat(0.4) });
        spawn(&mut world, icosphere(1), Transform { translation: Vec3::new(1.2, 0.4, 1.0), rotation: Quat::IDENTITY, scale: Vec3::splat(0.4) });
        let s = scene(&mut world);
        let hits = check_scene(&s, 6000, 12);
        assert!(hits > 2000, "{hits} hits");
        // Ties by index: the twin spheres' front faces are hit at the same t, and the first twin wins.
        let r = RefRay { o: DVec3::new(1.2, 0.4, 3.0), d: DVec3::NEG_Z, t_min: 0.0, t_max: f64::INFINITY };
        let (f, g) = (s.closest(&r, None, &mut 0).unwrap(), s.closest_brute(&r, None, &mut 0).unwrap());
        assert_eq!((f.instance, f.triangle, f.t.to_bits()), (g.instance, g.triangle, g.t.to_bits()));
        assert_eq!(f.instance, 3);
    }

    /// Axis-aligned quads whose boxes are flat (zero extent on one axis), hit by rays lying exactly in
    /// the quads' planes and in the planes of their box faces, and rays grazing them at a tangent:
    /// without padding or widening these would be culled by one rounding of the slab test.
    #[test]
    fn rays_grazing_box_faces_are_not_culled() {
        let mut world = World::new();
        // Quads at x = 0.3, y = 0.7 and z = -0.2, each its own leaf deep in a tree of many.
        let quad = |a: Vec3, b: Vec3, c: Vec3, d: Vec3| MeshData { positions: vec![a, b, c, d], indices: vec![0, 1, 2, 0, 2, 3], ..Default::default() };
        spawn(&mut world, quad(Vec3::new(0.3, -1.0, -1.0), Vec3::new(0.3, 1.0, -1.0), Vec3::new(0.3, 1.0, 1.0), Vec3::new(0.3, -1.0, 1.0)), Transform::IDENTITY);
        spawn(&mut world, quad(Vec3::new(-1.0, 0.7, -1.0), Vec3::new(1.0, 0.7, -1.0), Vec3::new(1.0, 0.7, 1.0), Vec3::new(-1.0, 0.7, 1.0)), Transform::IDENTITY);
        spawn(&mut world, quad(Vec3::new(-1.0, -1.0, -0.2), Vec3::new(1.0, -1.0, -0.2), Vec3::new(1.0, 1.0, -0.2), Vec3::new(-1.0, 1.0, -0.2)), Transform::IDENTITY);
        spawn(&mut world, triangle_soup(2000, 0.05, 9), Transform::from_translation(Vec3::new(5.0, 5.0, 5.0)));
        let s = scene(&mut world);
        let planes = [0.3f32 as f64, 0.7f32 as f64, -0.2f32 as f64];
        let mut rng = Rng(4);
        let mut grazing_hits = 0;
        for n in 0..4000 {
            // A point on one of the quads' planes (inside or beyond its edges) and a direction in a
            // plane through it: the quad's own plane, or an edge plane of the quad's box.
            let axis = n % 3;
            let plane = planes[axis];
            let mut p = dv(rng.vec(-1.2, 1.2));
            p[axis] = plane;
            let mut d = dv(rng.unit());
            match n % 4 {
                // In the quad's plane: the box is flat there, the ray lies in it.
                0 | 1 => d[axis] = 0.0,
                // In an edge plane of the box (x, y or z = ±1 on another axis).
                2 => {
                    let other = (axis + 1) % 3;
                    p[other] = if rng.f32() < 0.5 { -1.0 } else { 1.0 };
                    d[other] = 0.0;
                }
                // Through a corner of the quad, which is a corner of its box.
                _ => {
                    p[(axis + 1) % 3] = if rng.f32() < 0.5 { -1.0 } else { 1.0 };
                    p[(axis + 2) % 3] = if rng.f32() < 0.5 { -1.0 } else { 1.0 };
                }
            }
            if d == DVec3::ZERO {
                continue;
            }
            for back in [1.0, 2.5] {
                let o = p - d * back;
                let r = RefRay { o, d, t_min: 0.0, t_max: f64::INFINITY };
                assert!(agree(&s, &r, None), "ray {n} ({o}, {d}) disagrees");
                let r = RefRay { o, d, t_min: 0.0, t_max: back };
                assert!(agree(&s, &r, None), "ray {n} ({o}, {d}) up to {back} disagrees");
                if s.closest_brute(&r, None, &mut 0).is_some() {
                    grazing_hits += 1;
                }
            }
        }
        // Rays perpendicular to a flat box (d parallel to its zero-extent axis): zero-width slabs.
        for n in 0..2000 {
            let axis = n % 3;
            let mut o = dv(rng.vec(-1.0, 1.0));
            o[axis] = 3.0;
            let mut d = DVec3::ZERO;
            d[axis] = -1.0;
            let r = RefRay { o, d, t_min: 0.0, t_max: f64::INFINITY };
            assert!(agree(&s, &r, None), "perpendicular ray {n} disagrees");
            // Stopping exactly at the plane (open interval: a miss) and just beyond it.
            let at = 3.0 - planes[axis];
            for t_max in [at, at.next_up()] {
                assert!(agree(&s, &RefRay { t_max, ..r }, None), "ray {n} to {t_max} disagrees");
            }
            for t_min in [at.next_down(), at] {
                assert!(agree(&s, &RefRay { t_min, ..r }, None), "ray {n} from {t_min} disagrees");
            }
        }
        assert!(grazing_hits > 100, "{grazing_hits}");
    }

    /// The padding and widening are what make the test conservative: the same box test with neither
    /// culls a hit that brute force finds (a ray in the plane of a flat box, whose hit distance rounds
    /// past the box's exit), so the grazing test above would fail without them.
    #[test]
    fn the_unpadded_slab_test_would_cull_hits() {
        let mut rng = Rng(8);
        let mut culled = 0;
        for _ in 0..20000 {
            let (a, b, c) = (dv(rng.vec(-1.0, 1.0)), dv(rng.vec(-1.0, 1.0)), dv(rng.vec(-1.0, 1.0)));
            let o = dv(rng.vec(-3.0, 3.0));
            let target = a; // a vertex: the hit point is on the box's boundary
            let d = target - o;
            let Some((t, _)) = intersect_triangle_f64(d, a - o, b - o, c - o) else { continue };
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            let n = Node { lo, hi, first: 0, count: 0 };
            let exact = SlabRay { o_lo: o, o_hi: o, inv: d.recip() };
            let bare = |t_min: f64, t_max: f64| {
                let t0 = (n.lo - exact.o_lo) * exact.inv;
                let t1 = (n.hi - exact.o_hi) * exact.inv;
                let near = t0.x.min(t1.x).max(t0.y.min(t1.y)).max(t0.z.min(t1.z));
                let far = t0.x.max(t1.x).min(t0.y.max(t1.y)).min(t0.z.max(t1.z));
                t_min.max(near) <= t_max.min(far)
            };
            // The reference's test accepts `t` with `t_max` = t.next_up(), and the triangle's own
            // exact box without padding may miss it by an ulp; the padded box never does.
            let pad = PAD * (a.abs().max(b.abs()).max(c.abs()).max_element()) + f64::MIN_POSITIVE;
            let padded = Node { lo: lo - pad, hi: hi + pad, first: 0, count: 0 };
            let s = SlabRay::new(&RefRay { o, d, t_min: 0.0, t_max: f64::INFINITY });
            assert!(s.enter(&padded, 0.0, t.next_up()).is_some() && s.enter(&padded, t.next_down(), f64::INFINITY).is_some());
            if !bare(0.0, t.next_up()) || !bare(t.next_down(), f64::INFINITY) {
                culled += 1;
            }
        }
        assert!(culled > 0, "the bare slab test never culled a hit: this test no longer shows what padding is for");
    }

    #[test]
    fn empty_flat_and_coincident_inputs_build_and_miss_or_hit_without_panicking() {
        // Empty scene.
        let s = scene(&mut World::new());
        let r = RefRay { o: DVec3::ZERO, d: DVec3::X, t_min: 0.0, t_max: f64::INFINITY };
        assert!(s.closest(&r, None, &mut 0).is_none() && !s.occluded(&r, None, &mut 0));
        // Hundreds of copies of one triangle (all centroids equal: median splits) and of one
        // axis-aligned triangle (zero-extent boxes).
        let tri = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0)];
        let mesh = MeshData { positions: tri.repeat(300), indices: (0..900).collect(), ..Default::default() };
        let mut world = World::new();
        spawn(&mut world, mesh, Transform::IDENTITY);
        let s = scene(&mut world);
        let bvh = s.bvh.as_ref().unwrap();
        assert!(bvh.nodes.iter().all(|n| n.count <= MAX_LEAF));
        let r = RefRay { o: DVec3::new(0.25, 0.25, 1.0), d: DVec3::NEG_Z, t_min: 0.0, t_max: f64::INFINITY };
        let f = s.closest(&r, None, &mut 0).unwrap();
        assert_eq!((f.instance, f.triangle, f.t), (0, 0, 1.0));
        assert!(agree(&s, &r, None) && agree(&s, &r, Some((0, 0))));
        assert_eq!(s.closest(&r, Some((0, 0)), &mut 0).unwrap().triangle, 1);
    }

    #[test]
    fn depth_stays_bounded_on_exponentially_spaced_triangles() {
        // Each triangle 1.1 times farther than the last along x: the SAH's bins split off a few at a time.
        let mut positions = Vec::new();
        for i in 0..600 {
            let x = 1.1f32.powi(i);
            positions.extend([Vec3::new(x, 0.0, 0.0), Vec3::new(x, 1.0, 0.0), Vec3::new(x, 0.0, 1.0)]);
        }
        let mesh = MeshData { indices: (0..positions.len() as u32).collect(), positions, ..Default::default() };
        let mut world = World::new();
        spawn(&mut world, mesh, Transform::IDENTITY);
        let s = scene(&mut world);
        let bvh = s.bvh.as_ref().unwrap();
        assert!(bvh.depth() < MAX_DEPTH, "{}", bvh.depth());
        let mut rng = Rng(3);
        for _ in 0..500 {
            let x = 1.1f64.powi(rng.below(600) as i32);
            let r = RefRay { o: DVec3::new(x + 1e-3 * rng.f32() as f64, 0.2, 0.2), d: DVec3::new(-1.0, 0.01 * rng.f32() as f64, 0.0), t_min: 0.0, t_max: f64::INFINITY };
            assert!(agree(&s, &r, None));
        }
    }
}
