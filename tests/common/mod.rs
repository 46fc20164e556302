//! Test geometry and scenes as code, shared by the stress suite, the POV-Ray comparison and the
//! accuracy report's tests. Every scene hangs under one root entity, so translating, scaling or
//! mirroring the root moves the whole scene (camera and lights included) in f64.
#![allow(dead_code)]

pub mod lightmapped;

use std::collections::HashMap;
use std::sync::Arc;

use raylit_systems::glam::{DVec3, Quat, Vec2, Vec3, Vec4};
use raylit_systems::hecs::{Entity, World};
use raylit_systems::*;

/// Rounds every coordinate to a multiple of `grid` (a power of two), so sums and midpoints stay exact.
pub fn snap(p: Vec3, grid: f32) -> Vec3 {
    (p / grid).round() * grid
}

/// A subdivided icosahedron of unit radius (`subdivisions` 4 gives 5120 triangles), vertices shared
/// between triangles (closed and watertight by construction), outward winding, with vertex normals.
/// Vertices are snapped to `grid` (0: not snapped) after projection onto the sphere.
pub fn icosphere(subdivisions: u32, grid: f32) -> MeshData {
    let mut m = raylit_systems::testing::shapes::icosphere(subdivisions);
    if grid > 0.0 {
        for p in &mut m.positions {
            *p = snap(*p, grid);
        }
    }
    m.normals = m.positions.iter().map(|p| p.normalize()).collect();
    m
}

/// The cube [-1, 1]³ with each face an `n`×`n` grid of quads (two triangles each), vertices shared
/// along edges and corners (closed), outward winding, no vertex normals (flat shading). With `n` a
/// power of two every vertex is an exact dyadic number.
pub fn grid_cube(n: u32) -> MeshData {
    let mut index: HashMap<(i32, i32, i32), u32> = HashMap::new();
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let n = n as i32;
    let mut vertex = |c: (i32, i32, i32), positions: &mut Vec<Vec3>| {
        *index.entry(c).or_insert_with(|| {
            positions.push(Vec3::new(c.0 as f32, c.1 as f32, c.2 as f32) * (2.0 / n as f32) - Vec3::ONE);
            positions.len() as u32 - 1
        })
    };
    // Each face: a fixed axis at 0 or n, and two running axes (u, v) with u × v pointing outward.
    for axis in 0..3 {
        for side in [0, n] {
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            for i in 0..n {
                for j in 0..n {
                    let at = |u: i32, v: i32| {
                        let mut c = [0; 3];
                        c[axis] = side;
                        c[ua] = u;
                        c[va] = v;
                        (c[0], c[1], c[2])
                    };
                    let q = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)].map(|c| vertex(c, &mut positions));
                    if side == n {
                        indices.extend([q[0], q[1], q[2], q[0], q[2], q[3]]);
                    } else {
                        indices.extend([q[0], q[2], q[1], q[0], q[3], q[2]]);
                    }
                }
            }
        }
    }
    MeshData { name: "grid cube".into(), positions, indices, ..Default::default() }
}

/// A square in the XZ plane, `[-half, half]²` at y = 0, as an `n`×`n` grid, facing +Y, with UVs
/// (0..1 across) and optional vertex colours (a red-to-blue ramp along x).
pub fn plane(half: f32, n: u32, colors: bool) -> MeshData {
    let mut positions = Vec::new();
    let mut uv0 = Vec::new();
    let mut cols = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (s, t) = (i as f32 / n as f32, j as f32 / n as f32);
            positions.push(Vec3::new(-half + 2.0 * half * s, 0.0, -half + 2.0 * half * t));
            uv0.push(Vec2::new(s, t));
            cols.push(Vec4::new(1.0 - 0.5 * s, 0.6, 0.4 + 0.5 * s, 1.0));
        }
    }
    let mut indices = Vec::new();
    let w = n + 1;
    for j in 0..n {
        for i in 0..n {
            let a = j * w + i;
            indices.extend([a, a + w, a + 1, a + 1, a + w, a + w + 1]);
        }
    }
    MeshData { name: "plane".into(), positions, uv0, colors: if colors { cols } else { Vec::new() }, indices, ..Default::default() }
}

/// A procedural checkerboard texture, `n`×`n` texels of two colours.
pub fn checker(n: u32) -> Arc<Texture> {
    let texels = (0..n * n)
        .map(|i| if (i % n + i / n).is_multiple_of(2) { Vec4::new(0.9, 0.85, 0.2, 1.0) } else { Vec4::new(0.1, 0.3, 0.8, 1.0) })
        .collect();
    Arc::new(Texture::new(n, n, texels))
}

/// A scene of the suite: a World whose every entity hangs under `root`, and the settings to render it.
pub struct SuiteScene {
    pub name: &'static str,
    pub world: World,
    pub root: Entity,
    pub camera: Entity,
    pub settings: RenderSettings,
}

impl SuiteScene {
    /// A scene with only the root and a default camera (Falloff::None, 128×96).
    pub fn new_empty(name: &'static str) -> Self {
        Self::new(name)
    }

    fn new(name: &'static str) -> Self {
        let mut world = World::new();
        let root = world.spawn((Transform::IDENTITY,));
        let camera = world.spawn((Transform::IDENTITY, Parent(root), Camera::default()));
        let settings = RenderSettings { width: 128, height: 96, falloff: Falloff::None, ..Default::default() };
        Self { name, world, root, camera, settings }
    }

    pub fn add(&mut self, transform: Transform, mesh: Arc<MeshData>, material: Material) -> Entity {
        let root = self.root;
        self.world.spawn((transform, Parent(root), Mesh(mesh), material))
    }

    pub fn add_light(&mut self, at: Vec3, light: PointLight) -> Entity {
        let root = self.root;
        self.world.spawn((Transform::from_translation(at), Parent(root), light))
    }

    /// Directional light arriving from `toward_light` (need not be normalised).
    pub fn add_sun(&mut self, toward_light: Vec3, illuminance: f32) -> Entity {
        let root = self.root;
        let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, -toward_light.normalize());
        self.world.spawn((Transform { rotation, ..Transform::IDENTITY }, Parent(root), DirectionalLight { color: Vec3::ONE, illuminance }))
    }

    pub fn ambient(&mut self, l: Vec3) {
        let root = self.root;
        self.world.spawn((Transform::IDENTITY, Parent(root), AmbientLight(l)));
    }

    /// Puts the camera at `eye` looking at `target` (+Y up).
    pub fn look_at(&mut self, eye: Vec3, target: Vec3) {
        let forward = (target - eye).normalize();
        let z = -forward;
        let x = Vec3::Y.cross(z).normalize();
        let rotation = Quat::from_mat3(&raylit_systems::glam::Mat3::from_cols(x, z.cross(x), z));
        *self.world.get::<&mut Transform>(self.camera).unwrap() = Transform { translation: eye, rotation, scale: Vec3::ONE };
    }

    /// Sets the root transform (the whole scene moves with it).
    pub fn set_root(&mut self, t: Transform) {
        *self.world.get::<&mut Transform>(self.root).unwrap() = t;
    }

    pub fn render(&mut self) -> FrameOutput {
        let mut cache = BvhCache::default();
        render_frame(&mut self.world, &mut cache, &self.settings).unwrap()
    }
}

/// Plain Phong materials used by the suite.
pub fn matte(c: Vec3) -> Material {
    Material { specular: Vec3::ZERO, ..Material::phong(c, Vec3::ZERO, 1.0) }
}
pub fn glossy(c: Vec3, shininess: f32) -> Material {
    Material::phong(c, Vec3::splat(0.4), shininess)
}

/// Sphere (smooth normals, glossy) resting on a tessellated floor, a point light and ambient light.
pub fn sphere_on_plane() -> SuiteScene {
    let mut s = SuiteScene::new("sphere_on_plane");
    s.add(Transform::IDENTITY, Arc::new(plane(4.0, 8, false)), matte(Vec3::new(0.7, 0.7, 0.65)));
    s.add(Transform::from_translation(Vec3::new(0.0, 1.0, 0.0)), Arc::new(icosphere(3, 0.0)), glossy(Vec3::new(0.8, 0.25, 0.2), 32.0));
    s.add_light(Vec3::new(2.5, 4.0, 2.0), PointLight { color: Vec3::ONE, intensity: 0.8, range: None });
    s.ambient(Vec3::splat(0.08));
    s.look_at(Vec3::new(1.3, 2.2, 5.3), Vec3::new(0.0, 0.8, 0.0));
    s
}

/// A grid-tessellated box resting on a floor (its bottom face coincides with the floor), lit from
/// the side at 30° elevation so it casts a shadow that starts at the contact line.
pub fn box_on_plane() -> SuiteScene {
    let mut s = SuiteScene::new("box_on_plane");
    s.add(Transform::IDENTITY, Arc::new(plane(4.0, 8, false)), matte(Vec3::new(0.6, 0.65, 0.7)));
    s.add(Transform { translation: Vec3::new(0.0, 0.75, 0.0), rotation: Quat::from_rotation_y(0.4), scale: Vec3::splat(0.75) }, Arc::new(grid_cube(4)), matte(Vec3::new(0.3, 0.7, 0.35)));
    s.add_sun(Vec3::new(1.0, 30f32.to_radians().tan(), 0.3), 0.9);
    s.ambient(Vec3::splat(0.1));
    s.look_at(Vec3::new(-3.5, 3.0, 4.5), Vec3::new(0.0, 0.4, 0.0));
    s
}

/// A wall standing on a floor along a shared edge (x = 0), lit from behind the wall at 20° so the
/// floor at the foot of the wall is in shadow.
pub fn wall_meeting_floor() -> SuiteScene {
    let mut s = SuiteScene::new("wall_meeting_floor");
    s.add(Transform::from_translation(Vec3::new(2.0, 0.0, 0.0)), Arc::new(plane(2.0, 4, false)), matte(Vec3::new(0.75, 0.7, 0.6)));
    // The wall: the plane stood up in x = 0 (y from 0 to 4) by swapping coordinates, so its bottom
    // edge lies exactly on the floor's edge (a rotation would leave a ~1e-8 gap).
    let mut wall = plane(2.0, 4, false);
    for p in &mut wall.positions {
        *p = Vec3::new(0.0, p.x + 2.0, p.z);
    }
    s.add(Transform::IDENTITY, Arc::new(wall), matte(Vec3::new(0.5, 0.55, 0.8)));
    s.add_sun(Vec3::new(-1.0, 20f32.to_radians().tan(), 0.4), 1.0);
    s.add_light(Vec3::new(3.0, 1.5, 1.5), PointLight { color: Vec3::new(1.0, 0.8, 0.6), intensity: 0.3, range: None });
    s.ambient(Vec3::splat(0.05));
    s.look_at(Vec3::new(5.0, 2.5, 3.5), Vec3::new(0.5, 0.8, 0.0));
    s
}

/// A textured, vertex-coloured floor under a glossy cube and a spot light (exercises textures,
/// UVs, vertex colours, specular and spot cones).
pub fn textured_floor() -> SuiteScene {
    let mut s = SuiteScene::new("textured_floor");
    let mut floor = matte(Vec3::ONE);
    floor.base_color_texture = Some(TextureBinding::new(checker(16)));
    s.add(Transform::IDENTITY, Arc::new(plane(3.0, 6, true)), floor);
    s.add(Transform { translation: Vec3::new(0.3, 0.5, -0.2), rotation: Quat::from_rotation_y(0.7), scale: Vec3::splat(0.5) }, Arc::new(grid_cube(2)), glossy(Vec3::new(0.9, 0.9, 0.9), 16.0));
    let root = s.root;
    let rotation = Quat::from_rotation_arc(Vec3::NEG_Z, Vec3::new(-0.2, -1.0, 0.1).normalize());
    s.world.spawn((
        Transform { translation: Vec3::new(0.5, 3.5, 0.0), rotation, scale: Vec3::ONE },
        Parent(root),
        SpotLight { color: Vec3::ONE, intensity: 1.0, range: None, inner_cone_angle: 0.35, outer_cone_angle: 0.6 },
    ));
    s.add_light(Vec3::new(-3.0, 2.0, 2.5), PointLight { color: Vec3::new(0.5, 0.6, 1.0), intensity: 0.3, range: None });
    // Out of reach of everything (range 2, 20 m away): `analyse_scene` leaves it out.
    s.add_light(Vec3::new(20.0, 2.0, 0.0), PointLight { color: Vec3::ONE, intensity: 5.0, range: Some(2.0) });
    s.ambient(Vec3::splat(0.1));
    s.look_at(Vec3::new(0.0, 3.2, 4.2), Vec3::new(0.0, 0.0, -0.3));
    s
}

/// All suite scenes, freshly built.
pub fn suite() -> Vec<SuiteScene> {
    vec![sphere_on_plane(), box_on_plane(), wall_meeting_floor(), textured_floor()]
}

/// Linear → sRGB 8-bit code (IEC 61966-2-1 transfer function), clamped to [0, 1] first.
pub use raylit::output::srgb::encode8 as srgb8;

/// Per-pixel largest 8-bit code difference between two films.
pub fn code_differences(a: &Film, b: &Film) -> Vec<u8> {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| (0..3).map(|c| srgb8(p[c] as f64).abs_diff(srgb8(q[c] as f64))).max().unwrap())
        .collect()
}

pub fn world_translation(world: &World, e: Entity) -> DVec3 {
    world.get::<&WorldTransform>(e).unwrap().translation()
}

/// The test generator: the one in `raylit_systems::testing`.
#[allow(unused_imports)] // not every test binary that includes this module draws random numbers
pub use raylit_systems::testing::rng::Rng;

/// A World holding just `mesh` at the identity, built into a BVH with the render origin at 0.
pub fn single_mesh_bvh(mesh: MeshData) -> (World, BvhCache) {
    let mut world = World::new();
    world.spawn((Transform::IDENTITY, Mesh(Arc::new(mesh)), Material::default()));
    raylit_systems::scene::propagate_transforms::propagate_transforms(&mut world);
    let mut cache = BvhCache::default();
    raylit_systems::accel::build_bvh::build_bvh(&world, DVec3::ZERO, &mut cache);
    (world, cache)
}

impl SuiteScene {
    /// Renders and keeps the BVH (its instances name the entities behind `first_hits`).
    pub fn render_keep(&mut self) -> (FrameOutput, BvhCache) {
        let mut cache = BvhCache::default();
        let out = render_frame(&mut self.world, &mut cache, &self.settings).unwrap();
        (out, cache)
    }

    /// Every mesh of the scene, as (entity, mesh).
    pub fn meshes(&self) -> Vec<(Entity, Arc<MeshData>)> {
        self.world.query::<(Entity, &Mesh)>().iter().map(|(e, m)| (e, m.0.clone())).collect()
    }

    pub fn set_mesh(&mut self, e: Entity, mesh: MeshData) {
        self.world.get::<&mut Mesh>(e).unwrap().0 = Arc::new(mesh);
    }
}

impl SuiteScene {
    /// The scene with its root scaled by `k` (a power of two), the camera's near plane and light
    /// ranges scaled by `k` and point/spot intensities by `k²`, so inverse-square falloff cancels exactly.
    pub fn clone_scaled(&mut self, k: f32) -> SuiteScene {
        let mut s = match self.name {
            "sphere_on_plane" => sphere_on_plane(),
            "box_on_plane" => box_on_plane(),
            "wall_meeting_floor" => wall_meeting_floor(),
            "textured_floor" => textured_floor(),
            other => panic!("unknown suite scene {other}"),
        };
        s.settings = self.settings.clone();
        s.set_root(Transform { scale: Vec3::splat(k), ..Transform::IDENTITY });
        s.world.get::<&mut Camera>(s.camera).unwrap().znear *= k;
        for l in s.world.query_mut::<&mut PointLight>() {
            l.intensity *= k * k;
            l.range = l.range.map(|r| r * k);
        }
        for l in s.world.query_mut::<&mut SpotLight>() {
            l.intensity *= k * k;
            l.range = l.range.map(|r| r * k);
        }
        s
    }
}
