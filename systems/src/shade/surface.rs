//! What the shading kernels know about a hit point: its position with a conservative rounding-error
//! bound, geometric and shading normals, texture coordinates and vertex colour.

use glam::{Vec2, Vec3, Vec4};

use crate::accel::bvh::Instance;
use crate::accel::ray::gamma;

/// A point on a surface, in render space.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    /// Reconstructed from barycentrics (never from `o + t·d`).
    pub p: Vec3,
    /// Per-axis bound on the rounding error of `p`.
    pub p_error: Vec3,
    /// Unit geometric normal, on the side facing `toward` (the viewer).
    pub ng: Vec3,
    /// Unit shading normal (interpolated, or `ng` without vertex normals), on the same side as `ng`.
    pub ns: Vec3,
    pub uv: [Vec2; 2],
    /// Vertex colour (1 where the mesh has none).
    pub color: Vec4,
}

/// Which interpolated vertex attributes a shading kernel will read (see `analyse_scene`). An attribute
/// left out reads as its "absent" value (UV 0, colour 1), exactly what a mesh without it gives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AttributeNeeds {
    /// `TEXCOORD_0`, `TEXCOORD_1`.
    pub uv: [bool; 2],
    /// `COLOR_0`.
    pub color: bool,
}

impl AttributeNeeds {
    pub const ALL: Self = Self { uv: [true, true], color: true };
}

/// The surface point of `instance`'s triangle `triangle` at barycentrics `(u, v)` (weights of vertices 1
/// and 2), with normals turned toward the side `toward` points to (for a camera hit: `-ray.direction`).
///
/// Degenerate input gives finite output: a zero-length geometric normal (a zero-area triangle, which
/// the watertight test never reports, or a transform that collapses it) becomes `toward` (or +Z when
/// `toward` is zero too); a zero-length or non-finite interpolated vertex normal falls back to `ng`.
pub fn surface_point(inst: &Instance, triangle: u32, u: f32, v: f32, toward: Vec3) -> SurfacePoint {
    surface_point_needs(inst, triangle, u, v, toward, AttributeNeeds::ALL)
}

/// [`surface_point`], interpolating only the attributes in `needs`.
#[inline]
pub fn surface_point_needs(inst: &Instance, triangle: u32, u: f32, v: f32, toward: Vec3, needs: AttributeNeeds) -> SurfacePoint {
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

    let n_local = (p1 - p0).cross(p2 - p0);
    let mut ng = (inst.render_from_local_normal * n_local).normalize_or_zero();
    if ng == Vec3::ZERO {
        ng = toward.normalize_or(Vec3::Z);
    }
    if ng.dot(toward) < 0.0 {
        ng = -ng;
    }
    let mut ns = ng;
    if !mesh.normals.is_empty() {
        let n = w * mesh.normals[i0] + u * mesh.normals[i1] + v * mesh.normals[i2];
        let n = (inst.render_from_local_normal * n).normalize_or_zero();
        if n != Vec3::ZERO {
            ns = if n.dot(ng) < 0.0 { -n } else { n };
        }
    }
    let interp2 = |a: &Vec<Vec2>, need: bool| if a.is_empty() || !need { Vec2::ZERO } else { w * a[i0] + u * a[i1] + v * a[i2] };
    let color = if mesh.colors.is_empty() || !needs.color {
        Vec4::ONE
    } else {
        w * mesh.colors[i0] + u * mesh.colors[i1] + v * mesh.colors[i2]
    };
    SurfacePoint { p, p_error, ng, ns, uv: [interp2(&mesh.uv0, needs.uv[0]), interp2(&mesh.uv1, needs.uv[1])], color }
}

/// A shadow-ray origin that cannot re-hit the surface it leaves: `p` pushed along `ng` past its error
/// bound, toward the side `w` points to, then rounded away from the surface (pbrt-v4 §6.8.6).
#[inline]
pub fn offset_ray_origin(s: &SurfacePoint, w: Vec3) -> Vec3 {
    let d = s.ng.abs().dot(s.p_error);
    let mut offset = d * s.ng;
    if w.dot(s.ng) < 0.0 {
        offset = -offset;
    }
    let mut po = s.p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = po[i].next_up();
        } else if offset[i] < 0.0 {
            po[i] = po[i].next_down();
        }
    }
    po
}
