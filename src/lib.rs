//! raylit: a data-oriented CPU ray tracer. glTF scenes become a [`hecs::World`]; plain-function systems
//! (crate [`raylit_systems`], re-exported here) propagate transforms, build a two-level BVH with obvhs,
//! trace camera rays per screen tile, shade hits with the Phong model and trace shadow rays toward
//! every light; the film is written as PNG (sRGB) or EXR (linear).
//!
//! ```text
//! scene.gltf ──(import)──▶ World ──(systems::render_frame)──▶ Film ──(output)──▶ image
//! ```
//!
//! ```no_run
//! use raylit::{import::LoadOptions, scene::load_scene, output::write_film, RenderSettings, BvhCache};
//! let mut scene = load_scene(None, &LoadOptions::default()).unwrap(); // the built-in default scene
//! let settings = RenderSettings { width: 320, height: 180, ..Default::default() };
//! let frame = raylit::render_frame(&mut scene.world, &mut BvhCache::default(), &settings).unwrap();
//! write_film(&frame.film, std::path::Path::new("out.png")).unwrap();
//! ```
pub mod bake;
pub mod animation;
pub mod budget;
pub mod import;
pub mod info;
pub mod output;
pub mod pose;
pub mod profile;
pub mod scene;
pub mod sequence;
pub mod shard;
pub mod threads;

pub use raylit_systems::*;
pub use raylit_systems as systems;
