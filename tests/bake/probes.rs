//! Light probes against closed forms: a constant sky (only `c_00`, and the irradiance an open plane
//! bakes), a point light (its delta projection exactly, and nothing behind an occluder), the furnace
//! room (uniform radiance: the geometric series in `c_00`, nothing in L1/L2), a probe inside a closed
//! box (validity 0); and the contract: thread-independent bytes, the files and the manifest entry.

use raylit::bake::*;
use raylit_systems::glam::Vec3;
use raylit_systems::*;

use super::bounce::{glowing, room};
use super::common::lightmapped::*;
use super::{go, lightmap, scratch_dir, settings};

fn at(points: &[Vec3], samples: u32) -> ProbeSettings {
    ProbeSettings { placement: ProbePlacement::Points(points.to_vec()), samples }
}

fn sky_of(sky: Vec3, bounces: u32) -> BakeSettings {
    BakeSettings { bounce: Some(BounceLight { bounces, samples: 1, sky }), ..Default::default() }
}

/// `∫ c/π · Y_00 dω = (c/π)·2√π`: the rendered sky value `c` is the radiance `c/π` (module doc of
/// `raylit::bake::probes`).
fn c00_of_uniform(c: f32) -> f32 {
    c / std::f32::consts::PI * 2.0 * std::f32::consts::PI.sqrt()
}

#[test]
fn a_probe_under_a_constant_sky_has_only_c00_and_receives_the_sky_at_every_normal() {
    let sky = Vec3::new(0.2, 0.5, 1.0);
    let world = hecs::World::new();
    let out = bake_probes(&world, &sky_of(sky, 1), &at(&[Vec3::new(0.3, -2.0, 5.0), Vec3::ZERO], 256)).unwrap();
    assert_eq!(out.probes.len(), 2);
    for p in &out.probes {
        let want = sky * c00_of_uniform(1.0);
        assert!((p.sh[0] - want).abs().max_element() <= 1e-5 * want.max_element(), "{}", p.sh[0]);
        // The Fibonacci set integrates the L1/L2 functions to zero but for its own small error.
        for (k, c) in p.sh.iter().enumerate().skip(1) {
            assert!(c.abs().max_element() <= 1e-3 * want.max_element(), "c[{k}] = {c}");
        }
        assert_eq!(p.validity, 1.0);
        for n in [Vec3::X, Vec3::NEG_Y, Vec3::new(0.6, 0.0, 0.8)] {
            let e = p.irradiance(n);
            assert!((e - sky).abs().max_element() <= 2e-3, "E({n}) = {e}");
        }
    }
}

#[test]
fn a_probe_above_an_open_plane_receives_what_the_plane_bakes() {
    // Sky above, a black floor below (no lights, one bounce): E(up) = c, E(down) = 0. The L2
    // projection is exact here: the hemisphere's Y_20 integral vanishes, and the lightmap of the same
    // floor under the same sky holds c. Conventions agree when both give c.
    let sky = Vec3::new(0.2, 0.5, 1.0);
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(50.0), grey(0.5));
    let s = BakeSettings { bounce: Some(BounceLight { bounces: 1, samples: 16, sky }), ..settings(4) };
    let baked = bake(&world, &BakeSettings { probes: Some(at(&[Vec3::new(0.0, 0.01, 0.0)], 4096)), ..s }, &mut go).unwrap();
    let map = lightmap(&baked, floor);
    assert!(map.texels.iter().all(|t| (*t - sky).abs().max_element() <= 1e-6));
    let probe = &baked.probes.as_ref().unwrap().probes[0];
    assert_eq!(probe.validity, 1.0);
    let up = probe.irradiance(Vec3::Y);
    assert!((up - sky).abs().max_element() <= 2e-3 * sky.max_element(), "E(up) = {up}, the lightmap {sky}");
    let down = probe.irradiance(Vec3::NEG_Y);
    assert!(down.abs().max_element() <= 2e-3 * sky.max_element(), "E(down) = {down}");
}

#[test]
fn a_point_light_projects_as_its_delta_and_an_occluder_removes_it() {
    let (light, intensity) = (Vec3::new(0.4, 3.0, -0.2), 7.0f32);
    let probe = Vec3::new(-0.1, 0.2, 0.3);
    let mut world = hecs::World::new();
    spawn_point_light(&mut world, light, intensity);
    let out = bake_probes(&world, &BakeSettings::default(), &at(&[probe], 64)).unwrap();
    let d = (light - probe).as_dvec3();
    let l = intensity as f64 / d.length_squared();
    let y = sh_basis(d.normalize().as_vec3());
    for (k, c) in out.probes[0].sh.iter().enumerate() {
        let want = l * y[k] as f64;
        assert!((c.x as f64 - want).abs() <= 1e-5 * l, "c[{k}] = {c}, want {want}");
        assert_eq!((c.x, c.x), (c.y, c.z));
    }
    assert_eq!(out.stats.shadow_rays, 1);

    // A slab between them: the light is blocked, and what the probe sees of the slab is its unlit
    // underside (the light lights its top), so every coefficient is zero.
    let mut world = hecs::World::new();
    spawn_point_light(&mut world, Vec3::new(0.0, 3.0, 0.0), intensity);
    spawn_mesh(&mut world, cuboid("slab", Vec3::new(-0.5, 1.0, -0.5), Vec3::new(0.5, 1.2, 0.5), 0.02), grey(0.8));
    let blocked = bake_probes(&world, &BakeSettings::default(), &at(&[Vec3::new(0.0, 0.2, 0.0)], 64)).unwrap();
    assert_eq!((blocked.stats.shadow_rays, blocked.stats.shadow_occluded), (1, 1));
    assert!(blocked.probes[0].sh.iter().all(|c| *c == Vec3::ZERO), "{:?}", blocked.probes[0].sh);
}

#[test]
fn a_probe_in_the_furnace_room_sees_the_geometric_series_in_c00_only() {
    // Every sample ray meets a wall of albedo ρ and emission k_e, and every path stays in the room, so
    // the radiance is uniform: E(n) = k_e·(1 + ρ + … + ρ^(B−1)) for every n (what the room's lightmap
    // holds, tests/bake/bounce.rs), c_00 = E·2/√π, and L1/L2 vanish but for the sampling error. Paths
    // may leak at the room's edges (see the lightmap furnace test): never above, at most a little below.
    let (rho, ke) = (0.6f32, 0.25f32);
    let mut world = hecs::World::new();
    spawn_mesh(&mut world, room(), glowing(rho, ke));
    for b in 1..=4 {
        let expected: f32 = (0..b).map(|i| ke * rho.powi(i as i32)).sum();
        let s = BakeSettings { bounce: Some(BounceLight { bounces: b, samples: 8, sky: Vec3::ZERO }), ..Default::default() };
        let out = bake_probes(&world, &s, &at(&[Vec3::ZERO, Vec3::new(0.3, -0.5, 0.2)], 1024)).unwrap();
        for p in &out.probes {
            let c00 = p.sh[0].x;
            let want = c00_of_uniform(expected);
            assert!(c00 <= want * (1.0 + 1e-5) && c00 >= want * 0.995, "{b} bounces: c00 {c00}, want {want}");
            for (k, c) in p.sh.iter().enumerate().skip(1) {
                assert!(c.abs().max_element() <= 5e-3 * want, "{b} bounces: c[{k}] = {c}");
            }
            assert_eq!(p.validity, 1.0);
            for n in [Vec3::Y, Vec3::NEG_X, Vec3::new(0.0, 0.6, -0.8)] {
                let e = p.irradiance(n).x;
                assert!((e - expected).abs() <= 6e-3 * expected, "{b} bounces: E({n}) = {e}, want {expected}");
            }
        }
    }
}

#[test]
fn a_probe_inside_a_closed_box_is_invalid_and_the_file_says_so() {
    let mut world = hecs::World::new();
    let single_sided = Material { double_sided: false, ..grey(0.8) };
    spawn_mesh(&mut world, cuboid("box", Vec3::splat(-1.0), Vec3::ONE, 0.02), single_sided);
    spawn_point_light(&mut world, Vec3::new(0.0, 3.0, 0.0), 5.0);
    let out = bake_probes(&world, &BakeSettings::default(), &at(&[Vec3::new(0.1, 0.2, -0.3), Vec3::new(0.0, 2.0, 0.0)], 128)).unwrap();
    let (inside, outside) = (&out.probes[0], &out.probes[1]);
    assert_eq!(inside.validity, 0.0);
    // It sees only black back faces, and the light is blocked: nothing at all.
    assert!(inside.sh.iter().all(|c| *c == Vec3::ZERO));
    // Above the box, half the directions see its lit top (front faces), none a back face.
    assert_eq!(outside.validity, 1.0);
    let dir = scratch_dir("probes-validity");
    let files = write_probes(&out, &dir).unwrap();
    assert_eq!(files.len(), 2);
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join(PROBES_JSON)).unwrap()).unwrap();
    assert_eq!(json["validity"], serde_json::json!([0.0, 1.0]));
    assert_eq!(json["count"], 2);
}

/// The test scene of the determinism and file tests: a floor, a block on it, a point light, a sky.
fn lit_scene() -> (hecs::World, BakeSettings) {
    let mut world = hecs::World::new();
    spawn_mesh(&mut world, floor(2.0), grey(0.7));
    spawn_mesh(&mut world, cuboid("box", Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5), 0.02), grey(0.8));
    spawn_point_light(&mut world, Vec3::new(1.0, 2.5, 0.3), 10.0);
    let s = BakeSettings { bounce: Some(BounceLight { bounces: 3, samples: 4, sky: Vec3::new(0.1, 0.2, 0.3) }), ..settings(8) };
    (world, s)
}

#[test]
fn probes_are_identical_for_any_thread_count_and_with_the_bake() {
    let (world, s) = lit_scene();
    let grid = ProbeSettings { placement: ProbePlacement::Grid { counts: [3, 2, 3], bounds: None }, samples: 300 };
    let one = bake_probes(&world, &BakeSettings { threads: Some(1), ..s.clone() }, &grid).unwrap();
    let two = bake_probes(&world, &BakeSettings { threads: Some(2), ..s.clone() }, &grid).unwrap();
    assert_eq!(one.probes.len(), 18);
    assert_eq!(probes_bin(&one), probes_bin(&two));
    assert_eq!(one.probes, two.probes);
    let with_bake = bake(&world, &BakeSettings { threads: Some(2), probes: Some(grid), ..s }, &mut go).unwrap();
    assert_eq!(with_bake.probes.as_ref().unwrap().probes, one.probes);
    // Grid cells over the scene's bounds ([-2, 2] × [0, 1] × [-2, 2]): centres, x fastest.
    assert!((one.probes[0].position - Vec3::new(-2.0 + 4.0 / 6.0, 0.25, -2.0 + 4.0 / 6.0)).length() < 1e-6);
    assert!((one.probes[1].position.x - 0.0).abs() < 1e-6 && (one.probes[3].position.y - 0.75).abs() < 1e-6);
    // Light (sky, lit floor and block) reaches every probe but the two inside the block.
    let outside = |p: &&Probe| p.position.x.abs() > 0.5 || p.position.z.abs() > 0.5;
    assert_eq!(one.probes.iter().filter(outside).count(), 16);
    assert!(one.probes.iter().filter(outside).all(|p| p.sh[0].min_element() > 0.0));
}

#[test]
fn a_bake_with_probes_writes_them_and_names_them_in_the_manifest() {
    let (world, s) = lit_scene();
    let grid = ProbeSettings { placement: ProbePlacement::Grid { counts: [2, 2, 2], bounds: None }, samples: 64 };
    let dir = scratch_dir("probes-manifest");
    let summary = bake_to_dir(&world, &BakeSettings { probes: Some(grid), ..s.clone() }, &dir, &WriteOptions::default()).unwrap();
    let bin = std::fs::read(dir.join(PROBES_BIN)).unwrap();
    assert_eq!(bin.len(), 8 * 27 * 4);
    let probes = summary.output.probes.as_ref().unwrap();
    let first: Vec<f32> = bin[..27 * 4].chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
    assert_eq!(first[3..6], probes.probes[0].sh[1].to_array());
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["probes"], serde_json::json!({ "file": "probes.json", "binary": "probes.bin", "count": 8 }));
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join(PROBES_JSON)).unwrap()).unwrap();
    assert_eq!(json["binary"], "probes.bin");
    assert_eq!(json["positions"].as_array().unwrap().len(), 8);
    assert_eq!(json["order"][1], serde_json::json!([1, -1]));
    assert!(summary.files.iter().any(|f| f.ends_with(PROBES_JSON)));

    // Without probes the manifest has no probes entry and no probe file is written.
    let plain = scratch_dir("probes-none");
    bake_to_dir(&world, &s, &plain, &WriteOptions::default()).unwrap();
    let manifest: serde_json::Value = serde_json::from_slice(&std::fs::read(plain.join("manifest.json")).unwrap()).unwrap();
    assert!(manifest.get("probes").is_none());
    assert!(!plain.join(PROBES_JSON).exists() && !plain.join(PROBES_BIN).exists());
}

#[test]
fn probe_settings_out_of_range_are_refused_before_any_work() {
    let world = hecs::World::new();
    let bad = ProbeSettings { samples: 0, ..Default::default() };
    assert!(matches!(bake_probes(&world, &BakeSettings::default(), &bad), Err(BakeError::InvalidSettings(_))));
    let s = BakeSettings { probes: Some(bad), ..Default::default() };
    assert!(matches!(check_settings(&s), Err(BakeError::InvalidSettings(_))));
    // A grid over the bounds of a scene without meshes has nowhere to go.
    let grid = ProbeSettings::default();
    assert!(matches!(bake_probes(&world, &BakeSettings::default(), &grid), Err(BakeError::InvalidSettings(_))));
}

/// An environment map bright over the half-sphere `x > 0` projects as `c_00 = (c/π)·2π·Y_00` and
/// `c_11 = (c/π)·∫_{x>0} 0.488603·x dω = (c/π)·0.488603·π`, the other degree-1 terms zero.
#[test]
fn a_probe_sees_the_environment_map_in_place_of_the_sky() {
    let c = 2.0f32;
    let (w, h) = (128u32, 64u32);
    let blank = Environment::new(w, h, vec![Vec3::ZERO; (w * h) as usize]).unwrap();
    let texels = (0..h).flat_map(|y| (0..w).map(move |x| (x, y))).map(|(x, y)| if blank.direction(x, y).x > 0.0 { Vec3::splat(c) } else { Vec3::ZERO }).collect();
    let env = std::sync::Arc::new(Environment::new(w, h, texels).unwrap());
    let s = BakeSettings { environment: Some(env), ..sky_of(Vec3::splat(100.0), 1) };
    let out = bake_probes(&hecs::World::new(), &s, &at(&[Vec3::ZERO], 4096)).unwrap();
    let sh = &out.probes[0].sh;
    let pi = std::f32::consts::PI;
    let want00 = c / pi * 2.0 * pi * 0.282_095;
    let want11 = c / pi * 0.488_603 * pi;
    assert!((sh[0].x - want00).abs() <= 0.01 * want00, "c00 = {}, want {want00}", sh[0].x);
    assert!((sh[3].x - want11).abs() <= 0.01 * want11, "c11 = {}, want {want11}", sh[3].x);
    assert!(sh[1].x.abs() <= 0.01 * want11 && sh[2].x.abs() <= 0.01 * want11, "{} {}", sh[1], sh[2]);
    assert!(out.environment.is_some());
}

/// With probes, the progress counts their sample rays after the lightmaps' samples, ends at its
/// total, and a cancel while they are baked stops the bake.
#[test]
fn probes_report_progress_and_can_be_cancelled_while_they_bake() {
    let (world, s) = lit_scene();
    // Enough probes for several batches (about 16k sample rays a job, 4 jobs a thread a batch).
    let grid = ProbeSettings { placement: ProbePlacement::Grid { counts: [16, 8, 16], bounds: None }, samples: 1024 };
    let s = BakeSettings { threads: Some(1), probes: Some(grid.clone()), ..s };
    let mut seen = Vec::new();
    let out = bake(&world, &s, &mut |p| {
        seen.push((p.samples_done, p.samples_total));
        std::ops::ControlFlow::Continue(())
    })
    .unwrap();
    let total = seen[0].1;
    assert!(out.probes.is_some() && total > grid.sample_rays(), "{total}: the lightmaps' samples and the probes' rays");
    assert_eq!(seen.last().unwrap().0, total);
    assert!(seen.windows(2).all(|w| w[0].0 <= w[1].0));
    let probe_steps = seen.iter().filter(|(done, _)| *done > total - grid.sample_rays()).count();
    assert!(probe_steps >= 4, "{probe_steps} progress calls while the probes bake");
    // Cancel once the probes are half done: an error, and no output.
    let mut calls = 0;
    let r = bake(&world, &s, &mut |p| {
        calls += 1;
        if p.samples_done > total - grid.sample_rays() / 2 { std::ops::ControlFlow::Break(()) } else { std::ops::ControlFlow::Continue(()) }
    });
    assert!(matches!(r, Err(BakeError::Cancelled { samples_traced }) if samples_traced < total), "{calls} calls");
}
