//! Atlas bakes: lightmap UVs generated for meshes without them, instances packed into shared pages,
//! the baked values against the closed form through the generated UVs, determinism, and the glTF copy.

use std::sync::Arc;

use raylit::bake::*;
use raylit_systems::glam::{DVec2, Vec2, Vec3};
use raylit_systems::*;

use super::common::lightmapped::*;
use super::{bits, go};

fn atlas(page_size: u32) -> BakeSettings {
    BakeSettings { atlas: Some(AtlasSettings { page_size, ..Default::default() }), ..Default::default() }
}

fn without_uvs(mut m: MeshData) -> MeshData {
    m.uv1.clear();
    m
}

fn placement(out: &BakeOutput, entity: hecs::Entity) -> &AtlasPlacement {
    let e = out.entities.iter().find(|e| e.entity == entity).expect("entity baked");
    match &e.result {
        Baked::Atlas(p) => p,
        _ => panic!("expected an atlas placement"),
    }
}

/// The world point of `p`'s instance under page texel `(x, y)`'s centre, if a layout triangle
/// contains it (strictly inside), found by brute force over the triangles in page coordinates.
fn world_point_at(p: &AtlasPlacement, page: &Lightmap, x: u32, y: u32) -> Option<Vec3> {
    let uvs = p.page_uvs();
    let q = DVec2::new((x as f64 + 0.5) / page.width as f64, (y as f64 + 0.5) / page.height as f64);
    for tri in p.layout.indices.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| uvs[tri[k] as usize].as_dvec2());
        let area = (b - a).perp_dot(c - a);
        let w1 = (q - a).perp_dot(c - a) / area;
        let w2 = (b - a).perp_dot(q - a) / area;
        let w0 = 1.0 - w1 - w2;
        // Away from edges by a margin, so the texel centre is not shared with a neighbour.
        if w0 > 1e-3 && w1 > 1e-3 && w2 > 1e-3 {
            let [pa, pb, pc] = [0, 1, 2].map(|k| p.mesh.positions[p.layout.source[tri[k] as usize] as usize].as_dvec3());
            let local = pa * w0 + pb * w1 + pc * w2;
            return Some(p.world_from_local.transform_point3(local).as_vec3());
        }
    }
    None
}

#[test]
fn a_mesh_without_lightmap_uvs_is_unwrapped_and_its_texels_have_the_analytic_irradiance() {
    let light = Vec3::new(0.3, 1.5, -0.2);
    let intensity = 7.0;
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, without_uvs(floor(1.0)), grey(0.5));
    spawn_point_light(&mut world, light, intensity);
    let out = bake(&world, &BakeSettings { dilation: 0, ..atlas(64) }, &mut go).unwrap();
    assert_eq!(out.pages.len(), 1);
    let page = &out.pages[0];
    let p = placement(&out, floor);
    assert!(p.layout.generated);
    assert_eq!(p.layout.indices.len(), 6, "the same triangles");
    let mut checked = 0;
    for y in 0..page.height {
        for x in 0..page.width {
            let Some(world_point) = world_point_at(p, page, x, y) else { continue };
            assert_eq!(page.state(x, y), TEXEL_SAMPLED, "texel ({x},{y}) inside a triangle");
            let d = (light - world_point).length();
            let expected = intensity * (light.y - world_point.y) / (d * d * d);
            let got = page.get(x, y);
            // The per-object closed-form test's tolerance (about twenty f32 roundings); the point found
            // here through the page UVs and the bake's point differ by a few ulps of the UV, which
            // stays within it.
            for c in got.to_array() {
                assert!(((c - expected) / expected).abs() < 4e-6, "texel ({x},{y}): {c} vs {expected}");
            }
            checked += 1;
        }
    }
    // A 2 m square on a 64-texel page: most of the page is the floor.
    assert!(checked > 2000, "{checked} texels checked");
    // Texels outside every chart are empty (no ambient was asked for, nothing leaks into them).
    assert!(page.mask.contains(&TEXEL_EMPTY));
}

#[test]
fn instances_of_one_mesh_share_a_layout_and_get_rectangles_sized_by_their_scale() {
    let mut world = hecs::World::new();
    let mesh = Arc::new(without_uvs(cuboid("box", Vec3::splat(-0.5), Vec3::splat(0.5), 0.0)));
    let small = world.spawn((Transform::from_translation(Vec3::new(-2.0, 0.5, 0.0)), Mesh(mesh.clone()), grey(0.5)));
    let big = world.spawn((
        Transform { scale: Vec3::splat(2.0), ..Transform::from_translation(Vec3::new(2.0, 1.0, 0.0)) },
        Mesh(mesh.clone()),
        grey(0.5),
    ));
    let floor = spawn_mesh(&mut world, floor(5.0), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.0, 4.0, 1.0), 20.0);
    let out = bake(&world, &atlas(256), &mut go).unwrap();
    let (a, b, f) = (placement(&out, small), placement(&out, big), placement(&out, floor));
    assert!(Arc::ptr_eq(&a.layout, &b.layout), "one layout for both instances");
    assert!(!f.layout.generated, "the floor's own TEXCOORD_1 is repacked, not regenerated");
    let area = |p: &AtlasPlacement| {
        let s = p.rect_max - p.rect_min;
        s.x * s.y
    };
    // Twice the size: four times the texels (the rectangles share a padded layout, so not exactly).
    let ratio = area(b) / area(a);
    assert!((3.0..=4.5).contains(&ratio), "area ratio {ratio}");
    // No two rectangles on one page overlap.
    let rects = [a, b, f];
    for (i, p) in rects.iter().enumerate() {
        for q in &rects[i + 1..] {
            if p.page != q.page {
                continue;
            }
            let apart = p.rect_max.x <= q.rect_min.x || q.rect_max.x <= p.rect_min.x || p.rect_max.y <= q.rect_min.y || q.rect_max.y <= p.rect_min.y;
            assert!(apart, "{:?}–{:?} overlaps {:?}–{:?}", p.rect_min, p.rect_max, q.rect_min, q.rect_max);
        }
    }
    // Every page texel that some instance's triangles cover was baked: the small box's top face, lit
    // from above, is bright in its rectangle.
    let page = &out.pages[a.page as usize];
    let lit = (0..page.height)
        .flat_map(|y| (0..page.width).map(move |x| (x, y)))
        .filter(|&(x, y)| world_point_at(a, page, x, y).is_some_and(|p| p.y > 0.99) && page.get(x, y).x > 0.1)
        .count();
    assert!(lit > 4, "{lit} lit texels on the small box's top");
}

#[test]
fn a_fixed_texel_density_sizes_the_charts_in_metres() {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, without_uvs(floor(1.0)), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.0, 1.0, 0.0), 1.0);
    let s = BakeSettings { atlas: Some(AtlasSettings { page_size: 512, texels_per_metre: Some(20.0), ..Default::default() }), ..Default::default() };
    let out = bake(&world, &s, &mut go).unwrap();
    let p = placement(&out, floor);
    let page = &out.pages[p.page as usize];
    // The chart's extent in texels: the floor is 2 m square at 20 texels per metre.
    let uvs = p.page_uvs();
    let (lo, hi) = uvs.iter().fold((Vec2::splat(f32::MAX), Vec2::splat(f32::MIN)), |(lo, hi), &u| (lo.min(u), hi.max(u)));
    let texels = (hi - lo) * Vec2::new(page.width as f32, page.height as f32);
    for e in texels.to_array() {
        assert!((e - 40.0).abs() < 1.0, "chart extent {texels:?} texels, expected 40");
    }
}

#[test]
fn atlas_bakes_do_not_depend_on_the_thread_count() {
    let (mut world, _) = benchmark_scene();
    // Drop the boxes' lightmap UVs, so that some meshes are unwrapped and some repacked.
    let boxes: Vec<hecs::Entity> =
        world.query::<(hecs::Entity, &Mesh)>().iter().filter(|(_, m)| m.0.name != "floor").map(|(e, _)| e).collect();
    for e in boxes {
        let m = without_uvs((*world.get::<&Mesh>(e).unwrap().0).clone());
        world.insert_one(e, Mesh(Arc::new(m))).unwrap();
    }
    let s = BakeSettings { supersample: 2, ambient: true, kind: BakeKind::Radiance, ..atlas(256) };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| bake(&world, &s, &mut go).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.pages.len(), two.pages.len());
    for (a, b) in one.pages.iter().zip(&two.pages) {
        assert_eq!(bits(a), bits(b));
        assert_eq!(a.mask, b.mask);
    }
    for (a, b) in one.entities.iter().zip(&two.entities) {
        assert_eq!(a.result, b.result, "{}", a.name);
    }
    assert!(one.entities.iter().any(|e| matches!(&e.result, Baked::Atlas(p) if p.layout.generated)));
    assert!(one.entities.iter().any(|e| matches!(&e.result, Baked::Atlas(p) if !p.layout.generated)));
}

#[test]
fn a_bad_atlas_setting_is_refused_before_any_work() {
    let (world, _) = benchmark_scene();
    for a in [
        AtlasSettings { page_size: 8, ..Default::default() },
        AtlasSettings { page_size: 1 << 20, ..Default::default() },
        AtlasSettings { padding: 512, ..Default::default() },
        AtlasSettings { texels_per_metre: Some(f32::NAN), ..Default::default() },
        AtlasSettings { texels_per_metre: Some(0.0), ..Default::default() },
    ] {
        let s = BakeSettings { atlas: Some(a), ..Default::default() };
        let mut called = false;
        let r = bake(&world, &s, &mut |_| {
            called = true;
            std::ops::ControlFlow::Continue(())
        });
        assert!(matches!(r, Err(BakeError::InvalidSettings(_))), "{a:?}: {r:?}");
        assert!(!called, "{a:?}: refused before the first progress call");
    }
}
