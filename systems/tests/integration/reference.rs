//! The f64 reference renderer through its BVH against the same renderer by brute force
//! (`ReferenceOptions::brute_force`): whole frames bit for bit (radiance, first hits, shadow masks), on
//! scenes with instancing, shared edges, slivers, surfaces that let rays through, and axis-parallel
//! shadow rays (a directional light straight down).

use std::sync::Arc;

use glam::{Quat, Vec3};
use hecs::World;
use raylit_systems::testing::scenes::{slivers, spheres_on_ground, triangle_soup};
use raylit_systems::*;

fn both(world: &mut World, settings: &RenderSettings) -> (ReferenceFrame, ReferenceFrame) {
    let fast = render_reference(world, settings, &ReferenceOptions::default()).unwrap();
    let slow = render_reference(world, settings, &ReferenceOptions { brute_force: true }).unwrap();
    (fast, slow)
}

fn assert_identical(name: &str, fast: &ReferenceFrame, slow: &ReferenceFrame) {
    let bits = |f: &ReferenceFrame| f.film.pixels.iter().map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
    let differing = bits(fast).iter().zip(bits(slow)).filter(|(a, b)| **a != *b).count();
    assert_eq!(differing, 0, "{name}: {differing} pixels differ");
    let hit_bits = |f: &ReferenceFrame| f.first_hits.iter().map(|h| (h.entity, h.triangle, h.t.to_bits())).collect::<Vec<_>>();
    assert!(hit_bits(fast) == hit_bits(slow), "{name}: first hits differ");
    assert_eq!(fast.shadow_mask, slow.shadow_mask, "{name}: shadow masks differ");
    assert!(fast.first_hits.iter().any(|h| h.entity.is_some()), "{name}: nothing hit");
    assert!(fast.triangle_tests < slow.triangle_tests, "{name}: the BVH saved no tests");
}

#[test]
fn bvh_frames_are_bit_identical_to_brute_force() {
    let settings = RenderSettings { width: 48, height: 36, spp: 2, ..Default::default() };
    for instanced in [false, true] {
        let mut world = spheres_on_ground(3, 2, instanced);
        let (fast, slow) = both(&mut world, &settings);
        assert_identical(&format!("spheres instanced={instanced}"), &fast, &slow);
    }
    let mut world = slivers(150, 64);
    let (fast, slow) = both(&mut world, &settings);
    assert_identical("slivers", &fast, &slow);
}

#[test]
fn bvh_frames_with_layers_and_axis_parallel_shadow_rays_are_bit_identical() {
    let mut world = spheres_on_ground(3, 2, true);
    // Blended and masked spheres (camera and shadow rays go on through them), single-sided back faces.
    for (k, m) in world.query_mut::<&mut Material>().into_iter().enumerate() {
        match k % 3 {
            0 => {
                m.alpha_mode = AlphaMode::Blend;
                m.alpha = 0.4;
            }
            1 => m.double_sided = false,
            _ => {}
        }
    }
    let soup = triangle_soup(300, 0.4, 3);
    let mut blend = Material::phong(Vec3::new(0.2, 0.6, 0.9), Vec3::ZERO, 1.0);
    blend.alpha_mode = AlphaMode::Blend;
    blend.alpha = 0.5;
    world.spawn((Transform { translation: Vec3::new(0.0, 2.0, 0.0), rotation: Quat::from_rotation_y(0.3), scale: Vec3::splat(1.5) }, Mesh(Arc::new(soup)), blend));
    // Straight down: shadow rays along +y exactly (infinite 1/d on two axes).
    world.spawn((Transform { rotation: Quat::from_rotation_arc(Vec3::NEG_Z, Vec3::NEG_Y), ..Transform::IDENTITY }, DirectionalLight { color: Vec3::ONE, illuminance: 1.0 }));
    let settings = RenderSettings { width: 40, height: 30, ..Default::default() };
    let (fast, slow) = both(&mut world, &settings);
    assert_identical("layers", &fast, &slow);
    assert!(fast.shadow_mask.iter().any(|&m| m & 2 != 0), "no shadow");
}
