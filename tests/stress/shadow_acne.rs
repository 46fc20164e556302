//! Stress test 2: shadow acne and contact shadows.
//!
//! (a) A tilted, tessellated plane, alone in the scene, lit by a directional light at 1°, 5° and 30°
//! above it, with the camera at the world origin and the plane T ∈ {0, 1e3, 1e4, 1e5} away (so the
//! hit points sit ~T from the render origin, where f32 rounding is largest). Nothing else can cast a
//! shadow, so every occluded shadow ray is acne. Pass: 0 occluded shadow rays in every configuration.
//!
//! (b) Contact shadows: floor points at distance ε = 1e-1 … 1e-6 from where a box stands on the floor
//! (on its shadowed side) and from the foot of a wall lit from behind; each is found with a ray from
//! the lit side, shaded with the renderer's own `surface_point` and `offset_ray_origin`, and its
//! shadow ray must be blocked. Pass: 0 unblocked (leaking) shadow rays.

use std::sync::Arc;

use crate::common::*;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::glam::{Quat, Vec3};
use raylit_systems::accel::ray::Ray;
use raylit_systems::shade::surface::{offset_ray_origin, surface_point};
use raylit_systems::*;

#[test]
fn a_lone_plane_never_shadows_itself_far_from_the_origin() {
    println!("stress_shadow_acne (a): occluded / shadow rays (criterion: 0 occluded)");
    let mut total = 0;
    for t in [0.0f32, 1e3, 1e4, 1e5] {
        let mut line = format!("  T = {t:>6.0e}:");
        for elevation in [1f32, 5.0, 30.0] {
            let mut s = SuiteScene::new_empty("tilted_plane");
            let centre = Vec3::new(0.0, 0.0, -10.0) + Vec3::new(1.0, 0.5, -0.25) * t;
            // Facing the camera, turned 0.5 rad away from it and spun, so no axis is special.
            let tilt = Quat::from_rotation_arc(Vec3::Y, -centre.normalize()) * Quat::from_rotation_y(0.3) * Quat::from_rotation_x(0.5);
            s.add(Transform { translation: centre, rotation: tilt, scale: Vec3::ONE }, Arc::new(plane(5.0, 32, false)), matte(Vec3::splat(0.8)));
            let n = tilt * Vec3::Y;
            let n = if n.dot(-centre) > 0.0 { n } else { -n }; // the side the camera sees
            let tangent = n.cross(Vec3::new(0.3, 0.1, 1.0)).normalize();
            let e = elevation.to_radians();
            s.add_sun(tangent * e.cos() + n * e.sin(), 1.0);
            s.look_at(Vec3::ZERO, centre);
            s.world.get::<&mut Camera>(s.camera).unwrap().projection =
                Projection::Perspective { yfov: 2.0 * (3.0 / centre.length()).atan(), aspect_ratio: None };
            let out = s.render();
            assert!(out.stats.shadow_rays > 5_000, "the plane must fill the view");
            line += &format!("  {elevation:>2}°: {}/{}", out.stats.shadow_occluded, out.stats.shadow_rays);
            total += out.stats.shadow_occluded;
        }
        println!("{line}");
    }
    assert_eq!(total, 0, "self-shadowed shadow rays (acne)");
}

/// Probes floor points `p(ε)` near a contact line: found by a ray from `from(p)`, shadow ray toward
/// `to_light`. Returns (probes, leaks, probes that hit something other than the floor).
fn probe_contact(s: &mut SuiteScene, floor: raylit_systems::hecs::Entity, points: &[Vec3], from: Vec3, to_light: Vec3) -> (u32, u32, u32) {
    let (out, cache) = s.render_keep();
    let origin = out.view.world_origin.as_vec3();
    let scene = &cache.scene;
    let (mut probes, mut leaks, mut other) = (0, 0, 0);
    for &p in points {
        let target = p - origin;
        let o = target + from;
        let ray = Ray::new(o, target - o, 0.0, f32::INFINITY);
        let hit = scene.intersect(&ray, &mut TraversalCounts::default());
        if !hit.is_hit() || scene.instances[hit.instance as usize].entity != floor {
            other += 1;
            continue;
        }
        let sp = surface_point(&scene.instances[hit.instance as usize], hit.triangle, hit.u, hit.v, -ray.direction.normalize());
        let shadow = Ray::new(offset_ray_origin(&sp, to_light), to_light, 0.0, f32::INFINITY);
        probes += 1;
        leaks += !scene.occluded(&shadow, &mut TraversalCounts::default()) as u32;
    }
    (probes, leaks, other)
}

fn floor_entity(s: &SuiteScene) -> raylit_systems::hecs::Entity {
    s.meshes().into_iter().find(|(_, m)| m.name == "plane").unwrap().0
}

#[test]
fn contact_shadows_do_not_leak() {
    println!("stress_shadow_acne (b): leaking / probed floor points near contacts (criterion: 0 leaking)");
    let eps: Vec<f32> = (1..=6).map(|k| 10f32.powi(-k)).collect();
    let mut total = 0;

    // Box on plane: the box (half size 0.75, turned 0.4 rad about y) stands on the floor at y = 0.
    let mut s = box_on_plane();
    let floor = floor_entity(&s);
    let to_light = Vec3::new(1.0, 30f32.to_radians().tan(), 0.3).normalize();
    let rot = Quat::from_rotation_y(0.4);
    let mut points = Vec::new();
    let mut from = Vec3::ZERO;
    for local in [Vec3::X, Vec3::NEG_X, Vec3::Z, Vec3::NEG_Z] {
        let n = rot * local;
        if n.dot(to_light) >= -0.2 {
            continue; // only faces turned well away from the light cast a contact shadow beside them
        }
        let along = rot * Vec3::Y.cross(local);
        for &e in &eps {
            for k in -8..=8 {
                points.push(n * (0.75 + e) + along * (0.75 * 0.7 * k as f32 / 8.0));
            }
        }
        from = n + Vec3::Y; // a ray from above that side, 45° down
    }
    let (p, l, o) = probe_contact(&mut s, floor, &points, from, to_light);
    println!("  box_on_plane: {l}/{p} ({o} probes landed elsewhere)");
    assert!(p > 100);
    total += l;

    // Wall meeting floor: wall in x = 0, floor x ≥ 0, light from behind the wall (−x side).
    let mut s = wall_meeting_floor();
    let floor = floor_entity(&s);
    let to_light = Vec3::new(-1.0, 20f32.to_radians().tan(), 0.4).normalize();
    let mut points = Vec::new();
    for &e in &eps {
        for k in -12..=12 {
            points.push(Vec3::new(e, 0.0, 1.2 * k as f32 / 12.0));
        }
    }
    let (p, l, o) = probe_contact(&mut s, floor, &points, Vec3::new(1.0, 1.0, 0.0), to_light);
    println!("  wall_meeting_floor: {l}/{p} ({o} probes landed elsewhere)");
    assert!(p > 100);
    total += l;
    assert_eq!(total, 0, "light leaked into a contact");
}
