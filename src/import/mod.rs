//! glTF 2.0 import: a file (or bytes) → a `hecs::World` of raylit components and an [`ImportReport`];
//! then, for files with animations, skins or morph targets, [`load_animations`] (`animation.rs`).
//!
//! ```text
//! file ──read once──▶ document + buffers ─┬─▶ scene: entities, meshes, materials (images decoded here)
//!                                        └─▶ kept in LoadedScene if the file animates
//!                                              ──(load_animations)──▶ AnimationSet, Deformation components
//! ```
//!
//! One entity per node of the chosen scene, holding its [`Transform`] (TRS), [`Parent`] and [`Name`]
//! where it has them, and its [`Camera`] or light. Each triangle primitive of a node's mesh becomes a
//! child entity (identity transform) with a [`Mesh`] and a [`Material`]; the `Arc<MeshData>` is shared
//! by every node that uses the same glTF mesh, so the BVH builder can instance it. `WorldTransform`s
//! are not written: the transform-propagation system computes them.
//!
//! Malformed files give an [`ImportError`] naming the file, never a panic: what the gltf crate relies
//! on without checking (indices into other arrays, camera types, image sources) is checked on the
//! JSON before the crate reads it ([`prevalidate`]), accessors are checked before they are read
//! ([`accessors`]), mesh indices are validated, node loops are detected, and the gltf crate still runs
//! under `catch_unwind` as the last resort.
//!
//! glTF extensions: [`IMPLEMENTED_EXTENSIONS`] is the list of those raylit implements (`extensions.rs`);
//! a file that requires another one is an error, one that only uses another one is reported
//! ([`ImportReport::unimplemented_extensions`]). `KHR_mesh_quantization` is read in `quantization.rs`,
//! `EXT_meshopt_compression` decoded in `buffers.rs`, `EXT_texture_webp` chosen in `extensions.rs`.

pub(crate) mod accessors;
mod animation;
mod buffers;
mod declared;
mod document;
mod error;
pub mod files;
mod extensions;
mod lights;
mod material;
pub use material::{TEXEL_KEPT_BYTES, TEXEL_PEAK_BYTES};
mod mesh;
mod prevalidate;
mod quantization;
mod report;
mod tangents;
pub(crate) mod weld;
pub(crate) mod transform;

use std::borrow::Cow;
use std::cell::Cell;
use std::collections::HashMap;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Once};

use gltf::accessor::{DataType, Dimensions};
use raylit_systems::glam::{DAffine3, DVec3};
use raylit_systems::{Material, Mesh, MeshData, Name, Parent, Texture, Transform};

pub use animation::{load_animations, AnimationError};
pub use error::ImportError;
pub use extensions::{is_implemented, ANIMATION_POINTER, IMPLEMENTED_EXTENSIONS};
pub(crate) use mesh::mesh_name as mesh_display_name;
pub use lights::{DEFAULT_AMBIENT, DEFAULT_LIGHT_DIRECTION, DEFAULT_LIGHT_ILLUMINANCE, DEFAULT_LIGHT_NAME};
pub use material::{phong_from_metallic_roughness, texture_transform_matrix, MAX_SHININESS};
pub use declared::{INSTANCE_BYTES, NODE_BYTES, VERTEX_OVERHEAD_BYTES};
pub use report::{AnimationInfo, CameraInfo, ImportReport, LightCounts};

/// Which scene of the file to load, and which files it may read.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// glTF scene index; `None`: the file's default scene, else its first scene.
    pub scene: Option<usize>,
    /// Folders besides the scene's own that its URIs may read from (see [`files`]).
    pub allow_paths: Vec<PathBuf>,
    /// The memory budget in bytes for what the file declares ([`crate::budget`]); `None`: the
    /// default, [`crate::budget::default_limit`].
    pub max_memory: Option<u64>,
    /// Keep every vertex the file stores. By default vertices that are stored twice, equal byte for
    /// byte in every attribute raylit reads (a triangle soup's shared corners), become one (`src/import/weld.rs`
    /// says which primitives are left alone): the scene and its renders are the same, with less
    /// memory. Set this when something must line up with the file's own vertices, as the per-vertex
    /// bake's copy of the file does (`raylit bake` sets it).
    pub keep_duplicate_vertices: bool,
}

/// An imported scene.
pub struct LoadedScene {
    pub world: hecs::World,
    pub report: ImportReport,
    /// glTF node index → entity (`None` for nodes not in the loaded scene); animation code needs it.
    pub node_entities: Vec<Option<hecs::Entity>>,
    /// Camera entities in glTF node order with their names (the camera's name, else its node's name,
    /// else ""); the glTF camera index of each is in `report.cameras` (same order).
    pub cameras: Vec<(hecs::Entity, String)>,
    /// `(glTF node, primitive index, entity)` of every imported mesh primitive, in spawn order: the
    /// entity is the node entity's child that holds the primitive's `Mesh` (skins and morph targets
    /// attach to it).
    pub primitive_entities: Vec<(usize, usize, hecs::Entity)>,
    /// The file as the import read it, kept for [`load_animations`] when the report lists animations,
    /// skins or morph targets; `None` for static scenes, which keep nothing.
    pub(crate) gltf: Option<GltfData>,
}

/// A parsed glTF document with its loaded buffers: what one read of a file gives the scene importer
/// and the animation reader.
pub(crate) struct GltfData {
    /// The file's name in messages.
    pub(crate) file: String,
    pub(crate) document: gltf::Document,
    pub(crate) buffers: Vec<gltf::buffer::Data>,
    /// `KHR_animation_pointer` channels that were removed from the document.
    pub(crate) pointer_channels: usize,
}

/// Component: the glTF (node, primitive) an entity was imported from. The importer attaches it to each
/// primitive entity; [`crate::bake::write_vertex_colors_gltf`] uses it to find the primitive to write
/// `COLOR_0` into (without it, that writer matches names).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct SourcePrimitive {
    pub node: usize,
    pub primitive: usize,
}

/// Loads a `.gltf` or `.glb` file; external buffers and images are resolved next to it.
pub fn load_gltf(path: &Path, options: &LoadOptions) -> Result<LoadedScene, ImportError> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| ImportError::Io { file: file.clone(), source })?;
    let base_dir = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    // The file's bytes are handed over: a GLB's binary chunk becomes its buffer where it lies, not as
    // a copy (a copy kept the file twice in memory while the scene was built).
    let mut scene = load(Cow::Owned(bytes), Some(base_dir), &file, options)?;
    if let Ok(me) = path.canonicalize() {
        scene.report.files_read.insert(0, me);
    }
    Ok(scene)
}

/// Loads a glTF from memory (a GLB, or a glTF whose buffers are embedded). `base_dir` resolves
/// relative URIs (`None`: external references are an error), under the policy of [`files`];
/// `name` is used in messages.
pub fn load_gltf_slice(
    bytes: &[u8],
    base_dir: Option<&Path>,
    name: &str,
    options: &LoadOptions,
) -> Result<LoadedScene, ImportError> {
    load(Cow::Borrowed(bytes), base_dir, name, options)
}

fn load(bytes: Cow<'_, [u8]>, base_dir: Option<&Path>, name: &str, options: &LoadOptions) -> Result<LoadedScene, ImportError> {
    let files = files::FilePolicy::new(base_dir, &options.allow_paths);
    let mut scene = match catch_quietly(|| import(bytes, &files, name, options)) {
        Ok(result) => result?,
        Err(message) => return Err(ImportError::Panicked { file: name.to_string(), message }),
    };
    scene.report.files_read = files.files_read();
    Ok(scene)
}

thread_local! {
    static QUIET_PANICS: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f`, turning a panic into `Err(message)`. While `f` runs, panics on this thread are not
/// printed: a panic hook (installed once, chaining to the previous hook) stays silent for threads
/// inside `catch_quietly` and defers to the previous hook everywhere else.
pub(crate) fn catch_quietly<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET_PANICS.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was_quiet = QUIET_PANICS.with(|q| q.replace(true));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    QUIET_PANICS.with(|q| q.set(was_quiet));
    result.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".to_string())
    })
}

/// Parses the document and loads its buffers (decoding compressed views), the first steps of an
/// import. Run it inside [`catch_quietly`].
fn read_document(bytes: Cow<'_, [u8]>, files: &files::FilePolicy, file: &str, budget: &mut crate::budget::MemoryBudget) -> Result<GltfData, ImportError> {
    let document::Parsed { document, blob, pointer_channels } = document::parse(bytes, file)?;
    check_version(&document, file)?;
    let (document, buffers) = buffers::load(document, files, blob, file, budget)?;
    budget_sparse_accessors(&document, file, budget)?;
    declared::charge(&document, file, budget)?;
    check_node_loops(&document, file)?;
    Ok(GltfData { file: file.to_string(), document, buffers, pointer_channels })
}

/// A sparse accessor without a bufferView is all zeros but for its sparse values: its `count`
/// elements are materialised when read, from a few bytes of file. Each is charged to the budget at
/// 4 bytes per component (decoded as f32), before anything reads it.
fn budget_sparse_accessors(document: &gltf::Document, file: &str, budget: &mut crate::budget::MemoryBudget) -> Result<(), ImportError> {
    for a in document.accessors().filter(|a| a.view().is_none()) {
        let bytes = (a.count() as u64).saturating_mul(a.dimensions().multiplicity() as u64 * 4);
        budget.charge(bytes).map_err(|detail| ImportError::OverBudget {
            file: file.to_string(),
            what: format!("accessor {} (sparse, {} elements)", a.index(), a.count()),
            detail,
        })?;
    }
    Ok(())
}

/// Whether [`load_animations`] has anything to read: the file has animations, skins or morph targets.
fn animates(report: &ImportReport) -> bool {
    !report.animations.is_empty()
        || report.animation_pointer_channels > 0
        || report.features.contains("skins")
        || report.features.contains("morph targets")
}

fn import(
    bytes: Cow<'_, [u8]>,
    files: &files::FilePolicy,
    file: &str,
    options: &LoadOptions,
) -> Result<LoadedScene, ImportError> {
    let mut budget = crate::budget::MemoryBudget::with_limit(options.max_memory);
    let data = read_document(bytes, files, file, &mut budget)?;
    let document = &data.document;
    let scene = match options.scene {
        Some(index) => document.scenes().nth(index),
        None => document.default_scene().or_else(|| document.scenes().next()),
    }
    .ok_or_else(|| ImportError::NoScene {
        file: file.to_string(),
        requested: options.scene,
        available: document.scenes().len(),
    })?;
    let extensions_used: Vec<String> = document.extensions_used().map(str::to_string).collect();
    let mut importer = Importer {
        file,
        document,
        formats: quantization::formats(&extensions_used),
        buffers: &data.buffers,
        files,
        report: ImportReport::default(),
        mesh_cache: HashMap::new(),
        material_cache: HashMap::new(),
        texture_cache: HashMap::new(),
        budget,
        keep_duplicate_vertices: options.keep_duplicate_vertices,
    };
    importer.report.unimplemented_extensions = extensions::unimplemented(&extensions_used);
    importer.report.extensions_used = extensions_used;
    importer.report.animation_pointer_channels = data.pointer_channels;
    importer.file_features(document);
    importer.material_extension_features(document);
    importer.list_animations(document);
    let mut loaded = importer.scene(document, &scene)?;
    if animates(&loaded.report) {
        loaded.gltf = Some(data);
    }
    Ok(loaded)
}

/// Rejects `asset.version` with a major version other than 2 and `asset.minVersion` above 2.0.
fn check_version(document: &gltf::Document, file: &str) -> Result<(), ImportError> {
    let asset = &document.as_json().asset;
    let unsupported =
        |version: &str| ImportError::UnsupportedVersion { file: file.to_string(), version: version.to_string() };
    let parse = |v: &str| -> Option<(u32, u32)> {
        let (major, minor) = v.split_once('.')?;
        Some((major.parse().ok()?, minor.parse().ok()?))
    };
    match parse(&asset.version) {
        Some((2, _)) => {}
        _ => return Err(unsupported(&asset.version)),
    }
    if let Some(min) = &asset.min_version {
        match parse(min) {
            Some(v) if v <= (2, 0) => {}
            _ => return Err(unsupported(min)),
        }
    }
    Ok(())
}

/// Fails with [`ImportError::NodeLoop`] if any node of the file (in a scene or not) is its own
/// ancestor. Iterative depth-first search with three colours.
fn check_node_loops(document: &gltf::Document, file: &str) -> Result<(), ImportError> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnPath,
        Done,
    }
    let nodes: Vec<gltf::Node> = document.nodes().collect();
    let mut mark = vec![Mark::New; nodes.len()];
    for root in 0..nodes.len() {
        if mark[root] != Mark::New {
            continue;
        }
        // (node, index of the next child to visit)
        let mut path = vec![(root, 0usize)];
        mark[root] = Mark::OnPath;
        while let Some(&mut (node, ref mut next)) = path.last_mut() {
            match nodes[node].children().nth(*next) {
                Some(child) => {
                    *next += 1;
                    let c = child.index();
                    match mark.get(c).copied() {
                        Some(Mark::OnPath) => return Err(ImportError::NodeLoop { file: file.to_string(), node: c }),
                        Some(Mark::New) => {
                            mark[c] = Mark::OnPath;
                            path.push((c, 0));
                        }
                        _ => {}
                    }
                }
                None => {
                    mark[node] = Mark::Done;
                    path.pop();
                }
            }
        }
    }
    Ok(())
}

/// The state of one import: the loaded buffers, the caches that make instancing work, and the report.
pub(crate) struct Importer<'a> {
    pub(crate) file: &'a str,
    pub(crate) document: &'a gltf::Document,
    /// How POSITION, NORMAL and TEXCOORD_n may be stored (`KHR_mesh_quantization` or not).
    pub(crate) formats: &'static quantization::AttributeFormats,
    pub(crate) buffers: &'a [gltf::buffer::Data],
    /// What its URIs may read.
    pub(crate) files: &'a files::FilePolicy,
    pub(crate) report: ImportReport,
    /// (mesh, primitive) → geometry; `None`: skipped.
    pub(crate) mesh_cache: HashMap<(usize, usize), Option<Arc<MeshData>>>,
    /// material index (`None`: default material) → material.
    pub(crate) material_cache: HashMap<Option<usize>, Material>,
    /// image index → decoded linear texture.
    pub(crate) texture_cache: HashMap<(usize, material::ColorSpace), Arc<Texture>>,
    /// What the decoded textures have taken of the memory budget.
    pub(crate) budget: crate::budget::MemoryBudget,
    /// [`LoadOptions::keep_duplicate_vertices`].
    pub(crate) keep_duplicate_vertices: bool,
}

impl Importer<'_> {
    pub(crate) fn warn(&mut self, warning: String) {
        self.report.warnings.push(warning);
    }

    pub(crate) fn feature(&mut self, feature: &str) {
        if !self.report.features.contains(feature) {
            self.report.features.insert(feature.to_string());
        }
    }

    /// Features reported for the whole file, not only the loaded scene.
    fn file_features(&mut self, document: &gltf::Document) {
        if document.skins().len() > 0 {
            self.feature("skins");
        }
        if document.meshes().any(|m| m.primitives().any(|p| p.morph_targets().len() > 0)) {
            self.feature("morph targets");
        }
        if document.accessors().any(|a| a.sparse().is_some()) {
            self.feature("sparse accessors");
        }
    }

    /// Lists the animations with their durations (the largest input time of their samplers).
    fn list_animations(&mut self, document: &gltf::Document) {
        const TIME: &[(DataType, Dimensions)] = &[(DataType::F32, Dimensions::Scalar)];
        for animation in document.animations() {
            let name = animation.name().map_or_else(|| format!("animation {}", animation.index()), str::to_string);
            let mut duration = 0.0f32;
            for sampler in animation.samplers() {
                let input = sampler.input();
                if let Err(problem) = accessors::check(&input, TIME, self.buffers) {
                    self.warn(format!("animation '{name}': input {problem}; ignored"));
                    continue;
                }
                let buffers = self.buffers;
                let times = gltf::accessor::Iter::<f32>::new(input, |b| accessors::buffer_bytes(buffers, b));
                for t in times.into_iter().flatten().filter(|t| t.is_finite()) {
                    duration = duration.max(t);
                }
            }
            self.report.animations.push(AnimationInfo { name, duration });
        }
    }

    /// Spawns the entities of `scene` and finishes the report.
    fn scene(mut self, document: &gltf::Document, scene: &gltf::Scene<'_>) -> Result<LoadedScene, ImportError> {
        let mut world = hecs::World::new();
        let mut node_entities: Vec<Option<hecs::Entity>> = vec![None; document.nodes().len()];
        let mut cameras: Vec<(usize, hecs::Entity, String, CameraInfo)> = Vec::new();
        let mut primitive_entities = Vec::new();
        let mut meshes_used = std::collections::HashSet::new();
        let mut bounds: Option<(DVec3, DVec3)> = None;

        // Depth first; (node, parent entity, parent's world_from_local).
        let mut stack: Vec<(gltf::Node, Option<hecs::Entity>, DAffine3)> =
            scene.nodes().map(|n| (n, None, DAffine3::IDENTITY)).collect();
        stack.reverse();
        while let Some((node, parent, world_from_parent)) = stack.pop() {
            let index = node.index();
            if node_entities.get(index).is_some_and(Option::is_some) {
                self.warn(format!("node {index} is reachable twice (it has two parents); second use ignored"));
                continue;
            }
            let node_name = node.name().unwrap_or("").to_string();
            let (transform, warning) = transform::node_transform(node.transform());
            if let Some(warning) = warning {
                self.warn(format!("node {index} '{node_name}': {warning}"));
            }
            let parent_from_local = transform.parent_from_local();
            if parent_from_local.matrix3.determinant() < 0.0 {
                self.feature("negative scale");
            }
            let world_from_local = world_from_parent * parent_from_local;

            let mut builder = hecs::EntityBuilder::new();
            builder.add(transform);
            if let Some(parent) = parent {
                builder.add(Parent(parent));
            }
            if !node_name.is_empty() {
                builder.add(Name(node_name.clone()));
            }
            if let Some(camera) = node.camera() {
                let (component, kind) = lights::camera(&camera);
                builder.add(component);
                let name = camera.name().filter(|n| !n.is_empty()).unwrap_or(&node_name).to_string();
                if let Some(why) = component.problem() {
                    self.warn(format!("camera {} '{}' (node {index}): {why}; rendering through it is an error", camera.index(), files::printable(&name)));
                }
                cameras.push((
                    index,
                    hecs::Entity::DANGLING,
                    name.clone(),
                    CameraInfo { node: index, camera: camera.index(), name, kind },
                ));
            }
            if let Some(light) = node.light() {
                self.feature("KHR_lights_punctual");
                match lights::light(&light) {
                    lights::Light::Point(l) => {
                        self.report.lights.point += 1;
                        builder.add(l);
                    }
                    lights::Light::Spot(l) => {
                        self.report.lights.spot += 1;
                        builder.add(l);
                    }
                    lights::Light::Directional(l) => {
                        self.report.lights.directional += 1;
                        builder.add(l);
                    }
                }
            }
            let entity = world.spawn(builder.build());
            if let Some(slot) = node_entities.get_mut(index) {
                *slot = Some(entity);
            }
            if let Some(camera) = cameras.last_mut().filter(|c| c.0 == index) {
                camera.1 = entity;
            }

            if let Some(mesh) = node.mesh() {
                meshes_used.insert(mesh.index());
                self.report.mesh_instances += 1;
                for primitive in mesh.primitives() {
                    let Some(data) = self.primitive(&mesh, &primitive)? else { continue };
                    let material = self.material(Some(primitive.material()))?;
                    self.report.scene_triangles += data.triangle_count();
                    for i in &data.indices {
                        let p = world_from_local.transform_point3(data.positions[*i as usize].as_dvec3());
                        bounds = Some(match bounds {
                            None => (p, p),
                            Some((lo, hi)) => (lo.min(p), hi.max(p)),
                        });
                    }
                    let source = SourcePrimitive { node: index, primitive: primitive.index() };
                    let e = world.spawn((Transform::IDENTITY, Parent(entity), Mesh(data), material, source));
                    primitive_entities.push((index, primitive.index(), e));
                }
            }
            let children: Vec<gltf::Node> = node.children().collect();
            for child in children.into_iter().rev() {
                stack.push((child, Some(entity), world_from_local));
            }
        }

        if self.report.lights.total() == 0 {
            world.spawn(lights::default_light());
            self.report.default_light_added = true;
        }
        world.spawn(lights::default_ambient());

        cameras.sort_by_key(|c| c.0);
        self.report.cameras = cameras.iter().map(|c| c.3.clone()).collect();
        self.report.meshes = meshes_used.len();
        self.report.bounds = bounds;
        if let Some(warning) = self.report.scale_warning() {
            self.warn(warning);
        }
        Ok(LoadedScene {
            world,
            report: self.report,
            node_entities,
            cameras: cameras.into_iter().map(|c| (c.1, c.2)).collect(),
            primitive_entities,
            gltf: None,
        })
    }
}
