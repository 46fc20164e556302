//! Stress test 3b: vertex data stored far from the origin. Stress test 3 moves a scene with a node
//! translation, which `propagate_transforms` composes in f64; here the meshes' own vertices sit at
//! T·(1, 0.5, −0.25), T = 1e3 … 1e6, with identity transforms (a glTF file whose geometry was exported
//! in georeferenced coordinates), and the camera and light are moved by the same offset. Every
//! coordinate is a multiple of 1/4 (f32-exact up to 2²¹), so the scene is the same scene at every T.
//! The fast path, the f64 reference and the baker must each give the image they give at T = 0.

use std::ops::ControlFlow;
use std::sync::Arc;

use crate::common::*;
use raylit::bake::{bake, BakeSettings, Baked, Resolution};
use raylit_systems::glam::Vec3;
use raylit_systems::testing::shapes::mapped;
use raylit_systems::*;

const OFFSETS: [f32; 4] = [1e3, 1e4, 1e5, 1e6];

/// A box floating over a floor, lit by a point light so that it casts a shadow with four edges, all
/// of it (vertices, light, camera) stored at `offset`.
fn box_over_floor(offset: Vec3) -> (SuiteScene, hecs::Entity) {
    let mut s = SuiteScene::new_empty("box_over_floor");
    let mut floor = mapped(plane(4.0, 8, false), |p| p + offset);
    floor.uv1 = floor.uv0.clone();
    let floor = s.add(Transform::IDENTITY, Arc::new(floor), matte(Vec3::new(0.7, 0.7, 0.65)));
    let cube = mapped(grid_cube(2), |p| p * 0.5 + Vec3::new(0.0, 1.25, 0.0) + offset);
    s.add(Transform::IDENTITY, Arc::new(cube), matte(Vec3::new(0.3, 0.7, 0.35)));
    s.add_light(Vec3::new(1.5, 4.0, 1.0) + offset, PointLight { color: Vec3::ONE, intensity: 0.9, range: None });
    s.ambient(Vec3::splat(0.1));
    s.look_at(Vec3::new(-3.5, 3.0, 4.5) + offset, Vec3::new(0.0, 0.5, 0.0) + offset);
    (s, floor)
}

fn offset(t: f32) -> Vec3 {
    Vec3::new(1.0, 0.5, -0.25) * t
}

/// Pass, as stress test 3: at most 0.1 % of pixels differ by ≥ 1 sRGB 8-bit code, and none by ≥ 8.
#[test]
fn vertices_stored_far_from_the_origin_render_as_at_the_origin() {
    println!("stress_far_vertices (3b): pixels off by ≥1 / ≥8 codes, not bit-identical (criterion: ≤ 0.1 % / 0)");
    let (mut s, _) = box_over_floor(Vec3::ZERO);
    let base = s.render();
    let n = base.film.pixels.len();
    let (lit, shadowed) = (base.shadow_mask.iter().filter(|&&m| m == 1).count(), base.shadow_mask.iter().filter(|&&m| m == 2).count());
    assert!(lit > n / 4 && shadowed > n / 50, "the scene must show a shadow: {lit} lit, {shadowed} shadowed of {n}");
    let mut line = String::from("  fast path         ");
    let mut failures = Vec::new();
    for t in OFFSETS {
        let (mut far, _) = box_over_floor(offset(t));
        let f = far.render().film;
        let d = code_differences(&base.film, &f);
        let (off1, off8) = (d.iter().filter(|&&x| x >= 1).count(), d.iter().filter(|&&x| x >= 8).count());
        let bits = base.film.pixels.iter().zip(&f.pixels).filter(|(a, b)| a != b).count();
        line += &format!("  {t:.0e}: {off1}/{off8}/{bits}");
        if off1 * 1000 > n || off8 > 0 {
            failures.push(format!("{t:e}: {off1} ≥1, {off8} ≥8"));
        }
    }
    println!("{line}   (of {n})");
    assert!(failures.is_empty(), "{failures:?}");
}

/// The f64 reference: same criterion.
#[test]
fn the_reference_renders_far_vertices_as_at_the_origin() {
    let (mut s, _) = box_over_floor(Vec3::ZERO);
    let options = ReferenceOptions::default();
    let base = render_reference(&mut s.world, &s.settings, &options).unwrap();
    let to_film = |f: &ReferenceFilm| Film { width: f.width, height: f.height, pixels: f.pixels.iter().map(|p| p.as_vec3()).collect() };
    let base = to_film(&base.film);
    let n = base.pixels.len();
    let mut line = String::from("  reference         ");
    let mut failures = Vec::new();
    for t in OFFSETS {
        let (mut far, _) = box_over_floor(offset(t));
        let f = to_film(&render_reference(&mut far.world, &far.settings, &options).unwrap().film);
        let d = code_differences(&base, &f);
        let (off1, off8) = (d.iter().filter(|&&x| x >= 1).count(), d.iter().filter(|&&x| x >= 8).count());
        line += &format!("  {t:.0e}: {off1}/{off8}");
        if off1 * 1000 > n || off8 > 0 {
            failures.push(format!("{t:e}: {off1} ≥1, {off8} ≥8"));
        }
    }
    println!("{line}   (of {n})");
    assert!(failures.is_empty(), "{failures:?}");
}

/// The baker (a 64×64 lightmap of the floor, the box casting its shadow on it): at most 0.1 % of
/// texels differ by more than 1e-3 relative, none by more than 1e-1.
#[test]
fn the_baker_bakes_far_vertices_as_at_the_origin() {
    let bake_floor = |t: f32| {
        let (s, floor) = box_over_floor(offset(t));
        let settings = BakeSettings { resolution: Resolution::Fixed(64), dilation: 0, entities: Some(vec![floor]), ambient: true, ..Default::default() };
        let out = bake(&s.world, &settings, &mut |_| ControlFlow::Continue(())).unwrap();
        let Baked::Lightmap(map) = &out.entities[0].result else { panic!("expected a lightmap") };
        map.texels.clone()
    };
    let base = bake_floor(0.0);
    let n = base.len();
    // Irradiance: the ambient 0.1 everywhere, plus the point light where it is not shadowed.
    let (dark, bright) = (base.iter().filter(|v| v.x < 0.1 + 1e-6).count(), base.iter().filter(|v| v.x > 0.12).count());
    assert!(dark > n / 50 && bright > n / 4, "the bake must show a shadow: {dark} dark, {bright} lit of {n}");
    let mut line = String::from("  baker             ");
    let mut failures = Vec::new();
    for t in OFFSETS {
        let far = bake_floor(t);
        let rel = |a: Vec3, b: Vec3| ((a - b).abs().max_element() / a.max_element().max(b.max_element()).max(1e-6)) as f64;
        let (mut off3, mut off1) = (0, 0);
        for (a, b) in base.iter().zip(&far) {
            off3 += (rel(*a, *b) > 1e-3) as usize;
            off1 += (rel(*a, *b) > 1e-1) as usize;
        }
        line += &format!("  {t:.0e}: {off3}/{off1}");
        if off3 * 1000 > n || off1 > 0 {
            failures.push(format!("{t:e}: {off3} > 1e-3, {off1} > 1e-1"));
        }
    }
    println!("{line}   (texels of {n} off by > 1e-3 / > 1e-1 relative)");
    assert!(failures.is_empty(), "{failures:?}");
}
