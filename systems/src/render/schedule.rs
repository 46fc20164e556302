//! The frame schedule: the one place that writes down the order of a frame's stages. Every caller
//! that renders or traces a frame (the renderer, the sequence renderer, the profilers, the baker, the
//! f64 reference) runs these stages, in this order, or the first of them.
//!
//! ```text
//! prepare_frame (render::prepare_frame)
//!   update_transforms   Transform, Parent ─▶ WorldTransform; then the caller's after-transforms
//!                       step (skinning, morphing: Mesh ─▶ Mesh)
//!   resolve_view        Camera, WorldTransform ─▶ View (origin of render space)
//!   prepare_scene       lights, Mesh, Material, WorldTransform ─▶ LightSet, BVH (in the cache)
//! ── from here the World is not touched ──
//! FramePlan::new        BVH, LightSet ─▶ SceneFeatures (skips), the lights that reach, shading options
//! render_tiles (render::render_tiles), one rayon task per tile, for each sample:
//!   generate_camera_rays ─▶ trace_rays ─▶ shade_hits ─▶ trace_shadow_rays  (tile radiance)
//! resolve_frame (render::resolve_film)   tiles ─▶ Film, statistics, per-pixel records
//! ```

use hecs::World;

use crate::accel::build_bvh::BvhCache;
use crate::render::film::FrameOutput;
use crate::render::prepare_frame::prepare_frame;
use crate::render::render_tiles::FramePlan;
use crate::render::resolve_film::resolve_frame;
use crate::settings::RenderSettings;

/// Why a frame could not be rendered.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum RenderError {
    /// The entity given as the camera has no `Camera` component.
    NotACamera,
    /// Width or height is zero.
    EmptyImage,
    /// Width × height is more than [`MAX_PIXELS`].
    TooLarge,
    /// The frame's camera can show nothing sensible (see [`crate::Camera::problem`]); the reason.
    DegenerateCamera(String),
}

/// The most pixels a frame may have (pixel indices are 32-bit).
pub const MAX_PIXELS: u64 = u32::MAX as u64;

impl std::fmt::Display for RenderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RenderError::NotACamera => write!(f, "the chosen camera entity has no Camera component"),
            RenderError::EmptyImage => write!(f, "the image has zero width or height"),
            RenderError::TooLarge => write!(f, "the image has more than {MAX_PIXELS} pixels"),
            RenderError::DegenerateCamera(why) => write!(f, "the camera cannot be rendered through: {why}"),
        }
    }
}

impl std::error::Error for RenderError {}

/// Renders one frame of `world`. `cache` keeps the BVH between frames: pass the same one each frame.
pub fn render_frame(world: &mut World, cache: &mut BvhCache, settings: &RenderSettings) -> Result<FrameOutput, RenderError> {
    render_frame_with(world, cache, settings, &mut |_| {})
}

/// [`render_frame`] with a step that runs right after transforms are propagated and before anything
/// reads meshes (the animation's skinning and morphing).
pub fn render_frame_with(
    world: &mut World,
    cache: &mut BvhCache,
    settings: &RenderSettings,
    after_transforms: &mut dyn FnMut(&mut World),
) -> Result<FrameOutput, RenderError> {
    let prepared = prepare_frame(world, cache, settings, after_transforms)?;
    let plan = FramePlan::new(&cache.scene, &prepared.scene.lights, &prepared.view, settings);
    let results = plan.render_tiles();
    let mut out = resolve_frame(&plan, &results);
    out.features.unchanged = prepared.scene.unchanged;
    out.stats.times.bvh_build = prepared.scene.build_time;
    Ok(out)
}
