//! What surfaces that are not simply solid do to rays: a camera ray passes through the back face of
//! a single-sided material and through an alpha-masked hole, is composited by coverage over what
//! lies behind a blended surface, and a shadow ray is attenuated by what it passes through.
//!
//! No traversal kernel knows about any of this: the closest hit is found as always (on the single
//! or the packet path, which find the same hits), then judged here, and a ray that goes on is traced
//! again from the hit (`t_min = t`; the triangle tests accept only `t > t_min`, so the surface left
//! is not found again). A scene whose materials are all opaque and double-sided never reaches this
//! module (`FramePlan::layered`, `trace_shadow_rays`), so it costs such scenes nothing.
//!
//! Rules:
//! - Back faces: a camera ray that hits a single-sided material (`double_sided: false`) from behind
//!   (against the front face's normal, from the winding and the transform's handedness) passes
//!   through. Shadow rays are blocked by either face: a closed mesh then casts its shadow however
//!   its faces point, and a single-sided wall does not leak light through its back.
//! - MASK: coverage ≥ cutoff is solid for every ray; below it, the surface is absent for every ray.
//! - BLEND, camera rays: the surface is shaded with weight `coverage` and the ray goes on with weight
//!   `1 − coverage`, front to back, through at most [`MAX_CAMERA_LAYERS`] surfaces; the last one
//!   takes the remaining weight as if it were opaque.
//! - BLEND, shadow rays: the light is multiplied by `1 − coverage` at each surface passed, through at
//!   most [`MAX_SHADOW_LAYERS`]; a ray with more is blocked.

use crate::accel::bvh::SceneBvh;
use crate::accel::ray::{Hit, Ray};
use crate::scene::components::{AlphaMode, Material};
use crate::shade::material::coverage;
use crate::shade::surface::surface_point;
use crate::stats::TraversalCounts;

/// Most surfaces a camera ray is traced through (the layer limit of BLEND compositing).
pub const MAX_CAMERA_LAYERS: u32 = 8;
/// Most partly covering surfaces a shadow ray passes before it counts as blocked.
pub const MAX_SHADOW_LAYERS: u32 = 16;

/// What a camera ray does at a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraPass {
    /// Stops here: shade it with the ray's whole weight.
    Solid,
    /// Goes on as if the surface were not there.
    Through,
    /// Shade it with `coverage` of the weight; the rest goes on.
    Blend(f32),
}

/// How camera ray `ray` treats its closest hit `hit`.
pub fn camera_pass(scene: &SceneBvh, ray: &Ray, hit: &Hit) -> CameraPass {
    let inst = &scene.instances[hit.instance as usize];
    let material = &scene.materials[inst.material as usize];
    if !material.lets_camera_rays_through() {
        return CameraPass::Solid;
    }
    if !material.double_sided && is_back_face(scene, ray, hit) {
        return CameraPass::Through;
    }
    match pass_coverage(scene, material, ray, hit) {
        None => CameraPass::Solid,
        Some(c) if c <= 0.0 => CameraPass::Through,
        Some(c) if c >= 1.0 => CameraPass::Solid,
        Some(c) => CameraPass::Blend(c),
    }
}

/// Whether `ray` meets `hit`'s triangle from behind its front face (glTF: counter-clockwise
/// winding under a transform of positive determinant; the normal matrix already turns the winding
/// normal over for a negative one).
pub fn is_back_face(scene: &SceneBvh, ray: &Ray, hit: &Hit) -> bool {
    let inst = &scene.instances[hit.instance as usize];
    let [p0, p1, p2] = inst.mesh.triangle(hit.triangle as usize).map(|i| inst.local_position(i));
    let front = inst.render_from_local_normal * (p1 - p0).cross(p2 - p0);
    front.dot(ray.direction) > 0.0
}

/// The share of light the surface at `hit` blocks for a ray that reaches it: `None` when wholly
/// (opaque, or a MASK at or above its cutoff), else the coverage a BLEND surface has there (0 for a
/// masked-out hole).
fn pass_coverage(scene: &SceneBvh, material: &Material, ray: &Ray, hit: &Hit) -> Option<f32> {
    let inst = &scene.instances[hit.instance as usize];
    match material.alpha_mode {
        AlphaMode::Opaque => None,
        AlphaMode::Mask { cutoff } => {
            let s = surface_point(inst, hit.triangle, hit.u, hit.v, -ray.direction);
            (coverage(material, &s, None) < cutoff).then_some(0.0)
        }
        AlphaMode::Blend => {
            let s = surface_point(inst, hit.triangle, hit.u, hit.v, -ray.direction);
            let c = coverage(material, &s, None);
            (c < 1.0).then(|| if c.is_finite() { c.max(0.0) } else { 1.0 })
        }
    }
}

/// Whether any material lets shadow rays through (then [`shadow_transmittance`] is needed).
pub fn scene_has_partial_shadows(scene: &SceneBvh) -> bool {
    scene.partial_shadows
}

/// The share of light a shadow ray carries past every surface between its origin and `t_max`
/// (1: unblocked; 0: blocked), by the rules of the module doc. Single-ray closest-hit queries, so
/// the answer does not depend on the trace path.
pub fn shadow_transmittance(scene: &SceneBvh, ray: &Ray, counts: &mut TraversalCounts) -> f32 {
    let mut r = *ray;
    let mut transmittance = 1.0f32;
    for _ in 0..MAX_SHADOW_LAYERS {
        let hit = scene.intersect(&r, counts);
        if !hit.is_hit() {
            return transmittance;
        }
        let material = &scene.materials[scene.instances[hit.instance as usize].material as usize];
        match pass_coverage(scene, material, &r, &hit) {
            None => return 0.0,
            Some(c) => transmittance *= 1.0 - c,
        }
        if !(transmittance > 0.0) {
            return 0.0;
        }
        r.t_min = hit.t;
    }
    0.0
}
