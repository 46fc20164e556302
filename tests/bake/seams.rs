//! Seam stitching: a smooth sphere unwrapped into an atlas (the unwrapper cuts it into charts), lit by
//! a point light; the step between the two bilinear lookups along each seam, measured by brute force on
//! the page, before and after stitching.

use std::collections::HashMap;
use std::sync::Arc;

use raylit::bake::*;
use raylit_systems::glam::{DVec2, Vec3};
use raylit_systems::*;

use super::common::icosphere;
use super::common::lightmapped::*;
use super::{bits, go};

/// The seams of a placement found from its layout alone: layout edges whose two mesh vertices are one
/// 3D edge used by two triangles at different page coordinates, in page texels, the ends matched.
fn seams_of(p: &AtlasPlacement, page: &Lightmap) -> Vec<[DVec2; 4]> {
    let size = DVec2::new(page.width as f64, page.height as f64);
    let uvs: Vec<DVec2> = p.page_uvs().iter().map(|u| u.as_dvec2() * size).collect();
    let mut edges: HashMap<(u32, u32), Vec<(DVec2, DVec2)>> = HashMap::new();
    for tri in p.layout.indices.chunks_exact(3) {
        for e in 0..3 {
            let (i, j) = (tri[e], tri[(e + 1) % 3]);
            let (si, sj) = (p.layout.source[i as usize], p.layout.source[j as usize]);
            let (key, ends) = if si < sj { ((si, sj), (i, j)) } else { ((sj, si), (j, i)) };
            edges.entry(key).or_default().push((uvs[ends.0 as usize], uvs[ends.1 as usize]));
        }
    }
    edges.into_values().filter(|u| u.len() == 2 && (u[0].0 != u[1].0 || u[0].1 != u[1].1)).map(|u| [u[0].0, u[0].1, u[1].0, u[1].1]).collect()
}

/// A GPU's bilinear lookup at page texel coordinates `q` (texel centres at +½, clamp to edge), or
/// `None` where it would read a texel without a value.
fn lookup(page: &Lightmap, q: DVec2) -> Option<Vec3> {
    let f = q - DVec2::splat(0.5);
    let (x0, y0) = (f.x.floor(), f.y.floor());
    let (ax, ay) = ((f.x - x0) as f32, (f.y - y0) as f32);
    let at = |x: f64, y: f64| (x.clamp(0.0, page.width as f64 - 1.0) as u32, y.clamp(0.0, page.height as f64 - 1.0) as u32);
    let mut sum = Vec3::ZERO;
    for (dx, dy, w) in [(0.0, 0.0, (1.0 - ax) * (1.0 - ay)), (1.0, 0.0, ax * (1.0 - ay)), (0.0, 1.0, (1.0 - ax) * ay), (1.0, 1.0, ax * ay)] {
        let (x, y) = at(x0 + dx, y0 + dy);
        if w > 0.0 {
            if !Lightmap::is_valid(page.state(x, y)) {
                return None;
            }
            sum += page.get(x, y) * w;
        }
    }
    Some(sum)
}

/// The largest step along the seams: the two lookups at 16 points per texel of each seam (ends
/// included), largest over RGB; and how many points were compared.
fn largest_step(page: &Lightmap, seams: &[[DVec2; 4]]) -> (f32, usize) {
    let (mut largest, mut points) = (0.0f32, 0);
    for s in seams {
        let n = (16.0 * (s[1] - s[0]).length().max((s[3] - s[2]).length())).ceil() as usize;
        for k in 0..=n {
            let f = k as f64 / n as f64;
            if let (Some(a), Some(b)) = (lookup(page, s[0].lerp(s[1], f)), lookup(page, s[2].lerp(s[3], f))) {
                largest = largest.max((a - b).abs().max_element());
                points += 1;
            }
        }
    }
    (largest, points)
}

/// A smooth unit sphere (1280 triangles, vertex normals, no lightmap UVs) lit by a point light, baked
/// into a 128-texel atlas page; with and without stitching.
fn sphere_bake(stitch_seams: bool) -> (BakeOutput, hecs::Entity) {
    let mut world = hecs::World::new();
    let sphere = world.spawn((Transform::IDENTITY, Mesh(Arc::new(icosphere(3, 0.0))), grey(0.5)));
    spawn_point_light(&mut world, Vec3::new(2.0, 1.5, 1.0), 8.0);
    let settings = BakeSettings { atlas: Some(AtlasSettings { page_size: 128, ..Default::default() }), stitch_seams, ..Default::default() };
    (bake(&world, &settings, &mut go).unwrap(), sphere)
}

#[test]
fn stitching_erases_the_step_along_the_seams_of_an_unwrapped_sphere() {
    let (plain, sphere) = sphere_bake(false);
    let (stitched, _) = sphere_bake(true);
    let e = stitched.entities.iter().find(|e| e.entity == sphere).unwrap();
    let Baked::Atlas(p) = &e.result else { panic!("expected an atlas placement") };
    let seams = seams_of(p, &stitched.pages[0]);
    assert!(seams.len() > 20, "the unwrapper cut the sphere into charts ({} seams)", seams.len());
    let (before, points) = largest_step(&plain.pages[0], &seams);
    let (after, points_after) = largest_step(&stitched.pages[0], &seams);
    let brightest = plain.pages[0].texels.iter().map(|t| t.max_element()).fold(0.0, f32::max);
    let s = e.stats;
    println!(
        "{} seams, {points} points compared: largest step {before:.5} before, {after:.5} after ({:.1} %), brightest texel {brightest:.4}; \
         the bake's own figures: {} samples, {:.5} before, {:.5} after; stitching {:.2} ms of a {:.1} ms bake",
        seams.len(),
        100.0 * after / before,
        s.seam_samples,
        s.seam_step_before,
        s.seam_step_after,
        s.seam_seconds * 1e3,
        stitched.stats.seconds * 1e3,
    );
    assert_eq!(points, points_after, "stitching changes no texel state");
    // Visible: over 1 % of the brightest texel (2.5 steps of an 8-bit display there).
    assert!(before > 0.01 * brightest, "a visible step before: {before} of {brightest}");
    assert!(after < 0.15 * before, "{after} after, {before} before");
    // The bake's own figures, from its sample points, say the same.
    assert!(s.seam_samples > 100 && s.seam_step_before > 0.01 * brightest && s.seam_step_after < 0.05 * s.seam_step_before, "{s:?}");
    // Unstitched, the bake reports no seam work.
    let off = plain.entities[0].stats;
    assert_eq!((off.seam_samples, off.seam_step_before, off.seam_step_after), (0, 0.0, 0.0));
}

#[test]
fn stitching_changes_only_texels_a_seam_lookup_reads() {
    let (plain, sphere) = sphere_bake(false);
    let (stitched, _) = sphere_bake(true);
    let (a, b) = (&plain.pages[0], &stitched.pages[0]);
    assert_eq!(a.mask, b.mask);
    let e = stitched.entities.iter().find(|e| e.entity == sphere).unwrap();
    let Baked::Atlas(p) = &e.result else { panic!("expected an atlas placement") };
    let seams = seams_of(p, b);
    let near = |q: DVec2| {
        seams.iter().any(|s| {
            [(s[0], s[1]), (s[2], s[3])].iter().any(|&(u, v)| {
                let t = ((q - u).dot(v - u) / (v - u).length_squared()).clamp(0.0, 1.0);
                let d = q - u.lerp(v, t);
                // A lookup reads texels less than one texel away on each axis: within √2.
                d.length() < std::f64::consts::SQRT_2 + 1e-9
            })
        })
    };
    let mut changed = 0;
    for y in 0..a.height {
        for x in 0..a.width {
            if a.get(x, y) != b.get(x, y) {
                assert!(near(DVec2::new(x as f64 + 0.5, y as f64 + 0.5)), "texel ({x}, {y}) changed away from every seam");
                changed += 1;
            }
        }
    }
    assert!(changed > 50, "{changed} texels changed");
}

#[test]
fn a_map_without_seams_is_the_same_stitched_or_not() {
    // A floor over its own TEXCOORD_1 (one chart) and a box whose faces are charts of their own but
    // meet at hard edges (flat normals): no seam to stitch, the same bits either way.
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(1.0), grey(0.5));
    let block = spawn_mesh(&mut world, cuboid("box", Vec3::new(-0.2, 0.0, -0.2), Vec3::new(0.2, 0.4, 0.2), 0.02), grey(0.5));
    spawn_point_light(&mut world, Vec3::new(0.5, 2.0, 0.3), 6.0);
    let on = BakeSettings { resolution: Resolution::Fixed(32), ..Default::default() };
    let off = BakeSettings { stitch_seams: false, ..on.clone() };
    let (a, b) = (bake(&world, &on, &mut go).unwrap(), bake(&world, &off, &mut go).unwrap());
    for e in [floor, block] {
        assert_eq!(bits(super::lightmap(&a, e)), bits(super::lightmap(&b, e)));
    }
    assert_eq!(a.stats.seam_samples, 0);
}
