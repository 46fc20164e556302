//! Stage: prepare a frame. Everything the tiles need that comes from the World, computed in order:
//!
//! ```text
//! update_transforms  reads Transform, Parent           writes WorldTransform, then runs the caller's
//!                                                       after-transforms step (skinning, morphing)
//! frame_camera       reads Camera, WorldTransform       the camera (or an automatic framing), in f64
//! prepare_scene      reads lights, Mesh, Material,      the LightSet and the BVH in render space
//!                    WorldTransform                     (render space = world − the frame's origin)
//! ```
//!
//! [`prepare_frame`] runs all three for a camera frame. Callers that need only part of a frame run
//! the same stages in the same order: the f64 reference ([`update_transforms`] and [`frame_camera`]),
//! `profile-rays` ([`update_transforms`] and [`prepare_scene`] at the file's origin), the baker
//! ([`prepare_scene`] over world transforms it computed without touching the caller's World).

use std::time::Duration;

use glam::{DAffine3, DVec3};
use hecs::World;

use crate::accel::build_bvh::{build_bvh, BvhCache};
use crate::render::schedule::RenderError;
use crate::render::view::{auto_frame, find_camera, View};
use crate::scene::components::{Camera, Mesh, WorldTransform};
use crate::scene::gather_lights::gather_lights;
use crate::scene::lights::LightSet;
use crate::scene::propagate_transforms::propagate_transforms;
use crate::settings::RenderSettings;

/// Propagates transforms (`WorldTransform` of every entity with a `Transform`), then runs
/// `after_transforms`: the place for systems that read world transforms and change meshes before the
/// BVH sees them (the animation's skinning and morphing). Returns the number of entities whose parent
/// chain was broken (see `propagate_transforms`).
pub fn update_transforms(world: &mut World, after_transforms: &mut dyn FnMut(&mut World)) -> usize {
    let broken = propagate_transforms(world);
    after_transforms(world);
    broken
}

/// World-space bounds of every mesh instance.
pub fn world_bounds(world: &World) -> Option<(DVec3, DVec3)> {
    let mut out: Option<(DVec3, DVec3)> = None;
    for (mesh, w) in world.query::<(&Mesh, &WorldTransform)>().iter() {
        let Some((lo, hi)) = mesh.0.bounds() else { continue };
        for i in 0..8 {
            let c = DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x } as f64,
                if i & 2 == 0 { lo.y } else { hi.y } as f64,
                if i & 4 == 0 { lo.z } else { hi.z } as f64,
            );
            let p = w.0.transform_point3(c);
            if !p.is_finite() {
                continue;
            }
            out = Some(match out {
                None => (p, p),
                Some((a, b)) => (a.min(p), b.max(p)),
            });
        }
    }
    out
}

/// The frame's camera and where it stands (f64, scale and shear included as the node has them): the
/// chosen one, the first one, or an automatic framing of the world bounds. Reads world transforms, so
/// it runs after [`update_transforms`].
pub fn frame_camera(world: &World, settings: &RenderSettings) -> Result<(Camera, DAffine3), RenderError> {
    let found = find_camera(world, settings.camera).map_err(|_| RenderError::NotACamera)?;
    if let Some(why) = found.as_ref().and_then(|(camera, _)| camera.problem()) {
        return Err(RenderError::DegenerateCamera(why));
    }
    Ok(match found {
        Some(c) => c,
        None => {
            let (lo, hi) = world_bounds(world).unwrap_or((DVec3::splat(-1.0), DVec3::splat(1.0)));
            auto_frame(lo, hi, settings.width as f64 / settings.height.max(1) as f64)
        }
    })
}

/// Resolves the frame's camera into the ray generator's [`View`].
pub fn resolve_view(world: &World, settings: &RenderSettings) -> Result<View, RenderError> {
    let (camera, world_from_camera) = frame_camera(world, settings)?;
    Ok(View::new(camera, &world_from_camera, settings.width, settings.height))
}

/// What [`prepare_scene`] built beside the BVH (which stays in the cache).
#[derive(Clone, Debug)]
pub struct PreparedScene {
    pub lights: LightSet,
    /// Time `build_bvh` took (build, refit or the check that nothing moved).
    pub build_time: Duration,
    /// No instance moved or changed since the cache's last frame: the top level was not rebuilt.
    pub unchanged: bool,
}

/// Gathers the lights and builds or updates the BVH in the render space centred on `world_origin`.
/// `cache.scene` holds the BVH afterwards.
pub fn prepare_scene(world: &World, world_origin: DVec3, cache: &mut BvhCache) -> PreparedScene {
    let lights = gather_lights(world, world_origin);
    let tlas_builds = cache.counters.tlas_builds;
    build_bvh(world, world_origin, cache);
    PreparedScene { lights, build_time: cache.last_build_time, unchanged: cache.counters.tlas_builds == tlas_builds }
}

/// A prepared camera frame: the view, and the lights and BVH (in `cache`) in its render space.
#[derive(Clone, Debug)]
pub struct PreparedFrame {
    pub view: View,
    pub scene: PreparedScene,
}

/// Runs the three stages of a camera frame: [`update_transforms`] (with `after_transforms`),
/// [`resolve_view`], [`prepare_scene`] at the camera's position with `settings.build_preset` and
/// `settings.refit_rebuild_ratio`.
pub fn prepare_frame(
    world: &mut World,
    cache: &mut BvhCache,
    settings: &RenderSettings,
    after_transforms: &mut dyn FnMut(&mut World),
) -> Result<PreparedFrame, RenderError> {
    if settings.width == 0 || settings.height == 0 {
        return Err(RenderError::EmptyImage);
    }
    if u64::from(settings.width) * u64::from(settings.height) > super::schedule::MAX_PIXELS {
        return Err(RenderError::TooLarge);
    }
    update_transforms(world, after_transforms);
    let view = resolve_view(world, settings)?;
    cache.preset = settings.build_preset;
    cache.refit_rebuild_ratio = settings.refit_rebuild_ratio;
    let scene = prepare_scene(world, view.world_origin, cache);
    Ok(PreparedFrame { view, scene })
}
