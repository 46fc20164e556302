//! The exact skips of scene analysis (`FeatureSkips`), each on a scene where it acts: turning any
//! one of them (or all) off changes no pixel, and the counters show that the rule did skip work.

use std::sync::Arc;

use glam::{Vec2, Vec3, Vec4};
use hecs::World;
use raylit_systems::testing::scenes::spawn_camera;
use raylit_systems::testing::shapes::{cuboid, grid_plane, icosphere};
use raylit_systems::*;

/// A 20 m floor of 16 tiles with pillars, lit by 12 point lights of 3 m range and one far out of
/// reach; spheres with an unlit, a diffuse-only and a glossy material, and a mesh with UV sets and
/// colours no material reads.
fn scene() -> World {
    let mut world = World::new();
    let mut tile = grid_plane(Vec2::splat(5.0), 2, 2);
    tile.colors = vec![Vec4::new(0.3, 0.6, 0.9, 1.0); tile.positions.len()];
    let tile = Arc::new(tile);
    let pillar = Arc::new(cuboid(Vec3::new(-0.2, 0.0, -0.2), Vec3::new(0.2, 2.5, 0.2), 1));
    let glossy = Material::phong(Vec3::splat(0.6), Vec3::splat(0.2), 32.0);
    for i in 0..4 {
        for j in 0..4 {
            let at = Vec3::new(-7.5 + 5.0 * i as f32, 0.0, -7.5 + 5.0 * j as f32);
            world.spawn((Transform::from_translation(at), Mesh(tile.clone()), glossy.clone()));
            world.spawn((Transform::from_translation(at + Vec3::new(2.5, 0.0, 2.5)), Mesh(pillar.clone()), glossy.clone()));
        }
    }
    let sphere = Arc::new(icosphere(2));
    let mut unlit = Material::phong(Vec3::new(0.9, 0.5, 0.2), Vec3::ZERO, 1.0);
    unlit.unlit = true;
    let diffuse = Material::phong(Vec3::splat(0.7), Vec3::ZERO, 1.0);
    for (k, m) in [unlit, diffuse, glossy].into_iter().enumerate() {
        let t = Transform { translation: Vec3::new(-3.0 + 3.0 * k as f32, 0.8, -2.0), scale: Vec3::splat(0.8), ..Transform::IDENTITY };
        world.spawn((t, Mesh(sphere.clone()), m));
    }
    for i in 0..4 {
        for j in 0..3 {
            let at = Vec3::new(-7.5 + 5.0 * i as f32, 2.2, -6.0 + 6.0 * j as f32);
            world.spawn((Transform::from_translation(at), PointLight { color: Vec3::ONE, intensity: 4.0, range: Some(3.0) }));
        }
    }
    world.spawn((Transform::from_translation(Vec3::new(80.0, 3.0, 0.0)), PointLight { color: Vec3::ONE, intensity: 9.0, range: Some(4.0) }));
    spawn_camera(&mut world, Vec3::new(-9.5, 2.0, -9.5), Vec3::new(3.0, 0.5, 3.0), 60.0);
    world
}

#[test]
fn turning_any_skip_off_changes_no_pixel() {
    let mut world = scene();
    let settings = |skips| RenderSettings { width: 96, height: 64, skips, ..Default::default() };
    let all = render_frame(&mut world, &mut BvhCache::default(), &settings(FeatureSkips::ALL)).unwrap();
    let mut offs: Vec<(String, FeatureSkips)> = FeatureSkips::NAMES.iter().map(|n| (format!("{n} off"), FeatureSkips::all_but(n))).collect();
    offs.push(("all off".into(), FeatureSkips::NONE));
    for (name, skips) in offs {
        assert_ne!(skips, FeatureSkips::ALL, "{name}");
        let out = render_frame(&mut world, &mut BvhCache::default(), &settings(skips)).unwrap();
        assert!(out.film.pixels == all.film.pixels, "{name}: the image changed");
    }
    // Each rule acted: lights not visited for instances they cannot reach, points of the unlit
    // sphere given no light, specular terms not formed.
    let k = all.stats.skipped;
    assert!(k.not_near_instance > 0 && k.no_direct_term > 0 && k.specular_skipped > 0, "{k:?}");
    let without = render_frame(&mut world, &mut BvhCache::default(), &settings(FeatureSkips::all_but("instance_lights"))).unwrap();
    assert_eq!(without.stats.skipped.not_near_instance, 0);
    assert!(without.stats.skipped.out_of_range > k.out_of_range, "the lists spare range tests");
}
