//! glTF animation at run time: keyframed node transforms and morph weights, skins and morph targets.
//! They are read from the file by [`crate::import::load_animations`].
//!
//! ```text
//! load_gltf ──▶ World ──(import::load_animations)──▶ AnimationSet (clips) + Deformation components
//! each frame at time t (seconds), in this order (render_animated_frame):
//!   animate(clip, t)      ──▶ Transform, MorphWeights of the animated nodes
//!   render_frame_with     the frame schedule (raylit_systems::render::schedule):
//!     propagate_transforms  ──▶ WorldTransform (joints included)
//!     deform_meshes         ──▶ Mesh of every skinned / morphed entity (a new Arc only when its inputs changed)
//!     view, lights, BVH update (refit for deformed meshes, TLAS only for moved instances), tiles, film
//! ```
//!
//! Skinned primitives are detached from their node (the glTF spec ignores the skinned mesh node's
//! transform: the joints alone place the vertices), so their deformed vertices are in world space and
//! their `WorldTransform` is the identity. Cameras and lights on animated nodes follow their node.
//!
//! ```no_run
//! use raylit::animation::render_animated_frame;
//! use raylit::{import::{load_animations, load_gltf, LoadOptions}, BvhCache, RenderSettings};
//! let path = std::path::Path::new("assets/Fox/Fox.gltf");
//! let mut scene = load_gltf(path, &LoadOptions::default()).unwrap();
//! let animations = load_animations(&mut scene).unwrap();
//! let clip = animations.choose(Some("Walk")).unwrap();
//! let mut cache = BvhCache::default();
//! let settings = RenderSettings { width: 160, height: 90, ..Default::default() };
//! let (frame, stats) = render_animated_frame(&mut scene.world, &animations, clip, 0.5, &mut cache, &settings).unwrap();
//! ```

mod deform;
pub mod morph;
pub mod sample;
pub mod skin;

use std::time::{Duration, Instant};

use hecs::{Entity, World};
use raylit_systems::accel::build_bvh::{BuildCounters, BvhCache};
use raylit_systems::glam::{Quat, Vec3};
use raylit_systems::{render_frame_with, FrameOutput, RenderError, RenderSettings, Transform};

pub use deform::{deform_meshes, DeformStats, Deformation};
pub use morph::MorphTargets;
pub use sample::{Interpolation, Sampler};
pub use skin::{Skin, SkinBinding};

/// `--animation` named no animation of the file.
#[derive(Debug, thiserror::Error)]
#[error("no animation '{wanted}' in the scene (animations: {available})")]
pub struct AnimationNotFound {
    pub wanted: String,
    pub available: String,
}

/// The animated property of a channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Property {
    Translation,
    /// Unit quaternion, x y z w.
    Rotation,
    Scale,
    /// Morph target weights of the node's mesh.
    Weights,
}

/// One animated property of one node.
#[derive(Clone, Debug)]
pub struct Channel {
    /// glTF node index.
    pub node: usize,
    /// The node's entity.
    pub entity: Entity,
    pub property: Property,
    pub sampler: Sampler,
}

/// A glTF animation: channels played together.
#[derive(Clone, Debug)]
pub struct Clip {
    /// The animation's name, or "animation N" (as in the import report).
    pub name: String,
    /// Seconds: the largest key time of its samplers.
    pub duration: f32,
    pub channels: Vec<Channel>,
}

/// Every animation of a file, in file order, and what could not be used.
#[derive(Clone, Debug, Default)]
pub struct AnimationSet {
    pub clips: Vec<Clip>,
    /// Channels or skins that were skipped (e.g. a channel whose node is not in the loaded scene).
    pub warnings: Vec<String>,
    /// Primitive entities given a [`Deformation`] (skinned and/or morphed).
    pub deformed_entities: usize,
}

impl AnimationSet {
    /// The clip to play: by name, else by index, else (`None`) the first one. `Ok(None)`: the file has
    /// no animation (nothing moves, skins and morphs stay in their rest pose).
    pub fn choose(&self, wanted: Option<&str>) -> Result<Option<usize>, AnimationNotFound> {
        let Some(wanted) = wanted else {
            return Ok((!self.clips.is_empty()).then_some(0));
        };
        if let Some(i) = self.clips.iter().position(|c| c.name == wanted) {
            return Ok(Some(i));
        }
        if let Ok(i) = wanted.parse::<usize>() {
            if i < self.clips.len() {
                return Ok(Some(i));
            }
        }
        let available = if self.clips.is_empty() {
            "none".to_string()
        } else {
            self.clips
                .iter()
                .enumerate()
                .map(|(i, c)| format!("{i}: '{}' {:.3} s", c.name, c.duration))
                .collect::<Vec<_>>()
                .join(", ")
        };
        Err(AnimationNotFound {
            wanted: wanted.to_string(),
            available,
        })
    }
}

/// Current morph target weights of a node's mesh (one per target). Written by [`animate`] when a
/// channel animates them; set at load time from `node.weights`, else `mesh.weights`, else zeros.
#[derive(Clone, Debug, PartialEq)]
pub struct MorphWeights(pub Vec<f32>);

/// System: sample `clip` at `t` seconds and write the animated nodes' [`Transform`] components and
/// [`MorphWeights`].
///
/// Reads: the clip. Writes: `Transform`, `MorphWeights` of the channels' entities (properties the clip
/// does not animate keep their values). Runs before `propagate_transforms`. Returns the number of
/// channels applied (channels whose entity lacks the component are skipped).
pub fn animate(world: &mut World, clip: &Clip, t: f32) -> usize {
    let mut applied = 0;
    let mut scratch = Vec::new();
    for channel in &clip.channels {
        let s = &channel.sampler;
        match channel.property {
            Property::Translation | Property::Scale => {
                let Ok(mut transform) = world.get::<&mut Transform>(channel.entity) else {
                    continue;
                };
                let mut v = [0.0; 3];
                s.sample_into(t, &mut v);
                let v = Vec3::from(v);
                if !v.is_finite() {
                    continue;
                }
                if channel.property == Property::Translation {
                    transform.translation = v;
                } else {
                    transform.scale = v;
                }
            }
            Property::Rotation => {
                let Ok(mut transform) = world.get::<&mut Transform>(channel.entity) else {
                    continue;
                };
                let q: Quat = s.sample_rotation(t);
                if !q.is_finite() {
                    continue;
                }
                transform.rotation = q;
            }
            Property::Weights => {
                let Ok(mut weights) = world.get::<&mut MorphWeights>(channel.entity) else {
                    continue;
                };
                scratch.resize(s.width, 0.0);
                s.sample_into(t, &mut scratch);
                if weights.0.len() == scratch.len() && scratch.iter().all(|w| w.is_finite()) {
                    weights.0.copy_from_slice(&scratch);
                }
            }
        }
        applied += 1;
    }
    applied
}

/// Where the time of an animated frame went (wall time).
#[derive(Clone, Copy, Debug, Default)]
pub struct AnimatedFrameTimes {
    /// Sampling the clip (writing the animated nodes' Transform and MorphWeights).
    pub animation: Duration,
    /// Skinning and morphing.
    pub deform: Duration,
    /// BVH build / refit / reuse (`BvhCache::last_build_time`).
    pub bvh: Duration,
    /// The rest of the frame: transforms, view, lights, camera rays, shading, shadow rays, film.
    pub trace: Duration,
}

/// What an animated frame did besides tracing.
#[derive(Clone, Copy, Debug, Default)]
pub struct AnimatedFrameStats {
    pub times: AnimatedFrameTimes,
    pub deform: DeformStats,
    /// Channels applied by [`animate`].
    pub channels: usize,
    /// The BVH counters after this frame (cumulative over the cache's life).
    pub counters: BuildCounters,
}

/// One animated frame: [`animate`] samples the clip at `t`, then the frame schedule runs
/// (`render_frame_with`), with [`deform_meshes`] as its after-transforms step, so that transforms
/// are propagated once and skins read this frame's joints.
/// `clip` `None`: nothing is animated (skins and morphs still deform to their rest inputs).
pub fn render_animated_frame(
    world: &mut World,
    animations: &AnimationSet,
    clip: Option<usize>,
    t: f32,
    cache: &mut BvhCache,
    settings: &RenderSettings,
) -> Result<(FrameOutput, AnimatedFrameStats), RenderError> {
    let start = Instant::now();
    let channels = match clip.and_then(|c| animations.clips.get(c)) {
        Some(clip) => animate(world, clip, t),
        None => 0,
    };
    let sampled = start.elapsed();
    // The frame schedule propagates transforms, then calls this before anything reads meshes.
    let mut deform = DeformStats::default();
    let mut deform_time = Duration::ZERO;
    let mut deform_step = |world: &mut World| {
        let t = Instant::now();
        deform = deform_meshes(world);
        deform_time = t.elapsed();
    };
    let t_render = Instant::now();
    let frame = render_frame_with(world, cache, settings, &mut deform_step)?;
    let render = t_render.elapsed();
    let bvh = cache.last_build_time;
    let times = AnimatedFrameTimes {
        animation: sampled,
        deform: deform_time,
        bvh,
        trace: render.saturating_sub(bvh + deform_time),
    };
    Ok((
        frame,
        AnimatedFrameStats {
            times,
            deform,
            channels,
            counters: cache.counters,
        },
    ))
}
