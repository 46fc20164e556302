//! Stitching a lightmap across its UV seams: where one edge of the surface appears twice in the map
//! (two charts, or two ends of one chart, meet there on the mesh), the texels on both sides are nudged
//! so that a bilinear lookup on either side of the seam returns the same value, and a viewer sees no
//! line along it.
//!
//! The method is the seam erasure of Liu, Ferguson, Jacobson and Gingold ("Seamless: Seam erasure
//! and seam-aware decoupling of shape from mesh resolution", SIGGRAPH Asia 2017), written from the
//! paper's equations: along each seam, sample points `s` (four per texel of the longer side, ends
//! included) give the bilinear lookups `A_s · t` and `B_s · t` of the texels `t` on the two sides, and
//!
//! ```text
//! minimise  Σ_s (A_s · t − B_s · t)²  +  λ Σ_i (t_i − t₀_i)²     (per RGB channel)
//! ```
//!
//! over the texels the lookups touch, `t₀` the baked values. With `t = t₀ + d` the normal equations
//! are `(CᵀC + λI) d = −Cᵀ C t₀` (`C` the rows `A_s − B_s`): symmetric, positive definite, sparse and
//! small (only texels within one texel of a seam), solved by conjugate gradients without forming the
//! matrix (Jacobi-preconditioned). `λ` keeps the texels near their baked values; smaller leaves less of a step and moves the
//! texels more.
//!
//! What counts as a seam: two triangle edges whose endpoints are the same 3D points (the same bits of
//! the positions: one vertex, or copies of it, as glTF splits vertices along UV seams) but whose texel-space
//! edges differ, and whose shading normals agree at both ends (vertex normals, or the triangles'
//! geometric normals for flat meshes). Where the normals differ (a hard edge), the light really
//! changes across the edge and the step is kept. Edges shared by more than two triangles are left
//! alone. Lookups are those of a GPU sampling the map with clamp-to-edge addressing: texel `(x, y)`
//! has its centre at `(x + ½, y + ½)` texels. A sample point whose lookups would read a texel that
//! holds no value (empty or unresolved) is skipped, and only valid texels ever change; the mask is
//! not touched.

use std::collections::HashMap;

use glam::{DVec2, DVec3, Vec3};
use raylit_systems::MeshData;

use super::Lightmap;

/// Weight of keeping a texel at its baked value, relative to one sample point's step (see the module
/// doc). With 2 samples per texel, 0.01 left 3.3 % of the unit test's step, 0.001 under 2 %.
const LAMBDA: f64 = 1e-3;
/// Texel-space distance under which two UV endpoints are the same (the edge is then no seam).
const SAME_UV_TEXELS: f64 = 1e-4;
/// Least cosine between the shading normals of the two sides of a seam (about 2.6°).
const SAME_NORMAL_COS: f32 = 0.999;
/// Sample points per texel of the longer side of a seam (both ends included). Along a seam each
/// lookup is quadratic between the lines of texel centres it crosses, and the two sides cross
/// different lines, so the step between sample points is not zero. On the sphere of
/// `tests/bake/seams.rs`, measured 16 points per texel: 2 per texel at the middles of their
/// intervals (ends not sampled) left 14 % of the largest step, 4 per texel with the ends 3.4 %
/// (conjugate gradients to 10⁻⁶).
const SAMPLES_PER_TEXEL: f64 = 4.0;
/// Conjugate-gradient iterations at most, and the residual (relative to the right-hand side) that
/// stops them earlier. On the test sphere 10⁻⁶ left the same largest step (3.4 % against 3.5 %) in
/// twice the time.
const MAX_ITERATIONS: usize = 1000;
const TOLERANCE: f64 = 1e-4;

/// One seam: the same 3D edge at two places of the map, in texel coordinates; `a[k]` and `b[k]` are
/// the same point of the surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct SeamEdge {
    pub a: [DVec2; 2],
    pub b: [DVec2; 2],
}

/// What stitching did to one map.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct SeamReport {
    /// Sample points along the seams (pairs of bilinear lookups) whose lookups read only valid texels.
    pub samples: u64,
    /// Largest difference of the two lookups of a sample point (largest over RGB), before and after.
    pub step_before: f32,
    pub step_after: f32,
}

/// The seams of `mesh` in a map whose triangle `t` has the texel-space corners `corners[t]`.
pub(crate) fn find(mesh: &MeshData, corners: &[[DVec2; 3]]) -> Vec<SeamEdge> {
    // A vertex's 3D identity: its position's bits (−0 read as +0).
    let key = |i: u32| (mesh.positions[i as usize] + Vec3::ZERO).to_array().map(f32::to_bits);
    let face_normal = |t: usize| {
        let [a, b, c] = mesh.triangle(t).map(|i| mesh.positions[i as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    };
    // Each 3D edge (its two keys in ascending order) with the (triangle, corner, corner) that use it,
    // the corners in the order of the keys.
    type Edge = ([u32; 3], [u32; 3]);
    type Use = (usize, usize, usize);
    let mut edges: HashMap<Edge, Vec<Use>> = HashMap::new();
    for (t, p) in corners.iter().enumerate() {
        let area2 = (p[1] - p[0]).perp_dot(p[2] - p[0]);
        if area2 == 0.0 || !area2.is_finite() {
            continue;
        }
        let idx = mesh.triangle(t);
        for e in 0..3 {
            let (i, j) = (e, (e + 1) % 3);
            let (ki, kj) = (key(idx[i]), key(idx[j]));
            if ki == kj {
                continue;
            }
            let (edge, ends) = if ki < kj { ((ki, kj), (i, j)) } else { ((kj, ki), (j, i)) };
            edges.entry(edge).or_default().push((t, ends.0, ends.1));
        }
    }
    let mut seams: Vec<SeamEdge> = edges
        .into_values()
        .filter(|uses| uses.len() == 2)
        .filter_map(|uses| {
            let [(ta, a0, a1), (tb, b0, b1)] = [uses[0], uses[1]];
            let a = [corners[ta][a0], corners[ta][a1]];
            let b = [corners[tb][b0], corners[tb][b1]];
            if a[0].distance(b[0]) <= SAME_UV_TEXELS && a[1].distance(b[1]) <= SAME_UV_TEXELS {
                return None;
            }
            let smooth = match (mesh.corner_normals(ta), mesh.corner_normals(tb)) {
                (Some(na), Some(nb)) => na[a0].dot(nb[b0]) >= SAME_NORMAL_COS && na[a1].dot(nb[b1]) >= SAME_NORMAL_COS,
                _ => face_normal(ta).dot(face_normal(tb)) >= SAME_NORMAL_COS,
            };
            smooth.then_some(SeamEdge { a, b })
        })
        .collect();
    // Hash-map order is not deterministic; the solve's rounding should not depend on it.
    let order = |s: &SeamEdge| [s.a[0], s.a[1], s.b[0], s.b[1]].map(|p| [p.x.to_bits(), p.y.to_bits()]);
    seams.sort_by_key(order);
    seams
}

/// The four texels a bilinear lookup at texel-space point `q` reads (clamped to the map) and their
/// weights.
fn bilinear(width: u32, height: u32, q: DVec2) -> [(usize, f64); 4] {
    let f = q - DVec2::splat(0.5);
    let (x0, y0) = (f.x.floor(), f.y.floor());
    let (ax, ay) = (f.x - x0, f.y - y0);
    let clamp = |v: f64, n: u32| v.clamp(0.0, (n - 1) as f64) as usize;
    let (xa, xb) = (clamp(x0, width), clamp(x0 + 1.0, width));
    let (ya, yb) = (clamp(y0, height), clamp(y0 + 1.0, height));
    let w = width as usize;
    [
        (ya * w + xa, (1.0 - ax) * (1.0 - ay)),
        (ya * w + xb, ax * (1.0 - ay)),
        (yb * w + xa, (1.0 - ax) * ay),
        (yb * w + xb, ax * ay),
    ]
}

/// One sample point: `Σ w_k t[texel_k]`, the lookup on side A minus that on side B (texel indices,
/// or indices of unknowns while solving).
type Row = [(usize, f64); 8];

fn step_of(row: &Row, texels: &[Vec3]) -> f32 {
    let d: DVec3 = row.iter().map(|&(i, w)| texels[i].as_dvec3() * w).sum();
    d.abs().max_element() as f32
}

/// Stitches `texels` (a `width × height` map with per-texel states `mask`, see [`Lightmap::mask`])
/// across `seams` in place.
pub(crate) fn stitch(width: u32, height: u32, texels: &mut [Vec3], mask: &[u8], seams: &[SeamEdge]) -> SeamReport {
    let mut rows: Vec<Row> = Vec::new();
    for s in seams {
        let length = s.a[0].distance(s.a[1]).max(s.b[0].distance(s.b[1]));
        let n = (SAMPLES_PER_TEXEL * length).ceil().max(1.0) as usize;
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let (qa, qb) = (s.a[0].lerp(s.a[1], f), s.b[0].lerp(s.b[1], f));
            let (ta, tb) = (bilinear(width, height, qa), bilinear(width, height, qb));
            if ta.iter().chain(&tb).any(|&(i, w)| w > 0.0 && !Lightmap::is_valid(mask[i])) {
                continue;
            }
            let mut row = [(0, 0.0); 8];
            for k in 0..4 {
                row[k] = ta[k];
                row[4 + k] = (tb[k].0, -tb[k].1);
            }
            rows.push(row);
        }
    }
    let mut report = SeamReport { samples: rows.len() as u64, ..Default::default() };
    if rows.is_empty() {
        return report;
    }
    report.step_before = rows.iter().map(|r| step_of(r, texels)).fold(0.0, f32::max);
    // The unknowns: the texels the rows read, in first-read order, as indices into them. A tap of
    // weight 0 (a lookup exactly on a line of texel centres) may name a texel without a value: it is
    // coupled to nothing, its right-hand side is 0, and it keeps its value exactly.
    let mut unknown: HashMap<usize, usize> = HashMap::new();
    let mut texel_of: Vec<usize> = Vec::new();
    let rows: Vec<Row> = rows
        .iter()
        .map(|r| {
            r.map(|(i, w)| {
                let u = *unknown.entry(i).or_insert_with(|| {
                    texel_of.push(i);
                    texel_of.len() - 1
                });
                (u, w)
            })
        })
        .collect();
    let m = texel_of.len();
    // The diagonal of CᵀC + λI, for Jacobi preconditioning (two taps of one row on one texel counted
    // apart: any positive diagonal is a valid preconditioner, this one is close).
    let mut diagonal = vec![LAMBDA; m];
    for r in &rows {
        for &(u, w) in r {
            diagonal[u] += w * w;
        }
    }
    // y = (CᵀC + λI) x, for the three channels at once.
    let apply = |x: &[DVec3], y: &mut [DVec3]| {
        for (yi, xi) in y.iter_mut().zip(x) {
            *yi = LAMBDA * *xi;
        }
        for r in &rows {
            let c: DVec3 = r.iter().map(|&(u, w)| w * x[u]).sum();
            for &(u, w) in r {
                y[u] += w * c;
            }
        }
    };
    let t0: Vec<DVec3> = texel_of.iter().map(|&i| texels[i].as_dvec3()).collect();
    // b = −Cᵀ C t₀
    let mut b = vec![DVec3::ZERO; m];
    for r in &rows {
        let c: DVec3 = r.iter().map(|&(u, w)| w * t0[u]).sum();
        for &(u, w) in r {
            b[u] -= w * c;
        }
    }
    let d = conjugate_gradients(&apply, &diagonal, &b);
    for (k, &i) in texel_of.iter().enumerate() {
        texels[i] = (t0[k] + d[k]).as_vec3();
    }
    // The rows again, over texel indices, for the step after.
    let after: Vec<Row> = rows.iter().map(|r| r.map(|(u, w)| (texel_of[u], w))).collect();
    report.step_after = after.iter().map(|r| step_of(r, texels)).fold(0.0, f32::max);
    report
}

/// Solves `A x = b` for a symmetric positive definite `A` given as `apply(x, y): y = A x`, from
/// `x = 0`, preconditioned by `A`'s diagonal: three systems at once, one per component of the
/// vectors (each with its own step lengths), until each residual is `TOLERANCE` of its `b`.
fn conjugate_gradients(apply: &dyn Fn(&[DVec3], &mut [DVec3]), diagonal: &[f64], b: &[DVec3]) -> Vec<DVec3> {
    let n = b.len();
    let dot = |u: &[DVec3], v: &[DVec3]| u.iter().zip(v).map(|(a, b)| *a * *b).sum::<DVec3>();
    // A ratio that is 0 where the denominator is (a channel that has converged or has nothing to do).
    let ratio = |a: DVec3, b: DVec3| DVec3::select(b.cmpne(DVec3::ZERO), a / b, DVec3::ZERO);
    let mut x = vec![DVec3::ZERO; n];
    let mut r = b.to_vec();
    let mut z: Vec<DVec3> = r.iter().zip(diagonal).map(|(r, d)| *r / *d).collect();
    let mut p = z.clone();
    let mut ap = vec![DVec3::ZERO; n];
    let mut rz = dot(&r, &z);
    let stop = dot(b, b) * (TOLERANCE * TOLERANCE);
    for _ in 0..MAX_ITERATIONS {
        if dot(&r, &r).cmple(stop).all() {
            break;
        }
        apply(&p, &mut ap);
        let alpha = ratio(rz, dot(&p, &ap));
        for k in 0..n {
            x[k] += alpha * p[k];
            r[k] -= alpha * ap[k];
        }
        for k in 0..n {
            z[k] = r[k] / diagonal[k];
        }
        let next = dot(&r, &z);
        let beta = ratio(next, rz);
        rz = next;
        for k in 0..n {
            p[k] = z[k] + beta * p[k];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bake::{TEXEL_DILATED, TEXEL_EMPTY, TEXEL_SAMPLED};

    /// A 16 × 8 map of two 6 × 6 charts (texels 1..7 and 9..15 across, 1..7 down, both sampled, with a
    /// ring of dilated texels around each), the right edge of the left chart the same 3D edge as the
    /// left edge of the right chart; the left chart holds `left(x, y)`, the right `right(x, y)`.
    struct TwoCharts {
        texels: Vec<Vec3>,
        mask: Vec<u8>,
        seams: Vec<SeamEdge>,
    }

    const W: u32 = 16;
    const H: u32 = 8;

    fn two_charts(left: impl Fn(u32, u32) -> f32, right: impl Fn(u32, u32) -> f32) -> TwoCharts {
        let mut texels = vec![Vec3::ZERO; (W * H) as usize];
        let mut mask = vec![TEXEL_EMPTY; (W * H) as usize];
        for y in 0..H {
            for x in 0..W {
                let i = (y * W + x) as usize;
                let (inner, value) = if x < 8 { ((1..7).contains(&x) && (1..7).contains(&y), left(x, y)) } else { ((9..15).contains(&x) && (1..7).contains(&y), right(x, y)) };
                texels[i] = Vec3::new(value, 0.5 * value, 2.0 * value);
                mask[i] = if inner { TEXEL_SAMPLED } else { TEXEL_DILATED };
            }
        }
        let p = |x: f64, y: f64| DVec2::new(x, y);
        // The left chart's right edge runs down at x = 7, the right chart's left edge up at x = 9.
        let seams = vec![SeamEdge { a: [p(7.0, 1.0), p(7.0, 7.0)], b: [p(9.0, 7.0), p(9.0, 1.0)] }];
        TwoCharts { texels, mask, seams }
    }

    fn lookup(texels: &[Vec3], q: DVec2) -> DVec3 {
        bilinear(W, H, q).iter().map(|&(i, w)| texels[i].as_dvec3() * w).sum()
    }

    #[test]
    fn a_step_across_a_seam_is_erased_and_far_texels_keep_their_values() {
        let mut m = two_charts(|_, y| 1.0 + 0.1 * y as f32, |_, y| 0.5 + 0.05 * (7 - y) as f32);
        let start = m.texels.clone();
        let r = stitch(W, H, &mut m.texels, &m.mask, &m.seams);
        assert_eq!(r.samples, 25, "four per texel of a 6-texel edge, both ends included");
        assert!(r.step_before > 0.9, "{r:?}");
        assert!(r.step_after < 0.02 * r.step_before, "{r:?}");
        // Brute force: the two lookups everywhere along the seam, also between the sample points.
        let s = m.seams[0];
        for k in 0..=60 {
            let f = k as f64 / 60.0;
            let (a, b) = (lookup(&m.texels, s.a[0].lerp(s.a[1], f)), lookup(&m.texels, s.b[0].lerp(s.b[1], f)));
            let before = (lookup(&start, s.a[0].lerp(s.a[1], f)) - lookup(&start, s.b[0].lerp(s.b[1], f))).abs().max_element();
            assert!((a - b).abs().max_element() < 0.05 * before.max(0.1), "at {f}: {a} vs {b} (step before {before})");
        }
        // Only the two columns each side of the seam (the texels its lookups read) may change.
        for y in 0..H {
            for x in 0..W {
                let i = (y * W + x) as usize;
                if !(6..=9).contains(&x) {
                    assert_eq!(m.texels[i], start[i], "({x}, {y}) is far from the seam");
                }
            }
        }
        assert!(m.texels != start);
    }

    #[test]
    fn a_map_without_a_step_or_without_seams_is_unchanged_bit_for_bit() {
        // A constant on both sides: nothing to stitch (the right-hand side is zero up to the rounding of
        // the weights, far below half an f32 ulp of the texels).
        let mut c = two_charts(|_, _| 0.7, |_, _| 0.7);
        let start = c.texels.clone();
        let r = stitch(W, H, &mut c.texels, &c.mask, &c.seams);
        assert_eq!(r.samples, 25);
        assert!(r.step_before < 1e-12 && r.step_after < 1e-12, "{r:?}");
        assert_eq!(c.texels, start);
        // A step but no seam.
        let mut m = two_charts(|x, y| (x * y) as f32, |x, y| (x + y) as f32);
        let start = m.texels.clone();
        assert_eq!(stitch(W, H, &mut m.texels, &m.mask, &[]), SeamReport::default());
        assert_eq!(m.texels, start);
    }

    #[test]
    fn lookups_that_read_empty_texels_are_skipped_and_empty_texels_never_change() {
        let mut m = two_charts(|_, _| 1.0, |_, _| 0.0);
        // The right chart's dilated ring is gone: every lookup on its side reads an empty texel.
        for y in 0..H {
            let i = (y * W + 8) as usize;
            m.mask[i] = TEXEL_EMPTY;
            m.texels[i] = Vec3::ZERO;
        }
        let start = m.texels.clone();
        let r = stitch(W, H, &mut m.texels, &m.mask, &m.seams);
        assert_eq!(r, SeamReport::default());
        assert_eq!(m.texels, start);
    }

    /// Two quads side by side in 3D, `(0..1) × (0..1)` and `(1..2) × (0..1)` at z = 0, each its own
    /// chart; the shared 3D edge x = 1 is split into two vertices per end (as glTF does).
    fn two_quads(normals: Vec<Vec3>) -> (MeshData, Vec<[DVec2; 3]>) {
        let v = |x: f32, y: f32| Vec3::new(x, y, 0.0);
        let positions = vec![v(0.0, 0.0), v(1.0, 0.0), v(1.0, 1.0), v(0.0, 1.0), v(1.0, 0.0), v(2.0, 0.0), v(2.0, 1.0), v(1.0, 1.0)];
        let uv = [(1.0, 1.0), (7.0, 1.0), (7.0, 7.0), (1.0, 7.0), (9.0, 1.0), (15.0, 1.0), (15.0, 7.0), (9.0, 7.0)].map(|(x, y)| DVec2::new(x, y));
        let indices = vec![0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7];
        let mesh = MeshData { positions, normals, indices, ..Default::default() };
        let corners = (0..4).map(|t| mesh.triangle(t).map(|i| uv[i as usize])).collect();
        (mesh, corners)
    }

    #[test]
    fn seams_are_3d_edges_at_two_places_of_the_map_with_one_normal() {
        let (mesh, corners) = two_quads(Vec::new());
        let seams = find(&mesh, &corners);
        assert_eq!(seams.len(), 1, "the inner diagonals are no seams, the outer edges are used once");
        let p = |x: f64, y: f64| DVec2::new(x, y);
        let (left, right) = ([p(7.0, 1.0), p(7.0, 7.0)], [p(9.0, 1.0), p(9.0, 7.0)]);
        // Ordered so that a[k] and b[k] are one point ((1, 0, 0) first: its key is the smaller).
        assert!([seams[0].a, seams[0].b] == [left, right] || [seams[0].a, seams[0].b] == [right, left], "{:?}", seams[0]);
        // Folded along the edge (a hard edge, the vertex normals differ): no seam.
        let folded: Vec<Vec3> = (0..8).map(|i| if i < 4 { Vec3::Z } else { Vec3::X }).collect();
        let (mesh, corners) = two_quads(folded);
        assert!(find(&mesh, &corners).is_empty());
        // The same UVs on both sides: one chart, no seam.
        let (mesh, mut corners) = two_quads(vec![Vec3::Z; 8]);
        assert_eq!(find(&mesh, &corners).len(), 1);
        for c in corners[2..].iter_mut().flatten() {
            *c -= DVec2::new(2.0, 0.0);
        }
        assert!(find(&mesh, &corners).is_empty());
    }
}
