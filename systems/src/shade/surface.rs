//! What the shading kernels know about a hit point: its position with a conservative rounding-error
//! bound, geometric and shading normals, texture coordinates and vertex colour.

use glam::{Vec2, Vec3, Vec4};

use crate::accel::bvh::Instance;
use crate::accel::packet::simd::{cross_scale, nudge, Backend};
use crate::accel::ray::gamma;

/// `a × b` scaled by `k²`, and `k`: a power of two that brings the larger coordinate of `a` and `b`
/// into [1, 2), so the product and its squared length neither overflow (edges beyond about 4e9 m
/// make `|a × b|²` pass `f32::MAX`) nor underflow (edges below about 1e-10 m). A power of two scales
/// exactly (unless a coordinate is so much smaller than the largest that it underflows): where the
/// plain product is finite, the scaled one is the same bits times `k²`, and its normalised
/// direction is the same bits.
#[inline]
pub fn scaled_cross(a: Vec3, b: Vec3) -> (Vec3, f32) {
    let k = cross_scale(a.abs().max_element().max(b.abs().max_element()));
    ((a * k).cross(b * k), k)
}

/// A point on a surface, in render space.
#[derive(Clone, Copy, Debug, Default)]
pub struct SurfacePoint {
    /// Reconstructed from barycentrics (never from `o + t·d`).
    pub p: Vec3,
    /// Per-axis bound on the rounding error of `p`.
    pub p_error: Vec3,
    /// Where shadow rays toward lights start when the shadow-terminator fix is on (before their
    /// error-bound offset): `p` lifted off the flat triangle toward the smooth surface its vertex
    /// normals describe ([`terminator_offset`]). Equal to `p` on meshes without vertex normals and
    /// wherever the vertex normals do not lift it (flat or concave).
    pub p_shadow: Vec3,
    /// Per-axis bound on the rounding error of `p_shadow` (it covers the lift's own rounding).
    pub p_shadow_error: Vec3,
    /// Unit geometric normal, on the side facing `toward` (the viewer).
    pub ng: Vec3,
    /// Unit shading normal (interpolated, or `ng` without vertex normals), on the same side as `ng`.
    pub ns: Vec3,
    pub uv: [Vec2; 2],
    /// Vertex colour (1 where the mesh has none).
    pub color: Vec4,
    /// Render-space tangent (xyz, not unit) and bitangent sign (w), turned with `ns` when `ns` was
    /// turned toward the viewer (so that the normal map's frame turns whole); zero without tangents.
    pub tangent: Vec4,
    /// Width of the point's texture footprint in the units of each UV set (`crate::shade::footprint`);
    /// 0 (what [`surface_point`] gives) reads textures at full resolution.
    pub uv_footprint: [f32; 2],
}

/// Which interpolated vertex attributes a shading kernel will read (see `analyse_scene`). An attribute
/// left out reads as its "absent" value (UV 0, colour 1), exactly what a mesh without it gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AttributeNeeds {
    /// `TEXCOORD_0`, `TEXCOORD_1`.
    pub uv: [bool; 2],
    /// `COLOR_0`.
    pub color: bool,
    /// `TANGENT` (normal maps).
    pub tangent: bool,
}

impl AttributeNeeds {
    pub const ALL: Self = Self { uv: [true, true], color: true, tangent: true };
}

/// The surface point of `instance`'s triangle `triangle` at barycentrics `(u, v)` (weights of vertices 1
/// and 2), with normals turned toward the side `toward` points to (for a camera hit: `-ray.direction`).
///
/// Degenerate input gives finite output: a zero-length geometric normal (a zero-area triangle, which
/// the watertight test never reports, or a transform that collapses it) becomes `toward` (or +Z when
/// `toward` is zero too); a zero-length or non-finite interpolated vertex normal falls back to `ng`.
pub fn surface_point(inst: &Instance, triangle: u32, u: f32, v: f32, toward: Vec3) -> SurfacePoint {
    surface_point_needs(inst, triangle, u, v, toward, AttributeNeeds::ALL, true)
}

/// [`surface_point`], interpolating only the attributes in `needs`, and lifting `p_shadow` off the
/// triangle ([`terminator_offset`]) only when `lift` is set (else `p_shadow` is `p`): only points that
/// send shadow rays with the shadow-terminator fix on need it.
///
/// Cost of the lift, measured with callgrind on the default scene (320×180, one thread, test profile):
/// `shade_hits` +14 % instructions, the frame +6 %. Computing it in a second pass over the triangle
/// (reloading vertices, scalar `Vec3` arithmetic) had cost +34 % and +13 %.
#[inline]
pub fn surface_point_needs(inst: &Instance, triangle: u32, u: f32, v: f32, toward: Vec3, needs: AttributeNeeds, lift: bool) -> SurfacePoint {
    let mesh = &*inst.mesh;
    let [i0, i1, i2] = mesh.triangle(triangle as usize).map(|i| i as usize);
    let w = 1.0 - u - v;
    let [p0, p1, p2] = [i0, i1, i2].map(|i| inst.local_position(i as u32));
    let local = w * p0 + u * p1 + v * p2;
    // pbrt-v4 §6.8.6: error of the barycentric combination, then of the affine transform.
    let local_error = gamma(7) * ((w * p0).abs() + (u * p1).abs() + (v * p2).abs());
    let m = inst.render_from_local;
    let p = m.transform_point3(local);
    let abs_m = glam::Mat3A::from_cols(m.matrix3.x_axis.abs(), m.matrix3.y_axis.abs(), m.matrix3.z_axis.abs());
    let p_error = Vec3::from((gamma(3) + 1.0) * (abs_m * glam::Vec3A::from(local_error)))
        + gamma(3) * (Vec3::from(abs_m * glam::Vec3A::from(local.abs())) + Vec3::from(m.translation.abs()));

    let n_local = scaled_cross(p1 - p0, p2 - p0).0;
    let mut ng = (inst.render_from_local_normal * n_local).normalize_or_zero();
    if ng == Vec3::ZERO {
        ng = toward.normalize_or(Vec3::Z);
    }
    let flipped = ng.dot(toward) < 0.0;
    if flipped {
        ng = -ng;
    }
    let mut ns = ng;
    let mut turned = false;
    let (mut p_shadow, mut p_shadow_error) = (p, p_error);
    if let Some(normals) = mesh.corner_normals(triangle as usize) {
        let n = w * normals[0] + u * normals[1] + v * normals[2];
        let n = (inst.render_from_local_normal * n).normalize_or_zero();
        if n != Vec3::ZERO {
            turned = n.dot(ng) < 0.0;
            ns = if turned { -n } else { n };
        }
        if lift {
            let front = if flipped { -n_local } else { n_local };
            let (offset, offset_error) = terminator_offset(local, local_error, [w, u, v], [p0, p1, p2], normals, front);
            if offset != Vec3::ZERO {
                // pbrt-v4 §6.8.6's rules: `p`'s bound, the linear map of a vector that carries an
                // error, one sum.
                let offset = glam::Vec3A::from(offset);
                p_shadow = p + Vec3::from(m.matrix3 * offset);
                p_shadow_error = p_error
                    + Vec3::from((gamma(3) + 1.0) * (abs_m * glam::Vec3A::from(offset_error)) + gamma(3) * (abs_m * offset.abs()))
                    + gamma(1) * p_shadow.abs();
            }
        }
    }
    let (uv, color, tangent) = attributes(inst, [i0, i1, i2], [w, u, v], needs, turned);
    SurfacePoint { p, p_error, p_shadow, p_shadow_error, ng, ns, uv, color, tangent, uv_footprint: [0.0; 2] }
}

/// Hits [`surface_points`] takes at once.
pub const LANES: usize = 8;

/// Up to [`LANES`] hits on one instance for [`surface_points`], a lane per hit: the triangle, the
/// barycentrics and the direction of the ray that found it (the side to face is
/// `-direction.normalize_or_zero()`, computed in lanes). Lanes `n..` hold whatever an earlier use
/// left there; nothing computed from them is used.
#[derive(Clone, Copy, Debug, Default)]
pub struct HitLanes {
    /// The lanes in use.
    pub n: usize,
    pub triangle: [u32; LANES],
    pub u: [f32; LANES],
    pub v: [f32; LANES],
    /// By axis and lane.
    pub direction: [[f32; LANES]; 3],
}

impl HitLanes {
    /// No lanes in use.
    #[inline(always)]
    pub fn clear(&mut self) {
        self.n = 0;
    }

    /// Puts a hit in the next lane (panics when all [`LANES`] are in use).
    #[inline(always)]
    pub fn push(&mut self, triangle: u32, u: f32, v: f32, direction: Vec3) {
        let l = self.n;
        self.triangle[l] = triangle;
        (self.u[l], self.v[l]) = (u, v);
        set_lane3(&mut self.direction, l, direction);
        self.n = l + 1;
    }

    /// Lane `l`'s unit direction back along the ray, which [`surface_points`] turns normals toward:
    /// the scalar form of what it computes in lanes (`PointLanes::toward`).
    pub fn toward(&self, l: usize) -> Vec3 {
        -lane3(&self.direction, l).normalize_or_zero()
    }
}

/// What [`surface_points`] computed in lanes, by axis and lane (`p[axis][lane]`), for the lighting
/// kernels that go on in lanes (`crate::shade::light_lanes`).
#[derive(Clone, Copy, Debug, Default)]
pub struct PointLanes {
    pub p: [[f32; LANES]; 3],
    pub p_error: [[f32; LANES]; 3],
    pub p_shadow: [[f32; LANES]; 3],
    pub p_shadow_error: [[f32; LANES]; 3],
    pub ng: [[f32; LANES]; 3],
    pub ns: [[f32; LANES]; 3],
    /// The hits' [`HitLanes::toward`] (the unit direction to the eye, for camera hits).
    pub toward: [[f32; LANES]; 3],
}

/// Lane `l` of `x` (by axis) as a vector.
#[inline(always)]
pub fn lane3(x: &[[f32; LANES]; 3], l: usize) -> Vec3 {
    Vec3::new(x[0][l], x[1][l], x[2][l])
}

/// Sets lane `l` of `x` (by axis) to `v`.
#[inline(always)]
pub fn set_lane3(x: &mut [[f32; LANES]; 3], l: usize, v: Vec3) {
    for (a, axis) in x.iter_mut().enumerate() {
        axis[l] = v[a];
    }
}

/// [`surface_point_needs`] for the `hits.n` hits on one instance, written to `out[..hits.n]`:
/// the same values bit for bit, computed a lane per hit in SIMD registers (positions and their
/// error bounds, both normals and the shadow-terminator lift; the attributes per hit). Each step is
/// the scalar function's operation in the same order on the same values (IEEE operations round the
/// same in every lane; nothing is fused or reordered), with AVX2 where the CPU has it. `lanes` gets
/// the same points in lanes; an empty `out` asks for the lanes only (no attributes).
pub fn surface_points(inst: &Instance, hits: &HitLanes, needs: AttributeNeeds, lift: bool, out: &mut [SurfacePoint], lanes: &mut PointLanes) {
    assert!(hits.n > 0 && hits.n <= LANES && (out.is_empty() || out.len() >= hits.n));
    #[cfg(target_arch = "x86_64")]
    if crate::accel::packet::simd::avx2::available() {
        // SAFETY: the CPU has AVX2 and the bit-manipulation instructions (`avx2::available`).
        return unsafe { surface_points_avx2(inst, hits, needs, lift, out, lanes) };
    }
    // SAFETY: the scalar backend runs anywhere.
    unsafe { surface_points_with::<crate::accel::packet::simd::scalar::Scalar>(inst, hits, needs, lift, out, lanes) }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
unsafe fn surface_points_avx2(inst: &Instance, hits: &HitLanes, needs: AttributeNeeds, lift: bool, out: &mut [SurfacePoint], lanes: &mut PointLanes) {
    surface_points_with::<crate::accel::packet::simd::avx2::Avx2>(inst, hits, needs, lift, out, lanes)
}

/// `[e(0), e(1), e(2)]` for an expression `e` of the index (written out, not `array::map`: a
/// closure is a function of its own, compiled without the caller's SIMD target features).
macro_rules! v3 {
    ($i:ident => $e:expr) => {
        [
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
        ]
    };
}
pub(crate) use v3;

/// A vector per lane: `[x, y, z]`, each a register of `B`.
pub(crate) type V3<B> = [<B as Backend<LANES>>::F; 3];

/// The lane arithmetic of [`surface_points`], each function glam's operation order.
pub(crate) struct Lanes<B>(std::marker::PhantomData<B>);

impl<B: Backend<LANES>> Lanes<B> {
    /// `m · v` as glam's `Mat3A * Vec3A`: `(c0·x + c1·y) + c2·z`.
    #[inline(always)]
    pub(crate) unsafe fn mat(cols: &[Vec3; 3], v: &V3<B>) -> V3<B> {
        v3!(a => B::add(B::add(B::mul(B::splat(cols[0][a]), v[0]), B::mul(B::splat(cols[1][a]), v[1])), B::mul(B::splat(cols[2][a]), v[2])))
    }
    /// `(x·x' + y·y') + z·z'`.
    #[inline(always)]
    pub(crate) unsafe fn dot(a: &V3<B>, b: &V3<B>) -> B::F {
        B::add(B::add(B::mul(a[0], b[0]), B::mul(a[1], b[1])), B::mul(a[2], b[2]))
    }
    #[inline(always)]
    pub(crate) unsafe fn neg(v: &V3<B>) -> V3<B> {
        v3!(i => B::mul(v[i], B::splat(-1.0)))
    }
    #[inline(always)]
    pub(crate) unsafe fn abs(v: &V3<B>) -> V3<B> {
        v3!(i => B::abs(v[i]))
    }
    #[inline(always)]
    pub(crate) unsafe fn select(m: B::M, a: &V3<B>, b: &V3<B>) -> V3<B> {
        v3!(i => B::select(m, a[i], b[i]))
    }
    #[inline(always)]
    pub(crate) unsafe fn is_zero(v: &V3<B>) -> B::M {
        let zero = B::splat(0.0);
        B::and(B::and(B::eq(v[0], zero), B::eq(v[1], zero)), B::eq(v[2], zero))
    }
    /// glam's `normalize_or(fallback)`.
    #[inline(always)]
    pub(crate) unsafe fn normalize_or(v: &V3<B>, fallback: &V3<B>) -> V3<B> {
        let rcp = B::div(B::splat(1.0), B::sqrt(Self::dot(v, v)));
        let keep = B::and(B::lt(B::abs(rcp), B::splat(f32::INFINITY)), B::gt(rcp, B::splat(0.0)));
        v3!(i => B::select(keep, B::mul(v[i], rcp), fallback[i]))
    }
    /// `w·a + u·b + v·c` per axis, glam's order.
    #[inline(always)]
    pub(crate) unsafe fn blend(b: &[B::F; 3], p: &[V3<B>; 3]) -> V3<B> {
        v3!(a => B::add(B::add(B::mul(b[0], p[0][a]), B::mul(b[1], p[1][a])), B::mul(b[2], p[2][a])))
    }
    /// `f32::max` (a NaN argument gives the other).
    #[inline(always)]
    pub(crate) unsafe fn fmax(a: B::F, b: B::F) -> B::F {
        B::select(B::eq(b, b), B::max(a, b), a)
    }
    /// The lanes of `x` (by axis) in registers.
    #[inline(always)]
    pub(crate) unsafe fn load(x: &[[f32; LANES]; 3]) -> V3<B> {
        v3!(a => B::load(&x[a]))
    }
    /// `max(max(x, y), z)` with glam's `max_element` comparison.
    #[inline(always)]
    pub(crate) unsafe fn max_element(v: &V3<B>) -> B::F {
        B::max(B::max(v[0], v[1]), v[2])
    }
    /// Every component finite.
    #[inline(always)]
    pub(crate) unsafe fn is_finite(v: &V3<B>) -> B::M {
        let inf = B::splat(f32::INFINITY);
        B::and(B::and(B::lt(B::abs(v[0]), inf), B::lt(B::abs(v[1]), inf)), B::lt(B::abs(v[2]), inf))
    }
}

#[inline(always)]
unsafe fn surface_points_with<B: Backend<LANES>>(inst: &Instance, hits: &HitLanes, needs: AttributeNeeds, lift: bool, out: &mut [SurfacePoint], lanes: &mut PointLanes) {
    type L<B> = Lanes<B>;
    let s = B::splat;
    let mesh = &*inst.mesh;
    let n = hits.n;
    let origin = inst.blas.origin;
    let m = inst.render_from_local;
    let cols = [Vec3::from(m.matrix3.x_axis), Vec3::from(m.matrix3.y_axis), Vec3::from(m.matrix3.z_axis)];
    let abs_cols = cols.map(Vec3::abs);
    let normal_cols = [inst.render_from_local_normal.x_axis, inst.render_from_local_normal.y_axis, inst.render_from_local_normal.z_axis].map(Vec3::from);
    let translation = Vec3::from(m.translation);

    // The lanes' triangles and their corners (unused lanes repeat the last hit's, which the gathers
    // may read).
    let mut index = [[0usize; LANES]; 3];
    let mut triangle = [0usize; LANES];
    for l in 0..LANES {
        triangle[l] = hits.triangle[l.min(n - 1)] as usize;
        let corners = mesh.triangle(triangle[l]);
        for j in 0..3 {
            index[j][l] = corners[j] as usize;
        }
    }
    let positions = mesh.positions.as_ptr() as *const [f32; 3];
    let p: [V3<B>; 3] = v3!(j => {
        let q = B::gather3(positions, &index[j]);
        v3!(a => B::sub(q[a], s(origin[a])))
    });
    let (u, v) = (B::load(&hits.u), B::load(&hits.v));
    let zero: V3<B> = [s(0.0), s(0.0), s(0.0)];
    // `HitLanes::toward`: glam's `normalize_or_zero`, then the negation.
    let toward = L::<B>::neg(&L::<B>::normalize_or(&L::<B>::load(&hits.direction), &zero));
    lanes.toward = store3::<B>(&toward);
    let w = B::sub(B::sub(s(1.0), u), v);
    let b = [w, u, v];

    // The point and its error bound (pbrt-v4 §6.8.6), as in `surface_point_needs`.
    let terms: [V3<B>; 3] = v3!(j => v3!(a => B::mul(b[j], p[j][a])));
    let local: V3<B> = v3!(a => B::add(B::add(terms[0][a], terms[1][a]), terms[2][a]));
    let local_error: V3<B> = v3!(a => B::mul(s(gamma(7)), B::add(B::add(B::abs(terms[0][a]), B::abs(terms[1][a])), B::abs(terms[2][a]))));
    let pos = L::<B>::mat(&cols, &local);
    let pos: V3<B> = v3!(a => B::add(pos[a], s(translation[a])));
    let bound = L::<B>::mat(&abs_cols, &local_error);
    let bound_abs = L::<B>::mat(&abs_cols, &L::<B>::abs(&local));
    let p_error: V3<B> = v3!(a => B::add(B::mul(s(gamma(3) + 1.0), bound[a]), B::mul(s(gamma(3)), B::add(bound_abs[a], s(translation[a].abs())))));

    // The geometric normal: `scaled_cross` of the edges, to render space, normalised, facing `toward`.
    let e1: V3<B> = v3!(a => B::sub(p[1][a], p[0][a]));
    let e2: V3<B> = v3!(a => B::sub(p[2][a], p[0][a]));
    let k = B::cross_scale(L::<B>::fmax(L::<B>::max_element(&L::<B>::abs(&e1)), L::<B>::max_element(&L::<B>::abs(&e2))));
    let (ea, eb): (V3<B>, V3<B>) = (v3!(a => B::mul(e1[a], k)), v3!(a => B::mul(e2[a], k)));
    let n_local: V3<B> = [
        B::sub(B::mul(ea[1], eb[2]), B::mul(eb[1], ea[2])),
        B::sub(B::mul(ea[2], eb[0]), B::mul(eb[2], ea[0])),
        B::sub(B::mul(ea[0], eb[1]), B::mul(eb[0], ea[1])),
    ];
    let mut ng = L::<B>::normalize_or(&L::<B>::mat(&normal_cols, &n_local), &zero);
    // Only a degenerate triangle (or transform) gives a zero normal: the fallback is computed when a
    // lane needs it.
    let degenerate = L::<B>::is_zero(&ng);
    if B::bits(degenerate) != 0 {
        let fallback = L::<B>::normalize_or(&toward, &[s(0.0), s(0.0), s(1.0)]);
        ng = L::<B>::select(degenerate, &fallback, &ng);
    }
    let flipped = B::lt(L::<B>::dot(&ng, &toward), s(0.0));
    ng = L::<B>::select(flipped, &L::<B>::neg(&ng), &ng);

    // The shading normal and the shadow-terminator lift, where the mesh has normals.
    let mut ns = ng;
    let mut turned_lanes = B::lt(s(1.0), s(0.0));
    let (mut p_shadow, mut p_shadow_error) = (pos, p_error);
    if mesh.has_normals() {
        let normals: [V3<B>; 3] = if !mesh.face_normals.is_empty() {
            let n = B::gather3(mesh.face_normals.as_ptr() as *const [f32; 3], &triangle);
            [n, n, n]
        } else {
            v3!(j => B::gather3(mesh.normals.as_ptr() as *const [f32; 3], &index[j]))
        };
        let shading = L::<B>::normalize_or(&L::<B>::mat(&normal_cols, &L::<B>::blend(&b, &normals)), &zero);
        let none = L::<B>::is_zero(&shading);
        // A zero normal has a zero dot product, never below 0: it is not turned.
        let turned = B::lt(L::<B>::dot(&shading, &ng), s(0.0));
        turned_lanes = turned;
        ns = L::<B>::select(none, &ng, &L::<B>::select(turned, &L::<B>::neg(&shading), &shading));
        if lift {
            // `terminator_offset`, in lanes.
            let front = L::<B>::select(flipped, &L::<B>::neg(&n_local), &n_local);
            let (mut offset, mut offset_error) = (zero, zero);
            for j in 0..3 {
                let ni = normals[j];
                let ni = L::<B>::select(B::lt(L::<B>::dot(&ni, &front), s(0.0)), &L::<B>::neg(&ni), &ni);
                let to_p: V3<B> = v3!(a => B::sub(local[a], p[j][a]));
                let d = L::<B>::dot(&to_p, &ni);
                let e: V3<B> = v3!(a => B::add(local_error[a], B::mul(s(gamma(4)), B::abs(to_p[a]))));
                let ni_abs = L::<B>::abs(&ni);
                let d_error = L::<B>::dot(&e, &ni_abs);
                let take = B::lt(d, B::mul(d_error, s(-1.0)));
                let bi = B::max(b[j], s(0.0));
                let sj = B::mul(B::mul(bi, s(-1.0)), d);
                let grow = B::add(B::mul(s(gamma(4)), sj), B::mul(bi, d_error));
                for a in 0..3 {
                    offset[a] = B::select(take, B::add(offset[a], B::mul(sj, ni[a])), offset[a]);
                    offset_error[a] = B::select(take, B::add(offset_error[a], B::mul(grow, ni_abs[a])), offset_error[a]);
                }
            }
            let moved = L::<B>::mat(&cols, &offset);
            let bound = L::<B>::mat(&abs_cols, &offset_error);
            let bound_abs = L::<B>::mat(&abs_cols, &L::<B>::abs(&offset));
            let still = L::<B>::is_zero(&offset);
            for a in 0..3 {
                let q = B::add(pos[a], moved[a]);
                let e = B::add(B::add(p_error[a], B::add(B::mul(s(gamma(3) + 1.0), bound[a]), B::mul(s(gamma(3)), bound_abs[a]))), B::mul(s(gamma(1)), B::abs(q)));
                p_shadow[a] = B::select(still, pos[a], q);
                p_shadow_error[a] = B::select(still, p_error[a], e);
            }
        }
    }

    lanes.p = store3::<B>(&pos);
    lanes.p_error = store3::<B>(&p_error);
    lanes.p_shadow = store3::<B>(&p_shadow);
    lanes.p_shadow_error = store3::<B>(&p_shadow_error);
    lanes.ng = store3::<B>(&ng);
    lanes.ns = store3::<B>(&ns);
    let PointLanes { p: pos, p_error, p_shadow, p_shadow_error, ng, ns, .. } = &*lanes;
    let turned = B::bits(turned_lanes);
    let mut wuv = [[0.0f32; LANES]; 3];
    for (j, x) in b.iter().enumerate() {
        B::store(&mut wuv[j], *x);
    }
    for (l, o) in out.iter_mut().take(n).enumerate() {
        let corners = [index[0][l], index[1][l], index[2][l]];
        let (uv, color, tangent) = attributes(inst, corners, [wuv[0][l], wuv[1][l], wuv[2][l]], needs, turned >> l & 1 != 0);
        *o = SurfacePoint {
            p: lane3(pos, l),
            p_error: lane3(p_error, l),
            p_shadow: lane3(p_shadow, l),
            p_shadow_error: lane3(p_shadow_error, l),
            ng: lane3(ng, l),
            ns: lane3(ns, l),
            uv,
            color,
            tangent,
            uv_footprint: [0.0; 2],
        };
    }
}

/// The lanes of `x`, by axis.
#[inline(always)]
pub(crate) unsafe fn store3<B: Backend<LANES>>(x: &V3<B>) -> [[f32; LANES]; 3] {
    let mut a = [[0.0f32; LANES]; 3];
    for i in 0..3 {
        B::store(&mut a[i], x[i]);
    }
    a
}

/// The interpolated attributes of a surface point on the triangle of vertices `i` at barycentrics
/// `b` (weights of vertices 0, 1, 2): both UV sets, the vertex colour and the render-space tangent,
/// turned when the shading normal was (`turned`); each left at its absent value unless `needs` it.
#[inline(always)]
fn attributes(inst: &Instance, [i0, i1, i2]: [usize; 3], [w, u, v]: [f32; 3], needs: AttributeNeeds, turned: bool) -> ([Vec2; 2], Vec4, Vec4) {
    let mesh = &*inst.mesh;
    let mut tangent = Vec4::ZERO;
    if needs.tangent && !mesh.tangents.is_empty() {
        let t = w * mesh.tangents[i0] + u * mesh.tangents[i1] + v * mesh.tangents[i2];
        let sign = if mesh.tangents[i0].w < 0.0 { -1.0 } else { 1.0 };
        let t = Vec3::from(inst.render_from_local.matrix3 * glam::Vec3A::from(t.truncate()));
        tangent = if turned { (-t).extend(-sign) } else { t.extend(sign) };
    }
    let interp2 = |a: &Vec<Vec2>, need: bool| if a.is_empty() || !need { Vec2::ZERO } else { w * a[i0] + u * a[i1] + v * a[i2] };
    let color = if mesh.colors.is_empty() || !needs.color {
        Vec4::ONE
    } else {
        w * mesh.colors[i0] + u * mesh.colors[i1] + v * mesh.colors[i2]
    };
    ([interp2(&mesh.uv0, needs.uv[0]), interp2(&mesh.uv1, needs.uv[1])], color, tangent)
}

/// The shadow-terminator lift of a point on a smooth-shaded triangle, and a per-axis bound on its
/// rounding error: Hanika, "Hacking the Shadow Terminator", Ray Tracing Gems II (2021), ch. 4. The
/// point `p = Σ bᵢ·vᵢ` is projected onto the tangent plane of each vertex normal `nᵢ` (unit), only
/// where that moves it outwards, and the projections are averaged with the same barycentrics:
/// `p' = p − Σ bᵢ·min(0, (p − vᵢ)·nᵢ)·nᵢ`; the lift is `p' − p`. Shadow rays from `p'` leave a
/// coarse sphere as they would leave the smooth sphere its normals describe, so a point whose shading
/// normal faces the light is not shadowed by its own flat triangle (the saw-tooth terminator).
///
/// Each `nᵢ` is first turned to the side of `front` (the local geometric normal on the side the
/// shading normal is on: every shadow ray `light_point` casts leaves from that side of the shading
/// surface, even one that leaves the flat triangle from behind). The lift is then a sum of
/// non-negative multiples of normals on `front`'s side: it never moves the point inwards. Terms whose
/// `(p − vᵢ)·nᵢ` is not negative beyond its own rounding are left out, so the lift is exactly zero on a
/// flat mesh (all `nᵢ` equal to the face normal) and wherever the mesh is concave. All in local space,
/// with `p_error` the bound on `p`'s rounding; negative barycentrics (rounding of `1 − u − v`) count as 0.
#[inline(always)]
pub fn terminator_offset(p: Vec3, p_error: Vec3, b: [f32; 3], v: [Vec3; 3], n: [Vec3; 3], front: Vec3) -> (Vec3, Vec3) {
    use glam::Vec3A;
    let (p, p_error, front) = (Vec3A::from(p), Vec3A::from(p_error), Vec3A::from(front));
    let mut lift = Vec3A::ZERO;
    let mut error = Vec3A::ZERO;
    for i in 0..3 {
        let ni = Vec3A::from(n[i]);
        let ni = if ni.dot(front) < 0.0 { -ni } else { ni };
        let to_p = p - Vec3A::from(v[i]);
        let d = to_p.dot(ni);
        // Rounding of `d`: `p`'s own error, the subtraction (γ(1)) and the dot product (γ(3)).
        let d_error = (p_error + gamma(4) * to_p.abs()).dot(ni.abs());
        if d < -d_error {
            let bi = b[i].max(0.0);
            let s = -bi * d;
            lift += s * ni;
            // Rounding of `s·nᵢ` and the sum (γ(4)), and `d`'s error carried through.
            error += (gamma(4) * s + bi * d_error) * ni.abs();
        }
    }
    (lift.into(), error.into())
}

/// A shadow-ray origin that cannot re-hit the surface it leaves: `p` pushed along `ng` past its error
/// bound, toward the side `w` points to, then rounded away from the surface (pbrt-v4 §6.8.6).
#[inline(always)]
pub fn offset_ray_origin(s: &SurfacePoint, w: Vec3) -> Vec3 {
    offset_point(s.p, s.p_error, s.ng, w)
}

/// The shadow-ray origin toward a light in direction `w`: [`offset_ray_origin`] of `p_shadow` with the
/// shadow-terminator fix (`terminator`), of `p` without.
#[inline(always)]
pub fn shadow_ray_origin(s: &SurfacePoint, w: Vec3, terminator: bool) -> Vec3 {
    if terminator {
        offset_point(s.p_shadow, s.p_shadow_error, s.ng, w)
    } else {
        offset_point(s.p, s.p_error, s.ng, w)
    }
}

/// [`offset_ray_origin`] for any point `p` with error bound `p_error` on a surface of unit normal `ng`.
#[inline(always)]
pub fn offset_point(p: Vec3, p_error: Vec3, ng: Vec3, w: Vec3) -> Vec3 {
    let d = ng.abs().dot(p_error);
    let mut offset = d * ng;
    if w.dot(ng) < 0.0 {
        offset = -offset;
    }
    let po = p + offset;
    Vec3::new(nudge(po.x, offset.x), nudge(po.y, offset.y), nudge(po.z, offset.z))
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::{DAffine3, DVec3, Quat};
    use hecs::World;

    use super::*;

    #[test]
    fn scaled_cross_keeps_the_direction_bits_and_survives_any_size() {
        let (a, b) = (Vec3::new(0.3, -1.7, 2.2), Vec3::new(-0.9, 0.4, 1.1));
        let plain = a.cross(b).normalize();
        for scale in [1.0f32, 1e-6, 1e6, 3.0] {
            let (c, k) = scaled_cross(a * scale, b * scale);
            assert!(k.log2().fract() == 0.0, "k = {k} is a power of two");
            assert_eq!(c.normalize(), (a * scale).cross(b * scale).normalize(), "scale {scale}: same bits as the plain product");
        }
        for scale in [1e15f32, 1e-15, 1e30, 1e-30] {
            let (c, _) = scaled_cross(a * scale, b * scale);
            assert!((c.normalize() - plain).length() < 1e-5, "scale {scale}: {c}");
        }
        assert_eq!(scaled_cross(Vec3::ZERO, Vec3::ZERO).0, Vec3::ZERO);
    }
    use crate::accel::build_bvh::{build_bvh, BvhCache};
    use crate::scene::components::{Mesh, MeshData, WorldTransform};
    use crate::testing::rng::Rng;

    /// `n` unconnected random triangles (vertices around `centre`), each vertex with a normal from
    /// `normal(rng, face normal)`.
    fn soup(n: usize, centre: Vec3, rng: &mut Rng, normal: impl Fn(&mut Rng, Vec3) -> Vec3) -> MeshData {
        let mut m = MeshData::default();
        for t in 0..n as u32 {
            let c = centre + rng.vec(-1.0, 1.0);
            let p = [c + rng.vec(-0.3, 0.3), c + rng.vec(-0.3, 0.3), c + rng.vec(-0.3, 0.3)];
            let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize();
            m.positions.extend(p);
            m.normals.extend([normal(rng, face), normal(rng, face), normal(rng, face)]);
            m.indices.extend([3 * t, 3 * t + 1, 3 * t + 2]);
        }
        m
    }

    /// The BVH of `mesh` placed by a rotation, a non-uniform scale and a translation.
    fn placed(mesh: MeshData, rng: &mut Rng) -> BvhCache {
        let mut world = World::new();
        let rotation = Quat::from_axis_angle(rng.unit(), rng.range(0.0, 3.0)).as_dquat();
        let scale = DVec3::new(rng.range(0.5, 2.0) as f64, rng.range(0.5, 2.0) as f64, rng.range(0.5, 2.0) as f64);
        let world_from_local = DAffine3::from_scale_rotation_translation(scale, rotation, rng.vec(-5.0, 5.0).as_dvec3());
        world.spawn((Mesh(Arc::new(mesh)), WorldTransform(world_from_local)));
        let mut cache = BvhCache::default();
        build_bvh(&world, DVec3::new(0.5, -0.25, 2.0), &mut cache);
        cache
    }

    /// Random barycentrics (some on edges and at vertices), and a random side to look from.
    fn samples(rng: &mut Rng) -> impl Iterator<Item = (f32, f32, Vec3)> + '_ {
        (0..24).map(|k| {
            let (mut u, mut v) = (rng.f32(), rng.f32());
            if u + v > 1.0 {
                (u, v) = (1.0 - u, 1.0 - v);
            }
            let (u, v) = match k {
                0 => (0.0, 0.0),
                1 => (1.0, 0.0),
                2 => (0.5, 0.0),
                _ => (u, v),
            };
            (u, v, rng.unit())
        })
    }

    #[test]
    fn the_terminator_lift_never_moves_the_shadow_origin_inwards() {
        let mut rng = Rng(17);
        let mut lifted = 0;
        for centre in [Vec3::ZERO, Vec3::new(3e4, -2e4, 1e4)] {
            // Vertex normals anywhere in the hemisphere of either face, so some lean far over.
            let mesh = soup(300, centre, &mut rng, |rng, face| (face + rng.unit() * 0.9).normalize() * if rng.f32() < 0.3 { -1.0 } else { 1.0 });
            let cache = placed(mesh, &mut rng);
            let inst = &cache.scene.instances[0];
            for t in 0..300 {
                let [a, b, c] = inst.mesh.triangle(t).map(|i| {
                    let m = inst.render_from_local;
                    let p = inst.local_position(i).as_dvec3();
                    m.matrix3.x_axis.as_dvec3() * p.x + m.matrix3.y_axis.as_dvec3() * p.y + m.matrix3.z_axis.as_dvec3() * p.z + m.translation.as_dvec3()
                });
                let samples: Vec<_> = samples(&mut rng).collect();
                for (u, v, toward) in samples {
                    let s = surface_point(inst, t as u32, u, v, toward);
                    let ng = s.ng.as_dvec3();
                    // Along ng, p_shadow is not below p by more than their rounding bounds.
                    let along = (s.p_shadow - s.p).as_dvec3().dot(ng);
                    let slack = (s.p_error + s.p_shadow_error).as_dvec3().dot(ng.abs());
                    assert!(along >= -slack, "triangle {t} ({u}, {v}): moved {along:e} along ng (slack {slack:e})");
                    lifted += (along > slack) as usize;
                    // And the shadow origin lies strictly on ng's side of the exact triangle plane,
                    // with the fix as without it.
                    let mut n = (b - a).cross(c - a).normalize();
                    if n.dot(ng) < 0.0 {
                        n = -n;
                    }
                    for terminator in [false, true] {
                        let o = shadow_ray_origin(&s, s.ng, terminator).as_dvec3();
                        assert!((o - a).dot(n) > 0.0, "triangle {t} ({u}, {v}), fix {terminator}: origin below its triangle");
                    }
                }
            }
        }
        assert!(lifted > 1000, "only {lifted} points were lifted");
    }

    #[test]
    fn the_terminator_lift_is_the_identity_on_a_flat_mesh() {
        let mut rng = Rng(5);
        for centre in [Vec3::ZERO, Vec3::new(-7e3, 1e3, 4e4)] {
            let mesh = soup(300, centre, &mut rng, |_, face| face);
            let cache = placed(mesh, &mut rng);
            let inst = &cache.scene.instances[0];
            for t in 0..300u32 {
                let samples: Vec<_> = samples(&mut rng).collect();
                for (u, v, toward) in samples {
                    let s = surface_point(inst, t, u, v, toward);
                    assert_eq!((s.p_shadow, s.p_shadow_error), (s.p, s.p_error), "triangle {t} ({u}, {v})");
                }
            }
        }
    }

    /// Every field of a surface point, as bits.
    fn bits(s: &SurfacePoint) -> Vec<u32> {
        let v3 = |v: Vec3| v.to_array();
        [v3(s.p), v3(s.p_error), v3(s.p_shadow), v3(s.p_shadow_error), v3(s.ng), v3(s.ns)]
            .concat()
            .into_iter()
            .chain(s.uv.iter().flat_map(|uv| uv.to_array()))
            .chain(s.color.to_array())
            .chain(s.tangent.to_array())
            .chain(s.uv_footprint)
            .map(f32::to_bits)
            .collect()
    }

    #[test]
    fn surface_points_in_lanes_are_the_scalar_points_bit_for_bit() {
        let mut rng = Rng(29);
        let mut compared = 0;
        for case in 0..8 {
            let centre = if case % 2 == 0 { Vec3::ZERO } else { Vec3::new(2e4, -3e3, 7e4) };
            // Vertex normals leaning anywhere (some facing away), face normals, or none; a few
            // triangles degenerate (a repeated vertex, or collinear) and attributes on some meshes.
            let mut mesh = soup(200, centre, &mut rng, |rng, face| (face + rng.unit() * 0.9).normalize() * if rng.f32() < 0.3 { -1.0 } else { 1.0 });
            for t in (0..200).step_by(17) {
                let [a, b, _] = [3 * t, 3 * t + 1, 3 * t + 2];
                mesh.positions[b] = if t % 2 == 0 { mesh.positions[a] } else { mesh.positions[a] * 2.0 - mesh.positions[a + 2] };
            }
            match case / 2 {
                1 => {
                    mesh.face_normals = (0..200).map(|t| mesh.normals[3 * t]).collect();
                    mesh.normals.clear();
                }
                2 => mesh.normals.clear(),
                3 => {
                    let n = mesh.positions.len();
                    mesh.uv0 = (0..n).map(|_| glam::Vec2::new(rng.f32(), rng.f32())).collect();
                    mesh.colors = (0..n).map(|_| rng.vec(0.0, 1.0).extend(rng.f32())).collect();
                    mesh.tangents = (0..n).map(|_| rng.unit().extend(if rng.f32() < 0.5 { -1.0 } else { 1.0 })).collect();
                }
                _ => {}
            }
            let cache = placed(mesh, &mut rng);
            let inst = &cache.scene.instances[0];
            let mut hits = HitLanes::default();
            for round in 0..60 {
                // One `HitLanes` for every round: lanes past `n` hold an earlier round's hits.
                hits.clear();
                for k in 0..1 + rng.below(LANES) {
                    let (mut u, mut v) = (rng.f32(), rng.f32());
                    if u + v > 1.0 {
                        (u, v) = (1.0 - u, 1.0 - v);
                    }
                    let direction = match (k, round % 5) {
                        (3, 0) => Vec3::ZERO,
                        (2, 0) => Vec3::splat(f32::NAN),
                        (1, 0) => rng.unit() * 1e-30,
                        _ => rng.unit() * rng.range(0.1, 10.0),
                    };
                    hits.push(rng.below(200) as u32, u, v, direction);
                }
                for (needs, lift) in [(AttributeNeeds::ALL, true), (AttributeNeeds { uv: [true, false], color: false, tangent: false }, false)] {
                    let mut out = [surface_point(inst, 0, 0.0, 0.0, Vec3::Z); LANES];
                    let (mut baseline, mut lanes, mut baseline_lanes) = (out, PointLanes::default(), PointLanes::default());
                    surface_points(inst, &hits, needs, lift, &mut out, &mut lanes);
                    unsafe { surface_points_with::<crate::accel::packet::simd::scalar::Scalar>(inst, &hits, needs, lift, &mut baseline, &mut baseline_lanes) };
                    for (l, got) in out[..hits.n].iter().enumerate() {
                        let from_lanes = [&lanes.p, &lanes.p_error, &lanes.p_shadow, &lanes.p_shadow_error, &lanes.ng, &lanes.ns, &lanes.toward].map(|x| lane3(x, l));
                        let scalar = [got.p, got.p_error, got.p_shadow, got.p_shadow_error, got.ng, got.ns, hits.toward(l)];
                        assert_eq!(from_lanes.map(|v| v.to_array().map(f32::to_bits)), scalar.map(|v| v.to_array().map(f32::to_bits)));
                    }
                    for (l, (got, base)) in out[..hits.n].iter().zip(&baseline).enumerate() {
                        let h = (hits.triangle[l], hits.u[l], hits.v[l], lane3(&hits.direction, l));
                        let want = surface_point_needs(inst, h.0, h.1, h.2, hits.toward(l), needs, lift);
                        assert_eq!(bits(got), bits(&want), "case {case}, {h:?}: {got:?} against {want:?}");
                        assert_eq!(bits(base), bits(&want), "case {case}, {h:?}, baseline instruction set");
                        compared += 1;
                    }
                }
            }
        }
        assert!(compared > 3000, "{compared}");
    }
}
