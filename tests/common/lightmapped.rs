//! Lightmapped test geometry as code (meshes with a `TEXCOORD_1` atlas), shared by the bake tests and the bake benchmark.
#![allow(dead_code)]

use std::sync::Arc;

use raylit_systems::glam::{Vec2, Vec3};
use raylit_systems::*;

/// A floor quad `[-h, h]²` at height `y` facing +Y, with `TEXCOORD_1` = `uv_lo + (uv_hi − uv_lo) ·
/// ((x + h) / 2h, (z + h) / 2h)` (so v grows with z). Triangles: (0, 2, 1) and (0, 3, 2).
pub fn floor_mapped(h: f32, y: f32, uv_lo: f32, uv_hi: f32) -> MeshData {
    let positions = vec![Vec3::new(-h, y, -h), Vec3::new(h, y, -h), Vec3::new(h, y, h), Vec3::new(-h, y, h)];
    let s = uv_hi - uv_lo;
    let uv1 = positions.iter().map(|p| Vec2::new(uv_lo + s * (p.x + h) / (2.0 * h), uv_lo + s * (p.z + h) / (2.0 * h))).collect();
    MeshData { name: "floor".into(), positions, uv1, indices: vec![0, 2, 1, 0, 3, 2], ..Default::default() }
}

pub fn floor(h: f32) -> MeshData {
    floor_mapped(h, 0.0, 0.0, 1.0)
}

/// A closed box `[lo, hi]` with outward (counter-clockwise) faces, four vertices per face, and a
/// lightmap atlas: the six faces in a 3 × 2 grid of cells, each inset by `margin` (UV units).
pub fn cuboid(name: &str, lo: Vec3, hi: Vec3, margin: f32) -> MeshData {
    let c = (lo + hi) * 0.5;
    let e = (hi - lo) * 0.5;
    // (normal, a, b) with a × b = normal.
    let faces = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (Vec3::NEG_X, Vec3::Z, Vec3::Y),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (Vec3::NEG_Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::Y, Vec3::X),
    ];
    let mut m = MeshData { name: name.into(), ..Default::default() };
    for (f, (n, a, b)) in faces.iter().enumerate() {
        let (n, a, b) = (*n * e, *a * e, *b * e);
        let base = m.positions.len() as u32;
        for (sa, sb) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            m.positions.push(c + n + a * sa + b * sb);
        }
        let (cx, cy) = ((f % 3) as f32 / 3.0, (f / 3) as f32 / 2.0);
        let (w, h) = (1.0 / 3.0 - 2.0 * margin, 0.5 - 2.0 * margin);
        for (sa, sb) in [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)] {
            m.uv1.push(Vec2::new(cx + margin + sa * w, cy + margin + sb * h));
        }
        m.indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    m
}

pub fn spawn_mesh(world: &mut hecs::World, mesh: MeshData, material: Material) -> hecs::Entity {
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(mesh)), material))
}

pub fn spawn_point_light(world: &mut hecs::World, at: Vec3, intensity: f32) -> hecs::Entity {
    world.spawn((Transform::from_translation(at), PointLight { color: Vec3::ONE, intensity, range: None }))
}

pub fn grey(albedo: f32) -> Material {
    Material::phong(Vec3::splat(albedo), Vec3::ZERO, 1.0)
}

/// The benchmark scene: a 10 m floor with a lightmap UV set, a grid of 3 × 3 boxes standing on it
/// (atlas UVs), four point lights and an ambient light. Returns the world and the floor entity.
pub fn benchmark_scene() -> (hecs::World, hecs::Entity) {
    let mut world = hecs::World::new();
    let floor = spawn_mesh(&mut world, floor(5.0), grey(0.8));
    for i in 0..3 {
        for j in 0..3 {
            let c = Vec3::new(-3.0 + 3.0 * i as f32, 0.0, -3.0 + 3.0 * j as f32);
            let mesh = cuboid(&format!("box{i}{j}"), c + Vec3::new(-0.5, 0.0, -0.5), c + Vec3::new(0.5, 1.0 + 0.3 * j as f32, 0.5), 0.01);
            spawn_mesh(&mut world, mesh, grey(0.6));
        }
    }
    for (k, p) in [Vec3::new(-2.0, 3.0, -2.0), Vec3::new(2.0, 2.5, -1.5), Vec3::new(-1.5, 2.0, 2.0), Vec3::new(1.5, 3.5, 1.5)].iter().enumerate() {
        spawn_point_light(&mut world, *p, 10.0 + k as f32);
    }
    world.spawn((AmbientLight(Vec3::splat(0.05)),));
    (world, floor)
}
