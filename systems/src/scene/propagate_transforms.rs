//! System: compute every entity's world transform from its local [`Transform`] and its [`Parent`] chain.
//!
//! Reads: `Transform`, `Parent`. Writes: `WorldTransform` (inserted where missing).
//! Runs first: everything else reads `WorldTransform`. Composition is in f64.
//! A parent chain that loops, or a parent without a transform, is treated as a root (the loop is broken
//! at the entity where it was found); the return value counts such entities.

use std::collections::HashMap;

use glam::DAffine3;
use hecs::{Entity, World};

use crate::scene::components::{Parent, Transform, WorldTransform};

pub fn propagate_transforms(world: &mut World) -> usize {
    let (done, broken) = compute_world_transforms(world);
    // Write in query order (never HashMap order): inserting the missing `WorldTransform`s in a fixed
    // order keeps the archetype layout, and so instance and light order, the same from run to run.
    let order: Vec<Entity> = world.query::<(Entity, &Transform)>().iter().map(|(e, _)| e).collect();
    let mut missing = Vec::new();
    for e in order {
        let w = done[&e];
        match world.get::<&mut WorldTransform>(e) {
            Ok(mut slot) => slot.0 = w,
            Err(_) => missing.push((e, w)),
        }
    }
    for (e, w) in missing {
        world.insert_one(e, WorldTransform(w)).expect("entity exists");
    }
    broken
}

/// What [`propagate_transforms`] would write, without touching the World: `world_from_local` of every
/// entity with a [`Transform`], and the number of entities whose parent chain was broken. For callers
/// that hold the World only by `&` (the baker).
pub fn compute_world_transforms(world: &World) -> (HashMap<Entity, DAffine3>, usize) {
    let mut order = Vec::new();
    let mut local: HashMap<Entity, (DAffine3, Option<Entity>)> = HashMap::new();
    for (e, t, p) in world.query::<(Entity, &Transform, Option<&Parent>)>().iter() {
        local.insert(e, (t.parent_from_local(), p.map(|p| p.0)));
        order.push(e);
    }
    let mut done: HashMap<Entity, DAffine3> = HashMap::with_capacity(local.len());
    let mut broken = 0;
    let mut chain = Vec::new();
    // Query order, so that where a parent loop is broken does not depend on hashing.
    for &start in &order {
        if done.contains_key(&start) {
            continue;
        }
        // Walk up to a resolved ancestor or a root, then resolve downwards.
        chain.clear();
        let mut cur = start;
        let mut base = DAffine3::IDENTITY;
        loop {
            if let Some(w) = done.get(&cur) {
                base = *w;
                break;
            }
            if chain.contains(&cur) {
                broken += 1;
                break;
            }
            chain.push(cur);
            match local.get(&cur).and_then(|(_, p)| *p) {
                Some(parent) if local.contains_key(&parent) => cur = parent,
                Some(parent) => {
                    // Parent without a Transform: it may still have a world transform set by hand.
                    if let Ok(w) = world.get::<&WorldTransform>(parent) {
                        base = w.0;
                    } else {
                        broken += 1;
                    }
                    break;
                }
                None => break,
            }
        }
        for &e in chain.iter().rev() {
            base *= local[&e].0;
            done.insert(e, base);
        }
    }
    (done, broken)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DVec3, Quat, Vec3};

    #[test]
    fn children_compose_with_parents() {
        let mut world = World::new();
        let root = world.spawn((Transform { translation: Vec3::X, rotation: Quat::from_rotation_z(std::f32::consts::FRAC_PI_2), scale: Vec3::splat(2.0) },));
        let child = world.spawn((Transform::from_translation(Vec3::X), Parent(root)));
        let grandchild = world.spawn((Transform::from_translation(Vec3::Y), Parent(child)));
        assert_eq!(propagate_transforms(&mut world), 0);
        let p = |e| world.get::<&WorldTransform>(e).unwrap().0.transform_point3(DVec3::ZERO);
        assert!((p(child) - DVec3::new(1.0, 2.0, 0.0)).length() < 1e-6);
        assert!((p(grandchild) - DVec3::new(-1.0, 2.0, 0.0)).length() < 1e-6);
    }

    #[test]
    fn a_parent_loop_is_broken_not_followed_forever() {
        let mut world = World::new();
        let a = world.spawn((Transform::IDENTITY,));
        let b = world.spawn((Transform::IDENTITY, Parent(a)));
        world.insert_one(a, Parent(b)).unwrap();
        assert!(propagate_transforms(&mut world) >= 1);
        assert!(world.get::<&WorldTransform>(a).is_ok());
    }
}
