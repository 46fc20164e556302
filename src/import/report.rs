//! What an import found: counts, features and warnings, for `raylit info` and for tests.

use std::collections::BTreeSet;

use raylit_systems::glam::DVec3;

/// Lights read from the file, by kind (the default light raylit may add is not counted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LightCounts {
    pub point: usize,
    pub spot: usize,
    pub directional: usize,
}

impl ImportReport {
    /// One warning per extension of the file that raylit does not implement, for commands that load
    /// a scene to show it (`render`, `bake`).
    pub fn extension_warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.unimplemented_extensions.iter().map(|name| {
            let what = if name == super::ANIMATION_POINTER {
                format!("its {} animation channel(s) were not imported", self.animation_pointer_channels)
            } else {
                "it is ignored".to_string()
            };
            format!("the file uses the glTF extension {name}, which raylit does not implement; {what}")
        })
    }
}

/// Scene sizes (metres) outside which the single-precision ray-triangle test fails. Its products
/// reach the cube of the scene's size (the distance to a vertex times two edges): beyond about 7e12 m
/// they pass `f32::MAX` and triangles vanish; below about 2e-13 m they fall under
/// `f32::MIN_POSITIVE` and edges fray, and below 1e-15 m triangles vanish. Measured on a triangle
/// scaled by powers of ten (`tests/programs/cli.rs`): identical images from 1e-13 to 1e12, nothing
/// at 1e13 and at 1e-16. Both limits keep a margin of at least 7 below the failure.
pub const LARGEST_EXTENT: f64 = 1e12;
pub const SMALLEST_EXTENT: f64 = 1e-12;

impl ImportReport {
    /// The warnings `render` and `bake` print once after loading: [`Self::extension_warnings`] and
    /// [`Self::scale_warning`] (the other warnings are for `raylit info`).
    pub fn load_warnings(&self) -> impl Iterator<Item = String> + '_ {
        self.extension_warnings().chain(self.scale_warning())
    }

    /// A warning when the scene's geometry is so large or so small (see [`LARGEST_EXTENT`]) that
    /// single-precision ray tests give wrong images; `None` for every scene of sensible size.
    pub fn scale_warning(&self) -> Option<String> {
        let (lo, hi) = self.bounds?;
        let extent = (hi - lo).max_element();
        if extent > LARGEST_EXTENT {
            Some(format!(
                "the scene's geometry spans {extent:.3e} m: beyond {LARGEST_EXTENT:e} m single-precision ray tests \
                 overflow and surfaces go missing; scale the scene down"
            ))
        } else if extent > 0.0 && extent < SMALLEST_EXTENT {
            Some(format!(
                "the scene's geometry spans only {extent:.3e} m: below {SMALLEST_EXTENT:e} m single-precision ray tests \
                 underflow and surfaces go missing; scale the scene up"
            ))
        } else {
            None
        }
    }
}

impl LightCounts {
    pub fn total(&self) -> usize {
        self.point + self.spot + self.directional
    }
}

/// A camera of the loaded scene.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInfo {
    /// glTF node index the camera is attached to.
    pub node: usize,
    /// glTF camera index.
    pub camera: usize,
    /// The camera's name, else its node's name, else "".
    pub name: String,
    /// "perspective" or "orthographic".
    pub kind: &'static str,
}

/// An animation in the file (listed only; animations are not imported yet).
#[derive(Clone, Debug, PartialEq)]
pub struct AnimationInfo {
    /// The animation's name, or "animation N".
    pub name: String,
    /// Seconds: the largest sampler input time.
    pub duration: f32,
}

/// Summary of one import. Counts are of what the loaded scene uses; geometry counts are per distinct
/// mesh primitive except where `scene_` says instances are counted.
#[derive(Clone, Debug, Default)]
pub struct ImportReport {
    /// Distinct glTF meshes used by the scene's nodes.
    pub meshes: usize,
    /// Nodes of the scene that carry a mesh.
    pub mesh_instances: usize,
    /// Distinct triangle primitives imported (each is one `Arc<MeshData>`).
    pub primitives: usize,
    /// Triangles in the distinct primitives, after degenerate triangles were dropped.
    pub triangles: usize,
    /// Triangles drawn by the scene, every instance counted.
    pub scene_triangles: usize,
    /// Triangles removed because a vertex was non-finite or the area was zero.
    pub dropped_triangles: usize,
    /// Vertices merged into an identical one stored earlier in the same primitive
    /// ([`crate::import::LoadOptions::keep_duplicate_vertices`]).
    pub welded_vertices: usize,
    /// Primitives not imported (point and line modes, no positions); each has a warning.
    pub skipped_primitives: usize,
    /// Distinct materials used (the default material counts once when used).
    pub materials: usize,
    /// Distinct texture images decoded.
    pub textures: usize,
    pub lights: LightCounts,
    /// In glTF node order.
    pub cameras: Vec<CameraInfo>,
    pub animations: Vec<AnimationInfo>,
    /// World-space bounds (min, max) of every mesh instance's vertices, metres; `None`: no geometry.
    pub bounds: Option<(DVec3, DVec3)>,
    /// Every file the import read (the scene file first, then its buffers and images), resolved with
    /// symbolic links followed: outputs must never overwrite one of them.
    pub files_read: Vec<std::path::PathBuf>,
    /// Features the file uses, e.g. "KHR_lights_punctual", "textures", "vertex colors",
    /// "sparse accessors", "skins", "morph targets", "negative scale".
    pub features: BTreeSet<String>,
    /// The file's `extensionsUsed`.
    pub extensions_used: Vec<String>,
    /// The extensions of `extensions_used` that raylit does not implement (each once, in file order):
    /// they are ignored. [`crate::import::IMPLEMENTED_EXTENSIONS`] lists the others.
    pub unimplemented_extensions: Vec<String>,
    /// Animation channels that animate a `KHR_animation_pointer` property; they were left out of the
    /// import, and [`crate::import::load_animations`] fails when there are any.
    pub animation_pointer_channels: usize,
    /// The file has no lights, so raylit added its default directional light.
    pub default_light_added: bool,
    pub warnings: Vec<String>,
}
