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

pub use accel::build_bvh::{BuildPreset, BvhCache, MemoryUse, DEFAULT_REFIT_REBUILD_RATIO};
pub use reference::{render_reference, ReferenceFilm, ReferenceFrame, ReferenceOptions};
pub use render::film::{Film, FrameOutput};
pub use render::schedule::{render_frame, render_frame_with, RenderError, MAX_PIXELS};
pub use scene::components::*;
pub use settings::{FeatureSkips, RenderSettings, ShadowOffset, ShadowOrder, TracePath};
pub use shade::analyse_scene::SceneFeatures;
pub use stats::FrameStats;
pub use glam;
pub use hecs;

/// The folders' dependencies point one way: `scene` and `stats` depend on nothing, then `accel`,
/// `settings`, `shade`, `render`, `reference`. A `use crate::X` (outside test modules and comments)
/// from a folder to one later in this order is an import cycle in the making.
#[cfg(test)]
mod layering {
    const ORDER: [&str; 8] = ["stats", "scene", "testing", "accel", "settings", "shade", "render", "reference"];

    fn rank(module: &str) -> Option<usize> {
        ORDER.iter().position(|m| *m == module)
    }

    fn visit(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                visit(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }

    #[test]
    fn no_folder_imports_from_a_later_one() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
        let mut files = Vec::new();
        visit(&root, &mut files);
        let mut checked = 0;
        for f in files {
            let rel = f.strip_prefix(&root).unwrap();
            let first = rel.components().next().unwrap().as_os_str().to_string_lossy().trim_end_matches(".rs").to_string();
            let Some(own) = rank(&first) else { continue };
            let text = std::fs::read_to_string(&f).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap();
            for line in code.lines().map(str::trim).filter(|l| !l.starts_with("//")) {
                for (i, _) in line.match_indices("crate::") {
                    let rest = &line[i + "crate::".len()..];
                    let name: String = rest.chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect();
                    if let Some(r) = rank(&name) {
                        checked += 1;
                        assert!(r <= own || name == first, "{}: `{line}` imports `{name}`, which comes after `{first}`", rel.display());
                    }
                }
            }
        }
        assert!(checked > 50, "only {checked} crate paths found: is the source tree where the test looks?");
    }
}
