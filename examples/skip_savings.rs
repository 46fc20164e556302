//! What each skip rule of scene analysis saves, on a scene where it pays: each scene rendered with
//! the rule on and with it off, interleaved (on, off, on, off, …) until both medians' spreads are
//! within 2 % or a minute is spent, and the two images compared bit for bit (every rule is exact).
//!
//! ```text
//! cargo run --release --example skip_savings [-- WIDTH HEIGHT]      # default 1920 1080
//! ```
//!
//! Prints a Markdown table (the one in docs/accuracy.md). Scenes are built here:
//! - a 40 m × 40 m interior (64 floor tiles, 49 pillars) lit by 48 point lights of 6 m range:
//!   per-instance light lists (`instance_lights`);
//! - spheres on a ground with one light and 40 ranged lights too far away to reach it:
//!   `unreachable_lights`;
//! - the same spheres, diffuse only (no specular), three lights: `specular`;
//! - the same spheres, unlit (emission only), three lights: `direct_light`;
//! - the same spheres with two UV sets and vertex colours that no material reads: `attributes`;
//! - the spheres merged into one mesh over 8 frames in which nothing moves, the BVH cache kept
//!   against rebuilt per frame.
//!
//! The frame's light list (`unreachable_lights`) and the per-instance lists both drop lights out of
//! reach; the first is timed with the second off on both sides, or it would save nothing.

use std::sync::Arc;
use std::time::Instant;

use raylit::profile::accuracy::median_and_spread;
use raylit_systems::glam::{Vec2, Vec3, Vec4};
use raylit_systems::hecs::World;
use raylit_systems::testing::scenes::{spawn_camera, spheres_on_ground};
use raylit_systems::testing::shapes::{cuboid, grid_plane};
use raylit_systems::*;

fn interior() -> World {
    let mut world = World::new();
    let tile = Arc::new(grid_plane(Vec2::splat(5.0), 4, 4));
    let pillar = Arc::new(cuboid(Vec3::new(-0.25, 0.0, -0.25), Vec3::new(0.25, 3.0, 0.25), 2));
    let grey = Material::phong(Vec3::splat(0.7), Vec3::splat(0.05), 24.0);
    for i in 0..8 {
        for j in 0..8 {
            let at = Vec3::new(-17.5 + 5.0 * i as f32, 0.0, -17.5 + 5.0 * j as f32);
            world.spawn((Transform::from_translation(at), Mesh(tile.clone()), grey.clone()));
        }
    }
    for i in 0..7 {
        for j in 0..7 {
            let at = Vec3::new(-15.0 + 5.0 * i as f32, 0.0, -15.0 + 5.0 * j as f32);
            world.spawn((Transform::from_translation(at), Mesh(pillar.clone()), grey.clone()));
        }
    }
    for i in 0..8 {
        for j in 0..6 {
            let at = Vec3::new(-17.5 + 5.0 * i as f32, 2.6, -15.0 + 6.0 * j as f32);
            let color = Vec3::new(1.0, 0.85 + 0.02 * j as f32, 0.7 + 0.03 * i as f32);
            world.spawn((Transform::from_translation(at), PointLight { color, intensity: 6.0, range: Some(6.0) }));
        }
    }
    spawn_camera(&mut world, Vec3::new(-19.0, 1.7, -19.0), Vec3::new(8.0, 0.8, 6.0), 60.0);
    world
}

fn spheres() -> World {
    spheres_on_ground(9, 3, true)
}

fn with_far_lights() -> World {
    let mut world = spheres();
    for k in 0..40 {
        let a = k as f32 * 0.157;
        world.spawn((Transform::from_translation(Vec3::new(60.0 * a.cos(), 3.0, 60.0 * a.sin())), PointLight { color: Vec3::ONE, intensity: 50.0, range: Some(5.0) }));
    }
    world
}

fn lit_spheres(material: Material) -> World {
    let mut world = spheres();
    for m in world.query_mut::<&mut Material>() {
        *m = material.clone();
    }
    for (k, p) in [Vec3::new(6.0, 8.0, 4.0), Vec3::new(-7.0, 6.0, -3.0), Vec3::new(0.0, 9.0, -8.0)].into_iter().enumerate() {
        world.spawn((Transform::from_translation(p), PointLight { color: Vec3::ONE, intensity: 60.0 + 10.0 * k as f32, range: None }));
    }
    world
}

fn unread_attributes() -> World {
    let mut world = lit_spheres(Material::phong(Vec3::splat(0.7), Vec3::splat(0.1), 32.0));
    for mesh in world.query_mut::<&mut Mesh>() {
        let mut m = (*mesh.0).clone();
        m.uv0 = m.positions.iter().map(|p| Vec2::new(p.x, p.z)).collect();
        m.uv1 = m.positions.iter().map(|p| Vec2::new(p.y, p.x)).collect();
        m.colors = m.positions.iter().map(|p| Vec4::new(p.x.abs().fract(), 0.5, p.z.abs().fract(), 1.0)).collect();
        mesh.0 = Arc::new(m);
    }
    world
}

fn unlit() -> Material {
    let mut m = Material::phong(Vec3::new(0.9, 0.6, 0.3), Vec3::ZERO, 1.0);
    m.unlit = true;
    m
}

/// Times `run(on)` interleaved with `run(off)`; returns (median on, spread on, median off, spread off).
fn interleaved(mut run: impl FnMut(bool)) -> (f64, f64, f64, f64) {
    let (mut on, mut off) = (Vec::new(), Vec::new());
    let start = Instant::now();
    loop {
        for (flag, samples) in [(true, &mut on), (false, &mut off)] {
            let t = Instant::now();
            run(flag);
            samples.push(t.elapsed().as_secs_f64());
        }
        let (a, b) = (median_and_spread(&on), median_and_spread(&off));
        if on.len() >= 5 && ((a.1 <= 0.02 && b.1 <= 0.02) || start.elapsed().as_secs() >= 60 || on.len() >= 40) {
            return (a.0, a.1, b.0, b.1);
        }
    }
}

fn main() {
    let args: Vec<u32> = std::env::args().skip(1).filter_map(|a| a.parse().ok()).collect();
    let (width, height) = (args.first().copied().unwrap_or(1920), args.get(1).copied().unwrap_or(1080));
    let base = RenderSettings { width, height, ..Default::default() };
    // (scene, rule, world, what else is off on both sides): the frame's light list and the per-instance
    // lists both drop lights out of reach, so the first is timed with the second off.
    let cases: Vec<(&str, &str, World, Option<&str>)> = vec![
        ("interior, 48 point lights of 6 m range", "instance_lights", interior(), None),
        ("spheres, 1 light + 40 out of reach", "unreachable_lights", with_far_lights(), Some("instance_lights")),
        ("spheres, diffuse only, 3 lights", "specular", lit_spheres(Material::phong(Vec3::splat(0.7), Vec3::ZERO, 1.0)), None),
        ("spheres, unlit, 3 lights", "direct_light", lit_spheres(unlit()), None),
        ("spheres, UV sets and colours unread, 3 lights", "attributes", unread_attributes(), None),
    ];
    println!("{width}×{height}, 1 spp, packet path, {} threads; ms per frame, medians (± spread)\n", rayon::current_num_threads());
    println!("| scene | rule | triangles | lights | rule on | rule off | saved | pixels changed |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    for (name, rule, mut world, also_off) in cases {
        let on_skips = also_off.map_or(FeatureSkips::ALL, FeatureSkips::all_but);
        let mut off_skips = FeatureSkips::all_but(rule);
        if let Some(other) = also_off {
            off_skips = FeatureSkips { instance_lights: off_skips.instance_lights && other != "instance_lights", ..off_skips };
        }
        let on_settings = RenderSettings { skips: on_skips, ..base.clone() };
        let off_settings = RenderSettings { skips: off_skips, ..base.clone() };
        let rule = match also_off {
            Some(other) => format!("`{rule}` (`{other}` off)"),
            None => format!("`{rule}`"),
        };
        let a = render_frame(&mut world, &mut BvhCache::default(), &on_settings).expect("render");
        let b = render_frame(&mut world, &mut BvhCache::default(), &off_settings).expect("render");
        let changed = a.film.pixels.iter().zip(&b.film.pixels).filter(|(x, y)| x != y).count();
        let triangles: usize = world.query_mut::<(&Mesh, &Transform)>().into_iter().map(|(m, _)| m.0.triangle_count()).sum();
        let lights = world.query_mut::<&PointLight>().into_iter().count();
        // The BVH is built once and kept, so the times are of the tiles (where the rules act).
        let mut cache = BvhCache::default();
        render_frame(&mut world, &mut cache, &on_settings).expect("render");
        let (ton, son, toff, soff) = interleaved(|on| {
            render_frame(&mut world, &mut cache, if on { &on_settings } else { &off_settings }).expect("render");
        });
        println!(
            "| {name} | {rule} | {triangles} | {lights} | {:.1} (±{:.1} %) | {:.1} (±{:.1} %) | {:.1} % | {changed} |",
            ton * 1e3,
            son * 100.0,
            toff * 1e3,
            soff * 100.0,
            100.0 * (1.0 - ton / toff)
        );
    }
    // Nothing moves over 8 frames: the cache keeps every tree (rule on) or each frame rebuilds them
    // (the spheres merged into one mesh, so that there is a tree worth keeping).
    let mut world = spheres_on_ground(9, 3, false);
    for (k, p) in [Vec3::new(6.0, 8.0, 4.0), Vec3::new(-7.0, 6.0, -3.0)].into_iter().enumerate() {
        world.spawn((Transform::from_translation(p), PointLight { color: Vec3::ONE, intensity: 60.0 + 10.0 * k as f32, range: None }));
    }
    let triangles: usize = world.query_mut::<&Mesh>().into_iter().map(|m| m.0.triangle_count()).sum();
    let mut kept = BvhCache::default();
    let first = render_frame(&mut world, &mut kept, &base).expect("render");
    let again = render_frame(&mut world, &mut BvhCache::default(), &base).expect("render");
    let changed = first.film.pixels.iter().zip(&again.film.pixels).filter(|(x, y)| x != y).count();
    let (ton, son, toff, soff) = interleaved(|on| {
        for _ in 0..8 {
            if on {
                render_frame(&mut world, &mut kept, &base).expect("render");
            } else {
                render_frame(&mut world, &mut BvhCache::default(), &base).expect("render");
            }
        }
    });
    println!(
        "| spheres, 8 frames, nothing moves (per frame) | BVH kept | {triangles} | 3 | {:.1} (±{:.1} %) | {:.1} (±{:.1} %) | {:.1} % | {changed} |",
        ton * 1e3 / 8.0,
        son * 100.0,
        toff * 1e3 / 8.0,
        soff * 100.0,
        100.0 * (1.0 - ton / toff)
    );
}
