//! The importer's typed error: every message starts with the file it is about.

use raylit_systems::MeshError;

/// Why a glTF file could not be loaded. Each message names the file and the problem; the cause is kept
/// as the error's `source` where there is one.
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    /// The file could not be read from disk.
    #[error("{file}: cannot read the file: {source}")]
    Io { file: String, source: std::io::Error },

    /// The gltf crate rejected the file: bad JSON or GLB container, failed validation, or a buffer it
    /// could not load.
    #[error("{file}: {source}")]
    Gltf { file: String, source: gltf::Error },

    /// An element breaks a rule of the glTF spec that the gltf crate relies on without checking (an
    /// index that names nothing, a camera without the projection its type names, ...); found by the
    /// pre-validation (`import::prevalidate`) before the crate reads it. `element` is its JSON path.
    #[error("{file}: {element}: {problem}")]
    InvalidElement { file: String, element: String, problem: String },

    /// The gltf crate panicked on malformed input that the pre-validation let through; the panic was
    /// caught and its message kept.
    #[error("{file}: the glTF reader crashed on malformed input: {message}")]
    Panicked { file: String, message: String },

    /// The asset needs a glTF version newer than 2.0 (`asset.minVersion`, or a major version other than 2).
    #[error("{file}: unsupported glTF version {version} (asset.version or asset.minVersion); raylit reads glTF 2.0")]
    UnsupportedVersion { file: String, version: String },

    /// The file requires (`extensionsRequired`) a glTF extension that raylit does not implement, so it
    /// cannot be shown correctly.
    #[error("{file}: the file requires the glTF extension {extension}, which raylit does not implement")]
    UnsupportedExtension { file: String, extension: String },

    /// An `EXT_meshopt_compression` buffer view breaks the extension's rules or does not decode.
    #[error("{file}: bufferView {view}: EXT_meshopt_compression: {problem}")]
    Meshopt { file: String, view: usize, problem: String },

    /// A texture names no image, or an image that does not exist.
    #[error("{file}: texture {texture}: {problem}")]
    InvalidTexture { file: String, texture: usize, problem: String },

    /// The node hierarchy has a cycle: a node is its own ancestor.
    #[error("{file}: node {node} is its own ancestor (node loop)")]
    NodeLoop { file: String, node: usize },

    /// An accessor has the wrong type for its use or reaches outside its buffer view or buffer.
    #[error("{file}: {context}: {problem}")]
    InvalidAccessor { file: String, context: String, problem: String },

    /// A primitive's geometry breaks the tracer's invariants (index range, attribute counts).
    #[error("{file}: mesh '{mesh}' primitive {primitive}: {source}")]
    InvalidMesh { file: String, mesh: String, primitive: usize, source: MeshError },

    /// A texture image could not be read or decoded.
    #[error("{file}: image {image}: {source}")]
    Image { file: String, image: usize, source: Box<dyn std::error::Error + Send + Sync> },

    /// A buffer or image URI that the file-access policy does not let the scene read
    /// (`import::files`): outside the scene's folder, absolute, remote, or not a regular file.
    #[error("{file}: {what}: URI '{uri}' is not read: {reason}")]
    UriRefused { file: String, what: String, uri: String, reason: String },

    /// A buffer or image URI names a file that does not exist.
    #[error("{file}: {what}: '{path}' (URI '{uri}') does not exist")]
    MissingFile { file: String, what: String, uri: String, path: String },

    /// What the file declares needs more memory than the budget ([`crate::budget`]) has left.
    #[error("{file}: {what} {detail}")]
    OverBudget { file: String, what: String, detail: crate::budget::OverBudget },

    /// The file has no scene to load, or the requested scene index does not exist.
    #[error("{file}: {}", match requested {
        Some(i) => format!("scene {i} requested but the file has {available} scene(s)"),
        None => "the file has no scene".to_string(),
    })]
    NoScene { file: String, requested: Option<usize>, available: usize },
}

impl ImportError {
    /// The file name the error is about, as given to the loader.
    pub fn file(&self) -> &str {
        match self {
            ImportError::Io { file, .. }
            | ImportError::UriRefused { file, .. }
            | ImportError::MissingFile { file, .. }
            | ImportError::Gltf { file, .. }
            | ImportError::InvalidElement { file, .. }
            | ImportError::Panicked { file, .. }
            | ImportError::UnsupportedVersion { file, .. }
            | ImportError::UnsupportedExtension { file, .. }
            | ImportError::Meshopt { file, .. }
            | ImportError::InvalidTexture { file, .. }
            | ImportError::NodeLoop { file, .. }
            | ImportError::InvalidAccessor { file, .. }
            | ImportError::InvalidMesh { file, .. }
            | ImportError::Image { file, .. }
            | ImportError::OverBudget { file, .. }
            | ImportError::NoScene { file, .. } => file,
        }
    }
}
