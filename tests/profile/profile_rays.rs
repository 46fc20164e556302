//! `profile_rays` on ray files: both paths against a brute-force oracle that tests every triangle
//! with the shared watertight test, in every slot order, with empty slots in the file; and the
//! comparison with a reference really reports what differs.

use glam::Vec3;
use raylit::profile::ProfileOptions;
use raylit::profile::rays::{profile_rays, ProfileRaysError, Query, SlotOrder};
use raylit::profile::ray_file::{RaySlots, ReferenceHits, SlotHit};
use raylit::systems::scene::components::{Mesh, Transform};
use raylit::systems::accel::intersect::{intersect_triangle, TraversalRay};
use raylit::systems::accel::ray::Ray;
use raylit::systems::testing::rng::Rng;
use raylit::systems::testing::scenes::spheres_on_ground;
use raylit::systems::BuildPreset;

/// The scene's triangles (one mesh at the identity, as `spheres_on_ground(.., false)` builds it).
fn triangles(world: &hecs::World) -> Vec<[Vec3; 3]> {
    let mut out = Vec::new();
    for (t, mesh) in world.query::<(&Transform, &Mesh)>().iter() {
        assert_eq!(*t, Transform::IDENTITY);
        for f in mesh.0.indices.chunks(3) {
            out.push([0, 1, 2].map(|k| mesh.0.positions[f[k] as usize]));
        }
    }
    out
}

/// Closest hit by testing every triangle: (t, triangle), ties to the lower index.
fn brute_closest(tris: &[[Vec3; 3]], ray: &Ray) -> Option<(f32, u32)> {
    let tr = TraversalRay::new(ray);
    let mut best: Option<(f32, u32)> = None;
    for (i, [a, b, c]) in tris.iter().enumerate() {
        if let Some(h) = intersect_triangle(&tr, *a, *b, *c, ray.t_max) {
            if best.is_none_or(|(t, _)| h.t < t) {
                best = Some((h.t, i as u32));
            }
        }
    }
    best
}

/// Rays over the scene: a camera fan (16 × 16 pixel jobs, like the harness's blocks), a few random
/// rays, and empty slots scattered among them.
fn camera_slots(n: usize) -> RaySlots {
    let mut rng = Rng(7);
    let eye = Vec3::new(-9.0, 7.0, -10.0);
    let mut rays = Vec::new();
    for i in 0..n {
        if i % 37 == 5 {
            rays.push(RaySlots::EMPTY);
            continue;
        }
        let (x, y) = ((i % 64) as f32 / 64.0, (i / 64) as f32 / (n / 64) as f32);
        let target = Vec3::new(-6.0 + 12.0 * x + rng.range(-0.05, 0.05), 0.5 + 2.0 * (1.0 - y), -6.0 + 12.0 * y);
        rays.push(Ray::new(eye, (target - eye).normalize(), 0.0, f32::INFINITY));
    }
    RaySlots { rays }
}

fn options() -> ProfileOptions {
    ProfileOptions { threads: Some(2), repeat: 1, ..Default::default() }
}

#[test]
fn closest_hits_from_a_ray_file_match_brute_force_in_every_order() {
    let mut world = spheres_on_ground(3, 1, false);
    let tris = triangles(&world);
    let slots = camera_slots(1024);
    let reference = ReferenceHits::Closest(
        slots
            .rays
            .iter()
            .map(|r| {
                if RaySlots::is_empty_slot(r) {
                    SlotHit::Empty
                } else {
                    brute_closest(&tris, r).map_or(SlotHit::Miss, |(t, triangle)| SlotHit::Hit { t, triangle })
                }
            })
            .collect(),
    );
    let ReferenceHits::Closest(expected) = &reference else { unreachable!() };
    let hits = expected.iter().filter(|h| matches!(h, SlotHit::Hit { .. })).count() as u64;
    assert!(hits > 100 && hits + 100 < slots.ray_count() as u64, "the rays must both hit and miss: {hits}");
    for order in SlotOrder::ALL {
        let report = profile_rays(&mut world, &slots, Query::Closest, order, Some(&reference), BuildPreset::Medium, &options()).unwrap();
        assert!(report.paths_identical, "{order:?}");
        assert_eq!(report.rays, slots.ray_count());
        assert_eq!(report.slots, 1024);
        let r = report.reference.unwrap();
        assert!(r.triangles_compared);
        assert_eq!(r.slots_compared, slots.ray_count() as u64);
        assert_eq!((r.mismatches, r.raylit_hits, r.reference_hits), (0, hits, hits), "{order:?}: {r:?}");
        assert_eq!(r.arbiter.slots, 0);
        assert!(report.single.counts.nodes.mean > 0.0 && report.packet.packets.unwrap().packets > 0);
    }

    // A reference that disagrees in three known ways is reported as such.
    let mut wrong = expected.clone();
    let hit_slots: Vec<usize> = (0..wrong.len()).filter(|&i| matches!(wrong[i], SlotHit::Hit { .. })).collect();
    wrong[hit_slots[0]] = SlotHit::Miss;
    if let SlotHit::Hit { t, triangle } = wrong[hit_slots[1]] {
        wrong[hit_slots[1]] = SlotHit::Hit { t: t * 1.01 + 0.01, triangle };
    }
    if let SlotHit::Hit { t, triangle } = wrong[hit_slots[2]] {
        wrong[hit_slots[2]] = SlotHit::Hit { t, triangle: triangle ^ 1 };
    }
    let report =
        profile_rays(&mut world, &slots, Query::Closest, SlotOrder::Slots, Some(&ReferenceHits::Closest(wrong)), BuildPreset::Medium, &options())
            .unwrap();
    let r = report.reference.unwrap();
    assert_eq!((r.mismatches, r.hit_or_miss, r.t, r.triangle), (3, 1, 1, 1), "{r:?}");
    assert_eq!(r.mismatched_slots, hit_slots[..3].iter().map(|&i| i as u32).collect::<Vec<_>>());
    // The f64 arbiter sides with raylit on the planted miss and the planted t, and with both on the
    // other triangle at the same t.
    let a = r.arbiter;
    assert_eq!((a.slots, a.raylit_only, a.reference_only, a.both, a.neither), (3, 2, 0, 1, 0), "{a:?}");
}

#[test]
fn occlusion_from_a_ray_file_matches_brute_force_in_every_order() {
    let mut world = spheres_on_ground(3, 1, false);
    let tris = triangles(&world);
    let light = Vec3::new(3.0, 9.0, 2.0);
    // Shadow rays from the camera rays' hit points (pushed off along the flipped normal, as the
    // harness does), empty where the camera ray missed or its slot was empty.
    let camera = camera_slots(1024);
    let rays = camera
        .rays
        .iter()
        .map(|r| {
            let Some((t, i)) = (!RaySlots::is_empty_slot(r)).then(|| brute_closest(&tris, r)).flatten() else {
                return RaySlots::EMPTY;
            };
            let [a, b, c] = tris[i as usize];
            let mut n = (b - a).cross(c - a).normalize();
            if n.dot(r.direction) > 0.0 {
                n = -n;
            }
            let p = r.origin + t * r.direction + 1e-3 * n;
            let to_light = light - p;
            Ray::new(p, to_light.normalize(), 0.0, to_light.length())
        })
        .collect();
    let slots = RaySlots { rays };
    let blocked: Vec<Option<bool>> = slots
        .rays
        .iter()
        .map(|r| {
            (!RaySlots::is_empty_slot(r)).then(|| {
                let tr = TraversalRay::new(r);
                tris.iter().any(|[a, b, c]| intersect_triangle(&tr, *a, *b, *c, r.t_max).is_some())
            })
        })
        .collect();
    let occluded = blocked.iter().filter(|b| **b == Some(true)).count() as u64;
    assert!(occluded > 20 && occluded < slots.ray_count() as u64 - 20, "some shadow rays must be blocked, some not: {occluded}");
    let reference = ReferenceHits::Occlusion(blocked.clone());
    for order in SlotOrder::ALL {
        let report = profile_rays(&mut world, &slots, Query::Occlusion, order, Some(&reference), BuildPreset::Medium, &options()).unwrap();
        assert!(report.paths_identical, "{order:?}");
        let r = report.reference.unwrap();
        assert_eq!((r.mismatches, r.raylit_hits, r.reference_hits), (0, occluded, occluded), "{order:?}: {r:?}");
    }
    let mut wrong = blocked;
    let first = wrong.iter().position(|b| b.is_some()).unwrap();
    wrong[first] = wrong[first].map(|b| !b);
    let report =
        profile_rays(&mut world, &slots, Query::Occlusion, SlotOrder::Grouped, Some(&ReferenceHits::Occlusion(wrong)), BuildPreset::Medium, &options())
            .unwrap();
    let r = report.reference.unwrap();
    assert_eq!((r.hit_or_miss, r.mismatched_slots.clone()), (1, vec![first as u32]));
    assert_eq!((r.arbiter.slots, r.arbiter.raylit_only), (1, 1), "{:?}", r.arbiter);
}

#[test]
fn a_reference_for_other_slots_or_another_query_is_refused() {
    let mut world = spheres_on_ground(2, 0, false);
    let slots = camera_slots(128);
    let short = ReferenceHits::Closest(vec![SlotHit::Miss; 127]);
    let e = profile_rays(&mut world, &slots, Query::Closest, SlotOrder::Slots, Some(&short), BuildPreset::Medium, &options()).unwrap_err();
    assert!(matches!(e, ProfileRaysError::SlotCount { rays: 128, reference: 127 }), "{e}");
    let occlusion = ReferenceHits::Occlusion(vec![None; 128]);
    let e = profile_rays(&mut world, &slots, Query::Closest, SlotOrder::Slots, Some(&occlusion), BuildPreset::Medium, &options()).unwrap_err();
    assert!(matches!(e, ProfileRaysError::Kind { asked: Query::Closest, reference: Query::Occlusion }), "{e}");
}

/// `profile --dump-rays`: a frame's rays written in raylit's packets come back as exactly the frame's
/// rays (camera rays in tile and block order, shadow rays in the default order), each packet starting
/// at a multiple of the lane count; traced from the file they give the frame's own shadow answers.
#[test]
fn a_frames_dumped_rays_are_its_rays_in_its_packets() {
    use raylit::profile::prepare_frame;
    use raylit::profile::ray_file::read_rays;
    use raylit::systems::stats::TraversalCounts;
    use raylit::systems::scene::components::Material;
    use raylit::systems::glam::{DVec3, Quat};
    use raylit::systems::testing::scenes::{ground_grid, icosphere, spawn_camera, spawn_light};
    use raylit::systems::RenderSettings;
    use std::sync::Arc;

    // The camera at the world origin, so that render space is world space and the file's rays are the
    // frame's bit for bit.
    let mut world = hecs::World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(ground_grid(-8.0, 8.0, -8.0, 12.0, 8, -2.0))), Material::default()));
    let sphere = Transform { translation: Vec3::new(0.5, -0.8, 6.0), rotation: Quat::IDENTITY, scale: Vec3::splat(1.2) };
    world.spawn((sphere, Mesh(Arc::new(icosphere(2))), Material::default()));
    spawn_camera(&mut world, Vec3::ZERO, Vec3::new(0.0, -1.0, 6.0), 50.0);
    spawn_light(&mut world, Vec3::new(-3.0, 6.0, 3.0), 500.0);
    let settings = RenderSettings { width: 37, height: 29, ..Default::default() };
    let frame = prepare_frame(&mut world, &settings).unwrap();
    assert_eq!(frame.world_origin, DVec3::ZERO);
    assert!(frame.shadow_rays() > 100);

    for lanes in [4usize, 8, 16] {
        let (primary, shadow) = frame.ray_slots(lanes);
        let real = |s: &RaySlots| s.rays.iter().filter(|r| !RaySlots::is_empty_slot(r)).copied().collect::<Vec<_>>();
        let camera: Vec<Ray> = frame.tiles.iter().flat_map(|t| t.camera.rays.iter().copied()).collect();
        let shadows: Vec<Ray> = frame.tiles.iter().flat_map(|t| t.adaptive.iter().map(|&i| t.shadow.ray(i as usize))).collect();
        assert_eq!(real(&primary), camera);
        assert_eq!(real(&shadow), shadows);
        // Every block (camera) and every run of `lanes` shadow rays fills whole packets of slots.
        let padded = |n: usize| n.div_ceil(lanes) * lanes;
        let blocks: usize = frame
            .tiles
            .iter()
            .map(|t| {
                let b = &t.camera.blocks;
                (0..b.len()).map(|j| padded(b.get(j + 1).map_or(t.camera.rays.len(), |&e| e as usize) - b[j] as usize)).sum::<usize>()
            })
            .sum();
        assert_eq!(primary.rays.len(), blocks, "lanes {lanes}");
        assert_eq!(shadow.rays.len(), frame.tiles.iter().map(|t| padded(t.shadow.len())).sum::<usize>(), "lanes {lanes}");
    }

    let dir = std::env::temp_dir().join(format!("raylit-dump-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let [_, shadow_path] = frame.write_ray_files(&dir.join("frame"), 16).unwrap();
    let shadow = read_rays(&shadow_path).unwrap();
    assert_eq!(shadow, frame.ray_slots(16).1);
    let expected: Vec<Option<bool>> = shadow
        .rays
        .iter()
        .map(|r| (!RaySlots::is_empty_slot(r)).then(|| frame.scene().occluded(r, &mut TraversalCounts::default())))
        .collect();
    let blocked = expected.iter().filter(|b| **b == Some(true)).count() as u64;
    assert!(blocked > 0 && blocked < frame.shadow_rays() as u64, "the sphere must shadow part of the ground");
    let report =
        profile_rays(&mut world, &shadow, Query::Occlusion, SlotOrder::Slots, Some(&ReferenceHits::Occlusion(expected)), BuildPreset::Medium, &options())
            .unwrap();
    let r = report.reference.unwrap();
    assert_eq!((r.mismatches, r.raylit_hits), (0, blocked));
    std::fs::remove_dir_all(&dir).unwrap();
}
