//! raylit-systems: the components of a raylit scene and the plain-function systems that render it.
//!
//! A scene is a [`hecs::World`] of entities with [`Transform`] (+ [`Parent`]), [`Mesh`], [`Material`],
//! lights ([`PointLight`], [`SpotLight`], [`DirectionalLight`], [`AmbientLight`]) and [`Camera`]s. Each
//! frame, [`schedule::render_frame`] runs the systems in order (see [`schedule`]); everything they build
//! (lights, BVH, rays, hits, shadow rays) is plain data outside the World.
//!
//! ```
//! use raylit_systems::*;
//! use raylit_systems::glam::Vec3;
//! use std::sync::Arc;
//!
//! let mut world = hecs::World::new();
//! let quad = MeshData {
//!     positions: vec![Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 1.0)],
//!     indices: vec![0, 2, 1, 0, 3, 2],
//!     ..Default::default()
//! };
//! world.spawn((Transform::IDENTITY, Mesh(Arc::new(quad)), Material::phong(Vec3::splat(0.8), Vec3::ZERO, 1.0)));
//! world.spawn((Transform::from_translation(Vec3::new(0.0, 2.0, 0.0)),
//!              PointLight { color: Vec3::ONE, intensity: 4.0, range: None }));
//! let settings = RenderSettings { width: 32, height: 32, ..Default::default() };
//! let mut cache = BvhCache::default();
//! let frame = render_frame(&mut world, &mut cache, &settings).unwrap();
//! assert!(frame.film.pixels.iter().any(|p| p.x > 0.0));
//! ```
pub mod accel;
pub mod reference;
pub mod render;
pub mod scene;
pub mod settings;
pub mod shade;
pub mod stats;
#[cfg(any(test, feature = "testing"))]
pub mod testing;

pub use accel::build_bvh::{BuildPreset, BvhCache};
pub use reference::{render_reference, ReferenceFilm, ReferenceFrame, ReferenceOptions};
pub use render::film::Film;
pub use render::schedule::{render_frame, FrameOutput, RenderError};
pub use scene::components::*;
pub use settings::{FeatureSkips, RenderSettings, ShadowOrder, TracePath};
pub use shade::analyse_scene::SceneFeatures;
pub use stats::FrameStats;
pub use glam;
pub use hecs;

// The module paths of the flat layout, while callers move to the folders above.
#[doc(hidden)]
pub use accel::{build_bvh, bvh, intersect, packet, ray, wide_bvh};
#[doc(hidden)]
pub use render::{generate_camera_rays, resolve_film, schedule, trace_rays, trace_shadow_rays, view};
#[doc(hidden)]
pub use scene::{components, gather_lights, lights, propagate_transforms};
#[doc(hidden)]
pub use shade::{analyse_scene, shade_hits, surface, texture};
#[doc(hidden)]
#[cfg(any(test, feature = "testing"))]
pub use testing::{scenes, shapes};
#[doc(hidden)]
pub mod frame {
    pub use crate::accel::streams::*;
    pub use crate::render::film::*;
    pub use crate::render::tiles::*;
    pub use crate::settings::*;
    pub use crate::stats::*;
}
