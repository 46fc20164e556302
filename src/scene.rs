//! Loading a scene for rendering: a glTF file, or the built-in default scene, and choosing a camera.

use std::path::Path;

use hecs::Entity;

use crate::import::{load_gltf, load_gltf_slice, ImportError, LoadOptions, LoadedScene};

/// The built-in default scene (`assets/default/default.glb`, made by `make_default_scene.py` beside it):
/// a floor, two spheres and a cube lit by three coloured point lights, with a camera.
pub const DEFAULT_SCENE_GLB: &[u8] = include_bytes!("../assets/default/default.glb");

/// Name the default scene is reported under.
pub const DEFAULT_SCENE_NAME: &str = "<built-in default scene>";

/// Loads `path`, or the built-in default scene when `path` is `None`.
pub fn load_scene(path: Option<&Path>, options: &LoadOptions) -> Result<LoadedScene, ImportError> {
    match path {
        Some(p) => load_gltf(p, options),
        None => load_gltf_slice(DEFAULT_SCENE_GLB, None, DEFAULT_SCENE_NAME, options),
    }
}

/// Why `--camera` matched nothing.
#[derive(Debug, thiserror::Error)]
#[error("no camera '{wanted}' in the scene (cameras: {available})")]
pub struct CameraNotFound {
    pub wanted: String,
    pub available: String,
}

/// Finds a camera by name, or by its index in glTF node order.
pub fn choose_camera(scene: &LoadedScene, wanted: &str) -> Result<Entity, CameraNotFound> {
    if let Some((e, _)) = scene.cameras.iter().find(|(_, name)| name == wanted) {
        return Ok(*e);
    }
    if let Ok(i) = wanted.parse::<usize>() {
        if let Some((e, _)) = scene.cameras.get(i) {
            return Ok(*e);
        }
    }
    let available = if scene.cameras.is_empty() {
        "none".to_string()
    } else {
        scene.cameras.iter().enumerate().map(|(i, (_, n))| format!("{i}: '{n}'")).collect::<Vec<_>>().join(", ")
    };
    Err(CameraNotFound { wanted: wanted.to_string(), available })
}
