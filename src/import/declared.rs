//! What the import will build from the file's counts, charged to the memory budget
//! ([`crate::budget`]) before anything is decoded: the nodes and mesh instances, each distinct
//! primitive's decoded attributes and indices, its morph targets and joint influences, and every
//! animation channel's decoded keys. Buffers are charged as they load (`buffers`), sparse accessors
//! without a view in `import::budget_sparse_accessors`, textures as they decode (`material`).
//!
//! The charges are upper bounds: what a primitive keeps after duplicate vertices are merged is
//! smaller. They are per use, not per accessor: every animation channel decodes its sampler's keys,
//! so one sampler of a million keys shared by a thousand channels is charged a thousand times, which
//! is what reading it costs.

use gltf::mesh::{Mode, Semantic};

use super::ImportError;
use crate::budget::MemoryBudget;

/// Bytes an entity of the scene graph takes at most (its components and its place in the world).
pub const NODE_BYTES: u64 = 256;
/// Bytes a mesh instance takes at most (its entity, its top-level BVH entry, its frame instance).
pub const INSTANCE_BYTES: u64 = 512;
/// Bytes a vertex costs whatever its attributes: its entries in the duplicate-vertex merge's map
/// and table, and an index for a primitive without indices.
pub const VERTEX_OVERHEAD_BYTES: u64 = 16;

/// Charges what `document` declares (see the module doc). The error names the element.
pub(crate) fn charge(document: &gltf::Document, file: &str, budget: &mut MemoryBudget) -> Result<(), ImportError> {
    let mut take = |bytes: u64, what: String| {
        budget.charge(bytes).map_err(|detail| ImportError::OverBudget { file: file.to_string(), what, detail })
    };
    let nodes = document.nodes().len() as u64;
    take(nodes.saturating_mul(NODE_BYTES), format!("{nodes} nodes"))?;
    let instances: u64 = document.nodes().filter_map(|n| n.mesh()).map(|m| m.primitives().len() as u64).sum();
    take(instances.saturating_mul(INSTANCE_BYTES), format!("{instances} mesh instances"))?;

    for mesh in document.meshes() {
        for primitive in mesh.primitives() {
            let bytes = primitive_bytes(&primitive);
            let vertices = primitive.get(&Semantic::Positions).map_or(0, |a| a.count());
            let name = super::mesh::mesh_name(&mesh);
            take(bytes, format!("mesh '{name}' primitive {} ({vertices} vertices)", primitive.index()))?;
        }
    }

    for animation in document.animations() {
        let name = animation.name().map_or_else(|| format!("animation {}", animation.index()), str::to_string);
        for (index, channel) in animation.channels().enumerate() {
            let sampler = channel.sampler();
            let (input, output) = (sampler.input(), sampler.output());
            let values = (output.count() as u64).saturating_mul(output.dimensions().multiplicity() as u64);
            let bytes = (input.count() as u64).saturating_add(values).saturating_mul(4);
            take(bytes, format!("animation '{name}' channel {index} ({} keys)", input.count()))?;
        }
    }

    for skin in document.skins() {
        let joints = skin.joints().len() as u64;
        // Each joint's entity, inverse bind matrix (f64) and matrix per frame.
        take(joints.saturating_mul(NODE_BYTES + 2 * 96), format!("skin {} ({joints} joints)", skin.index()))?;
    }
    Ok(())
}

/// The decoded size of one primitive: f32 attributes as raylit keeps them, u32 indices (three per
/// triangle of a strip or fan), morph target deltas, joint influences.
fn primitive_bytes(primitive: &gltf::Primitive<'_>) -> u64 {
    let count = |s: Semantic| primitive.get(&s).map_or(0u64, |a| a.count() as u64);
    let vertices = count(Semantic::Positions);
    let mut per_vertex = 12 + VERTEX_OVERHEAD_BYTES;
    for (semantic, bytes) in [
        (Semantic::Normals, 12),
        (Semantic::TexCoords(0), 8),
        (Semantic::TexCoords(1), 8),
        (Semantic::Colors(0), 16),
        (Semantic::Tangents, 16),
    ] {
        if primitive.get(&semantic).is_some() {
            per_vertex += bytes;
        }
    }
    let mut set = 0;
    while primitive.get(&Semantic::Joints(set)).is_some() {
        // Four u16 joints and four f32 weights per set.
        per_vertex += 8 + 16;
        set += 1;
    }
    // Position and normal deltas per target.
    per_vertex += 24 * primitive.morph_targets().len() as u64;
    let listed = primitive.indices().map_or(vertices, |a| a.count() as u64);
    let index_bytes = match primitive.mode() {
        Mode::TriangleStrip | Mode::TriangleFan => listed.saturating_mul(4 * 4),
        _ => listed.saturating_mul(4),
    };
    vertices.saturating_mul(per_vertex).saturating_add(index_bytes)
}
