//! The same scene and settings give the same film whatever the number of threads and the tile size.

use std::sync::Arc;

use glam::{Vec2, Vec3};
use hecs::World;
use raylit_systems::testing::shapes::{cuboid, grid_plane, icosphere};
use raylit_systems::*;

fn scene() -> World {
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(8.0), 4, 4))), Material::phong(Vec3::splat(0.7), Vec3::splat(0.2), 30.0)));
    world.spawn((Transform::from_translation(Vec3::new(0.0, 1.0, 0.0)), Mesh(Arc::new(icosphere(3))), Material::phong(Vec3::new(0.8, 0.2, 0.1), Vec3::splat(0.5), 60.0)));
    world.spawn((Transform::from_translation(Vec3::new(1.8, 0.5, 0.3)), Mesh(Arc::new(cuboid(Vec3::splat(-0.5), Vec3::splat(0.5), 1))), Material::default()));
    for (p, c) in [(Vec3::new(3.0, 4.0, 2.0), Vec3::new(1.0, 0.8, 0.6)), (Vec3::new(-3.0, 3.0, 1.0), Vec3::new(0.4, 0.6, 1.0))] {
        world.spawn((Transform::from_translation(p), PointLight { color: c, intensity: 20.0, range: None }));
    }
    world.spawn((AmbientLight(Vec3::splat(0.03)),));
    world
}

fn render_with(threads: usize, settings: &RenderSettings) -> Film {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| render_frame(&mut scene(), &mut BvhCache::default(), settings).unwrap().film)
}

#[test]
fn one_and_two_threads_give_identical_films() {
    for spp in [1, 4] {
        let settings = RenderSettings { width: 80, height: 60, spp, tile_size: 8, ..Default::default() };
        let one = render_with(1, &settings);
        let two = render_with(2, &settings);
        let three = render_with(3, &settings);
        assert!(one.pixels.iter().any(|p| p.max_element() > 0.05));
        assert!(one == two && two == three, "spp {spp}: films differ between thread counts");
    }
}

#[test]
fn the_tile_size_does_not_change_the_film() {
    // Tiles that divide the frame, tiles that leave ragged edges (80 × 60 in 7s and 13s), one tile.
    for spp in [1, 4] {
        let film = |tile_size| render_with(2, &RenderSettings { width: 80, height: 60, spp, tile_size, ..Default::default() });
        let reference = film(RenderSettings::default().tile_size);
        assert!(reference.pixels.iter().any(|p| p.max_element() > 0.05));
        for tile_size in [1, 7, 8, 13, 16, 128] {
            assert!(film(tile_size) == reference, "spp {spp}: tiles of {tile_size} give another film");
        }
    }
}
