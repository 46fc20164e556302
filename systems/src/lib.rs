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
pub mod analyse_scene;
pub mod build_bvh;
pub mod bvh;
pub mod components;
pub mod frame;
pub mod gather_lights;
pub mod generate_camera_rays;
pub mod intersect;
pub mod lights;
pub mod packet;
pub mod propagate_transforms;
pub mod ray;
pub mod reference;
pub mod resolve_film;
pub mod scenes;
pub mod schedule;
pub mod shapes;
pub mod shade_hits;
pub mod surface;
pub mod texture;
pub mod trace_rays;
pub mod trace_shadow_rays;
pub mod view;
pub mod wide_bvh;

pub use build_bvh::{BuildPreset, BvhCache};
pub use components::*;
pub use analyse_scene::SceneFeatures;
pub use frame::{FeatureSkips, Film, FrameStats, RenderSettings, ShadowOrder, TracePath};
pub use reference::{render_reference, ReferenceFilm, ReferenceFrame, ReferenceOptions};
pub use schedule::{render_frame, FrameOutput, RenderError};
pub use glam;
pub use hecs;
