//! The shadow-terminator fix (`RenderSettings::shadow_terminator`, Hanika 2021): a coarse smooth
//! sphere alone in the scene under one light. Any blocked shadow ray is the sphere shadowing itself,
//! and where the shading normal faces the light (n·l > 0.1) that is the saw-tooth terminator: with the
//! fix there must be none, without it there are some (the test would not show the fix otherwise).

use std::sync::Arc;

use glam::{Quat, Vec2, Vec3};
use hecs::World;
use raylit_systems::shade::surface::surface_point;
use raylit_systems::testing::scenes::spawn_camera;
use raylit_systems::testing::shapes::icosphere;
use raylit_systems::*;

/// The light of a test: a sun arriving from `toward_light`, or a point light at a position.
#[derive(Clone, Copy, Debug)]
enum TestLight {
    Sun(Vec3),
    Point(Vec3),
}

fn sphere_world(subdivisions: u32, light: TestLight) -> World {
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(icosphere(subdivisions))), Material::phong(Vec3::splat(0.8), Vec3::ZERO, 1.0)));
    match light {
        TestLight::Sun(toward) => {
            let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, -toward.normalize());
            world.spawn((Transform { rotation, ..Transform::IDENTITY }, DirectionalLight { color: Vec3::ONE, illuminance: 1.0 }));
        }
        TestLight::Point(at) => {
            world.spawn((Transform::from_translation(at), PointLight { color: Vec3::ONE, intensity: 10.0, range: None }));
        }
    }
    // Looking at the lit side at a right angle to the light, so the terminator crosses the disc.
    spawn_camera(&mut world, Vec3::new(0.4, 0.3, 3.5), Vec3::ZERO, 45.0);
    world
}

/// (pixels whose shading normal faces the light with n·l > 0.1 but whose shadow ray is blocked, pixels
/// whose shading normal faces the light with n·l > 0.1).
fn self_shadowed(world: &mut World, light: TestLight, terminator: bool) -> (usize, usize) {
    let settings = RenderSettings { width: 160, height: 160, shadow_terminator: terminator, ..Default::default() };
    let mut cache = BvhCache::default();
    let frame = render_frame(world, &mut cache, &settings).unwrap();
    let (mut blocked, mut facing) = (0, 0);
    for y in 0..settings.height {
        for x in 0..settings.width {
            let i = (y * settings.width + x) as usize;
            let hit = frame.first_hits[i];
            if !hit.is_hit() {
                continue;
            }
            let ray = frame.view.ray(x, y, Vec2::splat(0.5));
            let s = surface_point(&cache.scene.instances[hit.instance as usize], hit.triangle, hit.u, hit.v, -ray.direction.normalize());
            let to_light = match light {
                TestLight::Sun(toward) => toward.normalize(),
                TestLight::Point(at) => ((at.as_dvec3() - frame.view.world_origin).as_vec3() - s.p).normalize(),
            };
            if s.ns.dot(to_light) > 0.1 {
                facing += 1;
                blocked += (frame.shadow_mask[i] & 2 != 0) as usize;
            }
        }
    }
    (blocked, facing)
}

#[test]
fn the_terminator_fix_removes_self_shadowing_of_a_coarse_smooth_sphere() {
    println!("self-shadowed pixels with n·l > 0.1 (of those with n·l > 0.1): without the fix / with it");
    for subdivisions in [0, 1] {
        for light in [TestLight::Sun(Vec3::new(1.0, 0.25, -0.35)), TestLight::Point(Vec3::new(3.0, 0.8, 0.0))] {
            let mut world = sphere_world(subdivisions, light);
            let (without, facing) = self_shadowed(&mut world, light, false);
            let (with, facing_with) = self_shadowed(&mut world, light, true);
            println!("  icosphere({subdivisions}) {light:?}: {without} / {with} (of {facing})");
            assert_eq!(facing, facing_with, "the fix moves shadow rays only");
            assert!(facing > 1000, "too few lit pixels to show anything: {facing}");
            assert!(without > 0, "icosphere({subdivisions}) {light:?}: no terminator artefact to fix");
            assert_eq!(with, 0, "icosphere({subdivisions}) {light:?}: {with} self-shadowed pixels with the fix");
        }
    }
}
