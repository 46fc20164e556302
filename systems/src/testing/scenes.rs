//! Test and benchmark geometry as code: one place that builds the scenes the tests, benchmarks and
//! the profiler use (icospheres, ground grids, the peers' sphere and sliver scenes, triangle soups),
//! each as a [`World`] with a camera and a point light.
//!
//! The sphere and sliver layouts follow the peers' `make_scenes.py` (same triangle counts, extents and
//! cameras); their random jitter comes from raylit's own generator, so the scenes are the same kind,
//! not the same triangles.

use std::sync::Arc;

use glam::{Quat, Vec3};
use hecs::World;

use crate::scene::components::{Camera, Material, Mesh, MeshData, PointLight, Projection, Transform};
use crate::testing::rng::Rng;
use crate::testing::shapes;

/// A unit icosphere with `20·4^level` triangles (shared vertices, outward winding): [`shapes::icosphere`].
pub fn icosphere(level: u32) -> MeshData {
    MeshData { name: format!("icosphere{level}"), ..shapes::icosphere(level) }
}

/// `n × n` quads (`2n²` triangles) covering `[x0, x1] × [z0, z1]` at height `y`, facing +y.
pub fn ground_grid(x0: f32, x1: f32, z0: f32, z1: f32, n: u32, y: f32) -> MeshData {
    let mut positions = Vec::new();
    for i in 0..=n {
        for j in 0..=n {
            let x = x0 + (x1 - x0) * i as f32 / n as f32;
            let z = z0 + (z1 - z0) * j as f32 / n as f32;
            positions.push(Vec3::new(x, y, z));
        }
    }
    let id = |i: u32, j: u32| i * (n + 1) + j;
    let mut indices = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            indices.extend([a, c, b, a, d, c]);
        }
    }
    MeshData { name: "ground".into(), positions, indices, ..Default::default() }
}

/// Concatenates meshes transformed by `(scale, translation)` into one mesh.
pub fn merge(parts: &[(&MeshData, f32, Vec3)]) -> MeshData {
    let mut out = MeshData { name: "merged".into(), ..Default::default() };
    let with_normals = parts.iter().all(|(m, ..)| !m.normals.is_empty());
    for (m, s, t) in parts {
        let base = out.positions.len() as u32;
        out.positions.extend(m.positions.iter().map(|&p| p * *s + *t));
        if with_normals {
            out.normals.extend_from_slice(&m.normals);
        }
        out.indices.extend(m.indices.iter().map(|&i| i + base));
    }
    out
}

/// Spawns a perspective camera at `eye` looking at `at` (+Y up), 45° vertical field of view.
pub fn spawn_camera(world: &mut World, eye: Vec3, at: Vec3, yfov_degrees: f32) -> hecs::Entity {
    let forward = (at - eye).normalize();
    let z = -forward;
    let x = Vec3::Y.cross(z).normalize();
    let y = z.cross(x);
    let rotation = Quat::from_mat3(&glam::Mat3::from_cols(x, y, z));
    let camera = Camera {
        projection: Projection::Perspective { yfov: yfov_degrees.to_radians(), aspect_ratio: None },
        znear: 1e-3,
        zfar: None,
    };
    world.spawn((Transform { translation: eye, rotation, scale: Vec3::ONE }, camera))
}

/// A point light of `intensity` candela at `p`.
pub fn spawn_light(world: &mut World, p: Vec3, intensity: f32) {
    world.spawn((Transform::from_translation(p), PointLight { color: Vec3::ONE, intensity, range: None }));
}

fn grey() -> Material {
    Material::phong(Vec3::splat(0.8), Vec3::splat(0.04), 16.0)
}

/// The peers' bounding-box camera (`suggest_camera` in `make_scenes.py`): look at the box centre from
/// direction (-0.5, 0.8, 1.0) at 0.55× the distance where the bounding sphere fits the 45° field of
/// view; the light at twice the bounding radius from the centre along (0.35, 1.0, 0.25).
pub fn peers_camera(world: &mut World, lo: Vec3, hi: Vec3) {
    let c = 0.5 * (lo + hi);
    let r = 0.5 * (hi - lo).length();
    let eye = c + Vec3::new(-0.5, 0.8, 1.0).normalize() * (0.55 * r / (22.5f32).to_radians().sin());
    spawn_camera(world, eye, c, 45.0);
    spawn_light(world, c + Vec3::new(0.35, 1.0, 0.25).normalize() * 2.0 * r, 1000.0);
}

/// `k × k` jittered icospheres of subdivision `level` resting on a `32 × 32`-quad ground, like the
/// peers' `sphere_grid` (k = 9, level 3: `spheres100k`, 105,728 triangles; k = 14, level 4:
/// `spheres1m`). `instanced`: one shared sphere mesh placed k² times (a two-level scene); otherwise
/// all triangles in one mesh, as the peers' triangle soup.
pub fn spheres_on_ground(k: u32, level: u32, instanced: bool) -> World {
    let mut rng = Rng(1);
    let unit = Arc::new(icosphere(level));
    let spacing = 2.0f32;
    let half = (k - 1) as f32 * spacing / 2.0;
    let mut placed = Vec::new();
    for i in 0..k {
        for j in 0..k {
            let r = spacing * 0.45 * (0.6 + 0.4 * rng.f32());
            let cx = i as f32 * spacing - half + (rng.f32() - 0.5) * 0.2 * spacing;
            let cz = j as f32 * spacing - half + (rng.f32() - 0.5) * 0.2 * spacing;
            placed.push((r, Vec3::new(cx, r, cz)));
        }
    }
    let ext = half + spacing * 1.5;
    let ground = ground_grid(-ext, ext, -ext, ext, 32, 0.0);
    let mut world = World::new();
    if instanced {
        for &(r, t) in &placed {
            world.spawn((Transform { translation: t, rotation: Quat::IDENTITY, scale: Vec3::splat(r) }, Mesh(unit.clone()), grey()));
        }
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(ground)), grey()));
    } else {
        let mut parts: Vec<(&MeshData, f32, Vec3)> = placed.iter().map(|&(r, t)| (&*unit, r, t)).collect();
        parts.push((&ground, 1.0, Vec3::ZERO));
        let mut merged = merge(&parts);
        merged.normals.clear();
        world.spawn((Transform::IDENTITY, Mesh(Arc::new(merged)), grey()));
    }
    let top = placed.iter().map(|(r, _)| 2.0 * r).fold(0.0f32, f32::max);
    peers_camera(&mut world, Vec3::new(-ext, 0.0, -ext), Vec3::new(ext, top, ext));
    world
}

/// The peers' `slivers` stress scene: `n` needles (0.6 long, 0.01 wide, random centre and orientation
/// in `[-5, 5] × [0.5, 5.5] × [-5, 5]`) over a disk of radius 7.5 made of a `fan` of slivers.
pub fn slivers(n: u32, fan: u32) -> World {
    let mut rng = Rng(2);
    let (extent, length, width) = (10.0f32, 0.06f32, 1e-3f32);
    let (l, w) = (length * extent, width * extent);
    let mut positions = Vec::new();
    for _ in 0..n {
        let c = Vec3::new(rng.range(-5.0, 5.0), rng.range(0.5, 5.5), rng.range(-5.0, 5.0));
        let a = rng.unit();
        let b = rng.unit();
        let b = (b - a * b.dot(a)).normalize_or(a.any_orthonormal_vector());
        positions.extend([c - a * (l / 2.0) - b * (w / 2.0), c - a * (l / 2.0) + b * (w / 2.0), c + a * (l / 2.0)]);
    }
    let radius = extent * 0.75;
    for i in 0..fan {
        let a0 = std::f32::consts::TAU * i as f32 / fan as f32;
        let a1 = std::f32::consts::TAU * (i + 1) as f32 / fan as f32;
        positions.extend([
            Vec3::ZERO,
            Vec3::new(radius * a1.cos(), 0.0, radius * a1.sin()),
            Vec3::new(radius * a0.cos(), 0.0, radius * a0.sin()),
        ]);
    }
    let indices = (0..positions.len() as u32).collect();
    let mut world = World::new();
    let (lo, hi) = positions.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), &p| (lo.min(p), hi.max(p)));
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(MeshData { name: "slivers".into(), positions, indices, ..Default::default() })), grey()));
    peers_camera(&mut world, lo, hi);
    world
}

/// `n` random triangles (edge length up to `size`) in the cube `[-1, 1]³`.
pub fn triangle_soup(n: u32, size: f32, seed: u64) -> MeshData {
    let mut rng = Rng(seed);
    let mut positions = Vec::new();
    for _ in 0..n {
        let c = Vec3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        for _ in 0..3 {
            positions.push(c + rng.unit() * size * rng.f32());
        }
    }
    let mut m = MeshData { name: "soup".into(), indices: (0..positions.len() as u32).collect(), positions, ..Default::default() };
    m.drop_degenerate_triangles();
    m
}
