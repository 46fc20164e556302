//! The lighting baker against closed forms, against the renderer, and its contract (dilation,
//! cancellation, no partial output, determinism, UV validation).

#[path = "../common/mod.rs"]
mod common;
mod atlas;
mod bounce;
mod cornell;
mod environment;
mod layers;
mod probes;
mod seams;

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::Arc;

use common::lightmapped::*;
use raylit::bake::*;
use raylit_systems::glam::{DVec3, Quat, Vec2, Vec3};
use raylit_systems::*;
use raylit_systems::accel::build_bvh;
use raylit_systems::accel::streams::ShadowRays;
use raylit_systems::render::trace_shadow_rays;
use raylit_systems::scene::{gather_lights, propagate_transforms};
use raylit_systems::shade::{shade_hits, surface};
use raylit_systems::stats::{SkipCounters, TraversalCounts64};

/// The texels' bit patterns, for comparisons that must be exact.
fn bits(m: &Lightmap) -> Vec<u32> {
    m.texels.iter().flat_map(|t| t.to_array().map(f32::to_bits)).collect()
}

fn go(_: BakeProgress) -> ControlFlow<()> {
    ControlFlow::Continue(())
}

fn settings(n: u32) -> BakeSettings {
    BakeSettings { resolution: Resolution::Fixed(n), dilation: 0, ..Default::default() }
}

fn lightmap(out: &BakeOutput, entity: hecs::Entity) -> &Lightmap {
    let e = out.entities.iter().find(|e| e.entity == entity).expect("entity baked");
    match &e.result {
        Baked::Lightmap(m) => m,
        _ => panic!("expected a lightmap of its own"),
    }
}

/// A fresh folder under the system's temporary folder, removed again when the guard is dropped (also
/// when a test fails).
fn scratch_dir(name: &str) -> Scratch {
    let d = std::env::temp_dir().join(format!("raylit-bake-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    Scratch(d)
}

struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        &self.0
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Texel (x, y) of an N×N map over `floor(1.0)` has its centre at world (2u − 1, 0, 2v − 1).
fn texel_centre(x: u32, y: u32, n: u32) -> Vec3 {
    let (u, v) = ((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32);
    Vec3::new(2.0 * u - 1.0, 0.0, 2.0 * v - 1.0)
}

#[test]
fn texels_under_a_point_light_have_the_analytic_irradiance() {
    let light = Vec3::new(0.3, 1.5, -0.2);
    let intensity = 7.0;
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, common::lightmapped::floor(1.0), grey(0.5));
    spawn_point_light(&mut world, light, intensity);
    for falloff in [Falloff::InverseSquare, Falloff::None] {
        let s = BakeSettings { falloff, ..settings(8) };
        let out = bake(&world, &s, &mut go).unwrap();
        let map = lightmap(&out, floor);
        for y in 0..8 {
            for x in 0..8 {
                assert_eq!(map.state(x, y), TEXEL_SAMPLED);
                let p = texel_centre(x, y, 8);
                let d = (light - p).length();
                let cos = light.y / d;
                // E = I·cosθ/d² (inverse square) or I·cosθ (no falloff), the light's colour being 1.
                let expected = match falloff {
                    Falloff::InverseSquare => intensity * cos / (d * d),
                    Falloff::None => intensity * cos,
                };
                // Tolerance: the baked value goes through about twenty f32 roundings (UV → barycentrics
                // → position → direction, length, cosine, falloff), each at most 2⁻²⁴ ≈ 6e-8 relative,
                // so its relative error is below ~1.2e-6; 4e-6 leaves a margin and would still catch a
                // wrong texel centre (a quarter-texel shift changes E by > 1e-2 here).
                let got = map.get(x, y);
                for c in got.to_array() {
                    assert!(((c - expected) / expected).abs() < 4e-6, "{falloff:?} texel ({x},{y}): {c} vs {expected}");
                }
            }
        }
        assert_eq!(out.entities[0].stats.shadow_rays, 64);
    }
}

#[test]
fn vertex_bake_has_the_analytic_irradiance_at_the_vertices() {
    let light = Vec3::new(0.3, 1.5, -0.2);
    let mut world = hecs::World::new();
    let mesh = common::lightmapped::floor(1.0);
    let positions = mesh.positions.clone();
    let floor = spawn_mesh(&mut world, mesh, grey(0.5));
    spawn_point_light(&mut world, light, 7.0);
    let out = bake(&world, &BakeSettings { mode: BakeMode::Vertex, ..settings(8) }, &mut go).unwrap();
    let Baked::Vertex(colors) = &out.entities[0].result else { panic!() };
    assert_eq!(out.entities[0].entity, floor);
    for (p, c) in positions.iter().zip(colors) {
        let d = (light - *p).length();
        let expected = 7.0 * (light.y / d) / (d * d);
        assert!(((c.x - expected) / expected).abs() < 4e-6, "{c} vs {expected}");
    }
}

/// A floor under two lights (one partly hidden by a box), ambient light, a coloured material with
/// distinct ambient reflectance and emission, and an orthographic camera looking straight down whose
/// pixel centres are the texel centres of an 8×8 map.
fn lit_floor_scene() -> (hecs::World, hecs::Entity) {
    let mut world = hecs::World::new();
    let material = Material {
        diffuse: Vec3::new(0.7, 0.5, 0.3),
        ambient: Vec3::new(0.2, 0.3, 0.4),
        emissive: Vec3::new(0.01, 0.02, 0.03),
        specular: Vec3::ZERO,
        ..Material::default()
    };
    let floor = spawn_mesh(&mut world, common::lightmapped::floor(1.0), material);
    spawn_mesh(&mut world, cuboid("box", Vec3::new(-0.2, 0.3, -0.2), Vec3::new(0.2, 0.5, 0.2), 0.01), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.1, 1.5, 0.05), 3.0);
    spawn_point_light(&mut world, Vec3::new(-1.5, 1.0, 0.5), 2.0);
    world.spawn((AmbientLight(Vec3::new(0.1, 0.1, 0.2)),));
    let down = Quat::from_rotation_x(-std::f32::consts::FRAC_PI_2);
    world.spawn((
        Transform { translation: Vec3::new(0.0, 5.0, 0.0), rotation: down, scale: Vec3::ONE },
        Camera { projection: Projection::Orthographic { xmag: 1.0, ymag: 1.0 }, znear: 0.0, zfar: None },
    ));
    (world, floor)
}

#[test]
fn baked_radiance_equals_the_renderers_diffuse_ambient_and_emitted_shading() {
    let (mut world, floor) = lit_floor_scene();
    let s = BakeSettings { kind: BakeKind::Radiance, leak_rays: 0, ambient: true, ..settings(8) };
    let out = bake(&world, &s, &mut go).unwrap();
    let map = lightmap(&out, floor).clone();

    // 1. Through the systems' own functions at the texel-centre surface point, in the bake's render
    //    space (centred on the mesh bounds): the same operations on the same numbers. Only the order in
    //    which the lights' terms are summed may differ (propagate_transforms moves entities between
    //    archetypes in hash-map order, so gather_lights's order varies from run to run), hence 1e-6
    //    relative (a couple of ulps) rather than bit equality.
    propagate_transforms::propagate_transforms(&mut world);
    let (lo, hi) = raylit_systems::render::prepare_frame::world_bounds(&world).unwrap();
    let origin = (lo + hi) * 0.5;
    let lights = gather_lights::gather_lights(&world, origin);
    let mut cache = BvhCache::default();
    build_bvh::build_bvh(&world, origin, &mut cache);
    let scene = &cache.scene;
    let (index, inst) = scene.instances.iter().enumerate().find(|(_, i)| i.entity == floor).unwrap();
    let material = &scene.materials[inst.material as usize];
    let mut in_shadow = 0;
    for y in 0..8u32 {
        for x in 0..8u32 {
            // Barycentrics of the texel centre in the floor's triangles (0, 2, 1) and (0, 3, 2), as
            // the rasteriser computes them (f64 edge functions of uv·N).
            let q = raylit_systems::glam::DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let uv: Vec<_> = inst.mesh.uv1.iter().map(|t| t.as_dvec2() * 8.0).collect();
            let mut found = None;
            for t in 0..2u32 {
                let [i0, i1, i2] = inst.mesh.triangle(t as usize).map(|i| i as usize);
                let (p0, p1, p2) = (uv[i0], uv[i1], uv[i2]);
                let inv = 1.0 / (p1 - p0).perp_dot(p2 - p0);
                let w = [(p2 - p1).perp_dot(q - p1) * inv, (p0 - p2).perp_dot(q - p2) * inv, (p1 - p0).perp_dot(q - p0) * inv];
                if w.iter().all(|&b| b >= 0.0) {
                    found = Some((t, w[1] as f32, w[2] as f32));
                    break;
                }
            }
            let (t, u, v) = found.unwrap();
            let sp = surface::surface_point(inst, t, u, v, Vec3::Y);
            let r = raylit_systems::shade::material::reflectances(material, &sp);
            let mut radiance = vec![lights.ambient * r.ambient + r.emitted];
            let mut shadow = ShadowRays::default();
            let mut skipped = SkipCounters::default();
            let to_eye = Vec3::Y;
            let opts = shade_hits::ShadeOptions::new(Falloff::InverseSquare, Vec3::ZERO);
            shade_hits::light_point(&lights, None, &opts, &sp, &r, material.has_specular().then_some(to_eye), 1.0, 0, &mut shadow, &mut skipped);
            let mut counts = TraversalCounts64::default();
            in_shadow += trace_shadow_rays::trace_shadow_rays(scene, &mut shadow, ShadowOrder::Pixel, TracePath::Single, &mut radiance, None, &mut counts, &mut Default::default());
            let (a, b) = (map.get(x, y), radiance[0]);
            assert!(((a - b).abs() / b).max_element() < 1e-6, "texel ({x},{y}) of instance {index}: {a} vs {b}");
        }
    }
    assert!(in_shadow > 0, "the box must shadow some texels");

    // 2. Through the whole renderer (camera rays, its own hit points, camera-centred render space):
    //    the hit points differ from the texel centres only by rounding (~1e-7 m), so the pixels agree
    //    to a relative 1e-5.
    let rs = RenderSettings { width: 8, height: 8, ..Default::default() };
    let frame = render_frame(&mut world, &mut BvhCache::default(), &rs).unwrap();
    for y in 0..8 {
        for x in 0..8 {
            let c = texel_centre(x, y, 8);
            if c.x.abs() < 0.2 && c.z.abs() < 0.2 {
                continue; // the camera sees the box there
            }
            let (a, b) = (map.get(x, y), frame.film.get(x, y));
            assert!(((a - b).abs() / b).max_element() < 1e-5, "texel ({x},{y}): baked {a} rendered {b}");
        }
    }
}

#[test]
fn umbra_texels_are_exactly_ambient_when_asked_and_zero_by_default() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, common::lightmapped::floor(1.0), grey(0.5));
    // A 0.5 m square slab at height 1–1.05 under a light at height 2: its shadow on the floor is the
    // square of half-width 0.25·2/0.95 ≈ 0.526 (all umbra: a point light has no penumbra).
    spawn_mesh(&mut world, cuboid("occluder", Vec3::new(-0.25, 1.0, -0.25), Vec3::new(0.25, 1.05, 0.25), 0.01), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.0, 2.0, 0.0), 5.0);
    world.spawn((AmbientLight(Vec3::splat(0.25)),));
    let out = bake(&world, &BakeSettings { supersample: 2, ambient: true, ..settings(32) }, &mut go).unwrap();
    let map = lightmap(&out, floor);
    // By default the ambient is left out (an engine adds its own): the umbra is black.
    let without = bake(&world, &BakeSettings { supersample: 2, ..settings(32) }, &mut go).unwrap();
    let without = lightmap(&without, floor);
    let (mut umbra, mut lit) = (0, 0);
    for y in 0..32 {
        for x in 0..32 {
            // The texel's footprint is [2x/32 − 1, 2(x+1)/32 − 1]; umbra texels lie inside |x|, |z| ≤ 0.45.
            let (x0, x1) = (2.0 * x as f32 / 32.0 - 1.0, 2.0 * (x + 1) as f32 / 32.0 - 1.0);
            let (z0, z1) = (2.0 * y as f32 / 32.0 - 1.0, 2.0 * (y + 1) as f32 / 32.0 - 1.0);
            let inside = |a: f32, b: f32| a >= -0.45 && b <= 0.45;
            if inside(x0, x1) && inside(z0, z1) {
                assert_eq!(map.get(x, y), Vec3::splat(0.25), "umbra texel ({x},{y})");
                assert_eq!(without.get(x, y), Vec3::ZERO, "umbra texel ({x},{y}) without ambient");
                umbra += 1;
            } else if x0.abs().min(x1.abs()) > 0.7 || z0.abs().min(z1.abs()) > 0.7 {
                assert!(map.get(x, y).x > 0.3, "lit texel ({x},{y})");
                let d = map.get(x, y) - without.get(x, y) - Vec3::splat(0.25);
                assert!(d.abs().max_element() < 1e-6, "lit texel ({x},{y}): the ambient is the only difference");
                lit += 1;
            }
        }
    }
    assert!(umbra >= 100 && lit > 100, "{umbra} umbra, {lit} lit");
}

#[test]
fn a_wall_standing_on_the_floor_leaks_no_light_or_shadow_at_the_junction() {
    const N: u32 = 64;
    let build = |with_wall: bool| {
        let mut world = hecs::World::new();
        let floor = spawn_mesh(&mut world, common::lightmapped::floor(1.0), grey(0.5));
        if with_wall {
            // A closed 0.1 m thick wall across the whole floor, taller than the light.
            spawn_mesh(&mut world, cuboid("wall", Vec3::new(-0.05, 0.0, -1.2), Vec3::new(0.05, 1.0, 1.2), 0.01), grey(0.5));
        }
        spawn_point_light(&mut world, Vec3::new(-0.6, 0.5, 0.0), 2.0);
        world.spawn((AmbientLight(Vec3::splat(0.125)),));
        let s = BakeSettings { supersample: 2, entities: Some(vec![floor]), ambient: true, ..settings(N) };
        let out = bake(&world, &s, &mut go).unwrap();
        lightmap(&out, floor).clone()
    };
    let open = build(false);
    let walled = build(true);
    let texel = 2.0 / N as f32;
    let mut checked_left = 0;
    for y in 0..N {
        for x in 0..N {
            let (x0, x1) = (x as f32 * texel - 1.0, (x + 1) as f32 * texel - 1.0);
            let v = walled.get(x, y);
            if x0 >= 0.0 {
                // Right half of the wall and beyond, including the texel straddling its right face:
                // in shadow, exactly ambient.
                assert_eq!(v, Vec3::splat(0.125), "right texel ({x},{y}) x0={x0}");
            } else if x1 <= -0.05 {
                // Entirely left of the wall: what the floor receives without the wall (render space is
                // centred differently, hence a rounding tolerance).
                let o = open.get(x, y);
                assert!(((v - o).abs() / o).max_element() < 1e-5, "left texel ({x},{y}): {v} vs {o}");
            } else if x0 < -0.05 {
                // Straddling the left face: its samples under the wall were discarded, so the texel is
                // as bright as its lit half (without the test it would be about half as bright).
                assert_eq!(walled.state(x, y), TEXEL_SAMPLED);
                assert!(v.x >= 0.95 * open.get(x, y).x, "junction texel ({x},{y}): {v} vs open {}", open.get(x, y));
                checked_left += 1;
            }
        }
    }
    assert_eq!(checked_left, N);
}

#[test]
fn dilation_fills_exactly_the_requested_rings_and_keeps_valid_texels() {
    let mut world = hecs::World::new();
    // UVs in [0.3, 0.7]²: a chart in the middle of a 16×16 map.
    let floor = spawn_mesh(&mut world, floor_mapped(1.0, 0.0, 0.3, 0.7), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.2, 1.0, 0.1), 3.0);
    let base = bake(&world, &settings(16), &mut go).unwrap();
    let base = lightmap(&base, floor).clone();
    for rings in [1u32, 3] {
        let out = bake(&world, &BakeSettings { dilation: rings, ..settings(16) }, &mut go).unwrap();
        let map = lightmap(&out, floor);
        let valid: Vec<(i32, i32)> = (0..16 * 16)
            .filter(|&i| base.mask[i] != TEXEL_EMPTY)
            .map(|i| ((i % 16) as i32, (i / 16) as i32))
            .collect();
        let mut dilated = 0;
        for y in 0..16i32 {
            for x in 0..16i32 {
                let i = (y * 16 + x) as usize;
                if base.mask[i] != TEXEL_EMPTY {
                    assert_eq!((map.mask[i], map.texels[i]), (base.mask[i], base.texels[i]), "valid texel changed");
                    continue;
                }
                let d = valid.iter().map(|&(vx, vy)| (vx - x).abs().max((vy - y).abs())).min().unwrap();
                let expect = if d as u32 <= rings { TEXEL_DILATED } else { TEXEL_EMPTY };
                assert_eq!(map.mask[i], expect, "texel ({x},{y}) at distance {d}");
                dilated += (expect == TEXEL_DILATED) as u64;
            }
        }
        assert_eq!(out.entities[0].stats.dilated_texels, dilated);
    }
}

#[test]
fn cancelling_stops_at_once_and_writes_nothing() {
    let (world, _) = benchmark_scene();
    let s = BakeSettings { tile_size: 8, ..settings(128) };
    let mut calls = 0;
    let mut at_cancel = 0;
    let mut cancel = |p: BakeProgress| {
        calls += 1;
        if calls == 3 {
            at_cancel = p.samples_done;
            return ControlFlow::Break(());
        }
        ControlFlow::Continue(())
    };
    let dir = scratch_dir("cancel");
    let err = bake_to_dir_with_progress(&world, &s, &dir, &WriteOptions::default(), &mut cancel).unwrap_err();
    let BakeError::Cancelled { samples_traced } = err else { panic!("{err}") };
    assert_eq!(calls, 3);
    // Nothing is lit after the callback that cancels: the bound is 0 samples past the cancel.
    assert_eq!(samples_traced, at_cancel);
    assert!(samples_traced > 0);
    assert!(!dir.exists() || std::fs::read_dir(&dir).unwrap().next().is_none());
}

#[test]
fn a_failed_write_leaves_no_file_behind() {
    let (world, _) = benchmark_scene();
    let dir = scratch_dir("failed-write");
    std::fs::create_dir_all(&dir).unwrap();
    // A folder where a preview must go: writing succeeds, the rename onto it fails.
    std::fs::create_dir(dir.join("floor.png")).unwrap();
    let err = bake_to_dir(&world, &settings(16), &dir, &WriteOptions::default()).unwrap_err();
    assert!(matches!(err, BakeError::Io { .. }), "{err}");
    let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("floor.png")]);
}

#[test]
fn bake_to_dir_writes_exrs_previews_and_a_manifest() {
    let (world, _) = benchmark_scene();
    let dir = scratch_dir("write");
    let summary = bake_to_dir(&world, &settings(32), &dir, &WriteOptions::default()).unwrap();
    assert_eq!(summary.manifest.entries.len(), 10);
    for e in &summary.manifest.entries {
        let img = image::open(dir.join(&e.file)).unwrap().into_rgba32f();
        assert_eq!((img.width(), img.height()), (32, 32));
        assert!(dir.join(e.preview.as_ref().unwrap()).exists());
    }
    let floor = summary.manifest.entries.iter().find(|e| e.name == "floor").unwrap();
    let exr = image::open(dir.join(&floor.file)).unwrap().into_rgba32f();
    let baked = lightmap(&summary.output, hecs::Entity::from_bits(floor.entity).unwrap());
    assert_eq!(exr.get_pixel(5, 7).0[..3], baked.get(5, 7).to_array());
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(&summary.manifest_path).unwrap()).unwrap();
    assert_eq!(json["entries"][0]["uv_set"], "TEXCOORD_1");
    assert_eq!(json["kind"], "irradiance");
    let names: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    assert_eq!(names.len(), 21);
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let (world, _) = benchmark_scene();
    let s = BakeSettings {
        supersample: 2,
        dilation: 2,
        ambient_occlusion: Some(AmbientOcclusion { samples: 4, max_distance: 2.0 }),
        ambient: true,
        kind: BakeKind::Radiance,
        ..settings(48)
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| bake(&world, &s, &mut go).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.entities.len(), two.entities.len());
    for (a, b) in one.entities.iter().zip(&two.entities) {
        let (Baked::Lightmap(a), Baked::Lightmap(b)) = (&a.result, &b.result) else { panic!() };
        assert_eq!(bits(a), bits(b));
        assert_eq!(a.mask, b.mask);
    }
    assert!(one.stats.ao_rays > 0);
    // The same through the setting instead of the caller's pool; a bad count is refused.
    let three = bake(&world, &BakeSettings { threads: Some(3), ..s.clone() }, &mut go).unwrap();
    for (a, b) in one.entities.iter().zip(&three.entities) {
        let (Baked::Lightmap(a), Baked::Lightmap(b)) = (&a.result, &b.result) else { panic!() };
        assert_eq!(bits(a), bits(b));
    }
    let zero = bake(&world, &BakeSettings { threads: Some(0), ..s.clone() }, &mut go);
    assert!(matches!(zero, Err(BakeError::InvalidSettings(_))), "{zero:?}");
}

#[test]
fn progress_counts_entities_and_estimates_the_time_left() {
    let (world, _) = benchmark_scene();
    let mut calls: Vec<BakeProgress> = Vec::new();
    let s = BakeSettings { threads: Some(2), ..settings(64) };
    let out = bake(&world, &s, &mut |p| {
        calls.push(p);
        ControlFlow::Continue(())
    })
    .unwrap();
    let (first, last) = (calls[0], *calls.last().unwrap());
    assert!(calls.len() > 2, "{} calls", calls.len());
    assert_eq!((first.samples_done, first.entities_done, first.eta_seconds), (0, 0, None));
    assert_eq!(last.entities, out.entities.len());
    assert_eq!((last.samples_done, last.entities_done, last.eta_seconds), (last.samples_total, last.entities, Some(0.0)));
    for w in calls.windows(2) {
        assert!(w[1].samples_done > w[0].samples_done && w[1].entities_done >= w[0].entities_done);
        assert!(w[1].elapsed_seconds >= w[0].elapsed_seconds);
    }
    // Part-way, some entities are done and some time is left.
    assert!(calls.iter().any(|p| p.entities_done > 0 && p.entities_done < p.entities && p.eta_seconds.is_some_and(|t| t > 0.0)));
}

#[test]
fn bad_lightmap_uvs_are_reported_by_name_and_fall_back_to_vertices_when_allowed() {
    let mut world = hecs::World::new();
    let mut missing = common::lightmapped::floor(1.0);
    missing.name = "no_uvs".into();
    missing.uv1.clear();
    let mut folded = common::lightmapped::floor(1.0);
    folded.name = "folded".into();
    folded.uv1[3] = Vec2::new(0.9, 0.1);
    let mut outside = common::lightmapped::floor(1.0);
    outside.name = "outside".into();
    outside.uv1[2] = Vec2::new(1.25, 1.0);
    for m in [missing, folded, outside] {
        spawn_mesh(&mut world, m, grey(0.5));
    }
    spawn_point_light(&mut world, Vec3::new(0.0, 2.0, 0.0), 3.0);
    let err = bake(&world, &settings(8), &mut go).unwrap_err();
    let BakeError::InvalidLightmapUvs(reports) = &err else { panic!("{err}") };
    let problems = |name: &str| reports.iter().find(|r| r.name == name).unwrap().problems.clone();
    assert_eq!(problems("no_uvs"), vec![UvProblem::Missing]);
    assert_eq!(problems("folded"), vec![UvProblem::Overlapping { pairs: 1, first: (0, 1) }]);
    assert_eq!(problems("outside"), vec![UvProblem::OutOfRange { vertices: 1 }]);
    assert!(err.to_string().contains("mesh 'folded': 1 overlapping lightmap UV triangle pairs"), "{err}");

    let out = bake(&world, &BakeSettings { mode: BakeMode::LightmapOrVertex, ..settings(8) }, &mut go).unwrap();
    assert_eq!(out.entities.len(), 3);
    assert!(out.entities.iter().all(|e| matches!(e.result, Baked::Vertex(_))));
    assert_eq!(out.warnings.iter().filter(|w| matches!(w, BakeWarning::FellBackToVertex(_))).count(), 3);
}

#[test]
fn baking_a_subset_reuses_the_bvh() {
    let (world, floor) = benchmark_scene();
    let mut cache = BvhCache::default();
    let all = bake_with_cache(&world, &settings(16), &mut cache, &mut go).unwrap();
    let counters = cache.counters;
    let one = bake_with_cache(&world, &BakeSettings { entities: Some(vec![floor]), ..settings(16) }, &mut cache, &mut go).unwrap();
    assert_eq!(cache.counters.blas_builds, counters.blas_builds);
    assert_eq!(cache.counters.tlas_builds, counters.tlas_builds);
    assert_eq!(one.entities.len(), 1);
    // The rest of the scene still casts its shadows: the same texels as in the full bake.
    assert_eq!(lightmap(&one, floor), lightmap(&all, floor));
}

#[test]
fn the_world_is_only_read_and_existing_world_transforms_are_used() {
    let mut world = hecs::World::new();
    let mesh = Arc::new(common::lightmapped::floor(1.0));
    // No Transform: the engine's own WorldTransform places the floor at y = -1.
    let floor = world.spawn((WorldTransform(raylit_systems::glam::DAffine3::from_translation(DVec3::new(0.0, -1.0, 0.0))), Mesh(mesh), grey(0.5)));
    spawn_point_light(&mut world, Vec3::new(0.0, 1.0, 0.0), 4.0);
    let out = bake(&world, &settings(2), &mut go).unwrap();
    let map = lightmap(&out, floor);
    // Texel (0, 0) centre: (-0.5, -1, -0.5); light 2 m above the plane: E = 4·2/d³.
    let d = Vec3::new(0.5, 2.0, 0.5).length();
    assert!((map.get(0, 0).x - 8.0 / (d * d * d)).abs() < 1e-5);
    assert!(world.get::<&WorldTransform>(floor).is_ok());
    assert_eq!(world.query::<&WorldTransform>().iter().count(), 1, "no transform was written");
}

#[test]
fn an_engine_bakes_a_scene_built_in_code_and_uploads_the_result() {
    let (world, _) = benchmark_scene();
    let s = BakeSettings { resolution: Resolution::TexelDensity { texels_per_metre: 8.0, max: 256 }, supersample: 2, ..Default::default() };
    let out = bake(&world, &s, &mut go).unwrap();
    for e in &out.entities {
        match &e.result {
            Baked::Lightmap(m) => {
                // An engine would upload `m.texels` as an RGB32F texture and sample it with TEXCOORD_1.
                let valid = m.mask.iter().filter(|&&s| Lightmap::is_valid(s)).count();
                println!("{:>6}: {}×{} RGB32F, {valid} valid texels, {} shadow rays", e.name, m.width, m.height, e.stats.shadow_rays);
            }
            Baked::Vertex(c) => println!("{:>6}: {} vertex colours", e.name, c.len()),
            Baked::Atlas(a) => println!("{:>6}: page {}", e.name, a.page),
        }
    }
    // The 10 m floor at 8 texels/m: 80 × 80.
    let floor = out.entities.iter().find(|e| e.name == "floor").unwrap();
    let Baked::Lightmap(m) = &floor.result else { panic!() };
    assert_eq!((m.width, m.height), (80, 80));
}

#[test]
fn vertex_colours_are_written_into_a_copy_of_the_gltf() {
    // The scene's folder inside a scratch folder, so that a file "outside the scene's folder" (below)
    // is still this test's own.
    let root = scratch_dir("gltf");
    let dir = root.join("scene");
    std::fs::create_dir_all(&dir).unwrap();
    // A one-triangle glTF whose buffer lives beside it; the baked copy goes into a sub-folder.
    let positions: [f32; 9] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0];
    let bytes: Vec<u8> = positions.iter().flat_map(|f| f.to_le_bytes()).collect();
    std::fs::write(dir.join("tri.bin"), &bytes).unwrap();
    let gltf = serde_json::json!({
        "asset": {"version": "2.0"},
        "scenes": [{"nodes": [0, 1]}],
        "nodes": [{"name": "A", "mesh": 0}, {"name": "B", "mesh": 0, "translation": [2.0, 0.0, 0.0]}],
        "meshes": [{"name": "tri", "primitives": [{"attributes": {"POSITION": 0}}]}],
        "buffers": [{"uri": "tri.bin", "byteLength": 36}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0.0, 0.0, -1.0], "max": [1.0, 0.0, 0.0]}]
    });
    let source = dir.join("tri.gltf");
    std::fs::write(&source, serde_json::to_vec(&gltf).unwrap()).unwrap();

    // The world as the importer builds it: node entities with Name, primitive children with the mesh.
    let mut world = hecs::World::new();
    let mesh = Arc::new(MeshData {
        name: "tri".into(),
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::NEG_Z],
        indices: vec![0, 1, 2],
        ..Default::default()
    });
    for (name, x) in [("A", 0.0), ("B", 2.0)] {
        let node = world.spawn((Transform::from_translation(Vec3::new(x, 0.0, 0.0)), Name(name.into())));
        world.spawn((Transform::IDENTITY, Parent(node), Mesh(mesh.clone()), grey(0.5)));
    }
    spawn_point_light(&mut world, Vec3::new(0.0, 1.0, 0.0), 1.0);
    let out = bake(&world, &BakeSettings { mode: BakeMode::Vertex, ..settings(8) }, &mut go).unwrap();
    let target = dir.join("out").join("tri.baked.gltf");
    std::fs::create_dir_all(target.parent().unwrap()).unwrap();
    let report = write_vertex_colors_gltf(&source, &out, &target, true).unwrap();
    assert_eq!(report.written.len(), 2, "{report:?}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&target).unwrap()).unwrap();
    // Each node now has its own mesh, each with its own _BAKED_LIGHT, also as COLOR_0 (asked for).
    let (ma, mb) = (doc["nodes"][0]["mesh"].as_u64().unwrap(), doc["nodes"][1]["mesh"].as_u64().unwrap());
    assert_ne!(ma, mb);
    let attributes = |m: u64| doc["meshes"][m as usize]["primitives"][0]["attributes"].clone();
    let (ca, cb) = (attributes(ma)[BAKED_LIGHT].as_u64().unwrap(), attributes(mb)[BAKED_LIGHT].as_u64().unwrap());
    assert_ne!(ca, cb);
    assert_eq!(attributes(ma)["COLOR_0"], ca);
    assert_eq!(doc["accessors"][ca as usize]["count"], 3);
    // Self-contained: the geometry is embedded; moved elsewhere, the copy loads with it.
    let embedded = doc["buffers"][0]["uri"].as_str().unwrap();
    assert!(embedded.starts_with("data:application/octet-stream;base64,"), "{embedded}");
    assert!(report.not_embedded.is_empty(), "{report:?}");
    let moved = scratch_dir("gltf-moved");
    std::fs::create_dir_all(&moved).unwrap();
    std::fs::rename(&target, moved.join("tri.baked.gltf")).unwrap();
    let scene = raylit::scene::load_scene(Some(&moved.join("tri.baked.gltf")), &Default::default()).unwrap();
    let positions: Vec<Vec3> = scene.world.query::<&Mesh>().iter().flat_map(|m| m.0.positions.clone()).collect();
    assert!(positions.contains(&Vec3::NEG_Z), "{positions:?}");

    // A buffer used by nothing that names a file outside the folder is not read: left pointing at
    // it (rebased), and reported.
    let mut with_outside = gltf.clone();
    with_outside["buffers"].as_array_mut().unwrap().push(serde_json::json!({"uri": "../outside.bin", "byteLength": 4}));
    std::fs::write(&source, serde_json::to_vec(&with_outside).unwrap()).unwrap();
    std::fs::write(dir.join("..").join("outside.bin"), b"oops").unwrap();
    let report = write_vertex_colors_gltf(&source, &out, &target, false).unwrap();
    assert_eq!(report.not_embedded.len(), 1, "{report:?}");
    assert!(report.not_embedded[0].1.contains("outside the scene's folder"), "{report:?}");
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&target).unwrap()).unwrap();
    assert_eq!(doc["buffers"][1]["uri"], "../../outside.bin");
    assert!(doc["meshes"][ma as usize]["primitives"][0]["attributes"].get("COLOR_0").is_none(), "COLOR_0 only when asked");
    assert!(doc["buffers"][2]["uri"].as_str().unwrap().starts_with("data:application/octet-stream;base64,"));
    let _ = std::fs::remove_file(dir.join("..").join("outside.bin"));
}
