//! The accelerator against brute force: for many seeded rays, the BVH's closest hit equals a loop over
//! every triangle of every instance with the same triangle test and tie rule, and occlusion agrees.

use std::sync::Arc;

use glam::{DVec3, Quat, Vec2, Vec3};
use hecs::World;
use raylit_systems::accel::build_bvh::{build_bvh, BvhCache};
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::accel::intersect::intersect_triangle;
use raylit_systems::scene::propagate_transforms::propagate_transforms;
use raylit_systems::accel::ray::{Hit, Ray};
use raylit_systems::testing::shapes::{cuboid, grid_plane, icosphere};
use raylit_systems::*;

use raylit_systems::testing::rng::Rng;

fn brute_force(scene: &SceneBvh, ray: &Ray) -> Hit {
    let mut best = Hit::MISS;
    best.t = ray.t_max;
    for (id, inst) in scene.instances.iter().enumerate() {
        let local = scene.local_ray(inst, ray, ray.t_max);
        let mesh = &inst.mesh;
        for t in 0..mesh.triangle_count() {
            let [a, b, c] = mesh.triangle(t).map(|i| mesh.positions[i as usize]);
            if let Some(h) = intersect_triangle(&local, a, b, c, best.t.next_up()) {
                if Hit::is_closer_than(h.t, id as u32, t as u32, &best) {
                    best = Hit { t: h.t, instance: id as u32, triangle: t as u32, u: h.u, v: h.v };
                }
            }
        }
    }
    if !best.is_hit() {
        best.t = f32::INFINITY;
    }
    best
}

fn scene_of(world: &mut World, preset: BuildPreset) -> BvhCache {
    propagate_transforms(world);
    let mut cache = BvhCache::new(preset);
    build_bvh(world, DVec3::ZERO, &mut cache);
    cache
}

fn soup(rng: &mut Rng, n: usize) -> MeshData {
    let mut m = MeshData::default();
    for i in 0..n {
        let c = rng.vec(-3.0, 3.0);
        for _ in 0..3 {
            m.positions.push(c + rng.vec(-0.4, 0.4));
        }
        m.indices.extend_from_slice(&[3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
    }
    m
}

fn check(world: &mut World, name: &str, rays: usize, seed: u64) {
    for preset in BuildPreset::ALL {
        let cache = scene_of(world, preset);
        let scene = &cache.scene;
        let mut rng = Rng(seed);
        let (mut hits, mut occluded_checked) = (0, 0);
        for _ in 0..rays {
            let origin = rng.vec(-6.0, 6.0);
            let target = rng.vec(-2.0, 2.0);
            let ray = Ray::new(origin, (target - origin).normalize(), 0.0, f32::INFINITY);
            let fast = scene.intersect(&ray, &mut TraversalCounts::default());
            let slow = brute_force(scene, &ray);
            assert_eq!(fast, slow, "{name} ({preset:?}): ray {ray:?}");
            if fast.is_hit() {
                hits += 1;
                // Occlusion just short of and just past the hit agrees with it.
                let short = Ray { t_max: fast.t * 0.999, ..ray };
                let long = Ray { t_max: fast.t * 1.001, ..ray };
                assert_eq!(scene.occluded(&short, &mut TraversalCounts::default()), brute_force(scene, &short).is_hit());
                assert!(scene.occluded(&long, &mut TraversalCounts::default()));
                occluded_checked += 1;
            } else {
                assert!(!scene.occluded(&ray, &mut TraversalCounts::default()));
            }
        }
        println!("{name} {preset:?}: {hits}/{rays} hits, {occluded_checked} occlusion checks");
        assert!(hits > rays / 10, "{name}: too few hits to mean anything");
    }
}

#[test]
fn closest_hits_equal_brute_force_on_a_triangle_soup() {
    let mut rng = Rng(7);
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(soup(&mut rng, 3000)))));
    check(&mut world, "soup", 3000, 11);
}

#[test]
fn closest_hits_equal_brute_force_with_instanced_meshes() {
    let mut world = World::new();
    let sphere = Arc::new(icosphere(3));
    let cube = Arc::new(cuboid(Vec3::splat(-0.5), Vec3::splat(0.5), 3));
    let mut rng = Rng(3);
    for i in 0..24 {
        let mesh = if i % 3 == 0 { cube.clone() } else { sphere.clone() };
        let t = Transform {
            translation: rng.vec(-3.0, 3.0),
            rotation: Quat::from_euler(glam::EulerRot::XYZ, rng.f32() * 6.0, rng.f32() * 6.0, rng.f32() * 6.0),
            // Non-uniform and sometimes negative scale.
            scale: Vec3::new(rng.range(0.3, 1.0), rng.range(0.3, 1.0), rng.range(0.3, 1.0) * if i % 5 == 0 { -1.0 } else { 1.0 }),
        };
        world.spawn((t, Mesh(mesh)));
    }
    world.spawn((Transform::from_translation(Vec3::new(0.0, -3.0, 0.0)), Mesh(Arc::new(grid_plane(Vec2::splat(12.0), 6, 6)))));
    let cache = scene_of(&mut world, BuildPreset::Medium);
    assert_eq!(cache.counters.blas_builds, 3, "one bottom-level BVH per distinct mesh");
    check(&mut world, "instances", 3000, 5);
}

#[test]
fn an_unchanged_scene_is_not_rebuilt_and_a_moved_one_rebuilds_only_the_top_level() {
    let mut world = World::new();
    let sphere = Arc::new(icosphere(2));
    let a = world.spawn((Transform::IDENTITY, Mesh(sphere.clone())));
    world.spawn((Transform::from_translation(Vec3::X * 3.0), Mesh(sphere)));
    let mut cache = BvhCache::default();
    for _ in 0..3 {
        propagate_transforms(&mut world);
        build_bvh(&world, DVec3::ZERO, &mut cache);
    }
    assert_eq!((cache.counters.blas_builds, cache.counters.tlas_builds), (1, 1));
    world.get::<&mut Transform>(a).unwrap().translation.y = 1.0;
    propagate_transforms(&mut world);
    build_bvh(&world, DVec3::ZERO, &mut cache);
    assert_eq!((cache.counters.blas_builds, cache.counters.tlas_builds), (1, 2));
}

#[test]
fn nan_and_degenerate_rays_miss_without_visiting_the_tree() {
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(icosphere(2)))));
    let cache = scene_of(&mut world, BuildPreset::Medium);
    for ray in [
        Ray::new(Vec3::new(f32::NAN, 0.0, 5.0), Vec3::NEG_Z, 0.0, f32::INFINITY),
        Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, f32::INFINITY, -1.0), 0.0, f32::INFINITY),
        Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, 0.0, f32::INFINITY),
        Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z, f32::NAN, f32::INFINITY),
    ] {
        let mut c = TraversalCounts::default();
        assert!(!cache.scene.intersect(&ray, &mut c).is_hit());
        assert!(!cache.scene.occluded(&ray, &mut c));
        assert_eq!(c.nodes, 0, "{ray:?} visited the tree");
    }
}
