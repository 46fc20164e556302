//! The lighting model against closed forms: each test predicts pixel values from geometry alone
//! (in f64) and checks the renderer against the prediction.

use std::sync::Arc;

use glam::{DVec3, Quat, Vec2, Vec3};
use hecs::World;
use raylit_systems::testing::shapes::{grid_plane, icosphere, cuboid, mapped};
use raylit_systems::*;

fn look_at(eye: Vec3, target: Vec3) -> Transform {
    let forward = (target - eye).normalize();
    let rotation = Quat::from_mat3(&{
        let z = -forward;
        let x = Vec3::Y.cross(z).normalize();
        glam::Mat3::from_cols(x, z.cross(x), z)
    });
    Transform { translation: eye, rotation, scale: Vec3::ONE }
}

fn camera(world: &mut World, eye: Vec3, target: Vec3) {
    world.spawn((look_at(eye, target), Camera { znear: 1e-3, ..Camera::default() }));
}

fn point_light(world: &mut World, at: Vec3, intensity: f32) {
    world.spawn((Transform::from_translation(at), PointLight { color: Vec3::ONE, intensity, range: None }));
}

fn render(world: &mut World, settings: &RenderSettings) -> FrameOutput {
    render_frame(world, &mut BvhCache::default(), settings).unwrap()
}

/// Camera inside a diffuse sphere of radius R with a point light at its centre: every pixel sees
/// `r_d · I / d² · (n·l) + l_a·r_a`. On the tessellated sphere `d` lies between the nearest triangle
/// plane distance and R, and `n·l` between cos(largest edge angle) and 1, so the prediction is a band
/// whose width comes from the tessellation alone.
#[test]
fn camera_inside_a_diffuse_sphere_lit_from_its_centre() {
    let radius = 2.0f32;
    let sphere = mapped(icosphere(5), |p| p * radius);
    let (mut d_min, mut cos_edge) = (f64::INFINITY, 1.0f64);
    for t in 0..sphere.triangle_count() {
        let [a, b, c] = sphere.triangle(t).map(|i| sphere.positions[i as usize].as_dvec3());
        let n = (b - a).cross(c - a).normalize();
        d_min = d_min.min(n.dot(a).abs());
        for (p, q) in [(a, b), (b, c), (c, a)] {
            cos_edge = cos_edge.min(p.normalize().dot(q.normalize()));
        }
    }
    let albedo = 0.5f32;
    let intensity = 4.0f32;
    let ambient = 0.05f32;
    for falloff in [Falloff::InverseSquare, Falloff::None] {
        let mut world = World::new();
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(sphere.clone())), Material::phong(Vec3::splat(albedo), Vec3::ZERO, 1.0)));
        point_light(&mut world, Vec3::ZERO, intensity);
        world.spawn((AmbientLight(Vec3::splat(ambient)),));
        camera(&mut world, Vec3::ZERO, Vec3::new(0.3, 0.2, -1.0));
        let settings = RenderSettings { width: 48, height: 32, falloff, ..Default::default() };
        let frame = render(&mut world, &settings);
        let (r, a, i) = (radius as f64, albedo as f64, intensity as f64);
        let (lo, hi) = match falloff {
            Falloff::InverseSquare => (a * i / (r * r) * cos_edge, a * i / (d_min * d_min)),
            Falloff::None => (a * i * cos_edge, a * i),
        };
        let amb = (ambient * albedo) as f64;
        let (lo, hi) = (lo + amb, hi + amb);
        println!("{falloff:?}: band [{lo:.6}, {hi:.6}] (d_min/R = {:.6}, cos edge = {cos_edge:.6})", d_min / r);
        for (k, p) in frame.film.pixels.iter().enumerate() {
            for c in [p.x, p.y, p.z] {
                let c = c as f64;
                assert!(c >= lo * (1.0 - 1e-5) && c <= hi * (1.0 + 1e-5), "{falloff:?} pixel {k}: {c} outside [{lo}, {hi}]");
            }
        }
    }
}

/// The hit point of a camera ray on the plane y = 0, in f64.
fn plane_hit(frame: &FrameOutput, x: u32, y: u32) -> Option<DVec3> {
    let ray = frame.view.ray(x, y, Vec2::splat(0.5));
    let o = frame.view.world_origin + ray.origin.as_dvec3();
    let d = ray.direction.as_dvec3();
    let t = -o.y / d.y;
    (t > 0.0).then(|| o + t * d)
}

/// A plane under a point light at height h: `E = I·h/d³`, so each pixel is `r_d·I·h/d³ + l_a·r_a`.
#[test]
fn inverse_square_falloff_on_a_plane() {
    let mut world = World::new();
    let albedo = 0.7f32;
    let (light, intensity) = (Vec3::new(0.3, 1.5, -0.2), 3.0f32);
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(40.0), 1, 1))), Material::phong(Vec3::splat(albedo), Vec3::ZERO, 1.0)));
    point_light(&mut world, light, intensity);
    camera(&mut world, Vec3::new(0.0, 3.0, 4.0), Vec3::ZERO);
    let settings = RenderSettings { width: 64, height: 48, ..Default::default() };
    let frame = render(&mut world, &settings);
    let mut worst = 0.0f64;
    let mut checked = 0;
    for y in 0..settings.height {
        for x in 0..settings.width {
            let Some(p) = plane_hit(&frame, x, y) else { continue };
            if p.x.abs() > 19.0 || p.z.abs() > 19.0 {
                continue;
            }
            let v = light.as_dvec3() - p;
            let d = v.length();
            let predicted = albedo as f64 * intensity as f64 * v.y / (d * d * d);
            let got = frame.film.get(x, y).x as f64;
            let rel = (got - predicted).abs() / predicted;
            worst = worst.max(rel);
            checked += 1;
        }
    }
    println!("{checked} pixels, worst relative error {worst:.3e}");
    assert!(checked > 1000);
    // f32 hit points and normalisation: a few ulps of relative error, far below 1e-4.
    assert!(worst < 1e-4, "worst relative error {worst}");
}

/// A specular-only plane: the Blinn-Phong highlight peaks where `h = n`, the mirror point of the light
/// seen from the eye, and its value there is `l·r_s·(n·h)^ns` at that pixel's hit point.
#[test]
fn blinn_phong_highlight_at_the_predicted_pixel_with_the_predicted_value() {
    let mut world = World::new();
    let (eye, light) = (Vec3::new(0.0, 2.0, 4.0), Vec3::new(0.0, 2.0, 0.0));
    let (spec, ns, intensity) = (0.8f32, 200.0f32, 5.0f32);
    let material = Material { diffuse: Vec3::ZERO, specular: Vec3::splat(spec), shininess: ns, ambient: Vec3::ZERO, ..Material::default() };
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(40.0), 1, 1))), material));
    point_light(&mut world, light, intensity);
    camera(&mut world, eye, Vec3::new(0.0, 0.0, 1.0));
    let settings = RenderSettings { width: 101, height: 101, ..Default::default() };
    let frame = render(&mut world, &settings);
    // Mirror point: the eye-to-mirrored-light line crosses y = 0 at (0, 0, 2).
    let mirror = DVec3::new(0.0, 0.0, 2.0);
    let (mut best, mut best_px) = (-1.0f32, (0, 0));
    let mut nearest = (f64::INFINITY, (0, 0));
    for y in 0..settings.height {
        for x in 0..settings.width {
            let v = frame.film.get(x, y).x;
            if v > best {
                best = v;
                best_px = (x, y);
            }
            if let Some(p) = plane_hit(&frame, x, y) {
                let d = (p - mirror).length();
                if d < nearest.0 {
                    nearest = (d, (x, y));
                }
            }
        }
    }
    let (dx, dy) = (best_px.0 as i32 - nearest.1 .0 as i32, best_px.1 as i32 - nearest.1 .1 as i32);
    println!("peak at {best_px:?}, predicted {:?}", nearest.1);
    assert!(dx.abs() <= 1 && dy.abs() <= 1, "highlight at {best_px:?}, predicted {:?}", nearest.1);
    let p = plane_hit(&frame, best_px.0, best_px.1).unwrap();
    let to_light = light.as_dvec3() - p;
    let d = to_light.length();
    let l = to_light / d;
    let to_eye = (frame.view.world_origin - p).normalize();
    let h = (l + to_eye).normalize();
    let predicted = intensity as f64 / (d * d) * spec as f64 * h.y.powf(ns as f64);
    println!("peak value {best}, predicted {predicted}");
    assert!(((best as f64) - predicted).abs() / predicted < 1e-3);
}

/// Points whose segment to the light passes through an occluder get exactly no direct light: the pixel
/// equals the ambient term to the bit. Points well outside the shadow get more.
#[test]
fn occluder_umbra_has_exactly_zero_direct_light() {
    let mut world = World::new();
    let albedo = 0.6f32;
    let ambient = 0.1f32;
    let plane = world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(20.0), 8, 8))), Material::phong(Vec3::splat(albedo), Vec3::splat(0.3), 20.0)));
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(cuboid(Vec3::new(-0.5, 1.0, -0.5), Vec3::new(0.5, 1.2, 0.5), 1))), Material::default()));
    point_light(&mut world, Vec3::new(0.0, 3.0, 0.0), 10.0);
    world.spawn((AmbientLight(Vec3::splat(ambient)),));
    camera(&mut world, Vec3::new(0.0, 6.0, 5.0), Vec3::ZERO);
    let settings = RenderSettings { width: 96, height: 96, ..Default::default() };
    let frame = render(&mut world, &settings);
    let (mut umbra, mut lit) = (0, 0);
    let ambient_only = ambient * albedo;
    for y in 0..settings.height {
        for x in 0..settings.width {
            let hit = frame.first_hits[(y * settings.width + x) as usize];
            let Some(p) = plane_hit(&frame, x, y) else { continue };
            // Only pixels that see the plane (not the box).
            if !hit.is_hit() || frame.instance_entities[hit.instance as usize] != plane {
                continue;
            }
            // The box's shadow on y = 0 from a light at height 3: its bottom face projects to |x|,|z| < 0.75.
            let v = frame.film.get(x, y);
            if p.x.abs() < 0.73 && p.z.abs() < 0.73 {
                assert_eq!(v, Vec3::splat(ambient_only), "umbra pixel ({x}, {y}) at {p:?}");
                umbra += 1;
            } else if p.x.abs() > 0.9 || p.z.abs() > 0.9 {
                assert!(v.x > ambient_only, "lit pixel ({x}, {y}) at {p:?} got no light");
                lit += 1;
            }
        }
    }
    println!("{umbra} umbra pixels, {lit} lit pixels");
    assert!(umbra > 20 && lit > 1000);
}

/// A light below a surface lit from above adds nothing: the image equals the one without that light.
#[test]
fn a_light_behind_a_surface_adds_nothing() {
    let build = |with_light: bool| {
        let mut world = World::new();
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(10.0), 2, 2))), Material::phong(Vec3::splat(0.8), Vec3::splat(0.5), 10.0)));
        point_light(&mut world, Vec3::new(0.0, 4.0, 0.0), 5.0);
        if with_light {
            point_light(&mut world, Vec3::new(0.5, -1.0, 0.2), 50.0);
        }
        world.spawn((AmbientLight(Vec3::splat(0.05)),));
        camera(&mut world, Vec3::new(0.0, 3.0, 4.0), Vec3::ZERO);
        world
    };
    let settings = RenderSettings { width: 48, height: 36, ..Default::default() };
    let with = render(&mut build(true), &settings);
    let without = render(&mut build(false), &settings);
    assert!(with.film.pixels.iter().any(|p| p.x > 0.0));
    assert_eq!(with.film, without.film);
    assert!(with.stats.skipped.facing_away > 0);
}

#[test]
fn instance_entities_match_query_order() {
    // Instance indices in hits map back to entities through the scene's instance list.
    let mut world = World::new();
    let a = world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::ONE, 1, 1))), Material::default()));
    let b = world.spawn((Transform::IDENTITY, Mesh(Arc::new(icosphere(0))), Material::default()));
    raylit_systems::scene::propagate_transforms::propagate_transforms(&mut world);
    let mut cache = BvhCache::default();
    raylit_systems::accel::build_bvh::build_bvh(&world, DVec3::ZERO, &mut cache);
    let entities: Vec<_> = cache.scene.instances.iter().map(|i| i.entity).collect();
    assert_eq!(entities, vec![a, b]);
}
