//! Stress test 6 and the robustness audit: degenerate input never changes an image, never panics and
//! never yields a NaN pixel.

use std::sync::Arc;

use crate::common::*;
use raylit_systems::stats::TraversalCounts;
use raylit_systems::glam::{Vec2, Vec3, Vec4};
use raylit_systems::accel::ray::Ray;
use raylit_systems::*;

/// Appends five degenerate triangles: a repeated vertex, three equal vertices, three exactly collinear
/// (dyadic) vertices, one NaN vertex, one infinite vertex. Attributes are extended to match.
fn add_degenerates(m: &MeshData) -> MeshData {
    let mut m = m.clone();
    let base = m.positions.len() as u32;
    let d = Vec3::new(0.5, 0.25, -0.125);
    let p = Vec3::new(0.25, 0.5, 0.125);
    m.positions.extend([p, p + d, p + 3.0 * d, Vec3::new(f32::NAN, 0.0, 0.0), Vec3::new(0.0, f32::INFINITY, 1.0)]);
    m.indices.extend([0, 0, 1, 2, 2, 2, base, base + 1, base + 2, base, base + 3, 1, base + 4, 0, 1]);
    let extra = 5;
    if !m.normals.is_empty() {
        m.normals.extend(std::iter::repeat_n(Vec3::Y, extra));
    }
    if !m.uv0.is_empty() {
        m.uv0.extend(std::iter::repeat_n(Vec2::ZERO, extra));
    }
    if !m.colors.is_empty() {
        m.colors.extend(std::iter::repeat_n(Vec4::ONE, extra));
    }
    m
}

/// Pass: 0 pixels differ (any bit) with degenerate triangles added, with or without dropping them
/// first; `drop_degenerate_triangles` reports exactly the 5 per mesh, and so does the BVH build.
#[test]
fn degenerate_triangles_leave_the_image_bit_identical() {
    println!("stress_degenerate (6): pixels changed by degenerate triangles (criterion: 0), triangles dropped");
    let mut total = 0;
    for mut s in suite() {
        let base = s.render().film;
        let meshes = s.meshes();
        for (e, m) in &meshes {
            s.set_mesh(*e, add_degenerates(m));
        }
        let (out, cache) = s.render_keep();
        let with = base.pixels.iter().zip(&out.film.pixels).filter(|(a, b)| a != b).count();
        let mut reported = 0;
        for (e, m) in &meshes {
            let mut d = add_degenerates(m);
            reported += d.drop_degenerate_triangles();
            assert_eq!(d.triangle_count(), m.triangle_count());
            s.set_mesh(*e, d);
        }
        let dropped = s.render().film;
        let after = base.pixels.iter().zip(&dropped.pixels).filter(|(a, b)| a != b).count();
        println!(
            "  {:<20} with: {with}, after drop: {after}; dropped by drop_degenerate_triangles: {reported}, by the BVH build: {}",
            s.name, cache.counters.dropped_triangles
        );
        assert_eq!(reported, 5 * meshes.len());
        assert_eq!(cache.counters.dropped_triangles as usize, 5 * meshes.len());
        total += with + after;
    }
    assert_eq!(total, 0);
}

/// Pass: every untraceable ray misses (and is unoccluded) with 0 BVH nodes visited.
#[test]
fn nan_inf_and_zero_rays_miss_without_touching_the_tree() {
    let (_w, cache) = single_mesh_bvh(icosphere(2, 0.0));
    let o = Vec3::new(0.0, 0.0, 3.0);
    let d = Vec3::NEG_Z;
    let rays = [
        ("NaN origin", Ray::new(Vec3::new(f32::NAN, 0.0, 3.0), d, 0.0, f32::INFINITY)),
        ("inf origin", Ray::new(Vec3::new(0.0, f32::INFINITY, 3.0), d, 0.0, f32::INFINITY)),
        ("NaN direction", Ray::new(o, Vec3::new(0.0, f32::NAN, -1.0), 0.0, f32::INFINITY)),
        ("inf direction", Ray::new(o, Vec3::new(0.0, 0.0, f32::NEG_INFINITY), 0.0, f32::INFINITY)),
        ("zero direction", Ray::new(o, Vec3::ZERO, 0.0, f32::INFINITY)),
        ("subnormal direction", Ray::new(o, Vec3::new(0.0, 0.0, -1e-40), 0.0, f32::INFINITY)),
        ("NaN t_min", Ray::new(o, d, f32::NAN, f32::INFINITY)),
        ("NaN t_max", Ray::new(o, d, 0.0, f32::NAN)),
        ("empty range", Ray::new(o, d, 5.0, 1.0)),
    ];
    println!("stress_degenerate (6): nodes visited by untraceable rays (criterion: 0 each, and a miss)");
    let mut total = 0;
    for (name, r) in rays {
        let mut c = TraversalCounts::default();
        let hit = cache.scene.intersect(&r, &mut c);
        let occluded = cache.scene.occluded(&r, &mut c);
        println!("  {name:<20} nodes {} hit {} occluded {occluded}", c.nodes, hit.is_hit());
        assert!(!hit.is_hit() && !occluded, "{name}");
        total += c.nodes;
    }
    assert_eq!(total, 0);
    // The control: the same ray, made valid, visits the tree and hits.
    let mut c = TraversalCounts::default();
    assert!(cache.scene.intersect(&Ray::new(o, d, 0.0, f32::INFINITY), &mut c).is_hit());
    assert!(c.nodes > 0);
}

fn all_finite(out: &FrameOutput) -> usize {
    out.film.pixels.iter().filter(|p| !p.is_finite()).count()
}

/// The robustness audit: each case renders without a panic and with 0 non-finite pixels, and (where
/// the expected value is known) with the documented result.
#[test]
fn degenerate_scenes_render_finite_images() {
    println!("stress_degenerate (audit): non-finite pixels per case (criterion: 0)");
    let mut total = 0;
    let mut report = |name: &str, out: &FrameOutput| {
        let bad = all_finite(out);
        println!("  {name:<40} {bad}");
        total += bad;
    };

    // A point light exactly on the floor's surface (at a vertex) and one exactly at a box corner.
    let mut s = box_on_plane();
    s.add_light(Vec3::new(1.0, 0.0, 1.0), PointLight { color: Vec3::ONE, intensity: 1.0, range: None });
    s.add_light(Vec3::new(2.0, 0.0, 2.0), PointLight { color: Vec3::ONE, intensity: 1.0, range: None });
    s.settings.falloff = Falloff::InverseSquare;
    report("lights on a surface (inverse square)", &s.render());

    // A light inside a closed box: the box's outside and the floor get nothing from it.
    let mut s = box_on_plane();
    s.add_light(Vec3::new(0.0, 0.75, 0.0), PointLight { color: Vec3::ONE, intensity: 100.0, range: None });
    let with = s.render();
    let without = box_on_plane().render();
    report("light inside a closed box", &with);
    assert_eq!(with.film, without.film, "a light inside a closed box must not change the image");

    // The camera inside a closed sphere, looking at its inside with a light inside too.
    let mut s = SuiteScene::new_empty("camera_inside");
    s.add(Transform { scale: Vec3::splat(3.0), ..Transform::IDENTITY }, Arc::new(icosphere(3, 0.0)), glossy(Vec3::splat(0.7), 8.0));
    s.add_light(Vec3::new(0.5, 0.5, 0.0), PointLight { color: Vec3::ONE, intensity: 1.0, range: None });
    let out = s.render();
    report("camera and light inside a sphere", &out);
    assert_eq!(out.stats.primary_hits, out.stats.primary_rays, "every ray from inside hits");

    // Zero-length and NaN vertex normals.
    let mut s = sphere_on_plane();
    for (e, m) in s.meshes() {
        let mut m = (*m).clone();
        if !m.normals.is_empty() {
            for (i, n) in m.normals.iter_mut().enumerate() {
                *n = if i % 2 == 0 { Vec3::ZERO } else { Vec3::NAN };
            }
        }
        s.set_mesh(e, m);
    }
    report("zero and NaN vertex normals", &s.render());

    // A mesh that fails validation (index out of range) is skipped; a texture with missing texels.
    let mut s = textured_floor();
    let mut broken = plane(1.0, 2, false);
    broken.indices.push(999);
    broken.indices.extend([0, 1]);
    s.add(Transform::IDENTITY, Arc::new(broken), matte(Vec3::ONE));
    let mut m = matte(Vec3::ONE);
    m.base_color_texture = Some(TextureBinding::new(Arc::new(Texture::new(4, 4, vec![Vec4::ONE; 3]))));
    s.add(Transform::from_translation(Vec3::new(0.0, 0.2, 0.0)), Arc::new(plane(0.5, 1, false)), m);
    let (out, cache) = s.render_keep();
    report("invalid mesh + short texture", &out);
    assert_eq!(cache.counters.invalid_meshes, 1);

    // NaN material values, a NaN light intensity and a NaN camera field of view.
    let mut s = sphere_on_plane();
    let e = s.meshes()[0].0;
    s.world.get::<&mut Material>(e).unwrap().shininess = f32::NAN;
    s.world.get::<&mut Material>(e).unwrap().ambient = Vec3::NAN;
    s.add_light(Vec3::new(0.0, 3.0, 0.0), PointLight { color: Vec3::ONE, intensity: f32::NAN, range: None });
    report("NaN material and light values", &s.render());
    let mut s = sphere_on_plane();
    s.world.get::<&mut Camera>(s.camera).unwrap().projection = Projection::Perspective { yfov: f32::NAN, aspect_ratio: None };
    // A camera that can show nothing is an error that says why, not a black frame.
    let err = render_frame(&mut s.world, &mut BvhCache::default(), &s.settings).unwrap_err();
    assert!(matches!(&err, RenderError::DegenerateCamera(why) if why.contains("yfov NaN")), "{err}");
    assert_eq!(total, 0);
}

/// An instance scaled by 1e-39 has a finite transform in f64 whose inverse overflows f32: it is left
/// out of the scene's tree (a ray carried into its space would be infinite), and a ray that is not
/// finite in an instance's space misses the instance instead of entering its tree's unused children
/// (which once overran the walk's stack).
#[test]
fn an_instance_whose_inverse_overflows_f32_is_left_out_and_non_finite_local_rays_miss() {
    let mut s = sphere_on_plane();
    let tiny = Transform { scale: Vec3::splat(1e-39), ..Transform::from_translation(Vec3::new(0.0, 0.5, 0.0)) };
    s.add(tiny, Arc::new(plane(1.0, 2, false)), matte(Vec3::ONE));
    let (out, cache) = s.render_keep();
    assert_eq!(all_finite(&out), 0, "non-finite pixels");
    assert_eq!(cache.counters.skipped_instances, 1, "the tiny instance is left out");

    let (_, cache) = crate::common::single_mesh_bvh(plane(1.0, 4, false));
    let blas = &cache.scene.instances[0].blas;
    for (o, d) in [
        (Vec3::new(f32::NAN, 1.0, 0.0), Vec3::NEG_Y),
        (Vec3::new(0.0, f32::INFINITY, 0.0), Vec3::NEG_Y),
        (Vec3::new(0.1, 1.0, 0.2), Vec3::new(0.0, f32::NEG_INFINITY, 0.0)),
        (Vec3::new(0.1, 1.0, 0.2), Vec3::new(f32::NAN, -1.0, 0.0)),
    ] {
        let ray = raylit_systems::accel::intersect::TraversalRay::new(&Ray::new(o, d, 0.0, f32::INFINITY));
        assert!(!blas.occluded(&ray, &mut TraversalCounts::default()), "{o} {d}");
        let mut hit = raylit_systems::accel::ray::Hit::MISS;
        assert!(!blas.intersect_closest(&ray, 0, &mut hit, &mut TraversalCounts::default()), "{o} {d}");
    }
    // The same walk with a finite ray still hits.
    let ray = raylit_systems::accel::intersect::TraversalRay::new(&Ray::new(Vec3::new(0.1, 1.0, 0.2), Vec3::NEG_Y, 0.0, f32::INFINITY));
    assert!(blas.occluded(&ray, &mut TraversalCounts::default()));
}
