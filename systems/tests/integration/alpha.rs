//! Surfaces that let rays through (`render::alpha`), against exact predictions, on both trace
//! paths: an alpha-mask hole pattern appears pixel for pixel in the image and in a shadow, a blended
//! pane composites and tints by its coverage, a single-sided back face is seen through but still
//! casts its shadow.
//!
//! The floor is a white 2 m × 2 m plane at y = 0; an orthographic camera looks straight down and
//! frames it exactly (32 × 32 pixels, 8 per texel of a 4 × 4 mask).

use std::f32::consts::{FRAC_1_SQRT_2, PI};
use std::sync::Arc;

use glam::{Quat, Vec2, Vec3, Vec4};
use hecs::World;
use raylit_systems::testing::shapes::{grid_plane, mapped};
use raylit_systems::*;

const SIZE: u32 = 32;

fn scene(camera_height: f32, to_light: Vec3, ambient: f32) -> World {
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(grid_plane(Vec2::splat(2.0), 1, 1))), Material::phong(Vec3::ONE, Vec3::ZERO, 1.0)));
    world.spawn((
        Transform { translation: Vec3::new(0.0, camera_height, 0.0), rotation: Quat::from_rotation_x(-PI / 2.0), scale: Vec3::ONE },
        Camera { projection: Projection::Orthographic { xmag: 1.0, ymag: 1.0 }, znear: 1e-3, zfar: None },
    ));
    let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, -to_light);
    world.spawn((Transform { rotation, ..Transform::IDENTITY }, DirectionalLight { color: Vec3::ONE, illuminance: 1.0 }));
    if ambient > 0.0 {
        world.spawn((AmbientLight(Vec3::splat(ambient)),));
    }
    world
}

/// Renders on the single-ray and the packet path, checks they agree bit for bit and that the f64
/// reference (its own implementation of the same rules) agrees to 1e-5, returns the film.
fn render(world: &mut World) -> Vec<Vec3> {
    let mut films = Vec::new();
    for path in [TracePath::Single, TracePath::Packet] {
        let settings = RenderSettings { width: SIZE, height: SIZE, path, ..Default::default() };
        films.push(render_frame(world, &mut BvhCache::default(), &settings).unwrap().film.pixels);
    }
    assert_eq!(films[0], films[1], "single rays and packets disagree");
    let settings = RenderSettings { width: SIZE, height: SIZE, ..Default::default() };
    let reference = render_reference(world, &settings, &ReferenceOptions::default()).unwrap();
    for (i, (a, b)) in films[0].iter().zip(&reference.film.pixels).enumerate() {
        assert!((a.as_dvec3() - *b).abs().max_element() < 1e-5, "pixel {i}: {a} vs the reference's {b}");
    }
    films.pop().unwrap()
}

/// A 4 × 4 alpha pattern (1: solid) and the red MASK material that uses it.
fn mask_material() -> (Material, [[bool; 4]; 4]) {
    let pattern = [[true, false, false, true], [false, true, true, false], [true, true, false, false], [false, false, true, true]];
    let texels = pattern.iter().flatten().map(|&solid| Vec4::new(1.0, 1.0, 1.0, if solid { 0.9 } else { 0.1 })).collect();
    let mut binding = TextureBinding::new(Arc::new(Texture::new(4, 4, texels)));
    binding.mag_filter = Filter::Nearest;
    let mut m = Material::phong(Vec3::new(1.0, 0.0, 0.0), Vec3::ZERO, 1.0);
    m.base_color_texture = Some(binding);
    m.alpha_mode = AlphaMode::Mask { cutoff: 0.5 };
    (m, pattern)
}

/// The texel of the mask under pixel (x, y): the plane's u runs with +x (pixel x), v with +z, and the
/// camera (turned −90° about X, so its up is −z) shows v = 0 at the top of the image.
fn solid_at(pattern: &[[bool; 4]; 4], x: u32, y: u32) -> bool {
    let (i, j) = ((x * 4 / SIZE) as usize, (y * 4 / SIZE) as usize);
    pattern[j][i]
}

#[test]
fn an_alpha_mask_hole_pattern_is_exact_in_the_image_and_in_its_shadow() {
    let (m, pattern) = mask_material();
    // Seen: the masked plane at y = 1 over the floor, lit from straight above.
    let mut world = scene(3.0, Vec3::Y, 0.0);
    world.spawn((Transform::from_translation(Vec3::Y), Mesh(Arc::new(grid_plane(Vec2::splat(2.0), 1, 1))), m.clone()));
    let film = render(&mut world);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let expected = if solid_at(&pattern, x, y) { Vec3::new(1.0, 0.0, 0.0) } else { Vec3::ONE };
            assert_eq!(film[(y * SIZE + x) as usize], expected, "pixel ({x}, {y}) of the image");
        }
    }
    // Its shadow: the plane moved 1 m along +x and above the camera (out of view), the light 45°
    // toward +x, so the shadow of the plane's texel (u, v) falls on the floor where the plane was.
    let mut world = scene(0.5, Vec3::new(FRAC_1_SQRT_2, FRAC_1_SQRT_2, 0.0), 0.0);
    world.spawn((Transform::from_translation(Vec3::new(1.0, 1.0, 0.0)), Mesh(Arc::new(grid_plane(Vec2::splat(2.0), 1, 1))), m));
    let film = render(&mut world);
    let lit = Vec3::splat(FRAC_1_SQRT_2);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let p = film[(y * SIZE + x) as usize];
            if solid_at(&pattern, x, y) {
                assert_eq!(p, Vec3::ZERO, "pixel ({x}, {y}) should be in shadow");
            } else {
                assert!((p - lit).abs().max_element() < 1e-6, "pixel ({x}, {y}) should be lit: {p}");
            }
        }
    }
}

/// A red pane of coverage 0.25 over the white floor, light from straight above: the pane shows
/// 0.25 of its own shading, the floor behind it 0.75 of its shading, which the pane's shadow dims
/// to 0.75: `0.25·(1, 0, 0) + 0.75·0.75·(1, 1, 1)`.
#[test]
fn a_blended_pane_composites_and_attenuates_by_its_coverage() {
    let mut pane = Material::phong(Vec3::new(1.0, 0.0, 0.0), Vec3::ZERO, 1.0);
    pane.alpha = 0.25;
    pane.alpha_mode = AlphaMode::Blend;
    let mut world = scene(3.0, Vec3::Y, 0.0);
    world.spawn((Transform::from_translation(Vec3::Y), Mesh(Arc::new(grid_plane(Vec2::splat(2.0), 1, 1))), pane));
    let film = render(&mut world);
    let expected = 0.25 * Vec3::new(1.0, 0.0, 0.0) + 0.75 * 0.75 * Vec3::ONE;
    for (i, p) in film.iter().enumerate() {
        assert!((*p - expected).abs().max_element() < 1e-6, "pixel {i}: {p} vs {expected}");
    }
}

/// A single-sided pane facing down between the camera and the floor: the camera sees through its
/// back to the floor, which the pane still shadows (only ambient 0.1 is left). Double-sided, the
/// pane itself is seen.
#[test]
fn a_single_sided_back_face_is_seen_through_but_still_casts_its_shadow() {
    let facing_down = mapped(grid_plane(Vec2::splat(2.0), 1, 1), |p| Vec3::new(p.x, -p.y, p.z));
    let mut facing_down = facing_down;
    for n in &mut facing_down.normals {
        *n = -*n;
    }
    for tri in facing_down.indices.chunks_exact_mut(3) {
        tri.swap(1, 2);
    }
    for double_sided in [false, true] {
        let mut pane = Material::phong(Vec3::new(0.0, 1.0, 0.0), Vec3::ZERO, 1.0);
        pane.double_sided = double_sided;
        let mut world = scene(3.0, Vec3::Y, 0.1);
        world.spawn((Transform::from_translation(Vec3::Y), Mesh(Arc::new(facing_down.clone())), pane));
        let film = render(&mut world);
        let centre = film[(SIZE / 2 * SIZE + SIZE / 2) as usize];
        let expected = if double_sided { Vec3::new(0.0, 1.1, 0.0) } else { Vec3::splat(0.1) };
        assert!((centre - expected).abs().max_element() < 1e-6, "double-sided {double_sided}: {centre} vs {expected}");
    }
}
