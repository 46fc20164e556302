//! Materials per texel against closed forms: the metallic-roughness texture's channels feed the
//! mapping, occlusion scales ambient, a normal map of a known tilt gives the predicted `n·l`.
//!
//! Every scene is a 2 m × 2 m plane facing +Y, seen straight down by an orthographic camera that
//! frames it exactly (pixel column < half: `u < 0.5`), lit by a directional light.

use std::f32::consts::PI;
use std::sync::Arc;

use glam::{Quat, Vec2, Vec3, Vec4};
use hecs::World;
use raylit_systems::shade::metallic_roughness::LOBE_KNEE;
use raylit_systems::testing::shapes::grid_plane;
use raylit_systems::*;

const SIZE: u32 = 32;

/// The plane with `material`, the camera, and a light of illuminance `e` arriving from the direction
/// `to_light` (unit); ambient `la`.
fn render_plane(mut mesh: MeshData, material: Material, to_light: Vec3, e: f32, la: f32) -> Vec<Vec3> {
    mesh.name = "plane".into();
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(mesh)), material));
    // Looking down −Y: the camera's −Z turned onto −Y.
    let down = Quat::from_rotation_x(-PI / 2.0);
    world.spawn((
        Transform { translation: Vec3::new(0.0, 3.0, 0.0), rotation: down, scale: Vec3::ONE },
        Camera { projection: Projection::Orthographic { xmag: 1.0, ymag: 1.0 }, znear: 1e-3, zfar: None },
    ));
    // A directional light shines down its local −Z: turn −Z onto −to_light.
    let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, -to_light);
    world.spawn((Transform { rotation, ..Transform::IDENTITY }, DirectionalLight { color: Vec3::ONE, illuminance: e }));
    if la > 0.0 {
        world.spawn((AmbientLight(Vec3::splat(la)),));
    }
    let settings = RenderSettings { width: SIZE, height: SIZE, ..Default::default() };
    render_frame(&mut world, &mut BvhCache::default(), &settings).unwrap().film.pixels
}

fn texture(width: u32, height: u32, texels: Vec<Vec4>) -> TextureBinding {
    let mut b = TextureBinding::new(Arc::new(Texture::new(width, height, texels)));
    b.mag_filter = Filter::Nearest;
    b
}

fn close(a: Vec3, b: Vec3, what: &str) {
    assert!((a - b).abs().max_element() <= 2e-6 * b.abs().max_element().max(1.0), "{what}: {a} vs predicted {b}");
}

/// A 2 × 1 metallic-roughness texture: left texel (G 1, B 0) a rough dielectric, right texel
/// (G 0.5, B 1) a metal of roughness 0.5. With the light 60° from the normal and the eye along it,
/// `n·l = cos 60°` and `n·h = cos 30°`, and the mapping gives, for base colour `c`:
/// dielectric `E·(n·l)·(0.96·c + 0.04) + L_a·(0.96·c + 0.04)`;
/// metal `E·((n·l)·(1 − w)·c + w·(38/8)·c·(n·h)^30) + L_a·c` with `w = 1 − e^(−30/8)` (ns = 30).
#[test]
fn a_metallic_roughness_checker_gives_two_predicted_values() {
    let base = Vec3::new(0.9, 0.5, 0.1);
    let m = Material { metallic_roughness: Some(MetallicRoughness {
        base_color: base,
        metallic: 1.0,
        roughness: 1.0,
        texture: Some(texture(2, 1, vec![Vec4::new(0.0, 1.0, 0.0, 1.0), Vec4::new(0.0, 0.5, 1.0, 1.0)])),
        dielectric_f0: Vec3::splat(0.04),
    }), ..Material::default() };
    let theta = 60f32.to_radians();
    let to_light = Vec3::new(0.0, theta.cos(), theta.sin());
    let (e, la) = (2.0, 0.25);
    let film = render_plane(grid_plane(Vec2::splat(2.0), 1, 1), m, to_light, e, la);
    let (n_l, n_h) = (theta.cos(), (theta / 2.0).cos());
    let dielectric = 0.96 * base + Vec3::splat(0.04);
    let w = 1.0 - (-30.0f32 / LOBE_KNEE).exp();
    let predicted = [e * n_l * dielectric + la * dielectric, e * (n_l * (1.0 - w) * base + w * 38.0 / 8.0 * base * n_h.powf(30.0)) + la * base];
    for y in [4, SIZE / 2, SIZE - 5] {
        close(film[(y * SIZE + SIZE / 4) as usize], predicted[0], "left (dielectric) texel");
        close(film[(y * SIZE + 3 * SIZE / 4) as usize], predicted[1], "right (metal) texel");
    }
}

/// Occlusion `o` with strength `k` scales the ambient term by exactly `1 + k·(o − 1)`.
#[test]
fn occlusion_scales_ambient_exactly() {
    let r_a = Vec3::new(0.8, 0.6, 0.4);
    let la = 0.5;
    for (o, k) in [(0.25f32, 1.0f32), (0.25, 0.5), (0.0, 0.0), (1.0, 1.0)] {
        let mut m = Material::phong(Vec3::ZERO, Vec3::ZERO, 1.0);
        m.ambient = r_a;
        m.occlusion_texture = Some(OcclusionTexture { binding: texture(1, 1, vec![Vec4::new(o, 0.7, 0.7, 1.0)]), strength: k });
        let film = render_plane(grid_plane(Vec2::splat(2.0), 1, 1), m, Vec3::Y, 0.0, la);
        let predicted = la * r_a * (1.0 + k * (o - 1.0));
        close(film[(SIZE / 2 * SIZE + SIZE / 2) as usize], predicted, &format!("occlusion {o}, strength {k}"));
    }
}

/// A normal map whose texels all encode the tangent-space normal `(sin φ, 0, cos φ)` tilts the
/// shading normal by φ toward the tangent (+X): with the light in the XY plane at α from +Y, a
/// Lambertian surface shows `E·r_d·cos(α − φ)` (and `cos α` without the map). `scale` multiplies the
/// tangent-space x before normalising: the tilt becomes `atan(scale · tan φ)`.
#[test]
fn a_normal_map_of_known_tilt_gives_the_predicted_n_dot_l() {
    let (phi, alpha) = (30f32.to_radians(), 45f32.to_radians());
    let to_light = Vec3::new(alpha.sin(), alpha.cos(), 0.0);
    let r_d = 0.5;
    let encoded = Vec4::new(0.5 * (phi.sin() + 1.0), 0.5, 0.5 * (phi.cos() + 1.0), 1.0);
    let mut plane = grid_plane(Vec2::splat(2.0), 1, 1);
    plane.tangents = vec![Vec4::new(1.0, 0.0, 0.0, 1.0); plane.positions.len()];
    for (scale, with_map) in [(1.0f32, true), (2.0, true), (1.0, false)] {
        let mut m = Material::phong(Vec3::splat(r_d), Vec3::ZERO, 1.0);
        if with_map {
            m.normal_texture = Some(NormalTexture { binding: texture(1, 1, vec![encoded]), scale });
        }
        let film = render_plane(plane.clone(), m, to_light, 1.0, 0.0);
        let tilt = if with_map { (scale * phi.tan()).atan() } else { 0.0 };
        let predicted = Vec3::splat(r_d * (alpha - tilt).cos());
        close(film[(SIZE / 2 * SIZE + SIZE / 2) as usize], predicted, &format!("scale {scale}, map {with_map}"));
    }
}

/// Seen from its back, a normal-mapped surface uses the whole tangent frame negated (as the
/// Khronos sample viewer does for back faces): the mapped normal is the front's, negated. The plane
/// is turned over by 180° about Z (winding kept, so the camera above sees its back face): its front
/// mapped normal is `(−sin φ, −cos φ, 0)`, so the back shows `(sin φ, cos φ, 0)` and `cos(α − φ)`.
#[test]
fn a_back_face_turns_the_normal_map_with_it() {
    let phi = 30f32.to_radians();
    let alpha = 45f32.to_radians();
    let mut plane = grid_plane(Vec2::splat(2.0), 1, 1);
    plane.tangents = vec![Vec4::new(1.0, 0.0, 0.0, 1.0); plane.positions.len()];
    let encoded = Vec4::new(0.5 * (phi.sin() + 1.0), 0.5, 0.5 * (phi.cos() + 1.0), 1.0);
    let mut m = Material::phong(Vec3::splat(1.0), Vec3::ZERO, 1.0);
    m.normal_texture = Some(NormalTexture { binding: texture(1, 1, vec![encoded]), scale: 1.0 });
    let mut world_plane = plane.clone();
    for p in &mut world_plane.positions {
        *p = Vec3::new(-p.x, -p.y, p.z);
    }
    for n in &mut world_plane.normals {
        *n = Vec3::new(-n.x, -n.y, n.z);
    }
    for t in &mut world_plane.tangents {
        *t = Vec4::new(-t.x, -t.y, t.z, t.w);
    }
    let to_light = Vec3::new(alpha.sin(), alpha.cos(), 0.0);
    let film = render_plane(world_plane, m, to_light, 1.0, 0.0);
    let predicted = Vec3::splat((alpha - phi).cos());
    close(film[(SIZE / 2 * SIZE + SIZE / 2) as usize], predicted, "back face");
}

/// An unlit material shows its base colour times the texture, whatever the lights.
#[test]
fn an_unlit_material_shows_its_colour() {
    let mut m = Material::phong(Vec3::new(0.2, 0.4, 0.6), Vec3::splat(0.5), 10.0);
    m.unlit = true;
    m.base_color_texture = Some(texture(1, 1, vec![Vec4::new(0.5, 1.0, 1.0, 1.0)]));
    let film = render_plane(grid_plane(Vec2::splat(2.0), 1, 1), m, Vec3::Y, 5.0, 0.5);
    close(film[(SIZE / 2 * SIZE + SIZE / 2) as usize], Vec3::new(0.1, 0.4, 0.6), "unlit");
}
