//! Directional lightmaps and shadow masks against closed forms: the direction of one light and the
//! luminance-weighted mean of two, the mean direction of the bounce light from an emissive wall
//! (integrated over the wall), and a shadow mask against a ray–box test per texel; and the contract:
//! the light itself does not change, and the layers do not depend on the thread count.

use raylit::bake::*;
use raylit_systems::glam::{Vec3, Vec4};
use raylit_systems::*;

use super::common::lightmapped::*;
use super::{bits, go, lightmap, settings, texel_centre};

fn layered(n: u32) -> BakeSettings {
    BakeSettings { directional: true, shadow_mask: true, ..settings(n) }
}

fn sampled(m: &Lightmap) -> impl Iterator<Item = (u32, u32, usize)> + '_ {
    (0..m.height)
        .flat_map(move |y| (0..m.width).map(move |x| (x, y)))
        .filter(|&(x, y)| m.state(x, y) == TEXEL_SAMPLED)
        .map(move |(x, y)| (x, y, (y * m.width + x) as usize))
}

#[test]
fn one_light_gives_its_direction_with_full_directionality() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(1.0), grey(0.8));
    let light = Vec3::new(0.3, 2.0, -0.2);
    spawn_point_light(&mut world, light, 4.0);
    let out = bake(&world, &layered(16), &mut go).unwrap();
    assert!(out.directional);
    let m = lightmap(&out, floor);
    assert_eq!(m.direction.len(), m.texels.len());
    let mut checked = 0;
    for (x, y, i) in sampled(m) {
        let want = (light - texel_centre(x, y, 16)).normalize();
        let d = m.direction[i];
        assert!((d.truncate() - want).length() < 1e-4, "({x}, {y}): {d} against {want}");
        assert!(d.w > 1.0 - 1e-5 && d.w <= 1.0, "({x}, {y}): directionality {}", d.w);
        checked += 1;
    }
    assert_eq!(checked, 256);
}

#[test]
fn two_lights_give_their_luminance_weighted_mean_direction() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(1.0), grey(0.8));
    let lights = [(Vec3::new(-1.5, 1.0, 0.0), 6.0, Vec3::new(1.0, 0.5, 0.25)), (Vec3::new(1.0, 2.5, 0.5), 9.0, Vec3::ONE)];
    for (p, i, c) in lights {
        world.spawn((Transform::from_translation(p), PointLight { color: c, intensity: i, range: None }));
    }
    let out = bake(&world, &layered(16), &mut go).unwrap();
    let m = lightmap(&out, floor);
    for (x, y, i) in sampled(m) {
        let p = texel_centre(x, y, 16);
        // Each light adds E = I·c·cos/d² to the texel; its weight is the luminance of that.
        let (mut sum, mut weight) = (Vec3::ZERO, 0.0);
        for (at, intensity, colour) in lights {
            let l = (at - p).normalize();
            let e = colour * intensity * l.y / (at - p).length_squared();
            let lum = 0.2126 * e.x + 0.7152 * e.y + 0.0722 * e.z;
            sum += l * lum;
            weight += lum;
        }
        let want = sum.normalize().extend(sum.length() / weight);
        let got = m.direction[i];
        assert!((got - want).abs().max_element() < 2e-4, "({x}, {y}): {got} against {want}");
        assert!(got.w < 0.99, "two lights apart are not one direction");
    }
}

/// The bounce light a floor receives from an emissive wall on its +x side comes, on average, from the
/// direction `∫ ω cos θ dω / ∫ cos θ dω` over the wall (the wall's radiance is uniform), and the
/// directionality is that vector's length.
#[test]
fn bounce_light_points_toward_the_emissive_wall() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(1.0), grey(0.8));
    // The wall x = 1.5, y ∈ [0, 2], z ∈ [-2, 2], facing -x (toward the floor), emitting 1.
    let wall = MeshData {
        name: "wall".into(),
        positions: vec![Vec3::new(1.5, 0.0, -2.0), Vec3::new(1.5, 0.0, 2.0), Vec3::new(1.5, 2.0, 2.0), Vec3::new(1.5, 2.0, -2.0)],
        indices: vec![0, 2, 1, 0, 3, 2],
        ..Default::default()
    };
    spawn_mesh(&mut world, wall, Material { emissive: Vec3::ONE, ..grey(0.0) });
    let s = BakeSettings { bounce: Some(BounceLight { bounces: 1, samples: 1024, sky: Vec3::ZERO }), entities: Some(vec![floor]), ..layered(4) };
    let out = bake(&world, &s, &mut go).unwrap();
    let m = lightmap(&out, floor);
    for (x, y, i) in sampled(m) {
        let p = texel_centre(x, y, 4);
        let (mut sum, mut weight) = (Vec3::ZERO, 0.0f64);
        let cells = 200;
        for a in 0..cells {
            for b in 0..cells {
                let q = Vec3::new(1.5, 2.0 * (a as f32 + 0.5) / cells as f32, 4.0 * (b as f32 + 0.5) / cells as f32 - 2.0);
                let v = q - p;
                let r2 = v.length_squared();
                let w = v.normalize();
                // dω = cos θ_wall dA / r², weighted by the floor's cos θ = w.y.
                let dw = (w.x * (8.0 / (cells * cells) as f32) / r2) as f64;
                sum += w * (w.y as f64 * dw) as f32;
                weight += w.y as f64 * dw;
            }
        }
        let want = (sum / weight as f32).normalize().extend((sum / weight as f32).length());
        let got = m.direction[i];
        let angle = got.truncate().dot(want.truncate()).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 2.0, "({x}, {y}): {got} is {angle}° from {want}");
        assert!((got.w - want.w).abs() < 0.03, "({x}, {y}): directionality {} against {}", got.w, want.w);
    }
}

/// Whether the segment `p → q` passes through the box `[lo, hi]` (slab test).
fn segment_hits_box(p: Vec3, q: Vec3, lo: Vec3, hi: Vec3) -> bool {
    let d = q - p;
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if p[k] < lo[k] || p[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((lo[k] - p[k]) / d[k], (hi[k] - p[k]) / d[k]);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    t0 <= t1
}

#[test]
fn shadow_mask_holds_each_lights_visibility() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(2.0), grey(0.8));
    let (lo, hi) = (Vec3::new(-0.4, 0.8, -0.3), Vec3::new(0.3, 1.0, 0.4));
    spawn_mesh(&mut world, cuboid("blocker", lo, hi, 0.02), grey(0.5));
    // Above the blocker; low on one side; below the floor (the floor faces away from it).
    let lights = [Vec3::new(0.1, 2.0, 0.0), Vec3::new(2.5, 1.2, 0.5), Vec3::new(0.0, -1.0, 0.0)];
    let names = ["overhead", "side", "below"];
    for (p, name) in lights.iter().zip(names) {
        world.spawn((Transform::from_translation(*p), PointLight { color: Vec3::ONE, intensity: 5.0, range: None }, Name(name.into())));
    }
    let out = bake(&world, &layered(32), &mut go).unwrap();
    let mask_lights = out.shadow_mask_lights.as_ref().expect("a shadow mask");
    let got_names: Vec<_> = mask_lights.iter().map(|l| l.name.clone().unwrap()).collect();
    let m = lightmap(&out, floor);
    let (mut shadowed, mut lit) = (0, 0);
    for (x, y, i) in sampled(m) {
        // `texel_centre` is for a 2 m floor; this one is 4 m.
        let p = texel_centre(x, y, 32) * 2.0;
        let mask = m.shadow_mask[i];
        assert_eq!(mask.w, 0.0, "no fourth light");
        for (k, name) in got_names.iter().enumerate() {
            let at = lights[names.iter().position(|n| n == name).unwrap()];
            // Texels whose segment grazes the blocker's edges (within a texel) are not judged.
            let grow = Vec3::splat(0.13);
            let (inner, outer) = (segment_hits_box(p, at, lo + grow, hi - grow), segment_hits_box(p, at, lo - grow, hi + grow));
            if inner != outer {
                continue;
            }
            let want = if *name == "below" || !outer { 1.0 } else { 0.0 };
            assert_eq!(mask[k], want, "({x}, {y}) light '{name}'");
            shadowed += (want == 0.0) as u32;
            lit += (want == 1.0) as u32;
        }
    }
    assert!(shadowed > 20 && lit > 1000, "{shadowed} shadowed, {lit} lit");
}

#[test]
fn the_mask_holds_the_first_four_lights() {
    let mut world = hecs::World::new();
    spawn_mesh(&mut world, floor(1.0), grey(0.8));
    for k in 0..6 {
        spawn_point_light(&mut world, Vec3::new(k as f32 - 2.5, 2.0, 0.0), 2.0);
    }
    let out = bake(&world, &layered(8), &mut go).unwrap();
    let lights = out.shadow_mask_lights.unwrap();
    assert_eq!(lights.len(), SHADOW_MASK_LIGHTS);
    // Nothing blocks: every channel of every sampled texel is 1.
    let Baked::Lightmap(m) = &out.entities[0].result else { panic!() };
    assert!(sampled(m).all(|(_, _, i)| m.shadow_mask[i] == Vec4::ONE));
}

#[test]
fn layers_leave_the_light_unchanged_and_do_not_depend_on_threads() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(2.0), grey(0.7));
    let block = spawn_mesh(&mut world, cuboid("box", Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5), 0.1), grey(0.8));
    spawn_point_light(&mut world, Vec3::new(1.0, 2.5, 0.3), 10.0);
    let base = BakeSettings { bounce: Some(BounceLight { bounces: 2, samples: 8, sky: Vec3::splat(0.1) }), dilation: 2, ..settings(24) };
    let plain = bake(&world, &base, &mut go).unwrap();
    let one = bake(&world, &BakeSettings { threads: Some(1), bounce: base.bounce, dilation: base.dilation, ..layered(24) }, &mut go).unwrap();
    let two = bake(&world, &BakeSettings { threads: Some(2), bounce: base.bounce, dilation: base.dilation, ..layered(24) }, &mut go).unwrap();
    let (p, a, b) = (lightmap(&plain, floor), lightmap(&one, floor), lightmap(&two, floor));
    assert_eq!(bits(p), bits(a), "the light does not depend on the layers");
    assert!(p.direction.is_empty() && p.shadow_mask.is_empty());
    let layer_bits = |m: &Lightmap| -> Vec<u32> { m.direction.iter().chain(&m.shadow_mask).flat_map(|v| v.to_array().map(f32::to_bits)).collect() };
    assert_eq!(layer_bits(a), layer_bits(b));
    // Dilated texels carry layers too (the box's faces have margins in its lightmap).
    let m = lightmap(&one, block);
    let dilated: Vec<usize> = (0..m.mask.len()).filter(|&i| m.mask[i] == TEXEL_DILATED).collect();
    assert!(!dilated.is_empty() && dilated.iter().any(|&i| m.direction[i].w > 0.0 && m.shadow_mask[i].x > 0.0));
}

#[test]
fn an_atlas_page_carries_the_layers_of_its_rectangles() {
    let mut world = hecs::World::new();
    spawn_mesh(&mut world, floor(2.0), grey(0.7));
    spawn_mesh(&mut world, cuboid("box", Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 1.0, 0.5), 0.02), grey(0.8));
    spawn_point_light(&mut world, Vec3::new(1.0, 2.5, 0.3), 10.0);
    let s = BakeSettings { atlas: Some(AtlasSettings { page_size: 128, ..Default::default() }), ..layered(16) };
    let out = bake(&world, &s, &mut go).unwrap();
    let page = &out.pages[0];
    assert_eq!((page.direction.len(), page.shadow_mask.len()), (page.texels.len(), page.texels.len()));
    for i in 0..page.texels.len() {
        if page.mask[i] == TEXEL_SAMPLED {
            // Lit by the one light: its direction; unlit (facing away, or in shadow): none.
            let d = page.direction[i];
            if page.texels[i].x > 0.0 {
                assert!((d.truncate().length() - 1.0).abs() < 1e-4 && d.w > 0.99, "texel {i}: {d}");
            } else {
                assert_eq!(d, Vec4::ZERO, "texel {i}");
            }
            assert!(page.shadow_mask[i].x == 0.0 || page.shadow_mask[i].x == 1.0);
        } else if page.mask[i] == TEXEL_EMPTY {
            assert_eq!((page.direction[i], page.shadow_mask[i]), (Vec4::ZERO, Vec4::ZERO));
        }
    }
}

#[test]
fn a_bake_without_lightmaps_reports_no_layers_and_no_filtering() {
    let mut world = hecs::World::new();
    spawn_mesh(&mut world, floor(1.0), grey(0.8));
    spawn_point_light(&mut world, Vec3::new(0.0, 2.0, 0.0), 4.0);
    let s = BakeSettings { mode: BakeMode::Vertex, denoise: true, bounce: Some(BounceLight { bounces: 1, samples: 4, sky: Vec3::ZERO }), ..layered(8) };
    let out = bake(&world, &s, &mut go).unwrap();
    assert!(matches!(out.entities[0].result, Baked::Vertex(_)));
    assert!(!out.denoised && !out.directional && out.shadow_mask_lights.is_none());
}
