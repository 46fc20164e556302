//! The camera as the ray generator sees it: where it is (the origin of render space), how it is
//! oriented, and its projection. Also the automatic framing of scenes that have no camera.

use glam::{DAffine3, DMat3, DQuat, DVec3, Mat3, Vec2, Vec3};
use hecs::{Entity, World};

use crate::scene::components::{Camera, Projection, WorldTransform};
use crate::accel::packet::simd::Backend;
use crate::accel::ray::Ray;

/// A camera resolved for one frame.
#[derive(Clone, Copy, Debug)]
pub struct View {
    /// World position of the camera: the origin of render space.
    pub world_origin: DVec3,
    /// Rotation from camera space (-Z forward, +Y up) to render/world axes (orthonormal).
    pub render_from_camera: Mat3,
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
}

impl View {
    /// A view through `camera` placed at `world_from_camera` (scale and shear are removed).
    pub fn new(camera: Camera, world_from_camera: &DAffine3, width: u32, height: u32) -> Self {
        let m = world_from_camera.matrix3;
        let rot = camera_axes(m);
        Self { world_origin: world_from_camera.translation, render_from_camera: rot.as_mat3(), camera, width, height }
    }

    /// The primary ray through image position `pixel + offset` (`offset` in `[0,1)²`, `(0.5, 0.5)` is
    /// the pixel centre; `y` grows downwards). Directions are unit length, so `t` is a distance.
    #[inline]
    pub fn ray(&self, px: u32, py: u32, offset: Vec2) -> Ray {
        let g = self.ray_generator();
        g.ray(g.column(px, offset.x), g.row(py, offset.y))
    }

    /// The frame's constants of [`View::ray`], computed once (`tan(yfov/2)` costs more than the rest
    /// of a ray), for generating many rays.
    pub fn ray_generator(&self) -> RayGenerator {
        let (width, height) = (self.width as f32, self.height as f32);
        let (perspective, sx_scale, sy_scale) = match self.camera.projection {
            Projection::Perspective { yfov, .. } => (true, (0.5 * yfov).tan(), (0.5 * yfov).tan()),
            Projection::Orthographic { xmag, ymag } => (false, xmag, ymag),
        };
        RayGenerator {
            width,
            height,
            perspective,
            sx_scale,
            sy_scale,
            render_from_camera: self.render_from_camera,
            znear: self.camera.znear,
            zfar: self.camera.zfar.unwrap_or(f32::INFINITY),
        }
    }
}

/// Rays [`RayGenerator::lane_rays`] makes at once.
pub const LANES: usize = 8;

/// [`View::ray`] taken apart so that a tile pays for each column's and each row's part once: a ray
/// is `ray(column(x, ox), row(y, oy))`, the same operations in the same order as [`View::ray`]
/// (which is built from it), so the rays are the same bits whichever way they are made.
#[derive(Clone, Copy, Debug)]
pub struct RayGenerator {
    width: f32,
    height: f32,
    perspective: bool,
    /// `tan(yfov/2)` (perspective) or `xmag` (orthographic).
    sx_scale: f32,
    /// `tan(yfov/2)` (perspective) or `ymag` (orthographic).
    sy_scale: f32,
    render_from_camera: Mat3,
    znear: f32,
    zfar: f32,
}

impl RayGenerator {
    /// Whether the rays come from a perspective camera (else orthographic).
    pub fn is_perspective(&self) -> bool {
        self.perspective
    }

    /// The camera-space x of column `px` at sub-pixel offset `ox`: `sx·tan·w/h` (perspective; the
    /// image's own aspect ratio sets the horizontal extent, yfov is kept) or `sx·xmag`.
    #[inline]
    pub fn column(&self, px: u32, ox: f32) -> f32 {
        let sx = 2.0 * (px as f32 + ox) / self.width - 1.0;
        if self.perspective {
            sx * self.sx_scale * self.width / self.height
        } else {
            sx * self.sx_scale
        }
    }

    /// The camera-space y of row `py` at sub-pixel offset `oy` (`y` grows downwards in the image).
    #[inline]
    pub fn row(&self, py: u32, oy: f32) -> f32 {
        let sy = 1.0 - 2.0 * (py as f32 + oy) / self.height;
        sy * self.sy_scale
    }

    /// The rays through camera-space `(xs[i], ys[i])` for `i < n`, appended to `out`:
    /// [`RayGenerator::ray`] in the [`LANES`] lanes of backend `B`. Square roots and quotients are
    /// correctly rounded at every width and the operations are the same in the same order, so the
    /// rays are the same bits as one at a time (a test says so).
    ///
    /// # Safety
    /// The CPU must have `B`'s instruction set.
    #[inline(always)]
    pub unsafe fn lane_rays<B: Backend<LANES>>(&self, xs: &[f32; LANES], ys: &[f32; LANES], n: usize, out: &mut Vec<Ray>) {
        let n = n.min(LANES);
        if !self.perspective {
            out.extend((0..n).map(|i| self.ray(xs[i], ys[i])));
            return;
        }
        self.lane_rays_of::<B>(B::load(xs), B::load(ys), n, out);
    }

    /// [`RayGenerator::lane_rays`] of coordinates already in `B`'s registers (perspective only).
    ///
    /// # Safety
    /// The CPU must have `B`'s instruction set.
    #[inline(always)]
    pub unsafe fn lane_rays_of<B: Backend<LANES>>(&self, x: B::F, y: B::F, n: usize, out: &mut Vec<Ray>) {
        debug_assert!(self.perspective && n <= LANES);
        let m = self.render_from_camera;
        let one = B::splat(1.0);
        // `Vec3::length` of (x, y, -1) and glam's `Mat3 * Vec3` (x·col0, + y·col1, + z·col2 with
        // z = -1, which is a subtraction of the same bits), operation for operation.
        let inv_len = B::div(one, B::sqrt(B::add(B::add(B::mul(x, x), B::mul(y, y)), one)));
        let mut d = [[0.0f32; LANES]; 3];
        for (a, d) in d.iter_mut().enumerate() {
            let along = B::add(B::mul(B::splat(m.x_axis[a]), x), B::mul(B::splat(m.y_axis[a]), y));
            B::store(d, B::mul(B::sub(along, B::splat(m.z_axis[a])), inv_len));
        }
        let (mut near, mut far) = ([0.0f32; LANES], [0.0f32; LANES]);
        B::store(&mut near, B::div(B::splat(self.znear), inv_len));
        B::store(&mut far, B::div(B::splat(self.zfar), inv_len));
        let rays: [Ray; LANES] = std::array::from_fn(|i| Ray::new(Vec3::ZERO, Vec3::new(d[0][i], d[1][i], d[2][i]), near[i], far[i]));
        if n == LANES {
            out.extend_from_slice(&rays);
        } else {
            out.extend_from_slice(&rays[..n]);
        }
    }

    /// The ray through camera-space `(x, y)` of [`RayGenerator::column`] and [`RayGenerator::row`].
    #[inline(always)]
    pub fn ray(&self, x: f32, y: f32) -> Ray {
        if self.perspective {
            let dir_cam = Vec3::new(x, y, -1.0);
            let inv_len = 1.0 / dir_cam.length();
            let d = (self.render_from_camera * dir_cam) * inv_len;
            // Near/far planes are distances along -Z: t = z / cos.
            Ray::new(Vec3::ZERO, d, self.znear / inv_len, self.zfar / inv_len)
        } else {
            let o = self.render_from_camera * Vec3::new(x, y, 0.0);
            let d = self.render_from_camera * Vec3::NEG_Z;
            Ray::new(o, d, self.znear, self.zfar)
        }
    }
}

/// The orthonormal camera axes of a camera placed by `m` (its scale and shear removed): z from the
/// camera's z axis, x perpendicular to its y axis. In f64; the f64 reference uses it as it is.
pub fn camera_axes(m: DMat3) -> DMat3 {
    let z = m.z_axis.normalize_or(DVec3::Z);
    let x = m.y_axis.cross(z).normalize_or(DVec3::X);
    let y = z.cross(x);
    DMat3::from_cols(x, y, z)
}

/// Why no camera could be chosen.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CameraChoiceError {
    NotACamera,
}

/// The camera to render through: `chosen` when given, else the first entity with a [`Camera`] (in query
/// order), else `None` (the caller frames one automatically, see [`auto_frame`]).
pub fn find_camera(world: &World, chosen: Option<Entity>) -> Result<Option<(Camera, DAffine3)>, CameraChoiceError> {
    Ok(camera_entity(world, chosen)?.map(|e| {
        let cam = *world.get::<&Camera>(e).expect("camera_entity returns a camera");
        (cam, world.get::<&WorldTransform>(e).map(|w| w.0).unwrap_or(DAffine3::IDENTITY))
    }))
}

/// The camera entity [`find_camera`] uses: `chosen`, which must have a [`Camera`], or else the first
/// camera in the World's query order (`None` when there is none).
pub fn camera_entity(world: &World, chosen: Option<Entity>) -> Result<Option<Entity>, CameraChoiceError> {
    if let Some(e) = chosen {
        world.get::<&Camera>(e).map_err(|_| CameraChoiceError::NotACamera)?;
        return Ok(Some(e));
    }
    let mut q = world.query::<(Entity, &Camera)>();
    let first = q.iter().next().map(|(e, _)| e);
    Ok(first)
}

/// A camera that frames world bounds `(lo, hi)`: looking at the centre from the front-right-above
/// (direction (1, 0.6, 1.6), normalised) at the distance where the bounding sphere fills the 45° vertical
/// field of view (and the narrower horizontal one when the image is portrait).
pub fn auto_frame(lo: DVec3, hi: DVec3, aspect: f64) -> (Camera, DAffine3) {
    let center = 0.5 * (lo + hi);
    let radius = (0.5 * (hi - lo).length()).max(1e-3);
    let yfov = 45f64.to_radians();
    let half = (0.5 * yfov).min(((0.5 * yfov).tan() * aspect).atan());
    let distance = radius / half.sin();
    let dir = DVec3::new(1.0, 0.6, 1.6).normalize();
    let eye = center + dir * distance;
    let forward = (center - eye).normalize();
    let rot = DQuat::from_mat3(&{
        let z = -forward;
        let x = DVec3::Y.cross(z).normalize();
        DMat3::from_cols(x, z.cross(x), z)
    });
    let camera = Camera {
        projection: Projection::Perspective { yfov: yfov as f32, aspect_ratio: None },
        znear: (distance - radius).max(distance * 1e-4) as f32 * 0.5,
        zfar: None,
    };
    (camera, DAffine3::from_rotation_translation(rot, eye))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_down_minus_z_and_corners_span_the_fov() {
        let v = View::new(Camera::default(), &DAffine3::IDENTITY, 100, 50);
        let r = v.ray(50, 25, Vec2::ZERO);
        assert!((r.direction - Vec3::NEG_Z).length() < 1e-6);
        let top = v.ray(50, 0, Vec2::new(0.0, 0.0));
        let angle = top.direction.angle_between(Vec3::NEG_Z);
        assert!((angle - 22.5f32.to_radians()).abs() < 1e-5);
    }

    #[test]
    fn auto_frame_sees_the_centre() {
        let (cam, w) = auto_frame(DVec3::splat(-1.0), DVec3::splat(1.0), 1.0);
        let v = View::new(cam, &w, 64, 64);
        let r = v.ray(32, 32, Vec2::ZERO);
        let to_centre = (-v.world_origin).normalize().as_vec3();
        assert!(r.direction.dot(to_centre) > 0.9999);
    }
}
