//! A game engine's use of the baker: a World built in code (no files), baked into a lightmap atlas
//! over generated UVs, with progress, and texels read back the way a shader would.
//!
//! ```text
//! cargo run --release --example bake_world
//! ```
//!
//! The scene: a 4 m floor and a 1 m box standing on it, neither with lightmap UVs, one of the box's
//! mesh drawn twice (the second twice as large), and a point light. It prints the atlas, each
//! instance's rectangle, and the baked irradiance at the floor's centre under the first box (in its
//! shadow: 0) and at a floor corner (lit), next to the closed form `I · cos θ / d²` for that corner.

use std::ops::ControlFlow;
use std::sync::Arc;

use raylit::bake::{bake, AtlasPlacement, AtlasSettings, Baked, BakeSettings, Lightmap};
use raylit_systems::glam::{Vec2, Vec3};
use raylit_systems::*;

fn quad(name: &str, half: f32) -> MeshData {
    MeshData {
        name: name.into(),
        positions: vec![Vec3::new(-half, 0.0, -half), Vec3::new(half, 0.0, -half), Vec3::new(half, 0.0, half), Vec3::new(-half, 0.0, half)],
        indices: vec![0, 2, 1, 0, 3, 2],
        ..Default::default()
    }
}

/// A unit cube standing on y = 0, faces outward, four vertices per face.
fn cube() -> MeshData {
    let mut m = MeshData { name: "box".into(), ..Default::default() };
    let faces = [(Vec3::X, Vec3::Y, Vec3::Z), (Vec3::NEG_X, Vec3::Z, Vec3::Y), (Vec3::Y, Vec3::Z, Vec3::X), (Vec3::NEG_Y, Vec3::X, Vec3::Z), (Vec3::Z, Vec3::X, Vec3::Y), (Vec3::NEG_Z, Vec3::Y, Vec3::X)];
    for (n, a, b) in faces {
        let base = m.positions.len() as u32;
        for (sa, sb) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            m.positions.push((n + a * sa + b * sb) * 0.5 + Vec3::new(0.0, 0.5, 0.0));
        }
        m.indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    m
}

/// The lightmap value an engine's shader would read for the point of `p`'s instance at barycentrics
/// `(1 − u − v, u, v)` on triangle `t`: its lightmap UV, then the page texel under it (nearest).
fn lookup(page: &Lightmap, p: &AtlasPlacement, t: usize, u: f32, v: f32) -> Vec3 {
    let uvs = p.page_uvs();
    let [a, b, c] = [0, 1, 2].map(|k| uvs[p.layout.indices[3 * t + k] as usize]);
    let uv: Vec2 = a * (1.0 - u - v) + b * u + c * v;
    let x = ((uv.x * page.width as f32) as u32).min(page.width - 1);
    let y = ((uv.y * page.height as f32) as u32).min(page.height - 1);
    page.get(x, y)
}

fn main() {
    let mut world = hecs::World::new();
    let grey = Material::phong(Vec3::splat(0.7), Vec3::ZERO, 1.0);
    let floor = world.spawn((Transform::IDENTITY, Mesh(Arc::new(quad("floor", 2.0))), grey.clone()));
    let cube = Arc::new(cube());
    world.spawn((Transform::from_translation(Vec3::new(0.0, 0.0, 0.0)), Mesh(cube.clone()), grey.clone()));
    world.spawn((Transform { scale: Vec3::splat(0.5), ..Transform::from_translation(Vec3::new(1.4, 0.0, 1.4)) }, Mesh(cube), grey));
    let light = Vec3::new(0.0, 3.0, 0.0);
    let intensity = 10.0;
    world.spawn((Transform::from_translation(light), PointLight { color: Vec3::ONE, intensity, range: None }));

    let settings = BakeSettings { atlas: Some(AtlasSettings { page_size: 256, ..Default::default() }), ..Default::default() };
    let mut last = 0;
    let out = bake(&world, &settings, &mut |p| {
        let percent = (p.samples_done * 100).checked_div(p.samples_total).unwrap_or(100);
        if percent >= last + 25 {
            eprintln!("baked {percent}%");
            last = percent;
        }
        ControlFlow::Continue(())
    })
    .expect("the bake runs");

    println!("{} page(s) of {}×{} texels", out.pages.len(), out.pages[0].width, out.pages[0].height);
    for e in &out.entities {
        if let Baked::Atlas(p) = &e.result {
            println!(
                "{:>6}: page {}, rectangle {:?}–{:?}, {} layout vertices ({})",
                e.name,
                p.page,
                p.rect_min,
                p.rect_max,
                p.layout.uv.len(),
                if p.layout.generated { "generated UVs" } else { "its own TEXCOORD_1" }
            );
        }
    }
    let Some(Baked::Atlas(p)) = out.entities.iter().find(|e| e.entity == floor).map(|e| &e.result) else {
        panic!("the floor is in the atlas")
    };
    let page = &out.pages[p.page as usize];
    // Triangle 0 is (0, 2, 1): vertices (-2, 0, -2), (2, 0, 2), (2, 0, -2). Its points at barycentric
    // weights (½, ½, 0) is the centre (under the box); (0.96, 0.02, 0.02) is near the corner (-2, 0, -2).
    let centre = lookup(page, p, 0, 0.5, 0.0);
    let near_corner = lookup(page, p, 0, 0.02, 0.02);
    let corner_point = Vec3::new(-2.0, 0.0, -2.0) * 0.96 + Vec3::new(2.0, 0.0, 2.0) * 0.02 + Vec3::new(2.0, 0.0, -2.0) * 0.02;
    let d = light - corner_point;
    let expected = intensity * (d.y / d.length()) / d.length_squared();
    println!("floor under the box: {centre:?} (in its shadow)");
    println!("floor near a corner: {near_corner:?}; the closed form there: {expected:.4} (the texel's centre is up to half a texel away)");
}
