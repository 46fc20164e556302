//! The scene a bake traces: world transforms computed without touching the caller's World, a scratch
//! World holding only what the frame's `prepare_scene` stage reads (same entity handles, so the caller's
//! [`BvhCache`] keeps matching), and the list of entities to bake.

use std::collections::HashMap;
use std::sync::Arc;

use glam::DVec3;
use hecs::{Entity, EntityBuilder, World};
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::scene::lights::LightSet;
use raylit_systems::scene::propagate_transforms::compute_world_transforms;
use raylit_systems::render::prepare_frame::{prepare_scene, world_bounds};
use raylit_systems::{
    AmbientLight, BvhCache, DirectionalLight, Material, Mesh, Name, Parent, PointLight, SpotLight, WorldTransform,
};

use super::{BakeError, BakeSettings, BakeWarning};
use crate::import::SourcePrimitive;

/// One entity to bake.
#[derive(Clone, Debug)]
pub(crate) struct Target {
    pub entity: Entity,
    /// Index into [`SceneBvh::instances`].
    pub instance: usize,
    pub name: String,
    pub node_name: Option<String>,
    pub mesh_name: String,
    pub source: Option<SourcePrimitive>,
}

pub(crate) struct Prepared<'c> {
    cache: &'c BvhCache,
    /// World position of render space's origin.
    pub origin: DVec3,
    /// World-space bounds of the meshes (`None`: no mesh).
    pub bounds: Option<(DVec3, DVec3)>,
    pub lights: LightSet,
    pub targets: Vec<Target>,
    pub warnings: Vec<BakeWarning>,
}

impl Prepared<'_> {
    pub fn scene(&self) -> &SceneBvh {
        &self.cache.scene
    }
}

/// Builds the lights and the BVH for `world` (all meshes occlude) and resolves the entities to bake.
pub(crate) fn prepare<'c>(world: &World, settings: &BakeSettings, cache: &'c mut BvhCache) -> Result<Prepared<'c>, BakeError> {
    let (computed, _broken) = compute_world_transforms(world);
    let world_from_local = |e: Entity| -> Option<WorldTransform> {
        computed.get(&e).map(|m| WorldTransform(*m)).or_else(|| world.get::<&WorldTransform>(e).ok().map(|w| *w))
    };

    let mut scratch = World::new();
    for e in world.iter().map(|r| r.entity()) {
        let mut b = EntityBuilder::new();
        let mut any = false;
        if let Ok(a) = world.get::<&AmbientLight>(e) {
            b.add(*a);
            any = true;
        }
        if let Some(w) = world_from_local(e) {
            if let Ok(mesh) = world.get::<&Mesh>(e) {
                let data = &mesh.0;
                if let Err(source) = data.validate() {
                    return Err(BakeError::InvalidMesh { name: data.name.clone(), source });
                }
                let finite = data.indices.iter().all(|&i| data.positions[i as usize].is_finite());
                let mesh = if finite {
                    Mesh(data.clone())
                } else {
                    // obvhs cannot build over NaN; trace a copy without the non-finite triangles.
                    let mut copy = (**data).clone();
                    copy.drop_degenerate_triangles();
                    Mesh(Arc::new(copy))
                };
                b.add(mesh);
                if let Ok(m) = world.get::<&Material>(e) {
                    b.add::<Material>((*m).clone());
                }
                any = true;
            }
            if let Ok(l) = world.get::<&PointLight>(e) {
                b.add(*l);
                any = true;
            }
            if let Ok(l) = world.get::<&SpotLight>(e) {
                b.add(*l);
                any = true;
            }
            if let Ok(l) = world.get::<&DirectionalLight>(e) {
                b.add(*l);
                any = true;
            }
            if any {
                b.add(w);
            }
        }
        if any {
            scratch.spawn_at(e, b.build());
        }
    }

    // Render space is centred on the meshes' bounds (the renderer centres it on the camera).
    let bounds = world_bounds(&scratch);
    let origin = bounds.map(|(lo, hi)| (lo + hi) * 0.5).unwrap_or(DVec3::ZERO);
    cache.preset = settings.build_preset;
    let lights = prepare_scene(&scratch, origin, cache).lights;

    let by_entity: HashMap<Entity, usize> =
        cache.scene.instances.iter().enumerate().map(|(i, inst)| (inst.entity, i)).collect();
    let mut warnings = Vec::new();
    let wanted: Vec<Entity> = match &settings.entities {
        Some(list) => {
            let mut seen = std::collections::HashSet::new();
            let mut out = Vec::new();
            for &e in list {
                if !world.contains(e) || world.get::<&Mesh>(e).is_err() {
                    return Err(BakeError::NotAMesh(e));
                }
                if seen.insert(e) {
                    out.push(e);
                }
            }
            out
        }
        None => {
            let mut all: Vec<Entity> = world.query::<(Entity, &Mesh)>().iter().map(|(e, _)| e).collect();
            all.sort_by_key(|e| e.to_bits());
            all
        }
    };
    let mut targets = Vec::new();
    for e in wanted {
        let (name, node_name, mesh_name) = names(world, e);
        let Some(&instance) = by_entity.get(&e) else {
            warnings.push(BakeWarning::NotTraceable { entity: e, name });
            continue;
        };
        let source = world.get::<&SourcePrimitive>(e).ok().map(|s| *s);
        targets.push(Target { entity: e, instance, name, node_name, mesh_name, source });
    }
    Ok(Prepared { cache, origin, bounds, lights, targets, warnings })
}

/// (report name, node name, mesh name) of a mesh entity.
fn names(world: &World, e: Entity) -> (String, Option<String>, String) {
    let node_name = own_or_parent_name(world, e);
    let mesh_name = world.get::<&Mesh>(e).map(|m| m.0.name.clone()).unwrap_or_default();
    let name = node_name
        .clone()
        .or_else(|| (!mesh_name.is_empty()).then(|| mesh_name.clone()))
        .unwrap_or_else(|| format!("entity{}", e.id()));
    (name, node_name, mesh_name)
}

/// The lights of a shadow mask: the first [`super::SHADOW_MASK_LIGHTS`] of `lights` (gathered from
/// `world`'s entities), each with its name or its parent's.
pub(crate) fn mask_lights(world: &World, lights: &LightSet) -> Vec<super::MaskLight> {
    lights
        .sources
        .iter()
        .take(super::SHADOW_MASK_LIGHTS)
        .map(|&entity| super::MaskLight { entity, name: own_or_parent_name(world, entity) })
        .collect()
}

/// The entity's `Name` or, failing that, its parent's (the glTF node of an imported primitive or light).
fn own_or_parent_name(world: &World, e: Entity) -> Option<String> {
    let name = |e: Entity| world.get::<&Name>(e).ok().map(|n| n.0.clone()).filter(|n| !n.is_empty());
    name(e).or_else(|| world.get::<&Parent>(e).ok().and_then(|p| name(p.0)))
}
