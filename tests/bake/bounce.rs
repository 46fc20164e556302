//! Bounce light against closed forms: a closed room of one albedo and emission (the furnace test,
//! exact for any number of paths but for leaks at its edges), a plane open to the sky, and an emissive disk seen from below
//! (its form factor); and the contract: deterministic, bounded settings, direct light unchanged.

use raylit::bake::*;
use raylit_systems::glam::{Vec2, Vec3};
use raylit_systems::*;

use super::common::lightmapped::*;
use super::{bits, go, lightmap, settings};

/// The box `[-1, 1]³` seen from inside: `cuboid`'s faces with their winding reversed, so every
/// face's front side is the inside. Its corners are exact (±1), so its edges have no cracks.
pub(crate) fn room() -> MeshData {
    let mut m = cuboid("room", Vec3::splat(-1.0), Vec3::ONE, 0.02);
    for t in m.indices.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    m
}

pub(crate) fn glowing(albedo: f32, emission: f32) -> Material {
    Material { emissive: Vec3::splat(emission), ..grey(albedo) }
}

fn bounce(bounces: u32, samples: u32, sky: Vec3) -> Option<BounceLight> {
    Some(BounceLight { bounces, samples, sky })
}

/// The baked values of the texels sampled inside a triangle or clamped onto one (those a bake
/// computes; filled and dilated texels copy them).
fn computed(m: &Lightmap) -> Vec<Vec3> {
    (0..m.height)
        .flat_map(|y| (0..m.width).map(move |x| (x, y)))
        .filter(|&(x, y)| matches!(m.state(x, y), TEXEL_SAMPLED | TEXEL_CONSERVATIVE))
        .map(|(x, y)| m.texels[(y * m.width + x) as usize])
        .collect()
}

/// Texels of the closed room against its closed form `want`: none above it (beyond the rounding of a
/// sum of a few dozen terms), and at most 0.5 % below it (the edge leaks of the test below).
fn assert_furnace(texels: &[Vec3], want: f32, case: &str) {
    let tolerance = 1e-5 * want;
    let mut leaked = 0;
    for t in texels {
        assert!((*t - Vec3::splat(want)).max_element() <= tolerance, "{case}: {t} above {want}");
        leaked += ((Vec3::splat(want) - *t).max_element() > tolerance) as usize;
    }
    assert!(leaked * 200 <= texels.len(), "{case}: {leaked} of {} texels below {want}", texels.len());
}

/// A 4 m grey floor with a 1 m block standing on it, under one point light; returns the floor.
fn floor_and_block(world: &mut hecs::World) -> hecs::Entity {
    let floor = spawn_mesh(world, floor(2.0), grey(0.7));
    spawn_mesh(world, cuboid("box", Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5), 0.02), grey(0.8));
    spawn_point_light(world, Vec3::new(1.0, 2.5, 0.3), 10.0);
    floor
}

#[test]
fn a_closed_room_receives_the_geometric_series_of_its_emission() {
    // Every path stays in the room and meets the same albedo ρ and emission k_e, so each path
    // carries the same value: after B bounces E = k_e·(1 + ρ + … + ρ^(B−1)) (up to the rounding of
    // the sums), for any number of paths; the radiance bake stores k_e + ρ·E.
    //
    // The one way out is a leak at the room's edges: a path that leaves a wall within the triangle
    // test's own rounding bound of the adjacent wall (the test rejects hits closer than that bound,
    // pbrt-v4 §6.8.7, so that a ray cannot hit the surface it leaves) passes that wall. Such a texel
    // loses the rest of one path. So: no texel above the closed form, and all but a few at it.
    let (rho, ke) = (0.6f32, 0.25f32);
    let mut world = hecs::World::new();
    let room = spawn_mesh(&mut world, room(), glowing(rho, ke));
    for b in 1..=4 {
        let expected: f32 = (0..b).map(|i| ke * rho.powi(i as i32)).sum();
        for kind in [BakeKind::Irradiance, BakeKind::Radiance] {
            let s = BakeSettings { kind, bounce: bounce(b, 8, Vec3::ZERO), ..settings(24) };
            let out = bake(&world, &s, &mut go).unwrap();
            let texels = computed(lightmap(&out, room));
            assert!(texels.len() > 24 * 24 / 2, "{} texels computed", texels.len());
            let want = match kind {
                BakeKind::Irradiance => expected,
                BakeKind::Radiance => ke + rho * expected,
            };
            // A value is a sum of 8 paths of up to b terms each: a few dozen roundings.
            assert_furnace(&texels, want, &format!("{b} bounces, {kind:?}"));
            assert!(out.stats.bounce_rays > 0 && out.stats.bounce_shadow_rays == 0);
        }
    }
}

#[test]
fn a_plane_open_to_the_sky_receives_the_sky() {
    let sky = Vec3::new(0.2, 0.5, 1.0);
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(1.0), grey(0.5));
    let s = BakeSettings { bounce: bounce(2, 16, sky), ..settings(8) };
    let out = bake(&world, &s, &mut go).unwrap();
    let texels = computed(lightmap(&out, floor));
    assert_eq!(texels.len(), 64);
    for t in texels {
        assert!((t - sky).abs().max_element() <= 1e-6, "{t}");
    }
}

/// A disk of radius `r` at height `h` facing down, made of `n` triangles.
fn disk(r: f32, h: f32, n: u32) -> MeshData {
    let mut positions = vec![Vec3::new(0.0, h, 0.0)];
    positions.extend((0..n).map(|k| {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        Vec3::new(r * a.cos(), h, r * a.sin())
    }));
    // Counter-clockwise seen from below (the front faces down): (centre, k + 1, k).
    let indices = (0..n).flat_map(|k| [0, 1 + (k + 1) % n, 1 + k]).collect();
    let uv1 = positions.iter().map(|p| Vec2::new(0.5 + 0.4 * p.x / r, 0.5 + 0.4 * p.z / r)).collect();
    MeshData { name: "disk".into(), positions, uv1, indices, ..Default::default() }
}

#[test]
fn an_emissive_disk_lights_the_floor_below_by_its_form_factor() {
    // Irradiance from a Lambertian emitter of rendered value k_e is k_e·F, F the form factor from
    // the point to the emitter; for a disk of radius R at height H above a point on its axis,
    // F = R² / (R² + H²) (Howell, "A Catalog of Radiation Heat Transfer Configuration Factors", B-13).
    // The floor is 5 cm across, so every texel sees F within 1e-3 of the axis value.
    let (r, h, ke) = (1.0f32, 1.0f32, 3.0f32);
    let f_axis = r * r / (r * r + h * h);
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(0.025), grey(0.5));
    spawn_mesh(&mut world, disk(r, h, 256), glowing(0.0, ke));
    let samples = 1024;
    let s = BakeSettings { bounce: bounce(1, samples, Vec3::ZERO), entities: Some(vec![floor]), ..settings(4) };
    let out = bake(&world, &s, &mut go).unwrap();
    let texels = computed(lightmap(&out, floor));
    let mean = texels.iter().map(|t| t.x as f64).sum::<f64>() / texels.len() as f64;
    // Each path sees the disk or not (probability F): the mean of n·samples paths has standard
    // deviation k_e·√(F(1−F)/(n·samples)); 4 of them, and the 256-gon's area (0.9999 of the disk).
    let sigma = ke as f64 * (f_axis as f64 * (1.0 - f_axis as f64) / (texels.len() * samples as usize) as f64).sqrt();
    let expected = (ke * f_axis) as f64;
    assert!((mean - expected).abs() < 4.0 * sigma + 1e-3 * expected, "mean {mean} against {expected} (σ {sigma})");
    // The texels differ (each point's directions are its own rotation of the sequence), by less than
    // independent random directions would give them (a fair coin per path): the first directions are
    // a low-discrepancy sequence.
    let spread = (texels.iter().map(|t| (t.x as f64 - mean).powi(2)).sum::<f64>() / texels.len() as f64).sqrt();
    let per_texel_sigma = ke as f64 * (f_axis as f64 * (1.0 - f_axis as f64) / samples as f64).sqrt();
    assert!(spread > 0.0 && spread < 0.5 * per_texel_sigma, "spread {spread} against {per_texel_sigma}");
}

#[test]
fn bounce_light_adds_to_direct_light_and_does_not_depend_on_the_thread_count() {
    let mut world = hecs::World::new();
    let floor = floor_and_block(&mut world);
    let direct = bake(&world, &settings(16), &mut go).unwrap();
    let s = BakeSettings { bounce: bounce(2, 16, Vec3::splat(0.1)), ..settings(16) };
    let run = |threads| rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| bake(&world, &s, &mut go).unwrap());
    let (one, two) = (run(1), run(2));
    let (a, b) = (lightmap(&one, floor), lightmap(&two, floor));
    assert_eq!(bits(a), bits(b), "1 and 2 threads differ");
    let d = lightmap(&direct, floor);
    let mut brighter = 0;
    for (with, without) in a.texels.iter().zip(&d.texels) {
        // Bounce light only adds: every texel at least its direct light (to the rounding of the sum).
        assert!((*with - *without).min_element() >= -1e-6 * without.max_element(), "{with} < {without}");
        brighter += ((*with - *without).min_element() > 1e-3) as usize;
    }
    assert!(brighter > 100, "only {brighter} texels got bounce light");
    assert!(one.stats.bounce_rays > 0 && one.stats.bounce_shadow_rays > 0);
}

#[test]
fn bad_bounce_settings_are_refused() {
    let world = hecs::World::new();
    for b in [
        BounceLight { bounces: MAX_BOUNCES + 1, ..Default::default() },
        BounceLight { samples: 0, ..Default::default() },
        BounceLight { sky: Vec3::new(0.0, f32::NAN, 0.0), ..Default::default() },
        BounceLight { sky: Vec3::new(-1.0, 0.0, 0.0), ..Default::default() },
    ] {
        let s = BakeSettings { bounce: Some(b), ..Default::default() };
        assert!(matches!(bake(&world, &s, &mut go), Err(BakeError::InvalidSettings(_))), "{b:?}");
    }
}

#[test]
fn denoising_brings_a_few_paths_closer_to_many_and_keeps_the_furnace_exact() {
    // A floor and a block under a light: the bounce light of 16 paths per texel, filtered, against
    // 1024 unfiltered paths (the reference): the filter must at least halve the RMS error.
    let mut world = hecs::World::new();
    let floor = floor_and_block(&mut world);
    let bake_with = |samples, denoise| {
        let s = BakeSettings { bounce: bounce(2, samples, Vec3::splat(0.3)), denoise, ..settings(64) };
        computed(lightmap(&bake(&world, &s, &mut go).unwrap(), floor))
    };
    let reference = bake_with(1024, false);
    let rms = |t: &[Vec3]| (t.iter().zip(&reference).map(|(a, r)| (*a - *r).length_squared() as f64).sum::<f64>() / t.len() as f64).sqrt();
    let (noisy, filtered) = (rms(&bake_with(16, false)), rms(&bake_with(16, true)));
    assert!(filtered < 0.5 * noisy, "RMS error {filtered} filtered against {noisy} unfiltered");
    // The closed room (each face its own chart, its value a constant): unchanged by the filter.
    let (rho, ke) = (0.6f32, 0.25f32);
    let mut world = hecs::World::new();
    let room = spawn_mesh(&mut world, room(), glowing(rho, ke));
    let s = BakeSettings { bounce: bounce(2, 8, Vec3::ZERO), denoise: true, ..settings(24) };
    let want = ke * (1.0 + rho);
    let texels = computed(lightmap(&bake(&world, &s, &mut go).unwrap(), room));
    assert_furnace(&texels, want, "denoised");
}
