//! Packet tracing against single rays: identical closest hits (instance, triangle, t, u, v bits) and
//! identical occlusion on scenes built in code, for every instruction set this CPU has (and the scalar
//! twin), at several fallback thresholds, with grouped leaf tests on and off; and whole frames identical
//! for `Single` vs `Packet`.

use std::sync::Arc;

use raylit_systems::accel::build_bvh::build_bvh;
use raylit_systems::accel::bvh::SceneBvh;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::stats::{PacketStats, TraversalCounts64};
use raylit_systems::glam::{DVec3, Quat, Vec3};
use raylit_systems::accel::packet::{intersect_rays, occluded_rays, Isa, Tuning, FALLBACK_LANES};
use raylit_systems::scene::propagate_transforms::propagate_transforms;
use raylit_systems::accel::ray::{Hit, Ray};
use raylit_systems::testing::rng::Rng;
use raylit_systems::testing::scenes;
use raylit_systems::*;

fn built(world: &mut hecs::World) -> BvhCache {
    propagate_transforms(world);
    let mut cache = BvhCache::default();
    build_bvh(world, DVec3::ZERO, &mut cache);
    cache
}

fn isas() -> Vec<Isa> {
    Isa::available()
}

fn key(h: &Hit) -> (u32, u32, u32, u32, u32) {
    (h.instance, h.triangle, h.t.to_bits(), h.u.to_bits(), h.v.to_bits())
}

/// Checks closest hits and occlusion of `rays` on every ISA and threshold; returns how many hit.
fn check_rays(scene: &SceneBvh, rays: &[Ray], what: &str) -> usize {
    let want: Vec<Hit> = rays.iter().map(|r| scene.intersect(r, &mut TraversalCounts::default())).collect();
    let mut shadow = ShadowRays::default();
    for r in rays {
        shadow.push(r.origin, r.direction, r.t_max, 0, Vec3::ONE, 0);
    }
    // Rays as shadow rays too (t_min 0), plus rays ending just before / after their closest hit.
    for (r, h) in rays.iter().zip(&want) {
        if h.is_hit() {
            shadow.push(r.origin, r.direction, h.t * 0.999, 0, Vec3::ONE, 0);
            shadow.push(r.origin, r.direction, h.t, 0, Vec3::ONE, 0);
        }
    }
    let want_occluded: Vec<bool> = (0..shadow.len()).map(|i| scene.occluded(&shadow.ray(i), &mut TraversalCounts::default())).collect();
    let order: Vec<u32> = (0..shadow.len() as u32).collect();
    for isa in isas() {
        for (fallback, grouped_leaves) in [1, 2, FALLBACK_LANES, isa.lanes() as u32 / 2, isa.lanes() as u32]
            .into_iter()
            .flat_map(|f| [(f, true), (f, false)])
        {
            let tuning = Tuning { fallback_below: fallback, grouped_leaves };
            let mut hits = vec![Hit::MISS; rays.len()];
            let mut counts = vec![TraversalCounts::default(); rays.len()];
            let (mut stats, mut totals) = (PacketStats::default(), TraversalCounts64::default());
            intersect_rays(isa, scene, rays, &[], &mut hits, Some(&mut counts), &mut stats, &mut totals, tuning);
            for (i, (g, w)) in hits.iter().zip(&want).enumerate() {
                assert_eq!(key(g), key(w), "{what}: {isa} {tuning:?}: ray {i} {:?}: packet {g:?} single {w:?}", rays[i]);
            }
            let mut visible = vec![false; shadow.len()];
            occluded_rays(isa, scene, &shadow, &order, &mut visible, None, &mut stats, &mut totals, tuning);
            for i in 0..shadow.len() {
                assert_eq!(!visible[i], want_occluded[i], "{what}: {isa} {tuning:?}: shadow ray {i} {:?}", shadow.ray(i));
            }
        }
    }
    want.iter().filter(|h| h.is_hit()).count()
}

/// One camera ray per pixel of a `w × h` image through the scene's camera, in 4×4 blocks.
fn camera_rays(world: &mut hecs::World, w: u32, h: u32) -> Vec<Ray> {
    let settings = RenderSettings { width: w, height: h, ..Default::default() };
    propagate_transforms(world);
    let view = raylit_systems::render::prepare_frame::resolve_view(world, &settings).unwrap();
    let mut out = Vec::new();
    for by in (0..h).step_by(4) {
        for bx in (0..w).step_by(4) {
            for y in by..(by + 4).min(h) {
                for x in bx..(bx + 4).min(w) {
                    // View rays start at the render-space origin (the camera); these tests build the BVH
                    // in world space.
                    let mut r = view.ray(x, y, glam::Vec2::splat(0.5));
                    r.origin += view.world_origin.as_vec3();
                    out.push(r);
                }
            }
        }
    }
    out
}

fn random_rays(rng: &mut Rng, n: usize, spread: f32) -> Vec<Ray> {
    (0..n)
        .map(|_| {
            let o = Vec3::new(rng.range(-spread, spread), rng.range(0.1, spread), rng.range(-spread, spread));
            let target = Vec3::new(rng.range(-3.0, 3.0), rng.range(0.0, 2.0), rng.range(-3.0, 3.0));
            Ray::new(o, target - o, 0.0, f32::INFINITY)
        })
        .collect()
}

#[test]
fn instanced_spheres_on_a_ground() {
    let mut world = scenes::spheres_on_ground(3, 2, true);
    let rays = camera_rays(&mut world, 48, 36);
    let cache = built(&mut world);
    assert!(cache.scene.instances.len() == 10);
    let hits = check_rays(&cache.scene, &rays, "instanced spheres camera");
    assert!(hits > rays.len() / 2, "{hits} of {}", rays.len());
    let rays = random_rays(&mut Rng(3), 2000, 8.0);
    check_rays(&cache.scene, &rays, "instanced spheres random");
}

#[test]
fn merged_spheres_and_rotated_scaled_instances() {
    let mut world = scenes::spheres_on_ground(3, 2, false);
    let sphere = Arc::new(scenes::icosphere(2));
    for i in 0..6 {
        let rot = Quat::from_euler(glam::EulerRot::XYZ, 0.3 * i as f32, 1.1, -0.7 * i as f32);
        let t = Transform { translation: Vec3::new(i as f32 - 3.0, 3.0, 0.5 * i as f32), rotation: rot, scale: Vec3::new(0.5, 0.9, 0.3 + 0.1 * i as f32) };
        world.spawn((t, Mesh(sphere.clone()), Material::default()));
    }
    let rays = camera_rays(&mut world, 40, 30);
    let cache = built(&mut world);
    assert!(check_rays(&cache.scene, &rays, "merged + rotated camera") > rays.len() / 2);
    check_rays(&cache.scene, &random_rays(&mut Rng(4), 2000, 8.0), "merged + rotated random");
}

#[test]
fn random_triangle_soups() {
    for seed in 0..3 {
        let mut world = hecs::World::new();
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(scenes::triangle_soup(3000, 0.3, seed))), Material::default()));
        let cache = built(&mut world);
        let mut rng = Rng(seed + 10);
        let rays: Vec<Ray> = (0..3000)
            .map(|_| {
                let o = rng.unit() * 3.0;
                Ray::new(o, Vec3::new(rng.range(-0.5, 0.5), rng.range(-0.5, 0.5), rng.range(-0.5, 0.5)) - o, 0.0, f32::INFINITY)
            })
            .collect();
        assert!(check_rays(&cache.scene, &rays, "soup") > 100);
    }
}

#[test]
fn rays_through_shared_edges_and_vertices_of_a_grid() {
    let mut world = hecs::World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(scenes::ground_grid(-4.0, 4.0, -4.0, 4.0, 16, 0.0))), Material::default()));
    // A second grid, tilted and offset, so vertices are not on nice numbers.
    let tilted = Transform { translation: Vec3::new(0.3, 2.0, -0.7), rotation: Quat::from_rotation_x(0.4), scale: Vec3::ONE };
    world.spawn((tilted, Mesh(Arc::new(scenes::ground_grid(-2.0, 2.0, -2.0, 2.0, 8, 0.0))), Material::default()));
    let cache = built(&mut world);
    let mut rays = Vec::new();
    let eye = Vec3::new(0.37, 6.0, 5.0);
    for i in 0..=16 {
        for j in 0..=16 {
            // Vertices, edge midpoints (horizontal, vertical, diagonal).
            let v = Vec3::new(-4.0 + 0.5 * i as f32, 0.0, -4.0 + 0.5 * j as f32);
            for p in [v, v + Vec3::new(0.25, 0.0, 0.0), v + Vec3::new(0.0, 0.0, 0.25), v + Vec3::new(0.25, 0.0, 0.25)] {
                rays.push(Ray::new(eye, p - eye, 0.0, f32::INFINITY));
                rays.push(Ray::new(Vec3::new(p.x, 3.0, p.z), Vec3::NEG_Y, 0.0, f32::INFINITY));
            }
        }
    }
    let hits = check_rays(&cache.scene, &rays, "grid edges");
    assert!(hits > rays.len() * 9 / 10, "{hits} of {}", rays.len());
}

#[test]
fn degenerate_and_nan_rays() {
    let mut world = scenes::spheres_on_ground(2, 1, true);
    let cache = built(&mut world);
    let o = Vec3::new(0.1, 5.0, 0.2);
    let d = Vec3::new(0.0, -1.0, 0.0);
    let mut rays = vec![
        Ray::new(o, Vec3::ZERO, 0.0, f32::INFINITY),
        Ray::new(Vec3::NAN, d, 0.0, f32::INFINITY),
        Ray::new(o, Vec3::new(f32::NAN, -1.0, 0.0), 0.0, f32::INFINITY),
        Ray::new(o, d, 0.0, f32::NAN),
        Ray::new(o, d, f32::NAN, 10.0),
        Ray::new(o, d, 5.0, 1.0),
        Ray::new(o, d, f32::NEG_INFINITY, f32::INFINITY),
        Ray::new(o, Vec3::new(1e-30, -1e-30, 1e-38), 0.0, f32::INFINITY),
        Ray::new(o, Vec3::new(1e-45, 0.0, 0.0), 0.0, f32::INFINITY),
        Ray::new(Vec3::splat(3e38), Vec3::new(-1.0, -1.0, -1.0), 0.0, f32::INFINITY),
        Ray::new(Vec3::new(0.0, 1e30, 0.0), d, 0.0, f32::INFINITY),
        Ray::new(o, Vec3::new(f32::INFINITY, -1.0, 0.0), 0.0, f32::INFINITY),
        Ray::new(o, d * 1e30, 0.0, f32::INFINITY),
        Ray::new(o, d * 1e-30, 0.0, f32::INFINITY),
    ];
    // Mix degenerate lanes into otherwise good packets.
    let good: Vec<Ray> = random_rays(&mut Rng(5), 64, 4.0);
    let mut mixed = Vec::new();
    for (i, g) in good.iter().enumerate() {
        mixed.push(*g);
        mixed.push(rays[i % rays.len()]);
    }
    rays.extend(mixed);
    check_rays(&cache.scene, &rays, "degenerate");
}

#[test]
fn slivers() {
    let mut world = scenes::slivers(4000, 256);
    let rays = camera_rays(&mut world, 40, 30);
    let cache = built(&mut world);
    assert!(check_rays(&cache.scene, &rays, "slivers camera") > rays.len() / 4);
}

#[test]
fn whole_images_are_identical_single_vs_packet() {
    for instanced in [true, false] {
        let mut world = scenes::spheres_on_ground(3, 2, instanced);
        let mut reference = None;
        for order in ShadowOrder::ALL {
            let mut paths = vec![TracePath::Single, TracePath::Packet];
            paths.extend(Isa::available().into_iter().map(TracePath::PacketIsa));
            for path in paths {
                // spp 1 with and without counting (the walks that count are other instances of the
                // kernels, and only they gather packet statistics), and spp 2.
                for (spp, counting) in [(1, false), (1, true), (2, false)] {
                    let settings = RenderSettings {
                        width: 50,
                        height: 37,
                        tile_size: 16,
                        spp,
                        path,
                        shadow_order: order,
                        record_pixel_counts: counting,
                        ..Default::default()
                    };
                    let mut cache = BvhCache::default();
                    let frame = render_frame(&mut world, &mut cache, &settings).unwrap();
                    let bits: Vec<[u32; 3]> = frame.film.pixels.iter().map(|p| p.to_array().map(f32::to_bits)).collect();
                    let hits: Vec<_> = frame.first_hits.iter().map(key).collect();
                    assert!(frame.stats.shadow_rays > 0);
                    let (packets, shadow_packets) = (frame.stats.packets.packets, frame.stats.shadow_packets.packets);
                    if path != TracePath::Single && counting {
                        assert!(packets > 0 && shadow_packets > 0, "{path:?}: the packet path ran");
                    } else {
                        assert_eq!((packets, shadow_packets), (0, 0), "{path:?}: statistics only when counting");
                    }
                    match &reference {
                        None if spp == 1 => reference = Some((bits, hits)),
                        Some((b, h)) if spp == 1 => {
                            assert!(b == &bits, "{path:?} {order:?} counting {counting}: image differs");
                            assert!(h == &hits, "{path:?} {order:?} counting {counting}: hits differ");
                        }
                        _ => {}
                    }
                }
            }
        }
    }
}

#[test]
fn pixel_counts_are_recorded_on_both_paths() {
    let mut world = scenes::spheres_on_ground(2, 1, true);
    for path in [TracePath::Single, TracePath::Packet] {
        let settings = RenderSettings { width: 24, height: 16, path, record_pixel_counts: true, ..Default::default() };
        let frame = render_frame(&mut world, &mut BvhCache::default(), &settings).unwrap();
        let p = frame.pixel_nodes.unwrap();
        assert!(p.iter().all(|&n| n > 0), "{path:?}");
        assert_eq!(p.iter().map(|&n| n as u64).sum::<u64>(), frame.stats.primary_counts.nodes + frame.stats.shadow_counts.nodes);
    }
}

/// Regression: camera rays come in pixel blocks, and `first_hits` was once stored in block order while
/// read in row order (the accuracy suite caught it: thousands of "hits differ").
#[test]
fn first_hits_are_stored_by_pixel_when_rays_come_in_blocks() {
    let mut world = scenes::spheres_on_ground(3, 1, true);
    for path in [TracePath::Single, TracePath::Packet] {
        let settings = RenderSettings { width: 37, height: 21, tile_size: 16, path, ..Default::default() };
        let mut cache = BvhCache::default();
        let frame = render_frame(&mut world, &mut cache, &settings).unwrap();
        for y in 0..settings.height {
            for x in 0..settings.width {
                let ray = frame.view.ray(x, y, glam::Vec2::splat(0.5));
                let want = cache.scene.intersect(&ray, &mut TraversalCounts::default());
                assert_eq!(key(&frame.first_hits[(y * settings.width + x) as usize]), key(&want), "{path:?} pixel ({x}, {y})");
            }
        }
    }
}
