//! Reading animations, skins and morph targets from a glTF file into an imported scene.
//!
//! The importer (`super`) turns nodes and meshes into entities; this reads what moves them from the
//! document and buffers that the import parsed and loaded (the file is not read again). Static scenes
//! pay nothing: the import keeps the document only when its report lists an animation, a skin or a
//! morph target, and [`load_animations`] returns at once otherwise.
//!
//! What it adds to the World:
//! - on each skinned and/or morphed primitive entity: a [`Deformation`] (rest mesh, morph deltas,
//!   joint influences) and the `DeformingMesh` marker; a skinned primitive loses its `Parent` (the
//!   glTF spec ignores the skinned mesh node's transform);
//! - on each node whose mesh has morph targets: [`MorphWeights`] (node.weights, else mesh.weights,
//!   else zeros);
//! - an entity (with its `Transform` and `Parent` chain) for each skin joint that is not in the
//!   loaded scene, so that it can be animated and propagated like the others.
//!
//! Every accessor is type- and bounds-checked (`super::accessors::check`) before it is read;
//! normalised-integer rotations and weights are decoded with the spec's formulas ([`crate::animation::sample`]).

use std::collections::HashMap;
use std::sync::Arc;

use gltf::accessor::{Accessor, DataType, Dimensions, Item, Iter};
use gltf::mesh::Semantic;
use hecs::Entity;
use raylit_systems::glam::{DAffine3, DMat4, Vec3};
use raylit_systems::{DeformingMesh, Mesh, Name, Parent, Transform};

use crate::budget::try_collect;
use super::accessors::{buffer_bytes, check};
use super::{catch_quietly, GltfData, LoadedScene};
use crate::animation::morph::MorphTargets;
use crate::animation::sample::{decode_i16, decode_i8, decode_u16, decode_u8, Interpolation, Sampler};
use crate::animation::skin::{normalise_weights, Skin, SkinBinding};
use crate::animation::{AnimationSet, Channel, Clip, Deformation, MorphWeights, Property};

const TIME: &[(DataType, Dimensions)] = &[(DataType::F32, Dimensions::Scalar)];
const VEC3: &[(DataType, Dimensions)] = &[(DataType::F32, Dimensions::Vec3)];
const ROTATION: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Vec4),
    (DataType::I8, Dimensions::Vec4),
    (DataType::U8, Dimensions::Vec4),
    (DataType::I16, Dimensions::Vec4),
    (DataType::U16, Dimensions::Vec4),
];
const WEIGHTS: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Scalar),
    (DataType::I8, Dimensions::Scalar),
    (DataType::U8, Dimensions::Scalar),
    (DataType::I16, Dimensions::Scalar),
    (DataType::U16, Dimensions::Scalar),
];
const MAT4: &[(DataType, Dimensions)] = &[(DataType::F32, Dimensions::Mat4)];
const JOINTS: &[(DataType, Dimensions)] = &[(DataType::U8, Dimensions::Vec4), (DataType::U16, Dimensions::Vec4)];
const SKIN_WEIGHTS: &[(DataType, Dimensions)] = &[
    (DataType::F32, Dimensions::Vec4),
    (DataType::U8, Dimensions::Vec4),
    (DataType::U16, Dimensions::Vec4),
];

/// Why a file's animations, skins or morph targets could not be read. Each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum AnimationError {
    /// An animation channel or sampler is malformed (accessor types, key times, value count).
    #[error("{file}: animation '{animation}' channel {channel}: {problem}")]
    InvalidChannel {
        file: String,
        animation: String,
        channel: usize,
        problem: String,
    },
    /// A skin is malformed (inverse bind matrices) or a skinned primitive's JOINTS/WEIGHTS are.
    #[error("{file}: skin {skin}: {problem}")]
    InvalidSkin { file: String, skin: usize, problem: String },
    /// A primitive's morph targets or a mesh's default weights are malformed.
    #[error("{file}: mesh '{mesh}' primitive {primitive}: morph targets: {problem}")]
    InvalidMorph {
        file: String,
        mesh: String,
        primitive: usize,
        problem: String,
    },
    /// The file animates properties through `KHR_animation_pointer`, which raylit cannot follow (see
    /// [`super::ANIMATION_POINTER`]).
    #[error("{file}: {channels} animation channel(s) use KHR_animation_pointer, which animates properties raylit cannot follow, so raylit does not render the scene")]
    AnimationPointer { file: String, channels: usize },
    /// The gltf crate panicked on the file while its animations, skins or morph targets were read; the
    /// message is kept.
    #[error("{file}: the glTF reader crashed on malformed input: {message}")]
    Panicked { file: String, message: String },
}

/// Reads the animations, skins and morph targets of the file `scene` was imported from, from the
/// document and buffers its import kept, and attaches them to `scene` (see the module docs). A scene
/// whose report lists none of them gets an empty set and is left as it is.
pub fn load_animations(scene: &mut LoadedScene) -> Result<AnimationSet, AnimationError> {
    let Some(data) = scene.gltf.take() else {
        return Ok(AnimationSet::default());
    };
    if data.pointer_channels > 0 {
        let error = AnimationError::AnimationPointer { file: data.file.clone(), channels: data.pointer_channels };
        scene.gltf = Some(data);
        return Err(error);
    }
    let result = match catch_quietly(|| read(&data, scene)) {
        Ok(result) => result,
        Err(message) => Err(AnimationError::Panicked {
            file: data.file.clone(),
            message,
        }),
    };
    scene.gltf = Some(data);
    result
}

struct Reader<'a> {
    file: &'a str,
    document: &'a gltf::Document,
    buffers: &'a [gltf::buffer::Data],
    /// glTF parent of each node.
    parents: Vec<Option<usize>>,
    skins: HashMap<usize, Arc<Skin>>,
    set: AnimationSet,
}

fn read(data: &GltfData, scene: &mut LoadedScene) -> Result<AnimationSet, AnimationError> {
    let GltfData { file, document, buffers, .. } = data;
    let mut parents = vec![None; document.nodes().len()];
    for node in document.nodes() {
        for child in node.children() {
            if let Some(slot) = parents.get_mut(child.index()) {
                *slot = Some(node.index());
            }
        }
    }
    let mut reader = Reader {
        file,
        document,
        buffers,
        parents,
        skins: HashMap::new(),
        set: AnimationSet::default(),
    };
    let primitives = scene.primitive_entities.clone();
    for (node, primitive, entity) in primitives {
        reader.deformation(scene, node, primitive, entity)?;
    }
    for animation in document.animations() {
        let clip = reader.clip(scene, &animation)?;
        reader.set.clips.push(clip);
    }
    Ok(reader.set)
}

/// Reads `acc` (already checked) as floats, component by component, decoding normalised integers.
fn floats(acc: &Accessor<'_>, buffers: &[gltf::buffer::Data]) -> Result<Vec<f32>, String> {
    let missing = || format!("accessor {}: buffer data missing", acc.index());
    // Reserved fallibly (`try_collect`): the key count is the file's word.
    let collect = |values: &mut dyn Iterator<Item = f32>, per_element: usize| {
        try_collect(values, acc.count().saturating_mul(per_element)).map_err(|e| format!("accessor {}: {e}", acc.index()))
    };
    fn flat<'a, T: Item + Copy + 'a, const N: usize>(
        acc: &Accessor<'a>,
        buffers: &'a [gltf::buffer::Data],
        f: impl Fn(T) -> f32 + 'a,
    ) -> Option<impl Iterator<Item = f32> + 'a>
    where
        [T; N]: Item,
    {
        let iter = Iter::<[T; N]>::new(acc.clone(), |b| buffer_bytes(buffers, b))?;
        Some(iter.flat_map(move |a| a.map(&f)))
    }
    fn scalar<'a, T: Item + Copy + 'a>(
        acc: &Accessor<'a>,
        buffers: &'a [gltf::buffer::Data],
        f: impl Fn(T) -> f32 + 'a,
    ) -> Option<impl Iterator<Item = f32> + 'a> {
        Some(Iter::<T>::new(acc.clone(), |b| buffer_bytes(buffers, b))?.map(f))
    }
    macro_rules! by_dims {
        ($t:ty, $f:expr) => {
            match acc.dimensions() {
                Dimensions::Scalar => collect(&mut scalar::<$t>(acc, buffers, $f).ok_or_else(missing)?, 1),
                Dimensions::Vec3 => collect(&mut flat::<$t, 3>(acc, buffers, $f).ok_or_else(missing)?, 3),
                Dimensions::Vec4 => collect(&mut flat::<$t, 4>(acc, buffers, $f).ok_or_else(missing)?, 4),
                _ => Err(missing()),
            }
        };
    }
    match acc.data_type() {
        DataType::F32 if acc.dimensions() == Dimensions::Mat4 => {
            let iter = Iter::<[[f32; 4]; 4]>::new(acc.clone(), |b| buffer_bytes(buffers, b)).ok_or_else(missing)?;
            collect(&mut iter.flat_map(|m| m.into_iter().flatten()), 16)
        }
        DataType::F32 => by_dims!(f32, |x| x),
        DataType::I8 => by_dims!(i8, decode_i8),
        DataType::U8 => by_dims!(u8, decode_u8),
        DataType::I16 => by_dims!(i16, decode_i16),
        DataType::U16 => by_dims!(u16, decode_u16),
        DataType::U32 => Err(missing()),
    }
}

/// Checks `acc` against `allowed` and reads it as floats; integer types must be `normalized`.
fn checked_floats(
    acc: &Accessor<'_>,
    allowed: &[(DataType, Dimensions)],
    buffers: &[gltf::buffer::Data],
) -> Result<Vec<f32>, String> {
    check(acc, allowed, buffers)?;
    if acc.data_type() != DataType::F32 && !acc.normalized() {
        return Err(format!("accessor {} holds integers but is not normalized", acc.index()));
    }
    floats(acc, buffers)
}

impl Reader<'_> {
    /// The entity of glTF node `node`, spawning it (and the chain of its glTF ancestors that have no
    /// entity) when it is not in the loaded scene.
    fn node_entity(&mut self, scene: &mut LoadedScene, node: usize) -> Option<Entity> {
        if node >= scene.node_entities.len() {
            return None;
        }
        let mut chain = Vec::new();
        let mut cur = Some(node);
        let mut parent_entity = None;
        while let Some(n) = cur {
            if let Some(e) = scene.node_entities[n] {
                parent_entity = Some(e);
                break;
            }
            chain.push(n);
            cur = self.parents[n];
        }
        for &n in chain.iter().rev() {
            let gltf_node = self.document.nodes().nth(n)?;
            let (transform, _) = super::transform::node_transform(gltf_node.transform());
            let mut builder = hecs::EntityBuilder::new();
            builder.add(transform);
            if let Some(p) = parent_entity {
                builder.add(Parent(p));
            }
            if let Some(name) = gltf_node.name().filter(|n| !n.is_empty()) {
                builder.add(Name(name.to_string()));
            }
            let e = scene.world.spawn(builder.build());
            scene.node_entities[n] = Some(e);
            parent_entity = Some(e);
        }
        scene.node_entities[node]
    }

    fn skin(&mut self, scene: &mut LoadedScene, skin: &gltf::Skin<'_>) -> Result<Arc<Skin>, AnimationError> {
        if let Some(s) = self.skins.get(&skin.index()) {
            return Ok(s.clone());
        }
        let invalid = |problem: String| AnimationError::InvalidSkin {
            file: self.file.to_string(),
            skin: skin.index(),
            problem,
        };
        let joint_nodes: Vec<usize> = skin.joints().map(|j| j.index()).collect();
        if joint_nodes.is_empty() {
            return Err(invalid("no joints".into()));
        }
        let mut joints = Vec::with_capacity(joint_nodes.len());
        for &n in &joint_nodes {
            joints.push(
                self.node_entity(scene, n)
                    .ok_or_else(|| invalid(format!("joint node {n} does not exist")))?,
            );
        }
        let joint_from_bind = match skin.inverse_bind_matrices() {
            Some(acc) => {
                let m = checked_floats(&acc, MAT4, self.buffers)
                    .map_err(|p| invalid(format!("inverseBindMatrices {p}")))?;
                if m.len() / 16 < joints.len() {
                    return Err(invalid(format!(
                        "{} inverse bind matrices for {} joints",
                        m.len() / 16,
                        joints.len()
                    )));
                }
                m.chunks_exact(16)
                    .take(joints.len())
                    .map(|c| {
                        let cols: [f64; 16] = std::array::from_fn(|i| c[i] as f64);
                        let m = DMat4::from_cols_array(&cols);
                        if m.is_finite() {
                            Ok(DAffine3::from_mat4(m))
                        } else {
                            Err(invalid("an inverse bind matrix is not finite".into()))
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?
            }
            None => vec![DAffine3::IDENTITY; joints.len()],
        };
        let s = Arc::new(Skin {
            index: skin.index(),
            joints,
            joint_from_bind,
        });
        self.skins.insert(skin.index(), s.clone());
        Ok(s)
    }

    /// JOINTS_n / WEIGHTS_n of a skinned primitive, `None` when it has no JOINTS_0.
    fn binding(
        &self,
        skin: &Arc<Skin>,
        primitive: &gltf::Primitive<'_>,
        vertex_count: usize,
    ) -> Result<Option<SkinBinding>, AnimationError> {
        let invalid = |problem: String| AnimationError::InvalidSkin {
            file: self.file.to_string(),
            skin: skin.index,
            problem,
        };
        let mut sets = Vec::new();
        for set in 0..2u32 {
            let (Some(j), Some(w)) = (
                primitive.get(&Semantic::Joints(set)),
                primitive.get(&Semantic::Weights(set)),
            ) else {
                break;
            };
            check(&j, JOINTS, self.buffers).map_err(|p| invalid(format!("JOINTS_{set} {p}")))?;
            let get = |b| buffer_bytes(self.buffers, b);
            let joints: Vec<[u16; 4]> = match j.data_type() {
                DataType::U8 => Iter::<[u8; 4]>::new(j.clone(), get).map(|it| it.map(|a| a.map(u16::from)).collect()),
                _ => Iter::<[u16; 4]>::new(j.clone(), get).map(|it| it.collect()),
            }
            .ok_or_else(|| invalid(format!("JOINTS_{set}: buffer data missing")))?;
            let weights =
                checked_floats(&w, SKIN_WEIGHTS, self.buffers).map_err(|p| invalid(format!("WEIGHTS_{set} {p}")))?;
            if joints.len() != vertex_count || weights.len() != 4 * vertex_count {
                return Err(invalid(format!(
                    "JOINTS_{set}/WEIGHTS_{set} have {}/{} entries for {vertex_count} vertices",
                    joints.len(),
                    weights.len() / 4
                )));
            }
            if let Some(bad) = joints.iter().flatten().find(|&&i| i as usize >= skin.joints.len()) {
                return Err(invalid(format!(
                    "JOINTS_{set} names joint {bad}, the skin has {}",
                    skin.joints.len()
                )));
            }
            sets.push((joints, weights));
        }
        if sets.is_empty() {
            return Ok(None);
        }
        let influences = 4 * sets.len();
        let mut joints = Vec::with_capacity(influences * vertex_count);
        let mut weights = Vec::with_capacity(influences * vertex_count);
        for v in 0..vertex_count {
            for (j, w) in &sets {
                joints.extend_from_slice(&j[v]);
                weights.extend_from_slice(&w[4 * v..4 * v + 4]);
            }
        }
        normalise_weights(&mut weights, influences);
        Ok(Some(SkinBinding {
            skin: skin.clone(),
            influences,
            joints,
            weights,
        }))
    }

    fn morph_targets(
        &self,
        mesh: &gltf::Mesh<'_>,
        primitive: &gltf::Primitive<'_>,
        vertex_count: usize,
        with_normals: bool,
    ) -> Result<MorphTargets, AnimationError> {
        let invalid = |problem: String| AnimationError::InvalidMorph {
            file: self.file.to_string(),
            mesh: super::mesh_display_name(mesh),
            primitive: primitive.index(),
            problem,
        };
        let mut targets = MorphTargets::default();
        for (i, target) in primitive.morph_targets().enumerate() {
            let read = |acc: Option<Accessor<'_>>, what: &str| -> Result<Vec<Vec3>, AnimationError> {
                let Some(acc) = acc else { return Ok(Vec::new()) };
                let v =
                    checked_floats(&acc, VEC3, self.buffers).map_err(|p| invalid(format!("target {i} {what} {p}")))?;
                if v.len() != 3 * vertex_count {
                    return Err(invalid(format!(
                        "target {i} {what} has {} entries for {vertex_count} vertices",
                        v.len() / 3
                    )));
                }
                Ok(v.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect())
            };
            targets.positions.push(read(target.positions(), "POSITION")?);
            let normals = if with_normals {
                read(target.normals(), "NORMAL")?
            } else {
                Vec::new()
            };
            targets.normals.push(normals);
        }
        Ok(targets)
    }

    fn deformation(
        &mut self,
        scene: &mut LoadedScene,
        node_index: usize,
        primitive_index: usize,
        entity: Entity,
    ) -> Result<(), AnimationError> {
        let Some(node) = self.document.nodes().nth(node_index) else {
            return Ok(());
        };
        let Some(mesh) = node.mesh() else { return Ok(()) };
        let Some(primitive) = mesh.primitives().nth(primitive_index) else {
            return Ok(());
        };
        let Ok(base) = scene.world.get::<&Mesh>(entity).map(|m| m.0.clone()) else {
            return Ok(());
        };
        let vertex_count = base.positions.len();
        let morph = if primitive.morph_targets().len() > 0 {
            let mut targets = self.morph_targets(&mesh, &primitive, vertex_count, !base.normals.is_empty())?;
            let count = targets.count();
            let defaults: Vec<f32> = match node.weights().or_else(|| mesh.weights()) {
                Some(w) if w.len() == count && w.iter().all(|x| x.is_finite()) => w.to_vec(),
                Some(w) => {
                    return Err(AnimationError::InvalidMorph {
                        file: self.file.to_string(),
                        mesh: super::mesh_display_name(&mesh),
                        primitive: primitive_index,
                        problem: format!("{} default weights (or a non-finite one) for {count} targets", w.len()),
                    })
                }
                None => vec![0.0; count],
            };
            let node_entity = scene.node_entities.get(node_index).copied().flatten();
            if let Some(ne) = node_entity {
                let has = scene.world.get::<&MorphWeights>(ne).map(|w| w.0.len()).ok();
                match has {
                    Some(n) if n >= count => {}
                    _ => {
                        let _ = scene.world.insert_one(ne, MorphWeights(defaults));
                    }
                }
            }
            targets.weights_from = node_entity;
            Some(targets)
        } else {
            None
        };
        let skin = match node.skin() {
            Some(skin) => {
                let skin = self.skin(scene, &skin)?;
                let binding = self.binding(&skin, &primitive, vertex_count)?;
                if binding.is_none() {
                    self.set.warnings.push(format!(
                        "node {node_index}: skinned mesh primitive {primitive_index} has no JOINTS_0/WEIGHTS_0; not skinned"
                    ));
                }
                binding
            }
            None => None,
        };
        if morph.is_none() && skin.is_none() {
            return Ok(());
        }
        if skin.is_some() {
            // The joints place the vertices in world space: the node's transform is ignored.
            let _ = scene.world.remove_one::<Parent>(entity);
            if let Ok(mut t) = scene.world.get::<&mut Transform>(entity) {
                *t = Transform::IDENTITY;
            }
        }
        let _ = scene
            .world
            .insert(entity, (Deformation::new(base, morph, skin), DeformingMesh));
        self.set.deformed_entities += 1;
        Ok(())
    }

    fn clip(&mut self, scene: &mut LoadedScene, animation: &gltf::Animation<'_>) -> Result<Clip, AnimationError> {
        let name = animation
            .name()
            .map_or_else(|| format!("animation {}", animation.index()), str::to_string);
        let mut channels = Vec::new();
        let mut duration = 0.0f32;
        for (index, channel) in animation.channels().enumerate() {
            let invalid = |problem: String| AnimationError::InvalidChannel {
                file: self.file.to_string(),
                animation: name.clone(),
                channel: index,
                problem,
            };
            let node = channel.target().node();
            let property = match channel.target().property() {
                gltf::animation::Property::Translation => Property::Translation,
                gltf::animation::Property::Rotation => Property::Rotation,
                gltf::animation::Property::Scale => Property::Scale,
                gltf::animation::Property::MorphTargetWeights => Property::Weights,
            };
            let sampler = channel.sampler();
            let interpolation = match sampler.interpolation() {
                gltf::animation::Interpolation::Step => Interpolation::Step,
                gltf::animation::Interpolation::Linear => Interpolation::Linear,
                gltf::animation::Interpolation::CubicSpline => Interpolation::CubicSpline,
            };
            let times =
                checked_floats(&sampler.input(), TIME, self.buffers).map_err(|p| invalid(format!("input {p}")))?;
            if let Some(i) = times.iter().position(|t| !t.is_finite()) {
                return Err(invalid(format!("key time {i} is not finite")));
            }
            if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
                return Err(invalid(format!(
                    "key times are not strictly increasing at key {}",
                    i + 1
                )));
            }
            duration = duration.max(times.last().copied().unwrap_or(0.0));
            let (allowed, width) = match property {
                Property::Translation | Property::Scale => (VEC3, 3),
                Property::Rotation => (ROTATION, 4),
                Property::Weights => {
                    let targets = node
                        .mesh()
                        .and_then(|m| m.primitives().next())
                        .map_or(0, |p| p.morph_targets().len());
                    (WEIGHTS, targets)
                }
            };
            let Some(entity) = scene.node_entities.get(node.index()).copied().flatten() else {
                self.set.warnings.push(format!(
                    "animation '{name}' channel {index}: node {} is not in the loaded scene; ignored",
                    node.index()
                ));
                continue;
            };
            if width == 0 {
                self.set.warnings.push(format!(
                    "animation '{name}' channel {index}: weights of node {} whose mesh has no morph targets; ignored",
                    node.index()
                ));
                continue;
            }
            let values =
                checked_floats(&sampler.output(), allowed, self.buffers).map_err(|p| invalid(format!("output {p}")))?;
            let per_key = width
                * if interpolation == Interpolation::CubicSpline {
                    3
                } else {
                    1
                };
            if values.len() != times.len() * per_key {
                return Err(invalid(format!(
                    "{} output values for {} keys ({per_key} per key expected)",
                    values.len(),
                    times.len()
                )));
            }
            channels.push(Channel {
                node: node.index(),
                entity,
                property,
                sampler: Sampler {
                    interpolation,
                    times,
                    values,
                    width,
                },
            });
        }
        Ok(Clip {
            name,
            duration,
            channels,
        })
    }
}
